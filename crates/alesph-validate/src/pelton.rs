//! `alesph validate pelton` (paper §8.2, Fig. 25 and 27): the jet on the static Pelton bucket
//! of `cases/pelton.toml`, with L-NIIPS + ACS and without shifting, at two resolutions. No
//! measurements exist for this bucket, so the study reports what can be judged without them:
//! the bucket force against the momentum balance (2ρQU for a full reversal), the mass account,
//! the smoothness of the pressure along the six probe lines (total variation of Cp), their
//! change between resolutions, the CPU ratio with shifting over without (paper 1.52), and the
//! measured cost extrapolated to the paper's D/Δ = 60.

use crate::jet::{commands, go, header, read_means, JetRun};
use crate::paper;
use crate::plot::{Curve, Plot};
use crate::study::{m as metric, read_columns, Dest, Error, Options};
use alesph::metrics::Metric;
use std::fmt::Write as _;

/// The probe lines of the case: name prefix, the coordinate along the line (0 = x, 1 = y).
const LINES: [(&str, usize); 6] = [
    ("across_ym10", 0),
    ("across_y10", 0),
    ("across_y30", 0),
    ("along_x10", 1),
    ("along_x20", 1),
    ("along_x30", 1),
];

/// `(coordinate, Cp)` along the line `prefix_k`, in order of `k`.
fn line(r: &JetRun, prefix: &str, axis: usize) -> Result<Vec<(f64, f64)>, Error> {
    let mut v: Vec<(usize, f64, f64)> = read_means(&r.dir.join("probes_mean.csv"), 3)?
        .into_iter()
        .filter_map(|(n, x, p)| {
            let k = n.strip_prefix(prefix)?.strip_prefix('_')?.parse().ok()?;
            Some((k, x[axis], r.cp(p)))
        })
        .collect();
    v.sort_by_key(|e| e.0);
    if v.is_empty() {
        return Err(Error::Failed(format!(
            "{}: no probes {prefix}_k",
            r.dir.join("probes_mean.csv").display()
        )));
    }
    Ok(v.into_iter().map(|(_, x, c)| (x, c)).collect())
}

/// `Σ |Cp_{k+1} − Cp_k|` over the probes that read a value (a dry probe reads NaN).
fn total_variation(l: &[(f64, f64)]) -> f64 {
    let c: Vec<f64> = l.iter().map(|e| e.1).filter(|c| c.is_finite()).collect();
    c.windows(2).map(|w| (w[1] - w[0]).abs()).sum()
}

/// RMS of the Cp difference between two runs' lines, over the probes both read.
fn rms_difference(a: &[(f64, f64)], b: &[(f64, f64)]) -> f64 {
    let d: Vec<f64> = a
        .iter()
        .zip(b)
        .map(|(x, y)| x.1 - y.1)
        .filter(|d| d.is_finite())
        .collect();
    (d.iter().map(|d| d * d).sum::<f64>() / d.len().max(1) as f64).sqrt()
}

