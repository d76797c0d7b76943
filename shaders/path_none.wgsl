// path_none.wgsl — what path.wgsl provides, for Whitted kernels (no
// HAS_PATH): `render` never calls it there.

fn path_sample(x: u32, y: u32, sample: u32) -> vec4<f32> {
    return vec4<f32>(0.0);
}
