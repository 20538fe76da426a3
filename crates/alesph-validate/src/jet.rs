//! `alesph validate jet2d` (paper §7.3, Fig. 18–19) and `alesph validate jet3d` (§8.1,
//! Fig. 21): the jets on a plate. Each run's plate pressure comes from its `[probes]`
//! (`probes_mean.csv`, time-averaged over `probes.average`; `probes.csv` for the stagnation
//! signal), `Cp = (p − p_∞)/(½ρU²)` with `p_∞` the inlet's pressure; the 2D plate against
//! Taylor's solution ([`alesph::cases::TaylorJet`]).

use crate::paper;
use crate::plot::{Curve, Plot};
use crate::study::{cpu_name, m as metric, read_columns, reused, set_flags, threads_label};
use crate::study::{Dest, Error, Options};
use alesph::cases::TaylorJet;
use alesph::config::Case;
use alesph::metrics::Metric;
use alesph::run::{run, RunOptions, Summary};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One probe of `probes_mean.csv`: name, position, mean pressure.
type MeanProbe = (String, Vec<f64>, f64);

/// The rows of a `probes_mean.csv` (`name`, the `dim` coordinates, `p`, …).
pub(crate) fn read_means(path: &Path, dim: usize) -> Result<Vec<MeanProbe>, Error> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::Failed(format!("{}: {e}", path.display())))?;
    Ok(text
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let num = |k: usize| f.get(k).and_then(|x| x.parse().ok()).unwrap_or(f64::NAN);
            (f[0].to_string(), (1..=dim).map(num).collect(), num(dim + 1))
        })
        .collect())
}

/// One run of a jet study.
pub(crate) struct JetRun {
    pub(crate) label: String,
    pub(crate) case: Case,
    pub(crate) summary: Summary,
    pub(crate) dir: PathBuf,
    pub(crate) sets: Vec<String>,
}

impl JetRun {
    /// `½ρU²` and `p_∞` of the first inlet (the case's own density law).
    fn scales(&self) -> (f64, f64) {
        let i = &self.case.inlets[0];
        let f = &self.case.fluid;
        let rho = alesph::eos::Tait::new(f.rho0, self.case.c0(), f.gamma).density(i.pressure);
        (0.5 * rho * i.speed * i.speed, i.pressure)
    }

    pub(crate) fn cp(&self, p: f64) -> f64 {
        let (q, p0) = self.scales();
        (p - p0) / q
    }

    fn h(&self) -> f64 {
        self.case.inlets[0].width
    }

    /// `(x/H, Cp)` of the probes of the line `line` (`line_k`), in order, `x` along the
    /// first axis from the jet's axis.
    fn line(&self, line: &str) -> Result<Vec<(f64, f64)>, Error> {
        let d = self.case.dimension;
        let c0 = self.case.inlets[0].centre[0];
        let mut v: Vec<(usize, f64, f64)> = read_means(&self.dir.join("probes_mean.csv"), d)?
            .into_iter()
            .filter_map(|(n, x, p)| {
                let k = n.strip_prefix(line)?.strip_prefix('_')?.parse().ok()?;
                Some((k, (x[0] - c0) / self.h(), self.cp(p)))
            })
            .collect();
        v.sort_by_key(|r| r.0);
        if v.is_empty() {
            return Err(Error::Failed(format!(
                "{}: no probes {line}_k",
                self.dir.join("probes_mean.csv").display()
            )));
        }
        Ok(v.into_iter().map(|(_, x, c)| (x, c)).collect())
    }

    /// `(tU/H, Cp)` of the probe `stagnation` over time.
    fn stagnation(&self) -> Result<(Vec<f64>, Vec<f64>), Error> {
        let (t, p) = read_columns(&self.dir.join("probes.csv"), "t", "stagnation_p")?;
        let u = self.case.inlets[0].speed;
        Ok((
            t.iter().map(|t| t * u / self.h()).collect(),
            p.iter().map(|&p| self.cp(p)).collect(),
        ))
    }
}

