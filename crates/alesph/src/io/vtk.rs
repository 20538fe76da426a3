//! VTK XML unstructured-grid files (`.vtu`, one vertex cell per particle, base64 binary
//! data), the `.pvtu` file of a frame written in pieces (one per rank), and the `.pvd`
//! collection that ParaView opens as a time series.
//! Format: *VTK File Formats*, Kitware, "XML File Formats".

use crate::math::Vector;
use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes particles with named scalar and vector fields to a `.vtu` file.
pub fn write_vtu<const D: usize>(
    path: &Path,
    pos: &[Vector<D>],
    scalars: &[(&str, &[f64])],
    vectors: &[(&str, &[Vector<D>])],
) -> std::io::Result<()> {
    let n = pos.len();
    let mut s = String::with_capacity(64 * n + 1024);
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<UnstructuredGrid>\n");
    let _ = writeln!(s, "<Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">");
    s.push_str("<PointData>\n");
    for (name, v) in scalars {
        data_array(
            &mut s,
            name,
            "Float64",
            1,
            v.iter().flat_map(|x| x.to_le_bytes()),
        );
    }
    for (name, v) in vectors {
        data_array(
            &mut s,
            name,
            "Float64",
            3,
            v.iter().flat_map(pad3).flat_map(f64::to_le_bytes),
        );
    }
    s.push_str("</PointData>\n<Points>\n");
    data_array(
        &mut s,
        "Points",
        "Float64",
        3,
        pos.iter().flat_map(pad3).flat_map(f64::to_le_bytes),
    );
    s.push_str("</Points>\n<Cells>\n");
    data_array(
        &mut s,
        "connectivity",
        "Int64",
        1,
        (0..n as i64).flat_map(i64::to_le_bytes),
    );
    data_array(
        &mut s,
        "offsets",
        "Int64",
        1,
        (1..=n as i64).flat_map(i64::to_le_bytes),
    );
    // VTK_VERTEX = 1
    data_array(&mut s, "types", "UInt8", 1, std::iter::repeat_n(1u8, n));
    s.push_str("</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    f.write_all(s.as_bytes())?;
    f.flush()
}

/// Writes the `.pvtu` file of a frame written in pieces, one `.vtu` per rank (`pieces`, paths
/// relative to the `.pvtu`'s folder), each with the point fields `scalars` and `vectors` (their
/// names) as [`write_vtu`] writes them. ParaView opens it as one dataset.
pub fn write_pvtu(
    path: &Path,
    pieces: &[String],
    scalars: &[&str],
    vectors: &[&str],
) -> std::io::Result<()> {
    let mut s = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"PUnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<PUnstructuredGrid GhostLevel=\"0\">\n<PPointData>\n");
    let array = |s: &mut String, name: &str, ty: &str, comps: usize| {
        let _ = writeln!(
            s,
            "<PDataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\"/>"
        );
    };
    for name in scalars {
        array(&mut s, name, "Float64", 1);
    }
    for name in vectors {
        array(&mut s, name, "Float64", 3);
    }
    s.push_str("</PPointData>\n<PPoints>\n");
    array(&mut s, "Points", "Float64", 3);
    // The cells are the pieces' own (one vertex per point); the format declares none here.
    s.push_str("</PPoints>\n");
    for piece in pieces {
        let _ = writeln!(s, "<Piece Source=\"{piece}\"/>");
    }
    s.push_str("</PUnstructuredGrid>\n</VTKFile>\n");
    std::fs::write(path, s)
}

fn pad3<const D: usize>(v: &Vector<D>) -> [f64; 3] {
    let mut p = [0.0; 3];
    p[..D].copy_from_slice(&v.0);
    p
}

fn data_array(s: &mut String, name: &str, ty: &str, comps: usize, bytes: impl Iterator<Item = u8>) {
    let data: Vec<u8> = bytes.collect();
    let _ = write!(
        s,
        "<DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"binary\">"
    );
    let mut block = (data.len() as u64).to_le_bytes().to_vec();
    block.extend_from_slice(&data);
    base64(&block, s);
    s.push_str("</DataArray>\n");
}

/// Standard base64 (RFC 4648) with padding.
fn base64(data: &[u8], out: &mut String) {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    for c in data.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let v = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        out.push(T[(v >> 18) as usize & 63] as char);
        out.push(T[(v >> 12) as usize & 63] as char);
        out.push(if c.len() > 1 {
            T[(v >> 6) as usize & 63] as char
        } else {
            '='
        });
        out.push(if c.len() > 2 {
            T[v as usize & 63] as char
        } else {
            '='
        });
    }
}

/// The part of a frame's dataset in the collection: 1 for the wall elements (a file named
/// `walls_…`), 0 for the particles. Read from the name, so that the list of files a
/// checkpoint keeps restores the parts as they were.
pub fn part_of(file: &str) -> usize {
    let name = file.rsplit('/').next().unwrap_or(file);
    usize::from(name.starts_with("walls_"))
}

