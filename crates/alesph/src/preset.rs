//! Scheme presets (case key `scheme.preset`).
//!
//! `"alesph"` (the default) is the library's defaults, the best variant valid in every case
//! measured (docs/validation.md, "Defaults"); a case file adds what is valid only for it (the
//! periodic TGV's volume closure, correction and unlimited MUSCL, for one). `"paper"` is the
//! paper's scheme as printed (PVRS, minmod MUSCL, plain `∇W_ij`, Eq. 16's ACS volume flux,
//! Eq. 20's ACS wall terms, Eq. 14's matrix, gravity as a body force, walls held by their
//! pressure alone (no `scheme.wall_guard`), the unbounded extrapolation to walls
//! (`scheme.wall_extrapolation`), no density floor at a free surface
//! (`shifting.surface_density`), L-NIIPS with threshold
//! 0.004 and limit 2 % Δ). Each preset is a list of keys and values ([`ALESPH`], [`PAPER`]):
//!
//! - given with `--set`, a preset replaces the case file's values of its keys, so that
//!   `alesph run cases/tgv2d.toml --set scheme.preset=paper` is the paper's method and
//!   `--set scheme.preset=alesph` the library's, whatever the file says;
//! - a key given with `--set` wins over the preset;
//! - a case file that names a preset and also writes one of its keys is refused, since one of
//!   the two would be ignored.

use serde::{Deserialize, Serialize};

/// Which set of defaults the scheme keys take (case key `scheme.preset`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// The library's defaults: the best measured (default).
    #[default]
    Alesph,
    /// The paper's scheme as printed.
    Paper,
}

/// The library's defaults of the preset keys, as TOML (a test checks them against the case
/// reader's own defaults).
pub const ALESPH: [(&str, &str); 18] = [
    ("kernel", "\"wendland_c6\""),
    ("scheme.riemann", "\"low_dissipation\""),
    ("scheme.beta_min", "0.0"),
    ("scheme.limiter", "\"minmod\""),
    ("scheme.volume", "\"paper\""),
    ("scheme.wall_pressure", "\"pvrs\""),
    ("scheme.wall_extrapolation", "\"bounded\""),
    ("scheme.correction", "\"none\""),
    ("scheme.volume_closure", "false"),
    ("scheme.gravity", "\"well_balanced\""),
    ("scheme.wall_guard", "\"fixed_walls\""),
    ("shifting.method", "\"lniips\""),
    ("shifting.threshold", "0.004"),
    ("shifting.max_shift", "0.02"),
    ("shifting.matrix", "\"paper\""),
    ("shifting.acs_volume", "\"paper\""),
    ("shifting.surface_density", "\"floor\""),
    ("acs.walls", "\"impermeable\""),
];

/// The paper's values of the same keys (paper §2 Eq. 1–3, §3 Eq. 14, §6 Eq. 16 and 20,
/// Table 1 Case 1).
pub const PAPER: [(&str, &str); 18] = [
    ("kernel", "\"wendland_c6\""),
    ("scheme.riemann", "\"pvrs\""),
    ("scheme.beta_min", "0.0"),
    ("scheme.limiter", "\"minmod\""),
    ("scheme.volume", "\"paper\""),
    ("scheme.wall_pressure", "\"pvrs\""),
    ("scheme.wall_extrapolation", "\"unbounded\""),
    ("scheme.correction", "\"none\""),
    ("scheme.volume_closure", "false"),
    ("scheme.gravity", "\"plain\""),
    ("scheme.wall_guard", "\"none\""),
    ("shifting.method", "\"lniips\""),
    ("shifting.threshold", "0.004"),
    ("shifting.max_shift", "0.02"),
    ("shifting.matrix", "\"paper\""),
    ("shifting.acs_volume", "\"paper\""),
    ("shifting.surface_density", "\"free\""),
    ("acs.walls", "\"paper\""),
];

impl Preset {
    /// The preset's keys and values.
    pub fn keys(self) -> &'static [(&'static str, &'static str)] {
        match self {
            Preset::Alesph => &ALESPH,
            Preset::Paper => &PAPER,
        }
    }

    fn named(name: &str) -> Option<Self> {
        match name {
            "alesph" => Some(Preset::Alesph),
            "paper" => Some(Preset::Paper),
            _ => None,
        }
    }
}

/// The value at dotted `key` in `table`.
fn get<'a>(table: &'a toml::Table, key: &str) -> Option<&'a toml::Value> {
    let mut parts = key.split('.').peekable();
    let mut t = table;
    while let Some(p) = parts.next() {
        let v = t.get(p)?;
        if parts.peek().is_none() {
            return Some(v);
        }
        t = v.as_table()?;
    }
    None
}

/// Sets dotted `key` in `table`, creating the tables on the way.
fn set(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut t = table;
    for p in &parts[..parts.len() - 1] {
        t = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| format!("`{p}` is not a table in the case file"))?;
    }
    t.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

