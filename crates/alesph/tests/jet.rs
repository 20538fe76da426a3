//! Jets fed by an inlet: the emitter's mass is the integrated inflow, the mass and momentum
//! accounts close to round-off, the coarse 2D jet of `cases/jet2d.toml` reaches the plate,
//! pushes it with about the jet's momentum flux and loads it with Taylor's pressure, its
//! VTK frames carry the wall elements, and the cup of `cases/cup2d.toml` turns the jet back.

mod support;

use alesph::metrics::Metric;
use alesph::run::{run, RunOptions};
use support::{load_case, repo, scratch};

/// `cases/jet2d.toml` with `sets`, run without frames into the scratch folder `name`.
fn jet(name: &str, sets: &[&str]) -> (alesph::run::Summary, support::Scratch) {
    run_case("cases/jet2d.toml", name, sets)
}

/// The case `file` with `sets`, run without frames into the scratch folder `name`.
fn run_case(file: &str, name: &str, sets: &[&str]) -> (alesph::run::Summary, support::Scratch) {
    let case = load_case(file, sets);
    let full = repo().join(file).display().to_string();
    let out = scratch(name);
    let mut o = RunOptions::new(out.to_path_buf());
    o.frames = false;
    (run(&case, &full, &o, &mut |_| {}).unwrap(), out)
}

#[test]
fn inlet_mass_is_the_integrated_inflow_and_the_account_closes() {
    // tU/H = 1.5: the column has not reached the plate, nothing has left.
    let (s, _) = jet("jet-mass", &["t_end=0.0006"]);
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
    let (s, out) = jet("jet-coarse", &[]);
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
    // Plate pressure, the wall's own p* kernel-averaged (`probes.method = "wall"`), averaged
    // over tU/H ∈ [5, 10]. Measured at this resolution: stagnation Cp 0.989 (Taylor: 1),
    // cp_rmse 0.0167 over the 13 plate probes; at H/Δ = 20 1.024 and 0.0120 (with the fixed
    // inlet face before the piston: 0.977 and 0.0102, Shepard 0.021, MLS 0.034; at H/Δ = 20
    // 1.002 and 0.0058). The instantaneous stagnation Cp swings by ±0.5 here (acoustic waves of the
    // coarse impact), so its five-H/U average carries a few % of noise: the test asks for the
    // stagnation Cp within 10 % of Taylor's 1, and an RMSE below 0.03 — under the paper's
    // 0.0368 at twice this resolution, twice what this run measures, so that a wrong
    // sign, scale, ambient pressure or probe position (Taylor's Cp at x/H = ±1/3 is 0.93, at
    // 2/3 0.73) fails it.
    let stagnation = m(Metric::StagnationCp);
    assert!(
        (stagnation - 1.0).abs() < 0.1,
        "stagnation Cp averaged over the window: {stagnation}"
    );
    let rmse = m(Metric::CpRmse);
    assert!(rmse < 0.03, "plate Cp RMSE against Taylor: {rmse}");
    // The stagnation signal is a probes.csv column, sampled over the whole run (Fig. 18).
    let probes = std::fs::read_to_string(out.join("probes.csv")).unwrap();
    let header: Vec<&str> = probes.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|c| *c == "stagnation_p").unwrap();
    let signal: Vec<f64> = probes
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect();
    assert!(signal.len() > 100, "{} samples", signal.len());
    assert_eq!(
        m(Metric::ProbeSamplesAveraged) as usize,
        probes
            .lines()
            .skip(1)
            .filter(|l| {
                let t: f64 = l.split(',').next().unwrap().parse().unwrap();
                (0.002..=0.004).contains(&t)
            })
            .count()
    );
}

