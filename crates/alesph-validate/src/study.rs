//! What every study shares: its options, its error, where it writes ([`Dest`]: the
//! `validation.md` section, the tables and figures under `results/`, the run folders), reading
//! `series.csv` columns, and the labels of generated headers (CPU, threads).

use crate::map::{write_map, Map};
use crate::plot::{write_png, Plot};
use alesph::metrics::Metric;
use alesph::run::Summary;
use std::path::{Path, PathBuf};

/// What a study is asked to do (the `alesph validate` flags).
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Where `validation.md`, `results/` (and, quick, the runs) go; see [`Dest::new`].
    pub out: Option<PathBuf>,
    /// `--set` overrides put on top of the study's own.
    pub sets: Vec<String>,
    /// Reduced versions (a smoke check, not the study), never written into `docs/`.
    pub quick: bool,
    /// Read back runs already under `runs/` whose resolved case is the same.
    pub reuse: bool,
}

/// A study that could not be run or written.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The request is wrong: no study of that name (the message lists those there are), or an
    /// override a study cannot use.
    #[error("{0}")]
    Usage(String),
    /// A run failed, or an output could not be read or written (the message names it).
    #[error("{0}")]
    Failed(String),
}

/// Run length of the quick versions: coarse and short, a smoke check of every row.
pub const QUICK: [&str; 2] = ["dx=0.04", "t_end=0.2"];

/// Where a validation writes: `validation.md` and `results/` under `docs`, run folders under
/// `runs`.
pub struct Dest {
    /// The folder of `validation.md` and `results/`.
    pub docs: PathBuf,
    /// The folder of the run folders.
    pub runs: PathBuf,
}

impl Dest {
    /// Full runs write into `docs/` (the committed results) unless `--out` says otherwise;
    /// quick runs never do: they go to `--out`, default `runs/validate-quick/`, runs included.
    pub fn new(out: Option<&Path>, quick: bool) -> Self {
        let docs = match (out, quick) {
            (Some(d), _) => d.to_path_buf(),
            (None, true) => PathBuf::from("runs/validate-quick"),
            (None, false) => PathBuf::from("docs"),
        };
        let runs = if quick {
            docs.join("runs")
        } else {
            PathBuf::from("runs")
        };
        Self { docs, runs }
    }

    /// `validation.md`.
    pub fn md(&self) -> PathBuf {
        self.docs.join("validation.md")
    }
    /// `results/FILE`.
    pub fn results(&self, file: &str) -> PathBuf {
        self.docs.join("results").join(file)
    }
    /// Creates `results/`.
    pub fn mkdir_results(&self) -> Result<(), Error> {
        let d = self.docs.join("results");
        std::fs::create_dir_all(&d).map_err(|e| Error::Failed(format!("{}: {e}", d.display())))
    }

    /// Draws `plot` into `results/FILE`.
    pub fn plot(&self, file: &str, plot: &Plot) -> Result<(), Error> {
        self.mkdir_results()?;
        let png = self.results(file);
        write_png(&png, plot).map_err(|e| Error::Failed(format!("{}: {e}", png.display())))
    }

    /// Paints the particle map `map` into `results/FILE`.
    pub fn map(&self, file: &str, map: &Map) -> Result<(), Error> {
        self.mkdir_results()?;
        let png = self.results(file);
        write_map(&png, map).map_err(|e| Error::Failed(format!("{}: {e}", png.display())))
    }

    /// Rewrites the study's section of `validation.md` with `body`, writes its tables
    /// `(file, text)` under `results/`, and says so.
    pub fn publish(&self, section: &str, body: &str, tables: &[(&str, &str)]) -> Result<(), Error> {
        self.mkdir_results()?;
        let md = self.md();
        write_section(&md, section, body)
            .map_err(|e| Error::Failed(format!("{}: {e}", md.display())))?;
        for (file, text) in tables {
            write_file(&self.results(file), text)?;
        }
        let names: Vec<&str> = tables.iter().map(|(f, _)| *f).collect();
        println!(
            "wrote {} (section {section}) and {} under {}",
            md.display(),
            names.join(", "),
            self.docs.join("results").display()
        );
        Ok(())
    }
}

/// Writes `text` to `path`, naming the file in the error.
pub fn write_file(path: &Path, text: &str) -> Result<(), Error> {
    std::fs::write(path, text).map_err(|e| Error::Failed(format!("{}: {e}", path.display())))
}

/// Replaces (or appends) the text between `<!-- BEGIN name -->` and `<!-- END name -->`.
pub fn write_section(path: &Path, name: &str, body: &str) -> std::io::Result<()> {
    let begin = format!("<!-- BEGIN {name} -->");
    let end = format!("<!-- END {name} -->");
    let old = std::fs::read_to_string(path).unwrap_or_else(|_| "# Validation\n\n".to_string());
    let block = format!("{begin}\n{body}{end}\n");
    let new = match (old.find(&begin), old.find(&end)) {
        (Some(a), Some(b)) if b > a => format!(
            "{}{}{}",
            &old[..a],
            block,
            &old[b + end.len()..].trim_start_matches('\n')
        ),
        _ => format!("{}\n\n{block}", old.trim_end()),
    };
    std::fs::write(path, new)
}

/// Two columns of a `series.csv`.
pub fn read_columns(path: &Path, a: &str, b: &str) -> Result<(Vec<f64>, Vec<f64>), Error> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::Failed(format!("{}: {e}", path.display())))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|c| *c == name)
            .ok_or_else(|| Error::Failed(format!("{}: no column {name}", path.display())))
    };
    let (ia, ib) = (col(a)?, col(b)?);
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        x.push(f[ia].parse().unwrap_or(f64::NAN));
        y.push(f[ib].parse().unwrap_or(f64::NAN));
    }
    Ok((x, y))
}

/// A metric of the summary (NaN when the run computed a non-finite value; an error when the
/// summary lacks it, e.g. a `--reuse`d run of an older build).
pub fn m(s: &Summary, k: Metric) -> Result<f64, Error> {
    s.metric(&k).map_err(|e| Error::Failed(e.to_string()))
}

/// `--set K=V` flags for a command line.
pub fn set_flags(sets: &[String]) -> String {
    sets.iter()
        .map(|s| format!("--set {s}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// "1 thread" or "N threads".
pub fn threads_label(n: usize) -> String {
    if n == 1 {
        "1 thread".into()
    } else {
        format!("{n} threads")
    }
}

/// The CPU model (`/proc/cpuinfo`), for generated headers.
pub fn cpu_name() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}

/// The summary of an earlier run in `out` if it ran the same resolved case to its end
/// (`--reuse`).
pub fn reused(out: &Path, case: &alesph::config::Case) -> Option<Summary> {
    let text = std::fs::read_to_string(out.join("summary.json")).ok()?;
    let s: Summary = serde_json::from_str(&text).ok()?;
    (s.resolved_case == *case && s.t_end >= case.t_end * (1.0 - 1e-9)).then_some(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quick_runs_never_write_into_docs() {
        let d = Dest::new(None, true);
        assert!(!d.md().starts_with("docs") && !d.results("x.csv").starts_with("docs"));
        assert!(!d.runs.starts_with("docs"));
        let d = Dest::new(None, false);
        assert_eq!(d.md(), Path::new("docs/validation.md"));
        let d = Dest::new(Some(Path::new("/tmp/v")), true);
        assert_eq!(d.md(), Path::new("/tmp/v/validation.md"));
    }
}
