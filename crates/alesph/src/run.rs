//! Drives a whole case: set-up from a [`Case`], the time loop, metrics, and the outputs
//! (`summary.json`, `series.csv`, VTK frames with a `.pvd` collection).

use crate::cases::{
    build_walls, lattice, mls_quadratic, read_table, still_water, Beltrami, LatticeError,
    TankError, TaylorGreen, Uniform,
};
use crate::checkpoint::{self, Checkpoint, Checkpointable, SectionReader, SectionWriter};
use crate::config::{Case, CaseKind, GravityForm};
use crate::domain::Domain;
use crate::eos::Tait;
use crate::hydrostatic::Hydrostatic;
use crate::io::{write_vtu, PvdWriter, SeriesWriter};
use crate::kernel::WendlandC6;
use crate::math::Vector;
use crate::particles::Particles;
use crate::solver::{self, FlowParams, Simulation};
use crate::walls::Walls;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The case cannot be set up.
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
    /// The solver stopped.
    #[error(transparent)]
    Solver(#[from] solver::Error),
    /// An output could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// A guard (non-finite state, density band, collapsing time step) stopped the run; the
    /// last good state is on disk.
    #[error(
        "{source}\nlast good state (t = {t:.6e}, step {step}): checkpoint {checkpoint}{frame}"
    )]
    Guard {
        /// What the guard saw (an [`solver::Error::Unstable`]).
        source: Box<solver::Error>,
        /// Time of the last good state.
        t: f64,
        /// Steps of the last good state.
        step: usize,
        /// The checkpoint written of it.
        checkpoint: String,
        /// `", frame PATH"` when a VTK frame of it was written.
        frame: String,
    },
    /// The stop flag was raised (SIGINT/SIGTERM): the run finished its step and wrote a
    /// checkpoint.
    #[error("interrupted at t = {t:.6e} after step {step}; checkpoint {checkpoint}; continue with --restart {checkpoint}")]
    Interrupted {
        /// Time of the checkpointed state.
        t: f64,
        /// Its step.
        step: usize,
        /// The checkpoint.
        checkpoint: String,
    },
    /// A checkpoint could not be written or used.
    #[error(transparent)]
    Checkpoint(#[from] checkpoint::Error),
    /// `--restart` on a case without a time loop.
    #[error("{file}: case `perturbed_lattice` has no time loop, so it cannot be restarted")]
    NoRestart {
        /// Case file.
        file: String,
    },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.display().to_string(),
        source,
    }
}

/// What a finished run reports (`summary.json`; read back by `validate --reuse`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    /// Case kind.
    pub case: CaseKind,
    /// The case file.
    pub case_file: String,
    /// 2 or 3.
    pub dimension: usize,
    /// Number of fluid particles.
    pub particles: usize,
    /// Time steps taken.
    pub steps: usize,
    /// Final simulated time.
    pub t_end: f64,
    /// Wall-clock seconds of the time loop (outputs included).
    pub wall_seconds: f64,
    /// Ordered pair interactions evaluated (each pair once per Runge–Kutta stage).
    pub pair_interactions: f64,
    /// Threads used.
    pub threads: usize,
    /// The case's metrics at the end (JSON writes a non-finite one as `null`, read back as NaN).
    #[serde(deserialize_with = "metrics_with_nan")]
    pub metrics: BTreeMap<String, f64>,
    /// Checkpoints written by this process.
    pub checkpoints_written: usize,
    /// Wall seconds spent writing them.
    pub checkpoint_seconds: f64,
    /// Size of the last one in bytes.
    pub checkpoint_bytes: u64,
    /// The last checkpoint written.
    pub last_checkpoint: Option<String>,
    /// The checkpoint this run continued from.
    pub restarted_from: Option<String>,
    /// The resolved case (defaults filled in).
    pub resolved_case: Case,
}

fn metrics_with_nan<'de, De: serde::Deserializer<'de>>(
    d: De,
) -> Result<BTreeMap<String, f64>, De::Error> {
    let m: BTreeMap<String, Option<f64>> = Deserialize::deserialize(d)?;
    Ok(m.into_iter()
        .map(|(k, v)| (k, v.unwrap_or(f64::NAN)))
        .collect())
}

/// Live state passed to the progress callback after every step.
pub struct Progress<'a> {
    /// Simulated time.
    pub t: f64,
    /// End time.
    pub t_end: f64,
    /// Steps so far.
    pub step: usize,
    /// Last time step.
    pub dt: f64,
    /// Wall seconds so far.
    pub wall: f64,
    /// Metric names and values (when computed this step).
    pub metrics: &'a [(String, f64)],
}

/// Options of [`run`].
pub struct RunOptions {
    /// Output folder (created).
    pub out: PathBuf,
    /// Write VTK frames.
    pub frames: bool,
    /// Continue from this checkpoint, written by a run of the same case whose outputs are in
    /// `out` (series.csv is continued from the checkpoint's row, frames from its number).
    pub restart: Option<PathBuf>,
    /// When raised (by a signal handler), the run finishes its step, writes a checkpoint and
    /// returns [`Error::Interrupted`].
    pub stop: Option<Arc<AtomicBool>>,
    /// Also write the final particle state as `final_particles.csv` (position, pressure,
    /// speed, density), for maps and post-processing without a VTK reader.
    pub final_state: bool,
}

impl RunOptions {
    /// Outputs into `out`, with frames, from the start, no stop flag.
    pub fn new(out: PathBuf) -> Self {
        Self {
            out,
            frames: true,
            restart: None,
            stop: None,
            final_state: false,
        }
    }
}

/// Where checkpoints of a run with outputs in `out` go.
pub fn checkpoint_dir(out: &Path) -> PathBuf {
    out.join("checkpoints")
}

