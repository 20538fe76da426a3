//! Symmetry planes (`alesph::symmetry`; Colagrossi & Landrini 2003): the mirror transform and
//! the ghost refresh against a naive construction; a lattice at rest next to a plane (∇C = 0,
//! not surface, no shift, no motion) where the same lattice without the plane is all three;
//! L-NIIPS with the ACS on a perturbed lattice, half domain with the plane against the full
//! domain; the coarse 2D jet and the 3D round jet, half against full; the case-file errors.

mod support;

use alesph::config::{Case, Problem, SymmetrySpec};
use alesph::domain::Domain;
use alesph::free_surface::{self, Flag};
use alesph::math::{Matrix, Vector};
use alesph::particles::Particles;
use alesph::shifting;
use alesph::solver::{Scheme, Simulation};
use alesph::symmetry::{Plane, Symmetry};
use alesph::walls::{Element, Motion, Slip, WallGroup, Walls};
use support::{flow_params, repo, tait, XorShift64Star};

fn v2(x: f64, y: f64) -> Vector<2> {
    Vector([x, y])
}

fn v3(x: f64, y: f64, z: f64) -> Vector<3> {
    Vector([x, y, z])
}

// ---------------------------------------------------------------------------------------
// (1) The transform and the ghost refresh against a naive construction.

#[test]
fn mirror_transform_matches_the_reflection_formula() {
    // An oblique plane: the image is the point at the same distance on the other side.
    let p = Plane::new(v3(0.3, -0.2, 0.5), v3(1.0, 2.0, -0.5));
    let n = p.normal;
    assert!((n.norm() - 1.0).abs() < 1e-15);
    let x = v3(0.7, 0.1, -0.4);
    let y = p.mirror_point(x);
    assert!((p.distance(y) + p.distance(x)).abs() < 1e-14);
    // x − y is along the normal and the midpoint lies on the plane.
    let d = x - y;
    assert!((d - n * d.dot(&n)).norm() < 1e-14);
    assert!(p.distance((x + y) * 0.5).abs() < 1e-14);
    assert!((p.mirror_point(y) - x).norm() < 1e-14);
    // Vectors: the matrix I − 2n⊗n, tangential part kept, normal part flipped.
    let v = v3(-1.0, 0.25, 2.0);
    let m = p.matrix().mul_vec(&v);
    assert!((p.mirror_vector(v) - m).norm() < 1e-14);
    assert!((p.mirror_vector(v).dot(&n) + v.dot(&n)).abs() < 1e-14);
    // Axis-aligned planes reflect exactly (the half = full comparisons rely on it).
    let q = Plane::new(v2(0.0, 0.0), v2(1.0, 0.0));
    assert_eq!(q.mirror_point(v2(0.37, -1.3)), v2(-0.37, -1.3));
    assert_eq!(q.mirror_vector(v2(0.37, -1.3)), v2(-0.37, -1.3));
}

fn naive_ghosts(planes: &[Plane<3>], pos: &[Vector<3>], layer: f64) -> Vec<(usize, u8, Vector<3>)> {
    let mut out = Vec::new();
    for (i, x) in pos.iter().enumerate() {
        for mask in 1u8..(1 << planes.len()) {
            let near = (0..planes.len())
                .filter(|k| mask & (1 << k) != 0)
                .all(|k| planes[k].distance(*x) < layer);
            if near {
                let mut y = *x;
                for (k, p) in planes.iter().enumerate() {
                    if mask & (1 << k) != 0 {
                        y = p.mirror_point(y);
                    }
                }
                out.push((i, mask, y));
            }
        }
    }
    out
}

