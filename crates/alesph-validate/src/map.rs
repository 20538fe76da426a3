//! PNG maps of a 2D particle field: each particle paints the square cell of spacing Δ around
//! it in a blue–white–red colour scale between given limits (the paper's Fig. 12 style).

use std::path::Path;

/// A particle field over a 2D box.
pub struct Map<'a> {
    /// Box lower corner `(x, y)`.
    pub lo: (f64, f64),
    /// Box upper corner.
    pub hi: (f64, f64),
    /// Particle spacing (the painted cell).
    pub dx: f64,
    /// Particle positions `(x, y)`.
    pub pos: &'a [(f64, f64)],
    /// Values.
    pub values: &'a [f64],
    /// Colour limits (values outside are clamped).
    pub range: (f64, f64),
    /// Image width in pixels (the height follows the box's aspect).
    pub width: usize,
}

/// Blue (low) → white → red (high).
fn colour(s: f64) -> [u8; 3] {
    let s = s.clamp(0.0, 1.0);
    let (r, g, b) = if s < 0.5 {
        let u = s / 0.5;
        (u, u, 1.0)
    } else {
        let u = (1.0 - s) / 0.5;
        (1.0, u, u)
    };
    [(r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8]
}

/// Writes the map; pixels not covered by a particle (solids) are grey.
pub fn write_map(path: &Path, m: &Map) -> std::io::Result<()> {
    let w = m.width.max(16);
    let sx = w as f64 / (m.hi.0 - m.lo.0);
    let h = ((m.hi.1 - m.lo.1) * sx).round().max(16.0) as usize;
    let mut px = vec![160u8; 3 * w * h];
    let span = (m.range.1 - m.range.0).max(1e-300);
    // Slightly more than half a cell: a Lagrangian arrangement leaves no gaps between cells.
    let half = 0.75 * m.dx * sx;
    for (&(x, y), &v) in m.pos.iter().zip(m.values) {
        let c = colour((v - m.range.0) / span);
        let (cx, cy) = ((x - m.lo.0) * sx, (m.hi.1 - y) * sx);
        let (x0, x1) = (
            (cx - half).floor().max(0.0) as usize,
            ((cx + half).ceil() as usize).min(w),
        );
        let (y0, y1) = (
            (cy - half).floor().max(0.0) as usize,
            ((cy + half).ceil() as usize).min(h),
        );
        for yy in y0..y1 {
            for xx in x0..x1 {
                let k = 3 * (yy * w + xx);
                px[k..k + 3].copy_from_slice(&c);
            }
        }
    }
    let file = std::fs::File::create(path)?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w as u32, h as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut wr = enc.write_header().map_err(std::io::Error::other)?;
    wr.write_image_data(&px).map_err(std::io::Error::other)?;
    Ok(())
}

/// In-plane coordinates of particles and one value each.
pub type PlaneField = (Vec<(f64, f64)>, Vec<f64>);

/// The columns of a numeric CSV with a header: a particle CSV (`final_particles.csv`,
/// `snapshots/particles_K.csv`: the coordinates, then `pressure`, `speed`, `density`,
/// `h_grad_c`, `free_surface`) or a `series.csv`.
pub struct NumericTable {
    /// Column names.
    pub head: Vec<String>,
    /// One row per particle.
    pub rows: Vec<Vec<f64>>,
}

impl NumericTable {
    /// Reads `path`; a malformed line is an error naming the file and the line.
    pub fn read(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut lines = text.lines();
        let head: Vec<String> = lines
            .next()
            .unwrap_or("")
            .split(',')
            .map(String::from)
            .collect();
        let mut rows = Vec::new();
        for (k, l) in lines.enumerate() {
            let row: Result<Vec<f64>, _> = l.split(',').map(str::parse).collect();
            match row {
                Ok(r) if r.len() == head.len() => rows.push(r),
                _ => {
                    return Err(format!(
                        "{}: line {}: expected {} numbers",
                        path.display(),
                        k + 2,
                        head.len()
                    ))
                }
            }
        }
        Ok(Self { head, rows })
    }

    /// The index of column `name`.
    pub fn column(&self, name: &str) -> Result<usize, String> {
        self.head
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| format!("no column {name} (columns: {})", self.head.join(", ")))
    }

    /// `(a, b)` coordinates and the value of column `value` of the particles kept by `keep`
    /// (given each row).
    pub fn field(
        &self,
        axes: (usize, usize),
        value: &str,
        keep: impl Fn(&[f64]) -> bool,
    ) -> Result<PlaneField, String> {
        let c = self.column(value)?;
        Ok(self
            .rows
            .iter()
            .filter(|r| keep(r))
            .map(|r| ((r[axes.0], r[axes.1]), r[c]))
            .unzip())
    }
}

