//! The parallel BiCGSTAB of the paper's Algorithm 1 (van der Vorst 1992).
//!
//! Differences from the algorithm as printed, all deliberate:
//! - **Line 8 misprint fixed**: the printed `β = (ρ − α)/(ρ_old ω)` is a misprint; this is
//!   van der Vorst's `β = (ρ/ρ_old)(α/ω)`.
//! - **Relative tolerance**: convergence is `‖s‖ ≤ tol·‖b‖` (line 15) and `‖r‖ ≤ tol·‖b‖`
//!   (line 24) instead of the printed absolute `‖s‖ < tol`. This is our choice, so that the
//!   tolerance means the same at every resolution and system size. The L-NIIPS caller scales
//!   the unknowns as `δr/Δ` and the right-hand side as `h∇C`, so both are O(1) quantities.
//! - The loop makes at most `max_iter` passes (the printed `for i = 0 to maxIter` reads as
//!   `maxIter + 1`), and breakdowns and non-finite values are reported, not hidden.
//!
//! Distributed form as in Algorithm 1: `x`, `b` and every work vector hold this rank's rows
//! only; every dot product is summed over ranks with [`Communicator::all_reduce_sum`], and
//! before each product [`LinOp::gather`] builds the vector the product reads (the whole vector
//! for Algorithm 1's `AllGather`, the local part and its halo for [`super::HaloCsr`]).
//! Reductions are fused where the algorithm allows: the two of `ω` in one call, and `‖r‖`
//! with the next pass's `ρ = r̂ᵀr` (both read the same `r`; the first `ρ = bᵀb` is `‖b‖²`):
//! four per pass instead of Algorithm 1's six, with the same values bit for bit. Local dot
//! products are summed in chunks of fixed size, in a fixed order, so the result does not
//! depend on the number of threads.

use rayon::prelude::*;

use super::LinOp;
use crate::parallel::Communicator;

/// Solver settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// Relative tolerance: converged when the residual norm is at most `tol · ‖b‖`.
    pub tol: f64,
    /// Maximum number of iterations (loop passes of Algorithm 1).
    pub max_iter: usize,
    /// After `max_iter` passes without convergence, leave in `x` the iterate of least
    /// residual seen (`x₀ = 0` included) instead of the last one. BiCGSTAB's residual is not
    /// monotone: on the Pelton bucket's systems the last iterate's residual reached 798 ‖b‖
    /// while earlier ones were below ‖b‖. A converged solve is the same either way (its
    /// iterate is the least). Algorithm 1 returns the last (`false`, default: on the bucket
    /// the best iterate halved the median residual and left `L∞(∇C)` where it was,
    /// docs/validation.md).
    pub keep_best: bool,
}

impl Default for Params {
    /// The paper's Algorithm 1: `tol = 0.01`, `maxIter = 100`, the last iterate.
    fn default() -> Self {
        Params {
            tol: 0.01,
            max_iter: 100,
            keep_best: false,
        }
    }
}

/// What a solve did.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Info {
    /// Loop passes made (Algorithm 1's `i`, counted from 1; 0 when `b = 0`).
    pub iterations: usize,
    /// Final relative residual `‖r‖/‖b‖` of the recurrence (`‖s‖/‖b‖` on an early exit at
    /// line 15; 0 when `b = 0`).
    pub residual: f64,
    /// `‖b‖`, the norm of the initial residual for `x₀ = 0`.
    pub initial_residual: f64,
    /// Operator applications (two per full pass, one on an exit at line 15).
    pub matvecs: usize,
}

