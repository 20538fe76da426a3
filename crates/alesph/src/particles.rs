//! Structure-of-arrays particle store.
//!
//! The integrated (conserved) variables are position, volume `ω`, mass `m = ωρ` and
//! momentum `mv`; density, velocity and pressure are derived from them at every stage.
//!
//! Every per-particle array is named once, in [`for_each_array!`]: reordering, removal,
//! appending, the checkpoint section and the memory count all go through it, so an array
//! added to the store is carried by each of them or the store does not compile.

use crate::checkpoint::{Checkpointable, SectionReader, SectionWriter};
use crate::math::Vector;

/// Runs `body` once per particle array, binding it to `v` (`mut v in store`: `&mut Vec<_>`,
/// `ref v in store`: `&Vec<_>`), or to a pair `(a, b)` of the same array in two stores (`a`
/// mutable, `b` shared). The list of arrays is the one in the last arm; it sets the storage
/// order of the checkpoint section too.
macro_rules! for_each_array {
    (@each [$($f:ident)*] mut $v:ident in $p:expr => $body:expr) => {
        $( { let $v = &mut $p.$f; $body; } )*
    };
    (@each [$($f:ident)*] ref $v:ident in $p:expr => $body:expr) => {
        $( { let $v = &$p.$f; $body; } )*
    };
    (@each [$($f:ident)*] ($a:ident, $b:ident) in ($p:expr, $q:expr) => $body:expr) => {
        $( { let $a = &mut $p.$f; let $b = &$q.$f; $body; } )*
    };
    ($($rest:tt)*) => {
        for_each_array!(@each [pos vol mass mom id] $($rest)*)
    };
}

/// Fluid particles, one entry per particle in every array.
///
/// The arrays are public for the solver's phases, which read and write them in place; their
/// lengths change only through [`Self::retain`] and [`Self::append`], which keep them equal.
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
    /// Persistent identifiers (the arrays are reordered for memory locality), unique over
    /// the whole run: [`Self::append`] issues ids from [`Self::next_id`], which only grows.
    pub id: Vec<u32>,
    /// The id the next appended particle gets: one past every id ever issued, so that an id
    /// freed by a removal is never given to another particle (outputs keyed on the id would
    /// otherwise join two particles' histories).
    next_id: u32,
}

/// Every id a `u32` can hold has been issued: the run created more than 2³² particles.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("particle ids exhausted: {next_id} issued, {wanted} more asked for (ids are u32)")]
pub struct IdsExhausted {
    /// Ids issued so far.
    pub next_id: u32,
    /// Particles that were to be appended.
    pub wanted: usize,
}

impl<const D: usize> Particles<D> {
    /// Particles at `pos` with volume, density and velocity; ids in input order.
    pub fn new(pos: Vec<Vector<D>>, vol: Vec<f64>, rho: &[f64], vel: &[Vector<D>]) -> Self {
        let n = pos.len();
        assert!(vol.len() == n && rho.len() == n && vel.len() == n);
        let mass: Vec<f64> = vol.iter().zip(rho).map(|(w, r)| w * r).collect();
        let mom = mass.iter().zip(vel).map(|(m, v)| *v * *m).collect();
        Self::from_conserved(pos, vol, mass, mom)
    }

