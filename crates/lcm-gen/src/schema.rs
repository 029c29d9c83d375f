use crate::ast::{Dim, StructDef, TypeRef};
use std::collections::BTreeMap;

/// A set of struct definitions that refer only to each other, with every
/// array length field checked.
#[derive(Debug, Clone)]
pub struct Schema {
    structs: BTreeMap<String, StructDef>,
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{source_location}: {type_name}: {message}")]
pub struct SchemaError {
    pub source_location: String,
    pub type_name: String,
    pub message: String,
}

impl Schema {
    pub fn new(defs: Vec<StructDef>) -> Result<Self, SchemaError> {
        let mut structs = BTreeMap::new();
        for def in defs {
            let name = def.full_name();
            if let Some(prev) = structs.get(&name) {
                let prev: &StructDef = prev;
                return Err(SchemaError {
                    source_location: def.source.clone(),
                    type_name: name,
                    message: format!("defined twice (first at {})", prev.source),
                });
            }
            structs.insert(name, def);
        }
        let schema = Self { structs };
        for def in schema.structs.values() {
            schema.check(def)?;
        }
        Ok(schema)
    }

    fn check(&self, def: &StructDef) -> Result<(), SchemaError> {
        let fail = |message: String| SchemaError {
            source_location: def.source.clone(),
            type_name: def.full_name(),
            message,
        };
        for (i, m) in def.members.iter().enumerate() {
            if let TypeRef::Struct(name) = &m.ty {
                if !self.structs.contains_key(name) {
                    return Err(fail(format!(
                        "member '{}' has type '{name}', which no .lcm file defines",
                        m.name
                    )));
                }
            }
            for dim in &m.dims {
                let Dim::Var { length_field } = dim else {
                    continue;
                };
                let Some(len) = def.members[..i].iter().find(|p| &p.name == length_field) else {
                    return Err(fail(format!(
                        "array '{}' is sized by '{length_field}', which is not a member declared before it",
                        m.name
                    )));
                };
                let integer = matches!(len.ty, TypeRef::Primitive(p) if p.is_integer());
                if !integer || !len.dims.is_empty() {
                    return Err(fail(format!(
                        "array '{}' is sized by '{length_field}', which must be a scalar int8_t, int16_t, int32_t or int64_t",
                        m.name
                    )));
                }
            }
        }
        Ok(())
    }

    pub fn get(&self, full_name: &str) -> Option<&StructDef> {
        self.structs.get(full_name)
    }

    /// All structs, ordered by full name.
    pub fn structs(&self) -> impl Iterator<Item = &StructDef> {
        self.structs.values()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse;

    fn schema(src: &str) -> Result<Schema, SchemaError> {
        Schema::new(parse(src, "s.lcm").unwrap())
    }

    #[test]
    fn rejects_bad_references_and_length_fields() {
        let e = schema("package p; struct a { q_t x; }").unwrap_err();
        assert!(
            e.message.contains("'p.q_t', which no .lcm file defines"),
            "{e}"
        );
        let e = schema("struct a { double d[n]; int32_t n; }").unwrap_err();
        assert!(e.message.contains("not a member declared before it"), "{e}");
        let e = schema("struct a { double n; double d[n]; }").unwrap_err();
        assert!(e.message.contains("must be a scalar"), "{e}");
        let e = schema("struct a { int8_t x; } struct a { int8_t y; }").unwrap_err();
        assert!(e.message.contains("defined twice"), "{e}");
        assert!(schema("struct a { int16_t n; double d[n][2]; a kids[n]; }").is_ok());
    }
}
