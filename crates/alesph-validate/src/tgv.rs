//! The Taylor–Green convergence and volume studies of paper Fig. 7 and Fig. 9
//! (`alesph validate tgv-convergence`, `alesph validate tgv-volume`), with the most accurate
//! TGV scheme measured in docs/validation.md.

use crate::paper;
use crate::plot::{Curve, Plot};
use crate::study::{cpu_name, m, read_columns, reused, set_flags, Dest, Error, Options, QUICK};
use alesph::config::Case;
use alesph::metrics::Metric;
use alesph::run::{run, Error as RunError, RunOptions, Summary};
use alesph::solver::Error as SolverError;
use std::fmt::Write as _;
use std::path::Path;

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
pub fn tgv_run(
    dest: &Dest,
    group: &str,
    label: &str,
    sets: &[String],
    reuse: bool,
) -> Result<Summary, Error> {
    let case_file = "cases/tgv2d.toml";
    let case = Case::load(Path::new(case_file), sets).map_err(|e| Error::Failed(e.to_string()))?;
    let out = dest.runs.join(group).join(label);
    if reuse {
        if let Some(s) = reused(&out, &case) {
            eprintln!("{group}: {label}: reused {}", out.display());
            return Ok(s);
        }
    }
    eprintln!("{group}: {label} [{}]", sets.join(" "));
    let mut opts = RunOptions::new(out.clone());
    opts.frames = false;
    run(&case, case_file, &opts, &mut |_| {}).map_err(|e| Error::Failed(format!("{label}: {e}")))
}

/// A run that the blow-up guard may stop before its end: how far it got and at what cost.
pub struct Baseline {
    /// The summary when the run reached its end.
    pub summary: Option<Summary>,
    /// Simulated time reached (of the last good state when stopped).
    pub t: f64,
    /// Time steps taken.
    pub steps: usize,
    /// Wall seconds of the call, set-up included.
    pub wall_seconds: f64,
    /// Threads used.
    pub threads: usize,
    /// What the guard saw, when it stopped the run.
    pub stop: Option<String>,
}

impl Baseline {
    /// Wall seconds per time step: the denominator of the CPU ratios (Fig. 5).
    pub fn seconds_per_step(&self) -> f64 {
        self.wall_seconds / self.steps.max(1) as f64
    }
}

/// Runs `cases/tgv2d.toml` with `sets` into `runs/<group>/<label>` (never reused: it is the
/// timing baseline of the same invocation) and accepts a stop by the guard, which a scheme
/// without shifting may meet when its Lagrangian lattice breaks up.
pub fn tgv_baseline(
    dest: &Dest,
    group: &str,
    label: &str,
    sets: &[String],
) -> Result<Baseline, Error> {
    let case_file = "cases/tgv2d.toml";
    let case = Case::load(Path::new(case_file), sets).map_err(|e| Error::Failed(e.to_string()))?;
    let out = dest.runs.join(group).join(label);
    eprintln!("{group}: {label} [{}]", sets.join(" "));
    let mut opts = RunOptions::new(out);
    opts.frames = false;
    let threads = rayon::current_num_threads();
    let start = std::time::Instant::now();
    match run(&case, case_file, &opts, &mut |_| {}) {
        Ok(s) => Ok(Baseline {
            t: s.t_end,
            steps: s.steps,
            wall_seconds: s.wall_seconds,
            threads: s.threads,
            stop: None,
            summary: Some(s),
        }),
        Err(RunError::Guard {
            source, t, step, ..
        }) => Ok(Baseline {
            summary: None,
            t,
            steps: step,
            wall_seconds: start.elapsed().as_secs_f64(),
            threads,
            stop: Some(match *source {
                SolverError::Unstable { what, .. } => what,
                e => e.to_string(),
            }),
        }),
        Err(e) => Err(Error::Failed(format!("{label}: {e}"))),
    }
}

fn sets_of(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// The value of the last `key=value` in `sets`.
fn last_value<'a>(sets: &'a [String], key: &str) -> Option<&'a str> {
    sets.iter()
        .rev()
        .find_map(|s| s.strip_prefix(key)?.strip_prefix('='))
}

