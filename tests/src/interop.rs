//! The checks shared by the C and Java interop tests.
//!
//! For each case, Rust builds a message from a seeded JSON sample, encodes
//! it, and hands the bytes to a foreign dumper, which decodes them with
//! lcm-gen's code, prints them as JSON and re-encodes them. Then:
//! - the foreign fingerprint equals Rust's `FINGERPRINT`;
//! - the foreign JSON equals Rust's `to_json`, field for field, exactly;
//! - Rust's `Message::decode` of the foreign encoding equals the original
//!   message (`PartialEq`);
//! - the foreign encoding is byte-identical to Rust's.

use crate::compare::compare;
use crate::sample::{rng_for, sample_with, SampleConfig};
use crate::schemas::{schema, type_info};
use crate::typed::typed;
use lcm_gen::{Primitive, StructDef};
use serde_json::{Map, Value};
use std::fmt::Write;

/// Random cases per type, besides the one with every variable array empty.
pub const SEEDS: u64 = 6;

/// One message to send through a foreign implementation.
pub struct Case {
    pub type_name: String,
    /// `seed 3`, or `all arrays empty`.
    pub label: String,
    /// The JSON the message was built from.
    pub sample: Value,
    /// Rust's encoding (fingerprint included).
    pub bytes: Vec<u8>,
    /// Rust's `to_json` of the message decoded from `bytes` (the sample if
    /// Rust could not decode them).
    pub json: Value,
    /// What went wrong on the Rust side (decoding its own encoding, or a
    /// round trip that changed the sample); the case still goes to the other
    /// side, to show what it makes of the bytes.
    pub rust_problem: Option<String>,
}

impl Case {
    /// A file-name-safe identifier.
    pub fn id(&self) -> String {
        format!("{}-{}", self.type_name, self.label.replace(' ', "_"))
    }

    fn describe(&self) -> String {
        format!("{} ({})", self.type_name, self.label)
    }
}

/// The cases for `type_name`: every variable array empty, then seeds
/// 1..=[`SEEDS`]. An error is a case Rust could not even encode.
pub fn cases(type_name: &str) -> Vec<Result<Case, String>> {
    let Some(info) = type_info(type_name) else {
        return vec![Err(format!("no TypeInfo registered for {type_name}"))];
    };
    let mut configs = vec![("all arrays empty".to_string(), 0, SampleConfig::all_empty())];
    configs.extend((1..=SEEDS).map(|s| (format!("seed {s}"), s, SampleConfig::default())));
    let mut out = Vec::new();
    for (label, seed, config) in configs {
        let sample = sample_with(schema(), type_name, &mut rng_for(type_name, seed), &config);
        let bytes = match (info.encode_json)(&sample) {
            Ok(b) => b,
            Err(e) => {
                out.push(Err(format!(
                    "{type_name} ({label}): Rust cannot encode the sample: {e}\n{sample:#}"
                )));
                continue;
            }
        };
        let (json, rust_problem) = match (info.decode_json)(&bytes) {
            Ok(json) => {
                let diff = compare(schema(), type_name, &sample, &json);
                let problem = (!diff.is_empty()).then(|| {
                    format!(
                        "Rust's encode/decode changed the sample:\n    {}",
                        diff.join("\n    ")
                    )
                });
                (json, problem)
            }
            Err(e) => (
                sample.clone(),
                Some(format!("Rust cannot decode its own encoding: {e}")),
            ),
        };
        out.push(Ok(Case {
            type_name: type_name.to_string(),
            label,
            sample,
            bytes,
            json,
            rust_problem,
        }));
    }
    out
}

/// What a foreign dumper made of a case.
pub struct Foreign {
    /// 16 hex digits.
    pub fingerprint: String,
    pub message: Value,
    /// The foreign re-encoding.
    pub encoded: Vec<u8>,
}

