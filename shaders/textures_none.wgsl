// textures_none.wgsl — what textures.wgsl provides, for kernels without
// HAS_TEXTURES: no texture bindings, the material as stored.

fn surface_uv(prim: u32, u: f32, v: f32) -> vec2<f32> {
    return vec2<f32>(0.0);
}

fn material_at(s: Surface) -> GpuMaterial {
    return materials[s.material];
}

fn emission_at(material: u32, textured: bool, uv: vec2<f32>) -> vec3<f32> {
    return materials[material].emission;
}

fn base_texture_alpha(material: u32, uv: vec2<f32>) -> f32 {
    return 1.0;
}
