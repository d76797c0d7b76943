//! glTF 2.0's metallic-roughness BRDF (the specification's Appendix B),
//! [`Bsdf::Pbr`](crate::scene::Bsdf::Pbr): the twin of `shaders/pbr.wgsl`
//! (composed only into kernels of scenes with a pbr material:
//! `FeatureSet::pbr`; `pbr_none.wgsl`'s stand-ins otherwise).
//!
//! ```text
//! metal      = F_schlick(F0 = base_color, v·h) · D G2 / (4 |n·l| |n·v|)
//! dielectric = mix(base_color/π, D G2 / (4 |n·l| |n·v|), F_schlick(F0 = ((ior−1)/(ior+1))², v·h))
//! f          = mix(dielectric, metal, metallic)
//! ```
//!
//! with the GGX `D` and height-correlated Smith `G2` of [`super::microfacet`]
//! at `α = roughness²`. Schlick's Fresnel is linear in `F0`, so the two
//! specular terms are one, with `F0 = (1−metallic)·f0_ior + metallic·base`
//! ([`f0_mix`]), and the diffuse term is
//! `(1−metallic)(1 − F_schlick(f0_ior, v·h)) base/π`; with metallic 1 the
//! value is bit for bit that of the rough conductor with Schlick F0 = base
//! (`tests/bsdf_closed_form.rs`).
//!
//! Decisions:
//! - **Roughness 0** is not a delta lobe: `α` is [`mf::alpha_of`]'s, at
//!   least [`mf::MIN_ALPHA`] (1e-12), a lobe one f32 direction wide, which
//!   the visible-normal sampler finds and `D` (≤ 3e23) keeps finite. So a
//!   pbr surface is never delta ([`super::bsdf::is_delta`] is false): next
//!   events light its diffuse part, BSDF samples find the mirror image, and
//!   MIS weighs the two; Whitted lights it directly (as glossy) and does
//!   not follow its specular lobe.
//! - **Energy**: the specification's Fresnel mix weighs the diffuse lobe by
//!   `1 − F(v·h)` of the half vector of each pair of directions. That is
//!   not energy conserving at grazing view angles (the specular lobe then
//!   reflects up to `F(v·n) → 1` while the diffuse lobe's weight stays near
//!   `1 − F0`); kdray evaluates it as written, exactly as glTF viewers do,
//!   and does not compensate. A white furnace at normal incidence keeps
//!   below 1 (tests/bsdf_closed_form.rs measures where it does not).
//! - **Sampling**: a lobe mixture chosen by one random number: the
//!   specular lobe (GGX visible normals, as the rough conductor) with
//!   probability `s/(s+d)`, the cosine-weighted diffuse lobe otherwise,
//!   where `s = mean(F_schlick(F0_mix, n·v))` and
//!   `d = (1−metallic)(1 − F_schlick(f0_ior, n·v)) mean(base)` estimate the
//!   two lobes' albedos at `wo` (exact for F at the lobe's peak). The
//!   density is the mixture's ([`pdf`]); three random numbers always.
//! - The shading frame is the rough BSDFs' ([`mf::frame_for`]): the shading
//!   normal turned to `wo`'s side; both lobes reflect into its hemisphere
//!   only.

use super::SceneHit;
use super::bsdf::{BsdfSample, cosine_sample, schlick};
use super::microfacet::{self as mf, Ggx};
use crate::math::Vec3;
use std::f32::consts::FRAC_1_PI;

/// The parameters of a pbr BSDF as the shading code uses them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pbr {
    pub base_color: Vec3,
    pub metallic: f32,
    /// The GGX distribution (`α = roughness²`, at least `MIN_ALPHA`).
    pub ggx: Ggx,
    /// `((ior − 1)/(ior + 1))²`: the dielectric's reflectance at normal
    /// incidence (0.04 at ior 1.5).
    pub f0: f32,
}

impl Pbr {
    pub fn new(base_color: Vec3, metallic: f32, roughness: f32, ior: f32) -> Pbr {
        let r = (ior - 1.0) / (ior + 1.0);
        Pbr {
            base_color,
            metallic,
            ggx: Ggx {
                alpha: mf::alpha_of(roughness),
            },
            f0: r * r,
        }
    }
}

