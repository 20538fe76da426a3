//! `alesph validate jet2d-maps` (paper §7.3, Fig. 15–17): the 2D jet's pressure field with
//! L-NIIPS + ACS with and without the ACS wall terms (Fig. 15 against Fig. 17), the disorder
//! indicator `h|∇C|` after the impact and at the end (Fig. 16) beside the run without
//! shifting, and the CPU ratio of the shifting. Each run writes a snapshot at the impact
//! (case key `snapshots`) and its final particles; the maps paint them, and the tables give
//! the numbers behind the pictures: the pressure's particle-to-particle roughness and the
//! quantiles of `h|∇C|` over the particles off the free surface.

use crate::jet::{go, header, JetRun};
use crate::map::{quantile, roughness, Map, NumericTable};
use crate::study::{m as metric, set_flags, Dest, Error, Options};
use alesph::metrics::Metric;
use alesph::run::snapshot_path;
use std::fmt::Write as _;
use std::path::Path;

/// A run of the study: label, what it is, its `--set` keys beyond the resolution.
type Variant = (&'static str, &'static str, &'static [&'static str]);

/// The unshifted run (the reference of the CPU ratio); L-NIIPS + ACS with the volume flux the
/// jets measured best (`shifting.acs_volume = "consistent"`), whose impermeable wall term is
/// zero (`shifting/acs.rs`), so that `acs.walls = "impermeable"` and `"none"` are the same run
/// there, and with Eq. 20's wall terms; then the paper's volume flux (Eq. 16) with Eq. 20's
/// wall terms (the paper's Fig. 15), the impermeable ones, and none (the paper's Fig. 17).
const VARIANTS: &[Variant] = &[
    ("none", "no shifting", &["shifting.method=\"none\""]),
    (
        "consistent",
        "L-NIIPS + ACS, consistent volume flux (wall terms `impermeable` = `none`)",
        &[
            "shifting.method=\"lniips\"",
            "shifting.acs_volume=\"consistent\"",
        ],
    ),
    (
        "consistent_eq20",
        "L-NIIPS + ACS, consistent volume flux, Eq. 20's wall terms",
        &[
            "shifting.method=\"lniips\"",
            "shifting.acs_volume=\"consistent\"",
            "acs.walls=\"paper\"",
        ],
    ),
    (
        "eq16_eq20",
        "L-NIIPS + ACS, Eq. 16 and Eq. 20 (the paper's Fig. 15)",
        &[
            "shifting.method=\"lniips\"",
            "shifting.acs_volume=\"paper\"",
            "acs.walls=\"paper\"",
        ],
    ),
    (
        "eq16_impermeable",
        "L-NIIPS + ACS, Eq. 16, impermeable wall terms",
        &[
            "shifting.method=\"lniips\"",
            "shifting.acs_volume=\"paper\"",
            "acs.walls=\"impermeable\"",
        ],
    ),
    (
        "eq16_none",
        "L-NIIPS + ACS, Eq. 16 without wall terms (the paper's Fig. 17)",
        &[
            "shifting.method=\"lniips\"",
            "shifting.acs_volume=\"paper\"",
            "acs.walls=\"none\"",
        ],
    ),
];

/// The maps' box: the plate (y = 0) to the inlet face, the width of the domain.
const LO: (f64, f64) = (-0.2, -0.004);
const HI: (f64, f64) = (0.2, 0.124);

/// The numbers of one particle table: pressure roughness (in Cp) and the median and 99th
/// percentile of `h|∇C|`, over the interior particles (off the surface and its second layer).
struct Stats {
    rough: f64,
    median: f64,
    p99: f64,
}

fn stats(r: &JetRun, t: &NumericTable, dx: f64) -> Result<Stats, Error> {
    let fail = |e: String| Error::Failed(format!("{}: {e}", r.dir.display()));
    let fs = t.column("free_surface").map_err(fail)?;
    let interior = |row: &[f64]| row[fs] == 0.0;
    let (pos, p) = t.field((0, 1), "pressure", interior).map_err(fail)?;
    let cp: Vec<f64> = p.iter().map(|&p| r.cp(p)).collect();
    let (_, g) = t.field((0, 1), "h_grad_c", interior).map_err(fail)?;
    Ok(Stats {
        // The nearest ring of a lattice (1.5Δ holds its 4 or 8 neighbours).
        rough: roughness(&pos, &cp, 1.5 * dx),
        median: quantile(&g, 0.5),
        p99: quantile(&g, 0.99),
    })
}

