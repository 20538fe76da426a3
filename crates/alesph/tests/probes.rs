//! Probes (`alesph::probes`): interpolation of linear fields (MLS exact, Shepard within the
//! lattice's centroid error), dry probes outside the fluid, a probe on the floor of the still
//! hydrostatic tank against the bias the module docs derive, serial = threaded, the grid
//! search against a naive loop, the time average, a run with probes restarted bit for bit, and
//! the `[probes]` keys' errors.

mod support;

use alesph::cases::lattice;
use alesph::config::Case;
use alesph::domain::Domain;
use alesph::kernel::{Kernel, WendlandC6};
use alesph::math::Vector;
use alesph::neighbors::CellGrid;
use alesph::parallel::with_threads;
use alesph::probes::{
    interpolate, interpolate_all, sample, Fields, Interpolation, Method, Reading, TimeAverage,
};
use alesph::run::{run, Error, RunOptions};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use support::{load_case, scratch, XorShift64Star};

const SHEPARD: Interpolation = Interpolation {
    method: Method::Shepard,
    min_fraction: 0.1,
};
const MLS: Interpolation = Interpolation {
    method: Method::Mls,
    min_fraction: 0.1,
};
const WALL: Interpolation = Interpolation {
    method: Method::Wall,
    min_fraction: 0.1,
};

/// A lattice of spacing `dx` filling `[0, 1]^D` (not periodic) with the linear fields
/// `p = a + b·x`, `v = c + M x`.
struct Linear<const D: usize> {
    domain: Domain<D>,
    pos: Vec<Vector<D>>,
    vol: Vec<f64>,
    p: Vec<f64>,
    vel: Vec<Vector<D>>,
}

fn p_of<const D: usize>(x: Vector<D>) -> f64 {
    let b = [3.0, -2.0, 1.5];
    1.0 + (0..D).map(|a| b[a] * x.0[a]).sum::<f64>()
}

fn v_of<const D: usize>(x: Vector<D>) -> Vector<D> {
    let mut v = Vector::ZERO;
    for a in 0..D {
        v.0[a] = 0.5 - a as f64 + (0..D).map(|c| (1 + a + 2 * c) as f64 * x.0[c]).sum::<f64>();
    }
    v
}

impl<const D: usize> Linear<D> {
    fn new(dx: f64, domain_hi: f64) -> Self {
        let domain = Domain {
            lo: Vector::ZERO,
            hi: Vector::splat(domain_hi),
            periodic: [false; D],
        };
        let fluid = Domain {
            hi: Vector::splat(1.0),
            ..domain
        };
        let (pos, vol) = lattice(&fluid, dx).unwrap();
        let p = pos.iter().map(|x| p_of(*x)).collect();
        let vel = pos.iter().map(|x| v_of(*x)).collect();
        let vol = vec![vol; pos.len()];
        Self {
            domain,
            pos,
            vol,
            p,
            vel,
        }
    }

    fn fields(&self) -> Fields<'_, D> {
        Fields {
            pos: &self.pos,
            vol: &self.vol,
            p: &self.p,
            vel: &self.vel,
        }
    }

    fn read(&self, k: &WendlandC6<D>, at: &[Vector<D>], how: &Interpolation) -> Vec<Reading<D>> {
        let grid = CellGrid::build(&self.domain, &self.pos, k.support()).unwrap();
        interpolate_all(&self.domain, k, &grid, &self.fields(), at, how)
    }
}

/// Largest error of the readings against the linear fields, pressure and velocity.
fn worst<const D: usize>(at: &[Vector<D>], r: &[Reading<D>]) -> (f64, f64) {
    let mut e = (0.0f64, 0.0f64);
    for (x, r) in at.iter().zip(r) {
        e.0 = e.0.max((r.p - p_of(*x)).abs());
        e.1 = e.1.max((r.vel - v_of(*x)).max_abs());
    }
    e
}

/// Interior probe points at random, farther than the support from the lattice's edges.
fn interior<const D: usize>(n: usize, margin: f64) -> Vec<Vector<D>> {
    let mut rng = XorShift64Star::new(7);
    (0..n)
        .map(|_| {
            let mut x = Vector::ZERO;
            for a in 0..D {
                x.0[a] = margin + (1.0 - 2.0 * margin) * rng.uniform();
            }
            x
        })
        .collect()
}

