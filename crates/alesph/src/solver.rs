//! One time step of the flow solver, phase by phase:
//! population changes (before-step actions, [`crate::population`]) → neighbours →
//! gradients (MUSCL slopes) → fluxes → update → integration, then, when
//! `FlowParams::shifting` is set, shifting (L-NIIPS) → ACS ([`Simulation::shift`]).

use crate::checkpoint::{self, Checkpoint};
use crate::domain::Domain;
use crate::eos::Tait;
use crate::fluxes::{
    ale_fluid_fluxes, ale_wall_fluxes, FluxFields, FluxOutput, FluxParams, HydrostaticFields,
    WallExtrapolation, WallForce, WallPressure,
};
use crate::free_surface::{self, Detection};
use crate::hydrostatic::Hydrostatic;
use crate::integrate::{time_step, SSP_RK3};
use crate::kernel::{Kernel, KernelChoice, WendlandC2, WendlandC6};
use crate::math::{Matrix, Vector};
use crate::neighbors::{self, CellGrid, NeighborList, Refine, VerletList, WallList};
use crate::parallel::{self, Communicator, SerialComm};
use crate::particles::Particles;
use crate::population::{self, Change, Ledger, PopulationAction, StepStart};
use crate::reconstruct::{
    neighbour_spread, renormalised_gradients_and_matrices, FirstOrder, Limiter, LimiterChoice,
    Minmod, Spread, Unlimited, VanAlbada,
};
use crate::riemann::{LowDissipationPvrs, Pvrs, RiemannChoice, RiemannSolver};
use crate::shifting::{self, Pairs};
use crate::symmetry::{self, Symmetry};
use crate::wall_pressure;
use crate::walls::{Slip, Walls};
use rayon::prelude::*;
use std::sync::Arc;

/// Stage times of SSP-RK3 as fractions of the step, and the weights with which the stages'
/// right-hand sides enter the step (`U¹ = U⁰ + Δt (L⁰ + L¹ + 4L²)/6`): the force on a wall over a
/// step is the same weighted mean of the stage forces, so that it matches the momentum given to
/// the fluid.
const RK3_STAGE_TIME: [f64; 3] = [0.0, 1.0, 0.5];
const RK3_STAGE_WEIGHT: [f64; 3] = [1.0 / 6.0, 1.0 / 6.0, 2.0 / 3.0];

/// Spatial scheme: kernel, interface solver and reconstruction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scheme {
    /// Kernel.
    pub kernel: KernelChoice,
    /// Interface solver.
    pub riemann: RiemannChoice,
    /// Slope of the low-dissipation limiter `β` (Zhang, Hu & Adams use 3).
    pub eta: f64,
    /// Floor of `β` in the low-dissipation solver (0: none).
    pub beta_min: f64,
    /// MUSCL limiter.
    pub limiter: LimiterChoice,
    /// Volume equation.
    pub volume: VolumeRate,
    /// Wall pressure (the mirror Riemann problem).
    pub wall_pressure: WallPressure,
    /// Whether the extrapolation of the particle's state to a wall is bounded by its
    /// neighbour spread.
    pub wall_extrapolation: WallExtrapolation,
    /// Kernel-gradient correction of the volume rate and the pressure flux.
    pub correction: GradientCorrection,
    /// Remove the domain-mean volume rate (only for a domain filled with fluid).
    pub volume_closure: bool,
    /// Which wall groups put back the particles that cross them (`walls::crossing`).
    pub wall_guard: crate::walls::WallGuard,
}

/// Kernel-gradient correction of the fluxes (case key `scheme.correction`; see
/// `fluxes::ale_fluid`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GradientCorrection {
    /// Paper Eq. (1): plain `∇W_ij`.
    None,
    /// `½(L_i⁻¹ + L_j⁻¹)∇W_ij` in the volume rate and the pressure flux.
    Symmetric,
}

/// Which discrete divergence drives the volume equation (case key `scheme.volume`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VolumeRate {
    /// Paper Eq. (1): `dω_i/dt = ω_i Σ_j (v_j − v_i)·∇W_ij ω_j`.
    Paper,
    /// `dω_i/dt = ω_i tr(∇v_i)` with the renormalised velocity gradient.
    Renormalised,
}

impl Scheme {
    /// The paper's scheme as printed: Wendland C6, PVRS, minmod MUSCL.
    pub fn paper() -> Self {
        Self {
            kernel: KernelChoice::WendlandC6,
            riemann: RiemannChoice::Pvrs,
            eta: 3.0,
            beta_min: 0.0,
            limiter: LimiterChoice::Minmod,
            volume: VolumeRate::Paper,
            wall_pressure: WallPressure::Pvrs,
            wall_extrapolation: WallExtrapolation::Unbounded,
            correction: GradientCorrection::None,
            volume_closure: false,
            wall_guard: crate::walls::WallGuard::None,
        }
    }
}

impl Default for Scheme {
    /// alesph's default: the paper's kernel and limiter with the low-dissipation PVRS
    /// (METHOD.md §2b; measured in docs/validation.md).
    fn default() -> Self {
        Self {
            riemann: RiemannChoice::LowDissipation,
            wall_guard: crate::walls::WallGuard::FixedWalls,
            wall_extrapolation: WallExtrapolation::Bounded,
            ..Self::paper()
        }
    }
}

/// Physical and numerical constants of a flow run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlowParams<const D: usize> {
    /// Equation of state (ρ0, c0, γ).
    pub eos: Tait,
    /// Kinematic viscosity `ν` (0: inviscid).
    pub nu: f64,
    /// Gravity.
    pub gravity: Vector<D>,
    /// Smoothing length `h`.
    pub h: f64,
    /// `h/Δ`, so that Δ = h/h_over_dx.
    pub h_over_dx: f64,
    /// CFL number of Eq. (3).
    pub cfl: f64,
    /// Spatial scheme.
    pub scheme: Scheme,
    /// Allowed band of `ρ/ρ0`; leaving it stops the run.
    pub density_band: (f64, f64),
    /// L-NIIPS shifting after every step, with the ACS (`None`: no shifting).
    pub shifting: Option<shifting::Params>,
    /// Verlet skin as a fraction of the support radius: candidate pairs are binned within
    /// `(1 + skin)·support` and rebinned once a particle has moved by half the skin.
    pub skin: f64,
    /// The wall terms of the ACS (`shifting::AcsWalls`).
    pub acs_walls: shifting::AcsWalls,
}

/// Why a step failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Neighbour search failed.
    #[error(transparent)]
    Neighbors(#[from] neighbors::Error),
    /// Shifting failed.
    #[error(transparent)]
    Shifting(#[from] shifting::Error),
    /// Free-surface detection refused its input.
    #[error(transparent)]
    FreeSurface(#[from] free_surface::Error),
    /// A population change failed (before the step; the particles are as the actions
    /// before the failing one left them, and the ledger has booked those).
    #[error(transparent)]
    Population(#[from] population::Error),
    /// A particle of a distributed shifting call with a shift limit moved further than its
    /// halo allows; the positions are those before the call. The halo covers the limit, so
    /// this is a guard that should not fire (without a limit a call builds its halo anew
    /// as the particles move).
    #[error(
        "a particle shifted by {shift:.3} Δ in one call on several ranks, where its halo \
         allows {allowed:.3} Δ (twice the shift beyond the kernel support)"
    )]
    HaloTooShallow {
        /// Largest shift, in units of the spacing.
        shift: f64,
        /// Largest shift the halo covers.
        allowed: f64,
    },
    /// Another rank of a distributed run failed (this rank's state is restored as theirs).
    #[error("rank {rank}: {message}")]
    OtherRank {
        /// The first rank that failed.
        rank: usize,
        /// Its error.
        message: String,
    },
    /// The solution left the admissible set; the state is the last good one.
    #[error("unstable at t = {t:.6e} (step {step}): particle {id} at {pos:?}: {what}")]
    Unstable {
        /// Time of the last good state.
        t: f64,
        /// Step that failed.
        step: usize,
        /// Persistent id of the first offending particle.
        id: u32,
        /// Its position in the last good state.
        pos: Vec<f64>,
        /// What went wrong.
        what: String,
    },
}

/// What a distributed simulation keeps besides its particles.
#[derive(Clone, Debug)]
struct Ranks<const D: usize> {
    /// The cuts particles migrate by at a rebinning, set at the last (re-)balancing.
    partition: parallel::Partition<D>,
    /// The flow's halo: other ranks' particles within the candidate radius of this rank's
    /// box at the last rebinning (`None` until the first), so that the Verlet candidates
    /// over `[owned | halo]` miss no pair until they go stale on some rank.
    halo: Option<parallel::Halo>,
    /// Re-balance at a rebinning when the largest rank holds more than this times the mean.
    imbalance: f64,
    /// The shifting's halo (a candidate radius deep), the ghosts of symmetry planes (if any)
    /// and the candidates over `[owned | halo | ghost]`,
    /// kept from call to call while no particle has drifted by more than half the skin less
    /// the call's margin on any rank (`shift_on_ranks`).
    shift: Option<(parallel::Halo, VerletList<D>, Option<Symmetry<D>>)>,
}

/// Re-balancing threshold of a distributed run: the largest rank over the mean count.
const IMBALANCE: f64 = 1.1;

/// Whole-domain diagnostics (reduced over ranks).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Diagnostics<const D: usize> {
    /// Total mass `Σ m_i`.
    pub mass: f64,
    /// Total volume `Σ ω_i`.
    pub volume: f64,
    /// Kinetic energy `Σ ½ m_i |v_i|²`.
    pub kinetic_energy: f64,
    /// Total momentum.
    pub momentum: Vector<D>,
    /// `Σ m_i |v_i|`, the scale for momentum conservation.
    pub momentum_scale: f64,
    /// Largest speed.
    pub max_speed: f64,
    /// Smallest and largest particle volume: ALE fluxes and the ACS let particle volumes (and
    /// masses) part from the spacing, so their spread shows where the resolution thins.
    pub volume_min: f64,
    /// See `volume_min`.
    pub volume_max: f64,
}

/// Wall seconds spent in each phase since the simulation started, and the rebinnings.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Timings {
    /// Population changes, cell binning, reordering and neighbour lists.
    pub neighbors: f64,
    /// Primitives and renormalised gradients.
    pub gradients: f64,
    /// Pair fluxes (MUSCL, Riemann, viscosity) and gravity.
    pub fluxes: f64,
    /// Runge–Kutta updates and the validity check.
    pub update: f64,
    /// Step starts that found the Verlet candidates stale, and so reordered and rebinned
    /// (their cost is in `neighbors`): a timing window's rebinnings say how much of that
    /// phase is binning rather than refinement.
    pub rebinnings: u64,
}

/// Scratch arrays reused from stage to stage.
///
/// What is keyed on the particle count or order, and what a population change does to it
/// ([`Simulation::population_changed`]): the Verlet candidates and their binning positions
/// (indices; dropped, so the next step reorders and rebins as a fresh simulation does), the
/// lists the shifting hands to the next step (`lists_at`; dropped), `nl`, `wl` and the
/// shifting's `Pairs` (rebuilt from the candidates at every stage and every shifting
/// iteration), and the per-particle arrays below (resized to the count at every stage or
/// step, then overwritten whole before they are read).
#[derive(Default)]
struct Workspace<const D: usize> {
    verlet: VerletList<D>,
    nl: NeighborList<D>,
    wl: WallList<D>,
    /// Particle and wall-element positions at which `nl` and `wl` were built by the
    /// shifting's last neighbour refresh: the next step's first stage reuses the lists when
    /// both are still the same.
    lists_at: Option<(Vec<Vector<D>>, Vec<Vector<D>>)>,
    before_shift: Pairs<D>,
    shift_scratch: Pairs<D>,
    stage_forces: Vec<WallForce<D>>,
    rho: Vec<f64>,
    vel: Vec<Vector<D>>,
    grad_rho: Vec<Vector<D>>,
    grad_vel: Vec<Matrix<D>>,
    /// Each walled row's neighbour spread, the bound of its extrapolation to the walls.
    spread: Vec<Spread<D>>,
    l_inv: Vec<Matrix<D>>,
    /// Hydrostatic reference at the particles: potential, density, and `ρ − ρ_h` (whose
    /// gradient is the MUSCL slope of the well-balanced form).
    a_h: Vec<f64>,
    rho_h: Vec<f64>,
    rho_dev: Vec<f64>,
    dvol: Vec<f64>,
    dmass: Vec<f64>,
    dmom: Vec<Vector<D>>,
    pos0: Vec<Vector<D>>,
    vol0: Vec<f64>,
    mass0: Vec<f64>,
    mom0: Vec<Vector<D>>,
    disp: Vec<Vector<D>>,
    /// Positions before the step's shifting (walled cases: `walls::hold_shifts`).
    pre_shift: Vec<Vector<D>>,
}

/// What [`Simulation::sampling_view`] returns: `[owned | ghost]` particle arrays and the walls
/// with their mirror images (the first `walls.len()` of the simulation's own walls first, in
/// their order).
pub struct SamplingView<const D: usize> {
    /// Positions.
    pub pos: Vec<Vector<D>>,
    /// Volumes.
    pub vol: Vec<f64>,
    /// Densities.
    pub rho: Vec<f64>,
    /// Velocities.
    pub vel: Vec<Vector<D>>,
    /// Walls, then their mirror images.
    pub walls: Walls<D>,
    /// On several ranks, the rows whose contributions this rank adds to a sum over the
    /// particles (its owned rows and their ghosts; the halo rows are another rank's);
    /// `None`: every row.
    pub summed: Option<Vec<bool>>,
}

/// The `[owned | ghost]` arrays of the symmetry planes' mirror ghosts (`crate::symmetry`):
/// positions and volumes, and the walls with their mirror images. Rebuilt from the owned
/// particles by [`Simulation::refresh_halo`] before every phase that reads neighbours; never
/// saved (a checkpoint holds the owned particles, and the ghosts are a function of them).
#[derive(Default)]
struct Halo<const D: usize> {
    pos: Vec<Vector<D>>,
    vol: Vec<f64>,
    walls: Walls<D>,
}