/// VTK frames carry the wall elements as part 1 of each frame in `particles.pvd`
/// (`frames/walls_NNNNN.vtu`: position, normal, area, velocity, group, wall pressure), and the
/// particle frames the free-surface flag.
#[test]
fn frames_list_the_wall_elements_and_the_free_surface_flag() {
    let case = load_case(
        "cases/jet2d.toml",
        &["t_end=0.0008", "output_interval=0.0004"],
    );
    let full = repo().join("cases/jet2d.toml").display().to_string();
    let out = scratch("jet-frames");
    let o = RunOptions::new(out.to_path_buf());
    run(&case, &full, &o, &mut |_| {}).unwrap();
    let sim = alesph::run::build::<2>(&case, &full).unwrap();
    let pvd = std::fs::read_to_string(out.join("particles.pvd")).unwrap();
    let parts: Vec<&str> = pvd.lines().filter(|l| l.contains("<DataSet")).collect();
    // Frames at t = 0, 4e-4 and 8e-4, each with its particles and its walls.
    assert_eq!(parts.len(), 6, "{pvd}");
    for k in 0..3 {
        assert!(parts[2 * k].contains(&format!("part=\"0\" file=\"frames/frame_{k:05}.vtu\"")));
        assert!(parts[2 * k + 1].contains(&format!("part=\"1\" file=\"frames/walls_{k:05}.vtu\"")));
        let walls = std::fs::read_to_string(out.join(format!("frames/walls_{k:05}.vtu"))).unwrap();
        // Nozzle side walls, the inlet face and the plate.
        assert!(
            walls.contains(&format!("NumberOfPoints=\"{}\"", sim.walls.len())),
            "{}",
            &walls[..300]
        );
        for name in ["area", "group", "wall_pressure", "normal", "velocity"] {
            assert!(
                walls.contains(&format!("Name=\"{name}\"")),
                "walls_{k}: no {name}"
            );
        }
        let frame = std::fs::read_to_string(out.join(format!("frames/frame_{k:05}.vtu"))).unwrap();
        assert!(
            frame.contains("Name=\"free_surface\""),
            "frame_{k}: no free_surface"
        );
    }
    assert!(sim.walls.len() > 100, "{} wall elements", sim.walls.len());
}

/// The momentum account of an open flow: what the fluid holds changes by what the inlet
/// brought in, less what the outflow took away, less the impulse the fluid gave the walls
/// (the plate, the nozzle's sides and the inlet's piston face: Σ over the steps of each
/// group's force times the step; no gravity, no shifting, inviscid). Run past the impact, with
/// particles leaving the box, the account must close to round-off of the fluxes' pair sums.
#[test]
fn momentum_in_out_and_on_the_walls_close_the_account() {
    let (s, out) = jet("jet-momentum", &["t_end=0.0032", "series_every=1"]);
    assert!(
        s.metric(&Metric::MassOut).unwrap() > 0.0,
        "nothing left the box"
    );
    let text = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| {
        head.iter()
            .position(|h| *h == n)
            .unwrap_or_else(|| panic!("no column {n}"))
    };
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let groups = ["plate", "nozzle_left", "nozzle_right", "nozzle"];
    for (a, axis) in ["x", "y"].iter().enumerate() {
        let p = col(&format!("momentum_{axis}"));
        let (pin, pout) = (
            col(&format!("momentum_in_{axis}")),
            col(&format!("momentum_out_{axis}")),
        );
        let forces: Vec<usize> = groups
            .iter()
            .map(|g| col(&format!("force_{axis}_{g}")))
            .collect();
        let dt = col("dt");
        let mut impulse = 0.0;
        // The jet's momentum flux ρU²H over the run: the account's scale.
        let scale = 1000.0 * 100.0 * 100.0 * 0.04 * 0.0032;
        let mut worst: f64 = 0.0;
        for r in &rows[1..] {
            impulse += forces.iter().map(|&f| r[f]).sum::<f64>() * r[dt];
            let gap = (r[p] - rows[0][p]) - (r[pin] - r[pout]) + impulse;
            worst = worst.max(gap.abs() / scale);
        }
        eprintln!(
            "momentum account along {}: largest gap {worst:.3e} of ρU²HT",
            a
        );
        assert!(worst < 1e-9, "along {axis}: gap {worst:e} of ρU²HT");
    }
}

