//! Shifting at a free surface (issue 12 item 3; METHOD.md §3 and §7).
//!
//! Shifting moves particles against `∇C` (Fick's law). Where the kernel support is cut by a
//! free surface, `∇C` is dominated by the truncation — it points into the fluid with
//! `h|∇C| = O(0.1–1)` however regular the arrangement — so unconstrained shifting pushes the
//! outer layers outward, step after step, and the ACS books the growth of their cells as
//! volume: the drop swells (TrixiParticles reported runs failing this way; METHOD.md §7). The
//! treatment follows Lind, Xu, Stansby & Rogers 2012 (*Incompressible smoothed particle
//! hydrodynamics for free-surface flows: a generalised diffusion-based algorithm for stability
//! and validations for impulsive flows and propagating waves*, J. Comput. Phys. 231: no shift
//! normal to the surface near it, tangential shifting kept) with the detection of Marrone et
//! al. 2010 ([`crate::free_surface`]) and the ramp of the δ+-SPH shifting of Sun, Colagrossi,
//! Marrone & Zhang 2017 (*The δplus-SPH model: simple procedures for a further improvement of
//! the SPH scheme*, Comput. Methods Appl. Mech. Engrg. 315), which DualSPHysics' advanced
//! shifting also uses:
//!
//! - **Surface** particles are not shifted: they are never unknowns of the Newton system (held
//!   as if clamped), their `∇C` is left out of `L∞(∇C)` and of the flagging of the
//!   localisation, so that they neither stall the stopping test nor flag their neighbours.
//! - Every other particle within the kernel radius `R` (the support, `2h` for the Wendland
//!   kernels) of a surface particle loses part `θ` of the component of its shift along the
//!   surface normal: `δr ← P δr`, `P = I − θ n ⊗ n`, with `n` the kernel-weighted mean of the
//!   detection normals `−L⁻¹∇C/|L⁻¹∇C|` of the **surface neighbours**, `n ∝ Σ_s W_is n_s`
//!   (the particle's own normal is noise away from the surface; the nearest surface
//!   particle's alone was tried and fails at corners: there the truncation of `∇C` points along
//!   the diagonal, one face's normal removes half of it, and the other half drove the
//!   second-layer particles of a square's corners outward — `L∞(P∇C)` grew from 0.15 to 0.82
//!   in three unlimited Newton steps), and `d` the distance to the nearest surface particle:
//!   `θ = 1` for `d ≤ R/2` (= `h`, the whole second layer of the detection: shifted only
//!   tangentially), `θ = 2(1 − d/R)` for `R/2 < d < R`, `θ = 0` from `d ≥ R` on (no kernel
//!   support reaches the surface any more). The flags, normals and `θ` are decided once, on the
//!   arrangement before the shift (a call moves particles by at most the shift limit, 2 % Δ).
//! - **Consistency of the Newton iteration.** The constrained problem is `P∇C = 0` with steps
//!   in the range of `P`: the right-hand side, `L∞` and the flagging use the projected residual
//!   `P_i ∇C_i` (zero on surface particles), the matrix is unchanged, and each Newton step is
//!   projected, `δr_i = Δ P_i x_i`, before the shift limit is applied to the accumulated shift.
//!   A projected Newton step on the same residual: the normal part of the truncation gradient,
//!   which no admissible step can remove, neither drives the step nor counts as unconverged.
//!   (Removing the degrees of freedom instead would need a reduced basis per particle; with
//!   `0 < θ < 1` in the ramp there is no subspace to reduce to.)
//!
//! The ACS side is in `acs.rs` ([`super::advection_correction_at`]).

use crate::free_surface::{self, Detection, Flag};
use crate::kernel::Kernel;
use crate::math::Vector;
use crate::neighbors::{NeighborList, WallList};
use crate::walls::Walls;
use rayon::prelude::*;

/// The free-surface constraint of one arrangement: per particle its flag, the removed fraction
/// `θ` of the normal shift, the normal `n` and the distance `d` to the nearest surface particle.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Surface<const D: usize> {
    /// Flag of each particle (detection).
    pub flag: Vec<Flag>,
    /// Fraction of the normal component removed from the shift (1 on surface particles, where
    /// the whole shift is removed).
    pub theta: Vec<f64>,
    /// Outward normal used for the projection: the kernel-weighted mean of the surface
    /// neighbours' normals, normalised (zero when no surface particle is within the kernel
    /// radius or their normals cancel).
    pub normal: Vec<Vector<D>>,
    /// Distance to the nearest surface particle (0 on surface particles, `∞` when none is
    /// within the kernel radius).
    pub distance: Vec<f64>,
    /// Counts of the detection.
    pub info: free_surface::Info,
}

/// `θ(d)` for kernel radius `radius` (module documentation).
pub fn ramp(d: f64, radius: f64) -> f64 {
    if d <= 0.5 * radius {
        1.0
    } else if d < radius {
        2.0 * (1.0 - d / radius)
    } else {
        0.0
    }
}