/// Free-surface detection, with the ghosts' rows taken from their sources when there are
/// symmetry planes, and a rank's halo rows from their owners (`copies`).
#[allow(clippy::too_many_arguments)]
fn detect_surface<const D: usize, K: Kernel<D>>(
    nl: &NeighborList<D>,
    walls: Option<(&WallList<D>, &Walls<D>)>,
    k: &K,
    vol: &[f64],
    params: &free_surface::Params,
    ghosts: Option<&Symmetry<D>>,
    copies: Option<&dyn free_surface::Copies<D>>,
    out: &mut Detection<D>,
) -> Result<free_surface::Info, free_surface::Error> {
    match ghosts {
        None => free_surface::detect_with_copies(nl, walls, k, vol, params, copies, out),
        Some(g) => symmetry::detect_with_ghosts(nl, walls, k, vol, params, g, out),
    }
}

/// A running flow simulation.
pub struct Simulation<const D: usize> {
    /// The box and its periodicity.
    pub domain: Domain<D>,
    /// The fluid particles.
    pub particles: Particles<D>,
    /// Wall elements (boundary-integral method), placed at the current time.
    pub walls: Walls<D>,
    /// Force of the fluid on each wall group over the last step (the SSP-RK3 weighted mean of
    /// its stages).
    pub wall_forces: Vec<WallForce<D>>,
    /// Constants.
    pub params: FlowParams<D>,
    /// Simulated time.
    pub t: f64,
    /// Steps taken.
    pub step: usize,
    /// Ordered pairs in the neighbour list of the last stage.
    pub pairs_last_stage: usize,
    /// Time spent per phase.
    pub timings: Timings,
    /// What the shifting of the last step did.
    pub last_shift: Option<shifting::Info>,
    /// Newton–Raphson iterations of the shifting, summed over the run.
    pub newton_iterations: usize,
    /// Wall seconds spent in shifting and the ACS over the run.
    pub shifting_seconds: f64,
    /// Hydrostatic reference of the well-balanced gravity form (`None`: plain gravity).
    pub hydrostatic: Option<Hydrostatic<D>>,
    /// Particles and mass that entered and left through population changes, and the mass
    /// at construction (set it anew with [`Ledger::start`] where a run changes the mass
    /// before its first step, as a relaxation with the ACS may).
    pub ledger: Ledger,
    /// Before-step actions, run in this order at the start of every step.
    actions: Vec<Box<dyn PopulationAction<D>>>,
    comm: Arc<dyn Communicator>,
    /// A distributed run ([`Self::distribute`]): this rank holds its part of the particles.
    ranks: Option<Ranks<D>>,
    ws: Workspace<D>,
    /// Symmetry planes (`None`: none) and their ghosts.
    symmetry: Option<Symmetry<D>>,
    halo: Halo<D>,
}

impl<const D: usize> Simulation<D> {
    /// A simulation on one rank.
    pub fn new(domain: Domain<D>, particles: Particles<D>, params: FlowParams<D>) -> Self {
        Self {
            domain,
            ledger: Ledger::start(&particles),
            actions: Vec::new(),
            particles,
            walls: Walls::default(),
            wall_forces: Vec::new(),
            params,
            t: 0.0,
            step: 0,
            pairs_last_stage: 0,
            timings: Timings::default(),
            last_shift: None,
            newton_iterations: 0,
            shifting_seconds: 0.0,
            hydrostatic: None,
            comm: Arc::new(SerialComm),
            ranks: None,
            ws: Workspace::default(),
            symmetry: None,
            halo: Halo::default(),
        }
    }

    /// The same simulation with symmetry planes (mirror ghosts, `crate::symmetry`): the
    /// particles must be on the fluid side of every plane, and gravity along them.
    pub fn with_symmetry(mut self, symmetry: Symmetry<D>) -> Self {
        self.symmetry = (!symmetry.planes().is_empty()).then_some(symmetry);
        self.drop_candidates();
        self
    }

    /// Splits the simulation over the ranks of `comm` (collective): every rank built the same
    /// particles, and keeps its part by coordinate bisection ([`parallel::Partition`]). The
    /// time steps ([`Self::advance`]), the shifting with the ACS ([`Self::shift`]) and the
    /// diagnostics then run over all ranks on `[owned | halo]` arrays ([`parallel::Halo`]):
    /// - the flow's halo is a candidate radius deep, chosen at every rebinning (when the
    ///   candidates went stale on some rank), where the particles that crossed a cut also
    ///   migrate and, past an imbalance of 10 %, the cuts are drawn anew;
    /// - the shifting's halo is a kernel support deep plus twice the shift limit, or one
    ///   spacing without a limit (a candidate radius where the skin is thicker), kept from
    ///   call to call while the particles stay within its skin; without a limit a call
    ///   pauses where a particle has moved by half a spacing and goes on over a halo built
    ///   anew ([`shifting::lniips_resumable`]).
    ///
    /// The ledger stays that of every particle. One rank: nothing changes.
    ///
    /// With symmetry planes a rank's ghosts are those of its `[owned | halo]` rows.
    /// Before-step actions (inlets, outlets) run on every rank
    /// ([`Self::apply_actions`]): one that appends particles must append the same ones on
    /// every rank, deciding from its own state and the time alone, as [`population::Inlet`]
    /// and [`population::Insert`] do.
    pub fn distribute(&mut self, comm: Arc<dyn Communicator>) -> Result<(), Error> {
        if comm.size() > 1 {
            let p = &mut self.particles;
            let partition = parallel::Partition::build(&p.pos, &p.id, comm.size());
            let keep: Vec<bool> = (0..p.len())
                .map(|i| partition.part(&p.pos[i], p.id[i]) as usize == comm.rank())
                .collect();
            p.retain(&keep);
            self.ws = Workspace::default();
            self.ranks = Some(Ranks {
                partition,
                halo: None,
                imbalance: IMBALANCE,
                shift: None,
            });
        }
        self.comm = comm;
        Ok(())
    }

    /// The communicator of the run (serial unless [`Self::distribute`]d).
    pub fn comm(&self) -> &dyn Communicator {
        self.comm.as_ref()
    }

    /// Particles over all ranks.
    pub fn particle_count(&self) -> usize {
        self.comm.sum(self.particles.len() as f64) as usize
    }

    /// Every rank's particles, in id order, on every rank (collective): for outputs that a
    /// distributed run writes once. One rank: a copy in id order.
    pub fn gathered_particles(&self) -> Particles<D> {
        let p = &self.particles;
        let comm = self.comm.as_ref();
        let gather = |local: Vec<f64>| {
            let mut all = Vec::new();
            comm.all_gather(&local, &mut all);
            all
        };
        let flat = |v: &[Vector<D>]| v.iter().flat_map(|x| x.0).collect::<Vec<f64>>();
        let unflat = |v: Vec<f64>| {
            v.chunks_exact(D)
                .map(|c| {
                    let mut x = Vector::ZERO;
                    x.0.copy_from_slice(c);
                    x
                })
                .collect::<Vec<Vector<D>>>()
        };
        // Ids are exact in an f64.
        let id: Vec<u32> = gather(p.id.iter().map(|&i| i as f64).collect())
            .into_iter()
            .map(|i| i as u32)
            .collect();
        let mut all = Particles::from_conserved(
            unflat(gather(flat(&p.pos))),
            gather(p.vol.clone()),
            gather(p.mass.clone()),
            unflat(gather(flat(&p.mom))),
        );
        all.id = id;
        // Every rank issued the same ids (they append alike): the next stays theirs.
        all.raise_next_id(p.next_id());
        let mut order: Vec<u32> = (0..all.len() as u32).collect();
        order.sort_by_key(|&k| all.id[k as usize]);
        all.permute(&order);
        all
    }

    /// The whole simulation on one rank, every rank's particles in id order (collective):
    /// what a distributed run writes.
    pub fn gathered(&self) -> Simulation<D> {
        let mut all = Simulation::new(self.domain, self.gathered_particles(), self.params)
            .with_walls(self.walls.clone());
        all.t = self.t;
        all.step = self.step;
        all.ledger = self.ledger;
        // The actions' state (an inlet's faces), which every rank holds alike.
        all.actions = self.actions.iter().map(|a| a.clone_box()).collect();
        if let Some(sym) = &self.symmetry {
            // The planes (the ghosts are chosen anew from the gathered particles).
            all = all.with_symmetry(sym.clone());
        }
        all.wall_forces.clone_from(&self.wall_forces);
        all.hydrostatic = self.hydrostatic;
        all.last_shift.clone_from(&self.last_shift);
        all.newton_iterations = self.newton_iterations;
        all.shifting_seconds = self.shifting_seconds;
        all.pairs_last_stage = self.comm.sum(self.pairs_last_stage as f64) as usize;
        all.timings = self.timings;
        all
    }

    /// `[owned | halo]` positions and volumes of a distributed simulation, with the halo a
    /// kernel support and `margin` deep (collective).
    fn with_rank_halo(&self, margin: f64) -> (parallel::Halo, Vec<Vector<D>>, Vec<f64>) {
        let comm = self.comm.as_ref();
        let p = &self.particles;
        let halo = parallel::Halo::build(&self.domain, &p.pos, self.support() + margin, comm);
        let (pos, vol) = self.rank_rows(&halo);
        (halo, pos, vol)
    }

    /// A distributed simulation's `[owned | halo | ghost]` positions and volumes for a
    /// diagnostic (collective): the halo a kernel support deep, and with symmetry planes the
    /// ghosts of the `[owned | halo]` rows within `layer` of a plane with the mirrored walls.
    #[allow(clippy::type_complexity)]
    fn rank_view(
        &self,
        layer: f64,
    ) -> (
        parallel::Halo,
        Vec<Vector<D>>,
        Vec<f64>,
        Option<(Symmetry<D>, Walls<D>)>,
    ) {
        let (plan, mut pos, mut vol) = self.with_rank_halo(0.0);
        let ghosts = self.symmetry.as_ref().map(|s| {
            let mut g = s.clone();
            g.select(&pos, layer);
            g.push_positions(&mut pos);
            g.push_scalars(&mut vol);
            let walls = g.mirror_walls(&self.walls);
            (g, walls)
        });
        (plan, pos, vol, ghosts)
    }

    /// `[owned | halo]` positions and volumes through the halo `plan` (collective).
    fn rank_rows(&self, plan: &parallel::Halo) -> (Vec<Vector<D>>, Vec<f64>) {
        let comm = self.comm.as_ref();
        let p = &self.particles;
        let m = p.len() + plan.len();
        let (mut pos, mut vol) = (p.pos.clone(), p.vol.clone());
        pos.resize(m, Vector::ZERO);
        vol.resize(m, 0.0);
        plan.fill_vectors(comm, &mut pos);
        plan.fill_scalars(comm, &mut vol);
        (pos, vol)
    }

    /// The shifting's rows around the owned particles at `owned_pos` (collective): the halo
    /// `radius` deep, the mirror ghosts of `[owned | halo]` within `radius + h` of a plane
    /// (as the flow's), their positions and volumes, and the candidates within `radius`, with
    /// rows for the owned particles only (a halo or ghost row's ∇C, detection and ACS are its
    /// owner's, so its own neighbours are never needed).
    #[allow(clippy::type_complexity)]
    fn shift_rows(
        &self,
        owned_pos: Vec<Vector<D>>,
        radius: f64,
    ) -> Result<
        (
            parallel::Halo,
            Option<Symmetry<D>>,
            Vec<Vector<D>>,
            Vec<f64>,
            VerletList<D>,
        ),
        Error,
    > {
        let comm = self.comm.as_ref();
        let owned = owned_pos.len();
        let plan = parallel::Halo::build(&self.domain, &owned_pos, radius, comm);
        let m = owned + plan.len();
        let (mut pos, mut vol) = (owned_pos, self.particles.vol.clone());
        pos.resize(m, Vector::ZERO);
        vol.resize(m, 0.0);
        plan.fill_vectors(comm, &mut pos);
        plan.fill_scalars(comm, &mut vol);
        let ghosts = self.symmetry.as_ref().map(|s| {
            let mut g = s.clone();
            g.select(&pos, radius + self.params.h);
            g.push_positions(&mut pos);
            g.push_scalars(&mut vol);
            g
        });
        let mut verlet = VerletList::default();
        let built = verlet.rebuild_rows(&self.domain, &pos, owned, radius);
        self.agree(built.map_err(Error::from))?;
        Ok((plan, ghosts, pos, vol, verlet))
    }

