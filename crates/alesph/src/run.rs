//! Drives a whole case: set-up from a [`Case`], the time loop, metrics, and the outputs
//! (`summary.json`, `series.csv`, VTK frames with a `.pvd` collection).

use crate::cases::{self, SetupError};
use crate::checkpoint::{self, Checkpoint, Checkpointable, SectionReader, SectionWriter};
use crate::config::{Case, CaseKind};
use crate::dim::{dispatch, Dim, Dimension, ForDimension};
use crate::io::{write_pvtu, write_vtu, PvdWriter, SeriesWriter};
use crate::math::Vector;
use crate::metrics::{Metric, Metrics};
use crate::parallel::{self, Communicator, RankSeconds, Timed};
use crate::probes::ProbeOutputs;
use crate::solver::{self, Simulation};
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
    #[error(transparent)]
    Setup(#[from] SetupError),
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
    #[error("{file}: case `{kind}` has no time loop, so it cannot be restarted")]
    NoRestart {
        /// Case file.
        file: String,
        /// The case kind's name.
        kind: String,
    },
    /// A dimension other than 2 or 3 (case validation refuses it first).
    #[error("{file}: dimension {dimension}: allowed values are 2 and 3")]
    Dimension {
        /// Case file.
        file: String,
        /// The dimension asked for.
        dimension: usize,
    },
}

/// A metric a summary does not hold.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("{case_file}: the run's summary has no metric `{name}`")]
pub struct MissingMetric {
    /// The metric's name.
    pub name: String,
    /// The case file of the run.
    pub case_file: String,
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
    /// Peak resident memory of the process when the run ended, bytes (Linux `VmHWM`; on
    /// ranks the largest rank's; `None` where the system does not report it).
    #[serde(default)]
    pub peak_memory_bytes: Option<u64>,
    /// Ordered pair interactions evaluated (each pair once per Runge–Kutta stage).
    pub pair_interactions: f64,
    /// Threads used (per rank).
    pub threads: usize,
    /// Ranks of the run (MPI processes; 1 without the `mpi` feature).
    #[serde(default = "one_rank")]
    pub ranks: usize,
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
    /// On several ranks, each rank's time split into compute, communication and waiting
    /// (`parallel::Timed`), with its collectives and bytes sent; empty on one rank.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rank_seconds: Vec<RankSeconds>,
}

fn one_rank() -> usize {
    1
}

impl Summary {
    /// A metric of the run (NaN when the run computed a non-finite value; an error when the
    /// run did not report it).
    pub fn metric(&self, m: &Metric) -> Result<f64, MissingMetric> {
        self.metrics
            .get(m.name().as_ref())
            .copied()
            .ok_or_else(|| MissingMetric {
                name: m.name().into_owned(),
                case_file: self.case_file.clone(),
            })
    }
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
    /// Metrics (when computed this step).
    pub metrics: &'a [(Metric, f64)],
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
    /// speed, density, `h|∇C|`, free-surface flag), for maps and post-processing without a
    /// VTK reader.
    pub final_state: bool,
    /// The ranks of a distributed run (`None`: one rank; `Simulation::distribute`). Rank 0
    /// writes the outputs, which are those of a run on one rank, but for the frames, of which
    /// every rank writes its piece (a `.pvtu` joins them), and the checkpoints, one file per
    /// rank that a run on any rank count continues. Probes are sampled on the gathered state
    /// in the steps they are due. `opts.out` must be a folder every rank reaches.
    pub comm: Option<Arc<dyn Communicator>>,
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
            comm: None,
        }
    }
}

/// Where checkpoints of a run with outputs in `out` go.
pub fn checkpoint_dir(out: &Path) -> PathBuf {
    out.join("checkpoints")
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
    struct Run<'a> {
        case: &'a Case,
        file: &'a str,
        opts: &'a RunOptions,
        progress: &'a mut dyn FnMut(&Progress),
    }
    impl ForDimension for Run<'_> {
        type Output = Result<Summary, Error>;
        fn run<const D: usize>(self) -> Self::Output
        where
            Dim<D>: Dimension<D>,
        {
            let (sim, obs) = cases::build::<D>(self.case, self.file)?;
            drive(self.case, self.file, self.opts, sim, obs, self.progress)
        }
    }
    dispatch(
        case.dimension,
        Run {
            case,
            file: case_file,
            opts,
            progress,
        },
    )
    .unwrap_or_else(|| Err(dimension_error(case, case_file)))
}

fn dimension_error(case: &Case, file: &str) -> Error {
    Error::Dimension {
        file: file.to_string(),
        dimension: case.dimension,
    }
}

