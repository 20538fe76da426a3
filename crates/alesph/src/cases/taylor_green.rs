//! 2D Taylor–Green vortex (paper §7.1) with the weakly compressible solution of
//! Antuono et al., paper Eq. (21)–(23), `ε = Ma² = (U/c0)²`, on a periodic square of side L.
//! Lengths, velocities and pressures are scaled by `L`, `U` and `ρ0 U²`; `ν̂ = 1/Re`.

use super::setup::{base, initial_fields, Base};
use super::{mls_quadratic, Built, Case, SetupError};
use crate::config;
use crate::kernel::WendlandC6;
use crate::math::Vector;
use crate::metrics::{Metric, Metrics};
use crate::particles::Particles;
use crate::solver::Simulation;
use std::f64::consts::PI;

/// The Taylor–Green vortex and its analytic solution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaylorGreen {
    /// Side of the periodic square.
    pub l: f64,
    /// Velocity scale.
    pub u: f64,
    /// Reference density.
    pub rho0: f64,
    /// Reference speed of sound (sets `ε = (U/c0)²`).
    pub c0: f64,
    /// Kinematic viscosity (0: inviscid).
    pub nu: f64,
}

impl TaylorGreen {
    fn nu_hat(&self) -> f64 {
        self.nu / (self.u * self.l)
    }

    /// Decay factor `F = exp(−8π² ν̂ t̂)`.
    pub fn decay(&self, t: f64) -> f64 {
        (-8.0 * PI * PI * self.nu_hat() * t * self.u / self.l).exp()
    }

    /// Velocity and pressure `u0 + ε u1`, `p0 + ε p1` at `x` and time `t` (Eq. 21–23).
    pub fn solution(&self, x: Vector<2>, t: f64) -> (Vector<2>, f64) {
        let eps = (self.u / self.c0).powi(2);
        let f = self.decay(t);
        let nu = self.nu_hat();
        let (xs, ys) = (x.0[0] / self.l, x.0[1] / self.l);
        let (s2x, c2x) = (2.0 * PI * xs).sin_cos();
        let (s2y, c2y) = (2.0 * PI * ys).sin_cos();
        let (s4x, c4x) = (4.0 * PI * xs).sin_cos();
        let (s4y, c4y) = (4.0 * PI * ys).sin_cos();
        let c8x = (8.0 * PI * xs).cos();
        let c8y = (8.0 * PI * ys).cos();
        let u0 = f * s2x * c2y;
        let v0 = -f * c2x * s2y;
        let p0 = 0.25 * f * f * (c4x + c4y);
        let f2 = f * f;
        let f3 = f2 * f;
        let u1 = nu * PI * f2 * s4x - f3 / 16.0 * s2x * c2y * (c4x - 5.0 * c4y + 5.0);
        let v1 = nu * PI * f2 * s4y + f3 / 16.0 * c2x * s2y * (-5.0 * c4x + c4y + 5.0);
        let p1 = f2 * f2 / 64.0
            * (-5.0 * c4x - 5.0 * c4y + c8x + c8y + 12.0 * c4x * c4y - c8x * c4y - c4x * c8y);
        let vel = Vector([u0 + eps * u1, v0 + eps * v1]) * self.u;
        let p = (p0 + eps * p1) * self.rho0 * self.u * self.u;
        (vel, p)
    }

    /// Largest analytic x-velocity `U F` (normalises L2(u)).
    pub fn u_max(&self, t: f64) -> f64 {
        self.u * self.decay(t)
    }

    /// Largest analytic pressure `ρ0 U² F²/2` (normalises L2(p)).
    pub fn p_max(&self, t: f64) -> f64 {
        0.5 * self.rho0 * self.u * self.u * self.decay(t).powi(2)
    }

    /// Kinetic energy ratio `E(t)/E(0) = F²` of the incompressible solution.
    pub fn energy_ratio(&self, t: f64) -> f64 {
        self.decay(t).powi(2)
    }
}

/// The Taylor–Green case (paper §7.1): the O(ε) solution at `t = 0` on the periodic
/// lattice. Metrics: L2 norms of u and p normalised by the analytic maxima, the mid-point
/// pressure error Eq. (24) with p(L/2, L/2) from a quadratic MLS fit of the particle
/// pressures, the volume error Eq. (25), and the kinetic energy against its decay.
pub struct TaylorGreenCase {
    tg: TaylorGreen,
    ke0: f64,
}

