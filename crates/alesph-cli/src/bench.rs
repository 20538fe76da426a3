//! `alesph bench`: times full SSP-RK3 steps of a case (after two warm-up steps) and prints
//! one JSON object: particle-steps and pair interactions per second, and the time per phase.

use crate::args::{load, Args, CliError};
use alesph::config::Case;
use alesph::dim::{dispatch, Dim, Dimension, ForDimension};
use alesph::run::build;
use alesph::solver::Simulation;
use std::time::Instant;

pub fn bench_cmd(a: Args) -> Result<(), CliError> {
    let case = load(&a)?;
    let file = a.case.display().to_string();
    struct Bench<'a> {
        case: &'a Case,
        file: &'a str,
        steps: usize,
    }
    impl ForDimension for Bench<'_> {
        type Output = Result<serde_json::Value, CliError>;
        fn run<const D: usize>(self) -> Self::Output
        where
            Dim<D>: Dimension<D>,
        {
            let sim = build::<D>(self.case, self.file)
                .map_err(|e| CliError::Run(format!("{}: {e}", self.file)))?;
            time(sim, self.steps, self.file)
        }
    }
    let bench = Bench {
        case: &case,
        file: &file,
        steps: a.steps,
    };
    let report = dispatch(case.dimension, bench).expect("validated: dimension 2 or 3")?;
    println!(
        "{}",
        serde_json::to_string_pretty(&report).expect("report serialises")
    );
    Ok(())
}

fn time<const D: usize>(
    mut sim: Simulation<D>,
    steps: usize,
    file: &str,
) -> Result<serde_json::Value, CliError> {
    let err = |e: alesph::solver::Error| CliError::Run(format!("{file}: {e}"));
    for _ in 0..2 {
        let dt = sim.time_step();
        sim.advance(dt).map_err(err)?;
    }
    sim.timings = Default::default();
    let mut pairs = 0.0;
    let start = Instant::now();
    for _ in 0..steps {
        let dt = sim.time_step();
        sim.advance(dt).map_err(err)?;
        pairs += 3.0 * sim.pairs_last_stage as f64;
    }
    let secs = start.elapsed().as_secs_f64();
    let n = sim.particles.len() as f64;
    let t = sim.timings;
    Ok(serde_json::json!({
        "case": file,
        "dimension": D,
        "particles": sim.particles.len(),
        "threads": rayon::current_num_threads(),
        "steps": steps,
        "seconds": secs,
        "seconds_per_step": secs / steps as f64,
        "neighbors_per_particle": sim.pairs_last_stage as f64 / n,
        "particle_steps_per_second": n * steps as f64 / secs,
        "pair_interactions_per_second": pairs / secs,
        "phase_seconds": {
            "neighbors": t.neighbors,
            "gradients": t.gradients,
            "fluxes": t.fluxes,
            "update": t.update,
        },
    }))
}
