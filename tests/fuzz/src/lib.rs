//! The checks behind the fuzz targets. Each module is also compiled into an
//! ordinary regression test (`lcmtypes/tests/fuzz_regressions.rs`,
//! `crates/lcm/tests/log_fuzz_regressions.rs`) through `#[path]`, so the files
//! kept under `regressions/` are held to exactly what the fuzzer checks.

pub mod decode_check;
pub mod log_check;
