//! Particle populations that change during a run: before-step actions that remove particles
//! (outlets, the open faces of the box) or insert them (inlets), and the mass ledger that
//! accounts for what crossed.
//!
//! Every change goes through [`Particles::retain`] and [`Particles::append`], which act on
//! all particle arrays at once, and happens at the start of a step (or between steps through
//! [`crate::solver::Simulation::insert`] and [`crate::solver::Simulation::retain`]), before
//! the neighbour search: the solver then drops every cache keyed on the particle count or
//! order, so that the step sees the new population as a fresh simulation would. Removal at
//! the step start, with the mass taken out booked at once, is how salva's fluid world and
//! SPHinXsys' disposers treat outflow as well.

use crate::checkpoint::{SectionReader, SectionWriter};
use crate::domain::Domain;
use crate::eos::Tait;
use crate::math::Vector;
use crate::particles::{IdsExhausted, Particles};

/// What one change of the population did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Change {
    /// Particles appended.
    pub inserted: u64,
    /// Particles removed.
    pub removed: u64,
    /// Their mass, summed in storage order.
    pub mass_in: f64,
    /// Mass of the removed particles, summed in storage order.
    pub mass_out: f64,
    /// Momentum `Σ m v` of the appended particles (x, y, z; z is 0 in 2D), in storage order.
    pub momentum_in: [f64; 3],
    /// Momentum of the removed particles.
    pub momentum_out: [f64; 3],
}

impl Change {
    /// True when no particle was added or removed.
    pub fn is_empty(&self) -> bool {
        self.inserted == 0 && self.removed == 0
    }

    /// The sum of two changes.
    pub fn and(self, o: Change) -> Change {
        Change {
            inserted: self.inserted + o.inserted,
            removed: self.removed + o.removed,
            mass_in: self.mass_in + o.mass_in,
            mass_out: self.mass_out + o.mass_out,
            momentum_in: add3(self.momentum_in, o.momentum_in),
            momentum_out: add3(self.momentum_out, o.momentum_out),
        }
    }
}

/// Why a population change failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// No id left for new particles.
    #[error(transparent)]
    Ids(#[from] IdsExhausted),
    /// An action refused to run (its own reason).
    #[error("population action {action}: {what}")]
    Action {
        /// [`PopulationAction::name`].
        action: String,
        /// What went wrong.
        what: String,
    },
}

/// Where and when a before-step action runs.
#[derive(Clone, Copy, Debug)]
pub struct StepStart<'a, const D: usize> {
    /// Time at the start of the step.
    pub t: f64,
    /// Length of the step about to be taken (an inlet emits what flows in during it).
    pub dt: f64,
    /// The box and its periodicity.
    pub domain: &'a Domain<D>,
}

/// A change of the population run at the start of every step, before the neighbour search.
///
/// Actions change the particles only through [`remove`] and [`insert`] (or
/// [`Particles::retain`] / [`Particles::append`]) and report what they did; the solver books
/// it in its [`Ledger`]. An action with state that decides later steps (an emitter's
/// accumulated mass, a schedule) writes it in [`Self::save`], so that a restart continues
/// it bit for bit. `Send + Sync` keeps [`crate::solver::Simulation`] shareable across
/// threads, as it was before it held actions.
pub trait PopulationAction<const D: usize>: Send + Sync + CloneAction<D> {
    /// A short name, stored in checkpoints so that a file is not restored into another list
    /// of actions.
    fn name(&self) -> &str;
    /// Changes `particles` at the start of a step; returns what changed.
    fn apply(&mut self, at: &StepStart<D>, particles: &mut Particles<D>) -> Result<Change, Error>;
    /// Writes the state that decides later steps.
    fn save(&self, s: &mut SectionWriter);
    /// Restores what [`Self::save`] wrote.
    fn load(&mut self, r: &mut SectionReader) -> Result<(), String>;
    /// The wall group that is this action's face (an inlet's), if any: the solver places
    /// its elements by [`Self::face_lags`] after every [`Self::apply`] and after a restart.
    fn face_group(&self) -> Option<u16> {
        None
    }
    /// The lag of each element of [`Self::face_group`], in order
    /// ([`crate::walls::Walls::set_lags`]).
    fn face_lags(&self) -> &[f64] {
        &[]
    }
    /// True when [`Self::end_step`] wants the face's pressure.
    fn reads_face_pressure(&self) -> bool {
        false
    }
    /// Called at the end of every step, where [`Self::reads_face_pressure`], with the
    /// kernel-averaged wall pressure `p*` and the fluid fraction `Γ` at each element of
    /// [`Self::face_group`], in order
    /// ([`crate::wall_pressure::element_pressures_from_pairs`]).
    fn end_step(&mut self, _face: &[(f64, f64)]) {}
}