/// The `q`-quantile (`q` in [0, 1], nearest rank) of `v`; NaN when empty.
pub fn quantile(v: &[f64], q: f64) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| !x.is_nan()).collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.sort_by(f64::total_cmp);
    let k = ((q.clamp(0.0, 1.0) * (s.len() - 1) as f64).round()) as usize;
    s[k]
}

/// Point-to-point roughness of a 2D field: the RMS over the points of `value_i` minus the mean
/// of its neighbours within `radius` (points with fewer than three left out): near zero on a
/// smooth field (`|∇²f| r²/4` on a lattice's nearest ring), of the order of the amplitude of
/// particle-to-particle noise.
pub fn roughness(pos: &[(f64, f64)], value: &[f64], radius: f64) -> f64 {
    use std::collections::HashMap;
    let cell = |p: (f64, f64)| ((p.0 / radius).floor() as i64, (p.1 / radius).floor() as i64);
    let mut grid: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    for (i, &p) in pos.iter().enumerate() {
        grid.entry(cell(p)).or_default().push(i);
    }
    let (mut sum, mut count) = (0.0, 0usize);
    for (i, &p) in pos.iter().enumerate() {
        let (cx, cy) = cell(p);
        let (mut s, mut n) = (0.0, 0usize);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for &j in grid.get(&(cx + dx, cy + dy)).map_or(&[][..], |v| v) {
                    let d = (pos[j].0 - p.0).hypot(pos[j].1 - p.1);
                    if j != i && d < radius {
                        s += value[j];
                        n += 1;
                    }
                }
            }
        }
        if n >= 3 {
            let e = value[i] - s / n as f64;
            sum += e * e;
            count += 1;
        }
    }
    if count == 0 {
        f64::NAN
    } else {
        (sum / count as f64).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A linear field on a lattice has no roughness inside (the neighbours' mean is the
    /// centre's value; the edge rows' one-sided rings bias it by about a third of a spacing's
    /// change, 0.1 here); a checkerboard of ±a, whose nearest ring is all of the other sign,
    /// has exactly 2a.
    #[test]
    fn roughness_of_smooth_and_noisy_fields() {
        let (mut pos, mut lin, mut chk) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..20 {
            for j in 0..20 {
                let p = (i as f64 * 0.1, j as f64 * 0.1);
                pos.push(p);
                lin.push(3.0 * p.0 - p.1);
                chk.push(if (i + j) % 2 == 0 { 0.5 } else { -0.5 });
            }
        }
        let r = roughness(&pos, &lin, 0.11);
        assert!(r > 0.0 && r < 0.1, "linear: {r}");
        let c = roughness(&pos, &chk, 0.11);
        assert!((c - 1.0).abs() < 1e-12, "checkerboard: {c}");
    }

    #[test]
    fn quantiles_by_nearest_rank() {
        let v: Vec<f64> = (0..=100).map(f64::from).collect();
        assert_eq!(quantile(&v, 0.5), 50.0);
        assert_eq!(quantile(&v, 0.99), 99.0);
        assert!(quantile(&[], 0.5).is_nan());
    }
}
