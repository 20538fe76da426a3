//! Case files (TOML): schema, command-line overrides and validation.
//!
//! Every key can be overridden with `--set KEY=VALUE` (dotted path, TOML value syntax).
//! Unknown keys, wrong types and out-of-range values are errors naming the file, the key and
//! what is allowed; nothing falls back silently.

use crate::kernel::KernelChoice;
use crate::reconstruct::LimiterChoice;
use crate::riemann::RiemannChoice;
use crate::shifting::{self, AcsVolume, MatrixChoice};
use crate::solver::{GradientCorrection, Scheme, VolumeRate};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A case file could not be used.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("{file}: {message}")]
pub struct Error {
    /// The case file (or `--set`).
    pub file: String,
    /// What is wrong, naming the key and what is allowed.
    pub message: String,
}

/// Which flow a case sets up (key `case`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CaseKind {
    /// 2D Taylor–Green vortex (paper §7.1).
    TaylorGreen,
    /// 3D ABC (Beltrami) flow, an exact periodic 3D solution.
    Beltrami,
    /// Uniform flow (free-stream preservation).
    Uniform,
    /// A randomly perturbed periodic lattice recovered by L-NIIPS alone (no flow solve):
    /// the paper's §5 shifting test without walls, and the shifting benchmark.
    PerturbedLattice,
}

/// The box (key `[domain]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainSpec {
    /// Lower corner.
    pub lo: Vec<f64>,
    /// Upper corner.
    pub hi: Vec<f64>,
    /// Periodicity per axis.
    pub periodic: Vec<bool>,
}

/// Fluid properties (key `[fluid]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSpec {
    /// Reference density `ρ0`.
    #[serde(default = "one")]
    pub rho0: f64,
    /// Reference velocity `U`.
    #[serde(default = "one")]
    pub u_ref: f64,
    /// Reference length `L` for `Re = U L/ν` (default: the domain's x length).
    #[serde(default)]
    pub l_ref: Option<f64>,
    /// Reference speed of sound (default `10 U`).
    #[serde(default)]
    pub c0: Option<f64>,
    /// Tait exponent `γ`.
    #[serde(default = "seven")]
    pub gamma: f64,
}

impl Default for FluidSpec {
    fn default() -> Self {
        Self {
            rho0: 1.0,
            u_ref: 1.0,
            l_ref: None,
            c0: None,
            gamma: 7.0,
        }
    }
}

/// Spatial scheme (key `[scheme]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SchemeSpec {
    /// `"low_dissipation"` (default) or `"pvrs"` (the paper as printed).
    #[serde(default = "default_riemann")]
    pub riemann: RiemannChoice,
    /// Slope of the low-dissipation switch.
    #[serde(default = "three")]
    pub eta: f64,
    /// Floor of the low-dissipation switch β (0: none).
    #[serde(default)]
    pub beta_min: f64,
    /// `"minmod"` (default, the paper's), `"van_albada"`, `"none"`, `"first_order"`.
    #[serde(default = "default_limiter")]
    pub limiter: LimiterChoice,
    /// `"paper"` (default) or `"renormalised"`.
    #[serde(default = "default_volume")]
    pub volume: VolumeRate,
    /// `"none"` (default, the paper's `∇W_ij`) or `"symmetric"` (`½(L_i⁻¹ + L_j⁻¹)∇W_ij` in
    /// the volume rate and the pressure flux).
    #[serde(default = "default_correction")]
    pub correction: GradientCorrection,
    /// Remove the domain-mean volume rate (`false` by default; only for a domain filled
    /// with fluid: periodic or closed by walls, no free surface).
    #[serde(default)]
    pub volume_closure: bool,
}

impl Default for SchemeSpec {
    fn default() -> Self {
        let s = Scheme::default();
        Self {
            riemann: s.riemann,
            eta: s.eta,
            beta_min: s.beta_min,
            limiter: s.limiter,
            volume: s.volume,
            correction: s.correction,
            volume_closure: s.volume_closure,
        }
    }
}