/// A copy of an action behind a box: what a gathered copy of a distributed simulation
/// carries into its outputs (the actions' state is part of every checkpoint). Every `Clone`
/// action has it.
pub trait CloneAction<const D: usize> {
    /// A boxed copy of the action, its state included.
    fn clone_box(&self) -> Box<dyn PopulationAction<D>>;
}

impl<const D: usize, T: PopulationAction<D> + Clone + 'static> CloneAction<D> for T {
    fn clone_box(&self) -> Box<dyn PopulationAction<D>> {
        Box::new(self.clone())
    }
}

/// `a + b`, component by component.
fn add3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `Σ m_i v_i` over the particles with `pick(i)`, in storage order, padded to three components.
fn momentum<const D: usize>(particles: &Particles<D>, pick: impl Fn(usize) -> bool) -> [f64; 3] {
    let mut s = [0.0; 3];
    for (i, m) in particles.mom.iter().enumerate() {
        if pick(i) {
            for a in 0..D {
                s[a] += m.0[a];
            }
        }
    }
    s
}

/// Removes the particles without `keep[i]`, booking their mass and momentum (summed in
/// storage order).
pub fn remove<const D: usize>(particles: &mut Particles<D>, keep: &[bool]) -> Change {
    assert_eq!(keep.len(), particles.len(), "one flag per particle");
    let mass_out = particles
        .mass
        .iter()
        .zip(keep)
        .filter(|(_, &k)| !k)
        .map(|(m, _)| m)
        .sum();
    let momentum_out = momentum(particles, |i| !keep[i]);
    let removed = particles.retain(keep) as u64;
    Change {
        removed,
        mass_out,
        momentum_out,
        ..Change::default()
    }
}

/// Appends `new` with fresh ids, booking its mass and momentum (summed in storage order).
/// This is the primitive an inlet emits through.
pub fn insert<const D: usize>(
    particles: &mut Particles<D>,
    new: &Particles<D>,
) -> Result<Change, Error> {
    particles.append(new)?;
    Ok(Change {
        inserted: new.len() as u64,
        mass_in: new.total_mass(),
        momentum_in: momentum(new, |_| true),
        ..Change::default()
    })
}

/// True when `x` lies in `[lo, hi)` on every axis. A non-finite coordinate counts as inside,
/// so that a particle that blew up is kept for the solver's validity check to report rather
/// than being booked as outflow.
fn inside<const D: usize>(x: &Vector<D>, lo: &Vector<D>, hi: &Vector<D>) -> bool {
    (0..D).all(|a| !(x.0[a] < lo.0[a] || x.0[a] >= hi.0[a]))
}

/// Removes the particles outside the box `[lo, hi)`: the open faces of the domain (see
/// [`Self::domain`]) or any smaller box that the fluid must stay in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RemoveOutside<const D: usize> {
    /// Lower corner (−∞ on an unbounded axis).
    pub lo: Vector<D>,
    /// Upper corner (+∞ on an unbounded axis).
    pub hi: Vector<D>,
}

impl<const D: usize> RemoveOutside<D> {
    /// Keeps the particles in `[lo, hi)`.
    pub fn new(lo: Vector<D>, hi: Vector<D>) -> Self {
        Self { lo, hi }
    }

    /// The domain's non-periodic faces: a particle that crosses one has left the box. The
    /// periodic axes are unbounded (positions are wrapped there).
    pub fn domain(domain: &Domain<D>) -> Self {
        let (mut lo, mut hi) = (domain.lo, domain.hi);
        for a in 0..D {
            if domain.periodic[a] {
                lo.0[a] = f64::NEG_INFINITY;
                hi.0[a] = f64::INFINITY;
            }
        }
        Self { lo, hi }
    }
}

