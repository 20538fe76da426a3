//! Structure-of-arrays particle store.
//!
//! The integrated (conserved) variables are position, volume `ω`, mass `m = ωρ` and
//! momentum `mv`; density, velocity and pressure are derived from them at every stage.

use crate::checkpoint::{Checkpointable, SectionReader, SectionWriter};
use crate::math::Vector;

/// Fluid particles, one entry per particle in every array.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Particles<const D: usize> {
    /// Positions.
    pub pos: Vec<Vector<D>>,
    /// Volumes `ω`.
    pub vol: Vec<f64>,
    /// Masses `m = ωρ`.
    pub mass: Vec<f64>,
    /// Momenta `m v`.
    pub mom: Vec<Vector<D>>,
    /// Persistent identifiers (the arrays are reordered for memory locality).
    pub id: Vec<u32>,
}

impl<const D: usize> Particles<D> {
    /// Particles at `pos` with volume, density and velocity; ids in input order.
    pub fn new(pos: Vec<Vector<D>>, vol: Vec<f64>, rho: &[f64], vel: &[Vector<D>]) -> Self {
        let n = pos.len();
        assert!(vol.len() == n && rho.len() == n && vel.len() == n);
        let mass: Vec<f64> = vol.iter().zip(rho).map(|(w, r)| w * r).collect();
        let mom = mass.iter().zip(vel).map(|(m, v)| *v * *m).collect();
        Self {
            pos,
            vol,
            mass,
            mom,
            id: (0..n as u32).collect(),
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True when there is no particle.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Density of particle `i`.
    #[inline(always)]
    pub fn rho(&self, i: usize) -> f64 {
        self.mass[i] / self.vol[i]
    }

    /// Velocity of particle `i`.
    #[inline(always)]
    pub fn vel(&self, i: usize) -> Vector<D> {
        self.mom[i] * (1.0 / self.mass[i])
    }

    /// Reorders every array: entry `k` becomes the old entry `order[k]`.
    pub fn permute(&mut self, order: &[u32]) {
        fn apply<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
            *v = order.iter().map(|&k| v[k as usize]).collect();
        }
        apply(&mut self.pos, order);
        apply(&mut self.vol, order);
        apply(&mut self.mass, order);
        apply(&mut self.mom, order);
        apply(&mut self.id, order);
    }
}

/// Every array in storage order: the order decides the summation order of the next steps.
impl<const D: usize> Checkpointable for Particles<D> {
    const TAG: [u8; 4] = *b"PART";

    fn save(&self, s: &mut SectionWriter) {
        s.vectors(&self.pos);
        s.f64s(&self.vol);
        s.f64s(&self.mass);
        s.vectors(&self.mom);
        s.u32s(&self.id);
    }

    fn load(&mut self, r: &mut SectionReader) -> Result<(), String> {
        let p = Self {
            pos: r.vectors()?,
            vol: r.f64s()?,
            mass: r.f64s()?,
            mom: r.vectors()?,
            id: r.u32s()?,
        };
        let n = p.pos.len();
        if [p.vol.len(), p.mass.len(), p.mom.len(), p.id.len()] != [n; 4] {
            return Err(format!(
                "array lengths differ: {n} positions, {} volumes, {} masses, {} momenta, {} ids",
                p.vol.len(),
                p.mass.len(),
                p.mom.len(),
                p.id.len()
            ));
        }
        *self = p;
        Ok(())
    }
}
