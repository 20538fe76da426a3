//! Robustness of every input: the case-file parser and the checkpoint reader under random
//! byte flips, truncations and key/value mutations. Nothing may panic, and every error must
//! name the file and the problem. A fixed seed and fixed iteration counts keep it a few
//! seconds and reproducible; a failure prints the iteration and the mutated input.

mod support;

use alesph::checkpoint::Checkpoint;
use alesph::config::Case;
use alesph::run::{run, Error, RunOptions, RunState};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use support::{repo, scratch, XorShift64};

const CASES: [&str; 4] = [
    "cases/tgv2d.toml",
    "cases/beltrami3d.toml",
    "cases/lattice2d.toml",
    "cases/lattice3d.toml",
];

/// Parses `text`, which must not panic; an error must start with the file name and say more.
fn parse_checked(text: &str, file: &str, sets: &[String], what: &str) -> Result<Case, String> {
    let r = catch_unwind(AssertUnwindSafe(|| Case::parse(text, file, sets)))
        .unwrap_or_else(|_| panic!("{what}: the parser panicked on\n{text}\nwith {sets:?}"));
    r.map_err(|e| {
        let m = e.to_string();
        assert!(
            m.starts_with(file) && m.len() > file.len() + 10,
            "{what}: the error does not name the file and a problem: {m}"
        );
        m
    })
}

#[test]
fn case_parser_survives_byte_flips_and_truncations() {
    let mut rng = XorShift64(0x5eed_0001);
    let mut errors = 0;
    for file in CASES {
        let good = std::fs::read(repo().join(file)).unwrap();
        for it in 0..1000 {
            let mut b = good.clone();
            if it % 4 == 3 {
                b.truncate(rng.below(b.len()));
            } else {
                for _ in 0..1 + rng.below(3) {
                    let k = rng.below(b.len());
                    b[k] ^= 1 << rng.below(8);
                }
            }
            let text = String::from_utf8_lossy(&b);
            if parse_checked(&text, file, &[], &format!("{file} mutation {it}")).is_err() {
                errors += 1;
            }
        }
    }
    // Most mutations must be caught: a flip in a key or structure, or a value out of range.
    assert!(errors > 2000, "only {errors} of 4000 mutations refused");
}

/// Every key of a resolved case, dotted.
fn keys(t: &toml::Table, prefix: &str, out: &mut Vec<String>) {
    for (k, v) in t {
        let key = format!("{prefix}{k}");
        match v {
            toml::Value::Table(sub) => keys(sub, &format!("{key}."), out),
            _ => out.push(key),
        }
    }
}

const VALUES: [&str; 20] = [
    "-1",
    "0",
    "1",
    "3",
    "0.5",
    "1e308",
    "-1e308",
    "1e-300",
    "nan",
    "inf",
    "-inf",
    "\"abc\"",
    "\"none\"",
    "true",
    "[1.0, 2.0]",
    "[1.0, 2.0, 3.0, 4.0]",
    "[]",
    "{ a = 1 }",
    "18446744073709551615",
    "-0.0",
];

/// Random overrides of real keys (and of misspelt ones): a refused value must be named by
/// its key in the message (serde's type errors and the schema's range errors both quote it).
#[test]
fn case_parser_names_the_key_of_a_bad_value() {
    let mut rng = XorShift64(0x5eed_0002);
    for file in CASES {
        let text = std::fs::read_to_string(repo().join(file)).unwrap();
        let case = Case::parse(&text, file, &[]).unwrap();
        let table: toml::Table = toml::from_str(&toml::to_string(&case).unwrap()).unwrap();
        let mut all = Vec::new();
        keys(&table, "", &mut all);
        for it in 0..1000 {
            let mut key = all[rng.below(all.len())].clone();
            if it % 10 == 9 {
                key.push('x');
            }
            let value = VALUES[rng.below(VALUES.len())];
            let set = vec![format!("{key}={value}")];
            let what = format!("{file} --set {key}={value}");
            if let Err(m) = parse_checked(&text, file, &set, &what) {
                let leaf = key.rsplit('.').next().unwrap();
                assert!(
                    m.contains(leaf),
                    "{what}: the error does not name `{leaf}`: {m}"
                );
            }
        }
    }
}

