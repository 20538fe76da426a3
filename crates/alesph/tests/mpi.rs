//! The communicator and the distributed BiCGSTAB under MPI (cargo feature `mpi`), run by
//! `.ci/run` as `mpirun -np 2`: `cargo test --release -p alesph --features mpi --test mpi` with
//! `mpirun` as the target runner. One MPI process per binary, so this test has its own `main`
//! (`harness = false`) and runs its checks in order on every rank; a failed check panics,
//! which aborts every rank and fails the run.
//!
//! The system solved is the L-NIIPS matrix (paper Eq. 14) of a perturbed walled cube, every
//! particle flagged; rank `r` holds the `r`-th block of consecutive rows. Its solutions by
//! Algorithm 1 (all-gather product) and by the halo product must agree bit for bit and be
//! repeatable bit for bit; at the paper's tolerance they match the one-rank solve to 1e-12
//! (the ranks' partial dot products are grouped otherwise than the one-rank chunks, so the last
//! bits differ).

mod support;

use alesph::kernel::{Kernel, WendlandC6};
use alesph::linalg::{bicgstab, BlockCsr, HaloCsr, LinOp, Params};
use alesph::math::Vector;
use alesph::neighbors::WallList;
use alesph::parallel::{Communicator, MpiComm, SerialComm};
use alesph::shifting::{assemble, concentration_gradient, right_hand_side, MatrixChoice};
use support::{
    cube_difference, neighbours, perturb, shift_walled_cube, unit_tank, CubeShift, XorShift64,
};

fn main() {
    let comm = MpiComm::init().expect("MPI");
    collectives(&comm);
    distributed_bicgstab(&comm);
    distributed_lniips(&comm);
    if comm.rank() == 0 {
        println!("mpi: {} ranks, all checks passed", comm.size());
    }
}

/// Every collective against what it must give, on every rank.
fn collectives(comm: &MpiComm) {
    let (rank, size) = (comm.rank(), comm.size());
    let mut x = [rank as f64, 1.0];
    comm.all_reduce_sum(&mut x);
    assert_eq!(x, [(size * (size - 1) / 2) as f64, size as f64]);
    assert_eq!(comm.all_reduce_min(rank as f64 + 3.0), 3.0);
    assert_eq!(comm.all_reduce_max(rank as f64), (size - 1) as f64);
    let mut global = Vec::new();
    let local: Vec<f64> = (0..rank + 1).map(|k| (10 * rank + k) as f64).collect();
    comm.all_gather(&local, &mut global);
    let expected: Vec<f64> = (0..size)
        .flat_map(|r| (0..r + 1).map(move |k| (10 * r + k) as f64))
        .collect();
    assert_eq!(global, expected);
    assert_eq!(
        comm.all_gather_count(rank + 5),
        (0..size).map(|r| r + 5).collect::<Vec<_>>()
    );
    // Rank r sends r·100 + to to rank `to`, `to + 1` times.
    let send: Vec<Vec<f64>> = (0..size)
        .map(|to| vec![(rank * 100 + to) as f64; to + 1])
        .collect();
    let got = comm.exchange(&send);
    for (from, v) in got.iter().enumerate() {
        assert_eq!(v, &vec![(from * 100 + rank) as f64; rank + 1]);
    }
    let send: Vec<Vec<u32>> = (0..size).map(|to| vec![(rank + to) as u32; rank]).collect();
    let got = comm.exchange_indices(&send);
    for (from, v) in got.iter().enumerate() {
        assert_eq!(v, &vec![(from + rank) as u32; from]);
    }
}

