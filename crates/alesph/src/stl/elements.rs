//! Wall elements of about Δ from a mesh whose facets are of any size.
//!
//! Every facet is cut exactly by a grid of cell `edge_refine · Δ` anchored at the origin (the
//! finest size wanted anywhere; clipped, not subdivided, so that each piece is the facet's part
//! in one cell, with its exact area and centroid). A piece is *sharp* when another piece within
//! Δ/2 faces more than `sharp_angle` away from it (an edge, a tight fillet, the two sides of a
//! thin sheet). The pieces are then gathered on the grid of cell Δ: a cell without a sharp piece
//! makes one element per group of pieces facing within `sharp_angle / 2` of the group's first;
//! a cell with one is gathered the same way on the fine grid instead. So a mesh much finer than
//! Δ (slivers included) gives elements of about Δ, a coarse one is cut to Δ, edges get the
//! finer elements the paper shows on the bucket's rims (Fig. 23), and a flat face aligned with
//! the grid gets exactly the elements of a box wall (`walls::box_3d`): its cell faces, centred.
//! With `edge_refine = 1/n` the fine grid nests in the coarse one, so a coarse element is the
//! facet's exact part in its cell; otherwise fine pieces are given to the coarse cell of their
//! centroid.
//!
//! An element made of pieces with areas `s_i` and unit normals `n_i` carries `S = Σ s_i n_i`:
//! its normal is `S / |S|` and its area `|S|`, so `Σ_k s_k n_k` over the elements equals the
//! mesh's exactly (zero for a closed surface, the discrete divergence theorem the wall terms
//! rely on); its area is then at most `1 − cos(sharp_angle / 2)` short of `Σ s_i`. Its
//! position is the area-weighted centroid of its pieces.

use super::topology::{cross, dot, norm, sub, Mesh};
use super::P3;
use crate::math::Vector;
use crate::walls::Element;
use std::collections::{BTreeMap, HashMap};

/// How the mesh becomes elements.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ElementParams {
    /// Element size Δ (the particle spacing).
    pub dx: f64,
    /// Pieces of a cell whose normals spread wider than this (degrees) are not merged into
    /// one element.
    pub sharp_angle: f64,
    /// Element size at sharp places, as a fraction of Δ (1: no refinement).
    pub edge_refine: f64,
    /// True when the fluid is outside the closed mesh (an obstacle, a bucket): the element
    /// normals, out of the fluid, then point into the mesh.
    pub fluid_outside: bool,
}

impl ElementParams {
    /// Defaults: sharp above 30°, half-size elements there.
    pub fn new(dx: f64, fluid_outside: bool) -> Self {
        ElementParams {
            dx,
            sharp_angle: 30.0,
            edge_refine: 0.5,
            fluid_outside,
        }
    }
}

struct Piece {
    pos: P3,
    normal: P3,
    area: f64,
    /// Faces more than `sharp_angle` away from a piece within Δ/2.
    sharp: bool,
}

/// The part of the convex planar polygon `poly` with `lo ≤ x_axis ≤ hi` (Sutherland–Hodgman).
fn clip_slab(poly: &[P3], axis: usize, lo: f64, hi: f64) -> Vec<P3> {
    let half = |poly: &[P3], keep: &dyn Fn(f64) -> bool, at: f64| -> Vec<P3> {
        let mut out = Vec::with_capacity(poly.len() + 2);
        for k in 0..poly.len() {
            let (p, q) = (poly[k], poly[(k + 1) % poly.len()]);
            let (ip, iq) = (keep(p[axis]), keep(q[axis]));
            if ip {
                out.push(p);
            }
            if ip != iq {
                let t = (at - p[axis]) / (q[axis] - p[axis]);
                let mut x = [0, 1, 2].map(|c| p[c] + t * (q[c] - p[c]));
                x[axis] = at;
                out.push(x);
            }
        }
        out
    };
    let below = half(poly, &|x| x <= hi, hi);
    half(&below, &|x| x >= lo, lo)
}

