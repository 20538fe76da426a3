//! Free-surface detection: the divergence of position with the boundary-integral wall term,
//! then a geometric "umbrella" scan on the candidates (Marrone, Colagrossi, Le Touzé & Graziani
//! 2010, *Fast free-surface detection and level-set function definition in SPH solvers*,
//! J. Comput. Phys. 229; the two-stage use of ∇·r as the cheap first test follows
//! DualSPHysics' advanced shifting, METHOD.md §7).
//!
//! Per particle, with our conventions (METHOD.md §1: `∇W_ij` the gradient in `r_i`, wall
//! normals `n_k` out of the fluid):
//! - the renormalisation matrix with its wall part,
//!   `L_i = Σ_j ω_j ∇W_ij ⊗ (r_j − r_i) + Σ_k s_k W_ik n_k ⊗ (r_k − r_i)`,
//!   whose trace is METHOD.md §1's boundary-integral divergence applied to `φ = r`,
//!   `tr L_i = −Σ_j ω_j (r_i − r_j)·∇W_ij − Σ_k s_k W_ik (r_i − r_k)·n_k`;
//! - that sum is not `D` next to a wall but `D γ_i`, where `γ_i = ∫_fluid W(r_i − y) dy` is the
//!   part of the kernel on the fluid side of the walls: by the divergence theorem,
//!   `∫_Ω (y − x)·∇_x W dy + ∮_∂Ω (y − x)·n W dS = D ∫_Ω W dy`. (Measured: 1.43 instead of 2 on
//!   the first row of a 2D lattice, Δ/2 from a wall, where `γ ≈ 0.72`.) The boundary-integral
//!   method divides its operators by this `γ_i` (Ferrand, Laurence, Rogers, Violeau & Kassiotis
//!   2013, *Unified semi-analytical wall boundary conditions for inviscid, laminar or turbulent
//!   flows in the meshless SPH method*, Int. J. Numer. Meth. Fluids 71: their wall
//!   renormalisation factor `γ_a`), and so do we: `∇·r_i = tr L_i / γ_i`. Inside the fluid and next to a wall it is then ≈ D; a flat
//!   free surface halves the kernel support and gives ≈ D/2 (γ counts walls only, so a free
//!   surface keeps its deficit). Without the wall term and `γ` a particle next to a wall would
//!   look like surface;
//! - `γ_i` from the wall elements (our derivation; the semi-analytical literature integrates
//!   it per wall segment in closed form instead). The radial field `F(y) = (y − x) φ(|y − x|)` with
//!   `φ(r) = r^(−D) ∫_0^r s^(D−1) W(s) ds` has `∇·F = W`; beyond the support it is the field of
//!   a unit point source, `F∞ = (y − x)/(|S| r^D)` (`|S|` = 2π, 4π), which is divergence-free
//!   away from `x`. So `F∞ − F` vanishes beyond the support and has divergence `−W`, and the
//!   kernel mass in the "shadow" of the walls (the points behind them seen from `x`) is its
//!   flux through them: `1 − γ_i = Σ_k [Ω_k/|S| − s_k φ(r_ik) (r_k − r_i)·n_k]`, with `Ω_k` the
//!   signed angle (2D) or solid angle (3D) that element `k` subtends at `r_i`. This holds for
//!   any wall shape (at a corner, rays behind two walls are counted once; a thin plate's back
//!   face subtracts the shadow beyond it). The point-source part is singular at `x` and the
//!   first row of particles sits Δ/2 from the elements, so it is integrated exactly over the
//!   element (in 2D the segment is known from its centroid, normal and length; in 3D the
//!   element is taken as a square of its area with a side along `n × e_a`, `e_a` the coordinate
//!   axis least aligned with `n`: exact for the square pieces of axis-aligned faces that
//!   `walls::box_3d` makes, an equal-area approximation otherwise); a centroid sample of it
//!   would overestimate the nearest element's share by 27 % in 2D and 91 % in 3D (1/π instead
//!   of 1/4 and 1/6 at Δ/2 under an element of side Δ). The smooth part `φ` is sampled at the centroid, with the
//!   radial integral by an 8-point Gauss–Legendre rule (exact for the polynomial Wendland
//!   kernels);
//!
//! Classification:
//! 1. `∇·r_i` below the isolated threshold (1.1 in 2D, 1.8 in 3D): surface, no scan (splashes,
//!    corners of a patch);
//! 2. below the candidate threshold (1.7 / 2.75): a candidate, scanned. A fluid neighbour `j`
//!    "covers" `i` when, with `x_ji = r_j − r_i` and `T = r_i + h n_i` (Marrone et al.'s two
//!    geometric criteria, with the angle form of their second criterion that DualSPHysics
//!    uses in 3D and that reads the same in 2D):
//!    `|x_ji| < √2 h` and the angle between `x_ji` and `n_i` below π/4, or
//!    `|x_ji| ≥ √2 h` and `|r_j − T| < h`.
//!    A candidate that nothing covers is surface. Wall elements do not cover by default
//!    (`Params::scan_walls`): next to a wall `γ` already keeps `∇·r` at `D` (no candidate to
//!    scan), while a wall that continues beyond the fluid — a dry floor under empty space —
//!    would cover the contact line: measured on a 20 × 20 patch standing on a longer floor, the
//!    two lowest particles of each free side are then not flagged (interior, second layer),
//!    while with the fluid-only scan they are surface like the rest of the side. (The dry
//!    elements also tilt the contact-line normal away from the wall, 21° there, since the
//!    boundary-integral terms assume fluid on the whole wall within the kernel.)
//! 3. a particle within `h` (strictly) of a surface particle, not itself surface, is of the
//!    second layer: it lies in the kernel-truncated band that the shifting must treat apart.
//!
//! The scan reaches `max(√2 h, 2h)` from `r_i`, the kernel support for `h`-scaled Wendland
//! kernels: it needs no other neighbour list than the fluid's and the walls' within the support.
//! Every particle is decided from its own neighbours alone, so the serial and the threaded
//! paths give identical results.

