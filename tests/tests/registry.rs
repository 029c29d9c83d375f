//! Every struct of both schemas has a Rust type, a type-erased `TypeInfo`
//! and a typed registry entry, all with the same fingerprint, so the interop
//! tests (which iterate the schemas) cannot silently miss a type.

use stair_tests::generated::stair_test;
use stair_tests::{interop, schemas, typed};

#[test]
fn lcmtypes_registers_exactly_the_stair_structs() {
    let mut registered: Vec<&str> = lcmtypes::ALL_TYPES.iter().map(|t| t.name).collect();
    registered.sort();
    let defined: Vec<String> = schemas::package("stair")
        .iter()
        .map(|d| d.full_name())
        .collect();
    assert_eq!(registered, defined);
    assert_eq!(defined.len(), schemas::stair_file_count());
}

#[test]
fn every_struct_has_matching_type_info_and_typed_entry() {
    let schema = schemas::schema();
    for def in schema.structs() {
        let name = def.full_name();
        let fp = lcm_gen::fingerprint::fingerprint(schema, &name);
        let info = schemas::type_info(&name).unwrap_or_else(|| panic!("no TypeInfo for {name}"));
        let typed = typed::typed(&name).unwrap_or_else(|| panic!("no typed entry for {name}"));
        assert_eq!((info.fingerprint, typed.fingerprint), (fp, fp), "{name}");
        // This crate's private copy of the stair types is the same wire type.
        let copy = stair_tests::generated::ALL_TYPES
            .iter()
            .find(|t| t.name == name);
        assert_eq!(copy.map(|t| t.fingerprint), Some(fp), "{name}");
    }
    assert_eq!(typed::TYPED.len(), schema.structs().count());
}

#[test]
fn rust_constants_equal_the_lcm_values() {
    let types: Vec<_> = schemas::schema().structs().collect();
    let want = interop::lcm_constants(&types);
    assert_eq!(want, interop::rust_constants(&types));
    interop::check_constants("Rust", &types, &interop::rust_constants(&types)).unwrap();
    assert_eq!(stair_test::primitives_t::I64_MIN, i64::MIN);
    assert_eq!(stair_test::primitives_t::I32_HEX, i32::MAX);
    assert_eq!(stair_test::primitives_t::F_TENTH, 0.1f32);
    assert_eq!(lcmtypes::stair::image_t::FORMAT_DEPTH_F32, 2);
}