/// Shifting method (key `shifting.method`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShiftingMethod {
    /// No shifting.
    None,
    /// L-NIIPS with the ACS (paper §3, §6).
    Lniips,
}

/// A shift limit: a fraction of Δ, or the word `"none"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Limit {
    /// Fraction of Δ.
    Fraction(f64),
    /// `"none"`: no limit.
    Word(String),
}

/// Particle shifting (key `[shifting]`); defaults are the paper's calibrated pair.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShiftingSpec {
    /// `"none"` (default) or `"lniips"`.
    #[serde(default = "default_shifting")]
    pub method: ShiftingMethod,
    /// Threshold on `h|∇C|` (0.004).
    #[serde(default = "default_threshold")]
    pub threshold: f64,
    /// Limit of the shift per step, fraction of Δ (0.02), or `"none"`.
    #[serde(default = "default_max_shift")]
    pub max_shift: Limit,
    /// Newton–Raphson iterations per step at most.
    #[serde(default = "default_max_newton")]
    pub max_newton: usize,
    /// Stop the Newton–Raphson loop when L∞(∇C) fell by less than this fraction (0: never).
    #[serde(default = "default_min_decrease")]
    pub min_decrease: f64,
    /// End the Newton–Raphson loop of a step once a particle reaches the limit.
    #[serde(default = "default_stop_at_limit")]
    pub stop_at_limit: bool,
    /// `"paper"` (Eq. 14 as printed) or `"newton"` (exact Jacobian).
    #[serde(default = "default_matrix")]
    pub matrix: MatrixChoice,
    /// ACS volume flux: `"paper"` (Eq. 16) or `"consistent"` (the mass flux's operator).
    #[serde(default = "default_acs_volume")]
    pub acs_volume: AcsVolume,
    /// BiCGSTAB relative tolerance (0.01).
    #[serde(default = "default_tol")]
    pub tol: f64,
    /// BiCGSTAB iterations at most (100).
    #[serde(default = "default_max_iter")]
    pub max_iter: usize,
}

impl Default for ShiftingSpec {
    fn default() -> Self {
        Self {
            method: ShiftingMethod::None,
            threshold: default_threshold(),
            max_shift: default_max_shift(),
            max_newton: default_max_newton(),
            min_decrease: default_min_decrease(),
            stop_at_limit: default_stop_at_limit(),
            matrix: default_matrix(),
            acs_volume: default_acs_volume(),
            tol: default_tol(),
            max_iter: default_max_iter(),
        }
    }
}

fn default_threshold() -> f64 {
    shifting::Params::default().threshold
}
fn default_max_shift() -> Limit {
    Limit::Fraction(shifting::Params::default().max_shift.unwrap_or(0.02))
}
fn default_max_newton() -> usize {
    shifting::Params::default().max_newton
}
fn default_acs_volume() -> AcsVolume {
    shifting::Params::default().acs_volume
}
fn default_min_decrease() -> f64 {
    shifting::Params::default().min_decrease
}
fn default_stop_at_limit() -> bool {
    shifting::Params::default().stop_at_limit
}
fn default_matrix() -> MatrixChoice {
    shifting::Params::default().matrix
}
fn default_tol() -> f64 {
    shifting::Params::default().solver.tol
}
fn default_max_iter() -> usize {
    shifting::Params::default().solver.max_iter
}

/// Initial state of the uniform case (key `[initial]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// Uniform velocity (uniform case).
    #[serde(default)]
    pub velocity: Option<Vec<f64>>,
    /// Uniform pressure (uniform case).
    #[serde(default)]
    pub pressure: f64,
}

/// Perturbed lattice (key `[lattice]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LatticeSpec {
    /// Uniform random perturbation per component, ± this fraction of Δ (METHOD.md §3 reads the
    /// paper's "20 % of Δ" as a range of 0.2Δ, i.e. ±0.1Δ).
    #[serde(default = "default_perturbation")]
    pub perturbation: f64,
    /// Seed of the perturbation.
    #[serde(default = "default_seed")]
    pub seed: u64,
}

