//! Checkpoint files: the whole state a run needs to continue bit for bit.
//!
//! Layout (all integers and floats little-endian, floats as their IEEE bits):
//!
//! ```text
//! 0   magic        8 bytes  "ALESPHCK"
//! 8   version      u32      FORMAT_VERSION
//! 12  dimension    u32      2 or 3
//! 16  fingerprint  u64      Case::fingerprint of the resolved case
//! 24  length       u64      length of the whole file, trailer included
//! 32  sections     u32      how many sections follow
//! 36  section*     tag (4 bytes), payload length u64, payload
//! end trailer      u32      CRC-32 (IEEE) of every byte before it
//! ```
//!
//! Each piece of state is one section written by a [`Checkpointable`] implementation (or by
//! [`crate::solver::Simulation`] for its own scalars and the neighbour-list state). A reader
//! refuses sections it does not know rather than skipping them: state it cannot restore would
//! make the continued run silently differ from the uninterrupted one. Adding a section (walls:
//! `WALL`) or a field therefore goes with a bump of [`FORMAT_VERSION`], and the readers keep
//! reading the older versions: a section added later is listed in [`ADDED_IN`] (an older
//! file has none, and its state keeps its initial value), and a section reader asks
//! [`SectionReader::version`] whether a field added later is there.
//!
//! Versions: 1, the first; 2 adds the next particle id at the end of `PART` and the section
//! `POP ` (population changes: mass in and out, the before-step actions' state); 3 replaces an
//! inlet's reservoirs in `POP ` by its faces' lags and exterior densities (the piston face);
//! 4 adds the section `RNKS`, the ranks that wrote the checkpoint; 5 the momentum in and out
//! to the ledger in `POP `; 6 the ledger's counts of particles put back through a wall and of shifts undone there;
//! 7 the ledger's count and volume of the density floor at a free surface.
//!
//! A run on several ranks writes one file per rank: rank 0 the checkpoint itself (every
//! section, its own particles in `PART`, and `RNKS` with the rank count), rank `k` the piece
//! [`piece_path`] (`PART` of its particles alone). A run on any rank count reads the
//! checkpoint and its pieces and merges the particles in id order
//! ([`crate::solver::Simulation::load_checkpoint`]).

use crate::math::Vector;
use std::io::Write;
use std::path::{Path, PathBuf};

/// First bytes of every checkpoint.
pub const MAGIC: [u8; 8] = *b"ALESPHCK";
/// Layout version this build writes.
pub const FORMAT_VERSION: u32 = 7;
/// Oldest layout version this build reads.
pub const OLDEST_READABLE: u32 = 1;
/// Sections added after version 1, with the version that added them: [`Checkpoint::expect`]
/// does not ask an older file for them.
pub const ADDED_IN: [([u8; 4], u32); 2] = [(*b"POP ", 2), (*b"RNKS", 4)];
const HEADER: usize = 36;

/// A checkpoint could not be written or used.
#[derive(Debug, thiserror::Error)]
#[error("checkpoint {path}: {problem}")]
pub struct Error {
    /// The file.
    pub path: String,
    /// What is wrong with it.
    pub problem: Problem,
}