/// Inside the fluid MLS is exact for linear fields to round-off; Shepard is off by
/// `∇f·d̄`, the offset of the lattice's weighted centroid from the probe (the module docs),
/// which for Wendland C6 at h = 2Δ is a discrete-sum error far below Δ: measured 2.1e-4
/// (2D, pressure; 1.0e-4 velocity) and 1.3e-4 (3D; 6.1e-5) of |∇f|Δ at the worst of 200 random
/// points. The bound 1e-3 |∇f|Δ
/// holds it with margin and still fails for a Shepard that lost its normalisation (errors
/// of order f itself) or an offset of even a thousandth of the spacing.
fn linear_field<const D: usize>(dx: f64) {
    let f = Linear::<D>::new(dx, 1.0);
    let k = WendlandC6::<D>::new(2.0 * dx);
    let at = interior::<D>(200, k.support() + dx);
    let grad_p: f64 = [3.0f64, 2.0, 1.5][..D]
        .iter()
        .map(|b| b * b)
        .sum::<f64>()
        .sqrt();
    let grad_v = 1.0 + 2.0 * D as f64 * D as f64;
    let (ep, ev) = worst(&at, &f.read(&k, &at, &MLS));
    println!("{D}D MLS: worst |Δp| = {ep:.2e}, |Δv| = {ev:.2e}");
    assert!(ep < 1e-12 && ev < 1e-12, "MLS not exact: {ep:e}, {ev:e}");
    let (ep, ev) = worst(&at, &f.read(&k, &at, &SHEPARD));
    println!(
        "{D}D Shepard: worst |Δp| = {:.2e} |∇p|Δ, |Δv| = {:.2e} |∇v|Δ",
        ep / (grad_p * dx),
        ev / (grad_v * dx)
    );
    assert!(ep < 1e-3 * grad_p * dx, "Shepard p error {ep:e}");
    assert!(ev < 1e-3 * grad_v * dx, "Shepard v error {ev:e}");
}

#[test]
fn linear_fields_mls_exact_shepard_within_centroid_error_2d() {
    linear_field::<2>(0.02);
}

#[test]
fn linear_fields_mls_exact_shepard_within_centroid_error_3d() {
    linear_field::<3>(0.0625);
}

