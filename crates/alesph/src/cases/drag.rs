//! Drag of one wall group against a reference history (SPHERIC Test 06):
//! `C = −F_axis/(½ ρ0 U² L^{D−1})`, positive when the fluid resists a body moving in `+axis`
//! (the sign of the SPHERIC tables).

use crate::checkpoint::{SectionReader, SectionWriter};
use crate::fluxes::WallForce;
use crate::metrics::{Metric, Metrics};

/// The drag coefficient of a wall group over a run.
pub struct Drag {
    /// The wall group.
    pub group: usize,
    /// The axis of the motion.
    pub axis: usize,
    /// `1/(½ ρ0 U² L^{D−1})`.
    pub scale: f64,
    /// Rows `t, C_p, C_v` of the reference.
    pub reference: Option<Vec<Vec<f64>>>,
    /// Start of the RMS window.
    pub rms_from: f64,
    /// `(t, C_p, C_v)` after every step.
    pub history: Vec<(f64, f64, f64)>,
}

impl Drag {
    /// Reference total coefficient at `t` (linear interpolation), inside the table's range.
    pub fn reference_at(&self, t: f64) -> Option<f64> {
        let r = self.reference.as_ref()?;
        if t < r[0][0] || t > r[r.len() - 1][0] {
            return None;
        }
        let k = r.partition_point(|row| row[0] <= t).clamp(1, r.len() - 1);
        let (a, b) = (&r[k - 1], &r[k]);
        let s = (t - a[0]) / (b[0] - a[0]);
        Some((a[1] + a[2]) * (1.0 - s) + (b[1] + b[2]) * s)
    }

    /// Pressure and viscous coefficients of a wall force.
    fn coefficients<const D: usize>(&self, f: &WallForce<D>) -> (f64, f64) {
        (
            -f.pressure.0[self.axis] * self.scale,
            -f.viscous.0[self.axis] * self.scale,
        )
    }

    /// `cd_p`, `cd_v`, `cd` and `cd_reference` of the force at time `t`.
    pub fn metrics<const D: usize>(&self, f: &WallForce<D>, t: f64) -> Metrics {
        let (cp, cv) = self.coefficients(f);
        vec![
            (Metric::CdP, cp),
            (Metric::CdV, cv),
            (Metric::Cd, cp + cv),
            (
                Metric::CdReference,
                self.reference_at(t).unwrap_or(f64::NAN),
            ),
        ]
    }

    /// Records the step's force at time `t`.
    pub fn record<const D: usize>(&mut self, f: &WallForce<D>, t: f64) {
        let (cp, cv) = self.coefficients(f);
        self.history.push((t, cp, cv));
    }

    /// `(t, C)` of every step: the step's RK3-weighted force is its mean, centred at the
    /// step's mid-point `t`.
    fn samples(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        let starts = std::iter::once(0.0).chain(self.history.iter().map(|h| h.0));
        self.history
            .iter()
            .zip(starts)
            .map(|(&(t, cp, cv), t0)| (0.5 * (t + t0), cp + cv))
    }

    /// The largest coefficient of the run and its time (the step's mid-point); `None` before
    /// the first step.
    pub fn peak(&self) -> Option<(f64, f64)> {
        self.samples()
            .map(|(t, c)| (c, t))
            .max_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// The reference's largest coefficient and its time, over the rows up to `t_end`.
    pub fn reference_peak(&self, t_end: f64) -> Option<(f64, f64)> {
        self.reference
            .as_ref()?
            .iter()
            .filter(|row| row[0] <= t_end)
            .map(|row| (row[1] + row[2], row[0]))
            .max_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// RMS difference from the reference over `t ≥ rms_from` (`None` without overlap).
    pub fn rms_error(&self) -> Option<f64> {
        let (mut s, mut n) = (0.0, 0usize);
        for (tm, c) in self.samples() {
            if tm < self.rms_from {
                continue;
            }
            if let Some(r) = self.reference_at(tm) {
                s += (c - r).powi(2);
                n += 1;
            }
        }
        (n > 0).then(|| (s / n as f64).sqrt())
    }
}

/// Writes a drag history (empty without one).
pub fn save_history(drag: Option<&Drag>, w: &mut SectionWriter) {
    let flat: Vec<f64> = drag
        .map(|d| d.history.iter().flat_map(|&(t, p, v)| [t, p, v]).collect())
        .unwrap_or_default();
    w.f64s(&flat);
}

/// Restores what [`save_history`] wrote.
pub fn load_history(drag: Option<&mut Drag>, r: &mut SectionReader) -> Result<(), String> {
    let flat = r.f64s()?;
    if flat.len() % 3 != 0 {
        return Err(format!(
            "drag history of {} numbers, not triples",
            flat.len()
        ));
    }
    match drag {
        Some(d) => {
            d.history = flat.chunks(3).map(|c| (c[0], c[1], c[2])).collect();
            Ok(())
        }
        None if flat.is_empty() => Ok(()),
        None => Err("a drag history, but this case has no [drag]".into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peak_is_the_largest_coefficient_at_its_step_mid_point() {
        let d = Drag {
            group: 0,
            axis: 0,
            scale: 1.0,
            reference: Some(vec![
                vec![0.0, 0.0, 0.0],
                vec![0.5, 7.0, 1.5],
                vec![1.0, 2.0, 0.5],
                vec![2.0, 9.0, 1.0],
            ]),
            rms_from: 1.0,
            history: vec![(0.1, 1.0, 0.5), (0.3, 6.0, 1.0), (0.4, 5.0, 1.0)],
        };
        assert_eq!(d.peak(), Some((7.0, 0.2)));
        assert_eq!(d.reference_peak(1.5), Some((8.5, 0.5)));
        assert_eq!(d.reference_peak(3.0), Some((10.0, 2.0)));
        let empty = Drag {
            history: Vec::new(),
            ..d
        };
        assert_eq!(empty.peak(), None);
    }
}
