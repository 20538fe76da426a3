//! Symmetry planes by mirror ghosts (Colagrossi & Landrini 2003, J. Comput. Phys. 191:448,
//! §2.3 "fictitious particles"; the paper halves the Pelton domain this way).
//!
//! A plane is a point and a unit normal pointing into the fluid. The particles within
//! [`Symmetry::select`]'s layer of a plane get a ghost: their mirror image, with the normal
//! component of every vector (velocity, momentum, ∇ρ, ∇C, shifts) flipped, tensors reflected
//! on both sides (`R ∇v R`, `R L⁻¹ R`) and scalars (volume, density, mass) copied. Ghosts are
//! stored after the owned particles, `[owned | ghost]`, in the solver's scratch arrays (never in
//! `Simulation::particles`: outputs, diagnostics, the mass account and checkpoints see the
//! owned particles alone), and every phase that reads neighbours runs over the extended
//! arrays, so each kernel sum (the fluxes, the MUSCL gradients, ∇C, ∇·r and the free-surface
//! scan, the shifting matrix, the ACS) sees the mirrored half of the support that the plane
//! cuts off. Between two neighbour rebinnings the set of sources is fixed (it is chosen again
//! whenever the Verlet candidates go stale), so the ghost count is fixed too, and the ghost
//! positions are a function of the owned ones: a halo refresh.
//!
//! In the pair fluxes a ghost `g` of particle `i` is `i`'s mirror state: the Riemann problem
//! between them has opposite normal velocities and equal tangential ones, so PVRS gives no
//! normal interface velocity and no mass flux, and a tangential velocity left as it is: the
//! free-slip mirror state. Planes may be several if they are mutually orthogonal; a particle
//! near two (three) of them gets the ghosts of every subset of them (the corner ghosts are
//! ghosts of ghosts). Reflections about orthogonal planes commute, so a subset's reflection is
//! well defined.
//!
//! Wall elements are mirrored as a whole into a second wall set ([`Symmetry::mirror_walls`]) so
//! that a plate cut by the plane does not end there; the mirrored elements form their own
//! groups after the real ones. A real group's reported force is the owned particles' on it plus,
//! reflected, theirs on its images (which is the ghosts' on it): the whole fluid's force on the
//! real part of the wall, so a half plate carries half the full plate's force.
//!
//! A particle that crosses a plane is reflected back ([`Symmetry::reflect_back`]: position and
//! normal momentum), which is the full domain's state with the particle and its mirror partner
//! exchanging names. A particle exactly on a plane would coincide with its ghost and be counted
//! twice: lattices are set Δ/2 from the plane (as the case lattices are, cell-centred).

use crate::free_surface::{self, Detection, Flag};
use crate::kernel::Kernel;
use crate::math::{Matrix, Vector};
use crate::neighbors::{NeighborList, WallList};
use crate::shifting::Surface;
use crate::walls::{Element, Motion, WallGroup, Walls};

/// Why a set of planes was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Error {
    /// A normal of zero length or a non-finite number.
    #[error("symmetry plane {plane}: the normal must be finite and not zero")]
    Normal {
        /// Index of the plane.
        plane: usize,
    },
    /// A point with a non-finite coordinate.
    #[error("symmetry plane {plane}: the point must be finite")]
    Point {
        /// Index of the plane.
        plane: usize,
    },
    /// Two planes that are not orthogonal (their ghosts would have no finite closure).
    #[error("symmetry planes {a} and {b} are not orthogonal (n_a·n_b = {dot:.3e})")]
    NotOrthogonal {
        /// First plane.
        a: usize,
        /// Second plane.
        b: usize,
        /// Cosine of their angle.
        dot: f64,
    },
    /// More planes than the dimension: D mutually orthogonal planes at most.
    #[error("{count} symmetry planes in {dim}D: at most {dim} mutually orthogonal ones")]
    TooMany {
        /// Planes given.
        count: usize,
        /// The dimension.
        dim: usize,
    },
}

/// One symmetry plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane<const D: usize> {
    /// A point of the plane.
    pub point: Vector<D>,
    /// Unit normal, into the fluid.
    pub normal: Vector<D>,
}

impl<const D: usize> Plane<D> {
    /// The plane through `point` with normal `normal` (normalised here).
    pub fn new(point: Vector<D>, normal: Vector<D>) -> Self {
        Self {
            point,
            normal: normal * (1.0 / normal.norm()),
        }
    }

    /// Signed distance of `x` from the plane, positive on the fluid side.
    #[inline]
    pub fn distance(&self, x: Vector<D>) -> f64 {
        (x - self.point).dot(&self.normal)
    }

    /// Mirror image of the point `x`.
    #[inline]
    pub fn mirror_point(&self, x: Vector<D>) -> Vector<D> {
        x - self.normal * (2.0 * self.distance(x))
    }

