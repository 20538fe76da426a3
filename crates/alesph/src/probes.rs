//! Probes: pressure and velocity at fixed points (and lines of points), interpolated from the
//! particles, written over time to `probes.csv` and averaged over a time window into
//! `probes_mean.csv` (case keys `[probes]`, `[[probes.points]]`, `[[probes.lines]]`).
//!
//! # Interpolation
//!
//! Both methods weigh particle `j` by `w_j = ω_j W(x₀ − x_j)` (its volume times the kernel of
//! the case, at the case's `h`), over the particles within the support `2h` of the probe `x₀`.
//! `Γ = Σ_j w_j` is the probe's *fluid fraction*: ≈ 1 inside the fluid, ≈ ½ on a flat wall or
//! a flat free surface, ≈ ¼ in a 2D corner, ≈ ⅛ in a 3D corner, 0 outside the fluid.
//!
//! - **Shepard** (`method = "shepard"`, the default): `f(x₀) = Σ w_j f_j / Γ`. A convex
//!   combination of the neighbours' values, so it is bounded by them: where the support is
//!   truncated (a free surface, a wall) the normalisation by `Γ` keeps the value a plain
//!   average of the fluid that is there, never an extrapolation. It is zeroth-order
//!   consistent: `f̄ − f(x₀) = ∇f·d̄ + O(h²∇²f)`, with `d̄ = Σ w_j (x_j − x₀)/Γ` the offset of
//!   the weighted centroid. Inside a lattice `d̄ ≈ 0` (second order); on a wall or free
//!   surface `d̄` is O(h), pointing into the fluid, and the reading is biased by `∇f·d̄`. For a
//!   probe on the floor of water at rest that is `−ρ|g| ȳ`, `ȳ` the centroid height of the
//!   half support: 0.33 h for Wendland C6 on a continuous half plane (2D), 0.34 h at h = 2Δ
//!   on the relaxed lattice of `cases/tank_hydrostatic.toml`, whose first row is about Δ/2
//!   above the floor (measured in `tests/probes.rs`), i.e. 3.5 % of the bottom pressure of
//!   that 1 m tank at Δ = 0.05, falling as h/H with resolution.
//! - **MLS** (`method = "mls"`): the linear moving-least-squares fit `f ≈ a + b·(x − x₀)` with
//!   the same weights, `f(x₀) = a`. It is first-order consistent: exact for a linear field
//!   whatever the truncation of the support, so it is the first-order correction of the
//!   Shepard value at a wall (the `∇f·d̄` bias above is removed; what remains is of order
//!   `h²∂²f/∂n²`). In closed form `a = f̄ − c·C⁻¹d̄`, with `C` the weighted covariance of the
//!   offsets and `c` their covariance with `f`. Near a free surface it extrapolates the
//!   fitted gradient over the missing part of the support, so it is not bounded by the
//!   neighbours' values; where the support is too one-sided for a gradient (the smallest
//!   spread of `C` below [`MLS_MIN_ISOTROPY`] of its mean, as for a probe over a single row
//!   of particles) the probe falls back to the Shepard value. Linear rather than the
//!   quadratic fit of `cases::mls_quadratic`: on a half support the quadratic system is
//!   ill-conditioned and its curvature term, extrapolated to the wall, amplifies particle
//!   noise; the linear fit already removes the O(h) bias that matters there.
//!
//! - **Wall** (`method = "wall"`): at a probe within `h` of a wall element, the wall's own
//!   pressure, the interface pressure `p*` each particle exchanges with that element in the
//!   momentum equation, kernel-averaged onto the probe ([`crate::wall_pressure`]); elsewhere,
//!   and for the velocity, the MLS reading. At rest in the hydrostatic tank it reads the floor
//!   pressure to rounding (`tests/probes.rs`); on the jets' plates it measured closest to
//!   Taylor's solution (docs/validation.md). It costs a gradient pass over all particles per
//!   sample (the MUSCL extrapolation of the wall terms).
//!
//! A probe whose fluid fraction is below `min_fraction` (default 0.1) is **dry**: it reports
//! NaN (pressure and every velocity component) rather than a value made up from a few
//! particles at the edge of its support.
//!
//! Walls: the wall elements do not enter the Shepard and MLS sums; a probe on a wall surface
//! sees the half support of fluid on its side, which the normalisation accounts for. The
//! paper's plate pressures are the wall's own pressure (the mirror Riemann problem at the
//! elements: [`Method::Wall`]); the MLS reading on the wall is its first-order estimate from
//! the fluid side, the Shepard reading the same minus the `h·∂p/∂n` bias.
//!
//! # Cost and determinism
//!
//! Each sample bins the particles in a cell grid of edge `2h` (O(N), threaded) and visits the
//! `3^D` cells around each probe. Each probe's sums run in the grid's candidate order on one
//! thread, and the grid does not depend on the thread count, so serial and threaded runs give
//! the same bits (`tests/probes.rs`).
//!
//! # Output and restart
//!
//! [`ProbeOutputs`] is the driver's side: `probes.csv` (`t`, then `NAME_p`, `NAME_u`,
//! `NAME_v`[, `NAME_w`] per probe; a line `NAME` of `count` points gives `NAME_0` …) every
//! `probes.every` steps (default `series_every`) and at the last step; at the end
//! `probes_mean.csv`, one row per probe with its position and the time average of its
//! values, and the metric `probe_samples_averaged`. Checkpoint section `PRB ` holds the byte
//! length of `probes.csv` and the running average, so a restart cuts the file back and
//! continues both bit for bit.

