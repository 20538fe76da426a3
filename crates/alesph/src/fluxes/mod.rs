//! Right-hand sides of the ALE-SPH equations (paper Eq. 1): pairwise fluid–fluid fluxes,
//! viscosity and gravity, and the fluid–wall terms of the boundary-integral method.

mod ale_fluid;
mod ale_wall;

pub use ale_fluid::{ale_fluid_fluxes, FluxFields, FluxOutput, FluxParams, HydrostaticFields};
pub use ale_wall::{
    ale_wall_fluxes, wall_interface_pressure, WallExtrapolation, WallForce, WallPressure,
};