/// What is wrong with a checkpoint.
#[derive(Debug, thiserror::Error)]
pub enum Problem {
    /// Reading or writing failed.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// The magic is missing.
    #[error("not an alesph checkpoint (the file does not start with \"ALESPHCK\")")]
    NotCheckpoint,
    /// Shorter than its header says (or than a header).
    #[error("truncated: {have} bytes, the header says {want}")]
    Truncated {
        /// Bytes in the file.
        have: u64,
        /// Bytes it should have.
        want: u64,
    },
    /// Longer than its header says.
    #[error("{have} bytes, the header says {want}: trailing data")]
    TooLong {
        /// Bytes in the file.
        have: u64,
        /// Bytes it should have.
        want: u64,
    },
    /// The checksum does not match: the file is corrupt.
    #[error(
        "corrupt: CRC-32 {computed:08x} of the contents does not match the stored {stored:08x}"
    )]
    Checksum {
        /// Stored in the trailer.
        stored: u32,
        /// Of the bytes read.
        computed: u32,
    },
    /// Another layout version.
    #[error(
        "format version {found}; this build reads versions {OLDEST_READABLE} to {FORMAT_VERSION}"
    )]
    Version {
        /// Version in the file.
        found: u32,
    },
    /// Another dimension.
    #[error("written by a {found}D run, this case is {want}D")]
    Dimension {
        /// In the file.
        found: u32,
        /// Of the case.
        want: u32,
    },
    /// Another case.
    #[error(
        "written for another case (fingerprint {found:016x}, this case has {want:016x}): \
         every case key except t_end and [checkpoint] must match the run that wrote it, and \
         every file the case reads (STL walls, motion tables) must be unchanged"
    )]
    Case {
        /// In the file.
        found: u64,
        /// Of the case.
        want: u64,
    },
    /// A section is missing, unknown or inconsistent.
    #[error("section {section}: {what}")]
    Malformed {
        /// Section tag.
        section: String,
        /// What is wrong.
        what: String,
    },
}

fn tag_name(tag: [u8; 4]) -> String {
    String::from_utf8_lossy(&tag).trim_end().to_string()
}

/// State that goes into one checkpoint section.
///
/// Implement it for every store whose contents change from step to step (walls: the wall
/// elements and their motion state) and add the tag to
/// [`crate::solver::Simulation::CHECKPOINT_SECTIONS`] with calls in its `save_checkpoint` /
/// `load_checkpoint`.
pub trait Checkpointable {
    /// Four-byte section tag.
    const TAG: [u8; 4];
    /// Writes the state.
    fn save(&self, s: &mut SectionWriter);
    /// Replaces the state with the section's; errors say what is inconsistent.
    fn load(&mut self, s: &mut SectionReader) -> Result<(), String>;
}

/// An element type of the length-prefixed arrays of a section, so that a store can write and
/// read all its arrays through one generic call ([`SectionWriter::column`],
/// [`SectionReader::column`]).
pub trait Column: Sized {
    /// Bytes per element (bounds the length prefix before anything is allocated).
    const BYTES: usize;
    /// Writes one element.
    fn put(&self, s: &mut SectionWriter);
    /// Reads one element.
    fn get(r: &mut SectionReader) -> Result<Self, String>;
}

impl Column for f64 {
    const BYTES: usize = 8;
    fn put(&self, s: &mut SectionWriter) {
        s.f64(*self);
    }
    fn get(r: &mut SectionReader) -> Result<Self, String> {
        r.f64()
    }
}

impl Column for u32 {
    const BYTES: usize = 4;
    fn put(&self, s: &mut SectionWriter) {
        s.u32(*self);
    }
    fn get(r: &mut SectionReader) -> Result<Self, String> {
        r.u32()
    }
}

impl<const D: usize> Column for Vector<D> {
    const BYTES: usize = 8 * D;
    fn put(&self, s: &mut SectionWriter) {
        for c in self.0 {
            s.f64(c);
        }
    }
    fn get(r: &mut SectionReader) -> Result<Self, String> {
        let mut x = Vector::<D>::ZERO;
        for c in x.0.iter_mut() {
            *c = r.f64()?;
        }
        Ok(x)
    }
}

/// The payload of one section being written.
#[derive(Default)]
pub struct SectionWriter {
    buf: Vec<u8>,
}

