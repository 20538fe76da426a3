//! The computational box and its periodicity.

use crate::math::Vector;

/// An axis-aligned box `[lo, hi)`; periodic axes wrap positions and use minimum images.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Domain<const D: usize> {
    /// Lower corner.
    pub lo: Vector<D>,
    /// Upper corner.
    pub hi: Vector<D>,
    /// Periodicity per axis.
    pub periodic: [bool; D],
}

impl<const D: usize> Domain<D> {
    /// Edge lengths.
    pub fn lengths(&self) -> Vector<D> {
        self.hi - self.lo
    }

    /// Volume (area in 2D) of the box.
    pub fn measure(&self) -> f64 {
        self.lengths().0.iter().product()
    }

    /// The minimum image of a separation `dr` on periodic axes.
    #[inline(always)]
    pub fn min_image(&self, mut dr: Vector<D>) -> Vector<D> {
        for a in 0..D {
            if self.periodic[a] {
                let l = self.hi.0[a] - self.lo.0[a];
                if dr.0[a] > 0.5 * l {
                    dr.0[a] -= l;
                } else if dr.0[a] < -0.5 * l {
                    dr.0[a] += l;
                }
            }
        }
        dr
    }

    /// Brings a position back into `[lo, hi)` along periodic axes.
    #[inline(always)]
    pub fn wrap(&self, mut x: Vector<D>) -> Vector<D> {
        for a in 0..D {
            if self.periodic[a] {
                let l = self.hi.0[a] - self.lo.0[a];
                let mut y = x.0[a];
                if y < self.lo.0[a] || y >= self.hi.0[a] {
                    y = self.lo.0[a] + (y - self.lo.0[a]).rem_euclid(l);
                    if y >= self.hi.0[a] {
                        y = self.lo.0[a];
                    }
                }
                x.0[a] = y;
            }
        }
        x
    }
}
