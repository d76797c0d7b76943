//! Rough conductors and dielectrics: the Trowbridge-Reitz (GGX)
//! microfacet distribution, height-correlated Smith masking-shadowing and
//! visible-normal sampling (Heitz 2018, in the spherical-cap form of Dupuy
//! & Benyoub 2023), as pbrt-v4's `TrowbridgeReitzDistribution`,
//! `ConductorBxDF` and `DielectricBxDF` and Mitsuba 3's `roughconductor` and
//! `roughdielectric`. The WGSL twin is `shaders/microfacet.wgsl` (composed
//! only into kernels of scenes with a rough material: `FeatureSet::microfacet`).
//!
//! Decisions:
//! - Single scattering, no multiple-scattering energy compensation (as
//!   Mitsuba 3's `roughconductor`/`roughdielectric` and pbrt-v4): a rough
//!   white mirror reflects its single-scattering albedo, below 1 and
//!   falling with roughness (about 0.95 at roughness 0.6 at normal
//!   incidence; `tests/bsdf_closed_form.rs` computes it by quadrature).
//!   Matching the independent reference exactly comes first.
//! - `α = roughness²` (glTF, Blender), at least [`MIN_ALPHA`].
//! - The local frame's z is the shading normal turned to the side of `wo`
//!   (an interpolated normal can face away from it near a silhouette): a
//!   rough BSDF always sees `wo` above its surface, and whether `wi` is
//!   reflected or transmitted is decided against that side; the medium `wo`
//!   is in comes from the geometric side (`SceneHit::front_face`).
//! - Radiance scaling across a refraction (`(η_i/η_t)²`) is not in `eval`
//!   or the sample weight (the path integrator applies it: [`super::bsdf`]).

use super::SceneHit;
use super::bsdf::{BsdfSample, fresnel_dielectric, schlick};
use crate::math::Vec3;
use std::f32::consts::PI;

/// The smallest GGX `α` used: `roughness²` below it (a positive roughness
/// under 1e-6) is taken as 1e-12. Lobes that narrow are a single direction
/// to f32 (whose direction resolution is about 6e-8 rad), and `α²` stays
/// far from f32's underflow, so `D` (at most `1/(π α²) ≈ 3e23`) stays
/// finite.
pub const MIN_ALPHA: f32 = 1e-12;

/// `x > 0`, false for NaN: what a density or cosine must be to be used.
#[inline]
fn positive(x: f32) -> bool {
    x > 0.0
}

/// `x < 0`, false for NaN.
#[inline]
fn negative(x: f32) -> bool {
    x < 0.0
}

/// The GGX `α` of `roughness` (> 0).
#[inline]
pub fn alpha_of(roughness: f32) -> f32 {
    (roughness * roughness).max(MIN_ALPHA)
}

/// An orthonormal frame whose z axis is `n` (glam's `any_orthonormal_pair`,
/// Duff et al. 2017, as the WGSL `orthonormal_pair`).
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    pub t: Vec3,
    pub b: Vec3,
    pub n: Vec3,
}

impl Frame {
    pub fn new(n: Vec3) -> Frame {
        let (t, b) = n.any_orthonormal_pair();
        Frame { t, b, n }
    }

    #[inline]
    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.t), v.dot(self.b), v.dot(self.n))
    }

    #[inline]
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.t * v.x + self.b * v.y + self.n * v.z
    }
}

/// The isotropic Trowbridge-Reitz (GGX) distribution of roughness `alpha`,
/// in a local frame whose z is the mean surface normal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ggx {
    pub alpha: f32,
}

impl Ggx {
    /// The distribution of microfacet normals `D(m)` (0 below the surface).
    /// Written as `1 / (π α² k²)` with `k = cos²θ (1 + tan²θ/α²)`: no `α⁴`
    /// (which underflows for tiny α), and `k²` overflowing far from the
    /// peak gives the right limit, 0.
    pub fn d(&self, m: Vec3) -> f32 {
        let cos2 = m.z * m.z;
        if !positive(m.z) {
            return 0.0;
        }
        let a2 = self.alpha * self.alpha;
        let tan2 = (m.x * m.x + m.y * m.y) / cos2;
        let k = cos2 * (1.0 + tan2 / a2);
        1.0 / (PI * a2 * (k * k))
    }

