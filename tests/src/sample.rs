//! Seeded random messages of any schema type, as JSON in the conventions of
//! `lcm_codec::json` (so `Message::from_json` turns them into messages).
//!
//! Length fields are consistent with their arrays; lengths are small (0 to
//! [`SampleConfig::max_len`], often 0) and every length is 0 below
//! [`SampleConfig::max_depth`] levels of nesting, which bounds recursive types.
//! Integers cover their full range (with a bias towards the extremes), floats
//! are finite (and exactly `f32` for `float` fields, including subnormals and
//! signed zeros), strings are ASCII (possibly empty, with characters JSON has
//! to escape), byte arrays random.

use base64::Engine;
use lcm_gen::{Dim, Member, Primitive, Schema, StructDef, TypeRef};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{Map, Value};
use std::collections::HashMap;

/// How big the generated messages get.
#[derive(Debug, Clone, Copy)]
pub struct SampleConfig {
    /// Largest length of a variable array.
    pub max_len: usize,
    /// Probability that a variable array is empty.
    pub empty_probability: f64,
    /// Structs nested deeper than this get only empty variable arrays.
    pub max_depth: usize,
}

impl Default for SampleConfig {
    fn default() -> Self {
        Self {
            max_len: 4,
            empty_probability: 0.3,
            max_depth: 3,
        }
    }
}

impl SampleConfig {
    /// Every variable array empty (scalars and fixed arrays still random).
    pub fn all_empty() -> Self {
        Self {
            max_len: 0,
            empty_probability: 1.0,
            max_depth: 0,
        }
    }
}

/// The random generator for `type_name`'s case `seed`: each (type, seed)
/// pair gets its own stream, independent of which other cases run.
pub fn rng_for(type_name: &str, seed: u64) -> ChaCha8Rng {
    // FNV-1a of the name, mixed with the seed.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in type_name.bytes() {
        h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
    }
    ChaCha8Rng::seed_from_u64(h ^ seed.wrapping_mul(0x9e37_79b9_7f4a_7c15))
}

/// A random JSON message of `type_name` with the default configuration.
pub fn sample(schema: &Schema, type_name: &str, rng: &mut ChaCha8Rng) -> Value {
    sample_with(schema, type_name, rng, &SampleConfig::default())
}

/// A random JSON message of `type_name`. Panics if the type is not in `schema`.
pub fn sample_with(
    schema: &Schema,
    type_name: &str,
    rng: &mut ChaCha8Rng,
    config: &SampleConfig,
) -> Value {
    let def = schema
        .get(type_name)
        .unwrap_or_else(|| panic!("type {type_name} is not in the schema"));
    Gen {
        schema,
        rng,
        config,
    }
    .structure(def, 0)
}

/// Names of the members that size some array of `def`.
pub fn length_fields(def: &StructDef) -> Vec<&str> {
    let mut out: Vec<&str> = Vec::new();
    for m in &def.members {
        for d in &m.dims {
            if let Dim::Var { length_field } = d {
                if !out.contains(&length_field.as_str()) {
                    out.push(length_field);
                }
            }
        }
    }
    out
}

struct Gen<'a> {
    schema: &'a Schema,
    rng: &'a mut ChaCha8Rng,
    config: &'a SampleConfig,
}

