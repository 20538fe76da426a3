//! One time step of the flow solver, phase by phase:
//! neighbours → gradients (MUSCL slopes) → fluxes → update → integration, then, when
//! `FlowParams::shifting` is set, shifting (L-NIIPS) → ACS ([`Simulation::shift`]).

use crate::domain::Domain;
use crate::eos::Tait;
use crate::fluxes::{ale_fluid_fluxes, FluxFields, FluxOutput, FluxParams};
use crate::integrate::{time_step, SSP_RK3};
use crate::kernel::{Kernel, KernelChoice, WendlandC2, WendlandC6};
use crate::math::{Matrix, Vector};
use crate::neighbors::{self, CellGrid, NeighborList, VerletList};
use crate::parallel::{Communicator, SerialComm};
use crate::particles::Particles;
use crate::reconstruct::{
    renormalised_gradients_and_matrices, FirstOrder, Limiter, LimiterChoice, Minmod, Unlimited,
    VanAlbada,
};
use crate::riemann::{LowDissipationPvrs, Pvrs, RiemannChoice, RiemannSolver};
use crate::shifting;
use rayon::prelude::*;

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
    /// Kernel-gradient correction of the volume rate and the pressure flux.
    pub correction: GradientCorrection,
    /// Remove the domain-mean volume rate (only for a domain filled with fluid).
    pub volume_closure: bool,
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
            correction: GradientCorrection::None,
            volume_closure: false,
        }
    }
}