    /// Smith's `Λ(w) = (√(1 + α² tan²θ) − 1) / 2`, written so that it keeps
    /// its precision for small `α² tan²θ` and its limit at grazing angles
    /// (infinite at `cos θ = 0`).
    pub fn lambda(&self, w: Vec3) -> f32 {
        let a = self.alpha * self.alpha * ((w.x * w.x + w.y * w.y) / (w.z * w.z));
        if a > 1e30 {
            0.5 * a.sqrt()
        } else {
            a / (2.0 * ((1.0 + a).sqrt() + 1.0))
        }
    }

    /// Smith's masking `G1(w) = 1 / (1 + Λ(w))`.
    pub fn g1(&self, w: Vec3) -> f32 {
        1.0 / (1.0 + self.lambda(w))
    }

    /// Height-correlated masking-shadowing `G2 = 1 / (1 + Λ(wo) + Λ(wi))`.
    pub fn g2(&self, wo: Vec3, wi: Vec3) -> f32 {
        1.0 / (1.0 + self.lambda(wo) + self.lambda(wi))
    }

    /// A microfacet normal from the normals visible from `wo` (`wo.z > 0`),
    /// for uniform `u1, u2`: Dupuy & Benyoub 2023, "Sampling Visible GGX
    /// Normals with Spherical Caps" (the hemisphere configuration, then
    /// warped back). Density [`Ggx::pdf_visible`].
    pub fn sample_visible(&self, wo: Vec3, u1: f32, u2: f32) -> Vec3 {
        let wh = Vec3::new(self.alpha * wo.x, self.alpha * wo.y, wo.z).normalize();
        let phi = 2.0 * PI * u1;
        let z = (1.0 - u2) * (1.0 + wh.z) - wh.z;
        let sin_t = (1.0 - z * z).clamp(0.0, 1.0).sqrt();
        let h = Vec3::new(sin_t * phi.cos(), sin_t * phi.sin(), z) + wh;
        let m = Vec3::new(self.alpha * h.x, self.alpha * h.y, h.z.max(0.0));
        // `h` is 0 only for `c = −wh`, a set of measure zero.
        let m = m.normalize_or_zero();
        if m == Vec3::ZERO { Vec3::Z } else { m }
    }

    /// The density of [`Ggx::sample_visible`]: `G1(wo) max(0, wo·m) D(m) /
    /// wo.z`.
    pub fn pdf_visible(&self, wo: Vec3, m: Vec3) -> f32 {
        let c = wo.dot(m);
        if !positive(c) || !positive(wo.z) {
            return 0.0;
        }
        self.g1(wo) * c * self.d(m) / wo.z
    }
}

/// The shading frame of a rough BSDF at `hit` for `wo`: the shading normal
/// turned to `wo`'s side, or `None` when `wo` lies in its plane.
pub fn frame_for(hit: &SceneHit, wo: Vec3) -> Option<Frame> {
    let c = wo.dot(hit.n_shading);
    if c > 0.0 {
        Some(Frame::new(hit.n_shading))
    } else if c < 0.0 {
        Some(Frame::new(-hit.n_shading))
    } else {
        None
    }
}

/// The Fresnel term of a rough conductor at microfacet cosine `c`.
#[inline]
fn conductor_fresnel(reflectance: Vec3, fresnel: bool, c: f32) -> Vec3 {
    if fresnel {
        schlick(reflectance, c.clamp(0.0, 1.0))
    } else {
        reflectance
    }
}

/// The unpolarized Fresnel reflectance for a ray arriving at cosine `cos_i`
/// (≥ 0) from the medium of relative index `eta = η_i/η_t`; 1 under total
/// internal reflection.
pub fn fresnel_at(cos_i: f32, eta: f32) -> f32 {
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    fresnel_dielectric(cos_i, (1.0 - sin2_t).sqrt(), eta)
}