/// Area and centroid of a convex planar polygon (fanned from its first vertex).
fn area_centroid(poly: &[P3]) -> (f64, P3) {
    let (mut a, mut c) = (0.0, [0.0; 3]);
    for k in 1..poly.len().saturating_sub(1) {
        let t = 0.5 * norm(cross(sub(poly[k], poly[0]), sub(poly[k + 1], poly[0])));
        for d in 0..3 {
            c[d] += t * (poly[0][d] + poly[k][d] + poly[k + 1][d]) / 3.0;
        }
        a += t;
    }
    (a, if a > 0.0 { c.map(|x| x / a) } else { poly[0] })
}

/// The facet `c` cut exactly by the grid of cell `size` (anchored at the origin): one piece
/// per cell it crosses, with the exact area and centroid of the facet's part in that cell. A
/// facet lying in a grid plane is not cut across it (it belongs to the cell above).
fn split(c: [P3; 3], normal: P3, size: f64, out: &mut Vec<Piece>) {
    let mut polys = vec![c.to_vec()];
    for axis in 0..3 {
        let mut next = Vec::new();
        for p in polys {
            let (mn, mx) = p.iter().fold((f64::MAX, f64::MIN), |m, v| {
                (m.0.min(v[axis]), m.1.max(v[axis]))
            });
            let (k0, k1) = ((mn / size).floor() as i64, (mx / size).floor() as i64);
            if k0 == k1 || mn == mx {
                next.push(p);
                continue;
            }
            for k in k0..=k1 {
                let q = clip_slab(&p, axis, k as f64 * size, (k + 1) as f64 * size);
                if q.len() >= 3 {
                    next.push(q);
                }
            }
        }
        polys = next;
    }
    for p in polys {
        let (area, pos) = area_centroid(&p);
        if area > 0.0 {
            out.push(Piece {
                pos,
                normal,
                area,
                sharp: false,
            });
        }
    }
}

/// One element from pieces.
fn merge(ps: &[&Piece]) -> Element<3> {
    let mut s = [0.0; 3];
    let mut r = [0.0; 3];
    let mut a = 0.0;
    for p in ps {
        for k in 0..3 {
            s[k] += p.area * p.normal[k];
            r[k] += p.area * p.pos[k];
        }
        a += p.area;
    }
    let l = norm(s);
    Element {
        pos: Vector(r.map(|x| x / a)),
        normal: Vector(s.map(|x| x / l)),
        area: l,
    }
}

/// Groups of pieces by cell of size `size`, in cell order (deterministic).
fn by_cell<'a>(
    ps: impl Iterator<Item = &'a Piece>,
    size: f64,
) -> BTreeMap<[i64; 3], Vec<&'a Piece>> {
    let mut m: BTreeMap<[i64; 3], Vec<&Piece>> = BTreeMap::new();
    for p in ps {
        m.entry(p.pos.map(|x| (x / size).floor() as i64))
            .or_default()
            .push(p);
    }
    m
}

/// Pieces that face more than `sharp_angle` away from another piece within `radius`.
fn sharp_pieces(all: &[Piece], radius: f64, cos_sharp: f64) -> Vec<bool> {
    let cell = |x: &P3| x.map(|c| (c / radius).floor() as i64);
    let mut bins: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (i, q) in all.iter().enumerate() {
        bins.entry(cell(&q.pos)).or_default().push(i);
    }
    all.iter()
        .map(|q| {
            let c = cell(&q.pos);
            (0..27).any(|k| {
                let o = [k % 3, (k / 3) % 3, k / 9].map(|d| d as i64 - 1);
                bins.get(&[c[0] + o[0], c[1] + o[1], c[2] + o[2]])
                    .into_iter()
                    .flatten()
                    .any(|&j| {
                        norm(sub(all[j].pos, q.pos)) <= radius
                            && dot(all[j].normal, q.normal) < cos_sharp
                    })
            })
        })
        .collect()
}

/// Elements from the pieces of one cell: groups facing within the angle of their first.
fn gather(cell: &[&Piece], cos_half: f64, out: &mut Vec<Element<3>>) {
    let mut groups: Vec<Vec<&Piece>> = Vec::new();
    for q in cell {
        match groups
            .iter_mut()
            .find(|g| dot(g[0].normal, q.normal) >= cos_half)
        {
            Some(g) => g.push(q),
            None => groups.push(vec![q]),
        }
    }
    out.extend(groups.iter().map(|g| merge(g)));
}

