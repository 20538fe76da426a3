//! `mpirun -np 2 alesph run` (cargo feature `mpi`; `.ci/run` runs it): the walled cube of
//! paper §5 on two MPI processes writes the files of a run on one (`series.csv` with the same
//! L∞(∇C) history to the printed digits, the summary's metrics to 1e-10, one frame of every
//! particle); the moving square, the coarse jet (inlet, outlets, free surface, probes) and
//! the Pelton bucket (STL walls, a symmetry plane) march on two as on one; a checkpoint of
//! two processes (a file each) continues on one; `bench` reports each rank's
//! compute, communication and waiting; other commands are refused with a clear error.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("alesph-mpi-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// `alesph ARGS` on `ranks` MPI processes (one: started without mpirun, as a user would).
fn alesph(ranks: usize, args: &[&str]) -> Output {
    let bin = env!("CARGO_BIN_EXE_alesph");
    let mut c = if ranks == 1 {
        Command::new(bin)
    } else {
        let mut c = Command::new("mpirun");
        c.args([
            "--allow-run-as-root",
            "--oversubscribe",
            "-np",
            &ranks.to_string(),
            bin,
        ]);
        c
    };
    c.current_dir(repo())
        .args(args)
        .output()
        .expect("mpirun on the PATH")
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn the_walled_cube_on_two_ranks_writes_the_one_rank_files() {
    let cube = [
        "run",
        "cases/cube3d.toml",
        "--set",
        "dx=0.1",
        "--set",
        "shifting.max_newton=8",
        "--out",
    ];
    let (one, two) = (scratch("one"), scratch("two"));
    for (ranks, out) in [(1, &one), (2, &two)] {
        let mut args = cube.to_vec();
        args.push(out.to_str().unwrap());
        let o = alesph(ranks, &args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let stdout = String::from_utf8_lossy(&o.stdout);
        // Rank 0 reports for all: one report.
        assert_eq!(stdout.matches("particles,").count(), 1, "{stdout}");
    }
    let series = |d: &Path| std::fs::read_to_string(d.join("series.csv")).unwrap();
    assert_eq!(series(&one), series(&two), "L∞(∇C) history");
    let (s1, s2) = (
        json(&one.join("summary.json")),
        json(&two.join("summary.json")),
    );
    assert_eq!(s1["ranks"], 1);
    assert_eq!(s2["ranks"], 2);
    assert_eq!(s1["particles"], 1000);
    assert_eq!(s2["particles"], 1000);
    for m in [
        "linf_gradc_initial",
        "linf_gradc",
        "linf_gradc_worst_check",
        "newton_iterations",
    ] {
        let (a, b) = (
            s1["metrics"][m].as_f64().unwrap(),
            s2["metrics"][m].as_f64().unwrap(),
        );
        assert!((a - b).abs() <= 1e-10 * a.abs(), "{m}: {a} vs {b}");
    }
    // One process writes the frame whole, two processes a piece each, joined by the .pvtu.
    let points = |f: &Path| -> usize {
        let text = std::fs::read_to_string(f).unwrap();
        let n = text.split("NumberOfPoints=\"").nth(1).unwrap();
        n.split('"').next().unwrap().parse().unwrap()
    };
    assert_eq!(points(&one.join("frames/frame_00000.vtu")), 1000);
    let pvtu = std::fs::read_to_string(two.join("frames/frame_00000.pvtu")).unwrap();
    let pieces: Vec<&str> = pvtu
        .split("Source=\"")
        .skip(1)
        .map(|s| s.split('"').next().unwrap())
        .collect();
    assert_eq!(pieces, ["frame_00000_r0.vtu", "frame_00000_r1.vtu"]);
    let held: usize = pieces
        .iter()
        .map(|p| points(&two.join("frames").join(p)))
        .sum();
    assert_eq!(held, 1000, "the pieces hold every particle once");
    assert!(std::fs::read_to_string(two.join("particles.pvd"))
        .unwrap()
        .contains("file=\"frames/frame_00000.pvtu\""));
}

/// `series.csv` as columns by name (the wall-clock seconds left out).
fn columns(dir: &Path) -> Vec<(String, Vec<f64>)> {
    let text = std::fs::read_to_string(dir.join("series.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    head.iter()
        .enumerate()
        .filter(|(_, c)| !c.contains("seconds"))
        .map(|(k, c)| (c.to_string(), rows.iter().map(|r| r[k]).collect()))
        .collect()
}

/// `alesph run CASE --set SETS…` on one process and on two MPI processes: the columns
/// `names` of `series.csv` agree to 1e-9 of each column's largest value (the sums over
/// neighbours run in another order on the ranks; `tests/distributed.rs` checks every
/// column), over more than 50 rows. Returns both output folders.
fn marches_alike(name: &str, case: &str, sets: &[&str], names: &[&str]) -> (PathBuf, PathBuf) {
    let (one, two) = (
        scratch(&format!("{name}-one")),
        scratch(&format!("{name}-two")),
    );
    for (ranks, out) in [(1, &one), (2, &two)] {
        let mut args = vec!["run", case];
        for s in sets {
            args.extend(["--set", s]);
        }
        args.extend(["--out", out.to_str().unwrap()]);
        let o = alesph(ranks, &args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let (c1, c2) = (columns(&one), columns(&two));
    assert_eq!(c1.len(), c2.len());
    assert!(c1[0].1.len() > 50, "{} rows", c1[0].1.len());
    for name in names {
        let a = &c1.iter().find(|c| c.0 == *name).unwrap().1;
        let b = &c2.iter().find(|c| c.0 == *name).unwrap().1;
        let scale = a.iter().fold(1e-300, |m: f64, x| m.max(x.abs()));
        let d = a
            .iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(
            d <= 1e-9 * scale,
            "{case}: {name} differs by {d:e} (scale {scale:e})"
        );
    }
    assert_eq!(json(&two.join("summary.json"))["ranks"], 2);
    (one, two)
}

/// The moving square (walls in motion, L-NIIPS + ACS) marches 50 steps on two MPI processes
/// as on one: the time, the step, the mass, the energy, the drag and the shifting's history.
#[test]
fn the_moving_square_marches_on_two_ranks_as_on_one() {
    marches_alike(
        "square",
        "cases/moving_square.toml",
        &["dx=0.2", "t_end=0.4", "series_every=1"],
        &[
            "t",
            "dt",
            "mass",
            "kinetic_energy",
            "force_x_square",
            "cd",
            "linf_gradc_after",
            "flagged",
            "newton_iterations",
        ],
    );
}

/// The coarse 2D jet with L-NIIPS, the ACS and the free-surface treatment runs on two MPI
/// processes as on one: an inlet whose new particles each rank keeps in its part, an outlet
/// box and the open faces, the mass ledger over the ranks, and the probes sampled on the
/// gathered state (`probes.csv` to 1e-9 of the largest reading).
#[test]
fn the_jet_with_its_inlet_outlets_and_probes_runs_on_two_ranks_as_on_one() {
    let (one, two) = marches_alike(
        "jet",
        "cases/jet2d.toml",
        &[
            "dx=0.005",
            "t_end=0.0004",
            "series_every=1",
            "probes.every=5",
            "probes.points=[{ name = \"nozzle\", at = [0.0, 0.09] }]",
            "shifting.method=lniips",
            "outlets=[{ name = \"under\", lo = [-0.03, 0.0], hi = [0.03, 0.07] }]",
        ],
        &[
            "t",
            "dt",
            "mass",
            "kinetic_energy",
            "mass_in",
            "mass_out",
            "particle_count",
            "linf_gradc_after",
            "flagged",
        ],
    );
    let probes = |d: &Path| -> Vec<f64> {
        std::fs::read_to_string(d.join("probes.csv"))
            .unwrap()
            .lines()
            .skip(1)
            .flat_map(|l| {
                l.split(',')
                    .map(|v| v.parse::<f64>().unwrap())
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    let (a, b) = (probes(&one), probes(&two));
    assert_eq!(a.len(), b.len());
    let scale = a
        .iter()
        .filter(|x| x.is_finite())
        .fold(1e-300, |m: f64, x| m.max(x.abs()));
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.is_nan(), y.is_nan());
        if x.is_finite() {
            assert!((x - y).abs() <= 1e-9 * scale, "probes: {x} vs {y}");
        }
    }
    let s = json(&two.join("summary.json"));
    assert!(s["metrics"]["mass_out"].as_f64().unwrap() > 0.0, "{s}");
}

/// The Pelton bucket (STL walls, the half domain's symmetry plane, the half round nozzle)
/// runs on two MPI processes as on one, its water started next to the bucket.
#[test]
fn the_pelton_bucket_runs_on_two_ranks_as_on_one() {
    marches_alike(
        "pelton",
        "cases/pelton.toml",
        &[
            "t_end=0.0015",
            "series_every=1",
            "inlets=[{ name = \"nozzle\", centre = [0.0, 0.01, 0.035], direction = [0.0, 0.0, -1.0], width = 0.03, speed = 19.61, ramp = 0.00075 }]",
            "initial.fill={ lo = [-0.015, -0.005, 0.02], hi = [0.015, 0.025, 0.035] }",
        ],
        &[
            "t",
            "dt",
            "mass",
            "kinetic_energy",
            "mass_in",
            "particle_count",
            "force_z_bucket",
        ],
    );
}

/// Two MPI processes write a checkpoint as a file each (`checkpoint-N` and
/// `checkpoint-N.rank1`, into the shared output folder), and one process continues it as the
/// uninterrupted run ends (`series.csv`'s last row to 1e-9 of each column's largest value).
#[test]
fn a_checkpoint_of_two_processes_continues_on_one() {
    let (two, one) = (scratch("ck-two"), scratch("ck-one"));
    let sets = [
        "--set",
        "dx=0.05",
        "--set",
        "t_end=0.1",
        "--set",
        "series_every=1",
        "--set",
        "checkpoint.interval=0.05",
    ];
    let mut args = vec!["run", "cases/tgv2d.toml"];
    args.extend(sets);
    args.extend(["--out", two.to_str().unwrap()]);
    let o = alesph(2, &args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dir = two.join("checkpoints");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    let head = names.iter().find(|n| !n.contains(".rank")).unwrap().clone();
    assert!(names.contains(&format!("{head}.rank1")), "{names:?}");
    // The restart continues in a copy of the folder (the series is cut back to the
    // checkpoint's rows there).
    std::fs::create_dir_all(one.join("checkpoints")).unwrap();
    for n in &names {
        std::fs::copy(dir.join(n), one.join("checkpoints").join(n)).unwrap();
    }
    std::fs::copy(two.join("series.csv"), one.join("series.csv")).unwrap();
    let ck = one.join("checkpoints").join(&head);
    let mut args = vec!["run", "cases/tgv2d.toml"];
    args.extend(sets);
    args.extend([
        "--out",
        one.to_str().unwrap(),
        "--restart",
        ck.to_str().unwrap(),
    ]);
    let o = alesph(1, &args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (a, b) = (columns(&two), columns(&one));
    assert_eq!(a.len(), b.len());
    let last = |name: &str| *a.iter().find(|c| c.0 == name).unwrap().1.last().unwrap();
    // The TGV's momentum is rounding noise: on the scale of √(2 M E), the fluid moving as one.
    let momentum = (2.0 * last("mass") * last("kinetic_energy")).sqrt();
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert_eq!(x.len(), y.len(), "{name}: rows");
        let mut scale = x.iter().fold(1e-300, |m: f64, v| m.max(v.abs()));
        if name.starts_with("momentum_") {
            scale = scale.max(momentum);
        }
        if name.ends_with("_pct") {
            scale = scale.max(100.0);
        }
        let d = (x[x.len() - 1] - y[y.len() - 1]).abs();
        assert!(
            d <= 1e-9 * scale,
            "{name}: differs by {d:e} (scale {scale:e})"
        );
    }
}

/// `mpirun -np 2 alesph bench` prints one report (rank 0's) with both ranks' compute,
/// communication and waiting, which add up to each rank's wall time.
#[test]
fn bench_on_two_ranks_reports_each_rank() {
    let o = alesph(
        2,
        &[
            "bench",
            "cases/tgv2d.toml",
            "--set",
            "dx=0.05",
            "--steps",
            "5",
            "--json",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON report");
    assert_eq!(r["ranks"], 2);
    assert_eq!(r["particles"], 400);
    let ranks = r["rank_seconds"].as_array().unwrap();
    assert_eq!(ranks.len(), 2);
    for (k, x) in ranks.iter().enumerate() {
        assert_eq!(x["rank"], k);
        let f = |key: &str| x[key].as_f64().unwrap();
        assert!(f("compute") > 0.0 && f("communication") >= 0.0 && f("wait") >= 0.0);
        let sum = f("compute") + f("communication") + f("wait");
        assert!((sum - f("wall")).abs() <= 1e-9 * f("wall"), "{x}");
        assert!(x["bytes_sent"].as_u64().unwrap() > 0, "halo rows travel");
    }
}

#[test]
fn other_commands_are_refused_on_two_ranks() {
    let o = alesph(2, &["info", "cases/tgv2d.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr)
        .contains("only `alesph run` and `alesph bench` run under mpirun"));
}