/// The simulation of a case at `t = 0`, ready to step (benchmarks, `info`, tests).
pub fn build<const D: usize>(case: &Case, case_file: &str) -> Result<Simulation<D>, Error>
where
    Dim<D>: Dimension<D>,
{
    Ok(cases::build::<D>(case, case_file)?.0)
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

/// The wall elements of a frame: position, normal, area, velocity, group index and the wall
/// pressure `p` ([`crate::wall_pressure`], NaN on dry elements).
fn write_walls<const D: usize>(path: &Path, sim: &Simulation<D>, p: &[f64]) -> Result<(), Error> {
    let w = &sim.walls;
    let group: Vec<f64> = w.group.iter().map(|&g| g as f64).collect();
    write_vtu(
        path,
        &w.pos,
        &[("area", &w.area), ("group", &group), ("wall_pressure", p)],
        &[("normal", &w.normal), ("velocity", &w.vel)],
    )
    .map_err(io_err(path))
}

/// The output files of a flow run.
struct Outputs {
    dir: PathBuf,
    frames: bool,
    /// Every rank books the frames (so that all number them alike); rank 0 writes it.
    pvd: PvdWriter,
    /// `None` on the ranks that do not write (all but rank 0).
    series: Option<SeriesWriter>,
    series_path: PathBuf,
    shifting: bool,
    /// This process writes the run's files (rank 0); on several ranks every rank writes its
    /// piece of each frame.
    writer: bool,
}

impl Outputs {
    /// Writes a VTK frame of the current state; returns its path (`None` without frames).
    ///
    /// One rank: `frames/frame_K.vtu`. On several ranks (collective) every rank writes its own
    /// particles to `frames/frame_K_rR.vtu` with a `rank` field, and rank 0 the
    /// `frames/frame_K.pvtu` that joins them, which the collection lists: no rank gathers the
    /// particles. The walls, which every rank holds, rank 0 writes whole, their pressures
    /// summed over the ranks.
    fn frame<const D: usize>(&mut self, sim: &Simulation<D>) -> Result<Option<PathBuf>, Error> {
        if !self.frames {
            return Ok(None);
        }
        let (rank, ranks) = (sim.comm().rank(), sim.comm().size());
        let k = self.pvd.count();
        let name = match ranks {
            1 => format!("frame_{k:05}.vtu"),
            _ => format!("frame_{k:05}.pvtu"),
        };
        let walls_name = (!sim.walls.is_empty()).then(|| format!("walls_{k:05}.vtu"));
        let mut files = vec![format!("frames/{name}")];
        files.extend(walls_name.iter().map(|w| format!("frames/{w}")));
        let files: Vec<&str> = files.iter().map(String::as_str).collect();
        let frames_dir = self.dir.join("frames");
        let path = frames_dir.join(&name);
        // Before a run is distributed every rank holds the whole state on one rank; only
        // rank 0 writes it.
        if ranks == 1 && !self.writer {
            self.pvd.record(sim.t, &files);
            return Ok(Some(path));
        }
        // The collective parts first, so that a rank whose write fails has joined them all.
        let (rho, vel, p) = sim.primitives();
        let id: Vec<f64> = sim.particles.id.iter().map(|&i| i as f64).collect();
        // The free-surface flag (0 interior, 1 second layer, 2 surface) and h|∇C|.
        let detection = output_detection(sim)?;
        let flag: Vec<f64> = detection.flag.iter().map(|&f| f as u8 as f64).collect();
        let h_grad_c: Vec<f64> = detection
            .grad_c
            .iter()
            .map(|g| sim.params.h * g.norm())
            .collect();
        let wall_p = match walls_name {
            Some(_) => {
                crate::wall_pressure::element_pressures(sim, crate::probes::DEFAULT_MIN_FRACTION)
                    .map_err(|e| Error::Solver(crate::solver::Error::Neighbors(e)))?
            }
            None => Vec::new(),
        };
        let owner = vec![rank as f64; sim.particles.len()];
        let mut scalars: Vec<(&str, &[f64])> = vec![
            ("pressure", &p),
            ("density", &rho),
            ("volume", &sim.particles.vol),
            ("id", &id),
            ("free_surface", &flag),
            ("h_grad_c", &h_grad_c),
        ];
        if ranks > 1 {
            scalars.push(("rank", &owner));
        }
        let vectors: [(&str, &[Vector<D>]); 1] = [("velocity", &vel)];
        std::fs::create_dir_all(&frames_dir).map_err(io_err(&frames_dir))?;
        let piece = match ranks {
            1 => path.clone(),
            _ => frames_dir.join(format!("frame_{k:05}_r{rank}.vtu")),
        };
        write_vtu(&piece, &sim.particles.pos, &scalars, &vectors).map_err(io_err(&piece))?;
        if !self.writer {
            self.pvd.record(sim.t, &files);
            return Ok(Some(path));
        }
        if ranks > 1 {
            let pieces: Vec<String> = (0..ranks)
                .map(|r| format!("frame_{k:05}_r{r}.vtu"))
                .collect();
            let s: Vec<&str> = scalars.iter().map(|(n, _)| *n).collect();
            let v: Vec<&str> = vectors.iter().map(|(n, _)| *n).collect();
            write_pvtu(&path, &pieces, &s, &v).map_err(io_err(&path))?;
        }
        if let Some(w) = &walls_name {
            write_walls(&frames_dir.join(w), sim, &wall_p)?;
        }
        self.pvd
            .add_parts(sim.t, &files)
            .map_err(io_err(&self.dir.join("particles.pvd")))?;
        Ok(Some(path))
    }

    /// Appends a series.csv row.
    fn row<const D: usize>(
        &mut self,
        sim: &Simulation<D>,
        dt: f64,
        m: &Metrics,
    ) -> Result<(), Error> {
        // Collective on a rank's part: every rank reduces, rank 0 writes.
        let d = sim.diagnostics();
        let Some(series) = &mut self.series else {
            return Ok(());
        };
        let mut row = vec![sim.t, dt, d.mass, d.volume, d.kinetic_energy, d.max_speed];
        row.extend_from_slice(&d.momentum.0);
        row.extend([d.volume_min, d.volume_max]);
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
                i.rejected_steps as f64,
                i.linf_theta,
            ]);
        }
        series.row(&row).map_err(io_err(&self.series_path))
    }
}

