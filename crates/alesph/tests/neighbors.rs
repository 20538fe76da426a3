//! The cell-list neighbour search against the O(N²) reference.
//!
//! `CellGrid::build` + `NeighborList::build` must find exactly the pairs that
//! `naive_neighbors` finds, in 2D and 3D, with every axis periodic, some axes periodic and
//! none, on a box whose lower corner is not the origin and whose edges are not multiples of
//! the radius (so that the bins are wider than the radius and the origin shift matters).
//! The points are pseudo-random (a fixed-seed xorshift generator), plus a few placed on the
//! faces of the box, where binning and minimum images are most fragile.
//!
//! No tolerance is involved: neighbour sets must be equal, and the stored `dr` and `r` must
//! be bit-for-bit what `Domain::min_image` and `Vector::norm` give for the pair (the list is
//! documented as storing exactly those). The list must also be bit-identical whatever the
//! number of threads. A Verlet list (candidates binned with a skin, then
//! `NeighborList::refine`d at positions moved by less than half the skin) must meet the same
//! checks at the new positions.

mod support;

use alesph::domain::Domain;
use alesph::math::Vector;
use alesph::neighbors::{naive_neighbors, CellGrid, Error, NeighborList};
use alesph::parallel::with_threads;
use support::{neighbours, perturb, XorShift64Star};

/// `n` random points in `[lo, hi)`, then a few on the faces `lo` and just below `hi`.
fn random_points<const D: usize>(domain: &Domain<D>, n: usize, seed: u64) -> Vec<Vector<D>> {
    let mut rng = XorShift64Star::new(seed);
    let len = domain.lengths();
    let mut pos: Vec<Vector<D>> = (0..n)
        .map(|_| {
            let mut x = Vector::ZERO;
            for a in 0..D {
                x.0[a] = domain.lo.0[a] + rng.uniform() * len.0[a];
            }
            x
        })
        .collect();
    for k in 0..2 * D {
        let a = k % D;
        let mut x = pos[k];
        x.0[a] = if k < D {
            domain.lo.0[a]
        } else {
            domain.hi.0[a] - 1e-12 * len.0[a]
        };
        pos.push(x);
    }
    pos
}

/// `nl` holds exactly the pairs of the naive search, and every stored separation is the
/// minimum image, bit for bit.
fn check_list<const D: usize>(
    nl: &NeighborList<D>,
    domain: &Domain<D>,
    pos: &[Vector<D>],
    radius: f64,
) {
    let naive = naive_neighbors(domain, pos, radius);
    assert_eq!(nl.len(), pos.len());
    assert_eq!(nl.start.len(), pos.len() + 1);
    assert_eq!(nl.j.len(), nl.dr.len());
    assert_eq!(nl.j.len(), nl.r.len());
    let mut total = 0;
    let mut across = false;
    for i in 0..pos.len() {
        let range = nl.range(i);
        assert!(range.end <= nl.start[i + 1], "row {i} overflows its slots");
        let mut js: Vec<usize> = nl.j[range.clone()].iter().map(|&j| j as usize).collect();
        js.sort_unstable();
        assert_eq!(
            js, naive[i],
            "periodic {:?}: neighbours of particle {i} at {:?} differ",
            domain.periodic, pos[i]
        );
        total += js.len();
        for p in range {
            let j = nl.j[p] as usize;
            let dr = domain.min_image(pos[i] - pos[j]);
            for a in 0..D {
                assert_eq!(
                    nl.dr[p].0[a].to_bits(),
                    dr.0[a].to_bits(),
                    "pair ({i}, {j}) axis {a}: stored dr {:?}, min image {:?}",
                    nl.dr[p],
                    dr
                );
            }
            assert_eq!(nl.r[p].to_bits(), dr.norm().to_bits(), "pair ({i}, {j}): r");
            across |= (pos[i] - pos[j]).norm() >= radius;
        }
    }
    assert_eq!(nl.pairs(), total);
    // The test means something only if there are many pairs, some of them across faces.
    assert!(
        total > 10 * pos.len(),
        "too few pairs ({total}) for a meaningful test"
    );
    if domain.periodic.iter().any(|&p| p) {
        assert!(across, "no pair across a periodic face was exercised");
    }
}

/// The cell list equals the naive search on random points.
fn check_against_naive<const D: usize>(domain: &Domain<D>, n: usize, radius: f64, seed: u64) {
    let pos = random_points(domain, n, seed);
    let nl = neighbours(domain, &pos, radius);
    assert_eq!(nl.start[0], 0);
    check_list(&nl, domain, &pos, radius);
}

