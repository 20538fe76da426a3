//! 3D Arnold–Beltrami–Childress (ABC) flow with `A = B = C`: vorticity parallel to velocity,
//! so it is an exact steady solution of the Euler equations with `p = p̄ − ρ|v|²/2`, and of the
//! Navier–Stokes equations decaying as `exp(−ν k² t)` (Dombre et al., J. Fluid Mech. 167, 1986).
//! A smooth, fully three-dimensional periodic check of the 3D solver.

use super::setup::{base, initial_fields, Base};
use super::{Built, Case, SetupError};
use crate::config;
use crate::math::Vector;
use crate::metrics::{Metric, Metrics};
use crate::particles::Particles;
use crate::solver::Simulation;
use std::f64::consts::PI;

/// The ABC flow on a periodic cube of side `l`, each velocity component in `[−U, U]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Beltrami {
    /// Side of the cube.
    pub l: f64,
    /// Velocity scale (largest value of one component).
    pub u: f64,
    /// Reference density.
    pub rho0: f64,
    /// Kinematic viscosity.
    pub nu: f64,
}

impl Beltrami {
    fn k(&self) -> f64 {
        2.0 * PI / self.l
    }

    /// Velocity decay factor `exp(−ν k² t)`.
    pub fn decay(&self, t: f64) -> f64 {
        (-self.nu * self.k() * self.k() * t).exp()
    }

    /// Velocity and pressure (zero mean) at `x`, time `t`.
    pub fn solution(&self, x: Vector<3>, t: f64) -> (Vector<3>, f64) {
        let a = self.u / std::f64::consts::SQRT_2 * self.decay(t);
        let k = self.k();
        let (sx, cx) = (k * x.0[0]).sin_cos();
        let (sy, cy) = (k * x.0[1]).sin_cos();
        let (sz, cz) = (k * x.0[2]).sin_cos();
        let v = Vector([a * (sz + cy), a * (sx + cz), a * (sy + cx)]);
        let p = self.rho0 * (1.5 * a * a - 0.5 * v.norm2());
        (v, p)
    }

    /// Largest analytic velocity component (normalises L2(u)).
    pub fn u_max(&self, t: f64) -> f64 {
        self.u * self.decay(t)
    }

    /// Kinetic energy ratio `E(t)/E(0)`.
    pub fn energy_ratio(&self, t: f64) -> f64 {
        self.decay(t).powi(2)
    }
}

/// The ABC-flow case: the solution at `t = 0` on the periodic lattice. Metrics: L2 of the
/// x-velocity and of the pressure (normalised by `U F` and the largest analytic |p|,
/// `1.5 ρ0 A² F²`), volume error, kinetic energy against its decay.
pub struct BeltramiCase {
    b: Beltrami,
    ke0: f64,
}

impl BeltramiCase {
    /// The case of a case file.
    pub fn build(spec: &config::Case, file: &str) -> Result<Built<3>, SetupError> {
        let Base {
            domain,
            pos,
            vol,
            params,
        } = base::<3>(spec, file)?;
        let b = Beltrami {
            l: spec.l_ref(),
            u: spec.fluid.u_ref,
            rho0: spec.fluid.rho0,
            nu: spec.nu(),
        };
        let (rho, vel) = initial_fields(&pos, &params.eos, |x| b.solution(x - domain.lo, 0.0));
        let parts = Particles::new(pos, vec![vol; rho.len()], &rho, &vel);
        let sim = Simulation::new(domain, parts, params);
        let ke0 = sim.diagnostics().kinetic_energy;
        Ok((sim, Box::new(BeltramiCase { b, ke0 })))
    }
}

impl Case<3> for BeltramiCase {
    fn metrics(&self, sim: &Simulation<3>) -> Metrics {
        let (_, vel, p) = sim.primitives();
        let lo = sim.domain.lo;
        let (mut eu, mut ep) = (0.0, 0.0);
        for (i, x) in sim.particles.pos.iter().enumerate() {
            let (va, pa) = self.b.solution(*x - lo, sim.t);
            eu += (vel[i].0[0] - va.0[0]).powi(2);
            ep += (p[i] - pa).powi(2);
        }
        let n = vel.len() as f64;
        let f = self.b.decay(sim.t);
        let p_max = 1.5 * self.b.rho0 * 0.5 * self.b.u * self.b.u * f * f;
        let d = sim.diagnostics();
        vec![
            (Metric::L2U, (eu / n).sqrt() / self.b.u_max(sim.t)),
            (Metric::L2P, (ep / n).sqrt() / p_max),
            (
                Metric::VolumeErrorPct,
                (d.volume / sim.domain.measure() - 1.0).abs() * 100.0,
            ),
            (Metric::KineticEnergyRatio, d.kinetic_energy / self.ke0),
            (Metric::KineticEnergyRatioExact, self.b.energy_ratio(sim.t)),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vorticity_is_parallel_to_velocity() {
        let b = Beltrami {
            l: 1.0,
            u: 1.0,
            rho0: 1.0,
            nu: 0.0,
        };
        let d = 1e-5;
        let x = Vector([0.21, 0.63, 0.37]);
        let g = |a: usize, c: usize| {
            let e = Vector::<3>::unit(a) * d;
            (b.solution(x + e, 0.0).0 .0[c] - b.solution(x - e, 0.0).0 .0[c]) / (2.0 * d)
        };
        let w = Vector([g(1, 2) - g(2, 1), g(2, 0) - g(0, 2), g(0, 1) - g(1, 0)]);
        let v = b.solution(x, 0.0).0;
        let lambda = 2.0 * PI;
        assert!((w - v * lambda).norm() < 1e-6 * v.norm() * lambda);
    }
}
