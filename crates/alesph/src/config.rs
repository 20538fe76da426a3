//! Case files (TOML): schema, command-line overrides and validation.
//!
//! Every key can be overridden with `--set KEY=VALUE` (dotted path, TOML value syntax).
//! Unknown keys, wrong types and out-of-range values are errors naming the file, the key and
//! what is allowed; nothing falls back silently.

use crate::fluxes::{WallExtrapolation, WallPressure};
use crate::kernel::KernelChoice;
use crate::linalg::Preconditioner;
pub use crate::preset::Preset;
use crate::reconstruct::LimiterChoice;
use crate::riemann::RiemannChoice;
use crate::shifting::{self, AcsVolume, AcsWalls, MatrixChoice, Product};
use crate::solver::{GradientCorrection, Scheme, VolumeRate};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A case file could not be used.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("{file}: {problem}")]
pub struct Error {
    /// The case file.
    pub file: String,
    /// What is wrong with it.
    pub problem: Problem,
}

/// What is wrong with a case file: the key, the value and what is allowed.
#[derive(Clone, Debug, PartialEq)]
pub enum Problem {
    /// The file cannot be read.
    Read(String),
    /// TOML syntax, an unknown key or a value of the wrong type (the TOML reader's message,
    /// which quotes the line and names the key and the allowed values).
    Toml(String),
    /// A `--set KEY=VALUE` that is malformed or sets a value the case cannot take.
    Override {
        /// The override as given.
        spec: String,
        /// What is wrong.
        message: String,
    },
    /// A key's value (or its absence: `value` is `None`) is not allowed.
    Value {
        /// Dotted key path (`walls[0].lo` for an entry of an array of tables).
        key: String,
        /// The value as written, if the key is set.
        value: Option<String>,
        /// What is allowed, as a phrase.
        allowed: String,
    },
    /// Keys whose values contradict each other.
    Keys {
        /// The keys involved.
        keys: Vec<String>,
        /// What is allowed, as a phrase.
        allowed: String,
    },
}

impl std::fmt::Display for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Problem::Read(e) => write!(f, "cannot read the case file: {e}"),
            Problem::Toml(e) => f.write_str(e),
            Problem::Override { spec, message } => write!(f, "--set {spec}: {message}"),
            Problem::Value {
                key,
                value: Some(v),
                allowed,
            } => write!(f, "key `{key}` = {v}: {allowed}"),
            Problem::Value {
                key,
                value: None,
                allowed,
            } => write!(f, "key `{key}`: {allowed}"),
            Problem::Keys { keys, allowed } => {
                let k: Vec<String> = keys.iter().map(|k| format!("`{k}`")).collect();
                write!(f, "keys {}: {allowed}", k.join(", "))
            }
        }
    }
}

impl Problem {
    /// The key named, if one is.
    pub fn key(&self) -> Option<&str> {
        match self {
            Problem::Value { key, .. } => Some(key),
            Problem::Keys { keys, .. } => keys.first().map(String::as_str),
            _ => None,
        }
    }
}

/// `key = value` is not allowed.
fn bad(
    key: impl Into<String>,
    value: impl std::fmt::Display,
    allowed: impl Into<String>,
) -> Problem {
    Problem::Value {
        key: key.into(),
        value: Some(value.to_string()),
        allowed: allowed.into(),
    }
}

/// `key` is missing or has the wrong shape.
fn needs(key: impl Into<String>, allowed: impl Into<String>) -> Problem {
    Problem::Value {
        key: key.into(),
        value: None,
        allowed: allowed.into(),
    }
}

/// `keys` contradict each other.
fn clash(keys: &[&str], allowed: impl Into<String>) -> Problem {
    Problem::Keys {
        keys: keys.iter().map(|k| k.to_string()).collect(),
        allowed: allowed.into(),
    }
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
    /// A randomly perturbed lattice recovered by L-NIIPS alone (no flow solve): periodic (the
    /// shifting benchmark), or inside walls (the paper's §5 cube test).
    PerturbedLattice,
    /// Fluid at rest (or at `initial.velocity`) filling the domain box minus the solids of
    /// `[[walls]]`: closed tanks, the moving square (SPHERIC Test 06).
    Tank,
    /// An open domain, empty at the start, fed by `[[inlets]]` (nozzles) onto `[[walls]]`
    /// (plates, buckets); what leaves is removed (`domain.outflow`, `[[outlets]]`).
    Jet,
}

/// Geometry of a wall group (key `walls.shape`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallShape {
    /// Axis-aligned box `lo`–`hi` (2D or 3D).
    Box,
    /// 2D polyline through `vertices`, fluid on its left (closed with `closed = true`).
    Polyline,
    /// 3D planar polygon, vertices counter-clockwise seen from the fluid.
    Polygon,
    /// 3D closed surface from an STL file (`file`, `units`, `fluid`; optional `scale`,
    /// `rotate`, `translate`, `sharp_angle`, `edge_refine`, `thin`).
    Stl,
}

/// Length unit of an STL file (key `walls.units`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Units {
    /// Metres.
    M,
    /// Centimetres.
    Cm,
    /// Millimetres.
    Mm,
    /// Inches.
    In,
}

impl Units {
    /// Metres per unit.
    pub fn metres(self) -> f64 {
        match self {
            Units::M => 1.0,
            Units::Cm => 0.01,
            Units::Mm => 0.001,
            Units::In => 0.0254,
        }
    }
}

/// What to do with a solid sheet thinner than the kernel support (key `walls.thin`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ThinSheets {
    /// Refuse the case, naming the place (default).
    Error,
    /// Accept it (the run reports how many elements lie on such sheets).
    Allow,
}

/// A rotation of an STL surface (array of tables `[[walls.rotate]]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotateSpec {
    /// Axis through the origin (3 numbers, not all zero).
    pub axis: Vec<f64>,
    /// Angle in degrees, right-handed about the axis.
    pub degrees: f64,
}

/// Which side of a box holds the fluid (key `walls.fluid`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FluidSide {
    /// A tank: fluid inside the box.
    Inside,
    /// An obstacle: fluid around the box.
    Outside,
}

/// Motion kinds (key `walls.motion.kind`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionKind {
    /// At rest.
    Fixed,
    /// Translation along `direction` with a constant `speed` or a `file` table.
    Translation,
    /// Rotation at `omega` about `axis` through `centre`.
    Rotation,
}

/// Motion of a wall group (key `[walls.motion]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionSpec {
    /// `"fixed"`, `"translation"` or `"rotation"`.
    pub kind: MotionKind,
    /// Translation direction (normalised).
    #[serde(default)]
    pub direction: Option<Vec<f64>>,
    /// Constant translation speed.
    #[serde(default)]
    pub speed: Option<f64>,
    /// Table of the translation (relative paths are relative to the case file).
    #[serde(default)]
    pub file: Option<String>,
    /// 1-based column of time in `file`.
    #[serde(default = "one_usize")]
    pub time_column: usize,
    /// 1-based column of speed in `file`.
    #[serde(default)]
    pub speed_column: Option<usize>,
    /// 1-based column of position in `file` (optional; else the speed is integrated).
    #[serde(default)]
    pub position_column: Option<usize>,
    /// Rotation centre.
    #[serde(default)]
    pub centre: Option<Vec<f64>>,
    /// Rotation axis (3D; normalised).
    #[serde(default)]
    pub axis: Option<Vec<f64>>,
    /// Angular velocity (rad/s).
    #[serde(default)]
    pub omega: Option<f64>,
}

/// One wall group (array of tables `[[walls]]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    /// Name (outputs: force columns).
    pub name: String,
    /// Geometry.
    pub shape: WallShape,
    /// Box lower corner.
    #[serde(default)]
    pub lo: Option<Vec<f64>>,
    /// Box upper corner.
    #[serde(default)]
    pub hi: Option<Vec<f64>>,
    /// Box: fluid `"inside"` or `"outside"`.
    #[serde(default)]
    pub fluid: Option<FluidSide>,
    /// Polyline/polygon vertices.
    #[serde(default)]
    pub vertices: Option<Vec<Vec<f64>>>,
    /// Close the polyline.
    #[serde(default)]
    pub closed: bool,
    /// STL file (relative paths are relative to the case file).
    #[serde(default)]
    pub file: Option<String>,
    /// STL length unit: `"m"`, `"cm"`, `"mm"` or `"in"`.
    #[serde(default)]
    pub units: Option<Units>,
    /// STL: extra scale factor after the units (default 1).
    #[serde(default)]
    pub scale: Option<f64>,
    /// STL: rotations about the origin after scaling, in order.
    #[serde(default)]
    pub rotate: Option<Vec<RotateSpec>>,
    /// STL: translation after the rotations (metres).
    #[serde(default)]
    pub translate: Option<Vec<f64>>,
    /// STL: pieces facing more than this many degrees apart within Δ/2 get finer elements
    /// (default 30).
    #[serde(default)]
    pub sharp_angle: Option<f64>,
    /// STL: element size at sharp places over Δ, in (0, 1] (default 0.5).
    #[serde(default)]
    pub edge_refine: Option<f64>,
    /// STL: `"error"` (default) or `"allow"` for sheets thinner than the kernel support.
    #[serde(default)]
    pub thin: Option<ThinSheets>,
    /// `"no_slip"` (default) or `"free_slip"`.
    #[serde(default = "default_slip")]
    pub slip: crate::walls::Slip,
    /// Motion (default fixed).
    #[serde(default)]
    pub motion: Option<MotionSpec>,
}

