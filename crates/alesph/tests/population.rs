//! Particle populations that change during a run (issue 12, item 1 and the library half of
//! item 5): retain and append act on every array at once and never reissue an id; an outlet
//! removes what leaves with the mass booked to round-off; a step after a change equals the
//! step of a fresh simulation of the same particles; checkpoints carry the change bit for bit.

mod support;

use alesph::cases::{lattice, Uniform};
use alesph::checkpoint::{self, Checkpoint};
use alesph::domain::Domain;
use alesph::math::Vector;
use alesph::particles::Particles;
use alesph::population::{Insert, RemoveInside, RemoveOutside};
use alesph::solver::{Scheme, Simulation};
use std::collections::{BTreeSet, HashMap};
use support::{advance, flow_params, tait, taylor_green, XorShift64};

/// Particles with a distinct value in every array, so that a mix-up between arrays shows.
fn tagged(n: usize, offset: f64) -> Particles<2> {
    let pos = (0..n)
        .map(|i| Vector([i as f64 + offset, -(i as f64)]))
        .collect();
    let vol = (0..n).map(|i| 1.0 + i as f64 + offset).collect();
    let mass = (0..n).map(|i| 2.0 + 3.0 * i as f64 + offset).collect();
    let mom = (0..n)
        .map(|i| Vector([5.0 * i as f64 + offset, 7.0]))
        .collect();
    Particles::from_conserved(pos, vol, mass, mom)
}

type Row = ([u64; 2], u64, u64, [u64; 2]);

fn row(p: &Particles<2>, i: usize) -> Row {
    (
        p.pos[i].0.map(f64::to_bits),
        p.vol[i].to_bits(),
        p.mass[i].to_bits(),
        p.mom[i].0.map(f64::to_bits),
    )
}

/// Equal lengths, unique ids below `next_id`, and every particle's row the one recorded for
/// its id.
fn assert_consistent(p: &Particles<2>, rows: &HashMap<u32, Row>) {
    let n = p.len();
    assert!([p.vol.len(), p.mass.len(), p.mom.len(), p.id.len()] == [n; 4]);
    let ids: BTreeSet<u32> = p.id.iter().copied().collect();
    assert_eq!(ids.len(), n, "ids are not unique");
    assert!(ids.iter().all(|&id| id < p.next_id()));
    for i in 0..n {
        assert_eq!(row(p, i), rows[&p.id[i]], "particle {} mixed up", p.id[i]);
    }
}

#[test]
fn retain_and_append_keep_every_array_consistent_and_ids_unique() {
    let mut p = tagged(50, 0.0);
    let mut rows: HashMap<u32, Row> = (0..50).map(|i| (p.id[i], row(&p, i))).collect();
    let mut rng = XorShift64(0x9E37_79B9);
    let mut ever = BTreeSet::new();
    ever.extend(p.id.iter().copied());
    for round in 0..5 {
        // Reorder (as a Verlet rebuild does), remove a random third, append a fresh batch.
        let mut order: Vec<u32> = (0..p.len() as u32).collect();
        for k in (1..order.len()).rev() {
            order.swap(k, rng.below(k + 1));
        }
        p.permute(&order);
        assert_consistent(&p, &rows);
        let keep: Vec<bool> = (0..p.len()).map(|_| rng.below(3) != 0).collect();
        let dropped = keep.iter().filter(|&&k| !k).count();
        let gone: Vec<u32> = (0..p.len())
            .filter(|&i| !keep[i])
            .map(|i| p.id[i])
            .collect();
        let kept_order: Vec<u32> = (0..p.len()).filter(|&i| keep[i]).map(|i| p.id[i]).collect();
        assert_eq!(p.retain(&keep), dropped);
        assert_eq!(p.id, kept_order, "retain keeps the storage order");
        assert_consistent(&p, &rows);
        let before = p.len();
        let next = p.next_id();
        let batch = tagged(7 + round, 100.0 * (round + 1) as f64);
        let ids = p.append(&batch).unwrap();
        assert_eq!(ids, next..next + batch.len() as u32);
        assert_eq!(p.len(), before + batch.len());
        for (k, id) in ids.clone().enumerate() {
            rows.insert(id, row(&batch, k));
        }
        assert_consistent(&p, &rows);
        // Never an id that was issued before, whether its particle is still there or not.
        for id in ids {
            assert!(ever.insert(id), "id {id} reissued");
        }
        assert!(gone.iter().all(|id| !p.id.contains(id)));
    }
    // The store's checkpoint section carries the next id.
    let mut w = checkpoint::Writer::new(2, 0);
    w.add(&p);
    let c = Checkpoint::parse(&w.bytes(), "memory").unwrap();
    let mut q = Particles::<2>::default();
    c.load(&mut q).unwrap();
    assert_eq!(q, p);
    assert_eq!(q.next_id(), p.next_id());
}

