//! Line plots written as PNG: axes with ticks, optional log scale, a legend, ASCII labels in
//! an 8×8 bitmap font. Enough for the validation figures, with no system fonts needed.

use std::path::Path;

/// One curve.
#[derive(Clone, Debug, Default)]
pub struct Curve {
    /// Legend text.
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates (same length as `x`).
    pub y: Vec<f64>,
    /// Draw markers instead of a line (reference data).
    pub markers: bool,
}

/// A figure.
#[derive(Clone, Debug, Default)]
pub struct Plot {
    /// Title.
    pub title: String,
    /// x-axis label.
    pub xlabel: String,
    /// y-axis label.
    pub ylabel: String,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// Curves.
    pub curves: Vec<Curve>,
}

const W: usize = 900;
const H: usize = 560;
const LEFT: usize = 90;
const RIGHT: usize = 20;
const TOP: usize = 40;
const BOTTOM: usize = 60;
const COLORS: [[u8; 3]; 6] = [
    [31, 119, 180],
    [214, 39, 40],
    [44, 160, 44],
    [255, 127, 14],
    [148, 103, 189],
    [0, 0, 0],
];

struct Canvas {
    px: Vec<u8>,
}

impl Canvas {
    fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < W && (y as usize) < H {
            let k = 3 * (y as usize * W + x as usize);
            self.px[k..k + 3].copy_from_slice(&c);
        }
    }
    fn line(&mut self, (x0, y0): (i64, i64), (x1, y1): (i64, i64), c: [u8; 3], thick: i64) {
        let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
        let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
        let (mut x, mut y, mut err) = (x0, y0, dx + dy);
        loop {
            for a in 0..thick {
                for b in 0..thick {
                    self.set(x + a, y + b, c);
                }
            }
            if x == x1 && y == y1 {
                break;
            }
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x += sx;
            }
            if e2 <= dx {
                err += dx;
                y += sy;
            }
        }
    }
    fn text(&mut self, x: i64, y: i64, s: &str, c: [u8; 3], vertical: bool) {
        for (k, ch) in s.chars().enumerate() {
            let code = if ch.is_ascii() {
                ch as usize
            } else {
                b'?' as usize
            };
            let glyph = font8x8::legacy::BASIC_LEGACY[code];
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..8 {
                    if bits >> col & 1 == 1 {
                        let (gx, gy) = if vertical {
                            (x + row as i64, y - (k * 8 + col) as i64)
                        } else {
                            (x + (k * 8 + col) as i64, y + row as i64)
                        };
                        self.set(gx, gy, c);
                    }
                }
            }
        }
    }
}

/// "Nice" tick values covering `[lo, hi]`.
fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = (hi - lo).max(1e-300);
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let k0 = (lo / step).ceil() as i64;
    let mut v = Vec::new();
    for k in k0.. {
        let t = k as f64 * step;
        if t > hi + 1e-9 * span {
            break;
        }
        v.push(t);
    }
    v
}