fn default_slip() -> crate::walls::Slip {
    crate::walls::Slip::NoSlip
}

/// Advection correction options (key `[acs]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AcsSpec {
    /// Wall terms: `"impermeable"` (default: no mass or momentum through walls, total mass
    /// exact), `"paper"` (Eq. 20: they carry mass through the walls, so a closed tank's mass
    /// drifts with the shifting) or `"none"` (the paper's "without wall contribution"); see
    /// `shifting/acs.rs`.
    #[serde(default = "default_acs_walls")]
    pub walls: AcsWalls,
}

fn default_acs_walls() -> AcsWalls {
    AcsWalls::Impermeable
}

impl Default for AcsSpec {
    fn default() -> Self {
        Self {
            walls: default_acs_walls(),
        }
    }
}

fn yes() -> bool {
    true
}

/// Drag coefficient of a wall group against a reference history (key `[drag]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DragSpec {
    /// The wall group.
    pub group: String,
    /// `C = F_x/(½ ρ0 U² L)` uses this axis for the drag (default 0, x).
    #[serde(default)]
    pub axis: usize,
    /// Reference file with columns `t, C_p, C_v` (headers skipped); relative to the case file.
    #[serde(default)]
    pub reference: Option<String>,
    /// Start of the RMS window of `cd_rms_error` (tU/L).
    #[serde(default = "one")]
    pub rms_from: f64,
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
    /// Remove particles that leave the box through a non-periodic face (an open domain: jets,
    /// channels). Off, a particle outside the box is an error of the case; on, what leaves is
    /// booked as `mass_out`.
    #[serde(default, skip_serializing_if = "is_false")]
    pub outflow: bool,
}

fn is_false(b: &bool) -> bool {
    !*b
}

/// An inlet (key `[[inlets]]`): a nozzle face (a slot of `width` in 2D, a disc of diameter
/// `width` in 3D) through `centre`, normal to `direction`, through which fluid enters along
/// `direction` at `speed` (after a `ramp` of that duration) and the pressure `pressure`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InletSpec {
    /// Name (unique among the inlets and the wall groups: its face is a wall group).
    pub name: String,
    /// Centre of the face.
    pub centre: Vec<f64>,
    /// Direction of the inflow, into the fluid (normalised).
    pub direction: Vec<f64>,
    /// Slot width (2D) or disc diameter (3D).
    pub width: f64,
    /// Inflow speed.
    pub speed: f64,
    /// Duration of the smooth start `sin²(πt/2T)` (0: none).
    #[serde(default)]
    pub ramp: f64,
    /// Pressure of the inflowing fluid: with `density = "prescribed"` its density through
    /// the equation of state at every face; with `"riemann"` a dry face's.
    #[serde(default)]
    pub pressure: f64,
    /// How the exterior density is set (`crate::population::InletDensity`): `"prescribed"`
    /// (default: from `pressure`) or `"riemann"` (the face's partial Riemann problem).
    #[serde(default)]
    pub density: crate::population::InletDensity,
}

/// A symmetry plane (key `[[symmetry]]`, `crate::symmetry`): the plane through `point` with
/// normal `normal` pointing into the fluid; the fluid on the other side is the mirror image.
/// Several planes must be mutually orthogonal.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SymmetrySpec {
    /// A point of the plane.
    pub point: Vec<f64>,
    /// Normal into the fluid (normalised).
    pub normal: Vec<f64>,
}

/// An outlet (key `[[outlets]]`): particles that enter the box `[lo, hi]` are removed at the
/// start of the next step and booked as `mass_out`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutletSpec {
    /// Name (unique among the outlets).
    pub name: String,
    /// Lower corner of the outlet box.
    pub lo: Vec<f64>,
    /// Upper corner.
    pub hi: Vec<f64>,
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
    /// `"alesph"` (default: the library's defaults, the best measured) or `"paper"` (the
    /// paper's scheme as printed; see `preset.rs` for the keys it sets).
    #[serde(default)]
    pub preset: Preset,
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
    /// Wall pressure: `"pvrs"` (default, full acoustic term), `"scheme"` (the `riemann`
    /// solver on the mirror problem) or `"extrapolated"` (no impermeability term).
    #[serde(default = "default_wall_pressure")]
    pub wall_pressure: WallPressure,
    /// Extrapolation of the particle's state to the wall plane: `"bounded"` (default: by the
    /// largest difference to a fluid neighbour, `reconstruct::Spread`) or `"unbounded"` (the
    /// gradient's, as printed in the paper).
    #[serde(default = "default_wall_extrapolation")]
    pub wall_extrapolation: WallExtrapolation,
    /// `"none"` (default, the paper's `∇W_ij`) or `"symmetric"` (`½(L_i⁻¹ + L_j⁻¹)∇W_ij` in
    /// the volume rate and the pressure flux).
    #[serde(default = "default_correction")]
    pub correction: GradientCorrection,
    /// Remove the domain-mean volume rate (`false` by default; only for a domain filled
    /// with fluid: periodic or closed by walls, no free surface).
    #[serde(default)]
    pub volume_closure: bool,
    /// Gravity: `"well_balanced"` (default: the pressure fluxes subtract the hydrostatic
    /// reference, see `hydrostatic.rs`) or `"plain"` (`m g` on every particle, the pressure
    /// gradient of the whole pressure).
    #[serde(default = "default_gravity_form")]
    pub gravity: GravityForm,
    /// Walls whose crossings are put back (`walls::crossing`): `"fixed_walls"` (default),
    /// `"all_walls"` (moving bodies too) or `"none"` (the paper's walls, pressure alone).
    #[serde(default = "default_wall_guard")]
    pub wall_guard: crate::walls::WallGuard,
}

fn default_wall_guard() -> crate::walls::WallGuard {
    Scheme::default().wall_guard
}

/// How gravity enters the momentum equation (key `scheme.gravity`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GravityForm {
    /// `−∇(p − p_h) + (ρ − ρ_h) g` with the hydrostatic `p_h` (default).
    WellBalanced,
    /// `−∇p + ρ g`.
    Plain,
}

fn default_gravity_form() -> GravityForm {
    GravityForm::WellBalanced
}

fn default_wall_pressure() -> WallPressure {
    Scheme::default().wall_pressure
}

fn default_wall_extrapolation() -> WallExtrapolation {
    Scheme::default().wall_extrapolation
}