fn distributed_bicgstab(comm: &MpiComm) {
    const D: usize = 3;
    let n = 12;
    let (domain, mut pos, vol, walls) = unit_tank::<D>(n);
    let dx = 1.0 / n as f64;
    let mut rng = XorShift64(11);
    perturb(&domain, &mut pos, || {
        (2.0 * rng.uniform() - 1.0) * 0.15 * dx
    });
    let vol = vec![vol; pos.len()];
    let k = WendlandC6::<D>::new(2.0 * dx);
    let nl = neighbours(&domain, &pos, k.support());
    let wl = WallList::build(&domain, &pos, &walls.pos, k.support()).unwrap();
    let mut grad_c = vec![Default::default(); pos.len()];
    concentration_gradient(&nl, Some((&wl, &walls)), &k, &vol, &mut grad_c);
    let all: Vec<u32> = (0..pos.len() as u32).collect();
    let (start, cols, blocks) = assemble(
        &nl,
        Some((&wl, &walls)),
        &k,
        &vol,
        &all,
        &all,
        MatrixChoice::Paper,
        dx,
    );
    let a = BlockCsr::from_parts(start, cols, blocks, pos.len()).unwrap();
    let b = right_hand_side(k.h(), &grad_c, &all);

    let nb = a.nblock_rows();
    let (lo, hi) = (
        nb * comm.rank() / comm.size(),
        nb * (comm.rank() + 1) / comm.size(),
    );
    let rs = a.row_start();
    let rows = BlockCsr::from_parts(
        rs[lo..=hi].iter().map(|s| s - rs[lo]).collect(),
        a.cols()[rs[lo]..rs[hi]].to_vec(),
        a.blocks()[rs[lo]..rs[hi]].to_vec(),
        nb,
    )
    .unwrap();
    let halo = HaloCsr::new(rows.clone(), comm).unwrap();
    assert!(
        comm.size() == 1 || halo.halo_len() < nb - (hi - lo),
        "the halo is a part of the other rows"
    );
    let bl = &b[lo * D..hi * D];

    // The paper's tolerance (Algorithm 1: 0.01, 100 passes), as L-NIIPS solves: the same
    // passes as one rank and the same solution to rounding. A tight tolerance: BiCGSTAB's
    // irregular convergence lets the rounding of the ranks' sums change the number of passes
    // (87 against 89 at 1e-4 here), so the N-rank solve is checked by its true residual.
    for (params, close) in [
        (Params::default(), true),
        (
            Params {
                tol: 1e-8,
                max_iter: 500,
                ..Default::default()
            },
            false,
        ),
    ] {
        let solve = |op: &dyn LinOp| {
            let mut x = vec![0.0; bl.len()];
            let info = bicgstab(op, bl, &mut x, &params, comm).unwrap();
            (x, info)
        };
        let (xg, ig) = solve(&rows);
        let (xh, ih) = solve(&halo);
        let (xh2, ih2) = solve(&halo);
        assert_eq!(
            ig, ih,
            "all-gather and halo products: same passes and residuals"
        );
        assert!(
            bits_equal(&xg, &xh),
            "all-gather and halo products: same solution"
        );
        assert!(
            ih == ih2 && bits_equal(&xh, &xh2),
            "a rerun repeats bit for bit"
        );
        let mut x = Vec::new();
        comm.all_gather(&xh, &mut x);
        let mut ax = vec![0.0; b.len()];
        a.apply(&x, &mut ax);
        let true_residual =
            norm(&ax.iter().zip(&b).map(|(p, q)| p - q).collect::<Vec<_>>()) / norm(&b);
        assert!(
            true_residual <= 2.0 * params.tol,
            "true residual {true_residual:e}"
        );
        let mut xs = vec![0.0; b.len()];
        let serial = bicgstab(&a, &b, &mut xs, &params, &SerialComm).unwrap();
        let diff = norm(&x.iter().zip(&xs).map(|(p, q)| p - q).collect::<Vec<_>>()) / norm(&xs);
        if close {
            assert_eq!(ih.iterations, serial.iterations);
            assert!(diff <= 1e-12, "N ranks against one: {diff:e}");
        }
        if comm.rank() == 0 {
            println!(
                "mpi: cube {nb} particles, tol {:e}: {} passes ({} on one rank), true residual {true_residual:.1e}, \
                 N ranks against one {diff:.1e}; halo {} of {} other rows",
                params.tol,
                ih.iterations,
                serial.iterations,
                halo.halo_len(),
                nb - (hi - lo),
            );
        }
    }
}

fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// The walled cube shifted on the MPI ranks against one rank (`tests/distributed.rs` runs the
/// same on thread ranks): L∞ histories to 1e-10 relative, positions to 1e-10 Δ.
fn distributed_lniips(comm: &MpiComm) {
    let (n, iterations) = (10, 6);
    let serial = shift_walled_cube(&SerialComm, n, iterations);
    let mine = shift_walled_cube(comm, n, iterations);
    let mut ids = Vec::new();
    comm.all_gather(
        &mine.ids.iter().map(|&i| i as f64).collect::<Vec<_>>(),
        &mut ids,
    );
    let mut pos = Vec::new();
    comm.all_gather(
        &mine.pos.iter().flat_map(|p| p.0).collect::<Vec<_>>(),
        &mut pos,
    );
    let gathered = CubeShift {
        history: mine.history.clone(),
        ids: ids.iter().map(|&i| i as usize).collect(),
        pos: pos
            .chunks_exact(3)
            .map(|c| Vector([c[0], c[1], c[2]]))
            .collect(),
        halo: mine.halo,
        newton: mine.newton,
        load: mine.load.clone(),
        pairs: mine.pairs,
    };
    assert_eq!(gathered.ids.len(), n * n * n, "every particle owned once");
    let pairs: usize = mine.load.iter().map(|l| l.pairs).sum();
    assert_eq!(
        pairs, serial.pairs,
        "the ranks' pairs add up to the one rank's"
    );
    let (dh, dp) = cube_difference(&serial, &[gathered], 1.0 / n as f64);
    assert!(dh < 1e-10, "L∞ history differs by {dh:e}");
    assert!(dp < 1e-10, "positions differ by {dp:e} Δ");
    if comm.rank() == 0 {
        println!(
            "mpi: walled cube {} particles, {iterations} Newton iterations, L∞ {:.4} -> {:.4}; \
             N ranks against one: L∞ history {dh:.1e} (relative), positions {dp:.1e} Δ; halo of rank 0 {}",
            n * n * n,
            serial.history[0],
            serial.history[iterations],
            mine.halo
        );
    }
}

fn bits_equal(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(p, q)| p.to_bits() == q.to_bits())
}
