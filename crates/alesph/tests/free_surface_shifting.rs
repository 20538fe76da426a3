//! Shifting and the ACS at a free surface (issue 12 item 3; `shifting/surface.rs`,
//! `shifting/acs.rs`): a square drop at rest in free space keeps its volume and its extent over
//! 1000 steps with L-NIIPS and the ACS, and does markedly worse without the free-surface
//! treatment; in one shifting call surface particles do not move and second-layer particles
//! move only tangentially; a case with a free surface refuses `scheme.volume_closure`.
//!
//! Lattices use Δ = 1/16 with `h = 2Δ` (support 4Δ) as in `tests/free_surface.rs`.

mod support;

use alesph::config::{Case, FreeSurfaceMode};
use alesph::domain::Domain;
use alesph::free_surface::{self, Flag};
use alesph::kernel::{Kernel, WendlandC6};
use alesph::math::Vector;
use alesph::neighbors::{NeighborList, WallList};
use alesph::parallel::SerialComm;
use alesph::particles::Particles;
use alesph::shifting::{self, lniips, Pairs, Params};
use alesph::solver::{Scheme, Simulation};
use alesph::walls::Walls;
use support::{flow_params, neighbours, repo, tait, XorShift64Star};

const DX: f64 = 1.0 / 16.0;
const N: usize = 20;

/// The open box `[−5, 5]²` (far larger than the drop).
fn open_box() -> Domain<2> {
    Domain {
        lo: Vector::splat(-5.0),
        hi: Vector::splat(5.0),
        periodic: [false; 2],
    }
}

/// A cell-centred `N × N` lattice of spacing Δ filling `[0, NΔ]²`, each component perturbed
/// by up to ±`amp`·Δ (seeded), with its volume per particle.
fn square(amp: f64, seed: u64) -> (Vec<Vector<2>>, f64) {
    let side = Domain {
        lo: Vector::ZERO,
        hi: Vector::splat(N as f64 * DX),
        periodic: [false; 2],
    };
    let (mut pos, vol) = alesph::cases::lattice(&side, DX).unwrap();
    let mut rng = XorShift64Star::new(seed);
    for x in &mut pos {
        for a in 0..2 {
            x.0[a] += amp * DX * rng.symmetric();
        }
    }
    (pos, vol)
}

/// The paper's shifting (threshold 0.004, limit 2 % Δ, ACS with Eq. 16's volume flux), with
/// or without the free-surface treatment.
fn shifting_params(free: bool) -> Params {
    Params {
        free_surface: free.then(free_surface::Params::default),
        ..Params::default()
    }
}

/// What a drop run measured.
#[derive(Debug)]
struct Drift {
    /// `(Σω − Σω₀)/Σω₀` at the end.
    volume: f64,
    /// Largest `|Σω − Σω₀|/Σω₀` over the run.
    volume_max: f64,
    /// Growth of the half-width `max_i |x_i − c|_∞` (c the initial centroid), in Δ.
    outward: f64,
    /// Relative change of the total mass.
    mass: f64,
}

/// The square drop (positions perturbed by ±0.05Δ, volumes Δ², density ρ0, at rest, no
/// gravity; c0 = 10, ρ0 = 1) advanced `steps` CFL steps with shifting.
fn drop_run(free: bool, steps: usize) -> Drift {
    drop_run_with(free, shifting::SurfaceDensity::Free, 0.0, steps)
}

