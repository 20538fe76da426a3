//! Solid walls by the boundary-integral method (paper §2, ref. [54]; METHOD.md §1).
//!
//! A wall is a set of surface elements, each with a position `r_k` on the surface, an area
//! `s_k` (a segment length in 2D, a patch area in 3D), a unit normal `n_k` **pointing out of
//! the fluid, into the solid**, and a velocity `v_k`. Near a wall the truncated kernel sums are
//! closed by the surface terms: `Σ_j ω_j ∇W_ij + Σ_k s_k W_ik n_k ≈ 0`, the continuous identity
//! `∫_Ω ∇_x W dy + ∮_∂Ω W n dS = 0` discretised.
//!
//! Elements are grouped (a tank, a moving body); each group has one [`Motion`] and a
//! slip condition, and the force on each group is reported.

mod crossing;
mod geometry;
mod motion;

pub use crossing::{hold_shifts, return_crossings, Info as CrossingInfo, WallGuard};
pub use geometry::{box_2d, box_3d, disc_3d, planar_polygon, polyline_2d, slot_2d, Element};
pub use motion::{inflow_distance, inflow_speed, Law, Motion, MotionError};

use crate::math::Vector;

/// The tangential condition a wall group imposes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Slip {
    /// No slip: the fluid velocity at the wall is the wall's (viscous wall term on).
    NoSlip,
    /// Free slip: no shear stress (no viscous wall term).
    FreeSlip,
}

/// One group of wall elements that move together.
#[derive(Clone, Debug, PartialEq)]
pub struct WallGroup<const D: usize> {
    /// Name (used in outputs, e.g. the force columns of `series.csv`).
    pub name: String,
    /// How the group moves.
    pub motion: Motion<D>,
    /// Tangential condition.
    pub slip: Slip,
}

/// All wall elements, structure of arrays.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Walls<const D: usize> {
    /// Element positions at the current time.
    pub pos: Vec<Vector<D>>,
    /// Unit normals at the current time, out of the fluid.
    pub normal: Vec<Vector<D>>,
    /// Areas `s_k`.
    pub area: Vec<f64>,
    /// Velocities at the current time.
    pub vel: Vec<Vector<D>>,
    /// Group of each element.
    pub group: Vec<u16>,
    /// The groups.
    pub groups: Vec<WallGroup<D>>,
    ref_pos: Vec<Vector<D>>,
    ref_normal: Vec<Vector<D>>,
    /// How far each element of an inlet face ([`Motion::Inflow`]) trails the inflow
    /// distance: the length of fluid its emitter has turned into particles (see
    /// [`Self::set_lags`]); zero elsewhere.
    lag: Vec<f64>,
}

impl<const D: usize> Walls<D> {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True when there are no wall elements.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Adds a group of elements given at time 0.
    pub fn add_group(&mut self, group: WallGroup<D>, elements: &[Element<D>]) -> u16 {
        let g = self.groups.len() as u16;
        for e in elements {
            self.ref_pos.push(e.pos);
            self.ref_normal.push(e.normal);
            self.pos.push(e.pos);
            self.normal.push(e.normal);
            self.area.push(e.area);
            self.vel.push(Vector::ZERO);
            self.group.push(g);
            self.lag.push(0.0);
        }
        self.groups.push(group);
        self.set_time(0.0);
        g
    }

    /// Places every element, its normal and its velocity at time `t` by its group's motion.
    pub fn set_time(&mut self, t: f64) {
        for k in 0..self.pos.len() {
            let m = &self.groups[self.group[k] as usize].motion;
            let (mut x, n, v) = m.place(t, self.ref_pos[k], self.ref_normal[k]);
            if let Motion::Inflow { direction, .. } = m {
                x -= *direction * self.lag[k];
            }
            self.pos[k] = x;
            self.normal[k] = n;
            self.vel[k] = v;
        }
    }