/// The wall elements of `mesh` (closed, wound outward), normals out of the fluid.
pub fn elements(mesh: &Mesh, p: &ElementParams) -> Vec<Element<3>> {
    let sign = if p.fluid_outside { -1.0 } else { 1.0 };
    let fine = p.dx * p.edge_refine.min(1.0);
    let mut all = Vec::new();
    for t in &mesh.triangles {
        let n = mesh.normal(t).map(|x| sign * x);
        split(mesh.corners(t), n, fine, &mut all);
    }
    let sharp = sharp_pieces(&all, 0.5 * p.dx, p.sharp_angle.to_radians().cos());
    for (q, s) in all.iter_mut().zip(sharp) {
        q.sharp = s;
    }
    let cos_half = (0.5 * p.sharp_angle).to_radians().cos();
    let mut out = Vec::new();
    for (_, cell) in by_cell(all.iter(), p.dx) {
        if cell.iter().any(|q| q.sharp) {
            for (_, sub_cell) in by_cell(cell.into_iter(), fine) {
                gather(&sub_cell, cos_half, &mut out);
            }
        } else {
            gather(&cell, cos_half, &mut out);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::topology::tests::cube;
    use super::*;

    #[test]
    fn a_cube_gives_its_area_a_closed_sum_and_finer_edges() {
        let (m, _) = Mesh::from_soup(&cube(1.0)).unwrap();
        let e = elements(&m, &ElementParams::new(0.1, true));
        let area: f64 = e.iter().map(|e| e.area).sum();
        assert!((area - 6.0).abs() < 1e-12, "{area}");
        let mut s = [0.0; 3];
        for el in &e {
            for k in 0..3 {
                s[k] += el.area * el.normal.0[k];
            }
        }
        assert!(norm(s) < 1e-12, "{s:?}");
        // Fluid outside: normals into the cube.
        for el in &e {
            let c = el.pos.0.map(|x| x - 0.5);
            assert!(dot(c, el.normal.0) < 0.0);
        }
        // Interior of each face: 8 × 8 elements of Δ² (cells of Δ = 0.1 on [0.1, 0.9]); the
        // cells along the cube's edges, within Δ/2 of another face, are cut in four.
        let near_edge = |e: &Element<3>| {
            e.pos
                .0
                .iter()
                .filter(|&&x| !(0.1..0.9).contains(&x))
                .count()
                >= 2
        };
        let (edge, inner): (Vec<&Element<3>>, Vec<&Element<3>>) =
            e.iter().partition(|e| near_edge(e));
        let spread = |v: &[&Element<3>], a: f64| {
            v.iter()
                .map(|e| e.area / a)
                .fold((f64::MAX, 0.0f64), |m, x| (m.0.min(x), m.1.max(x)))
        };
        // The facets' exact parts in each cell: the box wall's elements.
        assert_eq!(inner.len(), 6 * 64);
        let (lo, hi) = spread(&inner, 0.01);
        assert!(
            (lo - 1.0).abs() < 1e-9 && (hi - 1.0).abs() < 1e-9,
            "{lo} {hi}"
        );
        assert_eq!(edge.len(), 6 * 36 * 4);
        let (lo, hi) = spread(&edge, 0.0025);
        assert!(
            (lo - 1.0).abs() < 1e-9 && (hi - 1.0).abs() < 1e-9,
            "{lo} {hi}"
        );
        // Without refinement, exactly `walls::box_3d` (as a set: the order differs).
        let coarse = ElementParams {
            edge_refine: 1.0,
            ..ElementParams::new(0.1, false)
        };
        let key = |e: &Element<3>| {
            let r = |x: f64| (x * 1e9).round() as i64;
            (e.pos.0.map(r), e.normal.0.map(r), r(e.area))
        };
        let mut a: Vec<_> = elements(&m, &coarse).iter().map(key).collect();
        let mut b: Vec<_> = crate::walls::box_3d(Vector([0.0; 3]), Vector([1.0; 3]), true, 0.1)
            .iter()
            .map(key)
            .collect();
        a.sort();
        b.sort();
        assert_eq!(a, b);
    }
}
