//! Solid walls by the boundary-integral method: the geometry, the identity of METHOD.md §1 near
//! a flat wall and in a corner (2D and 3D), gradients of linear fields next to walls, the
//! shifting matrix with wall terms against finite differences of ∇C, the ACS test 3 of
//! METHOD.md §4, motion laws, and end-to-end runs (fluid at rest, a violent impact, the coarse
//! moving square, the walled cube).

use alesph::domain::Domain;
use alesph::kernel::{Kernel, WendlandC6};
use alesph::math::{Matrix, Vector};
use alesph::neighbors::{CellGrid, NeighborList, WallList};
use alesph::particles::Particles;
use alesph::reconstruct::renormalised_gradients;
use alesph::shifting::{
    advection_correction, assemble, concentration_gradient, AcsVolume, MatrixChoice,
};
use alesph::walls::{self, Law, Motion, Slip, WallGroup, Walls};

/// The unit box filled with a cell-centred lattice of `n^D` particles and closed by walls.
fn unit_tank<const D: usize>(n: usize) -> (Domain<D>, Vec<Vector<D>>, f64, Walls<D>) {
    let domain = Domain {
        lo: Vector::ZERO,
        hi: Vector::splat(1.0),
        periodic: [false; D],
    };
    let dx = 1.0 / n as f64;
    let (pos, vol) = alesph::cases::lattice(&domain, dx).unwrap();
    let mut w = Walls::default();
    let elements: Vec<walls::Element<D>> = if D == 2 {
        walls::box_2d(Vector([0.0, 0.0]), Vector([1.0, 1.0]), true, dx)
            .into_iter()
            .map(|e| lift(&e.pos.0, &e.normal.0, e.area))
            .collect()
    } else {
        walls::box_3d(Vector::splat(0.0), Vector::splat(1.0), true, dx)
            .into_iter()
            .map(|e| lift(&e.pos.0, &e.normal.0, e.area))
            .collect()
    };
    w.add_group(
        WallGroup {
            name: "tank".into(),
            motion: Motion::Fixed,
            slip: Slip::NoSlip,
        },
        &elements,
    );
    (domain, pos, vol, w)
}

fn lift<const D: usize>(p: &[f64], n: &[f64], area: f64) -> walls::Element<D> {
    let (mut a, mut b) = (Vector::ZERO, Vector::ZERO);
    a.0.copy_from_slice(&p[..D]);
    b.0.copy_from_slice(&n[..D]);
    walls::Element {
        pos: a,
        normal: b,
        area,
    }
}

fn lists<const D: usize>(
    domain: &Domain<D>,
    pos: &[Vector<D>],
    w: &Walls<D>,
    support: f64,
) -> (NeighborList<D>, WallList<D>) {
    let grid = CellGrid::build(domain, pos, support).unwrap();
    let nl = NeighborList::build(&grid, domain, pos, support);
    let wl = WallList::build(domain, pos, &w.pos, support).unwrap();
    (nl, wl)
}

#[test]
fn closed_surfaces_have_zero_net_normal_and_exact_area() {
    let e = walls::box_2d(Vector([0.0, 0.0]), Vector([10.0, 5.0]), true, 0.3);
    let area: f64 = e.iter().map(|e| e.area).sum();
    let net = e
        .iter()
        .fold(Vector::<2>::ZERO, |s, e| s + e.normal * e.area);
    assert!(
        (area - 30.0).abs() < 1e-12 && net.norm() < 1e-12,
        "{area} {net:?}"
    );
    // Tank normals point out of the fluid: at the bottom, −y.
    let bottom = e.iter().find(|e| e.pos.0[1] == 0.0).unwrap();
    assert_eq!(bottom.normal.0, [0.0, -1.0]);
    // An obstacle's normals point into it.
    let o = walls::box_2d(Vector([1.0, 2.0]), Vector([2.0, 3.0]), false, 0.1);
    let left = o.iter().find(|e| e.pos.0[0] == 1.0).unwrap();
    assert_eq!(left.normal.0, [1.0, 0.0]);
    let e = walls::box_3d(Vector([0.0; 3]), Vector([1.0, 2.0, 3.0]), true, 0.25);
    let area: f64 = e.iter().map(|e| e.area).sum();
    let net = e
        .iter()
        .fold(Vector::<3>::ZERO, |s, e| s + e.normal * e.area);
    assert!(
        (area - 22.0).abs() < 1e-12 && net.norm() < 1e-12,
        "{area} {net:?}"
    );
    // A triangle fanned from a planar square: exact area, unit normal out of the fluid.
    let sq = [
        Vector([0.0, 0.0, 0.0]),
        Vector([1.0, 0.0, 0.0]),
        Vector([1.0, 1.0, 0.0]),
        Vector([0.0, 1.0, 0.0]),
    ];
    let p = walls::planar_polygon(&sq, 0.1).unwrap();
    let area: f64 = p.iter().map(|e| e.area).sum();
    assert!((area - 1.0).abs() < 1e-12, "{area}");
    assert!(p.iter().all(|e| e.normal.0 == [0.0, 0.0, -1.0]));
    assert!(p.iter().all(|e| e.area <= 0.1 * 0.1));
    assert!(walls::planar_polygon(&sq[..2], 0.1).is_none());
}

