//! A jet: an open domain, empty at the start, fed through `[[inlets]]` (nozzle faces) onto the
//! `[[walls]]` (a plate, a bucket); what leaves goes through `domain.outflow` or `[[outlets]]`.
//! Each inlet is two things: a wall group of its face elements, a piston that moves with the
//! inflow ([`Motion::Inflow`], the wall terms' view of the fluid behind the face), and an
//! emitter ([`Inlet`], which turns the fluid that has entered into particles and steps the
//! piston back). Metrics: the force on every
//! wall group; the driver adds the mass account.

use super::setup::params_of;
use super::TaylorJet;
use super::{build_walls, lattice, setup::domain_of, wall_forces, Built, Case, SetupError};
use crate::checkpoint::{SectionReader, SectionWriter};
use crate::config;
use crate::dim::{Dim, Dimension};
use crate::math::Vector;
use crate::metrics::{Metric, Metrics};
use crate::particles::Particles;
use crate::population::{Inlet, InletFace};
use crate::probes::ProbeMean;
use crate::solver::Simulation;
use crate::walls::{Motion, Slip, WallGroup};

/// The jet case: with a wall group named `plate` (without one, `bucket`), its force along the first inlet's
/// direction over that jet's momentum flux `ρ U² A` (A = H per unit depth in 2D, πD²/4 in
/// 3D): 1 for a jet turned through 90° on a plate.
pub struct JetCase<const D: usize> {
    /// The plate's group, the jet's direction and `1/(ρ U² A)`.
    plate: Option<(usize, Vector<D>, f64)>,
    /// True when the force group is `bucket` (metrics `force_ratio…`), not `plate`.
    bucket: bool,
    /// Averaging window `[t0, t1]` of the plate force.
    window: [f64; 2],
    /// `(Σ ratio·dt, Σ dt, time of the last step)` over the window.
    average: (f64, f64, f64),
    /// The plate pressure reference: see [`PlateCp`].
    cp: PlateCp<D>,
}

/// What turns the plate probes' mean pressures into `Cp = (p − p_∞)/(½ρU²)` (paper Eq. 27,
/// with the ambient pressure `p_∞` that of the inflowing jet, a free jet being at the
/// ambient pressure), and, for a plane jet, Taylor's `Cp(x)` with `x` the distance from the
/// jet's axis.
#[derive(Clone, Copy, Debug)]
struct PlateCp<const D: usize> {
    /// `p_∞`.
    ambient: f64,
    /// `½ρU²`.
    dynamic: f64,
    /// A point of the jet's axis and its direction.
    axis: (Vector<D>, Vector<D>),
    /// Taylor's solution (2D only: it is the plane jet's).
    taylor: Option<TaylorJet>,
}

impl<const D: usize> PlateCp<D> {
    fn cp(&self, p: f64) -> f64 {
        (p - self.ambient) / self.dynamic
    }

    /// Distance of `x` from the jet's axis.
    fn radius(&self, x: Vector<D>) -> f64 {
        let (c, d) = self.axis;
        let r = x - c;
        (r - d * r.dot(&d)).norm()
    }

    /// `cp_rmse` over the probes `plate_k` and `stagnation_cp` of the probe `stagnation`
    /// (each metric only when its probes exist).
    fn metrics(&self, means: &[ProbeMean<D>]) -> Metrics {
        let mut m = Vec::new();
        if let Some(s) = means.iter().find(|p| p.name == "stagnation") {
            m.push((Metric::StagnationCp, self.cp(s.p)));
        }
        let plate: Vec<&ProbeMean<D>> = means
            .iter()
            .filter(|p| {
                p.name
                    .strip_prefix("plate_")
                    .is_some_and(|k| k.parse::<usize>().is_ok())
            })
            .collect();
        if let (Some(t), false) = (self.taylor, plate.is_empty()) {
            m.push((
                Metric::CpRmse,
                cp_rmse(
                    plate
                        .iter()
                        .map(|p| (self.cp(p.p), t.cp(self.radius(p.at)))),
                ),
            ));
        }
        m
    }
}

