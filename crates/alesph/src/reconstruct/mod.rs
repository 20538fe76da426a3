//! Reconstruction of interface states: renormalised particle gradients and MUSCL.

mod gradients;
mod muscl;

pub use gradients::{renormalised_gradients, renormalised_gradients_and_matrices};
pub use muscl::{FirstOrder, Limiter, LimiterChoice, Minmod, Unlimited, VanAlbada};
