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
