//! `alesph validate core`: the measurements of the ALE-SPH core (no shifting) on the
//! Taylor–Green vortex, written as a table into `docs/validation.md` (between markers, so
//! other validation sections stay) and as CSV into `docs/results/core.csv`.

use crate::cli::{Args, CliError};
use crate::validate_tgv_study::{set_flags, tgv_baseline, tgv_run, ACCURATE_TGV};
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
    let (dxs, t_end): (&[&str], &str) = if quick {
        (&[QUICK[0]], QUICK[1])
    } else {
        (&["dx=0.02", "dx=0.01"], "t_end=1.0")
    };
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

/// Where a validation writes: `validation.md` and `results/` under `docs`, run folders under
/// `runs`.
pub struct Dest {
    pub docs: PathBuf,
    pub runs: PathBuf,
}

impl Dest {
    /// Full runs write into `docs/` (the committed results) unless `--out` says otherwise;
    /// quick runs never do: they go to `--out`, default `runs/validate-quick/`, runs included.
    fn new(out: Option<&Path>, quick: bool) -> Self {
        let docs = match (out, quick) {
            (Some(d), _) => d.to_path_buf(),
            (None, true) => PathBuf::from("runs/validate-quick"),
            (None, false) => PathBuf::from("docs"),
        };
        let runs = if quick {
            docs.join("runs")
        } else {
            PathBuf::from("runs")
        };
        Self { docs, runs }
    }

    pub fn md(&self) -> PathBuf {
        self.docs.join("validation.md")
    }
    pub fn results(&self, file: &str) -> PathBuf {
        self.docs.join("results").join(file)
    }
    pub fn mkdir_results(&self) -> Result<(), CliError> {
        let d = self.docs.join("results");
        std::fs::create_dir_all(&d).map_err(|e| CliError::Run(format!("{}: {e}", d.display())))
    }

    /// Draws `plot` into `results/FILE`.
    pub fn plot(&self, file: &str, plot: &Plot) -> Result<(), CliError> {
        self.mkdir_results()?;
        let png = self.results(file);
        write_png(&png, plot).map_err(|e| CliError::Run(format!("{}: {e}", png.display())))
    }

    /// Rewrites the study's section of `validation.md` with `body`, writes its tables
    /// `(file, text)` under `results/`, and says so.
    pub fn publish(
        &self,
        section: &str,
        body: &str,
        tables: &[(&str, &str)],
    ) -> Result<(), CliError> {
        self.mkdir_results()?;
        let md = self.md();
        write_section(&md, section, body)
            .map_err(|e| CliError::Run(format!("{}: {e}", md.display())))?;
        for (file, text) in tables {
            write_file(&self.results(file), text)?;
        }
        let names: Vec<&str> = tables.iter().map(|(f, _)| *f).collect();
        println!(
            "wrote {} (section {section}) and {} under {}",
            md.display(),
            names.join(", "),
            self.docs.join("results").display()
        );
        Ok(())
    }
}

pub fn write_file(path: &Path, text: &str) -> Result<(), CliError> {
    std::fs::write(path, text).map_err(|e| CliError::Run(format!("{}: {e}", path.display())))
}

/// A validation study: its command name, what it measures, and the function that reruns it.
pub struct Study {
    pub name: &'static str,
    pub about: &'static str,
    pub run: fn(&Args, &Dest) -> Result<(), CliError>,
}

/// Every validation `alesph validate --all` runs, in order. A new study (moving square, cube,
/// TGV convergence) joins with one entry here.
pub const STUDIES: &[Study] = &[
    Study {
        name: "core",
        about:
            "ALE-SPH core on the Taylor–Green vortex, no shifting (METHOD §2b, inviscid, Re = 100)",
        run: validate_core,
    },
    Study {
        name: "tgv",
        about: "Taylor–Green vortex with L-NIIPS + ACS: paper Table 1, Fig. 5, Fig. 6",
        run: validate_tgv,
    },
    Study {
        name: "tgv-convergence",
        about: "Taylor–Green mid-point pressure error against Δ/L, Cases 1 and 4 (paper Fig. 7)",
        run: crate::validate_tgv_study::validate_tgv_convergence,
    },
    Study {
        name: "tgv-volume",
        about: "Taylor–Green volume error over time, Re = 100, with shifting (paper Fig. 9)",
        run: crate::validate_tgv_study::validate_tgv_volume,
    },
    Study {
        name: "moving-square",
        about: "Moving square (SPHERIC Test 06), Re = 100: drag, maps, mass and volume errors, CPU ratio (paper §7.2)",
        run: crate::validate_walls::validate_moving_square,
    },
    Study {
        name: "cube",
        about: "Walled cube, L-NIIPS alone: L∞(∇C) over 250 iterations, cost, memory (paper §5)",
        run: crate::validate_walls::validate_cube,
    },
];