impl Default for SchemeSpec {
    fn default() -> Self {
        let s = Scheme::default();
        Self {
            preset: Preset::Alesph,
            riemann: s.riemann,
            eta: s.eta,
            beta_min: s.beta_min,
            limiter: s.limiter,
            volume: s.volume,
            wall_pressure: s.wall_pressure,
            wall_extrapolation: s.wall_extrapolation,
            correction: s.correction,
            volume_closure: s.volume_closure,
            gravity: default_gravity_form(),
            wall_guard: s.wall_guard,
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
    /// `"lniips"` (default) or `"none"`.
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
    /// How BiCGSTAB multiplies by the matrix: `"stored"` (assembled once per Newton
    /// iteration) or `"matrix_free"` (its blocks recomputed in every product: the same
    /// iterates to rounding, without the matrix's memory). Left out of the serialised case when
    /// `"stored"`, so that the fingerprints of the cases written before the key existed do not
    /// change.
    #[serde(default, skip_serializing_if = "is_stored")]
    pub product: Product,
    /// ACS volume flux: `"paper"` (Eq. 16) or `"consistent"` (the mass flux's operator).
    #[serde(default = "default_acs_volume")]
    pub acs_volume: AcsVolume,
    /// BiCGSTAB relative tolerance (0.01).
    #[serde(default = "default_tol")]
    pub tol: f64,
    /// BiCGSTAB iterations at most (100).
    #[serde(default = "default_max_iter")]
    pub max_iter: usize,
    /// An unconverged BiCGSTAB solve gives its last iterate (`false`, default: the paper's
    /// Algorithm 1) or its least-residual one (`true`). Left out of the serialised case when
    /// `false`, so that the fingerprints of the cases written before the key existed do not
    /// change.
    #[serde(default = "default_keep_best", skip_serializing_if = "is_false")]
    pub keep_best: bool,
    /// BiCGSTAB's preconditioner: `"none"` (the paper's Algorithm 1) or `"block_jacobi"`
    /// (the inverted diagonal blocks on the right; needs `product = "stored"`). Left out of
    /// the serialised case when `"none"`, so that the fingerprints of the cases written
    /// before the key existed do not change.
    #[serde(default, skip_serializing_if = "is_no_preconditioner")]
    pub preconditioner: Preconditioner,
    /// Free-surface treatment of the shifting and the ACS (`shifting/surface.rs`): `"auto"`
    /// (default: on when [`Case::open_domain`] finds a side of the fluid that is neither
    /// periodic nor walled), `"on"` or `"off"`. It also decides whether the case has a free
    /// surface for the options that assume a closed domain (`scheme.volume_closure`). Left out
    /// of the serialised case when `"auto"`, so that the fingerprints of the cases written
    /// before the key existed do not change.
    #[serde(default, skip_serializing_if = "FreeSurfaceMode::is_auto")]
    pub free_surface: FreeSurfaceMode,
    /// With the free-surface treatment: `"floor"` (default) floors the density of the
    /// surface particles and their second layer at `ρ0 (1 − surface_density_slack)` after the
    /// ACS, by their volume (`shifting/surface_density.rs`); `"free"` leaves it (the paper).
    #[serde(default = "default_surface_density")]
    pub surface_density: shifting::SurfaceDensity,
    /// How far below `ρ0` the floor sits, as a fraction of `ρ0` (0 ≤ slack ≤ 0.1; default
    /// [`shifting::SURFACE_DENSITY_SLACK`] = 3e-3, the best measured on the 3D jet). Left out
    /// of the serialised case at the default, so that the fingerprints of the cases written
    /// before the key existed do not change.
    #[serde(
        default = "default_surface_density_slack",
        skip_serializing_if = "is_default_surface_density_slack"
    )]
    pub surface_density_slack: f64,
}

/// Free-surface treatment (key `shifting.free_surface`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FreeSurfaceMode {
    /// On when the domain is open ([`Case::open_domain`]).
    #[default]
    Auto,
    /// Always on: detection at every shifting call.
    On,
    /// Off: the domain is closed or periodic (no detection, no cost).
    Off,
}

impl FreeSurfaceMode {
    fn is_auto(&self) -> bool {
        *self == FreeSurfaceMode::Auto
    }
}

impl Default for ShiftingSpec {
    fn default() -> Self {
        Self {
            method: default_shifting(),
            threshold: default_threshold(),
            max_shift: default_max_shift(),
            max_newton: default_max_newton(),
            min_decrease: default_min_decrease(),
            stop_at_limit: default_stop_at_limit(),
            matrix: default_matrix(),
            product: Product::default(),
            acs_volume: default_acs_volume(),
            tol: default_tol(),
            max_iter: default_max_iter(),
            keep_best: default_keep_best(),
            preconditioner: Preconditioner::None,
            free_surface: FreeSurfaceMode::Auto,
            surface_density: default_surface_density(),
            surface_density_slack: default_surface_density_slack(),
        }
    }
}

fn default_surface_density() -> shifting::SurfaceDensity {
    shifting::SurfaceDensity::Floor
}
fn default_surface_density_slack() -> f64 {
    shifting::SURFACE_DENSITY_SLACK
}
fn is_default_surface_density_slack(x: &f64) -> bool {
    *x == shifting::SURFACE_DENSITY_SLACK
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
fn is_no_preconditioner(p: &Preconditioner) -> bool {
    *p == Preconditioner::None
}
fn is_stored(p: &Product) -> bool {
    *p == Product::Stored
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
fn default_keep_best() -> bool {
    shifting::Params::default().solver.keep_best
}

/// Initial state of the uniform and tank cases (key `[initial]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// Uniform velocity (uniform case; tank, default rest).
    #[serde(default)]
    pub velocity: Option<Vec<f64>>,
    /// Uniform pressure (uniform and tank cases); with `hydrostatic`, the pressure at the
    /// top of the fluid.
    #[serde(default)]
    pub pressure: f64,
    /// Tank: start from the hydrostatic state of the Tait fluid under `gravity` (density and
    /// pressure from `hydrostatic.rs`, `pressure` at the top of the fluid). Default: `true`
    /// when the case has gravity, `false` otherwise.
    #[serde(default)]
    pub hydrostatic: Option<bool>,
    /// Tank: relax the lattice to the walls before t = 0 with L-NIIPS (no limit, no ACS), since
    /// a cell-centred lattice next to a wall has h|∇C| ≈ 0.04 (the boundary-integral quadrature
    /// defect), above the shifting threshold.
    #[serde(default = "yes")]
    pub relax: bool,
    /// Target of the relaxation, L∞(∇C).
    #[serde(default = "default_relax_to")]
    pub relax_to: f64,
    /// Newton–Raphson iterations of the relaxation at most.
    #[serde(default = "default_relax_iterations")]
    pub relax_iterations: usize,
    /// Jet: a box of fluid at the start (`{ lo = [...], hi = [...] }`, lattice points of the
    /// domain inside it) at rest, at `pressure`, e.g. the nozzle, so that the first emitted
    /// particles have full support; the inlet's ramp then starts it like a piston.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fill: Option<FillSpec>,
}

/// A box of fluid at the start (key `initial.fill`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FillSpec {
    /// Lower corner.
    pub lo: Vec<f64>,
    /// Upper corner.
    pub hi: Vec<f64>,
}

impl Default for InitialSpec {
    fn default() -> Self {
        Self {
            velocity: None,
            pressure: 0.0,
            hydrostatic: None,
            relax: true,
            relax_to: default_relax_to(),
            relax_iterations: default_relax_iterations(),
            fill: None,
        }
    }
}

fn default_relax_to() -> f64 {
    0.001
}
fn default_relax_iterations() -> usize {
    100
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
    /// Stop when the CFL time step falls below this fraction of its value at the start of
    /// the run (0: never). A collapsing step means some particle is accelerating without
    /// bound, which the density band may catch only much later.
    #[serde(default = "default_min_dt_fraction")]
    pub min_dt_fraction: f64,
}

impl Default for GuardSpec {
    fn default() -> Self {
        Self {
            density_band: default_band(),
            min_dt_fraction: default_min_dt_fraction(),
        }
    }
}

fn default_min_dt_fraction() -> f64 {
    0.01
}

/// Checkpoints (key `[checkpoint]`). A run also writes one when the guard stops it and when
/// it is interrupted (SIGINT/SIGTERM), whatever these keys say.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckpointSpec {
    /// Simulated time between checkpoints (0: none on a simulated-time schedule).
    #[serde(default)]
    pub interval: f64,
    /// Wall-clock seconds between checkpoints (absent: none on a wall-clock schedule).
    #[serde(default)]
    pub wall_interval: Option<f64>,
    /// How many checkpoints to keep in `OUT/checkpoints/` (the oldest are removed).
    #[serde(default = "default_keep")]
    pub keep: usize,
}

impl Default for CheckpointSpec {
    fn default() -> Self {
        Self {
            interval: 0.0,
            wall_interval: None,
            keep: default_keep(),
        }
    }
}

impl CheckpointSpec {
    /// True when checkpoints are scheduled (by simulated or wall time).
    pub fn enabled(&self) -> bool {
        self.interval > 0.0 || self.wall_interval.is_some()
    }
}

fn default_keep() -> usize {
    3
}

/// Probes (key `[probes]`; see `probes.rs` for the interpolation and the outputs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbesSpec {
    /// Steps between samples (default `series_every`); the last step is always sampled.
    #[serde(default)]
    pub every: Option<usize>,
    /// Time window `[t0, t1]` (simulated seconds) of `probes_mean.csv` (default: the whole run).
    #[serde(default)]
    pub average: Option<Vec<f64>>,
    /// `"shepard"` (default) or `"mls"` (linear moving least squares).
    #[serde(default = "default_probe_method")]
    pub method: crate::probes::Method,
    /// Fluid fraction `Σ ω W` below which a probe is dry and reads NaN.
    #[serde(default = "default_min_fraction")]
    pub min_fraction: f64,
    /// Single points.
    #[serde(default)]
    pub points: Vec<ProbePointSpec>,
    /// Lines of evenly spaced points.
    #[serde(default)]
    pub lines: Vec<ProbeLineSpec>,
}