/// `h|Σ_j ω_j ∇W_ij + Σ_k s_k W_ik n_k|` over the particles near walls, and the same without
/// the wall terms.
fn identity_error<const D: usize>(n: usize, h_over_dx: f64) -> (f64, f64, Vec<Vector<D>>) {
    let (domain, pos, vol, w) = unit_tank::<D>(n);
    let k = WendlandC6::<D>::new(h_over_dx / n as f64);
    let (nl, wl) = lists(&domain, &pos, &w, k.support());
    let vols = vec![vol; pos.len()];
    let mut g = vec![Vector::ZERO; pos.len()];
    concentration_gradient(&nl, Some((&wl, &w)), &k, &vols, &mut g);
    let mut g0 = vec![Vector::ZERO; pos.len()];
    concentration_gradient(&nl, None, &k, &vols, &mut g0);
    let h = k.h();
    let with = g.iter().map(|v| h * v.norm()).fold(0.0, f64::max);
    let without = g0.iter().map(|v| h * v.norm()).fold(0.0, f64::max);
    (with, without, pos)
}

#[test]
fn boundary_integral_identity_holds_at_flat_walls_and_corners() {
    // The wall terms close the truncated kernel sums up to the quadrature defect of a
    // cell-centred lattice against face-centred elements: a function of h/Δ alone (the same
    // at two resolutions), decreasing as h/Δ grows, and 18–23 times smaller than the O(1)
    // defect without walls. Its size at h = 2Δ (0.038 in 2D, 0.047 in 3D, largest at the first
    // row and in corners) is above the L-NIIPS threshold: walled cases are relaxed before
    // t = 0 (`initial.relax`), and the cube test's floor comes from here.
    let (w2a, wo2, _) = identity_error::<2>(24, 2.0);
    let (w2b, _, _) = identity_error::<2>(48, 2.0);
    let (w2c, _, _) = identity_error::<2>(24, 3.0);
    let (w3a, wo3, _) = identity_error::<3>(12, 2.0);
    let (w3b, _, _) = identity_error::<3>(16, 2.0);
    let (w3c, _, _) = identity_error::<3>(12, 3.0);
    eprintln!("2D: {w2a:.3e} {w2b:.3e} (h = 3Δ: {w2c:.3e}), without walls {wo2:.3e}");
    eprintln!("3D: {w3a:.3e} {w3b:.3e} (h = 3Δ: {w3c:.3e}), without walls {wo3:.3e}");
    for (a, b, c, wo) in [(w2a, w2b, w2c, wo2), (w3a, w3b, w3c, wo3)] {
        assert!(a < 0.05, "defect {a}");
        assert!((a - b).abs() < 1e-9, "not resolution independent: {a} {b}");
        assert!(c < a / 1.5, "does not fall with h/Δ: {a} → {c}");
        assert!(wo > 15.0 * a, "walls do not close the sums: {wo} vs {a}");
    }
}

/// A linear field `φ(x) = 1 + a·x` and `v(x) = v0 + A x`.
fn linear<const D: usize>(x: Vector<D>) -> (f64, Vector<D>) {
    let mut v = Vector::ZERO;
    let mut p = 1.0;
    for a in 0..D {
        p += 0.3 * (a as f64 + 1.0) * x.0[a];
        for b in 0..D {
            v.0[a] += (0.2 + 0.1 * (a * D + b) as f64) * x.0[b];
        }
        v.0[a] += 0.5;
    }
    (p, v)
}