impl Default for LatticeSpec {
    fn default() -> Self {
        Self {
            perturbation: default_perturbation(),
            seed: default_seed(),
        }
    }
}

fn default_perturbation() -> f64 {
    0.1
}
fn default_seed() -> u64 {
    1
}

/// Run guard (key `[guard]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GuardSpec {
    /// Allowed band of `ρ/ρ0`.
    #[serde(default = "default_band")]
    pub density_band: [f64; 2],
}

impl Default for GuardSpec {
    fn default() -> Self {
        Self {
            density_band: default_band(),
        }
    }
}

/// A whole case file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    /// Which flow.
    pub case: CaseKind,
    /// 2 or 3.
    pub dimension: usize,
    /// Particle spacing Δ.
    pub dx: f64,
    /// `h/Δ` (paper: 2).
    #[serde(default = "two")]
    pub h_over_dx: f64,
    /// Kernel.
    #[serde(default = "default_kernel")]
    pub kernel: KernelChoice,
    /// End time (every flow case; unused by `perturbed_lattice`).
    #[serde(default)]
    pub t_end: f64,
    /// CFL number of Eq. (3).
    #[serde(default = "default_cfl")]
    pub cfl: f64,
    /// Reynolds number `U L/ν`; 0 or absent: inviscid.
    #[serde(default)]
    pub re: f64,
    /// Kinematic viscosity, as an alternative to `re`.
    #[serde(default)]
    pub nu: Option<f64>,
    /// Gravity vector (default zero).
    #[serde(default)]
    pub gravity: Option<Vec<f64>>,
    /// Simulated time between VTK frames; 0: first and last frame only.
    #[serde(default)]
    pub output_interval: f64,
    /// Write a `series.csv` row every this many steps.
    #[serde(default = "one_usize")]
    pub series_every: usize,
    /// The box.
    pub domain: DomainSpec,
    /// Fluid properties.
    #[serde(default)]
    pub fluid: FluidSpec,
    /// Spatial scheme.
    #[serde(default)]
    pub scheme: SchemeSpec,
    /// Shifting.
    #[serde(default)]
    pub shifting: ShiftingSpec,
    /// Initial state (uniform case).
    #[serde(default)]
    pub initial: InitialSpec,
    /// Run guard.
    #[serde(default)]
    pub guard: GuardSpec,
    /// Perturbed-lattice case.
    #[serde(default)]
    pub lattice: LatticeSpec,
}

fn one() -> f64 {
    1.0
}
fn two() -> f64 {
    2.0
}
fn three() -> f64 {
    3.0
}
fn seven() -> f64 {
    7.0
}
fn one_usize() -> usize {
    1
}
fn default_cfl() -> f64 {
    0.2
}
fn default_band() -> [f64; 2] {
    [0.5, 2.0]
}
fn default_kernel() -> KernelChoice {
    KernelChoice::WendlandC6
}
fn default_riemann() -> RiemannChoice {
    Scheme::default().riemann
}
fn default_limiter() -> LimiterChoice {
    Scheme::default().limiter
}
fn default_volume() -> VolumeRate {
    Scheme::default().volume
}
fn default_correction() -> GradientCorrection {
    Scheme::default().correction
}
fn default_shifting() -> ShiftingMethod {
    ShiftingMethod::None
}

