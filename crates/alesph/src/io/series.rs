//! CSV time series (`series.csv`): one header line, one row per written step.

use std::io::Write;
use std::path::Path;

/// Appends rows of numbers under a fixed header.
pub struct SeriesWriter {
    out: std::io::BufWriter<std::fs::File>,
    columns: usize,
    bytes: u64,
}

impl SeriesWriter {
    /// Creates the file and writes the header.
    pub fn create(path: &Path, columns: &[String]) -> std::io::Result<Self> {
        let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
        let header = format!("{}\n", columns.join(","));
        out.write_all(header.as_bytes())?;
        out.flush()?;
        Ok(Self {
            out,
            columns: columns.len(),
            bytes: header.len() as u64,
        })
    }

    /// Reopens a series a restarted run continues: keeps its first `bytes` bytes (what the run
    /// had written when its checkpoint was taken), drops rows written after that, and appends.
    /// Fails when the file is shorter or its header is not `columns`.
    pub fn resume(path: &Path, columns: &[String], bytes: u64) -> std::io::Result<Self> {
        let bad = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidData, m);
        let mut f = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .map_err(|e| {
                std::io::Error::new(
                    e.kind(),
                    format!("{e}: a restart continues the series of the run that wrote the checkpoint, in its output folder"),
                )
            })?;
        let len = f.metadata()?.len();
        if len < bytes {
            return Err(bad(format!(
                "{len} bytes, the checkpoint was taken after {bytes}: not the series of the run that wrote it"
            )));
        }
        let header = format!("{}\n", columns.join(","));
        if bytes < header.len() as u64 {
            return Err(bad(format!(
                "the checkpoint was taken after {bytes} bytes, fewer than the header's {}",
                header.len()
            )));
        }
        let mut head = vec![0u8; header.len().min(len as usize)];
        std::io::Read::read_exact(&mut f, &mut head)?;
        if head != header.as_bytes() {
            return Err(bad(format!(
                "its header is not the columns of this case ({})",
                header.trim_end()
            )));
        }
        f.set_len(bytes)?;
        std::io::Seek::seek(&mut f, std::io::SeekFrom::Start(bytes))?;
        Ok(Self {
            out: std::io::BufWriter::new(f),
            columns: columns.len(),
            bytes,
        })
    }

    /// Bytes in the file so far.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    /// Writes one row (as many values as columns) and flushes it.
    pub fn row(&mut self, values: &[f64]) -> std::io::Result<()> {
        debug_assert_eq!(values.len(), self.columns);
        let line: Vec<String> = values.iter().map(|v| format!("{v:.10e}")).collect();
        let line = format!("{}\n", line.join(","));
        self.out.write_all(line.as_bytes())?;
        self.bytes += line.len() as u64;
        self.out.flush()
    }
}
