//! A closed, consistently oriented triangle mesh from an STL soup.
//!
//! Vertices are welded where their coordinates are equal (STL stores each facet's vertices
//! separately, in `f32` for binary files, so shared vertices repeat bit for bit). The checks,
//! each with its own error: finite coordinates, no zero-area facet, no repeated facet, every
//! edge shared by exactly two facets (closed and manifold). The orientation is then made
//! consistent by a flood over the edges (a facet that traverses a shared edge in the same
//! direction as its neighbour is turned), each connected shell is turned outward (positive
//! enclosed volume), and a shell nested inside an odd number of others (a cavity) is turned
//! inward, so that every normal by the right-hand rule points out of the solid.

use super::inside::Inside;
use super::{Problem, P3};
use std::collections::HashMap;

pub(crate) fn sub(a: P3, b: P3) -> P3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(crate) fn cross(a: P3, b: P3) -> P3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

pub(crate) fn dot(a: P3, b: P3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub(crate) fn norm(a: P3) -> f64 {
    dot(a, a).sqrt()
}

/// A closed triangle mesh whose facets, by the right-hand rule, face out of the solid.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    /// Welded vertices.
    pub vertices: Vec<P3>,
    /// Facets as vertex indices, in file order, wound outward.
    pub triangles: Vec<[u32; 3]>,
}

/// What building the mesh found and did.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MeshInfo {
    /// Facets.
    pub facets: usize,
    /// Distinct vertices after welding.
    pub vertices: usize,
    /// Connected shells.
    pub shells: usize,
    /// Facets whose winding in the file was turned (inconsistent or inward orientation).
    pub flipped: usize,
}

impl Mesh {
    /// The mesh of a triangle soup, checked and oriented (see the module's documentation).
    pub fn from_soup(soup: &[[P3; 3]]) -> Result<(Mesh, MeshInfo), Problem> {
        if soup.is_empty() {
            return Err(Problem::Empty);
        }
        // Weld: equal coordinates are one vertex (−0 and +0 alike).
        let key = |p: &P3| p.map(|x| if x == 0.0 { 0u64 } else { x.to_bits() });
        let mut index: HashMap<[u64; 3], u32> = HashMap::new();
        let mut vertices = Vec::new();
        let mut triangles = Vec::with_capacity(soup.len());
        for (f, t) in soup.iter().enumerate() {
            if t.iter().flatten().any(|x| !x.is_finite()) {
                return Err(Problem::NotFinite { facet: f });
            }
            let ids = t.map(|p| {
                *index.entry(key(&p)).or_insert_with(|| {
                    vertices.push(p);
                    (vertices.len() - 1) as u32
                })
            });
            let longest = (0..3)
                .map(|k| norm(sub(t[(k + 1) % 3], t[k])))
                .fold(0.0, f64::max);
            let twice_area = norm(cross(sub(t[1], t[0]), sub(t[2], t[0])));
            if ids[0] == ids[1]
                || ids[1] == ids[2]
                || ids[0] == ids[2]
                || twice_area <= 1e-12 * longest * longest
            {
                return Err(Problem::Degenerate {
                    facet: f,
                    vertices: *t,
                });
            }
            triangles.push(ids);
        }
        let mut seen: HashMap<[u32; 3], usize> = HashMap::new();
        for (f, t) in triangles.iter().enumerate() {
            let mut s = *t;
            s.sort_unstable();
            if let Some(first) = seen.insert(s, f) {
                return Err(Problem::Duplicate { facet: f, first });
            }
        }
        let mut mesh = Mesh {
            vertices,
            triangles,
        };
        let edges = mesh.edges();
        let open: Vec<_> = edges.iter().filter(|(_, fs)| fs.len() == 1).collect();
        if let Some((e, fs)) = open.iter().min_by_key(|(_, fs)| fs[0]) {
            return Err(Problem::OpenEdge {
                edge: [mesh.vertices[e.0 as usize], mesh.vertices[e.1 as usize]],
                facet: fs[0].0,
                count: open.len(),
            });
        }
        if let Some((e, fs)) = edges
            .iter()
            .filter(|(_, fs)| fs.len() > 2)
            .min_by_key(|(_, fs)| fs[0])
        {
            return Err(Problem::NonManifoldEdge {
                edge: [mesh.vertices[e.0 as usize], mesh.vertices[e.1 as usize]],
                facets: fs.iter().map(|f| f.0).collect(),
            });
        }
        let (turn, shell) = orient(&mesh, &edges)?;
        for (t, &flip) in mesh.triangles.iter_mut().zip(&turn) {
            if flip {
                t.swap(1, 2);
            }
        }
        let shells = shell.iter().max().map_or(0, |s| s + 1);
        // Outward shells: each with a positive enclosed volume, then cavities turned inward.
        let mut flip_shell = vec![false; shells];
        let volume = |m: &Mesh, s: usize| -> f64 {
            m.triangles
                .iter()
                .zip(&shell)
                .filter(|(_, &k)| k == s)
                .map(|(t, _)| m.signed_volume(t))
                .sum()
        };
        for s in 0..shells {
            flip_shell[s] = volume(&mesh, s) < 0.0;
        }
        mesh.flip_shells(&shell, &flip_shell);
        if shells > 1 {
            let mut depth = vec![0usize; shells];
            let parts: Vec<Mesh> = (0..shells).map(|s| mesh.shell(&shell, s)).collect();
            let tests: Vec<Inside> = parts.iter().map(Inside::new).collect();
            for (s, part) in parts.iter().enumerate() {
                let t = part.triangles[0];
                let c = part.centroid(&t);
                depth[s] = (0..shells)
                    .filter(|&o| o != s && tests[o].contains(c))
                    .count();
            }
            let cavity: Vec<bool> = depth.iter().map(|d| d % 2 == 1).collect();
            mesh.flip_shells(&shell, &cavity);
            for s in 0..shells {
                flip_shell[s] ^= cavity[s];
            }
        }
        let flipped = turn
            .iter()
            .zip(&shell)
            .filter(|(&t, &s)| t ^ flip_shell[s])
            .count();
        let info = MeshInfo {
            facets: mesh.triangles.len(),
            vertices: mesh.vertices.len(),
            shells,
            flipped,
        };
        Ok((mesh, info))
    }

