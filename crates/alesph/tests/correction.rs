//! The symmetric kernel-gradient correction of the volume rate and the pressure flux
//! (`scheme.correction = "symmetric"`, `fluxes::ale_fluid`) and the volume closure
//! (`scheme.volume_closure`, `Simulation::close_volume`).
//!
//! - On a lattice stretched by 1.6 along x and compressed by 1/1.6 along y (the shape the
//!   Taylor–Green flow gives its Lagrangian lattice near a stagnation point), a linear velocity
//!   field `v = A r` has `dω_i/dt = ω_i tr A`. Two supports from the patch edges every particle sees
//!   the same neighbourhood, so `L_i = L_j` and the corrected rate is exact to rounding
//!   (asserted to 1e-10 relative; what is left is the rounding of `L⁻¹`), while the paper's
//!   rate `ω_i Σ_j (v_j − v_i)·∇W_ij ω_j` is wrong by a fixed fraction that does not fall
//!   with Δ (measured 3.2 % for this A; asserted > 1 %, which is what makes the first check
//!   meaningful; the corrected error measured 2.7e-15).
//! - The corrected weight `½(L_i⁻¹ + L_j⁻¹)∇W_ij` is odd in `(i, j)`, so mass and momentum
//!   stay conserved: the Taylor–Green run below checks them to 1e-12 as
//!   `tests/conservation.rs` does for the other schemes.
//! - With the closure the total volume is constant to rounding (asserted 1e-12 relative over
//!   100 steps; measured 1.2e-14); without it the same run changes it by far more (asserted
//!   > 1e-9; measured 3.0e-3 at this coarse Δ/L = 0.05), so the closure check can fail.

mod support;

use alesph::cases::lattice;
use alesph::domain::Domain;
use alesph::fluxes::{ale_fluid_fluxes, FluxFields, FluxOutput, FluxParams};
use alesph::kernel::{Kernel, WendlandC6};
use alesph::math::{Matrix, Vector};
use alesph::reconstruct::{renormalised_gradients_and_matrices, Unlimited};
use alesph::riemann::LowDissipationPvrs;
use alesph::solver::{GradientCorrection, Scheme, Simulation};
use support::{neighbours, taylor_green};

/// `dω_i/dt / ω_i` for `v = A r`, uniform density, on the stretched patch, for the particles
/// at least two supports from the edges, with or without the correction; and `tr A`.
fn volume_rates(corrected: bool) -> (Vec<f64>, f64) {
    let dx = 0.02;
    let (sx, sy) = (1.6, 1.0 / 1.6);
    let domain = Domain::<2> {
        lo: Vector::ZERO,
        hi: Vector([1.0, 1.0]),
        periodic: [false, false],
    };
    let (pos, vol) = lattice(&domain, dx).expect("lattice");
    let pos: Vec<Vector<2>> = pos
        .iter()
        .map(|x| Vector([x.0[0] * sx, x.0[1] * sy]))
        .collect();
    let vol = vol * sx * sy;
    let stretched = Domain::<2> {
        lo: Vector::ZERO,
        hi: Vector([sx, sy]),
        periodic: [false, false],
    };
    let kernel = WendlandC6::<2>::new(2.0 * dx);
    let radius = kernel.support();
    let nl = neighbours(&stretched, &pos, radius);
    let a = Matrix([[0.7, 0.3], [-0.2, 0.4]]);
    let n = pos.len();
    let vols = vec![vol; n];
    let rho = vec![1.0; n];
    let vel: Vec<Vector<2>> = pos.iter().map(|x| a.mul_vec(x)).collect();
    let mut grad_rho = vec![Vector::ZERO; n];
    let mut grad_vel = vec![Matrix::ZERO; n];
    let mut l_inv = vec![Matrix::ZERO; n];
    renormalised_gradients_and_matrices(
        &nl,
        None,
        &kernel,
        &vols,
        &rho,
        &vel,
        &mut grad_rho,
        &mut grad_vel,
        Some(&mut l_inv),
        None,
    );
    let fields = FluxFields {
        vol: &vols,
        rho: &rho,
        vel: &vel,
        grad_rho: &grad_rho,
        grad_vel: &grad_vel,
        l_inv: corrected.then_some(&l_inv[..]),
        hydrostatic: None,
    };
    let params = FluxParams {
        eos: support::tait(),
        mu: 0.0,
        h: 2.0 * dx,
        renormalised_divergence: false,
    };
    let (mut dvol, mut dmass, mut dmom) = (vec![0.0; n], vec![0.0; n], vec![Vector::ZERO; n]);
    ale_fluid_fluxes(
        &nl,
        &kernel,
        &LowDissipationPvrs::default(),
        &Unlimited,
        &params,
        &fields,
        FluxOutput {
            dvol: &mut dvol,
            dmass: &mut dmass,
            dmom: &mut dmom,
        },
    );
    // Two supports from the edges: the particle and all its neighbours have full
    // neighbourhoods, so their L are equal.
    let m = 2.0 * radius;
    let interior = |x: &Vector<2>| x.0[0] > m && x.0[0] < sx - m && x.0[1] > m && x.0[1] < sy - m;
    let rates = (0..n)
        .filter(|&i| interior(&pos[i]))
        .map(|i| dvol[i] / vols[i])
        .collect();
    (rates, a.trace())
}

