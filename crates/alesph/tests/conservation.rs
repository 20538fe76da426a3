//! Global conservation and thread-count determinism of the flow solver.
//!
//! The fluid–fluid fluxes are pairwise antisymmetric (each pair's interface state is the same
//! seen from either particle, and the weight `ω_i ω_j ∇W_ij` is odd), and SSP-RK3 combines
//! stages linearly, so on a periodic box total mass and momentum change only by rounding.
//! Runs: the inviscid 2D Taylor–Green vortex (dx = 0.05, 200 steps) with the paper's scheme,
//! alesph's default and the default with the renormalised volume rate, and the inviscid 3D
//! Beltrami (ABC) flow (dx = 1/14, see [`DX_3D`], 30 steps) with the paper's scheme and the
//! default, all with Verlet lists (skin 0.1) and the reordering at their rebuilds.
//!
//! Tolerances: 1e-12 relative to the total mass, and to `Σ m|v|` for the momentum (the total
//! momentum is zero to start with, so only an absolute scale is meaningful). Rounding of one
//! step is about `ε · Σ |flux| · Δt` ≈ 1e-16 of these scales per particle sum; a few hundred
//! steps stay orders of magnitude below 1e-12 (measured: mass ≤ 1.1e-14, momentum
//! ≤ 7e-16), while a flux that is not antisymmetric (a wrong weight on one side of a pair,
//! say) changes them by O(Δt · |flux|), ≈ 1e-3 per step for an O(1) asymmetry (an asymmetry
//! of 1e-6 in the pressure term alone already fails).
//!
//! Determinism: the neighbour list, the gradients and the fluxes are gathers in a fixed order
//! and the sums are serial, so one and two threads must give bit-identical particles.

mod support;

use alesph::cases::Beltrami;
use alesph::parallel::with_threads;
use alesph::particles::Particles;
use alesph::solver::{Scheme, Simulation, VolumeRate};
use support::{advance, periodic_flow, taylor_green};

/// 3D spacing: the Verlet radius `(1 + SKIN)·4dx` must fit 3 times in the periodic unit
/// cube, so 1/12 (exactly 3 supports) is refused with `PeriodicAxisTooShort`; 1/14 is the
/// coarsest lattice allowed.
const DX_3D: f64 = 1.0 / 14.0;

/// Inviscid ABC flow on the periodic unit cube (c0 = 10, U = 1).
fn beltrami(dx: f64, scheme: Scheme) -> Simulation<3> {
    let b = Beltrami {
        l: 1.0,
        u: 1.0,
        rho0: 1.0,
        nu: 0.0,
    };
    periodic_flow(dx, scheme, |x| b.solution(x, 0.0))
}

/// Advances `steps` steps and checks mass and momentum after every step.
fn check_conservation<const D: usize>(mut sim: Simulation<D>, steps: usize, what: &str) {
    let d0 = sim.diagnostics();
    let pos0 = sim.particles.pos.clone();
    assert!(d0.momentum_scale > 0.0);
    let (mut worst_mass, mut worst_mom) = (0.0f64, 0.0f64);
    for _ in 0..steps {
        let dt = sim.time_step();
        sim.advance(dt).expect("stable step");
        let d = sim.diagnostics();
        let e_mass = (d.mass - d0.mass).abs() / d0.mass;
        let e_mom = (d.momentum - d0.momentum).max_abs() / d0.momentum_scale;
        worst_mass = worst_mass.max(e_mass);
        worst_mom = worst_mom.max(e_mom);
        assert!(
            e_mass < 1e-12,
            "{what}: step {}: mass error {e_mass:.3e}",
            sim.step
        );
        assert!(
            e_mom < 1e-12,
            "{what}: step {}: momentum error {e_mom:.3e}",
            sim.step
        );
    }
    // The particles must really have moved (by far more than rounding), otherwise
    // conservation would be trivial. Ids index the initial arrays (the store is reordered).
    let d = sim.diagnostics();
    let p = &sim.particles;
    let moved = (0..p.len())
        .map(|i| {
            sim.domain
                .min_image(p.pos[i] - pos0[p.id[i] as usize])
                .norm()
        })
        .fold(0.0f64, f64::max);
    assert!(
        moved > 0.1 * sim.params.h,
        "{what}: largest displacement {moved:.3e}"
    );
    eprintln!(
        "{what}: {} steps to t = {:.4}: worst mass error {worst_mass:.2e}, momentum error \
         {worst_mom:.2e}, KE ratio {:.6}",
        sim.step,
        sim.t,
        d.kinetic_energy / d0.kinetic_energy
    );
}

