//! Distributed L-NIIPS on ranks that are threads of one process (`ThreadComm`, every build):
//! the walled cube of paper §5 split by coordinate bisection, `[owned | halo]` arrays, the
//! global unknown numbering and the halo-only product of BiCGSTAB. The L∞(∇C) history on 2
//! and 3 ranks must be the one-rank history to 1e-10 (relative), and the particles must end
//! where the one-rank run puts them, to 1e-10 Δ: the sums over neighbours run in another
//! order on the ranks' local lists, so only rounding may differ. The same check runs under
//! MPI in `tests/mpi.rs`.
//!
//! The time loop on ranks: the TGV (periodic) and the moving square (walls in motion, the
//! drag) over 50 steps with L-NIIPS and the ACS on 2 thread ranks write the one-rank
//! `series.csv` to 1e-9 of each column's scale; migration keeps every particle and its
//! fields; a checkpoint of a 2-rank run restarts on 1 and 2 ranks as the uninterrupted run.
//! Open flows: the coarse jet (inlet, outlets, L-NIIPS with the free-surface treatment) and
//! the still tank with its probes write the one-rank `series.csv` and `probes.csv`, and the
//! jet's 2-rank checkpoint restarts on 1 and 2 ranks; the same with a symmetry plane (the
//! half jet, the Pelton bucket). Frames on ranks are one piece per rank joined by a `.pvtu`,
//! and the pieces hold the one-rank frame's particles with their fields and wall pressures.

mod support;

use alesph::parallel::{on_thread_ranks, SerialComm};
use support::{cube_difference, shift_walled_cube, shift_walled_cube_with};

#[test]
fn the_walled_cube_shifts_the_same_on_one_two_and_three_ranks() {
    let (n, iterations) = (10, 6);
    let serial = shift_walled_cube(&SerialComm, n, iterations);
    assert_eq!(serial.halo, 0);
    assert_eq!(serial.newton, iterations);
    assert!(
        serial.history[iterations] < 0.5 * serial.history[0],
        "the cube regularises: {:?}",
        serial.history
    );
    for size in [2, 3] {
        let ranks = on_thread_ranks(size, |comm| shift_walled_cube(comm, n, iterations));
        let owned: usize = ranks.iter().map(|r| r.ids.len()).sum();
        assert_eq!(owned, n * n * n, "every particle owned once");
        assert!(ranks.iter().all(|r| r.halo > 0 && r.halo < n * n * n));
        // Every rank reports the same loads; a pair is in its owner's row alone, so the
        // ranks' pairs add up to the one rank's.
        let load = &ranks[0].load;
        assert_eq!(load.len(), size);
        assert!(ranks.iter().all(|r| &r.load == load));
        for (l, r) in load.iter().zip(&ranks) {
            assert_eq!((l.owned, l.halo, l.pairs), (r.ids.len(), r.halo, r.pairs));
        }
        let pairs: usize = load.iter().map(|l| l.pairs).sum();
        assert_eq!(pairs, serial.pairs, "{size} ranks");
        assert_eq!(serial.load.len(), 1);
        let (dh, dp) = cube_difference(&serial, &ranks, 1.0 / n as f64);
        eprintln!("{size} ranks: L∞ history {dh:.1e} (relative), positions {dp:.1e} Δ");
        assert!(dh < 1e-10, "{size} ranks: L∞ history differs by {dh:e}");
        assert!(dp < 1e-10, "{size} ranks: positions differ by {dp:e} Δ");
    }
}

/// The matrix-free product on ranks (its halo plan, its `[owned | halo]` slots) gives the
/// one-rank matrix-free shift, and that the stored matrix's, to rounding (1e-10 as for the
/// ranks above).
#[test]
fn the_matrix_free_cube_on_ranks_is_the_stored_matrix_cube() {
    use alesph::shifting::Product;
    let (n, iterations) = (8, 4);
    let stored = shift_walled_cube(&SerialComm, n, iterations);
    let free = shift_walled_cube_with(&SerialComm, n, iterations, Product::MatrixFree);
    assert!(
        stored.history[iterations] < 0.6 * stored.history[0],
        "{:?}",
        stored.history
    );
    let (dh, dp) = cube_difference(&stored, std::slice::from_ref(&free), 1.0 / n as f64);
    eprintln!("matrix-free against stored: L∞ {dh:.1e}, positions {dp:.1e} Δ");
    assert!(dh < 1e-10 && dp < 1e-10, "{dh:e} {dp:e}");
    let ranks = on_thread_ranks(2, |comm| {
        shift_walled_cube_with(comm, n, iterations, Product::MatrixFree)
    });
    assert!(ranks.iter().all(|r| r.halo > 0));
    let (dh, dp) = cube_difference(&free, &ranks, 1.0 / n as f64);
    eprintln!("matrix-free on 2 ranks against one: L∞ {dh:.1e}, positions {dp:.1e} Δ");
    assert!(dh < 1e-10 && dp < 1e-10, "{dh:e} {dp:e}");
}