    /// L-NIIPS over the ranks ([`shifting::lniips_resumable`]), then, with `acs`, the advection
    /// correction over the `[owned | halo]` rows of the call's start (those of its lists), of
    /// which the owned are kept.
    fn shift_on_ranks<K: Kernel<D>>(
        &mut self,
        k: &K,
        sp: &shifting::Params,
        acs: bool,
        reflect: bool,
    ) -> Result<shifting::Info, Error> {
        let dx = self.params.h / self.params.h_over_dx;
        // Two particles approaching each other by the limit each: twice the limit. Without a
        // limit one spacing: a call pauses where a particle has moved by half of it and goes
        // on over a halo built anew (`shifting::lniips_resumable`).
        let margin = sp.max_shift.map_or(dx, |f| 2.0 * f * dx);
        let support = self.support();
        let domain = self.domain;
        // Where the skin exceeds the margin, the halo and candidates of the last call serve
        // while every particle has drifted since by less than half the skin less the margin
        // (the call moves each by at most half the margin from the halo it works on: with a
        // limit by construction, else it pauses and builds the halo anew): no pair within
        // the support can then be missing. Otherwise both are built anew, a candidate radius
        // deep (or the support and the margin, where the skin is thinner than the margin).
        let skin_radius = self.candidate_radius();
        let kept = match skin_radius - support > margin {
            true => self.ranks.as_mut().and_then(|r| r.shift.take()),
            false => None,
        };
        // With symmetry planes the rows are `[owned | halo | ghost]`, the ghosts those of the
        // `[owned | halo]` rows within the candidates' radius and `h` of a plane (as the
        // flow's), chosen with the halo and kept with it.
        let with_ghosts =
            |g: &Option<Symmetry<D>>, pos: &mut Vec<Vector<D>>, vol: &mut Vec<f64>| {
                if let Some(g) = g {
                    g.push_positions(pos);
                    g.push_scalars(vol);
                }
            };
        let reuse = kept.map(|(plan, verlet, ghosts)| {
            let (mut pos, mut vol) = self.rank_rows(&plan);
            with_ghosts(&ghosts, &mut pos, &mut vol);
            let stale = verlet.stale(&domain, &pos, skin_radius, support + margin);
            let any = self.comm.all_reduce_max(f64::from(u8::from(stale))) > 0.0;
            (plan, verlet, ghosts, pos, vol, any)
        });
        let (halo, mut verlet, ghosts, mut pos, vol) = match reuse {
            Some((plan, verlet, ghosts, pos, vol, false)) => (plan, verlet, ghosts, pos, vol),
            _ => {
                let radius = match skin_radius - support > margin {
                    true => skin_radius,
                    false => support + margin,
                };
                let (plan, ghosts, pos, vol, verlet) =
                    self.shift_rows(self.particles.pos.clone(), radius)?;
                (plan, verlet, ghosts, pos, vol)
            }
        };
        let radius = verlet.binned_state().1;
        let owned = self.particles.len();
        // Without a limit the call pauses where a particle has moved by half the margin from
        // where its halo was built, and goes on over a halo built around the new positions
        // (`lniips_resumable`). The ACS then reads the start's rows: its lists are of them.
        let reach = sp.max_shift.is_none().then_some(0.5 * margin);
        // Kept for the ACS only where the call may pause.
        let start = reach.map(|_| (halo.clone(), ghosts.clone(), vol.clone()));
        let start_len = pos.len();
        let (mut halo, mut ghosts, mut vol) = (halo, ghosts, vol);
        let mut progress = shifting::Progress::default();
        let (info, total) = loop {
            let mirrored = ghosts.as_ref().map(|g| g.mirror_walls(&self.walls));
            let walls = mirrored.as_ref().unwrap_or(&self.walls);
            let mut refresh =
                |p: &[Vector<D>], out: &mut NeighborList<D>, wout: &mut WallList<D>| {
                    verlet.pairs_as(Refine::Slots, &domain, p, radius, support, out)?;
                    *wout = WallList::build(&domain, &p[..owned], &walls.pos, support)?;
                    Ok(())
                };
            let comm = self.comm.as_ref();
            let (before, scratch) = (&mut self.ws.before_shift, &mut self.ws.shift_scratch);
            let call = shifting::Call {
                halo: &halo,
                ghosts: ghosts.as_ref(),
                reach,
            };
            let done = shifting::lniips_resumable(
                k,
                &domain,
                dx,
                &mut pos,
                &vol,
                walls,
                &mut refresh,
                sp,
                comm,
                before,
                scratch,
                call,
                &mut progress,
            )?;
            if let Some(done) = done {
                break done;
            }
            // Paused: the halo, ghosts and candidates anew around the owned rows' positions.
            pos.truncate(owned);
            (halo, ghosts, pos, vol, verlet) = self.shift_rows(pos, radius)?;
        };
        let n = self.particles.len();
        if skin_radius - support > margin {
            if let Some(r) = self.ranks.as_mut() {
                r.shift = Some((halo.clone(), verlet, ghosts.clone()));
            }
        }
        let comm = self.comm.as_ref();
        if sp.max_shift.is_some() {
            // A particle that moved by more than half the margin may have met one beyond
            // the halo: refuse the result rather than return one that missed a neighbour.
            let largest =
                comm.all_reduce_max(total[..n].iter().map(|s| s.norm()).fold(0.0, f64::max));
            if largest > 0.5 * margin * (1.0 + 1e-12) {
                return Err(Error::HaloTooShallow {
                    shift: largest / dx,
                    allowed: 0.5 * margin / dx,
                });
            }
        }
        // The ACS reads the rows of the call's start (its lists are of them): after a pause,
        // the shifts and positions over those rows, from their owners.
        let (halo, ghosts, vol, total, pos) = match start {
            Some((halo, ghosts, vol)) if info.halo_rebuilds > 0 => {
                let (mut t, mut x) = (total, pos);
                for v in [&mut t, &mut x] {
                    v.truncate(n);
                    v.resize(start_len, Vector::ZERO);
                    halo.fill_vectors(comm, v);
                }
                if let Some(g) = &ghosts {
                    g.fill_vectors(&mut t);
                    g.refresh_positions(&mut x);
                }
                (halo, ghosts, vol, t, x)
            }
            _ => (halo, ghosts, vol, total, pos),
        };
        let mirrored = ghosts.as_ref().map(|g| g.mirror_walls(&self.walls));
        let walls = mirrored.as_ref().unwrap_or(&self.walls);
        let before = &self.ws.before_shift;
        let p = &mut self.particles;
        if acs {
            // The pre-shift state over `[owned | halo | ghost]` (the lists in `before` are of
            // it): the halo's from their owners, then the ghosts' from their sources.
            let mut rho: Vec<f64> = (0..n).map(|i| p.rho(i)).collect();
            let mut vel: Vec<Vector<D>> = (0..n).map(|i| p.vel(i)).collect();
            let (mut mass, mut mom) = (p.mass.clone(), p.mom.clone());
            let m = n + halo.len();
            rho.resize(m, 0.0);
            vel.resize(m, Vector::ZERO);
            mass.resize(m, 0.0);
            mom.resize(m, Vector::ZERO);
            halo.fill_scalars(comm, &mut rho);
            halo.fill_vectors(comm, &mut vel);
            halo.fill_scalars(comm, &mut mass);
            halo.fill_vectors(comm, &mut mom);
            if let Some(g) = &ghosts {
                g.push_scalars(&mut rho);
                g.push_vectors(&mut vel);
                g.push_scalars(&mut mass);
                g.push_vectors(&mut mom);
            }
            let mut ext = Particles::from_conserved(pos.clone(), vol, mass, mom);
            let wall_terms =
                (!walls.is_empty()).then_some((&before.wall, walls, self.params.acs_walls));
            shifting::advection_correction_at(
                &before.fluid,
                wall_terms,
                k,
                &total,
                &rho,
                &vel,
                sp.acs_volume,
                before.surface.as_ref(),
                &mut ext,
            );
            p.vol.copy_from_slice(&ext.vol[..n]);
            p.mass.copy_from_slice(&ext.mass[..n]);
            p.mom.copy_from_slice(&ext.mom[..n]);
        }
        // The owned rows (first in `[owned | halo | ghost]`).
        let rho0 = self.params.eos.rho0;
        floor_surface(&mut self.ledger, comm, sp, before.surface.as_ref(), rho0, p);
        p.pos.copy_from_slice(&pos[..n]);
        if reflect {
            self.reflect_at_planes();
        }
        self.ws.lists_at = None;
        Ok(info)
    }

    /// On several ranks, every rank fails when one does (collective): each then restores
    /// the same step. The first failing rank's error, rebuilt exactly on the others for an
    /// instability (so the guard stops every rank at the same state with the same report),
    /// as [`Error::OtherRank`] otherwise. One rank: `r` as it is.
    fn agree(&self, r: Result<(), Error>) -> Result<(), Error> {
        let comm = self.comm.as_ref();
        if comm.size() == 1 {
            return r;
        }
        // [kind, t, step, id, |pos|, pos…, message bytes…]; kind 1 an instability, 2 other.
        let mine: Vec<f64> = match &r {
            Ok(()) => Vec::new(),
            Err(e) => {
                let (head, text) = match e {
                    Error::Unstable {
                        t,
                        step,
                        id,
                        pos,
                        what,
                    } => {
                        let mut h = vec![1.0, *t, *step as f64, *id as f64, pos.len() as f64];
                        h.extend_from_slice(pos);
                        (h, what.clone())
                    }
                    e => (vec![2.0], e.to_string()),
                };
                head.into_iter()
                    .chain(parallel::text_to_numbers(&text))
                    .collect()
            }
        };
        let Some((first, m)) = parallel::first_nonempty(comm, &mine) else {
            return r;
        };
        if first == comm.rank() {
            return r;
        }
        let text = |from: usize| parallel::numbers_to_text(&m[from..]);
        Err(if m[0] == 1.0 {
            let k = m[4] as usize;
            Error::Unstable {
                t: m[1],
                step: m[2] as usize,
                id: m[3] as u32,
                pos: m[5..5 + k].to_vec(),
                what: text(5 + k),
            }
        } else {
            Error::OtherRank {
                rank: first,
                message: text(1),
            }
        })
    }

    /// A distributed simulation's `[owned | halo | ghost]` positions and volumes in
    /// `self.halo` from the current owned ones, through the flow's halo plan and, with
    /// symmetry planes and `ghosts`, the ghosts of the `[owned | halo]` rows chosen at the
    /// last rebinning (collective). False (nothing filled) before the first plan.
    fn fill_rank_rows(&mut self, ghosts: bool) -> bool {
        let Some(plan) = self.ranks.as_ref().and_then(|r| r.halo.as_ref()) else {
            return false;
        };
        let comm = self.comm.as_ref();
        let p = &self.particles;
        let ext = &mut self.halo;
        let m = p.len() + plan.len();
        ext.pos.clear();
        ext.pos.extend_from_slice(&p.pos);
        ext.pos.resize(m, Vector::ZERO);
        plan.fill_vectors(comm, &mut ext.pos);
        ext.vol.clear();
        ext.vol.extend_from_slice(&p.vol);
        ext.vol.resize(m, 0.0);
        plan.fill_scalars(comm, &mut ext.vol);
        if let Some(sym) = self.symmetry.as_ref().filter(|_| ghosts) {
            sym.push_positions(&mut ext.pos);
            sym.push_scalars(&mut ext.vol);
        }
        true
    }

    /// A distributed simulation's `[owned | halo | ghost]` positions and volumes (in
    /// `self.halo`) from the current owned ones, the halo (and the ghosts of its rows and the
    /// owned) chosen anew when the Verlet candidates went stale on some rank (collective).
    /// Returns whether that happened.
    fn refresh_rank_halo(&mut self) -> Result<bool, Error> {
        let (radius, support) = (self.candidate_radius(), self.support());
        if self.ranks.is_none() {
            return Ok(false);
        }
        let stale = match self.fill_rank_rows(true) {
            false => true,
            true => {
                let mine = self
                    .ws
                    .verlet
                    .stale(&self.domain, &self.halo.pos, radius, support);
                self.comm.all_reduce_max(f64::from(u8::from(mine))) > 0.0
            }
        };
        if stale {
            let layer = self.ghost_layer();
            let comm = self.comm.as_ref();
            let p = &self.particles;
            let plan = parallel::Halo::build(&self.domain, &p.pos, radius, comm);
            if let Some(r) = self.ranks.as_mut() {
                r.halo = Some(plan);
            }
            self.fill_rank_rows(false);
            if let Some(sym) = self.symmetry.as_mut() {
                // The ghosts of the new `[owned | halo]` rows.
                let ext = &mut self.halo;
                sym.select(&ext.pos, layer);
                sym.push_positions(&mut ext.pos);
                sym.push_scalars(&mut ext.vol);
            }
            // Rows for the owned particles only: a pair with a halo particle or a ghost is an
            // owned row's (the fluxes take each pair in its lower row), and the other rows'
            // own values come from their owners and sources.
            let built = self.ws.verlet.rebuild_rows(
                &self.domain,
                &self.halo.pos,
                self.particles.len(),
                radius,
            );
            self.agree(built.map_err(Error::from))?;
        }
        if let Some(sym) = &self.symmetry {
            // The mirrored walls, placed.
            let (halo, walls) = (&mut self.halo, &self.walls);
            let images = walls.len() << sym.planes().len();
            let groups = walls.groups.len() << sym.planes().len();
            if halo.walls.len() != images || halo.walls.groups.len() != groups {
                halo.walls = sym.mirror_walls(walls);
            } else if walls.moving() {
                sym.refresh_walls(walls, &mut halo.walls);
            }
        }
        Ok(stale)
    }

    /// A distributed simulation's step start when the candidates went stale on some rank
    /// (collective): the cuts drawn anew past the imbalance, the particles that crossed one
    /// migrated, each rank's reordered by cell, and the halo chosen and binned anew.
    fn rebin_on_ranks(&mut self) -> Result<(), Error> {
        let (radius, support) = (self.candidate_radius(), self.support());
        let comm = self.comm.clone();
        if self.ranks.is_none() {
            return Ok(());
        }
        // The halo's (and ghosts') positions of now: the owners moved since the last stage.
        let stale = match self.fill_rank_rows(true) {
            false => true,
            true => {
                let mine = self
                    .ws
                    .verlet
                    .stale(&self.domain, &self.halo.pos, radius, support);
                comm.all_reduce_max(f64::from(u8::from(mine))) > 0.0
            }
        };
        if !stale {
            return Ok(());
        }
        self.timings.rebinnings += 1;
        let Some(ranks) = &mut self.ranks else {
            return Ok(());
        };
        let counts = comm.all_gather_count(self.particles.len());
        let mean = counts.iter().sum::<usize>() as f64 / counts.len() as f64;
        let largest = counts.iter().copied().max().unwrap_or(0) as f64;
        if largest > ranks.imbalance * mean {
            let p = &self.particles;
            ranks.partition = parallel::Partition::balance(&p.pos, &p.id, comm.as_ref());
        }
        parallel::migrate(&mut self.particles, &ranks.partition, comm.as_ref());
        // Forces the halo's choice in `refresh_rank_halo`, and the shifting's at its next
        // call: the particles moved between ranks and are reordered.
        ranks.halo = None;
        ranks.shift = None;
        let sorted = match self.particles.is_empty() {
            true => Ok(()),
            false => CellGrid::build(&self.domain, &self.particles.pos, radius).map(|grid| {
                let order = grid.cell_order().to_vec();
                self.particles.permute(&order);
            }),
        };
        self.agree(sorted.map_err(Error::from))?;
        self.ws.lists_at = None;
        self.refresh_rank_halo()?;
        Ok(())
    }

