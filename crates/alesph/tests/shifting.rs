//! L-NIIPS and the ACS: the assembled matrix against finite differences of ∇C, the
//! Newton–Raphson recovery of perturbed periodic lattices (METHOD.md §3 calibration), and the
//! ACS consistency tests 1, 2 and 4 of METHOD.md §4 that decide its signs.

mod support;

use alesph::domain::Domain;
use alesph::kernel::{Kernel, WendlandC6};
use alesph::math::{Matrix, Vector};
use alesph::neighbors::{NeighborList, VerletList, WallList};
use alesph::parallel::{with_threads, SerialComm};
use alesph::particles::Particles;
use alesph::shifting::{
    advection_correction, assemble, concentration_gradient, flag, linf, lniips, AcsVolume,
    MatrixChoice, MatrixFree, Pairs, Params, Product,
};
use alesph::walls::Walls;
use support::{neighbours, perturb, XorShift64};

/// A periodic lattice of `n^D` particles of spacing `dx`, perturbed uniformly by ±amp·dx per
/// component.
fn perturbed<const D: usize>(
    n: usize,
    dx: f64,
    amp: f64,
    seed: u64,
) -> (Domain<D>, Vec<Vector<D>>, Vec<f64>) {
    let domain = Domain {
        lo: Vector::ZERO,
        hi: Vector::splat(n as f64 * dx),
        periodic: [true; D],
    };
    let (mut pos, vol) = alesph::cases::lattice(&domain, dx).unwrap();
    let mut rng = XorShift64(seed);
    perturb(&domain, &mut pos, || (2.0 * rng.uniform() - 1.0) * amp * dx);
    let n = pos.len();
    (domain, pos, vec![vol; n])
}

/// ∇C_i by direct summation over all particles (the finite-difference oracle).
fn grad_c_direct<const D: usize>(
    k: &WendlandC6<D>,
    domain: &Domain<D>,
    pos: &[Vector<D>],
    vol: &[f64],
    i: usize,
) -> Vector<D> {
    let mut s = Vector::ZERO;
    for j in 0..pos.len() {
        if j != i {
            s += k.gradient(domain.min_image(pos[i] - pos[j])) * vol[j];
        }
    }
    s
}

