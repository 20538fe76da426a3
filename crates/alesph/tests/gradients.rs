//! Convergence and exactness of the renormalised particle gradients.
//!
//! Smooth periodic fields are sampled on lattices of spacing `dx` filling the periodic unit
//! square (cube), with the Wendland C6 kernel, `h = 2dx` (support `4dx`) and the neighbour
//! radius equal to the support. The largest error of `∇ρ` and `∇v` (relative to the largest
//! exact gradient of the field) is measured at successive resolutions and the observed order
//! `log(e_k/e_{k+1}) / log 2` is asserted.
//!
//! - On the regular lattice the quadratic Taylor term of the field (even in `r_ij`, times the
//!   odd `∇W_ij`) cancels by symmetry, the leading error is the cubic term, `O(h²)`, and the
//!   observed order must be ≥ 1.8 (2 less a margin for the next term; measured 1.88–1.99 in
//!   2D, 1.91–1.92 in 3D).
//! - With positions perturbed by a fixed fraction of `dx` the error is only first order
//!   asymptotically: see [`perturbed_lattice_error_is_at_least_first_order_2d`] for the
//!   reason, the measured orders and the bound asserted.
//! - Renormalisation makes the gradient exact for linear fields on any distribution, boundary
//!   particles included, so that is checked on a perturbed non-periodic patch to 1e-10
//!   relative (what remains is rounding in `L⁻¹`; measured ≤ 1e-14).

mod support;

use alesph::cases::lattice;
use alesph::domain::Domain;
use alesph::kernel::{Kernel, WendlandC6};
use alesph::math::{Matrix, Vector};
use alesph::reconstruct::renormalised_gradients;
use std::f64::consts::PI;
use support::{neighbours, perturb, unit_box, XorShift64Star};

/// A scalar field (the density) and a vector field (the velocity) with exact gradients.
trait Fields<const D: usize> {
    fn rho(&self, x: Vector<D>) -> f64;
    fn grad_rho(&self, x: Vector<D>) -> Vector<D>;
    fn vel(&self, x: Vector<D>) -> Vector<D>;
    /// Row `a` is `∇v_a`.
    fn grad_vel(&self, x: Vector<D>) -> Matrix<D>;
}

/// Smooth 1-periodic fields on the unit square.
struct Periodic2;

impl Fields<2> for Periodic2 {
    fn rho(&self, x: Vector<2>) -> f64 {
        1.0 + 0.1 * (2.0 * PI * x[0]).sin() * (2.0 * PI * x[1]).cos()
    }
    fn grad_rho(&self, x: Vector<2>) -> Vector<2> {
        let (s0, c0) = (2.0 * PI * x[0]).sin_cos();
        let (s1, c1) = (2.0 * PI * x[1]).sin_cos();
        Vector([0.2 * PI * c0 * c1, -0.2 * PI * s0 * s1])
    }
    fn vel(&self, x: Vector<2>) -> Vector<2> {
        Vector([
            (2.0 * PI * x[0] + 0.3).sin() * (2.0 * PI * x[1]).cos(),
            (2.0 * PI * x[1] - 0.7).cos() + 0.5 * (4.0 * PI * x[0]).sin(),
        ])
    }
    fn grad_vel(&self, x: Vector<2>) -> Matrix<2> {
        let k = 2.0 * PI;
        let (sa, ca) = (k * x[0] + 0.3).sin_cos();
        let (s1, c1) = (k * x[1]).sin_cos();
        Matrix([
            [k * ca * c1, -k * sa * s1],
            [
                0.5 * 2.0 * k * (2.0 * k * x[0]).cos(),
                -k * (k * x[1] - 0.7).sin(),
            ],
        ])
    }
}

/// Smooth 1-periodic fields on the unit cube.
struct Periodic3;

