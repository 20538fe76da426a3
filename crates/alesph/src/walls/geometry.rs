//! Wall elements from simple geometry at spacing Δ.
//!
//! Every face (a 2D segment, a 3D rectangle or triangle) is split into equal pieces no larger
//! than Δ; each piece is one element at its centroid, with the face's normal and the piece's
//! exact area. No element sits on a corner or an edge: a corner is where the last element of one
//! face meets the first of the next, each keeping its own face's normal. Hence, for a closed
//! surface, `Σ_k s_k = ` the exact surface area and `Σ_k s_k n_k = 0` to rounding (the discrete
//! divergence theorem the boundary-integral identity relies on). A box aligned with a lattice of
//! spacing Δ puts the elements at the centres of the lattice cells' faces, half a spacing from
//! the nearest particles.

use crate::math::Vector;

/// One wall element before motion: position, unit normal (out of the fluid) and area.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Element<const D: usize> {
    /// Position on the surface.
    pub pos: Vector<D>,
    /// Unit normal, out of the fluid.
    pub normal: Vector<D>,
    /// Area (length in 2D).
    pub area: f64,
}

/// Pieces per face edge of length `len`: the fewest with size ≤ `dx` (at least one).
fn pieces(len: f64, dx: f64) -> usize {
    ((len / dx) * (1.0 - 1e-9)).ceil().max(1.0) as usize
}

/// Elements of a 2D polyline through `vertices` (closed when `closed`), with the fluid on the
/// **left** of the direction of travel: the normal out of the fluid is the right-hand normal
/// `(t_y, −t_x)`. A counter-clockwise polygon therefore holds fluid inside, a clockwise one
/// keeps fluid outside.
pub fn polyline_2d(vertices: &[Vector<2>], closed: bool, dx: f64) -> Vec<Element<2>> {
    let mut out = Vec::new();
    let m = vertices.len();
    let edges = if closed { m } else { m.saturating_sub(1) };
    for e in 0..edges {
        let (a, b) = (vertices[e], vertices[(e + 1) % m]);
        let d = b - a;
        let len = d.norm();
        if len == 0.0 {
            continue;
        }
        let n = pieces(len, dx);
        let normal = Vector([d.0[1] / len, -d.0[0] / len]);
        for s in 0..n {
            out.push(Element {
                pos: a + d * ((s as f64 + 0.5) / n as f64),
                normal,
                area: len / n as f64,
            });
        }
    }
    out
}

/// Elements of the rectangle `[lo, hi]` in 2D; `fluid_inside` chooses the side of the fluid
/// (a tank, or an obstacle with fluid around it).
pub fn box_2d(lo: Vector<2>, hi: Vector<2>, fluid_inside: bool, dx: f64) -> Vec<Element<2>> {
    let mut v = vec![
        lo,
        Vector([hi.0[0], lo.0[1]]),
        hi,
        Vector([lo.0[0], hi.0[1]]),
    ];
    if !fluid_inside {
        v.reverse();
    }
    polyline_2d(&v, true, dx)
}

/// Elements of a parallelogram `origin + a e1 + b e2`, `a, b ∈ [0, 1]`, with the given unit
/// normal out of the fluid.
fn parallelogram(
    origin: Vector<3>,
    e1: Vector<3>,
    e2: Vector<3>,
    normal: Vector<3>,
    dx: f64,
    out: &mut Vec<Element<3>>,
) {
    let (n1, n2) = (pieces(e1.norm(), dx), pieces(e2.norm(), dx));
    let area = cross(e1, e2).norm() / (n1 * n2) as f64;
    for a in 0..n1 {
        for b in 0..n2 {
            let pos =
                origin + e1 * ((a as f64 + 0.5) / n1 as f64) + e2 * ((b as f64 + 0.5) / n2 as f64);
            out.push(Element { pos, normal, area });
        }
    }
}

