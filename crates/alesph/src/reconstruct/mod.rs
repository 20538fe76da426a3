//! Reconstruction of interface states: renormalised particle gradients, MUSCL, and the
//! neighbour spread that bounds the extrapolation to walls.

mod gradients;
mod muscl;
mod spread;

pub use gradients::{renormalised_gradients, renormalised_gradients_and_matrices};
pub use muscl::{FirstOrder, Limiter, LimiterChoice, Minmod, Unlimited, VanAlbada};
pub use spread::{neighbour_spread, Spread};