/// The grid search finds every particle a naive loop over all particles finds: the readings
/// agree to round-off (the sums run in another order).
#[test]
fn grid_search_matches_naive_loop() {
    let f = Linear::<2>::new(0.05, 1.5);
    let k = WendlandC6::<2>::new(0.1);
    let mut rng = XorShift64Star::new(3);
    // Anywhere in the domain, fluid or not, so wet, dry and edge probes are all covered.
    let at: Vec<Vector<2>> = (0..300)
        .map(|_| Vector([1.5 * rng.uniform(), 1.5 * rng.uniform()]))
        .collect();
    for how in [SHEPARD, MLS] {
        let grid = f.read(&k, &at, &how);
        for (x, g) in at.iter().zip(&grid) {
            let n = interpolate(&f.domain, &k, &f.fields(), *x, 0..f.pos.len(), &how);
            assert!((g.fraction - n.fraction).abs() <= 1e-14, "{x:?}");
            let close = |a: f64, b: f64| (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-12;
            assert!(close(g.p, n.p), "{x:?}: {} vs {}", g.p, n.p);
            for a in 0..2 {
                assert!(close(g.vel.0[a], n.vel.0[a]), "{x:?}");
            }
        }
    }
}

/// A probe outside the fluid is dry (NaN, fraction 0); one on the free surface of the block is
/// wet with about half its support filled; one just beyond it, with less than a tenth of its
/// support filled, is dry.
#[test]
fn probe_outside_the_fluid_is_dry() {
    let dx = 0.05;
    let f = Linear::<2>::new(dx, 2.0);
    let h = 2.0 * dx;
    let k = WendlandC6::<2>::new(h);
    let at = [
        Vector([1.5, 0.5]),
        Vector([1.0, 0.5]),
        Vector([1.0 + 0.8 * h, 0.5]),
    ];
    for how in [SHEPARD, MLS] {
        let r = f.read(&k, &at, &how);
        println!(
            "{:?}: fractions {:.3} {:.3} {:.3}",
            how.method, r[0].fraction, r[1].fraction, r[2].fraction
        );
        assert_eq!(r[0].fraction, 0.0);
        assert!(r[0].p.is_nan() && r[0].vel.0.iter().all(|v| v.is_nan()));
        assert!((0.4..0.6).contains(&r[1].fraction), "{}", r[1].fraction);
        assert!(r[1].p.is_finite() && r[1].vel.is_finite());
        assert!(
            r[2].fraction > 0.0 && r[2].fraction < 0.1,
            "{}",
            r[2].fraction
        );
        assert!(r[2].p.is_nan());
    }
    // On the free surface MLS extrapolates the gradient, exact for the linear field;
    // Shepard reads the average of the fluid side, off by ∇p·d̄ with d̄ of order h.
    let r = f.read(&k, &at[1..2], &MLS);
    assert!((r[0].p - p_of(at[1])).abs() < 1e-12);
    let r = f.read(&k, &at[1..2], &SHEPARD);
    let bias = (r[0].p - p_of(at[1])).abs();
    assert!(bias > 0.1 * 3.0 * h && bias < 3.0 * h, "{bias}");
}

/// Over a single row of particles (jittered across it by 1e-3 Δ) the offsets have almost no
/// spread across the row, so the linear fit has no reliable gradient there: MLS falls back to
/// the Shepard value (bit for bit) instead of dividing by a vanishing covariance, which would
/// amplify any noise across the row (here the pressure carries ±1 % noise).
#[test]
fn mls_falls_back_to_shepard_on_a_one_sided_support() {
    let dx = 0.05;
    let pos: Vec<Vector<2>> = (0..20i32)
        .map(|i| Vector([(i as f64 + 0.5) * dx, 0.5 + 1e-3 * dx * (-1f64).powi(i)]))
        .collect();
    let vol = vec![dx * dx; pos.len()];
    let p: Vec<f64> = (0..pos.len())
        .map(|i| p_of(pos[i]) * (1.0 + 0.01 * (-1f64).powi(i as i32 / 2)))
        .collect();
    let vel: Vec<Vector<2>> = pos.iter().map(|x| v_of(*x)).collect();
    let f = Fields {
        pos: &pos,
        vol: &vol,
        p: &p,
        vel: &vel,
    };
    let domain = Domain {
        lo: Vector::ZERO,
        hi: Vector::splat(1.0),
        periodic: [false; 2],
    };
    let k = WendlandC6::<2>::new(2.0 * dx);
    // A fluid fraction of about Δ/(2h)·… ≈ 0.2 on the row: wet at a threshold of 0.05.
    let how = |method| Interpolation {
        method,
        min_fraction: 0.05,
    };
    let x0 = Vector([0.52, 0.5 + 0.2 * dx]);
    let m = interpolate(&domain, &k, &f, x0, 0..pos.len(), &how(Method::Mls));
    let s = interpolate(&domain, &k, &f, x0, 0..pos.len(), &how(Method::Shepard));
    assert!(m.fraction > 0.05, "{}", m.fraction);
    assert!(m.p.is_finite() && m.vel.is_finite());
    assert_eq!(m.p.to_bits(), s.p.to_bits());
}

/// A probe on the floor of the still hydrostatic tank (cases/tank_hydrostatic.toml at
/// Δ = 0.05, relaxed lattice, hydrostatic start) against the exact bottom pressure
/// `p_b = p(y = 0)` of the Tait fluid.
///
/// Shepard reads `p̄ = p_b + ∂p/∂y·ȳ + ½∂²p/∂y²·⟨y²⟩`, with `ȳ = Σ ω W y_j/Σ ω W` the
/// centroid height of the half support, which is itself the Shepard reading of the field
/// `y`: so the test predicts the bias from the particles and checks the reading to the
/// curvature term, `½|∂²p/∂y²|(2h)²` with `∂²p/∂y² = ρ g²/c²` (Tait; 2.0 Pa here, against a
/// bias of 341 Pa = 3.5 % of p_b, with ȳ = 0.34 h). Linear MLS removes the first-order term:
/// it must read p_b within the curvature term times 4 (its fit extrapolates the gradient over
/// ȳ, which at most doubles the moments). Measured: Shepard 0.08 Pa from its prediction, MLS
/// 0.09 Pa (1e-5 of p_b) from p_b.
#[test]
fn wall_probe_reads_the_hydrostatic_bottom_pressure() {
    let case = load_case("cases/tank_hydrostatic.toml", &["dx=0.05"]);
    let sim = alesph::run::build::<2>(&case, "cases/tank_hydrostatic.toml").unwrap();
    let hs = sim.hydrostatic.expect("well-balanced gravity");
    let at = [Vector([0.5, 0.0])];
    let p_b = hs.pressure(at[0]);
    let shep = sample(&sim, &at, &SHEPARD).unwrap()[0];
    let mls = sample(&sim, &at, &MLS).unwrap()[0];
    // ȳ: the Shepard reading of the field y, on the same particles and weights.
    let y: Vec<f64> = sim.particles.pos.iter().map(|x| x.0[1]).collect();
    let zero = vec![Vector::<2>::ZERO; y.len()];
    let k = WendlandC6::<2>::new(sim.params.h);
    let fy = Fields {
        pos: &sim.particles.pos,
        vol: &sim.particles.vol,
        p: &y,
        vel: &zero,
    };
    let ybar = interpolate(&sim.domain, &k, &fy, at[0], 0..y.len(), &SHEPARD).p;
    let rho_b = hs.density(at[0]);
    let g = 9.81;
    let c0 = sim.params.eos.c0;
    let predicted = p_b - rho_b * g * ybar;
    let curvature = 0.5 * rho_b * g * g / (c0 * c0) * sim.support().powi(2);
    println!(
        "p_b = {p_b:.3} Pa, fraction {:.3}; ȳ = {:.4} m = {:.3} h; Shepard {:.3} (bias {:.3} Pa = {:.2} %, \
         predicted {:.3}), MLS {:.3} (error {:.2e} Pa); curvature bound {curvature:.3} Pa",
        shep.fraction,
        ybar,
        ybar / sim.params.h,
        shep.p,
        p_b - shep.p,
        100.0 * (p_b - shep.p) / p_b,
        predicted,
        mls.p,
        mls.p - p_b
    );
    assert!((0.4..0.6).contains(&shep.fraction));
    assert!(ybar > 0.2 * sim.params.h && ybar < sim.params.h, "{ybar}");
    assert!(
        (shep.p - predicted).abs() <= curvature,
        "Shepard {} vs predicted {predicted}",
        shep.p
    );
    assert!(
        (mls.p - p_b).abs() <= 4.0 * curvature,
        "MLS {} vs {p_b}",
        mls.p
    );
    // At rest: velocities zero to round-off.
    assert!(shep.vel.max_abs() < 1e-12 && mls.vel.max_abs() < 1e-12);
    // The wall's own pressure (`probes.method = "wall"`): at rest in the hydrostatic start
    // each particle's p* is the reference at the foot of its normal on the floor (its
    // departure and the acoustic term vanish), i.e. p_b itself, so the kernel average is p_b
    // to rounding — where Shepard is 3.5 % low and MLS within the curvature term.
    let wall = sample(&sim, &at, &WALL).unwrap()[0];
    println!("wall {:.6} (error {:.2e} Pa)", wall.p, wall.p - p_b);
    assert!(
        (wall.p - p_b).abs() <= 1e-9 * p_b,
        "wall {} vs {p_b}",
        wall.p
    );
    // Its velocity is the MLS reading.
    assert_eq!(wall.vel, mls.vel);
    // Off the walls (farther than h from every element) the wall method is the MLS.
    let inside = [Vector([0.5, 0.5])];
    assert_eq!(
        sample(&sim, &inside, &WALL).unwrap()[0].p.to_bits(),
        sample(&sim, &inside, &MLS).unwrap()[0].p.to_bits()
    );
}

/// Threaded and serial sampling give the same bits, on a flow whose particles have moved off
/// the lattice.
#[test]
fn serial_equals_threaded() {
    let mut sim = support::taylor_green(0.05, Default::default());
    support::advance(&mut sim, 5);
    let mut rng = XorShift64Star::new(11);
    let at: Vec<Vector<2>> = (0..64)
        .map(|_| Vector([rng.uniform(), rng.uniform()]))
        .collect();
    for how in [SHEPARD, MLS, WALL] {
        let one = with_threads(1, || sample(&sim, &at, &how).unwrap());
        let four = with_threads(4, || sample(&sim, &at, &how).unwrap());
        let bits = |r: &[Reading<2>]| -> Vec<u64> {
            r.iter()
                .flat_map(|x| [x.p, x.vel.0[0], x.vel.0[1], x.fraction])
                .map(f64::to_bits)
                .collect()
        };
        assert_eq!(bits(&one), bits(&four), "{:?}", how.method);
    }
}

/// Trapezoidal average over the samples inside the window: exact for a signal linear in time
/// (uneven steps), NaN samples leave their intervals out, one sample gives itself.
#[test]
fn time_average_is_trapezoidal_over_the_window() {
    let mut m = TimeAverage::new(0.2, 0.8, 2);
    let times = [0.0, 0.1, 0.25, 0.3, 0.45, 0.7, 0.8, 0.9];
    for &t in &times {
        let b = if t == 0.45 { f64::NAN } else { 1.0 - t };
        m.add(t, &[2.0 * t + 1.0, b]);
    }
    assert_eq!(m.samples(), 5);
    let mean = m.mean();
    // Samples 0.25 … 0.8: mean of 2t + 1 over [0.25, 0.8] is 2·0.525 + 1.
    assert!((mean[0] - 2.05).abs() < 1e-14, "{}", mean[0]);
    // Column 2 skips (0.3, 0.45) and (0.45, 0.7): the wet intervals are [0.25, 0.3] and
    // [0.7, 0.8], each with its own mean of 1 − t.
    let want = (0.05 * (1.0 - 0.275) + 0.1 * (1.0 - 0.75)) / 0.15;
    assert!((mean[1] - want).abs() < 1e-14, "{} vs {want}", mean[1]);
    let mut one = TimeAverage::new(0.0, 1.0, 1);
    one.add(0.5, &[4.0]);
    assert_eq!(one.mean(), vec![4.0]);
    assert!(TimeAverage::new(0.0, 1.0, 1).mean()[0].is_nan());
}

/// The shifted Taylor–Green run of `tests/restart.rs` with a point and a line of probes (MLS,
/// every second step, a window inside the run).
const PROBED_TGV: [&str; 11] = [
    "dx=0.05",
    "t_end=0.07",
    "shifting.method=lniips",
    "series_every=3",
    "checkpoint.interval=0.015",
    "checkpoint.keep=10",
    "probes.every=2",
    "probes.method=mls",
    "probes.average=[0.02, 0.06]",
    "probes.points=[{name = \"centre\", at = [0.5, 0.5]}]",
    "probes.lines=[{name = \"diag\", from = [0.1, 0.1], to = [0.9, 0.6], count = 5}]",
];

fn no_frames(out: &Path) -> RunOptions {
    let mut o = RunOptions::new(out.to_path_buf());
    o.frames = false;
    o
}

fn read(p: PathBuf) -> Vec<u8> {
    std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// A run interrupted after 13 steps and restarted from its checkpoint, and a restart from the
/// straight run's oldest periodic checkpoint in a copy of its folder (whose probes.csv runs
/// past the checkpoint), give the straight run's probes.csv and probes_mean.csv byte for byte
/// and the same sample count.
#[test]
fn restart_with_probes_is_bit_for_bit() {
    let file = "cases/tgv2d.toml";
    let case = load_case(file, &PROBED_TGV);
    let root = scratch("probes-restart");
    let straight = root.join("straight");
    let s0 = run(&case, file, &no_frames(&straight), &mut |_| {}).unwrap();
    let samples = s0.metrics["probe_samples_averaged"];
    assert!(samples >= 5.0, "{samples} samples averaged");
    let csv0 = read(straight.join("probes.csv"));
    let mean0 = read(straight.join("probes_mean.csv"));
    let text = String::from_utf8(csv0.clone()).unwrap();
    let header = text.lines().next().unwrap();
    assert!(
        header.starts_with("t,centre_p,centre_u,centre_v,diag_0_p"),
        "{header}"
    );
    assert!(header.ends_with("diag_4_u,diag_4_v"), "{header}");
    assert_eq!(text.lines().count(), 1 + 1 + s0.steps / 2 + s0.steps % 2);

    let inter = root.join("interrupted");
    let flag = Arc::new(AtomicBool::new(false));
    let mut o = no_frames(&inter);
    o.stop = Some(flag.clone());
    let e = run(&case, file, &o, &mut |p| {
        if p.step == 13 {
            flag.store(true, Ordering::SeqCst);
        }
    })
    .unwrap_err();
    let Error::Interrupted { checkpoint, .. } = e else {
        panic!("expected an interruption, got {e}");
    };
    let mut o = no_frames(&inter);
    o.restart = Some(PathBuf::from(&checkpoint));
    let s1 = run(&case, file, &o, &mut |_| {}).unwrap();
    assert_eq!(
        read(inter.join("probes.csv")),
        csv0,
        "probes.csv after restart"
    );
    assert_eq!(read(inter.join("probes_mean.csv")), mean0);
    assert_eq!(s1.metrics["probe_samples_averaged"], samples);

    let copy = root.join("copy");
    std::fs::create_dir_all(copy.join("checkpoints")).unwrap();
    for f in ["probes.csv", "series.csv"] {
        std::fs::copy(straight.join(f), copy.join(f)).unwrap();
    }
    let mut kept: Vec<PathBuf> = std::fs::read_dir(straight.join("checkpoints"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    kept.sort();
    let first = copy.join("checkpoints").join(kept[0].file_name().unwrap());
    std::fs::copy(&kept[0], &first).unwrap();
    let mut o = no_frames(&copy);
    o.restart = Some(first);
    run(&case, file, &o, &mut |_| {}).unwrap();
    assert_eq!(
        read(copy.join("probes.csv")),
        csv0,
        "probes.csv from a periodic checkpoint"
    );
    assert_eq!(read(copy.join("probes_mean.csv")), mean0);
}

const TGV: &str = "cases/tgv2d.toml";
const POINT: &str = "probes.points=[{name = \"a\", at = [0.5, 0.5]}]";

fn key_of(sets: &[&str]) -> (Option<String>, String) {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let e = Case::load(&support::repo().join(TGV), &sets).unwrap_err();
    (e.problem.key().map(str::to_string), e.to_string())
}

/// Every bad `[probes]` key is refused with an error naming it.
#[test]
fn bad_probe_keys_are_named() {
    let cases: [(&[&str], &str); 8] = [
        (&[POINT, "probes.every=0"], "probes.every"),
        (&[POINT, "probes.average=[0.5, 0.1]"], "probes.average"),
        (&[POINT, "probes.average=[0.1]"], "probes.average"),
        (&[POINT, "probes.min_fraction=1.5"], "probes.min_fraction"),
        (&["probes.every=2"], "probes.points"),
        (
            &["probes.points=[{name = \"a\", at = [0.5]}]"],
            "probes.points[0].at",
        ),
        (
            &["probes.points=[{name = \"a,b\", at = [0.5, 0.5]}]"],
            "probes.points[0].name",
        ),
        (
            &["probes.lines=[{name = \"l\", from = [0.0, 0.0], to = [1.0, 0.0], count = 1}]"],
            "probes.lines[0].count",
        ),
    ];
    for (sets, key) in cases {
        let (k, msg) = key_of(sets);
        assert_eq!(k.as_deref(), Some(key), "{sets:?}: {msg}");
        assert!(msg.contains(key), "{msg}");
    }
    // A line NAME gives NAME_0 …: a point of that name clashes.
    let (k, msg) = key_of(&[
        "probes.points=[{name = \"l_1\", at = [0.5, 0.5]}]",
        "probes.lines=[{name = \"l\", from = [0.0, 0.0], to = [1.0, 0.0], count = 3}]",
    ]);
    assert!(
        k.is_some() && msg.contains("l_1") && msg.contains("unique"),
        "{msg}"
    );
    // Unknown keys and values are the TOML reader's errors, naming them.
    let (_, msg) = key_of(&[POINT, "probes.evrey=2"]);
    assert!(msg.contains("evrey"), "{msg}");
    let (_, msg) = key_of(&[POINT, "probes.method=spline"]);
    assert!(msg.contains("spline") && msg.contains("shepard"), "{msg}");
}
