//! `alesph validate scaling`: cost against size (issue "speed and memory", goal 5). The time
//! of one full SSP-RK3 step (the periodic Taylor–Green vortex in 2D, the Beltrami flow in 3D,
//! no shifting) and of one L-NIIPS Newton–Raphson iteration (the perturbed periodic lattices,
//! every particle eligible) at sizes a decade apart, per particle, with the growth exponent
//! between successive sizes: a linear method reads 1.0, and a phase that grows faster
//! (neighbour rebuilds, reorders) shows in the per-phase columns.
//!
//! Memory is the process's peak resident size (`VmHWM`) over each row alone: the peak is
//! reset before the row is built (Linux; elsewhere not measured, or cumulative where the
//! reset is refused).
//!
//! A rebinning (cell grid, reorder by cell, Verlet candidates) happens when a particle has
//! moved half the skin, which in the timed window of a flow row is rarely: its cost is timed
//! apart, as the neighbour phase of one more step that rebins (the candidates dropped first)
//! less that of the steps before.

use crate::plot::{Curve, Plot};
use crate::study::{cpu_name, set_flags, threads_label};
use crate::study::{Dest, Error, Options};
use alesph::config::Case;
use alesph::dim::{dispatch, Dim, Dimension, ForDimension};
use alesph::run::build;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// One measured size.
struct Row {
    what: &'static str,
    dimension: usize,
    particles: usize,
    /// Seconds per step or per Newton iteration.
    seconds: f64,
    /// Per-phase seconds per step (neighbours, gradients, fluxes, update), flow rows only.
    phases: Option<[f64; 4]>,
    /// Neighbours per particle.
    neighbours: f64,
    /// Flow rows only: seconds of one rebinning, and the timed steps with the rebinnings
    /// among them.
    rebin: Option<(f64, usize, u64)>,
    peak_bytes: Option<u64>,
}

use alesph::run::{peak_resident_bytes, reset_peak_resident};

/// One timed flow row.
struct Flow {
    particles: usize,
    /// Per step.
    seconds: f64,
    phases: [f64; 4],
    neighbours: f64,
    /// Seconds of one rebinning.
    rebin: f64,
    /// Rebinnings among the timed steps.
    rebinnings: u64,
}

/// Times `steps` RK3 steps after two warm-up steps (which bin the neighbours first), then
/// one step that rebins.
struct FlowStep<'a> {
    case: &'a Case,
    file: &'a str,
    steps: usize,
}

impl ForDimension for FlowStep<'_> {
    type Output = Result<Flow, Error>;
    fn run<const D: usize>(self) -> Self::Output
    where
        Dim<D>: Dimension<D>,
    {
        let err = |e: &dyn std::fmt::Display| Error::Failed(format!("{}: {e}", self.file));
        let mut sim = build::<D>(self.case, self.file).map_err(|e| err(&e))?;
        for _ in 0..2 {
            let dt = sim.time_step();
            sim.advance(dt).map_err(|e| err(&e))?;
        }
        sim.timings = Default::default();
        let t0 = Instant::now();
        for _ in 0..self.steps {
            let dt = sim.time_step();
            sim.advance(dt).map_err(|e| err(&e))?;
        }
        let per = |x: f64| x / self.steps as f64;
        let secs = per(t0.elapsed().as_secs_f64());
        let t = sim.timings;
        let n = sim.particle_count();
        let phases = [t.neighbors, t.gradients, t.fluxes, t.update].map(per);
        let neighbours = sim.pairs_last_stage as f64 / n as f64;
        sim.drop_candidates();
        sim.timings = Default::default();
        let dt = sim.time_step();
        sim.advance(dt).map_err(|e| err(&e))?;
        Ok(Flow {
            particles: n,
            seconds: secs,
            phases,
            neighbours,
            rebin: sim.timings.neighbors - phases[0],
            rebinnings: t.rebinnings,
        })
    }
}

/// Times one L-NIIPS call of the case's `max_newton` iterations (no ACS: the lattice is at
/// rest), per iteration.
struct NewtonIteration<'a> {
    case: &'a Case,
    file: &'a str,
}

impl ForDimension for NewtonIteration<'_> {
    type Output = Result<(usize, f64, f64), Error>;
    fn run<const D: usize>(self) -> Self::Output
    where
        Dim<D>: Dimension<D>,
    {
        let err = |e: &dyn std::fmt::Display| Error::Failed(format!("{}: {e}", self.file));
        let mut sim = build::<D>(self.case, self.file).map_err(|e| err(&e))?;
        let sp = self
            .case
            .shifting_params()
            .ok_or_else(|| err(&"the lattice case has no shifting"))?;
        let t0 = Instant::now();
        let info = sim.shift(&sp, false).map_err(|e| err(&e))?;
        let secs = t0.elapsed().as_secs_f64();
        let n = sim.particle_count();
        let pairs = info.matrix_blocks as f64 / info.flagged.max(1) as f64;
        Ok((n, secs / info.newton_iterations.max(1) as f64, pairs))
    }
}

