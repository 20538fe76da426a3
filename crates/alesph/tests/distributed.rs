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