    /// Mirror image of the vector `v` (the normal component flipped).
    #[inline]
    pub fn mirror_vector(&self, v: Vector<D>) -> Vector<D> {
        v - self.normal * (2.0 * v.dot(&self.normal))
    }

    /// The reflection matrix `I − 2 n⊗n`.
    pub fn matrix(&self) -> Matrix<D> {
        Matrix::identity() - self.normal.outer(&self.normal) * 2.0
    }
}

fn matmul<const D: usize>(a: &Matrix<D>, b: &Matrix<D>) -> Matrix<D> {
    let mut m = Matrix::ZERO;
    for i in 0..D {
        for j in 0..D {
            for k in 0..D {
                m.0[i][j] += a.0[i][k] * b.0[k][j];
            }
        }
    }
    m
}

/// The symmetry planes of a simulation and its current ghosts.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Symmetry<const D: usize> {
    planes: Vec<Plane<D>>,
    /// Reflection matrix of every subset (bit mask) of the planes.
    reflections: Vec<Matrix<D>>,
    /// Owned particle of each ghost.
    source: Vec<u32>,
    /// Subset of the planes each ghost is the image through.
    mask: Vec<u8>,
    /// Owned particles when the sources were chosen.
    owned: usize,
}

impl<const D: usize> Symmetry<D> {
    /// The planes, checked: finite, non-zero normals, mutually orthogonal (to 1e-9), at most
    /// `D` of them.
    pub fn new(planes: Vec<Plane<D>>) -> Result<Self, Error> {
        if planes.len() > D {
            return Err(Error::TooMany {
                count: planes.len(),
                dim: D,
            });
        }
        for (k, p) in planes.iter().enumerate() {
            if !p.point.is_finite() {
                return Err(Error::Point { plane: k });
            }
            if !(p.normal.is_finite() && p.normal.norm() > 0.0) {
                return Err(Error::Normal { plane: k });
            }
        }
        for a in 0..planes.len() {
            for b in a + 1..planes.len() {
                let dot = planes[a].normal.dot(&planes[b].normal);
                if dot.abs() > 1e-9 {
                    return Err(Error::NotOrthogonal { a, b, dot });
                }
            }
        }
        let reflections = (0..1usize << planes.len())
            .map(|m| {
                let mut r = Matrix::identity();
                for (k, p) in planes.iter().enumerate() {
                    if m & (1 << k) != 0 {
                        r = matmul(&p.matrix(), &r);
                    }
                }
                r
            })
            .collect();
        Ok(Self {
            planes,
            reflections,
            ..Self::default()
        })
    }

    /// The planes.
    pub fn planes(&self) -> &[Plane<D>] {
        &self.planes
    }

    /// Number of ghosts.
    pub fn ghosts(&self) -> usize {
        self.source.len()
    }

    /// Number of owned particles the ghosts were chosen from.
    pub fn owned(&self) -> usize {
        self.owned
    }

    /// Owned particle of ghost `g` (`0 ≤ g < ghosts()`).
    pub fn source(&self, g: usize) -> usize {
        self.source[g] as usize
    }

    /// Reflection matrix of ghost `g`.
    pub fn reflection(&self, g: usize) -> &Matrix<D> {
        &self.reflections[self.mask[g] as usize]
    }

    /// Reflection matrix of the subset `mask` of the planes (bit k: plane k).
    pub fn subset_reflection(&self, mask: usize) -> &Matrix<D> {
        &self.reflections[mask]
    }

    /// Image of the point `x` through the planes of `mask` (applied one after the other;
    /// they commute).
    fn image_point(&self, mask: u8, mut x: Vector<D>) -> Vector<D> {
        for (k, p) in self.planes.iter().enumerate() {
            if mask & (1 << k) != 0 {
                x = p.mirror_point(x);
            }
        }
        x
    }

    fn image_vector(&self, mask: u8, mut v: Vector<D>) -> Vector<D> {
        for (k, p) in self.planes.iter().enumerate() {
            if mask & (1 << k) != 0 {
                v = p.mirror_vector(v);
            }
        }
        v
    }

    /// The share of something at `x` that lies on the fluid side of every plane: 1 in front
    /// of them all, 0 behind one, and ½ per plane that `x` lies on (within `tol`): an element
    /// centred on a plane is cut in half by it, its image holding the other half.
    pub fn side_factor(&self, x: Vector<D>, tol: f64) -> f64 {
        let mut f = 1.0;
        for p in &self.planes {
            let d = p.distance(x);
            if d < -tol {
                return 0.0;
            }
            if d <= tol {
                f *= 0.5;
            }
        }
        f
    }

