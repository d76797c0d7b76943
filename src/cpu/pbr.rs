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
//!   normal turned to `wo`'s side; the specular and diffuse lobes reflect
//!   into its hemisphere only.
//!
//! **Transmission** (`KHR_materials_transmission` with `KHR_materials_ior`,
//! [`Pbr::transmission`] = T): the dielectric is
//! `fresnel_mix(ior, base = mix(diffuse_brdf, specular_btdf(α)·base_color, T),
//! layer = specular_brdf(α))`, as the extension writes it:
//! - **Thin-walled** (no `KHR_materials_volume`, or thickness 0; the
//!   default): `specular_btdf` is the specular reflection lobe with `wi`
//!   mirrored through the surface plane, `wi' = (x, y, −z)` in the local
//!   frame (no bending): `f(wo, wi) = (1−metallic)(1 − F_schlick(f0, v·h'))
//!   T base D(h') G2(wo, wi') / (4 |n·wi| n·wo)`, `h'` the half vector of
//!   `wo` and `wi'`. So the reflection plus transmission of a white
//!   surface at α → 0 is `F + (1−F) = 1` per direction
//!   (tests/bsdf_closed_form.rs), and a ray through a thin slab goes on
//!   undeviated with weight `(1−F) base`.
//! - **Volume** (thickness > 0): the share `(1−metallic) T` of the
//!   material is the refracting rough dielectric of
//!   [`mf::dielectric_eval`] (rough glass: exact Fresnel of `ior`, tinted
//!   by `base_color`), the rest the opaque pbr BSDF above with its
//!   dielectric weighted by `1 − T`: at T = 1, metallic 0 the material is
//!   rough glass exactly. Its Fresnel is the dielectric's own, not
//!   Schlick's; `attenuationColor`/`attenuationDistance` are not applied
//!   (the glTF loader warns).
//! - Sampling: a lobe mixture over specular reflection, diffuse, thin
//!   transmission and the volume's rough dielectric with the albedo
//!   estimates `s`, `d = (1−metallic)(1−F)(1−T) mean(base)`,
//!   `t = (1−metallic)(1−F) T mean(base)` (thin) and `g = (1−metallic) T
//!   (F + (1−F) mean(base))` (volume), `F = F_schlick(f0, n·v)`; the
//!   volume lobe's own reflect-or-refract choice reuses the lobe choice's
//!   number, rescaled. Still three random numbers.
//! - Shadow rays: a transmissive pbr surface occludes them, as glass does
//!   without `shadows_through_glass` (next events through it are 0; BSDF
//!   sampling finds the light beyond it, and next events light it from
//!   below: [`super::bsdf::has_transmission`]).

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
    /// `KHR_materials_transmission`'s factor in [0, 1]: the share of the
    /// dielectric's Fresnel remainder that is transmitted (the rest is
    /// the Lambertian lobe).
    pub transmission: f32,
    /// No `KHR_materials_volume` (or thickness 0): the transmitted
    /// direction is the specular reflection mirrored through the surface
    /// plane (no bending). `false`: the refracting rough dielectric.
    pub thin_walled: bool,
    /// The index of refraction (the volume's rough dielectric).
    pub ior: f32,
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
            transmission: 0.0,
            thin_walled: true,
            ior,
        }
    }

    /// `self` with `KHR_materials_transmission`'s factor `transmission`,
    /// thin-walled or not.
    pub fn with_transmission(self, transmission: f32, thin_walled: bool) -> Pbr {
        Pbr {
            transmission,
            thin_walled,
            ..self
        }
    }

    /// The weight of the volume's rough dielectric lobe (0 when
    /// thin-walled or without transmission).
    #[inline]
    fn glass_weight(&self) -> f32 {
        if self.thin_walled {
            0.0
        } else {
            (1.0 - self.metallic) * self.transmission
        }
    }
}

/// The specular lobe's Schlick F0: the dielectric's `f0` and the metal's
/// base colour mixed by `metallic` (exactly `base` at metallic 1).
#[inline]
pub fn f0_mix(p: &Pbr) -> Vec3 {
    Vec3::splat(p.f0) * (1.0 - p.metallic) + p.base_color * p.metallic
}

