//! Neighbour search: a cell list (threaded, periodic on any axis) producing a compact
//! neighbour list, and a naive O(N²) reference used by the tests.

mod cell_list;
mod naive;
mod verlet;
mod wall_list;

pub use cell_list::{CellGrid, NeighborList};
pub use naive::naive_neighbors;
pub use verlet::{Refine, VerletList};
pub use wall_list::WallList;

/// Errors of the neighbour search.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum Error {
    /// A periodic axis shorter than three cells cannot use minimum images safely.
    #[error("periodic axis {axis} has length {length}, less than 3 times the search radius {support} (the kernel support 2h): enlarge the domain or reduce dx or h/dx")]
    PeriodicAxisTooShort {
        /// The axis.
        axis: usize,
        /// Its length.
        length: f64,
        /// The kernel support radius.
        support: f64,
    },
    /// A position is not finite.
    #[error("particle {index} has a non-finite position")]
    NonFinitePosition {
        /// Index of the particle.
        index: usize,
    },
}