use crate::checkpoint::{self, Checkpoint, SectionReader, SectionWriter};
use crate::config::{Case, ProbesSpec};
use crate::domain::Domain;
use crate::io::SeriesWriter;
use crate::kernel::{Kernel, KernelChoice, WendlandC2, WendlandC6};
use crate::math::{Matrix, Vector};
use crate::metrics::{Metric, Metrics};
use crate::neighbors::{self, CellGrid};
use crate::run::Error;
use crate::solver::{self, Simulation};
use crate::wall_pressure;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// How a probe interpolates (case key `probes.method`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Kernel-weighted normalised average (bounded; zeroth-order consistent).
    Shepard,
    /// Linear moving least squares (exact for linear fields; first-order consistent).
    Mls,
    /// On a wall: the wall's own pressure, the boundary-integral `p*` kernel-averaged onto
    /// the point ([`crate::wall_pressure`]); the velocity, and the pressure of a probe with
    /// no wall element within `h`, as [`Method::Mls`].
    Wall,
}

/// Default of `probes.min_fraction`: below this fluid fraction a probe is dry. A flat wall or
/// surface gives ½ and a 3D corner ⅛, so every probe on the fluid's boundary stays wet; a
/// probe reads NaN once nine tenths of its support is empty.
pub const DEFAULT_MIN_FRACTION: f64 = 0.1;

/// The linear MLS falls back to Shepard when `det C / (tr C / D)^D`, a measure of how evenly
/// the neighbours spread around the probe (1 for an isotropic support, 0.77 for the half
/// disc of a probe on a flat wall, Wendland C6), is below this: the gradient along the thin direction is then undetermined.
pub const MLS_MIN_ISOTROPY: f64 = 0.01;

/// How to interpolate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interpolation {
    /// Shepard or MLS.
    pub method: Method,
    /// Fluid fraction below which a probe is dry (NaN).
    pub min_fraction: f64,
}

impl Default for Interpolation {
    fn default() -> Self {
        Self {
            method: Method::Shepard,
            min_fraction: DEFAULT_MIN_FRACTION,
        }
    }
}

/// A named probe point.
#[derive(Clone, Debug, PartialEq)]
pub struct Probe<const D: usize> {
    /// Column prefix (`NAME` or `NAME_k` for point `k` of a line).
    pub name: String,
    /// Position.
    pub at: Vector<D>,
}

/// A probe's pressure averaged over the `probes.average` window.
#[derive(Clone, Debug, PartialEq)]
pub struct ProbeMean<const D: usize> {
    /// The probe's name (`NAME` or `NAME_k`).
    pub name: String,
    /// Its position.
    pub at: Vector<D>,
    /// The mean pressure (NaN for a probe dry over the whole window).
    pub p: f64,
}

/// What a probe reads.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reading<const D: usize> {
    /// Pressure (NaN when dry).
    pub p: f64,
    /// Velocity (NaN when dry).
    pub vel: Vector<D>,
    /// Fluid fraction `Σ ω_j W(x₀ − x_j)`.
    pub fraction: f64,
}