/// Stateless: the box is part of the case.
impl<const D: usize> PopulationAction<D> for RemoveOutside<D> {
    fn name(&self) -> &str {
        "remove_outside"
    }

    fn apply(&mut self, _: &StepStart<D>, particles: &mut Particles<D>) -> Result<Change, Error> {
        let keep: Vec<bool> = particles
            .pos
            .iter()
            .map(|x| inside(x, &self.lo, &self.hi))
            .collect();
        if keep.iter().all(|&k| k) {
            return Ok(Change::default());
        }
        Ok(remove(particles, &keep))
    }

    fn save(&self, _: &mut SectionWriter) {}

    fn load(&mut self, _: &mut SectionReader) -> Result<(), String> {
        Ok(())
    }
}

/// Removes the particles inside the box `[lo, hi)`: an outlet region inside a periodic or
/// walled domain (a buffer the flow runs into).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RemoveInside<const D: usize> {
    /// Lower corner.
    pub lo: Vector<D>,
    /// Upper corner.
    pub hi: Vector<D>,
}

/// Stateless: the box is part of the case.
impl<const D: usize> PopulationAction<D> for RemoveInside<D> {
    fn name(&self) -> &str {
        "remove_inside"
    }

    fn apply(&mut self, _: &StepStart<D>, particles: &mut Particles<D>) -> Result<Change, Error> {
        let keep: Vec<bool> = particles
            .pos
            .iter()
            .map(|x| !(x.is_finite() && inside(x, &self.lo, &self.hi)))
            .collect();
        if keep.iter().all(|&k| k) {
            return Ok(Change::default());
        }
        Ok(remove(particles, &keep))
    }

    fn save(&self, _: &mut SectionWriter) {}

    fn load(&mut self, _: &mut SectionReader) -> Result<(), String> {
        Ok(())
    }
}

/// Appends given batches of particles, each at the first step that starts at or after its
/// time: [`insert`] on a schedule, the building block of an inlet and of tests that change the
/// population mid-run.
#[derive(Clone, Debug, Default)]
pub struct Insert<const D: usize> {
    batches: Vec<(f64, Particles<D>)>,
    /// Batches appended so far (the schedule's position, saved in checkpoints).
    done: usize,
}

impl<const D: usize> Insert<D> {
    /// The schedule `(time, particles)`, in any order (sorted here by time, stably).
    pub fn new(mut batches: Vec<(f64, Particles<D>)>) -> Self {
        batches.sort_by(|a, b| a.0.total_cmp(&b.0));
        Self { batches, done: 0 }
    }

    /// Batches appended so far.
    pub fn done(&self) -> usize {
        self.done
    }
}

/// State: how many batches were appended (the batches themselves are part of the case).
impl<const D: usize> PopulationAction<D> for Insert<D> {
    fn name(&self) -> &str {
        "insert"
    }

    fn apply(&mut self, at: &StepStart<D>, particles: &mut Particles<D>) -> Result<Change, Error> {
        let mut change = Change::default();
        while let Some((t, batch)) = self.batches.get(self.done) {
            if *t > at.t {
                break;
            }
            change = change.and(insert(particles, batch)?);
            self.done += 1;
        }
        Ok(change)
    }

    fn save(&self, s: &mut SectionWriter) {
        s.u64(self.batches.len() as u64);
        s.u64(self.done as u64);
    }

    fn load(&mut self, r: &mut SectionReader) -> Result<(), String> {
        let (n, done) = (r.u64()?, r.u64()?);
        if n != self.batches.len() as u64 || done > n {
            return Err(format!(
                "insert: {done} of {n} batches done, this run schedules {}",
                self.batches.len()
            ));
        }
        self.done = done as usize;
        Ok(())
    }
}