/// Paints column `value` of `table` (transformed by `f`) into `results/FILE`.
fn paint(
    dest: &Dest,
    file: &str,
    table: &NumericTable,
    value: &str,
    f: impl Fn(f64) -> f64,
    range: (f64, f64),
    dx: f64,
) -> Result<(), Error> {
    let (pos, v) = table
        .field((0, 1), value, |_| true)
        .map_err(Error::Failed)?;
    let v: Vec<f64> = v.into_iter().map(f).collect();
    dest.map(
        file,
        &Map {
            lo: LO,
            hi: HI,
            dx,
            pos: &pos,
            values: &v,
            range,
            width: 1200,
        },
    )
}

fn table(path: &Path) -> Result<NumericTable, Error> {
    NumericTable::read(path).map_err(Error::Failed)
}

/// 2D jet maps (Fig. 15–17) at H/Δ = 20 to tU/H = 20 (quick: H/Δ = 10 to tU/H = 10).
pub fn validate_jet2d_maps(a: &Options, dest: &Dest) -> Result<(), Error> {
    let case_file = "cases/jet2d.toml";
    // H = 0.04 m, U = 100 m/s: H/U = 4e-4 s; the paper's Fig. 16(a) is at tU/H = 4.
    let hu = 4e-4;
    let (hd, t_end, window) = if a.quick {
        (10.0, 10.0, [5.0, 10.0])
    } else {
        (20.0, 20.0, [10.0, 20.0])
    };
    let impact = 4.0;
    let dx = 0.04 / hd;
    let mut runs = Vec::new();
    for &(label, _, keys) in VARIANTS {
        let mut sets = vec![
            format!("dx={dx}"),
            format!("t_end={}", t_end * hu),
            format!("probes.average=[{},{}]", window[0] * hu, window[1] * hu),
            format!("snapshots=[{}]", impact * hu),
            "series_every=20".into(),
        ];
        sets.extend(keys.iter().map(|s| s.to_string()));
        sets.extend(a.sets.iter().cloned());
        // A shifted run that stops on the guard is a result (its row says where); the
        // unshifted one is the reference of the ratio and must run.
        match go(dest, "jet2d-maps", case_file, label, sets.clone(), a.reuse) {
            Ok(r) => runs.push(Ok(r)),
            Err(Error::Failed(e)) if label != "none" => runs.push(Err((sets, e))),
            Err(e) => return Err(e),
        }
    }
    let mut o = String::from("## 2D jet on a plate, paper §7.3: Fig. 15–17 (maps)\n\n");
    header(
        &mut o,
        "jet2d-maps",
        a,
        &format!(
            "The slot jet of `cases/jet2d.toml` at H/Δ = {hd} to tU/H = {t_end} (the paper's maps: H/Δ = 40 at tU/H = 75), \
             without shifting and with L-NIIPS + ACS (`shifting.acs_volume = \"consistent\"`) under each ACS wall treatment. \
             Cp = (p − p_∞)/(½ρU²); the plate figures are time-averaged over tU/H ∈ [{}, {}]. \
             Pressure roughness: the RMS over the particles off the free surface of Cp_i minus the mean Cp of its neighbours within 1.5Δ \
             (particle noise; a smooth field gives nearly 0). h|∇C|: paper Eq. 9 with the wall terms, over the interior particles (flagged neither surface nor second layer: \
             a support truncated by the surface has a large ∇C by construction).",
            window[0], window[1]
        ),
    );
    let _ = writeln!(
        o,
        "| run | cp_rmse | stagnation Cp | plate force / ρU²H | pressure roughness (Cp) at tU/H = {impact} / end | h\\|∇C\\| median / 99 % at tU/H = {impact} | the same at the end | mass balance error | wall s | CPU ratio against no shifting |\n|---|---|---|---|---|---|---|---|---|---|"
    );
    let mut csv = String::from("run,cp_rmse,stagnation_cp,plate_force_ratio,roughness_impact,roughness_end,hgradc_median_impact,hgradc_p99_impact,hgradc_median_end,hgradc_p99_end,mass_balance_error,wall_seconds,cpu_ratio\n");
    let base = match &runs[0] {
        Ok(r) => r.summary.wall_seconds,
        Err(_) => unreachable!("the run without shifting returned its error"),
    };
    let mut painted = Vec::new();
    for (r, &(label, what, _)) in runs.iter().zip(VARIANTS) {
        let r = match r {
            Ok(r) => r,
            Err((_, e)) => {
                let e = e.replace('\n', " ").replace('|', "\\|");
                let _ = writeln!(o, "| {what} | failed: {e} | | | | | | | | |");
                let _ = writeln!(csv, "{label},,,,,,,,,,,,");
                continue;
            }
        };
        painted.push(label);
        let s = &r.summary;
        let at_impact = table(&snapshot_path(&r.dir, 0))?;
        let at_end = table(&r.dir.join("final_particles.csv"))?;
        let (si, se) = (stats(r, &at_impact, dx)?, stats(r, &at_end, dx)?);
        let (rmse, stag, force, mass) = (
            metric(s, Metric::CpRmse)?,
            metric(s, Metric::StagnationCp)?,
            metric(s, Metric::PlateForceRatio)?,
            metric(s, Metric::MassBalanceError)?,
        );
        let ratio = s.wall_seconds / base;
        let _ = writeln!(
            o,
            "| {what} | {rmse:.4} | {stag:.3} | {force:.3} | {:.4} / {:.4} | {:.4} / {:.4} | {:.4} / {:.4} | {mass:.1e} | {:.0} | {ratio:.2} |",
            si.rough, se.rough, si.median, si.p99, se.median, se.p99, s.wall_seconds
        );
        let _ = writeln!(
            csv,
            "{label},{rmse:.6e},{stag:.6e},{force:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{mass:.3e},{:.1},{ratio:.4}",
            si.rough, se.rough, si.median, si.p99, se.median, se.p99, s.wall_seconds
        );
        let cp = |p: f64| r.cp(p);
        paint(
            dest,
            &format!("jet2d_map_cp_{label}.png"),
            &at_end,
            "pressure",
            cp,
            (-0.25, 1.25),
            dx,
        )?;
        for (when, t) in [("impact", &at_impact), ("end", &at_end)] {
            paint(
                dest,
                &format!("jet2d_map_hgradc_{label}_{when}.png"),
                t,
                "h_grad_c",
                |v| v,
                (0.0, 0.04),
                dx,
            )?;
        }
    }
    let all: Vec<String> = runs
        .iter()
        .map(|r| {
            let (sets, how) = match r {
                Ok(r) => (&r.sets, ""),
                Err((sets, _)) => (sets, " (failed)"),
            };
            format!("`alesph run {case_file} {}`{how}", set_flags(sets))
        })
        .collect();
    let all = all.join(", ");
    let _ = writeln!(o, "\nCommands: {all}.\n");
    let _ = writeln!(
        o,
        "Pressure at the end, Cp from −0.25 (blue) through 0.5 (white) to 1.25 (red), grey where no particle is (Fig. 15 with Eq. 20's wall terms, Fig. 17 without):\n"
    );
    for &(label, what, _) in VARIANTS.iter().filter(|v| painted.contains(&v.0)) {
        let _ = writeln!(
            o,
            "{what}: ![Cp, {label}](results/jet2d_map_cp_{label}.png)\n"
        );
    }
    let _ = writeln!(
        o,
        "h|∇C| from 0 (blue) through 0.02 (white) to 0.04 and above (red; the shifting's threshold is 0.004), after the impact (tU/H = {impact}) and at the end (Fig. 16):\n"
    );
    for &(label, what, _) in VARIANTS.iter().filter(|v| painted.contains(&v.0)) {
        let _ = writeln!(
            o,
            "{what}: ![h|∇C| at the impact, {label}](results/jet2d_map_hgradc_{label}_impact.png) ![h|∇C| at the end, {label}](results/jet2d_map_hgradc_{label}_end.png)\n"
        );
    }
    let _ = writeln!(o, "Table: `results/jet2d_maps.csv`.\n");
    dest.publish("jet2d-maps", &o, &[("jet2d_maps.csv", &csv)])
}
