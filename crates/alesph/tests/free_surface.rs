//! Free-surface detection (`alesph::free_surface`, issue 12 item 2): square and cube patches in
//! free space are marked on their outer layer only, with the next layer as the second layer
//! (also with perturbed positions); a patch filling a walled box is not marked at all; a patch
//! on a floor is marked on its open sides only, down to the floor also where the floor goes on
//! beyond the patch; the serial and threaded paths agree exactly.
//!
//! Lattices use the spacing Δ = 1/16 (binary-exact positions and separations) with `h = 2Δ`, as
//! every case file does (`h_over_dx = 2`): a particle two rows below the surface is then exactly
//! `h` from it, outside the strict second-layer radius, so the expected layers are exact.

mod support;

use alesph::domain::Domain;
use alesph::free_surface::{Detection, Flag, Info, Params};
use alesph::math::Vector;
use alesph::parallel::with_threads;
use alesph::particles::Particles;
use alesph::solver::{Scheme, Simulation};
use alesph::walls::{self, Motion, Slip, WallGroup, Walls};
use support::{flow_params, tait, unit_tank, XorShift64Star};

const DX: f64 = 1.0 / 16.0;

/// A cell-centred lattice of `n^D` particles of spacing [`DX`] filling `[0, nΔ]^D`, with the
/// integer index of each particle.
fn patch<const D: usize>(n: usize) -> (Vec<Vector<D>>, Vec<[usize; D]>, f64) {
    let side = Domain {
        lo: Vector::ZERO,
        hi: Vector::splat(n as f64 * DX),
        periodic: [false; D],
    };
    let (pos, vol) = alesph::cases::lattice(&side, DX).unwrap();
    let idx = pos
        .iter()
        .map(|x| x.0.map(|xa| (xa / DX - 0.5).round() as usize))
        .collect();
    (pos, idx, vol)
}

/// A simulation of the particles at rest in the open box `[−5, 5]^D` (much larger than any
/// patch here), with `walls`.
fn at_rest<const D: usize>(
    pos: Vec<Vector<D>>,
    vol: f64,
    dx: f64,
    walls: Walls<D>,
) -> Simulation<D> {
    let domain = Domain {
        lo: Vector::splat(-5.0),
        hi: Vector::splat(5.0),
        periodic: [false; D],
    };
    let n = pos.len();
    let p = Particles::new(pos, vec![vol; n], &vec![1.0; n], &vec![Vector::ZERO; n]);
    Simulation::new(domain, p, flow_params(tait(), dx, Scheme::default())).with_walls(walls)
}

/// `(min, max)` of `∇·r` over the particles selected.
fn range<const D: usize>(det: &Detection<D>, sel: impl Fn(usize) -> bool) -> (f64, f64) {
    let mut r = (f64::INFINITY, f64::NEG_INFINITY);
    for (i, &d) in det.div_r.iter().enumerate() {
        if sel(i) {
            r = (r.0.min(d), r.1.max(d));
        }
    }
    r
}

/// The flag expected at depth `d` (lattice rows) below the nearest open side.
fn expected(depth: usize) -> Flag {
    match depth {
        0 => Flag::Surface,
        1 => Flag::SecondLayer,
        _ => Flag::Interior,
    }
}

/// Detection on an `n^D` patch in free space: every particle's flag follows from its depth
/// below the nearest face; returns the detection and its counts.
fn free_patch<const D: usize>(n: usize) -> (Detection<D>, Info, Vec<usize>) {
    let (pos, idx, vol) = patch::<D>(n);
    let sim = at_rest(pos, vol, DX, Walls::default());
    let (det, info) = sim.free_surface(&Params::default()).unwrap();
    let depth: Vec<usize> = idx
        .iter()
        .map(|c| c.iter().map(|&k| k.min(n - 1 - k)).min().unwrap())
        .collect();
    for (i, &d) in depth.iter().enumerate() {
        assert_eq!(
            det.flag[i],
            expected(d),
            "{D}D particle {:?} at depth {d}: ∇·r = {:.4}, n = {:?}",
            idx[i],
            det.div_r[i],
            det.normal[i]
        );
    }
    for d in 0..4 {
        let (lo, hi) = range(&det, |i| depth[i] == d);
        eprintln!("{D}D patch {n}^{D}: depth {d}: ∇·r in [{lo:.4}, {hi:.4}]");
    }
    eprintln!("{D}D patch {n}^{D}: {info:?}");
    (det, info, depth)
}

