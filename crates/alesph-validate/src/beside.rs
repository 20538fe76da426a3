//! The paper's figures for the case a run has just done, for `alesph run` to print beside the
//! run's metrics: Table 1 for the inviscid Taylor–Green vortex, Fig. 13 for the moving square,
//! the Fig. 19 RMSE for the 2D jet, Fig. 3 for the walled cube. Each comparison states the
//! paper's conditions, so that a coarse first run is not read as the paper's figure.

use crate::paper;
use alesph::config::{Case, CaseKind, Limit, ShiftingMethod};
use std::collections::BTreeMap;

/// One of the run's metrics beside the paper's figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Beside {
    /// The metric's key in `summary.json`.
    pub metric: &'static str,
    /// This run's value (NaN when the run does not have it).
    pub ours: f64,
    /// The paper's figure.
    pub paper: f64,
}

/// The paper's figures for a case, with where they come from.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// The paper's table or figure and its conditions, e.g. `Table 1 Case 1 (Δ/L = 0.01, tU/L = 1)`.
    pub source: String,
    /// Whether this run has the paper's resolution and end time (otherwise the figures
    /// compare a different run).
    pub same_conditions: bool,
    /// The figures.
    pub rows: Vec<Beside>,
}

fn near(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

fn row(metrics: &BTreeMap<String, f64>, metric: &'static str, paper: f64) -> Beside {
    Beside {
        metric,
        ours: metrics.get(metric).copied().unwrap_or(f64::NAN),
        paper,
    }
}

/// The paper's figures for `case`, when the paper has some for it.
pub fn beside(case: &Case, metrics: &BTreeMap<String, f64>) -> Option<Comparison> {
    match case.case {
        CaseKind::TaylorGreen if case.re == 0.0 => {
            if case.shifting.method != ShiftingMethod::Lniips {
                return None;
            }
            let limit = match case.shifting.max_shift {
                Limit::Fraction(f) => f,
                Limit::Word(_) => return None,
            };
            let tgv = paper::tgv();
            let (k, r) = tgv.table1.iter().enumerate().find(|(_, r)| {
                near(r.threshold, case.shifting.threshold) && near(r.max_shift, limit)
            })?;
            Some(Comparison {
                source: format!(
                    "Table 1 Case {} (threshold {}, limit {} % Δ; Δ/L = 0.01, tU/L = 1)",
                    k + 1,
                    r.threshold,
                    100.0 * r.max_shift
                ),
                same_conditions: near(case.dx, 0.01) && near(case.t_end, 1.0),
                rows: vec![
                    row(metrics, "p_mid_error_pct", r.p_error_pct),
                    row(metrics, "l2_p", r.l2_p),
                    row(metrics, "l2_u", r.l2_u),
                ],
            })
        }
        CaseKind::Tank if case.drag.is_some() => {
            let ms = paper::moving_square();
            Some(Comparison {
                source: "Fig. 13 (moving square, Re = 100, Δ/L = 0.02, tU/L = 5; the volume \
                         error is the paper's largest)"
                    .into(),
                same_conditions: near(case.dx, 0.02)
                    && near(case.t_end, 5.0)
                    && near(case.re, 100.0),
                rows: vec![
                    row(metrics, "mass_error_pct", ms.mass_error_pct),
                    row(metrics, "volume_error_pct", ms.volume_error_pct),
                ],
            })
        }
        // Fig. 19 is the plate's pressure: a 2D jet on another body (a cup) has no figure.
        CaseKind::Jet if case.dimension == 2 && case.walls.iter().any(|w| w.name == "plate") => {
            let width = case.inlets.first()?.width;
            let h_over_dx = width / case.dx;
            let jet = paper::jet();
            let (&hd, &rmse) = jet
                .rmse_h_over_dx
                .iter()
                .zip(&jet.rmse)
                .min_by(|a, b| (a.0 - h_over_dx).abs().total_cmp(&(b.0 - h_over_dx).abs()))?;
            Some(Comparison {
                source: format!(
                    "Fig. 19 (RMSE of the plate Cp against Taylor, H/Δ = {hd}, averaged over \
                     tU/H ∈ [25, 100]; this run H/Δ = {h_over_dx:.0})"
                ),
                same_conditions: near(hd, h_over_dx),
                rows: vec![row(metrics, "cp_rmse", rmse)],
            })
        }
        CaseKind::PerturbedLattice
            if case.dimension == 3 && !case.domain.periodic.iter().any(|&p| p) =>
        {
            let cube = paper::cube();
            Some(Comparison {
                source: format!(
                    "Fig. 3 (walled cube, Δ/L = {}, L∞(h∇C) {} after {} iterations)",
                    cube.dx, cube.linf_start, cube.iterations
                ),
                same_conditions: near(case.dx, cube.dx),
                rows: vec![
                    row(metrics, "linf_gradc_initial", cube.linf_start),
                    row(metrics, "linf_gradc", cube.linf_end),
                ],
            })
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn load(file: &str, sets: &[&str]) -> Case {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Case::load(
            &Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../..")
                .join(file),
            &sets,
        )
        .unwrap()
    }

    #[test]
    fn the_tgv_finds_its_table_1_case_by_threshold_and_limit() {
        let m = BTreeMap::from([("l2_u".to_string(), 0.002)]);
        let c = beside(&load("cases/tgv2d.toml", &[]), &m).unwrap();
        assert!(c.source.starts_with("Table 1 Case 1 "), "{}", c.source);
        assert_eq!(c.rows[2].paper, 0.0037);
        assert_eq!(c.rows[2].ours, 0.002);
        assert!(c.rows[0].ours.is_nan());
        let c = beside(
            &load("cases/tgv2d.toml", &["shifting.threshold=0.064", "dx=0.02"]),
            &m,
        )
        .unwrap();
        assert!(c.source.starts_with("Table 1 Case 6 "), "{}", c.source);
        assert!(!c.same_conditions);
        let none = load("cases/tgv2d.toml", &["shifting.threshold=0.003"]);
        assert_eq!(beside(&none, &m), None);
    }

    #[test]
    fn the_moving_square_the_jet_and_the_cube_have_figures() {
        let m = BTreeMap::new();
        let ms = beside(&load("cases/moving_square.toml", &[]), &m).unwrap();
        assert!(ms.same_conditions);
        assert_eq!(ms.rows[0].paper, 0.0062);
        let re50 = beside(&load("cases/moving_square.toml", &["re=50"]), &m).unwrap();
        assert!(!re50.same_conditions, "Re = 50 is not the paper's Fig. 13");
        let jet = beside(&load("cases/jet2d.toml", &["dx=0.002"]), &m).unwrap();
        assert!(jet.same_conditions, "{}", jet.source);
        assert_eq!(jet.rows[0].paper, 0.0368);
        let cup = load(
            "cases/jet2d.toml",
            &[
                r#"walls=[{ name = "cup", shape = "polyline", vertices = [[-0.1, 0.0], [0.1, 0.0]] }]"#,
            ],
        );
        assert_eq!(beside(&cup, &m), None, "no plate, no Fig. 19");
        let cube = beside(&load("cases/cube3d.toml", &[]), &m).unwrap();
        assert_eq!(cube.rows[1].paper, 0.00406);
        assert_eq!(beside(&load("cases/tank_hydrostatic.toml", &[]), &m), None);
    }
}