impl Case {
    /// Reads a case file and applies `KEY=VALUE` overrides.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, Error> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| Error {
            file: file.clone(),
            message: format!("cannot read the case file: {e}"),
        })?;
        Self::parse(&text, &file, overrides)
    }

    /// Parses case text (`file` names it in errors) and applies overrides.
    pub fn parse(text: &str, file: &str, overrides: &[String]) -> Result<Self, Error> {
        let err = |message: String| Error {
            file: file.to_string(),
            message,
        };
        let mut table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| err(format!("{e}")))?;
        for o in overrides {
            apply_override(&mut table, o).map_err(|m| err(format!("--set {o}: {m}")))?;
        }
        // Deserialise from text so that errors quote the offending line and key; with
        // overrides, the text is the case re-written with them applied.
        let case: Case = if overrides.is_empty() {
            toml::from_str(text).map_err(|e: toml::de::Error| err(format!("{e}")))?
        } else {
            let merged = toml::to_string(&table).map_err(|e| err(format!("{e}")))?;
            toml::from_str(&merged).map_err(|e: toml::de::Error| {
                err(format!("(with the --set overrides applied) {e}"))
            })?
        };
        case.validate().map_err(err)?;
        Ok(case)
    }

    fn validate(&self) -> Result<(), String> {
        let d = self.dimension;
        if d != 2 && d != 3 {
            return Err(format!("key `dimension` = {d}: allowed values are 2 and 3"));
        }
        let need = match self.case {
            CaseKind::TaylorGreen => Some(2),
            CaseKind::Beltrami => Some(3),
            CaseKind::Uniform | CaseKind::PerturbedLattice => None,
        };
        if let Some(n) = need {
            if n != d {
                return Err(format!(
                    "key `dimension` = {d}: case `{:?}` needs dimension {n}",
                    self.case
                ));
            }
        }
        for (k, v) in [
            ("domain.lo", self.domain.lo.len()),
            ("domain.hi", self.domain.hi.len()),
            ("domain.periodic", self.domain.periodic.len()),
        ] {
            if v != d {
                return Err(format!(
                    "key `{k}` has {v} entries: it needs one per dimension ({d})"
                ));
            }
        }
        for a in 0..d {
            let (lo, hi) = (self.domain.lo[a], self.domain.hi[a]);
            if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                return Err(format!(
                    "keys `domain.lo`/`domain.hi` axis {a}: need finite lo < hi, got {lo} and {hi}"
                ));
            }
        }
        positive("dx", self.dx)?;
        range("h_over_dx", self.h_over_dx, 1.0, 4.0)?;
        if self.case == CaseKind::PerturbedLattice {
            range("lattice.perturbation", self.lattice.perturbation, 0.0, 0.5)?;
            if self.shifting.method != ShiftingMethod::Lniips {
                return Err(
                    "key `shifting.method`: case `perturbed_lattice` needs \"lniips\"".into(),
                );
            }
        } else {
            positive("t_end", self.t_end)?;
        }
        if !(self.cfl > 0.0 && self.cfl <= 1.0) {
            return Err(format!("key `cfl` = {}: allowed is 0 < cfl ≤ 1", self.cfl));
        }
        if !(self.re.is_finite() && self.re >= 0.0) {
            return Err(format!(
                "key `re` = {}: allowed is re ≥ 0 (0: inviscid)",
                self.re
            ));
        }
        if let Some(nu) = self.nu {
            if !(nu.is_finite() && nu >= 0.0) {
                return Err(format!("key `nu` = {nu}: allowed is nu ≥ 0"));
            }
            if self.re > 0.0 && nu > 0.0 {
                return Err("keys `re` and `nu` both set: give one of them".into());
            }
        }
        if let Some(g) = &self.gravity {
            if g.len() != d || g.iter().any(|x| !x.is_finite()) {
                return Err(format!("key `gravity` needs {d} finite numbers, got {g:?}"));
            }
        }
        if !(self.output_interval.is_finite() && self.output_interval >= 0.0) {
            return Err(format!(
                "key `output_interval` = {}: allowed is ≥ 0 (0: first and last frame)",
                self.output_interval
            ));
        }
        if self.series_every == 0 {
            return Err("key `series_every` = 0: allowed is ≥ 1".into());
        }
        positive("fluid.rho0", self.fluid.rho0)?;
        positive("fluid.u_ref", self.fluid.u_ref)?;
        if let Some(l) = self.fluid.l_ref {
            positive("fluid.l_ref", l)?;
        }
        if let Some(c) = self.fluid.c0 {
            positive("fluid.c0", c)?;
        }
        range("fluid.gamma", self.fluid.gamma, 1.0, 15.0)?;
        positive("scheme.eta", self.scheme.eta)?;
        range("scheme.beta_min", self.scheme.beta_min, 0.0, 1.0)?;
        let sh = &self.shifting;
        range("shifting.threshold", sh.threshold, 0.0, 10.0)?;
        match &sh.max_shift {
            Limit::Fraction(f) => range("shifting.max_shift", *f, 1e-6, 1.0)?,
            Limit::Word(w) if w == "none" => {}
            Limit::Word(w) => return Err(format!("key `shifting.max_shift` = \"{w}\": allowed is a fraction of dx in (0, 1] or \"none\"")),
        }
        if sh.max_newton == 0 || sh.max_iter == 0 {
            return Err("keys `shifting.max_newton` and `shifting.max_iter` must be ≥ 1".into());
        }
        range("shifting.tol", sh.tol, 1e-14, 1.0)?;
        range("shifting.min_decrease", sh.min_decrease, 0.0, 1.0)?;
        let [lo, hi] = self.guard.density_band;
        if !(lo > 0.0 && lo < 1.0 && hi > 1.0 && hi.is_finite()) {
            return Err(format!(
                "key `guard.density_band` = [{lo}, {hi}]: need 0 < lo < 1 < hi"
            ));
        }
        if self.case == CaseKind::Uniform {
            match &self.initial.velocity {
                Some(v) if v.len() == d && v.iter().all(|x| x.is_finite()) => {}
                _ => {
                    return Err(format!(
                        "key `initial.velocity`: the uniform case needs {d} finite numbers"
                    ))
                }
            }
        }
        if !self.initial.pressure.is_finite() {
            return Err("key `initial.pressure` must be finite".into());
        }
        if matches!(
            self.case,
            CaseKind::TaylorGreen | CaseKind::Beltrami | CaseKind::PerturbedLattice
        ) {
            if self.domain.periodic.iter().any(|p| !p) {
                return Err(format!(
                    "key `domain.periodic`: case `{:?}` needs every axis periodic",
                    self.case
                ));
            }
            let l0 = self.domain.hi[0] - self.domain.lo[0];
            for a in 1..d {
                let l = self.domain.hi[a] - self.domain.lo[a];
                if (l - l0).abs() > 1e-12 * l0 {
                    return Err(format!(
                        "keys `domain.lo`/`domain.hi`: case `{:?}` needs a square/cubic box",
                        self.case
                    ));
                }
            }
        }
        Ok(())
    }

    /// Reference length for the Reynolds number.
    pub fn l_ref(&self) -> f64 {
        self.fluid
            .l_ref
            .unwrap_or(self.domain.hi[0] - self.domain.lo[0])
    }

    /// Reference speed of sound.
    pub fn c0(&self) -> f64 {
        self.fluid.c0.unwrap_or(10.0 * self.fluid.u_ref)
    }

    /// Kinematic viscosity from `re` or `nu`.
    pub fn nu(&self) -> f64 {
        match self.nu {
            Some(nu) if nu > 0.0 => nu,
            _ if self.re > 0.0 => self.fluid.u_ref * self.l_ref() / self.re,
            _ => 0.0,
        }
    }

    /// L-NIIPS parameters, or `None` without shifting.
    pub fn shifting_params(&self) -> Option<shifting::Params> {
        let sh = &self.shifting;
        (sh.method == ShiftingMethod::Lniips).then_some(shifting::Params {
            threshold: sh.threshold,
            max_shift: match sh.max_shift {
                Limit::Fraction(f) => Some(f),
                Limit::Word(_) => None,
            },
            max_newton: sh.max_newton,
            min_decrease: sh.min_decrease,
            stop_at_limit: sh.stop_at_limit,
            matrix: sh.matrix,
            acs_volume: sh.acs_volume,
            solver: crate::linalg::Params {
                tol: sh.tol,
                max_iter: sh.max_iter,
            },
        })
    }

    /// The spatial scheme.
    pub fn scheme(&self) -> Scheme {
        Scheme {
            kernel: self.kernel,
            riemann: self.scheme.riemann,
            eta: self.scheme.eta,
            beta_min: self.scheme.beta_min,
            limiter: self.scheme.limiter,
            volume: self.scheme.volume,
            correction: self.scheme.correction,
            volume_closure: self.scheme.volume_closure,
        }
    }
}