    /// The symmetry planes and their current ghosts, if any.
    pub fn symmetry(&self) -> Option<&Symmetry<D>> {
        self.symmetry.as_ref()
    }

    /// Depth of the ghost layer: the candidate radius (the support and the Verlet skin, so the
    /// ghosts chosen at a rebinning still cover the support until the next one) plus `h`, so
    /// that every ghost within `h` of the plane has a whole support (the free-surface scan's
    /// second layer reads those ghosts' flags).
    fn ghost_layer(&self) -> f64 {
        self.candidate_radius() + self.params.h
    }

    /// With symmetry planes: places the ghosts of the current sources in the halo and says
    /// whether they are still valid (the same owned count, and the Verlet candidates not
    /// stale for them).
    fn ghosts_current(&mut self) -> bool {
        let Some(sym) = &self.symmetry else {
            return true;
        };
        let p = &self.particles;
        if sym.owned() != p.len() {
            return false;
        }
        sym.extend_positions(&p.pos, &mut self.halo.pos);
        let (radius, support) = (self.candidate_radius(), self.support());
        !self
            .ws
            .verlet
            .stale(&self.domain, &self.halo.pos, radius, support)
    }

    /// The halo refresh before a phase that reads neighbours (with symmetry planes; nothing
    /// otherwise): ghost positions and volumes from the owned particles and the mirrored
    /// walls placed. When the candidates went stale the ghosts are chosen anew and the
    /// candidates rebinned at once, so that the sources are always those of the binning
    /// positions (a restart rebuilds them from the stored ones). Returns whether that
    /// happened.
    fn refresh_halo(&mut self) -> Result<bool, Error> {
        if self.symmetry.is_none() {
            return Ok(false);
        }
        let stale = !self.ghosts_current();
        let layer = self.ghost_layer();
        let radius = self.candidate_radius();
        let Some(sym) = self.symmetry.as_mut() else {
            return Ok(false);
        };
        let p = &self.particles;
        let halo = &mut self.halo;
        if stale {
            sym.select(&p.pos, layer);
            sym.extend_positions(&p.pos, &mut halo.pos);
            self.ws.verlet.rebuild(&self.domain, &halo.pos, radius)?;
        }
        halo.vol.clear();
        halo.vol.extend_from_slice(&p.vol);
        sym.push_scalars(&mut halo.vol);
        let images = self.walls.len() << sym.planes().len();
        let groups = self.walls.groups.len() << sym.planes().len();
        if halo.walls.len() != images || halo.walls.groups.len() != groups {
            halo.walls = sym.mirror_walls(&self.walls);
        } else if self.walls.moving() {
            sym.refresh_walls(&self.walls, &mut halo.walls);
        }
        Ok(stale)
    }

    /// The same simulation with wall elements.
    pub fn with_walls(mut self, walls: Walls<D>) -> Self {
        self.wall_forces = vec![WallForce::default(); walls.groups.len()];
        self.walls = walls;
        self
    }

    /// The same simulation with the well-balanced gravity form: the fluxes subtract the
    /// hydrostatic reference `h` (see [`crate::hydrostatic`]).
    pub fn with_hydrostatic(mut self, h: Hydrostatic<D>) -> Self {
        self.hydrostatic = Some(h);
        self
    }

    /// The same simulation with one more before-step action (run after those already
    /// there).
    pub fn with_action(mut self, action: impl PopulationAction<D> + 'static) -> Self {
        self.add_action(Box::new(action));
        self
    }

    /// Adds a before-step action, run after those already there.
    pub fn add_action(&mut self, action: Box<dyn PopulationAction<D>>) {
        self.actions.push(action);
    }

    /// The before-step actions, in the order they run.
    pub fn actions(&self) -> &[Box<dyn PopulationAction<D>>] {
        &self.actions
    }

    /// Appends `new` now, between steps, with fresh ids; books it and drops the caches keyed
    /// on the population (the next step starts as a fresh simulation of the new set would).
    ///
    /// On several ranks (collective) every rank passes the same `new` and keeps the particles
    /// in its part; the change returned is global.
    pub fn insert(&mut self, new: &Particles<D>) -> Result<Change, Error> {
        let issued = self.particles.next_id();
        let (c, r) = match population::insert(&mut self.particles, new) {
            Ok(c) => (c, Ok(())),
            Err(e) => (Change::default(), Err(e.into())),
        };
        self.agree(r)?;
        self.keep_own_new(issued);
        Ok(self.population_changed(c))
    }

    /// Removes the particles without `keep[i]` now, between steps (see [`Self::insert`]).
    /// On several ranks (collective) each rank removes of its own; the change returned is
    /// global.
    pub fn retain(&mut self, keep: &[bool]) -> Change {
        let c = population::remove(&mut self.particles, keep);
        self.population_changed(c)
    }

    /// On several ranks, drops the particles appended since the id `issued` that lie in
    /// another rank's part: every rank appends the same new particles (an inlet decides from
    /// its own state and the time, not from the particles), and each keeps its own.
    fn keep_own_new(&mut self, issued: u32) {
        let Some(ranks) = &self.ranks else {
            return;
        };
        let me = self.comm.rank() as u32;
        let p = &self.particles;
        // Ids only grow: nothing was appended when none was issued since.
        if p.next_id() == issued {
            return;
        }
        let keep: Vec<bool> = (0..p.len())
            .map(|i| p.id[i] < issued || ranks.partition.part(&p.pos[i], p.id[i]) == me)
            .collect();
        self.particles.retain(&keep);
    }

    /// Mass that entered, left, was there at the start and is there now, over all ranks
    /// (collective: every rank holds the whole ledger, the mass now is summed).
    pub fn mass_balance(&self) -> population::MassBalance {
        let l = &self.ledger;
        population::MassBalance {
            initial: l.initial_mass,
            mass_in: l.mass_in,
            mass_out: l.mass_out,
            now: self.comm.sum(self.particles.total_mass()),
        }
    }

    /// Drops the Verlet candidates, so that the next step start reorders and rebins as a
    /// fresh simulation's first step does: the benchmarks time a rebinning this way. The
    /// state is unchanged; the run goes on in the new order.
    pub fn drop_candidates(&mut self) {
        self.ws.verlet = VerletList::default();
        self.ws.lists_at = None;
    }

    /// Books a change and, when it added or removed particles, drops every cache keyed on
    /// the particle count or order (see [`Workspace`]): the Verlet candidates, whose indices
    /// name other particles now (their drift check would still keep them valid, as they
    /// depend on positions alone, but the step would not reorder and so would differ from a
    /// fresh simulation's in the last bits), and the lists the shifting handed over.
    ///
    /// On several ranks (collective) `c` is this rank's change, with its insertions made on
    /// every rank alike and its removals its own: the removals are summed over the ranks, and
    /// the ledger, which every rank holds whole, books the global change (returned), after
    /// which every rank chooses its halo anew at the next step.
    fn population_changed(&mut self, mut c: Change) -> Change {
        if let Some(ranks) = &mut self.ranks {
            let o = c.momentum_out;
            let mut r = [c.removed as f64, c.mass_out, o[0], o[1], o[2]];
            self.comm.all_reduce_sum(&mut r);
            c.removed = r[0] as u64;
            c.mass_out = r[1];
            c.momentum_out = [r[2], r[3], r[4]];
            if !c.is_empty() {
                ranks.halo = None;
                ranks.shift = None;
            }
        }
        self.ledger.book(&c);
        if !c.is_empty() {
            self.drop_candidates();
        }
        c
    }

    /// Runs the before-step actions at the start of a step of length `dt`. On several ranks
    /// every rank runs every action on its own particles, and of what an action appends keeps
    /// the particles in its part ([`Self::keep_own_new`]).
    fn apply_actions(&mut self, dt: f64) -> Result<(), Error> {
        let domain = self.domain;
        let at = StepStart {
            t: self.t,
            dt,
            domain: &domain,
        };
        let mut total = Change::default();
        let mut failed = None;
        for k in 0..self.actions.len() {
            let issued = self.particles.next_id();
            match self.actions[k].apply(&at, &mut self.particles) {
                Ok(c) => total = total.and(c),
                Err(e) => {
                    failed = Some(e);
                    break;
                }
            }
            self.keep_own_new(issued);
        }
        let failed = self.agree(failed.map_or(Ok(()), |e| Err(e.into())));
        self.population_changed(total);
        self.place_faces();
        failed
    }

    /// Places the actions' faces (an inlet's piston, [`PopulationAction::face_lags`]) at the
    /// current time.
    fn place_faces(&mut self) {
        let mut any = false;
        for a in &self.actions {
            if let Some(g) = a.face_group() {
                self.walls.set_lags(g, a.face_lags());
                any = true;
            }
        }
        if any {
            self.walls.set_time(self.t);
        }
    }

    /// Hands each action that watches wall elements (an inlet's faces) their pressure from
    /// the last stage's wall pairs and states ([`wall_pressure::element_pressures_from_pairs`]):
    /// part of the step, so a restart, which saves what the actions made of it, continues
    /// bit for bit.
    fn report_wall_pressures(&mut self) -> Result<(), Error> {
        if !self.actions.iter().any(|a| a.reads_face_pressure()) {
            return Ok(());
        }
        // The last stage's arrays: `[owned | ghost]` with symmetry planes (`[owned | halo |
        // ghost]` on ranks).
        let (walls, vol) = match self.symmetry {
            None => (&self.walls, &self.particles.vol),
            Some(_) => (&self.halo.walls, &self.halo.vol),
        };
        // On ranks the stage's wall pairs are the owned rows' only; with symmetry planes the
        // ghosts of the owned rows count too, as on one rank, the halo rows' are their
        // owners'. Their pairs are found here (rarely needed: an inlet with the Riemann
        // density on a plane).
        let (ghost_rows, ghost_list) = match (&self.symmetry, &self.ranks) {
            (Some(sym), Some(_)) => {
                let start = self.halo.pos.len() - sym.ghosts();
                let owned = self.particles.len();
                let rows: Vec<usize> = (0..sym.ghosts())
                    .filter(|&g| sym.source(g) < owned)
                    .map(|g| start + g)
                    .collect();
                let pos: Vec<Vector<D>> = rows.iter().map(|&r| self.halo.pos[r]).collect();
                let built = WallList::build(&self.domain, &pos, &walls.pos, self.support());
                // A failure on one rank fails them all before the sums' reduction.
                let (list, r) = match built {
                    Ok(l) => (Some(l), Ok(())),
                    Err(e) => (None, Err(Error::from(e))),
                };
                self.agree(r)?;
                (rows, list)
            }
            _ => (Vec::new(), None),
        };
        let more = ghost_list.as_ref().map(|l| (l, &ghost_rows[..]));
        let ws = &self.ws;
        let watched: Vec<Vec<(f64, f64)>> = self
            .actions
            .iter()
            .map(|a| match a.face_group() {
                Some(g) if a.reads_face_pressure() => wall_pressure::element_pressures_from_pairs(
                    self,
                    &ws.wl,
                    more,
                    walls,
                    vol,
                    &ws.rho,
                    &ws.vel,
                    &self.walls.elements_of(g),
                ),
                _ => Vec::new(),
            })
            .collect();
        for (a, w) in self.actions.iter_mut().zip(&watched) {
            if !w.is_empty() {
                a.end_step(w);
            }
        }
        Ok(())
    }

    /// The checkpoint sections of a simulation: its scalars (`SIM `), the particles (`PART`),
    /// the neighbour-list state (`VRLT`) and the population's ledger and actions (`POP `,
    /// from format version 2). Wall motion needs no section: it is a function of `t`
    /// (prescribed laws), re-evaluated on load. New per-step state adds a tag here and a
    /// line in [`Self::save_checkpoint`] and [`Self::load_checkpoint`]. `RNKS` (from format
    /// version 4) holds the rank count that wrote the file.
    pub const CHECKPOINT_SECTIONS: [[u8; 4]; 5] =
        [*b"SIM ", *b"PART", *b"VRLT", *b"POP ", *b"RNKS"];

    /// Writes the state that decides the next steps: time, step count, the shifting
    /// counters, every particle array in storage order, and the positions the Verlet
    /// candidates were binned at (they decide when the next reorder happens).
    ///
    /// On several ranks (each rank writes its own file): rank 0 writes every section with
    /// its own particles and the rank count, and no binning positions (a restart on any rank
    /// count bins anew); rank `k` writes its particles alone, the piece
    /// [`checkpoint::piece_path`] of rank 0's file.
    pub fn save_checkpoint(&self, w: &mut checkpoint::Writer) {
        if self.comm.rank() > 0 {
            w.add(&self.particles);
            return;
        }
        w.section(*b"RNKS", |s| s.u64(self.comm.size() as u64));
        w.section(*b"SIM ", |s| {
            s.f64(self.t);
            s.u64(self.step as u64);
            s.u64(self.newton_iterations as u64);
            s.f64(self.shifting_seconds);
        });
        w.add(&self.particles);
        let (at, radius) = self.ws.verlet.binned_state();
        // With symmetry planes the ghosts' binning positions follow from the owned ones.
        let n = self.particles.len();
        let at = match &self.symmetry {
            _ if self.ranks.is_some() => &[],
            Some(_) if at.len() >= n => &at[..n],
            _ => at,
        };
        w.section(*b"VRLT", |s| {
            s.f64(radius);
            s.vectors(at);
        });
        w.section(*b"POP ", |s| {
            self.ledger.save(s);
            s.u64(self.actions.len() as u64);
            for a in &self.actions {
                s.str(a.name());
                a.save(s);
            }
        });
    }

