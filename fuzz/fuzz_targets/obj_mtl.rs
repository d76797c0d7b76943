//! The OBJ and MTL parsers and the automatic scene around a model.
//! See `kdray::fuzz::fuzz_obj_mtl` for the input format and the checked invariants.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| kdray::fuzz::fuzz_obj_mtl(data));
