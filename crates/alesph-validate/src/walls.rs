//! `alesph validate moving-square` (paper §7.2, Fig. 11–14) and `alesph validate cube` (paper §5):
//! the wall-bounded studies. Both take `--set` overrides of their case (e.g. a coarser `dx` on a
//! small machine); the section written says which were used.

use crate::map::Map;
use crate::paper;
use crate::plot::{Curve, Plot};
use crate::study::{cpu_name, m as metric, read_columns, set_flags as sets_text, threads_label};
use crate::study::{Dest, Error, Options};
use alesph::config::Case;
use alesph::metrics::Metric;
use alesph::run::{run, Error as RunError, RunOptions, Summary};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn load(case_file: &str, sets: &[String]) -> Result<Case, Error> {
    Case::load(Path::new(case_file), sets).map_err(|e| Error::Failed(e.to_string()))
}

fn go(
    dest: &Dest,
    study: &str,
    label: &str,
    case_file: &str,
    sets: &[String],
    final_state: bool,
) -> Result<(Summary, PathBuf), Error> {
    let case = load(case_file, sets)?;
    let out = dest.runs.join(format!("validate-{study}")).join(label);
    eprintln!("validate {study}: {label} [{}]", sets.join(" "));
    let mut opts = RunOptions::new(out.clone());
    opts.frames = false;
    opts.final_state = final_state;
    let s = run(&case, case_file, &opts, &mut |_| {})
        .map_err(|e| Error::Failed(format!("{case_file}: {e}")))?;
    Ok((s, out))
}

/// The figures of one moving-square run in the table.
struct Row {
    cd_rms: f64,
    mass: f64,
    volume: f64,
    linf: f64,
    particles: usize,
    steps: usize,
    wall: f64,
}

impl Row {
    fn of(s: &Summary) -> Result<Self, Error> {
        Ok(Self {
            cd_rms: metric(s, Metric::CdRmsError)?,
            mass: metric(s, Metric::MassErrorPct)?,
            volume: metric(s, Metric::VolumeErrorPct)?,
            linf: metric(s, Metric::LinfGradc)?,
            particles: s.particles,
            steps: s.steps,
            wall: s.wall_seconds,
        })
    }
}

/// When and why the guard stopped a run.
type GuardStop = (f64, String);

/// A run that the guard may stop (the moving square without shifting, whose lattice
/// disorders): its row, and when stopped the time and the reason, with the mass and volume
/// errors of the last `series.csv` row and the wall time to the stop.
fn go_guarded(
    dest: &Dest,
    label: &str,
    case_file: &str,
    sets: &[String],
    particles: usize,
) -> Result<(Row, PathBuf, Option<GuardStop>), Error> {
    let case = load(case_file, sets)?;
    let out = dest.runs.join("validate-moving-square").join(label);
    eprintln!("validate moving-square: {label} [{}]", sets.join(" "));
    let mut opts = RunOptions::new(out.clone());
    opts.frames = false;
    opts.final_state = true;
    let start = std::time::Instant::now();
    match run(&case, case_file, &opts, &mut |_| {}) {
        Ok(s) => Ok((Row::of(&s)?, out, None)),
        Err(RunError::Guard {
            source, t, step, ..
        }) => {
            let last = |c: &str| -> Result<f64, Error> {
                let (_, v) = read_columns(&out.join("series.csv"), "t", c)?;
                Ok(v.last().copied().unwrap_or(f64::NAN))
            };
            let what = match *source {
                alesph::solver::Error::Unstable { what, .. } => what,
                e => e.to_string(),
            };
            let row = Row {
                cd_rms: f64::NAN,
                mass: last("mass_error_pct")?,
                volume: last("volume_error_pct")?,
                linf: f64::NAN,
                particles,
                steps: step,
                wall: start.elapsed().as_secs_f64(),
            };
            Ok((row, out, Some((t, what))))
        }
        Err(e) => Err(Error::Failed(format!("{case_file}: {e}"))),
    }
}

/// Particle positions `(x, y)` and one field.
type Field = (Vec<(f64, f64)>, Vec<f64>);

/// `x, y` columns and one value column of a `final_particles.csv`.
fn final_field(dir: &Path, name: &str) -> Result<Field, Error> {
    let path = dir.join("final_particles.csv");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| Error::Failed(format!("{}: {e}", path.display())))?;
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let c = head
        .iter()
        .position(|h| *h == name)
        .ok_or_else(|| Error::Failed(format!("{}: no column {name}", path.display())))?;
    let (mut pos, mut v) = (Vec::new(), Vec::new());
    for l in lines {
        let f: Vec<f64> = l
            .split(',')
            .map(|x| x.parse().unwrap_or(f64::NAN))
            .collect();
        pos.push((f[0], f[1]));
        v.push(f[c]);
    }
    Ok((pos, v))
}

