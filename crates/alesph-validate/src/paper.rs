//! The paper's numbers the studies compare with, one data file a study under `data/` (each
//! value with the table, figure or text it comes from), compiled in with `include_str!`.

use serde::Deserialize;

/// One row of paper Table 1 (inviscid TGV, Δ/L = 0.01, tU/L = 1).
#[derive(Debug, Clone, Copy, Deserialize)]
pub struct Table1Row {
    /// Localisation threshold on h|∇C|.
    pub threshold: f64,
    /// Shifting limit as a fraction of Δ.
    pub max_shift: f64,
    /// Mid-point pressure error Eq. (24), %.
    pub p_error_pct: f64,
    /// L2 error of the pressure.
    pub l2_p: f64,
    /// L2 error of the velocity.
    pub l2_u: f64,
}

/// A CPU ratio of paper Fig. 5 given in the text.
#[derive(Debug, Clone, Copy, Deserialize)]
pub struct Fig5Point {
    /// Case number, 1-based.
    pub case: usize,
    /// CPU time over that of the run without shifting.
    pub cpu_ratio: f64,
}

/// `data/tgv.toml`.
#[derive(Debug, Deserialize)]
pub struct Tgv {
    /// Table 1, Cases 1–6 in order.
    pub table1: Vec<Table1Row>,
    /// The Fig. 5 ratios the text gives.
    pub fig5: Vec<Fig5Point>,
}

impl Tgv {
    /// The Fig. 5 ratio of case `k` (1-based), when the paper gives it.
    pub fn cpu_ratio(&self, k: usize) -> Option<f64> {
        self.fig5.iter().find(|p| p.case == k).map(|p| p.cpu_ratio)
    }
}

/// `data/moving_square.toml` (paper §7.2).
#[derive(Debug, Deserialize)]
pub struct MovingSquare {
    /// Mass error at tU/L = 5, % (Fig. 13a).
    pub mass_error_pct: f64,
    /// Largest volume error, % (Fig. 13b).
    pub volume_error_pct: f64,
    /// CPU time with shifting over that without (Fig. 14).
    pub cpu_ratio: f64,
}

/// `data/cube.toml` (paper §5, Fig. 3).
#[derive(Debug, Deserialize)]
pub struct Cube {
    /// Particles of the paper's run.
    pub particles: f64,
    /// Its spacing Δ/L.
    pub dx: f64,
    /// L∞(h∇C) of the perturbed lattice.
    pub linf_start: f64,
    /// L∞(h∇C) after `iterations` Newton–Raphson iterations.
    pub linf_end: f64,
    /// Newton–Raphson iterations.
    pub iterations: u32,
}

/// `data/jet.toml` (paper §7.3 and §8.1).
#[derive(Debug, Deserialize)]
pub struct Jet {
    /// The resolutions H/Δ of [`Jet::rmse`].
    pub rmse_h_over_dx: Vec<f64>,
    /// RMSE of the plate Cp against Taylor at those resolutions (text under Fig. 19).
    pub rmse: Vec<f64>,
    /// Stagnation Cp error of H/Δ = 80 at tU/H = 100, % (Fig. 18 text).
    pub stagnation_error_pct_h80: f64,
    /// Goal for the 3D plate force against ρU²πD²/4, %.
    pub force_ratio_goal_pct: f64,
}

impl Jet {
    /// The paper's RMSE at `h_over_dx`, when it gives one.
    pub fn rmse_at(&self, h_over_dx: f64) -> Option<f64> {
        self.rmse_h_over_dx
            .iter()
            .position(|&r| (r - h_over_dx).abs() < 1e-6 * r)
            .map(|k| self.rmse[k])
    }
}

/// `data/pelton.toml` (paper §8.2).
#[derive(Debug, Deserialize)]
pub struct Pelton {
    /// The paper's resolution H/Δ.
    pub h_over_dx: f64,
    /// Wall particles on its bucket.
    pub wall_particles: f64,
    /// Fluid particles at the converged state.
    pub fluid_particles: f64,
    /// The converged state's tU/H (Fig. 25–26).
    pub converged_tu_over_h: f64,
    /// CPU time with L-NIIPS + ACS over without (Fig. 27).
    pub cpu_ratio: f64,
    /// The goal for that ratio.
    pub cpu_ratio_goal: f64,
}

fn parse<T: serde::de::DeserializeOwned>(file: &str, text: &str) -> T {
    // The files are compiled in and checked by the tests below: an error is a bug here.
    toml::from_str(text).unwrap_or_else(|e| panic!("crates/alesph-validate/data/{file}: {e}"))
}

/// The numbers of `alesph validate tgv`.
pub fn tgv() -> Tgv {
    parse("tgv.toml", include_str!("../data/tgv.toml"))
}

/// The numbers of `alesph validate moving-square`.
pub fn moving_square() -> MovingSquare {
    parse(
        "moving_square.toml",
        include_str!("../data/moving_square.toml"),
    )
}

/// The numbers of `alesph validate cube`.
pub fn cube() -> Cube {
    parse("cube.toml", include_str!("../data/cube.toml"))
}

/// The numbers of `alesph validate pelton`.
pub fn pelton() -> Pelton {
    parse("pelton.toml", include_str!("../data/pelton.toml"))
}

/// The numbers of `alesph validate jet2d` and `jet3d`.
pub fn jet() -> Jet {
    parse("jet.toml", include_str!("../data/jet.toml"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn data_files_parse_and_hold_the_paper_values() {
        let t = tgv();
        assert_eq!(t.table1.len(), 6);
        assert_eq!(t.table1[0].p_error_pct, 2.7);
        assert_eq!(t.table1[5].l2_p, 0.1638);
        assert_eq!(t.cpu_ratio(1), Some(1.42));
        assert_eq!(t.cpu_ratio(2), None);
        assert_eq!(moving_square().cpu_ratio, 1.29);
        let c = cube();
        assert_eq!(
            (c.linf_start, c.linf_end, c.iterations),
            (0.186, 0.00406, 250)
        );
        let j = jet();
        assert_eq!(j.rmse_at(20.0), Some(0.0368));
        assert_eq!(j.rmse_at(80.0), Some(0.0116));
        assert_eq!(j.rmse_at(10.0), None);
        let p = pelton();
        assert_eq!(
            (p.h_over_dx, p.cpu_ratio, p.converged_tu_over_h),
            (60.0, 1.52, 13.05)
        );
    }
}
