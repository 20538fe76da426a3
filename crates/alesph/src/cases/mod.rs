//! Case builders: initial particle states, analytic solutions and the case's metrics.

mod beltrami;
mod lattice;
mod mls;
mod still_water;
mod tank;
mod taylor_green;
mod taylor_jet;
mod uniform;

pub use beltrami::Beltrami;
pub use lattice::{lattice, LatticeError};
pub use mls::mls_quadratic;
pub use still_water::{still_water, StillWater};
pub use tank::{build_walls, read_table, TankError};
pub use taylor_green::TaylorGreen;
pub use taylor_jet::TaylorJet;
pub use uniform::Uniform;