    /// Replaces the state with a checkpoint's (see [`Self::save_checkpoint`]). The Verlet
    /// candidates are rebuilt from the stored binning positions, so the continued run makes
    /// the same reordering decisions, in the same order, as the uninterrupted one. The
    /// simulation must have the same before-step actions as the one that wrote the file
    /// (their state is restored). A version 1 file (fixed population) keeps the ledger and
    /// the actions as they are.
    pub fn load_checkpoint(&mut self, c: &Checkpoint) -> Result<(), checkpoint::Error> {
        let (t, step, newton, secs) = c.read_section(*b"SIM ", |r| {
            let x = (r.f64()?, r.u64()?, r.u64()?, r.f64()?);
            if !(x.0.is_finite() && x.0 >= 0.0) {
                return Err(format!("time {} is not a finite t ≥ 0", x.0));
            }
            Ok(x)
        })?;
        let n_case = self.ledger.initial_count as usize;
        let fixed = !c.has_section(*b"POP ");
        let read = |c: &Checkpoint| {
            let mut p = Particles::<D>::default();
            c.read_section(*b"PART", |r| {
                checkpoint::Checkpointable::load(&mut p, r)?;
                // The state was valid when written; a file that passes the checksum yet
                // holds an impossible state was written by something else.
                let bad = (0..p.len()).find(|&i| {
                    !(p.pos[i].is_finite()
                        && p.mom[i].is_finite()
                        && p.vol[i].is_finite()
                        && p.vol[i] > 0.0
                        && p.mass[i].is_finite()
                        && p.mass[i] > 0.0)
                });
                match bad {
                    Some(i) => Err(format!(
                        "particle {} (index {i}) has a non-finite or non-positive state",
                        p.id[i]
                    )),
                    None => Ok(()),
                }
            })?;
            Ok::<_, checkpoint::Error>(p)
        };
        let mut p = read(c)?;
        // Written on several ranks: every other rank's particles from its piece, the whole
        // in id order (as a gathered state is).
        let ranks = match c.has_section(*b"RNKS") {
            true => c.read_section(*b"RNKS", |r| r.u64())?,
            false => 1,
        };
        if ranks > 1 {
            for k in 1..ranks as usize {
                let path = checkpoint::piece_path(std::path::Path::new(&c.path), k);
                let piece = Checkpoint::read(&path)?;
                piece.expect(D, c.fingerprint, &[*b"PART"])?;
                p.adopt(&read(&piece)?);
            }
            let mut order: Vec<u32> = (0..p.len() as u32).collect();
            order.sort_by_key(|&k| p.id[k as usize]);
            p.permute(&order);
            if let Some(w) = p.id.windows(2).find(|w| w[0] == w[1]) {
                return Err(c.malformed(*b"PART", format!("id {} is in two ranks' pieces", w[0])));
            }
        }
        let n = p.len();
        if fixed && n != n_case {
            return Err(c.malformed(
                *b"PART",
                format!("{n} particles, the case sets up {n_case}"),
            ));
        }
        let ledger = if fixed {
            self.ledger
        } else {
            let actions = &mut self.actions;
            c.read_section(*b"POP ", |r| {
                let l = Ledger::load(r)?;
                if l.initial_count != n_case as u64 {
                    return Err(format!(
                        "the run started with {} particles, the case sets up {n_case}",
                        l.initial_count
                    ));
                }
                let expected = l
                    .initial_count
                    .checked_add(l.inserted)
                    .and_then(|k| k.checked_sub(l.removed));
                if expected != Some(n as u64) {
                    return Err(format!(
                        "{n} particles, the ledger gives {} + {} inserted − {} removed",
                        l.initial_count, l.inserted, l.removed
                    ));
                }
                let count = r.u64()?;
                if count != actions.len() as u64 {
                    return Err(format!(
                        "{count} before-step actions, this simulation has {}",
                        actions.len()
                    ));
                }
                for a in actions.iter_mut() {
                    let name = r.str()?;
                    if name != a.name() {
                        return Err(format!(
                            "action {name} where this simulation has {}",
                            a.name()
                        ));
                    }
                    a.load(r)?;
                }
                Ok(l)
            })?
        };
        let domain = self.domain;
        let want_radius = self.candidate_radius();
        let layer = self.ghost_layer();
        let verlet = &mut self.ws.verlet;
        let (symmetry, halo) = (&mut self.symmetry, &mut self.halo);
        c.read_section(*b"VRLT", |r| {
            let radius = r.f64()?;
            let at = r.vectors::<D>()?;
            if !at.is_empty() && at.len() != n {
                return Err(format!("{} binning positions for {n} particles", at.len()));
            }
            // The radius follows from the case; another one (which would also size the cell
            // grid) means the section is not this case's.
            if !at.is_empty() && radius != want_radius {
                return Err(format!(
                    "candidate radius {radius}, the case gives {want_radius}"
                ));
            }
            let at = match symmetry {
                // The ghosts of the binning positions, chosen as at that binning.
                Some(sym) if !at.is_empty() => {
                    sym.select(&at, layer);
                    sym.extend_positions(&at, &mut halo.pos);
                    &halo.pos
                }
                _ => &at,
            };
            verlet
                .restore(&domain, at, radius)
                .map_err(|e| e.to_string())
        })?;
        self.particles = p;
        self.ledger = ledger;
        // The shifting's lists were of the state before the load.
        self.ws.lists_at = None;
        self.t = t;
        self.step = step as usize;
        self.newton_iterations = newton as usize;
        self.shifting_seconds = secs;
        self.last_shift = None;
        // Wall motion is a function of time and of the actions' state (an inlet's lags):
        // placing the walls at t restores it exactly.
        self.place_faces();
        if self.walls.moving() {
            self.walls.set_time(t);
        }
        Ok(())
    }

    /// The particles as a diagnostic sees them (probes, wall pressure): positions, volumes,
    /// densities and velocities of the owned particles, then, with symmetry planes, those of
    /// their mirror ghosts within `layer` of a plane, built here from the current state (the
    /// solver's own halo is of its last stage), with the walls and their mirror images. A
    /// probe on or near a plane then reads a whole support, as the fluxes do.
    ///
    /// On several ranks (collective) the rows are `[owned | halo | ghost]`, the halo a support
    /// and `layer` deep, so that every owned row and each of its ghosts within a support of a
    /// plane has all its neighbours: a row whose ghost is within a support of an owned row
    /// lies within √D supports of it (its offset below a support along each plane's normal and
    /// along the planes), inside the halo for `layer` ≥ a support. The sums over the
    /// [`SamplingView::summed`] rows added over the ranks are then those of one rank.
    pub fn sampling_view(&self, layer: f64) -> SamplingView<D> {
        let (rho, vel, _) = self.primitives();
        let (mut pos, mut vol, mut rho, mut vel, mut summed) = match self.ranks {
            None => {
                let p = &self.particles;
                (p.pos.clone(), p.vol.clone(), rho, vel, None)
            }
            Some(_) => {
                let (plan, pos, vol) = self.with_rank_halo(layer);
                let (owned, m) = (plan.owned(), pos.len());
                let comm = self.comm.as_ref();
                let (mut rho, mut vel) = (rho, vel);
                rho.resize(m, 0.0);
                vel.resize(m, Vector::ZERO);
                plan.fill_scalars(comm, &mut rho);
                plan.fill_vectors(comm, &mut vel);
                let summed: Vec<bool> = (0..m).map(|i| i < owned).collect();
                (pos, vol, rho, vel, Some(summed))
            }
        };
        let Some(sym) = &self.symmetry else {
            return SamplingView {
                pos,
                vol,
                rho,
                vel,
                walls: self.walls.clone(),
                summed,
            };
        };
        let mut sym = sym.clone();
        sym.select(&pos, layer);
        sym.push_positions(&mut pos);
        sym.push_scalars(&mut vol);
        sym.push_scalars(&mut rho);
        sym.push_vectors(&mut vel);
        if let Some(s) = &mut summed {
            // A ghost counts where its source does.
            let sources: Vec<bool> = (0..sym.ghosts()).map(|g| s[sym.source(g)]).collect();
            s.extend(sources);
        }
        SamplingView {
            pos,
            vol,
            rho,
            vel,
            walls: sym.mirror_walls(&self.walls),
            summed,
        }
    }

    /// The particle with the largest speed (the one that sets the CFL step), a non-finite
    /// speed counting as largest; `None` when there is no particle.
    pub fn fastest_particle(&self) -> Option<usize> {
        let p = &self.particles;
        let mut best: Option<(usize, f64)> = None;
        for i in 0..p.len() {
            let v = p.vel(i).norm2();
            let better = match best {
                None => true,
                Some((_, b)) => !b.is_nan() && (v.is_nan() || v > b),
            };
            if better {
                best = Some((i, v));
            }
        }
        best.map(|(i, _)| i)
    }

    /// Heap bytes held by the particles, the scratch arrays and the neighbour lists
    /// (capacities; the shifting's matrix is built per step and not counted).
    pub fn memory_bytes(&self) -> usize {
        let vd = std::mem::size_of::<Vector<D>>();
        let md = std::mem::size_of::<Matrix<D>>();
        let p = &self.particles;
        let ws = &self.ws;
        let f = |v: &Vec<f64>| v.capacity() * 8;
        let vv = |v: &Vec<Vector<D>>| v.capacity() * vd;
        p.memory_bytes()
            + ws.verlet.memory_bytes()
            + ws.nl.memory_bytes()
            + ws.before_shift.fluid.memory_bytes()
            + ws.shift_scratch.fluid.memory_bytes()
            + ws.wl.memory_bytes()
            + ws.before_shift.wall.memory_bytes()
            + self.walls.memory_bytes()
            + f(&ws.rho)
            + vv(&ws.vel)
            + vv(&ws.grad_rho)
            + ws.grad_vel.capacity() * md
            + f(&ws.dvol)
            + f(&ws.dmass)
            + vv(&ws.dmom)
            + vv(&ws.pos0)
            + f(&ws.vol0)
            + f(&ws.mass0)
            + vv(&ws.mom0)
            + vv(&ws.disp)
            + vv(&ws.pre_shift)
            + vv(&self.halo.pos)
            + f(&self.halo.vol)
            + self.halo.walls.memory_bytes()
    }

    /// Heap bytes of the Verlet candidate list alone: rebuilding it holds the old list, the
    /// per-chunk pieces of the new one and the new one at once, so the peak during a rebuild
    /// is about twice this above [`Self::memory_bytes`].
    pub fn candidate_bytes(&self) -> usize {
        self.ws.verlet.memory_bytes()
    }

    /// Kernel support radius.
    pub fn support(&self) -> f64 {
        2.0 * self.params.h
    }

    /// Radius of the candidate (Verlet) list: `(1 + skin)·support`, reduced where a periodic
    /// axis could not hold three bins of it (never below the support).
    fn candidate_radius(&self) -> f64 {
        let mut r = self.support() * (1.0 + self.params.skin);
        for a in 0..D {
            if self.domain.periodic[a] {
                r = r.min((self.domain.hi.0[a] - self.domain.lo.0[a]) / 3.0);
            }
        }
        r.max(self.support())
    }

    /// At the start of a step, when the candidate list is stale: reorder the particles by
    /// cell (memory locality) and rebin.
    fn reorder_and_rebin(&mut self) -> Result<(), Error> {
        if self.ranks.is_some() {
            return self.rebin_on_ranks();
        }
        let (radius, support) = (self.candidate_radius(), self.support());
        let stale = match self.symmetry {
            None => self
                .ws
                .verlet
                .stale(&self.domain, &self.particles.pos, radius, support),
            Some(_) => !self.ghosts_current(),
        };
        if stale {
            self.timings.rebinnings += 1;
            let grid = CellGrid::build(&self.domain, &self.particles.pos, radius)?;
            let order = grid.cell_order().to_vec();
            self.particles.permute(&order);
            // New candidates order the pairs anew: the shifting's lists are not reused.
            self.ws.lists_at = None;
            let layer = self.ghost_layer();
            match &mut self.symmetry {
                None => self
                    .ws
                    .verlet
                    .rebuild(&self.domain, &self.particles.pos, radius)?,
                Some(sym) => {
                    // The ghosts of the new order, binned with their sources.
                    sym.select(&self.particles.pos, layer);
                    sym.extend_positions(&self.particles.pos, &mut self.halo.pos);
                    self.ws
                        .verlet
                        .rebuild(&self.domain, &self.halo.pos, radius)?;
                }
            }
        }
        Ok(())
    }

    /// The time step Eq. (3) for the current state.
    pub fn time_step(&self) -> f64 {
        let p = &self.particles;
        let vmax2 = (0..p.len())
            .map(|i| p.vel(i).norm2())
            .fold(0.0f64, f64::max);
        let vmax = self.comm.all_reduce_max(vmax2.sqrt());
        time_step(
            self.params.cfl,
            self.params.h,
            self.params.eos.c0,
            vmax,
            self.params.nu,
        )
    }