#[test]
fn ghosts_and_their_refresh_match_a_naive_construction() {
    // Three orthogonal planes through a corner: ghosts of one, two and three planes.
    let planes = vec![
        Plane::new(v3(0.0, 0.0, 0.0), v3(1.0, 0.0, 0.0)),
        Plane::new(v3(0.0, 0.1, 0.0), v3(0.0, 1.0, 0.0)),
        Plane::new(v3(0.0, 0.0, -0.2), v3(0.0, 0.0, 1.0)),
    ];
    let mut sym = Symmetry::new(planes.clone()).unwrap();
    let mut rng = XorShift64Star::new(7);
    let mut pos: Vec<Vector<3>> = (0..400)
        .map(|_| v3(rng.uniform(), 0.1 + rng.uniform(), -0.2 + rng.uniform()))
        .collect();
    let layer = 0.3;
    sym.select(&pos, layer);
    let naive = naive_ghosts(&planes, &pos, layer);
    assert_eq!(sym.ghosts(), naive.len());
    assert!(
        naive.iter().any(|g| g.1 == 7),
        "no corner ghost of three planes"
    );
    let mut ext = Vec::new();
    sym.extend_positions(&pos, &mut ext);
    assert_eq!(&ext[..pos.len()], &pos[..]);
    for (g, (src, mask, y)) in naive.iter().enumerate() {
        assert_eq!(sym.source(g), *src);
        assert!(
            (ext[pos.len() + g] - *y).norm() < 1e-14,
            "ghost {g} mask {mask}"
        );
    }
    // Vectors and tensors: R v and R M R with R the product of the planes' matrices.
    let vel: Vec<Vector<3>> = pos
        .iter()
        .map(|x| v3(x.0[1], -x.0[2], 2.0 * x.0[0]))
        .collect();
    let mut ev = vel.clone();
    sym.push_vectors(&mut ev);
    let mut em: Vec<Matrix<3>> = vel.iter().map(|v| v.outer(&v3(1.0, 2.0, 3.0))).collect();
    em.extend(std::iter::repeat_n(Matrix::ZERO, sym.ghosts()));
    sym.fill_matrices(&mut em);
    for (g, (src, mask, _)) in naive.iter().enumerate() {
        let mut r = Matrix::<3>::identity();
        for (k, p) in planes.iter().enumerate() {
            if mask & (1 << k) != 0 {
                let pm = p.matrix();
                let mut prod = Matrix::ZERO;
                for a in 0..3 {
                    for b in 0..3 {
                        for c in 0..3 {
                            prod.0[a][b] += pm.0[a][c] * r.0[c][b];
                        }
                    }
                }
                r = prod;
            }
        }
        assert_eq!(sym.reflection(g), &r);
        assert!((ev[pos.len() + g] - r.mul_vec(&vel[*src])).norm() < 1e-14);
        let m = em[*src];
        for a in 0..3 {
            for b in 0..3 {
                let mut want = 0.0;
                for c in 0..3 {
                    for d in 0..3 {
                        want += r.0[a][c] * m.0[c][d] * r.0[d][b];
                    }
                }
                assert!((em[pos.len() + g].0[a][b] - want).abs() < 1e-13);
            }
        }
    }
    // The refresh follows the owned particles (same sources).
    for x in pos.iter_mut() {
        x.0[0] += 0.01;
    }
    ext[..pos.len()].copy_from_slice(&pos);
    sym.refresh_positions(&mut ext);
    for (g, (src, mask, _)) in naive.iter().enumerate() {
        let mut y = pos[*src];
        for (k, p) in planes.iter().enumerate() {
            if mask & (1 << k) != 0 {
                y = p.mirror_point(y);
            }
        }
        assert!((ext[pos.len() + g] - y).norm() < 1e-14);
    }
    // Reflecting back: a particle behind a plane comes back with its normal momentum flipped.
    let mut p = vec![v3(-0.05, 0.5, 0.5), v3(0.2, 0.5, 0.5)];
    let mut q = vec![v3(-1.0, 1.0, 0.0), v3(-1.0, 1.0, 0.0)];
    assert_eq!(sym.reflect_back(&mut p, &mut q), 1);
    assert_eq!(p[0], v3(0.05, 0.5, 0.5));
    assert_eq!(q[0], v3(1.0, 1.0, 0.0));
    assert_eq!(q[1], v3(-1.0, 1.0, 0.0));
}

#[test]
fn planes_that_are_not_orthogonal_or_have_no_normal_are_refused() {
    let a = Plane {
        point: v2(0.0, 0.0),
        normal: v2(1.0, 0.0),
    };
    let b = Plane::new(v2(0.0, 0.0), v2(1.0, 1.0));
    assert!(matches!(
        Symmetry::new(vec![a, b]),
        Err(alesph::symmetry::Error::NotOrthogonal { a: 0, b: 1, .. })
    ));
    let z = Plane {
        point: v2(0.0, 0.0),
        normal: v2(0.0, 0.0),
    };
    assert!(matches!(
        Symmetry::new(vec![z]),
        Err(alesph::symmetry::Error::Normal { plane: 0 })
    ));
    assert!(matches!(
        Symmetry::new(vec![a, a, a]),
        Err(alesph::symmetry::Error::TooMany { count: 3, dim: 2 })
    ));
}

// ---------------------------------------------------------------------------------------
// (2) A lattice at rest next to a plane.

/// A strip `x ∈ [0, L = nΔ]`, periodic in y (and z, 12Δ each), the plane `x = 0` (if
/// `plane`) and a free-slip wall at `x = L`; uniform pressure `p0` at rest.
fn strip<const D: usize>(n: usize, dx: f64, plane: bool, p0: f64) -> Simulation<D> {
    let ny: usize = 12;
    let len = n as f64 * dx;
    let mut hi = Vector::<D>::splat(ny as f64 * dx);
    hi.0[0] = len;
    let domain = Domain {
        lo: Vector::ZERO,
        hi,
        periodic: std::array::from_fn(|a| a > 0),
    };
    let mut pos = Vec::new();
    let cells = n * ny.pow(D as u32 - 1);
    for c in 0..cells {
        let mut x = Vector::<D>::ZERO;
        x.0[0] = ((c % n) as f64 + 0.5) * dx;
        let mut rest = c / n;
        for a in 1..D {
            x.0[a] = ((rest % ny) as f64 + 0.5) * dx;
            rest /= ny;
        }
        pos.push(x);
    }
    let eos = tait();
    let rho = eos.density(p0);
    let k = pos.len();
    let vol = dx.powi(D as i32);
    let parts = Particles::new(pos, vec![vol; k], &vec![rho; k], &vec![Vector::ZERO; k]);
    let mut walls = Walls::default();
    let mut elements = Vec::new();
    for c in 0..ny.pow(D as u32 - 1) {
        let mut x = Vector::<D>::ZERO;
        x.0[0] = len;
        let mut rest = c;
        for a in 1..D {
            x.0[a] = ((rest % ny) as f64 + 0.5) * dx;
            rest /= ny;
        }
        elements.push(Element {
            pos: x,
            normal: Vector::unit(0),
            area: dx.powi(D as i32 - 1),
        });
    }
    walls.add_group(
        WallGroup {
            name: "wall".into(),
            motion: Motion::Fixed,
            slip: Slip::FreeSlip,
        },
        &elements,
    );
    let sim =
        Simulation::new(domain, parts, flow_params(eos, dx, Scheme::default())).with_walls(walls);
    if plane {
        let sym = Symmetry::new(vec![Plane::new(Vector::ZERO, Vector::unit(0))]).unwrap();
        sim.with_symmetry(sym)
    } else {
        sim
    }
}