/// Metrics of a case, evaluated on the current state.
trait Observer<const D: usize> {
    fn metrics(&self, sim: &Simulation<D>) -> Vec<(String, f64)>;
    /// Called after every step (histories that metrics at output rows would miss).
    fn after_step(&self, _sim: &Simulation<D>) {}
    /// Metrics over the whole run, added to the summary.
    fn final_metrics(&self, _sim: &Simulation<D>) -> Vec<(String, f64)> {
        Vec::new()
    }
    /// Writes the histories kept between steps (checkpoint section `OBS `).
    fn save(&self, _w: &mut SectionWriter) {}
    /// Restores what [`Observer::save`] wrote.
    fn load(&self, _r: &mut SectionReader) -> Result<(), String> {
        Ok(())
    }
}

/// Checkpoint section of the observer's histories.
const OBSERVER_TAG: [u8; 4] = *b"OBS ";

/// Runs a case to its end time.
pub fn run(
    case: &Case,
    case_file: &str,
    opts: &RunOptions,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Summary, Error> {
    if case.case == CaseKind::PerturbedLattice {
        if opts.restart.is_some() {
            return Err(Error::NoRestart {
                file: case_file.to_string(),
            });
        }
        return match case.dimension {
            2 => run_lattice::<2>(case, case_file, opts),
            _ => run_lattice::<3>(case, case_file, opts),
        };
    }
    match case.dimension {
        2 => {
            let (sim, obs) = setup_2d(case, case_file)?;
            run_dim(case, case_file, opts, sim, obs.as_ref(), progress)
        }
        _ => {
            let (sim, obs) = setup_3d(case, case_file)?;
            run_dim(case, case_file, opts, sim, obs.as_ref(), progress)
        }
    }
}

/// The particle count and a ready simulation of a case, for benchmarks (dimension-specific
/// callers pick the matching function).
pub fn build_2d(case: &Case, case_file: &str) -> Result<Simulation<2>, Error> {
    Ok(setup_2d(case, case_file)?.0)
}

/// See [`build_2d`].
pub fn build_3d(case: &Case, case_file: &str) -> Result<Simulation<3>, Error> {
    Ok(setup_3d(case, case_file)?.0)
}

fn domain_of<const D: usize>(case: &Case) -> Domain<D> {
    let mut d = Domain {
        lo: Vector::ZERO,
        hi: Vector::ZERO,
        periodic: [false; D],
    };
    for a in 0..D {
        d.lo.0[a] = case.domain.lo[a];
        d.hi.0[a] = case.domain.hi[a];
        d.periodic[a] = case.domain.periodic[a];
    }
    d
}

fn params_of<const D: usize>(case: &Case) -> FlowParams<D> {
    let mut g = Vector::ZERO;
    if let Some(gv) = &case.gravity {
        g.0.copy_from_slice(gv);
    }
    FlowParams {
        eos: Tait::new(case.fluid.rho0, case.c0(), case.fluid.gamma),
        nu: case.nu(),
        gravity: g,
        h: case.h_over_dx * case.dx,
        h_over_dx: case.h_over_dx,
        shifting: case.shifting_params(),
        cfl: case.cfl,
        scheme: case.scheme(),
        density_band: (case.guard.density_band[0], case.guard.density_band[1]),
        skin: 0.1,
        acs_walls: case.acs.walls,
    }
}

fn base<const D: usize>(
    case: &Case,
    file: &str,
) -> Result<(Domain<D>, Vec<Vector<D>>, f64, FlowParams<D>), Error> {
    let domain = domain_of::<D>(case);
    let (pos, vol) = lattice(&domain, case.dx).map_err(|source| Error::Lattice {
        file: file.to_string(),
        source,
    })?;
    Ok((domain, pos, vol, params_of(case)))
}

fn uniform<const D: usize>(
    case: &Case,
    file: &str,
) -> Result<(Simulation<D>, Box<dyn Observer<D>>), Error> {
    let (domain, pos, vol, params) = base::<D>(case, file)?;
    let mut v = Vector::ZERO;
    v.0.copy_from_slice(case.initial.velocity.as_deref().unwrap_or(&[0.0; D]));
    let u = Uniform {
        velocity: v,
        pressure: case.initial.pressure,
    };
    let (rho, vel) = u.initial(&params.eos, pos.len());
    let parts = Particles::new(pos, vec![vol; rho.len()], &rho, &vel);
    Ok((
        Simulation::new(domain, parts, params),
        Box::new(UniformObserver {
            state: u,
            rho: rho[0],
        }),
    ))
}

fn setup_2d(case: &Case, file: &str) -> Result<(Simulation<2>, Box<dyn Observer<2>>), Error> {
    match case.case {
        CaseKind::Tank => tank::<2>(case, file),
        CaseKind::TaylorGreen => {
            let (domain, pos, vol, params) = base::<2>(case, file)?;
            let tg = TaylorGreen {
                l: case.l_ref(),
                u: case.fluid.u_ref,
                rho0: case.fluid.rho0,
                c0: case.c0(),
                nu: case.nu(),
            };
            let (rho, vel) = initial_fields(&pos, &params.eos, |x| {
                let (v, p) = tg.solution(x - domain.lo, 0.0);
                (v, p)
            });
            let parts = Particles::new(pos, vec![vol; rho.len()], &rho, &vel);
            let sim = Simulation::new(domain, parts, params);
            let ke0 = sim.diagnostics().kinetic_energy;
            Ok((sim, Box::new(TgvObserver { tg, ke0 })))
        }
        _ => uniform::<2>(case, file),
    }
}

fn setup_3d(case: &Case, file: &str) -> Result<(Simulation<3>, Box<dyn Observer<3>>), Error> {
    match case.case {
        CaseKind::Tank => tank::<3>(case, file),
        CaseKind::Beltrami => {
            let (domain, pos, vol, params) = base::<3>(case, file)?;
            let b = Beltrami {
                l: case.l_ref(),
                u: case.fluid.u_ref,
                rho0: case.fluid.rho0,
                nu: case.nu(),
            };
            let (rho, vel) = initial_fields(&pos, &params.eos, |x| b.solution(x - domain.lo, 0.0));
            let parts = Particles::new(pos, vec![vol; rho.len()], &rho, &vel);
            let sim = Simulation::new(domain, parts, params);
            let ke0 = sim.diagnostics().kinetic_energy;
            Ok((sim, Box::new(BeltramiObserver { b, ke0 })))
        }
        _ => uniform::<3>(case, file),
    }
}

/// Lattice of the domain box minus the solids, with its walls.
fn fluid_in_walls<const D: usize>(
    case: &Case,
    file: &str,
) -> Result<(Domain<D>, Vec<Vector<D>>, f64, FlowParams<D>, Walls<D>), Error> {
    let (domain, pos, vol, params) = base::<D>(case, file)?;
    let (walls, fluid) = build_walls::<D>(case, file)?;
    let pos = pos.into_iter().filter(|x| fluid(x)).collect();
    Ok((domain, pos, vol, params, walls))
}

/// The hydrostatic state of a case with gravity along some non-periodic axis: gravity without
/// its periodic components, anchored at the top of the fluid `pos` (half a spacing above the
/// highest particle against gravity) with the pressure `initial.pressure`. `None` without such
/// gravity.
fn hydrostatic_of<const D: usize>(
    case: &Case,
    domain: &Domain<D>,
    params: &FlowParams<D>,
    pos: &[Vector<D>],
) -> Option<Hydrostatic<D>> {
    let mut g = params.gravity;
    for a in 0..D {
        if domain.periodic[a] {
            g.0[a] = 0.0;
        }
    }
    if g.norm2() == 0.0 || pos.is_empty() {
        return None;
    }
    let up = g * (-1.0 / g.norm());
    let top = pos
        .iter()
        .map(|x| x.dot(&up))
        .fold(f64::NEG_INFINITY, f64::max)
        + 0.5 * case.dx;
    Some(Hydrostatic::new(
        params.eos,
        g,
        up * top,
        case.initial.pressure,
    ))
}

/// A tank: fluid at `initial.velocity` (default rest) inside walls, at the uniform pressure
/// `initial.pressure` or, with gravity (`initial.hydrostatic`), in hydrostatic balance with
/// `initial.pressure` at the top of the fluid.
fn tank<const D: usize>(
    case: &Case,
    file: &str,
) -> Result<(Simulation<D>, Box<dyn Observer<D>>), Error> {
    let (domain, pos, vol, params, walls) = fluid_in_walls::<D>(case, file)?;
    let mut v = Vector::ZERO;
    if let Some(iv) = &case.initial.velocity {
        v.0.copy_from_slice(iv);
    }
    let rho0 = params.eos.density(case.initial.pressure);
    let n = pos.len();
    let reference = hydrostatic_of(case, &domain, &params, &pos);
    let parts = Particles::new(pos, vec![vol; n], &vec![rho0; n], &vec![v; n]);
    let mut sim = Simulation::new(domain, parts, params).with_walls(walls);
    let mut relax = Vec::new();
    if case.initial.relax {
        let sp = crate::shifting::Params {
            threshold: case.initial.relax_to,
            max_shift: None,
            max_newton: case.initial.relax_iterations,
            min_decrease: 0.0,
            ..Default::default()
        };
        let info = sim.shift(&sp, false)?;
        relax = vec![
            ("relax_linf_gradc_before".to_string(), info.linf_before),
            ("relax_linf_gradc_after".to_string(), info.linf_after),
            (
                "relax_iterations".to_string(),
                info.newton_iterations as f64,
            ),
        ];
    }
    if let Some(h) = reference {
        // A reference exists only with gravity, where the hydrostatic start is the default.
        if case.initial.hydrostatic.unwrap_or(true) {
            // At the relaxed positions: the state the first step starts from is in balance.
            let p = &mut sim.particles;
            for i in 0..p.len() {
                let rho = h.density(p.pos[i]);
                p.mass[i] = p.vol[i] * rho;
                p.mom[i] = v * p.mass[i];
            }
        }
        if case.scheme.gravity == GravityForm::WellBalanced {
            sim = sim.with_hydrostatic(h);
        }
    }
    let d = sim.diagnostics();
    let drag = match &case.drag {
        None => None,
        Some(spec) => {
            let group = sim
                .walls
                .groups
                .iter()
                .position(|g| g.name == spec.group)
                .expect("validated: the drag group exists");
            let reference = match &spec.reference {
                None => None,
                Some(r) => {
                    let base = Path::new(file).parent().unwrap_or(Path::new("."));
                    Some(read_table(&base.join(r), 3)?)
                }
            };
            let u = case.fluid.u_ref;
            Some(Drag {
                group,
                axis: spec.axis,
                scale: 1.0 / (0.5 * case.fluid.rho0 * u * u * case.l_ref().powi(D as i32 - 1)),
                reference,
                rms_from: spec.rms_from * case.l_ref() / u,
                history: std::cell::RefCell::new(Vec::new()),
            })
        }
    };
    Ok((
        sim,
        Box::new(TankObserver {
            mass0: d.mass,
            volume0: d.volume,
            gravity: reference.map(|h| h.g.0.to_vec()),
            drag,
            relax,
        }),
    ))
}

fn initial_fields<const D: usize>(
    pos: &[Vector<D>],
    eos: &Tait,
    f: impl Fn(Vector<D>) -> (Vector<D>, f64),
) -> (Vec<f64>, Vec<Vector<D>>) {
    pos.iter()
        .map(|x| {
            let (v, p) = f(*x);
            (eos.density(p), v)
        })
        .unzip()
}

/// Run-loop state a restart needs besides the simulation's (checkpoint section `RUN `).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunState {
    /// CFL step at the start of the run, the reference of `guard.min_dt_fraction`.
    pub dt0: f64,
    /// Simulated time of the next VTK frame.
    pub next_frame: f64,
    /// Ordered pair interactions so far (summary).
    pub pairs: f64,
    /// Wall seconds of the time loop in earlier processes of this run.
    pub wall: f64,
    /// Bytes of series.csv written when the checkpoint was taken.
    pub series_bytes: u64,
    /// Frames so far (time, file relative to the output folder); their count numbers the next.
    pub frames: Vec<(f64, String)>,
}

