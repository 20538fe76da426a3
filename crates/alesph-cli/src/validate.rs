//! `alesph validate core`: the measurements of the ALE-SPH core (no shifting) on the
//! Taylor–Green vortex, written as a table into `docs/validation.md` (between markers, so
//! other validation sections stay) and as CSV into `docs/results/core.csv`.

use crate::cli::{Args, CliError};
use alesph::config::Case;
use alesph::io::{write_png, Curve, Plot};
use alesph::run::{run, RunOptions, Summary};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

struct Row {
    group: &'static str,
    label: &'static str,
    sets: Vec<String>,
}

fn rows(quick: bool) -> Vec<Row> {
    let mut v = Vec::new();
    let paper = ["scheme.riemann=pvrs", "scheme.limiter=minmod"];
    let s = |x: &[&str]| x.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    // METHOD.md §2b: short runs to tU/L = 0.025.
    let short: &[(&'static str, &[&str])] = &[
        ("PVRS + minmod (paper as printed)", &paper),
        (
            "same, Δ/L = 0.01",
            &["scheme.riemann=pvrs", "scheme.limiter=minmod", "dx=0.01"],
        ),
        (
            "PVRS + unlimited MUSCL",
            &["scheme.riemann=pvrs", "scheme.limiter=none"],
        ),
        (
            "PVRS + van Albada",
            &["scheme.riemann=pvrs", "scheme.limiter=van_albada"],
        ),
        (
            "low-dissipation PVRS + minmod (default)",
            &["scheme.riemann=low_dissipation"],
        ),
        (
            "PVRS + minmod, h = 1.5Δ",
            &["scheme.riemann=pvrs", "h_over_dx=1.5"],
        ),
    ];
    for (label, extra) in short {
        let mut sets = s(&["dx=0.02", "t_end=0.025", "re=0"]);
        sets.extend(s(extra));
        v.push(Row {
            group: "2b",
            label,
            sets,
        });
    }
    let mut fo = s(&[
        "dx=0.04",
        "t_end=0.1",
        "re=0",
        "scheme.riemann=pvrs",
        "scheme.limiter=first_order",
    ]);
    fo.push("series_every=1".into());
    v.push(Row {
        group: "2b",
        label: "first order, Δ/L = 0.04, to t = 0.1",
        sets: fo,
    });
    let dxs: &[&str] = if quick { &["0.02"] } else { &["0.02", "0.01"] };
    for dx in dxs {
        for (label, scheme) in [
            ("paper (PVRS + minmod)", &paper[..]),
            (
                "default (low-dissipation PVRS + minmod)",
                &["scheme.riemann=low_dissipation"][..],
            ),
            (
                "default + renormalised volume",
                &[
                    "scheme.riemann=low_dissipation",
                    "scheme.volume=renormalised",
                ][..],
            ),
        ] {
            let mut sets = s(&["t_end=1.0", "re=0"]);
            sets.push(format!("dx={dx}"));
            sets.extend(s(scheme));
            v.push(Row {
                group: "inviscid",
                label,
                sets,
            });
        }
    }
    let re_dx = if quick { "0.02" } else { "0.01" };
    for (label, scheme) in [
        ("paper (PVRS + minmod)", &paper[..]),
        (
            "default (low-dissipation PVRS + minmod)",
            &["scheme.riemann=low_dissipation"][..],
        ),
        (
            "default + renormalised volume",
            &[
                "scheme.riemann=low_dissipation",
                "scheme.volume=renormalised",
            ][..],
        ),
        (
            "default + L-NIIPS + ACS (paper Case 1 parameters)",
            &["scheme.riemann=low_dissipation", "shifting.method=lniips"][..],
        ),
    ] {
        let mut sets = s(&["t_end=1.0", "re=100"]);
        sets.push(format!("dx={re_dx}"));
        sets.extend(s(scheme));
        v.push(Row {
            group: "re100",
            label,
            sets,
        });
    }
    v
}

pub fn validate_cmd(what: &str, a: Args) -> Result<(), CliError> {
    match what {
        "core" => {}
        "tgv" => return validate_tgv(&a),
        "tgv-convergence" => return validate_tgv_convergence(a.quick, a.reuse),
        "tgv-volume" => return validate_tgv_volume(a.quick, a.reuse),
        _ => {
            return Err(CliError::Usage(format!(
                "unknown validation `{what}`: available: core, tgv, tgv-convergence, tgv-volume"
            )))
        }
    }
    let quick = a.quick;
    let case_file = "cases/tgv2d.toml";
    let mut results: Vec<(Row, Result<Summary, String>)> = Vec::new();
    for row in rows(quick) {
        let case = Case::load(Path::new(case_file), &row.sets)
            .map_err(|e| CliError::Run(e.to_string()))?;
        let out = Path::new("runs/validate-core").join(row.sets.join("_").replace(['=', '.'], "-"));
        eprintln!("validate core: {} [{}]", row.label, row.sets.join(" "));
        let opts = RunOptions { out, frames: false };
        // A run that goes unstable is a result too: record it and go on.
        let s = run(&case, case_file, &opts, &mut |_| {}).map_err(|e| e.to_string());
        if let Err(e) = &s {
            eprintln!("  {e}");
        }
        results.push((row, s));
    }
    let mut md = render(&results, quick);
    let mut plot = Plot {
        title: "TGV kinetic energy, no shifting unless said".into(),
        xlabel: "t U/L".into(),
        ylabel: "E/E0".into(),
        log_y: false,
        curves: Vec::new(),
    };
    let finest = results
        .iter()
        .filter_map(|(r, s)| s.as_ref().ok().map(|s| (r, s)))
        .filter(|(r, _)| r.group != "2b");
    let mut exact_added = false;
    for (row, s) in finest {
        if s.resolved_case.dx > 0.015 && !quick {
            continue;
        }
        let dir = Path::new("runs/validate-core").join(row.sets.join("_").replace(['=', '.'], "-"));
        let (t, e) = read_columns(&dir.join("series.csv"), "t", "kinetic_energy_ratio")?;
        if row.group == "re100" && !exact_added {
            let (t2, ex) =
                read_columns(&dir.join("series.csv"), "t", "kinetic_energy_ratio_exact")?;
            plot.curves.push(Curve {
                label: "exact, Re = 100".into(),
                x: t2,
                y: ex,
                markers: true,
            });
            exact_added = true;
        }
        let re = if row.group == "re100" {
            "Re=100"
        } else {
            "inviscid"
        };
        plot.curves.push(Curve {
            label: format!("{re}: {}", short(row.label)),
            x: t,
            y: e,
            markers: false,
        });
    }
    std::fs::create_dir_all("docs/results")
        .map_err(|e| CliError::Run(format!("docs/results: {e}")))?;
    write_png(Path::new("docs/results/core_energy.png"), &plot)
        .map_err(|e| CliError::Run(format!("docs/results/core_energy.png: {e}")))?;
    md.push_str("![Kinetic energy over time](results/core_energy.png)\n\n");
    write_section("docs/validation.md", "core", &md)
        .map_err(|e| CliError::Run(format!("docs/validation.md: {e}")))?;
    let csv = render_csv(&results);
    std::fs::create_dir_all("docs/results")
        .map_err(|e| CliError::Run(format!("docs/results: {e}")))?;
    std::fs::write("docs/results/core.csv", csv)
        .map_err(|e| CliError::Run(format!("docs/results/core.csv: {e}")))?;
    println!("wrote docs/validation.md (section core) and docs/results/core.csv");
    Ok(())
}

fn m(s: &Summary, k: &str) -> f64 {
    s.metrics.get(k).copied().unwrap_or(f64::NAN)
}

fn command(row: &Row) -> String {
    let sets: Vec<String> = row.sets.iter().map(|s| format!("--set {s}")).collect();
    format!("alesph run cases/tgv2d.toml {}", sets.join(" "))
}

fn render(results: &[(Row, Result<Summary, String>)], quick: bool) -> String {
    let mut o = String::new();
    let host = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let _ = writeln!(
        o,
        "## ALE-SPH core on the Taylor–Green vortex, no shifting\n"
    );
    let _ = writeln!(
        o,
        "Written by `alesph validate core{}` on {} ({} threads). Each row's command is below its table. \
         KE loss is `1 − E/E0` in %; `exact` is the loss of the analytic solution, `exp(−16π²t/Re)`.\n",
        if quick { " --quick" } else { "" },
        host,
        rayon::current_num_threads()
    );
    let groups = [
        ("2b", "### METHOD.md §2b table reproduced (Δ/L = 0.02, inviscid, to tU/L = 0.025 unless said)"),
        ("inviscid", "### Inviscid TGV to tU/L = 1"),
        ("re100", "### Viscous TGV, Re = 100, to tU/L = 1"),
    ];
    for (g, title) in groups {
        let _ = writeln!(o, "{title}\n");
        let _ = writeln!(o, "| scheme | Δ/L | particles | KE loss % | exact % | L2(u) | L2(p) | p(½,½) error % | volume error % | wall s |");
        let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|");
        let mut cmds = String::new();
        for (row, s) in results.iter().filter(|(r, _)| r.group == g) {
            let _ = writeln!(cmds, "- {}: `{}`", row.label, command(row));
            let s = match s {
                Ok(s) => s,
                Err(e) => {
                    let _ = writeln!(
                        o,
                        "| {} | — | — | stopped: {} |||||||",
                        row.label,
                        e.replace('|', "/")
                    );
                    continue;
                }
            };
            let dx = s.resolved_case.dx;
            let _ = writeln!(
                o,
                "| {} | {} | {} | {:.3} | {:.3} | {:.2e} | {:.2e} | {:.2} | {:.2e} | {:.1} |",
                row.label,
                dx,
                s.particles,
                (1.0 - m(s, "kinetic_energy_ratio")) * 100.0,
                (1.0 - m(s, "kinetic_energy_ratio_exact")) * 100.0,
                m(s, "l2_u"),
                m(s, "l2_p"),
                m(s, "p_mid_error_pct"),
                m(s, "volume_error_pct"),
                s.wall_seconds
            );
        }
        let _ = writeln!(o, "\n{cmds}");
    }
    o
}

fn render_csv(results: &[(Row, Result<Summary, String>)]) -> String {
    let mut o = String::from("group,label,dx,t_end,re,particles,steps,wall_seconds,ke_ratio,ke_ratio_exact,l2_u,l2_p,p_mid_error_pct,volume_error_pct,overrides\n");
    for (row, s) in results {
        let Ok(s) = s else {
            let _ = writeln!(
                o,
                "{},\"{}\",,,,,,,,,,,,,\"{}\"",
                row.group,
                row.label,
                row.sets.join(" ")
            );
            continue;
        };
        let c = &s.resolved_case;
        let _ = writeln!(
            o,
            "{},\"{}\",{},{},{},{},{},{:.3},{:.8e},{:.8e},{:.6e},{:.6e},{:.6e},{:.6e},\"{}\"",
            row.group,
            row.label,
            c.dx,
            s.t_end,
            c.re,
            s.particles,
            s.steps,
            s.wall_seconds,
            m(s, "kinetic_energy_ratio"),
            m(s, "kinetic_energy_ratio_exact"),
            m(s, "l2_u"),
            m(s, "l2_p"),
            m(s, "p_mid_error_pct"),
            m(s, "volume_error_pct"),
            row.sets.join(" ")
        );
    }
    o
}

/// Replaces (or appends) the text between `<!-- BEGIN name -->` and `<!-- END name -->`.
pub fn write_section(path: &str, name: &str, body: &str) -> std::io::Result<()> {
    let begin = format!("<!-- BEGIN {name} -->");
    let end = format!("<!-- END {name} -->");
    let old = std::fs::read_to_string(path).unwrap_or_else(|_| "# Validation\n\n".to_string());
    let block = format!("{begin}\n{body}{end}\n");
    let new = match (old.find(&begin), old.find(&end)) {
        (Some(a), Some(b)) if b > a => format!(
            "{}{}{}",
            &old[..a],
            block,
            &old[b + end.len()..].trim_start_matches('\n')
        ),
        _ => format!("{}\n\n{block}", old.trim_end()),
    };
    std::fs::write(path, new)
}

/// Paper Table 1: (threshold, limit as a fraction of Δ, pressure error %, L2(p), L2(u)).
const TABLE1: [(f64, f64, f64, f64, f64); 6] = [
    (0.004, 0.02, 2.7, 0.0298, 0.0037),
    (0.004, 0.05, 5.2, 0.0341, 0.0039),
    (0.004, 0.10, 6.6, 0.0365, 0.0038),
    (0.001, 0.02, 3.1, 0.0303, 0.0033),
    (0.016, 0.02, 10.2, 0.0539, 0.0052),
    (0.064, 0.02, 15.1, 0.1638, 0.0107),
];

/// Paper Fig. 5: CPU time relative to no shifting, Cases 1–4 (Case 1 and 4 given in the text).
const FIG5: [Option<f64>; 4] = [Some(1.42), None, None, Some(1.61)];

/// `alesph validate tgv`: paper Table 1 (six shifting set-ups, inviscid, tU/L = 1), the CPU
/// time relative to a run without shifting made in the same invocation (Fig. 5), and the
/// L∞(∇C) histories of Cases 1–4 (Fig. 6) as CSV.
pub fn validate_tgv(a: &Args) -> Result<(), CliError> {
    let case_file = "cases/tgv2d.toml";
    let dx = if a.quick { "0.02" } else { "0.01" };
    let mut base = vec![format!("dx={dx}"), "t_end=1.0".into(), "re=0".into()];
    // `--set KEY=VALUE` overrides apply to every run (e.g. the settings of `ACCURATE_TGV`).
    base.extend(a.sets.iter().cloned());
    let go = |label: &str, extra: &[String]| -> Result<(Vec<String>, Summary, PathBuf), CliError> {
        let mut sets = base.clone();
        sets.extend_from_slice(extra);
        let case =
            Case::load(Path::new(case_file), &sets).map_err(|e| CliError::Run(e.to_string()))?;
        let out = Path::new("runs/validate-tgv").join(label);
        eprintln!("validate tgv: {label} [{}]", sets.join(" "));
        let opts = RunOptions {
            out: out.clone(),
            frames: false,
        };
        let s = run(&case, case_file, &opts, &mut |_| {})
            .map_err(|e| CliError::Run(format!("{case_file}: {e}")))?;
        Ok((sets, s, out))
    };
    let (base_sets, none, _) = go("no-shifting", &[])?;
    let mut rows = Vec::new();
    for (k, (thr, lim, ..)) in TABLE1.iter().enumerate() {
        let extra = vec![
            "shifting.method=lniips".to_string(),
            format!("shifting.threshold={thr}"),
            format!("shifting.max_shift={lim}"),
        ];
        rows.push(go(&format!("case{}", k + 1), &extra)?);
    }
    let mut o = String::new();
    let _ = writeln!(
        o,
        "## Taylor–Green vortex with L-NIIPS + ACS: paper Table 1, Fig. 5, Fig. 6\n"
    );
    let _ = writeln!(
        o,
        "Written by `alesph validate tgv{}{}` on {} ({} threads). Inviscid, Δ/L = {dx}, tU/L = 1, {}. \
         Paper values in parentheses (paper: Δ/L = 0.01). CPU ratio: wall time of \
         the run over the run without shifting made in the same invocation.\n",
        if a.quick { " --quick" } else { "" },
        if a.sets.is_empty() {
            String::new()
        } else {
            format!(" {}", set_flags(&a.sets))
        },
        cpu_name(),
        rayon::current_num_threads(),
        if a.sets.is_empty() {
            "default scheme (low-dissipation PVRS + minmod)".to_string()
        } else {
            format!("default scheme with `{}`", a.sets.join(" "))
        }
    );
    let _ = writeln!(o, "| case | threshold | limit % Δ | p(½,½) error % | L2(p) | L2(u) | L∞(∇C) end | Newton its/step | CPU ratio |");
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|");
    let _ = writeln!(
        o,
        "| no shifting | — | — | {:.2} | {:.4} | {:.4} | {:.4} | — | 1 ({:.0} s) |",
        m(&none, "p_mid_error_pct"),
        m(&none, "l2_p"),
        m(&none, "l2_u"),
        m(&none, "linf_gradc"),
        none.wall_seconds
    );
    let mut csv = String::from("case,threshold,max_shift,p_mid_error_pct,l2_p,l2_u,linf_gradc,newton_iterations,steps,wall_seconds,cpu_ratio,paper_p_error_pct,paper_l2_p,paper_l2_u\n");
    for (k, ((_, s, _), (thr, lim, pe, lp, lu))) in rows.iter().zip(TABLE1).enumerate() {
        let ratio = s.wall_seconds / none.wall_seconds;
        let paper_ratio = FIG5
            .get(k)
            .copied()
            .flatten()
            .map(|r| format!(" ({r})"))
            .unwrap_or_default();
        let _ = writeln!(
            o,
            "| {} | {thr} | {} | {:.2} ({pe}) | {:.4} ({lp}) | {:.4} ({lu}) | {:.4} | {:.2} | {:.2}{} |",
            k + 1,
            lim * 100.0,
            m(s, "p_mid_error_pct"),
            m(s, "l2_p"),
            m(s, "l2_u"),
            m(s, "linf_gradc"),
            m(s, "newton_iterations") / s.steps as f64,
            ratio,
            paper_ratio
        );
        let _ = writeln!(
            csv,
            "{},{thr},{lim},{:.6e},{:.6e},{:.6e},{:.6e},{},{},{:.3},{:.4},{pe},{lp},{lu}",
            k + 1,
            m(s, "p_mid_error_pct"),
            m(s, "l2_p"),
            m(s, "l2_u"),
            m(s, "linf_gradc"),
            m(s, "newton_iterations"),
            s.steps,
            s.wall_seconds,
            ratio
        );
    }
    let _ = writeln!(o, "\nCommands: `alesph run {case_file} {}` (no shifting) and, for case k, the same with `--set shifting.method=lniips --set shifting.threshold=THR --set shifting.max_shift=LIMIT`.", base_sets.iter().map(|s| format!("--set {s}")).collect::<Vec<_>>().join(" "));
    let _ = writeln!(
        o,
        "L∞(∇C) after shifting over time, Cases 1–4 (Fig. 6): `docs/results/tgv_linf.csv`.\n"
    );
    // Fig. 6 data: L∞ after shifting per series row of Cases 1–4.
    let mut fig6 = String::from("case,t,linf_gradc_after\n");
    for (k, (_, _, out)) in rows.iter().enumerate().take(4) {
        let text = std::fs::read_to_string(out.join("series.csv"))
            .map_err(|e| CliError::Run(format!("{}: {e}", out.display())))?;
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
        let (Some(ti), Some(li)) = (
            header.iter().position(|c| *c == "t"),
            header.iter().position(|c| *c == "linf_gradc_after"),
        ) else {
            continue;
        };
        for l in lines.skip(1) {
            let f: Vec<&str> = l.split(',').collect();
            let _ = writeln!(fig6, "{},{},{}", k + 1, f[ti], f[li]);
        }
    }
    let mut plot = Plot {
        title: "Inviscid TGV: Linf(grad C) after shifting (paper Fig. 6)".into(),
        xlabel: "t U/L".into(),
        ylabel: "max h|grad C|".into(),
        log_y: true,
        curves: Vec::new(),
    };
    for (k, (_, _, out)) in rows.iter().enumerate().take(4) {
        let (t, l) = read_columns(&out.join("series.csv"), "t", "linf_gradc_after")?;
        let (thr, lim, ..) = TABLE1[k];
        plot.curves.push(Curve {
            label: format!("Case {}: {thr}, {}%", k + 1, lim * 100.0),
            x: t,
            y: l,
            markers: false,
        });
    }
    std::fs::create_dir_all("docs/results")
        .map_err(|e| CliError::Run(format!("docs/results: {e}")))?;
    write_png(Path::new("docs/results/tgv_linf.png"), &plot)
        .map_err(|e| CliError::Run(format!("docs/results/tgv_linf.png: {e}")))?;
    let _ = writeln!(o, "![L∞(∇C) over time, Cases 1–4](results/tgv_linf.png)\n");
    write_section("docs/validation.md", "tgv", &o)
        .map_err(|e| CliError::Run(format!("docs/validation.md: {e}")))?;
    std::fs::create_dir_all("docs/results")
        .map_err(|e| CliError::Run(format!("docs/results: {e}")))?;
    std::fs::write("docs/results/tgv_table1.csv", csv)
        .map_err(|e| CliError::Run(format!("docs/results/tgv_table1.csv: {e}")))?;
    std::fs::write("docs/results/tgv_linf.csv", fig6)
        .map_err(|e| CliError::Run(format!("docs/results/tgv_linf.csv: {e}")))?;
    println!("wrote docs/validation.md (section tgv), docs/results/tgv_table1.csv and docs/results/tgv_linf.csv");
    Ok(())
}

/// Two columns of a `series.csv`.
fn read_columns(path: &Path, a: &str, b: &str) -> Result<(Vec<f64>, Vec<f64>), CliError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::Run(format!("{}: {e}", path.display())))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|c| *c == name)
            .ok_or_else(|| CliError::Run(format!("{}: no column {name}", path.display())))
    };
    let (ia, ib) = (col(a)?, col(b)?);
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        x.push(f[ia].parse().unwrap_or(f64::NAN));
        y.push(f[ib].parse().unwrap_or(f64::NAN));
    }
    Ok((x, y))
}

