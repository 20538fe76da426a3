//! Particle shifting: L-NIIPS (paper §3, Eq. 4–15) and the Advection Correction Step (§6).
//!
//! Per time step, after the flow update: Newton–Raphson iterations on `∇C(r) = 0` over the
//! localised (flagged) particles, each solving the block system of Eq. (14) with BiCGSTAB
//! (Algorithm 1), with the accumulated shift of a particle limited; then the ACS transports
//! volume, mass and momentum by the total shift.
//!
//! At a free surface (`Params::free_surface`, `surface.rs`): surface particles are not shifted
//! and leave `L∞(∇C)` and the flagging, particles within the kernel radius of the surface lose
//! the normal part of their shift (fully on the second layer, ramped to zero at the kernel
//! radius), and the ACS exchanges volume across the surface layer without creating any
//! (`acs.rs`).

mod acs;
mod concentration;
mod jacobian;
mod lniips;
mod localisation;
mod matrix_free;
mod surface;
mod surface_density;

pub use acs::{advection_correction, advection_correction_at, AcsVolume, AcsWalls};
pub use concentration::{concentration_gradient, linf};
pub use jacobian::{assemble, assemble_with_ghosts, right_hand_side, MatrixChoice};
pub use lniips::{
    inlet_band, lniips, lniips_on_ranks, lniips_resumable, lniips_with_ghosts, Call, Error, Info,
    NeighborFn, Pairs, Params, Progress, RankLoad,
};
pub use localisation::{flag, NOT_FLAGGED};
pub use matrix_free::{FreeArrays, MatrixFree, Product};
pub use surface::{ramp, Surface};
pub use surface_density::{floor_surface_density, SurfaceDensity, SLACK as SURFACE_DENSITY_SLACK};
