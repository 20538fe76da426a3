//! `alesph info`: what a case will cost, from its set-up and a few timed steps, before
//! running it: particles, neighbours, time step, steps to the end, memory, checkpoint size
//! and an estimated run time.

use crate::args::{load, Args, CliError};
use alesph::checkpoint::Writer;
use alesph::config::{Case, CaseKind};
use alesph::dim::{dispatch, Dim, Dimension, ForDimension};
use alesph::run::build;
use alesph::solver::Simulation;
use std::time::Instant;

/// Timed steps when `--steps` is not given (after one untimed warm-up step).
pub const DEFAULT_STEPS: usize = 5;

pub fn info_cmd(a: Args) -> Result<(), CliError> {
    let start = Instant::now();
    let case = load(&a)?;
    let file = a.case.display().to_string();
    if case.case == CaseKind::PerturbedLattice {
        return Err(CliError::Run(format!(
            "{file}: case `perturbed_lattice` has no time loop (one L-NIIPS solve): `alesph run` it"
        )));
    }
    struct Info<'a> {
        case: &'a Case,
        file: &'a str,
        steps: usize,
    }
    impl ForDimension for Info<'_> {
        type Output = Result<serde_json::Value, CliError>;
        fn run<const D: usize>(self) -> Self::Output
        where
            Dim<D>: Dimension<D>,
        {
            let sim = build::<D>(self.case, self.file)
                .map_err(|e| CliError::Run(format!("{}: {e}", self.file)))?;
            let walls = wall_groups(&sim, self.case, self.file)?;
            let mut v = sample(sim, self.case, self.steps, self.file)?;
            v["walls"] = walls;
            Ok(v)
        }
    }
    let info = Info {
        case: &case,
        file: &file,
        steps: a.steps,
    };
    let mut v = dispatch(case.dimension, info).expect("validated: dimension 2 or 3")?;
    v["info_seconds"] = start.elapsed().as_secs_f64().into();
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&v).expect("info serialises")
        );
    } else {
        print_table(&v);
    }
    Ok(())
}

fn sample<const D: usize>(
    mut sim: Simulation<D>,
    case: &Case,
    steps: usize,
    file: &str,
) -> Result<serde_json::Value, CliError> {
    let err = |e: alesph::solver::Error| CliError::Run(format!("{file}: {e}"));
    let n = sim.particles.len();
    let dt0 = sim.time_step();
    // The warm-up step bins the neighbours for the first time; the timed ones are typical.
    let t0 = Instant::now();
    sim.advance(dt0).map_err(err)?;
    let warm = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    for _ in 0..steps {
        let dt = sim.time_step();
        sim.advance(dt).map_err(err)?;
    }
    let per_step = t1.elapsed().as_secs_f64() / steps as f64;
    let steps_to_end = (case.t_end / dt0).ceil();
    let matrix = sim.last_shift.as_ref().map_or(0, |i| i.matrix_bytes);
    let mut w = Writer::new(D, case.fingerprint());
    sim.save_checkpoint(&mut w);
    let frames = if case.output_interval > 0.0 {
        (case.t_end / case.output_interval).floor() + 1.0
    } else {
        2.0
    };
    Ok(serde_json::json!({
        "case": file,
        "kind": case.case,
        "dimension": D,
        "particles": n,
        "neighbours_per_particle": sim.pairs_last_stage as f64 / n.max(1) as f64,
        "dt": dt0,
        "cfl": case.cfl,
        "t_end": case.t_end,
        "steps_to_end": steps_to_end,
        "shifting": case.shifting_params().is_some(),
        "memory_bytes": sim.memory_bytes() + matrix,
        "peak_memory_bytes": sim.memory_bytes() + matrix + 2 * sim.candidate_bytes(),
        "shifting_matrix_bytes": matrix,
        "checkpoint_bytes": w.bytes().len(),
        "frames": frames,
        "threads": rayon::current_num_threads(),
        "sample_steps": steps,
        "warmup_seconds": warm,
        "seconds_per_step": per_step,
        "estimated_run_seconds": steps_to_end * per_step,
    }))
}