/// Whether the override keys `overridden` name `key` or a table above it.
fn named(overridden: &[&str], key: &str) -> bool {
    overridden
        .iter()
        .any(|o| *o == key || key.strip_prefix(o).is_some_and(|r| r.starts_with('.')))
}

/// Why a preset cannot be applied.
#[derive(Debug, Clone, PartialEq)]
pub enum Clash {
    /// The case file names the paper preset and writes `key` too.
    Key(String),
    /// A key of the preset cannot be set (a non-table value is in the way).
    Path(String),
}

/// Applies the preset that `table` (the case file with the overrides applied) names, if it
/// names one: each of its keys that no override in `overridden` names gets the preset's value.
/// `file` is the case file as written. Returns whether `table` changed. A value that is not a
/// preset's name is left for the case reader to refuse.
pub(crate) fn apply(
    table: &mut toml::Table,
    file: &toml::Table,
    overridden: &[&str],
) -> Result<bool, Clash> {
    let Some(preset) = get(table, "scheme.preset")
        .and_then(toml::Value::as_str)
        .and_then(Preset::named)
    else {
        return Ok(false);
    };
    let from_file = !named(overridden, "scheme.preset");
    for (key, value) in preset.keys() {
        if named(overridden, key) {
            continue;
        }
        if from_file && get(file, key).is_some() {
            return Err(Clash::Key(key.to_string()));
        }
        let v: toml::Value = format!("v = {value}")
            .parse::<toml::Table>()
            .ok()
            .and_then(|mut t| t.remove("v"))
            .expect("the preset values are valid TOML");
        set(table, key, v).map_err(Clash::Path)?;
    }
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(s: &str) -> toml::Table {
        s.parse().unwrap()
    }

    /// The case file `file` and its table with the override `key = value` applied.
    fn overridden(file: &str, key: &str, value: &str) -> (toml::Table, toml::Table) {
        let file = table(file);
        let mut t = file.clone();
        set(&mut t, key, toml::Value::String(value.into())).unwrap();
        (file, t)
    }

    #[test]
    fn the_paper_preset_sets_its_keys_and_an_override_wins() {
        let (file, mut t) = overridden(
            "[scheme]
preset = \"paper\"
",
            "shifting.method",
            "none",
        );
        assert!(apply(&mut t, &file, &["shifting.method"]).unwrap());
        assert_eq!(get(&t, "scheme.riemann").unwrap().as_str(), Some("pvrs"));
        assert_eq!(get(&t, "acs.walls").unwrap().as_str(), Some("paper"));
        assert_eq!(get(&t, "shifting.method").unwrap().as_str(), Some("none"));
        assert_eq!(
            get(&t, "shifting.threshold").unwrap().as_float(),
            Some(0.004)
        );
    }

    #[test]
    fn no_preset_named_changes_nothing() {
        let file = table("[scheme]\nlimiter = \"none\"\n");
        let mut t = file.clone();
        assert!(!apply(&mut t, &file, &[]).unwrap());
        assert_eq!(t, file);
    }

    #[test]
    fn the_alesph_preset_from_the_command_line_restores_the_library_scheme() {
        let (file, mut t) = overridden(
            "[scheme]
limiter = \"none\"
[shifting]
method = \"none\"
",
            "scheme.preset",
            "alesph",
        );
        assert!(apply(&mut t, &file, &["scheme.preset"]).unwrap());
        assert_eq!(get(&t, "scheme.limiter").unwrap().as_str(), Some("minmod"));
        assert_eq!(get(&t, "shifting.method").unwrap().as_str(), Some("lniips"));
    }

    #[test]
    fn both_presets_name_the_same_keys() {
        let a: Vec<&str> = ALESPH.iter().map(|k| k.0).collect();
        let p: Vec<&str> = PAPER.iter().map(|k| k.0).collect();
        assert_eq!(a, p);
    }

    #[test]
    fn a_case_file_with_the_paper_preset_and_one_of_its_keys_is_refused() {
        let file = table("[scheme]\npreset = \"paper\"\nlimiter = \"none\"\n");
        let mut t = file.clone();
        assert_eq!(
            apply(&mut t, &file, &[]),
            Err(Clash::Key("scheme.limiter".into()))
        );
    }

    #[test]
    fn the_preset_from_the_command_line_replaces_the_case_files_keys() {
        let (file, mut t) = overridden("[scheme]\nlimiter = \"none\"\n", "scheme.preset", "paper");
        assert!(apply(&mut t, &file, &["scheme.preset"]).unwrap());
        assert_eq!(get(&t, "scheme.limiter").unwrap().as_str(), Some("minmod"));
    }

    #[test]
    fn a_whole_table_override_names_its_keys() {
        assert!(named(&["scheme"], "scheme.limiter"));
        assert!(!named(&["scheme.lim"], "scheme.limiter"));
        assert!(named(&["scheme.limiter"], "scheme.limiter"));
    }
}