    /// Particles given by their conserved variables; ids `0..n` in input order.
    pub fn from_conserved(
        pos: Vec<Vector<D>>,
        vol: Vec<f64>,
        mass: Vec<f64>,
        mom: Vec<Vector<D>>,
    ) -> Self {
        let n = pos.len();
        assert!(vol.len() == n && mass.len() == n && mom.len() == n);
        let next_id = u32::try_from(n).expect("more than 2³² particles");
        Self {
            pos,
            vol,
            mass,
            mom,
            id: (0..next_id).collect(),
            next_id,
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

    /// The id the next appended particle gets (one past every id issued so far).
    pub fn next_id(&self) -> u32 {
        self.next_id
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

    /// Total mass `Σ m_i` in storage order (the order [`crate::solver::Diagnostics`] sums in).
    pub fn total_mass(&self) -> f64 {
        self.mass.iter().sum()
    }

    /// Reorders every array: entry `k` becomes the old entry `order[k]`.
    pub fn permute(&mut self, order: &[u32]) {
        assert_eq!(order.len(), self.len(), "a permutation of every particle");
        fn apply<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
            *v = order.iter().map(|&k| v[k as usize]).collect();
        }
        for_each_array!(mut v in self => apply(v, order));
    }

    /// Keeps the particles with `keep[i]` and drops the others from every array, the kept
    /// ones in their storage order; returns how many were dropped. Ids are not reissued.
    pub fn retain(&mut self, keep: &[bool]) -> usize {
        assert_eq!(keep.len(), self.len(), "one flag per particle");
        let before = self.len();
        fn apply<T>(v: &mut Vec<T>, keep: &[bool]) {
            // `Vec::retain` visits the elements once, in order.
            let mut k = keep.iter();
            v.retain(|_| *k.next().expect("one flag per element"));
        }
        for_each_array!(mut v in self => apply(v, keep));
        before - self.len()
    }

    /// Appends `other`'s particles after the existing ones with fresh ids (`other.id` is
    /// ignored), and returns the ids they got. Nothing changes when the ids would run out.
    pub fn append(&mut self, other: &Particles<D>) -> Result<std::ops::Range<u32>, IdsExhausted> {
        let n = other.len();
        let err = IdsExhausted {
            next_id: self.next_id,
            wanted: n,
        };
        let end = u32::try_from(n)
            .ok()
            .and_then(|k| self.next_id.checked_add(k))
            .ok_or(err)?;
        let start = self.len();
        for_each_array!((a, b) in (self, other) => a.extend_from_slice(b));
        let ids = self.next_id..end;
        for (slot, id) in self.id[start..].iter_mut().zip(ids.clone()) {
            *slot = id;
        }
        self.next_id = end;
        Ok(ids)
    }

    /// Raises the next id to `next` where it is lower (a gather of every rank's particles
    /// keeps the ids the run issued, removed ones included).
    pub fn raise_next_id(&mut self, next: u32) {
        self.next_id = self.next_id.max(next);
    }

    /// Appends particles that another rank of a distributed run held, keeping their ids
    /// (ids are issued over the whole run before it is split, so they stay unique).
    pub fn adopt(&mut self, other: &Particles<D>) {
        for_each_array!((a, b) in (self, other) => a.extend_from_slice(b));
        self.next_id = self.next_id.max(other.next_id);
    }

    /// Heap bytes held by the arrays (capacities).
    pub fn memory_bytes(&self) -> usize {
        fn bytes<T>(v: &Vec<T>) -> usize {
            v.capacity() * std::mem::size_of::<T>()
        }
        let mut total = 0;
        for_each_array!(ref v in self => total += bytes(v));
        total
    }
}

/// Every array in storage order (the order decides the summation order of the next steps),
/// then, from format version 2, the next id.
impl<const D: usize> Checkpointable for Particles<D> {
    const TAG: [u8; 4] = *b"PART";

    fn save(&self, s: &mut SectionWriter) {
        for_each_array!(ref v in self => s.column(v));
        s.u32(self.next_id);
    }

    fn load(&mut self, r: &mut SectionReader) -> Result<(), String> {
        let mut p = Self::default();
        for_each_array!(mut v in p => *v = r.column()?);
        let n = p.len();
        let mut lens = Vec::new();
        for_each_array!(ref v in p => lens.push(v.len()));
        if lens.iter().any(|&l| l != n) {
            return Err(format!(
                "array lengths differ: {lens:?} (positions, volumes, masses, momenta, ids)"
            ));
        }
        let max_id = p.id.iter().max().copied();
        p.next_id = if r.version() >= 2 {
            r.u32()?
        } else {
            // Version 1 runs had a fixed population with ids 0..n.
            max_id.map_or(0, |m| m.saturating_add(1))
        };
        if let Some(m) = max_id.filter(|&m| m >= p.next_id) {
            return Err(format!("id {m} is not below the next id {}", p.next_id));
        }
        let mut sorted = p.id.clone();
        sorted.sort_unstable();
        if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
            return Err(format!("id {} appears twice", w[0]));
        }
        *self = p;
        Ok(())
    }
}
