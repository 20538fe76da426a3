//! Right-hand sides of the ALE-SPH equations (paper Eq. 1): pairwise fluid–fluid fluxes,
//! viscosity and gravity. Wall terms join with the walls.

mod ale_fluid;

pub use ale_fluid::{ale_fluid_fluxes, FluxFields, FluxOutput, FluxParams};