use crate::kernel::Kernel;
use crate::math::{Matrix, Vector};
use crate::neighbors::{NeighborList, WallList};
use crate::walls::Walls;
use rayon::prelude::*;

/// What the detection decided for a particle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Flag {
    /// In the bulk (or next to a wall).
    Interior = 0,
    /// Within `h` of a surface particle.
    SecondLayer = 1,
    /// On the free surface (including isolated particles).
    Surface = 2,
}

/// Parameters of the detection; `Default` holds the values of DualSPHysics' advanced shifting
/// and of Marrone et al. 2010.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// Candidate threshold on `∇·r` in 2D (1.7).
    pub candidate_2d: f64,
    /// Candidate threshold on `∇·r` in 3D (2.75).
    pub candidate_3d: f64,
    /// Below this `∇·r` a 2D particle is surface without a scan (1.1).
    pub isolated_2d: f64,
    /// Below this `∇·r` a 3D particle is surface without a scan (1.8).
    pub isolated_3d: f64,
    /// Half-angle of the umbrella cone around the normal, radians (π/4).
    pub cone_half_angle: f64,
    /// Radius of the cone part of the umbrella, in units of `h` (√2: where the cone of
    /// half-angle π/4 meets the cap of radius `h` centred at `h n`).
    pub cone_radius: f64,
    /// Radius of the cap, in units of `h`, centred at `cap_radius·h·n` from the particle (1).
    pub cap_radius: f64,
    /// Radius of the second layer around surface particles, in units of `h` (1).
    pub second_layer_radius: f64,
    /// Wall elements in the umbrella cover a candidate as fluid particles do (`false`: the
    /// fluid alone, as in Marrone et al.; module documentation).
    pub scan_walls: bool,
    /// Threaded (rayon) evaluation; `false` runs the serial path. Both give the same result.
    pub parallel: bool,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            candidate_2d: 1.7,
            candidate_3d: 2.75,
            isolated_2d: 1.1,
            isolated_3d: 1.8,
            cone_half_angle: std::f64::consts::FRAC_PI_4,
            cone_radius: std::f64::consts::SQRT_2,
            cap_radius: 1.0,
            second_layer_radius: 1.0,
            scan_walls: false,
            parallel: true,
        }
    }
}

impl Params {
    /// `(candidate, isolated)` thresholds on `∇·r` in dimension `d`.
    pub fn thresholds(&self, d: usize) -> (f64, f64) {
        if d == 3 {
            (self.candidate_3d, self.isolated_3d)
        } else {
            (self.candidate_2d, self.isolated_2d)
        }
    }
}

/// Counts of one detection.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Info {
    /// Particles examined.
    pub particles: usize,
    /// Particles below the candidate threshold (isolated ones included).
    pub candidates: usize,
    /// Particles below the isolated threshold (surface without a scan).
    pub isolated: usize,
    /// Surface particles (isolated ones included).
    pub surface: usize,
    /// Second-layer particles.
    pub second_layer: usize,
}

impl Info {
    /// The counts over all ranks of a detection that counted each rank's owned rows
    /// ([`detect_with_copies`]; collective).
    pub fn summed(self, comm: &dyn crate::parallel::Communicator) -> Self {
        let mut c = [
            self.particles,
            self.candidates,
            self.isolated,
            self.surface,
            self.second_layer,
        ]
        .map(|k| k as f64);
        comm.all_reduce_sum(&mut c);
        let [particles, candidates, isolated, surface, second_layer] = c.map(|k| k as usize);
        Self {
            particles,
            candidates,
            isolated,
            surface,
            second_layer,
        }
    }
}

