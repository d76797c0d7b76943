//! The k-d tree builder on arbitrary (also non-finite) triangles and spheres.
//! See `kdray::fuzz::fuzz_kdtree_build` for the input format and the checked invariants.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| kdray::fuzz::fuzz_kdtree_build(data));