fn lattice_at_rest_next_to_a_plane<const D: usize>(n: usize, dx: f64) {
    let h = 2.0 * dx;
    let near = |x: &Vector<D>| x.0[0] < 2.0 * h;
    let mut with = strip::<D>(n, dx, true, 1.0);
    let mut without = strip::<D>(n, dx, false, 1.0);
    // ∇C: zero (to round-off) next to the plane; the truncated support without it.
    let g = with.concentration_gradients().unwrap();
    let g0 = without.concentration_gradients().unwrap();
    let (mut worst, mut worst0) = (0.0f64, 0.0f64);
    for (i, x) in with.particles.pos.iter().enumerate() {
        if near(x) {
            worst = worst.max(h * g[i].norm());
            worst0 = worst0.max(h * g0[i].norm());
        }
    }
    assert!(worst < 1e-12, "{D}D: h|∇C| next to the plane {worst:e}");
    assert!(worst0 > 0.1, "{D}D: without the plane h|∇C| = {worst0:e}");
    // Free surface: nothing next to the plane is surface or second layer with it; without
    // it the first rows are.
    let fp = free_surface::Params::default();
    let (det, info) = with.free_surface(&fp).unwrap();
    let (det0, _) = without.free_surface(&fp).unwrap();
    assert_eq!(det.flag.len(), with.particles.len());
    assert_eq!(info.particles, with.particles.len());
    for (i, x) in with.particles.pos.iter().enumerate() {
        if near(x) {
            assert_eq!(det.flag[i], Flag::Interior, "{D}D: particle at {x:?}");
        }
    }
    assert!(
        (0..without.particles.len())
            .any(|i| without.particles.pos[i].0[0] < dx && det0.flag[i] == Flag::Surface),
        "{D}D: the first row is not surface without the plane"
    );
    // Shifting: nothing next to the plane moves.
    let sp = shifting::Params {
        free_surface: Some(fp),
        ..Default::default()
    };
    let before = with.particles.pos.clone();
    with.shift(&sp, true).unwrap();
    for (i, x) in with.particles.pos.iter().enumerate() {
        if near(&before[i]) {
            assert_eq!(*x, before[i], "{D}D: shifted next to the plane");
        }
    }
    // Flow: at rest under the background pressure. Without the plane the first rows leave.
    for _ in 0..10 {
        let dt = with.time_step();
        with.advance(dt).unwrap();
        without.advance(dt).unwrap();
    }
    let speed = |s: &Simulation<D>| {
        (0..s.particles.len())
            .filter(|&i| near(&s.particles.pos[i]))
            .map(|i| s.particles.vel(i).norm())
            .fold(0.0f64, f64::max)
    };
    let (u, u0) = (speed(&with), speed(&without));
    let wall = (0..with.particles.len())
        .filter(|&i| with.particles.pos[i].0[0] > n as f64 * dx - 2.0 * h)
        .map(|i| with.particles.vel(i).norm())
        .fold(0.0f64, f64::max);
    eprintln!("{D}D: speed next to the plane {u:.2e} (without it {u0:.2e}; next to the wall {wall:.2e}; c0 = 10)");
    assert!(u < 1e-11, "{D}D: speed next to the plane {u:e}");
    assert!(u0 > 1e-2, "{D}D: speed without the plane {u0:e}");
}

#[test]
fn lattice_at_rest_next_to_a_plane_2d() {
    lattice_at_rest_next_to_a_plane::<2>(48, 1.0 / 24.0);
}

#[test]
fn lattice_at_rest_next_to_a_plane_3d() {
    lattice_at_rest_next_to_a_plane::<3>(30, 1.0 / 12.0);
}

// ---------------------------------------------------------------------------------------
// (2b) L-NIIPS and the ACS on a perturbed lattice: half domain with the plane = full domain.

