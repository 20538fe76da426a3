//! Wall-bounded cases: the wall groups of a case file as boundary elements, the fluid lattice
//! that fills the domain box minus the solids, reference tables (SPHERIC Test 06 drag), and the
//! tank case run on them.

use super::drag::{load_history, save_history, Drag};
use super::setup::{fluid_in_walls, Base};
use super::{still_water, wall_forces, Built, Case as CaseTrait, SetupError};
use crate::checkpoint::{SectionReader, SectionWriter};
use crate::config::{Case, FluidSide, GravityForm, MotionKind, ThinSheets, WallShape, WallSpec};
use crate::dim::{Dim, Dimension};
use crate::domain::Domain;
use crate::hydrostatic::Hydrostatic;
use crate::math::Vector;
use crate::metrics::{Metric, Metrics};
use crate::particles::Particles;
use crate::solver::{FlowParams, Simulation};
use crate::stl;
use crate::walls::{Element, Law, Motion, WallGroup, Walls};
use std::path::Path;

/// A wall group of a case file could not be built.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("{file}: {message}")]
pub struct TankError {
    /// The case file or the table it names.
    pub file: String,
    /// What is wrong.
    pub message: String,
}

/// Which side of a group's surface is solid: the test that removes lattice points.
enum Solid<const D: usize> {
    /// Fluid only inside this box.
    OutsideBox(Vector<D>, Vector<D>),
    /// Fluid only outside this box.
    InsideBox(Vector<D>, Vector<D>),
    /// A closed 2D polygon; fluid inside when counter-clockwise.
    Polygon(Vec<Vector<D>>, bool),
    /// A closed 3D mesh; fluid inside it when `true`.
    Mesh(Box<stl::Inside>, bool),
    /// An open surface: removes nothing.
    None,
}

fn vector<const D: usize>(v: &[f64]) -> Vector<D> {
    let mut x = Vector::ZERO;
    x.0.copy_from_slice(&v[..D]);
    x
}

fn inside_box<const D: usize>(x: &Vector<D>, lo: &Vector<D>, hi: &Vector<D>) -> bool {
    (0..D).all(|a| x.0[a] > lo.0[a] && x.0[a] < hi.0[a])
}

/// Even–odd rule on the polygon `v` (2D; the first two components).
fn inside_polygon<const D: usize>(x: &Vector<D>, v: &[Vector<D>]) -> bool {
    let mut inside = false;
    let (px, py) = (x.0[0], x.0[1]);
    for k in 0..v.len() {
        let (a, b) = (v[k], v[(k + 1) % v.len()]);
        if (a.0[1] > py) != (b.0[1] > py) {
            let xc = a.0[0] + (py - a.0[1]) / (b.0[1] - a.0[1]) * (b.0[0] - a.0[0]);
            if px < xc {
                inside = !inside;
            }
        }
    }
    inside
}

impl<const D: usize> Solid<D> {
    fn holds_fluid(&self, x: &Vector<D>) -> bool {
        match self {
            Solid::OutsideBox(lo, hi) => inside_box(x, lo, hi),
            Solid::InsideBox(lo, hi) => !inside_box(x, lo, hi),
            Solid::Polygon(v, ccw) => inside_polygon(x, v) == *ccw,
            Solid::Mesh(m, inside) => {
                let mut p = [0.0; 3];
                p[..D].copy_from_slice(&x.0);
                m.contains(p) == *inside
            }
            Solid::None => true,
        }
    }
}

/// The mesh of an STL wall group in case coordinates (`file` relative to `base`).
fn stl_mesh(spec: &WallSpec, base: &Path) -> Result<(stl::Mesh, stl::MeshInfo), stl::Error> {
    let transform = stl::Transform {
        scale: spec.units.map_or(1.0, |u| u.metres()) * spec.scale.unwrap_or(1.0),
        rotations: spec
            .rotate
            .iter()
            .flatten()
            .map(|r| stl::Rotation {
                axis: [r.axis[0], r.axis[1], r.axis[2]],
                degrees: r.degrees,
            })
            .collect(),
        translate: spec
            .translate
            .as_ref()
            .map_or([0.0; 3], |t| [t[0], t[1], t[2]]),
    };
    stl::load(
        &base.join(spec.file.as_deref().unwrap_or_default()),
        &transform,
    )
}

