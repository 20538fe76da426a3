//! Uniform flow: constant velocity and pressure (free-stream preservation).

use crate::eos::Tait;
use crate::math::Vector;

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