impl Checkpointable for RunState {
    const TAG: [u8; 4] = *b"RUN ";

    fn save(&self, s: &mut SectionWriter) {
        s.f64(self.dt0);
        s.f64(self.next_frame);
        s.f64(self.pairs);
        s.f64(self.wall);
        s.u64(self.series_bytes);
        s.u64(self.frames.len() as u64);
        for (t, f) in &self.frames {
            s.f64(*t);
            s.str(f);
        }
    }

    fn load(&mut self, r: &mut SectionReader) -> Result<(), String> {
        let mut st = RunState {
            dt0: r.f64()?,
            next_frame: r.f64()?,
            pairs: r.f64()?,
            wall: r.f64()?,
            series_bytes: r.u64()?,
            frames: Vec::new(),
        };
        if !(st.dt0.is_finite() && st.dt0 > 0.0) {
            return Err(format!(
                "starting time step {} is not finite and > 0",
                st.dt0
            ));
        }
        let n = r.u64()?;
        for _ in 0..n {
            // Each entry takes at least 16 bytes, so a corrupt count ends in an error from
            // the reader long before memory runs out.
            st.frames.push((r.f64()?, r.str()?));
        }
        *self = st;
        Ok(())
    }
}

/// The output files of a flow run.
struct Outputs {
    dir: PathBuf,
    frames: bool,
    pvd: PvdWriter,
    series: SeriesWriter,
    series_path: PathBuf,
    shifting: bool,
}

