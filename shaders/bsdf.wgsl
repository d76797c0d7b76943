// bsdf.wgsl — the BSDF seam, twin of src/cpu/bsdf.rs: every material
// answers `bsdf_eval`, `bsdf_pdf` and `bsdf_sample` here, and both
// integrators (main.wgsl's Whitted `camera_sample`, path.wgsl's
// `path_sample`) call only these and `bsdf_is_delta`. The same operations
// in the same order as the Rust code, the same random numbers
// (docs/transport.md).
//
// Directions point away from the surface: `wo` towards the previous vertex,
// `wi` towards the next; `s.n_s` (the shading normal, on the side of `wo`)
// is the shading frame. `bsdf_eval` is f(wo, wi) without the cosine. Delta
// BSDFs (smooth mirror, metal, glass) have no density: eval and pdf are 0,
// their samples carry the whole weight.
//
// No loops here (nothing to charge under the loop rule).

/// `BsdfSample::flags` bits.
const BSDF_DELTA: u32 = 1u;
const BSDF_TRANSMISSION: u32 = 2u;

/// `bsdf::BsdfSample`: `weight` = f·|cos θ_i|/pdf (a delta lobe's weight),
/// without the η² of a refraction (the path integrator applies it);
/// `eta` = η_i/η_t of a transmission (1 for reflection); `ok` false when
/// nothing was sampled.
struct BsdfSample {
    wi: vec3<f32>,
    pdf: f32,
    weight: vec3<f32>,
    eta: f32,
    flags: u32,
    ok: bool,
}

/// Average of the three channels (`path::weight`).
fn channel_mean(c: vec3<f32>) -> f32 {
    return (c.x + c.y + c.z) / 3.0;
}

/// glam's `normalize`: `v * (1 / |v|)`.
fn normalize_glam(v: vec3<f32>) -> vec3<f32> {
    return v * (1.0 / sqrt(dot(v, v)));
}

/// glam's `normalize_or_zero`.
fn normalize_or_zero(v: vec3<f32>) -> vec3<f32> {
    let rcp = 1.0 / sqrt(dot(v, v));
    if (rcp > 0.0 && rcp <= F32_MAX) {
        return v * rcp;
    }
    return vec3<f32>(0.0);
}

struct Basis {
    t: vec3<f32>,
    b: vec3<f32>,
}