/// `run::run` of `cases/cube3d.toml` on 2 thread ranks (the path `mpirun -np 2 alesph run`
/// takes): rank 0 writes the one-rank run's `series.csv` and the same metrics to 1e-10, and
/// the other rank only its pieces of the checkpoints and frames. The case's one call of 250
/// Newton iterations without a shift limit moves particles by more than its first halo
/// covers (2.3 Δ against 0.5 Δ): it pauses and goes on over halos built anew.
#[test]
fn a_distributed_run_writes_the_one_rank_outputs() {
    use alesph::parallel::{Communicator, ThreadComm};
    use alesph::run::{run, RunOptions};
    use std::sync::Arc;

    let case = support::load_case("cases/cube3d.toml", &["dx=0.1"]);
    let one = support::scratch("distributed-one");
    let serial = run(
        &case,
        "cube3d.toml",
        &RunOptions::new(one.to_path_buf()),
        &mut |_| {},
    )
    .unwrap();
    let outs: Vec<_> = (0..2)
        .map(|r| support::scratch(&format!("distributed-rank{r}")))
        .collect();
    let summaries: Vec<_> = std::thread::scope(|scope| {
        let handles: Vec<_> = ThreadComm::group(2)
            .into_iter()
            .zip(&outs)
            .map(|(comm, out)| {
                let case = &case;
                scope.spawn(move || {
                    let mut opts = RunOptions::new(out.to_path_buf());
                    opts.comm = Some(Arc::new(comm) as Arc<dyn Communicator>);
                    run(case, "cube3d.toml", &opts, &mut |_| {}).unwrap()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    // The L∞(∇C) history of the whole call, 250 Newton iterations, to 1e-10 (the file's
    // ten digits, as the sums over neighbours run in another order).
    let (h1, h2) = (series(&one).1, series(&outs[0]).1);
    assert_eq!(h1.len(), 251);
    assert_eq!(h1.len(), h2.len());
    for (a, b) in h1.iter().zip(&h2) {
        assert_eq!(a[0], b[0]);
        assert!(
            (a[1] - b[1]).abs() <= 1e-10 * a[1],
            "iteration {}: {} vs {}",
            a[0],
            a[1],
            b[1]
        );
    }
    // Rank 1 writes only its checkpoint pieces and its pieces of the frames.
    let written: Vec<String> = walk(&outs[1]);
    assert!(
        written
            .iter()
            .all(|f| (f.contains("checkpoints/") && f.ends_with(".rank1"))
                || (f.contains("frames/frame_") && f.ends_with("_r1.vtu"))),
        "rank 1 wrote {written:?}"
    );
    assert!(
        written.iter().any(|f| f.ends_with("_r1.vtu")),
        "{written:?}"
    );
    for s in &summaries {
        assert_eq!(s.ranks, 2);
        assert_eq!(s.particles, serial.particles);
        let rebuilds = s.metrics["halo_rebuilds"];
        assert!(rebuilds >= 2.0, "the halo was built anew {rebuilds} times");
        for (k, v) in &serial.metrics {
            if k.starts_with("seconds") || k.starts_with("matrix") || k.starts_with("matvec") {
                continue;
            }
            let w = s.metrics[k];
            assert!(
                (v - w).abs() <= 1e-10 * v.abs().max(1e-300),
                "{k}: {v} vs {w}"
            );
        }
    }
}

/// `run::run` of `case` (from `file`) on `size` thread ranks, all writing to `dir`, with or
/// without frames; the summaries in rank order.
fn run_in(
    case: &alesph::config::Case,
    file: &str,
    dir: &std::path::Path,
    size: usize,
    frames: bool,
) -> Vec<alesph::run::Summary> {
    on_shared_ranks(size, |_, comm| {
        let mut opts = alesph::run::RunOptions::new(dir.to_path_buf());
        opts.frames = frames;
        opts.comm = Some(comm);
        alesph::run::run(case, file, &opts, &mut |_| {}).unwrap()
    })
}

/// `run::run` of `case` on `size` thread ranks writing to one folder, as MPI processes do
/// (rank 0 the outputs, every rank its checkpoint pieces), optionally restarting from
/// checkpoint `restart.1` of the run in folder `restart.0` (copied into the folder, where a
/// restart continues the series). Returns the folder's guard (it is removed when dropped) and
/// each rank's summary.
fn run_on_ranks(
    case: &alesph::config::Case,
    name: &str,
    size: usize,
    restart: Option<(&std::path::Path, &str)>,
) -> (support::Scratch, Vec<alesph::run::Summary>) {
    use alesph::run::{run, RunOptions};
    let dir = support::scratch(&format!("{name}-{size}"));
    let restart = restart.map(|(from, ck)| {
        copy_dir(from, &dir);
        dir.join("checkpoints").join(ck)
    });
    let restart = restart.as_deref();
    let summaries = on_shared_ranks(size, |_, comm| {
        let mut opts = RunOptions::new(dir.to_path_buf());
        opts.frames = false;
        opts.restart = restart.map(|p| p.to_path_buf());
        opts.comm = Some(comm);
        let file = support::repo().join("cases").join(format!("{name}.toml"));
        run(case, &file.display().to_string(), &opts, &mut |_| {}).unwrap()
    });
    (dir, summaries)
}

/// Every file under `dir` (none when it does not exist), relative to it.
fn walk(dir: &std::path::Path) -> Vec<String> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in entries {
        let e = e.unwrap();
        let name = e.file_name().into_string().unwrap();
        if e.file_type().unwrap().is_dir() {
            out.extend(walk(&e.path()).into_iter().map(|f| format!("{name}/{f}")));
        } else {
            out.push(name);
        }
    }
    out
}

fn copy_dir(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let dest = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &dest);
        } else {
            std::fs::copy(e.path(), dest).unwrap();
        }
    }
}

/// `series.csv` as its header and rows, without the columns of wall-clock seconds.
fn series(dir: &std::path::Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(dir.join("series.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let keep: Vec<bool> = head.iter().map(|c| !c.contains("seconds")).collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .zip(&keep)
                .filter(|(_, &k)| k)
                .map(|(v, _)| v.parse().unwrap())
                .collect()
        })
        .collect();
    let head = head
        .into_iter()
        .zip(&keep)
        .filter(|(_, &k)| k)
        .map(|(c, _)| c)
        .collect();
    (head, rows)
}

/// The largest difference between the rows `rb` and the last rows of `a` over each column's
/// scale in `a`, and the column where it is. The scale is the largest magnitude of the
/// column, and of a vector's column the largest of its components (a force's or momentum's
/// component that symmetry makes zero is rounding noise); where that is noise too the
/// column's natural scale stands in: the momentum's `sqrt(2 M E)` (its size were the fluid
/// to move as one; the TGV's is zero), and a percentage's 100 (the TGV's volume error is zero
/// with the volume closure), and the mass balance's error, a fraction of the mass in, its 1.
fn series_difference(a: &std::path::Path, b: &std::path::Path) -> (f64, String) {
    let ((ha, ra), (hb, rb)) = (series(a), series(b));
    assert_eq!(ha, hb, "the same columns");
    assert!(rb.len() <= ra.len() && rb.len() > 1, "rows to compare");
    let col = |name: &str| ha.iter().position(|c| c == name).unwrap();
    let (mass, energy) = (col("mass"), col("kinetic_energy"));
    let ra = &ra[ra.len() - rb.len()..];
    let magnitude = |c: usize| ra.iter().map(|r| r[c].abs()).fold(1e-300, f64::max);
    // `force_y_square` → `force_*_square`: the columns of one vector.
    let vector = |name: &str| {
        ["_x", "_y", "_z"].iter().find_map(|a| {
            let k = name.find(a)?;
            let end = k + a.len();
            (end == name.len() || name[end..].starts_with('_'))
                .then(|| format!("{}_*{}", &name[..k], &name[end..]))
        })
    };
    let mut worst = (0.0, String::new());
    for (c, name) in ha.iter().enumerate() {
        let mut scale = match vector(name) {
            Some(v) => (0..ha.len())
                .filter(|&k| vector(&ha[k]).as_ref() == Some(&v))
                .map(magnitude)
                .fold(1e-300, f64::max),
            None => magnitude(c),
        };
        if name.starts_with("momentum_") {
            scale = ra
                .iter()
                .map(|r| (2.0 * r[mass] * r[energy]).sqrt())
                .fold(scale, f64::max);
        }
        if name.ends_with("_pct") {
            scale = scale.max(100.0);
        }
        if name == "mass_balance_error" {
            // A fraction of the mass in, rounding-sized on every rank count: on its unit.
            scale = scale.max(1.0);
        }
        for (x, y) in ra.iter().zip(&rb) {
            let d = (x[c] - y[c]).abs() / scale;
            if d > worst.0 {
                worst = (d, name.clone());
            }
        }
    }
    worst
}

/// The TGV and the moving square, 50 steps each with L-NIIPS + ACS, on 1 and 2 ranks: the
/// same `series.csv` (every diagnostic, the drag, the shifting's L∞ and counts) to 1e-9 of
/// each column's scale, and rank 1 writes nothing. Only the order of the sums over
/// neighbours differs (a rank's halo rows come after its own), which moves each stage's
/// values by rounding; the series prints 11 digits, so 1e-9 is a few units of its last
/// digit over 50 steps. A rerun on 2 ranks is the same bit for bit.
#[test]
fn the_time_loop_on_two_ranks_is_the_one_rank_loop() {
    for (file, sets) in [
        (
            "cases/tgv2d.toml",
            vec!["dx=0.05", "t_end=0.1", "series_every=1"],
        ),
        (
            "cases/moving_square.toml",
            vec!["dx=0.2", "t_end=0.4", "series_every=1"],
        ),
    ] {
        let case = support::load_case(file, &sets);
        let name = file.trim_start_matches("cases/").trim_end_matches(".toml");
        let (one, s1) = run_on_ranks(&case, name, 1, None);
        let (two, s2) = run_on_ranks(&case, name, 2, None);
        assert!(s1[0].steps >= 50, "{file}: {} steps", s1[0].steps);
        assert_eq!(s1[0].steps, s2[0].steps);
        assert_eq!(s2[0].particles, s1[0].particles);
        let (d, col) = series_difference(&one, &two);
        eprintln!("{file}: 1 vs 2 ranks, largest difference {d:.1e} ({col})");
        assert!(d < 1e-9, "{file}: {col} differs by {d:e} of its scale");
        // A rerun on 2 ranks repeats bit for bit: the reductions run in rank order.
        // (Bits, so that a column without a reference, NaN, compares equal.) The first run's
        // series is read before the rerun, which writes to the same folder.
        let bits = |d: &std::path::Path| {
            let (_, rows) = series(d);
            rows.iter()
                .map(|r| r.iter().map(|x| x.to_bits()).collect::<Vec<u64>>())
                .collect::<Vec<_>>()
        };
        let first = bits(&two);
        drop(two);
        let (again, _) = run_on_ranks(&case, name, 2, None);
        assert!(bits(&again) == first, "{file}: a rerun on 2 ranks");
    }
}

/// A checkpoint of a 2-rank run restarts on 1 and on 2 ranks, and both continue as the
/// uninterrupted run does (to 1e-9 of each column's scale: the restarted runs sum in
/// another order, from a fresh decomposition).
#[test]
fn a_two_rank_checkpoint_restarts_on_one_and_two_ranks() {
    let sets = [
        "dx=0.05",
        "t_end=0.1",
        "series_every=1",
        "checkpoint.interval=0.05",
    ];
    let case = support::load_case("cases/tgv2d.toml", &sets);
    restarts_as_uninterrupted(&case, "tgv");
}

/// Runs `case` on 2 ranks, restarts its first checkpoint on 1 and on 2 ranks, and asks both
/// for the uninterrupted run's steps, particles and `series.csv` (the checkpoint's rows and
/// the restarted run's own after them) to 1e-9 of each column's scale.
fn restarts_as_uninterrupted(case: &alesph::config::Case, name: &str) {
    let (two, s) = run_on_ranks(case, &format!("{name}-ck"), 2, None);
    let ck = std::fs::read_dir(two.join("checkpoints"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .min()
        .unwrap();
    for size in [1, 2] {
        let restarted = format!("{name}-restart");
        let (outs, r) = run_on_ranks(case, &restarted, size, Some((&two, &ck)));
        assert_eq!(r[0].steps, s[0].steps);
        assert_eq!(r[0].particles, s[0].particles);
        let (d, col) = series_difference(&two, &outs);
        eprintln!("{name} restart on {size} ranks from {ck}: {d:.1e} ({col})");
        assert!(d < 1e-9, "{name} restart on {size}: {col} differs by {d:e}");
    }
}

/// A 2-rank checkpoint is a file per rank: each checkpoint kept has rank 1's piece, pruning
/// removes the pieces with their checkpoint, and a restart whose piece is missing stops on
/// every rank with an error that names the piece's file.
#[test]
fn a_two_rank_checkpoint_is_one_file_per_rank() {
    let sets = [
        "dx=0.05",
        "t_end=0.1",
        "checkpoint.interval=0.02",
        "checkpoint.keep=2",
    ];
    let case = support::load_case("cases/tgv2d.toml", &sets);
    let (two, _) = run_on_ranks(&case, "tgv-pieces", 2, None);
    let dir = two.join("checkpoints");
    let mut files: Vec<String> = walk(&dir);
    files.sort();
    let heads: Vec<&String> = files.iter().filter(|f| !f.contains(".rank")).collect();
    assert_eq!(heads.len(), 2, "{files:?}");
    for h in &heads {
        assert!(files.contains(&format!("{h}.rank1")), "{files:?}");
    }
    assert_eq!(
        files.len(),
        4,
        "no piece outlives its checkpoint: {files:?}"
    );
    // Without rank 1's piece, a restart on 1 or 2 ranks names it.
    let broken = support::scratch("tgv-pieces-broken");
    copy_dir(&two, &broken);
    std::fs::remove_file(
        broken
            .join("checkpoints")
            .join(format!("{}.rank1", heads[0])),
    )
    .unwrap();
    let ck = broken.join("checkpoints").join(heads[0]);
    for size in [1, 2] {
        let path = support::repo()
            .join("cases/tgv2d.toml")
            .display()
            .to_string();
        let errors = on_shared_ranks(size, |r, comm| {
            let out = support::scratch(&format!("pieces-restart{r}"));
            let mut opts = alesph::run::RunOptions::new(out.to_path_buf());
            opts.frames = false;
            opts.restart = Some(ck.clone());
            opts.comm = Some(comm);
            alesph::run::run(&case, &path, &opts, &mut |_| {})
                .unwrap_err()
                .to_string()
        });
        for e in errors {
            assert!(e.contains(".rank1"), "{size} ranks: {e}");
        }
    }
}

/// Migration keeps the particle count, the total mass and momentum, and each id's fields;
/// every particle ends on the rank the cuts give it.
#[test]
fn migration_keeps_every_particle_and_its_fields() {
    use alesph::math::Vector;
    use alesph::parallel::{migrate, Communicator, Partition};
    use alesph::particles::Particles;
    let n = 200;
    // Particle k: a spiral, with fields that name it.
    let make = |k: usize, t: f64| {
        let a = k as f64 * 0.37 + t;
        Vector([
            0.5 + 0.4 * a.cos() * (k as f64 / n as f64),
            0.5 + 0.4 * a.sin(),
        ])
    };
    let all = Particles::<2>::from_conserved(
        (0..n).map(|k| make(k, 0.0)).collect(),
        (0..n).map(|k| 1.0 + k as f64).collect(),
        (0..n).map(|k| 2.0 + k as f64).collect(),
        (0..n).map(|k| Vector([k as f64, -(k as f64)])).collect(),
    );
    for size in [2, 3] {
        let got = on_thread_ranks(size, |comm| {
            let cuts = Partition::build(&all.pos, &all.id, size);
            let mut p = all.clone();
            let keep: Vec<bool> = (0..n)
                .map(|i| cuts.part(&p.pos[i], p.id[i]) as usize == comm.rank())
                .collect();
            p.retain(&keep);
            // Everyone moves along the spiral, across the cuts.
            for (x, &id) in p.pos.iter_mut().zip(&p.id) {
                *x = make(id as usize, 1.3);
            }
            let left = migrate(&mut p, &cuts, comm);
            let placed =
                (0..p.len()).all(|i| cuts.part(&p.pos[i], p.id[i]) as usize == comm.rank());
            (p, left, placed)
        });
        let moved: usize = got.iter().map(|g| g.1).sum();
        assert!(moved > 0, "{size} ranks: some particles cross a cut");
        assert!(got.iter().all(|g| g.2), "each on the rank the cuts give it");
        let count: usize = got.iter().map(|g| g.0.len()).sum();
        assert_eq!(count, n);
        let mut seen = vec![false; n];
        for (p, ..) in &got {
            for i in 0..p.len() {
                let k = p.id[i] as usize;
                assert!(!seen[k], "id {k} twice");
                seen[k] = true;
                assert_eq!(p.pos[i], make(k, 1.3));
                assert_eq!(p.vol[i], 1.0 + k as f64);
                assert_eq!(p.mass[i], 2.0 + k as f64);
                assert_eq!(p.mom[i], Vector([k as f64, -(k as f64)]));
            }
        }
        let mass: f64 = got.iter().flat_map(|g| g.0.mass.iter()).sum();
        assert_eq!(mass, all.mass.iter().sum::<f64>());
    }
}

/// A failure of rank 0 alone (here: its output folder cannot be made; likewise a frame or a
/// checkpoint it cannot write) stops every rank with an error that names rank 0, instead of
/// leaving the others waiting in the next collective (this test would then time out).
#[test]
fn a_failure_of_rank_0_alone_stops_every_rank() {
    use alesph::parallel::{Communicator, ThreadComm};
    use alesph::run::{run, RunOptions};
    use std::sync::{mpsc, Arc};
    let case = support::load_case("cases/tgv2d.toml", &["dx=0.05", "t_end=0.01"]);
    let blocker = support::scratch("rank0-blocked");
    std::fs::write(&blocker, "a file where rank 0's output folder should go").unwrap();
    let free = support::scratch("rank1-free");
    let (tx, rx) = mpsc::channel();
    for (r, comm) in ThreadComm::group(2).into_iter().enumerate() {
        let (case, tx) = (case.clone(), tx.clone());
        let out = match r {
            0 => blocker.join("out"),
            _ => free.to_path_buf(),
        };
        std::thread::spawn(move || {
            let mut opts = RunOptions::new(out);
            opts.comm = Some(Arc::new(comm) as Arc<dyn Communicator>);
            let e = run(&case, "tgv2d.toml", &opts, &mut |_| {}).map(|_| ());
            tx.send((r, e.map_err(|e| e.to_string()))).unwrap();
        });
    }
    let mut got: Vec<_> = (0..2)
        .map(|_| {
            rx.recv_timeout(std::time::Duration::from_secs(120))
                .expect("every rank returns")
        })
        .collect();
    got.sort_by_key(|g| g.0);
    let e0 = got[0].1.as_ref().unwrap_err();
    let e1 = got[1].1.as_ref().unwrap_err();
    assert!(e0.contains("out"), "rank 0: {e0}");
    assert!(
        e1.starts_with("rank 0: ") && e1.contains("out"),
        "rank 1: {e1}"
    );
    let _ = std::fs::remove_file(&blocker);
}

/// A re-balancing (`Partition::balance`) from every rank's particles gives every rank the cuts
/// of the bisection of all of them, whichever rank holds which, and balanced counts.
#[test]
fn balancing_over_ranks_draws_the_cuts_of_the_whole() {
    use alesph::math::Vector;
    use alesph::parallel::{Communicator, Partition};
    let n = 301;
    let pos: Vec<Vector<3>> = (0..n)
        .map(|k| {
            let k = k as f64;
            Vector([
                (k * 0.618).fract(),
                (k * 0.414).fract() * 2.0,
                (k * 0.732).fract(),
            ])
        })
        .collect();
    let id: Vec<u32> = (0..n as u32).collect();
    let whole = Partition::build(&pos, &id, 3);
    let cuts = on_thread_ranks(3, |comm| {
        // Rank r holds every third particle from r: nothing like a part of space.
        let mine: Vec<usize> = (comm.rank()..n).step_by(3).collect();
        let p: Vec<_> = mine.iter().map(|&k| pos[k]).collect();
        let i: Vec<_> = mine.iter().map(|&k| id[k]).collect();
        Partition::balance(&p, &i, comm)
    });
    let mut count = [0usize; 3];
    for k in 0..n {
        let part = whole.part(&pos[k], id[k]);
        count[part as usize] += 1;
        for c in &cuts {
            assert_eq!(c.part(&pos[k], id[k]), part, "particle {k}");
        }
    }
    assert!(
        count.iter().max().unwrap() - count.iter().min().unwrap() <= 1,
        "{count:?}"
    );
}

/// `probes.csv` of two runs: the largest difference over its kind's scale (the largest
/// pressure, or velocity component, that any probe read in `a`: a still tank's velocities are
/// rounding noise column by column), and the column; NaN (a dry probe) must be NaN in both.
fn probes_difference(a: &std::path::Path, b: &std::path::Path) -> (f64, String) {
    let read = |d: &std::path::Path| {
        let text = std::fs::read_to_string(d.join("probes.csv")).unwrap();
        let mut lines = text.lines();
        let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
        let rows: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        (head, rows)
    };
    let ((ha, ra), (hb, rb)) = (read(a), read(b));
    assert_eq!(ha, hb, "the same probes");
    assert_eq!(ra.len(), rb.len(), "the same samples");
    assert!(ra.len() > 2, "samples to compare");
    let pressure = |name: &str| name.ends_with("_p");
    let kind_scale = |p: bool| {
        let cols: Vec<usize> = (1..ha.len()).filter(|&c| pressure(&ha[c]) == p).collect();
        ra.iter()
            .flat_map(|r| cols.iter().map(|&c| r[c].abs()))
            .filter(|x| x.is_finite())
            .fold(1e-300, f64::max)
    };
    let (p_scale, v_scale) = (kind_scale(true), kind_scale(false));
    let mut worst = (0.0, String::new());
    for (c, name) in ha.iter().enumerate() {
        let scale = match (c, pressure(name)) {
            (0, _) => ra.iter().map(|r| r[0].abs()).fold(1e-300, f64::max),
            (_, true) => p_scale,
            (_, false) => v_scale,
        };
        for (x, y) in ra.iter().zip(&rb) {
            assert_eq!(x[c].is_nan(), y[c].is_nan(), "{name}: {} vs {}", x[c], y[c]);
            let d = if x[c].is_nan() {
                0.0
            } else {
                (x[c] - y[c]).abs() / scale
            };
            if d > worst.0 {
                worst = (d, name.clone());
            }
        }
    }
    worst
}

/// The coarse jet of the open-flow tests: H/Δ = 8 to tU/H = 1, with an outlet box under the
/// nozzle (the column reaches it long before the plate, so particles leave).
const JET: [&str; 4] = [
    "dx=0.005",
    "t_end=0.0004",
    "series_every=1",
    "outlets=[{ name = \"under\", lo = [-0.03, 0.0], hi = [0.03, 0.07] }]",
];

/// The plane through the jet's axis (the half jet).
const PLANE: &str = "symmetry=[{ point = [0.0, 0.0], normal = [1.0, 0.0] }]";

/// Open flows and probes on 2 ranks are the one-rank flows: the coarse 2D jet with L-NIIPS,
/// the ACS and the free-surface treatment (an inlet whose new particles each rank keeps in
/// its part, an outlet box under the nozzle and the open faces of the box, the mass ledger
/// over all ranks), the same jet halved by a symmetry plane (a rank's ghosts are those of its
/// owned and halo rows), the jet with the inlet's density from its face's Riemann problem
/// (without shifting), full and halved, the still tank with its MLS probes, sampled on the gathered state, and
/// the static Pelton bucket (STL walls, the half domain's plane, the half round nozzle).
/// `series.csv` (the mass in, out and held among its columns) and `probes.csv` agree to
/// 1e-9 of each column's scale, as the closed flows do (only the order of the sums differs).
#[test]
fn open_flows_and_probes_on_two_ranks_are_the_one_rank_runs() {
    for (file, sets) in [
        (
            "cases/jet2d.toml",
            [
                &JET[..],
                &[
                    "probes.every=5",
                    // Points in the jet (the plate's are dry this early).
                    "probes.points=[{ name = \"nozzle\", at = [0.0, 0.09] }, { name = \"column\", at = [0.0, 0.072] }]",
                    "shifting.method=lniips",
                ],
            ]
            .concat(),
        ),
        (
            // The half jet: a symmetry plane through the axis, the ghosts of a rank's owned
            // and halo rows, the shifting and the free surface across plane and cut.
            "cases/jet2d.toml",
            [
                &JET[..],
                &[
                    "probes.every=5",
                    "probes.points=[{ name = \"axis\", at = [0.0, 0.09] }, { name = \"off\", at = [0.01, 0.075] }]",
                    "shifting.method=lniips",
                    PLANE,
                ],
            ]
            .concat(),
        ),
        (
            // The inlet's density from its face's Riemann problem: each face element's
            // pressure sums every rank's wall pairs.
            "cases/jet2d.toml",
            [
                &JET[..],
                &[
                    "probes.every=5",
                    "probes.points=[{ name = \"nozzle\", at = [0.0, 0.09] }]",
                    "inlets=[{ name = \"nozzle\", centre = [0.0, 0.12], direction = [0.0, -1.0], width = 0.04, speed = 100.0, ramp = 0.0002, density = \"riemann\" }]",
                ],
            ]
            .concat(),
        ),
        (
            // The same with a symmetry plane: the face's pressure sums the pairs of every
            // rank's owned rows and their ghosts.
            "cases/jet2d.toml",
            [
                &JET[..],
                &[
                    "probes.every=5",
                    "probes.points=[{ name = \"nozzle\", at = [0.0, 0.09] }]",
                    "inlets=[{ name = \"nozzle\", centre = [0.0, 0.12], direction = [0.0, -1.0], width = 0.04, speed = 100.0, ramp = 0.0002, density = \"riemann\" }]",
                    PLANE,
                ],
            ]
            .concat(),
        ),
        (
            "cases/tank_hydrostatic.toml",
            vec!["dx=0.1", "t_end=0.08", "series_every=1", "probes.every=5"],
        ),
        (
            // The static Pelton bucket (STL walls, the half domain's plane, the half round
            // nozzle), its water started next to the bucket as in `tests/pelton.rs`.
            "cases/pelton.toml",
            vec![
                "t_end=0.0015",
                "series_every=1",
                "probes.every=5",
                "inlets=[{ name = \"nozzle\", centre = [0.0, 0.01, 0.035], direction = [0.0, 0.0, -1.0], width = 0.03, speed = 19.61, ramp = 0.00075 }]",
                "initial.fill={ lo = [-0.015, -0.005, 0.02], hi = [0.015, 0.025, 0.035] }",
            ],
        ),
    ] {
        let case = support::load_case(file, &sets);
        let name = file.trim_start_matches("cases/").trim_end_matches(".toml");
        let (one, s1) = run_on_ranks(&case, name, 1, None);
        let (two, s2) = run_on_ranks(&case, name, 2, None);
        assert!(s1[0].steps >= 50, "{file}: {} steps", s1[0].steps);
        assert_eq!(s1[0].steps, s2[0].steps);
        assert_eq!(s2[0].particles, s1[0].particles);
        let (d, col) = series_difference(&one, &two);
        eprintln!("{file}: 1 vs 2 ranks, series differ by {d:.1e} ({col})");
        assert!(d < 1e-9, "{file}: {col} differs by {d:e} of its scale");
        let (d, col) = probes_difference(&one, &two);
        eprintln!("{file}: 1 vs 2 ranks, probes differ by {d:.1e} ({col})");
        assert!(d < 1e-9, "{file}: probe {col} differs by {d:e} of its scale");
        if file.contains("jet") {
            let m = |s: &alesph::run::Summary, k: &str| s.metrics[k];
            assert!(m(&s1[0], "mass_in") > 0.0 && m(&s1[0], "mass_out") > 0.0);
            // Every rank emits what one rank emits; the removed mass is summed rank by rank.
            for k in ["mass_in", "particle_count"] {
                assert_eq!(m(&s1[0], k), m(&s2[0], k), "{k}");
            }
            let out = m(&s1[0], "mass_out");
            assert!((out - m(&s2[0], "mass_out")).abs() < 1e-13 * out, "mass out");
            assert!(m(&s2[0], "mass_balance_error") < 1e-13);
        }
    }
}

/// The series rows of a case whose metrics are reductions (the jets, the Pelton bucket, the
/// moving square) gather no particle on ranks: the coarse jet on 2 ranks sends with a row
/// every step only the 16 bytes a row of the writes' markers more than with one row at the
/// end, while the still tank under gravity, whose still-water profile reads every particle,
/// sends them with every row.
#[test]
fn series_rows_gather_only_where_the_metrics_read_every_particle() {
    let sent = |file: &str, sets: &[&str], every: usize| -> (u64, usize) {
        // The probes (sampled every `series_every` steps unless told) once, at the end.
        let every = format!("series_every={every}");
        let sets: Vec<&str> = sets
            .iter()
            .copied()
            .filter(|s| !s.starts_with("series_every"))
            .chain([every.as_str(), "probes.every=100000"])
            .collect();
        let case = support::load_case(file, &sets);
        let name = file.trim_start_matches("cases/").trim_end_matches(".toml");
        // A folder of its own: the other tests run theirs at the same time.
        let dir = support::scratch(&format!("{name}-rows-2"));
        let path = support::repo().join(file).display().to_string();
        let s = run_in(&case, &path, &dir, 2, false);
        let bytes = s[0].rank_seconds.iter().map(|r| r.bytes_sent).sum();
        (bytes, s[0].steps)
    };
    let ((jet_1, steps), (jet_all, _)) = (
        sent("cases/jet2d.toml", &JET, 1),
        sent("cases/jet2d.toml", &JET, 100_000),
    );
    eprintln!("jet, {steps} steps: {jet_1} bytes with a row every step, {jet_all} with one");
    assert!(steps >= 50);
    // A row's only bytes: the marker each rank all-gathers with the result of rank 0's write
    // (`run::shared`), 8 bytes a rank.
    assert!(
        jet_1 <= jet_all + 16 * steps as u64,
        "the jet's rows gathered: {jet_1} against {jet_all} bytes"
    );
    let tank = ["dx=0.1", "t_end=0.08"];
    let (tank_1, steps) = sent("cases/tank_hydrostatic.toml", &tank, 1);
    let (tank_all, _) = sent("cases/tank_hydrostatic.toml", &tank, 100_000);
    eprintln!("tank, {steps} steps: {tank_1} bytes with a row every step, {tank_all} with one");
    assert!(
        tank_1 > tank_all + steps as u64 * 100,
        "the tank's rows gather its particles"
    );
}

/// Frames on ranks: every rank writes its own particles (`frames/frame_K_rR.vtu`, with a
/// `rank` field) and rank 0 the `frame_K.pvtu` that joins them, which the collection lists,
/// and the walls whole with their pressures summed over the ranks. The pieces hold every
/// particle of the one-rank frame once, each id with its fields to 1e-9 of their scale (the
/// free-surface flag exactly), and the wall pressures agree to 1e-9 (NaN on the same dry
/// elements): the still tank, the half jet (a symmetry plane, the free surface) and the
/// Pelton bucket (STL walls and the plane, wetted from the start).
#[test]
fn frames_on_two_ranks_are_pieces_of_the_one_rank_frames() {
    use std::collections::HashMap;
    for (file, sets) in [
        (
            "cases/tank_hydrostatic.toml",
            vec!["dx=0.1", "t_end=0.08", "output_interval=0.02"],
        ),
        (
            "cases/jet2d.toml",
            [&JET[..], &["shifting.method=lniips", PLANE, "output_interval=0.0001"]].concat(),
        ),
        (
            "cases/pelton.toml",
            vec![
                "t_end=0.0003",
                "output_interval=0.0001",
                "inlets=[{ name = \"nozzle\", centre = [0.0, 0.01, 0.035], direction = [0.0, 0.0, -1.0], width = 0.03, speed = 19.61, ramp = 0.00075 }]",
                "initial.fill={ lo = [-0.015, -0.005, 0.02], hi = [0.015, 0.025, 0.035] }",
            ],
        ),
    ] {
        let case = support::load_case(file, &sets);
        let name = file.trim_start_matches("cases/").trim_end_matches(".toml");
        let path = support::repo().join(file).display().to_string();
        let [one, two] = [1, 2].map(|size| {
            let dir = support::scratch(&format!("{name}-frames-{size}"));
            run_in(&case, &path, &dir, size, true);
            dir
        });
        let listed = |d: &std::path::Path| -> Vec<String> {
            let pvd = std::fs::read_to_string(d.join("particles.pvd")).unwrap();
            pvd.split("file=\"")
                .skip(1)
                .map(|f| f.split('"').next().unwrap().to_string())
                .collect()
        };
        let (f1, f2) = (listed(&one), listed(&two));
        assert_eq!(f1.len(), f2.len(), "{file}: {f1:?} vs {f2:?}");
        assert!(f1.len() >= 6, "{file}: frames {f1:?}");
        let (mut pieces_seen, mut wetted, mut worst) = (0, 0, 0.0f64);
        for (a, b) in f1.iter().zip(&f2) {
            let whole = support::read_vtu(&one.join(a));
            let scale = |v: &[f64]| v.iter().fold(1e-300f64, |m, x| m.max(x.abs()));
            if a.contains("walls_") {
                assert_eq!(a, b);
                let (p1, p2) = (&whole["wall_pressure"], &support::read_vtu(&two.join(b))["wall_pressure"]);
                assert_eq!(p1.len(), p2.len());
                let s = scale(&p1.iter().copied().filter(|x| x.is_finite()).collect::<Vec<_>>());
                for (x, y) in p1.iter().zip(p2) {
                    assert_eq!(x.is_nan(), y.is_nan(), "{file}: {b}: dry elements");
                    if x.is_finite() {
                        wetted += 1;
                        worst = worst.max((x - y).abs() / s);
                        assert!((x - y).abs() <= 1e-9 * s, "{file}: {b}: wall pressure {x} vs {y}");
                    }
                }
                continue;
            }
            // The first frame is written before the run is distributed, by rank 0 alone.
            let pieces: Vec<(usize, std::path::PathBuf)> = match b.strip_suffix(".pvtu") {
                None => vec![(0, two.join(b))],
                Some(_) => {
                    let pvtu = std::fs::read_to_string(two.join(b)).unwrap();
                    let sources: Vec<&str> = pvtu
                        .split("Source=\"")
                        .skip(1)
                        .map(|s| s.split('"').next().unwrap())
                        .collect();
                    assert_eq!(sources.len(), 2, "{file}: {b}: pieces");
                    assert!(pvtu.contains("Name=\"pressure\"") && pvtu.contains("Name=\"rank\""));
                    sources
                        .iter()
                        .enumerate()
                        .map(|(r, s)| (r, two.join("frames").join(s)))
                        .collect()
                }
            };
            let at: HashMap<u64, usize> = whole["id"]
                .iter()
                .enumerate()
                .map(|(k, &id)| (id as u64, k))
                .collect();
            let mut seen = vec![false; at.len()];
            for (r, path) in &pieces {
                let piece = support::read_vtu(path);
                if pieces.len() > 1 {
                    assert!(piece["rank"].iter().all(|&x| x == *r as f64), "{file}: rank field");
                    pieces_seen += 1;
                }
                for (row, id) in piece["id"].iter().enumerate() {
                    let k = at[&(*id as u64)];
                    assert!(!seen[k], "{file}: {b}: id {id} twice");
                    seen[k] = true;
                    assert_eq!(piece["free_surface"][row], whole["free_surface"][k], "{file}: {b}: id {id}'s flag");
                    for (field, comps) in [("pressure", 1), ("density", 1), ("volume", 1), ("velocity", 3), ("Points", 3)] {
                        let s = scale(&whole[field]);
                        for c in 0..comps {
                            let (x, y) = (whole[field][comps * k + c], piece[field][comps * row + c]);
                            worst = worst.max((x - y).abs() / s);
                            assert!((x - y).abs() <= 1e-9 * s, "{file}: {b}: id {id}'s {field}: {x} vs {y}");
                        }
                    }
                }
            }
            assert!(seen.iter().all(|&s| s), "{file}: {b}: every particle in a piece");
        }
        eprintln!(
            "{file}: {pieces_seen} pieces, {wetted} wetted wall elements, fields within \
             {worst:.1e} of their scale"
        );
        assert!(pieces_seen >= 4, "{file}: frames in pieces");
        assert!(wetted > 0 || file.contains("jet"), "{file}: wetted walls");
    }
}

/// A 2-rank checkpoint of the jet (an inlet and outlets running, the free surface shifted),
/// full and halved by a symmetry plane, restarts on 1 and 2 ranks, and both continue as the
/// uninterrupted run (to 1e-9).
#[test]
fn a_two_rank_jet_checkpoint_restarts_on_one_and_two_ranks() {
    for plane in [None, Some(PLANE)] {
        let mut sets = [
            &JET[..],
            &["shifting.method=lniips", "checkpoint.interval=0.0002"],
        ]
        .concat();
        sets.extend(plane);
        let name = if plane.is_some() { "half-jet" } else { "jet" };
        restarts_as_uninterrupted(&support::load_case("cases/jet2d.toml", &sets), name);
    }
}

/// The free-surface detection on 2 and 3 ranks marks what one rank marks: a perturbed
/// 24 × 24 patch on a floor (walls, surface on three sides, a second layer within `h` of it),
/// cut by the bisection through its middle. Each rank decides its own particles and takes its
/// halo's decisions from their owners, so a particle next to a cut sees the surface particles
/// across it: every id's flag is the one-rank flag, `∇·r` agrees to 1e-12, the counts are the
/// one-rank counts.
#[test]
fn free_surface_detection_on_ranks_is_the_one_rank_detection() {
    use alesph::free_surface::Params;
    let build = || patch_on_floor(0.1, 5);
    let (one, info) = build().free_surface(&Params::default()).unwrap();
    assert!(info.surface > 0 && info.second_layer > 0);
    for size in [2, 3] {
        let parts = on_shared_ranks(size, |_, comm| {
            let mut sim = build();
            sim.distribute(comm).unwrap();
            let (det, i) = sim.free_surface(&Params::default()).unwrap();
            (sim.particles.id.clone(), det, i)
        });
        let mut seen = 0;
        for (ids, det, i) in &parts {
            assert_eq!(*i, info, "{size} ranks: the counts over all ranks");
            for (k, &id) in ids.iter().enumerate() {
                // Ids are the one-rank indices (nothing was reordered before the split).
                let j = id as usize;
                assert_eq!(det.flag[k], one.flag[j], "{size} ranks: id {id}");
                assert!((det.div_r[k] - one.div_r[j]).abs() < 1e-12, "id {id}");
                seen += 1;
            }
        }
        assert_eq!(seen, one.flag.len());
    }
}

/// Spacing of [`patch_on_floor`].
const PATCH_DX: f64 = 1.0 / 16.0;

/// A 24 × 24 lattice of spacing [`PATCH_DX`] on a free-slip floor in a large open box, at rest,
/// each coordinate perturbed by up to `amp` spacings (seed `seed`): surface on three sides.
fn patch_on_floor(amp: f64, seed: u64) -> alesph::solver::Simulation<2> {
    use alesph::domain::Domain;
    use alesph::math::Vector;
    use alesph::particles::Particles;
    use alesph::solver::{Scheme, Simulation};
    use alesph::walls::{self, Motion, Slip, WallGroup, Walls};
    let dx = PATCH_DX;
    let side = Domain {
        lo: Vector::ZERO,
        hi: Vector::splat(24.0 * dx),
        periodic: [false; 2],
    };
    let (mut pos, vol) = alesph::cases::lattice(&side, dx).unwrap();
    let mut rng = support::XorShift64Star::new(seed);
    for x in pos.iter_mut() {
        for a in 0..2 {
            x.0[a] += amp * dx * rng.symmetric();
        }
    }
    let mut w = Walls::default();
    let floor = walls::polyline_2d(&[Vector([0.0, 0.0]), Vector([24.0 * dx, 0.0])], false, dx);
    let group = WallGroup {
        name: "floor".into(),
        motion: Motion::Fixed,
        slip: Slip::FreeSlip,
    };
    w.add_group(group, &floor);
    let domain = Domain {
        lo: Vector::splat(-5.0),
        hi: Vector::splat(5.0),
        periodic: [false; 2],
    };
    let n = pos.len();
    let p = Particles::new(pos, vec![vol; n], &vec![1.0; n], &vec![Vector::ZERO; n]);
    let params = support::flow_params(support::tait(), dx, Scheme::default());
    Simulation::new(domain, p, params).with_walls(w)
}

/// `f(rank, comm)` on `size` thread ranks, each handed its communicator as the shared one a
/// simulation or a run takes; the results in rank order.
fn on_shared_ranks<T: Send>(
    size: usize,
    f: impl Fn(usize, std::sync::Arc<dyn alesph::parallel::Communicator>) -> T + Sync,
) -> Vec<T> {
    let f = &f;
    std::thread::scope(|scope| {
        let handles: Vec<_> = alesph::parallel::ThreadComm::group(size)
            .into_iter()
            .enumerate()
            .map(|(r, comm)| scope.spawn(move || f(r, std::sync::Arc::new(comm))))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    })
}

/// An unlimited shifting call on ranks that moves particles by more than its first halo
/// covers, with a free surface and a symmetry plane: the patch on a floor of the detection
/// test above, its left side on a plane, perturbed by ±0.25Δ and shifted by up to 60 Newton
/// iterations without a limit (it stops after 4, a rejected step undone), with the ACS. The call moves a particle by 1.03 Δ, pauses
/// and goes on over halos (and ghosts) built anew (4 times); positions, volumes, masses and
/// the L∞ history are the one-rank call's to the solver's tolerance.
#[test]
fn an_unlimited_shift_with_a_surface_and_a_plane_on_ranks_is_the_one_rank_shift() {
    use alesph::math::Vector;
    use alesph::symmetry::{Plane, Symmetry};
    let dx = PATCH_DX;
    let build = || {
        let mut sim = patch_on_floor(0.25, 9);
        // The left side on the plane x = 0, none of it behind.
        for x in sim.particles.pos.iter_mut() {
            x.0[0] = x.0[0].max(0.05 * dx);
        }
        let plane = Plane::new(Vector([0.0, 0.0]), Vector([1.0, 0.0]));
        sim.with_symmetry(Symmetry::new(vec![plane]).unwrap())
    };
    let sp = alesph::shifting::Params {
        max_shift: None,
        max_newton: 60,
        // Solved to rounding, so that the ranks' solves stop where the one rank's does (at
        // the paper's 1e-2 one more or one fewer iteration parts the runs at 1e-3).
        solver: alesph::linalg::Params {
            tol: 1e-12,
            max_iter: 2000,
            ..Default::default()
        },
        threshold: 0.0,
        min_decrease: 0.0,
        free_surface: Some(alesph::free_surface::Params::default()),
        ..alesph::shifting::Params::default()
    };
    let mut one = build();
    let start = one.particles.pos.clone();
    let info = one.shift(&sp, true).unwrap();
    let moved = one
        .particles
        .pos
        .iter()
        .zip(&start)
        .map(|(a, b)| (*a - *b).norm() / dx)
        .fold(0.0, f64::max);
    assert!(
        moved > 0.5,
        "the call moves a particle by {moved} Δ, past the first halo"
    );
    // The stored matrix on the ranks, then the matrix-free product (its halo plan with ghost
    // columns folded), both against the one rank's stored matrix.
    let (mut seen, mut rebuilds) = (0, 0);
    for product in [
        alesph::shifting::Product::Stored,
        alesph::shifting::Product::MatrixFree,
    ] {
        let sp = alesph::shifting::Params { product, ..sp };
        let parts = on_shared_ranks(2, |_, comm| {
            let mut sim = build();
            sim.distribute(comm).unwrap();
            let i = sim.shift(&sp, true).unwrap();
            (sim.particles, i)
        });
        rebuilds = parts[0].1.halo_rebuilds;
        for (p, i) in &parts {
            assert!(i.halo_rebuilds > 0, "the halo was built anew");
            assert_eq!(i.history.len(), info.history.len());
            for (a, b) in i.history.iter().zip(&info.history) {
                assert!((a - b).abs() <= 1e-10 * b, "L∞ {a} against {b}");
            }
            let (mut dp, mut dv, mut dm) = (0.0f64, 0.0f64, 0.0f64);
            for k in 0..p.len() {
                let j = p.id[k] as usize;
                let q = &one.particles;
                dp = dp.max((p.pos[k] - q.pos[j]).norm() / dx);
                dv = dv.max((p.vol[k] - q.vol[j]).abs() / q.vol[j]);
                dm = dm.max((p.mass[k] - q.mass[j]).abs() / q.mass[j]);
                seen += 1;
            }
            eprintln!(
                "{product:?}: differences: positions {dp:.1e} Δ, volumes {dv:.1e}, masses {dm:.1e}"
            );
            // Measured: 1.3e-10 Δ, 6.6e-12 and 5.0e-12 (the solves stop at 1e-12 of ‖b‖).
            assert!(dp < 1e-9 && dv < 1e-10 && dm < 1e-10);
        }
    }
    assert_eq!(seen, 2 * one.particles.len());
    eprintln!(
        "unlimited shift with a surface and a plane: {moved:.2} Δ, {} rebuilds, L∞ {:.4} -> {:.4}",
        rebuilds, info.history[0], info.linf_after
    );
}