/// The full channel `x ∈ [−1, 1]` (walls at both ends, periodic in y and z, `ny` particles
/// across each), a mirror-symmetric perturbation of ±`amp`·Δ per component and a
/// mirror-symmetric flow; and its half `x ∈ [0, 1]` with the plane. The full domain's first
/// particles are the half domain's, in the same order.
fn perturbed_pair<const D: usize>(n: usize, ny: usize, amp: f64) -> (Simulation<D>, Simulation<D>) {
    let dx = 1.0 / n as f64;
    let ly = ny as f64 * dx;
    let mut rng = XorShift64Star::new(11);
    let cells = n * ny.pow(D as u32 - 1);
    let mut half = Vec::new();
    for c in 0..cells {
        let mut x = Vector::<D>::ZERO;
        x.0[0] = ((c % n) as f64 + 0.5 + amp * rng.symmetric()) * dx;
        let mut rest = c / n;
        for a in 1..D {
            x.0[a] = ((rest % ny) as f64 + 0.5 + amp * rng.symmetric()) * dx;
            rest /= ny;
        }
        half.push(x);
    }
    let mirror = |x: &Vector<D>| {
        let mut y = *x;
        y.0[0] = -y.0[0];
        y
    };
    let full: Vec<Vector<D>> = half
        .iter()
        .copied()
        .chain(half.iter().map(mirror))
        .collect();
    let eos = tait();
    // v_x odd in x, the other components even: a mirror-symmetric flow.
    let vel = |x: &Vector<D>| {
        let mut v = Vector::<D>::ZERO;
        v.0[0] = 0.3 * x.0[0] * (1.0 - x.0[0].abs());
        for a in 1..D {
            v.0[a] = 0.1 * a as f64 + 0.2 * x.0[0] * x.0[0] + 0.05 * (6.0 * x.0[a]).sin();
        }
        v
    };
    let make = |pos: Vec<Vector<D>>, lo: f64, plane: bool| {
        let k = pos.len();
        let rho: Vec<f64> = pos.iter().map(|x| 1.0 + 0.01 * x.0[0] * x.0[0]).collect();
        let v: Vec<Vector<D>> = pos.iter().map(vel).collect();
        let parts = Particles::new(pos, vec![dx.powi(D as i32); k], &rho, &v);
        let mut dlo = Vector::<D>::ZERO;
        dlo.0[0] = lo;
        let mut dhi = Vector::<D>::splat(ly);
        dhi.0[0] = 1.0;
        let domain = Domain {
            lo: dlo,
            hi: dhi,
            periodic: std::array::from_fn(|a| a > 0),
        };
        let mut walls = Walls::default();
        let mut el = Vec::new();
        for c in 0..ny.pow(D as u32 - 1) {
            let mut x = Vector::<D>::ZERO;
            x.0[0] = 1.0;
            let mut rest = c;
            for a in 1..D {
                x.0[a] = ((rest % ny) as f64 + 0.5) * dx;
                rest /= ny;
            }
            let area = dx.powi(D as i32 - 1);
            el.push(Element {
                pos: x,
                normal: Vector::unit(0),
                area,
            });
            if !plane {
                el.push(Element {
                    pos: mirror(&x),
                    normal: Vector::unit(0) * -1.0,
                    area,
                });
            }
        }
        walls.add_group(
            WallGroup {
                name: "ends".into(),
                motion: Motion::Fixed,
                slip: Slip::FreeSlip,
            },
            &el,
        );
        let sim = Simulation::new(domain, parts, flow_params(eos, dx, Scheme::default()))
            .with_walls(walls);
        if plane {
            sim.with_symmetry(
                Symmetry::new(vec![Plane::new(Vector::ZERO, Vector::unit(0))]).unwrap(),
            )
        } else {
            sim
        }
    };
    (make(full, -1.0, false), make(half, 0.0, true))
}

/// Largest difference of the half domain's particles from the full domain's same ones:
/// position over Δ, and volume, mass and momentum relative.
fn pair_difference<const D: usize>(
    full: &Simulation<D>,
    half: &Simulation<D>,
    dx: f64,
) -> (f64, f64) {
    let (a, b) = (&half.particles, &full.particles);
    // By id: the half domain's ids are the full domain's first ones (storage is reordered).
    let mut at = vec![usize::MAX; b.len()];
    for (k, &id) in b.id.iter().enumerate() {
        at[id as usize] = k;
    }
    let (mut dp, mut ds) = (0.0f64, 0.0f64);
    for j in 0..a.len() {
        let i = at[a.id[j] as usize];
        dp = dp.max((a.pos[j] - b.pos[i]).norm() / dx);
        ds = ds
            .max((a.vol[j] - b.vol[i]).abs() / b.vol[i])
            .max((a.mass[j] - b.mass[i]).abs() / b.mass[i])
            .max((a.mom[j] - b.mom[i]).norm() / b.mom[i].norm());
    }
    (dp, ds)
}

/// For every particle of `half`, the index of the particle of `full` at the same place (the
/// nearest; with its distance).
fn matches<const D: usize>(half: &[Vector<D>], full: &[Vector<D>]) -> Vec<(usize, f64)> {
    half.iter()
        .map(|x| {
            full.iter()
                .enumerate()
                .map(|(j, y)| (j, (*x - *y).norm()))
                .fold(
                    (usize::MAX, f64::INFINITY),
                    |a, b| if b.1 < a.1 { b } else { a },
                )
        })
        .collect()
}