/// The specular reflection lobe's Fresnel at microfacet cosine `c`:
/// `F_schlick(f0_mix)`, or with a volume's rough dielectric taking the
/// share `(1−metallic) T`, the metal's and the remaining dielectric's
/// Schlick terms weighted by `metallic` and `(1−metallic)(1−T)`.
#[inline]
fn spec_fresnel(p: &Pbr, c: f32) -> Vec3 {
    if p.glass_weight() == 0.0 {
        schlick(f0_mix(p), c)
    } else {
        schlick(p.base_color, c) * p.metallic
            + schlick(Vec3::splat(p.f0), c) * ((1.0 - p.metallic) * (1.0 - p.transmission))
    }
}

/// The diffuse lobe's weight at microfacet cosine `c` (clamped to [0, 1])
/// before the transmission split: `(1 − metallic)(1 − F_schlick(f0, c))`.
#[inline]
fn diffuse_weight(p: &Pbr, c: f32) -> f32 {
    (1.0 - p.metallic) * (1.0 - schlick(Vec3::splat(p.f0), c).x)
}

/// The probabilities of sampling the specular reflection, the thin
/// transmission, the volume's rough dielectric and the diffuse lobe for
/// local `lo` (`lo.z > 0`), each its estimate over their sum (the diffuse
/// one not `1 −` the others, which rounds below 0 when it is 0); `None`
/// when no lobe scatters anything.
fn lobe_probabilities(p: &Pbr, lo: Vec3) -> Option<(f32, f32, f32, f32)> {
    let c = lo.z.clamp(0.0, 1.0);
    let s = channel_mean(spec_fresnel(p, c));
    let w = diffuse_weight(p, c);
    let base = channel_mean(p.base_color);
    let d = w * (1.0 - p.transmission) * base;
    let t = if p.thin_walled { w * p.transmission * base } else { 0.0 };
    let f = schlick(Vec3::splat(p.f0), c).x;
    let g = p.glass_weight() * (f + (1.0 - f) * base);
    let sum = s + d + t + g;
    (sum > 0.0).then(|| (s / sum, t / sum, g / sum, d / sum))
}

/// `x > 0`, false for NaN.
#[inline]
fn positive(x: f32) -> bool {
    x > 0.0
}

/// `x < 0`, false for NaN.
#[inline]
fn negative(x: f32) -> bool {
    x < 0.0
}

#[inline]
fn channel_mean(c: Vec3) -> f32 {
    (c.x + c.y + c.z) / 3.0
}

/// `li` mirrored through the surface plane (local frame): the thin-walled
/// transmission's reflection partner.
#[inline]
fn mirrored(li: Vec3) -> Vec3 {
    Vec3::new(li.x, li.y, -li.z)
}

/// `f(wo, wi)`.
pub fn eval(p: &Pbr, hit: &SceneHit, wo: Vec3, wi: Vec3) -> Vec3 {
    let Some(frame) = mf::frame_for(hit, wo) else {
        return Vec3::ZERO;
    };
    let (lo, li) = (frame.to_local(wo), frame.to_local(wi));
    let gw = p.glass_weight();
    let glass = if gw > 0.0 {
        mf::dielectric_eval(p.ggx, p.ior, p.base_color, hit, wo, wi) * gw
    } else {
        Vec3::ZERO
    };
    let g = p.ggx;
    if positive(li.z) {
        let m = (lo + li).normalize_or_zero();
        if m == Vec3::ZERO {
            return glass;
        }
        let c = lo.dot(m).clamp(0.0, 1.0);
        let spec = spec_fresnel(p, c) * (g.d(m) * g.g2(lo, li) / (4.0 * lo.z * li.z));
        return spec + p.base_color * (diffuse_weight(p, c) * (1.0 - p.transmission) * FRAC_1_PI) + glass;
    }
    if !negative(li.z) {
        return Vec3::ZERO;
    }
    if !p.thin_walled || !positive(p.transmission) {
        return glass;
    }
    let lm = mirrored(li);
    let m = (lo + lm).normalize_or_zero();
    if m == Vec3::ZERO {
        return Vec3::ZERO;
    }
    let c = lo.dot(m).clamp(0.0, 1.0);
    p.base_color * (diffuse_weight(p, c) * p.transmission * (g.d(m) * g.g2(lo, lm) / (4.0 * lo.z * lm.z)))
}

