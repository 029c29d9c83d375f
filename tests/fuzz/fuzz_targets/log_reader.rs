//! The tolerant event-log reader on arbitrary bytes (see
//! `stair_fuzz::log_check::check_input`). Any panic is a finding.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    stair_fuzz::log_check::check_input(data);
});