impl SectionWriter {
    /// One `u32`.
    pub fn u32(&mut self, x: u32) {
        self.buf.extend_from_slice(&x.to_le_bytes());
    }
    /// One `u64`.
    pub fn u64(&mut self, x: u64) {
        self.buf.extend_from_slice(&x.to_le_bytes());
    }
    /// One `f64` (its bits).
    pub fn f64(&mut self, x: f64) {
        self.u64(x.to_bits());
    }
    /// A length-prefixed array of `f64`.
    pub fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        self.buf.reserve(8 * v.len());
        for x in v {
            self.f64(*x);
        }
    }
    /// A length-prefixed array of `u32`.
    pub fn u32s(&mut self, v: &[u32]) {
        self.u64(v.len() as u64);
        self.buf.reserve(4 * v.len());
        for x in v {
            self.u32(*x);
        }
    }
    /// A length-prefixed array of vectors.
    pub fn vectors<const D: usize>(&mut self, v: &[Vector<D>]) {
        self.u64(v.len() as u64);
        self.buf.reserve(8 * D * v.len());
        for x in v {
            for c in x.0 {
                self.f64(c);
            }
        }
    }
    /// A length-prefixed array of any [`Column`] type (the same bytes as [`Self::f64s`],
    /// [`Self::u32s`] and [`Self::vectors`] for theirs).
    pub fn column<T: Column>(&mut self, v: &[T]) {
        self.u64(v.len() as u64);
        self.buf.reserve(T::BYTES * v.len());
        for x in v {
            x.put(self);
        }
    }
    /// A length-prefixed UTF-8 string.
    pub fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.buf.extend_from_slice(s.as_bytes());
    }
}

/// Reads one section's payload; every read checks the bytes left, so no length in a file
/// can make it allocate more than the file holds.
pub struct SectionReader<'a> {
    data: &'a [u8],
    pos: usize,
    version: u32,
}

impl<'a> SectionReader<'a> {
    /// The format version of the file being read: a field added in a later version than the
    /// file's is not there to read.
    pub fn version(&self) -> u32 {
        self.version
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        if self.data.len() - self.pos < n {
            return Err(format!(
                "ends after {} bytes, {} more needed",
                self.data.len(),
                n - (self.data.len() - self.pos)
            ));
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    /// One `u32`.
    pub fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }
    /// One `u64`.
    pub fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    /// One `f64`.
    pub fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_bits(self.u64()?))
    }
    /// A length prefix for elements of `size` bytes, checked against the bytes left.
    fn len(&mut self, size: usize) -> Result<usize, String> {
        let n = self.u64()?;
        let left = (self.data.len() - self.pos) as u64;
        if n.checked_mul(size as u64).is_none_or(|b| b > left) {
            return Err(format!(
                "an array of {n} elements does not fit in the {left} bytes left"
            ));
        }
        Ok(n as usize)
    }
    /// A length-prefixed array of `f64`.
    pub fn f64s(&mut self) -> Result<Vec<f64>, String> {
        let n = self.len(8)?;
        (0..n).map(|_| self.f64()).collect()
    }
    /// A length-prefixed array of `u32`.
    pub fn u32s(&mut self) -> Result<Vec<u32>, String> {
        let n = self.len(4)?;
        (0..n).map(|_| self.u32()).collect()
    }
    /// A length-prefixed array of vectors.
    pub fn vectors<const D: usize>(&mut self) -> Result<Vec<Vector<D>>, String> {
        let n = self.len(8 * D)?;
        let mut v = Vec::with_capacity(n);
        for _ in 0..n {
            let mut x = Vector::<D>::ZERO;
            for c in x.0.iter_mut() {
                *c = self.f64()?;
            }
            v.push(x);
        }
        Ok(v)
    }
    /// A length-prefixed array of any [`Column`] type.
    pub fn column<T: Column>(&mut self) -> Result<Vec<T>, String> {
        let n = self.len(T::BYTES)?;
        (0..n).map(|_| T::get(self)).collect()
    }
    /// A length-prefixed UTF-8 string.
    pub fn str(&mut self) -> Result<String, String> {
        let n = self.len(1)?;
        String::from_utf8(self.take(n)?.to_vec()).map_err(|_| "a string is not UTF-8".into())
    }
    /// Errors when bytes are left over (a section longer than its reader expects).
    pub fn finish(&self) -> Result<(), String> {
        let left = self.data.len() - self.pos;
        if left == 0 {
            Ok(())
        } else {
            Err(format!("{left} bytes left over"))
        }
    }
}

/// A checkpoint being assembled in memory.
pub struct Writer {
    dimension: u32,
    fingerprint: u64,
    sections: Vec<([u8; 4], Vec<u8>)>,
}

