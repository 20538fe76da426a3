//! The perturbed-lattice case (paper §5): a lattice perturbed by ±`lattice.perturbation`·Δ per
//! component (xorshift64 with `lattice.seed`), periodic or closed by walls, recovered by L-NIIPS
//! alone for `shifting.max_newton` iterations, with no flow solve. `series.csv` holds L∞(∇C)
//! per iteration; the summary holds the start and end values, the iterations to reach 0.004
//! and 0.001, and the cost split.

use super::setup::{fluid_in_walls, Base};
use super::{Built, Case, History, SetupError, Work};
use crate::config;
use crate::dim::{Dim, Dimension};
use crate::math::Vector;
use crate::metrics::{Metric, Metrics};
use crate::particles::Particles;
use crate::shifting;
use crate::solver::{self, Simulation};
use std::time::Instant;

/// The lattice study and, once run, what the shifting did.
pub struct PerturbedLatticeCase {
    params: shifting::Params,
    dx: f64,
    done: Option<Done>,
}

struct Done {
    info: shifting::Info,
    worst: f64,
    to_face: f64,
}

impl PerturbedLatticeCase {
    /// The perturbed lattice of a case file (the shifting runs in [`Case::solve`]).
    pub fn build<const D: usize>(spec: &config::Case, file: &str) -> Result<Built<D>, SetupError>
    where
        Dim<D>: Dimension<D>,
    {
        let (
            Base {
                domain,
                pos,
                vol,
                params,
            },
            walls,
        ) = fluid_in_walls::<D>(spec, file)?;
        let mut state = spec.lattice.seed.max(1);
        let mut uniform = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let amp = spec.lattice.perturbation * spec.dx;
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
        let rho = vec![spec.fluid.rho0; n];
        let vel = vec![Vector::ZERO; n];
        let parts = Particles::new(pos, vec![vol; n], &rho, &vel);
        let sp = params
            .shifting
            .expect("validated: perturbed_lattice needs lniips");
        let sim = Simulation::new(domain, parts, params).with_walls(walls);
        Ok((
            sim,
            Box::new(PerturbedLatticeCase {
                params: sp,
                dx: spec.dx,
                done: None,
            }),
        ))
    }
}

impl<const D: usize> Case<D> for PerturbedLatticeCase {
    fn marches(&self) -> bool {
        false
    }

    fn solve(&mut self, sim: &mut Simulation<D>) -> Result<Work, solver::Error> {
        let start = Instant::now();
        let info = sim.shift(&self.params, false)?;
        let wall = start.elapsed().as_secs_f64();
        let (worst, at) = sim.worst_gradc()?;
        // Distance of the worst particle to the nearest face of the box, in Δ (walls or not).
        let mut to_face = f64::INFINITY;
        for a in 0..D {
            to_face = to_face
                .min(at.0[a] - sim.domain.lo.0[a])
                .min(sim.domain.hi.0[a] - at.0[a]);
        }
        let steps = info.newton_iterations;
        self.done = Some(Done {
            info,
            worst,
            to_face,
        });
        Ok(Work {
            steps,
            wall_seconds: wall,
        })
    }

    fn history(&self) -> History {
        History {
            columns: vec!["iteration".into(), "linf_gradc".into()],
            rows: self
                .done
                .iter()
                .flat_map(|d| d.info.history.iter().enumerate())
                .map(|(k, l)| vec![k as f64, *l])
                .collect(),
        }
    }

    fn metrics(&self, _sim: &Simulation<D>) -> Metrics {
        let Some(Done {
            info,
            worst,
            to_face,
        }) = &self.done
        else {
            return Vec::new();
        };
        let first_below = |thr: f64| {
            info.history
                .iter()
                .position(|&l| l < thr)
                .map(|k| k as f64)
                .unwrap_or(-1.0)
        };
        let its = info.newton_iterations.max(1) as f64;
        let [sg, sa, ss] = info.seconds;
        let on_ranks = [
            info.pair_imbalance()
                .map(|v| (Metric::RankPairImbalance, v)),
            info.halo_over_owned().map(|v| (Metric::HaloOverOwned, v)),
            (!info.load.is_empty()).then_some((Metric::HaloRebuilds, info.halo_rebuilds as f64)),
        ];
        let mut m = vec![
            (Metric::LinfGradcInitial, info.linf_before),
            (Metric::LinfGradc, info.linf_after),
            (Metric::LinfGradcWorstCheck, *worst),
            (Metric::WorstDistanceToBoxFaceDx, to_face / self.dx),
            (Metric::IterationsTo0004, first_below(0.004)),
            (Metric::IterationsTo0001, first_below(0.001)),
            (Metric::NewtonIterations, info.newton_iterations as f64),
            (
                Metric::BicgstabIterationsPerSolve,
                info.bicgstab_iterations as f64 / its,
            ),
            (Metric::UnconvergedSolves, info.unconverged_solves as f64),
            (Metric::FailedSolves, info.failed_solves as f64),
            (Metric::Flagged, info.flagged as f64),
            (Metric::MatrixBlocks, info.matrix_blocks as f64),
            (Metric::MatrixBytes, info.matrix_bytes as f64),
            (Metric::SecondsPerIterationGradc, sg / its),
            (Metric::SecondsPerIterationAssembly, sa / its),
            (Metric::SecondsPerIterationBicgstab, ss / its),
        ];
        // Matrix bytes streamed per product over the solve time: a lower bound on the achieved
        // bandwidth of the matrix–vector product (vector traffic not counted). Not reported
        // for the matrix-free product, which streams no matrix.
        if self.params.product == shifting::Product::Stored {
            m.push((
                Metric::MatvecBandwidthGbPerS,
                info.matrix_bytes as f64 * info.matvecs as f64 / ss.max(1e-12) / 1e9,
            ));
        }
        m.extend(on_ranks.into_iter().flatten());
        m
    }
}
