//! Wall-bounded cases: the wall groups of a case file as boundary elements, the fluid lattice
//! that fills the domain box minus the solids, and reference tables (SPHERIC Test 06 drag).

use crate::config::{Case, FluidSide, MotionKind, WallShape};
use crate::math::Vector;
use crate::walls::{self, Element, Law, Motion, WallGroup, Walls};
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
            Solid::None => true,
        }
    }
}

/// The wall elements of every `[[walls]]` group and a test of whether a point lies in the
/// fluid (inside every tank, outside every obstacle). Relative table paths are relative to the
/// directory of `case_file`.
pub fn build_walls<const D: usize>(
    case: &Case,
    case_file: &str,
) -> Result<(Walls<D>, impl Fn(&Vector<D>) -> bool), TankError> {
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
                let el = if D == 2 {
                    cast(walls::box_2d(drop2(lo), drop2(hi), inside, dx))
                } else {
                    cast(walls::box_3d(drop3(lo), drop3(hi), inside, dx))
                };
                let solid = if inside {
                    Solid::OutsideBox(lo, hi)
                } else {
                    Solid::InsideBox(lo, hi)
                };
                (el, solid)
            }
            WallShape::Polyline => {
                let v: Vec<Vector<2>> = spec
                    .vertices
                    .iter()
                    .flatten()
                    .map(|p| vector::<2>(p))
                    .collect();
                let el = cast(walls::polyline_2d(&v, spec.closed, dx));
                let solid = if spec.closed {
                    let area: f64 = (0..v.len())
                        .map(|k| {
                            let (a, b) = (v[k], v[(k + 1) % v.len()]);
                            a.0[0] * b.0[1] - b.0[0] * a.0[1]
                        })
                        .sum();
                    let vd = v.iter().map(|p| vector::<D>(&p.0)).collect();
                    Solid::Polygon(vd, area > 0.0)
                } else {
                    Solid::None
                };
                (el, solid)
            }
            WallShape::Polygon => {
                let v: Vec<Vector<3>> = spec
                    .vertices
                    .iter()
                    .flatten()
                    .map(|p| vector::<3>(p))
                    .collect();
                let el = walls::planar_polygon(&v, dx)
                    .ok_or_else(|| err(format!("{key}: the polygon's vertices span no area")))?;
                (cast(el), Solid::None)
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

// Dimension plumbing: the geometry builders are dimension-specific (2D polylines, 3D faces);
// `cast` moves their elements into the generic `D` (only ever called with E = D).
fn drop2<const D: usize>(v: Vector<D>) -> Vector<2> {
    Vector([v.0[0], v.0[1.min(D - 1)]])
}
fn drop3<const D: usize>(v: Vector<D>) -> Vector<3> {
    Vector([v.0[0], v.0[1.min(D - 1)], v.0[2.min(D - 1)]])
}
fn cast<const E: usize, const D: usize>(v: Vec<Element<E>>) -> Vec<Element<D>> {
    v.into_iter()
        .map(|e| Element {
            pos: vector::<D>(&e.pos.0),
            normal: vector::<D>(&e.normal.0),
            area: e.area,
        })
        .collect()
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
