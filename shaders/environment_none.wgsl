// environment_none.wgsl — what environment.wgsl provides, for kernels
// without HAS_ENVIRONMENT_MAP: the constant background, no binding.

fn has_environment_map() -> bool {
    return false;
}

fn environment_radiance(d: vec3<f32>) -> vec3<f32> {
    return U.background;
}

fn environment_pdf(d: vec3<f32>) -> f32 {
    return 0.0;
}

struct EnvSample {
    dir: vec3<f32>,
    le: vec3<f32>,
    pdf: f32,
    ok: bool,
}

fn environment_sample(u1: f32, u2: f32) -> EnvSample {
    var o: EnvSample;
    o.ok = false;
    return o;
}
