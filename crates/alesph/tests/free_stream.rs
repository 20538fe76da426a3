//! Free-stream preservation: a uniform flow on a periodic regular lattice stays uniform.
//!
//! The velocity is not aligned with the lattice, and the uniform pressure is far from zero
//! (p = 2 with ρ0 = 1, c0 = 10, so ρ ≈ 1.019), so that any inconsistency of the pressure
//! term (`Σ_j 2 p^E ∇W_ij ω_j` must vanish for uniform `p` on a symmetric lattice), of the
//! Riemann solver with equal states, of the MUSCL reconstruction of a constant, of the
//! volume equation or of the transport of positions shows up as a deviation. Particles are
//! transported across the periodic faces and reordered on the way (Verlet rebuilds).
//!
//! Tolerances: every deviation from the uniform state — velocity relative to |v|, density
//! relative to ρ, volume relative to dx^D, position relative to dx (against the exact
//! translation `x0 + v t`) — must stay below 1e-10 over 50 steps. A consistent scheme
//! leaves only rounding (measured: ≤ 2e-14 for velocity and position, ≤ 7e-15 for volume,
//! ≤ 1.3e-15 for density), whereas an O(1) inconsistency of the pressure sum changes the
//! velocity by `Δt · p/(ρ h)` ≈ 4e-2 per step, and a relative error of 1e-6 in the
//! position update already fails.

mod support;

use alesph::cases::{lattice, Uniform};
use alesph::domain::Domain;
use alesph::math::Vector;
use alesph::particles::Particles;
use alesph::solver::{Scheme, Simulation, VolumeRate};
use support::{flow_params, tait};

const STEPS: usize = 50;
const TOL: f64 = 1e-10;

/// Largest relative deviations from the uniform state.
#[derive(Debug, Default)]
struct Deviation {
    vel: f64,
    rho: f64,
    vol: f64,
    pos: f64,
}

fn deviation<const D: usize>(
    sim: &Simulation<D>,
    state: &Uniform<D>,
    rho0: f64,
    vol0: f64,
    dx: f64,
    pos0: &[Vector<D>],
) -> Deviation {
    let p = &sim.particles;
    let speed = state.velocity.norm();
    let mut d = Deviation::default();
    for i in 0..p.len() {
        d.vel = d.vel.max((p.vel(i) - state.velocity).norm() / speed);
        d.rho = d.rho.max((p.rho(i) - rho0).abs() / rho0);
        d.vol = d.vol.max((p.vol[i] - vol0).abs() / vol0);
        let exact = pos0[p.id[i] as usize] + state.velocity * sim.t;
        d.pos = d
            .pos
            .max(sim.domain.min_image(p.pos[i] - exact).norm() / dx);
    }
    d
}

fn check_free_stream<const D: usize>(
    domain: Domain<D>,
    dx: f64,
    state: Uniform<D>,
    scheme: Scheme,
    what: &str,
) {
    let (pos, vol0) = lattice(&domain, dx).expect("lattice");
    let eos = tait();
    let (rho, vel) = state.initial(&eos, pos.len());
    let rho0 = rho[0];
    assert!(
        (rho0 - 1.0).abs() > 1e-2,
        "pressure too small to test anything"
    );
    let pos0 = pos.clone();
    let particles = Particles::new(pos, vec![vol0; rho.len()], &rho, &vel);
    let mut sim = Simulation::new(domain, particles, flow_params(eos, dx, scheme));
    let mut worst = Deviation::default();
    for _ in 0..STEPS {
        let dt = sim.time_step();
        sim.advance(dt).expect("stable step");
        let d = deviation(&sim, &state, rho0, vol0, dx, &pos0);
        worst.vel = worst.vel.max(d.vel);
        worst.rho = worst.rho.max(d.rho);
        worst.vol = worst.vol.max(d.vol);
        worst.pos = worst.pos.max(d.pos);
        assert!(
            d.vel < TOL && d.rho < TOL && d.vol < TOL && d.pos < TOL,
            "{what}: step {}: deviation {d:?}",
            sim.step
        );
    }
    // The particles must have crossed cells (and some a periodic face) for the test to
    // exercise transport and rebinning.
    let travelled = state.velocity.norm() * sim.t;
    assert!(
        travelled > 0.5 * dx,
        "{what}: travelled only {travelled:.3e}"
    );
    eprintln!(
        "{what}: {STEPS} steps, t = {:.4}, travelled {:.2} dx: worst {worst:?}",
        sim.t,
        travelled / dx
    );
}

fn schemes() -> [(Scheme, &'static str); 3] {
    [
        (Scheme::paper(), "paper"),
        (Scheme::default(), "default"),
        (
            Scheme {
                volume: VolumeRate::Renormalised,
                ..Scheme::default()
            },
            "default, renormalised volume rate",
        ),
    ]
}

#[test]
fn uniform_flow_stays_uniform_2d() {
    // A rectangle off the origin, 20 × 16 particles.
    let domain = Domain {
        lo: Vector([-0.5, 0.25]),
        hi: Vector([0.5, 1.05]),
        periodic: [true, true],
    };
    let state = Uniform {
        velocity: Vector([0.7, -0.4]),
        pressure: 2.0,
    };
    for (scheme, name) in schemes() {
        check_free_stream(domain, 0.05, state, scheme, &format!("2D {name}"));
    }
}

#[test]
fn uniform_flow_stays_uniform_3d() {
    // The Verlet radius 1.1 · 4dx must fit 3 times per periodic axis: 14³ particles is the
    // smallest lattice on the unit cube (12³ is refused with PeriodicAxisTooShort).
    let domain = Domain {
        lo: Vector::ZERO,
        hi: Vector::splat(1.0),
        periodic: [true; 3],
    };
    let state = Uniform {
        velocity: Vector([0.5, -0.3, 0.2]),
        pressure: 2.0,
    };
    let [paper, default, _] = schemes();
    for (scheme, name) in [paper, default] {
        check_free_stream(domain, 1.0 / 14.0, state, scheme, &format!("3D {name}"));
    }
}