fn shifting_and_flow_on_a_half_domain_equal_the_full_domain<const D: usize>(n: usize, ny: usize) {
    let dx = 1.0 / n as f64;
    let (mut full, mut half) = perturbed_pair::<D>(n, ny, 0.1);
    assert_eq!(2 * half.particles.len(), full.particles.len());
    let sp = shifting::Params {
        max_newton: 6,
        min_decrease: 0.0,
        ..Default::default()
    };
    let x0: Vec<Vector<D>> = half.particles.pos.clone();
    let fi = full.shift(&sp, true).unwrap();
    let hi = half.shift(&sp, true).unwrap();
    // The same Newton iterations, flagged set (half of it) and L∞ history.
    assert_eq!(fi.newton_iterations, hi.newton_iterations);
    assert!(hi.newton_iterations >= 2, "{hi:?}");
    assert_eq!(fi.flagged, 2 * hi.flagged, "{fi:?} {hi:?}");
    for (a, b) in fi.history.iter().zip(&hi.history) {
        assert!(
            (a - b).abs() <= 1e-10 * a,
            "L∞ history {:?} vs {:?}",
            fi.history,
            hi.history
        );
    }
    let moved = x0
        .iter()
        .zip(&half.particles.pos)
        .map(|(a, b)| (*a - *b).norm() / dx)
        .fold(0.0f64, f64::max);
    assert!(moved > 1e-3, "{D}D: nothing was shifted ({moved:e} Δ)");
    // BiCGSTAB's iterates on the full system stay mirror-symmetric, and its dot products are
    // twice the half domain's: the same iterates up to the summation order.
    let (dp, ds) = pair_difference(&full, &half, dx);
    assert!(dp < 1e-10, "{D}D: shifted positions differ by {dp:e} Δ");
    assert!(
        ds < 1e-10,
        "{D}D: ACS volume, mass or momentum differ by {ds:e}"
    );
    // Then the flow (fluxes, MUSCL, walls, shifting and ACS every step) for a few steps.
    full.params.shifting = Some(sp);
    half.params.shifting = Some(sp);
    for _ in 0..5 {
        let dt = full.time_step();
        full.advance(dt).unwrap();
        half.advance(dt).unwrap();
    }
    let (dp, ds) = pair_difference(&full, &half, dx);
    eprintln!("{D}D perturbed lattice, half vs full after the shift and 5 steps: positions {dp:.1e} Δ, state {ds:.1e}");
    assert!(
        dp < 1e-10,
        "{D}D: positions differ by {dp:e} Δ after 5 steps"
    );
    assert!(
        ds < 1e-10,
        "{D}D: volume, mass or momentum differ by {ds:e} after 5 steps"
    );
}

#[test]
fn shifting_and_flow_on_a_half_domain_equal_the_full_domain_2d() {
    shifting_and_flow_on_a_half_domain_equal_the_full_domain::<2>(24, 16);
}

#[test]
fn shifting_and_flow_on_a_half_domain_equal_the_full_domain_3d() {
    shifting_and_flow_on_a_half_domain_equal_the_full_domain::<3>(8, 13);
}

// ---------------------------------------------------------------------------------------
// (3) The coarse 2D jet: half domain with the plane = full domain.

/// `cases/jet2d.toml` made shorter: the plate 1H below the nozzle exit and 4H wide each side,
/// the box ±5H/2 wide (what leaves is removed).
fn jet_case(symmetric: bool, shifting: bool) -> Case {
    let text = std::fs::read_to_string(repo().join("cases/jet2d.toml")).unwrap();
    let text = text
        .replace("lo = [-0.2, -0.08]", "lo = [-0.1, 0.0]")
        .replace("hi = [0.2, 0.14]", "hi = [0.1, 0.14]")
        .replace(
            "vertices = [[-0.18, 0.0], [0.18, 0.0]]",
            "vertices = [[-0.08, 0.04], [0.08, 0.04]]",
        );
    assert!(text.contains("[[-0.08, 0.04], [0.08, 0.04]]"));
    let sets: Vec<String> = if shifting {
        vec![
            "shifting.method=\"lniips\"".into(),
            "shifting.free_surface=\"on\"".into(),
        ]
    } else {
        Vec::new()
    };
    let mut c = Case::parse(&text, "jet2d (symmetry test)", &sets).unwrap();
    if symmetric {
        c.symmetry.push(SymmetrySpec {
            point: vec![0.0, 0.0],
            normal: vec![1.0, 0.0],
        });
    }
    c
}

struct JetRun<const D: usize> {
    full: Simulation<D>,
    half: Simulation<D>,
    /// Largest `|F_half − F_full/2|` of the plate force over the steps, over `|F_full|/2`.
    force_error: f64,
    /// Largest plate force of the full domain over the run.
    force_max: f64,
    /// Lattice spacing and jet speed (the scales of the comparison).
    dx: f64,
    speed: f64,
}