/// A real checkpoint: the shifted Taylor–Green run at Δ/L = 0.05 stopped after 4 steps.
fn checkpoint_bytes(root: &Path) -> (Case, Vec<u8>) {
    let sets: Vec<String> = ["dx=0.05", "t_end=0.05", "shifting.method=lniips"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let case = Case::load(&repo().join("cases/tgv2d.toml"), &sets).unwrap();
    let flag = Arc::new(AtomicBool::new(false));
    let mut o = RunOptions::new(root.to_path_buf());
    o.frames = false;
    o.stop = Some(flag.clone());
    let e = run(&case, "cases/tgv2d.toml", &o, &mut |p| {
        if p.step == 4 {
            flag.store(true, Ordering::SeqCst)
        }
    })
    .unwrap_err();
    let Error::Interrupted { checkpoint, .. } = e else {
        panic!("{e}")
    };
    (case, std::fs::read(checkpoint).unwrap())
}

/// Byte flips and truncations anywhere are refused by the checksum or the header checks;
/// flips with the checksum recomputed (as a writer bug would produce) reach the section
/// decoders, which must refuse or accept without panicking.
#[test]
fn checkpoint_reader_survives_corruption() {
    let root = scratch("fuzz-checkpoint");
    let (case, good) = checkpoint_bytes(&root);
    let name = "fuzzed-checkpoint";
    assert!(Checkpoint::parse(&good, name).is_ok());
    let mut rng = XorShift64(0x5eed_0003);
    for it in 0..5000 {
        let mut b = good.clone();
        match it % 3 {
            0 => b.truncate(rng.below(b.len())),
            _ => {
                for _ in 0..1 + rng.below(4) {
                    let k = rng.below(b.len());
                    b[k] ^= 1 << rng.below(8);
                }
            }
        }
        if b == good {
            continue;
        }
        let r = catch_unwind(|| Checkpoint::parse(&b, name))
            .unwrap_or_else(|_| panic!("mutation {it}: the reader panicked"));
        let e = match r {
            Ok(_) => panic!("mutation {it}: a corrupt checkpoint was accepted"),
            Err(e) => e.to_string(),
        };
        assert!(e.contains(name) && e.len() > name.len() + 20, "{it}: {e}");
    }
    let mut sim = alesph::run::build::<2>(&case, "cases/tgv2d.toml").unwrap();
    let mut known = alesph::solver::Simulation::<2>::CHECKPOINT_SECTIONS.to_vec();
    known.push(*b"RUN ");
    let mut refused = 0;
    for it in 0..2000 {
        let mut b = good[..good.len() - 4].to_vec();
        for _ in 0..1 + rng.below(3) {
            let k = 36 + rng.below(b.len() - 36);
            b[k] ^= 1 << rng.below(8);
        }
        b.extend_from_slice(&crc32fast::hash(&b).to_le_bytes());
        let r = catch_unwind(AssertUnwindSafe(|| {
            let c = Checkpoint::parse(&b, name)?;
            c.expect(2, case.fingerprint(), &known)?;
            sim.load_checkpoint(&c)?;
            c.load(&mut RunState::default())
        }))
        .unwrap_or_else(|_| panic!("re-checksummed mutation {it}: a decoder panicked"));
        if let Err(e) = r {
            refused += 1;
            let e = e.to_string();
            assert!(e.contains(name) && e.contains("section"), "{it}: {e}");
        }
    }
    // Flips in the length prefixes, tags and counts must be among the refused.
    assert!(refused > 0, "no re-checksummed mutation was refused");
}