/// The density of [`sample`]: the mixture of the visible-normal reflection
/// density, the cosine density, the mirrored visible-normal density of
/// the thin transmission and the rough dielectric's.
pub fn pdf(p: &Pbr, hit: &SceneHit, wo: Vec3, wi: Vec3) -> f32 {
    let Some(frame) = mf::frame_for(hit, wo) else {
        return 0.0;
    };
    let (lo, li) = (frame.to_local(wo), frame.to_local(wi));
    let Some((p_s, p_t, p_g, p_d)) = lobe_probabilities(p, lo) else {
        return 0.0;
    };
    let glass = if p_g > 0.0 {
        p_g * mf::dielectric_pdf(p.ggx, p.ior, hit, wo, wi)
    } else {
        0.0
    };
    if positive(li.z) {
        let m = (lo + li).normalize_or_zero();
        let spec = if m == Vec3::ZERO {
            0.0
        } else {
            p.ggx.pdf_visible(lo, m) / (4.0 * lo.dot(m))
        };
        return p_s * spec + p_d * (li.z * FRAC_1_PI) + glass;
    }
    if !negative(li.z) {
        return 0.0;
    }
    if !positive(p_t) {
        return glass;
    }
    let m = (lo + mirrored(li)).normalize_or_zero();
    if m == Vec3::ZERO {
        return 0.0;
    }
    p_t * (p.ggx.pdf_visible(lo, m) / (4.0 * lo.dot(m)))
}

/// A direction for uniform `uc` (the lobe choice; the volume's rough
/// dielectric reuses it, rescaled, for its own reflect-or-refract choice)
/// and `(u1, u2)` (the direction within the lobe). Weight `f·|cos|/pdf`
/// with the mixture's density.
pub fn sample(p: &Pbr, hit: &SceneHit, wo: Vec3, uc: f32, (u1, u2): (f32, f32)) -> Option<BsdfSample> {
    let frame = mf::frame_for(hit, wo)?;
    let lo = frame.to_local(wo);
    // The diffuse lobe takes `uc ≥ p_s + p_t + p_g`: `1 − p_d` to rounding
    // (a sliver of width ~1e-7 where the four do not sum to 1 exactly).
    let (p_s, p_t, p_g, _) = lobe_probabilities(p, lo)?;
    let (wi, transmission, eta) = if uc < p_s || uc < p_s + p_t {
        let m = p.ggx.sample_visible(lo, u1, u2);
        let li = 2.0 * lo.dot(m) * m - lo;
        if !positive(li.z) {
            return None;
        }
        if uc < p_s {
            (frame.to_world(li), false, 1.0)
        } else {
            (frame.to_world(mirrored(li)), true, 1.0)
        }
    } else if uc < p_s + p_t + p_g {
        let u = (uc - p_s - p_t) / p_g;
        let s = mf::dielectric_sample(p.ggx, p.ior, p.base_color, hit, wo, u, (u1, u2))?;
        (s.wi, s.transmission, s.eta)
    } else {
        (cosine_sample(frame.n, u1, u2), false, 1.0)
    };
    let pdf = pdf(p, hit, wo, wi);
    let geom = wi.dot(hit.n_geom);
    let side_ok = if transmission { negative(geom) } else { positive(geom) };
    if !positive(pdf) || !side_ok {
        return None;
    }
    let cos = frame.n.dot(wi).abs();
    Some(BsdfSample {
        wi,
        weight: eval(p, hit, wo, wi) * (cos / pdf),
        pdf,
        delta: false,
        transmission,
        eta,
    })
}
