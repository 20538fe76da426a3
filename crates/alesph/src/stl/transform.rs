//! From file coordinates to the case's: `x ↦ R_n ⋯ R_1 (s x) + t`, with `s` the units' factor
//! to metres times the case's scale, the rotations applied in the order written, then the
//! translation.

use super::P3;

/// A rotation by `degrees` about `axis` (right-handed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rotation {
    /// Axis (any length but zero).
    pub axis: P3,
    /// Angle in degrees.
    pub degrees: f64,
}

/// Scale, rotations, translation.
#[derive(Clone, Debug, PartialEq)]
pub struct Transform {
    /// Factor from file units to metres, times any extra scale (positive: a mirror would
    /// turn the windings).
    pub scale: f64,
    /// Rotations about the origin, in order.
    pub rotations: Vec<Rotation>,
    /// Translation after the rotations (metres).
    pub translate: P3,
}

impl Transform {
    /// The identity.
    pub fn identity() -> Self {
        Transform {
            scale: 1.0,
            rotations: Vec::new(),
            translate: [0.0; 3],
        }
    }

    /// The point `p` in case coordinates.
    pub fn apply(&self, p: P3) -> P3 {
        let mut x = p.map(|c| c * self.scale);
        for r in &self.rotations {
            x = rotate(x, r);
        }
        [0, 1, 2].map(|k| x[k] + self.translate[k])
    }
}

/// Rodrigues' formula.
fn rotate(x: P3, r: &Rotation) -> P3 {
    let l = super::topology::norm(r.axis);
    let k = r.axis.map(|c| c / l);
    let (s, c) = r.degrees.to_radians().sin_cos();
    let kx = super::topology::cross(k, x);
    let kd = super::topology::dot(k, x);
    [0, 1, 2].map(|i| x[i] * c + kx[i] * s + k[i] * kd * (1.0 - c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scale_then_rotations_in_order_then_translation() {
        let t = Transform {
            scale: 1e-3,
            rotations: vec![
                Rotation {
                    axis: [0.0, 0.0, 2.0],
                    degrees: 90.0,
                },
                Rotation {
                    axis: [1.0, 0.0, 0.0],
                    degrees: 90.0,
                },
            ],
            translate: [1.0, 2.0, 3.0],
        };
        // (1000, 0, 0) mm → (1, 0, 0) m → z-turn (0, 1, 0) → x-turn (0, 0, 1) → + t.
        let y = t.apply([1000.0, 0.0, 0.0]);
        for (a, b) in y.iter().zip([1.0, 2.0, 4.0]) {
            assert!((a - b).abs() < 1e-15, "{y:?}");
        }
    }
}
