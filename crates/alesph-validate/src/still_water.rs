//! `alesph validate still-water`: a closed tank of water at rest under gravity
//! (`cases/tank_hydrostatic.toml`), from the hydrostatic state and from `p = 0`, with and
//! without shifting, at two resolutions; and the same tank with the pre-fix formulation (plain
//! gravity, the ACS wall terms of Eq. 20 with the paper's volume flux) for comparison.
//!
//! Energy scale: started from `p = 0` and `ρ = ρ0`, a closed full tank ends in the hydrostatic
//! state of the same mass; the elastic energy between the two, `E_ac = ρ0 g² H³ W/(24 c0²)`
//! per unit depth (linear acoustics, `p_eq = ρ0 g (H/2 − y)`), is all the transient can ever
//! hold, so `KE ≤ E_ac` at all times and a scheme that damps acoustic waves takes KE below it.

use crate::plot::{Curve, Plot};
use crate::study::{cpu_name, m, read_columns, set_flags, threads_label};
use crate::study::{Dest, Error, Options};
use alesph::config::Case;
use alesph::metrics::Metric;
use alesph::run::{run, RunOptions, Summary};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const CASE: &str = "cases/tank_hydrostatic.toml";

/// The runs of one resolution: label, the `--set` keys that make it.
const VARIANTS: [(&str, &[&str]); 6] = [
    ("hydrostatic start, L-NIIPS + ACS", &[]),
    ("hydrostatic start, no shifting", &["shifting.method=none"]),
    ("from p = 0, L-NIIPS + ACS", &["initial.hydrostatic=false"]),
    (
        "from p = 0, no shifting",
        &["initial.hydrostatic=false", "shifting.method=none"],
    ),
    (
        "from p = 0, L-NIIPS + ACS, PVRS",
        &["initial.hydrostatic=false", "scheme.riemann=pvrs"],
    ),
    (
        "from p = 0, before the fix (plain gravity, Eq. 20 wall terms, paper ACS volume)",
        &[
            "initial.hydrostatic=false",
            "scheme.gravity=plain",
            "acs.walls=paper",
            "shifting.acs_volume=paper",
        ],
    ),
];

fn go(dest: &Dest, label: &str, sets: &[String]) -> Result<(Summary, PathBuf, Case), Error> {
    let case = Case::load(Path::new(CASE), sets).map_err(|e| Error::Failed(e.to_string()))?;
    let out = dest.runs.join("validate-still-water").join(label);
    eprintln!("validate still-water: {label} [{}]", sets.join(" "));
    let mut opts = RunOptions::new(out.clone());
    opts.frames = false;
    let s =
        run(&case, CASE, &opts, &mut |_| {}).map_err(|e| Error::Failed(format!("{CASE}: {e}")))?;
    Ok((s, out, case))
}

