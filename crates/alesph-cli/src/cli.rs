//! Command dispatch and the `run` command (progress display, signal handler).

use crate::args::{
    load, parse, Args, CliError, BENCH_FLAGS, INFO_FLAGS, RUN_FLAGS, USAGE, VALIDATE_FLAGS,
};
use alesph::parallel::Communicator;
use alesph::run::{run, Progress, RunOptions};
use std::io::IsTerminal;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

pub fn main(args: Vec<String>, ranks: Option<Arc<dyn Communicator>>) -> Result<(), CliError> {
    let Some(cmd) = args.first() else {
        return Err(CliError::Usage("missing a command".into()));
    };
    if ranks.as_ref().is_some_and(|c| c.size() > 1) && cmd != "run" && cmd != "bench" {
        return Err(CliError::Usage(format!(
            "`alesph {cmd}` runs on one rank; only `alesph run` and `alesph bench` run under \
             mpirun -np N > 1"
        )));
    }
    match cmd.as_str() {
        "run" => {
            let a = parse("run", &args[1..], RUN_FLAGS)?;
            match a.threads {
                Some(n) => alesph::parallel::with_threads(n, move || run_cmd(a, ranks)),
                None => run_cmd(a, ranks),
            }
        }
        "bench" => {
            let a = parse("bench", &args[1..], BENCH_FLAGS)?;
            match a.threads {
                Some(n) => {
                    alesph::parallel::with_threads(n, move || crate::bench::bench_cmd(a, ranks))
                }
                None => crate::bench::bench_cmd(a, ranks),
            }
        }
        "info" => {
            let mut a = parse("info", &args[1..], INFO_FLAGS)?;
            if !args.iter().any(|x| x == "--steps") {
                a.steps = crate::info::DEFAULT_STEPS;
            }
            with_pool(a, crate::info::info_cmd)
        }
        "validate" => {
            let what = args.get(1).cloned().unwrap_or_default();
            if what.is_empty() || (what.starts_with('-') && what != "--all") {
                return Err(CliError::Usage(
                    "validate needs a study name or --all".into(),
                ));
            }
            // The studies choose their own case files; parse the flags against a stand-in.
            let mut rest = vec!["cases/tgv2d.toml".to_string()];
            rest.extend(args.iter().skip(2).cloned());
            let a = parse("validate", &rest, VALIDATE_FLAGS)?;
            match a.threads {
                Some(n) => alesph::parallel::with_threads(n, move || validate_cmd(&what, a)),
                None => validate_cmd(&what, a),
            }
        }
        "help" | "--help" | "-h" => {
            println!("{USAGE}");
            Ok(())
        }
        c => Err(CliError::Usage(format!("unknown command {c}"))),
    }
}

/// `alesph validate NAME|--all`: the studies of `alesph-validate`, with the command's options.
fn validate_cmd(what: &str, a: Args) -> Result<(), CliError> {
    let opts = alesph_validate::Options {
        out: a.out,
        sets: a.sets,
        quick: a.quick,
        reuse: a.reuse,
    };
    alesph_validate::validate(what, &opts).map_err(|e| match e {
        alesph_validate::Error::Usage(_) => CliError::Usage(e.to_string()),
        alesph_validate::Error::Failed(m) => CliError::Run(m),
    })
}

fn with_pool(a: Args, f: fn(Args) -> Result<(), CliError>) -> Result<(), CliError> {
    match a.threads {
        Some(n) => alesph::parallel::with_threads(n, move || f(a)),
        None => f(a),
    }
}

