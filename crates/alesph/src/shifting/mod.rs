//! Particle shifting: L-NIIPS (paper §3, Eq. 4–15) and the Advection Correction Step (§6).
//!
//! Per time step, after the flow update: Newton–Raphson iterations on `∇C(r) = 0` over the
//! localised (flagged) particles, each solving the block system of Eq. (14) with BiCGSTAB
//! (Algorithm 1), with the accumulated shift of a particle limited; then the ACS transports
//! volume, mass and momentum by the total shift.

mod acs;
mod concentration;
mod jacobian;
mod lniips;
mod localisation;

pub use acs::{advection_correction, AcsVolume, AcsWalls};
pub use concentration::{concentration_gradient, linf};
pub use jacobian::{assemble, right_hand_side, MatrixChoice};
pub use lniips::{lniips, Error, Info, NeighborFn, Pairs, Params};
pub use localisation::{flag, NOT_FLAGGED};
