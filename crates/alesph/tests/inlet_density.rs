//! The inlet under a back pressure (issue 12, item 4): with `InletDensity::Riemann` an inlet
//! face emits particles at the density of its partial Riemann problem, so that an inflow into
//! fluid under pressure meets no pressure jump at the face; with `Prescribed` (the inlet
//! pressure, here 0) the emitted particles carry a jump of the whole back pressure. Also the
//! regression test of the piston face: a face that stayed where it was left a gap under the
//! first rows that its boundary integral did not see, and the flow lost up to 65 % of p0
//! there at either density.
//!
//! The flow: a channel of width 1 (free-slip side walls), fluid moving up at U = 1 everywhere
//! at the uniform pressure p0 = 0.05 ρ0 c0², fed through the bottom face at the same speed;
//! its top at y = 3 is a free surface, whose expansion wave travels down at c0 = 10 and is still
//! above y = 0.5 at t = 0.25, when the test reads the bottom half metre. Until then the exact
//! solution there is the initial state, and the face emits four rows.

mod support;
use alesph::math::Vector;
use alesph::particles::Particles;
use alesph::population::{Inlet, InletDensity, InletFace, RemoveOutside};
use alesph::shifting::AcsWalls;
use alesph::solver::{Scheme, Simulation};
use alesph::walls::{self, Motion, Slip, WallGroup, Walls};
use support::{flow_params, tait};

const DX: f64 = 0.05;
const U: f64 = 1.0;

/// Largest `|p − p0|/p0` over the particles below y = 0.5 and at least 0.2 from the side
/// walls (their corners with the moving face close the support less well) at t = 0.25, and
/// the number of particles emitted.
fn back_pressure_jump(riemann: bool) -> (f64, u64) {
    let eos = tait();
    let p0 = 0.05 * eos.rho0 * eos.c0 * eos.c0;
    let rho = eos.density(p0);
    let domain = alesph::domain::Domain {
        lo: Vector([0.0, 0.0]),
        hi: Vector([1.0, 8.0]),
        periodic: [false; 2],
    };
    let fluid = alesph::domain::Domain {
        hi: Vector([1.0, 7.0]),
        ..domain
    };
    let (pos, vol) = alesph::cases::lattice(&fluid, DX).unwrap();
    let n = pos.len();
    let particles = Particles::new(pos, vec![vol; n], &vec![rho; n], &vec![Vector([0.0, U]); n]);
    let (mut sides, mut face) = (Vec::new(), Vec::new());
    for e in walls::box_2d(domain.lo, domain.hi, true, DX) {
        if e.pos.0[1] < 1e-12 {
            face.push(e);
        } else if e.pos.0[1] < 8.0 - 1e-12 {
            sides.push(e);
        }
    }
    let mut w = Walls::default();
    let group = |name: &str, motion| WallGroup {
        name: name.into(),
        motion,
        slip: Slip::FreeSlip,
    };
    w.add_group(group("sides", Motion::Fixed), &sides);
    let direction = Vector([0.0, 1.0]);
    let group = w.add_group(
        group(
            "face",
            Motion::Inflow {
                direction,
                speed: U,
                ramp: 0.0,
            },
        ),
        &face,
    );
    let faces = face
        .iter()
        .map(|e| InletFace {
            pos: e.pos,
            area: e.area,
        })
        .collect();
    let density = if riemann {
        InletDensity::Riemann
    } else {
        InletDensity::Prescribed
    };
    let inlet =
        Inlet::new("bottom", group, faces, direction, U, 0.0, eos, 0.0, DX).with_density(density);
    let mut params = flow_params::<2>(eos, DX, Scheme::default());
    params.acs_walls = AcsWalls::Paper;
    let mut sim = Simulation::new(domain, particles, params)
        .with_walls(w)
        .with_action(inlet)
        .with_action(RemoveOutside::domain(&domain));
    while sim.t < 0.25 - 1e-12 {
        let dt = sim.time_step().min(0.25 - sim.t);
        sim.advance(dt).unwrap();
    }
    let p = &sim.particles;
    let jump = (0..p.len())
        .filter(|&i| p.pos[i].0[1] < 0.5 && (0.2..0.8).contains(&p.pos[i].0[0]))
        .map(|i| (eos.pressure(p.rho(i)) - p0).abs() / p0)
        .fold(0.0, f64::max);
    (jump, sim.ledger.inserted)
}

#[test]
fn riemann_density_meets_a_back_pressure_without_a_jump() {
    let (riemann, emitted) = back_pressure_jump(true);
    let (prescribed, emitted_p) = back_pressure_jump(false);
    eprintln!("largest |p − p0|/p0: riemann {riemann:.3e}, prescribed {prescribed:.3e}");
    // Four rows of 20 faces (a row every Δ/U = 0.05, emitted at the start of a step).
    assert_eq!(emitted, 80);
    assert!(emitted_p >= 80, "emitted {emitted_p}");
    // The prescribed density brings the particles in at p = 0: a jump of the whole p0 at the
    // face, which relaxes as the rows move up (measured 0.32).
    assert!(
        prescribed > 0.25,
        "prescribed: largest |p − p0|/p0 = {prescribed}"
    );
    // The face's p* is p0 to the first row's adjustment (measured 0.12, in the first row;
    // 0.65 with a face that stays where it is, at either density, where the sawtooth gap under
    // the face decelerated the first rows).
    assert!(riemann < 0.15, "riemann: largest |p − p0|/p0 = {riemann}");
}
