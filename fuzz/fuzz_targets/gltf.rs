//! The glTF reader (JSON or GLB, embedded buffers only) and the automatic
//! scene around its model. See `kdray::fuzz::fuzz_gltf` for the checked
//! invariants.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| kdray::fuzz::fuzz_gltf(data));