impl Writer {
    /// An empty checkpoint of a `dimension`-D run of the case with `fingerprint`.
    pub fn new(dimension: usize, fingerprint: u64) -> Self {
        Self {
            dimension: dimension as u32,
            fingerprint,
            sections: Vec::new(),
        }
    }

    /// Adds a section filled by `f`.
    pub fn section(&mut self, tag: [u8; 4], f: impl FnOnce(&mut SectionWriter)) {
        let mut s = SectionWriter::default();
        f(&mut s);
        self.sections.push((tag, s.buf));
    }

    /// Adds the section of a [`Checkpointable`].
    pub fn add<T: Checkpointable>(&mut self, x: &T) {
        self.section(T::TAG, |s| x.save(s));
    }

    fn header(&self) -> Vec<u8> {
        let body: usize = self.sections.iter().map(|(_, b)| 12 + b.len()).sum();
        let total = HEADER + body + 4;
        let mut h = Vec::with_capacity(HEADER);
        h.extend_from_slice(&MAGIC);
        h.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        h.extend_from_slice(&self.dimension.to_le_bytes());
        h.extend_from_slice(&self.fingerprint.to_le_bytes());
        h.extend_from_slice(&(total as u64).to_le_bytes());
        h.extend_from_slice(&(self.sections.len() as u32).to_le_bytes());
        h
    }

    /// Streams the file to `out` (the sections are not copied again); returns its size.
    fn write_to(&self, out: &mut impl Write) -> std::io::Result<u64> {
        let mut crc = crc32fast::Hasher::new();
        let mut n = 0u64;
        let mut put = |out: &mut dyn Write, b: &[u8]| -> std::io::Result<()> {
            crc.update(b);
            n += b.len() as u64;
            out.write_all(b)
        };
        put(out, &self.header())?;
        for (tag, b) in &self.sections {
            put(out, tag)?;
            put(out, &(b.len() as u64).to_le_bytes())?;
            put(out, b)?;
        }
        out.write_all(&crc.finalize().to_le_bytes())?;
        Ok(n + 4)
    }

    /// The file contents.
    pub fn bytes(&self) -> Vec<u8> {
        let mut out = Vec::new();
        self.write_to(&mut out)
            .expect("writing to memory cannot fail");
        out
    }

    /// Writes the checkpoint to `path` atomically (see [`write_atomic`]); returns its size.
    pub fn write(&self, path: &Path) -> Result<u64, Error> {
        write_atomic(path, |f| self.write_to(f)).map_err(|e| Error {
            path: path.display().to_string(),
            problem: Problem::Io(e),
        })
    }
}

/// Writes a file through `fill` so that a crash leaves either the old file or the new one:
/// a temporary file in the same folder, fsync, rename over `path`, fsync of the folder (so the
/// rename itself is durable). The temporary file is removed when anything fails.
pub fn write_atomic<T>(
    path: &Path,
    fill: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<T>,
) -> std::io::Result<T> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::other("the path names no file"))?;
    let tmp = dir.join(format!(".{}.tmp", name.to_string_lossy()));
    let result: std::io::Result<T> = (|| {
        let mut f = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(&tmp)?);
        let x = fill(&mut f)?;
        let f = f.into_inner().map_err(|e| e.into_error())?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)?;
        Ok(x)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    let x = result?;
    #[cfg(unix)]
    std::fs::File::open(&dir)?.sync_all()?;
    Ok(x)
}

/// A checkpoint read back and checked (magic, version, length, checksum).
pub struct Checkpoint {
    /// The file.
    pub path: String,
    /// Layout version it was written with.
    pub version: u32,
    /// Dimension of the run that wrote it.
    pub dimension: u32,
    /// Fingerprint of its case.
    pub fingerprint: u64,
    bytes: Vec<u8>,
    /// Tag and byte range of each section in `bytes`.
    sections: Vec<([u8; 4], std::ops::Range<usize>)>,
}