    /// Chooses the ghosts of the owned particles at `pos`: an image through every non-empty
    /// subset of the planes each of which is closer than `layer` (negative distances, a
    /// particle that crossed within a step, count as close). Ghosts are ordered by source,
    /// then by subset.
    pub fn select(&mut self, pos: &[Vector<D>], layer: f64) {
        self.source.clear();
        self.mask.clear();
        self.owned = pos.len();
        let np = self.planes.len();
        for (i, x) in pos.iter().enumerate() {
            let mut near = 0u8;
            for (k, p) in self.planes.iter().enumerate() {
                if p.distance(*x) < layer {
                    near |= 1 << k;
                }
            }
            if near == 0 {
                continue;
            }
            for m in 1..(1u8 << np) {
                if m & !near == 0 {
                    self.source.push(i as u32);
                    self.mask.push(m);
                }
            }
        }
    }

    /// `out = [owned | ghost positions]`.
    pub fn extend_positions(&self, owned: &[Vector<D>], out: &mut Vec<Vector<D>>) {
        out.clear();
        out.extend_from_slice(owned);
        self.push_positions(out);
    }

    /// Appends the ghosts' positions to `out`, which holds the sources' (`[owned | ghost]`;
    /// on several ranks the sources are a rank's `[owned | halo]` rows).
    pub fn push_positions(&self, out: &mut Vec<Vector<D>>) {
        let n = out.len();
        debug_assert_eq!(n, self.owned);
        for g in 0..self.ghosts() {
            let x = self.image_point(self.mask[g], out[self.source(g)]);
            out.push(x);
        }
        debug_assert_eq!(out.len(), n + self.ghosts());
    }

    /// Re-places the ghost rows of `ext = [owned | ghost]` from the owned rows (the halo
    /// refresh of positions, after the owned ones moved).
    pub fn refresh_positions(&self, ext: &mut [Vector<D>]) {
        let n = ext.len() - self.ghosts();
        for g in 0..self.ghosts() {
            ext[n + g] = self.image_point(self.mask[g], ext[self.source(g)]);
        }
    }

    /// Appends the ghosts' copies of a scalar field given on the owned particles.
    pub fn push_scalars(&self, v: &mut Vec<f64>) {
        let n = v.len();
        debug_assert_eq!(n, self.owned);
        for g in 0..self.ghosts() {
            let x = v[self.source(g)];
            v.push(x);
        }
    }

    /// Appends the ghosts' reflections of a vector field given on the owned particles.
    pub fn push_vectors(&self, v: &mut Vec<Vector<D>>) {
        let n = v.len();
        debug_assert_eq!(n, self.owned);
        for g in 0..self.ghosts() {
            let x = self.image_vector(self.mask[g], v[self.source(g)]);
            v.push(x);
        }
    }

    /// Overwrites the ghost rows of a vector field `ext = [owned | ghost]` with the reflected
    /// owned values.
    pub fn fill_vectors(&self, ext: &mut [Vector<D>]) {
        let n = ext.len() - self.ghosts();
        for g in 0..self.ghosts() {
            ext[n + g] = self.image_vector(self.mask[g], ext[self.source(g)]);
        }
    }

    /// Overwrites the ghost rows of a tensor field with `R M R` of the owned values (`R`
    /// symmetric: the gradient of a reflected vector field at the mirrored point).
    pub fn fill_matrices(&self, ext: &mut [Matrix<D>]) {
        let n = ext.len() - self.ghosts();
        for g in 0..self.ghosts() {
            let r = self.reflection(g);
            ext[n + g] = matmul(r, &matmul(&ext[self.source(g)], r));
        }
    }

    /// Overwrites the ghost rows of any copied field (scalars, flags).
    pub fn fill_copies<T: Copy>(&self, ext: &mut [T]) {
        let n = ext.len() - self.ghosts();
        for g in 0..self.ghosts() {
            ext[n + g] = ext[self.source(g)];
        }
    }

    /// Reflects back every particle on the far side of a plane (position and momentum;
    /// in the full domain this is the particle and its mirror partner exchanging names) and
    /// returns how many reflections were made.
    pub fn reflect_back(&self, pos: &mut [Vector<D>], mom: &mut [Vector<D>]) -> usize {
        let mut count = 0;
        for (x, q) in pos.iter_mut().zip(mom.iter_mut()) {
            for p in &self.planes {
                if p.distance(*x) < 0.0 {
                    *x = p.mirror_point(*x);
                    *q = p.mirror_vector(*q);
                    count += 1;
                }
            }
        }
        count
    }