#[test]
fn the_cup_turns_the_jet_back() {
    // `cases/cup2d.toml` (H/Δ = 10, L-NIIPS + ACS, the half jet on a cup that turns a sheet
    // following its wall through 180°) to tU/H = 12.5, the force averaged over tU/H ∈
    // [7.5, 12.5]; the first water leaves the box at tU/H ≈ 6.4. Measured: force 1.86 ρQU;
    // the water leaving moves back against the jet at 1.12 U on average (1.88 and 0.98 U
    // with the paper's ACS volume flux). A steadily turned jet gives 1 + w/U with w its exit
    // velocity back; here w averages everything that has left, the first impact's splash
    // (faster than U) included, in a flow not yet steady, so 1 + w/U overstates the force.
    // The test asks for more than a jet stopped dead (1) and for less than a full reversal
    // (2) with a margin for the coarse run's transient, and for water leaving upward.
    let (s, _out) = run_case(
        "cases/cup2d.toml",
        "cup",
        &["t_end=0.005", "probes.average=[0.003,0.005]"],
    );
    let m = |k: &str| s.metrics[k];
    let r = m("force_ratio");
    assert!(r > 1.3 && r < 2.2, "cup force over ρQU: {r}");
    let (mass_out, up) = (m("mass_out"), m("momentum_out_y"));
    assert!(mass_out > 0.0, "nothing left the box");
    let exit = up / mass_out / 100.0;
    assert!(exit > 0.5, "mean exit velocity along +y over U: {exit}");
    assert!(
        m("mass_balance_error") < 1e-12,
        "{}",
        m("mass_balance_error")
    );
}

#[test]
fn issue_14_no_water_is_left_behind_the_cup() {
    // The cup of `cases/cup2d.toml` with the jet ramped as fast as jet2d's (0.5 H/U): before
    // particles crossing a wall were put back (`walls::return_crossings`, `walls::hold_shifts`)
    // the first impact left 9 particles behind the arc by 6 ms, and with the flow's step
    // guarded alone the shifting took 17 through; now none, and the ledger counts the returns.
    let dir = scratch("cup-behind");
    std::fs::create_dir_all(&*dir).unwrap();
    let text = std::fs::read_to_string(repo().join("cases/cup2d.toml")).unwrap();
    assert!(
        text.contains("\nramp = 0.0004 "),
        "the cup's inlet ramp moved"
    );
    let file = dir.join("cup.toml");
    std::fs::write(&file, text.replace("\nramp = 0.0004 ", "\nramp = 0.0002 ")).unwrap();
    let sets = vec![
        "t_end=0.006".to_string(),
        "probes.average=[0.004,0.006]".into(),
    ];
    let case = alesph::config::Case::load(&file, &sets).unwrap();
    let mut o = RunOptions::new(dir.join("out"));
    o.frames = false;
    o.final_state = true;
    let s = run(&case, &file.display().to_string(), &o, &mut |_| {}).unwrap();
    assert!(s.metrics["wall_returns"] > 0.0, "no particle was put back");
    let csv = std::fs::read_to_string(dir.join("out/final_particles.csv")).unwrap();
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (cx, cy) = (col("x"), col("y"));
    // The arc: radius R about C = R (cos 30°, sin 30°), from 210° to 360°.
    let r = 0.04;
    let c = [r * 30f64.to_radians().cos(), r * 30f64.to_radians().sin()];
    let behind: Vec<[f64; 2]> = lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            [v[cx], v[cy]]
        })
        .filter(|p| {
            let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
            let angle = dy.atan2(dx).to_degrees().rem_euclid(360.0);
            (210.0..=360.0).contains(&angle) && dx.hypot(dy) > r + 1e-4
        })
        .collect();
    assert!(behind.is_empty(), "behind the cup's arc: {behind:?}");
    assert!(s.metrics["mass_balance_error"] < 1e-12);
}