/// Uniform flow along x at zero pressure on the unit square, open (non-periodic) along x and
/// periodic along y: with `p = 0` the free ends feel no force, so the flow stays exactly a
/// translation and the particles that cross x = 1 are the ones with the largest x0.
fn open_channel(dx: f64) -> (Simulation<2>, Vec<Vector<2>>) {
    let domain = Domain {
        lo: Vector::ZERO,
        hi: Vector::splat(1.0),
        periodic: [false, true],
    };
    let (pos, vol) = lattice(&domain, dx).unwrap();
    let eos = tait();
    let state = Uniform {
        velocity: Vector([1.0, 0.0]),
        pressure: 0.0,
    };
    let (rho, vel) = state.initial(&eos, pos.len());
    let particles = Particles::new(pos.clone(), vec![vol; rho.len()], &rho, &vel);
    let sim = Simulation::new(domain, particles, flow_params(eos, dx, Scheme::default()));
    (sim, pos)
}

#[test]
fn outflow_through_the_open_face_balances_mass() {
    let dx = 0.05;
    let (sim, x0) = open_channel(dx);
    let outlet = RemoveOutside::domain(&sim.domain);
    let mut sim = sim.with_action(outlet);
    let n0 = sim.particles.len();
    let m0 = sim.particles.total_mass();
    let mut t_last_start = 0.0;
    while sim.t < 0.3 {
        t_last_start = sim.t;
        let dt = sim.time_step();
        sim.advance(dt).unwrap();
    }
    let p = &sim.particles;
    let l = sim.ledger;
    assert!(l.removed > 80, "{} removed", l.removed);
    assert_eq!(l.inserted, 0);
    assert_eq!(p.len() as u64, n0 as u64 - l.removed);
    // The remaining particles are exactly those whose translated start lies inside at the
    // last step's start (removal runs before the step).
    let want: BTreeSet<u32> = (0..n0 as u32)
        .filter(|&id| x0[id as usize].0[0] + t_last_start < 1.0)
        .collect();
    let have: BTreeSet<u32> = p.id.iter().copied().collect();
    assert_eq!(have, want);
    let b = sim.mass_balance();
    assert_eq!(b.initial.to_bits(), m0.to_bits());
    let err = b.error().abs() / m0;
    eprintln!(
        "outflow: {} of {n0} removed by t = {:.4} ({} steps), mass out {:.6e}, balance error {err:.2e} of the initial mass",
        l.removed, sim.t, sim.step, b.mass_out
    );
    assert!(err < 1e-14, "mass balance error {err:e}");
    assert!(b.mass_out > 0.2 * m0);
    let mut dev = 0.0f64;
    for i in 0..p.len() {
        assert!(p.pos[i].is_finite() && p.mom[i].is_finite() && p.vol[i] > 0.0);
        dev = dev.max((p.vel(i) - Vector([1.0, 0.0])).norm());
    }
    eprintln!("outflow: largest velocity deviation {dev:.2e}");
    assert!(dev < 1e-12, "the translation is not exact: {dev:e}");
}

