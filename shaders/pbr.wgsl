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
// derives alpha from it under a metallic-roughness map), specular.z = the
// KHR_materials_transmission factor T, negated for a volume (the
// refracting rough dielectric; thin-walled otherwise), param = IOR,
// alpha = the GGX α (never 0). The transmission code folds away in
// kernels without HAS_PBR_TRANSMISSION (no pbr material transmits).
//
// No loops here.

/// `pbr::Pbr::new`'s f0: ((ior - 1) / (ior + 1))².
fn pbr_f0(m: GpuMaterial) -> f32 {
    let r = (m.param - 1.0) / (m.param + 1.0);
    return r * r;
}

/// `Pbr::transmission`: T (0 in kernels without HAS_PBR_TRANSMISSION).
fn pbr_transmission(m: GpuMaterial) -> f32 {
    if (!HAS_PBR_TRANSMISSION) {
        return 0.0;
    }
    return abs(m.specular.z);
}

/// `Pbr::thin_walled` (a volume stores -T; -0 reads as thin, T = 0 then).
/// Kernels without HAS_PBR_TRANSMISSION read no volume: the constant
/// makes every volume branch dead code the compiler drops.
fn pbr_thin_walled(m: GpuMaterial) -> bool {
    return !HAS_PBR_TRANSMISSION || !(m.specular.z < 0.0);
}

/// `Pbr::glass_weight` (0, and the rough-dielectric calls behind it dead
/// code, in kernels without HAS_PBR_TRANSMISSION).
fn pbr_glass_weight(m: GpuMaterial) -> f32 {
    if (!HAS_PBR_TRANSMISSION || pbr_thin_walled(m)) {
        return 0.0;
    }
    return (1.0 - m.specular.x) * pbr_transmission(m);
}

/// The volume's rough dielectric as microfacet.wgsl's rough glass:
/// tinted by the base colour, of index `param`, the same α.
fn pbr_glass(m: GpuMaterial) -> GpuMaterial {
    var g = m;
    g.kind = MAT_GLASS;
    return g;
}

/// `pbr::f0_mix`.
fn pbr_f0_mix(m: GpuMaterial) -> vec3<f32> {
    let metallic = m.specular.x;
    return vec3<f32>(pbr_f0(m)) * (1.0 - metallic) + m.color * metallic;
}

/// `pbr::spec_fresnel`.
fn pbr_spec_fresnel(m: GpuMaterial, c: f32) -> vec3<f32> {
    if (pbr_glass_weight(m) == 0.0) {
        return schlick(pbr_f0_mix(m), c);
    }
    return schlick(m.color, c) * m.specular.x + schlick(vec3<f32>(pbr_f0(m)), c) * ((1.0 - m.specular.x) * (1.0 - pbr_transmission(m)));
}

/// `pbr::diffuse_weight`.
fn pbr_diffuse_weight(m: GpuMaterial, c: f32) -> f32 {
    return (1.0 - m.specular.x) * (1.0 - schlick(vec3<f32>(pbr_f0(m)), c).x);
}

/// `pbr::lobe_probabilities`: (specular, thin transmission, volume
/// dielectric, diffuse); x negative when no lobe scatters anything (the
/// Rust `None`).
fn pbr_lobe_probabilities(m: GpuMaterial, lo: vec3<f32>) -> vec4<f32> {
    let c = clamp(lo.z, 0.0, 1.0);
    let t = pbr_transmission(m);
    let sp = channel_mean(pbr_spec_fresnel(m, c));
    let w = pbr_diffuse_weight(m, c);
    let base = channel_mean(m.color);
    let d = w * (1.0 - t) * base;
    var tt = 0.0;
    if (pbr_thin_walled(m)) {
        tt = w * t * base;
    }
    let f = schlick(vec3<f32>(pbr_f0(m)), c).x;
    let g = pbr_glass_weight(m) * (f + (1.0 - f) * base);
    let sum = sp + d + tt + g;
    if (!(sum > 0.0)) {
        return vec4<f32>(-1.0);
    }
    return vec4<f32>(sp / sum, tt / sum, g / sum, d / sum);
}

/// `pbr::mirrored`.
fn pbr_mirrored(li: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(li.x, li.y, -li.z);
}

