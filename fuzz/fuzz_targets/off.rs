//! The OFF reader and the automatic scene around its model. See
//! `kdray::fuzz::fuzz_off` for the checked invariants.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| kdray::fuzz::fuzz_off(data));
