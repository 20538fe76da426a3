//! Argument parsing and the `run` command.

use alesph::config::Case;
use alesph::run::{run, Progress, RunOptions};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

pub const USAGE: &str = "\
usage:
  alesph run CASE.toml [--out DIR] [--set KEY=VALUE]... [--threads N] [--no-frames]
                       [--restart DIR/checkpoints/checkpoint-N]
  alesph info CASE.toml [--set KEY=VALUE]... [--threads N] [--steps N] [--json]
  alesph bench CASE.toml [--threads N] [--steps N] [--set KEY=VALUE]...
  alesph validate core|tgv|tgv-convergence|tgv-volume|moving-square|cube|--all [--quick] [--reuse]
                  [--set KEY=VALUE]... [--threads N] [--out DIR]
  alesph help

run    runs a case to t_end; writes DIR/summary.json, DIR/series.csv and VTK frames
       (DIR/particles.pvd opens in ParaView). DIR defaults to runs/<case name>.
       Checkpoints (case keys checkpoint.interval, checkpoint.wall_interval,
       checkpoint.keep) go to DIR/checkpoints/; SIGINT/SIGTERM finish the step and
       write one. --restart continues from one, in the run's folder (the default).
info   particle count, neighbours, time step, steps, memory and an estimated run
       time from a few timed steps (--steps, default 5), without running the case.
bench  times full RK3 steps of a case and prints one JSON object
       (particle_steps_per_second, pair_interactions_per_second, phase times).
validate  reruns a validation study (--all: every one) and writes its section of
       docs/validation.md and its tables under docs/results/ (run from the
       repository root). --quick runs reduced versions into --out
       (default runs/validate-quick), leaving docs/ alone; --reuse reads runs
       already under runs/ whose resolved case is the same.
--set  overrides any case key, e.g. --set dx=0.02 --set scheme.limiter=van_albada";

/// A command-line failure.
#[derive(Debug)]
pub enum CliError {
    /// Wrong arguments (exit code 2).
    Usage(String),
    /// The run failed (exit code 1).
    Run(String),
    /// The run was interrupted by a signal and checkpointed (exit code 130, as a shell
    /// reports a process ended by SIGINT).
    Interrupted(String),
}

impl std::fmt::Display for CliError {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            CliError::Usage(m) => write!(f, "{m}\n{USAGE}"),
            CliError::Run(m) | CliError::Interrupted(m) => write!(f, "{m}"),
        }
    }
}

impl CliError {
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Usage(_) => 2,
            CliError::Run(_) => 1,
            CliError::Interrupted(_) => 130,
        }
    }
}

/// Options shared by the subcommands.
pub struct Args {
    pub case: PathBuf,
    pub out: Option<PathBuf>,
    pub sets: Vec<String>,
    pub threads: Option<usize>,
    pub steps: usize,
    pub frames: bool,
    pub quick: bool,
    pub restart: Option<PathBuf>,
    pub json: bool,
    /// `validate`: read runs already in `runs/` whose resolved case is the same.
    pub reuse: bool,
}

/// Flags each command takes; any other is refused rather than ignored.
const RUN_FLAGS: &[&str] = &["--out", "--set", "--threads", "--no-frames", "--restart"];
const BENCH_FLAGS: &[&str] = &["--set", "--threads", "--steps"];
const INFO_FLAGS: &[&str] = &["--set", "--threads", "--steps", "--json"];
const VALIDATE_FLAGS: &[&str] = &["--quick", "--threads", "--out", "--set", "--reuse"];

