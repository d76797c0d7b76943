// microfacet.wgsl — rough conductors and dielectrics, twin of
// src/cpu/microfacet.rs: GGX (Trowbridge-Reitz) with height-correlated
// Smith masking-shadowing and visible-normal sampling (Dupuy & Benyoub
// 2023), single scattering. The same operations in the same order as the
// Rust code. Composed only into kernels with FeatureSet::microfacet
// (microfacet_none.wgsl otherwise); bsdf.wgsl calls `microfacet_eval`,
// `microfacet_pdf` and `microfacet_sample` for a material with alpha > 0.
//
// No loops here.

/// `microfacet::Frame`: z is the shading normal turned to `wo`'s side.
struct Frame {
    t: vec3<f32>,
    b: vec3<f32>,
    n: vec3<f32>,
    ok: bool,
}

fn frame_for(s: Surface, wo: vec3<f32>) -> Frame {
    var f: Frame;
    let c = dot(wo, s.n_s);
    f.ok = c != 0.0;
    f.n = select(s.n_s, -s.n_s, c < 0.0);
    let tb = orthonormal_pair(f.n);
    f.t = tb.t;
    f.b = tb.b;
    return f;
}

fn to_local(f: Frame, v: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(dot(v, f.t), dot(v, f.b), dot(v, f.n));
}

fn to_world(f: Frame, v: vec3<f32>) -> vec3<f32> {
    return f.t * v.x + f.b * v.y + f.n * v.z;
}

/// `Ggx::d`.
fn ggx_d(alpha: f32, m: vec3<f32>) -> f32 {
    if (!(m.z > 0.0)) {
        return 0.0;
    }
    let cos2 = m.z * m.z;
    let a2 = alpha * alpha;
    let tan2 = (m.x * m.x + m.y * m.y) / cos2;
    let k = cos2 * (1.0 + tan2 / a2);
    return 1.0 / (PI * a2 * (k * k));
}

/// `Ggx::lambda`.
fn ggx_lambda(alpha: f32, w: vec3<f32>) -> f32 {
    let a = alpha * alpha * ((w.x * w.x + w.y * w.y) / (w.z * w.z));
    if (a > 1e30) {
        return 0.5 * sqrt(a);
    }
    return a / (2.0 * (sqrt(1.0 + a) + 1.0));
}

fn ggx_g1(alpha: f32, w: vec3<f32>) -> f32 {
    return 1.0 / (1.0 + ggx_lambda(alpha, w));
}

fn ggx_g2(alpha: f32, wo: vec3<f32>, wi: vec3<f32>) -> f32 {
    return 1.0 / (1.0 + ggx_lambda(alpha, wo) + ggx_lambda(alpha, wi));
}

/// `Ggx::sample_visible`.
fn ggx_sample_visible(alpha: f32, wo: vec3<f32>, u1: f32, u2: f32) -> vec3<f32> {
    let wh = normalize_glam(vec3<f32>(alpha * wo.x, alpha * wo.y, wo.z));
    let phi = 2.0 * PI * u1;
    let z = (1.0 - u2) * (1.0 + wh.z) - wh.z;
    let sin_t = sqrt(clamp(1.0 - z * z, 0.0, 1.0));
    let h = vec3<f32>(sin_t * cos(phi), sin_t * sin(phi), z) + wh;
    let m = normalize_or_zero(vec3<f32>(alpha * h.x, alpha * h.y, max(h.z, 0.0)));
    if (all(m == vec3<f32>(0.0))) {
        return vec3<f32>(0.0, 0.0, 1.0);
    }
    return m;
}

/// `Ggx::pdf_visible`.
fn ggx_pdf_visible(alpha: f32, wo: vec3<f32>, m: vec3<f32>) -> f32 {
    let c = dot(wo, m);
    if (!(c > 0.0) || !(wo.z > 0.0)) {
        return 0.0;
    }
    return ggx_g1(alpha, wo) * c * ggx_d(alpha, m) / wo.z;
}

fn conductor_fresnel(m: GpuMaterial, c: f32) -> vec3<f32> {
    return select(m.color, schlick(m.color, clamp(c, 0.0, 1.0)), m.kind == MAT_METAL);
}

/// `microfacet::fresnel_at`.
fn fresnel_at(cos_i: f32, eta: f32) -> f32 {
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i);
    if (sin2_t >= 1.0) {
        return 1.0;
    }
    return fresnel_dielectric(cos_i, sqrt(1.0 - sin2_t), eta);
}

/// `microfacet::dielectric_half`: the generalized half vector (xyz) and
/// η_t/η_i (w); w = 0 when no microfacet connects the pair.
fn dielectric_half(lo: vec3<f32>, li: vec3<f32>, eta: f32) -> vec4<f32> {
    if (li.z == 0.0) {
        return vec4<f32>(0.0);
    }
    let etap = select(1.0 / eta, 1.0, li.z > 0.0);
    var m = normalize_or_zero(li * etap + lo);
    if (all(m == vec3<f32>(0.0))) {
        return vec4<f32>(0.0);
    }
    if (m.z < 0.0) {
        m = -m;
    }
    if (dot(m, li) * li.z < 0.0 || dot(m, lo) < 0.0) {
        return vec4<f32>(0.0);
    }
    return vec4<f32>(m, etap);
}

