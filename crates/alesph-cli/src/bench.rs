//! `alesph bench`: times full SSP-RK3 steps of a case (after two warm-up steps) and prints
//! one JSON object: particle-steps and pair interactions per second, and the time per phase.
//! Under `mpirun -np N` the case is split over the ranks and the object adds each rank's
//! compute, communication and waiting (`parallel::Timed`), its collectives and bytes sent;
//! rank 0 prints it.

use crate::args::{load, Args, CliError};
use alesph::config::Case;
use alesph::dim::{dispatch, Dim, Dimension, ForDimension};
use alesph::parallel::{Communicator, Timed};
use alesph::run::build;
use alesph::solver::Simulation;
use std::sync::Arc;
use std::time::Instant;

pub fn bench_cmd(a: Args, ranks: Option<Arc<dyn Communicator>>) -> Result<(), CliError> {
    let timed = ranks
        .filter(|c| c.size() > 1)
        .map(|c| Arc::new(Timed::new(c)));
    let case = load(&a)?;
    let file = a.case.display().to_string();
    struct Bench<'a> {
        case: &'a Case,
        file: &'a str,
        steps: usize,
        timed: Option<Arc<Timed>>,
    }
    impl ForDimension for Bench<'_> {
        type Output = Result<serde_json::Value, CliError>;
        fn run<const D: usize>(self) -> Self::Output
        where
            Dim<D>: Dimension<D>,
        {
            let err = |e: &dyn std::fmt::Display| CliError::Run(format!("{}: {e}", self.file));
            let mut sim = build::<D>(self.case, self.file).map_err(|e| err(&e))?;
            if let Some(t) = &self.timed {
                sim.distribute(t.clone()).map_err(|e| err(&e))?;
            }
            time(sim, self.steps, self.file, self.timed.as_deref())
        }
    }
    let bench = Bench {
        case: &case,
        file: &file,
        steps: a.steps,
        timed: timed.clone(),
    };
    let report = dispatch(case.dimension, bench).expect("validated: dimension 2 or 3")?;
    if timed.is_some_and(|t| t.rank() != 0) {
        // Rank 0 reports for all.
        return Ok(());
    }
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
    timed: Option<&Timed>,
) -> Result<serde_json::Value, CliError> {
    let err = |e: alesph::solver::Error| CliError::Run(format!("{file}: {e}"));
    for _ in 0..2 {
        let dt = sim.time_step();
        sim.advance(dt).map_err(err)?;
    }
    sim.timings = Default::default();
    let mut pairs = 0.0;
    let comm0 = timed.map(|t| t.times()).unwrap_or_default();
    let start = Instant::now();
    for _ in 0..steps {
        let dt = sim.time_step();
        sim.advance(dt).map_err(err)?;
        pairs += 3.0 * sim.pairs_last_stage as f64;
    }
    let secs = start.elapsed().as_secs_f64();
    // Over all ranks (the phase times are this rank's, rank 0's in the report).
    let pairs = sim.comm().sum(pairs);
    let ranks = timed.map(|t| t.rank_seconds(secs, comm0));
    let secs = sim.comm().all_reduce_max(secs);
    let particles = sim.particle_count();
    let n = particles as f64;
    let pairs_per_particle = sim.comm().sum(sim.pairs_last_stage as f64) / n;
    let t = sim.timings;
    Ok(serde_json::json!({
        "case": file,
        "dimension": D,
        "particles": particles,
        "ranks": sim.comm().size(),
        "rank_seconds": ranks.unwrap_or_default(),
        "threads": rayon::current_num_threads(),
        "steps": steps,
        "seconds": secs,
        "seconds_per_step": secs / steps as f64,
        "neighbors_per_particle": pairs_per_particle,
        "particle_steps_per_second": n * steps as f64 / secs,
        "pair_interactions_per_second": pairs / secs,
        "phase_seconds": {
            "neighbors": t.neighbors,
            "gradients": t.gradients,
            "fluxes": t.fluxes,
            "update": t.update,
        },
        "rebinnings": t.rebinnings,
    }))
}
