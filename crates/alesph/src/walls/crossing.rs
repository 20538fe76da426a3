//! Particles that crossed a wall element within a step are put back in front of it.
//!
//! The boundary-integral walls hold the fluid back by pressure alone (paper §2): nothing in
//! the scheme forbids a particle to pass an element when the pressure that should stop it is
//! under-resolved, as where a 100 m/s jet first strikes a cup a few particles across
//! (docs/validation.md, "A defect the cup found"). Behind a wall a particle is lost to the flow
//! without leaving the ledger, and its kernel sums corrupt the fluid in front. This is the
//! inelastic return of DEM and of SPH codes with dynamic boundaries (DualSPHysics keeps
//! particles from crossing by its boundary particles' repulsion): a particle whose path over
//! the step went from the fluid side of an element to its solid side is put back on the fluid
//! side at the distance from the element it had at the step's start, and its velocity
//! relative to the wall loses the component into the wall. The momentum removed is the impulse the wall gave; the caller books it on the wall's
//! force, so the force balance of the step still closes.
//!
//! A crossing of element `k` is recognised by the element's signed distance, `(x − r_k)·n_k`
//! (`n_k` out of the fluid), going from ≤ 0 at the step's start to > 0 at its end, with the
//! crossing point on the element: within half the element's size of `r_k`, or, out to one
//! size, nearer to `r_k` than to any other element near the particle, distances in units of
//! each element's size (so a particle passing round an open sheet's edge or a convex corner
//! is not taken for one through it, and a corner where elements of different sizes meet
//! loses nothing). A particle
//! already behind a wall at the step's start is left alone: this guards the step, it does not
//! judge where particles were put.
//!
//! Which groups are guarded is the case's choice ([`WallGuard`], key `scheme.wall_guard`);
//! by default the fixed ones only. On a moving body the return is a collision: a particle
//! the square's front face sweeps at its corner gives up its normal momentum within one
//! step, and at Δ/L = 0.1 two of them put a spike of +6 on the square's drag coefficient in
//! that step (late drag error 2.2 against 0.3 unguarded, docs/validation.md), while at
//! Δ/L = 0.05 the guard left the drag's RMS error where it was (0.94 against 0.92). Keeping
//! the momentum instead (the position put back alone) does not hold: the 2D cup then stops
//! at 3.0 ms, a particle's density at 0.21 ρ0; and a tolerance of 0.2 element sizes
//! behind the element before a return let two particles of the cup out through the arc by
//! 12 ms (2.5 and 6.1 mm behind it).

use super::Walls;
use crate::domain::Domain;
use crate::math::Vector;
use crate::neighbors::WallList;
use rayon::prelude::*;

/// Which wall groups are guarded against crossings (case key `scheme.wall_guard`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallGuard {
    /// The groups at rest (default; module doc).
    FixedWalls,
    /// Every group, moving bodies too.
    AllWalls,
    /// None: the paper's walls, held by their pressure alone.
    None,
}

impl WallGuard {
    /// Whether each of `walls`' groups is guarded.
    pub fn groups<const D: usize>(self, walls: &Walls<D>) -> Vec<bool> {
        walls
            .groups
            .iter()
            .map(|g| match self {
                WallGuard::FixedWalls => g.motion == super::Motion::Fixed,
                WallGuard::AllWalls => true,
                WallGuard::None => false,
            })
            .collect()
    }
}

/// Elements a returned particle is put back through at most (a concave corner takes two).
const MAX_ROUNDS: usize = 4;

/// What [`return_crossings`] did.
#[derive(Clone, Debug, PartialEq)]
pub struct Info<const D: usize> {
    /// Particles put back.
    pub returned: usize,
    /// The impulse `Σ m Δu_n n` given to each wall group (indexed as `walls.groups`), the
    /// momentum the particles lost, directed into the wall.
    pub impulse: Vec<Vector<D>>,
}