fn jet_pair<const D: usize>(full: &Case, half: &Case, steps: usize) -> JetRun<D>
where
    alesph::dim::Dim<D>: alesph::dim::Dimension<D>,
{
    let (mut full_sim, _) = alesph::cases::build::<D>(full, "full").unwrap();
    let (mut half_sim, _) = alesph::cases::build::<D>(half, "half").unwrap();
    let (full, half) = (&mut full_sim, &mut half_sim);
    let plate = full
        .walls
        .groups
        .iter()
        .position(|g| g.name == "plate")
        .unwrap();
    assert_eq!(half.walls.groups[plate].name, "plate");
    // Half the plate's elements (in 2D 45 of 90 in the full box's plate of 40 elements each
    // side).
    let count = |s: &Simulation<D>| {
        s.walls
            .group
            .iter()
            .filter(|&&g| g as usize == plate)
            .count()
    };
    assert_eq!(2 * count(half), count(full));
    let (mut force_error, mut force_max) = (0.0f64, 0.0f64);
    for _ in 0..steps {
        // One step for both (the half domain's CFL step is the full one's up to round-off).
        let dt = full.time_step();
        full.advance(dt).unwrap();
        half.advance(dt).unwrap();
        let f = full.wall_forces[plate].pressure;
        let g = half.wall_forces[plate].pressure;
        force_max = force_max.max(f.norm());
        force_error = force_error.max((g.0[D - 1] - 0.5 * f.0[D - 1]).abs());
    }
    JetRun {
        force_error: force_error / (0.5 * force_max).max(1e-300),
        force_max,
        dx: full.params.h / full.params.h_over_dx,
        speed: full.params.eos.c0 / 10.0,
        full: full_sim,
        half: half_sim,
    }
}

fn compare_jet<const D: usize>(r: &JetRun<D>, tol: f64) {
    let (full, half) = (&r.full, &r.half);
    let (dx, u) = (r.dx, r.speed);
    let right: Vec<usize> = (0..full.particles.len())
        .filter(|&i| full.particles.pos[i].0[0] > 0.0)
        .collect();
    let fpos: Vec<Vector<D>> = right.iter().map(|&i| full.particles.pos[i]).collect();
    assert_eq!(half.particles.len(), fpos.len(), "particle counts");
    let m = matches(&half.particles.pos, &fpos);
    let (_, fv, fp) = full.primitives();
    let (_, hv, hp) = half.primitives();
    let p_scale = 1000.0 * u * u; // ρU²
    let (mut dpos, mut dvel, mut dp) = (0.0f64, 0.0f64, 0.0f64);
    let mut used = vec![false; fpos.len()];
    for (i, &(j, d)) in m.iter().enumerate() {
        assert!(!used[j], "two particles matched one");
        used[j] = true;
        let k = right[j];
        dpos = dpos.max(d / dx);
        dvel = dvel.max((hv[i] - fv[k]).norm() / u);
        dp = dp.max((hp[i] - fp[k]).abs() / p_scale);
    }
    eprintln!(
        "{D}D jet half vs full: {} particles, positions {dpos:.2e} Δ, velocities {dvel:.2e} U, pressures {dp:.2e} ρU², plate force {:.2e} of F/2 (|F| up to {:.1} N/m)",
        half.particles.len(),
        r.force_error,
        r.force_max
    );
    assert!(dpos < tol, "positions differ by {dpos:e} Δ");
    assert!(dvel < tol, "velocities differ by {dvel:e} U");
    assert!(dp < tol, "pressures differ by {dp:e} ρU²");
    assert!(
        r.force_error < tol,
        "plate force: half − full/2 = {:e} of full/2",
        r.force_error
    );
    // The mass account of the half domain is its own (owned particles only).
    let b = half.mass_balance();
    let fb = full.mass_balance();
    assert!(
        ((b.now - 0.5 * fb.now) / fb.now).abs() < tol,
        "mass {} vs {}",
        b.now,
        fb.now
    );
    assert!((b.mass_in - 0.5 * fb.mass_in).abs() <= 1e-12 * fb.mass_in);
}

/// `cases/jet3d.toml` made shorter: the plate 1D below the disc face (a column D/2 long under
/// the face full at rest) and 2D wide each side, the box ±5D/2 wide; with `symmetric`, the
/// plane x = 0 through the jet's axis.
fn round_jet_case(symmetric: bool) -> Case {
    let text = std::fs::read_to_string(repo().join("cases/jet3d.toml")).unwrap();
    let text = text
        .replace("lo = [-0.15, -0.15, -0.03]", "lo = [-0.075, -0.075, 0.015]")
        .replace("hi = [0.15, 0.15, 0.09]", "hi = [0.075, 0.075, 0.09]")
        .replace(
            "vertices = [[-0.135, -0.135, 0.0], [0.135, -0.135, 0.0], [0.135, 0.135, 0.0], [-0.135, 0.135, 0.0]]",
            "vertices = [[-0.06, -0.06, 0.03], [0.06, -0.06, 0.03], [0.06, 0.06, 0.03], [-0.06, 0.06, 0.03]]",
        )
        .replace(
            "fill = { lo = [-0.015, -0.015, 0.03], hi = [0.015, 0.015, 0.06] }",
            "fill = { lo = [-0.015, -0.015, 0.045], hi = [0.015, 0.015, 0.06] }",
        );
    assert!(text.contains("[-0.06, 0.06, 0.03]]") && text.contains("0.045], hi"));
    // Unshifted, as this test was measured (the case file shifts by default; the shifted
    // plane is the 2D jet pair's).
    let sets = ["shifting.method=\"none\"".to_string()];
    let mut c = Case::parse(&text, "jet3d (symmetry test)", &sets).unwrap();
    // Probes are the driver's, not the simulation's.
    c.probes = None;
    if symmetric {
        c.symmetry.push(SymmetrySpec {
            point: vec![0.0, 0.0, 0.0],
            normal: vec![1.0, 0.0, 0.0],
        });
    }
    c
}

