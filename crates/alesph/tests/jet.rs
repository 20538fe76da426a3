//! Jets fed by an inlet: the emitter's mass is the integrated inflow, the mass account closes
//! to round-off, and the coarse 2D jet of `cases/jet2d.toml` reaches the plate and pushes it
//! with about the jet's momentum flux.

mod support;

use alesph::metrics::Metric;
use alesph::run::{run, RunOptions};
use support::{load_case, repo, scratch};

fn jet(name: &str, sets: &[&str]) -> alesph::run::Summary {
    let case = load_case("cases/jet2d.toml", sets);
    let full = repo().join("cases/jet2d.toml").display().to_string();
    let mut o = RunOptions::new(scratch(name));
    o.frames = false;
    run(&case, &full, &o, &mut |_| {}).unwrap()
}

#[test]
fn inlet_mass_is_the_integrated_inflow_and_the_account_closes() {
    // tU/H = 1.5: the column has not reached the plate, nothing has left.
    let s = jet("jet-mass", &["t_end=0.0006"]);
    let m = |k: Metric| s.metric(&k).unwrap();
    // ρ U H (t − T/2) with the sin² ramp of length T: 1000·100·0.04·(0.0006 − 0.0001) = 2 kg;
    // each of the 10 face elements holds less than one particle mass ρΔ² = 0.016 kg back.
    let inflow = 1000.0 * 100.0 * 0.04 * (0.0006 - 0.0001);
    let mass_in = m(Metric::MassIn);
    assert!(
        mass_in <= inflow + 1e-9 && mass_in > inflow - 10.0 * 0.016 - 1e-9,
        "mass in {mass_in}, inflow {inflow}"
    );
    assert_eq!(m(Metric::MassOut), 0.0);
    assert!(
        m(Metric::MassBalanceError) < 1e-13,
        "{}",
        m(Metric::MassBalanceError)
    );
}

#[test]
fn coarse_jet_reaches_the_plate_and_pushes_it_with_its_momentum_flux() {
    // H/Δ = 10 to tU/H = 10 without shifting: the sheet is established over the plate from
    // tU/H ≈ 5. The instantaneous plate force of this coarse run swings by ±50 % (measured:
    // 0.58–1.67 of ρU²H over tU/H ∈ [5, 10]), so the test asks for the right order and
    // sign at the end, the average over the window (the second half by default) within 30 %,
    // and the mass account to close.
    let s = jet("jet-coarse", &[]);
    let m = |k: Metric| s.metric(&k).unwrap();
    let r = m(Metric::PlateForceRatio);
    assert!(
        r > 0.7 && r < 1.3,
        "plate force ratio averaged over the window: {r}"
    );
    let now = m(Metric::PlateForceRatioInstant);
    assert!(
        now > 0.3 && now < 2.0,
        "plate force ratio at the end: {now}"
    );
    assert!(m(Metric::MassOut) > 0.0, "nothing left the box");
    assert!(
        m(Metric::MassBalanceError) < 1e-12,
        "{}",
        m(Metric::MassBalanceError)
    );
    assert!(s.particles > 500, "{} particles", s.particles);
}