impl Checkpoint {
    /// Reads and checks `path`.
    pub fn read(path: &Path) -> Result<Self, Error> {
        let bytes = std::fs::read(path).map_err(|e| Error {
            path: path.display().to_string(),
            problem: Problem::Io(e),
        })?;
        Self::from_bytes(bytes, &path.display().to_string())
    }

    /// Checks and splits checkpoint bytes; `path` names them in errors.
    pub fn parse(bytes: &[u8], path: &str) -> Result<Self, Error> {
        Self::from_bytes(bytes.to_vec(), path)
    }

    fn from_bytes(bytes: Vec<u8>, path: &str) -> Result<Self, Error> {
        let fail = |problem| Error {
            path: path.to_string(),
            problem,
        };
        let have = bytes.len() as u64;
        if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
            // A non-empty prefix of the magic is a checkpoint cut short.
            if !bytes.is_empty() && MAGIC.starts_with(&bytes) {
                return Err(fail(Problem::Truncated {
                    have,
                    want: HEADER as u64 + 4,
                }));
            }
            return Err(fail(Problem::NotCheckpoint));
        }
        if bytes.len() < HEADER + 4 {
            return Err(fail(Problem::Truncated {
                have,
                want: HEADER as u64 + 4,
            }));
        }
        let u32_at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().expect("4 bytes"));
        let u64_at = |o: usize| u64::from_le_bytes(bytes[o..o + 8].try_into().expect("8 bytes"));
        let version = u32_at(8);
        if !(OLDEST_READABLE..=FORMAT_VERSION).contains(&version) {
            return Err(fail(Problem::Version { found: version }));
        }
        let want = u64_at(24);
        if have < want {
            return Err(fail(Problem::Truncated { have, want }));
        }
        if have > want {
            return Err(fail(Problem::TooLong { have, want }));
        }
        let body = &bytes[..bytes.len() - 4];
        let stored = u32_at(bytes.len() - 4);
        let computed = crc32fast::hash(body);
        if stored != computed {
            return Err(fail(Problem::Checksum { stored, computed }));
        }
        let dimension = u32_at(12);
        let fingerprint = u64_at(16);
        let count = u32_at(32);
        let mut sections = Vec::new();
        let mut o = HEADER;
        for k in 0..count {
            let malformed = |what: String| {
                fail(Problem::Malformed {
                    section: format!("#{k}"),
                    what,
                })
            };
            if body.len() - o < 12 {
                return Err(malformed("its header runs past the end".into()));
            }
            let tag: [u8; 4] = body[o..o + 4].try_into().expect("4 bytes");
            let len = u64_at(o + 4);
            o += 12;
            if len > (body.len() - o) as u64 {
                return Err(malformed(format!(
                    "{} declares {len} bytes, {} are left",
                    tag_name(tag),
                    body.len() - o
                )));
            }
            let len = len as usize;
            if sections.iter().any(|(t, _)| *t == tag) {
                return Err(malformed(format!("{} appears twice", tag_name(tag))));
            }
            sections.push((tag, o..o + len));
            o += len;
        }
        if o != body.len() {
            return Err(fail(Problem::Malformed {
                section: "(after the last)".into(),
                what: format!("{} bytes after the sections", body.len() - o),
            }));
        }
        Ok(Self {
            path: path.to_string(),
            version,
            dimension,
            fingerprint,
            bytes,
            sections,
        })
    }

    fn fail(&self, problem: Problem) -> Error {
        Error {
            path: self.path.clone(),
            problem,
        }
    }

    /// Refuses a checkpoint of another dimension or case, with sections outside `known`, or
    /// without one of `known` that its version has (see [`ADDED_IN`]).
    pub fn expect(
        &self,
        dimension: usize,
        fingerprint: u64,
        known: &[[u8; 4]],
    ) -> Result<(), Error> {
        if self.dimension as usize != dimension {
            return Err(self.fail(Problem::Dimension {
                found: self.dimension,
                want: dimension as u32,
            }));
        }
        if self.fingerprint != fingerprint {
            return Err(self.fail(Problem::Case {
                found: self.fingerprint,
                want: fingerprint,
            }));
        }
        for (tag, _) in &self.sections {
            if !known.contains(tag) {
                return Err(self.fail(Problem::Malformed {
                    section: tag_name(*tag),
                    what: "unknown to this build, which cannot restore it".into(),
                }));
            }
        }
        for tag in known {
            let added = ADDED_IN
                .iter()
                .find(|(t, _)| t == tag)
                .map_or(1, |&(_, v)| v);
            if added <= self.version && !self.sections.iter().any(|(t, _)| t == tag) {
                return Err(self.fail(Problem::Malformed {
                    section: tag_name(*tag),
                    what: "missing".into(),
                }));
            }
        }
        Ok(())
    }

    /// Reads section `tag` with `f`, which must consume it exactly.
    pub fn read_section<T>(
        &self,
        tag: [u8; 4],
        f: impl FnOnce(&mut SectionReader) -> Result<T, String>,
    ) -> Result<T, Error> {
        let malformed = |what: String| {
            self.fail(Problem::Malformed {
                section: tag_name(tag),
                what,
            })
        };
        let data = self
            .section_bytes(tag)
            .ok_or_else(|| malformed("missing".into()))?;
        let mut r = SectionReader {
            data,
            pos: 0,
            version: self.version,
        };
        let x = f(&mut r).map_err(malformed)?;
        r.finish().map_err(malformed)?;
        Ok(x)
    }

    /// The error of a section whose content, read whole, is inconsistent (`what`).
    pub fn malformed(&self, tag: [u8; 4], what: String) -> Error {
        self.fail(Problem::Malformed {
            section: tag_name(tag),
            what,
        })
    }

    /// True when the file has section `tag`.
    pub fn has_section(&self, tag: [u8; 4]) -> bool {
        self.sections.iter().any(|(t, _)| *t == tag)
    }

    /// The raw payload of section `tag`, if present.
    pub fn section_bytes(&self, tag: [u8; 4]) -> Option<&[u8]> {
        self.sections
            .iter()
            .find(|(t, _)| *t == tag)
            .map(|(_, r)| &self.bytes[r.clone()])
    }

    /// Loads a [`Checkpointable`] from its section.
    pub fn load<T: Checkpointable>(&self, x: &mut T) -> Result<(), Error> {
        self.read_section(T::TAG, |r| x.load(r))
    }
}