/// `alesph validate NAME|--all`: full runs write into `docs/` (or `--out`); `--quick` runs
/// write into `--out` (default `runs/validate-quick`), never over the committed results.
pub fn validate_cmd(what: &str, a: Args) -> Result<(), CliError> {
    let dest = Dest::new(a.out.as_deref(), a.quick);
    std::fs::create_dir_all(&dest.docs)
        .map_err(|e| CliError::Run(format!("{}: {e}", dest.docs.display())))?;
    let names = || {
        STUDIES
            .iter()
            .map(|s| s.name)
            .collect::<Vec<_>>()
            .join(", ")
    };
    if what != "--all" {
        let study = STUDIES.iter().find(|s| s.name == what).ok_or_else(|| {
            CliError::Usage(format!(
                "unknown validation `{what}`: available: {}, or --all",
                names()
            ))
        })?;
        return (study.run)(&a, &dest);
    }
    let mut done = Vec::new();
    let mut failed = Vec::new();
    for study in STUDIES {
        eprintln!("validate --all: {} ({})", study.name, study.about);
        let t0 = std::time::Instant::now();
        let r = (study.run)(&a, &dest);
        let secs = t0.elapsed().as_secs_f64();
        if let Err(e) = &r {
            eprintln!("validate {}: {e}", study.name);
            failed.push(study.name);
        }
        done.push((study, secs, r.err().map(|e| e.to_string())));
    }
    let mut md = String::from("## Validation run overview\n\n");
    let _ = writeln!(
        md,
        "Written by `alesph validate --all{}` on {} ({}).\n\n| study | what | result | wall s |\n|---|---|---|---|",
        if a.quick { " --quick" } else { "" },
        cpu_name(),
        threads_label(rayon::current_num_threads())
    );
    for (study, secs, err) in &done {
        let result = match err {
            None => format!("section `{}` below", study.name),
            Some(e) => format!("failed: {}", e.replace('|', "/").replace('\n', " ")),
        };
        let _ = writeln!(
            md,
            "| {} | {} | {result} | {secs:.0} |",
            study.name, study.about
        );
    }
    md.push('\n');
    let path = dest.md();
    write_section(&path, "all", &md)
        .map_err(|e| CliError::Run(format!("{}: {e}", path.display())))?;
    println!("wrote {}", path.display());
    if failed.is_empty() {
        Ok(())
    } else {
        Err(CliError::Run(format!(
            "validations failed: {}",
            failed.join(", ")
        )))
    }
}

/// Run length of the quick versions: coarse and short, a smoke check of every row.
const QUICK: [&str; 2] = ["dx=0.04", "t_end=0.2"];

