// alpha_none.wgsl — what alpha.wgsl provides, for kernels without
// HAS_ALPHA_CUTOUT: every hit counts (never called; no material read).

fn alpha_keeps(tri: GpuTriangle, prim: u32, u: f32, v: f32, o: vec3<f32>, d: vec3<f32>) -> bool {
    return true;
}

fn alpha_visibility(tri: GpuTriangle, prim: u32, u: f32, v: f32) -> f32 {
    return 1.0;
}