    /// Whole-domain sums, in a fixed order so that they do not depend on the thread count.
    pub fn diagnostics(&self) -> Diagnostics<D> {
        let p = &self.particles;
        let mut d = Diagnostics::<D> {
            volume_min: f64::INFINITY,
            volume_max: f64::NEG_INFINITY,
            ..Default::default()
        };
        for i in 0..p.len() {
            let v = p.vel(i);
            d.mass += p.mass[i];
            d.volume += p.vol[i];
            d.kinetic_energy += 0.5 * p.mass[i] * v.norm2();
            d.momentum += p.mom[i];
            d.momentum_scale += p.mom[i].norm();
            d.max_speed = d.max_speed.max(v.norm());
            d.volume_min = d.volume_min.min(p.vol[i]);
            d.volume_max = d.volume_max.max(p.vol[i]);
        }
        let mut v = vec![d.mass, d.volume, d.kinetic_energy, d.momentum_scale];
        v.extend_from_slice(&d.momentum.0);
        self.comm.all_reduce_sum(&mut v);
        d.mass = v[0];
        d.volume = v[1];
        d.kinetic_energy = v[2];
        d.momentum_scale = v[3];
        d.momentum.0.copy_from_slice(&v[4..4 + D]);
        d.max_speed = self.comm.all_reduce_max(d.max_speed);
        d.volume_min = self.comm.all_reduce_min(d.volume_min);
        d.volume_max = self.comm.all_reduce_max(d.volume_max);
        d
    }

    /// Density, velocity and pressure of every particle.
    pub fn primitives(&self) -> (Vec<f64>, Vec<Vector<D>>, Vec<f64>) {
        let p = &self.particles;
        let rho: Vec<f64> = (0..p.len()).map(|i| p.rho(i)).collect();
        let vel = (0..p.len()).map(|i| p.vel(i)).collect();
        let pr = rho.iter().map(|&r| self.params.eos.pressure(r)).collect();
        (rho, vel, pr)
    }

    /// Advances by one SSP-RK3 step of length `dt`: the before-step actions change the
    /// population first. On failure the particles are restored to the state after the
    /// actions (which stay booked), so that a retry with a smaller step continues from a
    /// consistent population and ledger.
    ///
    /// On several ranks every rank takes the step together and fails together
    /// ([`Error::Unstable`] the same on every rank, [`Error::OtherRank`] for another failure).
    pub fn advance(&mut self, dt: f64) -> Result<(), Error> {
        let t0 = std::time::Instant::now();
        if !self.actions.is_empty() {
            self.apply_actions(dt)?;
        }
        self.reorder_and_rebin()?;
        let n = self.particles.len();
        let ws = &mut self.ws;
        ws.pos0.clone_from(&self.particles.pos);
        ws.vol0.clone_from(&self.particles.vol);
        ws.mass0.clone_from(&self.particles.mass);
        ws.mom0.clone_from(&self.particles.mom);
        ws.disp.clear();
        ws.disp.resize(n, Vector::ZERO);
        self.timings.neighbors += t0.elapsed().as_secs_f64();
        let mut forces = vec![WallForce::<D>::default(); self.walls.groups.len()];
        for (s, (a, b)) in SSP_RK3.into_iter().enumerate() {
            if let Err(e) = self.rhs(self.t + RK3_STAGE_TIME[s] * dt) {
                let e = match e {
                    Error::Neighbors(neighbors::Error::NonFinitePosition { index }) => {
                        Error::Unstable {
                            t: self.t,
                            step: self.step + 1,
                            id: self.particles.id[index],
                            pos: self.ws.pos0[index].0.to_vec(),
                            what: "non-finite position within the step".into(),
                        }
                    }
                    e => e,
                };
                self.restore();
                return Err(e);
            }
            for (f, g) in forces.iter_mut().zip(&self.ws.stage_forces) {
                f.pressure += g.pressure * RK3_STAGE_WEIGHT[s];
                f.viscous += g.viscous * RK3_STAGE_WEIGHT[s];
            }
            let t1 = std::time::Instant::now();
            let ws = &mut self.ws;
            let p = &mut self.particles;
            let dom = self.domain;
            p.pos
                .par_iter_mut()
                .zip(ws.disp.par_iter_mut())
                .zip(ws.vel.par_iter())
                .zip(ws.pos0.par_iter())
                .for_each(|(((x, d), v), x0)| {
                    *d = (*d + *v * dt) * b;
                    *x = dom.wrap(*x0 + *d);
                });
            p.vol
                .par_iter_mut()
                .zip(ws.dvol.par_iter().zip(ws.vol0.par_iter()))
                .for_each(|(w, (dw, w0))| *w = a * w0 + b * (*w + dt * dw));
            p.mass
                .par_iter_mut()
                .zip(ws.dmass.par_iter().zip(ws.mass0.par_iter()))
                .for_each(|(m, (dm, m0))| *m = a * m0 + b * (*m + dt * dm));
            p.mom
                .par_iter_mut()
                .zip(ws.dmom.par_iter().zip(ws.mom0.par_iter()))
                .for_each(|(q, (dq, q0))| *q = *q0 * a + (*q + *dq * dt) * b);
            self.timings.update += t1.elapsed().as_secs_f64();
        }
        let t2 = std::time::Instant::now();
        let valid = match self.first_invalid() {
            Some((i, what)) => Err(Error::Unstable {
                t: self.t,
                step: self.step + 1,
                id: self.particles.id[i],
                pos: self.ws.pos0[i].0.to_vec(),
                what,
            }),
            None => Ok(()),
        };
        if let Err(err) = self.agree(valid) {
            self.restore();
            return Err(err);
        }
        let guarded = self.params.scheme.wall_guard.groups(&self.walls);
        let returned = self.return_wall_crossings(dt, &guarded, &mut forces);
        self.reflect_at_planes();
        self.timings.update += t2.elapsed().as_secs_f64();
        if let Err(err) = self.report_wall_pressures() {
            self.restore();
            return Err(err);
        }
        // Booked once the step stands (a restored step's returns are done again).
        self.ledger.wall_returns += returned;
        self.wall_forces = forces;
        if self.walls.moving() {
            self.walls.set_time(self.t + dt);
        }
        if let Some(sp) = self.params.shifting {
            let t3 = std::time::Instant::now();
            let guard = guarded.contains(&true);
            if guard {
                self.ws.pre_shift.clone_from(&self.particles.pos);
            }
            // Guarded, the symmetry planes' reflection waits for the hold: a held particle
            // must not keep a momentum reflected for a crossing undone.
            let info = self.shift_reflecting(&sp, true, !guard)?;
            if guard {
                self.hold_shifts_at_walls(&guarded)?;
                self.reflect_at_planes();
            }
            self.newton_iterations += info.newton_iterations;
            self.last_shift = Some(info);
            self.shifting_seconds += t3.elapsed().as_secs_f64();
        }
        self.t += dt;
        self.step += 1;
        Ok(())
    }

    /// Reflects the particles that crossed a symmetry plane back into the half domain,
    /// position and momentum ([`Symmetry::reflect_back`]).
    fn reflect_at_planes(&mut self) {
        if let Some(sym) = &self.symmetry {
            let p = &mut self.particles;
            sym.reflect_back(&mut p.pos, &mut p.mom);
        }
    }

    /// Puts back the particles that crossed an element of a `guarded` group within the step
    /// of length `dt` ([`walls::return_crossings`], against the walls and their mirror images
    /// as the last stage saw them), books the impulse on the step's wall `forces` (an image
    /// group's folded back onto its group, reflected, as the stages' forces are); returns how
    /// many, over every rank. Collective on several ranks.
    fn return_wall_crossings(
        &mut self,
        dt: f64,
        guarded: &[bool],
        forces: &mut [WallForce<D>],
    ) -> u64 {
        if !guarded.contains(&true) {
            return 0;
        }
        let walls = match &self.symmetry {
            None => &self.walls,
            Some(_) => &self.halo.walls,
        };
        let p = &mut self.particles;
        let info = crate::walls::return_crossings(
            &self.domain,
            walls,
            guarded,
            &self.ws.wl,
            dt,
            &self.ws.pos0,
            &mut p.pos,
            &p.mass,
            &mut p.mom,
        );
        let groups = self.walls.groups.len();
        let mut impulse = info.impulse[..groups].to_vec();
        if let Some(g) = &self.symmetry {
            for m in 1..info.impulse.len() / groups.max(1) {
                let r = g.subset_reflection(m);
                for (k, j) in impulse.iter_mut().enumerate() {
                    *j += r.mul_vec(&info.impulse[m * groups + k]);
                }
            }
        }
        let mut returned = info.returned as f64;
        if self.ranks.is_some() {
            let mut v: Vec<f64> = impulse.iter().flat_map(|j| j.0).collect();
            v.push(returned);
            self.comm.all_reduce_sum(&mut v);
            for (j, c) in impulse.iter_mut().zip(v.chunks_exact(D)) {
                j.0.copy_from_slice(c);
            }
            returned = v[groups * D];
        }
        for (f, j) in forces.iter_mut().zip(&impulse) {
            f.pressure += *j * (1.0 / dt);
        }
        returned as u64
    }

    /// Undoes the shifts that crossed an element of a `guarded` group
    /// ([`crate::walls::hold_shifts`]; the positions before the shift in `ws.pre_shift`, the
    /// walls and their mirror images at the step's end) and counts them in the ledger
    /// (`shift_holds`). Collective on several ranks.
    fn hold_shifts_at_walls(&mut self, guarded: &[bool]) -> Result<(), Error> {
        if let Some(sym) = &self.symmetry {
            // The images at the step's end (on ranks the shifting mirrors the walls apart).
            let (images, groups) = (
                self.walls.len() << sym.planes().len(),
                self.walls.groups.len() << sym.planes().len(),
            );
            let halo = &mut self.halo;
            if halo.walls.len() != images || halo.walls.groups.len() != groups {
                halo.walls = sym.mirror_walls(&self.walls);
            } else if self.walls.moving() {
                sym.refresh_walls(&self.walls, &mut halo.walls);
            }
        }
        let walls = match &self.symmetry {
            None => &self.walls,
            Some(_) => &self.halo.walls,
        };
        let n = self.particles.len();
        let before = &self.ws.pre_shift[..n];
        // A failure on one rank is every rank's, before the count's sum below.
        let list = match WallList::build(&self.domain, before, &walls.pos, self.support()) {
            Ok(list) => {
                self.agree(Ok(()))?;
                list
            }
            Err(e) => return self.agree(Err(e.into())),
        };
        let held = crate::walls::hold_shifts(
            &self.domain,
            walls,
            guarded,
            &list,
            before,
            &mut self.particles.pos,
        );
        if held > 0 {
            // The shifting's last lists are of the positions before the hold.
            self.ws.lists_at = None;
        }
        let held = match self.ranks {
            Some(_) => self.comm.sum(held as f64) as u64,
            None => held as u64,
        };
        self.ledger.shift_holds += held;
        Ok(())
    }

    /// L-NIIPS on the current arrangement (paper §3), then, with `acs`, the advection
    /// correction of volume, mass and momentum by the total shift (§6).
    ///
    /// Particles that the shift carried across a symmetry plane are reflected back onto the
    /// kept side, with their momentum.
    pub fn shift(&mut self, sp: &shifting::Params, acs: bool) -> Result<shifting::Info, Error> {
        self.shift_reflecting(sp, acs, true)
    }

    /// [`Self::shift`], with the reflection at the symmetry planes left to the caller where
    /// `reflect` is false (the step: its hold at the walls comes first).
    fn shift_reflecting(
        &mut self,
        sp: &shifting::Params,
        acs: bool,
        reflect: bool,
    ) -> Result<shifting::Info, Error> {
        let h = self.params.h;
        match self.params.scheme.kernel {
            KernelChoice::WendlandC6 => self.shift_with(&WendlandC6::<D>::new(h), sp, acs, reflect),
            KernelChoice::WendlandC2 => self.shift_with(&WendlandC2::<D>::new(h), sp, acs, reflect),
        }
    }

