//! Time integration: the CFL time step (Eq. 3) and the SSP Runge–Kutta scheme.

mod cfl;
mod rk3;

pub use cfl::time_step;
pub use rk3::SSP_RK3;