    /// The corners of facet `t`.
    pub fn corners(&self, t: &[u32; 3]) -> [P3; 3] {
        t.map(|i| self.vertices[i as usize])
    }

    fn centroid(&self, t: &[u32; 3]) -> P3 {
        let [a, b, c] = self.corners(t);
        [0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0)
    }

    /// `(1/6) a · (b × c)`: the facet's share of the enclosed volume.
    fn signed_volume(&self, t: &[u32; 3]) -> f64 {
        let [a, b, c] = self.corners(t);
        dot(a, cross(b, c)) / 6.0
    }

    /// The enclosed volume (positive for an outward mesh).
    pub fn volume(&self) -> f64 {
        self.triangles.iter().map(|t| self.signed_volume(t)).sum()
    }

    /// The surface area.
    pub fn area(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = self.corners(t);
                0.5 * norm(cross(sub(b, a), sub(c, a)))
            })
            .sum()
    }

    /// The outward unit normal of facet `t` by the right-hand rule.
    pub fn normal(&self, t: &[u32; 3]) -> P3 {
        let [a, b, c] = self.corners(t);
        let n = cross(sub(b, a), sub(c, a));
        let l = norm(n);
        n.map(|x| x / l)
    }

    /// Each undirected edge `(lo, hi)` with its facets and whether each runs it `lo → hi`.
    pub(crate) fn edges(&self) -> HashMap<(u32, u32), Vec<(usize, bool)>> {
        let mut e: HashMap<(u32, u32), Vec<(usize, bool)>> = HashMap::new();
        for (f, t) in self.triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                e.entry((a.min(b), a.max(b))).or_default().push((f, a < b));
            }
        }
        e
    }

    fn flip_shells(&mut self, shell: &[usize], flip: &[bool]) {
        for (t, &s) in self.triangles.iter_mut().zip(shell) {
            if flip[s] {
                t.swap(1, 2);
            }
        }
    }

    fn shell(&self, shell: &[usize], s: usize) -> Mesh {
        Mesh {
            vertices: self.vertices.clone(),
            triangles: self
                .triangles
                .iter()
                .zip(shell)
                .filter(|(_, &k)| k == s)
                .map(|(t, _)| *t)
                .collect(),
        }
    }
}