/// The element options of an STL group: the case's Δ, the group's keys over the defaults.
fn element_params(case: &Case, spec: &WallSpec, fluid_outside: bool) -> stl::ElementParams {
    let d = stl::ElementParams::new(case.dx, fluid_outside);
    stl::ElementParams {
        sharp_angle: spec.sharp_angle.unwrap_or(d.sharp_angle),
        edge_refine: spec.edge_refine.unwrap_or(d.edge_refine),
        ..d
    }
}

/// The kernel support of the case: both Wendland kernels reach `2h`.
fn support(case: &Case) -> f64 {
    2.0 * case.h_over_dx * case.dx
}

/// The wall elements of an STL group, refused where the solid is thinner than the kernel
/// support unless the group allows it.
fn stl_elements(
    case: &Case,
    spec: &WallSpec,
    mesh: &stl::Mesh,
    fluid_outside: bool,
) -> Result<Vec<Element<3>>, stl::Error> {
    let el = stl::elements(mesh, &element_params(case, spec, fluid_outside));
    if spec.thin != Some(ThinSheets::Allow) {
        let support = support(case);
        if let Some(t) = stl::thinnest(mesh, &el, support) {
            return Err(stl::Error {
                file: spec.file.clone().unwrap_or_default(),
                problem: stl::Problem::Thin {
                    facet: t.facet,
                    at: el[t.element].pos.0,
                    thickness: t.thickness,
                    support,
                    count: t.count,
                },
            });
        }
    }
    Ok(el)
}

/// What an STL wall group of a case is made of, before any symmetry plane cuts it.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct StlReport {
    /// The group's name.
    pub name: String,
    /// The mesh as read and repaired.
    pub mesh: stl::MeshInfo,
    /// The closed mesh's area (m²).
    pub area: f64,
    /// The volume it encloses (m³).
    pub volume: f64,
    /// Its wall elements at the case's Δ.
    pub elements: usize,
    /// How many of them lie on sheets thinner than the kernel support.
    pub thin_elements: usize,
}

/// The [`StlReport`] of each STL wall group of a case.
pub fn stl_reports(case: &Case, case_file: &str) -> Result<Vec<StlReport>, TankError> {
    let base = Path::new(case_file).parent().unwrap_or(Path::new("."));
    let mut out = Vec::new();
    for spec in case.walls.iter().filter(|w| w.shape == WallShape::Stl) {
        let err = |e: stl::Error| TankError {
            file: case_file.to_string(),
            message: format!("walls \"{}\": {e}", spec.name),
        };
        let (mesh, info) = stl_mesh(spec, base).map_err(err)?;
        let outside = spec.fluid == Some(FluidSide::Outside);
        let el = stl::elements(&mesh, &element_params(case, spec, outside));
        let thin = stl::thinnest(&mesh, &el, support(case)).map_or(0, |t| t.count);
        out.push(StlReport {
            name: spec.name.clone(),
            mesh: info,
            area: mesh.area(),
            volume: mesh.volume(),
            elements: el.len(),
            thin_elements: thin,
        });
    }
    Ok(out)
}

