//! The command line shared by every command: the usage text, the options ([`Args`]), their
//! parser, the error type with its exit codes, and loading the case file. A leaf: it imports
//! no other module of the binary, which every command module imports.

use alesph::config::Case;
use std::path::PathBuf;

pub const USAGE: &str = "\
usage:
  alesph run CASE.toml [--out DIR] [--set KEY=VALUE]... [--threads N] [--no-frames]
                       [--restart DIR/checkpoints/checkpoint-N]
  alesph info CASE.toml [--set KEY=VALUE]... [--threads N] [--steps N] [--json]
  alesph bench CASE.toml [--threads N] [--steps N] [--set KEY=VALUE]... [--json]
  alesph validate core|tgv|tgv-convergence|tgv-volume|moving-square|still-water|jet2d|jet2d-maps|jet3d|pelton|pelton-maps|scaling|cube|--all [--quick] [--reuse]
                  [--set KEY=VALUE]... [--threads N] [--out DIR]
  alesph help

run    runs a case to t_end; writes DIR/summary.json, DIR/series.csv and VTK frames
       (DIR/particles.pvd opens in ParaView). DIR defaults to runs/<case name>.
       Checkpoints (case keys checkpoint.interval, checkpoint.wall_interval,
       checkpoint.keep) go to DIR/checkpoints/; SIGINT/SIGTERM finish the step and
       write one. --restart continues from one, in the run's folder (the default).
info   particle count, neighbours, time step, steps, memory and an estimated run
       time from a few timed steps (--steps, default 5), without running the case.
bench  times full RK3 steps of a case and prints one JSON object (--json: the
       same; it is the only form) with particle_steps_per_second,
       pair_interactions_per_second and the phase times; under mpirun -np N each
       rank's compute, communication and waiting (rank_seconds).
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
pub const RUN_FLAGS: &[&str] = &["--out", "--set", "--threads", "--no-frames", "--restart"];
pub const BENCH_FLAGS: &[&str] = &["--set", "--threads", "--steps", "--json"];
pub const INFO_FLAGS: &[&str] = &["--set", "--threads", "--steps", "--json"];
pub const VALIDATE_FLAGS: &[&str] = &["--quick", "--threads", "--out", "--set", "--reuse"];

/// Parses the arguments of `cmd` (after the command word), refusing flags not in `allowed`.
pub fn parse(cmd: &str, args: &[String], allowed: &[&str]) -> Result<Args, CliError> {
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

/// The case file of `a` with its `--set` overrides.
pub fn load(a: &Args) -> Result<Case, CliError> {
    Case::load(&a.case, &a.sets).map_err(|e| CliError::Run(e.to_string()))
}
