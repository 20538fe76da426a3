//! Regression against stored references: the quick form of the cheaper validation studies
//! (`alesph validate STUDY --quick`) is rerun and every figure of its result tables
//! (`results/*.csv`, wall-clock columns left out) is compared with `tests/reference/STUDY.toml`.
//! A change that moves a figure fails here until the stored file is regenerated, which shows
//! the move in the diff. See `tests/reference/README.md` for the format, the tolerance and how
//! to regenerate (`ALESPH_BLESS=1`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Studies rerun by default, the cheapest (about 85 s together on 2 cores). `moving-square`
/// and `pelton` (about 50 s each) are stored too and checked with `ALESPH_REFERENCE_ALL=1`.
const STUDIES: [&str; 7] = [
    "core",
    "tgv",
    "tgv-convergence",
    "tgv-volume",
    "cube",
    "still-water",
    "jet2d",
];
const SLOW: [&str; 2] = ["moving-square", "pelton"];

/// Relative tolerance written into new files (each file's `rel_tol` is what is checked): runs are bit-identical on any thread count and machine with the same
/// build, so only the last printed digit may differ (the tables print 4–9 significant digits).
const REL_TOL: f64 = 1e-9;

/// Columns holding wall-clock times or ratios of them, which differ between any two runs.
fn is_timing(column: &str) -> bool {
    ["seconds", "wall", "cpu_ratio", "own_ratio"]
        .iter()
        .any(|w| column.contains(w))
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Splits a CSV line, keeping commas inside double quotes.
fn fields(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut quoted) = (Vec::new(), String::new(), false);
    for c in line.chars() {
        match c {
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut cur)),
            c => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// Every numeric, non-timing cell of the study's tables, keyed `FILE:ROW:COLUMN` (rows from 1).
fn figures(results: &Path) -> BTreeMap<String, f64> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(results)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "csv"))
        .collect();
    files.sort();
    let mut out = BTreeMap::new();
    for f in files {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        let text = std::fs::read_to_string(&f).unwrap();
        let mut lines = text.lines();
        let head = fields(lines.next().unwrap_or(""));
        for (r, line) in lines.enumerate() {
            for (col, cell) in head.iter().zip(fields(line)) {
                if is_timing(col) {
                    continue;
                }
                if let Ok(v) = cell.trim().parse::<f64>() {
                    out.insert(format!("{name}:{}:{col}", r + 1), v);
                }
            }
        }
    }
    out
}

fn command(study: &str) -> String {
    format!("alesph validate {study} --quick")
}

fn render(study: &str, figs: &BTreeMap<String, f64>) -> String {
    let mut o = format!(
        "# Figures of `{}` (results/*.csv, wall-clock columns left out), keyed FILE:ROW:COLUMN.\n\
         # Regenerate: ALESPH_BLESS=1 cargo test --release -p alesph-cli --test reference\n\
         # (see README.md). Tolerance: relative, the same for every figure (README.md says why).\n\
         command = \"{}\"\n\
         rel_tol = {REL_TOL:e}\n\n[figures]\n",
        command(study),
        command(study)
    );
    for (k, v) in figs {
        o.push_str(&format!("\"{k}\" = {}\n", fmt(*v)));
    }
    o
}

/// Round-trip exact, and NaN as TOML spells it.
fn fmt(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else {
        format!("{v:e}")
    }
}

/// The relative tolerance and the `[figures]` table of a stored file.
fn stored(text: &str) -> (f64, BTreeMap<String, f64>) {
    let mut out = BTreeMap::new();
    let mut inside = false;
    let mut tol = REL_TOL;
    for l in text.lines() {
        let l = l.trim();
        if let Some(v) = l.strip_prefix("rel_tol = ") {
            tol = v.parse().expect("rel_tol = NUMBER");
        }
        if l.starts_with('[') {
            inside = l == "[figures]";
            continue;
        }
        if !inside || l.is_empty() || l.starts_with('#') {
            continue;
        }
        let (k, v) = l.split_once(" = ").expect("KEY = VALUE");
        let v = if v == "nan" {
            f64::NAN
        } else {
            v.parse().unwrap()
        };
        out.insert(k.trim_matches('"').to_string(), v);
    }
    (tol, out)
}

fn check(study: &str, bless: bool) -> Vec<String> {
    let out = std::env::temp_dir().join(format!("alesph-reference-{study}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let st = Command::new(env!("CARGO_BIN_EXE_alesph"))
        .current_dir(repo())
        .args(["validate", study, "--quick", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}: {}",
        command(study),
        String::from_utf8_lossy(&st.stderr)
    );
    let figs = figures(&out.join("results"));
    assert!(!figs.is_empty(), "{study}: no figures in {}", out.display());
    let _ = std::fs::remove_dir_all(&out);
    let path = repo().join("tests/reference").join(format!("{study}.toml"));
    if bless {
        std::fs::write(&path, render(study, &figs)).unwrap();
        eprintln!("wrote {}", path.display());
        return Vec::new();
    }
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; make it with ALESPH_BLESS=1 (tests/reference/README.md)",
            path.display()
        )
    });
    let (tol, want) = stored(&text);
    let mut bad = Vec::new();
    for (k, w) in &want {
        match figs.get(k) {
            None => bad.push(format!("{study}: {k}: stored {w:e}, no longer written")),
            Some(g) if w.is_nan() && g.is_nan() => {}
            Some(g) => {
                let close = (g - w).abs() <= tol * w.abs().max(g.abs());
                if !close {
                    bad.push(format!("{study}: {k}: {g:e}, stored {w:e}"));
                }
            }
        }
    }
    for k in figs.keys().filter(|k| !want.contains_key(*k)) {
        bad.push(format!("{study}: {k}: new figure, not stored"));
    }
    bad
}

#[test]
fn quick_studies_match_their_stored_references() {
    let bless = std::env::var_os("ALESPH_BLESS").is_some();
    let all = std::env::var_os("ALESPH_REFERENCE_ALL").is_some();
    let mut bad = Vec::new();
    for study in STUDIES.iter().chain(if all { &SLOW[..] } else { &[] }) {
        let t0 = std::time::Instant::now();
        bad.extend(check(study, bless));
        eprintln!("{study}: {:.1} s", t0.elapsed().as_secs_f64());
    }
    assert!(
        bad.is_empty(),
        "{} figures moved (if intended, regenerate with ALESPH_BLESS=1 and commit the diff of \
         tests/reference/):\n{}",
        bad.len(),
        bad.join("\n")
    );
}