/// The wall elements of every `[[walls]]` group and a test of whether a point lies in the
/// fluid (inside every tank, outside every obstacle). Relative table paths are relative to the
/// directory of `case_file`.
pub fn build_walls<const D: usize>(
    case: &Case,
    case_file: &str,
) -> Result<(Walls<D>, impl Fn(&Vector<D>) -> bool), TankError>
where
    Dim<D>: Dimension<D>,
{
    let err = |message: String| TankError {
        file: case_file.to_string(),
        message,
    };
    let base = Path::new(case_file).parent().unwrap_or(Path::new("."));
    let dx = case.dx;
    let mut w = Walls::<D>::default();
    let mut solids = Vec::new();
    for spec in &case.walls {
        let key = format!("walls \"{}\"", spec.name);
        let (elements, solid): (Vec<Element<D>>, Solid<D>) = match spec.shape {
            WallShape::Box => {
                let (lo, hi) = (
                    vector::<D>(spec.lo.as_deref().unwrap_or_default()),
                    vector::<D>(spec.hi.as_deref().unwrap_or_default()),
                );
                let inside = spec.fluid == Some(FluidSide::Inside);
                let el = Dim::<D>::box_walls(lo, hi, inside, dx);
                let solid = if inside {
                    Solid::OutsideBox(lo, hi)
                } else {
                    Solid::InsideBox(lo, hi)
                };
                (el, solid)
            }
            WallShape::Polyline => {
                let v: Vec<Vector<D>> = spec
                    .vertices
                    .iter()
                    .flatten()
                    .map(|p| vector::<D>(p))
                    .collect();
                let el = Dim::<D>::polyline_walls(&v, spec.closed, dx)
                    .map_err(|e| err(format!("{key}: {e}")))?;
                let solid = if spec.closed {
                    // Signed area in the plane of the first two axes (a polyline is 2D).
                    let area: f64 = (0..v.len())
                        .map(|k| {
                            let (a, b) = (v[k], v[(k + 1) % v.len()]);
                            a.0[0] * b.0[1] - b.0[0] * a.0[1]
                        })
                        .sum();
                    Solid::Polygon(v, area > 0.0)
                } else {
                    Solid::None
                };
                (el, solid)
            }
            WallShape::Polygon => {
                let v: Vec<Vector<D>> = spec
                    .vertices
                    .iter()
                    .flatten()
                    .map(|p| vector::<D>(p))
                    .collect();
                let el = Dim::<D>::polygon_walls(&v, dx)
                    .map_err(|e| err(format!("{key}: {e}")))?
                    .ok_or_else(|| err(format!("{key}: the polygon's vertices span no area")))?;
                (el, Solid::None)
            }
            WallShape::Stl => {
                let (mesh, _) = stl_mesh(spec, base).map_err(|e| err(format!("{key}: {e}")))?;
                let outside = spec.fluid == Some(FluidSide::Outside);
                let el = stl_elements(case, spec, &mesh, outside)
                    .map_err(|e| err(format!("{key}: {e}")))?;
                let el = el
                    .iter()
                    .map(|e| Element {
                        pos: vector::<D>(&e.pos.0),
                        normal: vector::<D>(&e.normal.0),
                        area: e.area,
                    })
                    .collect();
                (el, Solid::Mesh(Box::new(stl::Inside::new(&mesh)), !outside))
            }
        };
        let motion = match &spec.motion {
            None => Motion::Fixed,
            Some(m) => match m.kind {
                MotionKind::Fixed => Motion::Fixed,
                MotionKind::Translation => {
                    let d = vector::<D>(m.direction.as_deref().unwrap_or_default());
                    let direction = d * (1.0 / d.norm());
                    let law = match (&m.file, m.speed) {
                        (Some(f), _) => {
                            let path = base.join(f);
                            Law::from_table(
                                &path,
                                m.time_column,
                                m.speed_column.unwrap_or(0),
                                m.position_column,
                            )
                            .map_err(|e| err(format!("{key}: key `motion.file`: {e}")))?
                        }
                        (None, Some(u)) => Law::Constant { u },
                        (None, None) => return Err(err(format!("{key}: no translation law"))),
                    };
                    Motion::Translation { direction, law }
                }
                MotionKind::Rotation => {
                    let mut axis = [0.0, 0.0, 1.0];
                    if let Some(a) = &m.axis {
                        let n = a.iter().map(|x| x * x).sum::<f64>().sqrt();
                        for c in 0..3 {
                            axis[c] = a[c] / n;
                        }
                    }
                    Motion::Rotation {
                        centre: vector::<D>(m.centre.as_deref().unwrap_or_default()),
                        axis,
                        omega: m.omega.unwrap_or(0.0),
                    }
                }
            },
        };
        w.add_group(
            WallGroup {
                name: spec.name.clone(),
                motion,
                slip: spec.slip,
            },
            &elements,
        );
        solids.push(solid);
    }
    let fluid = move |x: &Vector<D>| solids.iter().all(|s| s.holds_fluid(x));
    Ok((w, fluid))
}