impl TaylorGreenCase {
    /// The case of a case file.
    pub fn build(spec: &config::Case, file: &str) -> Result<Built<2>, SetupError> {
        let Base {
            domain,
            pos,
            vol,
            params,
        } = base::<2>(spec, file)?;
        let tg = TaylorGreen {
            l: spec.l_ref(),
            u: spec.fluid.u_ref,
            rho0: spec.fluid.rho0,
            c0: spec.c0(),
            nu: spec.nu(),
        };
        let (rho, vel) = initial_fields(&pos, &params.eos, |x| tg.solution(x - domain.lo, 0.0));
        let parts = Particles::new(pos, vec![vol; rho.len()], &rho, &vel);
        let sim = Simulation::new(domain, parts, params);
        let ke0 = sim.diagnostics().kinetic_energy;
        Ok((sim, Box::new(TaylorGreenCase { tg, ke0 })))
    }
}

impl Case<2> for TaylorGreenCase {
    fn metrics(&self, sim: &Simulation<2>) -> Metrics {
        let (_, vel, p) = sim.primitives();
        let lo = sim.domain.lo;
        let (mut eu, mut ep, mut em) = (0.0, 0.0, 0.0);
        for (i, x) in sim.particles.pos.iter().enumerate() {
            let (va, pa) = self.tg.solution(*x - lo, sim.t);
            eu += (vel[i].0[0] - va.0[0]).powi(2);
            ep += (p[i] - pa).powi(2);
            em += p[i] - pa;
        }
        let n = vel.len() as f64;
        let l2_u = (eu / n).sqrt() / self.tg.u_max(sim.t);
        let l2_p = (ep / n).sqrt() / self.tg.p_max(sim.t);
        // The mean pressure error, mostly the volume drift seen through the stiff EOS.
        let p_mean_error = em / n / self.tg.p_max(sim.t);
        let mid = Vector([0.5 * self.tg.l, 0.5 * self.tg.l]);
        let k = WendlandC6::<2>::new(sim.params.h);
        let p_mid =
            mls_quadratic(&sim.domain, &k, &sim.particles.pos, &p, lo + mid).unwrap_or(f64::NAN);
        let p_an = self.tg.solution(mid, sim.t).1;
        let d = sim.diagnostics();
        vec![
            (Metric::L2U, l2_u),
            (Metric::L2P, l2_p),
            (Metric::PMeanError, p_mean_error),
            (Metric::PMid, p_mid),
            (Metric::PMidErrorPct, ((p_mid - p_an) / p_an).abs() * 100.0),
            (
                Metric::VolumeErrorPct,
                (d.volume / sim.domain.measure() - 1.0).abs() * 100.0,
            ),
            (Metric::KineticEnergyRatio, d.kinetic_energy / self.ke0),
            (Metric::KineticEnergyRatioExact, self.tg.energy_ratio(sim.t)),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The printed O(ε) solution satisfies the O(ε) inviscid equations
    /// (METHOD.md §5): check the momentum balance of the leading order by finite differences.
    #[test]
    fn leading_order_is_an_euler_solution() {
        let tg = TaylorGreen {
            l: 1.0,
            u: 1.0,
            rho0: 1.0,
            c0: 1e6,
            nu: 0.0,
        };
        let d = 1e-5;
        for &(x, y) in &[(0.13, 0.71), (0.4, 0.2), (0.77, 0.55)] {
            let at = |x: f64, y: f64| tg.solution(Vector([x, y]), 0.0);
            let (v, _) = at(x, y);
            let (vx1, px1) = at(x + d, y);
            let (vx0, px0) = at(x - d, y);
            let (vy1, py1) = at(x, y + d);
            let (vy0, py0) = at(x, y - d);
            // Steady inviscid: (v·∇)v = −∇p.
            for c in 0..2 {
                let adv = v.0[0] * (vx1.0[c] - vx0.0[c]) / (2.0 * d)
                    + v.0[1] * (vy1.0[c] - vy0.0[c]) / (2.0 * d);
                let gp = if c == 0 {
                    (px1 - px0) / (2.0 * d)
                } else {
                    (py1 - py0) / (2.0 * d)
                };
                assert!((adv + gp).abs() < 1e-6, "component {c}: {adv} vs {gp}");
            }
            let div = (vx1.0[0] - vx0.0[0] + vy1.0[1] - vy0.0[1]) / (2.0 * d);
            assert!(div.abs() < 1e-6);
        }
    }
}