fn default_probe_method() -> crate::probes::Method {
    crate::probes::Method::Shepard
}
fn default_min_fraction() -> f64 {
    crate::probes::DEFAULT_MIN_FRACTION
}

/// One probe point (array of tables `[[probes.points]]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbePointSpec {
    /// Column prefix in `probes.csv`.
    pub name: String,
    /// Position.
    pub at: Vec<f64>,
}

/// A line of probes (array of tables `[[probes.lines]]`): `count` points from `from` to `to`,
/// both included, named `NAME_0` … `NAME_{count−1}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeLineSpec {
    /// Column prefix.
    pub name: String,
    /// First point.
    pub from: Vec<f64>,
    /// Last point.
    pub to: Vec<f64>,
    /// Number of points (≥ 2).
    pub count: usize,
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
    /// Times, ascending within `[0, t_end]`, at which the particles are written as
    /// `snapshots/particles_K.csv` (K the index in this list; the columns of
    /// `final_particles.csv`): the steps are shortened to land on them, as on the frames.
    #[serde(default)]
    pub snapshots: Vec<f64>,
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
    /// Solid walls (boundary-integral method).
    #[serde(default)]
    pub walls: Vec<WallSpec>,
    /// Outlets.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub outlets: Vec<OutletSpec>,
    /// Inlets.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub inlets: Vec<InletSpec>,
    /// Symmetry planes (absent: none; left out of the serialised case then, so the
    /// fingerprint of a case without them is what it was before they existed).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub symmetry: Vec<SymmetrySpec>,
    /// Advection correction step.
    #[serde(default)]
    pub acs: AcsSpec,
    /// Drag of a wall group.
    #[serde(default)]
    pub drag: Option<DragSpec>,
    /// Checkpoints.
    #[serde(default)]
    pub checkpoint: CheckpointSpec,
    /// Pressure and velocity probes (absent: none; left out of the serialised case when
    /// absent, so the fingerprint of a case without probes is what it was before they
    /// existed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub probes: Option<ProbesSpec>,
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
    // The paper's method by default: L-NIIPS + ACS beat the unshifted scheme on every closed
    // case measured (docs/validation.md); an open-jet case file can still say "none".
    ShiftingMethod::Lniips
}