/// Why a detection was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum Error {
    /// A parameter is outside its admissible range.
    #[error("free-surface parameter {name} = {value}: {why}")]
    InvalidParams {
        /// The field of [`Params`].
        name: &'static str,
        /// Its value.
        value: f64,
        /// The admissible range.
        why: &'static str,
    },
    /// An input array does not match the neighbour list.
    #[error("free-surface detection: {what} has {got} entries for {expected} particles")]
    LengthMismatch {
        /// Which input.
        what: &'static str,
        /// Particles in the neighbour list.
        expected: usize,
        /// Entries given.
        got: usize,
    },
}

/// Per-particle result of a detection.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Detection<const D: usize> {
    /// Flag of each particle.
    pub flag: Vec<Flag>,
    /// Unit outward normal `−L⁻¹∇C/|L⁻¹∇C|` of each particle (zero where undefined); meaningful
    /// on surface and second-layer particles, noise in the bulk where `∇C ≈ 0`.
    pub normal: Vec<Vector<D>>,
    /// `∇·r` of each particle, wall term included and divided by `γ`.
    pub div_r: Vec<f64>,
    /// `γ` of each particle: the part of its kernel on the fluid side of the walls (1 away
    /// from walls).
    pub gamma: Vec<f64>,
    /// `∇C_i` of each particle (paper Eq. 9 with the wall term), the sum the normal is taken
    /// from; `h|∇C_i|` is the disorder map of the paper's Fig. 16 and 24. With copies (a
    /// rank's halo) only the owned rows hold it; the copies' rows are zero.
    pub grad_c: Vec<Vector<D>>,
}

impl<const D: usize> Detection<D> {
    /// Indices of the particles with flag `f`, ascending.
    pub fn with_flag(&self, f: Flag) -> Vec<usize> {
        (0..self.flag.len())
            .filter(|&i| self.flag[i] == f)
            .collect()
    }
}

/// Evaluates `f` for every particle, threaded or in order.
fn per_particle<T: Send>(n: usize, parallel: bool, f: impl Fn(usize) -> T + Sync + Send) -> Vec<T> {
    if parallel {
        (0..n).into_par_iter().map(f).collect()
    } else {
        (0..n).map(f).collect()
    }
}

/// Floor of `γ_i` in `∇·r_i = tr L_i / γ_i`.
const GAMMA_MIN: f64 = 0.05;

/// Gauss–Legendre nodes and weights on [−1, 1], 8 points (exact to degree 15).
const GAUSS8: [(f64, f64); 4] = [
    (0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_5),
    (0.960_289_856_497_536_3, 0.101_228_536_290_376_3),
];

/// `φ(r) = r^(−D) ∫_0^r s^(D−1) W(s) ds` (module documentation), the integral cut at the
/// kernel support; `W(0)/D` at `r = 0`.
fn phi<const D: usize, K: Kernel<D>>(kernel: &K, r: f64) -> f64 {
    if r <= 1e-12 * kernel.h() {
        return kernel.w(0.0) / D as f64;
    }
    let top = r.min(kernel.support());
    let half = 0.5 * top;
    let f = |s: f64| s.powi(D as i32 - 1) * kernel.w(s);
    let head: f64 = half
        * GAUSS8
            .iter()
            .map(|&(x, w)| w * (f(half - half * x) + f(half + half * x)))
            .sum::<f64>();
    head / r.powi(D as i32)
}

