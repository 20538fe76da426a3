//! Checkpoint and restart: a run interrupted and continued from its checkpoint ends in the
//! same state, bit for bit, as the uninterrupted run, and continues its outputs; corrupt or
//! mismatched checkpoints are refused with the file and the problem named.
//!
//! [`assert_restart_is_exact`] is the reusable part: give it a case file and overrides (the
//! moving-square wall case joins with one call when walls land).

mod support;

use alesph::checkpoint::{Checkpoint, Problem};
use alesph::config::Case;
use alesph::run::{run, snapshot_path, Error, RunOptions, Summary};
use alesph::solver::Simulation;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use support::{load_case, repo, scratch};

fn opts(out: &Path) -> RunOptions {
    RunOptions::new(out.to_path_buf())
}

/// Columns that hold wall-clock times and so differ between any two runs.
const WALL_COLUMNS: [&str; 1] = ["shifting_step_seconds"];

/// series.csv without its wall-clock columns.
fn series_without_wall(path: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| !WALL_COLUMNS.contains(&header[i]))
        .collect();
    std::iter::once(header.iter().map(|s| s.to_string()).collect::<Vec<_>>())
        .map(|h| keep.iter().map(|&i| h[i].clone()).collect())
        .chain(lines.map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            keep.iter().map(|&i| f[i].to_string()).collect()
        }))
        .collect()
}

/// The final checkpoints of two runs hold the same particles (every array, storage order),
/// the same Verlet binning, time, step and Newton count.
fn assert_same_state(a: &Path, b: &Path) {
    let (ca, cb) = (Checkpoint::read(a).unwrap(), Checkpoint::read(b).unwrap());
    for tag in [*b"PART", *b"VRLT", *b"POP "] {
        assert!(
            ca.section_bytes(tag) == cb.section_bytes(tag),
            "section {} differs between {} and {}",
            String::from_utf8_lossy(&tag),
            a.display(),
            b.display()
        );
    }
    // SIM holds t, step, Newton iterations (compared) and shifting wall seconds (not).
    let sim = |c: &Checkpoint| c.section_bytes(*b"SIM ").unwrap()[..24].to_vec();
    assert_eq!(sim(&ca), sim(&cb), "t, step or Newton iterations differ");
}

fn assert_same_summary(a: &Summary, b: &Summary) {
    assert_eq!(a.steps, b.steps);
    assert_eq!(a.t_end.to_bits(), b.t_end.to_bits());
    assert_eq!(a.pair_interactions, b.pair_interactions);
    for (k, v) in &a.metrics {
        if k == "shifting_seconds" {
            continue;
        }
        assert_eq!(
            v.to_bits(),
            b.metrics[k].to_bits(),
            "metric {k}: {v} vs {}",
            b.metrics[k]
        );
    }
}