/// The elements a particle at `x0` (start of the step) and `x` (end) crossed, with the walls
/// `walls` placed at the middle of the step (the SSP-RK3 scheme's last stage) and moving at
/// their velocities; `candidates` lists the elements near each particle (rows `0..x.len()`).
/// Returns, per particle that crossed, the element whose plane it crossed on the element.
#[allow(clippy::too_many_arguments)]
fn crossed<const D: usize>(
    domain: &Domain<D>,
    walls: &Walls<D>,
    guarded: &[bool],
    candidates: &WallList<D>,
    i: usize,
    dt: f64,
    x0: Vector<D>,
    x: Vector<D>,
) -> Option<usize> {
    let step = domain.min_image(x - x0);
    let size = |k: usize| {
        if D == 2 {
            walls.area[k]
        } else {
            walls.area[k].sqrt()
        }
    };
    // Elements whose plane the path crossed, with the crossing point (the element's centre
    // then as origin) and its distance from the centre within the plane.
    let mut planes: Vec<(usize, Vector<D>, f64)> = Vec::new();
    for p in candidates.range(i) {
        let k = candidates.k[p] as usize;
        if !guarded[walls.group[k] as usize % guarded.len()] {
            continue;
        }
        let n = walls.normal[k];
        let v = walls.vel[k];
        // The element at the step's start and end.
        let a0 = walls.pos[k] - v * (0.5 * dt);
        let d0 = domain.min_image(x0 - a0).dot(&n);
        let d1 = domain.min_image(x - (a0 + v * dt)).dot(&n);
        if !(d0 <= 0.0 && d1 > 0.0) {
            continue;
        }
        let f = -d0 / (d1 - d0);
        let c = domain.min_image(x0 - a0) + (step - v * dt) * f;
        let lateral = (c - n * c.dot(&n)).norm();
        if lateral <= size(k) {
            planes.push((k, c, lateral));
        }
    }
    planes.sort_by(|a, b| a.2.total_cmp(&b.2).then(a.0.cmp(&b.0)));
    planes.into_iter().find_map(|(k, c, lateral)| {
        // On the element: within half its size of its centre (on a 2D segment exactly), or,
        // out to one size, no other element nearby nearer to the crossing point in units of
        // its own size (elements of different sizes meet at a corner or on an STL mesh).
        if lateral <= 0.5 * size(k) * (1.0 + 1e-9) {
            return Some(k);
        }
        let at = walls.pos[k] + c;
        let dk = c.norm() / size(k);
        let nearer = candidates.range(i).any(|p| {
            let j = candidates.k[p] as usize;
            j != k && domain.min_image(at - walls.pos[j]).norm() / size(j) < dk
        });
        (!nearer).then_some(k)
    })
}

/// Puts back every particle that crossed a wall element within the step of length `dt`
/// (module doc): `pos0` the positions at the step's start, `pos`, `mom` the step's result
/// (changed in place), `mass` the masses; `walls` at the middle of the step and `candidates`
/// the elements near each particle (the last stage's wall list); `guarded` whether each
/// group is guarded (indexed by group modulo its length, so that the symmetry planes' image
/// groups follow their originals). Deterministic and independent of the thread count.
#[allow(clippy::too_many_arguments)]
pub fn return_crossings<const D: usize>(
    domain: &Domain<D>,
    walls: &Walls<D>,
    guarded: &[bool],
    candidates: &WallList<D>,
    dt: f64,
    pos0: &[Vector<D>],
    pos: &mut [Vector<D>],
    mass: &[f64],
    mom: &mut [Vector<D>],
) -> Info<D> {
    let mut info = Info {
        returned: 0,
        impulse: vec![Vector::ZERO; walls.groups.len()],
    };
    if walls.is_empty() || candidates.is_empty() || !guarded.contains(&true) {
        return info;
    }
    let hits: Vec<(usize, usize)> = (0..pos.len())
        .into_par_iter()
        .filter_map(|i| {
            crossed(domain, walls, guarded, candidates, i, dt, pos0[i], pos[i]).map(|k| (i, k))
        })
        .collect();
    for (i, first) in hits {
        // Back to the element's side and to the distance from it the particle had at the
        // step's start (the normal part of its path relative to the wall removed, as its
        // normal velocity is); where that lands it behind a neighbouring element (a concave
        // corner), that one is crossed in turn.
        let mut k = Some(first);
        let mut rounds = 0;
        while let Some(e) = k {
            let n = walls.normal[e];
            let v = walls.vel[e];
            let a0 = walls.pos[e] - v * (0.5 * dt);
            let d0 = domain.min_image(pos0[i] - a0).dot(&n).min(0.0);
            let d1 = domain.min_image(pos[i] - (a0 + v * dt)).dot(&n);
            pos[i] = domain.wrap(pos[i] - n * (d1 - d0).max(0.0));
            let un = (mom[i] * (1.0 / mass[i]) - v).dot(&n);
            if un > 0.0 {
                let j = n * (mass[i] * un);
                mom[i] -= j;
                info.impulse[walls.group[e] as usize] += j;
            }
            rounds += 1;
            k = if rounds < MAX_ROUNDS {
                crossed(domain, walls, guarded, candidates, i, dt, pos0[i], pos[i])
            } else {
                None
            };
        }
        info.returned += 1;
    }
    info
}

