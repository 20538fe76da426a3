//! Geometry from STL files: a closed triangle mesh becomes boundary-integral wall elements and
//! an inside/outside test for filling fluid.
//!
//! The phases, one file each: [`read`] (binary and ASCII STL to a triangle soup) →
//! [`topology`] (vertices welded, facets and edges checked, orientation made consistent and
//! outward) → [`transform`] (units, scale, rotations, translation) → [`thickness`] (sheets
//! thinner than the kernel support) → [`elements`] (pieces of about Δ, merged where the mesh
//! is finer, finer at sharp edges) and [`inside`] (winding number along a ray).
//!
//! Normals come from the triangles' winding, made consistent across the mesh, never from the
//! file's normal records: some exporters write them wrong (Crixus, GPUSPH's preprocessor,
//! warns of the same).

pub mod elements;
pub mod inside;
pub mod read;
pub mod thickness;
pub mod topology;
pub mod transform;

pub use elements::{elements, ElementParams};
pub use inside::Inside;
pub use thickness::thinnest;
pub use topology::{Mesh, MeshInfo};
pub use transform::{Rotation, Transform};

/// A point in 3D (file or case coordinates).
pub type P3 = [f64; 3];

/// The closed mesh of an STL file, checked and oriented in the file's coordinates, then moved
/// into the case's by `transform`.
pub fn load(path: &std::path::Path, transform: &Transform) -> Result<(Mesh, MeshInfo), Error> {
    let error = |problem| Error {
        file: path.display().to_string(),
        problem,
    };
    let bytes = std::fs::read(path).map_err(|e| error(Problem::Read(e.to_string())))?;
    let soup = read::parse(&bytes).map_err(error)?;
    let (mut mesh, info) = Mesh::from_soup(&soup).map_err(error)?;
    for v in &mut mesh.vertices {
        *v = transform.apply(*v);
    }
    Ok((mesh, info))
}

/// An STL file could not be used.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("{file}: {problem}")]
pub struct Error {
    /// The STL file.
    pub file: String,
    /// What is wrong with it.
    pub problem: Problem,
}

fn fmt_point(p: &P3) -> String {
    format!("({}, {}, {})", p[0], p[1], p[2])
}

/// What is wrong with an STL mesh. Facets count from 0 in file order; points are in the
/// file's coordinates (before the case's transform) so that they can be found in a CAD tool.
#[derive(Clone, Debug, PartialEq)]
pub enum Problem {
    /// The file cannot be read.
    Read(String),
    /// Neither a binary STL of consistent size nor an ASCII STL (`solid … endsolid`).
    Format(String),
    /// No facets.
    Empty,
    /// A coordinate is not a finite number.
    NotFinite {
        /// The facet.
        facet: usize,
    },
    /// A facet with zero area (repeated or collinear vertices).
    Degenerate {
        /// The facet.
        facet: usize,
        /// Its vertices.
        vertices: [P3; 3],
    },
    /// Two facets on the same three vertices.
    Duplicate {
        /// The later facet.
        facet: usize,
        /// The earlier one.
        first: usize,
    },
    /// An edge with a facet on one side only: the surface is not closed.
    OpenEdge {
        /// The edge's end points.
        edge: [P3; 2],
        /// The one facet on it.
        facet: usize,
        /// How many such edges the mesh has.
        count: usize,
    },
    /// An edge shared by more than two facets.
    NonManifoldEdge {
        /// The edge's end points.
        edge: [P3; 2],
        /// The facets on it.
        facets: Vec<usize>,
    },
    /// No consistent orientation exists (a Möbius-like surface).
    NonOrientable {
        /// A facet whose orientation contradicts its neighbours' whichever way it turns.
        facet: usize,
    },
    /// A solid sheet thinner than the kernel support, wetted on both sides: the kernel sums
    /// of the particles on one side would reach through it to the other.
    Thin {
        /// A facet of the thinnest place.
        facet: usize,
        /// A point of it (case coordinates, metres).
        at: P3,
        /// Its thickness (metres).
        thickness: f64,
        /// The kernel support (metres).
        support: f64,
        /// How many wall elements lie on sheets thinner than the support.
        count: usize,
    },
}

impl std::fmt::Display for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Problem::Read(e) => write!(f, "cannot read the STL file: {e}"),
            Problem::Format(e) => write!(f, "not an STL file: {e}"),
            Problem::Empty => f.write_str("the STL file holds no facets"),
            Problem::NotFinite { facet } => {
                write!(f, "facet {facet} (counting from 0) has a coordinate that is not a finite number")
            }
            Problem::Degenerate { facet, vertices } => write!(
                f,
                "facet {facet} (counting from 0) has zero area: vertices {}, {}, {}",
                fmt_point(&vertices[0]),
                fmt_point(&vertices[1]),
                fmt_point(&vertices[2])
            ),
            Problem::Duplicate { facet, first } => write!(
                f,
                "facet {facet} (counting from 0) repeats facet {first} (the same three vertices)"
            ),
            Problem::OpenEdge { edge, facet, count } => write!(
                f,
                "the surface is not closed: the edge {} – {} has facet {facet} (counting from 0) on one side only ({count} such edges); a wall from STL must enclose its solid",
                fmt_point(&edge[0]),
                fmt_point(&edge[1])
            ),
            Problem::NonManifoldEdge { edge, facets } => write!(
                f,
                "the edge {} – {} is shared by {} facets ({:?}, counting from 0): a closed surface has two on every edge",
                fmt_point(&edge[0]),
                fmt_point(&edge[1]),
                facets.len(),
                facets
            ),
            Problem::NonOrientable { facet } => write!(
                f,
                "the surface has no consistent orientation (one-sided): facet {facet} (counting from 0) contradicts its neighbours either way"
            ),
            Problem::Thin {
                facet,
                at,
                thickness,
                support,
                count,
            } => write!(
                f,
                "the solid is {thickness:.3e} m thick at {} (facet {facet}, counting from 0), thinner than the kernel support {support:.3e} m: particles on either side would interact through it ({count} wall elements on sheets that thin); refine `dx`, thicken the part, or set `thin = \"allow\"` on the wall group to accept it",
                fmt_point(at)
            ),
        }
    }
}
