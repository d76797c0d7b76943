// pbr.wgsl — glTF 2.0's metallic-roughness BRDF (Appendix B), twin of
// src/cpu/pbr.rs: GGX specular with Schlick Fresnel of
// F0 = mix(((ior-1)/(ior+1))², base colour, metallic), plus the
// Lambertian base colour weighted by (1 - metallic)(1 - F_schlick(f0, v·h)).
// The same operations in the same order as the Rust code. Uses the GGX
// functions of microfacet.wgsl (FeatureSet::closed composes it whenever
// HAS_PBR is set). Composed only into kernels with FeatureSet::pbr
// (pbr_none.wgsl otherwise).
//
// GpuMaterial of MAT_PBR: color = base colour, specular.x = metallic,
// specular.y = roughness (read only by textures.wgsl's material_at, which
// derives alpha from it under a metallic-roughness map), param = IOR,
// alpha = the GGX α (never 0).
//
// No loops here.

/// `pbr::Pbr::new`'s f0: ((ior - 1) / (ior + 1))².
fn pbr_f0(m: GpuMaterial) -> f32 {
    let r = (m.param - 1.0) / (m.param + 1.0);
    return r * r;
}

/// `pbr::f0_mix`.
fn pbr_f0_mix(m: GpuMaterial) -> vec3<f32> {
    let metallic = m.specular.x;
    return vec3<f32>(pbr_f0(m)) * (1.0 - metallic) + m.color * metallic;
}

/// `pbr::diffuse_weight`.
fn pbr_diffuse_weight(m: GpuMaterial, c: f32) -> f32 {
    return (1.0 - m.specular.x) * (1.0 - schlick(vec3<f32>(pbr_f0(m)), c).x);
}

/// `pbr::specular_probability`; negative when neither lobe reflects
/// anything (the Rust `None`).
fn pbr_specular_probability(m: GpuMaterial, lo: vec3<f32>) -> f32 {
    let c = clamp(lo.z, 0.0, 1.0);
    let sp = channel_mean(schlick(pbr_f0_mix(m), c));
    let d = pbr_diffuse_weight(m, c) * channel_mean(m.color);
    if (!(sp + d > 0.0)) {
        return -1.0;
    }
    return sp / (sp + d);
}

/// `pbr::eval`.
fn pbr_eval(m: GpuMaterial, s: Surface, wo: vec3<f32>, wi: vec3<f32>) -> vec3<f32> {
    let f = frame_for(s, wo);
    if (!f.ok) {
        return vec3<f32>(0.0);
    }
    let lo = to_local(f, wo);
    let li = to_local(f, wi);
    if (!(li.z > 0.0)) {
        return vec3<f32>(0.0);
    }
    let h = normalize_or_zero(lo + li);
    if (all(h == vec3<f32>(0.0))) {
        return vec3<f32>(0.0);
    }
    let c = clamp(dot(lo, h), 0.0, 1.0);
    let spec = schlick(pbr_f0_mix(m), c) * (ggx_d(m.alpha, h) * ggx_g2(m.alpha, lo, li) / (4.0 * lo.z * li.z));
    return spec + m.color * (pbr_diffuse_weight(m, c) * INV_PI);
}

/// `pbr::pdf`.
fn pbr_pdf(m: GpuMaterial, s: Surface, wo: vec3<f32>, wi: vec3<f32>) -> f32 {
    let f = frame_for(s, wo);
    if (!f.ok) {
        return 0.0;
    }
    let lo = to_local(f, wo);
    let li = to_local(f, wi);
    if (!(li.z > 0.0)) {
        return 0.0;
    }
    let p_s = pbr_specular_probability(m, lo);
    if (p_s < 0.0) {
        return 0.0;
    }
    let h = normalize_or_zero(lo + li);
    var spec = 0.0;
    if (any(h != vec3<f32>(0.0))) {
        spec = ggx_pdf_visible(m.alpha, lo, h) / (4.0 * dot(lo, h));
    }
    return p_s * spec + (1.0 - p_s) * (li.z * INV_PI);
}

/// `pbr::sample` (via `bsdf::sample`): three numbers, the lobe choice
/// first.
fn pbr_sample(m: GpuMaterial, s: Surface, wo: vec3<f32>, rng: ptr<function, Rng>) -> BsdfSample {
    var o: BsdfSample;
    o.ok = false;
    o.pdf = 0.0;
    o.eta = 1.0;
    o.flags = 0u;
    let uc = next_1d(rng);
    let u = next_2d(rng);
    let f = frame_for(s, wo);
    if (!f.ok) {
        return o;
    }
    let lo = to_local(f, wo);
    let p_s = pbr_specular_probability(m, lo);
    if (p_s < 0.0) {
        return o;
    }
    var wi: vec3<f32>;
    if (uc < p_s) {
        let h = ggx_sample_visible(m.alpha, lo, u.x, u.y);
        let li = 2.0 * dot(lo, h) * h - lo;
        if (!(li.z > 0.0)) {
            return o;
        }
        wi = to_world(f, li);
    } else {
        wi = cosine_sample(f.n, u.x, u.y);
    }
    let pdf = pbr_pdf(m, s, wo, wi);
    if (!(pdf > 0.0) || dot(wi, s.n_g) <= 0.0) {
        return o;
    }
    o.wi = wi;
    o.pdf = pdf;
    o.weight = pbr_eval(m, s, wo, wi) * (dot(f.n, wi) / pdf);
    o.ok = true;
    return o;
}
