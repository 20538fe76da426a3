//! End-to-end runs of the `alesph` binary: the documented commands, the output contract
//! (`summary.json`, `series.csv`, VTK frames), and clear errors on bad input.

use std::path::{Path, PathBuf};
use std::process::Command;

fn alesph() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_alesph"));
    c.current_dir(repo());
    c
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("alesph-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Runs `alesph ARGS --out OUT`, asserts success and returns the parsed `summary.json`.
fn run_ok(args: &[&str], out: &Path) -> serde_json::Value {
    run_ok_printing(args, out).0
}

/// [`run_ok`] with what the run printed on stdout.
fn run_ok_printing(args: &[&str], out: &Path) -> (serde_json::Value, String) {
    let st = alesph().args(args).arg("--out").arg(out).output().unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    (
        json(&out.join("summary.json")),
        String::from_utf8_lossy(&st.stdout).into_owned(),
    )
}

/// Coarse Taylor–Green vortex, Δ/L = 0.05 to tU/L = 0.2, the default case as it stands
/// (L-NIIPS + ACS with the accurate TGV scheme of `cases/tgv2d.toml`).
///
/// Tolerances from the shifted run (2026-12-20): L2(u) 0.0219, L2(p) 0.0778, p(½,½) 7.3 %,
/// volume error 5e-13 % (the closure). The bounds 0.03 and 0.10 sit 35 % and 30 % above them
/// and below every weaker variant at the same Δ and t: the case's old scheme with shifting
/// (minmod, no correction, no closure: L2(u) 0.046, L2(p) 0.159), the paper preset (0.104,
/// 0.191) and no shifting (0.24, 7.0). At this resolution the support (4Δ = 0.2) is a fifth
/// of the box, so the figures are far from the paper's Δ/L = 0.01 ones; the run prints them
/// beside Table 1 Case 1 and says so. The kinetic energy must decay (no spurious energy
/// production) and mass be conserved.
#[test]
fn coarse_taylor_green_meets_its_tolerance() {
    let out = scratch("tgv");
    let (s, stdout) = run_ok_printing(
        &[
            "run",
            "cases/tgv2d.toml",
            "--set",
            "dx=0.05",
            "--set",
            "t_end=0.2",
        ],
        &out,
    );
    assert!(
        stdout.contains("beside the paper, Table 1 Case 1")
            && stdout.contains("not this run's conditions")
            && stdout.contains("paper 0.0037"),
        "{stdout}"
    );
    for k in ["particles", "steps", "t_end", "wall_seconds", "metrics"] {
        assert!(s.get(k).is_some(), "summary.json lacks {k}");
    }
    assert_eq!(s["particles"], 400);
    assert!((s["t_end"].as_f64().unwrap() - 0.2).abs() < 1e-12);
    let m = &s["metrics"];
    for k in ["l2_u", "l2_p", "p_mid_error_pct", "volume_error_pct"] {
        assert!(m[k].as_f64().unwrap().is_finite(), "metric {k}");
    }
    let l2p = m["l2_p"].as_f64().unwrap();
    assert!(l2p < 0.10, "L2(p) = {l2p}");
    let vol = m["volume_error_pct"].as_f64().unwrap();
    assert!(vol.abs() < 1e-9, "volume error {vol} %");
    let l2u = m["l2_u"].as_f64().unwrap();
    assert!(l2u < 0.03, "L2(u) = {l2u}");
    let ke = m["kinetic_energy_ratio"].as_f64().unwrap();
    assert!(ke < 1.0 && ke > 0.5, "kinetic energy ratio {ke}");
    let series = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let header = series.lines().next().unwrap();
    for k in [
        "t",
        "dt",
        "mass",
        "volume",
        "kinetic_energy",
        "max_speed",
        "l2_u",
        "l2_p",
    ] {
        assert!(
            header.split(',').any(|c| c == k),
            "series.csv lacks {k}: {header}"
        );
    }
    let rows: Vec<Vec<f64>> = series
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let m0 = rows[0][2];
    for r in &rows {
        assert!(((r[2] - m0) / m0).abs() < 1e-12, "mass drift {}", r[2] - m0);
    }
    let pvd = std::fs::read_to_string(out.join("particles.pvd")).unwrap();
    assert!(pvd.matches("<DataSet").count() >= 3, "{pvd}");
    let vtu = std::fs::read_to_string(out.join("frames/frame_00000.vtu")).unwrap();
    assert!(vtu.contains("NumberOfPoints=\"400\"") && vtu.contains("Name=\"pressure\""));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn three_dimensional_case_runs() {
    let out = scratch("abc");
    let s = run_ok(
        &[
            "run",
            "cases/beltrami3d.toml",
            "--set",
            "dx=0.0625",
            "--set",
            "t_end=0.01",
            "--no-frames",
        ],
        &out,
    );
    assert_eq!(s["dimension"], 3);
    assert_eq!(s["particles"], 4096);
    // A smooth exact solution over a few steps: the velocity error must stay small.
    let l2u = s["metrics"]["l2_u"].as_f64().unwrap();
    assert!(l2u < 0.02, "L2(u) = {l2u}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bench_prints_the_contract_keys() {
    let st = alesph()
        .args([
            "bench",
            "cases/tgv2d.toml",
            "--set",
            "dx=0.05",
            "--steps",
            "2",
            "--threads",
            "1",
        ])
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    for k in ["particle_steps_per_second", "pair_interactions_per_second"] {
        assert!(v[k].as_f64().unwrap() > 0.0, "{k}");
    }
    assert_eq!(v["threads"], 1);
}

fn fails_with(args: &[&str], needles: &[&str]) {
    let st = alesph().args(args).output().unwrap();
    assert!(!st.status.success(), "{args:?} should fail");
    let err = String::from_utf8_lossy(&st.stderr);
    for n in needles {
        assert!(err.contains(n), "{args:?}: stderr lacks {n:?}: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_input_gets_a_clear_error() {
    fails_with(
        &["run", "cases/tgv2d.toml", "--set", "cfl=5"],
        &["cases/tgv2d.toml", "cfl", "≤ 1"],
    );
    fails_with(
        &["run", "cases/tgv2d.toml", "--set", "shifting.tresh=1"],
        &["tresh"],
    );
    fails_with(
        &["run", "cases/tgv2d.toml", "--set", "scheme.riemann=hllc"],
        &["hllc", "pvrs"],
    );
    fails_with(
        &["run", "cases/tgv2d.toml", "--set", "dx=0.03"],
        &["dx", "whole multiple"],
    );
    fails_with(&["run", "no/such/case.toml"], &["no/such/case.toml"]);
    fails_with(&["run"], &["missing the case file", "usage"]);
    fails_with(&["frobnicate"], &["unknown command"]);
    fails_with(
        &["bench", "cases/tgv2d.toml", "--threads", "0"],
        &["--threads"],
    );
    // A flag another command takes is refused, not ignored.
    fails_with(
        &["bench", "cases/tgv2d.toml", "--restart", "x"],
        &["bench does not take --restart"],
    );
    fails_with(
        &["run", "cases/tgv2d.toml", "--restart", "no/such/checkpoint"],
        &["no/such/checkpoint"],
    );
    fails_with(
        &["run", "cases/lattice2d.toml", "--restart", "x"],
        &["perturbed_lattice", "cannot be restarted"],
    );
}

/// A case unstable on purpose (CFL 1 with c0 = 0.5 U: the step is twice the sound-crossing
/// limit) is stopped by the guard: status 1, the message names time, step, particle and
/// position, and the last good state is on disk as a checkpoint and a frame.
#[test]
fn unstable_run_stops_with_where_and_when() {
    let out = scratch("unstable");
    let st = alesph()
        .args([
            "run",
            "cases/tgv2d.toml",
            "--set",
            "dx=0.05",
            "--set",
            "cfl=1.0",
            "--set",
            "fluid.c0=0.5",
            "--set",
            "t_end=5",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(1));
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(
        err.contains("unstable at t =")
            && err.contains("(step ")
            && err.contains("particle")
            && err.contains(" at [")
            && err.contains("last good state"),
        "{err}"
    );
    assert_last_good_state_on_disk(&err, &out);
    let _ = std::fs::remove_dir_all(&out);
}

/// The checkpoint and frame the guard message names exist, and the checkpoint is readable.
fn assert_last_good_state_on_disk(err: &str, out: &Path) {
    let ck = err
        .split("checkpoint ")
        .nth(1)
        .and_then(|r| r.split([',', '\n']).next())
        .unwrap_or_else(|| panic!("no checkpoint named: {err}"));
    let c = alesph::checkpoint::Checkpoint::read(Path::new(ck)).unwrap();
    assert_eq!(c.dimension, 2);
    let frame = err
        .split("frame ")
        .nth(1)
        .and_then(|r| r.lines().next())
        .unwrap_or_else(|| panic!("no frame named: {err}"));
    assert!(Path::new(frame).exists(), "{frame}");
    assert!(Path::new(frame).starts_with(out));
}

/// Uniform flow in a periodic box under a huge gravity: the speed grows without bound while
/// the density stays uniform, so only the time-step guard can see it. The step starts at
/// 2.0e-3 and is below a fifth of that after about 30 steps.
#[test]
fn collapsing_time_step_is_caught() {
    let out = scratch("falling");
    std::fs::create_dir_all(&out).unwrap();
    let case = out.join("falling.toml");
    std::fs::write(
        &case,
        "case = \"uniform\"\ndimension = 2\ndx = 0.05\nt_end = 1.0\ngravity = [0.0, -2000.0]\n\
         [domain]\nlo = [0.0, 0.0]\nhi = [1.0, 1.0]\nperiodic = [true, true]\n\
         [initial]\nvelocity = [0.0, 0.0]\n[guard]\nmin_dt_fraction = 0.2\n",
    )
    .unwrap();
    let st = alesph()
        .arg("run")
        .arg(&case)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(1));
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(
        err.contains("time step") && err.contains("guard.min_dt_fraction = 0.2"),
        "{err}"
    );
    assert_last_good_state_on_disk(&err, &out);
    let _ = std::fs::remove_dir_all(&out);
}

/// SIGINT ends a run after its step with a checkpoint and status 130; `--restart` continues
/// it in the same folder, series.csv going on from the checkpoint's row; a corrupted copy of
/// the checkpoint is refused by name.
#[cfg(unix)]
#[test]
fn interrupted_run_restarts_and_corrupt_checkpoint_is_refused() {
    let out = scratch("sigint");
    let child = alesph()
        .args([
            "run",
            "cases/tgv2d.toml",
            "--set",
            "dx=0.02",
            "--set",
            "t_end=5",
            "--no-frames",
            "--out",
        ])
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // series.csv appears once the loop runs (the handler is installed before it).
    let series = out.join("series.csv");
    let t0 = std::time::Instant::now();
    while std::fs::read_to_string(&series).map_or(0, |s| s.lines().count()) < 3 {
        assert!(t0.elapsed().as_secs() < 30, "the run did not start");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let res = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(130), "{err}");
    assert!(
        err.contains("interrupted at t =") && err.contains("--restart"),
        "{err}"
    );
    let ck = err
        .split("--restart ")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .to_string();
    let t_ck: f64 = err
        .split("interrupted at t = ")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    // Continue a little past the checkpoint (t_end may change on restart).
    let t_end = format!("t_end={}", t_ck + 0.003);
    let st = alesph()
        .args([
            "run",
            "cases/tgv2d.toml",
            "--set",
            "dx=0.02",
            "--set",
            &t_end,
        ])
        .args(["--no-frames", "--restart", &ck])
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let s = json(&out.join("summary.json"));
    assert_eq!(s["restarted_from"].as_str(), Some(ck.as_str()));
    let text = std::fs::read_to_string(&series).unwrap();
    let t: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(
        t.windows(2).all(|w| w[1] > w[0]),
        "series times not increasing: {t:?}"
    );
    assert!((t[t.len() - 1] - (t_ck + 0.003)).abs() < 1e-9);
    // One byte flipped.
    let mut bytes = std::fs::read(&ck).unwrap();
    let k = bytes.len() / 3;
    bytes[k] ^= 1;
    let bad = out.join("flipped");
    std::fs::write(&bad, &bytes).unwrap();
    let bad_s = bad.display().to_string();
    fails_with(
        &[
            "run",
            "cases/tgv2d.toml",
            "--set",
            "dx=0.02",
            "--restart",
            &bad_s,
        ],
        &[&bad_s, "corrupt"],
    );
    std::fs::write(&bad, &bytes[..bytes.len() / 2]).unwrap();
    fails_with(
        &[
            "run",
            "cases/tgv2d.toml",
            "--set",
            "dx=0.02",
            "--restart",
            &bad_s,
        ],
        &[&bad_s, "truncated"],
    );
    // Another case.
    fails_with(
        &[
            "run",
            "cases/tgv2d.toml",
            "--set",
            "dx=0.02",
            "--set",
            "cfl=0.1",
            "--restart",
            &ck,
        ],
        &[&ck, "another case"],
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn info_reports_the_cost_of_a_case() {
    let st = alesph()
        .args([
            "info",
            "cases/tgv2d.toml",
            "--set",
            "dx=0.05",
            "--steps",
            "2",
        ])
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let table = String::from_utf8_lossy(&st.stdout);
    for k in [
        "particles",
        "neighbours",
        "time step",
        "steps to t_end",
        "memory",
        "estimated run",
        "2 timed steps",
    ] {
        assert!(table.contains(k), "info lacks {k}: {table}");
    }
    let st = alesph()
        .args(["info", "cases/tgv2d.toml", "--set", "dx=0.05", "--json"])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    assert_eq!(v["particles"], 400);
    assert_eq!(v["sample_steps"], 5);
    // t_end = 1 at dt = 0.2 · 0.1 / (10 + 1.. ) ≈ 1.8e-3: some 550 steps.
    let steps = v["steps_to_end"].as_f64().unwrap();
    assert!((400.0..700.0).contains(&steps), "{steps}");
    let nb = v["neighbours_per_particle"].as_f64().unwrap();
    // Support 2h = 4Δ: π·4² ≈ 50 lattice neighbours.
    assert!((40.0..60.0).contains(&nb), "{nb}");
    for k in [
        "memory_bytes",
        "checkpoint_bytes",
        "seconds_per_step",
        "estimated_run_seconds",
    ] {
        assert!(v[k].as_f64().unwrap() > 0.0, "{k}");
    }
    fails_with(
        &["info", "cases/tgv2d.toml", "--set", "cfl=7"],
        &["cases/tgv2d.toml", "cfl"],
    );
}

/// The JSON an `alesph` command prints, the command having succeeded.
fn json_of(args: &[&str]) -> serde_json::Value {
    let st = alesph().args(args).output().unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    serde_json::from_slice(&st.stdout).unwrap()
}

/// Issue "STL and Pelton": `info` reports each wall group's elements, `Σ s`, `|Σ s n|` and the
/// enclosed volume where it closes, and for an STL group the whole mesh before the symmetry
/// plane cuts it.
#[test]
fn info_reports_the_wall_groups_and_the_stl_mesh() {
    let v = json_of(&["info", "cases/pelton.toml", "--steps", "1", "--json"]);
    let walls = v["walls"].as_array().unwrap();
    let bucket = walls.iter().find(|w| w["name"] == "bucket").unwrap();
    // The half kept by the plane x = 0 is open; the STL itself is closed: its area and volume
    // are the facets' (0.038695 m², 1.28532e-4 m³ after the scale 2.69), and its elements
    // (5746 at Δ = 5 mm) carry Σ s within 0.2 % of that area.
    assert!(bucket["volume"].is_null());
    assert!(bucket["elements"].as_u64().unwrap() > 2000);
    let r = &bucket["stl"];
    assert_eq!(r["mesh"]["facets"], 11990);
    assert_eq!(r["mesh"]["flipped"], 0);
    let area = r["area"].as_f64().unwrap();
    assert!((area - 0.038695).abs() < 1e-5, "{area}");
    assert!((r["volume"].as_f64().unwrap() - 1.28532e-4).abs() < 1e-8);
    assert_eq!(r["elements"], 5746);
    let half: f64 = bucket["area"].as_f64().unwrap();
    assert!((2.0 * half / area - 1.0).abs() < 0.01, "{half} {area}");
    // A closed box reports its volume.
    let v = json_of(&[
        "info",
        "cases/tank_hydrostatic.toml",
        "--set",
        "dx=0.05",
        "--steps",
        "1",
        "--json",
    ]);
    let tank = &v["walls"][0];
    assert!(
        (tank["area"].as_f64().unwrap() - 4.0).abs() < 1e-12,
        "{tank}"
    );
    assert!(
        (tank["volume"].as_f64().unwrap() - 1.0).abs() < 1e-12,
        "{tank}"
    );
    assert!(tank["closure"].as_f64().unwrap() < 1e-12);
}

/// Issue "speed", goal 5: `validate scaling` times every row kind (the flow step, the
/// Newton iteration stored and matrix-free, in 2D and 3D) at two sizes, in increasing order,
/// and gives each second row a growth exponent, each flow row a rebinning time and each row
/// its own peak memory; a row missing, out of order or without a time fails (the values are
/// measurements for the docs, not tolerances: the quick sizes are too small and too short for
/// a timing to mean much).
#[test]
fn validate_scaling_times_each_kind_at_growing_sizes() {
    let out = scratch("validate-scaling");
    let o = alesph()
        .args(["validate", "scaling", "--quick", "--threads", "2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("results/scaling.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 12, "{csv}");
    let kinds: Vec<(&str, &str)> = rows.iter().step_by(2).map(|r| (r[0], r[1])).collect();
    let flow = "RK3 step";
    let stored = "Newton iteration";
    let free = "Newton iteration (matrix-free)";
    let expected = [flow, stored, free].map(|w| (w, "2"));
    assert_eq!(kinds[..3], expected, "{csv}");
    assert_eq!(kinds[3..], [flow, stored, free].map(|w| (w, "3")), "{csv}");
    for pair in rows.chunks(2) {
        let (a, b) = (&pair[0], &pair[1]);
        assert_eq!((a[0], a[1]), (b[0], b[1]), "{csv}");
        let n = |r: &[&str]| r[2].parse::<f64>().unwrap();
        let t = |r: &[&str]| r[4].parse::<f64>().unwrap();
        assert!(n(b) > 1.5 * n(a) && t(a) > 0.0 && t(b) > 0.0, "{csv}");
        assert!(
            a[6] == "NaN" && b[6].parse::<f64>().unwrap().is_finite(),
            "{csv}"
        );
        for r in [a, b] {
            let peak = r[11].parse::<f64>().unwrap();
            let rebin = r[14].parse::<f64>().unwrap();
            assert!(peak > 0.0, "{csv}");
            assert_eq!(r[0] == flow, rebin.is_finite(), "{csv}");
        }
    }
    assert!(out.join("results/scaling.png").exists());
    let md = std::fs::read_to_string(out.join("validation.md")).unwrap();
    assert!(md.contains("## Cost against size"), "{md}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn validate_names_its_studies() {
    fails_with(&["validate", "nope"], &["nope", "core", "tgv", "--all"]);
    fails_with(&["validate"], &["--all"]);
}

/// Issue 3: a short shifted Taylor–Green run at Δ/L = 0.05 stays stable and keeps the particle
/// arrangement regular: L-NIIPS typically leaves L∞(∇C) 2–3 times the threshold (paper §7.1,
/// after Ghazi et al. 2025), so the end value must stay below 3 × 0.004, where the unshifted
/// run is far above it; series.csv carries the per-step shifting diagnostics.
#[test]
fn shifted_taylor_green_stays_regular() {
    let out = scratch("tgv-shift");
    let run = |extra: &[&str], dir: &Path| {
        let mut args = vec![
            "run",
            "cases/tgv2d.toml",
            "--set",
            "dx=0.05",
            "--set",
            "t_end=0.2",
            "--no-frames",
        ];
        args.extend_from_slice(extra);
        run_ok(&args, dir)
    };
    // The case file shifts; the unshifted run says so.
    let s = run(&[], &out);
    let m = &s["metrics"];
    let linf = m["linf_gradc"].as_f64().unwrap();
    assert!(linf < 3.0 * 0.004, "L∞(∇C) = {linf}");
    assert!(m["newton_iterations"].as_f64().unwrap() > 0.0);
    assert!(m["shifting_seconds"].as_f64().unwrap() > 0.0);
    let none = run(&["--set", "shifting.method=none"], &out.join("none"));
    let linf_none = none["metrics"]["linf_gradc"].as_f64().unwrap();
    assert!(
        linf_none > 3.0 * linf,
        "unshifted L∞ {linf_none} vs shifted {linf}"
    );
    let series = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let header = series.lines().next().unwrap();
    for k in [
        "linf_gradc_before",
        "linf_gradc_after",
        "flagged",
        "newton_iterations",
        "bicgstab_iterations",
        "bicgstab_residual",
        "clamped",
        "shifting_step_seconds",
        "rejected_steps",
        "linf_theta",
    ] {
        assert!(header.split(',').any(|c| c == k), "series.csv lacks {k}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// The perturbed-lattice case (METHOD.md §3 calibration, 2D 40² at ±0.1Δ: 0.179 → 0.0040 in
/// 6 iterations): below 0.004 within 10 iterations.
#[test]
fn perturbed_lattice_case_recovers() {
    let out = scratch("lattice");
    let m = run_ok(
        &[
            "run",
            "cases/lattice2d.toml",
            "--set",
            "shifting.max_newton=12",
            "--no-frames",
        ],
        &out,
    )["metrics"]
        .clone();
    let start = m["linf_gradc_initial"].as_f64().unwrap();
    assert!(start > 0.1 && start < 0.3, "{start}");
    let k = m["iterations_to_0.004"].as_f64().unwrap();
    assert!((0.0..=10.0).contains(&k), "iterations to 0.004: {k}");
    let _ = std::fs::remove_dir_all(&out);
}
