//! Generated LCM decoders: byte 0 picks a type, the rest is its body (see
//! `stair_fuzz::decode_check::check_input`). Any panic is a finding.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    stair_fuzz::decode_check::check_input(data);
});
