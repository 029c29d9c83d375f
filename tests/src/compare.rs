//! Field-by-field comparison of two JSON views of a message, driven by the
//! schema, so that a mismatch names its field (`items[1].values[0]`) and the
//! comparison is exact: integers as integers, floats by their bits (so `-0.0`
//! differs from `0.0`; `null` is NaN), byte arrays byte by byte.

use base64::Engine;
use lcm_gen::{Dim, Primitive, Schema, StructDef, TypeRef};
use serde_json::Value;

/// At most this many mismatches are listed.
const MAX_MISMATCHES: usize = 20;

/// Differences between `expected` and `actual`, both JSON views of a
/// `type_name`; empty when they agree.
pub fn compare(schema: &Schema, type_name: &str, expected: &Value, actual: &Value) -> Vec<String> {
    let mut c = Cmp {
        schema,
        out: Vec::new(),
    };
    match schema.get(type_name) {
        Some(def) => c.structure(def, expected, actual, ""),
        None => c.out.push(format!("type {type_name} is not in the schema")),
    }
    c.out
}

fn join(path: &str, field: &str) -> String {
    if path.is_empty() {
        field.to_string()
    } else {
        format!("{path}.{field}")
    }
}

fn short(v: &Value) -> String {
    let s = v.to_string();
    if s.len() > 200 {
        format!("{}...", &s[..200])
    } else {
        s
    }
}

struct Cmp<'a> {
    schema: &'a Schema,
    out: Vec<String>,
}

impl Cmp<'_> {
    fn fail(&mut self, path: &str, what: String) {
        if self.out.len() < MAX_MISMATCHES {
            let path = if path.is_empty() { "(message)" } else { path };
            self.out.push(format!("{path}: {what}"));
        }
    }

    fn structure(&mut self, def: &StructDef, e: &Value, a: &Value, path: &str) {
        let (Some(eo), Some(ao)) = (e.as_object(), a.as_object()) else {
            self.fail(
                path,
                format!("expected an object, got {} vs {}", short(e), short(a)),
            );
            return;
        };
        let want: Vec<&str> = def.members.iter().map(|m| m.name.as_str()).collect();
        for (side, obj) in [("expected", eo), ("actual", ao)] {
            let keys: Vec<&str> = obj.keys().map(String::as_str).collect();
            if keys != want {
                self.fail(
                    path,
                    format!("{side} fields are {keys:?}, the .lcm order is {want:?}"),
                );
            }
        }
        for m in &def.members {
            let (Some(ev), Some(av)) = (eo.get(&m.name), ao.get(&m.name)) else {
                continue;
            };
            self.value(&m.ty, &m.dims, ev, av, &join(path, &m.name));
        }
    }

    fn value(&mut self, ty: &TypeRef, dims: &[Dim], e: &Value, a: &Value, path: &str) {
        let Some((_, rest)) = dims.split_first() else {
            self.scalar(ty, e, a, path);
            return;
        };
        if rest.is_empty() && *ty == TypeRef::Primitive(Primitive::Byte) {
            self.bytes(e, a, path);
            return;
        }
        let (Some(ea), Some(aa)) = (e.as_array(), a.as_array()) else {
            self.fail(
                path,
                format!("expected arrays, got {} vs {}", short(e), short(a)),
            );
            return;
        };
        if ea.len() != aa.len() {
            self.fail(
                path,
                format!("{} elements expected, {} found", ea.len(), aa.len()),
            );
            return;
        }
        for (i, (ev, av)) in ea.iter().zip(aa).enumerate() {
            self.value(ty, rest, ev, av, &format!("{path}[{i}]"));
        }
    }

    fn bytes(&mut self, e: &Value, a: &Value, path: &str) {
        if e == a && e.is_string() {
            return;
        }
        let decode = |v: &Value| {
            v.as_str()
                .and_then(|s| base64::engine::general_purpose::STANDARD.decode(s).ok())
        };
        match (decode(e), decode(a)) {
            (Some(eb), Some(ab)) if eb.len() != ab.len() => self.fail(
                path,
                format!("{} bytes expected, {} found", eb.len(), ab.len()),
            ),
            (Some(eb), Some(ab)) => match eb.iter().zip(&ab).position(|(x, y)| x != y) {
                Some(i) => self.fail(
                    path,
                    format!("byte {i} is 0x{:02x}, expected 0x{:02x}", ab[i], eb[i]),
                ),
                None => self.fail(
                    path,
                    format!("same bytes, different base64: {} vs {}", short(e), short(a)),
                ),
            },
            _ => self.fail(
                path,
                format!("expected base64 strings, got {} vs {}", short(e), short(a)),
            ),
        }
    }

    fn scalar(&mut self, ty: &TypeRef, e: &Value, a: &Value, path: &str) {
        let p = match ty {
            TypeRef::Struct(name) => match self.schema.get(name) {
                Some(def) => return self.structure(def, e, a, path),
                None => return self.fail(path, format!("type {name} is not in the schema")),
            },
            TypeRef::Primitive(p) => *p,
        };
        let same = match p {
            Primitive::Float | Primitive::Double => match (float(e), float(a)) {
                (Some(x), Some(y)) => x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()),
                _ => false,
            },
            Primitive::String | Primitive::Boolean => e == a && (e.is_string() || e.is_boolean()),
            _ => match (e.as_i64(), a.as_i64()) {
                (Some(x), Some(y)) => x == y,
                _ => false,
            },
        };
        if !same {
            let detail = match (p, float(e), float(a)) {
                (Primitive::Float | Primitive::Double, Some(x), Some(y)) => {
                    format!(" (bits 0x{:016x} vs 0x{:016x})", x.to_bits(), y.to_bits())
                }
                _ => String::new(),
            };
            self.fail(
                path,
                format!(
                    "{} {} expected, {} found{detail}",
                    p.name(),
                    short(e),
                    short(a)
                ),
            );
        }
    }
}

/// A JSON float view as f64 (`null` is NaN).
fn float(v: &Value) -> Option<f64> {
    match v {
        Value::Null => Some(f64::NAN),
        _ => v.as_f64(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn names_the_field_and_compares_exactly() {
        let schema = crate::schemas::schema();
        let pose = json!({"position": [0.0, 1.0, 2.0], "orientation": [1.0, 0.0, 0.0, 0.0]});
        assert!(compare(schema, "stair.pose_t", &pose, &pose).is_empty());
        let mut other = pose.clone();
        other["orientation"][2] = json!(-0.0);
        let d = compare(schema, "stair.pose_t", &pose, &other);
        assert_eq!(d.len(), 1, "{d:?}");
        assert!(
            d[0].starts_with("orientation[2]: double 0.0 expected, -0.0 found"),
            "{d:?}"
        );
        // Integer-looking floats are the same number.
        other["orientation"][2] = json!(0);
        assert!(compare(schema, "stair.pose_t", &pose, &other).is_empty());
    }
}
