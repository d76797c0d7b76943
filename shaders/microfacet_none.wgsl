// microfacet_none.wgsl — what microfacet.wgsl provides, for kernels of
// scenes without a rough material (no HAS_MICROFACET): bsdf.wgsl calls
// these only when HAS_MICROFACET is set, so they are never called here.

fn microfacet_eval(m: GpuMaterial, s: Surface, wo: vec3<f32>, wi: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(0.0);
}

fn microfacet_pdf(m: GpuMaterial, s: Surface, wo: vec3<f32>, wi: vec3<f32>) -> f32 {
    return 0.0;
}

fn microfacet_sample(m: GpuMaterial, s: Surface, wo: vec3<f32>, rng: ptr<function, Rng>) -> BsdfSample {
    var o: BsdfSample;
    o.ok = false;
    return o;
}