#[test]
fn square_patch_in_free_space_is_marked_on_its_outer_row_only() {
    let n = 20;
    let (det, info, depth) = free_patch::<2>(n);
    // 4(n − 1) outer particles, 4(n − 3) in the next ring, the rest inside.
    assert_eq!(info.surface, 4 * (n - 1));
    assert_eq!(info.second_layer, 4 * (n - 3));
    assert_eq!(info.particles, n * n);
    // Normals of the mid-edge surface particles point straight out.
    for (i, &d) in depth.iter().enumerate() {
        if d == 0 {
            let x = det.normal[i];
            assert!((x.norm() - 1.0).abs() < 1e-12, "unit normal, got {x:?}");
        }
    }
    let mid = (n / 2) as f64;
    let (pos, _, _) = patch::<2>(n);
    let i = pos
        .iter()
        .position(|x| (x.0[0] / DX - 0.5 - mid).abs() < 1e-9 && x.0[1] < DX)
        .unwrap();
    let nb = det.normal[i];
    assert!(
        nb.0[1] < -0.999 && nb.0[0].abs() < 0.05,
        "bottom edge normal {nb:?}"
    );
}

#[test]
fn cube_patch_in_free_space_is_marked_on_its_outer_layer_only() {
    let n = 10;
    let (_, info, _) = free_patch::<3>(n);
    assert_eq!(info.surface, n.pow(3) - (n - 2).pow(3));
    assert_eq!(info.second_layer, (n - 2).pow(3) - (n - 4).pow(3));
}

/// A full tank: the wall term of `∇·r` and its division by `γ` keep every particle next to a
/// wall at `D` within 4 % (measured: 2D [1.959, 2.035], 3D [2.975, 3.068], the wall
/// quadrature's error at Δ/2 from the elements, largest in the corners), far from the candidate
/// thresholds 15 % (2D) and 8 % (3D) below `D`, so nothing is even a candidate. Without `γ`
/// the first row reads 1.43 and the corners 1.03: 76 candidates in 2D.
fn full_tank<const D: usize>(n: usize) {
    let (_, pos, vol, w) = unit_tank::<D>(n);
    let dx = 1.0 / n as f64;
    let sim = at_rest(pos, vol, dx, w);
    let (det, info) = sim.free_surface(&Params::default()).unwrap();
    let (lo, hi) = range(&det, |_| true);
    eprintln!("{D}D full tank {n}^{D}: ∇·r in [{lo:.4}, {hi:.4}]; {info:?}");
    assert!(det.flag.iter().all(|&f| f == Flag::Interior));
    assert_eq!(info.candidates, 0);
    let dim = D as f64;
    assert!(
        (lo - dim).abs() < 0.04 * dim && (hi - dim).abs() < 0.04 * dim,
        "∇·r in [{lo}, {hi}] in a full tank"
    );
}

#[test]
fn patch_filling_a_walled_box_is_not_marked() {
    full_tank::<2>(20);
    full_tank::<3>(10);
}

/// A 2D patch of `n²` particles on a floor (y = 0) reaching `overhang` beyond the patch on
/// each side, open on the other three sides (with `perturb`, each coordinate moved by up to
/// ±0.1Δ).
fn patch_on_floor(n: usize, overhang: f64, perturb: bool) -> (Simulation<2>, Vec<[usize; 2]>) {
    let (mut pos, idx, vol) = patch::<2>(n);
    if perturb {
        let mut rng = XorShift64Star::new(12);
        for x in pos.iter_mut() {
            for a in 0..2 {
                x.0[a] += 0.1 * DX * rng.symmetric();
            }
        }
    }
    let mut w = Walls::default();
    // Left to right: the fluid on the left of the travel direction is above.
    let ends = [
        Vector([-overhang, 0.0]),
        Vector([n as f64 * DX + overhang, 0.0]),
    ];
    let floor = walls::polyline_2d(&ends, false, DX);
    w.add_group(
        WallGroup {
            name: "floor".into(),
            motion: Motion::Fixed,
            slip: Slip::FreeSlip,
        },
        &floor,
    );
    (at_rest(pos, vol, DX, w), idx)
}

/// Checks the flags of a patch on a floor against the depth below its open sides; returns
/// the detection, the counts and the depths.
fn check_on_floor(
    sim: &Simulation<2>,
    idx: &[[usize; 2]],
    n: usize,
    params: &Params,
) -> (Detection<2>, Info, Vec<usize>) {
    let (det, info) = sim.free_surface(params).unwrap();
    // Depth below the open sides only: the floor is not a surface.
    let depth: Vec<usize> = idx
        .iter()
        .map(|&[i, j]| i.min(n - 1 - i).min(n - 1 - j))
        .collect();
    for (p, &d) in depth.iter().enumerate() {
        assert_eq!(
            det.flag[p],
            expected(d),
            "particle {:?} at depth {d}: ∇·r = {:.4}, n = {:?}",
            idx[p],
            det.div_r[p],
            det.normal[p]
        );
    }
    // Three open sides of n particles sharing two corners; the ring below them.
    assert_eq!(info.surface, 3 * n - 2);
    assert_eq!(info.second_layer, 3 * (n - 2));
    (det, info, depth)
}