fn check_gradients_near_walls<const D: usize>(n: usize) {
    let (domain, pos, vol, mut w) = unit_tank::<D>(n);
    let k = WendlandC6::<D>::new(2.0 / n as f64);
    for kk in 0..w.len() {
        w.vel[kk] = linear(w.pos[kk]).1;
    }
    let (nl, wl) = lists(&domain, &pos, &w, k.support());
    let m = pos.len();
    let vols = vec![vol; m];
    let rho: Vec<f64> = pos.iter().map(|x| linear(*x).0).collect();
    let vel: Vec<Vector<D>> = pos.iter().map(|x| linear(*x).1).collect();
    let mut gr = vec![Vector::ZERO; m];
    let mut gv = vec![Matrix::ZERO; m];
    for no_slip in [false, true] {
        let prescribed = [no_slip];
        renormalised_gradients(
            &nl,
            Some((&wl, &w, &prescribed[..])),
            &k,
            &vols,
            &rho,
            &vel,
            &mut gr,
            &mut gv,
        );
        let mut err: f64 = 0.0;
        for i in 0..m {
            for a in 0..D {
                let e_rho = linear(Vector::<D>::unit(a)).0 - linear(Vector::<D>::ZERO).0;
                err = err.max((gr[i].0[a] - e_rho).abs());
                for c in 0..D {
                    let e_v =
                        linear(Vector::<D>::unit(a)).1 .0[c] - linear(Vector::<D>::ZERO).1 .0[c];
                    err = err.max((gv[i].0[c][a] - e_v).abs());
                }
            }
        }
        assert!(
            err < 1e-10,
            "D={D} no_slip={no_slip}: linear field gradient error {err}"
        );
    }
    // The plain boundary-integral gradient is the Shepard-weighted one: Σ_j ω_j (φ_j − φ_i)∇W_ij
    // + Σ_k s_k (φ_k − φ_i) W_ik n_k ≈ γ_i ∇φ, γ_i = Σ_j ω_j W_ij (METHOD.md §1 writes ∇φ_i, true
    // only away from walls, where γ = 1).
    let mut worst: f64 = 0.0;
    for i in 0..m {
        let (pi, _) = linear(pos[i]);
        let mut g = Vector::<D>::ZERO;
        let mut gamma = vol * k.w(0.0);
        for p in nl.range(i) {
            let j = nl.j[p] as usize;
            g += nl.dr[p] * (vol * k.dw_over_r(nl.r[p]) * (rho[j] - pi));
            gamma += vol * k.w(nl.r[p]);
        }
        for p in wl.range(i) {
            let kk = wl.k[p] as usize;
            g += w.normal[kk] * (w.area[kk] * k.w(wl.r[p]) * (linear(w.pos[kk]).0 - pi));
        }
        for a in 0..D {
            let ga = linear(Vector::<D>::unit(a)).0 - linear(Vector::<D>::ZERO).0;
            worst = worst.max((g.0[a] - gamma * ga).abs() / ga);
        }
    }
    eprintln!("D={D}: boundary-integral gradient vs γ∇φ, worst relative error {worst:.3e}");
    assert!(worst < 0.1, "{worst}");
}

#[test]
fn gradients_of_linear_fields_next_to_walls() {
    check_gradients_near_walls::<2>(20);
    check_gradients_near_walls::<3>(10);
}

/// ∇C_i by direct summation over all particles and wall elements (the finite-difference oracle).
fn grad_c_direct<const D: usize>(
    k: &WendlandC6<D>,
    pos: &[Vector<D>],
    vol: f64,
    w: &Walls<D>,
    i: usize,
) -> Vector<D> {
    let mut s = Vector::ZERO;
    for j in 0..pos.len() {
        if j != i {
            s += k.gradient(pos[i] - pos[j]) * vol;
        }
    }
    for kk in 0..w.len() {
        let r = (pos[i] - w.pos[kk]).norm();
        s += w.normal[kk] * (w.area[kk] * k.w(r));
    }
    s
}

