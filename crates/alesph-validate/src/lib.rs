//! The validation studies of alesph (`alesph validate`): each reruns the runs behind one part
//! of the paper, rewrites its section of `validation.md` between markers and writes its tables
//! and figures under `results/`. With the PNG line plots and particle maps they draw, and the
//! paper's numbers they compare with (`data/`, one file a study).
//!
//! Modules, without cycles: [`plot`] and [`map`] (leaves); [`study`] (options, error,
//! destinations, shared helpers; over `plot` and `map`); [`paper`] (the data files); the studies
//! [`core_tgv`] (`validate core`), [`tgv`] (Table 1, Fig. 5–7, 9) and [`walls`] (moving square,
//! cube), [`still_water`], [`jet`] (the jets), [`jet_maps`] (their maps), [`pelton`] and [`pelton_maps`], each over `study`, `paper`, `plot` and `map` only; this file holds the registry.
#![warn(missing_docs)]

pub mod beside;
pub mod core_tgv;
pub mod jet;
pub mod jet_maps;
pub mod map;
pub mod paper;
pub mod pelton;
pub mod pelton_maps;
pub mod plot;
pub mod scaling;
pub mod still_water;
pub mod study;
pub mod tgv;
pub mod walls;

use std::fmt::Write as _;
use study::{cpu_name, threads_label, write_section};
pub use study::{Dest, Error, Options};

/// A validation study: its command name, what it measures, and the function that reruns it.
pub struct Study {
    /// The name `alesph validate` takes.
    pub name: &'static str,
    /// One line: what it measures, and where in the paper.
    pub about: &'static str,
    /// Reruns it and writes its outputs.
    pub run: fn(&Options, &Dest) -> Result<(), Error>,
}

/// Every validation `alesph validate --all` runs, in order. A new study (moving square, cube,
/// TGV convergence) joins with one entry here.
pub const STUDIES: &[Study] = &[
    Study {
        name: "core",
        about:
            "ALE-SPH core on the Taylor–Green vortex, no shifting (METHOD §2b, inviscid, Re = 100)",
        run: core_tgv::validate_core,
    },
    Study {
        name: "tgv",
        about: "Taylor–Green vortex with L-NIIPS + ACS: paper Table 1, Fig. 5, Fig. 6",
        run: tgv::validate_tgv,
    },
    Study {
        name: "tgv-convergence",
        about: "Taylor–Green mid-point pressure error against Δ/L, Cases 1 and 4 (paper Fig. 7)",
        run: tgv::validate_tgv_convergence,
    },
    Study {
        name: "tgv-volume",
        about: "Taylor–Green volume error over time, Re = 100, with shifting (paper Fig. 9)",
        run: tgv::validate_tgv_volume,
    },
    Study {
        name: "moving-square",
        about: "Moving square (SPHERIC Test 06), Re = 100: drag, maps, mass and volume errors, CPU ratio (paper §7.2)",
        run: walls::validate_moving_square,
    },
    Study {
        name: "still-water",
        about: "Closed tank at rest under gravity: hydrostatic start and from p = 0, with and without shifting, two resolutions",
        run: still_water::validate_still_water,
    },
    Study {
        name: "jet2d",
        about: "2D jet on a plate: plate Cp against Taylor (RMSE), stagnation Cp over time, plate force, mass account (paper §7.3, Fig. 18–19)",
        run: jet::validate_jet2d,
    },
    Study {
        name: "jet2d-maps",
        about: "2D jet maps: pressure with and without the ACS wall terms, h|∇C| after the impact and at the end, beside no shifting; CPU ratio (paper §7.3, Fig. 15–17)",
        run: jet_maps::validate_jet2d_maps,
    },
    Study {
        name: "jet3d",
        about: "3D round jet on a plate: Cp along y/H = 0, 0.27, 0.53, stagnation Cp, plate force against ρU²πD²/4 (paper §8.1, Fig. 21)",
        run: jet::validate_jet3d,
    },
    Study {
        name: "pelton",
        about: "Static Pelton bucket (STL): force against ρQU, probe-line Cp smoothness with and without shifting, CPU ratio, cost at D/Δ = 60 (paper §8.2, Fig. 25, 27)",
        run: pelton::validate_pelton,
    },
    Study {
        name: "pelton-maps",
        about: "Static Pelton bucket: h|∇C| in a cross-section after the impact, after the jet leaves and settled, with and without shifting (paper §8.2, Fig. 24)",
        run: pelton_maps::validate_pelton_maps,
    },
    Study {
        name: "scaling",
        about: "Cost against size: seconds per RK3 step and per Newton iteration at 10⁴–10⁶ particles in 2D and 3D, per phase, peak memory",
        run: scaling::validate_scaling,
    },
    Study {
        name: "cube",
        about: "Walled cube, L-NIIPS alone: L∞(∇C) over 250 iterations, cost, memory (paper §5)",
        run: walls::validate_cube,
    },
];

/// `alesph validate NAME|--all`: full runs write into `docs/` (or `--out`); `--quick` runs
/// write into `--out` (default `runs/validate-quick`), never over the committed results.
pub fn validate(what: &str, a: &Options) -> Result<(), Error> {
    let dest = Dest::new(a.out.as_deref(), a.quick);
    std::fs::create_dir_all(&dest.docs)
        .map_err(|e| Error::Failed(format!("{}: {e}", dest.docs.display())))?;
    let names = || {
        STUDIES
            .iter()
            .map(|s| s.name)
            .collect::<Vec<_>>()
            .join(", ")
    };
    if what != "--all" {
        let study = STUDIES.iter().find(|s| s.name == what).ok_or_else(|| {
            Error::Usage(format!(
                "unknown validation `{what}`: available: {}, or --all",
                names()
            ))
        })?;
        return (study.run)(a, &dest);
    }
    let mut done = Vec::new();
    let mut failed = Vec::new();
    for study in STUDIES {
        eprintln!("validate --all: {} ({})", study.name, study.about);
        let t0 = std::time::Instant::now();
        let r = (study.run)(a, &dest);
        let secs = t0.elapsed().as_secs_f64();
        if let Err(e) = &r {
            eprintln!("validate {}: {e}", study.name);
            failed.push(study.name);
        }
        done.push((study, secs, r.err().map(|e| e.to_string())));
    }
    let mut md = String::from("## Validation run overview\n\n");
    let _ = writeln!(
        md,
        "Written by `alesph validate --all{}` on {} ({}).\n\n| study | what | result | wall s |\n|---|---|---|---|",
        if a.quick { " --quick" } else { "" },
        cpu_name(),
        threads_label(rayon::current_num_threads())
    );
    for (study, secs, err) in &done {
        let result = match err {
            None => format!("section `{}` below", study.name),
            Some(e) => format!("failed: {}", e.replace('|', "/").replace('\n', " ")),
        };
        let _ = writeln!(
            md,
            "| {} | {} | {result} | {secs:.0} |",
            study.name, study.about
        );
    }
    md.push('\n');
    let path = dest.md();
    write_section(&path, "all", &md)
        .map_err(|e| Error::Failed(format!("{}: {e}", path.display())))?;
    println!("wrote {}", path.display());
    if failed.is_empty() {
        Ok(())
    } else {
        Err(Error::Failed(format!(
            "validations failed: {}",
            failed.join(", ")
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn study_names_are_unique() {
        let mut names: Vec<&str> = STUDIES.iter().map(|s| s.name).collect();
        let n = names.len();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), n);
        assert!(names.contains(&"core") && names.contains(&"tgv"));
    }
}