impl Fields<3> for Periodic3 {
    fn rho(&self, x: Vector<3>) -> f64 {
        let k = 2.0 * PI;
        1.0 + 0.1 * (k * x[0]).sin() * (k * x[1]).cos() * (k * x[2] + 0.4).sin()
    }
    fn grad_rho(&self, x: Vector<3>) -> Vector<3> {
        let k = 2.0 * PI;
        let (s0, c0) = (k * x[0]).sin_cos();
        let (s1, c1) = (k * x[1]).sin_cos();
        let (s2, c2) = (k * x[2] + 0.4).sin_cos();
        Vector([
            0.1 * k * c0 * c1 * s2,
            -0.1 * k * s0 * s1 * s2,
            0.1 * k * s0 * c1 * c2,
        ])
    }
    fn vel(&self, x: Vector<3>) -> Vector<3> {
        let k = 2.0 * PI;
        Vector([
            (k * x[2] + 0.3).sin() + (k * x[1]).cos(),
            (k * x[0]).sin() * (k * x[2]).cos(),
            (k * x[1] - 0.2).sin() + 0.5 * (k * x[0]).cos(),
        ])
    }
    fn grad_vel(&self, x: Vector<3>) -> Matrix<3> {
        let k = 2.0 * PI;
        let (s0, c0) = (k * x[0]).sin_cos();
        let (s2, c2) = (k * x[2]).sin_cos();
        Matrix([
            [0.0, -k * (k * x[1]).sin(), k * (k * x[2] + 0.3).cos()],
            [k * c0 * c2, 0.0, -k * s0 * s2],
            [-0.5 * k * s0, k * (k * x[1] - 0.2).cos(), 0.0],
        ])
    }
}

/// An arbitrary linear field: `ρ = 2 + g·x`, `v = v0 + A x`.
struct Linear<const D: usize>;

impl<const D: usize> Linear<D> {
    fn g() -> Vector<D> {
        let mut g = Vector::ZERO;
        for a in 0..D {
            g.0[a] = 0.7 - 0.9 * a as f64;
        }
        g
    }
    fn a() -> Matrix<D> {
        let mut m = Matrix::ZERO;
        for a in 0..D {
            for b in 0..D {
                m.0[a][b] = (1.3 * (a * D + b) as f64 + 0.4).sin() * 3.0;
            }
        }
        m
    }
}

impl<const D: usize> Fields<D> for Linear<D> {
    fn rho(&self, x: Vector<D>) -> f64 {
        2.0 + Self::g().dot(&x)
    }
    fn grad_rho(&self, _x: Vector<D>) -> Vector<D> {
        Self::g()
    }
    fn vel(&self, x: Vector<D>) -> Vector<D> {
        Vector::splat(0.25) + Self::a().mul_vec(&x)
    }
    fn grad_vel(&self, _x: Vector<D>) -> Matrix<D> {
        Self::a()
    }
}

/// Largest gradient errors `(ρ, v)` over all particles, each relative to the largest exact
/// gradient of that field.
struct GradError {
    rho: f64,
    vel: f64,
    rms_rho: f64,
    rms_vel: f64,
}

fn gradient_errors<const D: usize>(
    domain: &Domain<D>,
    pos: &[Vector<D>],
    vol: f64,
    dx: f64,
    f: &impl Fields<D>,
) -> GradError {
    let kernel = WendlandC6::<D>::new(2.0 * dx);
    let radius = kernel.support();
    let nl = neighbours(domain, pos, radius);
    let n = pos.len();
    let vols = vec![vol; n];
    let rho: Vec<f64> = pos.iter().map(|x| f.rho(*x)).collect();
    let vel: Vec<Vector<D>> = pos.iter().map(|x| f.vel(*x)).collect();
    let mut grad_rho = vec![Vector::ZERO; n];
    let mut grad_vel = vec![Matrix::ZERO; n];
    renormalised_gradients(
        &nl,
        None,
        &kernel,
        &vols,
        &rho,
        &vel,
        &mut grad_rho,
        &mut grad_vel,
    );
    let (mut e_rho, mut e_vel, mut s_rho, mut s_vel) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let (mut q_rho, mut q_vel) = (0.0, 0.0);
    for i in 0..n {
        let gr = f.grad_rho(pos[i]);
        let gv = f.grad_vel(pos[i]);
        q_rho += (grad_rho[i] - gr).norm2();
        for a in 0..D {
            q_vel += (Vector(grad_vel[i].0[a]) - Vector(gv.0[a])).norm2();
        }
        e_rho = e_rho.max((grad_rho[i] - gr).max_abs());
        s_rho = s_rho.max(gr.max_abs());
        for a in 0..D {
            e_vel = e_vel.max((Vector(grad_vel[i].0[a]) - Vector(gv.0[a])).max_abs());
            s_vel = s_vel.max(Vector(gv.0[a]).max_abs());
        }
    }
    GradError {
        rho: e_rho / s_rho,
        vel: e_vel / s_vel,
        rms_rho: (q_rho / n as f64).sqrt() / s_rho,
        rms_vel: (q_vel / n as f64).sqrt() / s_vel,
    }
}

