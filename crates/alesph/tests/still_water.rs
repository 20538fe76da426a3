//! Still water stays still and no mass is lost at walls (issue "still water"): a closed box at
//! rest under a uniform pressure, the hydrostatic tank, the tank started from `p = 0`, and the
//! total mass with shifting next to moving and curved walls.

mod support;

use alesph::cases::still_water;
use alesph::config::Case;
use alesph::run::build;
use alesph::solver::Simulation;
use support::{load_case, repo, scratch};

const TANK: &str = "cases/tank_hydrostatic.toml";
const TANK3: &str = "cases/tank_hydrostatic3d.toml";

/// Per step: kinetic energy, largest speed, total mass.
struct History {
    ke: Vec<f64>,
    speed: Vec<f64>,
    mass: Vec<f64>,
}

/// The simulation of `file` with `--set` overrides, in 2D or 3D.
fn sim2(file: &str, sets: &[&str]) -> Simulation<2> {
    let case = load_case(file, sets);
    build::<2>(&case, repo().join(file).to_str().unwrap()).unwrap()
}

fn sim3(file: &str, sets: &[&str]) -> Simulation<3> {
    let case = load_case(file, sets);
    build::<3>(&case, repo().join(file).to_str().unwrap()).unwrap()
}

fn run<const D: usize>(sim: &mut Simulation<D>, steps: usize) -> History {
    let mut h = History {
        ke: Vec::new(),
        speed: Vec::new(),
        mass: Vec::new(),
    };
    let d = sim.diagnostics();
    h.mass.push(d.mass);
    for _ in 0..steps {
        let dt = sim.time_step();
        sim.advance(dt).unwrap();
        let d = sim.diagnostics();
        h.ke.push(d.kinetic_energy);
        h.speed.push(d.max_speed);
        h.mass.push(d.mass);
    }
    h
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

fn max(x: &[f64]) -> f64 {
    x.iter().copied().fold(0.0, f64::max)
}

fn mass_drift(h: &History) -> f64 {
    let m0 = h.mass[0];
    h.mass
        .iter()
        .map(|m| (m / m0 - 1.0).abs())
        .fold(0.0, f64::max)
}

/// A closed box at rest, no gravity, uniform pressure `p0 = ½ρ0U²`, L-NIIPS + ACS. In the
/// conservative form a uniform pressure pushes particle i with `−2 p0 ω_i ∇C_i`: the potential
/// of that force is `p0 Σ_i ω_i C_i`, so the particles oscillate about the shifted arrangement
/// with speeds of order `√(2p0/ρ0) h|∇C|`, and the shifting keeps `h|∇C| ≤ τ` (the
/// threshold, 0.004). Bound: `2 √(2p0/ρ0) τ` (a factor 2 for the relaxation's head start);
/// nothing may grow: the mean kinetic energy of the last quarter is at most twice the second
/// quarter's (measured 1.3 in 2D: the lattice drifts from the relaxed 0.001 up to τ and stops
/// there; an instability would grow by orders of magnitude).
fn box_at_rest<const D: usize>(
    make: impl Fn(&[&str]) -> Simulation<D>,
    sets: &[&str],
    steps: usize,
) {
    let u = 3.132;
    let p0 = 0.5 * 1000.0 * u * u;
    let p = format!("initial.pressure={p0}");
    let mut all = vec![p.as_str()];
    all.extend_from_slice(sets);
    let mut sim = make(&all);
    let h = run(&mut sim, steps);
    let bound = 2.0 * (2.0 * p0 / 1000.0f64).sqrt() * 0.004;
    let q = steps / 4;
    let (ke2, ke4) = (mean(&h.ke[q..2 * q]), mean(&h.ke[3 * q..]));
    eprintln!(
        "box at rest {D}D: max speed {:.3e} (bound {bound:.3e}), KE 2nd/4th quarter {ke2:.3e}/{ke4:.3e}, mass {:.2e}",
        max(&h.speed),
        mass_drift(&h)
    );
    assert!(
        max(&h.speed) < bound,
        "speed {:.3e} ≥ {bound:.3e}",
        max(&h.speed)
    );
    assert!(
        ke4 <= 2.0 * ke2,
        "kinetic energy grows: {ke2:.3e} → {ke4:.3e}"
    );
    assert!(mass_drift(&h) < 1e-10, "mass {:.3e}", mass_drift(&h));
}

#[test]
fn closed_box_at_rest_with_uniform_pressure_stays_at_rest_2d() {
    box_at_rest(|s| sim2(TANK, s), &["gravity=[0.0, 0.0]", "dx=0.05"], 2000);
}

#[test]
fn closed_box_at_rest_with_uniform_pressure_stays_at_rest_3d() {
    box_at_rest(
        |s| sim3(TANK3, s),
        &["gravity=[0.0, 0.0, 0.0]", "dx=0.125"],
        2000,
    );
}

/// The hydrostatic tank: max |v| < 1e-3 √(gH) at every step, the interior ∂p/∂y within 0.5 % of
/// −ρ̄g and the bottom pressure within 0.5 % of the weight, mass to 1e-10, with the lattice
/// relaxed before t = 0 (the shifting then rests) and without the relaxation (the shifting moves
/// the wall layers in the first steps, and the ACS remaps the hydrostatic field).
fn hydrostatic_tank<const D: usize>(
    make: impl Fn(&[&str]) -> Simulation<D>,
    sets: &[&str],
    steps: usize,
) {
    for relax in ["initial.relax=true", "initial.relax=false"] {
        let mut all = sets.to_vec();
        all.push(relax);
        let mut sim = make(&all);
        let h = run(&mut sim, steps);
        let u = (9.81f64 * 1.0).sqrt();
        let d = sim.diagnostics();
        let (_, _, p) = sim.primitives();
        let g = sim.hydrostatic.expect("gravity gives a reference").g;
        let w = still_water(
            &sim.domain,
            &sim.particles.pos,
            &p,
            d.mass,
            d.volume,
            g,
            2.0 * sim.params.h,
        );
        eprintln!(
            "hydrostatic tank {D}D ({relax}): max speed {:.3e} √(gH), ∂p/∂y {:.3e} %, bottom {:.3e} %, mass {:.2e}, shifted {} Newton iterations",
            max(&h.speed) / u,
            w.interior_dpdy_error_pct,
            w.bottom_pressure_error_pct,
            mass_drift(&h),
            sim.newton_iterations
        );
        assert!(
            max(&h.speed) < 1e-3 * u,
            "{relax}: speed {:.3e}",
            max(&h.speed)
        );
        assert!(w.interior_dpdy_error_pct.abs() < 0.5, "{relax}: {w:?}");
        assert!(w.bottom_pressure_error_pct.abs() < 0.5, "{relax}: {w:?}");
        assert!(
            mass_drift(&h) < 1e-10,
            "{relax}: mass {:.3e}",
            mass_drift(&h)
        );
    }
}

#[test]
fn hydrostatic_tank_stays_still_2d() {
    hydrostatic_tank(|s| sim2(TANK, s), &["dx=0.04"], 2000);
}

#[test]
fn hydrostatic_tank_stays_still_3d() {
    hydrostatic_tank(|s| sim3(TANK3, s), &["dx=0.1"], 200);
}

/// The tank from `p = 0`, ρ = ρ0, to ten √(H/g). The transient holds the elastic energy
/// between the start and the hydrostatic state of the same mass, `E_ac = ρ0 g² H³ W/(24 c0²)`
/// in linear acoustics (`p_eq = ρ0 g (H/2 − y)`); the discrete start holds a little more (the
/// first acoustic period peaks at 1.12 E_ac with PVRS, which only damps). Any interface solver:
/// the kinetic energy stays below 1.25 E_ac and its largest value over the second half of the
/// run is below that of the first half (a scheme that feeds the acoustic field fails here: the
/// paper's ACS volume flux next to walls reached 1.12 E_ac at the end and still rising,
/// docs/validation.md). PVRS, whose acoustic term damps the waves, must also settle: the mean
/// kinetic energy of the last quarter below a tenth of the second quarter's (measured 0.06).
#[test]
fn tank_from_rest_never_exceeds_the_start_energy_and_settles_with_pvrs() {
    let steps = 6250; // t ≈ 10 √(H/g) at Δ = 0.04 m
    let e_ac = 1000.0 * 9.81 * 9.81 / (24.0 * (10.0f64 * 3.132).powi(2));
    for (solver, settles) in [("pvrs", true), ("low_dissipation", false)] {
        let riemann = format!("scheme.riemann={solver}");
        let mut sim = sim2(
            TANK,
            &["dx=0.04", "initial.hydrostatic=false", riemann.as_str()],
        );
        let h = run(&mut sim, steps);
        let q = steps / 4;
        let (ke2, ke4) = (mean(&h.ke[q..2 * q]), mean(&h.ke[3 * q..]));
        let (first, second) = (max(&h.ke[..2 * q]), max(&h.ke[2 * q..]));
        eprintln!(
            "tank from rest, {solver}: max KE {:.3e} E_ac, KE 2nd/4th quarter {:.3e}/{:.3e} E_ac, max 1st/2nd half {:.3e}/{:.3e} E_ac, mass {:.2e}",
            max(&h.ke) / e_ac,
            ke2 / e_ac,
            ke4 / e_ac,
            first / e_ac,
            second / e_ac,
            mass_drift(&h)
        );
        assert!(
            max(&h.ke) < 1.25 * e_ac,
            "{solver}: KE {:.3e} ≥ 1.25 E_ac",
            max(&h.ke) / e_ac
        );
        assert!(
            second < first,
            "{solver}: growth {first:.3e} → {second:.3e}"
        );
        assert!(
            mass_drift(&h) < 1e-10,
            "{solver}: mass {:.3e}",
            mass_drift(&h)
        );
        if settles {
            assert!(
                ke4 < 0.1 * ke2,
                "{solver}: not settling: {ke2:.3e} → {ke4:.3e}"
            );
        }
    }
}

/// Mass to 1e-10 relative with L-NIIPS + ACS next to a moving wall (the SPHERIC square at
/// Δ/L = 0.2, over the whole motion table, about 1100 steps) and next to curved walls (a
/// Couette flow between a fixed circle and a turning one, 2000 steps), where the Eq. 20 wall
/// terms lost or gained mass steadily (+0.54 % over 8 time units in the Couette flow).
#[test]
fn mass_is_exact_with_shifting_at_moving_and_curved_walls() {
    let ms = "cases/moving_square.toml";
    let case = load_case(ms, &["dx=0.2", "t_end=8.0"]);
    let mut sim = sim2(ms, &["dx=0.2", "t_end=8.0"]);
    let mut steps = 0;
    let m0 = sim.diagnostics().mass;
    let mut drift: f64 = 0.0;
    while sim.t < case.t_end {
        let dt = sim.time_step().min(case.t_end - sim.t);
        sim.advance(dt).unwrap();
        drift = drift.max((sim.diagnostics().mass / m0 - 1.0).abs());
        steps += 1;
    }
    eprintln!(
        "moving square: {steps} steps, {} Newton iterations, mass {drift:.2e}",
        sim.newton_iterations
    );
    assert!(sim.newton_iterations > 0, "the shifting never ran");
    assert!(drift < 1e-10, "moving square: mass {drift:.3e}");

    let dir = scratch("couette");
    std::fs::create_dir_all(&dir).unwrap();
    let circle = |r: f64, ccw: bool| {
        let n = 64;
        (0..n)
            .map(|k| {
                let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                let a = if ccw { a } else { -a };
                format!("[{:.12}, {:.12}]", r * a.cos(), r * a.sin())
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let toml = format!(
        "case = \"tank\"\ndimension = 2\ndx = 0.05\nt_end = 100.0\nre = 100.0\n\
         [domain]\nlo = [-1.0, -1.0]\nhi = [1.0, 1.0]\nperiodic = [false, false]\n\
         [fluid]\nrho0 = 1.0\nu_ref = 1.0\nl_ref = 1.0\n\
         [shifting]\nmethod = \"lniips\"\n\
         [[walls]]\nname = \"outer\"\nshape = \"polyline\"\nclosed = true\nvertices = [{}]\n\
         [[walls]]\nname = \"inner\"\nshape = \"polyline\"\nclosed = true\nvertices = [{}]\n\
         [walls.motion]\nkind = \"rotation\"\ncentre = [0.0, 0.0]\nomega = 2.0\n",
        circle(1.0, true),
        circle(0.5, false)
    );
    let file = dir.join("couette.toml");
    std::fs::write(&file, toml).unwrap();
    let case = Case::load(&file, &[]).unwrap();
    let mut sim = build::<2>(&case, file.to_str().unwrap()).unwrap();
    let h = run(&mut sim, 2000);
    eprintln!(
        "Couette: {} particles, {} Newton iterations, max speed {:.3}, mass {:.2e}",
        sim.particles.len(),
        sim.newton_iterations,
        max(&h.speed),
        mass_drift(&h)
    );
    assert!(sim.newton_iterations > 0, "the shifting never ran");
    assert!(
        max(&h.speed) > 0.5,
        "the inner wall does not drive the flow"
    );
    assert!(
        mass_drift(&h) < 1e-10,
        "Couette: mass {:.3e}",
        mass_drift(&h)
    );
}
