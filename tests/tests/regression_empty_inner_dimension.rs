//! Regression: an array whose elements take no bytes on the wire (an inner
//! dimension of length 0, or a struct without members) may have more
//! elements than there are bytes left in the message. Such messages are
//! valid: Rust encodes them, and lcm-gen's C and Java decode them (see the
//! interop tests on `stair_test.multi_t`, `sparse_t`, `empties_t`).

use lcmtypes::stair::grasp_candidates_t;
use lcmtypes::Message;

#[test]
fn grasp_candidates_with_rows_of_zero_columns_decode() {
    let msg = grasp_candidates_t {
        grid_rows: 5,
        grid_cols: 0,
        probability: vec![Vec::new(); 5],
        ..Default::default()
    };
    let bytes = msg.encode().expect("encodes");
    let decoded = grasp_candidates_t::decode(&bytes).unwrap_or_else(|e| {
        panic!(
            "{e}\nbytes: {}",
            stair_tests::interop::hex(&bytes, 0, bytes.len())
        )
    });
    assert_eq!(decoded, msg);
}
