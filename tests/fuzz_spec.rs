//! Randomly mutated sweep files never panic the reader, the validator or
//! the grid expansion: each parses or is an input error naming the file.

mod common;

use proptest::prelude::*;
use qsweep::batch::grid::Grid;
use qsweep::core::design::PreparedPlant;
use qsweep::spec::DesignSpec;

fn shipped() -> Vec<String> {
    ["mass_spring", "double_tank"]
        .iter()
        .map(|n| {
            std::fs::read_to_string(format!("{}/sweeps/{n}.toml", env!("CARGO_MANIFEST_DIR")))
                .unwrap()
        })
        .collect()
}

/// Replacement tokens that are likely to reach deep into the validator.
const TOKENS: &[&str] = &[
    "0",
    "-1",
    "1e308",
    "nan",
    "inf",
    "-0.0",
    "\"x\"",
    "[]",
    "{}",
    "[[1.0]]",
    "true",
    "1.5",
    "999999999",
    "\"d->u\"",
    "\"held\"",
    "=",
    "[",
    "}",
    "\n",
    "step",
    "sets",
    "values",
];

#[derive(Debug, Clone)]
enum Mutation {
    DeleteLine(usize),
    DuplicateLine(usize),
    ReplaceNumber(usize, usize),
    InsertToken(usize, usize),
    Truncate(usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<usize>().prop_map(Mutation::DeleteLine),
        any::<usize>().prop_map(Mutation::DuplicateLine),
        (any::<usize>(), 0..TOKENS.len()).prop_map(|(a, b)| Mutation::ReplaceNumber(a, b)),
        (any::<usize>(), 0..TOKENS.len()).prop_map(|(a, b)| Mutation::InsertToken(a, b)),
        any::<usize>().prop_map(Mutation::Truncate),
    ]
}

fn apply(text: &str, m: &Mutation) -> String {
    let lines: Vec<&str> = text.lines().collect();
    if lines.is_empty() {
        return text.to_string();
    }
    match m {
        Mutation::DeleteLine(i) => {
            let i = i % lines.len();
            lines
                .iter()
                .enumerate()
                .filter(|(k, _)| *k != i)
                .map(|(_, l)| *l)
                .collect::<Vec<_>>()
                .join("\n")
        }
        Mutation::DuplicateLine(i) => {
            let i = i % lines.len();
            let mut v = lines.clone();
            v.insert(i, lines[i]);
            v.join("\n")
        }
        Mutation::ReplaceNumber(i, t) => {
            // replace the i-th number-like run of characters
            let mut spans = Vec::new();
            let b = text.as_bytes();
            let mut k = 0;
            while k < b.len() {
                if b[k].is_ascii_digit() {
                    let s = k;
                    while k < b.len() && (b[k].is_ascii_digit() || b[k] == b'.') {
                        k += 1;
                    }
                    spans.push((s, k));
                } else {
                    k += 1;
                }
            }
            if spans.is_empty() {
                return text.to_string();
            }
            let (s, e) = spans[i % spans.len()];
            format!("{}{}{}", &text[..s], TOKENS[*t], &text[e..])
        }
        Mutation::InsertToken(i, t) => {
            let mut pos = i % (text.len() + 1);
            while !text.is_char_boundary(pos) {
                pos -= 1;
            }
            format!("{}{}{}", &text[..pos], TOKENS[*t], &text[pos..])
        }
        Mutation::Truncate(i) => {
            let mut pos = i % (text.len() + 1);
            while !text.is_char_boundary(pos) {
                pos -= 1;
            }
            text[..pos].to_string()
        }
    }
}

proptest! {
    #![proptest_config(common::seeded(400))]
    #[test]
    fn mutated_sweep_files_parse_or_fail_cleanly(
        which in 0usize..2,
        muts in proptest::collection::vec(mutation(), 1..4),
    ) {
        let mut text = shipped()[which].clone();
        for m in &muts {
            text = apply(&text, m);
        }
        match DesignSpec::from_str(&text, "fuzz.toml") {
            Ok(spec) => {
                if spec.validate(true).is_ok() {
                    match Grid::new(&spec, 10_000_000) {
                        Err(e) => prop_assert!(e.file == "fuzz.toml" && !e.key.is_empty(), "{e}"),
                        Ok(grid) => {
                            // the shared numerics must not panic on what passed validation
                            let _ = PreparedPlant::new(
                                &spec.plant,
                                spec.stabilizer.clone(),
                                grid.samples_needed().min(200),
                            );
                        }
                    }
                }
            }
            Err(e) => {
                prop_assert_eq!(&e.file, "fuzz.toml");
                prop_assert!(!e.to_string().contains('\n'), "multi-line error: {}", e);
            }
        }
    }
}