/// `η_i/η_t` at a dielectric of index `ior` for a ray from `wo`'s side.
#[inline]
fn eta_of(hit: &SceneHit, ior: f32) -> f32 {
    if hit.front_face { 1.0 / ior } else { ior }
}

/// `f(wo, wi)` of a rough conductor.
pub fn conductor_eval(g: Ggx, reflectance: Vec3, fresnel: bool, hit: &SceneHit, wo: Vec3, wi: Vec3) -> Vec3 {
    let Some(frame) = frame_for(hit, wo) else {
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
    conductor_fresnel(reflectance, fresnel, lo.dot(m)) * (g.d(m) * g.g2(lo, li) / (4.0 * lo.z * li.z))
}

/// The density of [`conductor_sample`] for `wi`: `D_wo(m) / (4 wo·m)`.
pub fn conductor_pdf(g: Ggx, hit: &SceneHit, wo: Vec3, wi: Vec3) -> f32 {
    let Some(frame) = frame_for(hit, wo) else {
        return 0.0;
    };
    let (lo, li) = (frame.to_local(wo), frame.to_local(wi));
    if !positive(li.z) {
        return 0.0;
    }
    let m = (lo + li).normalize_or_zero();
    if m == Vec3::ZERO {
        return 0.0;
    }
    g.pdf_visible(lo, m) / (4.0 * lo.dot(m))
}

/// A reflected direction from a rough conductor for uniform `u1, u2`: a
/// visible normal, `wo` mirrored about it. Weight `F · G2 / G1(wo)` (the
/// `f·cos/pdf` of this density, with `D` cancelled).
pub fn conductor_sample(
    g: Ggx,
    reflectance: Vec3,
    fresnel: bool,
    hit: &SceneHit,
    wo: Vec3,
    (u1, u2): (f32, f32),
) -> Option<BsdfSample> {
    let frame = frame_for(hit, wo)?;
    let lo = frame.to_local(wo);
    let m = g.sample_visible(lo, u1, u2);
    let c = lo.dot(m);
    let li = 2.0 * c * m - lo;
    if !positive(li.z) {
        return None;
    }
    let wi = frame.to_world(li);
    let pdf = g.pdf_visible(lo, m) / (4.0 * c);
    if !positive(pdf) || wi.dot(hit.n_geom) <= 0.0 {
        return None;
    }
    Some(BsdfSample {
        wi,
        weight: conductor_fresnel(reflectance, fresnel, c) * (g.g2(lo, li) / g.g1(lo)),
        pdf,
        delta: false,
        transmission: false,
        eta: 1.0,
    })
}

/// The generalized half vector of a rough dielectric for local `lo`
/// (above) and `li`, turned up, with `η_t/η_i` of the refraction (1 for a
/// reflection); `None` for a pair no microfacet connects (`li` in the
/// plane, or a back-facing microfacet).
fn dielectric_half(lo: Vec3, li: Vec3, eta: f32) -> Option<(Vec3, f32)> {
    if li.z == 0.0 {
        return None;
    }
    let etap = if li.z > 0.0 { 1.0 } else { 1.0 / eta };
    let m = (li * etap + lo).normalize_or_zero();
    if m == Vec3::ZERO {
        return None;
    }
    let m = if m.z < 0.0 { -m } else { m };
    if m.dot(li) * li.z < 0.0 || m.dot(lo) < 0.0 {
        return None;
    }
    Some((m, etap))
}

/// `f(wo, wi)` of a rough dielectric of index `ior` (Walter et al. 2007,
/// pbrt-v4's `DielectricBxDF::f`), transmission tinted by `tint`, without
/// the radiance factor `(η_i/η_t)²`.
pub fn dielectric_eval(g: Ggx, ior: f32, tint: Vec3, hit: &SceneHit, wo: Vec3, wi: Vec3) -> Vec3 {
    let Some(frame) = frame_for(hit, wo) else {
        return Vec3::ZERO;
    };
    let (lo, li) = (frame.to_local(wo), frame.to_local(wi));
    let eta = eta_of(hit, ior);
    let Some((m, etap)) = dielectric_half(lo, li, eta) else {
        return Vec3::ZERO;
    };
    let f = fresnel_at(lo.dot(m), eta);
    let dg = g.d(m) * g.g2(lo, li);
    if li.z > 0.0 {
        return Vec3::splat(dg * f / (4.0 * lo.z * li.z).abs());
    }
    let s = li.dot(m) + lo.dot(m) / etap;
    let denom = s * s * li.z * lo.z;
    if denom == 0.0 {
        return Vec3::ZERO;
    }
    tint * (dg * (1.0 - f) * (li.dot(m) * lo.dot(m) / denom).abs())
}

/// The density of [`dielectric_sample`] for `wi`.
pub fn dielectric_pdf(g: Ggx, ior: f32, hit: &SceneHit, wo: Vec3, wi: Vec3) -> f32 {
    let Some(frame) = frame_for(hit, wo) else {
        return 0.0;
    };
    let (lo, li) = (frame.to_local(wo), frame.to_local(wi));
    let eta = eta_of(hit, ior);
    let Some((m, etap)) = dielectric_half(lo, li, eta) else {
        return 0.0;
    };
    let r = fresnel_at(lo.dot(m), eta);
    if li.z > 0.0 {
        return g.pdf_visible(lo, m) / (4.0 * lo.dot(m)) * r;
    }
    let s = li.dot(m) + lo.dot(m) / etap;
    if s == 0.0 {
        return 0.0;
    }
    g.pdf_visible(lo, m) * (li.dot(m).abs() / (s * s)) * (1.0 - r)
}

/// A direction from a rough dielectric for uniform `uc, u1, u2`: a visible
/// normal (`u1, u2`), then reflection about it with probability `F` or
/// refraction through it (`uc`). Weight `G2 / G1(wo)` (times `tint` for a
/// transmission).
pub fn dielectric_sample(
    g: Ggx,
    ior: f32,
    tint: Vec3,
    hit: &SceneHit,
    wo: Vec3,
    uc: f32,
    (u1, u2): (f32, f32),
) -> Option<BsdfSample> {
    let frame = frame_for(hit, wo)?;
    let lo = frame.to_local(wo);
    let eta = eta_of(hit, ior);
    let m = g.sample_visible(lo, u1, u2);
    let c = lo.dot(m);
    let r = fresnel_at(c, eta);
    let pdf_m = g.pdf_visible(lo, m);
    if uc < r {
        let li = 2.0 * c * m - lo;
        if !positive(li.z) {
            return None;
        }
        let wi = frame.to_world(li);
        let pdf = pdf_m / (4.0 * c) * r;
        if !positive(pdf) || wi.dot(hit.n_geom) <= 0.0 {
            return None;
        }
        return Some(BsdfSample {
            wi,
            weight: Vec3::splat(g.g2(lo, li) / g.g1(lo)),
            pdf,
            delta: false,
            transmission: false,
            eta: 1.0,
        });
    }
    // Refraction through `m` (no total internal reflection here: `r < 1`).
    let cos_t = (1.0 - eta * eta * (1.0 - c * c)).max(0.0).sqrt();
    let li = (-eta * lo + (eta * c - cos_t) * m).normalize_or_zero();
    if !negative(li.z) {
        return None;
    }
    let wi = frame.to_world(li);
    let s = li.dot(m) + eta * c;
    let pdf = pdf_m * (li.dot(m).abs() / (s * s)) * (1.0 - r);
    if !positive(pdf) || wi.dot(hit.n_geom) >= 0.0 {
        return None;
    }
    Some(BsdfSample {
        wi,
        weight: tint * (g.g2(lo, li) / g.g1(lo)),
        pdf,
        delta: false,
        transmission: true,
        eta,
    })
}
