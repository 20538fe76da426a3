//! Shifting next to an inlet face (issue 12, item 4 with item 3): the particles whose kernel
//! support reaches a face with `Motion::Inflow` are held by L-NIIPS and left out of `L∞(∇C)`.
//! Regression test for the coarse jet's failure at tU/H ≈ 3.5 (the emitter's sawtooth gap
//! under the face, filled step after step by the shifting, squeezed the top rows against the
//! face; docs/validation.md, "Open flows").

mod support;
use alesph::kernel::{Kernel, WendlandC6};
use alesph::math::Vector;
use alesph::neighbors::{NeighborList, WallList};
use alesph::parallel::SerialComm;
use alesph::shifting::{inlet_band, lniips, Pairs, Params};
use alesph::walls::{Motion, Slip, WallGroup, Walls};
use support::{neighbours, perturb, unit_tank, XorShift64};

/// A perturbed lattice in the closed unit square whose top side is a fixed wall (`inflow =
/// false`) or an inlet face (`true`); returns the shifts, the band mask and the L∞ history.
fn shift_tank(inflow: bool) -> (Vec<Vector<2>>, Vec<bool>, Vec<f64>) {
    let n = 20;
    let (domain, mut pos, vol, tank) = unit_tank::<2>(n);
    let dx = 1.0 / n as f64;
    let mut rng = XorShift64(7);
    perturb(&domain, &mut pos, || (2.0 * rng.uniform() - 1.0) * 0.1 * dx);
    // The same elements regrouped: the top side becomes the group "face".
    let (mut sides, mut top) = (Vec::new(), Vec::new());
    for k in 0..tank.len() {
        let e = alesph::walls::Element {
            pos: tank.pos[k],
            normal: tank.normal[k],
            area: tank.area[k],
        };
        if tank.pos[k].0[1] > 1.0 - 1e-12 {
            top.push(e);
        } else {
            sides.push(e);
        }
    }
    let mut walls = Walls::default();
    let group = |name: &str, motion| WallGroup {
        name: name.into(),
        motion,
        slip: Slip::FreeSlip,
    };
    walls.add_group(group("sides", Motion::Fixed), &sides);
    let motion = if inflow {
        Motion::Inflow {
            direction: Vector([0.0, -1.0]),
            speed: 1.0,
            ramp: 0.0,
        }
    } else {
        Motion::Fixed
    };
    walls.add_group(group("face", motion), &top);
    let k = WendlandC6::<2>::new(2.0 * dx);
    let support = k.support();
    let wall_pos = walls.pos.clone();
    let mut refresh = |p: &[Vector<2>], out: &mut NeighborList<2>, w: &mut WallList<2>| {
        *out = neighbours(&domain, p, support);
        *w = WallList::build(&domain, p, &wall_pos, support)?;
        Ok(())
    };
    let wl0 = WallList::build(&domain, &pos, &wall_pos, support).unwrap();
    let band: Vec<bool> = (0..pos.len())
        .map(|i| inlet_band(&wl0, &walls, i))
        .collect();
    let params = Params {
        max_shift: None,
        ..Params::default()
    };
    let before_pos = pos.clone();
    let (mut before, mut scratch) = (Pairs::default(), Pairs::default());
    let (info, total) = lniips(
        &k,
        &domain,
        dx,
        &mut pos,
        &vec![vol; before_pos.len()],
        &walls,
        &mut refresh,
        &params,
        &SerialComm,
        &mut before,
        &mut scratch,
    )
    .unwrap();
    for (i, t) in total.iter().enumerate() {
        assert!(((pos[i] - before_pos[i]) - *t).norm() < 1e-15);
    }
    (total, band, info.history)
}

#[test]
fn particles_whose_support_reaches_an_inlet_face_are_not_shifted() {
    let (total, band, history) = shift_tank(true);
    let dx = 0.05;
    let held = band.iter().filter(|&&b| b).count();
    // The support 2h = 4Δ reaches the face from the top four rows: 4 × 20 particles.
    assert_eq!(held, 80, "band of {held} particles");
    for (t, &b) in total.iter().zip(&band) {
        if b {
            assert_eq!(*t, Vector::ZERO, "a particle of the inlet band moved");
        }
    }
    let moved = total.iter().filter(|t| t.norm() > 1e-3 * dx).count();
    assert!(moved > 200, "only {moved} particles shifted below the band");
    assert!(
        history.last().unwrap() < &(0.5 * history[0]),
        "L∞ over the particles below the band did not fall: {history:?}"
    );
    // The same tank with a fixed top wall shifts the top rows too: the hold is the inlet's.
    let (total, _, _) = shift_tank(false);
    let top_moved = total
        .iter()
        .zip(&band)
        .filter(|(t, &b)| b && t.norm() > 1e-3 * dx)
        .count();
    assert!(
        top_moved > 40,
        "only {top_moved} top-row particles moved under a fixed wall"
    );
}