impl Outputs {
    /// Writes a VTK frame of the current state; returns its path (`None` without frames).
    fn frame<const D: usize>(&mut self, sim: &Simulation<D>) -> Result<Option<PathBuf>, Error> {
        if !self.frames {
            return Ok(None);
        }
        let name = format!("frame_{:05}.vtu", self.pvd.frames().len());
        let frames_dir = self.dir.join("frames");
        std::fs::create_dir_all(&frames_dir).map_err(io_err(&frames_dir))?;
        let path = frames_dir.join(&name);
        let (rho, vel, p) = sim.primitives();
        let id: Vec<f64> = sim.particles.id.iter().map(|&i| i as f64).collect();
        write_vtu(
            &path,
            &sim.particles.pos,
            &[
                ("pressure", &p),
                ("density", &rho),
                ("volume", &sim.particles.vol),
                ("id", &id),
            ],
            &[("velocity", &vel)],
        )
        .map_err(io_err(&path))?;
        self.pvd
            .add(sim.t, &format!("frames/{name}"))
            .map_err(io_err(&self.dir.join("particles.pvd")))?;
        Ok(Some(path))
    }

    /// Appends a series.csv row.
    fn row<const D: usize>(
        &mut self,
        sim: &Simulation<D>,
        dt: f64,
        m: &[(String, f64)],
    ) -> Result<(), Error> {
        let d = sim.diagnostics();
        let mut row = vec![sim.t, dt, d.mass, d.volume, d.kinetic_energy, d.max_speed];
        row.extend(m.iter().map(|(_, v)| *v));
        if self.shifting {
            let i = sim.last_shift.clone().unwrap_or_default();
            row.extend([
                i.linf_before,
                i.linf_after,
                i.flagged as f64,
                i.newton_iterations as f64,
                i.bicgstab_iterations as f64,
                i.last_residual,
                i.clamped as f64,
                (i.unconverged_solves + i.failed_solves) as f64,
                i.seconds.iter().sum::<f64>(),
            ]);
        }
        self.series.row(&row).map_err(io_err(&self.series_path))
    }
}

/// Checkpoints written by one process, for the summary.
#[derive(Default)]
struct CheckpointLog {
    written: usize,
    seconds: f64,
    bytes: u64,
    last: Option<PathBuf>,
}

/// Writes a checkpoint of `sim` and the loop state after `sim.step` steps and prunes to the
/// newest `keep`.
fn write_checkpoint<const D: usize>(
    case: &Case,
    out: &Path,
    sim: &Simulation<D>,
    obs: &dyn Observer<D>,
    st: &RunState,
    log: &mut CheckpointLog,
) -> Result<PathBuf, Error> {
    let t0 = Instant::now();
    let dir = checkpoint_dir(out);
    std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
    let mut w = checkpoint::Writer::new(D, case.fingerprint());
    sim.save_checkpoint(&mut w);
    w.section(OBSERVER_TAG, |s| obs.save(s));
    w.add(st);
    let path = checkpoint::path_for(&dir, sim.step);
    log.bytes = w.write(&path)?;
    checkpoint::prune(&dir, case.checkpoint.keep).map_err(io_err(&dir))?;
    log.written += 1;
    log.seconds += t0.elapsed().as_secs_f64();
    log.last = Some(path.clone());
    Ok(path)
}

/// The first multiple of `interval` after `t` (infinite without an interval).
fn next_multiple(t: f64, interval: f64) -> f64 {
    if interval > 0.0 {
        interval * ((t / interval * (1.0 + 1e-12)).floor() + 1.0)
    } else {
        f64::INFINITY
    }
}