/// Per wall group: elements, `Σ s`, `|Σ s n|`, the enclosed volume where closed (after any
/// symmetry cut), and for STL groups the whole mesh (facets, vertices, shells, facets turned,
/// area, enclosed volume, elements and those on sheets thinner than the kernel support).
fn wall_groups<const D: usize>(
    sim: &Simulation<D>,
    case: &Case,
    file: &str,
) -> Result<serde_json::Value, CliError> {
    let stl = alesph::cases::stl_reports(case, file).map_err(|e| CliError::Run(e.to_string()))?;
    let mut out = Vec::new();
    for (g, group) in sim.walls.groups.iter().enumerate() {
        let s = sim.walls.summary(g as u16);
        let mut v = serde_json::json!({
            "name": group.name,
            "elements": s.elements,
            "area": s.area,
            "closure": s.closure,
            "volume": s.volume,
        });
        if let Some(r) = stl.iter().find(|r| r.name == group.name) {
            v["stl"] = serde_json::to_value(r).expect("the report serialises");
        }
        out.push(v);
    }
    Ok(out.into())
}

fn mb(b: f64) -> String {
    if b >= 1e9 {
        format!("{:.2} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.1} MB", b / 1e6)
    } else {
        format!("{:.1} kB", b / 1e3)
    }
}

fn print_table(v: &serde_json::Value) {
    let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    let secs = f("estimated_run_seconds");
    let human = if secs >= 3600.0 {
        format!("{:.1} h", secs / 3600.0)
    } else if secs >= 60.0 {
        format!("{:.1} min", secs / 60.0)
    } else {
        format!("{secs:.1} s")
    };
    let rows = [
        (
            "case",
            format!(
                "{} ({}, {}D{})",
                v["case"].as_str().unwrap_or(""),
                v["kind"].as_str().unwrap_or(""),
                v["dimension"],
                if v["shifting"] == true {
                    ", L-NIIPS shifting"
                } else {
                    ""
                }
            ),
        ),
        ("particles", format!("{}", v["particles"])),
        (
            "neighbours",
            format!(
                "{:.1} per particle within the support 2h",
                f("neighbours_per_particle")
            ),
        ),
        (
            "time step",
            format!("{:.3e} at t = 0 (CFL {})", f("dt"), v["cfl"]),
        ),
        (
            "steps to t_end",
            format!(
                "{:.0} to t_end = {} at that step (the step follows the flow)",
                f("steps_to_end"),
                v["t_end"]
            ),
        ),
        (
            "memory",
            format!(
                "{} held (particles, scratch arrays, neighbour lists{}); peak about {} while the candidate list is rebuilt",
                mb(f("memory_bytes")),
                if f("shifting_matrix_bytes") > 0.0 {
                    ", shifting matrix"
                } else {
                    ""
                },
                mb(f("peak_memory_bytes"))
            ),
        ),
        ("checkpoint", format!("{} each", mb(f("checkpoint_bytes")))),
        ("frames", format!("{:.0} VTK frames", f("frames"))),
        (
            "sample",
            format!(
                "{} timed steps after 1 warm-up step: {:.3e} s/step on {} threads",
                v["sample_steps"],
                f("seconds_per_step"),
                v["threads"]
            ),
        ),
        (
            "estimated run",
            format!("{human} (steps × s/step; outputs and checkpoints not counted)"),
        ),
        ("info took", format!("{:.2} s", f("info_seconds"))),
    ];
    for (k, val) in rows {
        println!("{k:<15} {val}");
    }
    for w in v["walls"].as_array().into_iter().flatten() {
        let g = |k: &str| w[k].as_f64().unwrap_or(f64::NAN);
        let closed = match w["volume"].as_f64() {
            Some(vol) => format!("closed, encloses {vol:.6e}"),
            None => "open".into(),
        };
        println!(
            "{:<15} {}: {} elements, Σs = {:.6e}, |Σsn| = {:.3e} ({closed})",
            "wall group",
            w["name"].as_str().unwrap_or(""),
            w["elements"],
            g("area"),
            g("closure")
        );
        if let Some(r) = w.get("stl") {
            let m = &r["mesh"];
            println!(
                "{:<15} STL: {} facets, {} vertices, {} shell(s), {} facet(s) turned to face outward; closed, area {:.6e}, encloses {:.6e}; {} elements, {} on sheets thinner than the kernel support (the whole mesh, before any symmetry cut)",
                "",
                m["facets"],
                m["vertices"],
                m["shells"],
                m["flipped"],
                r["area"].as_f64().unwrap_or(f64::NAN),
                r["volume"].as_f64().unwrap_or(f64::NAN),
                r["elements"],
                r["thin_elements"]
            );
        }
    }
}