/// The specular lobe's Schlick F0: the dielectric's `f0` and the metal's
/// base colour mixed by `metallic` (exactly `base` at metallic 1).
#[inline]
pub fn f0_mix(p: &Pbr) -> Vec3 {
    Vec3::splat(p.f0) * (1.0 - p.metallic) + p.base_color * p.metallic
}

/// The diffuse lobe's weight at microfacet cosine `c` (clamped to [0, 1]):
/// `(1 − metallic)(1 − F_schlick(f0, c))`.
#[inline]
fn diffuse_weight(p: &Pbr, c: f32) -> f32 {
    (1.0 - p.metallic) * (1.0 - schlick(Vec3::splat(p.f0), c).x)
}

/// The probability of sampling the specular lobe for local `lo` (`lo.z >
/// 0`); `None` when neither lobe reflects anything.
fn specular_probability(p: &Pbr, lo: Vec3) -> Option<f32> {
    let c = lo.z.clamp(0.0, 1.0);
    let s = channel_mean(schlick(f0_mix(p), c));
    let d = diffuse_weight(p, c) * channel_mean(p.base_color);
    (s + d > 0.0).then(|| s / (s + d))
}

/// `x > 0`, false for NaN.
#[inline]
fn positive(x: f32) -> bool {
    x > 0.0
}

#[inline]
fn channel_mean(c: Vec3) -> f32 {
    (c.x + c.y + c.z) / 3.0
}

/// `f(wo, wi)`.
pub fn eval(p: &Pbr, hit: &SceneHit, wo: Vec3, wi: Vec3) -> Vec3 {
    let Some(frame) = mf::frame_for(hit, wo) else {
        return Vec3::ZERO;
    };
    let (lo, li) = (frame.to_local(wo), frame.to_local(wi));
    if !positive(li.z) {
        return Vec3::ZERO;
    }
    let m = (lo + li).normalize_or_zero();
    if m == Vec3::ZERO {
        return Vec3::ZERO;
    }
    let c = lo.dot(m).clamp(0.0, 1.0);
    let g = p.ggx;
    let spec = schlick(f0_mix(p), c) * (g.d(m) * g.g2(lo, li) / (4.0 * lo.z * li.z));
    spec + p.base_color * (diffuse_weight(p, c) * FRAC_1_PI)
}

/// The density of [`sample`]: the mixture of the visible-normal reflection
/// density and the cosine density.
pub fn pdf(p: &Pbr, hit: &SceneHit, wo: Vec3, wi: Vec3) -> f32 {
    let Some(frame) = mf::frame_for(hit, wo) else {
        return 0.0;
    };
    let (lo, li) = (frame.to_local(wo), frame.to_local(wi));
    if !positive(li.z) {
        return 0.0;
    }
    let Some(p_s) = specular_probability(p, lo) else {
        return 0.0;
    };
    let m = (lo + li).normalize_or_zero();
    let spec = if m == Vec3::ZERO {
        0.0
    } else {
        p.ggx.pdf_visible(lo, m) / (4.0 * lo.dot(m))
    };
    p_s * spec + (1.0 - p_s) * (li.z * FRAC_1_PI)
}

/// A direction for uniform `uc` (the lobe choice) and `(u1, u2)` (the
/// direction within the lobe). Weight `f·cos/pdf` with the mixture's
/// density.
pub fn sample(p: &Pbr, hit: &SceneHit, wo: Vec3, uc: f32, (u1, u2): (f32, f32)) -> Option<BsdfSample> {
    let frame = mf::frame_for(hit, wo)?;
    let lo = frame.to_local(wo);
    let p_s = specular_probability(p, lo)?;
    let wi = if uc < p_s {
        let m = p.ggx.sample_visible(lo, u1, u2);
        let li = 2.0 * lo.dot(m) * m - lo;
        if !positive(li.z) {
            return None;
        }
        frame.to_world(li)
    } else {
        cosine_sample(frame.n, u1, u2)
    };
    let pdf = pdf(p, hit, wo, wi);
    if !positive(pdf) || wi.dot(hit.n_geom) <= 0.0 {
        return None;
    }
    let cos = frame.n.dot(wi);
    Some(BsdfSample {
        wi,
        weight: eval(p, hit, wo, wi) * (cos / pdf),
        pdf,
        delta: false,
        transmission: false,
        eta: 1.0,
    })
}