fn load(file: &str, sets: &[String]) -> Result<Case, Error> {
    Case::load(Path::new(file), sets).map_err(|e| Error::Failed(e.to_string()))
}

/// The sizes (particle spacings on the unit box) of a row kind, smallest first: 10⁴, 10⁵ and
/// 10⁶ particles, but for the stored matrix in 3D, whose blocks at 10⁶ particles (about
/// 18 GB, docs/validation.md) leave this machine's 24 GB too little: it stops at 3 × 10⁵.
fn sizes(quick: bool, dimension: usize, stored_matrix: bool) -> Vec<f64> {
    match (quick, dimension) {
        (true, 2) => vec![0.04, 0.02],
        (true, _) => vec![1.0 / 12.0, 1.0 / 16.0],
        (false, 2) => vec![0.01, 1.0 / 316.0, 0.001],
        (false, _) if stored_matrix => vec![1.0 / 22.0, 1.0 / 46.0, 1.0 / 67.0],
        (false, _) => vec![1.0 / 22.0, 1.0 / 46.0, 0.01],
    }
}

const FREE: &str = "Newton iteration (matrix-free)";

/// The scaling study.
pub fn validate_scaling(a: &Options, dest: &Dest) -> Result<(), Error> {
    let mut rows = Vec::new();
    let free = &["shifting.product=matrix_free"];
    let kinds: [(&str, usize, &str, &[&str]); 6] = [
        ("RK3 step", 2, "cases/tgv2d.toml", &["shifting.method=none"]),
        ("Newton iteration", 2, "cases/lattice2d.toml", &[]),
        (FREE, 2, "cases/lattice2d.toml", free),
        (
            "RK3 step",
            3,
            "cases/beltrami3d.toml",
            &["shifting.method=none"],
        ),
        ("Newton iteration", 3, "cases/lattice3d.toml", &[]),
        (FREE, 3, "cases/lattice3d.toml", free),
    ];
    for (what, dimension, file, keys) in kinds {
        for dx in sizes(a.quick, dimension, what == "Newton iteration") {
            let mut sets: Vec<String> = keys.iter().map(|k| k.to_string()).collect();
            sets.push(format!("dx={dx}"));
            sets.push("shifting.max_newton=3".into());
            sets.extend(a.sets.iter().cloned());
            let case = load(file, &sets)?;
            eprintln!("validate scaling: {what}, {file} dx = {dx:.6}");
            reset_peak_resident();
            let (particles, seconds, phases, neighbours, rebin) = match what {
                "RK3 step" => {
                    // About 2 s of timed steps whatever the size, at least 2.
                    let n_est = (1.0 / dx).powi(dimension as i32);
                    let per_pair = if dimension == 2 { 3e-8 } else { 4e-8 };
                    let pairs = if dimension == 2 { 48.0 } else { 270.0 };
                    let step = 3.0 * n_est * pairs * per_pair;
                    let steps = ((2.0 / step).round() as usize).clamp(2, 30);
                    let flow = FlowStep {
                        case: &case,
                        file,
                        steps,
                    };
                    let f = dispatch(dimension, flow).expect("validated: dimension 2 or 3")?;
                    let rebin = Some((f.rebin, steps, f.rebinnings));
                    (f.particles, f.seconds, Some(f.phases), f.neighbours, rebin)
                }
                _ => {
                    let newton = NewtonIteration { case: &case, file };
                    let (n, s, nb) =
                        dispatch(dimension, newton).expect("validated: dimension 2 or 3")?;
                    (n, s, None, nb, None)
                }
            };
            let row = Row {
                what,
                dimension,
                particles,
                seconds,
                phases,
                neighbours,
                rebin,
                peak_bytes: peak_resident_bytes(),
            };
            rows.push(row);
        }
    }
    publish(a, dest, &rows)
}