pub(crate) fn go(
    dest: &Dest,
    study: &str,
    case_file: &str,
    label: &str,
    sets: Vec<String>,
    reuse: bool,
) -> Result<JetRun, Error> {
    let case = Case::load(Path::new(case_file), &sets).map_err(|e| Error::Failed(e.to_string()))?;
    let dir = dest.runs.join(format!("validate-{study}")).join(label);
    let old = if reuse { reused(&dir, &case) } else { None };
    let summary = match old {
        Some(s) => {
            eprintln!("validate {study}: {label}: reused {}", dir.display());
            s
        }
        None => {
            eprintln!("validate {study}: {label} [{}]", sets.join(" "));
            let mut opts = RunOptions::new(dir.clone());
            opts.frames = false;
            // The particles at the end, for the maps (`jet_maps.rs`).
            opts.final_state = true;
            run(&case, case_file, &opts, &mut |_| {})
                .map_err(|e| Error::Failed(format!("{case_file}: {e}")))?
        }
    };
    Ok(JetRun {
        label: label.into(),
        case,
        summary,
        dir,
        sets,
    })
}

/// The runs of a study: `(label, H/Δ, dx, t_end, average window)` per resolution.
type Plan = [(&'static str, f64, f64, f64, [f64; 2])];

fn plan_sets(a: &Options, dx: f64, t_end: f64, window: [f64; 2]) -> Vec<String> {
    let mut s = vec![
        format!("dx={dx}"),
        format!("t_end={t_end}"),
        format!("probes.average=[{},{}]", window[0], window[1]),
        // probes.csv, Fig. 18's signal, every 20 steps: 0.07 H/U at H/Δ = 10, less when finer.
        "series_every=20".into(),
    ];
    s.extend(a.sets.iter().cloned());
    s
}

pub(crate) fn header(o: &mut String, name: &str, a: &Options, what: &str) {
    let _ = writeln!(
        o,
        "Written by `alesph validate {name}{}{}` on {} ({}; 2 cores: where builds or other runs shared them, wall times are upper bounds). {what}\n",
        if a.quick { " --quick" } else { "" },
        if a.sets.is_empty() { String::new() } else { format!(" {}", set_flags(&a.sets)) },
        cpu_name(),
        threads_label(rayon::current_num_threads()),
    );
}

/// 2D jet on a plate: plate Cp against Taylor (RMSE over the 13 probes of x/H ∈ [−2, 2]), the
/// stagnation Cp over time, the plate force, the mass account; H/Δ = 20 and 40 (quick: 10).
pub fn validate_jet2d(a: &Options, dest: &Dest) -> Result<(), Error> {
    let case_file = "cases/jet2d.toml";
    // H = 0.04 m, U = 100 m/s: H/U = 4e-4 s. The paper averages over tU/H ∈ [25, 100]; the
    // full runs here go to tU/H = 50 and average over [25, 50].
    let full: &Plan = &[
        ("h20", 20.0, 0.002, 0.02, [0.01, 0.02]),
        ("h40", 40.0, 0.001, 0.02, [0.01, 0.02]),
    ];
    let quick: &Plan = &[("h10", 10.0, 0.004, 0.004, [0.002, 0.004])];
    let plan = if a.quick { quick } else { full };
    let mut runs = Vec::new();
    for &(label, _, dx, t_end, w) in plan {
        runs.push(go(
            dest,
            "jet2d",
            case_file,
            label,
            plan_sets(a, dx, t_end, w),
            a.reuse,
        )?);
    }
    let paper = paper::jet();
    let mut o = String::from("## 2D jet on a plate, paper §7.3: Fig. 18–19\n\n");
    header(
        &mut o,
        "jet2d",
        a,
        "Slot jet H = 0.04 m, U = 100 m/s, plate 2H below the nozzle exit (`cases/jet2d.toml`), shifting as in the case file. \
         Plate pressure: the case's `probes.method` (the wall's own p*, kernel-averaged), Cp = (p − p_∞)/(½ρU²), time-averaged over the window; \
         RMSE over the M = 13 probes of x/H ∈ [−2, 2] against Taylor's solution (paper Fig. 19: 0.0368 / 0.0197 / 0.0116 at H/Δ = 20 / 40 / 80, \
         averaged over tU/H ∈ [25, 100]).",
    );
    let _ = writeln!(
        o,
        "| run | H/Δ | window tU/H | cp_rmse (paper) | stagnation Cp (Taylor 1) | plate force / ρU²H | mass balance error | particles | steps | wall s |\n|---|---|---|---|---|---|---|---|---|---|"
    );
    let mut csv = String::from("run,h_over_dx,cp_rmse,paper_rmse,stagnation_cp,plate_force_ratio,mass_balance_error,particles,steps,wall_seconds\n");
    for (r, &(_, hd, _, _, w)) in runs.iter().zip(plan) {
        let s = &r.summary;
        let (rmse, stag, force, mass) = (
            metric(s, Metric::CpRmse)?,
            metric(s, Metric::StagnationCp)?,
            metric(s, Metric::PlateForceRatio)?,
            metric(s, Metric::MassBalanceError)?,
        );
        let goal = paper.rmse_at(hd);
        let hu = r.h() / r.case.inlets[0].speed;
        let _ = writeln!(
            o,
            "| {} | {hd} | [{:.0}, {:.0}] | {rmse:.4} ({}) | {stag:.4} | {force:.4} | {mass:.1e} | {} | {} | {:.0} |",
            r.label,
            w[0] / hu,
            w[1] / hu,
            goal.map_or("—".into(), |g| format!("{g}")),
            s.particles,
            s.steps,
            s.wall_seconds
        );
        let _ = writeln!(
            csv,
            "{},{hd},{rmse:.6e},{},{stag:.6e},{force:.6e},{mass:.3e},{},{},{:.1}",
            r.label,
            goal.map_or("".into(), |g| format!("{g}")),
            s.particles,
            s.steps,
            s.wall_seconds
        );
    }
    let _ = writeln!(o, "\nCommands: {}.\n", commands(case_file, &runs));
    // Fig. 19: Cp along the plate.
    let taylor = TaylorJet { width: 1.0 };
    let fine: Vec<f64> = (0..=200).map(|k| -2.5 + 5.0 * k as f64 / 200.0).collect();
    let mut plot = Plot {
        title: "2D jet: Cp along the plate (Fig. 19)".into(),
        xlabel: "x/H".into(),
        ylabel: "Cp".into(),
        log_y: false,
        curves: vec![Curve {
            label: "Taylor (1966)".into(),
            x: fine.clone(),
            y: fine.iter().map(|&x| taylor.cp(x)).collect(),
            markers: false,
        }],
    };
    let mut table = String::from("x_over_h,cp_taylor");
    let lines: Vec<Vec<(f64, f64)>> = runs
        .iter()
        .map(|r| r.line("plate"))
        .collect::<Result<_, _>>()?;
    for r in &runs {
        let _ = write!(table, ",cp_{}", r.label);
    }
    table.push('\n');
    for k in 0..lines[0].len() {
        let x = lines[0][k].0;
        let _ = write!(table, "{x:.6},{:.6}", taylor.cp(x));
        for l in &lines {
            let _ = write!(table, ",{:.6}", l.get(k).map_or(f64::NAN, |v| v.1));
        }
        table.push('\n');
    }
    for (r, l) in runs.iter().zip(&lines) {
        plot.curves.push(Curve {
            label: format!("alesph H/dx = {}", r.label.trim_start_matches('h')),
            x: l.iter().map(|v| v.0).collect(),
            y: l.iter().map(|v| v.1).collect(),
            markers: true,
        });
    }
    dest.plot("jet2d_plate_cp.png", &plot)?;
    let _ = writeln!(o, "![Cp along the plate](results/jet2d_plate_cp.png)\n");
    // Fig. 18: the stagnation Cp over time.
    let (mut stag, stag_csv) =
        stagnation_plot("2D jet: Cp at the stagnation point (Fig. 18)", &runs)?;
    let tmax = runs
        .iter()
        .map(|r| r.case.t_end * r.case.inlets[0].speed / r.h())
        .fold(0.0, f64::max);
    stag.curves.push(Curve {
        label: "Taylor".into(),
        x: vec![0.0, tmax],
        y: vec![1.0, 1.0],
        markers: false,
    });
    dest.plot("jet2d_stagnation_cp.png", &stag)?;
    let _ = writeln!(
        o,
        "![Stagnation Cp over time](results/jet2d_stagnation_cp.png)\n\nTables: `results/jet2d.csv` (the runs), `results/jet2d_plate_cp.csv` (Cp along the plate), `results/jet2d_stagnation_cp.csv` (the stagnation signal).\n"
    );
    dest.publish(
        "jet2d",
        &o,
        &[
            ("jet2d.csv", &csv),
            ("jet2d_plate_cp.csv", &table),
            ("jet2d_stagnation_cp.csv", &stag_csv),
        ],
    )
}

/// The stagnation Cp over time of every run (Fig. 18's axes) and its CSV table.
fn stagnation_plot(title: &str, runs: &[JetRun]) -> Result<(Plot, String), Error> {
    let mut stag = Plot {
        title: title.into(),
        xlabel: "t U/H".into(),
        ylabel: "Cp".into(),
        log_y: false,
        curves: Vec::new(),
    };
    let mut csv = String::from("run,t_u_over_h,cp\n");
    for r in runs {
        let (t, cp) = r.stagnation()?;
        for (t, c) in t.iter().zip(&cp) {
            let _ = writeln!(csv, "{},{t:.5},{c:.6}", r.label);
        }
        stag.curves.push(Curve {
            label: format!("H/dx = {}", r.label.trim_start_matches('h')),
            x: t,
            y: cp,
            markers: false,
        });
    }
    Ok((stag, csv))
}

pub(crate) fn commands(case_file: &str, runs: &[JetRun]) -> String {
    runs.iter()
        .map(|r| format!("`alesph run {case_file} {}`", set_flags(&r.sets)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// 3D round jet on a plate: plate Cp along y/H = 0, 0.27, 0.53 (Fig. 21), the stagnation Cp,
/// the plate force against ρU²πD²/4 (goal 2 %), the mass account; H/Δ = 20 (quick: the
/// case's coarse default).
pub fn validate_jet3d(a: &Options, dest: &Dest) -> Result<(), Error> {
    let case_file = "cases/jet3d.toml";
    // D = 0.03 m, U = 20 m/s: D/U = 1.5e-3 s.
    let full: &Plan = &[("h20", 20.0, 0.0015, 0.03, [0.015, 0.03])];
    // Quick: the case file's default, H/Δ = 6 to tU/H = 15 averaged over [8, 15].
    let quick: &Plan = &[("h6", 6.0, 0.005, 0.0225, [0.012, 0.0225])];
    let plan = if a.quick { quick } else { full };
    let mut runs = Vec::new();
    for &(label, _, dx, t_end, w) in plan {
        runs.push(go(
            dest,
            "jet3d",
            case_file,
            label,
            plan_sets(a, dx, t_end, w),
            a.reuse,
        )?);
    }
    let goal = paper::jet().force_ratio_goal_pct;
    let mut o = String::from("## 3D round jet on a plate, paper §8.1: Fig. 21\n\n");
    header(
        &mut o,
        "jet3d",
        a,
        "Round jet D = 0.03 m, U = 20 m/s along −z, plate 2D below the inlet face (`cases/jet3d.toml`). \
         Plate pressure along x at y/H = 0, 0.27, 0.53 (the paper's sections; it compares with Kvicinsky's experiment, which is not in this repository), \
         the stagnation Cp (no closed form; 1 for an inviscid jet), and the plate force over ρU²πD²/4, time-averaged over the window.",
    );
    let _ = writeln!(
        o,
        "| run | H/Δ | window tU/H | plate force / ρU²πD²/4 (goal within {goal} %) | stagnation Cp | mass balance error | particles | steps | wall s |\n|---|---|---|---|---|---|---|---|---|"
    );
    let mut csv = String::from("run,h_over_dx,plate_force_ratio,stagnation_cp,mass_balance_error,particles,steps,wall_seconds\n");
    for (r, &(_, hd, _, _, w)) in runs.iter().zip(plan) {
        let s = &r.summary;
        let (force, stag, mass) = (
            metric(s, Metric::PlateForceRatio)?,
            metric(s, Metric::StagnationCp)?,
            metric(s, Metric::MassBalanceError)?,
        );
        let hu = r.h() / r.case.inlets[0].speed;
        let verdict = if (force - 1.0).abs() * 100.0 <= goal {
            "met"
        } else {
            "not met"
        };
        let _ = writeln!(
            o,
            "| {} | {hd} | [{:.0}, {:.0}] | {force:.4} ({verdict}) | {stag:.4} | {mass:.1e} | {} | {} | {:.0} |",
            r.label,
            w[0] / hu,
            w[1] / hu,
            s.particles,
            s.steps,
            s.wall_seconds
        );
        let _ = writeln!(
            csv,
            "{},{hd},{force:.6e},{stag:.6e},{mass:.3e},{},{},{:.1}",
            r.label, s.particles, s.steps, s.wall_seconds
        );
    }
    let _ = writeln!(o, "\nCommands: {}.\n", commands(case_file, &runs));
    let sections = [
        ("plate_y000", "y/H = 0"),
        ("plate_y027", "y/H = 0.27"),
        ("plate_y053", "y/H = 0.53"),
    ];
    let mut table = String::from("run,section,x_over_h,cp\n");
    for r in &runs {
        let mut plot = Plot {
            title: format!(
                "3D jet, H/dx = {}: Cp along the plate (Fig. 21)",
                r.label.trim_start_matches('h')
            ),
            xlabel: "x/H".into(),
            ylabel: "Cp".into(),
            log_y: false,
            curves: Vec::new(),
        };
        for (line, label) in sections {
            let l = r.line(line)?;
            for (x, c) in &l {
                let _ = writeln!(table, "{},{line},{x:.6},{c:.6}", r.label);
            }
            plot.curves.push(Curve {
                label: label.into(),
                x: l.iter().map(|v| v.0).collect(),
                y: l.iter().map(|v| v.1).collect(),
                markers: false,
            });
        }
        dest.plot(&format!("jet3d_plate_cp_{}.png", r.label), &plot)?;
        let _ = writeln!(
            o,
            "![Cp along the plate, {}](results/jet3d_plate_cp_{}.png)\n",
            r.label, r.label
        );
    }
    let (stag, stag_csv) = stagnation_plot("3D jet: Cp at the stagnation point", &runs)?;
    dest.plot("jet3d_stagnation_cp.png", &stag)?;
    let _ = writeln!(
        o,
        "![Stagnation Cp over time](results/jet3d_stagnation_cp.png)\n\nTables: `results/jet3d.csv`, `results/jet3d_plate_cp.csv` (the three sections), `results/jet3d_stagnation_cp.csv`.\n"
    );
    dest.publish(
        "jet3d",
        &o,
        &[
            ("jet3d.csv", &csv),
            ("jet3d_plate_cp.csv", &table),
            ("jet3d_stagnation_cp.csv", &stag_csv),
        ],
    )
}