/// Cumulative mass and particle counts that entered and left, and the mass at the start:
/// `mass_in − mass_out − (mass_now − initial_mass)` is zero to round-off when the scheme
/// conserves mass between changes (the fluid fluxes do, pair by pair; the ACS with the
/// paper's wall terms does not, by design). The momentum carried in and out gives the
/// momentum balance of an open flow: the force of the fluid on the walls is
/// `(P_in − P_out) − ΔP_fluid` over the time, less the other forces on the fluid.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Ledger {
    /// Particles at the start.
    pub initial_count: u64,
    /// Mass at the start.
    pub initial_mass: f64,
    /// Particles inserted.
    pub inserted: u64,
    /// Particles removed.
    pub removed: u64,
    /// Mass inserted.
    pub mass_in: f64,
    /// Mass removed.
    pub mass_out: f64,
    /// Momentum inserted (x, y, z; NaN when continued from a checkpoint older than format
    /// 5, which did not keep it).
    pub momentum_in: [f64; 3],
    /// Momentum removed.
    pub momentum_out: [f64; 3],
    /// Particles put back in front of a wall they crossed within a step
    /// ([`crate::walls::return_crossings`]; zero when continued from a checkpoint older than
    /// format 6, which did not count them).
    pub wall_returns: u64,
    /// Shifts undone because they crossed a wall ([`crate::walls::hold_shifts`]; format 6 on,
    /// as `wall_returns`).
    pub shift_holds: u64,
    /// Particles whose volume the density floor at a free surface lowered, counted once per
    /// shifting call ([`crate::shifting::floor_surface_density`]; format 7 on, zero before).
    pub surface_floored: u64,
    /// The volume the floor took from them: what a sheet thinner than the kernel would have
    /// lost by thinning, which the continuity equation does not see (format 7 on).
    pub surface_floor_volume: f64,
}

impl Ledger {
    /// A ledger starting from `particles`.
    pub fn start<const D: usize>(particles: &Particles<D>) -> Self {
        Self {
            initial_count: particles.len() as u64,
            initial_mass: particles.total_mass(),
            ..Self::default()
        }
    }

    /// Books a change.
    pub fn book(&mut self, c: &Change) {
        self.inserted += c.inserted;
        self.removed += c.removed;
        self.mass_in += c.mass_in;
        self.mass_out += c.mass_out;
        self.momentum_in = add3(self.momentum_in, c.momentum_in);
        self.momentum_out = add3(self.momentum_out, c.momentum_out);
    }

    pub(crate) fn save(&self, s: &mut SectionWriter) {
        s.u64(self.initial_count);
        s.f64(self.initial_mass);
        s.u64(self.inserted);
        s.u64(self.removed);
        s.f64(self.mass_in);
        s.f64(self.mass_out);
        for v in self.momentum_in.iter().chain(&self.momentum_out) {
            s.f64(*v);
        }
        s.u64(self.wall_returns);
        s.u64(self.shift_holds);
        s.u64(self.surface_floored);
        s.f64(self.surface_floor_volume);
    }

    pub(crate) fn load(r: &mut SectionReader) -> Result<Self, String> {
        Ok(Self {
            initial_count: r.u64()?,
            initial_mass: r.f64()?,
            inserted: r.u64()?,
            removed: r.u64()?,
            mass_in: r.f64()?,
            mass_out: r.f64()?,
            momentum_in: momentum3(r)?,
            momentum_out: momentum3(r)?,
            wall_returns: if r.version() < 6 { 0 } else { r.u64()? },
            shift_holds: if r.version() < 6 { 0 } else { r.u64()? },
            surface_floored: if r.version() < 7 { 0 } else { r.u64()? },
            surface_floor_volume: if r.version() < 7 { 0.0 } else { r.f64()? },
        })
    }
}

/// Three momentum components of a ledger (format 5 on; NaN before: unknown).
fn momentum3(r: &mut SectionReader) -> Result<[f64; 3], String> {
    if r.version() < 5 {
        return Ok([f64::NAN; 3]);
    }
    Ok([r.f64()?, r.f64()?, r.f64()?])
}

/// The whole domain's mass account (see [`crate::solver::Simulation::mass_balance`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MassBalance {
    /// Mass at the start.
    pub initial: f64,
    /// Mass inserted.
    pub mass_in: f64,
    /// Mass removed.
    pub mass_out: f64,
    /// Mass now.
    pub now: f64,
}

impl MassBalance {
    /// `mass_in − mass_out − (now − initial)`: zero to round-off when only population
    /// changes move mass in or out.
    pub fn error(&self) -> f64 {
        self.mass_in - self.mass_out - (self.now - self.initial)
    }
}

