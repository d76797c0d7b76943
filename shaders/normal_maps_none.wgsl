// normal_maps_none.wgsl — what normal_maps.wgsl provides, for kernels
// without HAS_NORMAL_MAPS: the shading normal as interpolated (never
// called: its call is guarded by the constant).

fn normal_mapped(row: u32, material: u32, n: vec3<f32>, n_g: vec3<f32>, wo: vec3<f32>, u: f32, v: f32, uv: vec2<f32>) -> vec3<f32> {
    return n;
}
