//! Distributed L-NIIPS on ranks that are threads of one process (`ThreadComm`, every build):
//! the walled cube of paper §5 split by coordinate bisection, `[owned | halo]` arrays, the
//! global unknown numbering and the halo-only product of BiCGSTAB. The L∞(∇C) history on 2
//! and 3 ranks must be the one-rank history to 1e-10 (relative), and the particles must end
//! where the one-rank run puts them, to 1e-10 Δ: the sums over neighbours run in another
//! order on the ranks' local lists, so only rounding may differ. The same check runs under
//! MPI in `tests/mpi.rs`.

mod support;

use alesph::parallel::{on_thread_ranks, SerialComm};
use support::{cube_difference, shift_walled_cube};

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
        let (dh, dp) = cube_difference(&serial, &ranks, 1.0 / n as f64);
        eprintln!("{size} ranks: L∞ history {dh:.1e} (relative), positions {dp:.1e} Δ");
        assert!(dh < 1e-10, "{size} ranks: L∞ history differs by {dh:e}");
        assert!(dp < 1e-10, "{size} ranks: positions differ by {dp:e} Δ");
    }
}

/// `run::run` of `cases/cube3d.toml` on 2 thread ranks (the path `mpirun -np 2 alesph run`
/// takes): rank 0 writes the one-rank run's `series.csv` and the same metrics to 1e-10, and
/// the other rank writes nothing; a case that marches in time is refused.
#[test]
fn a_distributed_run_writes_the_one_rank_outputs() {
    use alesph::parallel::{Communicator, ThreadComm};
    use alesph::run::{run, RunOptions};
    use std::sync::Arc;

    let case = support::load_case("cases/cube3d.toml", &["dx=0.1", "shifting.max_newton=8"]);
    let one = support::scratch("distributed-one");
    let serial = run(
        &case,
        "cube3d.toml",
        &RunOptions::new(one.clone()),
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
                    let mut opts = RunOptions::new(out.clone());
                    opts.comm = Some(Arc::new(comm) as Arc<dyn Communicator>);
                    run(case, "cube3d.toml", &opts, &mut |_| {}).unwrap()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let series = |d: &std::path::Path| std::fs::read_to_string(d.join("series.csv")).unwrap();
    assert_eq!(series(&one), series(&outs[0]));
    assert!(!outs[1].exists(), "rank 1 writes nothing");
    for s in &summaries {
        assert_eq!(s.ranks, 2);
        assert_eq!(s.particles, serial.particles);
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

    let tgv = support::load_case("cases/tgv2d.toml", &["dx=0.1"]);
    let errors: Vec<String> = std::thread::scope(|scope| {
        let handles: Vec<_> = ThreadComm::group(2)
            .into_iter()
            .map(|comm| {
                let tgv = &tgv;
                scope.spawn(move || {
                    let mut opts = RunOptions::new(support::scratch("distributed-tgv"));
                    opts.comm = Some(Arc::new(comm) as Arc<dyn Communicator>);
                    run(tgv, "tgv2d.toml", &opts, &mut |_| {})
                        .unwrap_err()
                        .to_string()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for e in errors {
        assert!(
            e.contains("a case that marches in time does not yet run on several ranks"),
            "{e}"
        );
    }
}
