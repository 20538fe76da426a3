//! CSV time series (`series.csv`): one header line, one row per written step.

use std::io::Write;
use std::path::Path;

/// Appends rows of numbers under a fixed header.
pub struct SeriesWriter {
    out: std::io::BufWriter<std::fs::File>,
    columns: usize,
}

impl SeriesWriter {
    /// Creates the file and writes the header.
    pub fn create(path: &Path, columns: &[String]) -> std::io::Result<Self> {
        let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
        writeln!(out, "{}", columns.join(","))?;
        Ok(Self {
            out,
            columns: columns.len(),
        })
    }

    /// Writes one row (as many values as columns) and flushes it.
    pub fn row(&mut self, values: &[f64]) -> std::io::Result<()> {
        debug_assert_eq!(values.len(), self.columns);
        let line: Vec<String> = values.iter().map(|v| format!("{v:.10e}")).collect();
        writeln!(self.out, "{}", line.join(","))?;
        self.out.flush()
    }
}