fn positive(key: &str, x: f64) -> Result<(), String> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(format!("key `{key}` = {x}: allowed is a finite number > 0"))
    }
}

fn range(key: &str, x: f64, lo: f64, hi: f64) -> Result<(), String> {
    if x.is_finite() && x >= lo && x <= hi {
        Ok(())
    } else {
        Err(format!("key `{key}` = {x}: allowed is {lo} ≤ {key} ≤ {hi}"))
    }
}

/// Sets `a.b.c = VALUE` in `table`; `VALUE` is read as a TOML value, or as a string when it
/// is not one (so `--set scheme.limiter=minmod` works without quotes).
fn apply_override(table: &mut toml::Table, spec: &str) -> Result<(), String> {
    let (key, value) = spec
        .split_once('=')
        .ok_or_else(|| "expected KEY=VALUE".to_string())?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(|k| k.trim().is_empty()) {
        return Err(format!("`{key}` is not a dotted key path"));
    }
    let value = value.trim();
    let parsed: toml::Value = match format!("v = {value}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").expect("key v was just parsed"),
        Err(_) => toml::Value::String(value.to_string()),
    };
    let parts: Vec<&str> = key.split('.').map(str::trim).collect();
    let mut t = table;
    for p in &parts[..parts.len() - 1] {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry
            .as_table_mut()
            .ok_or_else(|| format!("`{p}` is not a table in the case file"))?;
    }
    t.insert(parts[parts.len() - 1].to_string(), parsed);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const TGV: &str = r#"