#[test]
fn corrected_volume_rate_is_exact_for_linear_velocity_on_a_stretched_lattice() {
    let (rates, tr) = volume_rates(true);
    assert!(rates.len() > 100);
    let worst = rates.iter().map(|r| (r - tr).abs()).fold(0.0f64, f64::max);
    assert!(
        worst < 1e-10 * tr.abs(),
        "corrected: worst error {worst:.3e}"
    );
    let (plain, _) = volume_rates(false);
    let plain_err = plain.iter().map(|r| (r - tr).abs()).fold(0.0f64, f64::max) / tr.abs();
    eprintln!(
        "stretched lattice: corrected error {worst:.2e}, plain relative error {plain_err:.3}"
    );
    assert!(
        plain_err > 0.01,
        "plain rate unexpectedly exact: {plain_err:.3e}"
    );
}

/// Worst relative errors of mass, momentum (against `Σ m|v|`) and total volume over `steps`.
fn drift(mut sim: Simulation<2>, steps: usize) -> (f64, f64, f64) {
    let d0 = sim.diagnostics();
    let (mut em, mut eq, mut ev) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..steps {
        let dt = sim.time_step();
        sim.advance(dt).expect("stable step");
        let d = sim.diagnostics();
        em = em.max((d.mass - d0.mass).abs() / d0.mass);
        eq = eq.max((d.momentum - d0.momentum).max_abs() / d0.momentum_scale);
        ev = ev.max((d.volume - d0.volume).abs() / d0.volume);
    }
    (em, eq, ev)
}

#[test]
fn symmetric_correction_conserves_and_closure_keeps_the_volume() {
    let accurate = Scheme {
        correction: GradientCorrection::Symmetric,
        volume_closure: true,
        limiter: alesph::reconstruct::LimiterChoice::None,
        beta_min: 0.05,
        ..Scheme::default()
    };
    let (em, eq, ev) = drift(taylor_green(0.05, accurate), 100);
    eprintln!("closure: mass {em:.2e}, momentum {eq:.2e}, volume {ev:.2e}");
    assert!(em < 1e-12 && eq < 1e-12, "mass {em:.3e}, momentum {eq:.3e}");
    assert!(ev < 1e-12, "volume with closure {ev:.3e}");
    let open = Scheme {
        volume_closure: false,
        ..accurate
    };
    let (_, _, ev_open) = drift(taylor_green(0.05, open), 100);
    eprintln!("no closure: volume {ev_open:.2e}");
    assert!(ev_open > 1e-9, "volume without closure {ev_open:.3e}");
}

/// The correction where a wall cuts the support: a closed tank at a uniform pressure of 2 ρU²
/// (`cases/tank_hydrostatic.toml` without gravity, Δ = 0.05 m, no shifting, to t = 0.1 s, 157
/// steps) must stay as still with `scheme.correction = "symmetric"` as without. With `L_i⁻¹`
/// of the truncated support next to the walls the box's volume changed by 1.85 % and the
/// largest speed was 2.8e-2 m/s (2026-12-20); with the identity there, 1.9e-3 % and 1.15e-2,
/// the uncorrected run's 2.0e-3 % and 1.2e-2 (the lattice's relaxation to the walls moves it
/// a little). Bounds: a volume error below 0.01 % and a largest speed within 10 % of the
/// uncorrected run's.
#[test]
fn correction_next_to_walls_keeps_a_tank_at_uniform_pressure_still() {
    use alesph::metrics::Metric;
    use alesph::run::{run, RunOptions};
    let go = |correction: &str| {
        let sets = [
            "dx=0.05",
            "gravity=[0.0, 0.0]",
            "initial.pressure=19600",
            "t_end=0.1",
            "shifting.method=none",
            &format!("scheme.correction={correction}"),
        ];
        let case = support::load_case("cases/tank_hydrostatic.toml", &sets);
        let out = support::scratch(&format!("correction-tank-{correction}"));
        let mut o = RunOptions::new(out.to_path_buf());
        o.frames = false;
        let file = support::repo().join("cases/tank_hydrostatic.toml");
        let s = run(&case, &file.display().to_string(), &o, &mut |_| {}).unwrap();
        (
            s.metric(&Metric::VolumeErrorPct).unwrap(),
            s.metric(&Metric::MaxSpeed).unwrap(),
        )
    };
    let (vol_c, speed_c) = go("symmetric");
    let (vol_n, speed_n) = go("none");
    eprintln!(
        "corrected: volume {vol_c:.3e} %, speed {speed_c:.3e}; plain: {vol_n:.3e} %, {speed_n:.3e}"
    );
    assert!(vol_c.abs() < 0.01, "volume error {vol_c} %");
    assert!(
        speed_c < 1.1 * speed_n,
        "largest speed {speed_c} against {speed_n}"
    );
}
