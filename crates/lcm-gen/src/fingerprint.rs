//! Fingerprints exactly as `lcm-gen` computes them.
//!
//! The base hash folds, for each member in order: its name, its type name if
//! primitive, and its dimensions (count, then mode and size text of each).
//! The struct's own name is not hashed. The wire fingerprint then adds the
//! recursive fingerprints of every struct-typed member (0 for a type already
//! on the path, which breaks cycles) and rotates left by one bit.

use crate::ast::{Dim, StructDef, TypeRef};
use crate::Schema;

// lcm-gen works on a signed 64-bit value: `>> 55` is an arithmetic shift and
// the added byte is a C `char`. Reproduce both.
fn hash_update(v: i64, c: i8) -> i64 {
    ((v << 8) ^ (v >> 55)).wrapping_add(c as i64)
}

fn hash_string(v: i64, s: &str) -> i64 {
    let mut v = hash_update(v, s.len() as u8 as i8);
    for b in s.bytes() {
        v = hash_update(v, b as i8);
    }
    v
}

/// The per-struct hash that lcm-gen writes into generated code as a constant.
pub fn base_hash(def: &StructDef) -> u64 {
    let mut v: i64 = 0x12345678;
    for m in &def.members {
        v = hash_string(v, &m.name);
        if let TypeRef::Primitive(p) = m.ty {
            v = hash_string(v, p.name());
        }
        v = hash_update(v, m.dims.len() as u8 as i8);
        for d in &m.dims {
            let mode = match d {
                Dim::Const { .. } => 0,
                Dim::Var { .. } => 1,
            };
            v = hash_update(v, mode);
            v = hash_string(v, d.size_text());
        }
    }
    v as u64
}

/// The fingerprint on the wire for `full_name` (which must be in `schema`).
pub fn fingerprint(schema: &Schema, full_name: &str) -> u64 {
    let mut path = Vec::new();
    recursive(schema, full_name, &mut path)
}

fn recursive<'s>(schema: &'s Schema, name: &'s str, path: &mut Vec<&'s str>) -> u64 {
    if path.contains(&name) {
        return 0;
    }
    let def = schema
        .get(name)
        .unwrap_or_else(|| panic!("schema was checked: {name} exists"));
    path.push(name);
    let mut hash = base_hash(def);
    for m in &def.members {
        if let TypeRef::Struct(child) = &m.ty {
            hash = hash.wrapping_add(recursive(schema, child, path));
        }
    }
    path.pop();
    hash.rotate_left(1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse;

    // Values read from Debian lcm-gen 1.3.1's C output for these definitions
    // (`lcm-gen -c`, the constant in `__<type>_hash_recursive`). The full
    // cross-check against lcm-gen for every message lives in tests/.
    #[test]
    fn matches_lcm_gen_for_known_types() {
        let src = "package stair;
            struct pose_t { double position[3]; double orientation[4]; }
            struct holder_t { int32_t n; pose_t poses[n]; holder_t kids[n]; }";
        let schema = Schema::new(parse(src, "k.lcm").unwrap()).unwrap();
        let pose = schema.get("stair.pose_t").unwrap();
        assert_eq!(base_hash(pose), 0xcc9fb545e18d99b3);
        assert_eq!(
            fingerprint(&schema, "stair.pose_t"),
            base_hash(pose).rotate_left(1)
        );
        // A recursive member contributes 0, a nested one its own fingerprint.
        let holder = schema.get("stair.holder_t").unwrap();
        let expect = base_hash(holder)
            .wrapping_add(fingerprint(&schema, "stair.pose_t"))
            .rotate_left(1);
        assert_eq!(fingerprint(&schema, "stair.holder_t"), expect);
    }
}