fn check_jacobian_with_walls<const D: usize>(n: usize, seed: u64) {
    let (domain, mut pos, vol, w) = unit_tank::<D>(n);
    let dx = 1.0 / n as f64;
    let mut state = seed;
    for x in pos.iter_mut() {
        for a in 0..D {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            x.0[a] += ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.2 * dx;
        }
    }
    let k = WendlandC6::<D>::new(2.0 * dx);
    let (nl, wl) = lists(&domain, &pos, &w, k.support());
    let m = pos.len();
    let vols = vec![vol; m];
    let all: Vec<u32> = (0..m as u32).collect();
    let (start, cols, blocks) = assemble(
        &nl,
        Some((&wl, &w)),
        &k,
        &vols,
        &all,
        &all,
        MatrixChoice::Newton,
        dx,
    );
    // Check the rows of the particles nearest a corner and a flat wall against −J by central
    // differences: block (i, j) = −∂(∇C_i)/∂r_j · hΔ.
    let corner = (0..m)
        .min_by(|&a, &b| pos[a].norm().partial_cmp(&pos[b].norm()).unwrap())
        .unwrap();
    let mut mid = Vector::<D>::splat(0.5);
    mid.0[0] = 0.0;
    let flat = (0..m)
        .min_by(|&a, &b| {
            (pos[a] - mid)
                .norm()
                .partial_cmp(&(pos[b] - mid).norm())
                .unwrap()
        })
        .unwrap();
    let eps = 1e-6 * dx;
    let scale = k.h() * dx;
    let mut worst: f64 = 0.0;
    let mut big: f64 = 0.0;
    for &i in &[corner, flat] {
        for q in start[i]..start[i + 1] {
            let j = cols[q] as usize;
            for b in 0..D {
                let mut pp = pos.clone();
                pp[j].0[b] += eps;
                let gp = grad_c_direct(&k, &pp, vol, &w, i);
                pp[j].0[b] -= 2.0 * eps;
                let gm = grad_c_direct(&k, &pp, vol, &w, i);
                for a in 0..D {
                    let fd = -(gp.0[a] - gm.0[a]) / (2.0 * eps) * scale;
                    worst = worst.max((blocks[q].0[a][b] - fd).abs());
                    big = big.max(fd.abs());
                }
            }
        }
    }
    eprintln!(
        "D={D}: Jacobian with walls, worst block error {worst:.3e} (largest entry {big:.3e})"
    );
    assert!(worst < 1e-6 * big.max(1.0), "{worst}");
}

#[test]
fn shifting_matrix_with_walls_matches_finite_differences() {
    check_jacobian_with_walls::<2>(12, 7);
    check_jacobian_with_walls::<3>(7, 11);
}

#[test]
fn acs_translation_towards_a_wall_keeps_uniform_density() {
    // METHOD.md §4 test 3: a lattice Δ/2 from a flat wall (the tank's first rows), uniform
    // density, every particle shifted by 0.01Δ towards the wall. The density change is bounded by
    // about 2ρ|δr||∇C_i| and vanishes where the boundary-integral identity holds; with the
    // paper's printed wall volume sign it would be 8.3e-3 (METHOD.md's check).
    let n = 24;
    let (domain, pos, vol, w) = unit_tank::<2>(n);
    let dx = 1.0 / n as f64;
    let k = WendlandC6::<2>::new(2.0 * dx);
    let (nl, wl) = lists(&domain, &pos, &w, k.support());
    let m = pos.len();
    let shift = vec![Vector([-0.01 * dx, 0.0]); m];
    let rho = vec![1.0; m];
    let vel = vec![Vector::ZERO; m];
    let mut g = vec![Vector::ZERO; m];
    concentration_gradient(&nl, Some((&wl, &w)), &k, &vec![vol; m], &mut g);
    let mut worst_ratio: f64 = 0.0;
    let mut worst: f64 = 0.0;
    for (terms, name) in [(true, "with wall terms"), (false, "without")] {
        let mut parts = Particles::new(pos.clone(), vec![vol; m], &rho, &vel);
        let wt = terms.then_some((&wl, &w));
        advection_correction(
            &nl,
            wt,
            &k,
            &shift,
            &rho,
            &vel,
            AcsVolume::Paper,
            &mut parts,
        );
        let mut d_max: f64 = 0.0;
        for i in 0..m {
            // Particles near the left wall and away from the corners.
            let x = pos[i];
            if x.0[0] > 4.0 * dx || x.0[1] < 5.0 * dx || x.0[1] > 1.0 - 5.0 * dx {
                continue;
            }
            let d = (parts.rho(i) - 1.0).abs();
            d_max = d_max.max(d);
            if terms {
                let bound = 2.0 * 0.01 * dx * g[i].norm();
                worst_ratio = worst_ratio.max(d / bound.max(1e-300));
            }
        }
        eprintln!("ACS test 3, {name}: largest density change {d_max:.3e}");
        if terms {
            worst = d_max;
        } else {
            assert!(
                d_max > 10.0 * worst,
                "wall terms do not matter: {d_max} vs {worst}"
            );
        }
    }
    assert!(
        worst_ratio < 1.05,
        "density change above 2ρ|δr||∇C|: ratio {worst_ratio}"
    );
}