/// A Verlet list: candidates binned with a skin at the old positions, refined at positions
/// moved by less than half the skin, must equal the naive search at the new positions.
fn check_refine<const D: usize>(domain: &Domain<D>, n: usize, radius: f64, seed: u64) {
    let skin = 0.2;
    let pos0 = random_points(domain, n, seed);
    let candidates = neighbours(domain, &pos0, radius * (1.0 + skin));
    let mut rng = XorShift64Star::new(seed + 1000);
    let max_move = 0.499 * skin * radius / (D as f64).sqrt();
    // Open axes: the candidates' bounding box may be left, which refine must not mind.
    let mut pos1 = pos0.clone();
    perturb(domain, &mut pos1, || max_move * rng.symmetric());
    let mut nl = NeighborList::default();
    let refine = |nl: &mut NeighborList<D>| nl.refine(&candidates, domain, &pos1, radius);
    refine(&mut nl);
    check_list(&nl, domain, &pos1, radius);
    // Refining again into the same storage, with 1 and with 2 threads, changes nothing.
    let mut again = nl.clone();
    with_threads(1, || refine(&mut again));
    assert_lists_identical(&nl, &again);
    with_threads(2, || refine(&mut again));
    assert_lists_identical(&nl, &again);
    // Candidates of indices alone (a Verlet list's) refine to the same list.
    let grid = CellGrid::build(domain, &pos0, radius * (1.0 + skin)).unwrap();
    let mut indices = NeighborList::default();
    indices.build_indices_into(&grid, domain, &pos0, pos0.len(), radius * (1.0 + skin));
    assert!(indices.dr.is_empty() && indices.r.is_empty());
    assert_eq!(
        (&indices.j, &indices.start),
        (&candidates.j, &candidates.start)
    );
    let mut from_indices = NeighborList::default();
    from_indices.refine(&indices, domain, &pos1, radius);
    assert_lists_identical(&nl, &from_indices);
    // The compact and lean refinements: every row the same pairs in the same order, the
    // arrays no longer than the pairs, on 1 and 2 threads, into fresh and into used storage
    // (a lean list's and a stored one's); the lean list's `dr`, measured again, the same bits.
    assert!(nl.stores_geometry() && !indices.stores_geometry());
    let mut lean_used = NeighborList::default();
    lean_used.refine_lean(&indices, domain, &pos0, radius);
    for threads in [1, 2] {
        for lean in [false, true] {
            for mut compact in [NeighborList::default(), nl.clone(), lean_used.clone()] {
                with_threads(threads, || match lean {
                    false => compact.refine_compact(&indices, domain, &pos1, radius),
                    true => compact.refine_lean(&indices, domain, &pos1, radius),
                });
                assert_eq!(compact.stores_geometry(), !lean);
                assert_eq!(compact.len(), nl.len());
                assert_eq!(compact.j.len(), nl.pairs());
                assert_eq!(compact.r.len(), nl.pairs());
                assert_eq!(compact.dr.len(), if lean { 0 } else { nl.pairs() });
                for i in 0..nl.len() {
                    let (a, b) = (nl.range(i), compact.range(i));
                    assert_eq!(nl.j[a.clone()], compact.j[b.clone()], "row {i}");
                    assert_eq!(nl.r[a.clone()], compact.r[b.clone()], "row {i}");
                    for (p, q) in a.zip(b) {
                        let (dr, r) = compact.geometry(i, q);
                        assert_eq!((dr.0, r.to_bits()), (nl.dr[p].0, nl.r[p].to_bits()));
                        assert_eq!(nl.geometry(i, p), (nl.dr[p], nl.r[p]));
                    }
                }
            }
        }
    }
}

fn domain2(periodic: [bool; 2]) -> Domain<2> {
    Domain {
        lo: Vector([-0.3, 0.2]),
        hi: Vector([0.9, 1.25]),
        periodic,
    }
}

fn domain3(periodic: [bool; 3]) -> Domain<3> {
    Domain {
        lo: Vector([-0.4, 0.1, 0.25]),
        hi: Vector([0.65, 1.2, 1.3]),
        periodic,
    }
}

#[test]
fn cell_list_matches_naive_2d() {
    for (k, periodic) in [[true, true], [true, false], [false, true], [false, false]]
        .into_iter()
        .enumerate()
    {
        check_against_naive(&domain2(periodic), 600, 0.13, 11 + k as u64);
    }
}

#[test]
fn cell_list_matches_naive_3d() {
    for (k, periodic) in [
        [true, true, true],
        [true, false, true],
        [false, true, false],
        [false, false, false],
    ]
    .into_iter()
    .enumerate()
    {
        check_against_naive(&domain3(periodic), 600, 0.27, 101 + k as u64);
    }
}

fn assert_lists_identical<const D: usize>(a: &NeighborList<D>, b: &NeighborList<D>) {
    assert_eq!(a.start, b.start);
    assert_eq!(a.len, b.len);
    assert_eq!(a.j, b.j);
    assert_eq!(a.dr.len(), b.dr.len());
    for (p, (x, y)) in a.dr.iter().zip(&b.dr).enumerate() {
        for d in 0..D {
            assert_eq!(x.0[d].to_bits(), y.0[d].to_bits(), "pair {p}: dr");
        }
    }
    let ra: Vec<u64> = a.r.iter().map(|r| r.to_bits()).collect();
    let rb: Vec<u64> = b.r.iter().map(|r| r.to_bits()).collect();
    assert_eq!(ra, rb);
}