/// Undoes the shift of every particle whose shift, from `before` to `pos`, crossed a wall
/// element of a `guarded` group (as in [`return_crossings`]; the walls at rest within the
/// shifting): such a particle goes back to `before`.
/// Returns how many. The shifting alone took particles through the 2D cup's arc, tens of them
/// by 12 ms where the flow's step, returned by [`return_crossings`], took none through
/// (docs/validation.md): a particle held at the shift limit against a wall, step after step,
/// can end a hair behind it, and from there the flow carries it on. The ACS has already
/// corrected the particle's volume, mass and momentum for the shift (§6); those conservative
/// exchanges stay, an error of the order of the undone shift, 2 % Δ at most, on a handful
/// of particles.
pub fn hold_shifts<const D: usize>(
    domain: &Domain<D>,
    walls: &Walls<D>,
    guarded: &[bool],
    candidates: &WallList<D>,
    before: &[Vector<D>],
    pos: &mut [Vector<D>],
) -> usize {
    if walls.is_empty() || candidates.is_empty() || !guarded.contains(&true) {
        return 0;
    }
    let hits: Vec<usize> = (0..pos.len())
        .into_par_iter()
        .filter(|&i| {
            crossed(
                domain, walls, guarded, candidates, i, 0.0, before[i], pos[i],
            )
            .is_some()
        })
        .collect();
    for &i in &hits {
        pos[i] = before[i];
    }
    hits.len()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::walls::{box_2d, polyline_2d, Motion, Slip, WallGroup};

    fn fixed(elements: &[crate::walls::Element<2>]) -> Walls<2> {
        let mut w = Walls::default();
        w.add_group(
            WallGroup {
                name: "w".into(),
                motion: Motion::Fixed,
                slip: Slip::NoSlip,
            },
            elements,
        );
        w
    }

    fn run(
        walls: &Walls<2>,
        x0: &[Vector<2>],
        x: &mut [Vector<2>],
        mom: &mut [Vector<2>],
        dt: f64,
    ) -> Info<2> {
        let domain = Domain {
            lo: Vector([-1.0, -1.0]),
            hi: Vector([2.0, 2.0]),
            periodic: [false; 2],
        };
        let list = WallList::build(&domain, x0, &walls.pos, 0.3).unwrap();
        let mass = vec![2.0; x.len()];
        return_crossings(&domain, walls, &[true], &list, dt, x0, x, &mass, mom)
    }

    /// A particle through the floor of a box comes back to its starting height, without its
    /// normal velocity,
    /// and the impulse is the momentum it lost; one that stayed in front is untouched.
    #[test]
    fn a_particle_through_the_floor_comes_back() {
        let w = fixed(&box_2d(Vector([0.0, 0.0]), Vector([1.0, 1.0]), true, 0.1));
        let x0 = [Vector([0.42, 0.02]), Vector([0.6, 0.05])];
        let mut x = [Vector([0.44, -0.01]), Vector([0.6, 0.04])];
        let mut mom = [Vector([2.0, -3.0]), Vector([0.0, -1.0])];
        let info = run(&w, &x0, &mut x, &mut mom, 0.01);
        assert_eq!(info.returned, 1);
        assert!((x[0].0[0] - 0.44).abs() < 1e-15 && (x[0].0[1] - 0.02).abs() < 1e-15);
        assert_eq!(mom[0].0, [2.0, 0.0]);
        assert_eq!(info.impulse[0].0, [0.0, -3.0]);
        assert_eq!(x[1].0, [0.6, 0.04]);
        assert_eq!(mom[1].0, [0.0, -1.0]);
    }

    /// Into a tank's corner, through both walls: back through both, both normal velocities
    /// gone, the impulse on the tank the momentum lost.
    #[test]
    fn a_particle_into_a_concave_corner_comes_back_through_both_walls() {
        let w = fixed(&box_2d(Vector([0.0, 0.0]), Vector([1.0, 1.0]), true, 0.1));
        let x0 = [Vector([0.01, 0.012])];
        let mut x = [Vector([-0.005, -0.004])];
        let mut mom = [Vector([-3.0, -3.2])];
        let info = run(&w, &x0, &mut x, &mut mom, 0.01);
        assert_eq!(info.returned, 1);
        assert!((x[0] - x0[0]).norm() < 1e-15, "{:?}", x[0]);
        assert_eq!(mom[0].0, [0.0, 0.0]);
        assert_eq!(info.impulse[0].0, [-3.0, -3.2]);
    }

    /// A floor of 0.1 elements meets a wall of 0.02 ones: a particle through the floor next to
    /// the corner, nearer to the wall's small elements' centres than to the floor's, is still
    /// returned.
    #[test]
    fn elements_of_different_sizes_at_a_corner_lose_nothing() {
        let mut e = polyline_2d(&[Vector([0.0, 0.0]), Vector([1.0, 0.0])], false, 0.1);
        e.extend(polyline_2d(
            &[Vector([0.0, 1.0]), Vector([0.0, 0.0])],
            false,
            0.02,
        ));
        let w = fixed(&e);
        let x0 = [Vector([0.01, 0.005])];
        let mut x = [Vector([0.01, -0.005])];
        let mut mom = [Vector([0.0, -1.0])];
        let info = run(&w, &x0, &mut x, &mut mom, 0.01);
        assert_eq!(info.returned, 1);
        assert!((x[0] - x0[0]).norm() < 1e-15, "{:?}", x[0]);
    }

    /// Round an open sheet's end, behind it from the start, or moving away: not a crossing.
    #[test]
    fn passing_an_open_end_or_starting_behind_is_not_a_crossing() {
        // A horizontal plate y = 0, x ∈ [0, 0.5], fluid above (normal −y).
        let w = fixed(&polyline_2d(
            &[Vector([0.0, 0.0]), Vector([0.5, 0.0])],
            false,
            0.1,
        ));
        assert!(w.normal[0].0[1] < 0.0);
        let x0 = [
            Vector([0.56, 0.02]),
            Vector([0.3, -0.05]),
            Vector([0.3, 0.05]),
        ];
        let mut x = [
            Vector([0.58, -0.02]),
            Vector([0.3, -0.08]),
            Vector([0.3, 0.06]),
        ];
        let before = x;
        let mut mom = [Vector([0.0, -1.0]); 3];
        let info = run(&w, &x0, &mut x, &mut mom, 0.01);
        assert_eq!(info.returned, 0);
        assert_eq!(x, before);
    }

    /// A convex corner: a particle going down past a square's right face, beyond the end of
    /// its top face, is in front of the right face all along and is not returned; one going
    /// through the top face near the corner is.
    #[test]
    fn a_convex_corner_returns_only_what_went_through() {
        // Fluid outside the square [0, 1]².
        let w = fixed(&box_2d(Vector([0.0, 0.0]), Vector([1.0, 1.0]), false, 0.1));
        let x0 = [Vector([1.04, 1.01]), Vector([0.97, 1.01])];
        let mut x = [Vector([1.04, 0.98]), Vector([0.97, 0.98])];
        let mut mom = [Vector([0.0, -1.0]); 2];
        let info = run(&w, &x0, &mut x, &mut mom, 0.01);
        assert_eq!(info.returned, 1);
        assert_eq!(x[0].0, [1.04, 0.98]);
        assert!((x[1].0[1] - 1.01).abs() < 1e-12, "{:?}", x[1]);
    }

    /// A shift through the floor is undone; one along it is kept.
    #[test]
    fn a_shift_through_the_floor_is_undone() {
        let w = fixed(&box_2d(Vector([0.0, 0.0]), Vector([1.0, 1.0]), true, 0.1));
        let domain = Domain {
            lo: Vector([-1.0, -1.0]),
            hi: Vector([2.0, 2.0]),
            periodic: [false; 2],
        };
        let before = [Vector([0.42, 0.0005]), Vector([0.62, 0.0005])];
        let mut pos = [Vector([0.42, -0.0005]), Vector([0.6210, 0.0006])];
        let list = WallList::build(&domain, &before, &w.pos, 0.3).unwrap();
        assert_eq!(
            hold_shifts(&domain, &w, &[true], &list, &before, &mut pos),
            1
        );
        assert_eq!(pos[0], before[0]);
        assert_eq!(pos[1].0, [0.6210, 0.0006]);
    }

    /// A wall moving into a particle at rest: the particle is swept up, its velocity along
    /// the normal becomes the wall's, and the impulse is the momentum given.
    #[test]
    fn a_moving_wall_sweeps_up_a_particle() {
        let mut w = Walls::default();
        w.add_group(
            WallGroup {
                name: "piston".into(),
                motion: Motion::Fixed,
                slip: Slip::FreeSlip,
            },
            &polyline_2d(&[Vector([1.0, 0.5]), Vector([0.0, 0.5])], false, 0.1),
        );
        // Fluid below the line: normal +y; the line moves down at 1.
        assert!(w.normal[0].0[1] > 0.0);
        for v in &mut w.vel {
            *v = Vector([0.0, -1.0]);
        }
        let x0 = [Vector([0.45, 0.499])];
        let mut x = [Vector([0.45, 0.499])];
        let mut mom = [Vector([0.0, 0.0])];
        // Over the step the wall goes from y = 0.505 to 0.495.
        let info = run(&w, &x0, &mut x, &mut mom, 0.01);
        assert_eq!(info.returned, 1);
        // Back to its 0.006 in front of the wall, now at 0.495.
        assert!((x[0].0[1] - 0.489).abs() < 1e-12, "{:?}", x[0]);
        assert!((mom[0].0[1] + 2.0).abs() < 1e-12);
        assert!((info.impulse[0].0[1] - 2.0).abs() < 1e-12);
    }

    /// The guard's choice of groups: by default a moving body is left alone (module doc), an
    /// unguarded group returns nothing, and an image group follows its original.
    #[test]
    fn only_the_guarded_groups_return() {
        let mut w = fixed(&box_2d(Vector([0.0, 0.0]), Vector([1.0, 1.0]), true, 0.1));
        w.add_group(
            WallGroup {
                name: "body".into(),
                motion: Motion::Translation {
                    direction: Vector([1.0, 0.0]),
                    law: crate::walls::Law::Constant { u: 0.0 },
                },
                slip: Slip::NoSlip,
            },
            &polyline_2d(&[Vector([0.3, 0.5]), Vector([0.7, 0.5])], false, 0.1),
        );
        assert_eq!(WallGuard::FixedWalls.groups(&w), [true, false]);
        assert_eq!(WallGuard::AllWalls.groups(&w), [true, true]);
        assert_eq!(WallGuard::None.groups(&w), [false, false]);
        let domain = Domain {
            lo: Vector([-1.0, -1.0]),
            hi: Vector([2.0, 2.0]),
            periodic: [false; 2],
        };
        // Through the floor (group 0) and down through the body's line (group 1).
        let x0 = [Vector([0.42, 0.02]), Vector([0.52, 0.52])];
        let list = WallList::build(&domain, &x0, &w.pos, 0.3).unwrap();
        let mass = [1.0; 2];
        for (guarded, returned) in [
            (vec![true, false], 1),
            (vec![true, true], 2),
            (vec![false, false], 0),
            (vec![true, false, true, false], 1),
        ] {
            let mut x = [Vector([0.42, -0.01]), Vector([0.52, 0.48])];
            let mut mom = [Vector([0.0, -1.0]); 2];
            let info = return_crossings(
                &domain, &w, &guarded, &list, 0.01, &x0, &mut x, &mass, &mut mom,
            );
            assert_eq!(info.returned, returned, "{guarded:?}");
            let mut x = [Vector([0.42, -0.01]), Vector([0.52, 0.48])];
            assert_eq!(
                hold_shifts(&domain, &w, &guarded, &list, &x0, &mut x),
                returned
            );
        }
    }
}