    /// Sets the lags of the elements of `group`, in their order: an inlet face's element then
    /// sits at `r₀ + d (X(t) − lag)` ([`inflow_distance`] `X`), at the front of the fluid that
    /// has entered through it and is not yet a particle. Takes effect at the next
    /// [`Self::set_time`].
    pub fn set_lags(&mut self, group: u16, lags: &[f64]) {
        let mut it = lags.iter();
        for k in 0..self.len() {
            if self.group[k] == group {
                self.lag[k] = *it.next().expect("one lag per element of the group");
            }
        }
        assert!(it.next().is_none(), "one lag per element of the group");
    }

    /// The elements of `group`, in their order.
    pub fn elements_of(&self, group: u16) -> Vec<usize> {
        (0..self.len())
            .filter(|&k| self.group[k] == group)
            .collect()
    }

    /// Scales every element's area by `factor[k]`, removing those with a factor of zero (a
    /// symmetry plane's cut: `crate::symmetry`).
    pub fn scale_elements(&mut self, factor: &[f64]) {
        assert_eq!(factor.len(), self.len(), "one factor per element");
        let mut at = 0;
        for k in 0..self.len() {
            if factor[k] == 0.0 {
                continue;
            }
            self.pos[at] = self.pos[k];
            self.normal[at] = self.normal[k];
            self.area[at] = self.area[k] * factor[k];
            self.vel[at] = self.vel[k];
            self.group[at] = self.group[k];
            self.ref_pos[at] = self.ref_pos[k];
            self.ref_normal[at] = self.ref_normal[k];
            self.lag[at] = self.lag[k];
            at += 1;
        }
        self.pos.truncate(at);
        self.normal.truncate(at);
        self.area.truncate(at);
        self.vel.truncate(at);
        self.group.truncate(at);
        self.ref_pos.truncate(at);
        self.ref_normal.truncate(at);
        self.lag.truncate(at);
    }

    /// Heap bytes held.
    pub fn memory_bytes(&self) -> usize {
        let v = std::mem::size_of::<Vector<D>>();
        (self.pos.capacity() + self.normal.capacity() + self.vel.capacity()) * v
            + (self.ref_pos.capacity() + self.ref_normal.capacity()) * v
            + (self.area.capacity() + self.lag.capacity()) * 8
            + self.group.capacity() * 2
    }

    /// True when any group moves.
    pub fn moving(&self) -> bool {
        self.groups.iter().any(|g| g.motion != Motion::Fixed)
    }

    /// `Σ_k s_k n_k` of a group: zero for a closed surface.
    pub fn closure(&self, group: u16) -> Vector<D> {
        let mut s = Vector::ZERO;
        for k in 0..self.len() {
            if self.group[k] == group {
                s += self.normal[k] * self.area[k];
            }
        }
        s
    }

    /// A group's element count, area `Σ s`, closure `|Σ s n|` and, when the surface closes
    /// (`|Σ s n| ≤ 1e-9 Σ s`), the volume it encloses by the divergence theorem,
    /// `|(1/D) Σ s (r − c)·n|` (`c` the elements' centroid, for rounding).
    pub fn summary(&self, group: u16) -> GroupSummary {
        let ks = self.elements_of(group);
        let area: f64 = ks.iter().map(|&k| self.area[k]).sum();
        let closure = self.closure(group).norm();
        let mut c = Vector::<D>::ZERO;
        for &k in &ks {
            c += self.pos[k] * (self.area[k] / area);
        }
        let v: f64 = ks
            .iter()
            .map(|&k| self.area[k] * (self.pos[k] - c).dot(&self.normal[k]))
            .sum::<f64>()
            / D as f64;
        GroupSummary {
            elements: ks.len(),
            area,
            closure,
            volume: (closure <= 1e-9 * area).then_some(v.abs()),
        }
    }
}

/// See [`Walls::summary`].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct GroupSummary {
    /// Elements.
    pub elements: usize,
    /// `Σ s` (length in 2D).
    pub area: f64,
    /// `|Σ s n|`.
    pub closure: f64,
    /// Enclosed volume (area in 2D) where the surface closes.
    pub volume: Option<f64>,
}