/// Columns of numbers of a whitespace-separated table; lines that do not start with a number
/// (headers) are skipped.
pub fn read_table(path: &Path, columns: usize) -> Result<Vec<Vec<f64>>, TankError> {
    let file = path.display().to_string();
    let err = |message: String| TankError {
        file: file.clone(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(format!("cannot read: {e}")))?;
    let mut rows = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.first().is_none_or(|s| s.parse::<f64>().is_err()) {
            continue;
        }
        if f.len() < columns {
            return Err(err(format!(
                "line {}: {} columns, {columns} needed",
                ln + 1,
                f.len()
            )));
        }
        let row: Result<Vec<f64>, _> = f[..columns].iter().map(|s| s.parse::<f64>()).collect();
        let row = row.map_err(|_| err(format!("line {}: not a number", ln + 1)))?;
        if row.iter().any(|x| !x.is_finite()) {
            return Err(err(format!("line {}: not a finite number", ln + 1)));
        }
        rows.push(row);
    }
    if rows.len() < 2 {
        return Err(err("fewer than two rows of numbers".into()));
    }
    Ok(rows)
}

/// The hydrostatic state of a case with gravity along some non-periodic axis: gravity without
/// its periodic components, anchored at the top of the fluid `pos` (half a spacing above the
/// highest particle against gravity) with the pressure `initial.pressure`. `None` without such
/// gravity.
fn hydrostatic_of<const D: usize>(
    case: &Case,
    domain: &Domain<D>,
    params: &FlowParams<D>,
    pos: &[Vector<D>],
) -> Option<Hydrostatic<D>> {
    let mut g = params.gravity;
    for a in 0..D {
        if domain.periodic[a] {
            g.0[a] = 0.0;
        }
    }
    if g.norm2() == 0.0 || pos.is_empty() {
        return None;
    }
    let up = g * (-1.0 / g.norm());
    let top = pos
        .iter()
        .map(|x| x.dot(&up))
        .fold(f64::NEG_INFINITY, f64::max)
        + 0.5 * case.dx;
    Some(Hydrostatic::new(
        params.eos,
        g,
        up * top,
        case.initial.pressure,
    ))
}

/// A tank: fluid at `initial.velocity` (default rest) inside walls, at the uniform pressure
/// `initial.pressure` or, with gravity (`initial.hydrostatic`), in hydrostatic balance with
/// `initial.pressure` at the top of the fluid. Metrics: mass error (Eq. 26) and volume error
/// (Eq. 25) in %, signed, the largest speed, the still-water figures with gravity, the force on
/// every wall group, and the drag coefficient of `[drag]` with its RMS difference from the
/// reference over `t ≥ drag.rms_from`.
pub struct TankCase {
    mass0: f64,
    volume0: f64,
    /// Gravity along the non-periodic axes (still-water metrics), if any.
    gravity: Option<Vec<f64>>,
    drag: Option<Drag>,
    /// What the relaxation before t = 0 did.
    relax: Metrics,
}