#[test]
fn half_jet_with_a_plane_equals_the_full_jet() {
    // 500 steps (tU/H ≈ 1.8): the column has hit the plate and spreads along it.
    let r = jet_pair::<2>(&jet_case(false, false), &jet_case(true, false), 500);
    assert!(
        r.force_max > 1e3,
        "the jet has not reached the plate: {}",
        r.force_max
    );
    compare_jet(&r, 1e-8);
    // The probes see the ghosts: on the plane (the stagnation point, a point of the column)
    // and within a support of it, on the plate and in the fluid, every method reads on the
    // half domain what it reads on the full one.
    let at = [
        v2(0.0, 0.04),
        v2(0.004, 0.04),
        v2(0.012, 0.04),
        v2(0.0, 0.06),
        v2(0.006, 0.07),
    ];
    let q = 1000.0 * 100.0 * 100.0;
    for method in [
        alesph::probes::Method::Shepard,
        alesph::probes::Method::Mls,
        alesph::probes::Method::Wall,
    ] {
        let how = alesph::probes::Interpolation {
            method,
            ..Default::default()
        };
        let full = alesph::probes::sample(&r.full, &at, &how).unwrap();
        let half = alesph::probes::sample(&r.half, &at, &how).unwrap();
        for (k, (f, h)) in full.iter().zip(&half).enumerate() {
            assert!(
                f.p.is_finite() && f.fraction > 0.1,
                "{method:?} at {:?}: {f:?}",
                at[k]
            );
            assert!(
                (f.p - h.p).abs() < 1e-9 * q
                    && (f.vel - h.vel).norm() < 1e-9 * 100.0
                    && (f.fraction - h.fraction).abs() < 1e-9,
                "{method:?} at {:?}: full {f:?}, half {h:?}",
                at[k]
            );
        }
    }
}

#[test]
fn half_round_jet_with_a_plane_equals_the_full_jet() {
    // The disc face cut into whole elements by the plane through its axis (sector edges on
    // it); 200 steps (tU/H ≈ 1.3): the column has hit the plate 1D below the face. In this
    // 3D column round-off grows by about 6 % a step whatever the plane (measured: 1e-13 U
    // after one step, 2e-12 Δ after 30, 2.6e-10 Δ after 100, 6e-9 Δ and 7e-8 ρU² after 200),
    // so the tolerance is 1e-6: a mirror defect (a missing ghost, a wrongly cut element)
    // moves the state by orders more.
    let r = jet_pair::<3>(&round_jet_case(false), &round_jet_case(true), 200);
    assert!(
        r.force_max > 100.0,
        "the jet has not reached the plate: {}",
        r.force_max
    );
    compare_jet(&r, 1e-6);
}

// ---------------------------------------------------------------------------------------
// Case-file errors.

fn parse_with(top: &str, extra: &str) -> Result<Case, alesph::config::Error> {
    let text = std::fs::read_to_string(repo().join("cases/jet2d.toml")).unwrap();
    Case::parse(&format!("{top}\n{text}\n{extra}"), "jet2d-sym.toml", &[])
}