/// The particle fields a probe reads: positions, volumes, pressures and velocities.
#[derive(Clone, Copy)]
pub struct Fields<'a, const D: usize> {
    /// Positions.
    pub pos: &'a [Vector<D>],
    /// Volumes ω.
    pub vol: &'a [f64],
    /// Pressures.
    pub p: &'a [f64],
    /// Velocities.
    pub vel: &'a [Vector<D>],
}

/// The reading at `x0` from the particles `candidates` (any superset of those within the
/// kernel support; the sums run in their order).
pub fn interpolate<const D: usize, K: Kernel<D>>(
    domain: &Domain<D>,
    kernel: &K,
    f: &Fields<D>,
    x0: Vector<D>,
    candidates: impl IntoIterator<Item = usize>,
    how: &Interpolation,
) -> Reading<D> {
    let x0 = domain.wrap(x0);
    // (index, offset x_j − x₀, weight ω_j W) of the particles inside the support.
    let near: Vec<(usize, Vector<D>, f64)> = candidates
        .into_iter()
        .filter_map(|j| {
            let dr = domain.min_image(f.pos[j] - x0);
            let w = f.vol[j] * kernel.w(dr.norm());
            (w > 0.0).then_some((j, dr, w))
        })
        .collect();
    let gamma = near.iter().fold(0.0, |s, n| s + n.2);
    if !(gamma >= how.min_fraction && gamma > 0.0) {
        return Reading {
            p: f64::NAN,
            vel: Vector::splat(f64::NAN),
            fraction: gamma,
        };
    }
    let inv = 1.0 / gamma;
    let mut p = 0.0;
    let mut vel = Vector::<D>::ZERO;
    let mut centroid = Vector::<D>::ZERO;
    for &(j, dr, w) in &near {
        p += w * f.p[j];
        vel += f.vel[j] * w;
        centroid += dr * w;
    }
    p *= inv;
    vel *= inv;
    centroid *= inv;
    if matches!(how.method, Method::Mls | Method::Wall) {
        // a = f̄ − c·C⁻¹d̄ (module docs), with the offsets and values centred on the weighted
        // means so that the sums do not cancel.
        let mut cov = Matrix::<D>::ZERO;
        let mut cp = Vector::<D>::ZERO;
        let mut cv = [Vector::<D>::ZERO; D];
        for &(j, dr, w) in &near {
            let e = dr - centroid;
            cov += e.outer(&e) * w;
            cp += e * (w * (f.p[j] - p));
            let dv = f.vel[j] - vel;
            for a in 0..D {
                cv[a] += e * (w * dv.0[a]);
            }
        }
        let mean = cov.trace() / D as f64;
        let isotropic = mean > 0.0 && cov.det() >= MLS_MIN_ISOTROPY * mean.powi(D as i32);
        if let Some(ci) = cov.inverse().filter(|_| isotropic) {
            let s = ci.mul_vec(&centroid);
            p -= cp.dot(&s);
            for a in 0..D {
                vel.0[a] -= cv[a].dot(&s);
            }
        }
    }
    Reading {
        p,
        vel,
        fraction: gamma,
    }
}

/// Readings at every point of `at`, the particles found through `grid` (binned at an edge of
/// at least the kernel support). Threaded over the probes; each probe's sums are serial, in
/// the grid's order, so the result does not depend on the thread count.
pub fn interpolate_all<const D: usize, K: Kernel<D>>(
    domain: &Domain<D>,
    kernel: &K,
    grid: &CellGrid<D>,
    f: &Fields<D>,
    at: &[Vector<D>],
    how: &Interpolation,
) -> Vec<Reading<D>> {
    at.par_iter()
        .map(|&x0| {
            let mut cand = Vec::new();
            grid.for_each_candidate(&domain.wrap(x0), |j| cand.push(j));
            interpolate(domain, kernel, f, x0, cand, how)
        })
        .collect()
}

