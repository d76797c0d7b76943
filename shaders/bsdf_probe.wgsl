// bsdf_probe.wgsl — the BSDF seam alone, for given inputs: `bsdf_eval`,
// `bsdf_pdf` and `bsdf_sample` of bsdf.wgsl (and microfacet.wgsl) for one
// material, frame and direction pair per invocation, checked against
// `cpu::bsdf` (`gpu::probe`, tests/bsdf_probe.rs), as rays.wgsl checks the
// traversal. Appended to the all-features module by `gpu::probe` only; no
// render kernel contains it.

/// One probe (`probe::GpuBsdfProbe`): a material row's BSDF fields, the
/// surface (shading and geometric normal, the side the ray came from), the
/// direction pair for eval/pdf, and the random stream (pixel, sample) that
/// `bsdf_sample` draws from.
struct GpuBsdfProbe {
    color: vec3<f32>,
    kind: u32,
    specular: vec3<f32>,
    param: f32,
    n_s: vec3<f32>,
    alpha: f32,
    n_g: vec3<f32>,
    front: u32,
    wo: vec3<f32>,
    pixel: u32,
    wi: vec3<f32>,
    sample: u32,
}

/// What the probe found (`probe::GpuBsdfResult`): eval and pdf of the pair;
/// the sample's direction, density, weight, η, flags, whether it exists,
/// and how many numbers it drew.
struct GpuBsdfResult {
    f: vec3<f32>,
    pdf: f32,
    wi: vec3<f32>,
    sample_pdf: f32,
    weight: vec3<f32>,
    eta: f32,
    flags: u32,
    ok: u32,
    dims: u32,
    pad0: u32,
}

@group(0) @binding(15) var<storage, read> probes: array<GpuBsdfProbe>;
@group(0) @binding(16) var<storage, read_write> probe_results: array<GpuBsdfResult>;

@compute @workgroup_size(64, 1, 1)
fn bsdf_probe(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= arrayLength(&probes)) {
        return;
    }
    let p = probes[i];
    var m: GpuMaterial;
    m.color = p.color;
    m.kind = p.kind;
    m.specular = p.specular;
    m.param = p.param;
    m.emission = vec3<f32>(0.0);
    m.alpha = p.alpha;
    var s: Surface;
    s.p = vec3<f32>(0.0);
    s.n_s = p.n_s;
    s.n_g = p.n_g;
    s.front = p.front != 0u;
    s.material = 0u;
    s.p_err = 0.0;
    s.textured = false;
    var r: GpuBsdfResult;
    r.f = bsdf_eval(m, s, p.wo, p.wi);
    r.pdf = bsdf_pdf(m, s, p.wo, p.wi);
    var rng = Rng(p.pixel, p.sample, 0u);
    let b = bsdf_sample(m, s, p.wo, &rng);
    r.wi = b.wi;
    r.sample_pdf = b.pdf;
    r.weight = b.weight;
    r.eta = b.eta;
    r.flags = b.flags;
    r.ok = select(0u, 1u, b.ok);
    r.dims = rng.dim;
    probe_results[i] = r;
}