#[test]
fn case_file_planes_are_checked() {
    let plane_x = "[[symmetry]]\npoint = [0.0, 0.0]\nnormal = [1.0, 0.0]\n";
    let ok = parse_with("", plane_x).unwrap();
    assert_eq!(ok.symmetry.len(), 1);
    // Not orthogonal: both keys named, with the file.
    let e = parse_with(
        "",
        &format!("{plane_x}[[symmetry]]\npoint = [0.0, 0.0]\nnormal = [1.0, 1.0]\n"),
    )
    .unwrap_err();
    assert_eq!(e.file, "jet2d-sym.toml");
    assert!(
        matches!(&e.problem, Problem::Keys { keys, .. } if keys == &["symmetry[0].normal", "symmetry[1].normal"]),
        "{e}"
    );
    let e = parse_with(
        "",
        "[[symmetry]]\npoint = [0.0, 0.0]\nnormal = [0.0, 0.0]\n",
    )
    .unwrap_err();
    assert_eq!(e.problem.key(), Some("symmetry[0].normal"), "{e}");
    let e = parse_with("", "[[symmetry]]\npoint = [0.0]\nnormal = [1.0, 0.0]\n").unwrap_err();
    assert_eq!(e.problem.key(), Some("symmetry[0].point"), "{e}");
    let e = parse_with(
        "",
        "[[symmetry]]\npoint = [0.0, 0.0]\nnormal = [1.0, 0.0]\nside = 1\n",
    )
    .unwrap_err();
    assert!(e.to_string().contains("side"), "{e}");
    // Gravity across the plane: the mirrored flow would fall the other way.
    let e = parse_with("gravity = [1.0, -9.81]", plane_x).unwrap_err();
    assert!(
        matches!(&e.problem, Problem::Keys { keys, .. } if keys.contains(&"gravity".to_string())),
        "{e}"
    );
    // Along a periodic axis.
    let e = parse_with("", plane_x)
        .and_then(|_| {
            let text = std::fs::read_to_string(repo().join("cases/jet2d.toml")).unwrap();
            Case::parse(
                &format!("{text}\n{plane_x}"),
                "jet2d-sym.toml",
                &["domain.periodic=[true, false]".into()],
            )
        })
        .unwrap_err();
    assert!(
        matches!(&e.problem, Problem::Keys { keys, .. } if keys == &["symmetry[0].normal", "domain.periodic"]),
        "{e}"
    );
}

#[test]
fn a_plane_through_particles_is_a_set_up_error() {
    // The plane x = 0.002 runs through the fill's lattice column (cell-centred at Δ/2).
    let mut c = jet_case(false, false);
    c.symmetry.push(SymmetrySpec {
        point: vec![0.002, 0.0],
        normal: vec![1.0, 0.0],
    });
    match alesph::cases::build::<2>(&c, "jet-sym.toml") {
        Err(e @ alesph::cases::SetupError::Symmetry { .. }) => {
            assert!(e.to_string().starts_with("jet-sym.toml: "), "{e}")
        }
        Err(e) => panic!("another error: {e}"),
        Ok(_) => panic!("accepted"),
    }
}

#[test]
fn half_jet_with_shifting_equals_the_full_jet() {
    // The same with L-NIIPS, the free-surface treatment and the ACS after every step, for
    // 80 steps. Later, at this resolution, the shifting's solves near the inlet face (h|∇C| ≈
    // 0.4, 25 BiCGSTAB iterations) amplify round-off: the full domain with its particles
    // merely stored in the reverse order departs from itself by 8.6e-7 m at step 86 (and the
    // half domain from the full one by 9.4e-7 m), so a longer comparison would test the
    // solver's round-off sensitivity, not the mirror (measured; docs/architecture.md).
    let r = jet_pair::<2>(&jet_case(false, true), &jet_case(true, true), 80);
    assert!(r.full.newton_iterations > 0);
    assert_eq!(r.full.newton_iterations, r.half.newton_iterations);
    compare_jet(&r, 1e-10);
}

/// With a plane, the matrix-free product (its ghost columns folded by their reflections)
/// shifts the half domain as the stored matrix does, with the ACS after: to rounding, with
/// BiCGSTAB solved to 1e-10 so that rounding cannot move its stop.
#[test]
fn the_matrix_free_product_next_to_a_plane_is_the_stored_matrix() {
    let (_, mut stored) = perturbed_pair::<2>(24, 16, 0.1);
    let (_, mut free) = perturbed_pair::<2>(24, 16, 0.1);
    let sp = shifting::Params {
        max_newton: 6,
        min_decrease: 0.0,
        solver: alesph::linalg::Params {
            tol: 1e-10,
            max_iter: 500,
            ..Default::default()
        },
        ..Default::default()
    };
    let a = stored.shift(&sp, true).unwrap();
    let b = free
        .shift(
            &shifting::Params {
                product: shifting::Product::MatrixFree,
                ..sp
            },
            true,
        )
        .unwrap();
    assert!(a.newton_iterations >= 2, "{a:?}");
    assert_eq!(a.newton_iterations, b.newton_iterations);
    for (x, y) in a.history.iter().zip(&b.history) {
        assert!(
            (x - y).abs() <= 1e-12 * x,
            "L∞ {:?} against {:?}",
            a.history,
            b.history
        );
    }
    assert_eq!(a.matrix_blocks, b.matrix_blocks, "the same operator");
    assert!(
        b.matrix_bytes < a.matrix_bytes / 10,
        "{} {}",
        b.matrix_bytes,
        a.matrix_bytes
    );
    let dx = 1.0 / 24.0;
    let (p, q) = (&stored.particles, &free.particles);
    let (mut dp, mut ds) = (0.0f64, 0.0f64);
    for k in 0..p.len() {
        dp = dp.max((p.pos[k] - q.pos[k]).norm() / dx);
        ds = ds
            .max((p.vol[k] - q.vol[k]).abs() / p.vol[k])
            .max((p.mass[k] - q.mass[k]).abs() / p.mass[k]);
    }
    eprintln!("matrix-free against stored next to a plane: positions {dp:.1e} Δ, volume and mass {ds:.1e}");
    assert!(dp < 1e-12 && ds < 1e-12, "{dp:e} {ds:e}");
}