/// `pbr::eval`.
fn pbr_eval(m: GpuMaterial, s: Surface, wo: vec3<f32>, wi: vec3<f32>) -> vec3<f32> {
    let f = frame_for(s, wo);
    if (!f.ok) {
        return vec3<f32>(0.0);
    }
    let lo = to_local(f, wo);
    let li = to_local(f, wi);
    let gw = pbr_glass_weight(m);
    var glass = vec3<f32>(0.0);
    if (gw > 0.0) {
        glass = microfacet_eval(pbr_glass(m), s, wo, wi) * gw;
    }
    let t = pbr_transmission(m);
    if (li.z > 0.0) {
        let h = normalize_or_zero(lo + li);
        if (all(h == vec3<f32>(0.0))) {
            return glass;
        }
        let c = clamp(dot(lo, h), 0.0, 1.0);
        let spec = pbr_spec_fresnel(m, c) * (ggx_d(m.alpha, h) * ggx_g2(m.alpha, lo, li) / (4.0 * lo.z * li.z));
        return spec + m.color * (pbr_diffuse_weight(m, c) * (1.0 - t) * INV_PI) + glass;
    }
    if (!(li.z < 0.0)) {
        return vec3<f32>(0.0);
    }
    if (!pbr_thin_walled(m) || !(t > 0.0)) {
        return glass;
    }
    let lm = pbr_mirrored(li);
    let h = normalize_or_zero(lo + lm);
    if (all(h == vec3<f32>(0.0))) {
        return vec3<f32>(0.0);
    }
    let c = clamp(dot(lo, h), 0.0, 1.0);
    return m.color * (pbr_diffuse_weight(m, c) * t * (ggx_d(m.alpha, h) * ggx_g2(m.alpha, lo, lm) / (4.0 * lo.z * lm.z)));
}

/// `pbr::pdf`.
fn pbr_pdf(m: GpuMaterial, s: Surface, wo: vec3<f32>, wi: vec3<f32>) -> f32 {
    let f = frame_for(s, wo);
    if (!f.ok) {
        return 0.0;
    }
    let lo = to_local(f, wo);
    let li = to_local(f, wi);
    let p = pbr_lobe_probabilities(m, lo);
    if (p.x < 0.0) {
        return 0.0;
    }
    var glass = 0.0;
    if (p.z > 0.0) {
        glass = p.z * microfacet_pdf(pbr_glass(m), s, wo, wi);
    }
    if (li.z > 0.0) {
        let h = normalize_or_zero(lo + li);
        var spec = 0.0;
        if (any(h != vec3<f32>(0.0))) {
            spec = ggx_pdf_visible(m.alpha, lo, h) / (4.0 * dot(lo, h));
        }
        return p.x * spec + p.w * (li.z * INV_PI) + glass;
    }
    if (!(li.z < 0.0)) {
        return 0.0;
    }
    if (!(p.y > 0.0)) {
        return glass;
    }
    let h = normalize_or_zero(lo + pbr_mirrored(li));
    if (all(h == vec3<f32>(0.0))) {
        return 0.0;
    }
    return p.y * (ggx_pdf_visible(m.alpha, lo, h) / (4.0 * dot(lo, h)));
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
    let p = pbr_lobe_probabilities(m, lo);
    if (p.x < 0.0) {
        return o;
    }
    var wi: vec3<f32>;
    var transmission = false;
    var eta = 1.0;
    if (uc < p.x || uc < p.x + p.y) {
        let h = ggx_sample_visible(m.alpha, lo, u.x, u.y);
        let li = 2.0 * dot(lo, h) * h - lo;
        if (!(li.z > 0.0)) {
            return o;
        }
        if (uc < p.x) {
            wi = to_world(f, li);
        } else {
            wi = to_world(f, pbr_mirrored(li));
            transmission = true;
        }
    } else if (uc < p.x + p.y + p.z) {
        let g = microfacet_sample_with(pbr_glass(m), s, wo, (uc - p.x - p.y) / p.z, u);
        if (!g.ok) {
            return o;
        }
        wi = g.wi;
        transmission = (g.flags & BSDF_TRANSMISSION) != 0u;
        eta = g.eta;
    } else {
        wi = cosine_sample(f.n, u.x, u.y);
    }
    let pdf = pbr_pdf(m, s, wo, wi);
    let geom = dot(wi, s.n_g);
    var side_ok = geom > 0.0;
    if (transmission) {
        side_ok = geom < 0.0;
    }
    if (!(pdf > 0.0) || !side_ok) {
        return o;
    }
    o.wi = wi;
    o.pdf = pdf;
    o.weight = pbr_eval(m, s, wo, wi) * (abs(dot(f.n, wi)) / pdf);
    o.eta = eta;
    if (transmission) {
        o.flags = BSDF_TRANSMISSION;
    }
    o.ok = true;
    return o;
}