/// Signed angle (2D) or solid angle (3D) that the wall element at `r_i − r_k = dr` with
/// normal `n` and area `area` subtends at `r_i`, positive when `r_i` is on the fluid side
/// (`(r_k − r_i)·n > 0`): a segment of that length in 2D; in 3D a square of that area in the
/// element's plane, with sides along the coordinate axes least aligned with `n`, split in two
/// triangles (Van Oosterom & Strackee 1983, IEEE Trans. Biomed. Eng. 30, Eq. 8).
fn subtended<const D: usize>(dr: Vector<D>, n: Vector<D>, area: f64) -> f64 {
    let c = -dr; // r_k − r_i
    match D {
        2 => {
            // Tangent t with (t, n) such that the sign above holds: a = c − (s/2)t, b = c + (s/2)t.
            let t = [-n.0[1], n.0[0]];
            let a = [c.0[0] - 0.5 * area * t[0], c.0[1] - 0.5 * area * t[1]];
            let b = [c.0[0] + 0.5 * area * t[0], c.0[1] + 0.5 * area * t[1]];
            (a[0] * b[1] - a[1] * b[0]).atan2(a[0] * b[0] + a[1] * b[1])
        }
        3 => {
            let v = |x: [f64; 3]| Vector::<3>(x);
            let (n3, c3) = (v([n.0[0], n.0[1], n.0[2]]), v([c.0[0], c.0[1], c.0[2]]));
            let cross = |a: Vector<3>, b: Vector<3>| {
                v([
                    a.0[1] * b.0[2] - a.0[2] * b.0[1],
                    a.0[2] * b.0[0] - a.0[0] * b.0[2],
                    a.0[0] * b.0[1] - a.0[1] * b.0[0],
                ])
            };
            let axis = (0..3)
                .min_by(|&a, &b| n3.0[a].abs().total_cmp(&n3.0[b].abs()))
                .unwrap_or(0);
            let e1 = cross(n3, Vector::unit(axis));
            let e1 = e1 * (1.0 / e1.norm());
            let e2 = cross(n3, e1);
            let h = 0.5 * area.sqrt();
            // Counter-clockwise about n (e1 × e2 = n).
            let p = [
                c3 - e1 * h - e2 * h,
                c3 + e1 * h - e2 * h,
                c3 + e1 * h + e2 * h,
                c3 - e1 * h + e2 * h,
            ];
            let tri = |r1: Vector<3>, r2: Vector<3>, r3: Vector<3>| {
                let (l1, l2, l3) = (r1.norm(), r2.norm(), r3.norm());
                let num = r1.dot(&cross(r2, r3));
                let den = l1 * l2 * l3 + r1.dot(&r2) * l3 + r1.dot(&r3) * l2 + r2.dot(&r3) * l1;
                2.0 * num.atan2(den)
            };
            tri(p[0], p[1], p[2]) + tri(p[0], p[2], p[3])
        }
        _ => unreachable!("alesph supports D = 2, 3"),
    }
}

/// `(∇·r_i, γ_i, n_i, ∇C_i)` of particle `i` (module documentation).
fn divergence_and_normal<const D: usize, K: Kernel<D>>(
    i: usize,
    nl: &NeighborList<D>,
    walls: Option<(&WallList<D>, &Walls<D>)>,
    kernel: &K,
    vol: &[f64],
) -> (f64, f64, Vector<D>, Vector<D>) {
    let mut l = Matrix::<D>::ZERO;
    let mut grad_c = Vector::<D>::ZERO;
    for p in nl.range(i) {
        // ω_j ∇W_ij = ω_j (W'/r)(r_i − r_j); L += ω_j ∇W_ij ⊗ (r_j − r_i).
        let g = nl.dr[p] * (vol[nl.j[p] as usize] * kernel.dw_over_r(nl.r[p]));
        grad_c += g;
        l -= g.outer(&nl.dr[p]);
    }
    if let Some((wl, w)) = walls {
        for p in wl.range(i) {
            let k = wl.k[p] as usize;
            // s_k W_ik n_k in place of ω_j ∇W_ij, with r_k − r_i = −dr.
            let g = w.normal[k] * (w.area[k] * kernel.w(wl.r[p]));
            grad_c += g;
            l -= g.outer(&wl.dr[p]);
        }
    }
    let mut shadow = 0.0;
    if let Some((wl, w)) = walls {
        let sphere = if D == 3 { 4.0 } else { 2.0 } * std::f64::consts::PI;
        for p in wl.range(i) {
            let k = wl.k[p] as usize;
            // (r_k − r_i)·n_k = −dr·n_k
            let towards = -wl.dr[p].dot(&w.normal[k]);
            shadow += subtended(wl.dr[p], w.normal[k], w.area[k]) / sphere
                - w.area[k] * phi(kernel, wl.r[p]) * towards;
        }
    }
    // A particle that sees nearly all of its kernel behind walls has left the fluid; the floor
    // only keeps the ratio finite there.
    let gamma = (1.0 - shadow).clamp(GAMMA_MIN, 1.0);
    let div = l.trace() / gamma;
    let unit = |v: Vector<D>| {
        let m = v.norm();
        if m > 0.0 && m.is_finite() {
            v * (1.0 / m)
        } else {
            Vector::ZERO
        }
    };
    let corrected = l.inverse().map(|li| unit(-li.mul_vec(&grad_c)));
    let normal = match corrected {
        Some(n) if n != Vector::ZERO => n,
        _ => unit(-grad_c),
    };
    (div, gamma, normal, grad_c)
}