impl<const D: usize> Surface<D> {
    /// Detects the free surface on the pairs `nl` (within the kernel support) and the walls,
    /// and derives the constraint.
    pub fn build<K: Kernel<D>>(
        nl: &NeighborList<D>,
        walls: Option<(&WallList<D>, &Walls<D>)>,
        kernel: &K,
        vol: &[f64],
        params: &free_surface::Params,
    ) -> Result<Self, free_surface::Error> {
        Self::build_with_copies(nl, walls, kernel, vol, params, None)
    }

    /// [`Self::build`] over `[owned | copies]` rows ([`free_surface::detect_with_copies`]):
    /// the copies' constraint is their owners', the counts are of the owned rows.
    pub fn build_with_copies<K: Kernel<D>>(
        nl: &NeighborList<D>,
        walls: Option<(&WallList<D>, &Walls<D>)>,
        kernel: &K,
        vol: &[f64],
        params: &free_surface::Params,
        copies: Option<&dyn free_surface::Copies<D>>,
    ) -> Result<Self, free_surface::Error> {
        let mut det = Detection::default();
        let info =
            free_surface::detect_with_copies(nl, walls, kernel, vol, params, copies, &mut det)?;
        let mut s = Self::from_detection(nl, &det, kernel, info);
        if let Some(c) = copies {
            // The copies' own neighbourhoods may be cut: their owners' weights.
            c.scalars(&mut s.theta);
            c.scalars(&mut s.distance);
            c.vectors(&mut s.normal);
        }
        Ok(s)
    }

    /// The constraint of a detection `det` made on the pairs `nl`, with the kernel of the
    /// detection (its support is the ramp's radius; its weights average the normals).
    pub fn from_detection<K: Kernel<D>>(
        nl: &NeighborList<D>,
        det: &Detection<D>,
        kernel: &K,
        info: free_surface::Info,
    ) -> Self {
        let n = det.flag.len();
        let radius = kernel.support();
        // Rows past the list's (a rank's copies, whose owners' values the caller takes) get
        // no weight here.
        let listed = nl.len();
        let rows: Vec<(f64, Vector<D>, f64)> = (0..n)
            .into_par_iter()
            .map(|i| {
                if i >= listed {
                    return (0.0, Vector::ZERO, f64::INFINITY);
                }
                if det.flag[i] == Flag::Surface {
                    return (1.0, det.normal[i], 0.0);
                }
                // Distance to the nearest surface neighbour, and the kernel-weighted mean of
                // the surface neighbours' normals.
                let (mut d, mut m) = (f64::INFINITY, Vector::<D>::ZERO);
                for p in nl.range(i) {
                    let j = nl.j[p] as usize;
                    if det.flag[j] == Flag::Surface {
                        let r = nl.geometry(i, p).1;
                        d = d.min(r);
                        m += det.normal[j] * kernel.w(r);
                    }
                }
                let len = m.norm();
                if d.is_finite() && len > 0.0 {
                    (ramp(d, radius), m * (1.0 / len), d)
                } else {
                    (0.0, Vector::ZERO, d)
                }
            })
            .collect();
        let mut s = Self {
            flag: det.flag.clone(),
            theta: Vec::with_capacity(n),
            normal: Vec::with_capacity(n),
            distance: Vec::with_capacity(n),
            info,
        };
        for (t, m, d) in rows {
            s.theta.push(t);
            s.normal.push(m);
            s.distance.push(d);
        }
        s
    }

    /// True for a surface particle (never shifted).
    pub fn is_surface(&self, i: usize) -> bool {
        self.flag[i] == Flag::Surface
    }

    /// `P_i v`: zero on a surface particle, `v − θ_i n_i (n_i·v)` otherwise.
    pub fn project(&self, i: usize, v: Vector<D>) -> Vector<D> {
        if self.is_surface(i) {
            return Vector::ZERO;
        }
        let t = self.theta[i];
        if t == 0.0 {
            return v;
        }
        let n = self.normal[i];
        v - n * (t * n.dot(&v))
    }

    /// Projects every vector of `v` in place (`v[i] ← P_i v[i]`).
    pub fn project_all(&self, v: &mut [Vector<D>]) {
        v.par_iter_mut()
            .enumerate()
            .for_each(|(i, x)| *x = self.project(i, *x));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_is_full_on_the_second_layer_and_zero_beyond_the_support() {
        let r = 0.2;
        assert_eq!(ramp(0.0, r), 1.0);
        assert_eq!(ramp(0.1, r), 1.0);
        assert!((ramp(0.15, r) - 0.5).abs() < 1e-15);
        assert_eq!(ramp(0.2, r), 0.0);
        assert_eq!(ramp(0.3, r), 0.0);
    }

    #[test]
    fn projection_removes_the_weighted_normal_part() {
        let s = Surface::<2> {
            flag: vec![Flag::Surface, Flag::SecondLayer, Flag::Interior],
            theta: vec![1.0, 1.0, 0.5],
            normal: vec![Vector([0.0, 1.0]); 3],
            distance: vec![0.0, 0.05, 0.15],
            info: Default::default(),
        };
        let v = Vector([0.3, -0.4]);
        assert_eq!(s.project(0, v), Vector::ZERO);
        assert_eq!(s.project(1, v), Vector([0.3, 0.0]));
        assert_eq!(s.project(2, v), Vector([0.3, -0.2]));
    }
}