fn run_dim<const D: usize>(
    case: &Case,
    case_file: &str,
    opts: &RunOptions,
    mut sim: Simulation<D>,
    obs: &dyn Observer<D>,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Summary, Error> {
    let out = &opts.out;
    std::fs::create_dir_all(out).map_err(io_err(out))?;
    let m0 = obs.metrics(&sim);
    let mut columns: Vec<String> = ["t", "dt", "mass", "volume", "kinetic_energy", "max_speed"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    columns.extend(m0.iter().map(|(k, _)| k.clone()));
    let shifting = sim.params.shifting.is_some();
    if shifting {
        columns.extend(SHIFT_COLUMNS.iter().map(|s| s.to_string()));
    }
    let series_path = out.join("series.csv");
    let pvd_path = out.join("particles.pvd");
    let (mut st, mut outs, mut metrics) = match &opts.restart {
        Some(path) => {
            let c = Checkpoint::read(path)?;
            let mut known = Simulation::<D>::CHECKPOINT_SECTIONS.to_vec();
            known.push(RunState::TAG);
            known.push(OBSERVER_TAG);
            c.expect(D, case.fingerprint(), &known)?;
            sim.load_checkpoint(&c)?;
            c.read_section(OBSERVER_TAG, |r| obs.load(r))?;
            let mut st = RunState::default();
            c.load(&mut st)?;
            let series = SeriesWriter::resume(&series_path, &columns, st.series_bytes)
                .map_err(io_err(&series_path))?;
            let outs = Outputs {
                dir: out.clone(),
                frames: opts.frames,
                pvd: PvdWriter::resume(pvd_path, st.frames.clone()),
                series,
                series_path,
                shifting,
            };
            let m = obs.metrics(&sim);
            (st, outs, m)
        }
        None => {
            let series =
                SeriesWriter::create(&series_path, &columns).map_err(io_err(&series_path))?;
            let mut outs = Outputs {
                dir: out.clone(),
                frames: opts.frames,
                pvd: PvdWriter::new(pvd_path),
                series,
                series_path,
                shifting,
            };
            outs.row(&sim, 0.0, &m0)?;
            outs.frame(&sim)?;
            let st = RunState {
                dt0: sim.time_step(),
                next_frame: next_multiple(0.0, case.output_interval),
                ..Default::default()
            };
            (st, outs, m0)
        }
    };
    let start = Instant::now();
    let wall0 = st.wall;
    let snapshot = |st: &mut RunState, outs: &Outputs| {
        st.series_bytes = outs.series.bytes();
        st.frames = outs.pvd.frames().to_vec();
        st.wall = wall0 + start.elapsed().as_secs_f64();
    };
    let mut log = CheckpointLog::default();
    let ck = &case.checkpoint;
    let mut next_checkpoint = next_multiple(sim.t, ck.interval);
    let mut last_wall_checkpoint = Instant::now();
    let t_end = case.t_end;
    let min_dt = case.guard.min_dt_fraction * st.dt0;
    let first_step = sim.step;
    while sim.t < t_end * (1.0 - 1e-12) {
        let dt_cfl = sim.time_step();
        let mut failure = None;
        if dt_cfl < min_dt || dt_cfl.is_nan() {
            let i = sim.fastest_particle().unwrap_or(0);
            failure = Some(solver::Error::Unstable {
                t: sim.t,
                step: sim.step + 1,
                id: sim.particles.id.get(i).copied().unwrap_or(0),
                pos: sim
                    .particles
                    .pos
                    .get(i)
                    .map(|x| x.0.to_vec())
                    .unwrap_or_default(),
                what: format!(
                    "time step {dt_cfl:.3e} fell below guard.min_dt_fraction = {} of its \
                     starting value {:.3e}; this is the fastest particle",
                    case.guard.min_dt_fraction, st.dt0
                ),
            });
        } else {
            let mut dt = dt_cfl.min(t_end - sim.t);
            if st.next_frame < t_end && sim.t + dt > st.next_frame {
                dt = (st.next_frame - sim.t).max(1e-12 * dt);
            }
            match sim.advance(dt) {
                Ok(()) => {
                    st.pairs += 3.0 * sim.pairs_last_stage as f64;
                    obs.after_step(&sim);
                    let last = sim.t >= t_end * (1.0 - 1e-12);
                    let due = sim.step % case.series_every == 0 || last;
                    if due {
                        metrics = obs.metrics(&sim);
                        outs.row(&sim, dt, &metrics)?;
                    }
                    if sim.t >= st.next_frame * (1.0 - 1e-12) && !last {
                        outs.frame(&sim)?;
                        st.next_frame += case.output_interval;
                    }
                    progress(&Progress {
                        t: sim.t,
                        t_end,
                        step: sim.step,
                        dt,
                        wall: wall0 + start.elapsed().as_secs_f64(),
                        metrics: if due { &metrics } else { &[] },
                    });
                    let stop = opts.stop.as_ref().is_some_and(|f| f.load(Ordering::SeqCst));
                    let wall_due = ck
                        .wall_interval
                        .is_some_and(|w| last_wall_checkpoint.elapsed().as_secs_f64() >= w);
                    if stop || (!last && (sim.t >= next_checkpoint * (1.0 - 1e-12) || wall_due)) {
                        snapshot(&mut st, &outs);
                        let path = write_checkpoint(case, out, &sim, obs, &st, &mut log)?;
                        next_checkpoint = next_multiple(sim.t, ck.interval);
                        last_wall_checkpoint = Instant::now();
                        if stop {
                            return Err(Error::Interrupted {
                                t: sim.t,
                                step: sim.step,
                                checkpoint: path.display().to_string(),
                            });
                        }
                    }
                }
                Err(e @ solver::Error::Unstable { .. }) => failure = Some(e),
                Err(e) => {
                    // Not a guard stop: the state may be part-way through the shifting, so it
                    // is kept for inspection only, not as a checkpoint.
                    outs.frame(&sim)?;
                    return Err(e.into());
                }
            }
        }
        if let Some(source) = failure {
            // `advance` restored the state before the failed step: the last good one.
            let frame = outs.frame(&sim)?;
            snapshot(&mut st, &outs);
            let path = write_checkpoint(case, out, &sim, obs, &st, &mut log)?;
            return Err(Error::Guard {
                source: Box::new(source),
                t: sim.t,
                step: sim.step,
                checkpoint: path.display().to_string(),
                frame: frame
                    .map(|f| format!(", frame {}", f.display()))
                    .unwrap_or_default(),
            });
        }
    }
    // A restart from a checkpoint already at t_end has written nothing new: its end frame
    // and checkpoint exist.
    let stepped = sim.step > first_step || opts.restart.is_none();
    if stepped {
        outs.frame(&sim)?;
    }
    if ck.enabled() && stepped {
        // The end state, so that a run can be extended (restart with a larger t_end).
        snapshot(&mut st, &outs);
        write_checkpoint(case, out, &sim, obs, &st, &mut log)?;
    }
    metrics.extend(obs.final_metrics(&sim));
    if opts.final_state {
        write_final_state(&out.join("final_particles.csv"), &sim)?;
    }
    metrics.push(("linf_gradc".into(), sim.linf_gradc()?));
    if shifting {
        metrics.push(("newton_iterations".into(), sim.newton_iterations as f64));
        metrics.push(("shifting_seconds".into(), sim.shifting_seconds));
    }
    let summary = Summary {
        case: case.case,
        case_file: case_file.to_string(),
        dimension: D,
        particles: sim.particles.len(),
        steps: sim.step,
        t_end: sim.t,
        wall_seconds: wall0 + start.elapsed().as_secs_f64(),
        pair_interactions: st.pairs,
        threads: rayon::current_num_threads(),
        metrics: metrics.into_iter().collect(),
        checkpoints_written: log.written,
        checkpoint_seconds: log.seconds,
        checkpoint_bytes: log.bytes,
        last_checkpoint: log.last.map(|p| p.display().to_string()),
        restarted_from: opts.restart.as_ref().map(|p| p.display().to_string()),
        resolved_case: case.clone(),
    };
    let sp = out.join("summary.json");
    let text = serde_json::to_string_pretty(&summary).expect("summary serialises");
    std::fs::write(&sp, text + "\n").map_err(io_err(&sp))?;
    Ok(summary)
}

/// The perturbed-lattice case: a periodic lattice perturbed by ±`lattice.perturbation`·Δ per
/// component (xorshift64 with `lattice.seed`), recovered by L-NIIPS alone for
/// `shifting.max_newton` iterations. `series.csv` holds L∞(∇C) per iteration; the summary holds
/// the start and end values, the iterations to reach 0.004 and 0.001, and the cost split.
fn run_lattice<const D: usize>(
    case: &Case,
    case_file: &str,
    opts: &RunOptions,
) -> Result<Summary, Error> {
    let out = &opts.out;
    std::fs::create_dir_all(out).map_err(io_err(out))?;
    let (domain, pos, vol, params, walls) = fluid_in_walls::<D>(case, case_file)?;
    let mut state = case.lattice.seed.max(1);
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let amp = case.lattice.perturbation * case.dx;
    let pos: Vec<Vector<D>> = pos
        .into_iter()
        .map(|mut x| {
            for a in 0..D {
                x.0[a] += (2.0 * uniform() - 1.0) * amp;
            }
            domain.wrap(x)
        })
        .collect();
    let n = pos.len();
    let rho = vec![case.fluid.rho0; n];
    let vel = vec![Vector::ZERO; n];
    let parts = Particles::new(pos, vec![vol; n], &rho, &vel);
    let sp = params
        .shifting
        .expect("validated: perturbed_lattice needs lniips");
    let mut sim = Simulation::new(domain, parts, params).with_walls(walls);
    let start = Instant::now();
    let info = sim.shift(&sp, false)?;
    let wall = start.elapsed().as_secs_f64();
    let (worst, at) = sim.worst_gradc()?;
    // Distance of the worst particle to the nearest face of the box, in Δ (walls or not).
    let mut to_face = f64::INFINITY;
    for a in 0..D {
        to_face = to_face
            .min(at.0[a] - domain.lo.0[a])
            .min(domain.hi.0[a] - at.0[a]);
    }
    let series_path = out.join("series.csv");
    let mut series = SeriesWriter::create(
        &series_path,
        &["iteration".to_string(), "linf_gradc".to_string()],
    )
    .map_err(io_err(&series_path))?;
    for (k, l) in info.history.iter().enumerate() {
        series.row(&[k as f64, *l]).map_err(io_err(&series_path))?;
    }
    if opts.frames {
        let frames = out.join("frames");
        std::fs::create_dir_all(&frames).map_err(io_err(&frames))?;
        let path = frames.join("frame_00000.vtu");
        write_vtu(
            &path,
            &sim.particles.pos,
            &[("volume", &sim.particles.vol)],
            &[],
        )
        .map_err(io_err(&path))?;
    }
    let first_below = |thr: f64| {
        info.history
            .iter()
            .position(|&l| l < thr)
            .map(|k| k as f64)
            .unwrap_or(-1.0)
    };
    let its = info.newton_iterations.max(1) as f64;
    let [sg, sa, ss] = info.seconds;
    let mut metrics: BTreeMap<String, f64> = BTreeMap::new();
    for (k, v) in [
        ("linf_gradc_initial", info.linf_before),
        ("linf_gradc", info.linf_after),
        ("linf_gradc_worst_check", worst),
        ("worst_distance_to_box_face_dx", to_face / case.dx),
        ("iterations_to_0.004", first_below(0.004)),
        ("iterations_to_0.001", first_below(0.001)),
        ("newton_iterations", info.newton_iterations as f64),
        (
            "bicgstab_iterations_per_solve",
            info.bicgstab_iterations as f64 / its,
        ),
        ("unconverged_solves", info.unconverged_solves as f64),
        ("failed_solves", info.failed_solves as f64),
        ("flagged", info.flagged as f64),
        ("matrix_blocks", info.matrix_blocks as f64),
        ("matrix_bytes", info.matrix_bytes as f64),
        ("seconds_per_iteration_gradc", sg / its),
        ("seconds_per_iteration_assembly", sa / its),
        ("seconds_per_iteration_bicgstab", ss / its),
        // Matrix bytes streamed per product over the solve time: a lower bound on the
        // achieved bandwidth of the matrix–vector product (vector traffic not counted).
        (
            "matvec_bandwidth_gb_per_s",
            info.matrix_bytes as f64 * info.matvecs as f64 / ss.max(1e-12) / 1e9,
        ),
    ] {
        metrics.insert(k.to_string(), v);
    }
    let summary = Summary {
        case: case.case,
        case_file: case_file.to_string(),
        dimension: D,
        particles: n,
        steps: info.newton_iterations,
        t_end: 0.0,
        wall_seconds: wall,
        pair_interactions: 0.0,
        threads: rayon::current_num_threads(),
        metrics,
        checkpoints_written: 0,
        checkpoint_seconds: 0.0,
        checkpoint_bytes: 0,
        last_checkpoint: None,
        restarted_from: None,
        resolved_case: case.clone(),
    };
    let sp = out.join("summary.json");
    let text = serde_json::to_string_pretty(&summary).expect("summary serialises");
    std::fs::write(&sp, text + "\n").map_err(io_err(&sp))?;
    Ok(summary)
}

/// Per-step shifting diagnostics in `series.csv` (the last step's L-NIIPS call).
const SHIFT_COLUMNS: [&str; 9] = [
    "linf_gradc_before",
    "linf_gradc_after",
    "flagged",
    "newton_iterations",
    "bicgstab_iterations",
    "bicgstab_residual",
    "clamped",
    "solver_failures",
    "shifting_step_seconds",
];

/// Taylor–Green metrics (paper §7.1): L2 norms of u and p normalised by the analytic maxima,
/// the mid-point pressure error Eq. (24) with p(L/2, L/2) from a quadratic MLS fit of the
/// particle pressures, the volume error Eq. (25), and the kinetic energy against its decay.
struct TgvObserver {
    tg: TaylorGreen,
    ke0: f64,
}

impl Observer<2> for TgvObserver {
    fn metrics(&self, sim: &Simulation<2>) -> Vec<(String, f64)> {
        let (_, vel, p) = sim.primitives();
        let lo = sim.domain.lo;
        let (mut eu, mut ep, mut em) = (0.0, 0.0, 0.0);
        for (i, x) in sim.particles.pos.iter().enumerate() {
            let (va, pa) = self.tg.solution(*x - lo, sim.t);
            eu += (vel[i].0[0] - va.0[0]).powi(2);
            ep += (p[i] - pa).powi(2);
            em += p[i] - pa;
        }
        let n = vel.len() as f64;
        let l2_u = (eu / n).sqrt() / self.tg.u_max(sim.t);
        let l2_p = (ep / n).sqrt() / self.tg.p_max(sim.t);
        // The mean pressure error, mostly the volume drift seen through the stiff EOS.
        let p_mean_error = em / n / self.tg.p_max(sim.t);
        let mid = Vector([0.5 * self.tg.l, 0.5 * self.tg.l]);
        let k = WendlandC6::<2>::new(sim.params.h);
        let p_mid =
            mls_quadratic(&sim.domain, &k, &sim.particles.pos, &p, lo + mid).unwrap_or(f64::NAN);
        let p_an = self.tg.solution(mid, sim.t).1;
        let d = sim.diagnostics();
        vec![
            ("l2_u".into(), l2_u),
            ("l2_p".into(), l2_p),
            ("p_mean_error".into(), p_mean_error),
            ("p_mid".into(), p_mid),
            (
                "p_mid_error_pct".into(),
                ((p_mid - p_an) / p_an).abs() * 100.0,
            ),
            (
                "volume_error_pct".into(),
                (d.volume / sim.domain.measure() - 1.0).abs() * 100.0,
            ),
            ("kinetic_energy_ratio".into(), d.kinetic_energy / self.ke0),
            (
                "kinetic_energy_ratio_exact".into(),
                self.tg.energy_ratio(sim.t),
            ),
        ]
    }
}

/// ABC-flow metrics: L2 of the x-velocity and of the pressure (normalised by `U F` and the
/// largest analytic |p|, `1.5 ρ0 A² F²`), volume error, kinetic energy against its decay.
struct BeltramiObserver {
    b: Beltrami,
    ke0: f64,
}

impl Observer<3> for BeltramiObserver {
    fn metrics(&self, sim: &Simulation<3>) -> Vec<(String, f64)> {
        let (_, vel, p) = sim.primitives();
        let lo = sim.domain.lo;
        let (mut eu, mut ep) = (0.0, 0.0);
        for (i, x) in sim.particles.pos.iter().enumerate() {
            let (va, pa) = self.b.solution(*x - lo, sim.t);
            eu += (vel[i].0[0] - va.0[0]).powi(2);
            ep += (p[i] - pa).powi(2);
        }
        let n = vel.len() as f64;
        let f = self.b.decay(sim.t);
        let p_max = 1.5 * self.b.rho0 * 0.5 * self.b.u * self.b.u * f * f;
        let d = sim.diagnostics();
        vec![
            ("l2_u".into(), (eu / n).sqrt() / self.b.u_max(sim.t)),
            ("l2_p".into(), (ep / n).sqrt() / p_max),
            (
                "volume_error_pct".into(),
                (d.volume / sim.domain.measure() - 1.0).abs() * 100.0,
            ),
            ("kinetic_energy_ratio".into(), d.kinetic_energy / self.ke0),
            (
                "kinetic_energy_ratio_exact".into(),
                self.b.energy_ratio(sim.t),
            ),
        ]
    }
}

/// Free-stream metrics: largest deviation of velocity and density from the uniform state.
struct UniformObserver<const D: usize> {
    state: Uniform<D>,
    rho: f64,
}

impl<const D: usize> Observer<D> for UniformObserver<D> {
    fn metrics(&self, sim: &Simulation<D>) -> Vec<(String, f64)> {
        let (rho, vel, _) = sim.primitives();
        let dv = vel
            .iter()
            .map(|v| (*v - self.state.velocity).norm())
            .fold(0.0, f64::max);
        let dr = rho.iter().map(|r| (r - self.rho).abs()).fold(0.0, f64::max);
        let d = sim.diagnostics();
        vec![
            ("max_velocity_deviation".into(), dv),
            ("max_density_deviation".into(), dr),
            (
                "volume_error_pct".into(),
                (d.volume / sim.domain.measure() - 1.0).abs() * 100.0,
            ),
        ]
    }
}

/// Drag of one wall group against a reference history: `C = −F_axis/(½ ρ0 U² L^{D−1})`, positive
/// when the fluid resists a body moving in `+axis` (the sign of the SPHERIC tables).
struct Drag {
    group: usize,
    axis: usize,
    /// `1/(½ ρ0 U² L^{D−1})`.
    scale: f64,
    /// Rows `t, C_p, C_v`.
    reference: Option<Vec<Vec<f64>>>,
    rms_from: f64,
    /// `(t, C_p, C_v)` after every step.
    history: std::cell::RefCell<Vec<(f64, f64, f64)>>,
}

impl Drag {
    /// Reference total coefficient at `t` (linear interpolation), inside the table's range.
    fn reference_at(&self, t: f64) -> Option<f64> {
        let r = self.reference.as_ref()?;
        if t < r[0][0] || t > r[r.len() - 1][0] {
            return None;
        }
        let k = r.partition_point(|row| row[0] <= t).clamp(1, r.len() - 1);
        let (a, b) = (&r[k - 1], &r[k]);
        let s = (t - a[0]) / (b[0] - a[0]);
        Some((a[1] + a[2]) * (1.0 - s) + (b[1] + b[2]) * s)
    }
}

/// Metrics of a wall-bounded case: mass error (Eq. 26) and volume error (Eq. 25) in %, signed,
/// the force on every wall group, and the drag coefficient of `[drag]` with its RMS difference
/// from the reference over `t ≥ drag.rms_from`.
struct TankObserver {
    mass0: f64,
    volume0: f64,
    /// Gravity along the non-periodic axes (still-water metrics), if any.
    gravity: Option<Vec<f64>>,
    drag: Option<Drag>,
    /// What the relaxation before t = 0 did.
    relax: Vec<(String, f64)>,
}

impl<const D: usize> Observer<D> for TankObserver {
    fn metrics(&self, sim: &Simulation<D>) -> Vec<(String, f64)> {
        let d = sim.diagnostics();
        let mut m = vec![
            ("mass_error_pct".into(), (d.mass / self.mass0 - 1.0) * 100.0),
            (
                "volume_error_pct".into(),
                (d.volume / self.volume0 - 1.0) * 100.0,
            ),
            ("max_speed".into(), d.max_speed),
        ];
        if let Some(g) = &self.gravity {
            let mut gv = Vector::<D>::ZERO;
            gv.0.copy_from_slice(g);
            let (_, _, p) = sim.primitives();
            let w = still_water(
                &sim.domain,
                &sim.particles.pos,
                &p,
                d.mass,
                d.volume,
                gv,
                2.0 * sim.params.h,
            );
            m.push(("bottom_pressure".into(), w.bottom_pressure));
            m.push((
                "bottom_pressure_error_pct".into(),
                w.bottom_pressure_error_pct,
            ));
            m.push(("interior_dpdy_error_pct".into(), w.interior_dpdy_error_pct));
        }
        for (g, f) in sim.walls.groups.iter().zip(&sim.wall_forces) {
            let total = f.pressure + f.viscous;
            for a in 0..D {
                m.push((
                    format!("force_{}_{}", ["x", "y", "z"][a], g.name),
                    total.0[a],
                ));
            }
        }
        if let Some(dr) = &self.drag {
            let f = sim.wall_forces.get(dr.group).copied().unwrap_or_default();
            let (cp, cv) = (
                -f.pressure.0[dr.axis] * dr.scale,
                -f.viscous.0[dr.axis] * dr.scale,
            );
            m.push(("cd_p".into(), cp));
            m.push(("cd_v".into(), cv));
            m.push(("cd".into(), cp + cv));
            m.push((
                "cd_reference".into(),
                dr.reference_at(sim.t).unwrap_or(f64::NAN),
            ));
        }
        m
    }

    fn after_step(&self, sim: &Simulation<D>) {
        if let Some(dr) = &self.drag {
            let f = sim.wall_forces.get(dr.group).copied().unwrap_or_default();
            dr.history.borrow_mut().push((
                sim.t,
                -f.pressure.0[dr.axis] * dr.scale,
                -f.viscous.0[dr.axis] * dr.scale,
            ));
        }
    }

    fn save(&self, w: &mut SectionWriter) {
        let h = self
            .drag
            .as_ref()
            .map(|d| d.history.borrow().clone())
            .unwrap_or_default();
        let flat: Vec<f64> = h.iter().flat_map(|&(t, p, v)| [t, p, v]).collect();
        w.f64s(&flat);
    }

    fn load(&self, r: &mut SectionReader) -> Result<(), String> {
        let flat = r.f64s()?;
        if flat.len() % 3 != 0 {
            return Err(format!(
                "drag history of {} numbers, not triples",
                flat.len()
            ));
        }
        match &self.drag {
            Some(d) => {
                *d.history.borrow_mut() = flat.chunks(3).map(|c| (c[0], c[1], c[2])).collect();
                Ok(())
            }
            None if flat.is_empty() => Ok(()),
            None => Err("a drag history, but this case has no [drag]".into()),
        }
    }

    fn final_metrics(&self, _sim: &Simulation<D>) -> Vec<(String, f64)> {
        let mut out = self.relax.clone();
        let Some(dr) = &self.drag else {
            return out;
        };
        // The step's force is its RK3-weighted mean, centred at mid-step.
        let h = dr.history.borrow();
        let mut prev_t = 0.0;
        let (mut s, mut n) = (0.0, 0usize);
        for &(t, cp, cv) in h.iter() {
            let tm = 0.5 * (t + prev_t);
            prev_t = t;
            if tm < dr.rms_from {
                continue;
            }
            if let Some(r) = dr.reference_at(tm) {
                s += (cp + cv - r).powi(2);
                n += 1;
            }
        }
        if n > 0 {
            out.push(("cd_rms_error".into(), (s / n as f64).sqrt()));
        }
        out
    }
}

/// `x,y[,z],pressure,speed,density` of every particle.
fn write_final_state<const D: usize>(path: &Path, sim: &Simulation<D>) -> Result<(), Error> {
    use std::fmt::Write as _;
    let (rho, vel, p) = sim.primitives();
    let mut text = String::new();
    let axes = ["x", "y", "z"];
    text.push_str(&axes[..D].join(","));
    text.push_str(",pressure,speed,density\n");
    for i in 0..rho.len() {
        for a in 0..D {
            let _ = write!(text, "{:.6e},", sim.particles.pos[i].0[a]);
        }
        let _ = writeln!(text, "{:.6e},{:.6e},{:.6e}", p[i], vel[i].norm(), rho[i]);
    }
    std::fs::write(path, text).map_err(io_err(path))
}