/// Name of the checkpoint taken after `step` steps, in `dir`.
pub fn path_for(dir: &Path, step: usize) -> PathBuf {
    dir.join(format!("checkpoint-{step:09}"))
}

/// The piece of rank `rank` of the checkpoint at `head` (a run on several ranks: the file
/// holds the rank's particles, `PART`, alone).
pub fn piece_path(head: &Path, rank: usize) -> PathBuf {
    let mut name = head.as_os_str().to_owned();
    name.push(format!(".rank{rank}"));
    PathBuf::from(name)
}

/// Removes the oldest checkpoints in `dir` (by step in the name) beyond the newest `keep`,
/// with their pieces ([`piece_path`]).
pub fn prune(dir: &Path, keep: usize) -> std::io::Result<()> {
    // (step, is a piece, path)
    let mut found: Vec<(u64, bool, PathBuf)> = Vec::new();
    for e in std::fs::read_dir(dir)? {
        let p = e?.path();
        let Some(rest) = p
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.strip_prefix("checkpoint-"))
        else {
            continue;
        };
        let (step, piece) = match rest.split_once(".rank") {
            Some((s, k)) if k.parse::<u64>().is_ok() => (s, true),
            Some(_) => continue,
            None => (rest, false),
        };
        if let Ok(s) = step.parse::<u64>() {
            found.push((s, piece, p));
        }
    }
    let mut heads: Vec<u64> = found.iter().filter(|f| !f.1).map(|f| f.0).collect();
    heads.sort_unstable();
    let drop = &heads[..heads.len().saturating_sub(keep)];
    for (s, _, p) in &found {
        if drop.binary_search(s).is_ok() {
            std::fs::remove_file(p)?;
        }
    }
    Ok(())
}
