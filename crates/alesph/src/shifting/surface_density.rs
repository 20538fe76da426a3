//! The density floor at a free surface (case key `shifting.surface_density`; not in the paper).
//!
//! A free surface carries no tension: the dynamic condition is `p = p_atm` (here 0) on it, so
//! the particles of the surface and of the second layer under it, within `h` of it
//! ([`crate::free_surface`]), should not hold a density below `ρ0`. The continuity equation
//! lets them: in a sheet thinner than the kernel (the radial sheet of a jet on a plate, the
//! film leaving a bucket) the velocity gradient across the sheet has no neighbours to be
//! computed from, so the divergence sees the sheet's stretching and not its thinning, and the
//! density falls. Measured on the 3D jet at H/Δ = 6 (`cases/jet3d.toml` with L-NIIPS + ACS,
//! docs/validation.md): 830 kg/m³ (Cp −20) in the sheet at r = 2.5D, the wall's pressure
//! below zero pulling sheet particles onto the plate (about 2.9 × 10⁵ returns over
//! tU/H = 15) and particles at 5U.
//!
//! After the ACS of every shifting call, a flagged particle (surface or second layer) whose
//! density `m/ω` is below `ρ_f = ρ0 (1 − slack)` gets `ω = m/ρ_f`: its mass and momentum
//! stay, so the mass ledger and the momentum are untouched, and the volume it gives up is
//! what the sheet's thinning would have taken from it (booked in the ledger). The sum of the
//! volumes is then no longer conserved at a free surface (it is not a conserved quantity of
//! an open flow; `volume_closure` is refused there). One-sided: a compressed surface particle
//! (an impact) keeps its density; the floor sits a little below `ρ0` (the slack, [`SLACK`]
//! by default) so that it does not rectify the surface's acoustic oscillation.

use super::Surface;
use crate::free_surface::Flag;
use serde::{Deserialize, Serialize};

/// What the shifting does to the density of the free-surface particles (case key
/// `shifting.surface_density`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SurfaceDensity {
    /// As the flow left it (the paper).
    #[default]
    Free,
    /// Floored at `ρ0 (1 − slack)` on the surface and the second layer (module doc; the slack
    /// is [`super::Params::surface_density_slack`], [`SLACK`] by default).
    Floor,
}

/// How far below `ρ0` the floor sits by default, as a fraction of `ρ0` (case key
/// `shifting.surface_density_slack`): a tension of about `SLACK ρ0 c0²`, 0.6 of the dynamic
/// pressure `½ρ0U²` at `c0 = 10U`. A floor at `ρ0` itself cuts off every acoustic dip of a
/// surface particle and so keeps the surface in compression on average: the square drop at
/// rest of `tests/free_surface_shifting.rs` then spreads by 0.059Δ over 1000 steps (0.0046Δ
/// without the floor; `1e-4` 0.024Δ, `1e-3` 0.008Δ, `3e-3` 0.006Δ), and a sheet held in
/// compression is pushed off the wall it runs on. Too little slack lifts the 3D jet's sheet
/// the same way: at H/Δ = 10 (docs/validation.md) `1e-3` sent 0.13 of the inflow's momentum
/// up and out over tU/H ∈ [8, 12] and read a plate force of 1.094, `3e-3` 0.04 and 1.030;
/// at H/Δ = 6 `1e-3` and `3e-3` read 1.017 and 1.020, while `1e-2` brings the swings of the
/// force back (± 0.39 against ± 0.17) and `6e-3` reads 1.014 at H/Δ = 10 but 1.023 ± 0.26 at
/// H/Δ = 6. No floor at all lets the sheet's tension reach 20 times the dynamic pressure.
pub const SLACK: f64 = 3e-3;

/// Floors the density of the flagged rows of `surface` at `rho0 (1 − slack)` by lowering
/// their volumes (`vol[i] = mass[i]/(rho0 (1 − slack))`); rows past `mass.len()` (ghosts,
/// halo) are left alone. Returns how many rows it changed and the volume they gave up (the
/// solver books both in its ledger: `surface_floored`, `surface_floor_volume`).
pub fn floor_surface_density<const D: usize>(
    surface: &Surface<D>,
    rho0: f64,
    slack: f64,
    mass: &[f64],
    vol: &mut [f64],
) -> (usize, f64) {
    let mut count = 0;
    let mut removed = 0.0;
    let floor = rho0 * (1.0 - slack);
    for ((f, m), w) in surface.flag.iter().zip(mass).zip(vol.iter_mut()) {
        if *f != Flag::Interior && *m < floor * *w {
            let floored = *m / floor;
            removed += *w - floored;
            *w = floored;
            count += 1;
        }
    }
    (count, removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Only flagged rows below the floor change, to the floor, and the mass is not touched.
    #[test]
    fn only_flagged_rows_below_rho0_are_floored() {
        let surface = Surface::<2> {
            flag: vec![
                Flag::Interior,
                Flag::Surface,
                Flag::SecondLayer,
                Flag::Surface,
                Flag::SecondLayer,
            ],
            ..Surface::default()
        };
        let rho0 = 1000.0;
        let mass = [0.9, 0.9, 0.95, 1.2, 0.9995];
        let mut vol = [1e-3; 5];
        let (count, removed) = floor_surface_density(&surface, rho0, SLACK, &mass, &mut vol);
        assert_eq!(count, 2);
        assert_eq!(vol[0], 1e-3, "interior rows keep their density");
        assert_eq!(vol[3], 1e-3, "a compressed surface row keeps its density");
        assert_eq!(vol[4], 1e-3, "a row within the slack is left alone");
        let floor = rho0 * (1.0 - SLACK);
        assert!((mass[1] / vol[1] - floor).abs() < 1e-9 * floor);
        assert!((mass[2] / vol[2] - floor).abs() < 1e-9 * floor);
        assert!((removed - (2e-3 - (0.9 + 0.95) / floor)).abs() < 1e-15);
    }

    /// Rows beyond the owned ones (the mass slice) are left alone.
    #[test]
    fn rows_past_the_owned_ones_are_left_alone() {
        let surface = Surface::<2> {
            flag: vec![Flag::Surface; 3],
            ..Surface::default()
        };
        let mut vol = [1e-3; 2];
        let (count, _) = floor_surface_density(&surface, 1000.0, SLACK, &[0.5, 0.5], &mut vol);
        assert_eq!(count, 2);
        assert_eq!(vol, [0.5 / (1000.0 * (1.0 - SLACK)); 2]);
    }
}
