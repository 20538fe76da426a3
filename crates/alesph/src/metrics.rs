//! The names of the figures a run reports, as typed keys.
//!
//! A case's metrics become `series.csv` columns and `summary.json` entries under the names
//! below; scripts and the validation studies read them back by the same keys, so a misspelt
//! name is a compile error rather than a NaN, and a metric a run did not report is an error.

use std::borrow::Cow;
use std::fmt;

macro_rules! metrics {
    ($($(#[doc = $doc:literal])* $variant:ident => $name:literal,)*) => {
        /// A metric of a run.
        #[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
        pub enum Metric {
            $($(#[doc = $doc])* $variant,)*
            /// Component `axis` of the force of the fluid on the wall group `group`
            /// (pressure and viscous; `force_x_NAME`).
            Force {
                /// 0, 1 or 2 (x, y, z).
                axis: usize,
                /// The wall group's name.
                group: String,
            },
            /// Component `axis` of the momentum `Σ m v` the population changes brought in,
            /// summed over the run (`momentum_in_x`).
            MomentumIn {
                /// 0, 1 or 2 (x, y, z).
                axis: usize,
            },
            /// The same of what they removed (`momentum_out_x`).
            MomentumOut {
                /// 0, 1 or 2 (x, y, z).
                axis: usize,
            },
        }

        impl Metric {
            /// Every metric without a parameter.
            pub const ALL: &'static [Metric] = &[$(Metric::$variant,)*];

            /// The name in `series.csv` and `summary.json`.
            pub fn name(&self) -> Cow<'static, str> {
                match self {
                    $(Metric::$variant => Cow::Borrowed($name),)*
                    Metric::Force { axis, group } => {
                        Cow::Owned(format!("force_{}_{group}", ["x", "y", "z"][*axis]))
                    }
                    Metric::MomentumIn { axis } => {
                        Cow::Owned(format!("momentum_in_{}", ["x", "y", "z"][*axis]))
                    }
                    Metric::MomentumOut { axis } => {
                        Cow::Owned(format!("momentum_out_{}", ["x", "y", "z"][*axis]))
                    }
                }
            }

            /// The metric of a name (the inverse of [`Metric::name`]).
            pub fn parse(name: &str) -> Option<Metric> {
                match name {
                    $($name => Some(Metric::$variant),)*
                    _ => {
                        let axis_of = |a: &str| ["x", "y", "z"].iter().position(|x| *x == a);
                        if let Some(a) = name.strip_prefix("momentum_in_") {
                            return axis_of(a).map(|axis| Metric::MomentumIn { axis });
                        }
                        if let Some(a) = name.strip_prefix("momentum_out_") {
                            return axis_of(a).map(|axis| Metric::MomentumOut { axis });
                        }
                        let rest = name.strip_prefix("force_")?;
                        let (a, group) = rest.split_once('_')?;
                        let axis = ["x", "y", "z"].iter().position(|x| *x == a)?;
                        (!group.is_empty()).then(|| Metric::Force {
                            axis,
                            group: group.to_string(),
                        })
                    }
                }
            }
        }
    };
}

metrics! {
    /// Taylor–Green, Beltrami: L2 norm of the x-velocity error over the analytic maximum.
    L2U => "l2_u",
    /// Taylor–Green, Beltrami: L2 norm of the pressure error over the analytic maximum.
    L2P => "l2_p",
    /// Taylor–Green: mean pressure error over the analytic maximum.
    PMeanError => "p_mean_error",
    /// Taylor–Green: pressure at the box centre (quadratic MLS fit).
    PMid => "p_mid",
    /// Taylor–Green: error of [`Metric::PMid`] in % (paper Eq. 24).
    PMidErrorPct => "p_mid_error_pct",
    /// Volume error in % (paper Eq. 25): unsigned against the box in periodic cases, signed
    /// against the start in walled ones.
    VolumeErrorPct => "volume_error_pct",
    /// Kinetic energy over its initial value.
    KineticEnergyRatio => "kinetic_energy_ratio",
    /// The analytic [`Metric::KineticEnergyRatio`].
    KineticEnergyRatioExact => "kinetic_energy_ratio_exact",
    /// Uniform flow: largest deviation of a particle's velocity from the uniform one.
    MaxVelocityDeviation => "max_velocity_deviation",
    /// Uniform flow: largest deviation of a particle's density.
    MaxDensityDeviation => "max_density_deviation",
    /// Walled cases: mass error in %, signed (paper Eq. 26).
    MassErrorPct => "mass_error_pct",
    /// Walled cases: largest particle speed.
    MaxSpeed => "max_speed",
    /// Still water: pressure at the bottom (linear fit of the deep particles).
    BottomPressure => "bottom_pressure",
    /// Still water: bottom pressure against `ρ̄ g H`, in %.
    BottomPressureErrorPct => "bottom_pressure_error_pct",
    /// Still water: interior pressure gradient against `ρ̄ g`, in %.
    InteriorDpdyErrorPct => "interior_dpdy_error_pct",
    /// Drag: pressure part of the coefficient.
    CdP => "cd_p",
    /// Drag: viscous part of the coefficient.
    CdV => "cd_v",
    /// Drag coefficient.
    Cd => "cd",
    /// Drag coefficient of the reference table at this time.
    CdReference => "cd_reference",
    /// RMS of the drag coefficient against the reference over `t ≥ drag.rms_from`.
    CdRmsError => "cd_rms_error",
    /// Largest drag coefficient of the run.
    CdPeak => "cd_peak",
    /// Its time (the step's mid-point).
    CdPeakTime => "cd_peak_time",
    /// Largest coefficient of the reference up to the run's end.
    CdReferencePeak => "cd_reference_peak",
    /// Its time.
    CdReferencePeakTime => "cd_reference_peak_time",
    /// Relaxation before t = 0: L∞(∇C) before.
    RelaxLinfGradcBefore => "relax_linf_gradc_before",
    /// Relaxation before t = 0: L∞(∇C) after.
    RelaxLinfGradcAfter => "relax_linf_gradc_after",
    /// Relaxation before t = 0: Newton–Raphson iterations.
    RelaxIterations => "relax_iterations",
    /// Open domains: mass that entered (inlets).
    MassIn => "mass_in",
    /// Open domains: mass that left (outlets, open faces of the box).
    MassOut => "mass_out",
    /// Open domains: particles in the domain.
    ParticleCount => "particle_count",
    /// Open domains: |in − out − change in the domain| over the mass in (over the starting
    /// mass while nothing has entered).
    MassBalanceError => "mass_balance_error",
    /// Walled cases: particles put back in front of a wall element they crossed within a
    /// step, summed over the run ([`crate::walls::return_crossings`]).
    WallReturns => "wall_returns",
    /// Walled cases with shifting: shifts undone because they crossed a wall element, summed
    /// over the run ([`crate::walls::hold_shifts`]).
    ShiftHolds => "shift_holds",
    /// Shifted cases with the density floor at a free surface: particles whose volume the
    /// floor lowered, counted once per shifting call and summed over the run
    /// ([`crate::shifting::floor_surface_density`]).
    SurfaceFloored => "surface_floored",
    /// The volume the floor took from them, summed over the run (m³ in 3D, m² in 2D).
    SurfaceFloorVolume => "surface_floor_volume",
    /// Jets: force on the wall group `plate` along the jet over the jet's momentum flux, now.
    PlateForceRatioInstant => "plate_force_ratio_instant",
    /// Jets: [`Metric::PlateForceRatioInstant`] averaged over the averaging window (the
    /// step forces weighted by their step lengths).
    PlateForceRatio => "plate_force_ratio",
    /// Jets on a body: force on the wall group `bucket` along the jet over the jet's momentum
    /// flux `ρQU` (about 2 for a jet turned back), now.
    ForceRatioInstant => "force_ratio_instant",
    /// Jets on a body: [`Metric::ForceRatioInstant`] averaged over the averaging window.
    ForceRatio => "force_ratio",
    /// Jets: time-averaged plate pressure coefficient `Cp = (p − p_∞)/(½ρU²)` at the probe
    /// `stagnation` (over `probes.average`).
    StagnationCp => "stagnation_cp",
    /// 2D jets: RMS over the probes of the line `plate` of their time-averaged `Cp` against
    /// Taylor's solution (paper §7.3, M = 13 probes over x/H ∈ [−2, 2]).
    CpRmse => "cp_rmse",
    /// L∞ of h|∇C| at the end (every run).
    LinfGradc => "linf_gradc",
    /// Newton–Raphson iterations of the shifting over the run.
    NewtonIterations => "newton_iterations",
    /// Wall seconds of the shifting and the ACS over the run.
    ShiftingSeconds => "shifting_seconds",
    /// Probes: samples inside the `probes.average` window (the whole run without it).
    ProbeSamplesAveraged => "probe_samples_averaged",
    /// Perturbed lattice: L∞(∇C) of the perturbed lattice.
    LinfGradcInitial => "linf_gradc_initial",
    /// Perturbed lattice: L∞(∇C) recomputed from scratch after the iterations.
    LinfGradcWorstCheck => "linf_gradc_worst_check",
    /// Perturbed lattice: distance of the worst particle to the nearest box face, in Δ.
    WorstDistanceToBoxFaceDx => "worst_distance_to_box_face_dx",
    /// Perturbed lattice: iterations to L∞(∇C) < 0.004 (−1: not reached).
    IterationsTo0004 => "iterations_to_0.004",
    /// Perturbed lattice: iterations to L∞(∇C) < 0.001 (−1: not reached).
    IterationsTo0001 => "iterations_to_0.001",
    /// Perturbed lattice: BiCGSTAB iterations per linear solve.
    BicgstabIterationsPerSolve => "bicgstab_iterations_per_solve",
    /// Perturbed lattice: linear solves stopped at their iteration limit.
    UnconvergedSolves => "unconverged_solves",
    /// Perturbed lattice: linear solves that broke down.
    FailedSolves => "failed_solves",
    /// Perturbed lattice: particles flagged for shifting.
    Flagged => "flagged",
    /// Perturbed lattice: non-zero blocks of the shifting matrix.
    MatrixBlocks => "matrix_blocks",
    /// Perturbed lattice: bytes of the shifting matrix.
    MatrixBytes => "matrix_bytes",
    /// Perturbed lattice: seconds per iteration in ∇C.
    SecondsPerIterationGradc => "seconds_per_iteration_gradc",
    /// Perturbed lattice: seconds per iteration in the matrix assembly.
    SecondsPerIterationAssembly => "seconds_per_iteration_assembly",
    /// Perturbed lattice: seconds per iteration in BiCGSTAB.
    SecondsPerIterationBicgstab => "seconds_per_iteration_bicgstab",
    /// Perturbed lattice: matrix bytes streamed per product over the solve time (a lower
    /// bound on the bandwidth the product reached).
    MatvecBandwidthGbPerS => "matvec_bandwidth_gb_per_s",
    /// Perturbed lattice on MPI ranks: the largest rank's fluid pairs over the mean (1 is a
    /// perfect balance of the shifting's work).
    RankPairImbalance => "rank_pair_imbalance",
    /// Perturbed lattice on MPI ranks: halo rows over owned rows, summed over the ranks.
    HaloOverOwned => "halo_over_owned",
    /// Perturbed lattice on MPI ranks: the shifting's halo built anew within the call (a
    /// call without a shift limit, as its particles moved).
    HaloRebuilds => "halo_rebuilds",
}

impl fmt::Display for Metric {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name())
    }
}

/// Metrics in the order a case reports them.
pub type Metrics = Vec<(Metric, f64)>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_parse_back() {
        let mut seen = std::collections::BTreeSet::new();
        for m in Metric::ALL {
            assert!(seen.insert(m.name()), "{m} twice");
            assert_eq!(Metric::parse(&m.name()).as_ref(), Some(m));
        }
        let f = Metric::Force {
            axis: 1,
            group: "square_2".into(),
        };
        assert_eq!(f.name(), "force_y_square_2");
        assert_eq!(Metric::parse("force_y_square_2"), Some(f));
        assert_eq!(Metric::parse("force_w_box"), None);
        for axis in 0..3 {
            for m in [Metric::MomentumIn { axis }, Metric::MomentumOut { axis }] {
                assert_eq!(Metric::parse(&m.name()), Some(m));
            }
        }
        assert_eq!(
            Metric::parse("momentum_in_z").unwrap().name(),
            "momentum_in_z"
        );
        assert_eq!(Metric::parse("momentum_out_w"), None);
        assert_eq!(Metric::parse("l2_q"), None);
    }
}
