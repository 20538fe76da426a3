//! Sheets thinner than the kernel support: from each wall element a ray runs into the solid
//! (along the element's normal, out of the fluid) and the first facet it meets closer than the
//! support is the other side of a sheet wetted on both sides. A particle on one side would then
//! find particles of the other side inside its support, through the wall, which the
//! boundary-integral terms cannot close.

use super::topology::{cross, dot, sub, Mesh};
use super::P3;
use crate::walls::Element;
use std::collections::HashMap;

/// The thinnest place found: the element, the facet on the far side, the thickness, and how
/// many elements lie on sheets thinner than `support`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Thin {
    /// Index of the element.
    pub element: usize,
    /// Facet on the far side.
    pub facet: usize,
    /// Distance through the solid.
    pub thickness: f64,
    /// Elements on sheets thinner than the support.
    pub count: usize,
}

/// Möller–Trumbore: the distance along the unit `d` from `o` to facet `c`, if it is hit.
fn hit(o: P3, d: P3, c: &[P3; 3]) -> Option<f64> {
    let (e1, e2) = (sub(c[1], c[0]), sub(c[2], c[0]));
    let pv = cross(d, e2);
    let det = dot(e1, pv);
    if det == 0.0 {
        return None;
    }
    let tv = sub(o, c[0]);
    let u = dot(tv, pv) / det;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let qv = cross(tv, e1);
    let v = dot(d, qv) / det;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    Some(dot(e2, qv) / det)
}

/// The thinnest sheet under `elements` (normals out of the fluid) among those thinner than
/// `support`, or `None`. `mesh` is in the elements' coordinates.
pub fn thinnest(mesh: &Mesh, elements: &[Element<3>], support: f64) -> Option<Thin> {
    // Facets binned on a grid of cell `support`: a ray of that length spans at most two
    // cells per axis.
    let cell = |x: f64| (x / support).floor() as i64;
    let mut bins: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (f, t) in mesh.triangles.iter().enumerate() {
        let c = mesh.corners(t);
        let lo = [0, 1, 2].map(|k| cell(c[0][k].min(c[1][k]).min(c[2][k])));
        let hi = [0, 1, 2].map(|k| cell(c[0][k].max(c[1][k]).max(c[2][k])));
        for i in lo[0]..=hi[0] {
            for j in lo[1]..=hi[1] {
                for k in lo[2]..=hi[2] {
                    bins.entry([i, j, k]).or_default().push(f);
                }
            }
        }
    }
    // Hits closer than this are the element's own facet (merged elements sit slightly off
    // a curved surface).
    let own = 1e-3 * support;
    let mut best: Option<Thin> = None;
    let mut count = 0;
    let mut seen = Vec::new();
    for (e, el) in elements.iter().enumerate() {
        let (o, d) = (el.pos.0, el.normal.0);
        let end = [0, 1, 2].map(|k| o[k] + support * d[k]);
        let lo = [0, 1, 2].map(|k| cell(o[k].min(end[k])));
        let hi = [0, 1, 2].map(|k| cell(o[k].max(end[k])));
        seen.clear();
        for i in lo[0]..=hi[0] {
            for j in lo[1]..=hi[1] {
                for k in lo[2]..=hi[2] {
                    seen.extend(bins.get(&[i, j, k]).into_iter().flatten());
                }
            }
        }
        seen.sort_unstable();
        seen.dedup();
        let mut nearest: Option<(f64, usize)> = None;
        for &f in &seen {
            if let Some(t) = hit(o, d, &mesh.corners(&mesh.triangles[f])) {
                if t > own && t < support && nearest.is_none_or(|(b, _)| t < b) {
                    nearest = Some((t, f));
                }
            }
        }
        if let Some((t, f)) = nearest {
            count += 1;
            if best.is_none_or(|b| t < b.thickness) {
                best = Some(Thin {
                    element: e,
                    facet: f,
                    thickness: t,
                    count: 0,
                });
            }
        }
    }
    best.map(|b| Thin { count, ..b })
}