/// The lattice of spacing `dx` on `domain`, each position moved by up to `amp·dx` per
/// component (and wrapped back into the box).
fn perturbed_lattice<const D: usize>(
    domain: &Domain<D>,
    dx: f64,
    amp: f64,
    seed: u64,
) -> (Vec<Vector<D>>, f64) {
    let (mut pos, vol) = lattice(domain, dx).expect("lattice");
    let mut rng = XorShift64Star::new(seed);
    perturb(domain, &mut pos, || amp * dx * rng.symmetric());
    (pos, vol)
}

/// Errors at each spacing, and the observed orders `log(e_k/e_{k+1}) / log(dx_k/dx_{k+1})`.
fn convergence<const D: usize>(
    f: &impl Fields<D>,
    dxs: &[f64],
    amp: f64,
) -> (Vec<GradError>, Vec<(f64, f64)>) {
    let domain = unit_box::<D>(true);
    let errs: Vec<GradError> = dxs
        .iter()
        .map(|&dx| {
            let (pos, vol) = perturbed_lattice(&domain, dx, amp, 2024);
            gradient_errors(&domain, &pos, vol, dx, f)
        })
        .collect();
    let orders = (1..dxs.len())
        .map(|k| {
            let l = (dxs[k - 1] / dxs[k]).ln();
            (
                (errs[k - 1].rho / errs[k].rho).ln() / l,
                (errs[k - 1].vel / errs[k].vel).ln() / l,
            )
        })
        .collect();
    for (dx, e) in dxs.iter().zip(&errs) {
        eprintln!(
            "D={D} amp={amp} dx=1/{:.0}: max rel error grad rho {:.3e}, grad v {:.3e} rms {:.3e} {:.3e}",
            1.0 / dx,
            e.rho,
            e.vel, e.rms_rho, e.rms_vel
        );
    }
    eprintln!("D={D} amp={amp} orders (rho, v): {orders:?}");
    (errs, orders)
}

#[test]
fn regular_lattice_error_falls_like_dx_squared_2d() {
    let (errs, orders) = convergence::<2>(&Periodic2, &[1.0 / 20.0, 1.0 / 40.0, 1.0 / 80.0], 0.0);
    // Small but far above rounding, so that the orders measure truncation.
    assert!(errs.iter().all(|e| e.rho > 1e-8 && e.vel > 1e-8));
    assert!(errs[2].rho < 2e-2 && errs[2].vel < 2e-2);
    for (o_rho, o_vel) in orders {
        assert!(o_rho >= 1.8, "grad rho order {o_rho}");
        assert!(o_vel >= 1.8, "grad v order {o_vel}");
    }
}

/// Positions perturbed by up to ±0.05·dx per component, volumes kept at dx².
///
/// Renormalisation makes the gradient exact for linear fields only, so on a disordered
/// distribution the truncation error keeps the term `½ L⁻¹ Σ_j ω_j (r_ijᵀ H r_ij) ∇W_ij`
/// (H the Hessian of the field), which the symmetry of the regular lattice cancels. With
/// perturbations that scale with `dx` the disorder is the same at every resolution and
/// that term is `O(amp · dx)`: the error is `e_reg(dx) + O(amp · dx)`, second order while the
/// lattice term dominates, first order asymptotically. "At least as fast as Δ²" is
/// therefore not true here: at amp = 0.05 the measured max-norm orders over
/// dx = 1/20 → 1/40 → 1/80 are 1.93, 1.87 (∇ρ) and 1.85, 1.78 (∇v), and 1.40 / 1.53 then
/// 1.14 / 1.11 over 1/80 → 1/160 → 1/320. What first-order consistency guarantees, and
/// what is asserted, is an order ≥ 1 (here with the margin that the second-order lattice
/// term still gives); the first-order nature of the disorder term is checked by
/// [`disorder_error_is_first_order_and_proportional_to_the_perturbation_2d`].
#[test]
fn perturbed_lattice_error_is_at_least_first_order_2d() {
    let dxs = [1.0 / 20.0, 1.0 / 40.0, 1.0 / 80.0];
    let (errs, orders) = convergence::<2>(&Periodic2, &dxs, 0.05);
    assert!(errs[2].rho < 2e-2 && errs[2].vel < 2e-2);
    for (o_rho, o_vel) in orders {
        assert!(o_rho >= 1.0, "grad rho order {o_rho}");
        assert!(o_vel >= 1.0, "grad v order {o_vel}");
    }
}