/// Takes the particles without `keep[i]` out of a shifted Taylor–Green vortex after 6 steps
/// and puts the same states back as new particles (same count, new ids), then checks that
/// two steps equal those of a fresh simulation built from the particles after the change,
/// bit for bit. Returns the particles replaced and the pairs of the last stage.
fn replace_and_compare(
    steps: usize,
    keep: impl Fn(&Particles<2>, usize) -> bool,
) -> (usize, usize) {
    let dx = 0.05;
    let mut sim = taylor_green(dx, Scheme::default());
    sim.params.shifting = Some(alesph::shifting::Params::default());
    advance(&mut sim, steps);
    let n = sim.particles.len();
    let next = sim.particles.next_id();
    let keep: Vec<bool> = (0..n).map(|i| keep(&sim.particles, i)).collect();
    let patch: Vec<usize> = (0..n).filter(|&i| !keep[i]).collect();
    let p = &sim.particles;
    let again = Particles::from_conserved(
        patch.iter().map(|&i| p.pos[i]).collect(),
        patch.iter().map(|&i| p.vol[i]).collect(),
        patch.iter().map(|&i| p.mass[i]).collect(),
        patch.iter().map(|&i| p.mom[i]).collect(),
    );
    let m_before = p.total_mass();
    let out = sim.retain(&keep);
    let inn = sim.insert(&again).unwrap();
    assert_eq!(out.removed as usize, patch.len());
    assert_eq!(inn.inserted as usize, patch.len());
    assert!(patch.len() > 10, "{} particles in the patch", patch.len());
    assert_eq!(sim.particles.len(), n);
    assert_eq!(sim.particles.id[n - 1], next + patch.len() as u32 - 1);
    let b = sim.mass_balance();
    assert!((b.mass_in - b.mass_out).abs() <= 1e-15 * m_before);

    let mut fresh = Simulation::new(sim.domain, sim.particles.clone(), sim.params);
    fresh.t = sim.t;
    fresh.step = sim.step;
    let dt = sim.time_step();
    assert_eq!(dt.to_bits(), fresh.time_step().to_bits());
    for _ in 0..2 {
        sim.advance(dt).unwrap();
        fresh.advance(dt).unwrap();
        assert_eq!(sim.pairs_last_stage, fresh.pairs_last_stage);
        assert_eq!(
            sim.last_shift.as_ref().map(|s| s.newton_iterations),
            fresh.last_shift.as_ref().map(|s| s.newton_iterations)
        );
        assert!(sim.particles == fresh.particles, "the states differ");
        assert_eq!(
            sim.linf_gradc().unwrap().to_bits(),
            fresh.linf_gradc().unwrap().to_bits()
        );
    }
    (patch.len(), sim.pairs_last_stage)
}

/// A disc of particles replaced: the indices after it shift, so positions by index jump.
#[test]
fn a_step_after_a_change_equals_a_fresh_simulation() {
    let centre = Vector([0.3, 0.6]);
    let (k, pairs) = replace_and_compare(6, |p, i| (p.pos[i] - centre).norm() > 0.12);
    eprintln!("disc: {k} of 400 replaced, {pairs} ordered pairs in the last stage, as fresh");
}

/// The last particles in storage order replaced by themselves: positions by index stay the
/// same, so the Verlet drift check alone would keep the old candidates and order; dropping
/// the candidates on a change makes the step reorder and rebin as a fresh simulation does.
/// After 20 steps particles have crossed cells since the last reorder (with 6 they had not,
/// and a fresh reorder was the identity), so the check fails without the drop (measured).
#[test]
fn a_change_that_keeps_positions_by_index_still_rebins() {
    let (k, pairs) = replace_and_compare(20, |p, i| i + 15 < p.len());
    eprintln!("tail: {k} of 400 replaced, {pairs} ordered pairs in the last stage, as fresh");
}

/// The open channel fed by an inlet-like schedule: a column of particles appended at
/// x = Δ/2 each time the flow has moved by Δ, and removed at x = 1.
fn fed_channel(dx: f64) -> Simulation<2> {
    let (sim, _) = open_channel(dx);
    let column = |k: usize| {
        let p = &sim.particles;
        // The first column of the lattice, as it was at t = 0.
        let first: Vec<usize> = (0..p.len()).filter(|&i| p.pos[i].0[0] < dx).collect();
        let q = Particles::from_conserved(
            first.iter().map(|&i| p.pos[i]).collect(),
            first.iter().map(|&i| p.vol[i]).collect(),
            first.iter().map(|&i| p.mass[i]).collect(),
            first.iter().map(|&i| p.mom[i]).collect(),
        );
        ((k + 1) as f64 * dx, q)
    };
    let batches = (0..5).map(column).collect();
    let outlet = RemoveOutside::domain(&sim.domain);
    sim.with_action(Insert::new(batches)).with_action(outlet)
}