/// Runs the case straight, and again interrupted (as by SIGINT) after `stop_at` steps and
/// restarted from the checkpoint it wrote; also restarts from a periodic checkpoint of the
/// straight run in a copy of its output folder (whose series.csv runs past the checkpoint).
/// Every continuation must end in the straight run's state, bit for bit, with the same
/// series.csv and frames.
pub fn assert_restart_is_exact(name: &str, case_file: &str, sets: &[&str], stop_at: usize) {
    let case = load_case(case_file, sets);
    // Runs name the case by its full path: files it refers to are relative to it.
    let full = repo().join(case_file).display().to_string();
    let case_file = full.as_str();
    assert!(
        case.checkpoint.enabled(),
        "give the case checkpoint.interval"
    );
    let root = scratch(&format!("restart-{name}"));
    // Straight.
    let straight = root.join("straight");
    let s0 = run(&case, case_file, &opts(&straight), &mut |_| {}).unwrap();
    assert!(s0.steps > stop_at + 5, "only {} steps", s0.steps);
    assert!(
        s0.checkpoints_written >= 3,
        "{} checkpoints",
        s0.checkpoints_written
    );
    let end0 = PathBuf::from(s0.last_checkpoint.clone().unwrap());

    // Interrupted at `stop_at`, then restarted in the same folder.
    let inter = root.join("interrupted");
    let flag = Arc::new(AtomicBool::new(false));
    let mut o = opts(&inter);
    o.stop = Some(flag.clone());
    let e = run(&case, case_file, &o, &mut |p| {
        if p.step == stop_at {
            flag.store(true, Ordering::SeqCst);
        }
    })
    .unwrap_err();
    let Error::Interrupted {
        step, checkpoint, ..
    } = e
    else {
        panic!("expected an interruption, got {e}");
    };
    assert_eq!(step, stop_at);
    let mut o = opts(&inter);
    o.restart = Some(PathBuf::from(&checkpoint));
    let s1 = run(&case, case_file, &o, &mut |_| {}).unwrap();
    assert_same_state(&end0, Path::new(s1.last_checkpoint.as_ref().unwrap()));
    assert_same_summary(&s0, &s1);
    assert_eq!(
        series_without_wall(&straight.join("series.csv")),
        series_without_wall(&inter.join("series.csv"))
    );
    assert_eq!(
        std::fs::read_to_string(straight.join("particles.pvd")).unwrap(),
        std::fs::read_to_string(inter.join("particles.pvd")).unwrap()
    );
    assert_same_snapshots(&case, &straight, &inter);

    // From the straight run's oldest kept periodic checkpoint, in a copy of its outputs.
    let copy = root.join("copy");
    copy_dir(&straight, &copy);
    let mut kept: Vec<PathBuf> = std::fs::read_dir(copy.join("checkpoints"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    kept.sort();
    let mut o = opts(&copy);
    o.restart = Some(kept[0].clone());
    let s2 = run(&case, case_file, &o, &mut |_| {}).unwrap();
    assert_same_state(&end0, Path::new(s2.last_checkpoint.as_ref().unwrap()));
    assert_same_summary(&s0, &s2);
    assert_eq!(
        series_without_wall(&straight.join("series.csv")),
        series_without_wall(&copy.join("series.csv"))
    );
    assert_same_snapshots(&case, &straight, &copy);
}

/// Both runs wrote every snapshot of the case, with the same bytes.
fn assert_same_snapshots(case: &Case, a: &Path, b: &Path) {
    for k in 0..case.snapshots.len() {
        let (fa, fb) = (snapshot_path(a, k), snapshot_path(b, k));
        let read = |f: &Path| {
            std::fs::read(f).unwrap_or_else(|e| panic!("snapshot {k}: {}: {e}", f.display()))
        };
        assert!(read(&fa) == read(&fb), "snapshot {k} differs");
    }
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        let dest = to.join(p.file_name().unwrap());
        if p.is_dir() {
            copy_dir(&p, &dest);
        } else {
            std::fs::copy(&p, &dest).unwrap();
        }
    }
}

/// A shifted Taylor–Green vortex at Δ/L = 0.05 over about 40 steps: the Verlet list is rebuilt
/// (and the particles reordered) every few steps, frames clip the step, series rows are every
/// third step, so every piece of restart state is exercised.
const SHIFTED_TGV: [&str; 7] = [
    "dx=0.05",
    "t_end=0.07",
    "shifting.method=lniips",
    "output_interval=0.02",
    "series_every=3",
    "checkpoint.interval=0.015",
    "checkpoint.keep=10",
];

#[test]
fn shifted_taylor_green_restarts_bit_for_bit() {
    assert_restart_is_exact("tgv", "cases/tgv2d.toml", &SHIFTED_TGV, 17);
}

/// A checkpoint of the shifted TGV run, written by an interruption after 5 steps.
fn small_checkpoint(root: &Path) -> (Case, PathBuf) {
    let case = load_case("cases/tgv2d.toml", &SHIFTED_TGV);
    let flag = Arc::new(AtomicBool::new(false));
    let mut o = opts(root);
    o.stop = Some(flag.clone());
    o.frames = false;
    let e = run(&case, "cases/tgv2d.toml", &o, &mut |p| {
        if p.step == 5 {
            flag.store(true, Ordering::SeqCst);
        }
    })
    .unwrap_err();
    let Error::Interrupted { checkpoint, .. } = e else {
        panic!("{e}");
    };
    (case, PathBuf::from(checkpoint))
}

fn restart_error(case: &Case, out: &Path, ck: &Path) -> String {
    let mut o = opts(out);
    o.restart = Some(ck.to_path_buf());
    o.frames = false;
    match run(case, "cases/tgv2d.toml", &o, &mut |_| {}) {
        Ok(_) => panic!("restart from {} should fail", ck.display()),
        Err(e) => e.to_string(),
    }
}

#[test]
fn corrupt_or_mismatched_checkpoints_are_refused() {
    let root = scratch("restart-corrupt");
    let (case, ck) = small_checkpoint(&root);
    let good = std::fs::read(&ck).unwrap();
    let bad = root.join("bad");
    let name = bad.display().to_string();
    // One byte flipped in the particle data.
    let mut b = good.clone();
    let k = b.len() / 2;
    b[k] ^= 0x10;
    std::fs::write(&bad, &b).unwrap();
    let e = restart_error(&case, &root, &bad);
    assert!(
        e.contains(&name) && e.contains("corrupt") && e.contains("CRC-32"),
        "{e}"
    );
    // Truncated.
    std::fs::write(&bad, &good[..good.len() - 100]).unwrap();
    let e = restart_error(&case, &root, &bad);
    assert!(e.contains(&name) && e.contains("truncated"), "{e}");
    // Not a checkpoint at all.
    std::fs::write(&bad, b"case = \"taylor_green\"\n").unwrap();
    let e = restart_error(&case, &root, &bad);
    assert!(
        e.contains(&name) && e.contains("not an alesph checkpoint"),
        "{e}"
    );
    // A format version newer than this build's.
    let newer = alesph::checkpoint::FORMAT_VERSION + 1;
    let mut b = good.clone();
    b[8..12].copy_from_slice(&newer.to_le_bytes());
    std::fs::write(&bad, &b).unwrap();
    let e = restart_error(&case, &root, &bad);
    assert!(
        e.contains(&name) && e.contains(&format!("format version {newer}")),
        "{e}"
    );
    // Another case (a physics key changed); t_end and the schedule may change.
    let other = load_case(
        "cases/tgv2d.toml",
        &[&SHIFTED_TGV[..], &["cfl=0.1"]].concat(),
    );
    let e = restart_error(&other, &root, &ck);
    assert!(
        e.contains(&ck.display().to_string()) && e.contains("another case"),
        "{e}"
    );
    let longer = load_case(
        "cases/tgv2d.toml",
        &[
            &SHIFTED_TGV[..],
            &["t_end=0.03", "checkpoint.interval=0.01"],
        ]
        .concat(),
    );
    assert_eq!(longer.fingerprint(), case.fingerprint());
    // Another dimension.
    let abc = load_case(
        "cases/beltrami3d.toml",
        &["dx=0.25", "t_end=0.01", "checkpoint.interval=0.01"],
    );
    let mut o = opts(&root.join("abc"));
    o.restart = Some(ck.clone());
    let e = run(&abc, "cases/beltrami3d.toml", &o, &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("2D run") && e.contains("3D"), "{e}");
    // A series.csv that is not the run's.
    std::fs::write(root.join("series.csv"), "t\n").unwrap();
    let e = restart_error(&case, &root, &ck);
    assert!(e.contains("series.csv"), "{e}");
}

/// The case text names its STL walls and motion tables, not what they hold: the checkpoint's
/// fingerprint covers their bytes, so a restart after the motion table changed is refused and
/// one with the same table goes on. (A case that reads no file keeps the fingerprint of its
/// text, so checkpoints of those cases written before the files counted still restart.)
#[test]
fn a_restart_after_its_motion_table_changed_is_refused() {
    let root = scratch("restart-motion-table");
    let cases = root.join("cases");
    let tables = root.join("data/spheric_test06");
    std::fs::create_dir_all(&cases).unwrap();
    std::fs::create_dir_all(&tables).unwrap();
    let case_file = cases.join("moving_square.toml");
    std::fs::copy(repo().join("cases/moving_square.toml"), &case_file).unwrap();
    for f in ["Motion_Body.dat", "Force_Re100.dat"] {
        std::fs::copy(repo().join("data/spheric_test06").join(f), tables.join(f)).unwrap();
    }
    let table = tables.join("Motion_Body.dat");
    let file = case_file.display().to_string();
    let sets: Vec<String> = ["dx=0.1", "t_end=0.03", "checkpoint.interval=0.01"]
        .map(String::from)
        .to_vec();
    let case = Case::load(&case_file, &sets).unwrap();
    assert_eq!(
        case.input_files(&file),
        vec![cases.join("../data/spheric_test06/Motion_Body.dat")]
    );
    let with_table = case.fingerprint_with_files(&file).unwrap();
    assert_ne!(with_table, case.fingerprint());
    let tgv = load_case("cases/tgv2d.toml", &SHIFTED_TGV);
    assert!(tgv.input_files("cases/tgv2d.toml").is_empty());
    assert_eq!(
        tgv.fingerprint_with_files("cases/tgv2d.toml").unwrap(),
        tgv.fingerprint()
    );

    let out = root.join("run");
    let mut o = opts(&out);
    o.frames = false;
    let s = run(&case, &file, &o, &mut |_| {}).unwrap();
    let ck = PathBuf::from(s.last_checkpoint.unwrap());
    let restart = || {
        let mut o = opts(&out);
        o.frames = false;
        o.restart = Some(ck.clone());
        run(&case, &file, &o, &mut |_| {})
    };
    // The same table: the run continues (here, already at its end).
    restart().unwrap();
    // One value of the table changed: refused, naming the checkpoint and the files.
    let text = std::fs::read_to_string(&table).unwrap();
    let line = text
        .lines()
        .find(|l| {
            l.split_whitespace()
                .next()
                .is_some_and(|w| w.parse::<f64>().is_ok())
        })
        .unwrap();
    let edited = line.replacen(line.split_whitespace().last().unwrap(), "0.5", 1);
    std::fs::write(&table, text.replacen(line, &edited, 1)).unwrap();
    let e = restart().unwrap_err().to_string();
    assert!(
        e.contains(&ck.display().to_string())
            && e.contains("another case")
            && e.contains("motion tables"),
        "{e}"
    );
    // A table that cannot be read is named.
    std::fs::remove_file(&table).unwrap();
    let e = restart().unwrap_err().to_string();
    assert!(e.contains("Motion_Body.dat"), "{e}");
}

/// Past the checksum: a reader fed a valid-checksum file with wrong lengths or counts
/// still errors (no panic, no huge allocation), naming the section.
#[test]
fn inconsistent_sections_are_refused() {
    let root = scratch("restart-sections");
    let (case, _) = small_checkpoint(&root);
    let mut w = alesph::checkpoint::Writer::new(2, case.fingerprint());
    w.section(*b"SIM ", |s| {
        s.f64(0.0);
        s.u64(0);
        s.u64(0);
        s.f64(0.0);
    });
    w.section(*b"PART", |s| s.u64(u64::MAX));
    w.section(*b"VRLT", |s| s.f64(0.1));
    w.section(*b"RUN ", |_| {});
    let c = Checkpoint::parse(&w.bytes(), "crafted").unwrap();
    let mut sim: Simulation<2> = alesph::run::build::<2>(&case, "cases/tgv2d.toml").unwrap();
    let e = sim.load_checkpoint(&c).unwrap_err();
    assert!(matches!(e.problem, Problem::Malformed { .. }), "{e}");
    assert!(
        e.to_string().contains("crafted") && e.to_string().contains("PART"),
        "{e}"
    );
}

/// `checkpoint.wall_interval` alone schedules checkpoints (here after every step), and only
/// the newest `checkpoint.keep` stay on disk.
#[test]
fn wall_clock_schedule_and_keep() {
    let root = scratch("restart-wall");
    let case = load_case(
        "cases/tgv2d.toml",
        &[
            "dx=0.05",
            "t_end=0.02",
            "checkpoint.wall_interval=1e-9",
            "checkpoint.keep=2",
        ],
    );
    let mut o = opts(&root);
    o.frames = false;
    let s = run(&case, "cases/tgv2d.toml", &o, &mut |_| {}).unwrap();
    // One per step but the last, plus the final one.
    assert_eq!(s.checkpoints_written, s.steps);
    let mut left: Vec<String> = std::fs::read_dir(root.join("checkpoints"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    let want: Vec<String> = [s.steps - 1, s.steps]
        .iter()
        .map(|k| format!("checkpoint-{k:09}"))
        .collect();
    assert_eq!(left, want);
}

/// The moving square at Δ/L = 0.1 with shifting: wall motion (a function of time, re-evaluated
/// on load), the initial relaxation, the ACS wall terms and the drag history (section `OBS `)
/// all take part. The window of `cd_rms_error` starts at tU/L = 0.05 here so that the history
/// restored from the checkpoint enters the summary that must match.
#[test]
fn moving_square_restarts_bit_for_bit() {
    assert_restart_is_exact(
        "moving-square",
        "cases/moving_square.toml",
        &[
            "dx=0.1",
            "t_end=0.12",
            "output_interval=0.04",
            "series_every=3",
            "checkpoint.interval=0.03",
            "checkpoint.keep=10",
            "drag.rms_from=0.05",
        ],
        12,
    );
}

/// An open channel losing particles through its open face and an outlet box: the removals,
/// the ids and the mass account continue exactly across a restart.
#[test]
fn outflow_restarts_bit_for_bit() {
    assert_restart_is_exact(
        "outflow",
        "crates/alesph/tests/data/outflow2d.toml",
        &["scheme.riemann=low_dissipation"],
        60,
    );
}

/// A jet fed by an inlet and leaving through the box's open faces: the emitters' lags (the
/// piston faces' positions), the removals and the ids continue exactly across a restart.
#[test]
fn jet_with_inlet_and_outflow_restarts_bit_for_bit() {
    assert_restart_is_exact(
        "jet",
        "cases/jet2d.toml",
        &[
            "t_end=0.0012",
            "checkpoint.interval=0.0003",
            "output_interval=0.0004",
            // One at the start, one before the interruption, one after it.
            "snapshots=[0.0, 0.0005, 0.0011]",
        ],
        400,
    );
}

/// The same jet with the faces' density from their partial Riemann problem: the densities
/// read at the end of each step are saved with the lags.
#[test]
fn jet_with_riemann_inlet_density_restarts_bit_for_bit() {
    assert_restart_is_exact(
        "jet-riemann",
        "cases/jet2d.toml",
        &[
            "t_end=0.0012",
            "checkpoint.interval=0.0003",
            "output_interval=0.0004",
            r#"inlets=[{ name = "nozzle", centre = [0.0, 0.12], direction = [0.0, -1.0], width = 0.04, speed = 100.0, ramp = 0.0002, density = "riemann" }]"#,
        ],
        400,
    );
}

/// The jet's half domain with a symmetry plane (and L-NIIPS with the free-surface treatment):
/// the ghosts are rebuilt from the owned particles' binning positions, not saved, and the run
/// continues exactly.
#[test]
fn symmetric_jet_restarts_bit_for_bit() {
    assert_restart_is_exact(
        "jet-symmetry",
        "cases/jet2d.toml",
        &[
            "t_end=0.0012",
            "checkpoint.interval=0.0003",
            "output_interval=0.0004",
            "symmetry=[{ point = [0.0, 0.0], normal = [1.0, 0.0] }]",
            "shifting.method=\"lniips\"",
            "shifting.free_surface=\"on\"",
        ],
        400,
    );
}
