//! Particle snapshots (case key `snapshots`) and the particle CSV they share with
//! `final_particles.csv`: written at the requested times (the steps land on them), with the
//! `h|∇C|` of the paper's disorder maps (Fig. 16, 24) and the free-surface flag; bad lists are
//! refused naming the key. Restarts keep them bit for bit (`tests/restart.rs`, the jet).

mod support;

use alesph::config::Case;
use alesph::run::{run, snapshot_path, RunOptions};
use support::{load_case, repo, scratch};

/// The columns of a particle CSV: header and rows.
fn read_csv(path: &std::path::Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let head = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    (head, rows)
}

/// The 2D jet for a few hundred steps: the nozzle's column (free surface, walls, an inlet).
#[test]
fn snapshots_land_on_their_times_and_carry_the_disorder_indicator() {
    let case_file = "cases/jet2d.toml";
    let case = load_case(
        case_file,
        &[
            "t_end=0.0006",
            "series_every=1",
            "snapshots=[0.0, 0.00031, 0.0006]",
        ],
    );
    let out = scratch("snapshots");
    let mut o = RunOptions::new(out.to_path_buf());
    o.frames = false;
    o.final_state = true;
    let full = repo().join(case_file).display().to_string();
    let s = run(&case, &full, &o, &mut |_| {}).unwrap();

    // A step ends on the middle snapshot's time.
    let (head, series) = read_csv(&out.join("series.csv"));
    let t = head.iter().position(|h| h == "t").unwrap();
    let closest = series
        .iter()
        .map(|r| (r[t] - 0.00031).abs())
        .fold(f64::INFINITY, f64::min);
    assert!(
        closest < 1e-15,
        "no step ends at t = 0.00031 ({closest:e} away)"
    );

    let files: Vec<_> = (0..3).map(|k| snapshot_path(&out, k)).collect();
    let (head, first) = read_csv(&files[0]);
    assert_eq!(
        head,
        [
            "x",
            "y",
            "pressure",
            "speed",
            "density",
            "h_grad_c",
            "free_surface",
            "velocity_x",
            "velocity_y",
            "volume"
        ]
    );
    let (_, middle) = read_csv(&files[1]);
    assert!(
        middle.len() > first.len(),
        "the inlet emits: {} then {} particles",
        first.len(),
        middle.len()
    );
    // The last snapshot is the end state, the same bytes as final_particles.csv.
    assert_eq!(
        std::fs::read(&files[2]).unwrap(),
        std::fs::read(out.join("final_particles.csv")).unwrap()
    );
    // Its largest h|∇C| is the run's final L∞(∇C) (Eq. 9 with the wall terms, evaluated by
    // the shifting's own routine), to the 7 printed digits.
    let (_, last) = read_csv(&files[2]);
    let most = last.iter().map(|r| r[5]).fold(0.0, f64::max);
    let linf = s.metrics["linf_gradc"];
    assert!(
        (most - linf).abs() <= 1e-6 * linf,
        "largest h|∇C| {most} against L∞ {linf}"
    );
    // A column of water in air: a surface around it and an interior inside it.
    let flags: Vec<u8> = last.iter().map(|r| r[6] as u8).collect();
    for f in [0, 2] {
        assert!(flags.contains(&f), "no particle flagged {f}");
    }
}

#[test]
fn snapshot_lists_outside_the_run_or_out_of_order_are_refused() {
    let path = repo().join("cases/jet2d.toml");
    for (list, needle) in [
        ("[0.002, 0.001]", "entry 1 is 0.001"),
        ("[0.001, 0.001]", "entry 1 is 0.001"),
        ("[-0.001]", "entry 0 is -0.001"),
        ("[0.5]", "entry 0 is 0.5"),
    ] {
        let e = Case::load(&path, &[format!("snapshots={list}")]).unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("snapshots") && text.contains(needle) && text.contains("t_end"),
            "{list}: {text}"
        );
    }
}
