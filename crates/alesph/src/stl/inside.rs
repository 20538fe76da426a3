//! Inside or outside a closed, outward-wound mesh: the winding number along a ray.
//!
//! The ray runs from the point along +x. Each facet it crosses counts +1 when the ray leaves
//! the solid through it (the facet's normal has a positive x part) and −1 when it enters; the
//! sum is 1 inside and 0 outside (a cavity, wound inward, cancels its shell). A ray through an
//! edge or a vertex is the case that breaks naive parity tests; here the crossing test in the
//! (y, z) plane is made exact by simulation of simplicity: the point is taken as moved by
//! `(ε, ε²)` in (y, z), so that it never lies on a projected edge, and each edge's test is
//! evaluated from its end points in one canonical order, so the two facets that share the edge
//! see bit-identical values of opposite sign. Each point of the plane is then in exactly one of
//! the projected facets that meet at an edge or a vertex, and the count is exact.

use super::topology::Mesh;
use super::P3;

/// A point-in-solid test over a mesh, with the facets binned on a grid in (y, z).
#[derive(Clone, Debug)]
pub struct Inside {
    /// Per kept facet: the three vertices' ids and positions.
    facets: Vec<([u32; 3], [P3; 3])>,
    lo: [f64; 2],
    cell: [f64; 2],
    cells: [usize; 2],
    /// Facet indices per cell, row-major in (y, z).
    bins: Vec<Vec<u32>>,
    x_max: f64,
}

/// `(b − a) × (p − a)` in the (y, z) plane.
fn orient(a: &P3, b: &P3, p: [f64; 2]) -> f64 {
    (b[1] - a[1]) * (p[1] - a[2]) - (b[2] - a[2]) * (p[0] - a[1])
}

/// The side of the directed edge `u → v` that the perturbed point lies on: +1, −1, or 0 when
/// the edge projects onto a point (the facet then projects onto a segment and holds nothing).
fn side(ids: (u32, u32), u: &P3, v: &P3, p: [f64; 2]) -> i8 {
    // Canonical order: the lower vertex id first, the sign restored after.
    let (a, b, s) = if ids.0 < ids.1 { (u, v, 1) } else { (v, u, -1) };
    let e = orient(a, b, p);
    let sign = if e != 0.0 {
        e.signum()
    } else {
        // p + (ε, ε²): the derivatives of `orient` along y, then along z.
        let dy = -(b[2] - a[2]);
        let dz = b[1] - a[1];
        if dy != 0.0 {
            dy.signum()
        } else if dz != 0.0 {
            dz.signum()
        } else {
            return 0;
        }
    };
    s * sign as i8
}

impl Inside {
    /// The test for `mesh` (closed and wound outward, as [`Mesh::from_soup`] makes it).
    pub fn new(mesh: &Mesh) -> Self {
        let facets: Vec<([u32; 3], [P3; 3])> = mesh
            .triangles
            .iter()
            .map(|t| (*t, mesh.corners(t)))
            .collect();
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        let mut x_max = f64::NEG_INFINITY;
        for (_, c) in &facets {
            for p in c {
                for a in 0..2 {
                    lo[a] = lo[a].min(p[a + 1]);
                    hi[a] = hi[a].max(p[a + 1]);
                }
                x_max = x_max.max(p[0]);
            }
        }
        // About one facet per cell along each axis of the grid.
        let per_axis = ((facets.len() as f64).sqrt().ceil() as usize).clamp(1, 1024);
        let cell = [0, 1].map(|a| ((hi[a] - lo[a]) / per_axis as f64).max(f64::MIN_POSITIVE));
        let mut t = Inside {
            facets,
            lo,
            cell,
            cells: [per_axis; 2],
            bins: vec![Vec::new(); per_axis * per_axis],
            x_max,
        };
        for (f, (_, c)) in t.facets.iter().enumerate() {
            let (mut a, mut b) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for p in c {
                for k in 0..2 {
                    a[k] = a[k].min(p[k + 1]);
                    b[k] = b[k].max(p[k + 1]);
                }
            }
            let (i0, j0) = t.cell_of(a);
            let (i1, j1) = t.cell_of(b);
            for i in i0..=i1 {
                for j in j0..=j1 {
                    t.bins[i * t.cells[1] + j].push(f as u32);
                }
            }
        }
        t
    }

    fn cell_of(&self, p: [f64; 2]) -> (usize, usize) {
        let c = |k: usize| {
            (((p[k] - self.lo[k]) / self.cell[k]).floor().max(0.0) as usize).min(self.cells[k] - 1)
        };
        (c(0), c(1))
    }

    /// The winding number of the mesh about `x` (1 inside, 0 outside an outward mesh).
    pub fn winding(&self, x: P3) -> i32 {
        let p = [x[1], x[2]];
        if x[0] > self.x_max {
            return 0;
        }
        let (i, j) = self.cell_of(p);
        let mut w = 0;
        for &f in &self.bins[i * self.cells[1] + j] {
            let (ids, c) = &self.facets[f as usize];
            let s0 = side((ids[0], ids[1]), &c[0], &c[1], p);
            let s1 = side((ids[1], ids[2]), &c[1], &c[2], p);
            let s2 = side((ids[2], ids[0]), &c[2], &c[0], p);
            if s0 == 0 || s0 != s1 || s1 != s2 {
                continue;
            }
            // The crossing's x on the facet's plane; the ray counts facets ahead of x.
            let n = super::topology::cross(
                super::topology::sub(c[1], c[0]),
                super::topology::sub(c[2], c[0]),
            );
            let xc = c[0][0] - (n[1] * (p[0] - c[0][1]) + n[2] * (p[1] - c[0][2])) / n[0];
            if xc > x[0] {
                w += s0 as i32;
            }
        }
        w
    }

    /// True when `x` lies inside the solid.
    pub fn contains(&self, x: P3) -> bool {
        self.winding(x) > 0
    }
}

#[cfg(test)]
mod tests {
    use super::super::topology::tests::cube;
    use super::*;

    #[test]
    fn rays_through_edges_and_vertices_count_once() {
        let (m, _) = Mesh::from_soup(&cube(1.0)).unwrap();
        let t = Inside::new(&m);
        // On the cube's face diagonals and its edges' projections: ties everywhere.
        for y in [0.0, 0.25, 0.5, 1.0 / 3.0, 0.75, 1.0] {
            for z in [0.0, 0.25, 0.5, 0.75, 1.0] {
                // A point on a face counts as moved by (ε, ε²): inside at y = 0 or z = 0.
                let interior = (0.0..1.0).contains(&y) && (0.0..1.0).contains(&z);
                assert_eq!(t.contains([0.5, y, z]), interior, "{y} {z}");
                assert!(!t.contains([-0.5, y, z]) && !t.contains([1.5, y, z]));
            }
        }
        // The diagonal y = z through the two facets of each face: counted once.
        assert_eq!(t.winding([0.5, 0.5, 0.5]), 1);
        assert_eq!(t.winding([-1.0, 0.5, 0.5]), 0);
    }
}
