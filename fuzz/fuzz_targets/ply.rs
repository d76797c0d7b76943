//! The PLY reader and the automatic scene around its model. See
//! `kdray::fuzz::fuzz_ply` for the checked invariants.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| kdray::fuzz::fuzz_ply(data));