/// Readings of the simulation's current state at every point of `at`, with its kernel and
/// `h` (a cell grid built here: the Verlet candidates are left alone, as a diagnostic must not
/// change the run).
pub fn sample<const D: usize>(
    sim: &Simulation<D>,
    at: &[Vector<D>],
    how: &Interpolation,
) -> Result<Vec<Reading<D>>, neighbors::Error> {
    if sim.comm().size() > 1 {
        // A probe's moving least squares are not a sum over the ranks' parts: it reads the
        // gathered particles (collective).
        return sample(&sim.gathered(), at, how);
    }
    // With symmetry planes, the mirror ghosts within a support of a plane count.
    let view = sim.sampling_view(sim.support());
    let p: Vec<f64> = view
        .rho
        .iter()
        .map(|&r| sim.params.eos.pressure(r))
        .collect();
    let grid = CellGrid::build(&sim.domain, &view.pos, sim.support())?;
    let f = Fields {
        pos: &view.pos,
        vol: &view.vol,
        p: &p,
        vel: &view.vel,
    };
    let h = sim.params.h;
    let mut r = match sim.params.scheme.kernel {
        KernelChoice::WendlandC6 => {
            interpolate_all(&sim.domain, &WendlandC6::<D>::new(h), &grid, &f, at, how)
        }
        KernelChoice::WendlandC2 => {
            interpolate_all(&sim.domain, &WendlandC2::<D>::new(h), &grid, &f, at, how)
        }
    };
    if how.method == Method::Wall {
        // A probe within h of a wall element is on that wall (a point of a wall surface is
        // within Δ of an element centre); it reads the wall's pressure.
        let on: Vec<(usize, (Vector<D>, usize))> = at
            .iter()
            .enumerate()
            .filter_map(|(q, &x)| {
                wall_pressure::nearest_element(&sim.walls, x, h).map(|k| (q, (x, k)))
            })
            .collect();
        let points: Vec<(Vector<D>, usize)> = on.iter().map(|&(_, p)| p).collect();
        let pw = wall_pressure::sample(sim, &points, how.min_fraction)?;
        for (&(q, _), (p, _)) in on.iter().zip(pw) {
            r[q].p = p;
        }
    }
    Ok(r)
}

/// The probes of a `[probes]` table: its points, then each line's `count` evenly spaced
/// points from `from` to `to` (both included), named `NAME_0` … `NAME_{count−1}`.
pub fn probes_of<const D: usize>(spec: &ProbesSpec) -> Vec<Probe<D>> {
    let vector = |v: &[f64]| {
        let mut x = Vector::<D>::ZERO;
        x.0.copy_from_slice(&v[..D]);
        x
    };
    let mut out: Vec<Probe<D>> = spec
        .points
        .iter()
        .map(|p| Probe {
            name: p.name.clone(),
            at: vector(&p.at),
        })
        .collect();
    for l in &spec.lines {
        let (a, b) = (vector(&l.from), vector(&l.to));
        for k in 0..l.count {
            let s = k as f64 / (l.count - 1) as f64;
            out.push(Probe {
                name: format!("{}_{k}", l.name),
                at: a + (b - a) * s,
            });
        }
    }
    out
}

/// The names a `[probes]` table gives its probe points, in order (for validation).
pub fn names_of(spec: &ProbesSpec) -> Vec<String> {
    let mut v: Vec<String> = spec.points.iter().map(|p| p.name.clone()).collect();
    for l in &spec.lines {
        v.extend((0..l.count).map(|k| format!("{}_{k}", l.name)));
    }
    v
}

/// Trapezoidal time average of a set of columns over the samples inside a window
/// `[t0, t1]`: each interval between consecutive samples in the window adds
/// `½(f_a + f_b)(t_b − t_a)` to its column, unless either end is NaN (a dry probe), so a
/// column's mean is over the time it was wet. A window holding one sample gives that sample.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeAverage {
    /// Window start.
    pub t0: f64,
    /// Window end.
    pub t1: f64,
    samples: u64,
    integral: Vec<f64>,
    duration: Vec<f64>,
    last: Option<(f64, Vec<f64>)>,
}

impl TimeAverage {
    /// An empty average of `columns` columns over `[t0, t1]`.
    pub fn new(t0: f64, t1: f64, columns: usize) -> Self {
        Self {
            t0,
            t1,
            samples: 0,
            integral: vec![0.0; columns],
            duration: vec![0.0; columns],
            last: None,
        }
    }

    /// Adds the sample at time `t` (ignored outside the window).
    pub fn add(&mut self, t: f64, values: &[f64]) {
        debug_assert_eq!(values.len(), self.integral.len());
        if t < self.t0 || t > self.t1 {
            return;
        }
        if let Some((ta, fa)) = &self.last {
            let dt = t - ta;
            for (k, (&a, &b)) in fa.iter().zip(values).enumerate() {
                if a.is_finite() && b.is_finite() {
                    self.integral[k] += 0.5 * (a + b) * dt;
                    self.duration[k] += dt;
                }
            }
        }
        self.samples += 1;
        self.last = Some((t, values.to_vec()));
    }

