//! Wall elements of about Δ from a mesh whose facets are of any size.
//!
//! Every facet is cut into `n²` congruent pieces no larger than `edge_refine · Δ` (the finest
//! size wanted anywhere), each with its centroid, normal and exact area. The pieces are then
//! gathered on a grid of cell Δ: where every piece of a cell faces within `sharp_angle / 2` of
//! the cell's mean, they make one element; elsewhere (a sharp edge, a tight fillet, the two
//! sides of a thin sheet) the cell is gathered on a grid of cell `edge_refine · Δ` instead,
//! and there into groups whose normals lie within `sharp_angle` of the group's first. So a
//! mesh much finer than Δ (slivers included) gives elements of about Δ, a coarse one is split
//! to Δ, and edges get the finer elements the paper shows on the bucket's rims (Fig. 23).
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

fn pieces(len: f64, size: f64) -> usize {
    ((len / size) * (1.0 - 1e-9)).ceil().max(1.0) as usize
}

/// The facet `c` cut into congruent triangles of edge at most `size`.
fn split(c: [P3; 3], normal: P3, size: f64, out: &mut Vec<Piece>) {
    let longest = (0..3)
        .map(|k| norm(sub(c[(k + 1) % 3], c[k])))
        .fold(0.0, f64::max);
    let n = pieces(longest, size);
    let area = 0.5 * norm(cross(sub(c[1], c[0]), sub(c[2], c[0]))) / (n * n) as f64;
    let u = sub(c[1], c[0]).map(|x| x / n as f64);
    let v = sub(c[2], c[0]).map(|x| x / n as f64);
    let p = |i: f64, j: f64| [0, 1, 2].map(|k| c[0][k] + u[k] * i + v[k] * j);
    for i in 0..n {
        for j in 0..n - i {
            let (i, j) = (i as f64, j as f64);
            // The up triangle (i, j), (i+1, j), (i, j+1): centroid at (i + 1/3, j + 1/3).
            out.push(Piece {
                pos: p(i + 1.0 / 3.0, j + 1.0 / 3.0),
                normal,
                area,
                sharp: false,
            });
            if i + j + 2.0 <= n as f64 {
                out.push(Piece {
                    pos: p(i + 2.0 / 3.0, j + 2.0 / 3.0),
                    normal,
                    area,
                    sharp: false,
                });
            }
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
        // Interior of each face: 8 × 8 elements of about Δ² (cells of Δ = 0.1 on
        // [0.1, 0.9]; the pieces, assigned to cells by centroid, do not tile them exactly);
        // the cells along the cube's edges, within Δ/2 of another face, are cut in four.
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
        // Sizes within the granularity of the pieces (about 17 to a cell): 0.71–1.43.
        assert_eq!(inner.len(), 6 * 64);
        let (lo, hi) = spread(&inner, 0.01);
        assert!(lo > 0.6 && hi < 1.5, "{lo} {hi}");
        assert_eq!(edge.len(), 6 * 36 * 4);
        let (lo, hi) = spread(&edge, 0.0025);
        assert!(lo > 0.6 && hi < 1.5, "{lo} {hi}");
    }
}
