//! # alesph
//!
//! Riemann ALE-SPH (Ghazi, Vacondio, Marongiu & Di Costanzo, Eq. 1–3) in 2D and 3D from one
//! dimension-generic source, with the localized implicit iterative particle shifting
//! (L-NIIPS) and the advection correction step (ACS) of the same paper.
//!
//! The phases of one time step are explicit modules: [`neighbors`] → [`reconstruct`]
//! (gradients, MUSCL) → [`fluxes`] (Riemann interface states from [`riemann`]) → update →
//! [`integrate`] (SSP-RK3, CFL). [`solver::Simulation`] chains them; [`run`] drives a whole case
//! from a [`config::Case`] and writes the outputs of [`io`].
#![warn(missing_docs)]
// Loops over the D axes index several arrays at once (`a.0[k]`, `b.0[k]`); iterator
// chains would obscure the component formulas.
#![allow(clippy::needless_range_loop)]

pub mod cases;
pub mod checkpoint;
pub mod config;
pub mod dim;
pub mod domain;
pub mod eos;
pub mod fluxes;
pub mod free_surface;
pub mod hydrostatic;
pub mod integrate;
pub mod io;
pub mod kernel;
pub mod linalg;
pub mod math;
pub mod metrics;
pub mod neighbors;
pub mod parallel;
pub mod particles;
pub mod population;
pub mod preset;
pub mod probes;
pub mod reconstruct;
pub mod riemann;
pub mod run;
pub mod shifting;
pub mod solver;
pub mod stl;
pub mod symmetry;
pub mod wall_pressure;
pub mod walls;
