//! Time step, paper Eq. (3): `Δt = CFL · min_i h_i/(c0 + |v_i|)`, further bounded by the
//! viscous condition `Δt ≤ 0.125 h²/ν` (Morris, Fox & Zhu 1997) when the flow is viscous.

/// The time step for smoothing length `h`, reference sound speed `c0`, the largest particle
/// speed `vmax` (already reduced over ranks) and kinematic viscosity `nu`.
pub fn time_step(cfl: f64, h: f64, c0: f64, vmax: f64, nu: f64) -> f64 {
    let acoustic = cfl * h / (c0 + vmax);
    if nu > 0.0 {
        acoustic.min(0.125 * h * h / nu)
    } else {
        acoustic
    }
}
