//! Cases: each builds its initial state (particles, walls, references) and observes its run.
//!
//! A case is one type implementing [`Case`], in one file named after the flow. [`build`] is
//! the one place that picks the case of a case file; the driver (`run.rs`) only marches it.

mod beltrami;
mod drag;
mod jet;
mod lattice;
mod mls;
mod perturbed_lattice;
mod setup;
mod still_water;
mod tank;
mod taylor_green;
mod taylor_jet;
mod uniform;

pub use beltrami::{Beltrami, BeltramiCase};
pub use jet::{cp_rmse, JetCase};
pub use lattice::{lattice, LatticeError};
pub use mls::mls_quadratic;
pub use perturbed_lattice::PerturbedLatticeCase;
pub use still_water::{still_water, StillWater};
pub use tank::{build_walls, read_table, stl_reports, StlReport, TankCase, TankError};
pub use taylor_green::{TaylorGreen, TaylorGreenCase};
pub use taylor_jet::TaylorJet;
pub use uniform::{Uniform, UniformCase};

use crate::checkpoint::{SectionReader, SectionWriter};
use crate::config::{self, CaseKind};
use crate::dim::{Dim, Dimension};
use crate::math::Vector;
use crate::metrics::Metrics;
use crate::solver::{self, Simulation};
use crate::symmetry::{Plane, Symmetry};

/// Why a case cannot be set up.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    /// The fluid lattice cannot be laid out.
    #[error("{file}: {source}")]
    Lattice {
        /// Case file.
        file: String,
        /// Cause.
        source: LatticeError,
    },
    /// The walls of the case cannot be built.
    #[error(transparent)]
    Walls(#[from] TankError),
    /// The solver failed while the case was being prepared (relaxation, shifting study).
    #[error(transparent)]
    Solver(#[from] solver::Error),
    /// The symmetry planes cannot be used (a plane through a particle or an inlet face
    /// element, or planes the reader did not check).
    #[error("{file}: {problem}")]
    Symmetry {
        /// Case file.
        file: String,
        /// What is wrong.
        problem: String,
    },
}

/// A series of rows with named columns (the `series.csv` of a case that does not march).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct History {
    /// Column names.
    pub columns: Vec<String>,
    /// Rows, one number per column.
    pub rows: Vec<Vec<f64>>,
}

/// A flow the driver runs: its metrics, what it keeps between steps, and whether it marches.
pub trait Case<const D: usize> {
    /// Metrics of the current state: `series.csv` columns after the common ones, and the
    /// summary's at the end. The same metrics, in the same order, at every call.
    fn metrics(&self, sim: &Simulation<D>) -> Metrics;

    /// True when [`Case::metrics`] reads only what every rank holds alike or reduces over
    /// the ranks (the time, the wall forces, `Simulation::diagnostics`): on several ranks
    /// the `series.csv` rows are then taken on each rank's own part, with no gather of the
    /// particles. False (the default): the rows read the gathered particles.
    fn metrics_are_reductions(&self) -> bool {
        false
    }

    /// Called after every step (histories that the series rows would miss). On several ranks
    /// `sim` is the rank's own part: read only what is the same on every rank (the time,
    /// the step, the wall forces, the reductions of `Simulation::diagnostics`).
    fn after_step(&mut self, _sim: &Simulation<D>) {}

    /// Metrics over the whole run, added to the summary.
    fn final_metrics(&self, _sim: &Simulation<D>) -> Metrics {
        Vec::new()
    }

    /// Metrics of the probes' time-averaged pressures (`probes.average`), added to the
    /// summary at the end of a run with `[probes]`.
    fn probe_metrics(&self, _means: &[crate::probes::ProbeMean<D>]) -> Metrics {
        Vec::new()
    }

    /// Writes what [`Case::after_step`] kept (checkpoint section `OBS `).
    fn save(&self, _w: &mut SectionWriter) {}

    /// Restores what [`Case::save`] wrote.
    fn load(&mut self, _r: &mut SectionReader) -> Result<(), String> {
        Ok(())
    }

    /// A case that does not march in time (a relaxation study) does its work in
    /// [`Case::solve`], called once instead of the time loop; the driver then writes its
    /// [`Case::history`] as `series.csv`, one frame and the summary.
    fn marches(&self) -> bool {
        true
    }

    /// The work of a case that does not march.
    fn solve(&mut self, _sim: &mut Simulation<D>) -> Result<Work, solver::Error> {
        Ok(Work::default())
    }