/// `alesph validate tgv-convergence`: paper Fig. 7, the mid-point pressure error Eq. (24) at
/// tU/L = 1 of the inviscid TGV against Δ/L for Cases 1 and 4 with the accurate scheme,
/// with the observed order between successive resolutions. `quick`: Δ/L = 0.04 and 0.02 to
/// tU/L = 0.2 (a smoke check).
pub fn validate_tgv_convergence(a: &Options, dest: &Dest) -> Result<(), Error> {
    let (quick, reuse) = (a.quick, a.reuse);
    // Paper Fig. 7 runs Δ/L = 0.02 … 0.0025. Here the finest is 0.005: each halving of Δ
    // costs about 8× (4× the particles, 2× the steps), and on the 2-core development machine
    // (1 thread a run) Case 1 at 0.01 takes about 4 min and Case 4 about 2.6× that, so 0.0025
    // would take about 4 h for Case 1 alone.
    let t_end = if quick { "t_end=0.2" } else { "t_end=1.0" };
    let plan: [(usize, f64, &[f64]); 2] = if quick {
        [(1, 0.004, &[0.04, 0.02]), (4, 0.001, &[0.04, 0.02])]
    } else {
        [
            (1, 0.004, &[0.02, 0.01, 0.005]),
            (4, 0.001, &[0.02, 0.01, 0.005]),
        ]
    };
    let mut o = String::new();
    let mut csv = String::from(
        "case,threshold,dx,particles,steps,wall_seconds,threads,p_mid_error_pct,l2_p,l2_u,volume_error_pct,observed_order\n",
    );
    let _ = writeln!(o, "## Mid-point pressure convergence: paper Fig. 7\n");
    let _ = writeln!(
        o,
        "Written by `alesph validate tgv-convergence{}` on {}. Inviscid TGV, tU/L = {}, \
         shift limit 2 % Δ, scheme `{}` (see \"Table 1 Case 1 toward the paper\"). \
         Order: `log(ε(2Δ)/ε(Δ))/log 2` between successive rows. Each row's thread count is its own \
         (runs under `runs/validate-tgv-convergence/` are read back with `--reuse` when their resolved \
         case is the same).\n",
        if quick { " --quick" } else { "" },
        cpu_name(),
        &t_end["t_end=".len()..],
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
                t_end.into(),
                "re=0".into(),
                "shifting.method=lniips".into(),
                format!("shifting.threshold={thr}"),
                "shifting.max_shift=0.02".into(),
            ];
            sets.extend(sets_of(&ACCURATE_TGV));
            let label = format!("case{k}-dx{dx}").replace('.', "_");
            let s = tgv_run(dest, "validate-tgv-convergence", &label, &sets, reuse)?;
            let e = m(&s, Metric::PMidErrorPct)?;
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
                m(&s, Metric::L2P)?,
                m(&s, Metric::L2U)?,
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
                m(&s, Metric::L2P)?,
                m(&s, Metric::L2U)?,
                m(&s, Metric::VolumeErrorPct)?,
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
    dest.plot("tgv_convergence.png", &plot)?;
    let _ = writeln!(
        o,
        "![Mid-point pressure error against Δ/L](results/tgv_convergence.png)\n"
    );
    dest.publish("tgv-convergence", &o, &[("tgv_convergence.csv", &csv)])
}

/// `alesph validate tgv-volume`: paper Fig. 9, the volume error Eq. (25) over time of the
/// viscous TGV (Re = 100) with L-NIIPS + ACS (Case 1 parameters), for alesph's default scheme
/// and the accurate scheme without its volume closure (with it, Eq. (25) is zero by
/// construction). Δ/L = 0.01 unless `--set dx=…` (`quick`: 0.04 to tU/L = 0.2); the paper's 0.0025
/// would take about 10 h a run
/// on the 2-core development machine (see `validate_tgv_convergence`).
pub fn validate_tgv_volume(a: &Options, dest: &Dest) -> Result<(), Error> {
    let (quick, reuse) = (a.quick, a.reuse);
    // `--set dx=…` (the finest resolution that fits the time at hand) overrides the default.
    let dx_set = last_value(&a.sets, "dx");
    let dx = match dx_set {
        Some(v) => v
            .parse::<f64>()
            .map_err(|_| Error::Usage(format!("--set dx={v}: not a number")))?,
        None if quick => 0.04,
        None => 0.01,
    };
    let t_end = if quick { 0.2 } else { 1.0 };
    // Without closure: the case file's closure is switched off by name.
    let accurate: Vec<&str> = ACCURATE_TGV
        .iter()
        .map(|&s| {
            if s.starts_with("scheme.volume_closure") {
                "scheme.volume_closure=false"
            } else {
                s
            }
        })
        .collect();
    let variants: [(&str, &str, Vec<&str>); 2] = [
        (
            "default",
            "the library's scheme (low-dissipation PVRS + minmod, paper ACS)",
            vec!["scheme.preset=alesph"],
        ),
        ("accurate", "accurate scheme without closure", accurate),
    ];
    let mut o = String::new();
    let _ = writeln!(o, "## Volume error of the viscous TGV: paper Fig. 9\n");
    let _ = writeln!(
        o,
        "Written by `alesph validate tgv-volume{}{}{}` on {}. TGV, Re = 100, Δ/L = {dx} \
         (paper: 0.0025, too long here), L-NIIPS + ACS with the Case 1 parameters, to tU/L = {t_end}. Volume error \
         Eq. (25) `|Σω/L² − 1|·100`; the series is `docs/results/tgv_volume.csv`.\n",
        if quick { " --quick" } else { "" },
        if reuse { " --reuse" } else { "" },
        if a.sets.is_empty() {
            String::new()
        } else {
            format!(" {}", set_flags(&a.sets))
        },
        cpu_name()
    );
    let _ = writeln!(
        o,
        "| scheme | max volume error % | at tU/L | volume error % at the end | L2(u) | L2(p) | p(½,½) error % | wall s (threads) |"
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
            format!("t_end={t_end}"),
            "re=100".into(),
            "series_every=5".into(),
            "shifting.method=lniips".into(),
        ];
        sets.extend(sets_of(&extra));
        // `dx` is already the first entry.
        sets.extend(a.sets.iter().filter(|s| !s.starts_with("dx=")).cloned());
        let s = tgv_run(dest, "validate-tgv-volume", name, &sets, reuse)?;
        let dir = dest.runs.join("validate-tgv-volume").join(name);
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
            m(&s, Metric::VolumeErrorPct)?,
            m(&s, Metric::L2U)?,
            m(&s, Metric::L2P)?,
            m(&s, Metric::PMidErrorPct)?,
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
    dest.plot("tgv_volume.png", &plot)?;
    let _ = writeln!(o, "![Volume error over time](results/tgv_volume.png)\n");
    dest.publish("tgv-volume", &o, &[("tgv_volume.csv", &csv)])
}