#[test]
fn taylor_green_2d_conserves_mass_and_momentum_paper_scheme() {
    check_conservation(taylor_green(0.05, Scheme::paper()), 200, "TG 2D paper");
}

#[test]
fn taylor_green_2d_conserves_mass_and_momentum_default_scheme() {
    check_conservation(taylor_green(0.05, Scheme::default()), 200, "TG 2D default");
}

#[test]
fn taylor_green_2d_conserves_mass_and_momentum_renormalised_volume_rate() {
    let scheme = Scheme {
        volume: VolumeRate::Renormalised,
        ..Scheme::default()
    };
    check_conservation(taylor_green(0.05, scheme), 200, "TG 2D renormalised volume");
}

#[test]
fn beltrami_3d_conserves_mass_and_momentum() {
    check_conservation(beltrami(DX_3D, Scheme::default()), 30, "ABC 3D default");
    check_conservation(beltrami(DX_3D, Scheme::paper()), 30, "ABC 3D paper");
}

fn bits<const D: usize>(p: &Particles<D>) -> Vec<u64> {
    let mut b = Vec::new();
    for i in 0..p.len() {
        b.extend(p.pos[i].0.iter().map(|x| x.to_bits()));
        b.extend(p.mom[i].0.iter().map(|x| x.to_bits()));
        b.push(p.vol[i].to_bits());
        b.push(p.mass[i].to_bits());
        b.push(p.id[i] as u64);
    }
    b
}

#[test]
fn one_and_two_threads_give_identical_particles() {
    let tg = |threads| {
        with_threads(threads, || {
            let mut sim = taylor_green(0.05, Scheme::default());
            advance(&mut sim, 20);
            sim.particles
        })
    };
    let (a, b) = (tg(1), tg(2));
    assert_eq!(a, b);
    assert_eq!(bits(&a), bits(&b));

    let abc = |threads| {
        with_threads(threads, || {
            let mut sim = beltrami(DX_3D, Scheme::paper());
            advance(&mut sim, 12);
            sim.particles
        })
    };
    let (a, b) = (abc(1), abc(2));
    assert_eq!(a, b);
    assert_eq!(bits(&a), bits(&b));
}

/// `Simulation::drop_candidates` (how `validate scaling` times a rebinning): the next step
/// start reorders and rebins once, counted in `timings.rebinnings`, the step after does not,
/// and the state is the undisturbed run's to rounding (the new order sums the neighbour
/// loops in another order), matched by id.
#[test]
fn dropped_candidates_rebin_once_and_change_only_the_order() {
    let mut a = taylor_green(0.05, Scheme::default());
    let mut b = taylor_green(0.05, Scheme::default());
    advance(&mut a, 3);
    advance(&mut b, 3);
    let before = b.timings.rebinnings;
    b.drop_candidates();
    advance(&mut a, 1);
    advance(&mut b, 1);
    assert_eq!(b.timings.rebinnings, before + 1);
    advance(&mut a, 1);
    advance(&mut b, 1);
    assert_eq!(b.timings.rebinnings, before + 1);
    let by_id = |s: &Simulation<2>| {
        let p = &s.particles;
        let mut v: Vec<_> = (0..p.len())
            .map(|i| (p.id[i], p.pos[i], p.mass[i]))
            .collect();
        v.sort_by_key(|t| t.0);
        v
    };
    let (pa, pb) = (by_id(&a), by_id(&b));
    assert_eq!(pa.len(), pb.len());
    for ((ia, xa, ma), (ib, xb, mb)) in pa.into_iter().zip(pb) {
        assert_eq!(ia, ib);
        assert!((xa - xb).max_abs() < 1e-13, "{ia}: {xa:?} against {xb:?}");
        assert!((ma - mb).abs() < 1e-13 * ma, "{ia}: {ma} against {mb}");
    }
}