    /// The series of a case that does not march.
    fn history(&self) -> History {
        History::default()
    }
}

/// What [`Case::solve`] did, for the summary.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Work {
    /// Iterations, reported as the run's steps.
    pub steps: usize,
    /// Wall seconds of the work alone.
    pub wall_seconds: f64,
}

/// The force of the fluid on every wall group over the last step (pressure and viscous),
/// one metric per axis: `force_x_NAME`, …
pub fn wall_forces<const D: usize>(sim: &Simulation<D>) -> Metrics {
    let mut m = Vec::new();
    for (g, f) in sim.walls.groups.iter().zip(&sim.wall_forces) {
        let total = f.pressure + f.viscous;
        for a in 0..D {
            m.push((
                crate::metrics::Metric::Force {
                    axis: a,
                    group: g.name.clone(),
                },
                total.0[a],
            ));
        }
    }
    m
}

/// The symmetry planes of a case file (`[[symmetry]]`; `None` without any).
pub fn symmetry_of<const D: usize>(
    spec: &config::Case,
    file: &str,
) -> Result<Option<Symmetry<D>>, SetupError> {
    if spec.symmetry.is_empty() {
        return Ok(None);
    }
    let v = |x: &[f64]| {
        let mut r = Vector::<D>::ZERO;
        r.0.copy_from_slice(&x[..D.min(x.len())]);
        r
    };
    let planes = spec
        .symmetry
        .iter()
        .map(|s| Plane::new(v(&s.point), v(&s.normal)))
        .collect();
    Symmetry::new(planes)
        .map(Some)
        .map_err(|e| SetupError::Symmetry {
            file: file.to_string(),
            problem: e.to_string(),
        })
}

/// Tolerance of "on a plane": a millionth of the spacing.
pub(crate) fn on_plane_tolerance(spec: &config::Case) -> f64 {
    1e-6 * spec.dx
}

/// The case's symmetry planes on the simulation, which the case built whole: the particles
/// behind a plane are dropped (the half domain of a full case file), and so are the wall
/// elements, an element centred on a plane keeping half its area (its image holds the other
/// half). A particle on a plane would coincide with its ghost: an error.
fn with_symmetry<const D: usize>(
    spec: &config::Case,
    file: &str,
    mut sim: Simulation<D>,
) -> Result<Simulation<D>, SetupError> {
    let Some(sym) = symmetry_of::<D>(spec, file)? else {
        return Ok(sim);
    };
    let tol = on_plane_tolerance(spec);
    let p = &sim.particles;
    if let Some(i) = (0..p.len()).find(|&i| sym.side_factor(p.pos[i], tol) == 0.5) {
        return Err(SetupError::Symmetry {
            file: file.to_string(),
            problem: format!(
                "particle at {:?} lies on a symmetry plane (it would coincide with its ghost): place the planes between lattice rows",
                p.pos[i].0
            ),
        });
    }
    let keep: Vec<bool> = p
        .pos
        .iter()
        .map(|x| sym.side_factor(*x, tol) > 0.0)
        .collect();
    sim.particles.retain(&keep);
    let factor: Vec<f64> = sim
        .walls
        .pos
        .iter()
        .map(|x| sym.side_factor(*x, tol))
        .collect();
    sim.walls.scale_elements(&factor);
    Ok(sim.with_symmetry(sym))
}

/// A case ready to run: its simulation at `t = 0` and its observer.
pub type Built<const D: usize> = (Simulation<D>, Box<dyn Case<D>>);

/// Builds the case a case file describes, in dimension `D` (= `spec.dimension`).
pub fn build<const D: usize>(spec: &config::Case, file: &str) -> Result<Built<D>, SetupError>
where
    Dim<D>: Dimension<D>,
{
    debug_assert_eq!(spec.dimension, D, "dispatched on the case's dimension");
    let (sim, case) = match spec.case {
        CaseKind::TaylorGreen | CaseKind::Beltrami => <Dim<D> as Dimension<D>>::vortex(spec, file),
        CaseKind::Uniform => UniformCase::build(spec, file),
        CaseKind::Tank => TankCase::build(spec, file),
        CaseKind::PerturbedLattice => PerturbedLatticeCase::build(spec, file),
        CaseKind::Jet => JetCase::build(spec, file),
    }?;
    let sim = with_symmetry(spec, file, sim)?;
    Ok((setup::open_boundaries(spec, sim), case))
}