impl Case {
    /// Reads a case file and applies `KEY=VALUE` overrides.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, Error> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| Error {
            file: file.clone(),
            problem: Problem::Read(e.to_string()),
        })?;
        Self::parse(&text, &file, overrides)
    }

    /// Parses case text (`file` names it in errors) and applies overrides.
    pub fn parse(text: &str, file: &str, overrides: &[String]) -> Result<Self, Error> {
        let err = |problem: Problem| Error {
            file: file.to_string(),
            problem,
        };
        let toml_err = |e: &dyn std::fmt::Display| err(Problem::Toml(e.to_string()));
        let file_table: toml::Table = text.parse().map_err(|e: toml::de::Error| toml_err(&e))?;
        let mut table = file_table.clone();
        for o in overrides {
            apply_override(&mut table, o).map_err(|message| {
                err(Problem::Override {
                    spec: o.clone(),
                    message,
                })
            })?;
        }
        let named: Vec<&str> = overrides
            .iter()
            .filter_map(|o| o.split_once('=').map(|(k, _)| k.trim()))
            .collect();
        let preset_changed =
            crate::preset::apply(&mut table, &file_table, &named).map_err(|c| match c {
                crate::preset::Clash::Key(key) => err(Problem::Keys {
                    keys: vec!["scheme.preset".into(), key],
                    allowed: "the paper preset sets this key itself: remove one of the two \
                              from the case file, or give the key with --set"
                        .into(),
                }),
                crate::preset::Clash::Path(message) => err(Problem::Value {
                    key: "scheme.preset".into(),
                    value: Some("\"paper\"".into()),
                    allowed: message,
                }),
            })?;
        // Deserialise from text so that errors quote the offending line and key; with
        // overrides or a preset, the text is the case re-written with them applied.
        let case: Case = if overrides.is_empty() && !preset_changed {
            toml::from_str(text).map_err(|e: toml::de::Error| toml_err(&e))?
        } else {
            let merged = toml::to_string(&table).map_err(|e| toml_err(&e))?;
            toml::from_str(&merged).map_err(|e: toml::de::Error| {
                // The merged text may place the bad value under a line that does not show
                // its key (an inline table becomes a [section]): name the override.
                match first_bad_override(text, overrides) {
                    Some(o) => err(Problem::Override {
                        spec: o.to_string(),
                        message: e.to_string(),
                    }),
                    None => toml_err(&format!("(with the --set overrides applied) {e}")),
                }
            })?
        };
        case.validate().map_err(err)?;
        Ok(case)
    }

    fn validate(&self) -> Result<(), Problem> {
        let d = self.dimension;
        if d != 2 && d != 3 {
            return Err(bad("dimension", d, "allowed values are 2 and 3"));
        }
        let need = match self.case {
            CaseKind::TaylorGreen => Some(2),
            CaseKind::Beltrami => Some(3),
            CaseKind::Uniform | CaseKind::PerturbedLattice | CaseKind::Tank | CaseKind::Jet => None,
        };
        if let Some(n) = need {
            if n != d {
                return Err(bad(
                    "dimension",
                    d,
                    format!("case `{:?}` needs dimension {n}", self.case),
                ));
            }
        }
        for (k, v) in [
            ("domain.lo", self.domain.lo.len()),
            ("domain.hi", self.domain.hi.len()),
            ("domain.periodic", self.domain.periodic.len()),
        ] {
            if v != d {
                return Err(needs(
                    k,
                    format!("has {v} entries: it needs one per dimension ({d})"),
                ));
            }
        }
        for a in 0..d {
            let (lo, hi) = (self.domain.lo[a], self.domain.hi[a]);
            if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                return Err(clash(
                    &["domain.lo", "domain.hi"],
                    format!("axis {a}: need finite lo < hi, got {lo} and {hi}"),
                ));
            }
        }
        positive("dx", self.dx)?;
        range("h_over_dx", self.h_over_dx, 1.0, 4.0)?;
        if self.case == CaseKind::PerturbedLattice {
            range("lattice.perturbation", self.lattice.perturbation, 0.0, 0.5)?;
            if self.shifting.method != ShiftingMethod::Lniips {
                return Err(bad(
                    "shifting.method",
                    format!("{:?}", self.shifting.method),
                    "case `perturbed_lattice` needs \"lniips\"",
                ));
            }
        } else {
            positive("t_end", self.t_end)?;
        }
        if !(self.cfl > 0.0 && self.cfl <= 1.0) {
            return Err(bad("cfl", self.cfl, "allowed is 0 < cfl ≤ 1"));
        }
        if !(self.re.is_finite() && self.re >= 0.0) {
            return Err(bad(
                "re",
                format!("{}", self.re),
                "allowed is re ≥ 0 (0: inviscid)",
            ));
        }
        if let Some(nu) = self.nu {
            if !(nu.is_finite() && nu >= 0.0) {
                return Err(bad("nu", nu, "allowed is nu ≥ 0"));
            }
            if self.re > 0.0 && nu > 0.0 {
                return Err(clash(&["re", "nu"], "both set: give one of them"));
            }
        }
        if let Some(g) = &self.gravity {
            if g.len() != d || g.iter().any(|x| !x.is_finite()) {
                return Err(bad(
                    "gravity",
                    format!("{g:?}"),
                    format!("needs {d} finite numbers"),
                ));
            }
        }
        if !(self.output_interval.is_finite() && self.output_interval >= 0.0) {
            return Err(bad(
                "output_interval",
                format!("{}", self.output_interval),
                "allowed is ≥ 0 (0: first and last frame)",
            ));
        }
        for (k, &t) in self.snapshots.iter().enumerate() {
            let after = k > 0 && t <= self.snapshots[k - 1];
            if !(t.is_finite() && (0.0..=self.t_end).contains(&t)) || after {
                return Err(bad(
                    "snapshots",
                    format!("{:?}", self.snapshots),
                    format!(
                        "allowed are times ascending strictly within [0, t_end = {}]; entry {k} \
                         is {t}",
                        self.t_end
                    ),
                ));
            }
        }
        if self.series_every == 0 {
            return Err(bad("series_every", "0", "allowed is ≥ 1"));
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
            Limit::Word(w) => {
                return Err(bad(
                    "shifting.max_shift",
                    format!("\"{w}\""),
                    "allowed is a fraction of dx in (0, 1] or \"none\"",
                ))
            }
        }
        if sh.max_newton == 0 || sh.max_iter == 0 {
            return Err(clash(
                &["shifting.max_newton", "shifting.max_iter"],
                "each must be ≥ 1",
            ));
        }
        range("shifting.tol", sh.tol, 1e-14, 1.0)?;
        if sh.preconditioner == Preconditioner::BlockJacobi && sh.product != Product::Stored {
            return Err(clash(
                &["shifting.preconditioner", "shifting.product"],
                "`shifting.preconditioner` = \"block_jacobi\" inverts the stored matrix's diagonal blocks and needs `shifting.product` = \"stored\"",
            ));
        }
        range("shifting.min_decrease", sh.min_decrease, 0.0, 1.0)?;
        range(
            "shifting.surface_density_slack",
            sh.surface_density_slack,
            0.0,
            0.1,
        )?;
        // The volume closure holds the total volume at the domain's measure, which only a
        // domain filled with fluid has: with a free surface the fluid's volume is not fixed by
        // the domain (and a drop's volume rate need not vanish), so removing the mean rate
        // would be a wrong constraint. (`shifting.acs_volume = "consistent"` assumes no
        // closure: its volume flux is antisymmetric in any domain; `shifting/acs.rs`.)
        if self.scheme.volume_closure && self.has_free_surface() {
            let why = match sh.free_surface {
                FreeSurfaceMode::On => "`shifting.free_surface` = \"on\" declares a free surface",
                _ => "the domain is open (a non-periodic axis not closed by a `box` wall with `fluid = \"inside\"`, a closed polyline or polygons)",
            };
            return Err(clash(
                &["scheme.volume_closure", "shifting.free_surface"],
                format!(
                    "`scheme.volume_closure` = true assumes a domain filled with fluid (periodic or closed by walls) and is refused with a free surface: {why}; set `shifting.free_surface` = \"off\" only if the walls do close the domain"
                ),
            ));
        }
        let [lo, hi] = self.guard.density_band;
        if !(lo > 0.0 && lo < 1.0 && hi > 1.0 && hi.is_finite()) {
            return Err(bad(
                "guard.density_band",
                format!("[{lo}, {hi}]"),
                "need 0 < lo < 1 < hi",
            ));
        }
        self.validate_walls()?;
        self.validate_outlets()?;
        self.validate_probes()?;
        self.validate_symmetry()?;
        range(
            "guard.min_dt_fraction",
            self.guard.min_dt_fraction,
            0.0,
            1.0,
        )?;
        let ck = &self.checkpoint;
        if !(ck.interval.is_finite() && ck.interval >= 0.0) {
            return Err(bad(
                "checkpoint.interval",
                format!("{}", ck.interval),
                "allowed is a simulated time ≥ 0 (0: none)",
            ));
        }
        if let Some(w) = ck.wall_interval {
            positive("checkpoint.wall_interval", w)?;
        }
        if ck.keep == 0 {
            return Err(bad("checkpoint.keep", "0", "allowed is ≥ 1"));
        }
        if self.case == CaseKind::Uniform {
            match &self.initial.velocity {
                Some(v) if v.len() == d && v.iter().all(|x| x.is_finite()) => {}
                _ => {
                    return Err(needs(
                        "initial.velocity",
                        format!("the uniform case needs {d} finite numbers"),
                    ))
                }
            }
        }
        range("initial.relax_to", self.initial.relax_to, 0.0, 1.0)?;
        if self.initial.relax_iterations == 0 {
            return Err(bad("initial.relax_iterations", "0", "allowed is ≥ 1"));
        }
        if let Some(v) = &self.initial.velocity {
            if v.len() != d || v.iter().any(|x| !x.is_finite()) {
                return Err(needs(
                    "initial.velocity",
                    format!("needs {d} finite numbers"),
                ));
            }
        }
        if !self.initial.pressure.is_finite() {
            return Err(bad(
                "initial.pressure",
                self.initial.pressure,
                "must be finite",
            ));
        }
        if self.initial.hydrostatic == Some(true) {
            let g = self.gravity.as_deref().unwrap_or(&[]);
            let along_walls =
                (0..d).any(|a| g.get(a).is_some_and(|x| *x != 0.0) && !self.domain.periodic[a]);
            if self.case != CaseKind::Tank || !along_walls {
                return Err(bad("initial.hydrostatic", "true", "allowed only in a `tank` case whose `gravity` has a component along a non-periodic axis"));
            }
        }
        if matches!(self.case, CaseKind::TaylorGreen | CaseKind::Beltrami)
            || (self.case == CaseKind::PerturbedLattice && self.walls.is_empty())
        {
            if self.domain.periodic.iter().any(|p| !p) {
                return Err(bad(
                    "domain.periodic",
                    format!("{:?}", self.domain.periodic),
                    format!("case `{:?}` needs every axis periodic", self.case),
                ));
            }
            let l0 = self.domain.hi[0] - self.domain.lo[0];
            for a in 1..d {
                let l = self.domain.hi[a] - self.domain.lo[a];
                if (l - l0).abs() > 1e-12 * l0 {
                    return Err(clash(
                        &["domain.lo", "domain.hi"],
                        format!("case `{:?}` needs a square/cubic box", self.case),
                    ));
                }
            }
        }
        Ok(())
    }

    fn validate_symmetry(&self) -> Result<(), Problem> {
        let d = self.dimension;
        let unit = |v: &[f64]| {
            let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            v.iter().map(|x| x / n).collect::<Vec<f64>>()
        };
        if self.symmetry.len() > d {
            return Err(needs(
                "symmetry",
                format!(
                    "{} planes in {d}D: at most {d} mutually orthogonal ones",
                    self.symmetry.len()
                ),
            ));
        }
        for (n, s) in self.symmetry.iter().enumerate() {
            let key = |k: &str| format!("symmetry[{n}].{k}");
            for (k, v) in [("point", &s.point), ("normal", &s.normal)] {
                if v.len() != d || v.iter().any(|x| !x.is_finite()) {
                    return Err(bad(
                        key(k),
                        format!("{v:?}"),
                        format!("needs {d} finite numbers"),
                    ));
                }
            }
            if s.normal.iter().all(|x| *x == 0.0) {
                return Err(bad(
                    key("normal"),
                    format!("{:?}", s.normal),
                    "must not be zero",
                ));
            }
            let u = unit(&s.normal);
            // The mirror must leave the periodic coordinates as they are.
            if let Some(a) = (0..d).find(|&a| self.domain.periodic[a] && u[a] != 0.0) {
                return Err(clash(
                    &[&key("normal"), "domain.periodic"],
                    format!("a symmetry plane's normal must have no component along a periodic axis (axis {a} is periodic)"),
                ));
            }
            if let Some(g) = &self.gravity {
                let gn: f64 = g.iter().zip(&u).map(|(a, b)| a * b).sum();
                let gm = g.iter().map(|x| x * x).sum::<f64>().sqrt();
                if gn.abs() > 1e-12 * gm {
                    return Err(clash(
                        &[&key("normal"), "gravity"],
                        "gravity must lie in a symmetry plane (the mirrored flow would fall the other way)",
                    ));
                }
            }
            for (m, o) in self.symmetry[..n].iter().enumerate() {
                if o.normal.len() != d {
                    continue;
                }
                let dot: f64 = unit(&o.normal).iter().zip(&u).map(|(a, b)| a * b).sum();
                if dot.abs() > 1e-9 {
                    return Err(clash(
                        &[&format!("symmetry[{m}].normal"), &key("normal")],
                        format!("symmetry planes must be mutually orthogonal (the cosine of their angle is {dot:.3e})"),
                    ));
                }
            }
        }
        if !self.symmetry.is_empty() && self.case == CaseKind::PerturbedLattice {
            return Err(needs(
                "symmetry",
                "case `perturbed_lattice` sets up a periodic box: no symmetry planes",
            ));
        }
        Ok(())
    }

    fn validate_outlets(&self) -> Result<(), Problem> {
        let d = self.dimension;
        let mut names = std::collections::BTreeSet::new();
        for (n, o) in self.outlets.iter().enumerate() {
            let key = |k: &str| format!("outlets[{n}].{k} (outlet \"{}\")", o.name);
            if o.name.is_empty() || !names.insert(o.name.clone()) {
                return Err(needs(key("name"), "must be non-empty and unique"));
            }
            for (k, v) in [("lo", &o.lo), ("hi", &o.hi)] {
                if v.len() != d || v.iter().any(|x| !x.is_finite()) {
                    return Err(bad(
                        key(k),
                        format!("{v:?}"),
                        format!("needs {d} finite numbers"),
                    ));
                }
            }
            if o.lo.iter().zip(&o.hi).any(|(a, b)| a >= b) {
                return Err(needs(key("lo/hi"), "need lo < hi on every axis"));
            }
        }
        for (n, i) in self.inlets.iter().enumerate() {
            let key = |k: &str| format!("inlets[{n}].{k} (inlet \"{}\")", i.name);
            if i.name.is_empty()
                || !names.insert(i.name.clone())
                || self.walls.iter().any(|w| w.name == i.name)
            {
                return Err(needs(
                    key("name"),
                    "must be non-empty and unique among the inlets, outlets and wall groups",
                ));
            }
            for (k, v) in [("centre", &i.centre), ("direction", &i.direction)] {
                if v.len() != d || v.iter().any(|x| !x.is_finite()) {
                    return Err(bad(
                        key(k),
                        format!("{v:?}"),
                        format!("needs {d} finite numbers"),
                    ));
                }
            }
            if i.direction.iter().all(|x| *x == 0.0) {
                return Err(bad(
                    key("direction"),
                    format!("{:?}", i.direction),
                    "must not be zero",
                ));
            }
            positive(&key("width"), i.width)?;
            positive(&key("speed"), i.speed)?;
            if !(i.ramp.is_finite() && i.ramp >= 0.0) {
                return Err(bad(
                    key("ramp"),
                    i.ramp,
                    "allowed is a duration ≥ 0 (0: none)",
                ));
            }
            if !i.pressure.is_finite() {
                return Err(bad(key("pressure"), i.pressure, "must be finite"));
            }
        }
        if let Some(f) = &self.initial.fill {
            if self.case != CaseKind::Jet {
                return Err(needs("initial.fill", "allowed in a `jet` case"));
            }
            for (k, v) in [("initial.fill.lo", &f.lo), ("initial.fill.hi", &f.hi)] {
                if v.len() != d || v.iter().any(|x| !x.is_finite()) {
                    return Err(bad(
                        k,
                        format!("{v:?}"),
                        format!("needs {d} finite numbers"),
                    ));
                }
            }
            if f.lo.iter().zip(&f.hi).any(|(a, b)| a >= b) {
                return Err(clash(
                    &["initial.fill.lo", "initial.fill.hi"],
                    "need lo < hi on every axis",
                ));
            }
        }
        if !self.inlets.is_empty() && self.case != CaseKind::Jet {
            return Err(needs("inlets", "allowed in a `jet` case"));
        }
        if self.case == CaseKind::Jet {
            if self.inlets.is_empty() {
                return Err(needs(
                    "inlets",
                    "case `jet` needs at least one `[[inlets]]`",
                ));
            }
            if !self.domain.outflow && self.outlets.is_empty() {
                return Err(needs(
                    "domain.outflow",
                    "case `jet` needs `domain.outflow = true` or an `[[outlets]]` box (what flows in must be able to leave)",
                ));
            }
        }
        if !self.outlets.is_empty() && self.case == CaseKind::PerturbedLattice {
            return Err(needs(
                "outlets",
                "case `perturbed_lattice` has no time loop, so no outflow",
            ));
        }
        Ok(())
    }

    fn validate_probes(&self) -> Result<(), Problem> {
        let Some(pr) = &self.probes else {
            return Ok(());
        };
        let d = self.dimension;
        if self.case == CaseKind::PerturbedLattice {
            return Err(needs(
                "probes",
                "case `perturbed_lattice` does not march in time: probes need a flow case",
            ));
        }
        if pr.every == Some(0) {
            return Err(bad(
                "probes.every",
                "0",
                "allowed is ≥ 1 (steps between samples)",
            ));
        }
        if let Some(w) = &pr.average {
            let ok = w.len() == 2 && w.iter().all(|x| x.is_finite()) && w[0] >= 0.0 && w[0] < w[1];
            if !ok {
                return Err(bad(
                    "probes.average",
                    format!("{w:?}"),
                    "allowed is [t0, t1] in simulated seconds with 0 ≤ t0 < t1",
                ));
            }
        }
        if !(pr.min_fraction > 0.0 && pr.min_fraction < 1.0) {
            return Err(bad(
                "probes.min_fraction",
                pr.min_fraction,
                "allowed is 0 < min_fraction < 1 (½ on a wall, ⅛ in a 3D corner)",
            ));
        }
        if pr.points.is_empty() && pr.lines.is_empty() {
            return Err(needs(
                "probes.points",
                "a [probes] table needs at least one [[probes.points]] or [[probes.lines]]",
            ));
        }
        let point_ok = |v: &[f64]| v.len() == d && v.iter().all(|x| x.is_finite());
        let name_ok = |n: &str| {
            !n.is_empty()
                && n.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.')
        };
        let name_rule =
            "must be non-empty, of letters, digits, `_`, `-` or `.` (a CSV column prefix)";
        for (n, p) in pr.points.iter().enumerate() {
            let key = |k: &str| format!("probes.points[{n}].{k}");
            if !name_ok(&p.name) {
                return Err(bad(key("name"), format!("\"{}\"", p.name), name_rule));
            }
            if !point_ok(&p.at) {
                return Err(bad(
                    key("at"),
                    format!("{:?}", p.at),
                    format!("needs {d} finite numbers"),
                ));
            }
        }
        for (n, l) in pr.lines.iter().enumerate() {
            let key = |k: &str| format!("probes.lines[{n}].{k}");
            if !name_ok(&l.name) {
                return Err(bad(key("name"), format!("\"{}\"", l.name), name_rule));
            }
            for (k, v) in [("from", &l.from), ("to", &l.to)] {
                if !point_ok(v) {
                    return Err(bad(
                        key(k),
                        format!("{v:?}"),
                        format!("needs {d} finite numbers"),
                    ));
                }
            }
            if l.count < 2 {
                return Err(bad(
                    key("count"),
                    l.count,
                    "allowed is ≥ 2 (the points from `from` to `to`, both included)",
                ));
            }
        }
        let mut seen = std::collections::BTreeSet::new();
        for name in crate::probes::names_of(pr) {
            if !seen.insert(name.clone()) {
                return Err(bad(
                    "probes.points/lines name",
                    format!("\"{name}\""),
                    "probe names must be unique (a line NAME gives NAME_0, NAME_1, …)",
                ));
            }
        }
        Ok(())
    }

    fn validate_walls(&self) -> Result<(), Problem> {
        let d = self.dimension;
        let vec_ok = |v: &Option<Vec<f64>>| {
            v.as_ref()
                .is_some_and(|v| v.len() == d && v.iter().all(|x| x.is_finite()))
        };
        if self.case == CaseKind::Tank && self.walls.is_empty() {
            return Err(needs(
                "walls",
                "case `tank` needs at least one `[[walls]]` group",
            ));
        }
        if !self.walls.is_empty()
            && !matches!(
                self.case,
                CaseKind::Tank | CaseKind::PerturbedLattice | CaseKind::Jet
            )
        {
            return Err(needs(
                "walls",
                format!(
                    "case `{:?}` has no walls (allowed with `tank`, `jet` and `perturbed_lattice`)",
                    self.case
                ),
            ));
        }
        let mut names = std::collections::BTreeSet::new();
        for (n, w) in self.walls.iter().enumerate() {
            // Keys of this group: `walls[n].KEY`, with the group's name for the reader.
            let key = |k: &str| format!("walls[{n}].{k} (group \"{}\")", w.name);
            if w.name.is_empty() || !names.insert(w.name.clone()) {
                return Err(needs(key("name"), "must be non-empty and unique"));
            }
            match w.shape {
                WallShape::Box => {
                    if !vec_ok(&w.lo) || !vec_ok(&w.hi) {
                        return Err(needs(
                            key("lo/hi"),
                            format!(
                                "shape \"box\" needs `lo` and `hi` with {d} finite numbers each"
                            ),
                        ));
                    }
                    let (lo, hi) = (w.lo.as_ref().unwrap(), w.hi.as_ref().unwrap());
                    if lo.iter().zip(hi).any(|(a, b)| a >= b) {
                        return Err(needs(key("lo/hi"), "need lo < hi on every axis"));
                    }
                    if w.fluid.is_none() {
                        return Err(needs(key("fluid"), "shape \"box\" needs `fluid` = \"inside\" (a tank) or \"outside\" (an obstacle)"));
                    }
                }
                WallShape::Stl => {
                    if d != 3 {
                        return Err(bad(key("shape"), "\"stl\"", "is for dimension 3"));
                    }
                    if w.file.as_deref().is_none_or(str::is_empty) {
                        return Err(needs(
                            key("file"),
                            "shape \"stl\" needs `file`, the STL file (relative to the case file)",
                        ));
                    }
                    if w.units.is_none() {
                        return Err(needs(key("units"), "shape \"stl\" needs `units`, the file's length unit: \"m\", \"cm\", \"mm\" or \"in\""));
                    }
                    if w.fluid.is_none() {
                        return Err(needs(key("fluid"), "shape \"stl\" needs `fluid` = \"outside\" (a body in the flow) or \"inside\" (a tank)"));
                    }
                    if let Some(x) = w.scale {
                        if !(x.is_finite() && x > 0.0) {
                            return Err(bad(key("scale"), x, "must be a finite number > 0"));
                        }
                    }
                    for (r, rot) in w.rotate.iter().flatten().enumerate() {
                        let ok = rot.axis.len() == 3
                            && rot.axis.iter().all(|x| x.is_finite())
                            && rot.axis.iter().any(|x| *x != 0.0);
                        if !ok {
                            return Err(needs(
                                key(&format!("rotate[{r}].axis")),
                                "needs 3 finite numbers, not all zero",
                            ));
                        }
                        if !rot.degrees.is_finite() {
                            return Err(bad(
                                key(&format!("rotate[{r}].degrees")),
                                rot.degrees,
                                "must be a finite number",
                            ));
                        }
                    }
                    if w.translate.is_some() && !vec_ok(&w.translate) {
                        return Err(needs(key("translate"), "needs 3 finite numbers (metres)"));
                    }
                    if let Some(a) = w.sharp_angle {
                        if !(a > 0.0 && a < 180.0) {
                            return Err(bad(key("sharp_angle"), a, "must be in (0, 180) degrees"));
                        }
                    }
                    if let Some(r) = w.edge_refine {
                        if !(r > 0.0 && r <= 1.0) {
                            return Err(bad(
                                key("edge_refine"),
                                r,
                                "must be in (0, 1] (element size at sharp places over Δ)",
                            ));
                        }
                    }
                }
                WallShape::Polyline | WallShape::Polygon => {
                    let want = if w.shape == WallShape::Polyline { 2 } else { 3 };
                    if d != want {
                        return Err(bad(
                            key("shape"),
                            if want == 2 {
                                "\"polyline\""
                            } else {
                                "\"polygon\""
                            },
                            format!("is for dimension {want}"),
                        ));
                    }
                    let ok = w.vertices.as_ref().is_some_and(|v| {
                        v.len() >= want
                            && v.iter()
                                .all(|p| p.len() == d && p.iter().all(|x| x.is_finite()))
                    });
                    if !ok {
                        return Err(needs(
                            key("vertices"),
                            format!("needs at least {want} points of {d} finite numbers"),
                        ));
                    }
                }
            }
            if let Some(m) = &w.motion {
                match m.kind {
                    MotionKind::Fixed => {}
                    MotionKind::Translation => {
                        if !vec_ok(&m.direction)
                            || m.direction.as_ref().unwrap().iter().all(|x| *x == 0.0)
                        {
                            return Err(needs(
                                key("motion.direction"),
                                format!("needs {d} finite numbers, not all zero"),
                            ));
                        }
                        match (m.speed, &m.file) {
                            (Some(u), None) if u.is_finite() => {}
                            (None, Some(_)) => {
                                if m.speed_column.is_none() {
                                    return Err(needs(key("motion.speed_column"), "is needed with `motion.file`"));
                                }
                            }
                            _ => return Err(needs(key("motion.speed/file"), "a translation needs exactly one of `motion.speed` (a number) or `motion.file` (a table)")),
                        }
                    }
                    MotionKind::Rotation => {
                        if !vec_ok(&m.centre) || !m.omega.is_some_and(f64::is_finite) {
                            return Err(needs(key("motion.centre/omega"), format!("a rotation needs `motion.centre` ({d} numbers) and `motion.omega` (rad/s)")));
                        }
                        if d == 3
                            && !m.axis.as_ref().is_some_and(|a| {
                                a.len() == 3
                                    && a.iter().all(|x| x.is_finite())
                                    && a.iter().any(|x| *x != 0.0)
                            })
                        {
                            return Err(needs(
                                key("motion.axis"),
                                "a 3D rotation needs 3 finite numbers not all zero",
                            ));
                        }
                        if d == 2
                            && m.axis.as_ref().is_some_and(|a| {
                                a.len() != 3 || a[0] != 0.0 || a[1] != 0.0 || a[2] == 0.0
                            })
                        {
                            return Err(bad(key("motion.axis"), format!("{:?}", m.axis.as_deref().unwrap_or_default()), "in 2D allowed is [0, 0, 1] (counter-clockwise, the default) or [0, 0, -1]"));
                        }
                    }
                }
            }
        }
        if let Some(dr) = &self.drag {
            if !self.walls.iter().any(|w| w.name == dr.group) {
                return Err(bad(
                    "drag.group",
                    format!("\"{}\"", dr.group),
                    "no wall group has that name",
                ));
            }
            if dr.axis >= d {
                return Err(bad(
                    "drag.axis",
                    format!("{}", dr.axis),
                    format!("allowed is 0..{}", d - 1),
                ));
            }
        }
        Ok(())
    }

    /// A 64-bit fingerprint (FNV-1a) of the resolved case, as stored in checkpoints. It leaves
    /// out what may change between a run and its restart without changing the steps it takes:
    /// `t_end` (a run may be extended) and the `[checkpoint]` schedule.
    pub fn fingerprint(&self) -> u64 {
        let mut c = self.clone();
        c.t_end = 0.0;
        c.checkpoint = CheckpointSpec::default();
        let text = serde_json::to_string(&c).expect("a case serialises to JSON");
        fnv1a(text.as_bytes())
    }

    /// The files a case reads that set the steps it takes: each STL wall and each motion
    /// table, resolved against the directory of `case_file` as the wall builders resolve them
    /// (a reference table for a metric, such as `drag.reference`, is not one of them).
    pub fn input_files(&self, case_file: &str) -> Vec<std::path::PathBuf> {
        let base = Path::new(case_file).parent().unwrap_or(Path::new("."));
        self.walls
            .iter()
            .flat_map(|w| {
                let stl = w.file.as_deref().filter(|_| w.shape == WallShape::Stl);
                let table = w.motion.as_ref().and_then(|m| m.file.as_deref());
                stl.into_iter().chain(table)
            })
            .map(|f| base.join(f))
            .collect()
    }

    /// [`Case::fingerprint`] continued over the bytes of every [`Case::input_files`], so that
    /// a restart refuses a checkpoint whose STL or motion table has changed since it was
    /// written (the case text alone names the file, not what it holds). A case that reads no
    /// file keeps the fingerprint of the case alone. Errors name the file that cannot be read.
    pub fn fingerprint_with_files(
        &self,
        case_file: &str,
    ) -> Result<u64, (std::path::PathBuf, std::io::Error)> {
        let mut h = self.fingerprint();
        for path in self.input_files(case_file) {
            let bytes = std::fs::read(&path).map_err(|e| (path.clone(), e))?;
            h = fnv1a_from(h, &bytes);
        }
        Ok(h)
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
            product: sh.product,
            keep_start_lists: true,
            acs_volume: sh.acs_volume,
            solver: crate::linalg::Params {
                tol: sh.tol,
                max_iter: sh.max_iter,
                keep_best: sh.keep_best,
            },
            preconditioner: sh.preconditioner,
            free_surface: self
                .has_free_surface()
                .then(crate::free_surface::Params::default),
            surface_density: sh.surface_density,
            surface_density_slack: sh.surface_density_slack,
        })
    }

    /// True when some side of the fluid is neither periodic nor closed by walls, as far as the
    /// case file tells: a non-periodic axis is closed by a `box` group with `fluid = "inside"`
    /// lying within the domain on that axis (the fluid fills the domain box minus the solids,
    /// so such a box bounds it on both sides), and a closed 2D `polyline` or a 3D `polygon` is
    /// taken to close every axis (whether polygons close a volume is not checked: set
    /// `shifting.free_surface` explicitly where it matters). Every case file of `cases/` is
    /// closed or periodic by this rule.
    pub fn open_domain(&self) -> bool {
        let d = self.dimension.min(self.domain.periodic.len());
        let encloses = self.walls.iter().any(|w| match w.shape {
            WallShape::Polyline => w.closed,
            WallShape::Polygon => true,
            WallShape::Stl => w.fluid == Some(FluidSide::Inside),
            WallShape::Box => false,
        });
        (0..d).any(|a| {
            !self.domain.periodic[a]
                && !encloses
                && !self.walls.iter().any(|w| {
                    let tol = 1e-9 * (self.domain.hi[a] - self.domain.lo[a]).abs();
                    w.shape == WallShape::Box
                        && w.fluid == Some(FluidSide::Inside)
                        && matches!((&w.lo, &w.hi), (Some(lo), Some(hi))
                            if lo.len() > a && hi.len() > a
                                && lo[a] >= self.domain.lo[a] - tol
                                && hi[a] <= self.domain.hi[a] + tol)
                })
        })
    }

    /// The averaging window of time-averaged figures (`probes.average`), if the case gives one.
    pub fn average_window(&self) -> Option<[f64; 2]> {
        match self.probes.as_ref()?.average.as_deref()? {
            [t0, t1] => Some([*t0, *t1]),
            _ => None,
        }
    }

    /// True when the case has a free surface: `shifting.free_surface` is `"on"`, or `"auto"`
    /// on an [`open_domain`](Self::open_domain).
    pub fn has_free_surface(&self) -> bool {
        match self.shifting.free_surface {
            FreeSurfaceMode::On => true,
            FreeSurfaceMode::Off => false,
            FreeSurfaceMode::Auto => self.open_domain(),
        }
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
            wall_pressure: self.scheme.wall_pressure,
            wall_extrapolation: self.scheme.wall_extrapolation,
            correction: self.scheme.correction,
            volume_closure: self.scheme.volume_closure,
            wall_guard: self.scheme.wall_guard,
        }
    }
}