impl Foreign {
    /// Parse a dumper's `{"fingerprint": ..., "message": ...}` (or `{"error": ...}`) line.
    pub fn parse(line: &str, encoded: Vec<u8>) -> Result<Self, String> {
        let v: Value = serde_json::from_str(line)
            .map_err(|e| format!("dumper printed invalid JSON ({e}):\n{line}"))?;
        if let Some(err) = v.get("error") {
            return Err(format!(
                "dumper failed: {}",
                err.as_str().unwrap_or(&err.to_string())
            ));
        }
        let fingerprint = v
            .get("fingerprint")
            .and_then(Value::as_str)
            .ok_or_else(|| format!("dumper printed no fingerprint:\n{line}"))?
            .to_string();
        let message = v
            .get("message")
            .cloned()
            .ok_or_else(|| format!("dumper printed no message:\n{line}"))?;
        Ok(Self {
            fingerprint,
            message,
            encoded,
        })
    }
}

/// Check one case against what `lang`'s dumper made of it.
pub fn check(lang: &str, case: &Case, foreign: &Foreign) -> Result<(), String> {
    let name = &case.type_name;
    let info = type_info(name).ok_or_else(|| format!("no TypeInfo for {name}"))?;
    let typed = typed(name).ok_or_else(|| format!("no typed registry entry for {name}"))?;
    let mut problems = Vec::new();
    if let Some(p) = &case.rust_problem {
        problems.push(format!("Rust: {p}"));
    }

    let ours = format!("{:016x}", info.fingerprint);
    if foreign.fingerprint != ours || typed.fingerprint != info.fingerprint {
        problems.push(format!(
            "fingerprint: {lang} says 0x{}, Rust's FINGERPRINT is 0x{ours}",
            foreign.fingerprint
        ));
    }

    let reference = if case.rust_problem.is_some() {
        "the sample Rust encoded"
    } else {
        "Rust's to_json"
    };
    let diff = compare(schema(), name, &case.json, &foreign.message);
    if diff.is_empty() {
        if case.rust_problem.is_some() {
            problems.push(format!("{lang} decodes the bytes to exactly {reference}"));
        }
    } else {
        problems.push(format!(
            "{lang}'s decoded message differs from {reference} (expected = Rust):\n    {}",
            diff.join("\n    ")
        ));
    }

    if let Err(e) = (typed.check_decode)(&case.sample, &foreign.encoded) {
        problems.push(format!("{lang}'s re-encoding: {e}"));
    }

    if foreign.encoded != case.bytes {
        problems.push(format!(
            "{lang}'s re-encoding is not byte-identical to Rust's: {}",
            byte_diff(&case.bytes, &foreign.encoded)
        ));
    } else if case.rust_problem.is_some() {
        problems.push(format!("{lang}'s re-encoding is byte-identical to Rust's"));
    }

    if problems.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "{}:\n  {}\n  Rust's encoding ({} bytes): {}",
            case.describe(),
            problems.join("\n  "),
            case.bytes.len(),
            hex(&case.bytes, 0, 512)
        ))
    }
}

/// Panic with every failure, or do nothing if there are none.
pub fn report(lang: &str, checked: usize, failures: &[String]) {
    if !failures.is_empty() {
        panic!(
            "{} of {checked} cases disagree between Rust and {lang}:\n\n{}",
            failures.len(),
            failures.join("\n\n")
        );
    }
}

/// Run every case of every type in `types` through `run` (which returns the
/// foreign result for a case) and check it; panics listing all failures.
pub fn check_all(
    lang: &str,
    types: &[&StructDef],
    mut run: impl FnMut(&[Case]) -> Vec<Result<Foreign, String>>,
) {
    let mut all = Vec::new();
    let mut failures = Vec::new();
    for def in types {
        for case in cases(&def.full_name()) {
            match case {
                Ok(c) => all.push(c),
                Err(e) => failures.push(e),
            }
        }
    }
    let results = run(&all);
    assert_eq!(results.len(), all.len(), "one result per case");
    for (case, result) in all.iter().zip(results) {
        let outcome = result
            .map_err(|e| format!("{}: {e}", case.describe()))
            .and_then(|f| check(lang, case, &f));
        if let Err(e) = outcome {
            failures.push(e);
        }
    }
    report(lang, all.len(), &failures);
}

