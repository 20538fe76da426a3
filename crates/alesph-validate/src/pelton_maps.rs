//! `alesph validate pelton-maps` (paper §8.2, Fig. 24): the disorder indicator `h|∇C|` of the
//! jet on the static Pelton bucket in a cross-section parallel to the symmetry plane (the
//! paper's x/H = −1.32; here x = +1.32 D, the half domain keeps x > 0), without shifting and
//! with L-NIIPS + ACS, just after the impact, after the jet has left the bucket and at the
//! settled state. The runs write their snapshots (case key `snapshots`); a run that stops on
//! the guard (the unshifted jet does, after the impact) keeps those it reached. The table
//! gives the quantiles of `h|∇C|` over the interior particles.

use crate::jet::{go, header};
use crate::map::{quantile, Map, NumericTable};
use crate::study::{set_flags, Dest, Error, Options};
use alesph::run::snapshot_path;
use std::fmt::Write as _;

/// The section's plane `x = 1.32 D` (D = 0.03 m) and the maps' box in (y, z).
const SECTION_X: f64 = 1.32 * 0.03;
const LO: (f64, f64) = (-0.09, -0.03);
const HI: (f64, f64) = (0.15, 0.09);
/// The colour scale of h|∇C|: at D/Δ = 10 most particles of the section are within a support
/// of a free surface, where h|∇C| is 0.1–0.6 by the truncation alone; the jet maps' 0–0.04
/// would paint them all red.
const RANGE: (f64, f64) = (0.0, 0.4);

/// The Pelton maps at D/Δ = 10 to 20 ms (quick: D/Δ = 6 to 8 ms).
pub fn validate_pelton_maps(a: &Options, dest: &Dest) -> Result<(), Error> {
    let case_file = "cases/pelton.toml";
    let du = 0.03 / 19.61;
    // The column's front reaches the splitter at about 1.5 ms; the water has left the cups
    // by about 7 ms; the paper's converged state is 20 ms (tU/H = 13.05).
    let (dd, times): (f64, &[(&str, f64)]) = if a.quick {
        (6.0, &[("impact", 0.003), ("exit", 0.007)])
    } else {
        (
            10.0,
            &[("impact", 0.003), ("exit", 0.007), ("settled", 0.02)],
        )
    };
    let dx = 0.03 / dd;
    let t_end = times.last().expect("a time").1;
    let list: Vec<String> = times.iter().map(|t| t.1.to_string()).collect();
    let mut o = String::from("## Static Pelton bucket, paper §8.2: Fig. 24 (h|∇C| maps)\n\n");
    header(
        &mut o,
        "pelton-maps",
        a,
        &format!(
            "The jet of `cases/pelton.toml` at D/Δ = {dd} (the paper's Fig. 24: 60), without shifting and with L-NIIPS + ACS (the case's). \
             Maps: h|∇C| (paper Eq. 9 with the wall terms and the symmetry plane's mirror ghosts) of the particles within 0.75Δ of the plane x = 1.32 D, \
             seen along −x (y to the right, z up; the jet comes down from the nozzle at z = 2D), from 0 (blue) through 0.2 (white) to 0.4 and above (red; \
             the shifting's threshold is 0.004, a truncated support near a free surface gives 0.1–0.6); grey: no particle. Quantiles over the interior particles (flagged neither surface nor second layer; `interior` counts them)."
        ),
    );
    let _ = writeln!(
        o,
        "| run | {} | particles (interior) at the last snapshot | reached |\n|---|{}---|---|",
        times
            .iter()
            .map(|(n, t)| format!("h\\|∇C\\| median / 99 % at {n} (tU/D = {:.1})", t / du))
            .collect::<Vec<_>>()
            .join(" | "),
        "---|".repeat(times.len())
    );
    let mut csv = String::from("run,stage,t,particles,interior,hgradc_median,hgradc_p99\n");
    let mut commands = Vec::new();
    let mut images = String::new();
    let mut shifted = None;
    for method in ["none", "lniips"] {
        let mut sets = vec![
            format!("dx={dx}"),
            format!("t_end={t_end}"),
            format!("snapshots=[{}]", list.join(",")),
            format!("shifting.method=\"{method}\""),
        ];
        sets.extend(a.sets.iter().cloned());
        commands.push(format!("`alesph run {case_file} {}`", set_flags(&sets)));
        let label = format!("d{dd}_{method}");
        let dir = dest.runs.join("validate-pelton-maps").join(&label);
        let reached = match go(dest, "pelton-maps", case_file, &label, sets, a.reuse) {
            Ok(r) => {
                if method == "lniips" {
                    // The balance's run and its jet speed.
                    shifted = Some((r.dir.join("series.csv"), r.case.inlets[0].speed));
                }
                "the end".to_string()
            }
            Err(Error::Failed(e)) => format!("stopped: {}", e.replace('\n', " ")),
            Err(e) => return Err(e),
        };
        let mut cells = Vec::new();
        let (mut last, mut interior) = (0, 0);
        for (k, &(stage, t)) in times.iter().enumerate() {
            let path = snapshot_path(&dir, k);
            if !path.exists() {
                cells.push("—".to_string());
                continue;
            }
            let table = NumericTable::read(&path).map_err(Error::Failed)?;
            let fs = table.column("free_surface").map_err(Error::Failed)?;
            let (_, g) = table
                .field((1, 2), "h_grad_c", |r| r[fs] == 0.0)
                .map_err(Error::Failed)?;
            let (median, p99) = (quantile(&g, 0.5), quantile(&g, 0.99));
            last = table.rows.len();
            interior = g.len();
            cells.push(format!("{median:.4} / {p99:.4}"));
            let _ = writeln!(
                csv,
                "{method},{stage},{t},{last},{interior},{median:.6e},{p99:.6e}"
            );
            let (pos, v) = table
                .field((1, 2), "h_grad_c", |r| (r[0] - SECTION_X).abs() < 0.75 * dx)
                .map_err(Error::Failed)?;
            let file = format!("pelton_map_hgradc_{method}_{stage}.png");
            dest.map(
                &file,
                &Map {
                    lo: LO,
                    hi: HI,
                    dx,
                    pos: &pos,
                    values: &v,
                    range: RANGE,
                    width: 800,
                },
            )?;
            let _ = writeln!(
                images,
                "{method}, {stage} (tU/D = {:.1}): ![h|∇C| {method} {stage}](results/{file})\n",
                t / du
            );
        }
        let reached = reached.replace('|', "\\|");
        let _ = writeln!(
            o,
            "| {method} | {} | {last} ({interior}) | {reached} |",
            cells.join(" | ")
        );
    }
    let _ = writeln!(o, "\nCommands: {}.\n", commands.join(", "));
    let window = if a.quick {
        [0.004, 0.007]
    } else {
        [0.012, 0.02]
    };
    match shifted {
        Some((series, u)) => {
            let b = momentum_balance(&series, window, u)?;
            write_balance(&mut o, &b, window, du, u);
        }
        None => {
            let _ = writeln!(o, "No momentum balance: the shifted run stopped.\n");
        }
    }
    o.push_str(&images);
    let _ = writeln!(o, "Table: `results/pelton_maps.csv`.\n");
    dest.publish("pelton-maps", &o, &[("pelton_maps.csv", &csv)])
}