impl Gen<'_> {
    fn structure(&mut self, def: &StructDef, depth: usize) -> Value {
        let mut lengths: HashMap<&str, usize> = HashMap::new();
        for name in length_fields(def) {
            let n = if depth >= self.config.max_depth
                || self.config.max_len == 0
                || self.rng.gen_bool(self.config.empty_probability)
            {
                0
            } else {
                self.rng.gen_range(1..=self.config.max_len)
            };
            lengths.insert(name, n);
        }
        let mut obj = Map::new();
        for m in &def.members {
            let v = match lengths.get(m.name.as_str()) {
                Some(&n) => Value::from(n),
                None => self.member(m, &m.dims, &lengths, depth),
            };
            obj.insert(m.name.clone(), v);
        }
        Value::Object(obj)
    }

    fn member(
        &mut self,
        m: &Member,
        dims: &[Dim],
        lengths: &HashMap<&str, usize>,
        depth: usize,
    ) -> Value {
        let Some((dim, rest)) = dims.split_first() else {
            return self.scalar(&m.ty, depth);
        };
        let n = match dim {
            Dim::Const { size, .. } => *size,
            Dim::Var { length_field } => lengths[length_field.as_str()],
        };
        if rest.is_empty() && m.ty == TypeRef::Primitive(Primitive::Byte) {
            let bytes: Vec<u8> = (0..n).map(|_| self.rng.gen()).collect();
            return Value::String(base64::engine::general_purpose::STANDARD.encode(bytes));
        }
        Value::Array(
            (0..n)
                .map(|_| self.member(m, rest, lengths, depth))
                .collect(),
        )
    }

    fn scalar(&mut self, ty: &TypeRef, depth: usize) -> Value {
        let p = match ty {
            TypeRef::Struct(name) => {
                let def = self
                    .schema
                    .get(name)
                    .unwrap_or_else(|| panic!("schema was checked: {name} exists"));
                return self.structure(def, depth + 1);
            }
            TypeRef::Primitive(p) => *p,
        };
        match p {
            Primitive::Int8 => Value::from(self.int(i8::MIN as i64, i8::MAX as i64)),
            Primitive::Int16 => Value::from(self.int(i16::MIN as i64, i16::MAX as i64)),
            Primitive::Int32 => Value::from(self.int(i32::MIN as i64, i32::MAX as i64)),
            Primitive::Int64 => Value::from(self.int(i64::MIN, i64::MAX)),
            Primitive::Byte => Value::from(self.rng.gen::<u8>()),
            Primitive::Float => number(self.f32() as f64),
            Primitive::Double => number(self.f64()),
            Primitive::String => Value::String(self.string()),
            Primitive::Boolean => Value::Bool(self.rng.gen()),
        }
    }

    fn int(&mut self, min: i64, max: i64) -> i64 {
        if self.rng.gen_bool(0.25) {
            let edges = [min, max, 0, -1, 1, min + 1, max - 1];
            edges[self.rng.gen_range(0..edges.len())]
        } else {
            self.rng.gen_range(min..=max)
        }
    }

    fn f64(&mut self) -> f64 {
        const SPECIAL: &[f64] = &[
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            1.0 / 3.0,
            std::f64::consts::PI,
            f64::MIN_POSITIVE,
            5e-324,
            -2.225073858507201e-308,
            f64::MAX,
            f64::MIN,
            f64::EPSILON,
            9007199254740993.0,
            1e300,
        ];
        match self.rng.gen_range(0..10) {
            0 | 1 => SPECIAL[self.rng.gen_range(0..SPECIAL.len())],
            2 | 3 => loop {
                let x = f64::from_bits(self.rng.gen());
                if x.is_finite() {
                    break x;
                }
            },
            _ => {
                let scale = 10f64.powi(self.rng.gen_range(-12..12));
                let sign = if self.rng.gen() { 1.0 } else { -1.0 };
                sign * self.rng.gen::<f64>() * scale
            }
        }
    }

    fn f32(&mut self) -> f32 {
        const SPECIAL: &[f32] = &[
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            1.0 / 3.0,
            std::f32::consts::PI,
            f32::MIN_POSITIVE,
            1e-45,
            -1.1754942e-38,
            f32::MAX,
            f32::MIN,
            f32::EPSILON,
            16777217.0,
        ];
        match self.rng.gen_range(0..10) {
            0 | 1 => SPECIAL[self.rng.gen_range(0..SPECIAL.len())],
            2 | 3 => loop {
                let x = f32::from_bits(self.rng.gen());
                if x.is_finite() {
                    break x;
                }
            },
            _ => {
                let scale = 10f32.powi(self.rng.gen_range(-6..6));
                let sign = if self.rng.gen() { 1.0 } else { -1.0 };
                sign * self.rng.gen::<f32>() * scale
            }
        }
    }

    fn string(&mut self) -> String {
        const AWKWARD: &[char] = &[
            '"', '\\', '/', '\n', '\r', '\t', '\u{1}', '\u{1f}', '\u{7f}', ' ',
        ];
        if self.rng.gen_bool(0.25) {
            return String::new();
        }
        let len = self.rng.gen_range(1..=16);
        (0..len)
            .map(|_| {
                if self.rng.gen_bool(0.15) {
                    AWKWARD[self.rng.gen_range(0..AWKWARD.len())]
                } else {
                    self.rng.gen_range(0x20u8..=0x7e) as char
                }
            })
            .collect()
    }
}

fn number(x: f64) -> Value {
    lcm_codec::json::float_to_json(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schema() -> &'static Schema {
        crate::schemas::schema()
    }

    #[test]
    fn same_seed_same_sample_and_lengths_are_consistent() {
        for def in schema().structs() {
            let name = def.full_name();
            let a = sample(schema(), &name, &mut rng_for(&name, 7));
            let b = sample(schema(), &name, &mut rng_for(&name, 7));
            assert_eq!(a, b, "{name}");
            let info = crate::schemas::type_info(&name)
                .unwrap_or_else(|| panic!("no TypeInfo for {name}"));
            // from_json checks every length field against its array on encode.
            (info.encode_json)(&a).unwrap_or_else(|e| panic!("{name}: {e}\n{a:#}"));
        }
    }

    #[test]
    fn all_empty_config_empties_every_variable_array() {
        let v = sample_with(
            schema(),
            "stair_test.multi_t",
            &mut rng_for("x", 0),
            &SampleConfig::all_empty(),
        );
        for f in ["n", "k", "rows", "cols"] {
            assert_eq!(v[f], 0, "{f}");
        }
        assert_eq!(v["g"], serde_json::json!([[], []]));
        assert_eq!(v["img"], serde_json::json!([]));
    }
}