impl TankCase {
    /// The case of a case file.
    pub fn build<const D: usize>(case: &Case, file: &str) -> Result<Built<D>, SetupError>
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
        ) = fluid_in_walls::<D>(case, file)?;
        let mut v = Vector::ZERO;
        if let Some(iv) = &case.initial.velocity {
            v.0.copy_from_slice(iv);
        }
        let rho0 = params.eos.density(case.initial.pressure);
        let n = pos.len();
        let reference = hydrostatic_of(case, &domain, &params, &pos);
        let parts = Particles::new(pos, vec![vol; n], &vec![rho0; n], &vec![v; n]);
        let mut sim = Simulation::new(domain, parts, params).with_walls(walls);
        let mut relax = Vec::new();
        if case.initial.relax {
            let sp = crate::shifting::Params {
                threshold: case.initial.relax_to,
                max_shift: None,
                max_newton: case.initial.relax_iterations,
                min_decrease: 0.0,
                // An open tank relaxes with its free surface held, as it will be shifted.
                free_surface: case
                    .has_free_surface()
                    .then(crate::free_surface::Params::default),
                ..Default::default()
            };
            let info = sim.shift(&sp, false)?;
            relax = vec![
                (Metric::RelaxLinfGradcBefore, info.linf_before),
                (Metric::RelaxLinfGradcAfter, info.linf_after),
                (Metric::RelaxIterations, info.newton_iterations as f64),
            ];
        }
        if let Some(h) = reference {
            // A reference exists only with gravity, where the hydrostatic start is the default.
            if case.initial.hydrostatic.unwrap_or(true) {
                // At the relaxed positions: the state the first step starts from is in balance.
                let p = &mut sim.particles;
                for i in 0..p.len() {
                    let rho = h.density(p.pos[i]);
                    p.mass[i] = p.vol[i] * rho;
                    p.mom[i] = v * p.mass[i];
                }
            }
            if case.scheme.gravity == GravityForm::WellBalanced {
                sim = sim.with_hydrostatic(h);
            }
        }
        let d = sim.diagnostics();
        let drag = match &case.drag {
            None => None,
            Some(spec) => {
                let group = sim
                    .walls
                    .groups
                    .iter()
                    .position(|g| g.name == spec.group)
                    .expect("validated: the drag group exists");
                let reference = match &spec.reference {
                    None => None,
                    Some(r) => {
                        let base = Path::new(file).parent().unwrap_or(Path::new("."));
                        Some(read_table(&base.join(r), 3)?)
                    }
                };
                let u = case.fluid.u_ref;
                Some(Drag {
                    group,
                    axis: spec.axis,
                    scale: 1.0 / (0.5 * case.fluid.rho0 * u * u * case.l_ref().powi(D as i32 - 1)),
                    reference,
                    rms_from: spec.rms_from * case.l_ref() / u,
                    history: Vec::new(),
                })
            }
        };
        Ok((
            sim,
            Box::new(TankCase {
                mass0: d.mass,
                volume0: d.volume,
                gravity: reference.map(|h| h.g.0.to_vec()),
                drag,
                relax,
            }),
        ))
    }
}

impl<const D: usize> CaseTrait<D> for TankCase {
    fn metrics_are_reductions(&self) -> bool {
        // The diagnostics, the wall forces and the drag; under gravity the still-water
        // profile reads every particle.
        self.gravity.is_none()
    }

    fn metrics(&self, sim: &Simulation<D>) -> Metrics {
        let d = sim.diagnostics();
        let mut m = vec![
            (Metric::MassErrorPct, (d.mass / self.mass0 - 1.0) * 100.0),
            (
                Metric::VolumeErrorPct,
                (d.volume / self.volume0 - 1.0) * 100.0,
            ),
            (Metric::MaxSpeed, d.max_speed),
        ];
        if let Some(g) = &self.gravity {
            let gv = vector::<D>(g);
            let (_, _, p) = sim.primitives();
            let w = still_water(
                &sim.domain,
                &sim.particles.pos,
                &p,
                d.mass,
                d.volume,
                gv,
                2.0 * sim.params.h,
            );
            m.push((Metric::BottomPressure, w.bottom_pressure));
            m.push((Metric::BottomPressureErrorPct, w.bottom_pressure_error_pct));
            m.push((Metric::InteriorDpdyErrorPct, w.interior_dpdy_error_pct));
        }
        m.extend(wall_forces(sim));
        if let Some(dr) = &self.drag {
            let f = sim.wall_forces.get(dr.group).copied().unwrap_or_default();
            m.extend(dr.metrics(&f, sim.t));
        }
        m
    }

    fn after_step(&mut self, sim: &Simulation<D>) {
        if let Some(dr) = &mut self.drag {
            let f = sim.wall_forces.get(dr.group).copied().unwrap_or_default();
            dr.record(&f, sim.t);
        }
    }

    fn save(&self, w: &mut SectionWriter) {
        save_history(self.drag.as_ref(), w);
    }

    fn load(&mut self, r: &mut SectionReader) -> Result<(), String> {
        load_history(self.drag.as_mut(), r)
    }

    fn final_metrics(&self, sim: &Simulation<D>) -> Metrics {
        let mut out = self.relax.clone();
        if let Some(dr) = &self.drag {
            if let Some(e) = dr.rms_error() {
                out.push((Metric::CdRmsError, e));
            }
            if let Some((c, t)) = dr.peak() {
                out.push((Metric::CdPeak, c));
                out.push((Metric::CdPeakTime, t));
            }
            if let Some((c, t)) = dr.reference_peak(sim.t) {
                out.push((Metric::CdReferencePeak, c));
                out.push((Metric::CdReferencePeakTime, t));
            }
        }
        out
    }
}
