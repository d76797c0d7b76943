// pbr_none.wgsl — what pbr.wgsl provides, for kernels of scenes without a
// pbr material (no HAS_PBR): bsdf.wgsl calls these only when HAS_PBR is
// set, so they are never called here.

fn pbr_eval(m: GpuMaterial, s: Surface, wo: vec3<f32>, wi: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(0.0);
}

fn pbr_pdf(m: GpuMaterial, s: Surface, wo: vec3<f32>, wi: vec3<f32>) -> f32 {
    return 0.0;
}

fn pbr_sample(m: GpuMaterial, s: Surface, wo: vec3<f32>, rng: ptr<function, Rng>) -> BsdfSample {
    var o: BsdfSample;
    o.ok = false;
    return o;
}