fn checkpoint_bytes(sim: &Simulation<2>) -> Vec<u8> {
    let mut w = checkpoint::Writer::new(2, 0);
    sim.save_checkpoint(&mut w);
    w.bytes()
}

#[test]
fn checkpoint_with_population_changes_restores_bit_for_bit() {
    let dx = 0.05;
    let steps = 150;
    let stop = 70;
    let mut straight = fed_channel(dx);
    let mut at_stop = None;
    for k in 0..steps {
        if k == stop {
            at_stop = Some((checkpoint_bytes(&straight), straight.ledger));
        }
        let dt = straight.time_step();
        straight.advance(dt).unwrap();
    }
    let (bytes, ledger_at_stop) = at_stop.unwrap();
    let l = straight.ledger;
    // Changes on both sides of the checkpoint.
    assert!(ledger_at_stop.inserted > 0 && ledger_at_stop.removed > 0);
    assert!(l.inserted > ledger_at_stop.inserted && l.removed > ledger_at_stop.removed);

    let c = Checkpoint::parse(&bytes, "memory").unwrap();
    c.expect(2, 0, &Simulation::<2>::CHECKPOINT_SECTIONS)
        .unwrap();
    let mut resumed = fed_channel(dx);
    resumed.load_checkpoint(&c).unwrap();
    assert_eq!(resumed.step, stop);
    while resumed.step < steps {
        let dt = resumed.time_step();
        resumed.advance(dt).unwrap();
    }
    let (a, b) = (checkpoint_bytes(&straight), checkpoint_bytes(&resumed));
    let (ca, cb) = (
        Checkpoint::parse(&a, "straight").unwrap(),
        Checkpoint::parse(&b, "resumed").unwrap(),
    );
    for tag in [*b"PART", *b"VRLT", *b"POP "] {
        assert!(
            ca.section_bytes(tag) == cb.section_bytes(tag),
            "section {} differs",
            String::from_utf8_lossy(&tag)
        );
    }
    let sim = |c: &Checkpoint| c.section_bytes(*b"SIM ").unwrap()[..24].to_vec();
    assert_eq!(sim(&ca), sim(&cb), "t, step or Newton iterations differ");
    let err = straight.mass_balance().error().abs() / l.initial_mass;
    eprintln!(
        "fed channel: {} inserted, {} removed over {steps} steps (checkpoint after {stop}: {} / {}), {} particles, balance error {err:.2e}",
        l.inserted,
        l.removed,
        ledger_at_stop.inserted,
        ledger_at_stop.removed,
        straight.particles.len()
    );
    assert!(err < 1e-14, "mass balance error {err:e}");

    // A checkpoint restored into a simulation with other actions is refused.
    let mut other = fed_channel(dx).with_action(RemoveInside {
        lo: Vector([0.4, 0.0]),
        hi: Vector([0.5, 1.0]),
    });
    let e = other.load_checkpoint(&c).unwrap_err().to_string();
    assert!(e.contains("POP") && e.contains("actions"), "{e}");
}

