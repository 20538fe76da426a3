//! `alesph validate core`: the measurements of the ALE-SPH core (no shifting) on the
//! Taylor–Green vortex, written as a table into `docs/validation.md` (between markers, so
//! other validation sections stay) and as CSV into `docs/results/core.csv`.

use crate::cli::{Args, CliError};
use alesph::config::Case;
use alesph::run::{run, RunOptions, Summary};
use std::fmt::Write as _;
use std::path::Path;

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
    if what != "core" {
        return Err(CliError::Usage(format!(
            "unknown validation `{what}`: available: core"
        )));
    }
    let quick = a.quick;
    let case_file = "cases/tgv2d.toml";
    let mut results: Vec<(Row, Summary)> = Vec::new();
    for row in rows(quick) {
        let case = Case::load(Path::new(case_file), &row.sets)
            .map_err(|e| CliError::Run(e.to_string()))?;
        let out = Path::new("runs/validate-core").join(row.sets.join("_").replace(['=', '.'], "-"));
        eprintln!("validate core: {} [{}]", row.label, row.sets.join(" "));
        let opts = RunOptions { out, frames: false };
        let s = run(&case, case_file, &opts, &mut |_| {})
            .map_err(|e| CliError::Run(format!("{case_file}: {e}")))?;
        results.push((row, s));
    }
    let md = render(&results, quick);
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

fn render(results: &[(Row, Summary)], quick: bool) -> String {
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
            let _ = writeln!(cmds, "- {}: `{}`", row.label, command(row));
        }
        let _ = writeln!(o, "\n{cmds}");
    }
    o
}

fn render_csv(results: &[(Row, Summary)]) -> String {
    let mut o = String::from("group,label,dx,t_end,re,particles,steps,wall_seconds,ke_ratio,ke_ratio_exact,l2_u,l2_p,p_mid_error_pct,volume_error_pct,overrides\n");
    for (row, s) in results {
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