/// The first words of a row label, for legends.
fn short(label: &str) -> String {
    label
        .split(" (")
        .next()
        .unwrap_or(label)
        .chars()
        .take(26)
        .collect()
}

fn cpu_name() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}

/// The most accurate TGV scheme measured in docs/validation.md ("Table 1 Case 1 toward the
/// paper", row 25): symmetric kernel-gradient correction of the volume rate and the pressure flux,
/// consistent ACS volume flux, volume closure, unlimited MUSCL and a floor of 0.05 under the
/// low-dissipation switch.
pub const ACCURATE_TGV: [&str; 5] = [
    "scheme.correction=symmetric",
    "shifting.acs_volume=consistent",
    "scheme.volume_closure=true",
    "scheme.limiter=none",
    "scheme.beta_min=0.05",
];

/// Runs `cases/tgv2d.toml` with `sets` into `runs/<group>/<label>`; with `reuse`, a
/// `summary.json` already there whose resolved case is the same is read instead.
fn tgv_run(group: &str, label: &str, sets: &[String], reuse: bool) -> Result<Summary, CliError> {
    let case_file = "cases/tgv2d.toml";
    let case = Case::load(Path::new(case_file), sets).map_err(|e| CliError::Run(e.to_string()))?;
    let out = Path::new("runs").join(group).join(label);
    if reuse {
        if let Some(s) = reused(&out, &case) {
            eprintln!("{group}: {label}: reused {}", out.display());
            return Ok(s);
        }
    }
    eprintln!("{group}: {label} [{}]", sets.join(" "));
    let opts = RunOptions {
        out: out.clone(),
        frames: false,
    };
    run(&case, case_file, &opts, &mut |_| {}).map_err(|e| CliError::Run(format!("{label}: {e}")))
}