#[test]
fn wall_side_is_unmarked_and_open_sides_are_marked() {
    let n = 20;
    let (sim, idx) = patch_on_floor(n, 0.0, false);
    let (det, info, depth) = check_on_floor(&sim, &idx, n, &Params::default());
    let floor_row = |p: usize| idx[p][1] == 0 && depth[p] >= 2;
    let (lo, hi) = range(&det, floor_row);
    eprintln!("floor row away from the open sides: ∇·r in [{lo:.4}, {hi:.4}]; {info:?}");
    // As in the full tank (measured [1.976, 1.982]).
    assert!((lo - 2.0).abs() < 0.08 && (hi - 2.0).abs() < 0.08);
}

/// A floor longer than the patch (dry under empty space beside it): the open sides are still
/// surface down to the floor with the default fluid-only umbrella scan. Letting the wall
/// elements cover (`scan_walls`) hides the two lowest particles of each side — the dry floor
/// lies in their umbrella — which is why it is not the default.
#[test]
fn contact_line_on_a_longer_floor_is_surface() {
    let n = 20;
    let (sim, idx) = patch_on_floor(n, 1.0, false);
    let (det, _, _) = check_on_floor(&sim, &idx, n, &Params::default());
    let contact: Vec<usize> = (0..idx.len())
        .filter(|&p| idx[p][0] == 0 && idx[p][1] < 2)
        .collect();
    for &p in &contact {
        eprintln!(
            "contact line {:?}: ∇·r = {:.4}, n = {:?}",
            idx[p], det.div_r[p], det.normal[p]
        );
    }
    let with_walls = Params {
        scan_walls: true,
        ..Params::default()
    };
    let (det, _) = sim.free_surface(&with_walls).unwrap();
    let flags: Vec<Flag> = contact.iter().map(|&p| det.flag[p]).collect();
    assert_eq!(flags, [Flag::Interior, Flag::SecondLayer]);
}

/// A free patch with every coordinate moved by up to ±0.1Δ: the outer row stays surface and
/// nothing deeper is; the second layer reaches the row at depth 2 where a perturbation brings
/// it within `h` of a surface particle (measured: 30 of them), and nothing at depth 3 or more
/// is marked.
#[test]
fn perturbed_patch_keeps_its_outer_row() {
    let n = 20;
    let (mut pos, idx, vol) = patch::<2>(n);
    let mut rng = XorShift64Star::new(7);
    for x in pos.iter_mut() {
        for a in 0..2 {
            x.0[a] += 0.1 * DX * rng.symmetric();
        }
    }
    let sim = at_rest(pos, vol, DX, Walls::default());
    let (det, info) = sim.free_surface(&Params::default()).unwrap();
    let mut layer_at_2 = 0;
    for (p, c) in idx.iter().enumerate() {
        let d = c.iter().map(|&k| k.min(n - 1 - k)).min().unwrap();
        let f = det.flag[p];
        match d {
            0 => assert_eq!(f, Flag::Surface, "{c:?}"),
            1 => assert_eq!(f, Flag::SecondLayer, "{c:?}"),
            2 => {
                assert_ne!(f, Flag::Surface, "{c:?}");
                layer_at_2 += (f == Flag::SecondLayer) as usize;
            }
            _ => assert_eq!(f, Flag::Interior, "{c:?}"),
        }
    }
    eprintln!("perturbed patch: {layer_at_2} second-layer particles at depth 2; {info:?}");
    assert_eq!(info.surface, 4 * (n - 1));
}

/// Runs the detection on the perturbed patch on a floor with the given path and threads.
fn detection(parallel: bool, threads: usize) -> (Detection<2>, Info) {
    let (sim, _) = patch_on_floor(16, 0.0, true);
    with_threads(threads, || {
        sim.free_surface(&Params {
            parallel,
            ..Params::default()
        })
        .unwrap()
    })
}

#[test]
fn serial_and_threaded_paths_agree_exactly() {
    let (serial, info) = detection(false, 1);
    assert!(info.surface > 0 && info.second_layer > 0 && info.candidates > info.surface);
    for threads in [1, 2] {
        let (par, pinfo) = detection(true, threads);
        assert_eq!(pinfo, info);
        assert_eq!(par.flag, serial.flag);
        // Bitwise: every particle is decided alone, in the same order of its pairs.
        let bits = |d: &Detection<2>| -> Vec<u64> {
            d.div_r
                .iter()
                .chain(d.normal.iter().flat_map(|v| v.0.iter()))
                .map(|x| x.to_bits())
                .collect()
        };
        assert_eq!(bits(&par), bits(&serial));
    }
}