/// A ParaView `.pvd` collection, rewritten after every added frame so that it is valid
/// even if the run stops. A frame may have two datasets at its time: the particles (part 0)
/// and the wall elements (part 1), which ParaView shows as two blocks.
pub struct PvdWriter {
    path: PathBuf,
    frames: Vec<(f64, String)>,
}

impl PvdWriter {
    /// A collection at `path`; frame file names are stored relative to its folder.
    pub fn new(path: PathBuf) -> Self {
        Self {
            path,
            frames: Vec::new(),
        }
    }

    /// A collection continuing `frames` (time, file) of an earlier run.
    pub fn resume(path: PathBuf, frames: Vec<(f64, String)>) -> Self {
        Self { path, frames }
    }

    /// The frames so far (time, file).
    pub fn frames(&self) -> &[(f64, String)] {
        &self.frames
    }

    /// Frames so far: the datasets of part 0 (the particles), which number the files.
    pub fn count(&self) -> usize {
        self.frames.iter().filter(|(_, f)| part_of(f) == 0).count()
    }

    /// Adds a frame at time `t` and rewrites the collection.
    pub fn add(&mut self, t: f64, file: &str) -> std::io::Result<()> {
        self.add_parts(t, &[file])
    }

    /// Books the datasets of one frame at time `t` without writing the collection: what the
    /// ranks that do not write it do, so that every rank numbers the frames alike.
    pub fn record(&mut self, t: f64, files: &[&str]) {
        self.frames.extend(files.iter().map(|f| (t, f.to_string())));
    }

    /// Adds the datasets of one frame at time `t` (the particles, then the walls) and
    /// rewrites the collection.
    pub fn add_parts(&mut self, t: f64, files: &[&str]) -> std::io::Result<()> {
        self.record(t, files);
        let mut s = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n");
        for (t, f) in &self.frames {
            let part = part_of(f);
            let _ = writeln!(
                s,
                "<DataSet timestep=\"{t:.9e}\" part=\"{part}\" file=\"{f}\"/>"
            );
        }
        s.push_str("</Collection>\n</VTKFile>\n");
        std::fs::write(&self.path, s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn walls_are_part_one_of_their_frame() {
        let dir = std::env::temp_dir().join(format!("alesph-pvd-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut w = PvdWriter::new(dir.join("p.pvd"));
        w.add_parts(0.0, &["frames/frame_00000.vtu", "frames/walls_00000.vtu"])
            .unwrap();
        w.add(1.0, "frames/frame_00001.vtu").unwrap();
        assert_eq!(w.count(), 2);
        let text = std::fs::read_to_string(dir.join("p.pvd")).unwrap();
        assert!(
            text.contains("part=\"1\" file=\"frames/walls_00000.vtu\""),
            "{text}"
        );
        assert!(
            text.contains("part=\"0\" file=\"frames/frame_00001.vtu\""),
            "{text}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A `.pvtu` declares the arrays its pieces hold, as `write_vtu` writes them (three
    /// components for a vector, Float64), and names every piece; a `.pvtu` counts as part 0
    /// and a booked frame as written.
    #[test]
    fn a_pvtu_names_its_pieces_and_their_arrays() {
        let dir = std::env::temp_dir().join(format!("alesph-pvtu-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let pieces = ["f_r0.vtu".to_string(), "f_r1.vtu".to_string()];
        write_pvtu(&dir.join("f.pvtu"), &pieces, &["pressure"], &["velocity"]).unwrap();
        let text = std::fs::read_to_string(dir.join("f.pvtu")).unwrap();
        for want in [
            "type=\"PUnstructuredGrid\"",
            "<PDataArray type=\"Float64\" Name=\"pressure\" NumberOfComponents=\"1\"/>",
            "<PDataArray type=\"Float64\" Name=\"velocity\" NumberOfComponents=\"3\"/>",
            "<PDataArray type=\"Float64\" Name=\"Points\" NumberOfComponents=\"3\"/>",
            "<Piece Source=\"f_r0.vtu\"/>\n<Piece Source=\"f_r1.vtu\"/>",
        ] {
            assert!(text.contains(want), "{want} in {text}");
        }
        assert_eq!(part_of("frames/frame_00003.pvtu"), 0);
        let mut w = PvdWriter::new(dir.join("p.pvd"));
        w.record(0.0, &["frames/frame_00000.pvtu", "frames/walls_00000.vtu"]);
        assert_eq!(w.count(), 1);
        assert!(!dir.join("p.pvd").exists(), "a booked frame writes nothing");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn base64_matches_rfc4648_vectors() {
        for (input, want) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foobar", "Zm9vYmFy"),
        ] {
            let mut s = String::new();
            base64(input.as_bytes(), &mut s);
            assert_eq!(s, want);
        }
    }
}