    /// The walls together with their mirror images through every non-empty subset of the
    /// planes: elements `[real | image of subset 1 | image of subset 2 | …]`, groups likewise
    /// (an image group is named `NAME~mirrorK`, has the real group's slip condition and is
    /// placed by [`Self::refresh_walls`], not by a motion of its own).
    pub fn mirror_walls(&self, walls: &Walls<D>) -> Walls<D> {
        let mut out = Walls::default();
        let masks = 1usize << self.planes.len();
        for m in 0..masks {
            for (g, group) in walls.groups.iter().enumerate() {
                let elements: Vec<Element<D>> = (0..walls.len())
                    .filter(|&k| walls.group[k] as usize == g)
                    .map(|k| Element {
                        pos: walls.pos[k],
                        normal: walls.normal[k],
                        area: walls.area[k],
                    })
                    .collect();
                // Placed by `refresh_walls`, not by a motion; an inlet face keeps its
                // `Motion::Inflow` as the tag the shifting's inlet band reads (never set in
                // time: only the real walls are).
                let motion = match group.motion {
                    Motion::Inflow { .. } => group.motion.clone(),
                    _ => Motion::Fixed,
                };
                let mut gr = WallGroup {
                    motion,
                    ..group.clone()
                };
                if m > 0 {
                    gr.name = format!("{}~mirror{m}", group.name);
                }
                out.add_group(gr, &elements);
            }
        }
        self.refresh_walls(walls, &mut out);
        out
    }

    /// Places the mirrored wall set `ext` (from [`Self::mirror_walls`]) after the real walls
    /// moved.
    pub fn refresh_walls(&self, walls: &Walls<D>, ext: &mut Walls<D>) {
        // Elements of `ext` are grouped by subset, then by group in the real order: the k-th
        // element of group g in subset m is the k-th element of group g in `walls`.
        let masks = 1usize << self.planes.len();
        let mut at = 0;
        for m in 0..masks {
            for g in 0..walls.groups.len() {
                for k in (0..walls.len()).filter(|&k| walls.group[k] as usize == g) {
                    let m = m as u8;
                    ext.pos[at] = self.image_point(m, walls.pos[k]);
                    ext.normal[at] = self.image_vector(m, walls.normal[k]);
                    ext.vel[at] = self.image_vector(m, walls.vel[k]);
                    at += 1;
                }
            }
        }
        debug_assert_eq!(at, ext.len());
    }
}

/// Free-surface detection ([`free_surface::detect`]) over `[owned | ghost]` rows: the ghost
/// rows (whose supports the ghost layer may truncate) are overwritten with their sources'
/// (flags, `∇·r` and `γ` copied, normals reflected), and the counts are of the owned particles.
/// A particle next to a plane sees the mirrored half of its support, so it is not surface.
pub fn detect_with_ghosts<const D: usize, K: Kernel<D>>(
    nl: &NeighborList<D>,
    walls: Option<(&WallList<D>, &Walls<D>)>,
    kernel: &K,
    vol: &[f64],
    params: &free_surface::Params,
    ghosts: &Symmetry<D>,
    out: &mut Detection<D>,
) -> Result<free_surface::Info, free_surface::Error> {
    free_surface::detect(nl, walls, kernel, vol, params, out)?;
    ghosts.fill_copies(&mut out.flag);
    ghosts.fill_copies(&mut out.div_r);
    ghosts.fill_copies(&mut out.gamma);
    ghosts.fill_vectors(&mut out.normal);
    ghosts.fill_vectors(&mut out.grad_c);
    let owned = out.flag.len() - ghosts.ghosts();
    let (candidate, isolated) = params.thresholds(D);
    let mut info = free_surface::Info {
        particles: owned,
        ..Default::default()
    };
    for i in 0..owned {
        info.candidates += (out.div_r[i] < candidate) as usize;
        info.isolated += (out.div_r[i] < isolated) as usize;
        info.surface += (out.flag[i] == Flag::Surface) as usize;
        info.second_layer += (out.flag[i] == Flag::SecondLayer) as usize;
    }
    Ok(info)
}

/// The shifting's free-surface constraint ([`Surface`]) over `[owned | ghost]` rows, from
/// [`detect_with_ghosts`].
pub fn surface_with_ghosts<const D: usize, K: Kernel<D>>(
    nl: &NeighborList<D>,
    walls: Option<(&WallList<D>, &Walls<D>)>,
    kernel: &K,
    vol: &[f64],
    params: &free_surface::Params,
    ghosts: &Symmetry<D>,
) -> Result<Surface<D>, free_surface::Error> {
    let mut det = Detection::default();
    let info = detect_with_ghosts(nl, walls, kernel, vol, params, ghosts, &mut det)?;
    let mut s = Surface::from_detection(nl, &det, kernel, info);
    // The ghosts' weights from their own (possibly truncated) neighbourhoods: their sources'.
    ghosts.fill_copies(&mut s.theta);
    ghosts.fill_copies(&mut s.distance);
    ghosts.fill_vectors(&mut s.normal);
    Ok(s)
}
