//! Every case file in `cases/` runs one step: set up from the file (read by glob, so a new case
//! file is covered without touching this test), one time step of the flow solver, or one
//! Newton–Raphson iteration for a perturbed-lattice case, and every integrated variable must be
//! finite afterwards.
//!
//! Cheap by construction: a case whose lattice holds more than [`MAX_PARTICLES`] particles at
//! its own spacing is set up at the first coarser spacing of [`COARSE_DX`] that fits and divides
//! every axis of its domain (`--set dx=…`; today only `moving_square.toml`, 125 000 particles at
//! Δ = 0.02, runs at Δ = 0.1). The test prints the spacing each case ran at. A jet is set
//! up at its own spacing (its box starts empty but for the nozzle column).

mod support;

use alesph::config::{Case, CaseKind};
use alesph::dim::{dispatch, Dim, Dimension, ForDimension};
use alesph::particles::Particles;
use alesph::run::{build, run, RunOptions};
use support::{load_case, repo, scratch};

/// Largest lattice run at the case's own spacing.
const MAX_PARTICLES: f64 = 10_000.0;

/// Coarser spacings tried in order when a case is too large.
const COARSE_DX: [f64; 6] = [0.05, 0.0625, 0.1, 0.125, 0.2, 0.25];

/// Particles of a full lattice of spacing `dx` over the case's domain (an upper bound for
/// tanks, whose solids are cut out).
fn lattice_count(case: &Case, dx: f64) -> f64 {
    let (lo, hi) = (&case.domain.lo, &case.domain.hi);
    (0..case.dimension).map(|a| (hi[a] - lo[a]) / dx).product()
}

/// Whether `dx` divides every axis of the domain (the lattice's own rule).
fn divides(case: &Case, dx: f64) -> bool {
    let (lo, hi) = (&case.domain.lo, &case.domain.hi);
    (0..case.dimension).all(|a| {
        let n = (hi[a] - lo[a]) / dx;
        n.round() >= 1.0 && (n - n.round()).abs() <= 1e-6 * n.round()
    })
}

/// The `--set dx=…` a case needs to stay small, if any.
fn coarsening(case: &Case, file: &str) -> Option<String> {
    // A jet's box starts empty but for `initial.fill`: its lattice count says nothing.
    if case.case == CaseKind::Jet || lattice_count(case, case.dx) <= MAX_PARTICLES {
        return None;
    }
    let dx = COARSE_DX
        .iter()
        .copied()
        .find(|&dx| dx > case.dx && lattice_count(case, dx) <= MAX_PARTICLES && divides(case, dx))
        .unwrap_or_else(|| panic!("{file}: no spacing in {COARSE_DX:?} fits; extend the list"));
    Some(format!("dx={dx}"))
}

fn assert_finite<const D: usize>(p: &Particles<D>, file: &str) {
    assert!(!p.is_empty(), "{file}: no particles");
    for i in 0..p.len() {
        let ok = p.pos[i].0.iter().chain(&p.mom[i].0).all(|x| x.is_finite())
            && p.vol[i].is_finite()
            && p.mass[i].is_finite();
        assert!(ok, "{file}: particle {i} is not finite after one step");
    }
}

/// Builds a case in its dimension and takes one step.
struct OneStep<'a> {
    case: &'a Case,
    full: &'a str,
    file: &'a str,
}

impl ForDimension for OneStep<'_> {
    type Output = ();
    fn run<const D: usize>(self)
    where
        Dim<D>: Dimension<D>,
    {
        let file = self.file;
        let mut sim = build::<D>(self.case, self.full).unwrap();
        let dt = sim.time_step();
        assert!(dt.is_finite() && dt > 0.0, "{file}: time step {dt}");
        sim.advance(dt)
            .unwrap_or_else(|e| panic!("{file}: first step: {e}"));
        assert_finite(&sim.particles, file);
    }
}

#[test]
fn every_case_file_runs_one_step() {
    let mut files: Vec<String> = std::fs::read_dir(repo().join("cases"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 6, "only {files:?} in cases/");
    for name in &files {
        let file = format!("cases/{name}");
        let full = repo().join(&file).display().to_string();
        let mut sets: Vec<String> = coarsening(&load_case(&file, &[]), &file)
            .into_iter()
            .collect();
        let started = std::time::Instant::now();
        let lattice_case = load_case(&file, &[]).case == CaseKind::PerturbedLattice;
        if lattice_case {
            sets.push("shifting.max_newton=1".into());
        }
        let set_refs: Vec<&str> = sets.iter().map(String::as_str).collect();
        let case = load_case(&file, &set_refs);
        if lattice_case {
            let out = scratch(&format!("case-{name}"));
            let mut opts = RunOptions::new(out.to_path_buf());
            opts.frames = false;
            let s = run(&case, &full, &opts, &mut |_| {})
                .unwrap_or_else(|e| panic!("{file}: one iteration: {e}"));
            for (k, v) in &s.metrics {
                assert!(!v.is_nan(), "{file}: metric {k} is NaN");
            }
            assert!(s.metrics["linf_gradc"].is_finite(), "{file}: L∞(∇C)");
        } else {
            let step = OneStep {
                case: &case,
                full: &full,
                file: &file,
            };
            dispatch(case.dimension, step).expect("dimension 2 or 3");
        }
        eprintln!(
            "{file}: one step at dx = {} [{}] in {:.2} s",
            case.dx,
            sets.join(" "),
            started.elapsed().as_secs_f64()
        );
    }
}
