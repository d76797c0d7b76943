//! The texture decoder (PNG, JPEG, OpenEXR) and the bilinear lookup. See
//! `kdray::fuzz::fuzz_texture` for the checked invariants.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| kdray::fuzz::fuzz_texture(data));