fn label(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-3 {
        format!("{v:.0e}")
    } else {
        let s = format!("{v:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// Renders `plot` into a PNG file.
pub fn write_png(path: &Path, plot: &Plot) -> std::io::Result<()> {
    let mut cv = Canvas {
        px: vec![255; 3 * W * H],
    };
    let ty = |y: f64| if plot.log_y { y.max(1e-300).log10() } else { y };
    let pts = plot
        .curves
        .iter()
        .flat_map(|c| c.x.iter().zip(&c.y))
        .filter(|(x, y)| x.is_finite() && y.is_finite() && (!plot.log_y || **y > 0.0));
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in pts {
        x0 = x0.min(*x);
        x1 = x1.max(*x);
        y0 = y0.min(ty(*y));
        y1 = y1.max(ty(*y));
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    if plot.log_y {
        y0 = y0.floor();
        y1 = y1.ceil().max(y0 + 1.0);
    } else {
        let pad = 0.05 * (y1 - y0).max(1e-12 * y1.abs().max(1.0));
        y0 -= pad;
        y1 += pad;
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    let (pw, ph) = ((W - LEFT - RIGHT) as f64, (H - TOP - BOTTOM) as f64);
    let sx = |x: f64| LEFT as i64 + ((x - x0) / (x1 - x0) * pw).round() as i64;
    let sy = |y: f64| (H - BOTTOM) as i64 - ((ty(y) - y0) / (y1 - y0) * ph).round() as i64;
    let black = [0, 0, 0];
    let grey = [220, 220, 220];
    let (l, r, t, b) = (
        LEFT as i64,
        (W - RIGHT) as i64,
        TOP as i64,
        (H - BOTTOM) as i64,
    );
    for xt in ticks(x0, x1) {
        let x = sx(xt);
        cv.line((x, t), (x, b), grey, 1);
        cv.line((x, b), (x, b + 5), black, 1);
        let s = label(xt);
        cv.text(x - 4 * s.len() as i64, b + 10, &s, black, false);
    }
    let yticks: Vec<f64> = if plot.log_y {
        (y0 as i64..=y1 as i64)
            .map(|e| 10f64.powi(e as i32))
            .collect()
    } else {
        ticks(y0, y1)
    };
    for yt in yticks {
        let y = sy(yt);
        cv.line((l, y), (r, y), grey, 1);
        cv.line((l - 5, y), (l, y), black, 1);
        let s = label(yt);
        cv.text(l - 10 - 8 * s.len() as i64, y - 4, &s, black, false);
    }
    cv.line((l, t), (r, t), black, 1);
    cv.line((l, b), (r, b), black, 1);
    cv.line((l, t), (l, b), black, 1);
    cv.line((r, t), (r, b), black, 1);
    cv.text(
        (W as i64 - 8 * plot.title.len() as i64) / 2,
        14,
        &plot.title,
        black,
        false,
    );
    cv.text(
        (W as i64 - 8 * plot.xlabel.len() as i64) / 2,
        H as i64 - 22,
        &plot.xlabel,
        black,
        false,
    );
    cv.text(
        12,
        (H as i64 + 8 * plot.ylabel.len() as i64) / 2,
        &plot.ylabel,
        black,
        true,
    );
    for (k, c) in plot.curves.iter().enumerate() {
        let col = COLORS[k % COLORS.len()];
        let mut prev: Option<(i64, i64)> = None;
        for (x, y) in c.x.iter().zip(&c.y) {
            if !(x.is_finite() && y.is_finite()) || (plot.log_y && *y <= 0.0) {
                prev = None;
                continue;
            }
            let p = (sx(*x).clamp(l, r), sy(*y).clamp(t, b));
            if c.markers {
                cv.line((p.0 - 3, p.1), (p.0 + 3, p.1), col, 2);
                cv.line((p.0, p.1 - 3), (p.0, p.1 + 3), col, 2);
            } else if let Some(q) = prev {
                cv.line(q, p, col, 2);
            }
            prev = Some(p);
        }
        let ly = t + 12 + 16 * k as i64;
        let lx = r - 48 - 8 * plot.curves.iter().map(|c| c.label.len()).max().unwrap_or(0) as i64;
        cv.line((lx, ly + 3), (lx + 25, ly + 3), col, 2);
        cv.text(lx + 32, ly, &c.label, black, false);
    }
    let file = std::fs::File::create(path)?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), W as u32, H as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(std::io::Error::other)?;
    w.write_image_data(&cv.px).map_err(std::io::Error::other)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_nice_and_cover_the_range() {
        let t = ticks(0.0, 1.0);
        let want = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0];
        assert_eq!(t.len(), want.len());
        assert!(
            t.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12),
            "{t:?}"
        );
        let t = ticks(-3.0, 17.0);
        assert!(t[0] >= -3.0 && *t.last().unwrap() <= 17.0 && t.len() >= 4);
    }

    #[test]
    fn writes_a_png() {
        let path = std::env::temp_dir().join(format!("alesph-plot-{}.png", std::process::id()));
        let plot = Plot {
            title: "test".into(),
            xlabel: "t".into(),
            ylabel: "y".into(),
            log_y: true,
            curves: vec![Curve {
                label: "a".into(),
                x: vec![0.0, 1.0, 2.0],
                y: vec![1.0, 0.1, 0.01],
                markers: false,
            }],
        };
        write_png(&path, &plot).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        let _ = std::fs::remove_file(&path);
    }
}