/// Elements of the axis-aligned box `[lo, hi]` in 3D; `fluid_inside` as in [`box_2d`].
pub fn box_3d(lo: Vector<3>, hi: Vector<3>, fluid_inside: bool, dx: f64) -> Vec<Element<3>> {
    let mut out = Vec::new();
    let l = hi - lo;
    let sign = if fluid_inside { 1.0 } else { -1.0 };
    for a in 0..3 {
        let (b, c) = ((a + 1) % 3, (a + 2) % 3);
        let e1 = Vector::<3>::unit(b) * l.0[b];
        let e2 = Vector::<3>::unit(c) * l.0[c];
        // Face at lo (outward normal −e_a) and at hi (+e_a).
        parallelogram(lo, e1, e2, Vector::unit(a) * -sign, dx, &mut out);
        let mut o = lo;
        o.0[a] = hi.0[a];
        parallelogram(o, e1, e2, Vector::unit(a) * sign, dx, &mut out);
    }
    out
}

fn cross(a: Vector<3>, b: Vector<3>) -> Vector<3> {
    Vector([
        a.0[1] * b.0[2] - a.0[2] * b.0[1],
        a.0[2] * b.0[0] - a.0[0] * b.0[2],
        a.0[0] * b.0[1] - a.0[1] * b.0[0],
    ])
}

/// Elements of a triangle, split into `n²` congruent triangles (`n` pieces per edge, the
/// longest edge ≤ Δ per piece), each an element at its centroid with area `A/n²`.
fn triangle(
    a: Vector<3>,
    b: Vector<3>,
    c: Vector<3>,
    normal: Vector<3>,
    dx: f64,
    out: &mut Vec<Element<3>>,
) {
    let longest = (b - a).norm().max((c - b).norm()).max((a - c).norm());
    let n = pieces(longest, dx);
    let area = 0.5 * cross(b - a, c - a).norm() / (n * n) as f64;
    let (u, v) = ((b - a) * (1.0 / n as f64), (c - a) * (1.0 / n as f64));
    let p = |i: usize, j: usize| a + u * i as f64 + v * j as f64;
    for i in 0..n {
        for j in 0..n - i {
            let up = (p(i, j) + p(i + 1, j) + p(i, j + 1)) * (1.0 / 3.0);
            out.push(Element {
                pos: up,
                normal,
                area,
            });
            if i + j + 2 <= n {
                let down = (p(i + 1, j) + p(i + 1, j + 1) + p(i, j + 1)) * (1.0 / 3.0);
                out.push(Element {
                    pos: down,
                    normal,
                    area,
                });
            }
        }
    }
}

/// Elements of a planar polygon in 3D whose vertices run **counter-clockwise seen from the
/// fluid**, so that the normal out of the fluid is minus the right-hand (Newell) normal. The
/// polygon is fanned into triangles from its first vertex (convex or star-shaped from it).
/// `None` when the vertices span no area.
pub fn planar_polygon(vertices: &[Vector<3>], dx: f64) -> Option<Vec<Element<3>>> {
    let mut nrm = Vector::<3>::ZERO;
    for k in 0..vertices.len() {
        nrm += cross(vertices[k], vertices[(k + 1) % vertices.len()]);
    }
    let len = nrm.norm();
    if vertices.len() < 3 || len.is_nan() || len <= 0.0 {
        return None;
    }
    let normal = nrm * (-1.0 / len);
    let mut out = Vec::new();
    for k in 1..vertices.len() - 1 {
        triangle(
            vertices[0],
            vertices[k],
            vertices[k + 1],
            normal,
            dx,
            &mut out,
        );
    }
    Some(out)
}

/// Elements of a 2D slot of `width` through `centre`, normal to the unit `direction` that
/// points into the fluid (normal out of the fluid: `−direction`); pieces of at most Δ.
pub fn slot_2d(centre: Vector<2>, direction: Vector<2>, width: f64, dx: f64) -> Vec<Element<2>> {
    // Travel along τ = (d_y, −d_x): the right-hand normal (τ_y, −τ_x) is −d.
    let tau = Vector([direction.0[1], -direction.0[0]]);
    let a = centre - tau * (0.5 * width);
    let b = centre + tau * (0.5 * width);
    polyline_2d(&[a, b], false, dx)
}