/// The section's paragraph and table of [`Balance`] `b` over `window` (`du` = D/U, `u` = U).
fn write_balance(o: &mut String, b: &Balance, window: [f64; 2], du: f64, u: f64) {
    let _ = writeln!(
        o,
        "**Momentum balance of the shifted run** over t ∈ [{}, {}] ms (tU/D ∈ [{:.1}, {:.1}]), along the jet (−z), from `series.csv`: \
         the ledger's momentum carried in by the inlet and out by the particles leaving the box, the fluid's momentum, and the wall groups' forces; \
         ṁ U is the inflow's momentum flux (ṁ the mass in per second over the window), U = {u} m/s.\n",
        window[0] * 1e3,
        window[1] * 1e3,
        window[0] / du,
        window[1] / du
    );
    let _ = writeln!(
        o,
        "| bucket force / ṁU (the run's wall forces) | the balance: (in − out − change held) / ṁU, less the inlet face's push | of which: out / ṁU | change held / ṁU | inlet face / ṁU | mean velocity along the jet of the water leaving / U | mass leaving / mass in |\n|---|---|---|---|---|---|---|\n| {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |\n",
        b.bucket, b.estimate, b.out, b.held, b.face, b.exit_speed, b.mass_ratio
    );
    let _ = writeln!(
        o,
        "A jet turned fully back leaves at −U along the jet and gives 2; water leaving at a mean velocity `w` along the jet gives `1 − w/U` in steady state.\n"
    );
}

/// The momentum account of a run over `window`, along the jet (−z), over `ṁU`.
struct Balance {
    /// Bucket force from the run's wall forces (time mean).
    bucket: f64,
    /// The same from the account: in − out − change held, less the inlet face's push.
    estimate: f64,
    /// Momentum carried out.
    out: f64,
    /// Change of the fluid's momentum.
    held: f64,
    /// Impulse of the fluid on the inlet's piston face.
    face: f64,
    /// Mean velocity along the jet of the water leaving, over U.
    exit_speed: f64,
    /// Mass leaving over mass entering in the window.
    mass_ratio: f64,
}

/// [`Balance`] from a Pelton run's `series.csv` (rows every `series_every` steps: forces are
/// sampled there, a mean over the rows; the ledger and the held momentum are cumulative).
fn momentum_balance(series: &std::path::Path, window: [f64; 2], u: f64) -> Result<Balance, Error> {
    let t = NumericTable::read(series).map_err(Error::Failed)?;
    let fail = |e: String| Error::Failed(format!("{}: {e}", series.display()));
    let c = |n: &str| t.column(n).map_err(fail);
    let (ct, p, pin, pout) = (
        c("t")?,
        c("momentum_z")?,
        c("momentum_in_z")?,
        c("momentum_out_z")?,
    );
    let (min, mout, fb, ff) = (
        c("mass_in")?,
        c("mass_out")?,
        c("force_z_bucket")?,
        c("force_z_nozzle")?,
    );
    let rows: Vec<&Vec<f64>> = t
        .rows
        .iter()
        .filter(|r| r[ct] >= window[0] && r[ct] <= window[1])
        .collect();
    let (Some(first), Some(last)) = (rows.first(), rows.last()) else {
        return Err(fail(format!("no rows in t ∈ {window:?}")));
    };
    let span = last[ct] - first[ct];
    let d = |k: usize| last[k] - first[k];
    let mean = |k: usize| rows.iter().map(|r| r[k]).sum::<f64>() / rows.len() as f64;
    let mdot = d(min) / span;
    let scale = mdot * u;
    // Along the jet (−z): every z quantity changes sign.
    let (inflow, out, held) = (-d(pin) / span, -d(pout) / span, -d(p) / span);
    let face = -mean(ff);
    Ok(Balance {
        bucket: -mean(fb) / scale,
        estimate: (inflow - out - held - face) / scale,
        out: out / scale,
        held: held / scale,
        face: face / scale,
        exit_speed: -d(pout) / d(mout) / u,
        mass_ratio: d(mout) / d(min),
    })
}