/// `√(Σ (Cp_num − Cp_ref)²/M)` over the `M` pairs `(Cp_num, Cp_ref)` (paper §7.3); NaN when a
/// probe is NaN (dry over the window) or there is none, so that a missing probe shows.
pub fn cp_rmse(pairs: impl IntoIterator<Item = (f64, f64)>) -> f64 {
    let (mut sum, mut m) = (0.0, 0usize);
    for (a, b) in pairs {
        sum += (a - b) * (a - b);
        m += 1;
    }
    if m == 0 {
        f64::NAN
    } else {
        (sum / m as f64).sqrt()
    }
}

impl<const D: usize> JetCase<D> {
    fn ratio(&self, sim: &Simulation<D>) -> Option<f64> {
        let (g, d, scale) = self.plate?;
        let f = sim.wall_forces[g].pressure + sim.wall_forces[g].viscous;
        // The fluid pushes the plate along the jet: F·d > 0.
        Some(f.dot(&d) * scale)
    }
}

fn vector<const D: usize>(v: &[f64]) -> Vector<D> {
    let mut x = Vector::ZERO;
    x.0.copy_from_slice(&v[..D]);
    x
}

impl<const D: usize> JetCase<D> {
    /// The case of a case file: walls and inlet faces, no particles yet.
    pub fn build(spec: &config::Case, file: &str) -> Result<Built<D>, SetupError>
    where
        Dim<D>: Dimension<D>,
    {
        let domain = domain_of::<D>(spec);
        let params = params_of::<D>(spec);
        let (mut walls, _) = build_walls::<D>(spec, file)?;
        let mut inlets = Vec::new();
        // With symmetry planes: the part of each face on the fluid side (the half nozzle).
        let symmetry = super::symmetry_of::<D>(spec, file)?;
        let mut cut_fraction = 1.0;
        for (n, i) in spec.inlets.iter().enumerate() {
            let d = vector::<D>(&i.direction);
            let direction = d * (1.0 / d.norm());
            let mut elements =
                Dim::<D>::nozzle_face(vector(&i.centre), direction, i.width, spec.dx);
            if let Some(sym) = &symmetry {
                let whole: f64 = elements.iter().map(|e| e.area).sum();
                let tol = super::on_plane_tolerance(spec);
                if let Some(e) = elements.iter().find(|e| sym.side_factor(e.pos, tol) == 0.5) {
                    return Err(SetupError::Symmetry {
                        file: file.to_string(),
                        problem: format!(
                            "inlets[{n}] (inlet \"{}\"): a face element at {:?} lies on a symmetry plane (it would emit particles onto it): move the plane or the face by Δ/2",
                            i.name, e.pos.0
                        ),
                    });
                }
                elements.retain(|e| sym.side_factor(e.pos, tol) > 0.0);
                let kept: f64 = elements.iter().map(|e| e.area).sum();
                if n == 0 && kept > 0.0 {
                    cut_fraction = kept / whole;
                }
            }
            let faces = elements
                .iter()
                .map(|e| InletFace {
                    pos: e.pos,
                    area: e.area,
                })
                .collect();
            let group = walls.add_group(
                WallGroup {
                    name: i.name.clone(),
                    motion: Motion::Inflow {
                        direction,
                        speed: i.speed,
                        ramp: i.ramp,
                    },
                    slip: Slip::FreeSlip,
                },
                &elements,
            );
            inlets.push(
                Inlet::new(
                    &i.name, group, faces, direction, i.speed, i.ramp, params.eos, i.pressure,
                    spec.dx,
                )
                .with_density(i.density),
            );
        }
        let parts = match &spec.initial.fill {
            None => Particles::new(Vec::new(), Vec::new(), &[], &[]),
            Some(f) => {
                let (lo, hi) = (vector::<D>(&f.lo), vector::<D>(&f.hi));
                let (pos, vol) =
                    lattice(&domain, spec.dx).map_err(|source| SetupError::Lattice {
                        file: file.to_string(),
                        source,
                    })?;
                // Inside the box and inside some inlet's column (its face swept along its
                // direction: |r − (r·d) d| ≤ width/2 about its centre), so that a box around
                // a disc inlet fills a cylinder; a slot's box between its side walls is the
                // column already.
                let in_column = |x: &Vector<D>| {
                    spec.inlets.iter().any(|i| {
                        let d = vector::<D>(&i.direction);
                        let d = d * (1.0 / d.norm());
                        let r = *x - vector::<D>(&i.centre);
                        (r - d * r.dot(&d)).norm() <= 0.5 * i.width
                    })
                };
                let pos: Vec<Vector<D>> = pos
                    .into_iter()
                    .filter(|x| (0..D).all(|a| x.0[a] > lo.0[a] && x.0[a] < hi.0[a]))
                    .filter(in_column)
                    .collect();
                let n = pos.len();
                let rho = params.eos.density(spec.initial.pressure);
                Particles::new(pos, vec![vol; n], &vec![rho; n], &vec![Vector::ZERO; n])
            }
        };
        // The force group: a plate, else a body such as a Pelton bucket.
        let bucket = !walls.groups.iter().any(|g| g.name == "plate");
        let plate = walls
            .groups
            .iter()
            .position(|g| g.name == if bucket { "bucket" } else { "plate" })
            .map(|g| {
                let i = &spec.inlets[0];
                let d = vector::<D>(&i.direction);
                // The momentum flux through the face on the fluid side of the planes.
                let area = Dim::<D>::nozzle_area(i.width) * cut_fraction;
                let rho = params.eos.density(i.pressure);
                (
                    g,
                    d * (1.0 / d.norm()),
                    1.0 / (rho * i.speed * i.speed * area),
                )
            });
        let cp = {
            let i = &spec.inlets[0];
            let d = vector::<D>(&i.direction);
            PlateCp {
                ambient: i.pressure,
                dynamic: 0.5 * params.eos.density(i.pressure) * i.speed * i.speed,
                axis: (vector(&i.centre), d * (1.0 / d.norm())),
                taylor: (D == 2).then_some(TaylorJet { width: i.width }),
            }
        };
        let mut sim = Simulation::new(domain, parts, params).with_walls(walls);
        for inlet in inlets {
            sim = sim.with_action(inlet);
        }
        // The second half of the run unless the case names a window.
        let window = spec
            .average_window()
            .unwrap_or([0.5 * spec.t_end, spec.t_end]);
        Ok((
            sim,
            Box::new(JetCase {
                plate,
                bucket,
                window,
                average: (0.0, 0.0, 0.0),
                cp,
            }),
        ))
    }
}