    /// Samples inside the window so far.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The mean of every column (NaN for a column without a wet interval, or with no sample
    /// in the window).
    pub fn mean(&self) -> Vec<f64> {
        (0..self.integral.len())
            .map(|k| {
                if self.duration[k] > 0.0 {
                    self.integral[k] / self.duration[k]
                } else if self.samples == 1 {
                    self.last.as_ref().map_or(f64::NAN, |(_, v)| v[k])
                } else {
                    f64::NAN
                }
            })
            .collect()
    }

    fn save(&self, s: &mut SectionWriter) {
        s.u64(self.samples);
        s.f64s(&self.integral);
        s.f64s(&self.duration);
        match &self.last {
            None => s.u64(0),
            Some((t, v)) => {
                s.u64(1);
                s.f64(*t);
                s.f64s(v);
            }
        }
    }

    fn load(&mut self, r: &mut SectionReader) -> Result<(), String> {
        let n = self.integral.len();
        let samples = r.u64()?;
        let integral = r.f64s()?;
        let duration = r.f64s()?;
        let last = match r.u64()? {
            0 => None,
            1 => Some((r.f64()?, r.f64s()?)),
            k => return Err(format!("last-sample flag {k}, expected 0 or 1")),
        };
        let lens_ok = integral.len() == n
            && duration.len() == n
            && last.as_ref().is_none_or(|(_, v)| v.len() == n);
        if !lens_ok {
            return Err(format!(
                "the running average has other than the case's {n} columns"
            ));
        }
        self.samples = samples;
        self.integral = integral;
        self.duration = duration;
        self.last = last;
        Ok(())
    }
}

/// The probes of a run: `probes.csv`, the running average and `probes_mean.csv` (see the
/// module docs). The driver calls [`ProbeOutputs::create`] or [`ProbeOutputs::resume`],
/// [`ProbeOutputs::after_step`] after every step, [`ProbeOutputs::save`] into every checkpoint
/// and [`ProbeOutputs::finish`] at the end.
pub struct ProbeOutputs<const D: usize> {
    probes: Vec<Probe<D>>,
    at: Vec<Vector<D>>,
    how: Interpolation,
    every: usize,
    mean: TimeAverage,
    series: SeriesWriter,
    path: PathBuf,
}

impl<const D: usize> ProbeOutputs<D> {
    /// Checkpoint section: `probes.csv` byte length and the running average.
    pub const TAG: [u8; 4] = *b"PRB ";

    /// The checkpoint sections a run of `case` writes for its probes (none without).
    pub fn sections(case: &Case) -> Vec<[u8; 4]> {
        case.probes.iter().map(|_| Self::TAG).collect()
    }

    fn new(
        case: &Case,
        out: &Path,
        series: impl FnOnce(&Path, &[String]) -> std::io::Result<SeriesWriter>,
    ) -> Result<Option<Self>, Error> {
        let Some(spec) = &case.probes else {
            return Ok(None);
        };
        let probes = probes_of::<D>(spec);
        let mut columns = vec!["t".to_string()];
        for p in &probes {
            columns.push(format!("{}_p", p.name));
            columns.extend(
                ["u", "v", "w"][..D]
                    .iter()
                    .map(|c| format!("{}_{c}", p.name)),
            );
        }
        let path = out.join("probes.csv");
        let series = series(&path, &columns).map_err(io_err(&path))?;
        let (t0, t1) = match spec.average.as_deref() {
            Some([a, b]) => (*a, *b),
            _ => (f64::NEG_INFINITY, f64::INFINITY),
        };
        Ok(Some(Self {
            at: probes.iter().map(|p| p.at).collect(),
            probes,
            how: Interpolation {
                method: spec.method,
                min_fraction: spec.min_fraction,
            },
            every: Self::every_of(case).unwrap_or(case.series_every),
            mean: TimeAverage::new(t0, t1, columns.len() - 1),
            series,
            path,
        }))
    }

