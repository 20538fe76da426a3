//! Interface (Riemann) solvers for the ALE-SPH fluxes, paper §2.
//!
//! The problem is one-dimensional along `e = (r_j − r_i)/r`, in the frame that moves with
//! the interface velocity `v0(r_ij)`: `u` below is the normal velocity in that frame.

mod pvrs;

pub use pvrs::{LowDissipationPvrs, Pvrs};

/// One side of a Riemann problem.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Side {
    /// Density.
    pub rho: f64,
    /// Pressure.
    pub p: f64,
    /// Normal velocity in the interface frame.
    pub u: f64,
    /// Speed of sound.
    pub c: f64,
}

/// The star state between the two acoustic waves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Star {
    /// Interface pressure `p*`.
    pub p: f64,
    /// Interface normal velocity `u*`.
    pub u: f64,
    /// Density left of the contact.
    pub rho_l: f64,
    /// Density right of the contact.
    pub rho_r: f64,
}

/// An approximate Riemann solver.
pub trait RiemannSolver: Copy + Send + Sync {
    /// The star state of the problem with left state `l` (particle `i`) and right state `r`.
    fn solve(&self, l: &Side, r: &Side) -> Star;
}

/// Which interface solver a case uses (case key `scheme.riemann`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RiemannChoice {
    /// Toro's PVRS, as in the paper.
    Pvrs,
    /// PVRS with the acoustic term limited to compressions (Zhang, Hu & Adams 2017).
    LowDissipation,
}
