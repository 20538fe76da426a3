//! `alesph validate core`: the measurements of the ALE-SPH core (no shifting) on the
//! Taylor–Green vortex, written as a table into `docs/validation.md` (between markers, so
//! other validation sections stay) and as CSV into `docs/results/core.csv`.

use crate::plot::{Curve, Plot};
use crate::study::{cpu_name, m, read_columns, threads_label, Dest, Error, Options, QUICK};
use alesph::config::Case;
use alesph::metrics::Metric;
use alesph::run::{run, RunOptions, Summary};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The core scheme of this study on top of `cases/tgv2d.toml` (whose own scheme is the shifted
/// accurate one): the library's scheme (`scheme.preset=alesph` from the command line replaces
/// the case file's scheme keys) without shifting; each row's keys come after these.
pub const CORE_TGV: [&str; 2] = ["scheme.preset=alesph", "shifting.method=none"];

/// The keys of a row's run: [`CORE_TGV`], then the row's own.
fn all_sets(row: &Row) -> Vec<String> {
    CORE_TGV
        .iter()
        .map(|s| s.to_string())
        .chain(row.sets.iter().cloned())
        .collect()
}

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
            "low-dissipation PVRS + minmod",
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
    let (dxs, t_end): (&[&str], &str) = if quick {
        (&[QUICK[0]], QUICK[1])
    } else {
        (&["dx=0.02", "dx=0.01"], "t_end=1.0")
    };
    for dx in dxs {
        for (label, scheme) in [
            ("paper (PVRS + minmod)", &paper[..]),
            (
                "low-dissipation PVRS + minmod",
                &["scheme.riemann=low_dissipation"][..],
            ),
            (
                "low-dissipation + renormalised volume",
                &[
                    "scheme.riemann=low_dissipation",
                    "scheme.volume=renormalised",
                ][..],
            ),
        ] {
            let mut sets = s(&[t_end, "re=0", dx]);
            sets.extend(s(scheme));
            v.push(Row {
                group: "inviscid",
                label,
                sets,
            });
        }
    }
    let re_dx = if quick { QUICK[0] } else { "dx=0.01" };
    for (label, scheme) in [
        ("paper (PVRS + minmod)", &paper[..]),
        (
            "low-dissipation PVRS + minmod",
            &["scheme.riemann=low_dissipation"][..],
        ),
        (
            "low-dissipation + renormalised volume",
            &[
                "scheme.riemann=low_dissipation",
                "scheme.volume=renormalised",
            ][..],
        ),
        (
            "low-dissipation + L-NIIPS + ACS (paper Case 1 parameters)",
            &["scheme.riemann=low_dissipation", "shifting.method=lniips"][..],
        ),
    ] {
        let mut sets = s(&[t_end, "re=100", re_dx]);
        sets.extend(s(scheme));
        v.push(Row {
            group: "re100",
            label,
            sets,
        });
    }
    v
}

/// `alesph validate core`: the rows of [`rows`], the table, the CSV and the energy plot.
pub fn validate_core(a: &Options, dest: &Dest) -> Result<(), Error> {
    let quick = a.quick;
    let case_file = "cases/tgv2d.toml";
    let mut results: Vec<(Row, Result<Summary, String>)> = Vec::new();
    for row in rows(quick) {
        let case = Case::load(Path::new(case_file), &all_sets(&row))
            .map_err(|e| Error::Failed(e.to_string()))?;
        let out = core_run_dir(dest, &row);
        eprintln!("validate core: {} [{}]", row.label, row.sets.join(" "));
        let mut opts = RunOptions::new(out);
        opts.frames = false;
        // A run that goes unstable is a result too: record it and go on.
        let s = run(&case, case_file, &opts, &mut |_| {}).map_err(|e| e.to_string());
        if let Err(e) = &s {
            eprintln!("  {e}");
        }
        results.push((row, s));
    }
    let mut md = render(&results, quick)?;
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
        let dir = core_run_dir(dest, row);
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
    dest.plot("core_energy.png", &plot)?;
    md.push_str("![Kinetic energy over time](results/core_energy.png)\n\n");
    dest.publish("core", &md, &[("core.csv", &render_csv(&results)?)])
}

fn core_run_dir(dest: &Dest, row: &Row) -> PathBuf {
    dest.runs
        .join("validate-core")
        .join(row.sets.join("_").replace(['=', '.'], "-"))
}

fn command(row: &Row) -> String {
    let sets: Vec<String> = all_sets(row).iter().map(|s| format!("--set {s}")).collect();
    format!("alesph run cases/tgv2d.toml {}", sets.join(" "))
}

fn render(results: &[(Row, Result<Summary, String>)], quick: bool) -> Result<String, Error> {
    let mut o = String::new();
    let host = cpu_name();
    let _ = writeln!(
        o,
        "## ALE-SPH core on the Taylor–Green vortex, no shifting\n"
    );
    let _ = writeln!(
        o,
        "Written by `alesph validate core{}` on {} ({}). Each row's command is below its table. \
         KE loss is `1 − E/E0` in %; `exact` is the loss of the analytic solution, `exp(−16π²t/Re)`.{}\n",
        if quick { " --quick" } else { "" },
        host,
        threads_label(rayon::current_num_threads()),
        if quick {
            " Quick mode: the rows to tU/L = 1 run at Δ/L = 0.04 to tU/L = 0.2 instead (a smoke check, not the study)."
        } else {
            ""
        }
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
                (1.0 - m(s, Metric::KineticEnergyRatio)?) * 100.0,
                (1.0 - m(s, Metric::KineticEnergyRatioExact)?) * 100.0,
                m(s, Metric::L2U)?,
                m(s, Metric::L2P)?,
                m(s, Metric::PMidErrorPct)?,
                m(s, Metric::VolumeErrorPct)?,
                s.wall_seconds
            );
        }
        let _ = writeln!(o, "\n{cmds}");
    }
    Ok(o)
}

fn render_csv(results: &[(Row, Result<Summary, String>)]) -> Result<String, Error> {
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
            m(s, Metric::KineticEnergyRatio)?,
            m(s, Metric::KineticEnergyRatioExact)?,
            m(s, Metric::L2U)?,
            m(s, Metric::L2P)?,
            m(s, Metric::PMidErrorPct)?,
            m(s, Metric::VolumeErrorPct)?,
            row.sets.join(" ")
        );
    }
    Ok(o)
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