/// The summary of an earlier run in `out` if it ran the same resolved case to its end.
fn reused(out: &Path, case: &Case) -> Option<Summary> {
    let text = std::fs::read_to_string(out.join("summary.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    let same = v.get("resolved_case")? == &serde_json::to_value(case).ok()?;
    let t_end = v.get("t_end")?.as_f64()?;
    if !same || t_end < case.t_end * (1.0 - 1e-9) {
        return None;
    }
    let metrics = v
        .get("metrics")?
        .as_object()?
        .iter()
        .filter_map(|(k, x)| Some((k.clone(), x.as_f64()?)))
        .collect();
    let u = |k: &str| v.get(k).and_then(|x| x.as_u64()).unwrap_or(0) as usize;
    Some(Summary {
        case: case.case,
        case_file: v.get("case_file")?.as_str()?.to_string(),
        dimension: u("dimension"),
        particles: u("particles"),
        steps: u("steps"),
        t_end,
        wall_seconds: v.get("wall_seconds")?.as_f64()?,
        pair_interactions: v.get("pair_interactions")?.as_f64()?,
        threads: u("threads"),
        metrics,
        resolved_case: case.clone(),
    })
}

fn sets_of(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn set_flags(sets: &[String]) -> String {
    sets.iter()
        .map(|s| format!("--set {s}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// `alesph validate tgv-convergence`: paper Fig. 7, the mid-point pressure error Eq. (24) at
/// tU/L = 1 of the inviscid TGV against Δ/L for Cases 1 and 4 with the accurate scheme,
/// with the observed order between successive resolutions. `quick`: Δ/L = 0.04 and 0.02.
pub fn validate_tgv_convergence(quick: bool, reuse: bool) -> Result<(), CliError> {
    // Paper Fig. 7 runs Δ/L = 0.02 … 0.0025. Here the finest is 0.005 for Case 1 only: on the
    // 2-core development machine (2 threads, shared) Case 1 at 0.005 took 24 min, each halving
    // of Δ costs about 8× (4× the particles, 2× the steps), so 0.0025 would take about 3 h;
    // Case 4 took 2.6× Case 1 at Δ/L = 0.02 (124 s against 48 s), so Case 4 at 0.005 would
    // take about an hour, more than the study had left.
    let plan: [(usize, f64, &[f64]); 2] = if quick {
        [(1, 0.004, &[0.04, 0.02]), (4, 0.001, &[0.04, 0.02])]
    } else {
        [(1, 0.004, &[0.02, 0.01, 0.005]), (4, 0.001, &[0.02, 0.01])]
    };
    let mut o = String::new();
    let mut csv = String::from(
        "case,threshold,dx,particles,steps,wall_seconds,threads,p_mid_error_pct,l2_p,l2_u,volume_error_pct,observed_order\n",
    );
    let _ = writeln!(o, "## Mid-point pressure convergence: paper Fig. 7\n");
    let _ = writeln!(
        o,
        "Written by `alesph validate tgv-convergence{}` on {}. Inviscid TGV, tU/L = 1, \
         shift limit 2 % Δ, scheme `{}` (see \"Table 1 Case 1 toward the paper\"). \
         Order: `log(ε(2Δ)/ε(Δ))/log 2` between successive rows. Each row's thread count is its own \
         (runs under `runs/validate-tgv-convergence/` are read back with `--reuse` when their resolved \
         case is the same).\n",
        if quick { " --quick" } else { "" },
        cpu_name(),
        ACCURATE_TGV.join(" ")
    );
    let _ = writeln!(
        o,
        "| case | Δ/L | particles | p(½,½) error % | order | L2(p) | L2(u) | wall s (threads) |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|");
    let mut plot = Plot {
        title: "Inviscid TGV: mid-point pressure error at tU/L = 1 (paper Fig. 7)".into(),
        xlabel: "log10(dx/L)".into(),
        ylabel: "p(L/2,L/2) error %".into(),
        log_y: true,
        curves: Vec::new(),
    };
    let mut cmds = String::new();
    let mut first_err = None;
    for (k, thr, dxs) in plan {
        let (mut xs, mut ys) = (Vec::new(), Vec::new());
        let mut prev: Option<f64> = None;
        for &dx in dxs {
            let mut sets = vec![
                format!("dx={dx}"),
                "t_end=1.0".into(),
                "re=0".into(),
                "shifting.method=lniips".into(),
                format!("shifting.threshold={thr}"),
                "shifting.max_shift=0.02".into(),
            ];
            sets.extend(sets_of(&ACCURATE_TGV));
            let label = format!("case{k}-dx{dx}").replace('.', "_");
            let s = tgv_run("validate-tgv-convergence", &label, &sets, reuse)?;
            let e = m(&s, "p_mid_error_pct");
            first_err.get_or_insert((dx, e));
            let order = prev.map(|p| (p / e).ln() / 2f64.ln());
            prev = Some(e);
            let ord = order
                .map(|x| format!("{x:.2}"))
                .unwrap_or_else(|| "—".into());
            let _ = writeln!(
                o,
                "| {k} | {dx} | {} | {e:.3} | {ord} | {:.4} | {:.4} | {:.0} ({} thr) |",
                s.particles,
                m(&s, "l2_p"),
                m(&s, "l2_u"),
                s.wall_seconds,
                s.threads
            );
            let _ = writeln!(
                csv,
                "{k},{thr},{dx},{},{},{:.3},{},{e:.6e},{:.6e},{:.6e},{:.6e},{}",
                s.particles,
                s.steps,
                s.wall_seconds,
                s.threads,
                m(&s, "l2_p"),
                m(&s, "l2_u"),
                m(&s, "volume_error_pct"),
                order.map(|x| format!("{x:.4}")).unwrap_or_default()
            );
            let _ = writeln!(
                cmds,
                "- Case {k}, Δ/L = {dx}: `alesph run cases/tgv2d.toml {}`",
                set_flags(&sets)
            );
            xs.push(dx.log10());
            ys.push(e);
        }
        plot.curves.push(Curve {
            label: format!("Case {k} (threshold {thr})"),
            x: xs,
            y: ys,
            markers: false,
        });
    }
    // Slope-2 guide through the coarsest Case 1 point.
    if let Some((d0, e0)) = first_err {
        let x0 = d0.log10();
        let xs: Vec<f64> = plan[0].2.iter().map(|d| d.log10()).collect();
        let ys = xs.iter().map(|x| e0 * 10f64.powf(2.0 * (x - x0))).collect();
        plot.curves.push(Curve {
            label: "slope 2".into(),
            x: xs,
            y: ys,
            markers: true,
        });
    }
    let _ = writeln!(o, "\n{cmds}");
    std::fs::create_dir_all("docs/results")
        .map_err(|e| CliError::Run(format!("docs/results: {e}")))?;
    write_png(Path::new("docs/results/tgv_convergence.png"), &plot)
        .map_err(|e| CliError::Run(format!("docs/results/tgv_convergence.png: {e}")))?;
    let _ = writeln!(
        o,
        "![Mid-point pressure error against Δ/L](results/tgv_convergence.png)\n"
    );
    write_section("docs/validation.md", "tgv-convergence", &o)
        .map_err(|e| CliError::Run(format!("docs/validation.md: {e}")))?;
    std::fs::write("docs/results/tgv_convergence.csv", csv)
        .map_err(|e| CliError::Run(format!("docs/results/tgv_convergence.csv: {e}")))?;
    println!("wrote docs/validation.md (section tgv-convergence), docs/results/tgv_convergence.csv and .png");
    Ok(())
}

/// `alesph validate tgv-volume`: paper Fig. 9, the volume error Eq. (25) over time of the
/// viscous TGV (Re = 100) with L-NIIPS + ACS (Case 1 parameters), for alesph's default scheme
/// and the accurate scheme without its volume closure (with it, Eq. (25) is zero by
/// construction). Δ/L = 0.01 (`quick`: 0.02): the paper's 0.0025 would take about 10 h a run
/// on the 2-core development machine (see `validate_tgv_convergence`).
pub fn validate_tgv_volume(quick: bool, reuse: bool) -> Result<(), CliError> {
    let dx = if quick { 0.02 } else { 0.01 };
    let accurate: Vec<&str> = ACCURATE_TGV
        .iter()
        .copied()
        .filter(|s| !s.starts_with("scheme.volume_closure"))
        .collect();
    let variants: [(&str, &str, Vec<&str>); 2] = [
        (
            "default",
            "alesph default (low-dissipation PVRS + minmod, paper ACS)",
            vec![],
        ),
        ("accurate", "accurate scheme without closure", accurate),
    ];
    let mut o = String::new();
    let _ = writeln!(o, "## Volume error of the viscous TGV: paper Fig. 9\n");
    let _ = writeln!(
        o,
        "Written by `alesph validate tgv-volume{}` on {}. TGV, Re = 100, Δ/L = {dx} \
         (paper: 0.0025, too long here), L-NIIPS + ACS with the Case 1 parameters, tU/L = 1. Volume error \
         Eq. (25) `|Σω/L² − 1|·100`; the series is `docs/results/tgv_volume.csv`.\n",
        if quick { " --quick" } else { "" },
        cpu_name()
    );
    let _ = writeln!(
        o,
        "| scheme | max volume error % | at tU/L | volume error % at tU/L = 1 | L2(u) | L2(p) | p(½,½) error % | wall s (threads) |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|");
    let mut plot = Plot {
        title: format!("Viscous TGV Re=100, dx/L={dx}: volume error Eq. (25) (paper Fig. 9)"),
        xlabel: "t U/L".into(),
        ylabel: "volume error %".into(),
        log_y: true,
        curves: Vec::new(),
    };
    let mut csv = String::from("scheme,t,volume_error_pct\n");
    let mut cmds = String::new();
    for (name, label, extra) in variants {
        let mut sets = vec![
            format!("dx={dx}"),
            "t_end=1.0".into(),
            "re=100".into(),
            "series_every=5".into(),
            "shifting.method=lniips".into(),
        ];
        sets.extend(sets_of(&extra));
        let s = tgv_run("validate-tgv-volume", name, &sets, reuse)?;
        let dir = Path::new("runs/validate-tgv-volume").join(name);
        let (t, ev) = read_columns(&dir.join("series.csv"), "t", "volume_error_pct")?;
        let (imax, emax) =
            ev.iter()
                .copied()
                .enumerate()
                .fold((0, 0.0), |a, (i, e)| if e > a.1 { (i, e) } else { a });
        let _ = writeln!(
            o,
            "| {label} | {emax:.2e} | {:.3} | {:.2e} | {:.4} | {:.4} | {:.2} | {:.0} ({} thr) |",
            t.get(imax).copied().unwrap_or(f64::NAN),
            m(&s, "volume_error_pct"),
            m(&s, "l2_u"),
            m(&s, "l2_p"),
            m(&s, "p_mid_error_pct"),
            s.wall_seconds,
            s.threads
        );
        for (a, b) in t.iter().zip(&ev) {
            let _ = writeln!(csv, "{name},{a},{b:.6e}");
        }
        let _ = writeln!(
            cmds,
            "- {label}: `alesph run cases/tgv2d.toml {}`",
            set_flags(&sets)
        );
        plot.curves.push(Curve {
            label: label.to_string(),
            x: t,
            y: ev,
            markers: false,
        });
    }
    let _ = writeln!(o, "\n{cmds}");
    std::fs::create_dir_all("docs/results")
        .map_err(|e| CliError::Run(format!("docs/results: {e}")))?;
    write_png(Path::new("docs/results/tgv_volume.png"), &plot)
        .map_err(|e| CliError::Run(format!("docs/results/tgv_volume.png: {e}")))?;
    let _ = writeln!(o, "![Volume error over time](results/tgv_volume.png)\n");
    write_section("docs/validation.md", "tgv-volume", &o)
        .map_err(|e| CliError::Run(format!("docs/validation.md: {e}")))?;
    std::fs::write("docs/results/tgv_volume.csv", csv)
        .map_err(|e| CliError::Run(format!("docs/results/tgv_volume.csv: {e}")))?;
    println!("wrote docs/validation.md (section tgv-volume), docs/results/tgv_volume.csv and .png");
    Ok(())
}