/// FNV-1a, 64 bits.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    fnv1a_from(0xcbf2_9ce4_8422_2325, bytes)
}

/// FNV-1a continued from the hash `h` of earlier bytes (the hash of a concatenation).
pub fn fnv1a_from(mut h: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn positive(key: &str, x: f64) -> Result<(), Problem> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err(bad(key, x, "allowed is a finite number > 0"))
    }
}

fn range(key: &str, x: f64, lo: f64, hi: f64) -> Result<(), Problem> {
    if x.is_finite() && x >= lo && x <= hi {
        Ok(())
    } else {
        Err(bad(key, x, format!("allowed is {lo} ≤ {key} ≤ {hi}")))
    }
}

/// The first override after which the case no longer deserialises.
fn first_bad_override<'a>(text: &str, overrides: &'a [String]) -> Option<&'a str> {
    let mut table: toml::Table = text.parse().ok()?;
    for o in overrides {
        apply_override(&mut table, o).ok()?;
        let merged = toml::to_string(&table).ok()?;
        if toml::from_str::<Case>(&merged).is_err() {
            return Some(o);
        }
    }
    None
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
    fn the_alesph_preset_lists_the_readers_own_defaults() {
        let plain = Case::parse(TGV, "tgv.toml", &[]).unwrap();
        let sets: Vec<String> = crate::preset::ALESPH
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        let written = Case::parse(TGV, "tgv.toml", &sets).unwrap();
        assert_eq!(plain, written);
    }

    #[test]
    fn the_paper_preset_is_one_key_away_and_a_set_key_wins() {
        let c = Case::parse(
            TGV,
            "tgv.toml",
            &["scheme.preset=paper".into(), "shifting.method=none".into()],
        )
        .unwrap();
        assert_eq!(c.scheme.preset, Preset::Paper);
        assert_eq!(c.scheme.riemann, RiemannChoice::Pvrs);
        assert_eq!(c.scheme.limiter, LimiterChoice::Minmod);
        assert_eq!(c.scheme.correction, GradientCorrection::None);
        assert_eq!(c.scheme.gravity, GravityForm::Plain);
        assert_eq!(c.shifting.acs_volume, AcsVolume::Paper);
        assert_eq!(c.acs.walls, AcsWalls::Paper);
        assert_eq!(c.shifting.method, ShiftingMethod::None);
        let d = Case::parse(TGV, "tgv.toml", &[]).unwrap();
        assert_eq!(d.scheme.preset, Preset::Alesph);
        assert_eq!(d.scheme.riemann, RiemannChoice::LowDissipation);
        let text = format!("{TGV}\n[scheme]\npreset = \"paper\"\nlimiter = \"none\"\n");
        let e = Case::parse(&text, "tgv.toml", &[]).unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("tgv.toml") && m.contains("scheme.preset") && m.contains("scheme.limiter"),
            "{m}"
        );
        let e = Case::parse(TGV, "tgv.toml", &["scheme.preset=papers".into()]).unwrap_err();
        assert!(e.to_string().contains("alesph"), "{e}");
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
        let slack = ["shifting.surface_density_slack=0.5".into()];
        let e = Case::parse(TGV, "tgv.toml", &slack).unwrap_err();
        assert!(
            e.to_string().contains("shifting.surface_density_slack")
                && e.to_string().contains("0.1"),
            "{e}"
        );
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
        // A hydrostatic start needs a tank and gravity along a wall-bounded axis.
        let e = Case::parse(TGV, "tgv.toml", &["initial.hydrostatic=true".into()]).unwrap_err();
        assert!(
            e.to_string().contains("initial.hydrostatic") && e.to_string().contains("gravity"),
            "{e}"
        );
        let e = Case::parse(TGV, "tgv.toml", &["acs.wall_terms=true".into()]).unwrap_err();
        assert!(e.to_string().contains("wall_terms"), "{e}");
        let e = Case::parse(TGV, "tgv.toml", &["acs.walls=leaky".into()]).unwrap_err();
        assert!(
            e.to_string().contains("leaky") && e.to_string().contains("impermeable"),
            "{e}"
        );
    }

    /// Validation errors carry the key, the value and what is allowed as data, not only as
    /// text.
    #[test]
    fn errors_are_typed() {
        let e = Case::parse(TGV, "tgv.toml", &["cfl=3".into()]).unwrap_err();
        assert_eq!(e.file, "tgv.toml");
        assert_eq!(
            e.problem,
            Problem::Value {
                key: "cfl".into(),
                value: Some("3".into()),
                allowed: "allowed is 0 < cfl ≤ 1".into()
            }
        );
        assert_eq!(
            e.to_string(),
            "tgv.toml: key `cfl` = 3: allowed is 0 < cfl ≤ 1"
        );
        let e = Case::parse(TGV, "tgv.toml", &["re=100".into(), "nu=0.1".into()]).unwrap_err();
        assert!(matches!(&e.problem, Problem::Keys { keys, .. } if keys == &["re", "nu"]));
        let e = Case::parse(TGV, "tgv.toml", &["h_over_dx=9".into()]).unwrap_err();
        assert_eq!(e.problem.key(), Some("h_over_dx"));
        let e = Case::parse(TGV, "tgv.toml", &["nokey".into()]).unwrap_err();
        assert!(matches!(&e.problem, Problem::Override { spec, .. } if spec == "nokey"));
        let e = Case::parse(TGV, "tgv.toml", &["shifting.thresold=0.1".into()]).unwrap_err();
        assert!(matches!(
            e.problem,
            Problem::Override { .. } | Problem::Toml(_)
        ));
        let tank = "case = \"tank\"\ndimension = 2\ndx = 0.1\nt_end = 1.0\n[domain]\nlo = [0.0, 0.0]\nhi = [1.0, 1.0]\nperiodic = [false, false]\n[[walls]]\nname = \"box\"\nshape = \"box\"\nlo = [0.0, 0.0]\nhi = [1.0, 1.0]\n";
        let e = Case::parse(tank, "tank.toml", &[]).unwrap_err();
        assert_eq!(
            e.problem.key(),
            Some("walls[0].fluid (group \"box\")"),
            "{e}"
        );
        let e = Case::parse(
            &format!("{tank}fluid = \"inside\"\n[walls.motion]\nkind = \"rotation\"\ncentre = [0.5, 0.5]\nomega = 1.0\naxis = [1.0, 0.0, 0.0]\n"),
            "tank.toml",
            &[],
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("motion.axis") && e.to_string().contains("[0, 0, -1]"),
            "{e}"
        );
    }
}
