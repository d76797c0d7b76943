//! The TOML scene parser (and, for scenes that load, camera, materials, k-d tree).
//! See `kdray::fuzz::fuzz_scene_toml` for the input format and the checked invariants.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| kdray::fuzz::fuzz_scene_toml(data));