#[test]
fn refined_verlet_list_matches_naive() {
    check_refine(&domain2([true, true]), 600, 0.13, 21);
    check_refine(&domain2([false, true]), 600, 0.13, 22);
    check_refine(&domain3([true, false, true]), 600, 0.27, 23);
    check_refine(&domain3([false, false, false]), 600, 0.27, 24);
}

/// Enough points for several of the builder's 512-particle chunks, so that two threads
/// really split the work.
#[test]
fn list_does_not_depend_on_thread_count() {
    let d2 = domain2([true, false]);
    let p2 = random_points(&d2, 3000, 7);
    let a = with_threads(1, || neighbours(&d2, &p2, 0.07));
    let b = with_threads(2, || neighbours(&d2, &p2, 0.07));
    assert!(a.pairs() > 10 * p2.len());
    assert_lists_identical(&a, &b);

    let d3 = domain3([true, false, true]);
    let p3 = random_points(&d3, 3000, 8);
    let a = with_threads(1, || neighbours(&d3, &p3, 0.2));
    let b = with_threads(2, || neighbours(&d3, &p3, 0.2));
    assert!(a.pairs() > 10 * p3.len());
    assert_lists_identical(&a, &b);
}

#[test]
fn short_periodic_axis_is_an_error() {
    let d2 = Domain::<2> {
        lo: Vector([0.0, 0.0]),
        hi: Vector([1.0, 2.0]),
        periodic: [true, true],
    };
    let pos = random_points(&d2, 50, 3);
    // Axis 0 holds 1/0.4 = 2.5 supports, axis 1 holds 5.
    match CellGrid::build(&d2, &pos, 0.4) {
        Err(Error::PeriodicAxisTooShort {
            axis,
            length,
            support,
        }) => {
            assert_eq!(axis, 0);
            assert_eq!(length, 1.0);
            assert_eq!(support, 0.4);
        }
        other => panic!("expected PeriodicAxisTooShort, got {other:?}"),
    }
    // 3.3 supports is enough.
    assert!(CellGrid::build(&d2, &pos, 0.3).is_ok());
    // A short axis that is not periodic is fine.
    let open = Domain {
        periodic: [false, true],
        ..d2
    };
    assert!(CellGrid::build(&open, &pos, 0.4).is_ok());

    let d3 = Domain::<3> {
        lo: Vector([0.0, 0.0, 0.0]),
        hi: Vector([2.0, 2.0, 1.0]),
        periodic: [true, false, true],
    };
    let pos = random_points(&d3, 50, 4);
    assert!(matches!(
        CellGrid::build(&d3, &pos, 0.45),
        Err(Error::PeriodicAxisTooShort { axis: 2, .. })
    ));
}

#[test]
fn non_finite_position_is_an_error() {
    let d2 = domain2([true, true]);
    let mut pos = random_points(&d2, 20, 5);
    pos[13].0[1] = f64::NAN;
    assert_eq!(
        CellGrid::build(&d2, &pos, 0.1).err(),
        Some(Error::NonFinitePosition { index: 13 })
    );
}

/// The lists of a rank's owned rows (`NeighborList::build_rows`, `VerletList::rebuild_rows`):
/// the first rows of the full lists, with the same neighbours among every particle in the
/// same order, and no row beyond them, also after a rebinning inside `pairs`.
#[test]
fn owned_rows_are_the_first_rows_of_the_full_lists() {
    use alesph::neighbors::VerletList;
    let domain = Domain {
        lo: Vector::ZERO,
        hi: Vector([1.0, 0.7]),
        periodic: [true, false],
    };
    let pos = random_points(&domain, 600, 7);
    let (radius, rows) = (0.09, 350);
    let grid = CellGrid::build(&domain, &pos, radius).unwrap();
    let full = NeighborList::build(&grid, &domain, &pos, radius);
    let owned = NeighborList::build_rows(&grid, &domain, &pos, rows, radius);
    assert_eq!(owned.len(), rows);
    for i in 0..rows {
        assert_eq!(owned.j[owned.range(i)], full.j[full.range(i)], "row {i}");
    }
    let (mut a, mut b) = (VerletList::default(), VerletList::default());
    a.rebuild(&domain, &pos, radius * 1.2).unwrap();
    b.rebuild_rows(&domain, &pos, rows, radius * 1.2).unwrap();
    // Moved by more than half the skin: `pairs` rebins, keeping the rows.
    let moved: Vec<Vector<2>> = pos
        .iter()
        .map(|x| domain.wrap(*x + Vector([0.011, 0.0])))
        .collect();
    let (mut la, mut lb) = (NeighborList::default(), NeighborList::default());
    a.pairs(&domain, &moved, radius * 1.2, radius, &mut la)
        .unwrap();
    b.pairs(&domain, &moved, radius * 1.2, radius, &mut lb)
        .unwrap();
    assert_eq!(lb.len(), rows);
    for i in 0..rows {
        assert_eq!(
            lb.j[lb.range(i)],
            la.j[la.range(i)],
            "row {i} after rebinning"
        );
    }
}