/// The disorder part of the error, isolated in the RMS norm: the regular-lattice error is
/// deterministic and smooth, the disorder error is random and zero-mean, so their squares
/// add, `e_dis = √(e_pert² − e_reg²)`. It must be first order in dx (measured: 0.96–1.06
/// over dx = 1/40 → 1/80 → 1/160) and proportional to the perturbation amplitude (measured
/// ratio 1.9–2.0 between amp = 0.2 and 0.1). The bounds, order ≥ 0.8 and ratio in
/// [1.6, 2.4], leave room for the statistical scatter of one random draw.
#[test]
fn disorder_error_is_first_order_and_proportional_to_the_perturbation_2d() {
    let dxs = [1.0 / 40.0, 1.0 / 80.0, 1.0 / 160.0];
    let (reg, _) = convergence::<2>(&Periodic2, &dxs, 0.0);
    let dis = |amp: f64| -> Vec<(f64, f64)> {
        let (pert, _) = convergence::<2>(&Periodic2, &dxs, amp);
        pert.iter()
            .zip(&reg)
            .map(|(p, r)| {
                (
                    (p.rms_rho.powi(2) - r.rms_rho.powi(2)).max(0.0).sqrt(),
                    (p.rms_vel.powi(2) - r.rms_vel.powi(2)).max(0.0).sqrt(),
                )
            })
            .collect()
    };
    let (d1, d2) = (dis(0.1), dis(0.2));
    eprintln!("disorder RMS errors, amp 0.1: {d1:?}; amp 0.2: {d2:?}");
    for k in 1..dxs.len() {
        let l = (dxs[k - 1] / dxs[k]).ln();
        for d in [&d1, &d2] {
            let o_rho = (d[k - 1].0 / d[k].0).ln() / l;
            let o_vel = (d[k - 1].1 / d[k].1).ln() / l;
            eprintln!(
                "disorder order dx=1/{:.0}: rho {o_rho:.3}, v {o_vel:.3}",
                1.0 / dxs[k]
            );
            assert!(o_rho >= 0.8, "disorder grad rho order {o_rho}");
            assert!(o_vel >= 0.8, "disorder grad v order {o_vel}");
        }
    }
    for k in 0..dxs.len() {
        let (r_rho, r_vel) = (d2[k].0 / d1[k].0, d2[k].1 / d1[k].1);
        eprintln!(
            "amplitude ratio dx=1/{:.0}: rho {r_rho:.3}, v {r_vel:.3}",
            1.0 / dxs[k]
        );
        assert!((1.6..=2.4).contains(&r_rho), "grad rho ratio {r_rho}");
        assert!((1.6..=2.4).contains(&r_vel), "grad v ratio {r_vel}");
    }
}

#[test]
fn regular_lattice_error_falls_like_dx_squared_3d() {
    // h = 2dx needs 1 ≥ 3·4dx on a periodic axis, so dx = 1/10 is not allowed
    // (PeriodicAxisTooShort); dx = 1/12 is, but is pre-asymptotic (order 1.77 for ∇v
    // from 1/12 to 1/16), hence 1/16 and 1/32.
    let (errs, orders) = convergence::<3>(&Periodic3, &[1.0 / 16.0, 1.0 / 32.0], 0.0);
    assert!(errs.iter().all(|e| e.rho > 1e-8 && e.vel > 1e-8));
    assert!(errs[1].rho < 5e-2 && errs[1].vel < 5e-2);
    for (o_rho, o_vel) in orders {
        assert!(o_rho >= 1.8, "grad rho order {o_rho}");
        assert!(o_vel >= 1.8, "grad v order {o_vel}");
    }
}

/// Linear fields on a perturbed (±0.2·dx), non-periodic patch: every particle, edges and
/// corners included, gets the exact gradient.
fn check_linear_exact<const D: usize>(dx: f64) {
    let domain = unit_box::<D>(false);
    let (pos, vol) = perturbed_lattice(&domain, dx, 0.2, 77);
    let e = gradient_errors(&domain, &pos, vol, dx, &Linear::<D>);
    eprintln!(
        "D={D} linear: max rel error grad rho {:.3e}, grad v {:.3e}",
        e.rho, e.vel
    );
    assert!(e.rho < 1e-10, "grad rho relative error {}", e.rho);
    assert!(e.vel < 1e-10, "grad v relative error {}", e.vel);
}

#[test]
fn linear_fields_are_exact_on_a_perturbed_open_patch() {
    check_linear_exact::<2>(1.0 / 25.0);
    check_linear_exact::<3>(1.0 / 10.0);
}