/// True when no neighbour of particle `i` (fluid or wall element) lies in its umbrella around
/// the unit normal `n` (Marrone et al. 2010, criteria of the module documentation).
fn umbrella_empty<const D: usize>(
    i: usize,
    n: Vector<D>,
    h: f64,
    nl: &NeighborList<D>,
    walls: Option<(&WallList<D>, &Walls<D>)>,
    params: &Params,
) -> bool {
    if n == Vector::ZERO {
        // No direction to look in: the deficit of ∇·r alone decides.
        return true;
    }
    let cos_cone = params.cone_half_angle.cos();
    let cone_r = params.cone_radius * h;
    let cap = params.cap_radius * h;
    let covers = |dr: Vector<D>, r: f64| {
        // x_ji = r_j − r_i = −dr
        let x = -dr;
        if r < cone_r {
            x.dot(&n) > cos_cone * r
        } else {
            (x - n * cap).norm2() < cap * cap
        }
    };
    if nl.range(i).any(|p| covers(nl.dr[p], nl.r[p])) {
        return false;
    }
    match walls {
        Some((wl, _)) if params.scan_walls => !wl.range(i).any(|p| covers(wl.dr[p], wl.r[p])),
        _ => true,
    }
}

fn check(params: &Params, h: f64, support: f64) -> Result<(), Error> {
    let bad = |name, value, why| Err(Error::InvalidParams { name, value, why });
    for (name, v) in [
        ("candidate_2d", params.candidate_2d),
        ("candidate_3d", params.candidate_3d),
        ("isolated_2d", params.isolated_2d),
        ("isolated_3d", params.isolated_3d),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return bad(name, v, "must be finite and non-negative");
        }
    }
    if params.isolated_2d > params.candidate_2d {
        return bad(
            "isolated_2d",
            params.isolated_2d,
            "must not exceed candidate_2d",
        );
    }
    if params.isolated_3d > params.candidate_3d {
        return bad(
            "isolated_3d",
            params.isolated_3d,
            "must not exceed candidate_3d",
        );
    }
    let a = params.cone_half_angle;
    if !(a > 0.0 && a < std::f64::consts::FRAC_PI_2) {
        return bad("cone_half_angle", a, "must lie in (0, π/2)");
    }
    // The scan and the second layer use the neighbour lists within the kernel support: a
    // region beyond it would silently miss neighbours (the 1e-12 allows for rounding of 2h).
    let reach = support * (1.0 + 1e-12) / h;
    for (name, v, r) in [
        ("cone_radius", params.cone_radius, params.cone_radius),
        ("cap_radius", params.cap_radius, 2.0 * params.cap_radius),
        (
            "second_layer_radius",
            params.second_layer_radius,
            params.second_layer_radius,
        ),
    ] {
        if !(v > 0.0 && r <= reach) {
            return bad(
                name,
                v,
                "must be positive and keep the region within the kernel support",
            );
        }
    }
    Ok(())
}

/// Rows of a call past its owned ones that copy particles another rank owns (a rank's halo,
/// [`crate::parallel::Halo`]). Their own supports may be cut where the copies end, so the
/// detection decides the owned rows alone and takes every copy's value from its owner, stage
/// by stage: `∇·r`, `γ` and the normal, then the surface decision (read by the second-layer
/// test of the owned rows within `h`), then the flag (read by the shifting's constraint).
pub trait Copies<const D: usize> {
    /// Rows owned, the first ones of every array.
    fn owned(&self) -> usize;
    /// Overwrites the copied rows of `v` with their owners' values (collective).
    fn scalars(&self, v: &mut [f64]);
    /// Overwrites the copied rows of `v` with their owners' values (collective).
    fn vectors(&self, v: &mut [Vector<D>]);
}

/// Free-surface detection of the particles of `nl` (fluid pairs within the kernel support,
/// symmetric), with volumes `vol` and, when given, the fluid–wall pairs and the wall elements.
/// Fills `out` (resized) and returns the counts. See the module documentation for the method.
pub fn detect<const D: usize, K: Kernel<D>>(
    nl: &NeighborList<D>,
    walls: Option<(&WallList<D>, &Walls<D>)>,
    kernel: &K,
    vol: &[f64],
    params: &Params,
    out: &mut Detection<D>,
) -> Result<Info, Error> {
    detect_with_copies(nl, walls, kernel, vol, params, None, out)
}

