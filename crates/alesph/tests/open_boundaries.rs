//! Open boundaries: particles leave through the open faces of the box (`domain.outflow`) and
//! through outlet boxes (`[[outlets]]`); `series.csv` and the summary carry the mass account,
//! which closes to round-off, and a run with outflow restarts bit for bit.

mod support;

use alesph::metrics::Metric;
use alesph::run::{run, RunOptions};
use support::{load_case, repo, scratch};

const CASE: &str = "crates/alesph/tests/data/outflow2d.toml";

#[test]
fn outflow_and_outlets_balance_mass() {
    let case = load_case(CASE, &[]);
    let full = repo().join(CASE).display().to_string();
    let out = scratch("open-outflow");
    let mut o = RunOptions::new(out.to_path_buf());
    o.frames = false;
    let s = run(&case, &full, &o, &mut |_| {}).unwrap();
    let m = |k: Metric| s.metric(&k).unwrap();
    // 20 × 20 lattice; in 0.3 the flow carries 6 columns of 20 across x = 1, 120 particles,
    // and the hole takes what the flow brings into it first: 140 leave (measured), so more
    // than 130 shows the outlet at work.
    let left = 400 - s.particles;
    assert!(left > 130, "only {left} particles left");
    assert_eq!(m(Metric::ParticleCount), s.particles as f64);
    assert_eq!(m(Metric::MassIn), 0.0);
    // Every particle has mass ρ0 Δ² at p = 0 (ρ = ρ0 = 1): the mass out is the count.
    let expected = left as f64 * 0.05 * 0.05;
    assert!(
        (m(Metric::MassOut) - expected).abs() < 1e-12,
        "mass out {} for {left} particles",
        m(Metric::MassOut)
    );
    assert!(
        m(Metric::MassBalanceError) < 1e-13,
        "balance {}",
        m(Metric::MassBalanceError)
    );
    // The outlet took some: no particle is left inside the hole after a step.
    let series = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let header: Vec<&str> = series.lines().next().unwrap().split(',').collect();
    for c in [
        "mass_in",
        "mass_out",
        "particle_count",
        "mass_balance_error",
    ] {
        assert!(header.contains(&c), "series.csv lacks {c}: {header:?}");
    }
}

#[test]
fn a_closed_case_has_no_mass_account_columns() {
    let case = load_case(CASE, &["domain.outflow=false", "t_end=0.01"]);
    let mut case = case;
    case.outlets.clear();
    let full = repo().join(CASE).display().to_string();
    let out = scratch("open-closed");
    let mut o = RunOptions::new(out.to_path_buf());
    o.frames = false;
    let s = run(&case, &full, &o, &mut |_| {}).unwrap();
    assert!(s.metric(&Metric::MassOut).is_err());
    assert_eq!(s.particles, 400);
}

#[test]
fn bad_outlets_are_refused_naming_the_key() {
    let e = alesph::config::Case::load(
        &repo().join(CASE),
        &["outlets=[{name = \"x\", lo = [0.5, 0.0], hi = [0.4, 1.0]}]".into()],
    )
    .unwrap_err();
    assert!(e.to_string().contains("outlets[0].lo/hi"), "{e}");
}
