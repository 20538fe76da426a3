//! Prescribed motion of a wall group: fixed, translation along a direction by a law or a table
//! of the reference file (SPHERIC Test 06's `Motion_Body.dat`), or rotation at a constant rate
//! about an axis (runners).

use crate::math::Vector;
use std::path::Path;

/// A motion table or law could not be used.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("{file}: {message}")]
pub struct MotionError {
    /// The table file.
    pub file: String,
    /// What is wrong.
    pub message: String,
}

/// Speed along the direction of a translation as a function of time.
#[derive(Clone, Debug, PartialEq)]
pub enum Law {
    /// Constant speed `u` from `t = 0`.
    Constant {
        /// Speed.
        u: f64,
    },
    /// Tabulated: times, displacements from the start, speeds (linear interpolation; constant
    /// speed beyond the last row, at rest before the first).
    Table {
        /// Times, increasing.
        t: Vec<f64>,
        /// Displacement from the position at `t[0]`.
        x: Vec<f64>,
        /// Speed.
        u: Vec<f64>,
    },
}

/// How a wall group moves.
#[derive(Clone, Debug, PartialEq)]
pub enum Motion<const D: usize> {
    /// At rest.
    Fixed,
    /// Translation along the unit vector `direction` by `law`.
    Translation {
        /// Unit direction.
        direction: Vector<D>,
        /// Speed and displacement over time.
        law: Law,
    },
    /// The face of an inlet: a piston that carries the inflow velocity
    /// `direction · inflow_speed(speed, ramp, t)` and advances with it, from its reference
    /// position by the inflow distance [`inflow_distance`] less the element's lag
    /// ([`crate::walls::Walls::set_lags`]): the inlet's emitter, which turns each slab of
    /// fluid that has entered into a particle, moves the element back by the slab, so that
    /// the face stays at the front of the fluid not yet emitted and the first particles keep
    /// their support closed by it at all times.
    Inflow {
        /// Unit direction of the inflow, into the fluid.
        direction: Vector<D>,
        /// Speed once ramped.
        speed: f64,
        /// Duration of the start ramp (0: none).
        ramp: f64,
    },
    /// Rotation at the constant rate `omega` (rad/s, right-handed about `axis`) about the line
    /// through `centre`. In 2D the axis is `±z`: `[0, 0, 1]` turns counter-clockwise.
    Rotation {
        /// A point on the axis.
        centre: Vector<D>,
        /// Unit axis (`[0, 0, ±1]` in 2D).
        axis: [f64; 3],
        /// Angular velocity.
        omega: f64,
    },
}