/// [`drop_run`] with the surface's density treatment `density` (a floor `slack` below ρ0).
fn drop_run_with(free: bool, density: shifting::SurfaceDensity, slack: f64, steps: usize) -> Drift {
    let (pos, vol) = square(0.05, 7);
    let n = pos.len();
    let c = pos.iter().fold(Vector::ZERO, |s, x| s + *x) * (1.0 / n as f64);
    let half = |p: &[Vector<2>]| {
        p.iter()
            .map(|x| (0..2).map(|a| (x.0[a] - c.0[a]).abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max)
    };
    let parts = Particles::new(pos, vec![vol; n], &vec![1.0; n], &vec![Vector::ZERO; n]);
    let mut params = flow_params::<2>(tait(), DX, Scheme::default());
    params.shifting = Some(Params {
        surface_density: density,
        surface_density_slack: slack,
        ..shifting_params(free)
    });
    params.acs_walls = shifting::AcsWalls::Impermeable;
    let mut sim = Simulation::new(open_box(), parts, params);
    let v0: f64 = sim.particles.vol.iter().sum();
    let m0: f64 = sim.particles.mass.iter().sum();
    let w0 = half(&sim.particles.pos);
    let mut volume_max: f64 = 0.0;
    for _ in 0..steps {
        let dt = sim.time_step();
        sim.advance(dt).expect("stable step");
        let v: f64 = sim.particles.vol.iter().sum();
        volume_max = volume_max.max(((v - v0) / v0).abs());
    }
    let v: f64 = sim.particles.vol.iter().sum();
    let m: f64 = sim.particles.mass.iter().sum();
    Drift {
        volume: (v - v0) / v0,
        volume_max,
        outward: (half(&sim.particles.pos) - w0) / DX,
        mass: (m - m0) / m0,
    }
}

/// The drop at rest over 1000 steps (Δt ≈ 0.2·h/c0, so about 20 acoustic crossings of the
/// 20Δ drop). Measured (2 threads shared with other work):
///
/// | treatment | volume drift at the end | largest over the run | half-width growth | mass |
/// |---|---|---|---|---|
/// | free surface on (as shipped) | +4.2e-4 | 9.4e-4 | 0.0042 Δ | 6e-14 |
/// | on, but the ACS without its band form (plain Eq. 16) | +3.2e-4 | 6.4e-4 | 0.0001 Δ | 6e-14 |
/// | off | +1.27e-2 | 2.14e-2 | 13.45 Δ | 6e-14 |
///
/// So the shifting constraint does the work here; the ACS's band form (which removes the
/// volume its pairs would create, `acs_volume_is_not_created_across_the_surface`) changes the
/// drop's drift within the bulk's noise. Tolerances: with the treatment the volume changes only
/// through the bulk's `−2 Σ ω δr·∇C` defect of the paper's volume flux (METHOD.md §4), which
/// over the recovery of the ±0.05Δ perturbation stays at a few 1e-4; `2e-3` holds it with a
/// margin, while a swelling surface layer (one row of Δ around a 20Δ square is 20 %) and the
/// untreated run (2e-2) exceed it by ten times and more. Surface particles do not shift, so the
/// half-width grows only by the motion of the fluid, bounded here by `0.05Δ`; untreated, the
/// outer rows move outward by up to 2 % Δ per step.
#[test]
fn drop_at_rest_keeps_its_volume_and_extent() {
    let on = drop_run(true, 1000);
    let off = drop_run(false, 1000);
    eprintln!("free-surface treatment on: {on:?}\noff: {off:?}");
    assert!(on.volume.abs() <= on.volume_max);
    assert!(
        on.mass.abs() < 1e-12 && off.mass.abs() < 1e-12,
        "{on:?} {off:?}"
    );
    assert!(on.volume_max < 2e-3, "on: {on:?}");
    assert!(on.outward.abs() < 0.05, "on: {on:?}");
    assert!(
        off.volume_max > 10.0 * on.volume_max && off.outward > 10.0 * on.outward.abs(),
        "the treatment should do better than none: on {on:?}, off {off:?}"
    );
}

/// The drop of [`drop_at_rest_keeps_its_volume_and_extent`] with the density floor at the
/// surface (`shifting.surface_density = "floor"`, the case files' default). The floor only
/// lowers volumes, so it could ratchet the drop's volume down through its acoustic
/// oscillation (every dip of a surface particle below the floor is cut off; the floor's
/// slack, `shifting::SurfaceDensity`'s module, is what keeps that small). Measured
/// (2026-12-24): volume drift at the end 3.9e-4, largest 8.7e-4, half-width growth 0.008Δ
/// (with the floor at `ρ0` itself 0.059Δ, and 0.096Δ over 2000 steps); without the floor
/// 4.0e-4, 9.1e-4 and 0.0046Δ. The bounds are the test above's.
#[test]
fn drop_at_rest_keeps_its_volume_with_the_density_floor() {
    for slack in [shifting::SURFACE_DENSITY_SLACK, 1e-3, 3e-3, 1e-2] {
        let floor = drop_run_with(true, shifting::SurfaceDensity::Floor, slack, 1000);
        eprintln!("floor, slack {slack:e}: {floor:?}");
        assert!(floor.mass.abs() < 1e-12, "{floor:?}");
        assert!(floor.volume_max < 2e-3, "slack {slack:e}: {floor:?}");
        assert!(floor.outward.abs() < 0.05, "slack {slack:e}: {floor:?}");
    }
}

/// The floor's count and volume are booked: a drop started at 0.99 ρ0 (below the floor of
/// `ρ0 (1 − 1e-3)`) has its surface and second-layer particles floored at the step's
/// shifting call, the last change of their volumes in the step, so the ledger's count is the
/// number of particles at the floor's density after it (to round-off), fewer than all (the
/// interior is not touched). Its volume is the drop's loss of volume over the step to within
/// the flow's own change: the floor takes 0.9 % of the flagged rows' volume, the flow's
/// inward acceleration under the start's tension about 0.1 % (measured: 7.02e-3 booked,
/// 7.18e-3 lost). Without the floor nothing is booked.
#[test]
fn the_density_floor_books_its_count_and_volume() {
    let run = |density| {
        let (pos, vol) = square(0.0, 7);
        let n = pos.len();
        let parts = Particles::new(pos, vec![vol; n], &vec![0.99; n], &vec![Vector::ZERO; n]);
        let mut params = flow_params::<2>(tait(), DX, Scheme::default());
        params.shifting = Some(Params {
            surface_density: density,
            ..shifting_params(true)
        });
        params.acs_walls = shifting::AcsWalls::Impermeable;
        let mut sim = Simulation::new(open_box(), parts, params);
        let v0: f64 = sim.particles.vol.iter().sum();
        let dt = sim.time_step();
        sim.advance(dt).expect("stable step");
        let p = &sim.particles;
        let v: f64 = p.vol.iter().sum();
        let at_floor = (0..n)
            .filter(|&i| (p.rho(i) / (1.0 - shifting::SURFACE_DENSITY_SLACK) - 1.0).abs() < 1e-12)
            .count() as u64;
        let l = &sim.ledger;
        (
            n,
            at_floor,
            v0 - v,
            l.surface_floored,
            l.surface_floor_volume,
        )
    };
    let (n, at_floor, lost, count, volume) = run(shifting::SurfaceDensity::Floor);
    eprintln!(
        "floor: {count} of {n} floored ({at_floor} at the floor), {volume:e} booked, {lost:e} lost"
    );
    assert!(count > 0 && count < n as u64, "{count} of {n}");
    assert_eq!(count, at_floor);
    assert!(
        volume > 0.0 && ((lost - volume) / volume).abs() < 0.05,
        "{volume:e} against {lost:e}"
    );
    let (_, _, _, count, volume) = run(shifting::SurfaceDensity::Free);
    assert_eq!((count, volume), (0, 0.0));
}

/// One L-NIIPS call (five Newton iterations) on a perturbed square in free space: the constraint it used, the total shifts and the L∞ history.
fn one_call(amp: f64) -> (shifting::Surface<2>, Vec<Vector<2>>, Vec<f64>) {
    let (s, total, info, _) = call(amp, Some(0.02));
    (s, total, info.history)
}

/// [`one_call`] with the shift limit `limit` (fraction of Δ), returning the call's `Info` and
/// the final positions.
fn call(
    amp: f64,
    limit: Option<f64>,
) -> (
    shifting::Surface<2>,
    Vec<Vector<2>>,
    shifting::Info,
    Vec<Vector<2>>,
) {
    let (mut pos, vol) = square(amp, 3);
    let vol = vec![vol; pos.len()];
    let domain = open_box();
    let k = WendlandC6::<2>::new(2.0 * DX);
    let support = k.support();
    // The paper's threshold and limit (2 % Δ). Without the limit the corners of the perturbed
    // square are not held: measured, L∞(P∇C) 0.171 → 0.070 → 0.061 → 0.063 → 0.084 → 0.25 in
    // five unlimited iterations, the rise at second-layer particles next to the corners,
    // whose averaged normal leaves part of the two faces' truncation in the residual.
    let params = Params {
        max_newton: 5,
        min_decrease: 0.0,
        max_shift: limit,
        ..shifting_params(true)
    };
    let mut refresh = |p: &[Vector<2>], out: &mut NeighborList<2>, _: &mut WallList<2>| {
        *out = neighbours(&domain, p, support);
        Ok(())
    };
    let (mut before, mut scratch) = (Pairs::default(), Pairs::default());
    let (info, total) = lniips(
        &k,
        &domain,
        DX,
        &mut pos,
        &vol,
        &Walls::default(),
        &mut refresh,
        &params,
        &SerialComm,
        &mut before,
        &mut scratch,
    )
    .unwrap();
    let fs = info.free_surface.expect("the detection ran");
    assert_eq!(fs.surface, 4 * (N - 1), "{fs:?}");
    (before.surface.expect("constraint kept"), total, info, pos)
}

/// The backtracking of the constrained iteration (`shifting/lniips.rs`, `Step`): without the
/// limit, the projected Newton steps on the perturbed square raised L∞(P∇C) from the third
/// iteration on (measured before the backtracking: 0.171 → 0.070 → 0.061 → 0.063 → 0.084 →
/// 0.25); now a step that raises it is undone or shortened, so the history never rises, and
/// the call reports the rejections.
#[test]
fn constrained_steps_that_raise_linf_are_undone() {
    let (_, _, info, _) = call(0.1, None);
    let h = &info.history;
    assert!(
        h.windows(2).all(|w| w[1] <= w[0]),
        "L∞ rose within the call: {h:?}"
    );
    assert!(info.rejected_steps > 0, "no step was rejected: {h:?}");
    assert!(h[h.len() - 1] < 0.5 * h[0], "L∞ did not fall: {h:?}");
}

/// `Info::linf_theta` (series.csv's `linf_theta`) is `θ` of the particle that sets the call's
/// final `L∞(P∇C)`, recomputed here from the final positions with the call's constraint.
#[test]
fn the_call_reports_where_its_final_residual_sits() {
    let (s, _, info, pos) = call(0.1, Some(0.02));
    let vol = vec![square(0.1, 3).1; pos.len()];
    let k = WendlandC6::<2>::new(2.0 * DX);
    let nl = neighbours(&open_box(), &pos, k.support());
    let mut g = vec![Vector::<2>::ZERO; pos.len()];
    shifting::concentration_gradient(&nl, None, &k, &vol, &mut g);
    let h = 2.0 * DX;
    let (mut worst, mut theta) = (0.0f64, -1.0f64);
    for (i, gi) in g.iter().enumerate() {
        let v = h * s.project(i, *gi).norm();
        if v > worst {
            (worst, theta) = (v, s.theta[i]);
        }
    }
    assert!(
        (worst - info.linf_after).abs() <= 1e-12 * worst,
        "{worst} {}",
        info.linf_after
    );
    assert_eq!(info.linf_theta, theta);
    assert!((0.0..=1.0).contains(&theta), "{theta}");
}

#[test]
fn surface_particles_do_not_move_and_the_second_layer_moves_tangentially() {
    let (s, total, history) = one_call(0.1);
    let (mut tangential, mut normal_interior) = (0.0f64, 0.0f64);
    for (i, d) in total.iter().enumerate() {
        match s.flag[i] {
            Flag::Surface => assert_eq!(*d, Vector::ZERO, "surface particle {i} moved"),
            Flag::SecondLayer => {
                let n = s.normal[i];
                assert!((n.norm() - 1.0).abs() < 1e-12, "{i}: normal {n:?}");
                assert!(
                    n.dot(d).abs() <= 1e-14 * DX,
                    "{i}: normal shift {} of {d:?}",
                    n.dot(d)
                );
                tangential = tangential.max(d.norm());
            }
            Flag::Interior => {
                if s.theta[i] == 0.0 {
                    normal_interior = normal_interior.max(d.norm());
                }
            }
        }
    }
    // The constraint must not be met by moving nothing: the second layer and the bulk shift.
    assert!(
        tangential > 1e-3 * DX,
        "second layer max shift {tangential}"
    );
    assert!(
        normal_interior > 1e-3 * DX,
        "bulk max shift {normal_interior}"
    );
    // The projected residual falls (the surface's truncation gradient is not counted; with
    // it, L∞ would stay at the surface's O(0.3)). Measured 0.171 → 0.136, held there by
    // particles at the 2 % Δ limit.
    let (first, last) = (history[0], *history.last().unwrap());
    eprintln!("L∞(P∇C) over the call: {history:?}");
    assert!(last < 0.85 * first, "L∞(P∇C): {history:?}");
}

/// The ACS of one shift on the perturbed square: with the free-surface constraint the total
/// volume changes less than with the plain paper form, and the mass is exact in both.
#[test]
fn acs_volume_is_not_created_across_the_surface() {
    let (pos, vol) = square(0.1, 3);
    let n = pos.len();
    let k = WendlandC6::<2>::new(2.0 * DX);
    let nl = neighbours(&open_box(), &pos, k.support());
    let (s, total, _) = one_call(0.1);
    let rho = vec![1.0; n];
    let vel = vec![Vector::<2>::ZERO; n];
    let run = |sf: Option<&shifting::Surface<2>>| {
        let mut p = Particles::new(pos.clone(), vec![vol; n], &rho, &vel);
        let (v0, m0): (f64, f64) = (p.vol.iter().sum(), p.mass.iter().sum());
        shifting::advection_correction_at(
            &nl,
            None,
            &k,
            &total,
            &rho,
            &vel,
            shifting::AcsVolume::Paper,
            sf,
            &mut p,
        );
        let (v, m): (f64, f64) = (p.vol.iter().sum(), p.mass.iter().sum());
        // Uniform density stays uniform where the band's volume flux is the mass flux's.
        let band_rho = (0..n)
            .filter(|&i| sf.is_some_and(|s| s.theta[i] == 1.0))
            .map(|i| (p.mass[i] / p.vol[i] - 1.0).abs())
            .fold(0.0, f64::max);
        ((v - v0) / v0, (m - m0) / m0, band_rho)
    };
    let (dv_on, dm_on, band) = run(Some(&s));
    let (dv_off, dm_off, _) = run(None);
    eprintln!(
        "ACS volume change: with the constraint {dv_on:e}, plain {dv_off:e}; band |ρ−1| {band:e}"
    );
    assert!(dm_on.abs() < 1e-14 && dm_off.abs() < 1e-14);
    assert!(band < 1e-12, "band density {band}");
    assert!(dv_on.abs() < dv_off.abs(), "{dv_on} vs {dv_off}");
}

/// The wall group that closes the tank of [`tank`]: a box around `[0, 1]²`, fluid inside.
const CLOSED: &str = "[[walls]]\nname = \"box\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [1.0, 1.0]\nfluid = \"inside\"\n";

/// A small tank case: walls `walls` (TOML), domain `[0, 1]²` not periodic, `extra` keys.
fn tank(walls: &str, extra: &[&str]) -> Result<Case, alesph::config::Error> {
    let text = format!(
        "case = \"tank\"\ndimension = 2\ndx = 0.1\nt_end = 1.0\n[domain]\nlo = [0.0, 0.0]\nhi = [1.0, 1.0]\nperiodic = [false, false]\n{walls}"
    );
    let sets: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
    Case::parse(&text, "tank.toml", &sets)
}

#[test]
fn volume_closure_is_refused_with_a_free_surface() {
    let obstacle = "[[walls]]\nname = \"block\"\nshape = \"box\"\nlo = [0.4, 0.4]\nhi = [0.6, 0.6]\nfluid = \"outside\"\n";
    let closure = "scheme.volume_closure=true";
    // Closed: allowed, and no free surface.
    let c = tank(CLOSED, &[closure]).unwrap();
    assert!(!c.has_free_surface());
    // Open (the domain's sides are free): refused, naming the key.
    let e = tank(obstacle, &[closure]).unwrap_err();
    assert_eq!(e.problem.key(), Some("scheme.volume_closure"), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("free surface") && msg.contains("tank.toml"),
        "{msg}"
    );
    // Declared on a closed case: refused too; declared off on the open one: the user's call.
    let e = tank(CLOSED, &[closure, "shifting.free_surface=on"]).unwrap_err();
    assert_eq!(e.problem.key(), Some("scheme.volume_closure"), "{e}");
    let c = tank(obstacle, &[closure, "shifting.free_surface=off"]).unwrap();
    assert!(!c.has_free_surface());
    // The open tank's shifting carries the treatment.
    let c = tank(obstacle, &["shifting.method=lniips"]).unwrap();
    assert!(c.shifting_params().unwrap().free_surface.is_some());
    assert_eq!(c.shifting.free_surface, FreeSurfaceMode::Auto);
}

/// `shifting.keep_best` (the least-residual iterate of an unconverged solve) is off by
/// default, reaches the solver when set, stays out of the serialised case when off (so the
/// fingerprints of older cases hold), and a value that is not a boolean names the key.
#[test]
fn keep_best_is_opt_in() {
    let on = ["shifting.method=lniips", "shifting.keep_best=true"];
    let c = tank(CLOSED, &on[..1]).unwrap();
    assert!(!c.shifting_params().unwrap().solver.keep_best);
    assert!(!serde_json::to_string(&c).unwrap().contains("keep_best"));
    let c = tank(CLOSED, &on).unwrap();
    assert!(c.shifting_params().unwrap().solver.keep_best);
    let e = tank(CLOSED, &["shifting.keep_best=often"]).unwrap_err();
    assert!(e.to_string().contains("keep_best"), "{e}");
}

/// The block-Jacobi preconditioner inverts the stored matrix's blocks: with the matrix-free
/// product it is refused, naming both keys; with the stored one it reaches the shifting.
#[test]
fn block_jacobi_needs_the_stored_product() {
    let bj = "shifting.preconditioner=block_jacobi";
    let e = tank(
        CLOSED,
        &["shifting.method=lniips", bj, "shifting.product=matrix_free"],
    )
    .unwrap_err();
    assert_eq!(e.problem.key(), Some("shifting.preconditioner"), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("shifting.product") && msg.contains("tank.toml"),
        "{msg}"
    );
    let c = tank(CLOSED, &["shifting.method=lniips", bj]).unwrap();
    assert_eq!(
        c.shifting_params().unwrap().preconditioner,
        alesph::linalg::Preconditioner::BlockJacobi
    );
    let c = tank(CLOSED, &["shifting.method=lniips"]).unwrap();
    assert_eq!(
        c.shifting_params().unwrap().preconditioner,
        alesph::linalg::Preconditioner::None
    );
}

/// Every case file of `cases/` except the jets is closed or periodic: "auto" leaves them
/// without detection (their series are unchanged bit for bit); a jet's open box has a free
/// surface.
#[test]
fn shipped_cases_have_no_free_surface() {
    let dir = repo().join("cases");
    let mut seen = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            let c = Case::load(&p, &[]).unwrap();
            if c.case == alesph::config::CaseKind::Jet {
                assert!(c.has_free_surface(), "{}", p.display());
                continue;
            }
            assert!(!c.has_free_surface(), "{}", p.display());
            assert!(c.shifting_params().is_none_or(|s| s.free_surface.is_none()));
            seen += 1;
        }
    }
    assert!(seen >= 5);
}