/// Elements of a 3D disc of `diameter` centred at `centre`, normal to the unit `direction`
/// that points into the fluid (normal out of the fluid: `−direction`): rings of width at most
/// Δ, each cut into equal sectors no longer than Δ along the ring's mid-circle, one element at
/// each sector's mid-radius and mid-angle with the sector's exact area (so `Σ s` is the disc's
/// area to rounding). Each ring has a multiple of 4 sectors, so that sector edges lie on the
/// two planes through the disc's axis along its in-plane basis (for an axis along a
/// coordinate axis, the coordinate planes): a symmetry plane there cuts the disc into whole
/// elements, half (or a quarter) of its area exactly.
pub fn disc_3d(centre: Vector<3>, direction: Vector<3>, diameter: f64, dx: f64) -> Vec<Element<3>> {
    let d = direction;
    // Any unit vector not parallel to d gives the disc's in-plane basis.
    let helper = if d.0[0].abs() < 0.9 {
        Vector([1.0, 0.0, 0.0])
    } else {
        Vector([0.0, 1.0, 0.0])
    };
    let e1 = {
        let c = cross(d, helper);
        c * (1.0 / c.norm())
    };
    let e2 = cross(d, e1);
    let radius = 0.5 * diameter;
    let rings = pieces(radius, dx);
    let dr = radius / rings as f64;
    let mut out = Vec::new();
    for k in 0..rings {
        let (r0, r1) = (k as f64 * dr, (k + 1) as f64 * dr);
        let rm = 0.5 * (r0 + r1);
        let n = pieces(2.0 * std::f64::consts::PI * rm, dx).div_ceil(4) * 4;
        let area = std::f64::consts::PI * (r1 * r1 - r0 * r0) / n as f64;
        for j in 0..n {
            let th = 2.0 * std::f64::consts::PI * (j as f64 + 0.5) / n as f64;
            let (s, c) = th.sin_cos();
            out.push(Element {
                pos: centre + e1 * (rm * c) + e2 * (rm * s),
                normal: d * -1.0,
                area,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nozzle_faces_have_the_exact_area_and_face_out_of_the_fluid() {
        let d2 = Vector([0.6, -0.8]);
        let s = slot_2d(Vector([1.0, 2.0]), d2, 0.3, 0.05);
        assert_eq!(s.len(), 6);
        let len: f64 = s.iter().map(|e| e.area).sum();
        assert!((len - 0.3).abs() < 1e-14);
        for e in &s {
            assert!((e.normal + d2).norm() < 1e-15);
            assert!((e.pos - Vector([1.0, 2.0])).dot(&d2).abs() < 1e-14);
        }
        let d3 = Vector([0.0, 0.0, -1.0]);
        let c = disc_3d(Vector([0.1, 0.2, 0.3]), d3, 0.03, 0.003);
        let area: f64 = c.iter().map(|e| e.area).sum();
        assert!((area - std::f64::consts::PI * 0.015 * 0.015).abs() < 1e-15);
        for e in &c {
            assert!((e.normal - Vector([0.0, 0.0, 1.0])).norm() < 1e-15);
            assert!((e.pos.0[2] - 0.3).abs() < 1e-15);
            let r = ((e.pos.0[0] - 0.1).powi(2) + (e.pos.0[1] - 0.2).powi(2)).sqrt();
            assert!(r < 0.015);
        }
        // Sector edges on the planes x = 0.1 and y = 0.2 through the axis: no element
        // centre on them, and each side holds half the area.
        let right: f64 = c.iter().filter(|e| e.pos.0[0] > 0.1).map(|e| e.area).sum();
        let front: f64 = c.iter().filter(|e| e.pos.0[1] > 0.2).map(|e| e.area).sum();
        assert!(c
            .iter()
            .all(|e| (e.pos.0[0] - 0.1).abs() > 1e-6 && (e.pos.0[1] - 0.2).abs() > 1e-6));
        assert!((right - 0.5 * area).abs() < 1e-15 && (front - 0.5 * area).abs() < 1e-15);
        // Elements no larger than about Δ²: sectors of width ≤ Δ and arc ≤ Δ.
        assert!(
            c.iter().all(|e| e.area <= 0.003 * 0.003 * 1.6),
            "{}",
            c.len()
        );
    }
}