/// Why a solve failed. `x` holds the last finite iterate, or for [`Error::NoConvergence`] with
/// [`Params::keep_best`] the least-residual one (for [`Error::NoConvergence`] and
/// [`Error::Breakdown`] the caller may still use it; the residual it reached is in the `info`).
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum Error {
    /// A quantity the next step divides by is exactly zero.
    #[error("BiCGSTAB breakdown in iteration {iteration}: {quantity} = 0 (relative residual {})", info.residual)]
    Breakdown {
        /// The loop pass (from 1) in which it happened.
        iteration: usize,
        /// `"rho"` (`ρ = r̂ᵀr`), `"rhat_v"` (`r̂ᵀv`), `"t_t"` (`tᵀt` with `s` not converged)
        /// or `"omega"` (`ω = tᵀs/tᵀt`).
        quantity: &'static str,
        /// State at the breakdown.
        info: Info,
    },
    /// `max_iter` passes without reaching the tolerance.
    #[error("BiCGSTAB did not converge in {} iterations (relative residual {})", info.iterations, info.residual)]
    NoConvergence {
        /// State after the last pass.
        info: Info,
    },
    /// A NaN or infinity appeared in `b` or in a reduced quantity.
    #[error("BiCGSTAB met a non-finite value in iteration {iteration}")]
    NonFinite {
        /// The loop pass (from 1; 0 for the right-hand side) in which it appeared.
        iteration: usize,
        /// State before it appeared.
        info: Info,
    },
}

/// Chunk length of the local dot products and vector updates: fixed, so that the summation
/// order (and hence every bit of the result) is independent of the thread count.
const CHUNK: usize = 4096;

fn dot_serial(a: &[f64], b: &[f64]) -> f64 {
    let mut s = 0.0;
    for (x, y) in a.iter().zip(b) {
        s += x * y;
    }
    s
}

/// Local `aᵀb`: chunk sums in parallel, then added in chunk order.
fn dot_local(a: &[f64], b: &[f64]) -> f64 {
    let partial: Vec<f64> = a
        .par_chunks(CHUNK)
        .zip(b.par_chunks(CHUNK))
        .map(|(a, b)| dot_serial(a, b))
        .collect();
    partial.iter().sum()
}

/// Local `(aᵀb, aᵀc)` in one pass, each in the same fixed order as [`dot_local`].
fn dot2_local(a: &[f64], b: &[f64], c: &[f64]) -> [f64; 2] {
    let partial: Vec<[f64; 2]> = a
        .par_chunks(CHUNK)
        .zip(b.par_chunks(CHUNK))
        .zip(c.par_chunks(CHUNK))
        .map(|((a, b), c)| {
            let mut ab = 0.0;
            let mut ac = 0.0;
            for ((x, y), z) in a.iter().zip(b).zip(c) {
                ab += x * y;
                ac += x * z;
            }
            [ab, ac]
        })
        .collect();
    partial
        .iter()
        .fold([0.0, 0.0], |a, p| [a[0] + p[0], a[1] + p[1]])
}

/// Global `aᵀb`.
fn dot(comm: &dyn Communicator, a: &[f64], b: &[f64]) -> f64 {
    let mut v = [dot_local(a, b)];
    comm.all_reduce_sum(&mut v);
    v[0]
}

/// `out[k] = f(k-th elements)` over three equal-length slices, threaded in fixed chunks.
fn zip3(out: &mut [f64], a: &[f64], b: &[f64], f: impl Fn(f64, f64, f64) -> f64 + Sync) {
    out.par_iter_mut()
        .with_min_len(CHUNK)
        .zip(a.par_iter())
        .zip(b.par_iter())
        .for_each(|((o, &a), &b)| *o = f(*o, a, b));
}