/// Which facets to turn so that neighbours traverse every shared edge in opposite
/// directions, and the shell (connected component) of each facet.
fn orient(
    mesh: &Mesh,
    edges: &HashMap<(u32, u32), Vec<(usize, bool)>>,
) -> Result<(Vec<bool>, Vec<usize>), Problem> {
    let n = mesh.triangles.len();
    let mut turn: Vec<Option<bool>> = vec![None; n];
    let mut shell = vec![usize::MAX; n];
    let mut shells = 0;
    let mut stack = Vec::new();
    for start in 0..n {
        if turn[start].is_some() {
            continue;
        }
        turn[start] = Some(false);
        shell[start] = shells;
        stack.push(start);
        while let Some(f) = stack.pop() {
            let t = mesh.triangles[f];
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let fwd_f = (a < b) != turn[f].unwrap();
                for &(g, fwd) in &edges[&(a.min(b), a.max(b))] {
                    if g == f {
                        continue;
                    }
                    // g must run the edge against f: turned when it runs it the same way.
                    let need = fwd == fwd_f;
                    match turn[g] {
                        None => {
                            turn[g] = Some(need);
                            shell[g] = shells;
                            stack.push(g);
                        }
                        Some(have) if have != need => {
                            return Err(Problem::NonOrientable { facet: g })
                        }
                        Some(_) => {}
                    }
                }
            }
        }
        shells += 1;
    }
    Ok((turn.into_iter().map(|t| t.unwrap()).collect(), shell))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The 12 facets of the cube `[0, a]³`, wound outward.
    pub(crate) fn cube(a: f64) -> Vec<[P3; 3]> {
        let v = |i: usize| {
            [
                a * (i & 1) as f64,
                a * ((i >> 1) & 1) as f64,
                a * ((i >> 2) & 1) as f64,
            ]
        };
        // Faces as quads (counter-clockwise seen from outside).
        let quads = [
            [0, 2, 3, 1], // z = 0
            [4, 5, 7, 6], // z = a
            [0, 1, 5, 4], // y = 0
            [2, 6, 7, 3], // y = a
            [0, 4, 6, 2], // x = 0
            [1, 3, 7, 5], // x = a
        ];
        let mut t = Vec::new();
        for q in quads {
            t.push([v(q[0]), v(q[1]), v(q[2])]);
            t.push([v(q[0]), v(q[2]), v(q[3])]);
        }
        t
    }

    #[test]
    fn a_cube_is_closed_and_outward_with_its_volume() {
        let (m, info) = Mesh::from_soup(&cube(2.0)).unwrap();
        assert_eq!(
            (info.facets, info.vertices, info.shells, info.flipped),
            (12, 8, 1, 0)
        );
        assert!((m.volume() - 8.0).abs() < 1e-12);
        assert!((m.area() - 24.0).abs() < 1e-12);
    }

    #[test]
    fn wrong_windings_are_turned_and_counted() {
        let mut t = cube(1.0);
        t[3].swap(0, 1);
        t[7].swap(1, 2);
        let (m, info) = Mesh::from_soup(&t).unwrap();
        assert_eq!(info.flipped, 2);
        assert!((m.volume() - 1.0).abs() < 1e-12);
        // A cube wound inward throughout is turned outward whole.
        let inward: Vec<_> = cube(1.0).into_iter().map(|[a, b, c]| [a, c, b]).collect();
        let (m, info) = Mesh::from_soup(&inward).unwrap();
        assert_eq!(info.flipped, 12);
        assert!((m.volume() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_cavity_faces_into_it() {
        // A hollow cube: the outer shell outward, the inner one (a cavity) inward.
        let mut t = cube(3.0);
        let inner: Vec<_> = cube(1.0)
            .into_iter()
            .map(|tri| tri.map(|p| p.map(|x| x + 1.0)))
            .collect();
        t.extend(inner);
        let (m, info) = Mesh::from_soup(&t).unwrap();
        assert_eq!(info.shells, 2);
        assert_eq!(info.flipped, 12);
        assert!((m.volume() - 26.0).abs() < 1e-12);
    }
}
