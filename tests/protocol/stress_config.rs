//! Stress run of the config parser (`armcap::config::parse`), standing in for fuzzing: the
//! repository's `config.toml` mutated line by line (deleted, duplicated, swapped, values
//! replaced by hostile tokens, bytes flipped) and arbitrary text.
//!
//! Properties: never a panic; every error is `Invalid` with a non-empty key path and a line
//! within the file (or 0 only when the text has no such key at all); a success is a config
//! that validates. Budget: `ARMCAP_STRESS_CASES` cases per property (default 64).

use std::path::Path;

use armcap::config::{ConfigError, parse, validate};
use proptest::prelude::*;

/// Cases per property when `ARMCAP_STRESS_CASES` is unset.
const DEFAULT_CASES: u32 = 64;
/// Values a hostile or confused user might write.
const TOKENS: [&str; 16] = [
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e309",
    "\"\"",
    "\"x\"",
    "[]",
    "{}",
    "true",
    "99999999999",
    "[1, 2]",
    "\"+q\"",
    "2000.5",
    "-0.0",
];

fn cases() -> u32 {
    std::env::var("ARMCAP_STRESS_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(DEFAULT_CASES)
}

fn base() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/config.toml"))
        .expect("config.toml")
}

/// One line-level mutation chosen by `(kind, a, b)`.
fn mutate(lines: &mut Vec<String>, kind: u8, a: usize, b: usize) {
    if lines.is_empty() {
        return;
    }
    let i = a % lines.len();
    let j = b % lines.len();
    match kind % 5 {
        0 => drop(lines.remove(i)),
        1 => {
            let l = lines[i].clone();
            lines.insert(j, l);
        }
        2 => lines.swap(i, j),
        3 => {
            if let Some((k, _)) = lines[i].split_once('=') {
                lines[i] = format!("{k}= {}", TOKENS[b % TOKENS.len()]);
            }
        }
        _ => {
            let mut bytes = lines[i].clone().into_bytes();
            if !bytes.is_empty() {
                let k = b % bytes.len();
                bytes[k] ^= 1 << (a % 7);
            }
            lines[i] = String::from_utf8_lossy(&bytes).into_owned();
        }
    }
}

fn check(raw: &str) {
    match parse(Path::new("stress.toml"), raw) {
        Ok(cfg) => assert_eq!(validate(&cfg), Ok(()), "parse accepted an invalid config"),
        Err(ConfigError::Invalid {
            line, key, message, ..
        }) => {
            let lines = raw.lines().count().max(1);
            assert!(!key.is_empty(), "empty key path: {message}");
            assert!(!message.is_empty(), "empty message for {key}");
            assert!(
                line <= lines + 1,
                "line {line} beyond the file ({lines} lines)"
            );
        }
        Err(e) => panic!("parse of text returned a read error: {e}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: cases(),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn mutated_default_config(
        ops in prop::collection::vec((any::<u8>(), any::<usize>(), any::<usize>()), 1..12),
    ) {
        let mut lines: Vec<String> = base().lines().map(String::from).collect();
        for (k, a, b) in ops {
            mutate(&mut lines, k, a, b);
        }
        check(&lines.join("\n"));
    }

    #[test]
    fn arbitrary_text(raw in "\\PC{0,400}") {
        check(&raw);
    }

    #[test]
    fn tables_and_keys_soup(
        parts in prop::collection::vec(
            prop::sample::select(vec![
                "[source]\n", "[ui]\n", "[ui.thresholds]\n", "[[sensor]]\n", "[simulator]\n",
                "[simulator.faults]\n", "[body]\n", "[calibration]\n", "id = 0\n", "id = 9\n",
                "segment = \"torso\"\n", "fps = 0\n", "baud = 1200\n", "segments_m = [1, 2]\n",
                "garbage = 2.0\n", "kind = \"tcp\"\n", "age_bad_ms = nan\n", "x = 1\n",
            ]),
            0..20,
        )
    ) {
        check(&parts.concat());
    }
}

/// The unmutated file parses: the mutations start from a valid config.
#[test]
fn base_config_is_valid() {
    check(&base());
    assert!(parse(Path::new("config.toml"), &base()).is_ok());
}