fn parse(cmd: &str, args: &[String], allowed: &[&str]) -> Result<Args, CliError> {
    for x in args {
        let flag = x.split('=').next().unwrap_or(x);
        if flag.starts_with("--") && !allowed.contains(&flag) {
            return Err(CliError::Usage(format!(
                "{cmd} does not take {flag} (it takes {})",
                allowed.join(", ")
            )));
        }
    }
    let mut it = args.iter();
    let mut a = Args {
        case: PathBuf::new(),
        out: None,
        sets: Vec::new(),
        threads: None,
        steps: 20,
        frames: true,
        quick: false,
        restart: None,
        json: false,
        reuse: false,
    };
    let mut case = None;
    let value = |it: &mut std::slice::Iter<String>, flag: &str| {
        it.next()
            .cloned()
            .ok_or_else(|| CliError::Usage(format!("{flag} needs a value")))
    };
    while let Some(x) = it.next() {
        match x.as_str() {
            "--out" => a.out = Some(PathBuf::from(value(&mut it, "--out")?)),
            "--set" => a.sets.push(value(&mut it, "--set")?),
            "--threads" => {
                let v = value(&mut it, "--threads")?;
                a.threads = Some(v.parse().ok().filter(|&n| n >= 1).ok_or_else(|| {
                    CliError::Usage(format!("--threads {v}: expected a whole number ≥ 1"))
                })?)
            }
            "--steps" => {
                let v = value(&mut it, "--steps")?;
                a.steps = v.parse().ok().filter(|&n| n >= 1).ok_or_else(|| {
                    CliError::Usage(format!("--steps {v}: expected a whole number ≥ 1"))
                })?
            }
            "--restart" => a.restart = Some(PathBuf::from(value(&mut it, "--restart")?)),
            "--json" => a.json = true,
            "--no-frames" => a.frames = false,
            "--quick" => a.quick = true,
            "--reuse" => a.reuse = true,
            s if s.starts_with("--set=") => a.sets.push(s["--set=".len()..].to_string()),
            s if s.starts_with('-') => return Err(CliError::Usage(format!("unknown option {s}"))),
            s => {
                if case.replace(PathBuf::from(s)).is_some() {
                    return Err(CliError::Usage(format!(
                        "unexpected argument {s}: give one case file"
                    )));
                }
            }
        }
    }
    a.case = case.ok_or_else(|| CliError::Usage("missing the case file".into()))?;
    Ok(a)
}

pub fn main(args: Vec<String>) -> Result<(), CliError> {
    let Some(cmd) = args.first() else {
        return Err(CliError::Usage("missing a command".into()));
    };
    match cmd.as_str() {
        "run" => with_pool(parse("run", &args[1..], RUN_FLAGS)?, run_cmd),
        "bench" => with_pool(
            parse("bench", &args[1..], BENCH_FLAGS)?,
            crate::bench::bench_cmd,
        ),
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
                Some(n) => alesph::parallel::with_threads(n, move || {
                    crate::validate::validate_cmd(&what, a)
                }),
                None => crate::validate::validate_cmd(&what, a),
            }
        }
        "help" | "--help" | "-h" => {
            println!("{USAGE}");
            Ok(())
        }
        c => Err(CliError::Usage(format!("unknown command {c}"))),
    }
}

fn with_pool(a: Args, f: fn(Args) -> Result<(), CliError>) -> Result<(), CliError> {
    match a.threads {
        Some(n) => alesph::parallel::with_threads(n, move || f(a)),
        None => f(a),
    }
}

pub fn load(a: &Args) -> Result<Case, CliError> {
    Case::load(&a.case, &a.sets).map_err(|e| CliError::Run(e.to_string()))
}

fn run_cmd(a: Args) -> Result<(), CliError> {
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
    let tty = std::io::stderr().is_terminal();
    let mut last_log = Instant::now();
    let mut last_metrics = String::new();
    let mut progress = |p: &Progress| {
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
    println!(
        "{} particles, {} steps to t = {:.4} in {:.1} s; outputs in {}",
        summary.particles,
        summary.steps,
        summary.t_end,
        summary.wall_seconds,
        out.display()
    );
    for (k, v) in &summary.metrics {
        println!("  {k} = {v:.6e}");
    }
    Ok(())
}