fn publish(a: &Options, dest: &Dest, rows: &[Row]) -> Result<(), Error> {
    let mut o = String::new();
    let _ = writeln!(o, "## Cost against size (`scaling`)\n");
    let _ = writeln!(
        o,
        "Written by `alesph validate scaling{}{}` on {} ({}). RK3 step: one full SSP-RK3 step \
         after two warm-up steps, no shifting (`cases/tgv2d.toml` in 2D, \
         `cases/beltrami3d.toml` in 3D, their schemes, `--set shifting.method=none --set dx=Δ`). \
         Newton iteration: one L-NIIPS call of 3 iterations on the perturbed periodic lattice \
         (`cases/lattice2d.toml`, `cases/lattice3d.toml`, every particle eligible, \
         `--set shifting.max_newton=3 --set dx=Δ`) over its iterations (∇C, assembly, BiCGSTAB), \
         with the stored matrix (the default; in 3D up to 3 × 10⁵ particles, as its blocks at \
         10⁶ exceed this machine's memory) and matrix-free (`--set \
         shifting.product=matrix_free`). Growth: log(t₂/t₁)/log(N₂/N₁) from the row above (1.0 \
         is linear). Steps: the timed steps (about 2 s of them, at least 2) and, in parentheses, \
         the rebinnings among them. Phases: wall seconds per step of the neighbour search \
         (Verlet refinement, and the rebinnings counted), the gradients, the fluxes and the \
         update. Rebinning: one rebinning (cell grid, reorder by cell, Verlet candidates), timed \
         as one more step after the candidates are dropped, less the steps' mean neighbour \
         phase; a run rebins when a particle has moved half the skin. Peak: the process's \
         peak resident memory over that row (reset before it; the allocator keeps some of what \
         earlier rows freed, so the smallest rows read what the process still held). \
         Neighbours: per particle (flow: within the support; Newton: matrix blocks per row).\n",
        if a.quick { " --quick" } else { "" },
        if a.sets.is_empty() {
            String::new()
        } else {
            format!(" {}", set_flags(&a.sets))
        },
        cpu_name(),
        threads_label(rayon::current_num_threads()),
    );
    let _ = writeln!(
        o,
        "| what | D | particles | neighbours | s | µs per particle | growth | steps | neighbours s | gradients s | fluxes s | update s | rebinning s | peak GB |"
    );
    let _ = writeln!(
        o,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let mut csv = String::from(
        "what,dimension,particles,neighbours,seconds,us_per_particle,growth,neighbors_s,gradients_s,fluxes_s,update_s,peak_bytes,steps,rebinnings,rebinning_s\n",
    );
    let mut curves: Vec<Curve> = Vec::new();
    for (k, r) in rows.iter().enumerate() {
        let prev = k
            .checked_sub(1)
            .map(|p| &rows[p])
            .filter(|p| p.what == r.what && p.dimension == r.dimension);
        let growth = prev.map_or(f64::NAN, |p| {
            (r.seconds / p.seconds).ln() / (r.particles as f64 / p.particles as f64).ln()
        });
        let us = 1e6 * r.seconds / r.particles as f64;
        let ph = r.phases.unwrap_or([f64::NAN; 4]);
        let peak = r.peak_bytes.map_or(f64::NAN, |b| b as f64 / 1e9);
        let (rebin, steps, rebinnings) = r.rebin.unwrap_or((f64::NAN, 0, 0));
        let window = match r.rebin {
            Some(_) => format!("{steps} ({rebinnings})"),
            None => "–".into(),
        };
        let cell = |x: f64| {
            if x.is_finite() {
                format!("{x:.3}")
            } else {
                "–".into()
            }
        };
        let _ = writeln!(
            o,
            "| {} | {} | {} | {:.1} | {:.4} | {:.3} | {} | {window} | {} | {} | {} | {} | {} | {} |",
            r.what,
            r.dimension,
            r.particles,
            r.neighbours,
            r.seconds,
            us,
            cell(growth),
            cell(ph[0]),
            cell(ph[1]),
            cell(ph[2]),
            cell(ph[3]),
            cell(rebin),
            cell(peak)
        );
        let _ = writeln!(
            csv,
            "{},{},{},{:.3},{:.6e},{:.6e},{:.4},{:.6e},{:.6e},{:.6e},{:.6e},{},{steps},{rebinnings},{rebin:.6e}",
            r.what,
            r.dimension,
            r.particles,
            r.neighbours,
            r.seconds,
            us,
            growth,
            ph[0],
            ph[1],
            ph[2],
            ph[3],
            r.peak_bytes.unwrap_or(0)
        );
        let label = format!("{} {}D", r.what, r.dimension);
        match curves.iter_mut().find(|c| c.label == label) {
            Some(c) => {
                c.x.push((r.particles as f64).log10());
                c.y.push(r.seconds);
            }
            None => curves.push(Curve {
                label,
                x: vec![(r.particles as f64).log10()],
                y: vec![r.seconds],
                markers: false,
            }),
        }
    }
    // A guide of slope 1 through the first row's time, over the sizes measured.
    if let (Some(first), Some(last)) = (rows.first(), rows.iter().max_by_key(|r| r.particles)) {
        let x0 = (first.particles as f64).log10();
        let x1 = (last.particles as f64).log10();
        let x: Vec<f64> = (0..=8).map(|k| x0 + (x1 - x0) * k as f64 / 8.0).collect();
        let y = x
            .iter()
            .map(|&x| first.seconds * 10f64.powf(x - x0))
            .collect();
        curves.push(Curve {
            label: "slope 1 (linear)".into(),
            x,
            y,
            markers: true,
        });
    }
    let _ = writeln!(
        o,
        "\nTable: `results/scaling.csv`. On a log–log plot a linear method is a line of slope 1 \
         (the markers: slope 1 through the first row):\n\n![Cost against size](results/scaling.png)\n"
    );
    dest.plot(
        "scaling.png",
        &Plot {
            title: "Cost against size: seconds per RK3 step and per Newton iteration".into(),
            xlabel: "log10(particles)".into(),
            ylabel: "seconds".into(),
            log_y: true,
            curves,
        },
    )?;
    dest.publish("scaling", &o, &[("scaling.csv", &csv)])
}