#[test]
fn issue_14_a_sheet_one_particle_thick_stays_on_the_cup() {
    // `cases/cup2d.toml` at H/Δ = 20 (its default is 10): after the impact a sheet one
    // particle thick runs along the arc at 2.6 U. Its particles' neighbours lie almost on a
    // line, so their renormalised gradients across the sheet were 10³ times what the support
    // holds, and the unbounded extrapolation to the wall put 1.4e9 Pa into the wall's
    // acoustic term: one particle went from 263 to 3000 m/s in a few steps (without
    // shifting 6300 m/s), and the shifted run stopped at 1.44 ms with ρ/ρ0 = 4.8e5 on the
    // arc. The extrapolation is now bounded by the neighbour spread
    // (`reconstruct::neighbour_spread`); the run passes the spot, with a peak of 5.1 U
    // (513 m/s at 1.38 ms; 366 m/s without shifting); with the density floor at the free
    // surface (`shifting.surface_density`) 339 m/s by 1.6 ms.
    let dir = scratch("cup-sheet");
    let file = repo().join("cases/cup2d.toml");
    let sets = vec![
        "dx=0.002".to_string(),
        "t_end=0.0016".into(),
        "series_every=1".into(),
        "probes.average=[0.0012,0.0016]".into(),
    ];
    let case = alesph::config::Case::load(&file, &sets).unwrap();
    let mut o = RunOptions::new(dir.join("out"));
    o.frames = false;
    let s = run(&case, &file.display().to_string(), &o, &mut |_| {}).unwrap();
    let series = std::fs::read_to_string(dir.join("out/series.csv")).unwrap();
    let mut lines = series.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (ct, cs) = (
        head.iter().position(|h| *h == "t").unwrap(),
        head.iter().position(|h| *h == "max_speed").unwrap(),
    );
    let (mut t_end, mut peak) = (0.0f64, 0.0f64);
    for l in lines {
        let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        t_end = t_end.max(v[ct]);
        peak = peak.max(v[cs]);
    }
    assert!(t_end >= 0.0016 - 1e-9, "stopped at {t_end}");
    // The jet's U is 100 m/s; the runaway reached 30–63 U, the peak now 5.1 U.
    assert!(peak < 800.0, "max_speed {peak} m/s");
    assert!(s.metrics["mass_balance_error"] < 1e-12);
}

#[test]
fn issue_12_the_3d_jet_sheet_holds_no_tension() {
    // `cases/jet3d.toml` (H/Δ = 6) with L-NIIPS + ACS to tU/H = 7. The radial sheet on the
    // plate is thinner than a particle beyond r ≈ 0.75D, so the continuity sees its
    // stretching and not its thinning: without the density floor at the free surface
    // (`shifting.surface_density = "free"`) its particles fell to 830 kg/m³ (Cp −20), the
    // wall's negative pressure pulled them onto the plate, and the plate force over tU/H ∈
    // [5, 7] swung between −0.36 and 2.57 ρU²πD²/4 (standard deviation 0.505 over the rows of
    // `series_every = 5`); with the floor at its first slack of 1e-3 between 0.76 and 1.33,
    // deviation 0.116, mean 1.024 (2026-12-24); at the default slack of 3e-3 the run to
    // tU/H = 15 reads 0.975 ± 0.136 over [5, 7] (time-weighted, docs/validation.md).
    let (s, out) = run_case(
        "cases/jet3d.toml",
        "jet3d-sheet",
        &[
            "shifting.method=lniips",
            "shifting.acs_volume=consistent",
            "t_end=0.0105",
            "probes.average=[0.0075,0.0105]",
            "series_every=5",
        ],
    );
    let series = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let mut lines = series.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (ct, cs, cf) = (col("t"), col("max_speed"), col("plate_force_ratio_instant"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let peak = rows.iter().map(|v| v[cs]).fold(0.0, f64::max);
    assert!(peak < 45.0, "max_speed {peak} m/s (U = 20 m/s)");
    // tU/H ∈ [5, 7]: t ∈ [0.0075, 0.0105] s.
    let f: Vec<f64> = rows
        .iter()
        .filter(|v| v[ct] >= 0.0075)
        .map(|v| v[cf])
        .collect();
    let mean = f.iter().sum::<f64>() / f.len() as f64;
    let sd = (f.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / f.len() as f64).sqrt();
    let low = f.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(f.len() > 50, "{} rows in the window", f.len());
    assert!(
        sd < 0.25 && low > 0.5,
        "plate force: mean {mean}, deviation {sd}, lowest {low}"
    );
    assert!((mean - 1.0).abs() < 0.15, "plate force: mean {mean}");
    assert!(s.metrics["mass_balance_error"] < 1e-12);
}