/// The runs: `(label, D/Δ, dx)`; each with `shifting.method` = `lniips` and `none`.
type Plan = [(&'static str, f64, f64)];

/// The Pelton study: D/Δ = 6 and 10 (quick: 6, shorter), each with and without shifting.
pub fn validate_pelton(a: &Options, dest: &Dest) -> Result<(), Error> {
    let case_file = "cases/pelton.toml";
    let pp = paper::pelton();
    // D/U = 1.53 ms: the paper's converged state tU/H = 13.05 is 20 ms.
    let (t_end, window) = if a.quick {
        (0.008, [0.005, 0.008])
    } else {
        (0.02, [0.012, 0.02])
    };
    let full: &Plan = &[("d6", 6.0, 0.005), ("d10", 10.0, 0.003)];
    let quick: &Plan = &[("d6", 6.0, 0.005)];
    let plan = if a.quick { quick } else { full };
    // A run that fails (the unshifted jet can go unstable at impact) is reported, not fatal.
    let mut runs: Vec<JetRun> = Vec::new();
    // (D/Δ, shifting) of each run, in the order of `runs`: lniips then none per resolution.
    let mut meta: Vec<(f64, &str)> = Vec::new();
    let mut failed: Vec<(f64, &str, String)> = Vec::new();
    for &(label, dd, dx) in plan {
        for method in ["lniips", "none"] {
            let mut sets = vec![
                format!("dx={dx}"),
                format!("t_end={t_end}"),
                format!("probes.average=[{},{}]", window[0], window[1]),
                format!("shifting.method={method}"),
            ];
            sets.extend(a.sets.iter().cloned());
            let name = format!("{label}_{method}");
            match go(dest, "pelton", case_file, &name, sets, a.reuse) {
                Ok(r) => {
                    runs.push(r);
                    meta.push((dd, method));
                }
                Err(e) => failed.push((dd, method, e.to_string())),
            }
        }
    }
    let du = 0.03 / 19.61;
    let mut o = String::from("## Static Pelton bucket, paper §8.2: Fig. 25, Fig. 27\n\n");
    header(
        &mut o,
        "pelton",
        a,
        &format!(
            "A jet D = 0.03 m, U = 19.61 m/s along −z onto the public bucket of `cases/pelton.toml` (STL, half domain through the splitter), with L-NIIPS + ACS (`lniips`) and without shifting (`none`), to tU/D = {:.1} (the paper shows its converged state at tU/H = {}); averages over tU/D ∈ [{:.1}, {:.1}]. No measurements exist for this bucket: the force is judged against the momentum balance (2 for a jet turned fully back), the pressure by its smoothness.",
            t_end / du,
            pp.converged_tu_over_h,
            window[0] / du,
            window[1] / du
        ),
    );
    let _ = writeln!(
        o,
        "| run | D/Δ | shifting | force / ρQU | mass balance error | particles | steps | wall s |\n|---|---|---|---|---|---|---|---|"
    );
    let mut csv = String::from(
        "run,d_over_dx,shifting,force_ratio,mass_balance_error,particles,steps,wall_seconds\n",
    );
    for (r, (dd, method)) in runs.iter().zip(&meta) {
        let s = &r.summary;
        let force = metric(s, Metric::ForceRatio)?;
        let mass = metric(s, Metric::MassBalanceError)?;
        let _ = writeln!(
            o,
            "| {} | {dd} | {method} | {force:.4} | {mass:.1e} | {} | {} | {:.0} |",
            r.label, s.particles, s.steps, s.wall_seconds
        );
        let _ = writeln!(
            csv,
            "{},{dd},{method},{force:.6e},{mass:.3e},{},{},{:.1}",
            r.label, s.particles, s.steps, s.wall_seconds
        );
    }
    for (dd, method, e) in &failed {
        let _ = writeln!(
            o,
            "| d{dd}_{method} | {dd} | {method} | failed: {} | | | | |",
            e.replace('|', "/").replace('\n', " ")
        );
    }
    // CPU ratio and the cost extrapolated to the paper's resolution.
    let _ = writeln!(
        o,
        "\n| D/Δ | CPU ratio with shifting over without (paper {}, goal ≤ {}) | extrapolated wall time at D/Δ = {} with shifting, 2 cores |\n|---|---|---|",
        pp.cpu_ratio, pp.cpu_ratio_goal, pp.h_over_dx
    );
    for (k, &(dd, method)) in meta.iter().enumerate() {
        if method != "lniips" {
            continue;
        }
        let s = &runs[k];
        // Particles grow as (D/Δ)³ and steps as D/Δ (CFL): the cost as (D/Δ)⁴.
        let hours = s.summary.wall_seconds * (pp.h_over_dx / dd).powi(4) / 3600.0;
        let Some(n) = meta
            .iter()
            .position(|&(d, m)| d == dd && m == "none")
            .map(|j| &runs[j])
        else {
            let _ = writeln!(
                o,
                "| {dd} | — (the run without shifting failed) | {hours:.0} h (× (60/{dd})⁴ from this run) |"
            );
            continue;
        };
        let ratio = s.summary.wall_seconds / n.summary.wall_seconds;
        let _ = writeln!(
            o,
            "| {dd} | {ratio:.2} ({}) | {hours:.0} h (× (60/{dd})⁴ from this run) |",
            if ratio <= pp.cpu_ratio_goal {
                "met"
            } else {
                "not met"
            }
        );
    }
    // Pressure along the probe lines: smoothness and change with resolution.
    let _ = writeln!(
        o,
        "\nTotal variation of the time-averaged Cp along each probe line (smaller is smoother; dry probes left out):\n"
    );
    let mut head = String::from("| run |");
    let mut rule = String::from("|---|");
    for (l, _) in LINES {
        let _ = write!(head, " {l} |");
        rule.push_str("---|");
    }
    let _ = writeln!(o, "{head}\n{rule}");
    let mut table = String::from("run,line,coordinate,cp\n");
    let mut lines = Vec::new();
    for r in &runs {
        let mut row = format!("| {} |", r.label);
        let mut per = Vec::new();
        for (l, axis) in LINES {
            let v = line(r, l, axis)?;
            let _ = write!(row, " {:.3} |", total_variation(&v));
            for (x, c) in &v {
                let _ = writeln!(table, "{},{l},{x:.5},{c:.6}", r.label);
            }
            per.push(v);
        }
        let _ = writeln!(o, "{row}");
        lines.push(per);
    }
    let find = |dd: f64, m: &str| meta.iter().position(|&(d, mm)| d == dd && mm == m);
    let resolutions: Vec<f64> = plan.iter().map(|p| p.1).collect();
    if resolutions.len() == 2 {
        let (r0, r1) = (resolutions[0], resolutions[1]);
        let parts: Vec<String> = ["lniips", "none"]
            .iter()
            .filter_map(|m| {
                let (i, j) = (find(r0, m)?, find(r1, m)?);
                let d: Vec<String> = (0..LINES.len())
                    .map(|l| format!("{:.3}", rms_difference(&lines[i][l], &lines[j][l])))
                    .collect();
                Some(format!("{m} {}", d.join(" / ")))
            })
            .collect();
        if !parts.is_empty() {
            let _ = writeln!(
                o,
                "\nRMS change of the line Cp from D/Δ = {r0} to {r1} (same shifting; lines in the order of the table): {}.\n",
                parts.join("; ")
            );
        }
    }
    let _ = writeln!(o, "\nCommands: {}.\n", commands(case_file, &runs));
    for &dd in &resolutions {
        for (family, range, axis) in [("across", 0..3, "x (m)"), ("along", 3..6, "y (m)")] {
            let mut plot = Plot {
                title: format!("Pelton bucket, D/dx = {dd}: Cp along the lines {family} the cups"),
                xlabel: axis.into(),
                ylabel: "Cp".into(),
                log_y: false,
                curves: Vec::new(),
            };
            for method in ["lniips", "none"] {
                let Some(j) = find(dd, method) else {
                    continue;
                };
                for l in range.clone() {
                    let v = &lines[j][l];
                    plot.curves.push(Curve {
                        label: format!("{} {method}", LINES[l].0),
                        x: v.iter().map(|e| e.0).collect(),
                        y: v.iter().map(|e| e.1).collect(),
                        markers: false,
                    });
                }
            }
            if plot.curves.is_empty() {
                continue;
            }
            let file = format!("pelton_cp_{family}_d{dd}.png");
            dest.plot(&file, &plot)?;
            let _ = writeln!(o, "![Cp {family}, D/Δ = {dd}](results/{file})\n");
        }
    }
    let mut force = Plot {
        title: "Pelton bucket: force along the jet over rho Q U".into(),
        xlabel: "t U/D".into(),
        ylabel: "F / (rho Q U)".into(),
        log_y: false,
        curves: Vec::new(),
    };
    for r in &runs {
        let (t, f) = read_columns(&r.dir.join("series.csv"), "t", "force_ratio_instant")?;
        force.curves.push(Curve {
            label: r.label.clone(),
            x: t.iter().map(|t| t / du).collect(),
            y: f,
            markers: false,
        });
    }
    dest.plot("pelton_force.png", &force)?;
    let _ = writeln!(
        o,
        "![Bucket force over time](results/pelton_force.png)\n\nTables: `results/pelton.csv`, `results/pelton_cp.csv` (the probe lines).\n"
    );
    dest.publish(
        "pelton",
        &o,
        &[("pelton.csv", &csv), ("pelton_cp.csv", &table)],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variation_and_difference_skip_dry_probes() {
        let a = [(0.0, 1.0), (1.0, f64::NAN), (2.0, 0.5), (3.0, 0.75)];
        assert_eq!(total_variation(&a), 0.75);
        let b = [(0.0, 1.5), (1.0, 0.0), (2.0, 0.5), (3.0, 0.75)];
        assert!((rms_difference(&a, &b) - (0.25f64 / 3.0).sqrt()).abs() < 1e-15);
    }
}