/// [`detect`] over `[owned | copies]` rows: the owned rows decided from their supports, the
/// copies' taken from their owners ([`Copies`]); the counts are of the owned rows. Every pair
/// of an owned row within the support must be in `nl` (copies a support deep at least). `nl`
/// and the wall list may have rows for the owned particles only (their neighbours among every
/// row, as a rank builds them): the copies' rows are never read.
pub fn detect_with_copies<const D: usize, K: Kernel<D>>(
    nl: &NeighborList<D>,
    walls: Option<(&WallList<D>, &Walls<D>)>,
    kernel: &K,
    vol: &[f64],
    params: &Params,
    copies: Option<&dyn Copies<D>>,
    out: &mut Detection<D>,
) -> Result<Info, Error> {
    let n = vol.len();
    let owned = copies.map_or(n, |c| c.owned());
    let h = kernel.h();
    check(params, h, kernel.support())?;
    // Lists with a row for every particle, or (with copies) for the owned ones only.
    let rows = nl.len();
    if rows != n && rows != owned {
        return Err(Error::LengthMismatch {
            what: "vol",
            expected: rows,
            got: n,
        });
    }
    if let Some((wl, _)) = walls {
        if wl.start.len() != rows + 1 {
            return Err(Error::LengthMismatch {
                what: "the fluid–wall list",
                expected: rows,
                got: wl.start.len().saturating_sub(1),
            });
        }
    }
    let par = params.parallel;
    let (candidate, isolated) = params.thresholds(D);
    let mut div_r = Vec::with_capacity(n);
    let mut gamma = Vec::with_capacity(n);
    let mut normal = Vec::with_capacity(n);
    let mut grad_c = Vec::with_capacity(n);
    for (d, g, m, c) in per_particle(owned, par, |i| {
        divergence_and_normal(i, nl, walls, kernel, vol)
    }) {
        div_r.push(d);
        gamma.push(g);
        normal.push(m);
        grad_c.push(c);
    }
    // Flags travel as numbers.
    let as_number = |f: bool| f64::from(u8::from(f));
    if let Some(c) = copies {
        div_r.resize(n, 0.0);
        gamma.resize(n, 0.0);
        normal.resize(n, Vector::ZERO);
        // Only the owned rows are read (the outputs' maps): no exchange in the shifting's
        // every-step detection for it.
        grad_c.resize(n, Vector::ZERO);
        c.scalars(&mut div_r);
        c.scalars(&mut gamma);
        c.vectors(&mut normal);
    }
    let mut surface = per_particle(owned, par, |i| {
        let d = div_r[i];
        d < isolated || (d < candidate && umbrella_empty(i, normal[i], h, nl, walls, params))
    });
    if let Some(c) = copies {
        let mut s: Vec<f64> = surface.iter().map(|&f| as_number(f)).collect();
        s.resize(n, 0.0);
        c.scalars(&mut s);
        surface = s.iter().map(|&f| f > 0.0).collect();
    }
    let layer = params.second_layer_radius * h;
    let mut flag = per_particle(owned, par, |i| {
        if surface[i] {
            Flag::Surface
        } else if nl
            .range(i)
            .any(|p| nl.r[p] < layer && surface[nl.j[p] as usize])
        {
            Flag::SecondLayer
        } else {
            Flag::Interior
        }
    });
    if let Some(c) = copies {
        let mut f: Vec<f64> = flag.iter().map(|&f| f as u8 as f64).collect();
        f.resize(n, 0.0);
        c.scalars(&mut f);
        flag = f
            .iter()
            .map(|&f| match f as u8 {
                2 => Flag::Surface,
                1 => Flag::SecondLayer,
                _ => Flag::Interior,
            })
            .collect();
    }
    let mut info = Info {
        particles: owned,
        ..Info::default()
    };
    for i in 0..owned {
        info.candidates += (div_r[i] < candidate) as usize;
        info.isolated += (div_r[i] < isolated) as usize;
        info.surface += (flag[i] == Flag::Surface) as usize;
        info.second_layer += (flag[i] == Flag::SecondLayer) as usize;
    }
    *out = Detection {
        flag,
        normal,
        div_r,
        gamma,
        grad_c,
    };
    Ok(info)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Domain;
    use crate::kernel::WendlandC6;
    use crate::neighbors::CellGrid;

    /// A `n^D` lattice of spacing 1/16 (binary-exact positions) centred in a large open box.
    fn patch<const D: usize>(n: usize) -> (Vec<Vector<D>>, f64, f64) {
        let dx = 1.0 / 16.0;
        let mut pos = Vec::new();
        let total = n.pow(D as u32);
        for c in 0..total {
            let mut x = Vector::<D>::ZERO;
            let mut r = c;
            for a in 0..D {
                x.0[a] = (r % n) as f64 * dx;
                r /= n;
            }
            pos.push(x);
        }
        (pos, dx, dx.powi(D as i32))
    }

    fn lists<const D: usize>(pos: &[Vector<D>], support: f64) -> NeighborList<D> {
        let domain = Domain {
            lo: Vector::splat(-10.0),
            hi: Vector::splat(10.0),
            periodic: [false; D],
        };
        let grid = CellGrid::build(&domain, pos, support).unwrap();
        NeighborList::build(&grid, &domain, pos, support)
    }

    /// Deep inside a lattice (beyond one support from every edge) `∇·r = tr L` is the lattice
    /// sum `Σ_j ω_j r_ij |W'(r_ij)|`, which differs from the continuous `D` only by the
    /// quadrature error of the kernel on the lattice: measured 1.5e-3 (2D) and 1.1e-3 (3D)
    /// below `D` for Wendland C6 at `h = 2Δ`. The tolerance 3e-3 holds that error with a
    /// margin yet is a hundred times below the distance from `D` to the candidate thresholds
    /// (0.3 in 2D, 0.25 in 3D), and a wrong sign, factor or missing volume is off by O(1).
    fn interior_divergence<const D: usize>(n: usize) -> (f64, f64) {
        let (pos, dx, vol) = patch::<D>(n);
        let k = WendlandC6::<D>::new(2.0 * dx);
        let nl = lists(&pos, 2.0 * k.h());
        let mut out = Detection::default();
        detect(
            &nl,
            None,
            &k,
            &vec![vol; pos.len()],
            &Params::default(),
            &mut out,
        )
        .unwrap();
        let deep = |x: &Vector<D>| {
            (0..D).all(|a| x.0[a] >= 4.0 * dx - 1e-12 && x.0[a] <= (n - 5) as f64 * dx + 1e-12)
        };
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (i, x) in pos.iter().enumerate() {
            if deep(x) {
                lo = lo.min(out.div_r[i]);
                hi = hi.max(out.div_r[i]);
                assert_eq!(out.flag[i], Flag::Interior);
            }
        }
        (lo, hi)
    }

    #[test]
    fn position_divergence_is_the_dimension_in_the_bulk() {
        let (lo, hi) = interior_divergence::<2>(14);
        assert!(
            (lo - 2.0).abs() < 3e-3 && (hi - 2.0).abs() < 3e-3,
            "2D: [{lo}, {hi}]"
        );
        let (lo, hi) = interior_divergence::<3>(10);
        assert!(
            (lo - 3.0).abs() < 3e-3 && (hi - 3.0).abs() < 3e-3,
            "3D: [{lo}, {hi}]"
        );
    }

    /// `γ` of one particle at distance `d` above a flat wall `z = 0` made of `elements`,
    /// against the exact `1 − ∫_{z<0} W`, written as a radial integral with the part of each
    /// circle (sphere) of radius `r > d` below the wall: `2 acos(d/r)` radians in 2D, the
    /// cap area fraction `2π(1 − d/r)` steradians in 3D.
    fn gamma_error<const D: usize>(elements: &[crate::walls::Element<D>], d: f64, h: f64) -> f64 {
        let k = WendlandC6::<D>::new(h);
        let mut x = Vector::<D>::ZERO;
        x.0[0] = 0.013 * h;
        x.0[D - 1] = d;
        let pos = vec![x];
        let domain = Domain {
            lo: Vector::splat(-10.0),
            hi: Vector::splat(10.0),
            periodic: [false; D],
        };
        let nl = lists(&pos, 2.0 * h);
        let mut w = Walls::default();
        w.add_group(
            crate::walls::WallGroup {
                name: "wall".into(),
                motion: crate::walls::Motion::Fixed,
                slip: crate::walls::Slip::FreeSlip,
            },
            elements,
        );
        let wl = WallList::build(&domain, &pos, &w.pos, 2.0 * h).unwrap();
        let (_, gamma, _, _) = divergence_and_normal(0, &nl, Some((&wl, &w)), &k, &[0.0]);
        let m = 200_000;
        let dr = (2.0 * h - d) / m as f64;
        let mut shadow = 0.0;
        for s in 0..m {
            let r = d + (s as f64 + 0.5) * dr;
            let angle = if D == 2 {
                2.0 * (d / r).acos()
            } else {
                2.0 * std::f64::consts::PI * (1.0 - d / r)
            };
            shadow += k.w(r) * r.powi(D as i32 - 1) * angle * dr;
        }
        gamma - (1.0 - shadow)
    }

    /// The shadow formula for `γ` (module documentation) against the exact half-space value,
    /// with elements of size Δ = h/2 as the cases use, at d = Δ/2 (the first row), 1.2Δ and
    /// 2.6Δ: the centroid sampling of the smooth part leaves 1.9e-4–4.1e-4 in 2D and
    /// 2.9e-4–1.0e-3 in 3D (measured; tolerance 2e-3), and elements ten times finer converge
    /// (2D: ≤ 8e-6; tolerance 2e-5). A centroid sample of the point-source part instead of
    /// the exact angle (an earlier version) was off by about 0.04 at d = Δ/2 in 2D.
    #[test]
    fn wall_kernel_fraction_matches_the_half_space() {
        let h = 0.1;
        for (dx, tol) in [(0.5 * h, 2e-3), (0.05 * h, 2e-5)] {
            let line =
                crate::walls::polyline_2d(&[Vector([-2.0, 0.0]), Vector([2.0, 0.0])], false, dx);
            let lo = Vector([-2.0, -2.0, -1.0]);
            let hi = Vector([2.0, 2.0, 0.0]);
            // The fluid above the box's top face: the box holds solid (fluid outside).
            let plane: Vec<_> = crate::walls::box_3d(lo, hi, false, dx)
                .into_iter()
                .filter(|e| e.pos.0[2] == 0.0)
                .collect();
            for d in [0.25 * h, 0.6 * h, 1.3 * h] {
                let e2 = gamma_error::<2>(&line, d, h);
                assert!(e2.abs() < tol, "2D dx = {dx}, d = {d}: γ error {e2}");
                if dx > 0.1 * h {
                    let e3 = gamma_error::<3>(&plane, d, h);
                    assert!(e3.abs() < tol, "3D dx = {dx}, d = {d}: γ error {e3}");
                }
            }
        }
    }

    /// The `∇C` the detection returns (for the disorder maps) is Eq. 9 with the wall term,
    /// the shifting's own: the same sums in the same order on a disordered patch over a
    /// wall, so equal to round-off (1e-12 of the largest; a missing wall term or volume is
    /// off by O(1/h)).
    #[test]
    fn detection_gradient_is_the_shifting_concentration_gradient() {
        let (mut pos, dx, vol) = patch::<2>(10);
        for (i, x) in pos.iter_mut().enumerate() {
            let s = (i as f64 * 0.7548776662).fract() - 0.5;
            let t = (i as f64 * 0.5698402910).fract() - 0.5;
            *x += Vector([0.15 * dx * s, 0.15 * dx * t]);
        }
        let k = WendlandC6::<2>::new(2.0 * dx);
        let support = 2.0 * k.h();
        let nl = lists(&pos, support);
        let line = crate::walls::polyline_2d(
            &[Vector([-0.5, -0.5 * dx]), Vector([1.0, -0.5 * dx])],
            false,
            dx,
        );
        let mut w = Walls::default();
        w.add_group(
            crate::walls::WallGroup {
                name: "floor".into(),
                motion: crate::walls::Motion::Fixed,
                slip: crate::walls::Slip::NoSlip,
            },
            &line,
        );
        let domain = Domain {
            lo: Vector::splat(-10.0),
            hi: Vector::splat(10.0),
            periodic: [false; 2],
        };
        let wl = WallList::build(&domain, &pos, &w.pos, support).unwrap();
        let vols = vec![vol; pos.len()];
        let mut out = Detection::default();
        detect(
            &nl,
            Some((&wl, &w)),
            &k,
            &vols,
            &Params::default(),
            &mut out,
        )
        .unwrap();
        let mut g = vec![Vector::ZERO; pos.len()];
        crate::shifting::concentration_gradient(&nl, Some((&wl, &w)), &k, &vols, &mut g);
        let scale = g.iter().map(|v| v.norm()).fold(0.0, f64::max);
        assert!(
            k.h() * scale > 0.1,
            "the patch edges must give a large ∇C: {scale}"
        );
        for (i, (a, b)) in out.grad_c.iter().zip(&g).enumerate() {
            assert!(
                (*a - *b).norm() <= 1e-12 * scale,
                "row {i}: {a:?} against {b:?}"
            );
        }
    }

    #[test]
    fn isolated_particle_is_surface_with_zero_normal() {
        let pos = vec![Vector([0.0, 0.0]), Vector([5.0, 5.0])];
        let k = WendlandC6::<2>::new(0.1);
        let nl = lists(&pos, 0.2);
        let mut out = Detection::default();
        let info = detect(&nl, None, &k, &[0.0025; 2], &Params::default(), &mut out).unwrap();
        assert_eq!(out.flag, vec![Flag::Surface; 2]);
        assert_eq!(out.normal, vec![Vector::ZERO; 2]);
        assert_eq!((info.isolated, info.surface, info.candidates), (2, 2, 2));
    }

    #[test]
    fn parameters_outside_their_range_are_refused() {
        let (pos, dx, vol) = patch::<2>(4);
        let k = WendlandC6::<2>::new(2.0 * dx);
        let nl = lists(&pos, 2.0 * k.h());
        let vol = vec![vol; pos.len()];
        let mut out = Detection::default();
        let mut run = |p: Params| detect(&nl, None, &k, &vol, &p, &mut out);
        let e = run(Params {
            isolated_2d: 1.8,
            ..Params::default()
        });
        assert!(matches!(
            e,
            Err(Error::InvalidParams {
                name: "isolated_2d",
                ..
            })
        ));
        let e = run(Params {
            cap_radius: 1.5,
            ..Params::default()
        });
        assert!(matches!(
            e,
            Err(Error::InvalidParams {
                name: "cap_radius",
                ..
            })
        ));
        let e = run(Params {
            cone_half_angle: f64::NAN,
            ..Params::default()
        });
        assert!(matches!(
            e,
            Err(Error::InvalidParams {
                name: "cone_half_angle",
                ..
            })
        ));
        let e = detect(&nl, None, &k, &vol[1..], &Params::default(), &mut out);
        assert!(matches!(e, Err(Error::LengthMismatch { what: "vol", .. })));
    }
}