    fn shift_with<K: Kernel<D>>(
        &mut self,
        k: &K,
        sp: &shifting::Params,
        acs: bool,
        reflect: bool,
    ) -> Result<shifting::Info, Error> {
        if self.ranks.is_some() {
            // On ranks the start lists also count the ranks' loads and serve the ACS over the
            // first call's layout after a pause: always kept.
            let sp = &shifting::Params {
                keep_start_lists: true,
                ..*sp
            };
            return self.shift_on_ranks(k, sp, acs, reflect);
        }
        // Only the ACS reads the lists of the shift's start: without it one list serves.
        let sp = &shifting::Params {
            keep_start_lists: acs,
            ..*sp
        };
        let (mut rho, mut vel, _) = self.primitives();
        self.refresh_halo()?;
        if let Some(sym) = &self.symmetry {
            sym.push_scalars(&mut rho);
            sym.push_vectors(&mut vel);
        }
        let dx = self.params.h / self.params.h_over_dx;
        let support = self.support();
        let radius = self.candidate_radius();
        let domain = self.domain;
        let Workspace {
            verlet,
            before_shift,
            shift_scratch,
            nl,
            wl,
            lists_at,
            ..
        } = &mut self.ws;
        let sym = self.symmetry.as_ref();
        let Halo {
            pos: ext_pos,
            vol: ext_vol,
            walls: ext_walls,
        } = &mut self.halo;
        let walls: &Walls<D> = match sym {
            None => &self.walls,
            Some(_) => ext_walls,
        };
        let keep_start_lists = sp.keep_start_lists;
        let mut refresh = |pos: &[Vector<D>], out: &mut NeighborList<D>, wout: &mut WallList<D>| {
            if sym.is_some() && verlet.stale(&domain, pos, radius, support) {
                // The ghosts are chosen at a rebinning, and their count is fixed within the
                // shifting: a fresh cell list here, the rebinning at the next refresh.
                let grid = CellGrid::build(&domain, pos, support)?;
                *out = NeighborList::build(&grid, &domain, pos, support);
            } else if keep_start_lists {
                // In the candidates' slots, one branch-free pass: the exact-size list
                // (`NeighborList::refine_compact`, two passes) saves 30 % of these lists' memory but made
                // the shifting of the Taylor–Green vortex 1.26–1.46 times slower
                // (docs/validation.md). In place, the flow's next stage refines into the list
                // handed over without reallocating.
                verlet.pairs_as(Refine::Slots, &domain, pos, radius, support, out)?;
            } else {
                // Alone in the shift (no ACS): lean, each pair's `dr` measured again where it
                // is read (12 bytes a pair instead of 36 in 3D; the 10⁶ cube's largest array).
                verlet.pairs_as(Refine::Lean, &domain, pos, radius, support, out)?;
            }
            *wout = WallList::build(&domain, pos, &walls.pos, support)?;
            Ok(())
        };
        let p = &mut self.particles;
        let n = p.len();
        let (info, total) = match sym {
            None => shifting::lniips(
                k,
                &domain,
                dx,
                &mut p.pos,
                &p.vol,
                walls,
                &mut refresh,
                sp,
                self.comm.as_ref(),
                before_shift,
                shift_scratch,
            )?,
            Some(g) => {
                let r = shifting::lniips_with_ghosts(
                    k,
                    &domain,
                    dx,
                    ext_pos,
                    ext_vol,
                    walls,
                    &mut refresh,
                    sp,
                    self.comm.as_ref(),
                    before_shift,
                    shift_scratch,
                    Some(g),
                )?;
                p.pos.copy_from_slice(&ext_pos[..n]);
                r
            }
        };
        if acs {
            let wall_terms =
                (!walls.is_empty()).then_some((&before_shift.wall, walls, self.params.acs_walls));
            // With the free-surface treatment, `lniips` left the constraint of the pre-shift
            // arrangement in `before_shift.surface` (None otherwise: the plain ACS).
            match sym {
                None => shifting::advection_correction_at(
                    &before_shift.fluid,
                    wall_terms,
                    k,
                    &total,
                    &rho,
                    &vel,
                    sp.acs_volume,
                    before_shift.surface.as_ref(),
                    p,
                ),
                Some(g) => {
                    // Over `[owned | ghost]`, of which the owned rows are kept.
                    let (mut mass, mut mom) = (p.mass.clone(), p.mom.clone());
                    g.push_scalars(&mut mass);
                    g.push_vectors(&mut mom);
                    let mut ext =
                        Particles::from_conserved(ext_pos.clone(), ext_vol.clone(), mass, mom);
                    shifting::advection_correction_at(
                        &before_shift.fluid,
                        wall_terms,
                        k,
                        &total,
                        &rho,
                        &vel,
                        sp.acs_volume,
                        before_shift.surface.as_ref(),
                        &mut ext,
                    );
                    p.vol.copy_from_slice(&ext.vol[..n]);
                    p.mass.copy_from_slice(&ext.mass[..n]);
                    p.mom.copy_from_slice(&ext.mom[..n]);
                }
            }
        }
        // After the ACS, whose exchanges are computed on the arrangement the flags belong to
        // (`shifting/surface_density.rs`).
        let (comm, rho0) = (self.comm.as_ref(), self.params.eos.rho0);
        let surface = before_shift.surface.as_ref();
        floor_surface(&mut self.ledger, comm, sp, surface, rho0, p);
        // The last refresh of `lniips` holds the lists of the final positions: `before_shift`
        // when it evaluated ∇C once (nothing moved) or kept no start lists, `shift_scratch`
        // otherwise. Hand them to
        // the next step's first stage; the ACS above was the last user of `before_shift`.
        let last = if info.history.len() == 1 || !sp.keep_start_lists {
            before_shift
        } else {
            shift_scratch
        };
        std::mem::swap(nl, &mut last.fluid);
        std::mem::swap(wl, &mut last.wall);
        *lists_at = Some((p.pos.clone(), self.walls.pos.clone()));
        if let Some(g) = sym.filter(|_| reflect) {
            // After the lists' positions are recorded: a reflected particle makes them stale.
            g.reflect_back(&mut p.pos, &mut p.mom);
        }
        Ok(info)
    }

    /// `L∞(∇C) = max h|∇C_i|` of the current arrangement.
    pub fn linf_gradc(&mut self) -> Result<f64, Error> {
        let g = self.concentration_gradients()?;
        Ok(self.comm.all_reduce_max(shifting::linf(self.params.h, &g)))
    }

    /// The particle with the largest `h|∇C_i|` over all ranks: its value and position (the
    /// first rank's on a tie).
    pub fn worst_gradc(&mut self) -> Result<(f64, Vector<D>), Error> {
        let g = self.concentration_gradients()?;
        let h = self.params.h;
        let (mut best, mut at) = (0.0, Vector::ZERO);
        for (i, v) in g.iter().enumerate() {
            if h * v.norm() > best {
                best = h * v.norm();
                at = self.particles.pos[i];
            }
        }
        let mut all = Vec::new();
        let mine: Vec<f64> = std::iter::once(best).chain(at.0).collect();
        self.comm.all_gather(&mine, &mut all);
        let row = all
            .chunks_exact(D + 1)
            .fold(&mine[..], |b, r| if r[0] > b[0] { r } else { b });
        at.0.copy_from_slice(&row[1..]);
        Ok((row[0], at))
    }

    /// Free-surface detection of the current arrangement ([`crate::free_surface`]): the flag
    /// and the outward normal of every particle, with `∇·r`, and the counts.
    ///
    /// The pairs come from a cell list built here at the kernel support, not from the Verlet
    /// candidates: rebinning those would move the next reorder and change the run, and a
    /// diagnostic must not.
    pub fn free_surface(
        &self,
        params: &free_surface::Params,
    ) -> Result<(Detection<D>, free_surface::Info), Error> {
        let support = self.support();
        // On ranks: `[owned | halo | ghost]`, the halo a support deep, its rows from their
        // owners, the ghosts' from their sources.
        let on_ranks = self
            .ranks
            .is_some()
            .then(|| self.rank_view(support + self.params.h));
        // With symmetry planes on one rank: ghosts chosen here, on a copy (a diagnostic
        // changes nothing).
        let ghosts = match on_ranks {
            Some(_) => None,
            None => self.symmetry.as_ref().map(|s| {
                let mut g = s.clone();
                let p = &self.particles;
                g.select(&p.pos, self.ghost_layer());
                let (mut pos, mut vol) = (Vec::new(), p.vol.clone());
                g.extend_positions(&p.pos, &mut pos);
                g.push_scalars(&mut vol);
                let walls = g.mirror_walls(&self.walls);
                (g, pos, vol, walls)
            }),
        };
        let (pos, vol, all_walls) = match (&ghosts, &on_ranks) {
            (Some((_, pos, vol, walls)), _) => (pos, vol, walls),
            (None, Some((_, pos, vol, g))) => {
                (pos, vol, g.as_ref().map_or(&self.walls, |(_, w)| w))
            }
            (None, None) => (&self.particles.pos, &self.particles.vol, &self.walls),
        };
        // On ranks the lists have rows for the owned particles only: the copies' rows are
        // their owners'.
        let rows = match on_ranks {
            Some(_) => self.particles.len(),
            None => pos.len(),
        };
        let domain = &self.domain;
        let mut lists = None;
        let built = CellGrid::build(domain, pos, support)
            .and_then(|grid| {
                let nl = NeighborList::build_rows(&grid, domain, pos, rows, support);
                Ok((
                    nl,
                    WallList::build(domain, &pos[..rows], &all_walls.pos, support)?,
                ))
            })
            .map(|l| lists = Some(l))
            .map_err(Error::from);
        // Every rank learns of a failed search before the detection's exchanges, which a
        // rank that stopped here would leave the others waiting in.
        self.agree(built)?;
        let (nl, wl) = lists.expect("every rank built its lists");
        let walls = (!all_walls.is_empty()).then_some((&wl, all_walls));
        let h = self.params.h;
        let mut out = Detection::default();
        let g = ghosts.as_ref().map(|(g, ..)| g);
        let comm = self.comm.as_ref();
        let copies = on_ranks
            .as_ref()
            .map(|(plan, _, _, g)| plan.copies(comm).with_ghosts(g.as_ref().map(|(g, _)| g)));
        let copies = copies.as_ref().map(|c| c as &dyn free_surface::Copies<D>);
        let mut info = match self.params.scheme.kernel {
            KernelChoice::WendlandC6 => {
                let k = WendlandC6::<D>::new(h);
                detect_surface(&nl, walls, &k, vol, params, g, copies, &mut out)?
            }
            KernelChoice::WendlandC2 => {
                let k = WendlandC2::<D>::new(h);
                detect_surface(&nl, walls, &k, vol, params, g, copies, &mut out)?
            }
        };
        if on_ranks.is_some() {
            info = info.summed(comm);
        }
        let n = self.particles.len();
        out.flag.truncate(n);
        out.normal.truncate(n);
        out.div_r.truncate(n);
        out.gamma.truncate(n);
        out.grad_c.truncate(n);
        Ok((out, info))
    }

    /// `∇C_i` of every particle (Eq. 9 with the wall terms, and the mirror ghosts of the
    /// symmetry planes).
    pub fn concentration_gradients(&mut self) -> Result<Vec<Vector<D>>, Error> {
        let (radius, support) = (self.candidate_radius(), self.support());
        let on_ranks = match self.ranks {
            Some(_) => Some(self.rank_view(support)),
            None => {
                self.refresh_halo()?;
                None
            }
        };
        let (pos, vol, all_walls) = match (&on_ranks, self.symmetry.is_some()) {
            (Some((_, pos, vol, ghosts)), _) => {
                (pos, vol, ghosts.as_ref().map_or(&self.walls, |(_, w)| w))
            }
            (None, false) => (&self.particles.pos, &self.particles.vol, &self.walls),
            (None, true) => (&self.halo.pos, &self.halo.vol, &self.halo.walls),
        };
        // After a shift on one rank without planes the workspace holds the lists of these very
        // positions (`lists_at`): no second list of that size (the 3D cube's peak memory).
        let current = on_ranks.is_none()
            && self.symmetry.is_none()
            && matches!(&self.ws.lists_at,
                Some((at, walls_at)) if *at == *pos && *walls_at == all_walls.pos);
        let (mut nl, mut wl) = (NeighborList::default(), WallList::default());
        if !current {
            if on_ranks.is_some() {
                let grid = CellGrid::build(&self.domain, pos, support)?;
                nl = NeighborList::build(&grid, &self.domain, pos, support);
            } else {
                self.ws
                    .verlet
                    .pairs(&self.domain, pos, radius, support, &mut nl)?;
            }
            wl = WallList::build(&self.domain, pos, &all_walls.pos, support)?;
        }
        let (nl, wl) = match current {
            true => (&self.ws.nl, &self.ws.wl),
            false => (&nl, &wl),
        };
        let walls = (!all_walls.is_empty()).then_some((wl, all_walls));
        let mut g = vec![Vector::ZERO; pos.len()];
        let h = self.params.h;
        match self.params.scheme.kernel {
            KernelChoice::WendlandC6 => {
                shifting::concentration_gradient(nl, walls, &WendlandC6::<D>::new(h), vol, &mut g)
            }
            KernelChoice::WendlandC2 => {
                shifting::concentration_gradient(nl, walls, &WendlandC2::<D>::new(h), vol, &mut g)
            }
        }
        g.truncate(self.particles.len());
        Ok(g)
    }

    fn restore(&mut self) {
        let p = &mut self.particles;
        p.pos.clone_from(&self.ws.pos0);
        p.vol.clone_from(&self.ws.vol0);
        p.mass.clone_from(&self.ws.mass0);
        p.mom.clone_from(&self.ws.mom0);
        if self.walls.moving() {
            self.walls.set_time(self.t);
        }
    }

    /// The first particle whose state is not finite or whose density left the band.
    fn first_invalid(&self) -> Option<(usize, String)> {
        let p = &self.particles;
        let (lo, hi) = self.params.density_band;
        let rho0 = self.params.eos.rho0;
        let bad = (0..p.len()).into_par_iter().find_first(|&i| {
            let r = p.rho(i) / rho0;
            !(p.pos[i].is_finite() && p.mom[i].is_finite() && p.vol[i] > 0.0 && r >= lo && r <= hi)
        })?;
        let r = p.rho(bad) / rho0;
        let what = if !(p.pos[bad].is_finite() && p.mom[bad].is_finite() && r.is_finite()) {
            "non-finite position, momentum or density".to_string()
        } else if p.vol[bad] <= 0.0 {
            format!("non-positive volume {:.3e}", p.vol[bad])
        } else {
            format!("density ratio ρ/ρ0 = {r:.4} outside the band [{lo}, {hi}]")
        };
        Some((bad, what))
    }

    /// The stage's fluid and wall pairs over the rows of the stage (`[owned | ghost]` with
    /// symmetry planes, `[owned | halo]` on several ranks, the owned otherwise).
    fn stage_lists(&mut self, rebinned: bool, radius: f64, support: f64) -> Result<(), Error> {
        let p = &self.particles;
        let ws = &mut self.ws;
        let (pos, walls) = match (&self.symmetry, self.ranks.is_some()) {
            (None, false) => (&p.pos, &self.walls),
            (None, true) => (&self.halo.pos, &self.walls),
            (Some(_), _) => (&self.halo.pos, &self.halo.walls),
        };
        // The shifting ends with a refresh of the lists at the final positions (the same
        // `pairs` call on the same input, hence the same lists): reuse them once.
        let cached = ws.lists_at.take();
        // A lean list (a shift without ACS) serves the shifting, not the flow.
        let current = !rebinned
            && ws.nl.stores_geometry()
            && matches!(cached,
            Some((at, walls_at)) if at == p.pos && walls_at == self.walls.pos);
        if !current {
            ws.verlet
                .pairs(&self.domain, pos, radius, support, &mut ws.nl)?;
            // On ranks the rows are the owned particles' (`refresh_rank_halo`).
            let rows = match self.ranks {
                Some(_) => &pos[..p.len()],
                None => &pos[..],
            };
            ws.wl = WallList::build(&self.domain, rows, &walls.pos, support)?;
        }
        Ok(())
    }