/// Solves `A x = b` with BiCGSTAB (paper Algorithm 1, van der Vorst 1992), starting from
/// `x₀ = 0` (whatever `x` holds on entry is overwritten).
///
/// `op` holds this rank's rows; `b` and `x` have `op.nrows()` entries; the vector that
/// `op.apply` reads (`op.ncols()` entries) is built by `op.gather` before each product. Convergence is relative, `‖s‖ ≤ tol·‖b‖` or `‖r‖ ≤ tol·‖b‖` (see the module
/// docs for why). `b = 0` returns `x = 0` after 0 iterations.
///
/// Every rank takes the same branches, because every decision is made on reduced values.
///
/// # Errors
/// [`Error::Breakdown`] when `ρ`, `r̂ᵀv`, `tᵀt` (with `s` not yet converged) or `ω` is zero;
/// [`Error::NonFinite`] when a reduced quantity is NaN or infinite; [`Error::NoConvergence`]
/// after `max_iter` passes. In all three `x` keeps the last finite iterate, except that with
/// `keep_best` an unconverged solve leaves the least-residual one (its residual in `info`).
///
/// # Panics
/// If `b` or `x` does not have `op.nrows()` entries, or the gathered vector does not have
/// `op.ncols()` entries.
pub fn bicgstab(
    op: &dyn LinOp,
    b: &[f64],
    x: &mut [f64],
    params: &Params,
    comm: &dyn Communicator,
) -> Result<Info, Error> {
    let n = op.nrows();
    assert_eq!(b.len(), n, "bicgstab: b has the wrong length");
    assert_eq!(x.len(), n, "bicgstab: x has the wrong length");

    // Lines 1–4 with x₀ = 0: r₀ = b, r̂ = r₀, p₀ = r₀, v₀ = 0, ρ_old = α = ω = 1.
    x.fill(0.0);
    let mut info = Info {
        iterations: 0,
        residual: 1.0,
        initial_residual: 0.0,
        matvecs: 0,
    };
    let bb = dot(comm, b, b);
    let bnorm = bb.sqrt();
    info.initial_residual = bnorm;
    if !bnorm.is_finite() {
        return Err(Error::NonFinite { iteration: 0, info });
    }
    if bnorm == 0.0 {
        info.residual = 0.0;
        return Ok(info);
    }
    let target = params.tol * bnorm;

    let mut r = b.to_vec();
    let rhat = b.to_vec();
    let mut p = b.to_vec();
    let mut v = vec![0.0; n];
    let mut s = vec![0.0; n];
    let mut t = vec![0.0; n];
    let mut global = Vec::with_capacity(op.ncols());
    let (mut rho_old, mut alpha, mut omega) = (1.0f64, 1.0f64, 1.0f64);
    // Line 6's ρ = r̂ᵀr of the first pass: r̂ = r = b.
    let mut rho = bb;
    // The least residual of a full pass so far and its iterate (`None`: `x₀ = 0`).
    let mut best = (bnorm, None::<Vec<f64>>);

    let mut gather_apply = |local: &[f64], out: &mut [f64], info: &mut Info| {
        op.gather(comm, local, &mut global);
        assert_eq!(
            global.len(),
            op.ncols(),
            "bicgstab: gathered vector has the wrong length"
        );
        op.apply(&global, out);
        info.matvecs += 1;
    };

    for i in 0..params.max_iter {
        let iteration = i + 1;
        // Line 6 (ρ reduced with ‖r‖ at the end of the previous pass).
        if !rho.is_finite() {
            return Err(Error::NonFinite { iteration, info });
        }
        if rho == 0.0 {
            info.iterations = iteration;
            return Err(Error::Breakdown {
                iteration,
                quantity: "rho",
                info,
            });
        }
        // Lines 7–10, with the misprint of line 8 fixed.
        if i > 0 {
            let beta = (rho / rho_old) * (alpha / omega);
            zip3(&mut p, &r, &v, |p, r, v| r + beta * (p - omega * v));
        }
        // Lines 11–13.
        gather_apply(&p, &mut v, &mut info);
        let rhat_v = dot(comm, &rhat, &v);
        if !rhat_v.is_finite() {
            return Err(Error::NonFinite { iteration, info });
        }
        if rhat_v == 0.0 {
            info.iterations = iteration;
            return Err(Error::Breakdown {
                iteration,
                quantity: "rhat_v",
                info,
            });
        }
        alpha = rho / rhat_v;
        // Lines 14–18.
        zip3(&mut s, &r, &v, |_, r, v| r - alpha * v);
        let snorm = dot(comm, &s, &s).sqrt();
        if !snorm.is_finite() || !alpha.is_finite() {
            return Err(Error::NonFinite { iteration, info });
        }
        info.iterations = iteration;
        if snorm <= target {
            zip3(x, &p, &p, |x, p, _| x + alpha * p);
            info.residual = snorm / bnorm;
            return Ok(info);
        }
        // Lines 19–21; the two reductions of ω in one call.
        gather_apply(&s, &mut t, &mut info);
        let mut ts_tt = dot2_local(&t, &s, &t);
        comm.all_reduce_sum(&mut ts_tt);
        let [ts, tt] = ts_tt;
        if !ts.is_finite() || !tt.is_finite() {
            return Err(Error::NonFinite { iteration, info });
        }
        if tt == 0.0 {
            return Err(Error::Breakdown {
                iteration,
                quantity: "t_t",
                info,
            });
        }
        omega = ts / tt;
        if omega == 0.0 {
            // r_{i+1} = s: keep the half step, whose residual is s.
            zip3(x, &p, &p, |x, p, _| x + alpha * p);
            info.residual = snorm / bnorm;
            return Err(Error::Breakdown {
                iteration,
                quantity: "omega",
                info,
            });
        }
        // Lines 22–26.
        zip3(x, &p, &s, |x, p, s| x + alpha * p + omega * s);
        zip3(&mut r, &s, &t, |_, s, t| s - omega * t);
        // ‖r‖ and the next pass's ρ = r̂ᵀr in one reduction.
        let mut rr_rhat_r = dot2_local(&r, &r, &rhat);
        comm.all_reduce_sum(&mut rr_rhat_r);
        let rnorm = rr_rhat_r[0].sqrt();
        if !rnorm.is_finite() {
            return Err(Error::NonFinite { iteration, info });
        }
        info.residual = rnorm / bnorm;
        if rnorm <= target {
            return Ok(info);
        }
        if params.keep_best && rnorm < best.0 {
            best.0 = rnorm;
            match &mut best.1 {
                Some(v) => v.copy_from_slice(x),
                None => best.1 = Some(x.to_vec()),
            }
        }
        // Line 27.
        rho_old = rho;
        rho = rr_rhat_r[1];
    }
    if params.keep_best && best.0 < info.residual * bnorm {
        match &best.1 {
            Some(v) => x.copy_from_slice(v),
            None => x.fill(0.0),
        }
        info.residual = best.0 / bnorm;
    }
    Err(Error::NoConvergence { info })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::test_util::{dense_solve, norm, random_matrix, random_vec};
    use crate::linalg::{BlockCsr, HaloCsr};
    use crate::parallel::{on_thread_ranks, with_threads, Communicator, SerialComm};

    /// Block rows `lo..hi` of `a`, columns kept global (a rank's part of Algorithm 1's matrix).
    fn rows_of<const D: usize>(a: &BlockCsr<D>, lo: usize, hi: usize) -> BlockCsr<D> {
        let rs = a.row_start();
        let (k0, k1) = (rs[lo], rs[hi]);
        BlockCsr::<D>::from_parts(
            rs[lo..=hi].iter().map(|k| k - k0).collect(),
            a.cols()[k0..k1].to_vec(),
            a.blocks()[k0..k1].to_vec(),
            a.nblock_cols(),
        )
        .unwrap()
    }

    fn rel_err(x: &[f64], y: &[f64]) -> f64 {
        let d: Vec<f64> = x.iter().zip(y).map(|(a, b)| a - b).collect();
        norm(&d) / norm(y)
    }

    /// ‖b − A x‖/‖b‖ computed directly.
    fn residual_of<const D: usize>(a: &BlockCsr<D>, b: &[f64], x: &[f64]) -> f64 {
        let mut ax = vec![0.0; b.len()];
        a.apply(x, &mut ax);
        let r: Vec<f64> = b.iter().zip(&ax).map(|(b, ax)| b - ax).collect();
        norm(&r) / norm(b)
    }

    fn matches_direct<const D: usize>(seed: u64) -> Info {
        let a = random_matrix::<D>(30, 3, 1.0, seed);
        let b = random_vec(a.nrows(), seed + 1);
        let exact = dense_solve(&a.to_dense(), &b);
        let mut x = vec![f64::NAN; a.nrows()];
        let params = Params {
            tol: 1e-10,
            max_iter: 200,
            ..Default::default()
        };
        let info = bicgstab(&a, &b, &mut x, &params, &SerialComm).unwrap();
        assert!(rel_err(&x, &exact) < 1e-8, "{}", rel_err(&x, &exact));
        assert!(info.residual <= 1e-10);
        assert!((info.initial_residual - norm(&b)).abs() <= 1e-14 * norm(&b));
        assert!(info.iterations >= 1);
        assert!(info.matvecs <= 2 * info.iterations && info.matvecs >= 2 * info.iterations - 1);
        // The recurrence's residual is the true one (up to rounding).
        assert!(residual_of(&a, &b, &x) < 1e-9);
        info
    }

    #[test]
    fn matches_direct_solve_2x2_blocks() {
        for seed in [1, 2, 3] {
            matches_direct::<2>(seed);
        }
    }

    #[test]
    fn matches_direct_solve_3x3_blocks() {
        for seed in [4, 5, 6] {
            matches_direct::<3>(seed);
        }
    }

    #[test]
    fn default_tolerance_is_relative_and_met() {
        assert_eq!(
            Params::default(),
            Params {
                tol: 0.01,
                max_iter: 100,
                keep_best: false,
            }
        );
        for scale in [1e-6, 1.0, 1e6] {
            let a = random_matrix::<3>(30, 3, 1.0, 8);
            let b: Vec<f64> = random_vec(a.nrows(), 9).iter().map(|v| v * scale).collect();
            let mut x = vec![0.0; a.nrows()];
            let info = bicgstab(&a, &b, &mut x, &Params::default(), &SerialComm).unwrap();
            assert!(info.iterations >= 1);
            assert!(info.residual <= 0.01, "{}", info.residual);
            assert!(residual_of(&a, &b, &x) <= 0.01 * (1.0 + 1e-10));
            assert!(
                (info.initial_residual / (scale * norm(&random_vec(90, 9))) - 1.0).abs() < 1e-12
            );
        }
    }

    /// van der Vorst's β on non-symmetric systems far from diagonal dominance (dominance 0.3,
    /// so the non-symmetric off-diagonal part matters; 80 unknowns): converges to 1e-10 within
    /// n = 80 passes (48–55 observed) and agrees with the direct solve. With the misprinted
    /// β = (ρ − α)/(ρ_old ω) the same systems took 289 and 492 passes or overflowed to NaN.
    #[test]
    fn fixed_beta_converges_on_nonsymmetric_system() {
        for seed in [77, 78, 79] {
            let a = random_matrix::<2>(40, 4, 0.3, seed);
            let dense = a.to_dense();
            let n = a.nrows();
            let asym: f64 = (0..n)
                .flat_map(|i| (0..n).map(move |j| (i, j)))
                .map(|(i, j)| (dense[i * n + j] - dense[j * n + i]).abs())
                .fold(0.0, f64::max);
            assert!(asym > 0.5, "test matrix should be clearly non-symmetric");
            let b = random_vec(n, seed + 1);
            let exact = dense_solve(&dense, &b);
            let mut x = vec![0.0; n];
            let params = Params {
                tol: 1e-10,
                max_iter: n,
                ..Default::default()
            };
            let info = bicgstab(&a, &b, &mut x, &params, &SerialComm)
                .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
            assert!(rel_err(&x, &exact) < 1e-7, "{}", rel_err(&x, &exact));
            assert!(residual_of(&a, &b, &x) < 1e-9);
            assert!(info.iterations > 10, "{info:?}");
        }
    }

    #[test]
    fn zero_rhs_returns_zero() {
        let a = random_matrix::<2>(10, 2, 1.0, 3);
        let b = vec![0.0; a.nrows()];
        let mut x = vec![7.0; a.nrows()];
        let info = bicgstab(&a, &b, &mut x, &Params::default(), &SerialComm).unwrap();
        assert_eq!(info, Info::default());
        assert!(x.iter().all(|&v| v == 0.0));
    }

    #[test]
    fn zero_operator_is_breakdown() {
        let a = BlockCsr::<3>::from_parts(vec![0; 11], vec![], vec![], 10).unwrap();
        let b = random_vec(30, 1);
        let mut x = vec![1.0; 30];
        let err = bicgstab(&a, &b, &mut x, &Params::default(), &SerialComm).unwrap_err();
        match err {
            Error::Breakdown {
                iteration,
                quantity,
                ref info,
            } => {
                assert_eq!((iteration, quantity), (1, "rhat_v"));
                assert_eq!(info.matvecs, 1);
                assert_eq!(info.residual, 1.0);
            }
            e => panic!("expected a breakdown, got {e:?}"),
        }
        assert!(x.iter().all(|&v| v == 0.0));
    }

    /// A singular operator: A = diag(1, 0), b = (1, 1). Pass 1: v = (1, 0), α = 2,
    /// s = (−1, 1), t = (−1, 0), ω = 1, x = (1, 3), r = (0, 1). Pass 2: ρ = 1, β = 1,
    /// p = (0, 2), v = A p = 0, so r̂ᵀv = 0: a breakdown, reported with the residual reached.
    #[test]
    fn singular_operator_is_breakdown() {
        let mut blk = crate::math::Matrix::<2>::ZERO;
        blk.0[0][0] = 1.0;
        let a = BlockCsr::<2>::from_parts(vec![0, 1], vec![0], vec![blk], 1).unwrap();
        let b = vec![1.0, 1.0];
        let mut x = vec![0.0; 2];
        let err = bicgstab(&a, &b, &mut x, &Params::default(), &SerialComm).unwrap_err();
        let Error::Breakdown {
            iteration,
            quantity,
            info,
        } = err
        else {
            panic!("expected a breakdown, got {err:?}");
        };
        assert_eq!((iteration, quantity), (2, "rhat_v"));
        assert_eq!(info.matvecs, 3);
        assert!((info.residual - 1.0 / 2f64.sqrt()).abs() < 1e-15);
        assert_eq!(x, vec![1.0, 3.0]);
    }

    #[test]
    fn max_iter_one_is_no_convergence_with_info() {
        let a = random_matrix::<3>(30, 3, 0.3, 12);
        let b = random_vec(a.nrows(), 13);
        let mut x = vec![0.0; a.nrows()];
        let params = Params {
            tol: 1e-12,
            max_iter: 1,
            ..Default::default()
        };
        let err = bicgstab(&a, &b, &mut x, &params, &SerialComm).unwrap_err();
        let Error::NoConvergence { info } = err else {
            panic!("expected NoConvergence, got {err:?}");
        };
        assert_eq!(info.iterations, 1);
        assert_eq!(info.matvecs, 2);
        assert!(info.residual > 1e-12 && info.residual < 1.0, "{info:?}");
        assert_eq!(info.initial_residual, norm(&b));
        // x is the iterate reached, and info.residual is its residual.
        assert!((residual_of(&a, &b, &x) - info.residual).abs() < 1e-12);
    }

    /// An unconverged solve with `keep_best` leaves the least-residual iterate: its true
    /// residual is the one reported, never above ‖b‖ (`x₀ = 0`) nor above the last
    /// iterate's, and strictly below the last one on some of these indefinite systems.
    #[test]
    fn an_unconverged_solve_keeps_its_best_iterate() {
        let mut strictly = 0;
        for seed in 0..12 {
            let a = random_matrix::<3>(40, 4, 0.0, 100 + seed);
            let b = random_vec(a.nrows(), 200 + seed);
            let solve = |keep_best| {
                let params = Params {
                    tol: 1e-12,
                    max_iter: 15,
                    keep_best,
                };
                let mut x = vec![0.0; a.nrows()];
                match bicgstab(&a, &b, &mut x, &params, &SerialComm) {
                    Err(Error::NoConvergence { info }) => Some((x, info)),
                    _ => None,
                }
            };
            let (Some((xb, ib)), Some((xl, il))) = (solve(true), solve(false)) else {
                continue;
            };
            let (rb, rl) = (residual_of(&a, &b, &xb), residual_of(&a, &b, &xl));
            assert!(
                (rb - ib.residual).abs() <= 1e-9 * rb.max(1.0),
                "{rb} {ib:?}"
            );
            assert!(rb <= 1.0 + 1e-12 && rb <= rl * (1.0 + 1e-9), "{rb} {rl}");
            assert_eq!((ib.iterations, ib.matvecs), (il.iterations, il.matvecs));
            if rb < 0.5 * rl {
                strictly += 1;
            }
        }
        assert!(strictly > 0, "no system where the last iterate was worse");
    }

    #[test]
    fn non_finite_rhs_is_reported() {
        let a = random_matrix::<2>(5, 1, 1.0, 3);
        let mut b = random_vec(10, 4);
        b[3] = f64::NAN;
        let mut x = vec![0.0; 10];
        let err = bicgstab(&a, &b, &mut x, &Params::default(), &SerialComm).unwrap_err();
        assert!(
            matches!(err, Error::NonFinite { iteration: 0, .. }),
            "{err:?}"
        );
    }

    #[test]
    fn non_finite_operator_is_reported() {
        let mut a = random_matrix::<2>(5, 1, 1.0, 3);
        a.blocks_mut()[2].0[1][0] = f64::INFINITY;
        let b = random_vec(10, 4);
        let mut x = vec![0.0; 10];
        let err = bicgstab(&a, &b, &mut x, &Params::default(), &SerialComm).unwrap_err();
        assert!(
            matches!(err, Error::NonFinite { iteration: 1, .. }),
            "{err:?}"
        );
        assert!(x.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn bitwise_thread_independent() {
        // Longer than several CHUNKs so the chunked dot products really split.
        let a = random_matrix::<3>(6000, 4, 0.6, 31);
        let b = random_vec(a.nrows(), 32);
        let params = Params {
            tol: 1e-8,
            max_iter: 100,
            ..Default::default()
        };
        let run = |threads| {
            with_threads(threads, || {
                let mut x = vec![0.0; a.nrows()];
                let info = bicgstab(&a, &b, &mut x, &params, &SerialComm).unwrap();
                (x, info)
            })
        };
        let (x1, i1) = run(1);
        let (x3, i3) = run(3);
        assert_eq!(i1, i3);
        assert!(x1.iter().zip(&x3).all(|(a, b)| a.to_bits() == b.to_bits()));
        assert!(i1.iterations > 2);
    }

    /// Rows split over three "ranks" (threads): each holds its rows and reads the gathered
    /// vector. Same iterations as the serial solve and the same solution up to rounding.
    #[test]
    fn distributed_rows_match_serial() {
        const D: usize = 2;
        let a = random_matrix::<D>(30, 3, 0.8, 41);
        let b = random_vec(a.nrows(), 42);
        let params = Params {
            tol: 1e-10,
            max_iter: 100,
            ..Default::default()
        };
        let mut xs = vec![0.0; a.nrows()];
        let serial = bicgstab(&a, &b, &mut xs, &params, &SerialComm).unwrap();

        let splits = [0usize, 7, 19, 30];
        let results = on_thread_ranks(3, |comm| {
            let local = rows_of(&a, splits[comm.rank()], splits[comm.rank() + 1]);
            let bl = &b[splits[comm.rank()] * D..splits[comm.rank() + 1] * D];
            let mut x = vec![0.0; bl.len()];
            let info = bicgstab(&local, bl, &mut x, &params, comm).unwrap();
            (x, info)
        });
        let xd: Vec<f64> = results.iter().flat_map(|(x, _)| x.clone()).collect();
        for (_, info) in &results {
            assert_eq!(info.iterations, serial.iterations);
            assert_eq!(info.matvecs, serial.matvecs);
            assert!((info.residual - serial.residual).abs() <= 1e-6 * serial.residual);
        }
        assert!(rel_err(&xd, &xs) < 1e-12, "{}", rel_err(&xd, &xs));
    }

    /// The halo-only product gives the all-gather product's solve bit for bit (same local sums,
    /// same reductions), on uneven splits including an empty rank, in 2D and 3D.
    fn halo_matches_all_gather<const D: usize>() {
        let a = random_matrix::<D>(200, 5, 0.8, 51 + D as u64);
        let b = random_vec(a.nrows(), 52);
        let params = Params {
            tol: 1e-10,
            max_iter: 200,
            ..Default::default()
        };
        let mut xs = vec![0.0; a.nrows()];
        let serial = bicgstab(&a, &b, &mut xs, &params, &SerialComm).unwrap();
        let splits = [0usize, 61, 61, 140, 200];
        let results = on_thread_ranks(4, |comm| {
            let (lo, hi) = (splits[comm.rank()], splits[comm.rank() + 1]);
            let rows = rows_of(&a, lo, hi);
            let halo = HaloCsr::new(rows.clone(), comm).unwrap();
            let bl = &b[lo * D..hi * D];
            let mut xg = vec![0.0; bl.len()];
            let ig = bicgstab(&rows, bl, &mut xg, &params, comm).unwrap();
            let mut xh = vec![0.0; bl.len()];
            let ih = bicgstab(&halo, bl, &mut xh, &params, comm).unwrap();
            (xg, ig, xh, ih, halo.halo_len())
        });
        for (xg, ig, xh, ih, halo_len) in &results {
            assert_eq!(ig, ih);
            assert!(xg.iter().zip(xh).all(|(p, q)| p.to_bits() == q.to_bits()));
            assert_eq!(ig.iterations, serial.iterations);
            assert!(*halo_len < a.nblock_rows());
        }
        assert_eq!(results[1].4, 0, "the empty rank reads nothing");
        let xd: Vec<f64> = results.iter().flat_map(|r| r.0.clone()).collect();
        assert!(rel_err(&xd, &xs) < 1e-12, "{}", rel_err(&xd, &xs));
    }

    #[test]
    fn halo_product_matches_all_gather_2d() {
        halo_matches_all_gather::<2>();
    }

    #[test]
    fn halo_product_matches_all_gather_3d() {
        halo_matches_all_gather::<3>();
    }

    /// The rows' counts must add up to the columns: every rank gets the same error.
    #[test]
    fn halo_refuses_a_partition_that_misses_rows() {
        let a = random_matrix::<2>(20, 2, 1.0, 61);
        let errors = on_thread_ranks(2, |comm| {
            HaloCsr::new(rows_of(&a, comm.rank() * 5, comm.rank() * 5 + 5), comm).unwrap_err()
        });
        for e in errors {
            assert_eq!(
                e,
                crate::linalg::HaloError::Partition { rows: 10, cols: 20 }
            );
        }
    }
}