impl Default for Scheme {
    /// alesph's default: the paper's kernel and limiter with the low-dissipation PVRS
    /// (METHOD.md §2b; measured in docs/validation.md).
    fn default() -> Self {
        Self {
            riemann: RiemannChoice::LowDissipation,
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
}

/// Wall seconds spent in each phase since the simulation started.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Timings {
    /// Cell binning, reordering and neighbour lists.
    pub neighbors: f64,
    /// Primitives and renormalised gradients.
    pub gradients: f64,
    /// Pair fluxes (MUSCL, Riemann, viscosity) and gravity.
    pub fluxes: f64,
    /// Runge–Kutta updates and the validity check.
    pub update: f64,
}

/// Scratch arrays reused from stage to stage.
#[derive(Default)]
struct Workspace<const D: usize> {
    verlet: VerletList<D>,
    nl: NeighborList<D>,
    nl_before_shift: NeighborList<D>,
    rho: Vec<f64>,
    vel: Vec<Vector<D>>,
    grad_rho: Vec<Vector<D>>,
    grad_vel: Vec<Matrix<D>>,
    l_inv: Vec<Matrix<D>>,
    dvol: Vec<f64>,
    dmass: Vec<f64>,
    dmom: Vec<Vector<D>>,
    pos0: Vec<Vector<D>>,
    vol0: Vec<f64>,
    mass0: Vec<f64>,
    mom0: Vec<Vector<D>>,
    disp: Vec<Vector<D>>,
}

/// A running flow simulation.
pub struct Simulation<const D: usize> {
    /// The box and its periodicity.
    pub domain: Domain<D>,
    /// The fluid particles.
    pub particles: Particles<D>,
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
    comm: Box<dyn Communicator>,
    ws: Workspace<D>,
}

impl<const D: usize> Simulation<D> {
    /// A simulation on one rank.
    pub fn new(domain: Domain<D>, particles: Particles<D>, params: FlowParams<D>) -> Self {
        Self {
            domain,
            particles,
            params,
            t: 0.0,
            step: 0,
            pairs_last_stage: 0,
            timings: Timings::default(),
            last_shift: None,
            newton_iterations: 0,
            shifting_seconds: 0.0,
            comm: Box::new(SerialComm),
            ws: Workspace::default(),
        }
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
        let (radius, support) = (self.candidate_radius(), self.support());
        if self
            .ws
            .verlet
            .stale(&self.domain, &self.particles.pos, radius, support)
        {
            let grid = CellGrid::build(&self.domain, &self.particles.pos, radius)?;
            let order = grid.cell_order().to_vec();
            self.particles.permute(&order);
            self.ws
                .verlet
                .rebuild(&self.domain, &self.particles.pos, radius)?;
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
        let mut d = Diagnostics::<D>::default();
        for i in 0..p.len() {
            let v = p.vel(i);
            d.mass += p.mass[i];
            d.volume += p.vol[i];
            d.kinetic_energy += 0.5 * p.mass[i] * v.norm2();
            d.momentum += p.mom[i];
            d.momentum_scale += p.mom[i].norm();
            d.max_speed = d.max_speed.max(v.norm());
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

    /// Advances by one SSP-RK3 step of length `dt`. On failure the particles are restored to
    /// the state before the step.
    pub fn advance(&mut self, dt: f64) -> Result<(), Error> {
        let t0 = std::time::Instant::now();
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
        for (a, b) in SSP_RK3 {
            if let Err(e) = self.rhs() {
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
        if let Some((i, what)) = self.first_invalid() {
            let err = Error::Unstable {
                t: self.t,
                step: self.step + 1,
                id: self.particles.id[i],
                pos: self.ws.pos0[i].0.to_vec(),
                what,
            };
            self.restore();
            return Err(err);
        }
        self.timings.update += t2.elapsed().as_secs_f64();
        if let Some(sp) = self.params.shifting {
            let t3 = std::time::Instant::now();
            let info = self.shift(&sp, true)?;
            self.newton_iterations += info.newton_iterations;
            self.last_shift = Some(info);
            self.shifting_seconds += t3.elapsed().as_secs_f64();
        }
        self.t += dt;
        self.step += 1;
        Ok(())
    }

    /// L-NIIPS on the current arrangement (paper §3), then, with `acs`, the advection
    /// correction of volume, mass and momentum by the total shift (§6).
    pub fn shift(&mut self, sp: &shifting::Params, acs: bool) -> Result<shifting::Info, Error> {
        match self.params.scheme.kernel {
            KernelChoice::WendlandC6 => {
                self.shift_with(&WendlandC6::<D>::new(self.params.h), sp, acs)
            }
            KernelChoice::WendlandC2 => {
                self.shift_with(&WendlandC2::<D>::new(self.params.h), sp, acs)
            }
        }
    }

    fn shift_with<K: Kernel<D>>(
        &mut self,
        k: &K,
        sp: &shifting::Params,
        acs: bool,
    ) -> Result<shifting::Info, Error> {
        let (rho, vel, _) = self.primitives();
        let dx = self.params.h / self.params.h_over_dx;
        let support = self.support();
        let radius = self.candidate_radius();
        let domain = self.domain;
        let Workspace {
            verlet,
            nl,
            nl_before_shift,
            ..
        } = &mut self.ws;
        let mut refresh = |pos: &[Vector<D>], out: &mut NeighborList<D>| {
            verlet.pairs(&domain, pos, radius, support, out)
        };
        let p = &mut self.particles;
        let (info, total) = shifting::lniips(
            k,
            &domain,
            dx,
            &mut p.pos,
            &p.vol,
            &mut refresh,
            sp,
            self.comm.as_ref(),
            nl_before_shift,
            nl,
        )?;
        if acs {
            shifting::advection_correction(
                nl_before_shift,
                k,
                &total,
                &rho,
                &vel,
                sp.acs_volume,
                p,
            );
        }
        Ok(info)
    }

    /// `L∞(∇C) = max h|∇C_i|` of the current arrangement.
    pub fn linf_gradc(&mut self) -> Result<f64, Error> {
        let (radius, support) = (self.candidate_radius(), self.support());
        let mut nl = NeighborList::default();
        self.ws
            .verlet
            .pairs(&self.domain, &self.particles.pos, radius, support, &mut nl)?;
        let mut g = vec![Vector::ZERO; self.particles.len()];
        let h = self.params.h;
        match self.params.scheme.kernel {
            KernelChoice::WendlandC6 => shifting::concentration_gradient(
                &nl,
                &WendlandC6::<D>::new(h),
                &self.particles.vol,
                &mut g,
            ),
            KernelChoice::WendlandC2 => shifting::concentration_gradient(
                &nl,
                &WendlandC2::<D>::new(h),
                &self.particles.vol,
                &mut g,
            ),
        }
        Ok(self.comm.all_reduce_max(shifting::linf(h, &g)))
    }

    fn restore(&mut self) {
        let p = &mut self.particles;
        p.pos.clone_from(&self.ws.pos0);
        p.vol.clone_from(&self.ws.vol0);
        p.mass.clone_from(&self.ws.mass0);
        p.mom.clone_from(&self.ws.mom0);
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

    /// Evaluates the right-hand side at the current particle state into the workspace:
    /// neighbours, primitives, gradients, fluxes, gravity.
    fn rhs(&mut self) -> Result<(), Error> {
        let t0 = std::time::Instant::now();
        let (radius, support) = (self.candidate_radius(), self.support());
        let p = &self.particles;
        let ws = &mut self.ws;
        ws.verlet
            .pairs(&self.domain, &p.pos, radius, support, &mut ws.nl)?;
        self.pairs_last_stage = ws.nl.pairs();
        self.timings.neighbors += t0.elapsed().as_secs_f64();
        let n = p.len();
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
        ws.grad_rho.resize(n, Vector::ZERO);
        ws.grad_vel.resize(n, Matrix::ZERO);
        ws.l_inv.resize(n, Matrix::ZERO);
        ws.dvol.resize(n, 0.0);
        ws.dmass.resize(n, 0.0);
        ws.dmom.resize(n, Vector::ZERO);
        let s = self.params.scheme;
        match s.kernel {
            KernelChoice::WendlandC6 => self.rhs_kernel(&WendlandC6::<D>::new(self.params.h)),
            KernelChoice::WendlandC2 => self.rhs_kernel(&WendlandC2::<D>::new(self.params.h)),
        }
        if s.volume_closure {
            self.close_volume();
        }
        let g = self.params.gravity;
        if g.norm2() > 0.0 {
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
        let mut v = [ws.dvol.iter().sum::<f64>(), vol.iter().sum::<f64>()];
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
        let vol = &self.particles.vol;
        let s = self.params.scheme;
        let corrected = s.correction == GradientCorrection::Symmetric;
        if s.limiter != LimiterChoice::FirstOrder
            || s.volume == VolumeRate::Renormalised
            || corrected
        {
            renormalised_gradients_and_matrices(
                &ws.nl,
                k,
                vol,
                &ws.rho,
                &ws.vel,
                &mut ws.grad_rho,
                &mut ws.grad_vel,
                corrected.then_some(&mut ws.l_inv[..]),
            );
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
        };
        let out = FluxOutput {
            dvol: &mut ws.dvol,
            dmass: &mut ws.dmass,
            dmom: &mut ws.dmom,
        };
        ale_fluid_fluxes(&ws.nl, k, r, l, &params, &fields, out);
        self.timings.fluxes += t1.elapsed().as_secs_f64();
    }
}