/// The constants of `types` as the `.lcm` files write them:
/// `{"<type>": {"<NAME>": value}}`, `float` ones rounded to `f32`.
pub fn lcm_constants(types: &[&StructDef]) -> Value {
    let mut out = Map::new();
    for def in types.iter().filter(|d| !d.constants.is_empty()) {
        let mut m = Map::new();
        for c in &def.constants {
            let v = match c.ty {
                Primitive::Float => {
                    Value::from(c.value.parse::<f32>().expect("checked by lcm-gen") as f64)
                }
                Primitive::Double => {
                    Value::from(c.value.parse::<f64>().expect("checked by lcm-gen"))
                }
                _ => Value::from(
                    parse_int(&c.value).unwrap_or_else(|| panic!("bad constant {}", c.value)),
                ),
            };
            m.insert(c.name.clone(), v);
        }
        out.insert(def.full_name(), Value::Object(m));
    }
    Value::Object(out)
}

/// The constants the generated Rust defines, in the shape of [`lcm_constants`].
pub fn rust_constants(types: &[&StructDef]) -> Value {
    let mut out = Map::new();
    for (ty, name, v) in crate::typed::rust_constants() {
        if types.iter().any(|d| d.full_name() == ty) {
            let entry = out.entry(ty).or_insert_with(|| Value::Object(Map::new()));
            entry
                .as_object_mut()
                .expect("an object")
                .insert(name.to_string(), v);
        }
    }
    Value::Object(out)
}

/// Compare constants printed by `lang` with the `.lcm` values (exactly: bits for floats).
pub fn check_constants(lang: &str, types: &[&StructDef], foreign: &Value) -> Result<(), String> {
    let expected = lcm_constants(types);
    let mut problems = Vec::new();
    let (Some(exp), Some(got)) = (expected.as_object(), foreign.as_object()) else {
        return Err(format!("{lang} printed {foreign}, not an object"));
    };
    let exp_types: Vec<&String> = exp.keys().collect();
    let got_types: Vec<&String> = got.keys().collect();
    if exp_types != got_types {
        problems.push(format!(
            "types with constants: {lang} has {got_types:?}, the .lcm files {exp_types:?}"
        ));
    }
    for (ty, consts) in exp {
        for (name, want) in consts.as_object().expect("an object") {
            let have = got.get(ty).and_then(|c| c.get(name));
            let same = match (have, want) {
                (Some(h), w) if w.is_f64() => {
                    h.as_f64().map(f64::to_bits) == w.as_f64().map(f64::to_bits)
                }
                (Some(h), w) => h.as_i64().is_some() && h.as_i64() == w.as_i64(),
                (None, _) => false,
            };
            if !same {
                problems.push(format!(
                    "{ty}.{name}: {lang} says {have:?}, the .lcm file {want}"
                ));
            }
        }
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems.join("\n"))
    }
}

fn parse_int(text: &str) -> Option<i64> {
    let (neg, body) = match text.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, text.strip_prefix('+').unwrap_or(text)),
    };
    let v = match body.strip_prefix("0x").or_else(|| body.strip_prefix("0X")) {
        Some(hex) => i128::from_str_radix(hex, 16).ok()?,
        None => body.parse::<i128>().ok()?,
    };
    i64::try_from(if neg { -v } else { v }).ok()
}

/// Where two encodings first differ, with the bytes around it.
pub fn byte_diff(ours: &[u8], theirs: &[u8]) -> String {
    let first = ours
        .iter()
        .zip(theirs)
        .position(|(a, b)| a != b)
        .unwrap_or(ours.len().min(theirs.len()));
    let from = first.saturating_sub(16);
    format!(
        "Rust wrote {} bytes, the other side {}; first difference at offset {first}\n    Rust   [{from}..]: {}\n    other  [{from}..]: {}",
        ours.len(),
        theirs.len(),
        hex(ours, from, 48),
        hex(theirs, from, 48)
    )
}

/// Up to `n` bytes of `b` from `from`, as hex.
pub fn hex(b: &[u8], from: usize, n: usize) -> String {
    let end = b.len().min(from + n);
    let mut s = String::new();
    for (i, x) in b.get(from..end).unwrap_or(&[]).iter().enumerate() {
        if i > 0 && i % 4 == 0 {
            s.push(' ');
        }
        let _ = write!(s, "{x:02x}");
    }
    if end < b.len() {
        s.push_str(" ...");
    }
    s
}
