//! The static Pelton bucket of `cases/pelton.toml` (paper §8.2) at its coarse default
//! resolution (D/Δ = 6) with the nozzle brought down to 1.2 D above the splitter, so that the
//! jet reaches the bucket early: the bucket, an STL surface cut by the symmetry plane, turns
//! the jet back.

mod support;

use alesph::math::Vector;
use support::{load_case, repo};

#[test]
fn a_coarse_jet_on_the_bucket_is_turned_back() {
    let nozzle = "inlets=[{ name = \"nozzle\", centre = [0.0, 0.01, 0.035], direction = [0.0, 0.0, -1.0], width = 0.03, speed = 19.61, ramp = 0.00075 }]";
    let case = load_case(
        "cases/pelton.toml",
        &[
            nozzle,
            "initial.fill={ lo = [-0.015, -0.005, 0.02], hi = [0.015, 0.025, 0.035] }",
        ],
    );
    let file = repo().join("cases/pelton.toml").display().to_string();
    let mut sim = alesph::run::build::<3>(&case, &file).unwrap();
    let bucket = sim
        .walls
        .groups
        .iter()
        .position(|g| g.name == "bucket")
        .unwrap();
    // The half jet's momentum flux ρU²A/2 (the plane keeps half the nozzle).
    let (u, d) = (19.61, 0.03);
    let flux = 1000.0 * u * u * std::f64::consts::PI * d * d / 8.0;
    let jet = Vector([0.0, 0.0, -1.0]);
    let mut ratio = Vec::new();
    while sim.t < 0.005 {
        let dt = sim.time_step();
        sim.advance(dt).unwrap();
        let f = sim.wall_forces[bucket].pressure + sim.wall_forces[bucket].viscous;
        ratio.push((sim.t, f.dot(&jet) / flux));
    }
    // The bucket is pushed along the jet once the water arrives (t ≈ 1 ms), with a force of
    // the order of the 2ρQU of a full reversal: at this resolution, about 1 of it over the
    // last 2 ms (measured 1.28; the default case's D/Δ = 6 run to 15 ms averages 1.14).
    let late: Vec<f64> = ratio
        .iter()
        .filter(|(t, _)| *t > 0.003)
        .map(|r| r.1)
        .collect();
    let mean = late.iter().sum::<f64>() / late.len() as f64;
    eprintln!("force over ρQU over [3, 5] ms: {mean}");
    assert!(mean > 0.5 && mean < 3.0, "{mean}");
    // Water turned back: outside the incoming column, the particles' momentum points
    // against the jet (+z), and they outweigh those still moving with it (measured 2.1×).
    let p = &sim.particles;
    let (mut up, mut down) = (0.0, 0.0);
    for i in 0..p.len() {
        let x = p.pos[i];
        let r = (x.0[0] * x.0[0] + (x.0[1] - 0.01) * (x.0[1] - 0.01)).sqrt();
        if r > 0.5 * d + case.dx {
            let m = p.mom[i].0[2];
            if m > 0.0 {
                up += m;
            } else {
                down -= m;
            }
        }
    }
    eprintln!("momentum outside the column: up {up}, down {down}");
    assert!(up > 1.5 * down && up > 0.0, "up {up}, down {down}");
    // Every particle is accounted for.
    let b = sim.mass_balance();
    let err = (b.mass_in - b.mass_out - (b.now - b.initial)).abs() / b.mass_in;
    assert!(err < 1e-12, "{b:?}");
}