impl Law {
    /// Reads a whitespace-separated table (lines that do not start with a number are
    /// headers), taking times, positions and speeds from the given 1-based columns; the
    /// position column gives absolute positions, the displacement is taken from its first row.
    /// Without a position column the speed is integrated with the trapezoidal rule.
    pub fn from_table(
        path: &Path,
        time_col: usize,
        speed_col: usize,
        position_col: Option<usize>,
    ) -> Result<Law, MotionError> {
        let file = path.display().to_string();
        let err = |message: String| MotionError {
            file: file.clone(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| err(format!("cannot read: {e}")))?;
        let need = time_col.max(speed_col).max(position_col.unwrap_or(1));
        if time_col == 0 || speed_col == 0 || position_col == Some(0) {
            return Err(err("columns are numbered from 1".into()));
        }
        let (mut t, mut x, mut u) = (Vec::new(), Vec::new(), Vec::new());
        for (ln, line) in text.lines().enumerate() {
            let fields: Vec<&str> = line.split_whitespace().collect();
            let Some(first) = fields.first() else {
                continue;
            };
            if first.parse::<f64>().is_err() {
                if t.is_empty() {
                    continue;
                }
                return Err(err(format!("line {}: not a number: {first:?}", ln + 1)));
            }
            if fields.len() < need {
                return Err(err(format!(
                    "line {}: {} columns, column {need} is needed",
                    ln + 1,
                    fields.len()
                )));
            }
            let num = |c: usize| -> Result<f64, MotionError> {
                let s = fields[c - 1];
                s.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        err(format!(
                            "line {}, column {c}: not a finite number: {s:?}",
                            ln + 1
                        ))
                    })
            };
            let ti = num(time_col)?;
            if let Some(&last) = t.last() {
                if ti <= last {
                    return Err(err(format!(
                        "line {}: times must increase ({ti} after {last})",
                        ln + 1
                    )));
                }
            }
            t.push(ti);
            u.push(num(speed_col)?);
            if let Some(c) = position_col {
                x.push(num(c)?);
            }
        }
        if t.len() < 2 {
            return Err(err("fewer than two rows of numbers".into()));
        }
        if position_col.is_some() {
            let x0 = x[0];
            x.iter_mut().for_each(|v| *v -= x0);
        } else {
            x.push(0.0);
            for k in 1..t.len() {
                let v = x[k - 1] + 0.5 * (u[k] + u[k - 1]) * (t[k] - t[k - 1]);
                x.push(v);
            }
        }
        Ok(Law::Table { t, x, u })
    }

    /// Displacement and speed at time `t`.
    pub fn at(&self, time: f64) -> (f64, f64) {
        match self {
            Law::Constant { u } => (u * time.max(0.0), if time >= 0.0 { *u } else { 0.0 }),
            Law::Table { t, x, u } => {
                let n = t.len();
                if time <= t[0] {
                    return (0.0, if time == t[0] { u[0] } else { 0.0 });
                }
                if time >= t[n - 1] {
                    return (x[n - 1] + u[n - 1] * (time - t[n - 1]), u[n - 1]);
                }
                let k = t.partition_point(|&v| v <= time) - 1;
                let s = (time - t[k]) / (t[k + 1] - t[k]);
                (x[k] + s * (x[k + 1] - x[k]), u[k] + s * (u[k + 1] - u[k]))
            }
        }
    }
}

/// `k × v` for a vector `v` of the first `D` axes embedded in 3D, cut back to them. In 2D
/// (`v` in the x–y plane, `k = ±e_z`) this is the quarter turn `(∓v_y, ±v_x)`, so one formula
/// serves both dimensions.
fn cross_axis<const D: usize>(k: [f64; 3], v: Vector<D>) -> Vector<D> {
    let mut w = [0.0; 3];
    w[..D].copy_from_slice(&v.0);
    let c = [
        k[1] * w[2] - k[2] * w[1],
        k[2] * w[0] - k[0] * w[2],
        k[0] * w[1] - k[1] * w[0],
    ];
    let mut out = Vector::ZERO;
    out.0.copy_from_slice(&c[..D]);
    out
}

/// Rotates `v` by the angle `a` about the unit axis `k` (Rodrigues:
/// `R v = v + sin a (k × v) + (1 − cos a) k × (k × v)`, exact in 2D too, where
/// `k × (k × v) = −v`).
fn rotate<const D: usize>(v: Vector<D>, k: [f64; 3], a: f64) -> Vector<D> {
    let (s, c) = a.sin_cos();
    let kv = cross_axis(k, v);
    v + kv * s + cross_axis(k, kv) * (1.0 - c)
}

/// Inflow speed at time `t`: `speed · sin²(π t / (2 ramp))` during the ramp, `speed` after;
/// the ramp's smooth start (zero slope at t = 0) keeps the first impact free of a pressure
/// shock. The inlet's face and its emitter use this one law.
pub fn inflow_speed(speed: f64, ramp: f64, t: f64) -> f64 {
    if t <= 0.0 {
        0.0
    } else if t >= ramp {
        speed
    } else {
        speed * (0.5 * std::f64::consts::PI * t / ramp).sin().powi(2)
    }
}

/// Inflow distance at time `t`, `∫₀ᵗ inflow_speed dt'`: `speed (t/2 − ramp/(2π) sin(π t/ramp))`
/// during the ramp, `speed (t − ramp/2)` after.
pub fn inflow_distance(speed: f64, ramp: f64, t: f64) -> f64 {
    if t <= 0.0 {
        0.0
    } else if t >= ramp {
        speed * (t - 0.5 * ramp)
    } else {
        let pi = std::f64::consts::PI;
        speed * (0.5 * t - ramp / (2.0 * pi) * (pi * t / ramp).sin())
    }
}