impl<const D: usize> Case<D> for JetCase<D> {
    fn metrics_are_reductions(&self) -> bool {
        // The wall forces and their ratio to the jet's momentum flux.
        true
    }

    fn metrics(&self, sim: &Simulation<D>) -> Metrics {
        let mut m = wall_forces(sim);
        if let Some(r) = self.ratio(sim) {
            let metric = if self.bucket {
                Metric::ForceRatioInstant
            } else {
                Metric::PlateForceRatioInstant
            };
            m.push((metric, r));
        }
        m
    }

    fn after_step(&mut self, sim: &Simulation<D>) {
        let (sum, weight, last) = self.average;
        // The step's force is its RK3-weighted mean over [last, t], centred at mid-step.
        let mid = 0.5 * (last + sim.t);
        let (mut sum, mut weight) = (sum, weight);
        if let Some(r) = self.ratio(sim) {
            if mid >= self.window[0] && mid <= self.window[1] {
                sum += r * (sim.t - last);
                weight += sim.t - last;
            }
        }
        self.average = (sum, weight, sim.t);
    }

    fn final_metrics(&self, _sim: &Simulation<D>) -> Metrics {
        let (sum, weight, _) = self.average;
        if self.plate.is_some() && weight > 0.0 {
            let metric = if self.bucket {
                Metric::ForceRatio
            } else {
                Metric::PlateForceRatio
            };
            vec![(metric, sum / weight)]
        } else {
            Vec::new()
        }
    }