/// Moving square, Re = 100: the drag against the SPHERIC reference (RMS over tU/L ≥ 1), the
/// velocity and pressure maps at the end for each ACS wall treatment (Fig. 12), mass
/// and volume errors over time (Fig. 13), and the CPU time relative to no shifting (Fig. 14).
pub fn validate_moving_square(a: &Options, dest: &Dest) -> Result<(), Error> {
    let case_file = "cases/moving_square.toml";
    let mut base: Vec<String> = if a.quick {
        vec!["dx=0.1".into(), "t_end=1.5".into()]
    } else {
        Vec::new()
    };
    base.extend(a.sets.iter().cloned());
    base.push("series_every=1".into());
    let with = |extra: &[&str]| {
        let mut s = base.clone();
        s.extend(extra.iter().map(|x| x.to_string()));
        s
    };
    let (full, full_dir) = go(
        dest,
        "moving-square",
        "lniips-acs",
        case_file,
        &with(&[]),
        true,
    )?;
    let (eq20, eq20_dir) = go(
        dest,
        "moving-square",
        "lniips-acs-eq20",
        case_file,
        &with(&["acs.walls=paper"]),
        true,
    )?;
    let (nowall, nowall_dir) = go(
        dest,
        "moving-square",
        "lniips-acs-no-wall-terms",
        case_file,
        &with(&["acs.walls=none"]),
        true,
    )?;
    let (none, none_dir, none_stop) = go_guarded(
        dest,
        "no-shifting",
        case_file,
        &with(&["shifting.method=none"]),
        full.particles,
    )?;
    let case = load(case_file, &base)?;
    let runs = [
        (
            "L-NIIPS + ACS, impermeable walls",
            Row::of(&full)?,
            &full_dir,
        ),
        (
            "L-NIIPS + ACS, Eq. 20 wall terms",
            Row::of(&eq20)?,
            &eq20_dir,
        ),
        (
            "L-NIIPS + ACS without wall terms",
            Row::of(&nowall)?,
            &nowall_dir,
        ),
        ("no shifting", none, &none_dir),
    ];
    let none = &runs[3].1;
    let mut o = String::new();
    let _ = writeln!(
        o,
        "## Moving square (SPHERIC Test 06), paper §7.2: Fig. 11–14\n"
    );
    let _ = writeln!(
        o,
        "Written by `alesph validate moving-square{}{}` on {} ({}). Re = 100, Δ/L = {}, to tU/L = {}, \
         threshold {} and limit {} Δ. Drag `C_D = −F_x/(½ρU²L)` of the square against `data/spheric_test06/Force_Re100.dat` \
         (finite differences, incompressible); RMS over tU/L ∈ [1, t_end]. Mass error Eq. (26) and volume error Eq. (25) at the end, signed. \
         CPU ratio: wall time per step over the run without shifting of the same invocation.\n",
        if a.quick { " --quick" } else { "" },
        if a.sets.is_empty() { String::new() } else { format!(" {}", sets_text(&a.sets)) },
        cpu_name(),
        threads_label(rayon::current_num_threads()),
        case.dx,
        case.t_end,
        case.shifting.threshold,
        match case.shifting.max_shift {
            alesph::config::Limit::Fraction(f) => format!("{f}"),
            alesph::config::Limit::Word(ref w) => w.clone(),
        }
    );
    let paper = paper::moving_square();
    let _ = writeln!(
        o,
        "| run | C_D RMS error (goal ≤ 0.1) | mass error % (paper {}) | volume error % (paper ≤ {}) | L∞(∇C) end | particles | wall s | CPU ratio (paper {}, goal ≤ 1.15) |",
        paper.mass_error_pct, paper.volume_error_pct, paper.cpu_ratio
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|");
    let mut csv = String::from("run,cd_rms_error,mass_error_pct,volume_error_pct,linf_gradc,particles,steps,wall_seconds,cpu_ratio\n");
    // Per step: the run without shifting may have been stopped early.
    let per_step = |r: &Row| r.wall / r.steps.max(1) as f64;
    for (label, r, _) in &runs {
        let ratio = per_step(r) / per_step(none);
        let _ = writeln!(
            o,
            "| {label} | {:.3} | {:.2e} | {:.2e} | {:.4} | {} | {:.0} | {ratio:.2} |",
            r.cd_rms, r.mass, r.volume, r.linf, r.particles, r.wall
        );
        let _ = writeln!(
            csv,
            "\"{label}\",{:.6e},{:.6e},{:.6e},{:.6e},{},{},{:.2},{ratio:.4}",
            r.cd_rms, r.mass, r.volume, r.linf, r.particles, r.steps, r.wall
        );
    }
    if let Some((t, what)) = &none_stop {
        let _ = writeln!(
            o,
            "\nThe run without shifting was stopped by the guard at tU/L = {t:.3} ({what}): its row holds the mass and volume errors there; its C_D RMS error is not defined and its drag is left out of the plot.",
        );
    }
    let _ = writeln!(
        o,
        "\nCommands: `alesph run {case_file} {}` and the same with `--set acs.walls=paper`, `--set acs.walls=none` or `--set shifting.method=none`.\n",
        sets_text(&base)
    );
    // Drag over time (Fig. 11 reference, our three runs).
    let mut plot = Plot {
        title: "Moving square, Re = 100: drag coefficient".into(),
        xlabel: "t U/L".into(),
        ylabel: "C_D".into(),
        log_y: false,
        curves: Vec::new(),
    };
    let reference = alesph::cases::read_table(Path::new("data/spheric_test06/Force_Re100.dat"), 3)
        .map_err(|e| Error::Failed(e.to_string()))?;
    let (rt, rc): (Vec<f64>, Vec<f64>) = reference
        .iter()
        .filter(|r| r[0] <= case.t_end)
        .step_by(10)
        .map(|r| (r[0], r[1] + r[2]))
        .unzip();
    plot.curves.push(Curve {
        label: "SPHERIC reference (FDM)".into(),
        x: rt,
        y: rc,
        markers: true,
    });
    // The unshifted run's drag (spikes when disordered particles hit the square) is in the
    // table only: on the plot it would hide the comparison.
    for (label, _, dir) in &runs[..3] {
        let (t, cd) = read_columns(&dir.join("series.csv"), "t", "cd")?;
        plot.curves.push(Curve {
            label: label.chars().take(30).collect(),
            x: t,
            y: cd,
            markers: false,
        });
    }
    dest.plot("moving_square_cd.png", &plot)?;
    let _ = writeln!(
        o,
        "![Drag coefficient over time](results/moving_square_cd.png)\n"
    );
    // Mass and volume errors over time (Fig. 13).
    for (what, col) in [("mass", "mass_error_pct"), ("volume", "volume_error_pct")] {
        let mut p = Plot {
            title: format!("Moving square: {what} error % over time (Fig. 13)"),
            xlabel: "t U/L".into(),
            ylabel: format!("{what} error %"),
            log_y: false,
            curves: Vec::new(),
        };
        for (label, _, dir) in &runs {
            let (t, e) = read_columns(&dir.join("series.csv"), "t", col)?;
            p.curves.push(Curve {
                label: label.chars().take(30).collect(),
                x: t,
                y: e,
                markers: false,
            });
        }
        dest.plot(&format!("moving_square_{what}.png"), &p)?;
        let _ = writeln!(
            o,
            "![{what} error over time](results/moving_square_{what}.png)\n"
        );
    }
    // Fig. 12: maps at the end, for each ACS wall treatment, on common colour limits.
    let (lo, hi) = (
        (case.domain.lo[0], case.domain.lo[1]),
        (case.domain.hi[0], case.domain.hi[1]),
    );
    let _ = writeln!(
        o,
        "Maps at tU/L = {} (Fig. 12), blue → white → red between the limits given; grey: solid.\n",
        case.t_end
    );
    for (field, name, range) in [
        ("speed", "velocity magnitude", (0.0, 1.5)),
        ("pressure", "pressure", (-1.0, 1.0)),
    ] {
        for (tag, label, dir) in [
            ("acs", "impermeable walls", &full_dir),
            ("eq20", "Eq. 20 wall terms", &eq20_dir),
            ("no_wall_terms", "without wall terms", &nowall_dir),
        ] {
            let (pos, v) = final_field(dir, field)?;
            dest.map(
                &format!("moving_square_{field}_{tag}.png"),
                &Map {
                    lo,
                    hi,
                    dx: case.dx,
                    pos: &pos,
                    values: &v,
                    range,
                    width: 1000,
                },
            )?;
            let _ = writeln!(
                o,
                "{name}, {label} ([{}, {}] ρU^k): ![{name} {label}](results/moving_square_{field}_{tag}.png)\n",
                range.0, range.1
            );
        }
    }
    dest.publish("moving-square", &o, &[("moving_square.csv", &csv)])
}

/// Peak resident memory of this process (Linux `VmHWM`), bytes.
fn peak_rss() -> Option<f64> {
    alesph::run::peak_resident_bytes().map(|b| b as f64)
}

/// The walled cube of paper §5: L∞(∇C) over 250 Newton–Raphson iterations, the time per
/// iteration split into ∇C, assembly and BiCGSTAB, and the peak memory.
pub fn validate_cube(a: &Options, dest: &Dest) -> Result<(), Error> {
    let case_file = "cases/cube3d.toml";
    let mut sets: Vec<String> = if a.quick {
        vec!["dx=0.0625".into()]
    } else {
        Vec::new()
    };
    sets.extend(a.sets.iter().cloned());
    let (s, dir) = go(dest, "cube", "cube", case_file, &sets, false)?;
    let case = load(case_file, &sets)?;
    let rss = peak_rss();
    let its = metric(&s, Metric::NewtonIterations)?.max(1.0);
    let per = metric(&s, Metric::SecondsPerIterationGradc)?
        + metric(&s, Metric::SecondsPerIterationAssembly)?
        + metric(&s, Metric::SecondsPerIterationBicgstab)?;
    let paper = paper::cube();
    let mut o = String::new();
    let _ = writeln!(o, "## Walled cube, L-NIIPS alone (paper §5)\n");
    let _ = writeln!(
        o,
        "Written by `alesph validate cube{}{}` on {} ({}): unit cube with walls, Δ/L = {}, {} particles, ±{}Δ per component (seed {}), no limit, {} iterations. \
         Paper: 10⁶ particles (Δ/L = {}), {} → {} after {} iterations.\n",
        if a.quick { " --quick" } else { "" },
        if a.sets.is_empty() { String::new() } else { format!(" {}", sets_text(&a.sets)) },
        cpu_name(),
        threads_label(rayon::current_num_threads()),
        case.dx,
        s.particles,
        case.lattice.perturbation,
        case.lattice.seed,
        its,
        paper.dx,
        paper.linf_start,
        paper.linf_end,
        paper.iterations
    );
    let _ = writeln!(o, "| L∞(∇C) start | end | factor | first below 0.004 (iteration) | worst particle from a wall | s per iteration (∇C / assembly / BiCGSTAB) | BiCGSTAB its/solve | matrix | peak memory |");
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|");
    let _ = writeln!(
        o,
        "| {:.4} | {:.5} | {:.1} | {} | {:.2}Δ | {per:.3} ({:.3} / {:.3} / {:.3}) | {:.1} | {:.2} GB | {} |",
        metric(&s, Metric::LinfGradcInitial)?,
        metric(&s, Metric::LinfGradc)?,
        metric(&s, Metric::LinfGradcInitial)? / metric(&s, Metric::LinfGradc)?,
        match metric(&s, Metric::IterationsTo0004)? {
            k if k >= 0.0 => format!("{k}"),
            _ => "not reached".into(),
        },
        metric(&s, Metric::WorstDistanceToBoxFaceDx)?,
        metric(&s, Metric::SecondsPerIterationGradc)?,
        metric(&s, Metric::SecondsPerIterationAssembly)?,
        metric(&s, Metric::SecondsPerIterationBicgstab)?,
        metric(&s, Metric::BicgstabIterationsPerSolve)?,
        metric(&s, Metric::MatrixBytes)? / 1e9,
        rss.map(|b| format!("{:.2} GB", b / 1e9)).unwrap_or_else(|| "—".into())
    );
    let scale = paper.particles / s.particles as f64;
    let _ = writeln!(
        o,
        "\nCommand: `alesph run {case_file} {}`. Extrapolated to the paper's 10⁶ particles (cost and matrix linear in the particle count): \
         about {:.0} s per iteration, {:.0} min for {}, matrix {:.1} GB.\n",
        sets_text(&sets),
        per * scale,
        per * scale * f64::from(paper.iterations) / 60.0,
        paper.iterations,
        metric(&s, Metric::MatrixBytes)? / 1e9 * scale
    );
    let (k, l) = read_columns(&dir.join("series.csv"), "iteration", "linf_gradc")?;
    let plot = Plot {
        title: "Walled cube: Linf(grad C) over Newton-Raphson iterations".into(),
        xlabel: "iteration".into(),
        ylabel: "max h|grad C|".into(),
        log_y: true,
        curves: vec![Curve {
            label: format!("{} particles", s.particles),
            x: k,
            y: l,
            markers: false,
        }],
    };
    dest.plot("cube_linf.png", &plot)?;
    let _ = writeln!(o, "![L∞(∇C) over iterations](results/cube_linf.png)\n");
    let hist = std::fs::read_to_string(dir.join("series.csv"))
        .map_err(|e| Error::Failed(format!("{}: {e}", dir.display())))?;
    dest.publish("cube", &o, &[("cube_linf.csv", &hist)])
}