fn check_jacobian<const D: usize>(n: usize) {
    let dx = 0.1;
    let (domain, pos, vol) = perturbed::<D>(n, dx, 0.1, 7);
    let k = WendlandC6::<D>::new(2.0 * dx);
    let nl = neighbours(&domain, &pos, k.support());
    let all: Vec<u32> = (0..pos.len() as u32).collect();
    let h0 = k.d2w(0.0);
    for choice in [MatrixChoice::Paper, MatrixChoice::Newton] {
        let (start, cols, blocks) = assemble(&nl, None, &k, &vol, &all, &all, choice, dx);
        let scale = k.h() * dx;
        for &i in &[0usize, 17, pos.len() / 2] {
            for b in start[i]..start[i + 1] {
                let j = cols[b] as usize;
                let a = blocks[b] * (1.0 / scale);
                // −∂(∇C_i)/∂r_j by central differences.
                let eps = 1e-6 * dx;
                let mut fd = Matrix::<D>::ZERO;
                for c in 0..D {
                    let mut p = pos.clone();
                    p[j].0[c] += eps;
                    let gp = grad_c_direct(&k, &domain, &p, &vol, i);
                    p[j].0[c] -= 2.0 * eps;
                    let gm = grad_c_direct(&k, &domain, &p, &vol, i);
                    for r in 0..D {
                        fd.0[r][c] = -(gp.0[r] - gm.0[r]) / (2.0 * eps);
                    }
                }
                if i == j && choice == MatrixChoice::Paper {
                    fd += Matrix::identity() * (h0 * vol[i]);
                }
                let tol = 1e-6 * h0.abs() * vol[i];
                for r in 0..D {
                    for c in 0..D {
                        assert!(
                            (a.0[r][c] - fd.0[r][c]).abs() < tol,
                            "{choice:?} D={D} block ({i},{j})[{r}][{c}]: {} vs {}",
                            a.0[r][c],
                            fd.0[r][c]
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn matrix_blocks_match_finite_differences_of_grad_c() {
    check_jacobian::<2>(14);
    check_jacobian::<3>(14);
}

/// Runs L-NIIPS with every particle eligible (threshold 0), no limit, and returns the
/// L∞(∇C) history.
fn recover<const D: usize>(n: usize, iterations: usize) -> Vec<f64> {
    let dx = 1.0 / n as f64;
    let (domain, mut pos, vol) = perturbed::<D>(n, dx, 0.1, 42);
    let k = WendlandC6::<D>::new(2.0 * dx);
    let params = Params {
        threshold: 0.0,
        max_shift: None,
        max_newton: iterations,
        min_decrease: 0.0,
        ..Params::default()
    };
    let support = k.support();
    let mut refresh = |p: &[Vector<D>], out: &mut NeighborList<D>, _: &mut WallList<D>| {
        *out = neighbours(&domain, p, support);
        Ok(())
    };
    let (mut before, mut scratch) = (Pairs::default(), Pairs::default());
    let (info, _) = lniips(
        &k,
        &domain,
        dx,
        &mut pos,
        &vol,
        &Walls::default(),
        &mut refresh,
        &params,
        &SerialComm,
        &mut before,
        &mut scratch,
    )
    .unwrap();
    assert_eq!(info.failed_solves, 0, "{:?}", info.last_failure);
    eprintln!(
        "D={D} n={n}: L∞ history {:?}, BiCGSTAB iterations {} over {} solves",
        info.history, info.bicgstab_iterations, info.newton_iterations
    );
    info.history
}

fn check_recovery(h: &[f64], start_range: (f64, f64)) {
    assert!(
        h[0] > start_range.0 && h[0] < start_range.1,
        "start L∞ = {}",
        h[0]
    );
    let first_below = |thr: f64| h.iter().position(|&x| x < thr);
    let k4 = first_below(0.004).expect("never below 0.004");
    assert!(k4 <= 10, "below 0.004 only after {k4} iterations: {h:?}");
    let k1 = first_below(0.001).expect("never below 0.001");
    assert!(k1 <= 60, "below 0.001 only after {k1} iterations");
}

/// METHOD.md §3: 3D 16³ at ±0.1Δ starts at about 0.145 and reaches 0.0038 in 4 iterations and
/// 0.0005 in 30 with the paper's matrix; the issue asks for < 0.004 within 10 and < 0.001
/// within 60. One and two threads give the same history.
#[test]
fn perturbed_periodic_lattices_recover_regularity() {
    let h3 = with_threads(2, || recover::<3>(16, 60));
    check_recovery(&h3, (0.1, 0.25));
    let h3s = with_threads(1, || recover::<3>(16, 12));
    assert_eq!(&h3s[..], &h3[..h3s.len()], "1 and 2 threads differ");
    let h2 = with_threads(2, || recover::<2>(40, 60));
    check_recovery(&h2, (0.1, 0.3));
    let h2s = with_threads(1, || recover::<2>(40, 12));
    assert_eq!(&h2s[..], &h2[..h2s.len()]);
}

/// After a Newton step L-NIIPS evaluates ∇C again only on the rows the step can change (the
/// moved particles' and their neighbours' before and after it), and only between lists of one
/// binning. Against the same call with every list stamped as a binning of its own (so that
/// every row is evaluated each time, on the same lists): the same L∞ history, shifts and
/// positions to the bit; and each L∞ is that of ∇C over every row at the positions it was
/// taken at. A slightly disordered periodic lattice with a disordered disc, so that the
/// localisation flags part of it; Verlet lists as the solver refines them (a skin of 10 % of the support), binned
/// at the call's start or, as in a run, at earlier positions, here the lattice moved by 0.048
/// of the support (just under half the skin): the call's first steps then rebin them, and rows
/// whose particles did not move take a new order.
#[test]
fn newton_steps_evaluate_again_only_the_rows_they_change() {
    let n = 40;
    let dx = 1.0 / n as f64;
    // Disorder just below the threshold everywhere (h|∇C| up to 0.002), so that the call ends
    // with L∞ on a row whose particles never moved, and well above it in the disc.
    let (domain, mut pos, vol) = perturbed::<2>(n, dx, 0.002, 1);
    let k = WendlandC6::<2>::new(2.0 * dx);
    let support = k.support();
    let mut g = vec![Vector::ZERO; pos.len()];
    concentration_gradient(&neighbours(&domain, &pos, support), None, &k, &vol, &mut g);
    let threshold = 1.05 * linf(k.h(), &g);
    let centre = Vector([0.5, 0.5]);
    let mut rng = XorShift64(3);
    for x in pos.iter_mut() {
        if (*x - centre).norm() < 3.0 * dx {
            for c in 0..2 {
                x.0[c] += (2.0 * rng.uniform() - 1.0) * 0.1 * dx;
            }
        }
    }
    let skin = 0.1;
    let radius = support * (1.0 + skin);
    let run = |max_shift: Option<f64>, earlier: bool, every_row: bool| {
        let params = Params {
            threshold,
            max_shift,
            max_newton: 12,
            min_decrease: 0.0,
            ..Params::default()
        };
        let mut p = pos.clone();
        let mut at: Vec<Vec<Vector<2>>> = Vec::new();
        let mut binnings = std::collections::BTreeSet::new();
        let mut verlet = VerletList::default();
        if earlier {
            let moved: Vec<_> = pos
                .iter()
                .map(|x| domain.wrap(*x + Vector([0.048 * support, 0.0])))
                .collect();
            verlet.rebuild(&domain, &moved, radius).unwrap();
        }
        let (mut before, mut scratch) = (Pairs::default(), Pairs::default());
        let (info, total) = {
            let mut refresh = |x: &[Vector<2>], out: &mut NeighborList<2>, _: &mut WallList<2>| {
                at.push(x.to_vec());
                verlet.pairs(&domain, x, radius, support, out)?;
                binnings.insert(out.binning());
                if every_row {
                    out.stamp_binning();
                }
                Ok(())
            };
            lniips(
                &k,
                &domain,
                dx,
                &mut p,
                &vol,
                &Walls::default(),
                &mut refresh,
                &params,
                &SerialComm,
                &mut before,
                &mut scratch,
            )
            .unwrap()
        };
        (info, total, p, at, binnings.len())
    };
    for (max_shift, earlier) in [(None, false), (Some(0.02), false), (None, true)] {
        let (info, total, p, at, binnings) = run(max_shift, earlier, false);
        let (every, total_every, p_every, _, _) = run(max_shift, earlier, true);
        let what = format!("limit {max_shift:?}, binned earlier {earlier}");
        assert_eq!(info.history, every.history, "{what}");
        assert_eq!(total, total_every, "{what}");
        assert_eq!(p, p_every, "{what}");
        assert!(info.newton_iterations >= 2, "{what}: {info:?}");
        assert_eq!(binnings > 1, earlier, "{what}: {binnings} binnings");
        assert!(
            info.flagged > 0 && info.flagged < pos.len() / 2,
            "{what}: flagged {} of {}",
            info.flagged,
            pos.len()
        );
        assert_eq!(at.len(), info.history.len());
        for (x, l) in at.iter().zip(&info.history) {
            let mut g = vec![Vector::ZERO; x.len()];
            concentration_gradient(&neighbours(&domain, x, support), None, &k, &vol, &mut g);
            let fresh = linf(k.h(), &g);
            assert!(
                (fresh - l).abs() <= 1e-13 * l,
                "{what}: {fresh} against {l}"
            );
        }
        assert!(
            info.linf_after < 0.7 * info.linf_before,
            "{what}: {:?}",
            info.history
        );
        eprintln!("{what}: flagged {}, L∞ {:?}", info.flagged, info.history);
    }
}

/// A regular (non-periodic) patch with a linear density and velocity field; the interior
/// particles (two supports from the edge) are checked.
fn patch<const D: usize>(n: usize, dx: f64) -> (Domain<D>, Vec<Vector<D>>, Vec<f64>, Vec<bool>) {
    let domain = Domain {
        lo: Vector::ZERO,
        hi: Vector::splat(n as f64 * dx),
        periodic: [false; D],
    };
    let (pos, vol) = alesph::cases::lattice(&domain, dx).unwrap();
    let margin = 8.0 * dx;
    let inner = pos
        .iter()
        .map(|x| {
            x.0.iter()
                .all(|&c| c > margin && c < n as f64 * dx - margin)
        })
        .collect();
    let n = pos.len();
    (domain, pos, vec![vol; n], inner)
}

fn acs_translation<const D: usize>(n: usize, volume: AcsVolume) {
    let dx = 0.05;
    let (domain, pos, vol, inner) = patch::<D>(n, dx);
    let k = WendlandC6::<D>::new(2.0 * dx);
    let nl = neighbours(&domain, &pos, k.support());
    let grad_rho = Vector::<D>::unit(0) * 0.3 + Vector::unit(D - 1) * 0.2;
    let gv = |x: Vector<D>| {
        let mut v = Vector::<D>::splat(0.1);
        v.0[0] += 0.5 * x.0[D - 1];
        v.0[D - 1] -= 0.4 * x.0[0];
        v
    };
    let rho_f = |x: Vector<D>| 1.0 + grad_rho.dot(&x);
    let rho: Vec<f64> = pos.iter().map(|x| rho_f(*x)).collect();
    let vel: Vec<Vector<D>> = pos.iter().map(|x| gv(*x)).collect();
    let d = (Vector::<D>::unit(0) * 0.8 + Vector::unit(1) * 0.6) * (0.01 * dx);
    let shift = vec![d; pos.len()];
    let (w, mut m, mut q) = (
        vol.clone(),
        vec![0.0; pos.len()],
        vec![Vector::ZERO; pos.len()],
    );
    for i in 0..pos.len() {
        m[i] = vol[i] * rho[i];
        q[i] = vel[i] * m[i];
    }
    let mut parts = Particles::from_conserved(pos.clone(), w, m, q);
    advection_correction(&nl, None, &k, &shift, &rho, &vel, volume, &mut parts);
    let (w, m, q) = (parts.vol, parts.mass, parts.mom);
    let change = grad_rho.dot(&d).abs();
    let mut checked = 0;
    for i in (0..pos.len()).filter(|&i| inner[i]) {
        let r = m[i] / w[i];
        let v = q[i] * (1.0 / m[i]);
        let want_r = rho_f(pos[i] + d);
        let want_v = gv(pos[i] + d);
        assert!(
            (r - want_r).abs() < 0.01 * change,
            "D={D} ρ̄ error {} vs change {change}",
            r - want_r
        );
        let dv = (gv(pos[i] + d) - gv(pos[i])).norm();
        assert!(
            (v - want_v).norm() < 0.01 * dv,
            "D={D} v̄ error {} vs change {dv}",
            (v - want_v).norm()
        );
        checked += 1;
    }
    assert!(checked > 0);
}

/// METHOD.md §4 test 1: a uniform translation of a regular lattice carrying linear fields
/// gives the fields at the translated positions, to within 1 % of the change (the printed
/// mass sign would make the change go the wrong way: an error of 200 %).
#[test]
fn acs_translation_transports_linear_fields() {
    for v in [AcsVolume::Paper, AcsVolume::Consistent] {
        acs_translation::<2>(30, v);
        acs_translation::<3>(20, v);
    }
}

/// METHOD.md §4 test 2: a uniform expansion δr = ε r keeps a uniform density uniform and grows
/// the volumes by ε D.
#[test]
fn acs_expansion_keeps_density_uniform() {
    fn run<const D: usize>(n: usize, volume: AcsVolume) {
        let dx = 0.05;
        let (domain, pos, vol, inner) = patch::<D>(n, dx);
        let k = WendlandC6::<D>::new(2.0 * dx);
        let nl = neighbours(&domain, &pos, k.support());
        let eps = 1e-4;
        let shift: Vec<Vector<D>> = pos.iter().map(|x| *x * eps).collect();
        let rho = vec![1.3; pos.len()];
        let vel = vec![Vector::<D>::splat(0.2); pos.len()];
        let w = vol.clone();
        let m: Vec<f64> = vol.iter().map(|v| v * 1.3).collect();
        let q: Vec<Vector<D>> = m.iter().map(|mi| Vector::splat(0.2) * *mi).collect();
        let mut parts = Particles::from_conserved(pos.clone(), w, m, q);
        advection_correction(&nl, None, &k, &shift, &rho, &vel, volume, &mut parts);
        let (w, m, q) = (parts.vol, parts.mass, parts.mom);
        for i in (0..pos.len()).filter(|&i| inner[i]) {
            let growth = w[i] / vol[i] - 1.0;
            assert!(
                (growth - eps * D as f64).abs() < 1e-3 * eps * D as f64,
                "D={D} growth {growth}"
            );
            assert!(
                (m[i] / w[i] - 1.3).abs() < 1e-10,
                "D={D} density {}",
                m[i] / w[i]
            );
            assert!((q[i] * (1.0 / m[i]) - Vector::splat(0.2)).norm() < 1e-12);
        }
    }
    for v in [AcsVolume::Paper, AcsVolume::Consistent] {
        run::<2>(30, v);
        run::<3>(20, v);
    }
}

/// METHOD.md §4 test 4: the ACS leaves total mass and momentum of a periodic box unchanged.
#[test]
fn acs_conserves_mass_and_momentum_in_a_periodic_box() {
    fn run<const D: usize>(n: usize, volume: AcsVolume) {
        let dx = 0.1;
        let (domain, pos, vol) = perturbed::<D>(n, dx, 0.1, 3);
        let k = WendlandC6::<D>::new(2.0 * dx);
        let nl = neighbours(&domain, &pos, k.support());
        let mut rng = XorShift64(11);
        let rho: Vec<f64> = (0..pos.len()).map(|_| 1.0 + 0.01 * rng.uniform()).collect();
        let vel: Vec<Vector<D>> = (0..pos.len())
            .map(|_| Vector::splat(rng.uniform() - 0.5))
            .collect();
        let shift: Vec<Vector<D>> = (0..pos.len())
            .map(|_| Vector::splat(0.02 * dx * (rng.uniform() - 0.5)))
            .collect();
        let w = vol.clone();
        let m: Vec<f64> = (0..pos.len()).map(|i| vol[i] * rho[i]).collect();
        let q: Vec<Vector<D>> = (0..pos.len()).map(|i| vel[i] * m[i]).collect();
        let (m0, q0): (f64, Vector<D>) =
            (m.iter().sum(), q.iter().fold(Vector::ZERO, |a, b| a + *b));
        let scale: f64 = q.iter().map(|x| x.norm()).sum();
        let mut parts = Particles::from_conserved(pos.clone(), w, m, q);
        advection_correction(&nl, None, &k, &shift, &rho, &vel, volume, &mut parts);
        let (m, q) = (parts.mass, parts.mom);
        let (m1, q1): (f64, Vector<D>) =
            (m.iter().sum(), q.iter().fold(Vector::ZERO, |a, b| a + *b));
        assert!(((m1 - m0) / m0).abs() < 1e-13, "mass {}", (m1 - m0) / m0);
        assert!(
            (q1 - q0).norm() < 1e-13 * scale,
            "momentum {}",
            (q1 - q0).norm() / scale
        );
        // The shift did change the fields (the test is not vacuous).
        let moved: f64 = (0..pos.len()).map(|i| (m[i] - vol[i] * rho[i]).abs()).sum();
        assert!(moved > 1e-9 * m0);
    }
    for v in [AcsVolume::Paper, AcsVolume::Consistent] {
        run::<2>(20, v);
        run::<3>(14, v);
    }
}

/// Concentration gradients of a regular periodic lattice vanish.
#[test]
fn regular_lattice_has_zero_concentration_gradient() {
    let (domain, pos, vol) = perturbed::<2>(16, 0.1, 0.0, 1);
    let k = WendlandC6::<2>::new(0.2);
    let nl = neighbours(&domain, &pos, k.support());
    let mut g = vec![Vector::ZERO; pos.len()];
    concentration_gradient(&nl, None, &k, &vol, &mut g);
    assert!(g.iter().all(|x| x.norm() * k.h() < 1e-12));
}

/// The consistent ACS volume keeps a uniform density exactly uniform under an arbitrary shift
/// of an irregular arrangement, where the paper's volume flux changes it by about 2ρ δr·∇C
/// (METHOD.md §4, test 1 remark), and it conserves the total volume.
#[test]
fn consistent_acs_volume_keeps_uniform_density_on_irregular_lattices() {
    let dx = 0.1;
    let (domain, pos, vol) = perturbed::<2>(20, dx, 0.1, 5);
    let k = WendlandC6::<2>::new(2.0 * dx);
    let nl = neighbours(&domain, &pos, k.support());
    let mut g = vec![Vector::ZERO; pos.len()];
    concentration_gradient(&nl, None, &k, &vol, &mut g);
    // Shift against ∇C, as L-NIIPS does.
    let shift: Vec<Vector<2>> = g
        .iter()
        .map(|x| *x * (-0.02 * dx / (x.norm() + 1e-300)))
        .collect();
    let rho = vec![1.0; pos.len()];
    let vel = vec![Vector::<2>::ZERO; pos.len()];
    let mut worst = [0.0f64; 2];
    for (w, volume) in worst
        .iter_mut()
        .zip([AcsVolume::Paper, AcsVolume::Consistent])
    {
        let mut parts = Particles::from_conserved(
            pos.clone(),
            vol.clone(),
            vol.clone(),
            vec![Vector::ZERO; pos.len()],
        );
        advection_correction(&nl, None, &k, &shift, &rho, &vel, volume, &mut parts);
        *w = (0..pos.len())
            .map(|i| (parts.mass[i] / parts.vol[i] - 1.0).abs())
            .fold(0.0, f64::max);
        if volume == AcsVolume::Consistent {
            let total: f64 = parts.vol.iter().sum();
            let total0: f64 = vol.iter().sum();
            assert!(((total - total0) / total0).abs() < 1e-13);
        }
    }
    assert!(worst[1] < 1e-13, "consistent: {}", worst[1]);
    assert!(
        worst[0] > 1e-5,
        "the paper's volume flux should change the density: {}",
        worst[0]
    );
}

/// A rank's lists have rows for its owned particles only ([`NeighborList::build_rows`]): ∇C
/// and the ACS then give those rows bit for bit what lists over every row give, and leave the
/// other rows (the halo, filled from their owners) as they were.
#[test]
fn lists_of_the_first_rows_give_those_rows_and_leave_the_rest() {
    let dx = 0.1;
    let (domain, pos, vol) = perturbed::<2>(16, dx, 0.1, 5);
    let k = WendlandC6::<2>::new(2.0 * dx);
    let grid = alesph::neighbors::CellGrid::build(&domain, &pos, k.support()).unwrap();
    let all = NeighborList::build(&grid, &domain, &pos, k.support());
    let owned = 100;
    let first = NeighborList::build_rows(&grid, &domain, &pos, owned, k.support());
    assert_eq!(first.len(), owned);
    let mark = Vector([7.0, -7.0]);
    let (mut g_all, mut g_first) = (vec![Vector::ZERO; pos.len()], vec![mark; pos.len()]);
    concentration_gradient(&all, None, &k, &vol, &mut g_all);
    concentration_gradient(&first, None, &k, &vol, &mut g_first);
    assert_eq!(g_first[..owned], g_all[..owned]);
    assert!(g_first[owned..].iter().all(|&g| g == mark));
    assert!(
        g_all[..owned].iter().any(|g| k.h() * g.norm() > 1e-3),
        "a perturbed lattice has ∇C"
    );

    let mut rng = XorShift64(2);
    let n = pos.len();
    let rho: Vec<f64> = (0..n).map(|_| 1.0 + 0.01 * rng.uniform()).collect();
    let vel: Vec<Vector<2>> = (0..n).map(|_| Vector::splat(rng.uniform() - 0.5)).collect();
    let shift: Vec<Vector<2>> = (0..n)
        .map(|_| Vector::splat(0.02 * dx * rng.uniform()))
        .collect();
    let m: Vec<f64> = (0..n).map(|i| vol[i] * rho[i]).collect();
    let q: Vec<Vector<2>> = (0..n).map(|i| vel[i] * m[i]).collect();
    let start = Particles::from_conserved(pos.clone(), vol.clone(), m, q);
    let (mut p_all, mut p_first) = (start.clone(), start.clone());
    for (nl, p) in [(&all, &mut p_all), (&first, &mut p_first)] {
        let volume = AcsVolume::Consistent;
        advection_correction(nl, None, &k, &shift, &rho, &vel, volume, p);
    }
    assert_eq!(p_first.vol[..owned], p_all.vol[..owned]);
    assert_eq!(p_first.mass[..owned], p_all.mass[..owned]);
    assert_eq!(p_first.mom[..owned], p_all.mom[..owned]);
    assert_eq!(p_first.vol[owned..], start.vol[owned..]);
    assert_eq!(p_first.mass[owned..], start.mass[owned..]);
    assert_eq!(p_first.mom[owned..], start.mom[owned..]);
    assert_ne!(p_all.vol[owned..], start.vol[owned..]);
}

/// The matrix-free product against the assembled matrix's, on a walled 3D patch (wall terms on
/// the diagonal) and a periodic 2D lattice, with part of the particles flagged (columns of
/// fixed neighbours left out), both matrices: the same vector to rounding (the product applies
/// `a x + b (dr·x) dr` where the matrix holds `a I + b dr⊗dr`), and bit for bit on 1 and 2
/// threads.
#[test]
fn the_matrix_free_product_is_the_stored_matrix_product() {
    use alesph::linalg::{BlockCsr, LinOp};
    fn check<const D: usize>(
        domain: Domain<D>,
        pos: Vec<Vector<D>>,
        vol: Vec<f64>,
        walls: Walls<D>,
        dx: f64,
    ) {
        let k = WendlandC6::<D>::new(2.0 * dx);
        let nl = neighbours(&domain, &pos, k.support());
        let wl = WallList::build(&domain, &pos, &walls.pos, k.support()).unwrap();
        let w = (!walls.is_empty()).then_some((&wl, &walls));
        let mut g = vec![Vector::ZERO; pos.len()];
        concentration_gradient(&nl, w, &k, &vol, &mut g);
        // A third of the rows frozen: their columns are left out of the others' rows.
        let frozen: Vec<bool> = (0..pos.len()).map(|i| i % 3 == 0).collect();
        let (index, flagged) = flag(&nl, k.h(), 0.0, &g, &frozen);
        assert!(
            flagged.len() > pos.len() / 4 && flagged.len() < pos.len(),
            "{}",
            flagged.len()
        );
        for choice in [MatrixChoice::Paper, MatrixChoice::Newton] {
            let (start, cols, blocks) = assemble(&nl, w, &k, &vol, &index, &flagged, choice, dx);
            let a = BlockCsr::from_parts(start, cols, blocks, flagged.len()).unwrap();
            let free = MatrixFree::new(
                &nl,
                w,
                &k,
                &vol,
                &index,
                &flagged,
                choice,
                dx,
                None,
                Default::default(),
            );
            assert_eq!(free.nnz_blocks(), a.nnz_blocks());
            let mut rng = XorShift64(3);
            let x: Vec<f64> = (0..a.ncols()).map(|_| 2.0 * rng.uniform() - 1.0).collect();
            let mut ya = vec![0.0; a.nrows()];
            a.apply(&x, &mut ya);
            let scale = ya.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let mut ys = Vec::new();
            for threads in [1, 2] {
                let mut yf = vec![0.0; free.nrows()];
                with_threads(threads, || free.apply(&x, &mut yf));
                let d = ya
                    .iter()
                    .zip(&yf)
                    .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
                // Measured: about 1e-16 of the largest entry.
                assert!(
                    d < 1e-13 * scale,
                    "{D}D, {choice:?}, {threads} threads: {d:e} of {scale:e}"
                );
                ys.push(yf);
            }
            assert_eq!(ys[0], ys[1], "{D}D, {choice:?}: thread count");
        }
    }
    let (domain, mut pos, vol, walls) = support::unit_tank::<3>(7);
    let mut rng = XorShift64(11);
    perturb(&domain, &mut pos, || {
        (2.0 * rng.uniform() - 1.0) * 0.1 / 7.0
    });
    let n = pos.len();
    check(domain, pos, vec![vol; n], walls, 1.0 / 7.0);
    let (domain, pos, vol) = perturbed::<2>(16, 0.0625, 0.1, 5);
    check(domain, pos, vol, Walls::default(), 0.0625);
}

/// L-NIIPS without keeping the start lists is the iteration with them bit for bit, and
/// `before` then holds the lists of the final positions; with the matrix-free product too (what
/// the cube of paper §5 runs), the same iteration to rounding: the L∞ history to 1e-12 and the
/// positions to 1e-12 Δ (BiCGSTAB solved to 1e-10, so that rounding cannot move its stop).
#[test]
fn the_lean_shifting_is_the_stored_shifting() {
    let n = 12;
    let dx = 1.0 / n as f64;
    // `lean`: the lists hold no `dr` (NeighborList::refine_lean), as the solver's shift
    // without ACS fills them; the shifting must not see the difference.
    let run = |product, keep_start_lists, lean: bool| {
        let (domain, mut pos, vol) = perturbed::<3>(n, dx, 0.1, 42);
        let k = WendlandC6::<3>::new(2.0 * dx);
        let params = Params {
            threshold: 0.0,
            max_shift: None,
            max_newton: 5,
            min_decrease: 0.0,
            product,
            keep_start_lists,
            solver: alesph::linalg::Params {
                tol: 1e-10,
                max_iter: 500,
                ..Default::default()
            },
            ..Params::default()
        };
        let support = k.support();
        let mut refresh = |p: &[Vector<3>], out: &mut NeighborList<3>, _: &mut WallList<3>| {
            match lean {
                false => *out = neighbours(&domain, p, support),
                true => out.refine_lean(&neighbours(&domain, p, support), &domain, p, support),
            }
            Ok(())
        };
        let (mut before, mut scratch) = (Pairs::default(), Pairs::default());
        let (info, total) = lniips(
            &k,
            &domain,
            dx,
            &mut pos,
            &vol,
            &Walls::default(),
            &mut refresh,
            &params,
            &SerialComm,
            &mut before,
            &mut scratch,
        )
        .unwrap();
        let last = if keep_start_lists { &scratch } else { &before };
        let fresh = neighbours(&domain, &pos, support);
        assert_eq!(last.fluid.j, fresh.j);
        assert_eq!(last.fluid.r, fresh.r);
        assert_eq!(last.fluid.stores_geometry(), !lean);
        for i in 0..fresh.len() {
            for p in fresh.range(i) {
                assert_eq!(last.fluid.geometry(i, p).0, fresh.dr[p]);
            }
        }
        if !keep_start_lists {
            assert!(scratch.fluid.is_empty(), "scratch untouched");
        }
        (info, total, pos)
    };
    let (a, ta, pa) = run(Product::Stored, true, false);
    let (b, tb, pb) = run(Product::Stored, false, false);
    assert_eq!(a.newton_iterations, 5);
    assert!(a.history[5] < 0.5 * a.history[0], "{:?}", a.history);
    assert_eq!(a.history, b.history);
    assert_eq!(
        (a.bicgstab_iterations, a.matvecs),
        (b.bicgstab_iterations, b.matvecs)
    );
    assert_eq!(ta, tb);
    assert_eq!(pa, pb);
    let (c, tc, pc) = run(Product::MatrixFree, false, false);
    for (product, reference) in [
        (Product::Stored, (&b, &tb, &pb)),
        (Product::MatrixFree, (&c, &tc, &pc)),
    ] {
        let (l, tl, pl) = run(product, false, true);
        assert_eq!(l.history, reference.0.history, "lean lists, {product:?}");
        assert_eq!(l.matvecs, reference.0.matvecs);
        assert_eq!(
            (&tl, &pl),
            (reference.1, reference.2),
            "lean lists, {product:?}"
        );
    }
    assert_eq!(a.bicgstab_iterations, c.bicgstab_iterations);
    for (x, y) in a.history.iter().zip(&c.history) {
        assert!(
            (x - y).abs() <= 1e-12 * x,
            "L∞ {:?} against {:?}",
            a.history,
            c.history
        );
    }
    let d = pa
        .iter()
        .zip(&pc)
        .map(|(x, y)| (*x - *y).norm())
        .fold(0.0, f64::max);
    eprintln!("matrix-free against stored: positions {:.1e} Δ", d / dx);
    assert!(d < 1e-12 * dx, "positions differ by {:e} Δ", d / dx);
}

/// The block-Jacobi preconditioner (`shifting.preconditioner = "block_jacobi"`) on the
/// shifting matrix of a walled 3D patch with a third of the particles frozen: it solves the
/// system to the same solution as the plain BiCGSTAB (both to a tight tolerance), every
/// diagonal block is invertible, and the result is bit for bit the same on 1 and 2 threads.
#[test]
fn the_block_jacobi_solve_is_the_plain_solve() {
    use alesph::linalg::{bicgstab, bicgstab_right, BlockCsr, BlockJacobi, Params};
    let (domain, mut pos, vol, walls) = support::unit_tank::<3>(7);
    let mut rng = XorShift64(11);
    perturb(&domain, &mut pos, || {
        (2.0 * rng.uniform() - 1.0) * 0.1 / 7.0
    });
    let (n, dx) = (pos.len(), 1.0 / 7.0);
    let vol = vec![vol; n];
    let k = WendlandC6::<3>::new(2.0 * dx);
    let nl = neighbours(&domain, &pos, k.support());
    let wl = WallList::build(&domain, &pos, &walls.pos, k.support()).unwrap();
    let w = Some((&wl, &walls));
    let mut g = vec![Vector::ZERO; n];
    concentration_gradient(&nl, w, &k, &vol, &mut g);
    let frozen: Vec<bool> = (0..n).map(|i| i % 3 == 0).collect();
    let (index, flagged) = flag(&nl, k.h(), 0.0, &g, &frozen);
    let (start, cols, blocks) =
        assemble(&nl, w, &k, &vol, &index, &flagged, MatrixChoice::Paper, dx);
    let a = BlockCsr::from_parts(start, cols, blocks, flagged.len()).unwrap();
    let b: Vec<f64> = flagged
        .iter()
        .flat_map(|&i| (g[i as usize] * k.h()).0)
        .collect();
    let params = Params {
        tol: 1e-10,
        max_iter: 2000,
        ..Default::default()
    };
    let mut plain = vec![0.0; b.len()];
    bicgstab(&a, &b, &mut plain, &params, &SerialComm).unwrap();
    let m = BlockJacobi::from_rows(&a, |r| index[flagged[r] as usize]);
    assert_eq!(m.singular, 0);
    let mut runs = Vec::new();
    for threads in [1, 2] {
        let mut x = vec![0.0; b.len()];
        let info = with_threads(threads, || {
            bicgstab_right(&a, &m, &b, &mut x, &params, &SerialComm).unwrap()
        });
        eprintln!(
            "{threads} threads: {} iterations (plain solve: to the same tolerance)",
            info.iterations
        );
        runs.push(x);
    }
    assert_eq!(runs[0], runs[1], "thread count");
    let scale = plain.iter().fold(0.0f64, |s, v| s.max(v.abs()));
    let d = plain
        .iter()
        .zip(&runs[0])
        .fold(0.0f64, |s, (p, q)| s.max((p - q).abs()));
    assert!(d < 1e-7 * scale, "{d:e} of {scale:e}");
}