    fn probe_metrics(&self, means: &[ProbeMean<D>]) -> Metrics {
        self.cp.metrics(means)
    }

    fn save(&self, w: &mut SectionWriter) {
        let (a, b, c) = self.average;
        w.f64s(&[a, b, c]);
    }

    fn load(&mut self, r: &mut SectionReader) -> Result<(), String> {
        match r.f64s()?.as_slice() {
            [a, b, c] => {
                self.average = (*a, *b, *c);
                Ok(())
            }
            v => Err(format!(
                "jet: {} numbers for the plate-force average, not 3",
                v.len()
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plate() -> PlateCp<2> {
        PlateCp {
            ambient: 1.0e3,
            dynamic: 0.5 * 1000.0 * 100.0 * 100.0,
            axis: (Vector([0.01, 0.12]), Vector([0.0, -1.0])),
            taylor: Some(TaylorJet { width: 0.04 }),
        }
    }

    /// The paper's M = 13 probes over x/H ∈ [−2, 2] on a plate at y = 0, the jet's axis at
    /// x = 0.01: probe `k` reads Taylor's Cp at its distance from the axis plus `e_k`, in
    /// pressure; the metric must give `√(Σ e_k²/M)` (and the stagnation probe its own Cp).
    #[test]
    fn cp_rmse_of_synthetic_plate_pressures() {
        let pc = plate();
        let t = TaylorJet { width: 0.04 };
        let errors: Vec<f64> = (0..13).map(|k| 0.01 * (k as f64 - 4.0)).collect();
        let mut means: Vec<ProbeMean<2>> = errors
            .iter()
            .enumerate()
            .map(|(k, e)| {
                let x = -0.08 + 0.16 * k as f64 / 12.0;
                let at = Vector([0.01 + x, 0.0]);
                ProbeMean {
                    name: format!("plate_{k}"),
                    at,
                    p: pc.ambient + pc.dynamic * (t.cp(x) + e),
                }
            })
            .collect();
        // Neither of these is a plate probe.
        means.push(ProbeMean {
            name: "stagnation".into(),
            at: Vector([0.01, 0.0]),
            p: pc.ambient + 0.9 * pc.dynamic,
        });
        means.push(ProbeMean {
            name: "plate_mid".into(),
            at: Vector([0.0, 0.5]),
            p: 1e9,
        });
        let m = pc.metrics(&means);
        let get = |k: Metric| m.iter().find(|(n, _)| *n == k).unwrap().1;
        let want = (errors.iter().map(|e| e * e).sum::<f64>() / 13.0).sqrt();
        assert!(
            (get(Metric::CpRmse) - want).abs() < 1e-12,
            "{m:?}, want {want}"
        );
        assert!((get(Metric::StagnationCp) - 0.9).abs() < 1e-12);
        // Exact readings give zero; a dry probe makes the metric NaN.
        assert_eq!(cp_rmse([(0.5, 0.5), (0.25, 0.25)]), 0.0);
        assert!(cp_rmse([(0.5, 0.5), (f64::NAN, 0.25)]).is_nan());
        assert!(cp_rmse(std::iter::empty()).is_nan());
        // Without Taylor's reference (3D) there is no cp_rmse.
        let pc3 = PlateCp { taylor: None, ..pc };
        assert!(pc3
            .metrics(&means)
            .iter()
            .all(|(n, _)| *n != Metric::CpRmse));
    }
}