/// `bsdf::eval` of a rough material (`m.alpha > 0`).
fn microfacet_eval(m: GpuMaterial, s: Surface, wo: vec3<f32>, wi: vec3<f32>) -> vec3<f32> {
    let f = frame_for(s, wo);
    if (!f.ok) {
        return vec3<f32>(0.0);
    }
    let lo = to_local(f, wo);
    let li = to_local(f, wi);
    if (m.kind != MAT_GLASS) {
        if (!(li.z > 0.0)) {
            return vec3<f32>(0.0);
        }
        let h = normalize_or_zero(lo + li);
        if (all(h == vec3<f32>(0.0))) {
            return vec3<f32>(0.0);
        }
        return conductor_fresnel(m, dot(lo, h)) * (ggx_d(m.alpha, h) * ggx_g2(m.alpha, lo, li) / (4.0 * lo.z * li.z));
    }
    let eta = select(m.param, 1.0 / m.param, s.front);
    let hm = dielectric_half(lo, li, eta);
    if (hm.w == 0.0) {
        return vec3<f32>(0.0);
    }
    let h = hm.xyz;
    let fr = fresnel_at(dot(lo, h), eta);
    let dg = ggx_d(m.alpha, h) * ggx_g2(m.alpha, lo, li);
    if (li.z > 0.0) {
        return vec3<f32>(dg * fr / abs(4.0 * lo.z * li.z));
    }
    let x = dot(li, h) + dot(lo, h) / hm.w;
    let denom = x * x * li.z * lo.z;
    if (denom == 0.0) {
        return vec3<f32>(0.0);
    }
    return m.color * (dg * (1.0 - fr) * abs(dot(li, h) * dot(lo, h) / denom));
}

/// `bsdf::pdf` of a rough material.
fn microfacet_pdf(m: GpuMaterial, s: Surface, wo: vec3<f32>, wi: vec3<f32>) -> f32 {
    let f = frame_for(s, wo);
    if (!f.ok) {
        return 0.0;
    }
    let lo = to_local(f, wo);
    let li = to_local(f, wi);
    if (m.kind != MAT_GLASS) {
        if (!(li.z > 0.0)) {
            return 0.0;
        }
        let h = normalize_or_zero(lo + li);
        if (all(h == vec3<f32>(0.0))) {
            return 0.0;
        }
        return ggx_pdf_visible(m.alpha, lo, h) / (4.0 * dot(lo, h));
    }
    let eta = select(m.param, 1.0 / m.param, s.front);
    let hm = dielectric_half(lo, li, eta);
    if (hm.w == 0.0) {
        return 0.0;
    }
    let h = hm.xyz;
    let r = fresnel_at(dot(lo, h), eta);
    if (li.z > 0.0) {
        return ggx_pdf_visible(m.alpha, lo, h) / (4.0 * dot(lo, h)) * r;
    }
    let x = dot(li, h) + dot(lo, h) / hm.w;
    if (x == 0.0) {
        return 0.0;
    }
    return ggx_pdf_visible(m.alpha, lo, h) * (abs(dot(li, h)) / (x * x)) * (1.0 - r);
}

/// `bsdf::sample` of a rough material: two numbers for a conductor, three
/// (lobe choice first) for a dielectric.
fn microfacet_sample(m: GpuMaterial, s: Surface, wo: vec3<f32>, rng: ptr<function, Rng>) -> BsdfSample {
    var uc = 0.0;
    if (m.kind == MAT_GLASS) {
        uc = next_1d(rng);
    }
    let u = next_2d(rng);
    return microfacet_sample_with(m, s, wo, uc, u);
}

/// `microfacet_sample` for given numbers (`uc` is read only for glass):
/// also pbr.wgsl's volume dielectric (`microfacet::dielectric_sample`).
fn microfacet_sample_with(m: GpuMaterial, s: Surface, wo: vec3<f32>, uc: f32, u: vec2<f32>) -> BsdfSample {
    var o: BsdfSample;
    o.ok = false;
    o.pdf = 0.0;
    o.eta = 1.0;
    o.flags = 0u;
    let f = frame_for(s, wo);
    if (!f.ok) {
        return o;
    }
    let lo = to_local(f, wo);
    let h = ggx_sample_visible(m.alpha, lo, u.x, u.y);
    let c = dot(lo, h);
    let pdf_m = ggx_pdf_visible(m.alpha, lo, h);
    var r = 1.0;
    var eta = 1.0;
    if (m.kind == MAT_GLASS) {
        eta = select(m.param, 1.0 / m.param, s.front);
        r = fresnel_at(c, eta);
    }
    if (uc < r) {
        let li = 2.0 * c * h - lo;
        if (!(li.z > 0.0)) {
            return o;
        }
        let wi = to_world(f, li);
        var pdf = pdf_m / (4.0 * c);
        var weight: vec3<f32>;
        if (m.kind == MAT_GLASS) {
            pdf = pdf * r;
            weight = vec3<f32>(ggx_g2(m.alpha, lo, li) / ggx_g1(m.alpha, lo));
        } else {
            weight = conductor_fresnel(m, c) * (ggx_g2(m.alpha, lo, li) / ggx_g1(m.alpha, lo));
        }
        o.wi = wi;
        o.pdf = pdf;
        o.weight = weight;
        o.ok = pdf > 0.0 && dot(wi, s.n_g) > 0.0;
        return o;
    }
    // Refraction through `h` (no total internal reflection here: r < 1).
    let cos_t = sqrt(max(1.0 - eta * eta * (1.0 - c * c), 0.0));
    let li = normalize_or_zero(-eta * lo + (eta * c - cos_t) * h);
    if (!(li.z < 0.0)) {
        return o;
    }
    let wi = to_world(f, li);
    let x = dot(li, h) + eta * c;
    let pdf = pdf_m * (abs(dot(li, h)) / (x * x)) * (1.0 - r);
    o.wi = wi;
    o.pdf = pdf;
    o.weight = m.color * (ggx_g2(m.alpha, lo, li) / ggx_g1(m.alpha, lo));
    o.eta = eta;
    o.flags = BSDF_TRANSMISSION;
    o.ok = pdf > 0.0 && dot(wi, s.n_g) < 0.0;
    return o;
}