/// glam's `any_orthonormal_pair` (Duff et al. 2017) for unit `n`, with
/// `f32::signum`'s sign (-1 for -0.0: the sign bit).
fn orthonormal_pair(n: vec3<f32>) -> Basis {
    let sign = select(1.0, -1.0, (bitcast<u32>(n.z) >> 31u) != 0u);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    var o: Basis;
    o.t = vec3<f32>(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
    o.b = vec3<f32>(b, sign + n.y * n.y * a, -n.y);
    return o;
}

/// `bsdf::cosine_sample`: a unit vector about `n`, density cos θ / π.
fn cosine_sample(n: vec3<f32>, u1: f32, u2: f32) -> vec3<f32> {
    let r = sqrt(u1);
    let phi = 2.0 * PI * u2;
    let tb = orthonormal_pair(n);
    let z = sqrt(max(1.0 - u1, 0.0));
    return normalize_glam(tb.t * (r * cos(phi)) + tb.b * (r * sin(phi)) + n * z);
}

fn reflect_dir(d: vec3<f32>, n: vec3<f32>) -> vec3<f32> {
    return d - 2.0 * dot(d, n) * n;
}

/// Schlick with tinted F0; `cos_i` already clamped to [0, 1].
fn schlick(f0: vec3<f32>, cos_i: f32) -> vec3<f32> {
    let m = 1.0 - cos_i;
    let m5 = (m * m) * (m * m) * m;
    return f0 + (vec3<f32>(1.0) - f0) * m5;
}

/// Unpolarized Fresnel reflectance of a smooth dielectric, `eta = n_i / n_t`.
fn fresnel_dielectric(cos_i: f32, cos_t: f32, eta: f32) -> f32 {
    let rs = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    // Both denominators are > 0: cos_i >= 0 (clamped) and cos_t > 0 (no
    // TIR here), so no division by zero; clamp as the reference does.
    return clamp(0.5 * (rs * rs + rp * rp), 0.0, 1.0);
}

/// A rough metal, mirror or glass (microfacet.wgsl).
fn is_rough(m: GpuMaterial) -> bool {
    return HAS_MICROFACET && m.alpha > 0.0 && !is_pbr(m);
}

/// glTF's metallic-roughness BRDF (pbr.wgsl; its alpha is never 0).
fn is_pbr(m: GpuMaterial) -> bool {
    return HAS_PBR && m.kind == MAT_PBR;
}

/// `bsdf::is_delta`: the material scatters only into discrete directions
/// (it is followed, never lit by next events).
fn bsdf_is_delta(m: GpuMaterial) -> bool {
    return !((HAS_DIFFUSE && m.kind == MAT_DIFFUSE) || (HAS_GLOSSY && m.kind == MAT_GLOSSY) || is_rough(m) || is_pbr(m));
}

/// `bsdf::has_transmission`: rough glass, a pbr material with
/// transmission (next events also light it from below).
fn bsdf_has_transmission(m: GpuMaterial) -> bool {
    return (is_rough(m) && m.kind == MAT_GLASS) || (HAS_PBR_TRANSMISSION && is_pbr(m) && m.specular.z != 0.0);
}

/// `bsdf::lit_cosine`: |cos θ_i| of a next event's direction when the
/// material scatters light from there (above the surface by both normals,
/// or below for one that transmits); 0 when it does not.
fn bsdf_lit_cosine(m: GpuMaterial, s: Surface, wi: vec3<f32>) -> f32 {
    let c = dot(s.n_s, wi);
    let g = dot(wi, s.n_g);
    if (c > 0.0 && g > 0.0) {
        return c;
    }
    if (c < 0.0 && g < 0.0 && bsdf_has_transmission(m)) {
        return -c;
    }
    return 0.0;
}

/// `bsdf::radiance_scale`: (η_i/η_t)² for light a rough glass transmits
/// from `wi` (path kernels), 1 otherwise.
fn bsdf_radiance_scale(m: GpuMaterial, s: Surface, wi: vec3<f32>) -> f32 {
    // A thin-walled pbr surface (specular.z > 0) does not bend light; a
    // volume's (specular.z < 0) refracts.
    let thin = is_pbr(m) && m.specular.z > 0.0;
    if (bsdf_has_transmission(m) && !thin && dot(wi, s.n_g) < 0.0) {
        let eta = select(m.param, 1.0 / m.param, s.front);
        return eta * eta;
    }
    return 1.0;
}

/// `bsdf::eval`: f(wo, wi) (0 for delta materials).
fn bsdf_eval(m: GpuMaterial, s: Surface, wo: vec3<f32>, wi: vec3<f32>) -> vec3<f32> {
    if (is_pbr(m)) {
        return pbr_eval(m, s, wo, wi);
    }
    if (is_rough(m)) {
        return microfacet_eval(m, s, wo, wi);
    }
    let n = s.n_s;
    // Delta: no density; diffuse and glossy reflect into the shading
    // normal's hemisphere only.
    if (bsdf_is_delta(m) || dot(n, wi) <= 0.0) {
        return vec3<f32>(0.0);
    }
    var f = m.color * INV_PI;
    if (HAS_GLOSSY && m.kind == MAT_GLOSSY) {
        // normalize_or_zero(wi + wo), as the reference.
        let hv = wi + wo;
        let len2 = dot(hv, hv);
        let c = select(0.0, dot(n, hv * inverseSqrt(max(len2, 1e-30))), len2 > 0.0);
        if (c > 0.0) {
            f += m.specular * (blinn_phong_norm(m.param) * pow(c, m.param));
        }
    }
    return f;
}

/// `bsdf::blinn_phong_norm`: the exact normalization of `c·cos^n θ_h`
/// (albedo 1 at normal incidence).
fn blinn_phong_norm(n: f32) -> f32 {
    return (n + 2.0) * (n + 4.0) / (8.0 * PI * (exp2(-0.5 * n) + n));
}

/// `bsdf::plausible`: a glossy material whose albedo + specular exceeds 1
/// divided by its largest channel sum (no surface reflects more than it
/// receives). Path kernels only (Whitted keeps the values).
fn plausible(m_in: GpuMaterial) -> GpuMaterial {
    var m = m_in;
    if (HAS_GLOSSY && m.kind == MAT_GLOSSY) {
        let t = m.color + m.specular;
        let s = max(t.x, max(t.y, t.z));
        if (s > 1.0) {
            m.color = m.color / s;
            m.specular = m.specular / s;
        }
    }
    return m;
}

/// `bsdf::lobe_split`: the probabilities of sampling the diffuse and the
/// Blinn-Phong lobe; `ok` false when the material reflects nothing (or is
/// not diffuse or glossy).
struct Lobes {
    p_d: f32,
    p_s: f32,
    exponent: f32,
    ok: bool,
}

fn lobe_split(m: GpuMaterial) -> Lobes {
    var o: Lobes;
    o.ok = false;
    if (HAS_DIFFUSE && m.kind == MAT_DIFFUSE) {
        o.ok = channel_mean(m.color) > 0.0;
        o.p_d = 1.0;
    } else if (HAS_GLOSSY && m.kind == MAT_GLOSSY) {
        let d = channel_mean(m.color);
        let s = channel_mean(m.specular);
        if (d + s > 0.0) {
            o.ok = true;
            o.p_d = d / (d + s);
            o.p_s = s / (d + s);
            o.exponent = m.param;
        }
    }
    return o;
}

/// `bsdf::pdf`: the solid-angle density with which `bsdf_sample` returns
/// `wi`.
fn bsdf_pdf(m: GpuMaterial, s: Surface, wo: vec3<f32>, wi: vec3<f32>) -> f32 {
    if (is_pbr(m)) {
        return pbr_pdf(m, s, wo, wi);
    }
    if (is_rough(m)) {
        return microfacet_pdf(m, s, wo, wi);
    }
    let n = s.n_s;
    let lobes = lobe_split(m);
    if (!lobes.ok) {
        return 0.0;
    }
    let c = dot(n, wi);
    if (c <= 0.0) {
        return 0.0;
    }
    var pdf = lobes.p_d * c * INV_PI;
    if (lobes.p_s > 0.0) {
        let h = normalize_or_zero(wi + wo);
        let cos_h = dot(n, h);
        let wo_h = dot(wo, h);
        if (cos_h > 0.0 && wo_h > 0.0) {
            pdf += lobes.p_s * (lobes.exponent + 1.0) / (2.0 * PI) * pow(cos_h, lobes.exponent) / (4.0 * wo_h);
        }
    }
    return pdf;
}

struct Sampled {
    dir: vec3<f32>,
    ok: bool,
}

/// `bsdf::sample_lobes`: a direction from a diffuse/glossy material's
/// density.
fn sample_lobes(m: GpuMaterial, n: vec3<f32>, wo: vec3<f32>, u0: f32, u1: f32, u2: f32) -> Sampled {
    var o: Sampled;
    o.ok = false;
    let lobes = lobe_split(m);
    if (!lobes.ok) {
        return o;
    }
    if (u0 < lobes.p_d) {
        o.dir = cosine_sample(n, u1, u2);
        o.ok = true;
        return o;
    }
    // Blinn-Phong half vector: cos θ_h = u1^(1/(n+1)).
    let cos_h = pow(u1, 1.0 / (lobes.exponent + 1.0));
    let sin_h = sqrt(max(1.0 - cos_h * cos_h, 0.0));
    let phi = 2.0 * PI * u2;
    let tb = orthonormal_pair(n);
    let h = normalize_glam(tb.t * (sin_h * cos(phi)) + tb.b * (sin_h * sin(phi)) + n * cos_h);
    // A half vector facing away from `wo`: no sample (`bsdf::sample_lobes`).
    let wi = 2.0 * dot(wo, h) * h - wo;
    o.dir = wi;
    o.ok = dot(wo, h) > 0.0 && dot(n, wi) > 0.0;
    return o;
}

/// `bsdf::sample`: a direction for the incoming `wo`, drawing three numbers
/// for diffuse, glossy (always; path kernels only: Whitted never samples
/// them) and rough glass, two for a rough mirror or metal, one for smooth
/// glass (not under total internal reflection), none for a smooth mirror or
/// metal. `ok` false when nothing is scattered there or the
/// direction would leave on the wrong side of the geometric surface.
fn bsdf_sample(m: GpuMaterial, s: Surface, wo: vec3<f32>, rng: ptr<function, Rng>) -> BsdfSample {
    var o: BsdfSample;
    o.ok = false;
    o.pdf = 1.0;
    o.eta = 1.0;
    o.flags = BSDF_DELTA;
    let n = s.n_s;
    let d = -wo;
    if (is_pbr(m)) {
        if (!HAS_PATH) {
            return o;
        }
        return pbr_sample(m, s, wo, rng);
    }
    if (is_rough(m)) {
        if (!HAS_PATH) {
            return o;
        }
        return microfacet_sample(m, s, wo, rng);
    }
    if (!bsdf_is_delta(m)) {
        if (!HAS_PATH) {
            return o;
        }
        let u0 = next_1d(rng);
        let u12 = next_2d(rng);
        let lobe = sample_lobes(m, n, wo, u0, u12.x, u12.y);
        if (!lobe.ok) {
            return o;
        }
        let wi = lobe.dir;
        let pdf = bsdf_pdf(m, s, wo, wi);
        if (!(pdf > 0.0) || dot(wi, s.n_g) <= 0.0) {
            return o;
        }
        o.wi = wi;
        o.pdf = pdf;
        o.weight = bsdf_eval(m, s, wo, wi) * (dot(n, wi) / pdf);
        o.flags = 0u;
        o.ok = true;
        return o;
    }
    let cos_i = clamp(-dot(d, n), 0.0, 1.0);
    if ((HAS_METAL && m.kind == MAT_METAL) || (HAS_MIRROR && m.kind == MAT_MIRROR)) {
        let r = reflect_dir(d, n);
        o.wi = r;
        o.weight = select(m.color, schlick(m.color, cos_i), m.kind == MAT_METAL);
        o.ok = dot(r, s.n_g) > 0.0;
        return o;
    }
    if (HAS_GLASS && m.kind == MAT_GLASS) {
        // `bsdf::smooth_dielectric`: total internal reflection
        // (sin2_t >= 1) draws no number.
        let eta = select(m.param, 1.0 / m.param, s.front);
        let sin2_t = eta * eta * (1.0 - cos_i * cos_i);
        if (sin2_t < 1.0) {
            let cos_t = sqrt(1.0 - sin2_t);
            let f = fresnel_dielectric(cos_i, cos_t, eta);
            if (next_1d(rng) >= f) {
                let t = eta * d + (eta * cos_i - cos_t) * n;
                o.wi = normalize_glam(t);
                o.weight = m.color;
                o.eta = eta;
                o.flags = BSDF_DELTA | BSDF_TRANSMISSION;
                o.ok = dot(t, s.n_g) < 0.0;
                return o;
            }
        }
        let r = reflect_dir(d, n);
        o.wi = r;
        o.weight = vec3<f32>(1.0);
        o.ok = dot(r, s.n_g) > 0.0;
    }
    return o;
}

/// `bsdf::albedo`: the material's colour regardless of light and view, in
/// [0, 1] (diffuse: albedo; glossy: albedo + specular; metal, mirror:
/// reflectance; glass: tint), for the AOV kernel (aov.wgsl).
fn bsdf_albedo(m: GpuMaterial) -> vec3<f32> {
    // `color` is also a pbr material's base colour (MAT_PBR).
    var c = m.color;
    if (HAS_GLOSSY && m.kind == MAT_GLOSSY) {
        c = m.color + m.specular;
    }
    return clamp(c, vec3<f32>(0.0), vec3<f32>(1.0));
}
