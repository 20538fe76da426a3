//! Uniform flow: constant velocity and pressure (free-stream preservation).

use super::setup::{base, Base};
use super::{Built, Case, SetupError};
use crate::config;
use crate::eos::Tait;
use crate::math::Vector;
use crate::metrics::{Metric, Metrics};
use crate::particles::Particles;
use crate::solver::Simulation;

/// A uniform state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Uniform<const D: usize> {
    /// Velocity.
    pub velocity: Vector<D>,
    /// Pressure.
    pub pressure: f64,
}

impl<const D: usize> Uniform<D> {
    /// Density and velocity at every position.
    pub fn initial(&self, eos: &Tait, n: usize) -> (Vec<f64>, Vec<Vector<D>>) {
        (vec![eos.density(self.pressure); n], vec![self.velocity; n])
    }
}

/// The free-stream case: the uniform state `initial.velocity`, `initial.pressure` on the
/// lattice of the box. Metrics: largest deviation of velocity and density from it, and the
/// volume error.
pub struct UniformCase<const D: usize> {
    state: Uniform<D>,
    rho: f64,
}

impl<const D: usize> UniformCase<D> {
    /// The case of a case file.
    pub fn build(spec: &config::Case, file: &str) -> Result<Built<D>, SetupError> {
        let Base {
            domain,
            pos,
            vol,
            params,
        } = base::<D>(spec, file)?;
        let mut v = Vector::ZERO;
        v.0.copy_from_slice(spec.initial.velocity.as_deref().unwrap_or(&[0.0; D]));
        let u = Uniform {
            velocity: v,
            pressure: spec.initial.pressure,
        };
        let (rho, vel) = u.initial(&params.eos, pos.len());
        let parts = Particles::new(pos, vec![vol; rho.len()], &rho, &vel);
        Ok((
            Simulation::new(domain, parts, params),
            Box::new(UniformCase {
                state: u,
                rho: rho.first().copied().unwrap_or(f64::NAN),
            }),
        ))
    }
}

impl<const D: usize> Case<D> for UniformCase<D> {
    fn metrics(&self, sim: &Simulation<D>) -> Metrics {
        let (rho, vel, _) = sim.primitives();
        let dv = vel
            .iter()
            .map(|v| (*v - self.state.velocity).norm())
            .fold(0.0, f64::max);
        let dr = rho.iter().map(|r| (r - self.rho).abs()).fold(0.0, f64::max);
        let d = sim.diagnostics();
        vec![
            (Metric::MaxVelocityDeviation, dv),
            (Metric::MaxDensityDeviation, dr),
            (
                Metric::VolumeErrorPct,
                (d.volume / sim.domain.measure() - 1.0).abs() * 100.0,
            ),
        ]
    }
}