fn validate_core(a: &Args, dest: &Dest) -> Result<(), CliError> {
    let quick = a.quick;
    let case_file = "cases/tgv2d.toml";
    let mut results: Vec<(Row, Result<Summary, String>)> = Vec::new();
    for row in rows(quick) {
        let case = Case::load(Path::new(case_file), &row.sets)
            .map_err(|e| CliError::Run(e.to_string()))?;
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
    dest.publish("core", &md, &[("core.csv", &render_csv(&results))])
}

fn core_run_dir(dest: &Dest, row: &Row) -> PathBuf {
    dest.runs
        .join("validate-core")
        .join(row.sets.join("_").replace(['=', '.'], "-"))
}

pub fn m(s: &Summary, k: &str) -> f64 {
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
pub fn write_section(path: &Path, name: &str, body: &str) -> std::io::Result<()> {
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

/// `alesph validate tgv`: paper Table 1 (six shifting set-ups, inviscid, tU/L = 1) with the
/// accurate TGV scheme ([`ACCURATE_TGV`]; `--set` overrides go on top), the CPU cost per step
/// relative to the run without shifting made in the same invocation (Fig. 5), and the L∞(∇C)
/// histories of Cases 1–4 (Fig. 6) as CSV and PNG. With `--reuse`, case runs already under
/// `runs/validate-tgv/` whose resolved case is the same are read back.
fn validate_tgv(a: &Args, dest: &Dest) -> Result<(), CliError> {
    let case_file = "cases/tgv2d.toml";
    let mut base: Vec<String> = if a.quick {
        vec![QUICK[0].into(), QUICK[1].into(), "re=0".into()]
    } else {
        vec!["dx=0.01".into(), "t_end=1.0".into(), "re=0".into()]
    };
    base.extend(ACCURATE_TGV.iter().map(|s| s.to_string()));
    base.extend(a.sets.iter().cloned());
    let dx = base[0]["dx=".len()..].to_string();
    let t_end = base[1]["t_end=".len()..].to_string();
    let none = tgv_baseline(dest, "validate-tgv", "no-shifting", &base)?;
    let mut rows = Vec::new();
    for (k, (thr, lim, ..)) in TABLE1.iter().enumerate() {
        let mut sets = base.clone();
        sets.extend([
            "shifting.method=lniips".to_string(),
            format!("shifting.threshold={thr}"),
            format!("shifting.max_shift={lim}"),
        ]);
        let label = format!("case{}", k + 1);
        let s = tgv_run(dest, "validate-tgv", &label, &sets, a.reuse)?;
        rows.push((sets, s, dest.runs.join("validate-tgv").join(label)));
    }
    let mut o = String::new();
    let _ = writeln!(
        o,
        "## Taylor–Green vortex with L-NIIPS + ACS: paper Table 1, Fig. 5, Fig. 6\n"
    );
    let _ = writeln!(
        o,
        "Written by `alesph validate tgv{}{}{}` on {}. Inviscid, Δ/L = {dx}, tU/L = {t_end}, \
         accurate TGV scheme `{}` (\"Table 1 Case 1 toward the paper\" below){}. \
         Paper values in parentheses (paper: Δ/L = 0.01). CPU ratio (Fig. 5): wall seconds per \
         time step over those of the run without shifting made in the same invocation{}; the last \
         column is the overhead from each run alone, its wall time over its wall time less the \
         shifting phase (∇C check, L-NIIPS, ACS).\n",
        if a.quick { " --quick" } else { "" },
        if a.reuse { " --reuse" } else { "" },
        if a.sets.is_empty() {
            String::new()
        } else {
            format!(" {}", set_flags(&a.sets))
        },
        cpu_name(),
        ACCURATE_TGV.join(" "),
        if a.sets.is_empty() {
            String::new()
        } else {
            format!(", with `{}` on top", a.sets.join(" "))
        },
        if a.reuse {
            " (`--reuse`: a case read back from `runs/validate-tgv/` keeps the wall time of its own run)"
        } else {
            ""
        }
    );
    let _ = writeln!(o, "| case | threshold | limit % Δ | p(½,½) error % | L2(p) | L2(u) | L∞(∇C) end | Newton its/step | s per step (threads) | CPU ratio | wall / (wall − shifting) |");
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|---|");
    let metric = |k: &str, digits: usize| match &none.summary {
        Some(s) => format!("{:.*}", digits, m(s, k)),
        None => "—".into(),
    };
    let _ = writeln!(
        o,
        "| no shifting | — | — | {} | {} | {} | {} | — | {:.4} ({}) | 1 | 1 |",
        metric("p_mid_error_pct", 2),
        metric("l2_p", 4),
        metric("l2_u", 4),
        metric("linf_gradc", 4),
        none.seconds_per_step(),
        none.threads
    );
    let mut csv = String::from("case,threshold,max_shift,p_mid_error_pct,l2_p,l2_u,linf_gradc,newton_iterations,steps,wall_seconds,cpu_ratio,own_ratio,paper_p_error_pct,paper_l2_p,paper_l2_u\n");
    for (k, ((_, s, _), (thr, lim, pe, lp, lu))) in rows.iter().zip(TABLE1).enumerate() {
        let per_step = s.wall_seconds / s.steps.max(1) as f64;
        let ratio = per_step / none.seconds_per_step();
        // The same overhead from the run alone (its time in the shifting phase), which other
        // load on the machine does not bias the way it can bias a ratio of two runs.
        let own = s.wall_seconds / (s.wall_seconds - m(s, "shifting_seconds"));
        let paper_ratio = FIG5
            .get(k)
            .copied()
            .flatten()
            .map(|r| format!(" ({r})"))
            .unwrap_or_default();
        let _ = writeln!(
            o,
            "| {} | {thr} | {} | {:.2} ({pe}) | {:.4} ({lp}) | {:.4} ({lu}) | {:.4} | {:.2} | {per_step:.4} ({}) | {:.2}{} | {own:.2} |",
            k + 1,
            lim * 100.0,
            m(s, "p_mid_error_pct"),
            m(s, "l2_p"),
            m(s, "l2_u"),
            m(s, "linf_gradc"),
            m(s, "newton_iterations") / s.steps as f64,
            s.threads,
            ratio,
            paper_ratio
        );
        let _ = writeln!(
            csv,
            "{},{thr},{lim},{:.6e},{:.6e},{:.6e},{:.6e},{},{},{:.3},{:.4},{own:.4},{pe},{lp},{lu}",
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
    let _ = writeln!(o, "\nCommands: `alesph run {case_file} {}` (no shifting) and, for case k, the same with `--set shifting.method=lniips --set shifting.threshold=THR --set shifting.max_shift=LIMIT`.", set_flags(&base));
    if let Some(stop) = &none.stop {
        let _ = writeln!(
            o,
            "\nThe run without shifting does not reach tU/L = {t_end}: without shifting the Lagrangian \
             lattice breaks up and the guard stopped it after {} steps, at tU/L = {:.3} ({stop}). \
             Its errors are therefore not given; its cost per step is still the baseline of the \
             CPU ratio.",
            none.steps, none.t
        );
    }
    let _ = writeln!(
        o,
        "\nL∞(∇C) after shifting over time, Cases 1–4 (Fig. 6): `docs/results/tgv_linf.csv`.\n"
    );
    // Fig. 6: L∞ after shifting per series row of Cases 1–4.
    let mut fig6 = String::from("case,t,linf_gradc_after\n");
    let mut plot = Plot {
        title: "Inviscid TGV: Linf(grad C) after shifting (paper Fig. 6)".into(),
        xlabel: "t U/L".into(),
        ylabel: "max h|grad C|".into(),
        log_y: true,
        curves: Vec::new(),
    };
    for (k, (_, _, out)) in rows.iter().enumerate().take(4) {
        let (t, l) = read_columns(&out.join("series.csv"), "t", "linf_gradc_after")?;
        for (a, b) in t.iter().zip(&l) {
            let _ = writeln!(fig6, "{},{a},{b}", k + 1);
        }
        let (thr, lim, ..) = TABLE1[k];
        plot.curves.push(Curve {
            label: format!("Case {}: {thr}, {}%", k + 1, lim * 100.0),
            x: t,
            y: l,
            markers: false,
        });
    }
    dest.plot("tgv_linf.png", &plot)?;
    let _ = writeln!(o, "![L∞(∇C) over time, Cases 1–4](results/tgv_linf.png)\n");
    dest.publish(
        "tgv",
        &o,
        &[("tgv_table1.csv", &csv), ("tgv_linf.csv", &fig6)],
    )
}

/// Two columns of a `series.csv`.
pub fn read_columns(path: &Path, a: &str, b: &str) -> Result<(Vec<f64>, Vec<f64>), CliError> {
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

/// "1 thread" or "N threads".
pub fn threads_label(n: usize) -> String {
    if n == 1 {
        "1 thread".into()
    } else {
        format!("{n} threads")
    }
}

pub fn cpu_name() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quick_runs_never_write_into_docs() {
        let d = Dest::new(None, true);
        assert!(!d.md().starts_with("docs") && !d.results("x.csv").starts_with("docs"));
        assert!(!d.runs.starts_with("docs"));
        let d = Dest::new(None, false);
        assert_eq!(d.md(), Path::new("docs/validation.md"));
        let d = Dest::new(Some(Path::new("/tmp/v")), true);
        assert_eq!(d.md(), Path::new("/tmp/v/validation.md"));
    }

    #[test]
    fn study_names_are_unique() {
        let mut names: Vec<&str> = STUDIES.iter().map(|s| s.name).collect();
        let n = names.len();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), n);
        assert!(names.contains(&"core") && names.contains(&"tgv"));
    }
}