#[test]
fn ids_are_never_reused_across_a_checkpoint() {
    let (mut sim, _) = open_channel(0.1);
    let n = sim.particles.len();
    let top = sim.particles.next_id() - 1;
    // Remove the particle with the largest id: an id derived from the ids present would
    // reissue it.
    let keep: Vec<bool> = sim.particles.id.iter().map(|&id| id != top).collect();
    sim.retain(&keep);
    let c = Checkpoint::parse(&checkpoint_bytes(&sim), "memory").unwrap();
    let (mut resumed, _) = open_channel(0.1);
    resumed.load_checkpoint(&c).unwrap();
    assert_eq!(resumed.particles.len(), n - 1);
    assert_eq!(resumed.particles.next_id(), n as u32);
    assert_eq!(resumed.ledger, sim.ledger);
    let one = Particles::from_conserved(
        vec![Vector([0.5, 0.5])],
        vec![0.01],
        vec![0.01],
        vec![Vector::ZERO],
    );
    resumed.insert(&one).unwrap();
    let new_id = *resumed.particles.id.last().unwrap();
    assert_eq!(new_id, n as u32);
    assert!(new_id != top);
    let ids: BTreeSet<u32> = resumed.particles.id.iter().copied().collect();
    assert_eq!(ids.len(), resumed.particles.len());
}

/// CRC-32 (IEEE, reflected), to re-seal a hand-made file.
fn crc32(bytes: &[u8]) -> u32 {
    let mut h = crc32fast::Hasher::new();
    h.update(bytes);
    h.finalize()
}

/// A version 1 file (no next id, no `POP `) is still read: the next id follows the ids, and
/// the ledger keeps the simulation's own start.
#[test]
fn version_1_checkpoints_are_still_read() {
    let (mut sim, _) = open_channel(0.05);
    advance(&mut sim, 3);
    let v2 = Checkpoint::parse(&checkpoint_bytes(&sim), "v2").unwrap();
    // Re-assemble with the version 1 layout: PART without the trailing next id.
    let mut sections: Vec<([u8; 4], Vec<u8>)> = Vec::new();
    for tag in [*b"SIM ", *b"PART", *b"VRLT"] {
        let mut b = v2.section_bytes(tag).unwrap().to_vec();
        if tag == *b"PART" {
            b.truncate(b.len() - 4);
        }
        sections.push((tag, b));
    }
    let body: usize = sections.iter().map(|(_, b)| 12 + b.len()).sum();
    let mut f = Vec::new();
    f.extend_from_slice(b"ALESPHCK");
    f.extend_from_slice(&1u32.to_le_bytes());
    f.extend_from_slice(&2u32.to_le_bytes());
    f.extend_from_slice(&0u64.to_le_bytes());
    f.extend_from_slice(&((36 + body + 4) as u64).to_le_bytes());
    f.extend_from_slice(&(sections.len() as u32).to_le_bytes());
    for (tag, b) in &sections {
        f.extend_from_slice(tag);
        f.extend_from_slice(&(b.len() as u64).to_le_bytes());
        f.extend_from_slice(b);
    }
    let crc = crc32(&f);
    f.extend_from_slice(&crc.to_le_bytes());
    let c = Checkpoint::parse(&f, "v1").unwrap();
    assert_eq!(c.version, 1);
    c.expect(2, 0, &Simulation::<2>::CHECKPOINT_SECTIONS)
        .unwrap();
    let (mut resumed, _) = open_channel(0.05);
    let ledger = resumed.ledger;
    resumed.load_checkpoint(&c).unwrap();
    assert!(resumed.particles == sim.particles);
    assert_eq!(resumed.ledger, ledger);
    // The same state continues the same way.
    advance(&mut sim, 2);
    advance(&mut resumed, 2);
    assert!(resumed.particles == sim.particles);
    // A version 2 file without `POP ` is refused by `expect`.
    let mut w = checkpoint::Writer::new(2, 0);
    for (tag, b) in [*b"SIM ", *b"PART", *b"VRLT"]
        .iter()
        .map(|t| (*t, v2.section_bytes(*t).unwrap()))
    {
        w.section(tag, |s| {
            let mut r = Vec::new();
            r.extend_from_slice(b);
            // Raw bytes: one u32 at a time keeps to the public writer.
            for chunk in r.chunks(4) {
                s.u32(u32::from_le_bytes(chunk.try_into().unwrap()));
            }
        });
    }
    let c = Checkpoint::parse(&w.bytes(), "v2 without POP").unwrap();
    let e = c
        .expect(2, 0, &Simulation::<2>::CHECKPOINT_SECTIONS)
        .unwrap_err()
        .to_string();
    assert!(e.contains("POP") && e.contains("missing"), "{e}");
}