impl<const D: usize> Motion<D> {
    /// Position, normal and velocity at time `t` of an element at `x0` with normal `n0` at
    /// time 0.
    pub fn place(&self, t: f64, x0: Vector<D>, n0: Vector<D>) -> (Vector<D>, Vector<D>, Vector<D>) {
        match self {
            Motion::Fixed => (x0, n0, Vector::ZERO),
            Motion::Inflow {
                direction,
                speed,
                ramp,
            } => (
                x0 + *direction * inflow_distance(*speed, *ramp, t),
                n0,
                *direction * inflow_speed(*speed, *ramp, t),
            ),
            Motion::Translation { direction, law } => {
                let (x, u) = law.at(t);
                (x0 + *direction * x, n0, *direction * u)
            }
            Motion::Rotation {
                centre,
                axis,
                omega,
            } => {
                let r = rotate(x0 - *centre, *axis, omega * t);
                let n = rotate(n0, *axis, omega * t);
                // v = ω k × r, perpendicular to the axis in 3D as well.
                let v = cross_axis(*axis, r);
                (*centre + r, n, v * *omega)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The inlet face's distance is the integral of its speed: central differences of
    /// `inflow_distance` give `inflow_speed` through the ramp and after it, and it is
    /// continuous at the ramp's end.
    #[test]
    fn inflow_distance_integrates_the_inflow_speed() {
        let (u, ramp) = (3.0, 0.5);
        let h = 1e-6;
        for t in [0.01, 0.1, 0.25, 0.4, 0.499, 0.7, 2.0] {
            let fd =
                (inflow_distance(u, ramp, t + h) - inflow_distance(u, ramp, t - h)) / (2.0 * h);
            assert!(
                (fd - inflow_speed(u, ramp, t)).abs() < 1e-8,
                "t = {t}: {fd}"
            );
        }
        let (a, b) = (
            inflow_distance(u, ramp, ramp * (1.0 - 1e-12)),
            inflow_distance(u, ramp, ramp),
        );
        assert!((a - b).abs() < 1e-11 && (b - 0.5 * u * ramp).abs() < 1e-15);
        assert_eq!(inflow_distance(u, ramp, 0.0), 0.0);
        assert_eq!(inflow_distance(u, 0.0, 2.0), 6.0);
    }

    /// One Rodrigues formula for both dimensions: a 2D rotation is the 3D rotation about `z`
    /// of the vector embedded in the plane, and a quarter turn takes `e_x` to `e_y`.
    #[test]
    fn rotation_in_2d_is_the_3d_rotation_about_z() {
        let z = [0.0, 0.0, 1.0];
        let q = rotate(Vector([1.0, 0.0]), z, std::f64::consts::FRAC_PI_2);
        assert!((q - Vector([0.0, 1.0])).norm() < 1e-15, "{q:?}");
        for a in [0.3, -1.7, 4.0] {
            let v2 = rotate(Vector([0.4, -1.3]), z, a);
            let v3 = rotate(Vector([0.4, -1.3, 0.0]), z, a);
            assert!((v2.0[0] - v3.0[0]).abs() < 1e-15 && (v2.0[1] - v3.0[1]).abs() < 1e-15);
            assert_eq!(v3.0[2], 0.0);
            // The same angle about −z is the inverse.
            let back = rotate(v2, [0.0, 0.0, -1.0], a);
            assert!((back - Vector([0.4, -1.3])).norm() < 1e-14);
        }
        // 3D: the component along the axis is kept, the length too.
        let k = [0.0, 0.6, 0.8];
        let v = Vector([0.3, -0.2, 1.1]);
        let r = rotate(v, k, 1.1);
        let along = |x: Vector<3>| x.0[1] * 0.6 + x.0[2] * 0.8;
        assert!((along(r) - along(v)).abs() < 1e-14);
        assert!((r.norm() - v.norm()).abs() < 1e-14);
    }
}