/// `alesph validate tgv`: paper Table 1 (six shifting set-ups, inviscid, tU/L = 1) with the
/// accurate TGV scheme ([`ACCURATE_TGV`]; `--set` overrides go on top), the CPU cost per step
/// relative to the run without shifting made in the same invocation (Fig. 5), and the L∞(∇C)
/// histories of Cases 1–4 (Fig. 6) as CSV and PNG. With `--reuse`, case runs already under
/// `runs/validate-tgv/` whose resolved case is the same are read back.
pub fn validate_tgv(a: &Options, dest: &Dest) -> Result<(), Error> {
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
    // The case file shifts: the baseline says that it does not.
    let mut none_sets = base.clone();
    none_sets.push("shifting.method=none".into());
    let none = tgv_baseline(dest, "validate-tgv", "no-shifting", &none_sets)?;
    let paper = paper::tgv();
    let mut rows = Vec::new();
    for (k, row) in paper.table1.iter().enumerate() {
        let (thr, lim) = (row.threshold, row.max_shift);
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
    let metric = |k: Metric, digits: usize| -> Result<String, Error> {
        Ok(match &none.summary {
            Some(s) => format!("{:.*}", digits, m(s, k)?),
            None => "—".into(),
        })
    };
    let _ = writeln!(
        o,
        "| no shifting | — | — | {} | {} | {} | {} | — | {:.4} ({}) | 1 | 1 |",
        metric(Metric::PMidErrorPct, 2)?,
        metric(Metric::L2P, 4)?,
        metric(Metric::L2U, 4)?,
        metric(Metric::LinfGradc, 4)?,
        none.seconds_per_step(),
        none.threads
    );
    let mut csv = String::from("case,threshold,max_shift,p_mid_error_pct,l2_p,l2_u,linf_gradc,newton_iterations,steps,wall_seconds,cpu_ratio,own_ratio,paper_p_error_pct,paper_l2_p,paper_l2_u\n");
    for (k, ((_, s, _), p)) in rows.iter().zip(&paper.table1).enumerate() {
        let (thr, lim, pe, lp, lu) = (p.threshold, p.max_shift, p.p_error_pct, p.l2_p, p.l2_u);
        let per_step = s.wall_seconds / s.steps.max(1) as f64;
        let ratio = per_step / none.seconds_per_step();
        // The same overhead from the run alone (its time in the shifting phase), which other
        // load on the machine does not bias the way it can bias a ratio of two runs.
        let own = s.wall_seconds / (s.wall_seconds - m(s, Metric::ShiftingSeconds)?);
        let paper_ratio = paper
            .cpu_ratio(k + 1)
            .map(|r| format!(" ({r})"))
            .unwrap_or_default();
        let _ = writeln!(
            o,
            "| {} | {thr} | {} | {:.2} ({pe}) | {:.4} ({lp}) | {:.4} ({lu}) | {:.4} | {:.2} | {per_step:.4} ({}) | {:.2}{} | {own:.2} |",
            k + 1,
            lim * 100.0,
            m(s, Metric::PMidErrorPct)?,
            m(s, Metric::L2P)?,
            m(s, Metric::L2U)?,
            m(s, Metric::LinfGradc)?,
            m(s, Metric::NewtonIterations)? / s.steps as f64,
            s.threads,
            ratio,
            paper_ratio
        );
        let _ = writeln!(
            csv,
            "{},{thr},{lim},{:.6e},{:.6e},{:.6e},{:.6e},{},{},{:.3},{:.4},{own:.4},{pe},{lp},{lu}",
            k + 1,
            m(s, Metric::PMidErrorPct)?,
            m(s, Metric::L2P)?,
            m(s, Metric::L2U)?,
            m(s, Metric::LinfGradc)?,
            m(s, Metric::NewtonIterations)?,
            s.steps,
            s.wall_seconds,
            ratio
        );
    }
    let _ = writeln!(o, "\nCommands: `alesph run {case_file} {}` (no shifting) and, for case k, the same with `--set shifting.method=lniips --set shifting.threshold=THR --set shifting.max_shift=LIMIT`.", set_flags(&none_sets));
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
        let (thr, lim) = (paper.table1[k].threshold, paper.table1[k].max_shift);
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