/// Checkpoints written by one process, for the summary (on several ranks, this rank's files).
#[derive(Default)]
struct CheckpointLog {
    /// The run's [`Case::fingerprint_with_files`], written into each checkpoint.
    fingerprint: u64,
    written: usize,
    seconds: f64,
    bytes: u64,
    last: Option<PathBuf>,
}

/// Writes a checkpoint of `sim` and the loop state after `sim.step` steps and prunes to the
/// newest `keep`; returns the checkpoint's path. On several ranks every rank writes its own
/// particles (`Simulation::save_checkpoint`): rank 0 the checkpoint with the loop state, the
/// others its pieces; a run on any rank count reads them all.
fn write_checkpoint<const D: usize>(
    case: &Case,
    out: &Path,
    sim: &Simulation<D>,
    obs: &dyn cases::Case<D>,
    st: &RunState,
    probes: Option<&ProbeOutputs<D>>,
    log: &mut CheckpointLog,
) -> Result<PathBuf, Error> {
    let t0 = Instant::now();
    let dir = checkpoint_dir(out);
    std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
    let mut w = checkpoint::Writer::new(D, log.fingerprint);
    sim.save_checkpoint(&mut w);
    let head = checkpoint::path_for(&dir, sim.step);
    let rank = sim.comm().rank();
    let path = match rank {
        0 => {
            w.section(OBSERVER_TAG, |s| obs.save(s));
            w.add(st);
            if let Some(p) = probes {
                p.save(&mut w);
            }
            head.clone()
        }
        k => checkpoint::piece_path(&head, k),
    };
    log.bytes = w.write(&path)?;
    if rank == 0 {
        // The oldest checkpoints and their pieces (the ranks write the newest meanwhile).
        checkpoint::prune(&dir, case.checkpoint.keep).map_err(io_err(&dir))?;
    }
    log.written += 1;
    log.seconds += t0.elapsed().as_secs_f64();
    log.last = Some(head.clone());
    Ok(head)
}

/// The first multiple of `interval` after `t` (infinite without an interval).
fn next_multiple(t: f64, interval: f64) -> f64 {
    if interval > 0.0 {
        interval * ((t / interval * (1.0 + 1e-12)).floor() + 1.0)
    } else {
        f64::INFINITY
    }
}