/// One face element of an inlet.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InletFace<const D: usize> {
    /// Centre of the element.
    pub pos: Vector<D>,
    /// Its area (length in 2D).
    pub area: f64,
}

/// An inlet's emitter and the piston its face is. The fluid that enters through face element
/// `f` (area `s_f`) fills a slab behind it; when the slab holds a particle's volume `Δ^D`,
/// i.e. is `Δ^D/s_f` thick, a particle of that volume (velocity `U(t)` along the inflow) is
/// emitted at the slab's centre and the element moves back by the slab. The element thus
/// sits at the front of the fluid that has entered and is not yet a particle, `X(t) − lag_f`
/// ahead of its reference position ([`crate::walls::inflow_distance`] `X`,
/// [`crate::walls::Walls::set_lags`]), and moves with the inflow in between: the support
/// of the first particles stays closed by it at all times. (A face that stays where it is
/// leaves a gap under the rows that grows from Δ/2 to 3Δ/2 between emissions; its boundary
/// integral does not see the gap, so under a back pressure `p` the first rows feel a force
/// of order `p` per row: a channel fed at `p0 = 0.05 ρ0c0²` lost half its pressure at the
/// face (`crates/alesph/tests/inlet_density.rs`).) Mass in is the emitted mass, exactly; what
/// has entered and is not yet emitted is [`Inlet::held`]. The lags and the faces' densities
/// are the state a restart needs.
///
/// The face's momentum effect is the wall group of the same elements with
/// [`crate::walls::Motion::Inflow`]: the partial Riemann problem between the interior state
/// and an exterior state whose velocity is imposed (the inflow), which for the PVRS is the
/// mirror problem against a wall moving with the inflow, `p* = p_L + ρ_L c_L (v_L − U)·n`.
/// The exterior density is what that problem leaves free. With [`InletDensity::Riemann`]
/// it is the one on the outgoing characteristic, `ρ_e = ρ(p*)` through the equation of
/// state, with `p*` the face element's kernel-averaged interface pressure at the end of the
/// last step where the face has fluid within its support (`Γ ≥` [`WET_FRACTION`]; the
/// case's inlet pressure elsewhere): the emitted particles then carry the pressure the face
/// exchanges with the fluid. With [`InletDensity::Prescribed`] `ρ_e` is the case's inlet
/// pressure through the equation of state at every face and step.
#[derive(Clone, Debug, PartialEq)]
pub struct Inlet<const D: usize> {
    /// Name (checkpoints name the action `inlet NAME`).
    pub name: String,
    /// The wall group of the face, whose elements are `faces` in order.
    pub group: u16,
    /// The face elements.
    pub faces: Vec<InletFace<D>>,
    /// Unit direction into the fluid.
    pub direction: Vector<D>,
    /// Inflow speed once ramped.
    pub speed: f64,
    /// Ramp duration (see [`crate::walls::inflow_speed`]).
    pub ramp: f64,
    /// How the exterior density is set.
    pub density: InletDensity,
    /// Exterior density at the case's inlet pressure (every face's with
    /// [`InletDensity::Prescribed`], a dry face's otherwise).
    pub rho: f64,
    /// Lattice spacing Δ (particle volume Δ^D).
    pub dx: f64,
    /// The equation of state that turns a face's `p*` into its density.
    eos: Tait,
    /// Length of fluid each face has turned into particles.
    lag: Vec<f64>,
    /// Each face's exterior density for the next emission.
    face_rho: Vec<f64>,
    label: String,
}

/// How an inlet's exterior density is set (case key `inlets.density`): see [`Inlet`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InletDensity {
    /// From the face's partial Riemann problem (the outgoing characteristic).
    Riemann,
    /// The case's inlet pressure through the equation of state.
    #[default]
    Prescribed,
}

/// Fluid fraction `Γ = Σ_i ω_i W` at a face element above which its `p*` sets the face's
/// density (a flat face with full support has `Γ ≈ ½`).
pub const WET_FRACTION: f64 = 0.25;