    /// A neighbour search's non-finite position as the instability of the particle there
    /// (its state at the start of the step), when it is one this rank owns.
    fn located(&self, e: Error) -> Error {
        match e {
            Error::Neighbors(neighbors::Error::NonFinitePosition { index })
                if index < self.particles.len() =>
            {
                Error::Unstable {
                    t: self.t,
                    step: self.step + 1,
                    id: self.particles.id[index],
                    pos: self
                        .ws
                        .pos0
                        .get(index)
                        .map_or_else(|| self.particles.pos[index].0.to_vec(), |x| x.0.to_vec()),
                    what: "non-finite position within the step".into(),
                }
            }
            e => e,
        }
    }

    /// Evaluates the right-hand side at the current particle state and time `t` (walls placed
    /// by their motion) into the workspace: neighbours, primitives, gradients, fluxes, gravity.
    fn rhs(&mut self, t: f64) -> Result<(), Error> {
        let t0 = std::time::Instant::now();
        let (radius, support) = (self.candidate_radius(), self.support());
        if self.walls.moving() {
            self.walls.set_time(t);
        }
        let on_ranks = self.ranks.is_some();
        let rebinned = match on_ranks {
            true => self.refresh_rank_halo()?,
            false => self.refresh_halo()?,
        };
        let built = self.stage_lists(rebinned, radius, support);
        match on_ranks {
            // Every rank takes the step's branch together; a non-finite position is
            // reported by its owner (in whose rows it is too).
            true => self.agree(match built.map_err(|e| self.located(e)) {
                Err(Error::Neighbors(_)) => Ok(()),
                r => r,
            })?,
            false => built?,
        }
        let p = &self.particles;
        let ws = &mut self.ws;
        let sym = self.symmetry.as_ref();
        let pos = match (sym, on_ranks) {
            (None, false) => &p.pos,
            _ => &self.halo.pos,
        };
        let plan = self.ranks.as_ref().and_then(|r| r.halo.as_ref());
        let comm = self.comm.as_ref();
        self.pairs_last_stage = ws.nl.pairs();
        self.timings.neighbors += t0.elapsed().as_secs_f64();
        let n = p.len();
        let next = pos.len();
        ws.rho.resize(n, 0.0);
        ws.vel.resize(n, Vector::ZERO);
        ws.rho
            .par_iter_mut()
            .zip(ws.vel.par_iter_mut())
            .enumerate()
            .for_each(|(i, (r, v))| {
                *r = p.rho(i);
                *v = p.vel(i);
            });
        // The halo's from their owners, then the ghosts' from their sources (owned or halo).
        if let Some(plan) = plan {
            ws.rho.resize(n + plan.len(), 0.0);
            ws.vel.resize(n + plan.len(), Vector::ZERO);
            plan.fill_scalars(comm, &mut ws.rho);
            plan.fill_vectors(comm, &mut ws.vel);
        }
        if let Some(g) = sym {
            g.push_scalars(&mut ws.rho);
            g.push_vectors(&mut ws.vel);
        }
        debug_assert_eq!(ws.rho.len(), next);
        ws.grad_rho.resize(next, Vector::ZERO);
        ws.grad_vel.resize(next, Matrix::ZERO);
        ws.l_inv.resize(next, Matrix::ZERO);
        if let Some(hs) = &self.hydrostatic {
            // Gravity lies along the planes, so the reference is mirror-symmetric.
            ws.a_h.resize(next, 0.0);
            ws.rho_h.resize(next, 0.0);
            ws.rho_dev.resize(next, 0.0);
            ws.a_h
                .par_iter_mut()
                .zip(ws.rho_h.par_iter_mut())
                .zip(ws.rho_dev.par_iter_mut())
                .enumerate()
                .for_each(|(i, ((a, rh), dev))| {
                    *a = hs.potential(pos[i]);
                    *rh = hs.density_at(*a);
                    *dev = ws.rho[i] - *rh;
                });
        }
        ws.dvol.resize(next, 0.0);
        ws.dmass.resize(next, 0.0);
        ws.dmom.resize(next, Vector::ZERO);
        let s = self.params.scheme;
        match s.kernel {
            KernelChoice::WendlandC6 => self.rhs_kernel(&WendlandC6::<D>::new(self.params.h)),
            KernelChoice::WendlandC2 => self.rhs_kernel(&WendlandC2::<D>::new(self.params.h)),
        }
        if s.volume_closure {
            self.close_volume();
        }
        let g = self.params.gravity;
        if let Some(hs) = &self.hydrostatic {
            // Well-balanced form: gravity on the departure from the reference's mass.
            let p = &self.particles;
            let gh = hs.g;
            self.ws
                .dmom
                .par_iter_mut()
                .zip(p.mass.par_iter())
                .zip(p.vol.par_iter().zip(self.ws.rho_h.par_iter()))
                .for_each(|((q, m), (w, rh))| *q += g * *m - gh * (w * rh));
        } else if g.norm2() > 0.0 {
            let p = &self.particles;
            self.ws
                .dmom
                .par_iter_mut()
                .zip(p.mass.par_iter())
                .for_each(|(q, m)| *q += g * *m);
        }
        Ok(())
    }

    /// Volume closure (`scheme.volume_closure`): in a domain filled with fluid (periodic, or
    /// closed by walls) `Σ ω_i` is the domain's measure at all times, but the discrete volume
    /// rate `Σ_i dω_i/dt = −2 Σ_i ω_i v_i·∇C_i` (Eq. 1) is not zero: on the shifted,
    /// flow-deformed arrangement it is a steady bias whose size is set by the shifting
    /// threshold and does not fall with Δ (docs/validation.md), and through the stiff EOS
    /// it becomes a growing mean-pressure error. The closure removes the mean rate,
    /// `dω_i/dt −= ω_i (Σ_j dω_j/dt)/(Σ_j ω_j)`, which leaves every local volume rate's
    /// deviation from the mean unchanged and keeps the total volume constant. Sums are in
    /// particle order, so the result does not depend on the thread count.
    fn close_volume(&mut self) {
        let ws = &mut self.ws;
        let vol = &self.particles.vol;
        let n = vol.len();
        let mut v = [ws.dvol[..n].iter().sum::<f64>(), vol.iter().sum::<f64>()];
        self.comm.all_reduce_sum(&mut v);
        let rate = v[0] / v[1];
        ws.dvol
            .par_iter_mut()
            .zip(vol.par_iter())
            .for_each(|(dw, w)| *dw -= w * rate);
    }

    fn rhs_kernel<K: Kernel<D>>(&mut self, k: &K) {
        let s = self.params.scheme;
        match s.riemann {
            RiemannChoice::Pvrs => self.rhs_riemann(k, &Pvrs),
            RiemannChoice::LowDissipation => self.rhs_riemann(
                k,
                &LowDissipationPvrs {
                    eta: s.eta,
                    beta_min: s.beta_min,
                },
            ),
        }
    }

    fn rhs_riemann<K: Kernel<D>, R: RiemannSolver>(&mut self, k: &K, r: &R) {
        match self.params.scheme.limiter {
            LimiterChoice::Minmod => self.rhs_full(k, r, &Minmod),
            LimiterChoice::VanAlbada => self.rhs_full(k, r, &VanAlbada),
            LimiterChoice::None => self.rhs_full(k, r, &Unlimited),
            LimiterChoice::FirstOrder => self.rhs_full(k, r, &FirstOrder),
        }
    }

    fn rhs_full<K: Kernel<D>, R: RiemannSolver, L: Limiter>(&mut self, k: &K, r: &R, l: &L) {
        let t0 = std::time::Instant::now();
        let ws = &mut self.ws;
        let n = self.particles.len();
        let sym = self.symmetry.as_ref();
        let plan = self.ranks.as_ref().and_then(|r| r.halo.as_ref());
        let comm = self.comm.as_ref();
        let (vol, walls) = match (sym, plan) {
            (None, None) => (&self.particles.vol, &self.walls),
            (None, Some(_)) => (&self.halo.vol, &self.walls),
            (Some(_), _) => (&self.halo.vol, &self.halo.walls),
        };
        let s = self.params.scheme;
        let prescribed: Vec<bool> = walls
            .groups
            .iter()
            .map(|g| g.slip == Slip::NoSlip && self.params.nu > 0.0)
            .collect();
        let no_slip = (!ws.wl.is_empty() && prescribed.iter().any(|&b| b)).then_some((
            &ws.wl,
            walls,
            &prescribed[..],
        ));
        let corrected = s.correction == GradientCorrection::Symmetric;
        if s.limiter != LimiterChoice::FirstOrder
            || s.volume == VolumeRate::Renormalised
            || corrected
        {
            // Well-balanced form: the slope of the departure from the hydrostatic state.
            let rho_slope = match self.hydrostatic {
                Some(_) => &ws.rho_dev,
                None => &ws.rho,
            };
            // The owned rows; a ghost's are its source's, reflected.
            renormalised_gradients_and_matrices(
                &ws.nl,
                no_slip,
                k,
                vol,
                rho_slope,
                &ws.vel,
                &mut ws.grad_rho[..n],
                &mut ws.grad_vel[..n],
                corrected.then_some(&mut ws.l_inv[..n]),
                (!ws.wl.is_empty()).then_some(&ws.wl),
            );
            if let Some(plan) = plan {
                // A halo row's are its owner's, whose support is whole.
                plan.fill_vectors(comm, &mut ws.grad_rho);
                plan.fill_matrices(comm, &mut ws.grad_vel);
                if corrected {
                    plan.fill_matrices(comm, &mut ws.l_inv);
                }
            }
            if let Some(g) = sym {
                // Then a ghost's, its source's (owned or halo), reflected.
                g.fill_vectors(&mut ws.grad_rho);
                g.fill_matrices(&mut ws.grad_vel);
                if corrected {
                    g.fill_matrices(&mut ws.l_inv);
                }
            }
        }
        let t1 = std::time::Instant::now();
        self.timings.gradients += (t1 - t0).as_secs_f64();
        let params = FluxParams {
            eos: self.params.eos,
            mu: self.params.eos.rho0 * self.params.nu,
            h: self.params.h,
            renormalised_divergence: s.volume == VolumeRate::Renormalised,
        };
        let fields = FluxFields {
            vol,
            rho: &ws.rho,
            vel: &ws.vel,
            grad_rho: &ws.grad_rho,
            grad_vel: &ws.grad_vel,
            l_inv: corrected.then_some(&ws.l_inv[..]),
            hydrostatic: self.hydrostatic.as_ref().map(|hs| HydrostaticFields {
                state: hs,
                potential: &ws.a_h[..],
                density: &ws.rho_h[..],
            }),
        };
        let out = FluxOutput {
            dvol: &mut ws.dvol,
            dmass: &mut ws.dmass,
            dmom: &mut ws.dmom,
        };
        ale_fluid_fluxes(&ws.nl, k, r, l, &params, &fields, out);
        if !walls.is_empty() {
            let rho_slope = match self.hydrostatic {
                Some(_) => &ws.rho_dev,
                None => &ws.rho,
            };
            let bounded = s.wall_extrapolation == WallExtrapolation::Bounded;
            if bounded {
                neighbour_spread(&ws.nl, Some(&ws.wl), rho_slope, &ws.vel, n, &mut ws.spread);
            }
            // Owned rows only: the ghosts' wall terms are their sources' (reflected).
            ws.stage_forces = ale_wall_fluxes(
                &ws.wl,
                walls,
                k,
                r,
                l,
                s.wall_pressure,
                &params,
                &fields,
                bounded.then_some(&ws.spread[..]),
                &mut ws.dvol[..n],
                &mut ws.dmom[..n],
            );
            if let Some(g) = sym {
                // The force on a real element is the owned particles' plus the ghosts', and a
                // ghost's on a real element is the mirror of its source's on the element's
                // image: fold each image group's force back onto its group, reflected.
                let groups = self.walls.groups.len();
                for m in 1..ws.stage_forces.len() / groups.max(1) {
                    let r = g.subset_reflection(m);
                    for k in 0..groups {
                        let f = ws.stage_forces[m * groups + k];
                        ws.stage_forces[k].pressure += r.mul_vec(&f.pressure);
                        ws.stage_forces[k].viscous += r.mul_vec(&f.viscous);
                    }
                }
                ws.stage_forces.truncate(groups);
            }
            if plan.is_some() {
                // Each rank's owned particles' share, summed in rank order.
                let mut f: Vec<f64> = ws
                    .stage_forces
                    .iter()
                    .flat_map(|g| g.pressure.0.into_iter().chain(g.viscous.0))
                    .collect();
                comm.all_reduce_sum(&mut f);
                for (g, c) in ws.stage_forces.iter_mut().zip(f.chunks_exact(2 * D)) {
                    g.pressure.0.copy_from_slice(&c[..D]);
                    g.viscous.0.copy_from_slice(&c[D..]);
                }
            }
        }
        self.timings.fluxes += t1.elapsed().as_secs_f64();
    }
}

/// The density floor at a free surface (`sp.surface_density`, nothing with `Free`) over the
/// owned rows of `p` (the first `p.len()` of `surface`'s rows), after the ACS of a shifting
/// call, booked in `ledger`: the count and volume summed over the ranks in one reduction
/// (collective: every rank calls it, with or without a surface).
fn floor_surface<const D: usize>(
    ledger: &mut Ledger,
    comm: &dyn Communicator,
    sp: &shifting::Params,
    surface: Option<&shifting::Surface<D>>,
    rho0: f64,
    p: &mut Particles<D>,
) {
    if sp.surface_density != shifting::SurfaceDensity::Floor {
        return;
    }
    let slack = sp.surface_density_slack;
    let (count, volume) = surface.map_or((0, 0.0), |s| {
        shifting::floor_surface_density(s, rho0, slack, &p.mass, &mut p.vol)
    });
    let mut booked = [count as f64, volume];
    comm.all_reduce_sum(&mut booked);
    ledger.surface_floored += booked[0] as u64;
    ledger.surface_floor_volume += booked[1];
}