/// The still-water study (issue: still water stays still).
pub fn validate_still_water(a: &Options, dest: &Dest) -> Result<(), Error> {
    let resolutions: &[f64] = if a.quick { &[0.1, 0.05] } else { &[0.04, 0.02] };
    let mut base: Vec<String> = if a.quick {
        vec!["t_end=0.5".into()]
    } else {
        Vec::new()
    };
    base.extend(a.sets.iter().cloned());
    let mut o = String::new();
    let _ = writeln!(o, "## Still water: a closed tank at rest under gravity\n");
    let _ = writeln!(
        o,
        "Written by `alesph validate still-water{}{}` on {} ({}). `{CASE}`: a 1 m × 1 m tank \
         full of water, g = 9.81 m/s², c0 = 10√(gH); each row is `alesph run {CASE} --set dx=Δ` \
         with the keys shown. Speeds against √(gH), the kinetic energy against \
         E_ac = ρ0g²H³/(24c0²) (the elastic energy of the p = 0 start, the most an acoustic \
         transient can hold); bottom pressure: (p_b − p_t)/(ρ̄gH) − 1 from a quadratic fit of the \
         pressures in depth; ∂p/∂y: a linear fit over particles farther than 2h from the walls, \
         against −ρ̄g; mass error Eq. (26) and volume error Eq. (25), signed, at the end.\n",
        if a.quick { " --quick" } else { "" },
        if a.sets.is_empty() {
            String::new()
        } else {
            format!(" {}", set_flags(&a.sets))
        },
        cpu_name(),
        threads_label(rayon::current_num_threads()),
    );
    let _ = writeln!(
        o,
        "| Δ (H/Δ) | run | keys | t_end | KE/E_ac end | max KE/E_ac, 2nd half | max speed/√(gH) end | bottom pressure error % | ∂p/∂y error % | mass error % | volume error % | wall s |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut csv = String::from(
        "dx,run,ke_over_eac,ke_max_second_half,max_speed_over_sqrt_gh,bottom_pressure_error_pct,interior_dpdy_error_pct,mass_error_pct,volume_error_pct,wall_seconds\n",
    );
    let mut curves = Vec::new();
    for (r, &dx) in resolutions.iter().enumerate() {
        for (v, (label, keys)) in VARIANTS.iter().enumerate() {
            let mut sets = base.clone();
            sets.push(format!("dx={dx}"));
            sets.extend(keys.iter().map(|k| k.to_string()));
            let (s, dir, case) = go(dest, &format!("dx{dx}-{v}"), &sets)?;
            let g = case
                .gravity
                .as_ref()
                .map(|g| g.iter().map(|x| x * x).sum::<f64>().sqrt())
                .unwrap_or(0.0);
            let (h, w) = (
                case.domain.hi[1] - case.domain.lo[1],
                case.domain.hi[0] - case.domain.lo[0],
            );
            let e_ac = case.fluid.rho0 * g * g * h.powi(3) * w / (24.0 * case.c0().powi(2));
            let u = (g * h).sqrt();
            let (t, ke) = read_columns(&dir.join("series.csv"), "t", "kinetic_energy")?;
            let t_half = 0.5 * case.t_end;
            let ke_late = t
                .iter()
                .zip(&ke)
                .filter(|(t, _)| **t >= t_half)
                .map(|(_, k)| *k)
                .fold(0.0f64, f64::max);
            let ke_end = ke.last().copied().unwrap_or(f64::NAN);
            let cells = [
                ke_end / e_ac,
                ke_late / e_ac,
                m(&s, Metric::MaxSpeed)? / u,
                m(&s, Metric::BottomPressureErrorPct)?,
                m(&s, Metric::InteriorDpdyErrorPct)?,
                m(&s, Metric::MassErrorPct)?,
                m(&s, Metric::VolumeErrorPct)?,
            ];
            let _ = writeln!(
                o,
                "| {dx} ({:.0}) | {label} | {} | {} | {} | {:.3} |",
                h / dx,
                if keys.is_empty() {
                    "(defaults)".to_string()
                } else {
                    keys.iter()
                        .map(|k| format!("`{k}`"))
                        .collect::<Vec<_>>()
                        .join(" ")
                },
                case.t_end,
                cells
                    .iter()
                    .map(|c| format!("{c:.3e}"))
                    .collect::<Vec<_>>()
                    .join(" | "),
                s.wall_seconds
            );
            let _ = writeln!(
                csv,
                "{dx},{v},{}",
                cells
                    .iter()
                    .chain(std::iter::once(&s.wall_seconds))
                    .map(|c| format!("{c:e}"))
                    .collect::<Vec<_>>()
                    .join(",")
            );
            if r + 1 == resolutions.len() {
                curves.push(Curve {
                    label: label.to_string(),
                    x: t.iter().map(|t| t * (g / h).sqrt()).collect(),
                    y: ke.iter().map(|k| (k / e_ac).max(1e-16)).collect(),
                    markers: false,
                });
            }
        }
    }
    dest.plot(
        "still_water_ke.png",
        &Plot {
            title: format!(
                "Still water, Δ = {} m: kinetic energy / E_ac",
                resolutions[resolutions.len() - 1]
            ),
            xlabel: "t √(g/H)".into(),
            ylabel: "KE / E_ac".into(),
            log_y: true,
            curves,
        },
    )?;
    let _ = writeln!(
        o,
        "\n![kinetic energy over time](results/still_water_ke.png)\n\nTable: `results/still_water.csv`.\n"
    );
    dest.publish("still-water", &o, &[("still_water.csv", &csv)])
}