case = "taylor_green"
dimension = 2
dx = 0.05
t_end = 0.2
[domain]
lo = [0.0, 0.0]
hi = [1.0, 1.0]
periodic = [true, true]
"#;

    #[test]
    fn defaults_and_overrides() {
        let c = Case::parse(TGV, "tgv.toml", &[]).unwrap();
        assert_eq!(c.cfl, 0.2);
        assert_eq!(c.h_over_dx, 2.0);
        assert_eq!(c.c0(), 10.0);
        assert_eq!(c.nu(), 0.0);
        let c = Case::parse(
            TGV,
            "tgv.toml",
            &[
                "dx=0.02".into(),
                "re=100".into(),
                "scheme.limiter=van_albada".into(),
            ],
        )
        .unwrap();
        assert_eq!(c.dx, 0.02);
        assert!((c.nu() - 0.01).abs() < 1e-15);
        assert_eq!(c.scheme.limiter, LimiterChoice::VanAlbada);
    }

    #[test]
    fn errors_name_file_key_and_allowed_values() {
        let e = Case::parse(TGV, "tgv.toml", &["cfl=3".into()]).unwrap_err();
        assert!(
            e.to_string().contains("tgv.toml") && e.to_string().contains("cfl"),
            "{e}"
        );
        let e = Case::parse(TGV, "tgv.toml", &["shifting.thresold=0.1".into()]).unwrap_err();
        assert!(e.to_string().contains("thresold"), "{e}");
        let e = Case::parse(TGV, "tgv.toml", &["scheme.limiter=superbee".into()]).unwrap_err();
        assert!(
            e.to_string().contains("superbee") && e.to_string().contains("minmod"),
            "{e}"
        );
        let e = Case::parse(TGV, "tgv.toml", &["dx=\"a\"".into()]).unwrap_err();
        assert!(
            e.to_string().contains("dx") || e.to_string().contains("float"),
            "{e}"
        );
        let e = Case::parse(
            &TGV.replace("dimension = 2", "dimension = 4"),
            "x.toml",
            &[],
        )
        .unwrap_err();
        assert!(e.to_string().contains("dimension"), "{e}");
        let e = Case::parse("dx = [", "bad.toml", &[]).unwrap_err();
        assert!(e.to_string().starts_with("bad.toml"), "{e}");
        let e = Case::parse(TGV, "tgv.toml", &["nokey".into()]).unwrap_err();
        assert!(e.to_string().contains("KEY=VALUE"), "{e}");
    }
}