    /// Steps between samples of `case`'s probes (`None` without `[probes]`).
    pub fn every_of(case: &Case) -> Option<usize> {
        let spec = case.probes.as_ref()?;
        Some(spec.every.unwrap_or(case.series_every))
    }

    /// A fresh run's probes (`None` without `[probes]`): creates `out/probes.csv` and writes
    /// the sample of the initial state.
    pub fn create(case: &Case, out: &Path, sim: &Simulation<D>) -> Result<Option<Self>, Error> {
        let mut p = Self::new(case, out, SeriesWriter::create)?;
        if let Some(p) = &mut p {
            p.record(sim)?;
        }
        Ok(p)
    }

    /// The probes of a run continued from checkpoint `c`: `probes.csv` cut back to its length
    /// then, the running average as it was.
    pub fn resume(case: &Case, out: &Path, c: &Checkpoint) -> Result<Option<Self>, Error> {
        if case.probes.is_none() {
            return Ok(None);
        }
        let columns = case
            .probes
            .as_ref()
            .map_or(0, |s| names_of(s).len() * (1 + D));
        let (bytes, saved) = c.read_section(Self::TAG, |r| {
            let bytes = r.u64()?;
            let mut m = TimeAverage::new(0.0, 0.0, columns);
            m.load(r)?;
            Ok((bytes, m))
        })?;
        let mut p = Self::new(case, out, |path, cols| {
            SeriesWriter::resume(path, cols, bytes)
        })?;
        if let Some(p) = &mut p {
            p.mean = TimeAverage {
                t0: p.mean.t0,
                t1: p.mean.t1,
                ..saved
            };
        }
        Ok(p)
    }

    /// Samples after a step when one is due: every `probes.every` steps and at the last step.
    pub fn after_step(&mut self, sim: &Simulation<D>, last: bool) -> Result<(), Error> {
        if sim.step % self.every == 0 || last {
            self.record(sim)?;
        }
        Ok(())
    }

    fn record(&mut self, sim: &Simulation<D>) -> Result<(), Error> {
        let r = sample(sim, &self.at, &self.how)
            .map_err(|e| Error::Solver(solver::Error::Neighbors(e)))?;
        let mut row = Vec::with_capacity(1 + r.len() * (1 + D));
        row.push(sim.t);
        for x in &r {
            row.push(x.p);
            row.extend_from_slice(&x.vel.0);
        }
        self.series.row(&row).map_err(io_err(&self.path))?;
        self.mean.add(sim.t, &row[1..]);
        Ok(())
    }

    /// Writes section [`Self::TAG`] into a checkpoint.
    pub fn save(&self, w: &mut checkpoint::Writer) {
        w.section(Self::TAG, |s| {
            s.u64(self.series.bytes());
            self.mean.save(s);
        });
    }

    /// The time-averaged pressure of every probe (over `probes.average`), for the case's
    /// [`crate::cases::Case::probe_metrics`].
    pub fn mean_pressures(&self) -> Vec<ProbeMean<D>> {
        let m = self.mean.mean();
        self.probes
            .iter()
            .enumerate()
            .map(|(k, p)| ProbeMean {
                name: p.name.clone(),
                at: p.at,
                p: m[k * (1 + D)],
            })
            .collect()
    }

    /// Writes `out/probes_mean.csv` (`name`, position, `p`, velocity: the time average over
    /// `probes.average`, or over the whole run without it) and returns the metric
    /// `probe_samples_averaged`.
    pub fn finish(&self, out: &Path) -> Result<Metrics, Error> {
        use std::fmt::Write as _;
        let axes = ["x", "y", "z"];
        let vel = ["u", "v", "w"];
        let mut text = format!("name,{},p,{}\n", axes[..D].join(","), vel[..D].join(","));
        let m = self.mean.mean();
        for (k, p) in self.probes.iter().enumerate() {
            let _ = write!(text, "{}", p.name);
            for x in p.at.0 {
                let _ = write!(text, ",{x:.10e}");
            }
            for v in &m[k * (1 + D)..(k + 1) * (1 + D)] {
                let _ = write!(text, ",{v:.10e}");
            }
            text.push('\n');
        }
        let path = out.join("probes_mean.csv");
        std::fs::write(&path, text).map_err(io_err(&path))?;
        Ok(vec![(
            Metric::ProbeSamplesAveraged,
            self.mean.samples() as f64,
        )])
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.display().to_string(),
        source,
    }
}