impl<const D: usize> Inlet<D> {
    /// An inlet whose face is the wall group `group` (elements `faces`, in order), nothing
    /// emitted yet, at the density of the inlet pressure `pressure`
    /// ([`InletDensity::Prescribed`]; see [`Self::with_density`]).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        name: &str,
        group: u16,
        faces: Vec<InletFace<D>>,
        direction: Vector<D>,
        speed: f64,
        ramp: f64,
        eos: Tait,
        pressure: f64,
        dx: f64,
    ) -> Self {
        let n = faces.len();
        let rho = eos.density(pressure);
        Self {
            name: name.to_string(),
            group,
            faces,
            direction,
            speed,
            ramp,
            density: InletDensity::Prescribed,
            rho,
            dx,
            eos,
            lag: vec![0.0; n],
            face_rho: vec![rho; n],
            label: format!("inlet {name}"),
        }
    }

    /// The same inlet with its exterior density set by `density`.
    pub fn with_density(mut self, density: InletDensity) -> Self {
        self.density = density;
        self
    }

    /// Each face's exterior density for the next emission.
    pub fn face_densities(&self) -> &[f64] {
        &self.face_rho
    }

    /// Mass that has entered by time `t` and is not yet emitted, at the faces' densities.
    pub fn held(&self, t: f64) -> f64 {
        let x = crate::walls::inflow_distance(self.speed, self.ramp, t);
        self.faces
            .iter()
            .zip(self.lag.iter().zip(&self.face_rho))
            .map(|(f, (lag, rho))| rho * f.area * (x - lag))
            .sum()
    }
}

impl<const D: usize> PopulationAction<D> for Inlet<D> {
    // The action's name is `inlet NAME` (checkpoints match actions by it), not the inlet's.
    #[allow(clippy::misnamed_getters)]
    fn name(&self) -> &str {
        &self.label
    }

    fn apply(&mut self, at: &StepStart<D>, particles: &mut Particles<D>) -> Result<Change, Error> {
        let vol = self.dx.powi(D as i32);
        let x = crate::walls::inflow_distance(self.speed, self.ramp, at.t);
        let u = crate::walls::inflow_speed(self.speed, self.ramp, at.t);
        let (mut pos, mut vel, mut rho) = (Vec::new(), Vec::new(), Vec::new());
        for (f, (lag, &rho_e)) in self
            .faces
            .iter()
            .zip(self.lag.iter_mut().zip(&self.face_rho))
        {
            let slab = vol / f.area;
            // The fluid behind the element is `x − lag` thick: a particle per full slab.
            while x - *lag >= slab {
                pos.push(f.pos + self.direction * (x - *lag - 0.5 * slab));
                vel.push(self.direction * u);
                rho.push(rho_e);
                *lag += slab;
            }
        }
        if pos.is_empty() {
            return Ok(Change::default());
        }
        let n = pos.len();
        let new = Particles::new(pos, vec![vol; n], &rho, &vel);
        insert(particles, &new)
    }

    fn save(&self, s: &mut SectionWriter) {
        s.f64s(&self.lag);
        s.f64s(&self.face_rho);
    }

    fn load(&mut self, r: &mut SectionReader) -> Result<(), String> {
        if r.version() < 3 {
            return Err(format!(
                "{}: the file holds the reservoirs of the fixed-face emitter of format version {} (this build's inlet face is a piston): restart the run from the start",
                self.label,
                r.version()
            ));
        }
        let n = self.faces.len();
        let (lag, rho) = (r.f64s()?, r.f64s()?);
        if lag.len() != n || rho.len() != n {
            return Err(format!(
                "{}: {} lags and {} face densities, this case has {n} faces",
                self.label,
                lag.len(),
                rho.len()
            ));
        }
        self.lag = lag;
        self.face_rho = rho;
        Ok(())
    }

    fn face_group(&self) -> Option<u16> {
        Some(self.group)
    }

    fn face_lags(&self) -> &[f64] {
        &self.lag
    }

    fn reads_face_pressure(&self) -> bool {
        self.density == InletDensity::Riemann
    }

    fn end_step(&mut self, face: &[(f64, f64)]) {
        for (rho, &(p, gamma)) in self.face_rho.iter_mut().zip(face) {
            *rho = if gamma >= WET_FRACTION && p.is_finite() {
                self.eos.density(p)
            } else {
                self.rho
            };
        }
    }
}