/// The driver: marches a built case to `t_end` (the time loop, outputs, checkpoints, the
/// guard), or runs the work of a case that does not march, and writes the summary.
fn drive<const D: usize>(
    case: &Case,
    case_file: &str,
    opts: &RunOptions,
    mut sim: Simulation<D>,
    mut obs: Box<dyn cases::Case<D>>,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Summary, Error> {
    let out = &opts.out;
    if !obs.marches() {
        return solve(case, case_file, opts, sim, obs);
    }
    // On several ranks every rank marches its part; the series rows of a case whose metrics
    // are reductions see the rank's own part, those of the others and the probes the
    // gathered state (`Simulation::gathered`, in the steps that write), `after_step` the
    // rank's own (it reads only what is global: the time and the wall forces); every rank
    // writes its piece of a frame, and rank 0 every other file.
    let timed = opts
        .comm
        .clone()
        .filter(|c| c.size() > 1)
        .map(|c| Arc::new(Timed::new(c)));
    let comm = timed.clone().map(|t| t as Arc<dyn Communicator>);
    let (ranks, writer) = comm
        .as_ref()
        .map_or((1, true), |c| (c.size(), c.rank() == 0));
    // Probes are sampled on the gathered state and written by rank 0; every rank joins
    // the gather in the steps they are due.
    let probe_every = ProbeOutputs::<D>::every_of(case);
    let made = match writer {
        true => std::fs::create_dir_all(out).map_err(io_err(out)),
        false => Ok(()),
    };
    shared(comm.as_ref(), made)?;
    // What checkpoints carry and a restart checks: the case with the files it reads (every
    // rank reads them; one that cannot stops them all, naming the file).
    let fingerprint = case
        .fingerprint_with_files(case_file)
        .map_err(|(path, e)| io_err(&path)(e));
    let fingerprint = shared(comm.as_ref(), fingerprint)?;
    let m0 = observe(obs.as_ref(), &sim);
    let mut columns: Vec<String> = ["t", "dt", "mass", "volume", "kinetic_energy", "max_speed"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    // The fluid's momentum Σ m_i v_i: in a closed box it is the kinematic −ρ0 A_body v_body of
    // an incompressible fluid plus the acoustic sloshing a weakly compressible one adds.
    columns.extend(["x", "y", "z"][..D].iter().map(|a| format!("momentum_{a}")));
    columns.extend(["volume_min", "volume_max"].map(String::from));
    columns.extend(m0.iter().map(|(k, _)| k.name().into_owned()));
    let shifting = sim.params.shifting.is_some();
    if shifting {
        columns.extend(SHIFT_COLUMNS.iter().map(|s| s.to_string()));
    }
    let series_path = out.join("series.csv");
    let pvd_path = out.join("particles.pvd");
    // Probes (`probes.rs`): set in the match below, sampled after each step, saved in every
    // checkpoint, averaged at the end.
    let started = (|| -> Result<_, Error> {
        Ok(match &opts.restart {
            Some(path) => {
                let c = Checkpoint::read(path)?;
                let mut known = Simulation::<D>::CHECKPOINT_SECTIONS.to_vec();
                known.push(RunState::TAG);
                known.push(OBSERVER_TAG);
                known.extend(ProbeOutputs::<D>::sections(case));
                c.expect(D, fingerprint, &known)?;
                sim.load_checkpoint(&c)?;
                c.read_section(OBSERVER_TAG, |r| obs.load(r))?;
                let mut st = RunState::default();
                c.load(&mut st)?;
                let probes = match writer {
                    true => ProbeOutputs::resume(case, out, &c)?,
                    false => None,
                };
                let series = match writer {
                    true => Some(
                        SeriesWriter::resume(&series_path, &columns, st.series_bytes)
                            .map_err(io_err(&series_path))?,
                    ),
                    false => None,
                };
                let outs = Outputs {
                    dir: out.clone(),
                    frames: opts.frames,
                    pvd: PvdWriter::resume(pvd_path, st.frames.clone()),
                    series,
                    series_path,
                    shifting,
                    writer,
                };
                let m = observe(obs.as_ref(), &sim);
                (st, outs, m, probes)
            }
            None => {
                let series = match writer {
                    true => Some(
                        SeriesWriter::create(&series_path, &columns)
                            .map_err(io_err(&series_path))?,
                    ),
                    false => None,
                };
                let mut outs = Outputs {
                    dir: out.clone(),
                    frames: opts.frames,
                    pvd: PvdWriter::new(pvd_path),
                    series,
                    series_path,
                    shifting,
                    writer,
                };
                outs.row(&sim, 0.0, &m0)?;
                outs.frame(&sim)?;
                let probes = match writer {
                    true => ProbeOutputs::create(case, out, &sim)?,
                    false => None,
                };
                let st = RunState {
                    dt0: sim.time_step(),
                    next_frame: next_multiple(0.0, case.output_interval),
                    ..Default::default()
                };
                (st, outs, m0.clone(), probes)
            }
        })
    })();
    let (mut st, mut outs, mut metrics, mut probes) = shared(comm.as_ref(), started)?;
    if let Some(c) = &comm {
        // Every rank built (or read) the whole state; each keeps its part.
        sim.distribute(c.clone())?;
    }
    let start = Instant::now();
    let comm0 = timed.as_ref().map(|t| t.times()).unwrap_or_default();
    let wall0 = st.wall;
    let snapshot = |st: &mut RunState, outs: &Outputs| {
        st.series_bytes = outs.series.as_ref().map_or(0, |s| s.bytes());
        st.frames = outs.pvd.frames().to_vec();
        st.wall = wall0 + start.elapsed().as_secs_f64();
    };
    let mut log = CheckpointLog {
        fingerprint,
        ..Default::default()
    };
    let ck = &case.checkpoint;
    let mut next_checkpoint = next_multiple(sim.t, ck.interval);
    let mut last_wall_checkpoint = Instant::now();
    let t_end = case.t_end;
    let min_dt = case.guard.min_dt_fraction * st.dt0;
    let first_step = sim.step;
    // The case's snapshots written so far: a restart continues after those its checkpoint's
    // time had passed; a fresh run writes those at t = 0 here.
    let due = |t: f64| {
        case.snapshots
            .iter()
            .take_while(|&&ts| t >= ts * (1.0 - 1e-12))
            .count()
    };
    let mut snapshots_done = match opts.restart {
        Some(_) => due(sim.t),
        None => 0,
    };
    let write_snapshots = |sim: &Simulation<D>, done: &mut usize| -> Result<(), Error> {
        if due(sim.t) <= *done {
            return Ok(());
        }
        let mut all = None;
        let v = view(sim, &mut all);
        let mut written = Ok(());
        while *done < due(sim.t) {
            if writer && written.is_ok() {
                written = write_final_state(&snapshot_path(out, *done), v);
            }
            *done += 1;
        }
        shared(comm.as_ref(), written)
    };
    write_snapshots(&sim, &mut snapshots_done)?;
    while sim.t < t_end * (1.0 - 1e-12) {
        let dt_cfl = sim.time_step();
        let mut failure = None;
        if dt_cfl < min_dt || dt_cfl.is_nan() {
            let mut all = None;
            let v = view(&sim, &mut all);
            let i = v.fastest_particle().unwrap_or(0);
            failure = Some(solver::Error::Unstable {
                t: v.t,
                step: v.step + 1,
                id: v.particles.id.get(i).copied().unwrap_or(0),
                pos: v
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
            if let Some(&ts) = case.snapshots.get(snapshots_done) {
                if ts < t_end && sim.t + dt > ts {
                    dt = (ts - sim.t).max(1e-12 * dt);
                }
            }
            match sim.advance(dt) {
                Ok(()) => {
                    let pairs = sim.pairs_last_stage as f64;
                    st.pairs += 3.0 * comm.as_ref().map_or(pairs, |c| c.sum(pairs));
                    obs.after_step(&sim);
                    let last = sim.t >= t_end * (1.0 - 1e-12);
                    let due = sim.step % case.series_every == 0 || last;
                    // The gathered state, when an output of this step needs it.
                    let mut all = None;
                    if due {
                        let v = match obs.metrics_are_reductions() {
                            true => &sim,
                            false => view(&sim, &mut all),
                        };
                        metrics = observe(obs.as_ref(), v);
                        shared(comm.as_ref(), outs.row(v, dt, &metrics))?;
                    }
                    if probe_every.is_some_and(|e| sim.step % e == 0 || last) {
                        let v = view(&sim, &mut all);
                        let r = probes.as_mut().map_or(Ok(()), |p| p.after_step(v, last));
                        shared(comm.as_ref(), r)?;
                    }
                    write_snapshots(&sim, &mut snapshots_done)?;
                    if sim.t >= st.next_frame * (1.0 - 1e-12) && !last {
                        let f = outs.frame(&sim);
                        shared(comm.as_ref(), f)?;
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
                    // A signal or a clock on any rank decides for all.
                    let (stop, wall_due) = match &comm {
                        None => (stop, wall_due),
                        Some(c) => {
                            let mut f = [f64::from(u8::from(stop)), f64::from(u8::from(wall_due))];
                            c.all_reduce_sum(&mut f);
                            (f[0] > 0.0, f[1] > 0.0)
                        }
                    };
                    if stop || (!last && (sim.t >= next_checkpoint * (1.0 - 1e-12) || wall_due)) {
                        snapshot(&mut st, &outs);
                        let path = write_checkpoint(
                            case,
                            out,
                            &sim,
                            obs.as_ref(),
                            &st,
                            probes.as_ref(),
                            &mut log,
                        );
                        let path = shared(comm.as_ref(), path)?;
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
                    // is kept for inspection only, not as a checkpoint (one rank: on several,
                    // this rank may be the only one that failed, and the frame's exchanges
                    // would wait).
                    if ranks == 1 {
                        outs.frame(&sim)?;
                    }
                    return Err(e.into());
                }
            }
        }
        if let Some(source) = failure {
            // `advance` restored the state before the failed step: the last good one (on
            // every rank: they fail together).
            let frame = shared(comm.as_ref(), outs.frame(&sim))?;
            snapshot(&mut st, &outs);
            let path = write_checkpoint(
                case,
                out,
                &sim,
                obs.as_ref(),
                &st,
                probes.as_ref(),
                &mut log,
            );
            let path = shared(comm.as_ref(), path)?;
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
        shared(comm.as_ref(), outs.frame(&sim))?;
    }
    let mut all = None;
    let v = view(&sim, &mut all);
    if ck.enabled() && stepped {
        // The end state, so that a run can be extended (restart with a larger t_end).
        snapshot(&mut st, &outs);
        let path = write_checkpoint(
            case,
            out,
            &sim,
            obs.as_ref(),
            &st,
            probes.as_ref(),
            &mut log,
        );
        shared(comm.as_ref(), path)?;
    }
    metrics.extend(obs.final_metrics(v));
    let finished = probes.as_ref().map(|p| p.finish(out)).transpose();
    if let Some(m) = shared(comm.as_ref(), finished)? {
        metrics.extend(m);
    }
    if let Some(p) = &probes {
        metrics.extend(obs.probe_metrics(&p.mean_pressures()));
    }
    if opts.final_state {
        let written = match writer {
            true => write_final_state(&out.join("final_particles.csv"), v),
            false => Ok(()),
        };
        shared(comm.as_ref(), written)?;
    }
    drop(all);
    metrics.push((Metric::LinfGradc, sim.linf_gradc()?));
    if shifting {
        metrics.push((Metric::NewtonIterations, sim.newton_iterations as f64));
        metrics.push((Metric::ShiftingSeconds, sim.shifting_seconds));
    }
    let wall = start.elapsed().as_secs_f64();
    let totals = Totals {
        particles: sim.particle_count(),
        steps: sim.step,
        t_end: sim.t,
        wall_seconds: wall0 + wall,
        peak_memory_bytes: peak_over_ranks(sim.comm()),
        pair_interactions: st.pairs,
        ranks,
        rank_seconds: timed
            .map(|t| t.rank_seconds(wall, comm0))
            .unwrap_or_default(),
    };
    match writer {
        true => write_summary(case, case_file, opts, totals, metrics, log),
        false => Ok(summary(case, case_file, opts, totals, metrics, log)),
    }
}

/// On several ranks, the result of a part of the driver that one rank may fail alone (rank
/// 0's writes, reading a checkpoint) for every rank (collective): the rank that failed first
/// returns its error and the others a [`solver::Error::OtherRank`] naming it, so that none
/// waits in a collective the failed one never reaches. One rank: `r`.
fn shared<T>(comm: Option<&Arc<dyn Communicator>>, r: Result<T, Error>) -> Result<T, Error> {
    let Some(c) = comm else {
        return r;
    };
    // A marker first, so that an error with an empty text still counts.
    let mine: Vec<f64> = match &r {
        Ok(_) => Vec::new(),
        Err(e) => std::iter::once(1.0)
            .chain(parallel::text_to_numbers(&e.to_string()))
            .collect(),
    };
    match parallel::first_nonempty(c.as_ref(), &mine) {
        Some((first, m)) if first != c.rank() => Err(solver::Error::OtherRank {
            rank: first,
            message: parallel::numbers_to_text(&m[1..]),
        }
        .into()),
        _ => r,
    }
}

/// The simulation as the outputs see it: on several ranks every rank's particles, gathered
/// into `all` at the first call of a step (collective: every rank makes the same calls).
fn view<'a, const D: usize>(
    sim: &'a Simulation<D>,
    all: &'a mut Option<Simulation<D>>,
) -> &'a Simulation<D> {
    match sim.comm().size() {
        1 => sim,
        _ => all.get_or_insert_with(|| sim.gathered()),
    }
}

/// The case's metrics, and in an open domain the mass account: `mass_in`, `mass_out`, the
/// particle count and `mass_balance_error` = |in − out − (now − start)| over the mass in (over
/// the starting mass while nothing has entered: an outlet-only case); and the momentum
/// carried in and out (`momentum_in_x`, …, `momentum_out_x`, …).
fn observe<const D: usize>(obs: &dyn cases::Case<D>, sim: &Simulation<D>) -> Metrics {
    let mut m = obs.metrics(sim);
    if !sim.actions().is_empty() {
        let b = sim.mass_balance();
        let scale = if b.mass_in > 0.0 {
            b.mass_in
        } else {
            b.initial
        };
        m.extend([
            (Metric::MassIn, b.mass_in),
            (Metric::MassOut, b.mass_out),
            (Metric::ParticleCount, sim.particle_count() as f64),
            (Metric::MassBalanceError, b.error().abs() / scale),
        ]);
        // The momentum carried in and out: with the fluid's momentum (series.csv's
        // momentum_*) and the wall forces, the open flow's momentum balance.
        let l = &sim.ledger;
        m.extend((0..D).map(|axis| (Metric::MomentumIn { axis }, l.momentum_in[axis])));
        m.extend((0..D).map(|axis| (Metric::MomentumOut { axis }, l.momentum_out[axis])));
    }
    if !sim.walls.is_empty() {
        m.push((Metric::WallReturns, sim.ledger.wall_returns as f64));
        if sim.params.shifting.is_some() {
            m.push((Metric::ShiftHolds, sim.ledger.shift_holds as f64));
        }
    }
    let floored = sim.params.shifting.is_some_and(|s| {
        s.free_surface.is_some() && s.surface_density == crate::shifting::SurfaceDensity::Floor
    });
    if floored {
        let l = &sim.ledger;
        m.push((Metric::SurfaceFloored, l.surface_floored as f64));
        m.push((Metric::SurfaceFloorVolume, l.surface_floor_volume));
    }
    m
}

/// A case that does not march: its work, its history as `series.csv`, one frame and the
/// summary.
fn solve<const D: usize>(
    case: &Case,
    case_file: &str,
    opts: &RunOptions,
    mut sim: Simulation<D>,
    mut obs: Box<dyn cases::Case<D>>,
) -> Result<Summary, Error> {
    if opts.restart.is_some() {
        return Err(Error::NoRestart {
            file: case_file.to_string(),
            kind: serde_json::to_value(case.case)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default(),
        });
    }
    let out = &opts.out;
    let timed = opts
        .comm
        .clone()
        .filter(|c| c.size() > 1)
        .map(|c| Arc::new(Timed::new(c)));
    if let Some(t) = &timed {
        sim.distribute(t.clone())?;
    }
    let comm0 = timed.as_ref().map(|t| t.times()).unwrap_or_default();
    let comm = timed.clone().map(|t| t as Arc<dyn Communicator>);
    let (ranks, writer) = (sim.comm().size(), sim.comm().rank() == 0);
    let work = obs.solve(&mut sim)?;
    let history = obs.history();
    let mut metrics = obs.metrics(&sim);
    metrics.extend(obs.final_metrics(&sim));
    let totals = Totals {
        particles: sim.particle_count(),
        steps: work.steps,
        t_end: sim.t,
        wall_seconds: work.wall_seconds,
        peak_memory_bytes: peak_over_ranks(sim.comm()),
        pair_interactions: 0.0,
        ranks,
        rank_seconds: timed
            .map(|t| t.rank_seconds(work.wall_seconds, comm0))
            .unwrap_or_default(),
    };
    // Rank 0 writes the series; the frame every rank (its piece, on several ranks).
    let series_path = out.join("series.csv");
    let series = match writer {
        true => (|| {
            std::fs::create_dir_all(out).map_err(io_err(out))?;
            let mut series = SeriesWriter::create(&series_path, &history.columns)
                .map_err(io_err(&series_path))?;
            for row in &history.rows {
                series.row(row).map_err(io_err(&series_path))?;
            }
            Ok(Some(series))
        })(),
        false => Ok(None),
    };
    let series = shared(comm.as_ref(), series)?;
    let mut outs = Outputs {
        dir: out.clone(),
        frames: opts.frames,
        pvd: PvdWriter::new(out.join("particles.pvd")),
        series,
        series_path,
        shifting: false,
        writer,
    };
    let frame = outs.frame(&sim);
    shared(comm.as_ref(), frame)?;
    if !writer {
        return Ok(summary(
            case,
            case_file,
            opts,
            totals,
            metrics,
            CheckpointLog::default(),
        ));
    }
    write_summary(
        case,
        case_file,
        opts,
        totals,
        metrics,
        CheckpointLog::default(),
    )
}

/// The process's peak resident set size so far, bytes (`VmHWM` of `/proc/self/status`;
/// `None` off Linux).
pub fn peak_resident_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Resets the peak resident set size to the current one (writes `5` to
/// `/proc/self/clear_refs`, Linux 4.0 on), so that [`peak_resident_bytes`] reads the peak
/// since: one process can measure several sizes one after the other. False where it cannot.
pub fn reset_peak_resident() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// [`peak_resident_bytes`], the largest over the ranks (collective; `None` where some rank
/// cannot tell).
fn peak_over_ranks(comm: &dyn Communicator) -> Option<u64> {
    let mine = peak_resident_bytes().map_or(-1.0, |b| b as f64);
    let least = -comm.all_reduce_max(-mine);
    let most = comm.all_reduce_max(mine);
    (least >= 0.0).then_some(most as u64)
}

/// The counts of a finished run.
struct Totals {
    particles: usize,
    steps: usize,
    t_end: f64,
    wall_seconds: f64,
    peak_memory_bytes: Option<u64>,
    pair_interactions: f64,
    ranks: usize,
    rank_seconds: Vec<RankSeconds>,
}

/// Writes `summary.json` and returns it.
fn write_summary(
    case: &Case,
    case_file: &str,
    opts: &RunOptions,
    totals: Totals,
    metrics: Metrics,
    log: CheckpointLog,
) -> Result<Summary, Error> {
    let summary = summary(case, case_file, opts, totals, metrics, log);
    let sp = opts.out.join("summary.json");
    let text = serde_json::to_string_pretty(&summary).expect("summary serialises");
    std::fs::write(&sp, text + "\n").map_err(io_err(&sp))?;
    Ok(summary)
}

/// The summary of a finished run.
fn summary(
    case: &Case,
    case_file: &str,
    opts: &RunOptions,
    totals: Totals,
    metrics: Metrics,
    log: CheckpointLog,
) -> Summary {
    Summary {
        case: case.case,
        case_file: case_file.to_string(),
        dimension: case.dimension,
        particles: totals.particles,
        steps: totals.steps,
        t_end: totals.t_end,
        wall_seconds: totals.wall_seconds,
        peak_memory_bytes: totals.peak_memory_bytes,
        pair_interactions: totals.pair_interactions,
        threads: rayon::current_num_threads(),
        ranks: totals.ranks,
        metrics: metrics
            .into_iter()
            .map(|(k, v)| (k.name().into_owned(), v))
            .collect(),
        checkpoints_written: log.written,
        checkpoint_seconds: log.seconds,
        checkpoint_bytes: log.bytes,
        last_checkpoint: log.last.map(|p| p.display().to_string()),
        restarted_from: opts.restart.as_ref().map(|p| p.display().to_string()),
        resolved_case: case.clone(),
        rank_seconds: totals.rank_seconds,
    }
}

/// Per-step shifting diagnostics in `series.csv` (the last step's L-NIIPS call).
const SHIFT_COLUMNS: [&str; 11] = [
    "linf_gradc_before",
    "linf_gradc_after",
    "flagged",
    "newton_iterations",
    "bicgstab_iterations",
    "bicgstab_residual",
    "clamped",
    "solver_failures",
    "shifting_step_seconds",
    "rejected_steps",
    "linf_theta",
];

/// The particles as CSV (`final_particles.csv`, the snapshots): position, pressure, speed,
/// density, `h|∇C|` (Eq. 9 with the wall terms and the mirror ghosts: the disorder maps of the
/// paper's Fig. 16 and 24), the free-surface flag (0 interior, 1 second layer, 2 surface;
/// the shifting's detection parameters, or the defaults), then the velocity's components and
/// the volume (last, so that readers by position keep their columns; the components tell
/// where a splash goes, which the speed alone does not). `sim` holds every particle (one
/// rank, or the gathered state).
fn write_final_state<const D: usize>(path: &Path, sim: &Simulation<D>) -> Result<(), Error> {
    use std::fmt::Write as _;
    let (rho, vel, p) = sim.primitives();
    let detection = output_detection(sim)?;
    let h = sim.params.h;
    let mut text = String::new();
    let axes = ["x", "y", "z"];
    text.push_str(&axes[..D].join(","));
    text.push_str(",pressure,speed,density,h_grad_c,free_surface");
    for axis in &axes[..D] {
        let _ = write!(text, ",velocity_{axis}");
    }
    text.push_str(",volume\n");
    for i in 0..rho.len() {
        for a in 0..D {
            let _ = write!(text, "{:.6e},", sim.particles.pos[i].0[a]);
        }
        let _ = write!(
            text,
            "{:.6e},{:.6e},{:.6e},{:.6e},{}",
            p[i],
            vel[i].norm(),
            rho[i],
            h * detection.grad_c[i].norm(),
            detection.flag[i] as u8
        );
        for a in 0..D {
            let _ = write!(text, ",{:.6e}", vel[i].0[a]);
        }
        let _ = writeln!(text, ",{:.6e}", sim.particles.vol[i]);
    }
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    }
    std::fs::write(path, text).map_err(io_err(path))
}

/// The free-surface detection the outputs show (flags and `∇C`), with the shifting's
/// detection parameters, or the defaults (collective on several ranks).
fn output_detection<const D: usize>(
    sim: &Simulation<D>,
) -> Result<crate::free_surface::Detection<D>, Error> {
    let fs = sim
        .params
        .shifting
        .and_then(|s| s.free_surface)
        .unwrap_or_default();
    Ok(sim.free_surface(&fs)?.0)
}

/// Where the `k`-th entry of the case's `snapshots` is written.
pub fn snapshot_path(out: &Path, k: usize) -> PathBuf {
    out.join("snapshots").join(format!("particles_{k:03}.csv"))
}