fn run_cmd(a: Args, ranks: Option<Arc<dyn Communicator>>) -> Result<(), CliError> {
    let rank = ranks.as_ref().map_or(0, |c| c.rank());
    let case = load(&a)?;
    let stem = a
        .case
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("case");
    // A restart continues in the folder of the run that wrote the checkpoint
    // (OUT/checkpoints/checkpoint-N) unless told otherwise.
    let restart_home = a.restart.as_ref().and_then(|p| {
        let dir = p.parent()?;
        if dir.file_name()? == "checkpoints" {
            dir.parent().map(Path::to_path_buf)
        } else {
            None
        }
    });
    let out = a
        .out
        .clone()
        .or(restart_home)
        .unwrap_or_else(|| Path::new("runs").join(stem));
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    // The first signal asks for a checkpoint after the current step; a second one quits at
    // once for a user who does not want to wait.
    ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            eprintln!("\nalesph: second signal: quitting without a checkpoint");
            std::process::exit(130);
        }
        eprintln!("\nalesph: signal received: finishing the step and writing a checkpoint (again to quit at once)");
    })
    .map_err(|e| CliError::Run(format!("cannot install the signal handler: {e}")))?;
    let mut opts = RunOptions::new(out.clone());
    opts.frames = a.frames;
    opts.restart = a.restart.clone();
    opts.stop = Some(stop);
    opts.comm = ranks;
    let tty = std::io::stderr().is_terminal();
    let mut last_log = Instant::now();
    let mut last_metrics = String::new();
    let mut progress = |p: &Progress| {
        if rank != 0 {
            // Rank 0 reports for all.
            return;
        }
        if !p.metrics.is_empty() {
            last_metrics = p
                .metrics
                .iter()
                .take(3)
                .map(|(k, v)| format!("{k} {v:.3e}"))
                .collect::<Vec<_>>()
                .join("  ");
        }
        let frac = (p.t / p.t_end).clamp(0.0, 1.0);
        let eta = if frac > 0.0 {
            p.wall * (1.0 - frac) / frac
        } else {
            0.0
        };
        if tty {
            let w = 30;
            let filled = (frac * w as f64) as usize;
            eprint!(
                "\r[{}{}] {:5.1}%  t {:.4}  step {}  dt {:.2e}  ETA {:.0}s  {}   ",
                "#".repeat(filled),
                ".".repeat(w - filled),
                100.0 * frac,
                p.t,
                p.step,
                p.dt,
                eta,
                last_metrics
            );
        } else if last_log.elapsed().as_secs_f64() > 10.0 || frac >= 1.0 {
            last_log = Instant::now();
            eprintln!(
                "t {:.4}/{:.4}  step {}  dt {:.2e}  wall {:.1}s  ETA {:.0}s  {}",
                p.t, p.t_end, p.step, p.dt, p.wall, eta, last_metrics
            );
        }
    };
    let file = a.case.display().to_string();
    let summary = run(&case, &file, &opts, &mut progress);
    if tty {
        eprintln!();
    }
    let summary = summary.map_err(|e| match e {
        alesph::run::Error::Interrupted { .. } => CliError::Interrupted(format!("{file}: {e}")),
        e => CliError::Run(format!("{file}: {e}")),
    })?;
    if rank != 0 {
        // Rank 0 reports for all.
        return Ok(());
    }
    let ranks_note = if summary.ranks > 1 {
        format!(" on {} ranks", summary.ranks)
    } else {
        String::new()
    };
    println!(
        "{} particles, {} steps to t = {:.4} in {:.1} s{ranks_note}; outputs in {}",
        summary.particles,
        summary.steps,
        summary.t_end,
        summary.wall_seconds,
        out.display()
    );
    for (k, v) in &summary.metrics {
        println!("  {k} = {v:.6e}");
    }
    if let Some(c) = alesph_validate::beside::beside(&case, &summary.metrics) {
        let note = if c.same_conditions {
            ""
        } else {
            " (not this run's conditions: its resolution, Reynolds number or end time differ)"
        };
        println!("beside the paper, {}{note}:", c.source);
        for r in &c.rows {
            println!("  {} = {:.4e}   paper {}", r.metric, r.ours, r.paper);
        }
    }
    Ok(())
}
