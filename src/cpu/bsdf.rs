//! The BSDF seam of the CPU renderer: every material answers [`eval`],
//! [`pdf`] and [`sample`] here (the interface of pbrt-v4's `BxDF` and
//! Mitsuba 3's `BSDF`), and both integrators (Whitted in `mod.rs`, the path
//! integrator in `path.rs`) call only these and [`is_delta`]; neither names
//! a material kind. The WGSL twin is `shaders/bsdf.wgsl`: the same
//! functions under the same names, the same operations in the same order,
//! the same random numbers.
//!
//! Conventions: directions are world-space unit vectors pointing away from
//! the surface, `wo` towards the previous vertex (the camera side), `wi`
//! towards the next; the shading frame is the hit's shading normal `n`
//! (on the side of `wo`, [`SceneHit::n_shading`]). `eval` is the BSDF value
//! `f(wo, wi)` without the cosine; `pdf` the solid-angle density with which
//! `sample` returns `wi`. A delta BSDF (smooth mirror, metal and glass)
//! has no density: its `eval` and `pdf` are 0 and its samples carry the
//! whole weight.

use super::SceneHit;
use super::microfacet::{self as mf, Ggx};
use super::pbr;
use crate::math::Vec3;
use crate::rng::SampleStream;
use crate::scene::Bsdf;
use std::f32::consts::{FRAC_1_PI, PI};

/// A direction sampled from a BSDF ([`sample`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BsdfSample {
    /// The new direction (unit, away from the surface).
    pub wi: Vec3,
    /// `f · |cos θ_i| / pdf` (for a delta lobe: the lobe's weight, e.g. the
    /// Fresnel reflectance already accounted for by the choice). Radiance
    /// scaling across a refraction (`eta²`) is not in it: the path
    /// integrator applies it, Whitted does not.
    pub weight: Vec3,
    /// The solid-angle density of `wi` (1 for a delta lobe, where it is
    /// not a density and only [`BsdfSample::delta`] matters).
    pub pdf: f32,
    /// The sample came from a delta lobe: no other strategy could have
    /// found `wi`, so emission it finds counts in full.
    pub delta: bool,
    /// `wi` crosses the surface (refraction): the new ray starts on the
    /// far side.
    pub transmission: bool,
    /// `η_i/η_t` of a transmission (the medium `wo` is in over the one
    /// `wi` goes into); 1 for reflection.
    pub eta: f32,
}

/// True when `b` scatters only into discrete directions (smooth mirror,
/// metal, glass): it cannot be lit by next events, only followed.
#[inline]
pub fn is_delta(b: &Bsdf) -> bool {
    match *b {
        Bsdf::Metal { roughness, .. } | Bsdf::Glass { roughness, .. } => roughness == 0.0,
        Bsdf::Diffuse { .. } | Bsdf::Glossy { .. } | Bsdf::Pbr { .. } => false,
    }
}

/// True when `b` scatters light through the surface into directions with a
/// density (rough glass, a pbr material with transmission): next events
/// then also sample lights on the far side ([`lit_cosine`]).
#[inline]
pub fn has_transmission(b: &Bsdf) -> bool {
    match *b {
        Bsdf::Glass { roughness, .. } => roughness > 0.0,
        Bsdf::Pbr { transmission, .. } => transmission > 0.0,
        _ => false,
    }
}

/// The GGX distribution of a rough metal or glass (`None` for every other
/// BSDF, smooth ones included).
#[inline]
fn ggx_of(b: &Bsdf) -> Option<Ggx> {
    match *b {
        Bsdf::Metal { roughness, .. } | Bsdf::Glass { roughness, .. } if roughness > 0.0 => Some(Ggx {
            alpha: mf::alpha_of(roughness),
        }),
        _ => None,
    }
}

/// `|cos θ_i|` of a next event's direction `wi` at `hit` when `b` scatters
/// light arriving from there: above the surface (by the shading normal and
/// the geometric one alike, so the two never disagree near a smooth-shaded
/// terminator), or below it for a BSDF that transmits. `None` otherwise.
#[inline]
pub fn lit_cosine(b: &Bsdf, hit: &SceneHit, wi: Vec3) -> Option<f32> {
    let cos = hit.n_shading.dot(wi);
    let geom = wi.dot(hit.n_geom);
    if cos > 0.0 && geom > 0.0 {
        Some(cos)
    } else if cos < 0.0 && geom < 0.0 && has_transmission(b) {
        Some(-cos)
    } else {
        None
    }
}

/// The path integrator's radiance factor `(η_i/η_t)²` for light that `b`
/// transmits from `wi` to `wo` (1 for reflection and for BSDFs that do not
/// transmit). Whitted leaves it out, as for smooth glass.
#[inline]
pub fn radiance_scale(b: &Bsdf, hit: &SceneHit, wi: Vec3) -> f32 {
    match *b {
        Bsdf::Glass { ior, roughness, .. } if roughness > 0.0 && wi.dot(hit.n_geom) < 0.0 => {
            let eta = if hit.front_face { 1.0 / ior } else { ior };
            eta * eta
        }
        // A thin-walled surface does not bend light (η 1); a volume's rough
        // dielectric does.
        Bsdf::Pbr {
            ior,
            transmission,
            thin_walled: false,
            ..
        } if transmission > 0.0 && wi.dot(hit.n_geom) < 0.0 => {
            let eta = if hit.front_face { 1.0 / ior } else { ior };
            eta * eta
        }
        _ => 1.0,
    }
}

/// Average of the three channels (the weight of a colour for choosing a
/// lobe, as [`crate::lights::weight`]).
#[inline]
fn channel_mean(c: Vec3) -> f32 {
    (c.x + c.y + c.z) / 3.0
}

/// `f(wo, wi)` of `b` at `hit` (0 for delta BSDFs and for directions it
/// does not scatter into: a diffuse or glossy BSDF reflects into the
/// shading normal's hemisphere only).
pub fn eval(b: &Bsdf, hit: &SceneHit, wo: Vec3, wi: Vec3) -> Vec3 {
    let n = hit.n_shading;
    if matches!(b, Bsdf::Diffuse { .. } | Bsdf::Glossy { .. }) && n.dot(wi) <= 0.0 {
        return Vec3::ZERO;
    }
    match *b {
        Bsdf::Diffuse { albedo } => albedo * FRAC_1_PI,
        Bsdf::Glossy {
            albedo,
            specular,
            exponent,
        } => {
            let h = (wi + wo).normalize_or_zero();
            let cos_h = n.dot(h).max(0.0);
            albedo * FRAC_1_PI + specular * (blinn_phong_norm(exponent) * cos_h.powf(exponent))
        }
        Bsdf::Metal {
            reflectance,
            fresnel,
            roughness,
        } if roughness > 0.0 => mf::conductor_eval(
            Ggx {
                alpha: mf::alpha_of(roughness),
            },
            reflectance,
            fresnel,
            hit,
            wo,
            wi,
        ),
        Bsdf::Glass { ior, tint, roughness } if roughness > 0.0 => mf::dielectric_eval(
            Ggx {
                alpha: mf::alpha_of(roughness),
            },
            ior,
            tint,
            hit,
            wo,
            wi,
        ),
        Bsdf::Metal { .. } | Bsdf::Glass { .. } => Vec3::ZERO,
        Bsdf::Pbr { .. } => pbr::eval(&pbr_of(b), hit, wo, wi),
    }
}

/// The shading parameters of a [`Bsdf::Pbr`] (`b` must be one).
#[inline]
fn pbr_of(b: &Bsdf) -> pbr::Pbr {
    match *b {
        Bsdf::Pbr {
            base_color,
            metallic,
            roughness,
            ior,
            transmission,
            thin_walled,
        } => pbr::Pbr::new(base_color, metallic, roughness, ior).with_transmission(transmission, thin_walled),
        _ => unreachable!("pbr_of of {b:?}"),
    }
}

/// The exact normalization of the Blinn-Phong lobe `c·cos^n θ_h`:
/// `c = (n+2)(n+4) / (8π (2^(−n/2) + n))` makes its albedo at normal
/// incidence exactly 1 (Giesen 2009, "Derivation of Phong and Blinn-Phong
/// BRDF normalization factors"; `tests/bsdf_closed_form.rs` checks it by
/// quadrature of the lobe's definition). The common `(n+8)/(8π)` is an
/// approximation that lets up to 7.5 % more out than comes in (1.075 at
/// n = 10). At n = 0 it is the Lambertian `1/π`.
#[inline]
pub fn blinn_phong_norm(n: f32) -> f32 {
    (n + 2.0) * (n + 4.0) / (8.0 * PI * ((-0.5 * n).exp2() + n))
}

/// How a diffuse or glossy BSDF splits its sampling between the diffuse
/// lobe and the Blinn-Phong lobe: by their albedo and specular weights
/// (`None` when it reflects nothing, or is delta).
fn lobe_split(b: &Bsdf) -> Option<(f32, f32, f32)> {
    match *b {
        Bsdf::Diffuse { albedo } => (channel_mean(albedo) > 0.0).then_some((1.0, 0.0, 0.0)),
        Bsdf::Glossy {
            albedo,
            specular,
            exponent,
        } => {
            let (d, s) = (channel_mean(albedo), channel_mean(specular));
            (d + s > 0.0).then(|| (d / (d + s), s / (d + s), exponent))
        }
        _ => None,
    }
}

/// The solid-angle density with which [`sample`] returns `wi`.
pub fn pdf(b: &Bsdf, hit: &SceneHit, wo: Vec3, wi: Vec3) -> f32 {
    if let Bsdf::Pbr { .. } = b {
        return pbr::pdf(&pbr_of(b), hit, wo, wi);
    }
    if let Some(g) = ggx_of(b) {
        return match *b {
            Bsdf::Glass { ior, .. } => mf::dielectric_pdf(g, ior, hit, wo, wi),
            _ => mf::conductor_pdf(g, hit, wo, wi),
        };
    }
    let n = hit.n_shading;
    let Some((p_d, p_s, exponent)) = lobe_split(b) else {
        return 0.0;
    };
    let cos = n.dot(wi);
    if cos <= 0.0 {
        return 0.0;
    }
    let mut pdf = p_d * cos * FRAC_1_PI;
    if p_s > 0.0 {
        let h = (wi + wo).normalize_or_zero();
        let cos_h = n.dot(h);
        let wo_h = wo.dot(h);
        if cos_h > 0.0 && wo_h > 0.0 {
            pdf += p_s * (exponent + 1.0) / (2.0 * PI) * cos_h.powf(exponent) / (4.0 * wo_h);
        }
    }
    pdf
}

/// A direction from `b` at `hit` for the incoming ray `wo`, drawing its
/// random numbers from `rng`: three for diffuse, glossy, pbr and rough glass
/// (always), two for a rough mirror or metal, one for smooth glass (not
/// under total internal reflection), none for a smooth mirror or metal. `None` when the BSDF scatters nothing there, or the direction
/// would leave on the wrong side of the geometric surface (a shading
/// normal far from the geometric one).
pub fn sample(b: &Bsdf, hit: &SceneHit, wo: Vec3, rng: &mut SampleStream) -> Option<BsdfSample> {
    let n = hit.n_shading;
    match *b {
        Bsdf::Diffuse { .. } | Bsdf::Glossy { .. } => {
            let (u0, (u1, u2)) = (rng.next_1d(), rng.next_2d());
            let wi = sample_lobes(b, n, wo, u0, u1, u2)?;
            let pdf = pdf(b, hit, wo, wi);
            if pdf.is_nan() || pdf <= 0.0 || wi.dot(hit.n_geom) <= 0.0 {
                return None;
            }
            Some(BsdfSample {
                wi,
                weight: eval(b, hit, wo, wi) * (n.dot(wi) / pdf),
                pdf,
                delta: false,
                transmission: false,
                eta: 1.0,
            })
        }
        Bsdf::Metal {
            reflectance,
            fresnel,
            roughness,
        } if roughness > 0.0 => {
            let u = rng.next_2d();
            mf::conductor_sample(
                Ggx {
                    alpha: mf::alpha_of(roughness),
                },
                reflectance,
                fresnel,
                hit,
                wo,
                u,
            )
        }
        Bsdf::Glass { ior, tint, roughness } if roughness > 0.0 => {
            let (uc, u) = (rng.next_1d(), rng.next_2d());
            mf::dielectric_sample(
                Ggx {
                    alpha: mf::alpha_of(roughness),
                },
                ior,
                tint,
                hit,
                wo,
                uc,
                u,
            )
        }
        Bsdf::Metal {
            reflectance, fresnel, ..
        } => {
            let d = -wo;
            let cos_i = (-d.dot(n)).clamp(0.0, 1.0);
            let f = if fresnel {
                schlick(reflectance, cos_i)
            } else {
                reflectance
            };
            let r = reflect(d, n);
            (r.dot(hit.n_geom) > 0.0).then_some(BsdfSample {
                wi: r,
                weight: f,
                pdf: 1.0,
                delta: true,
                transmission: false,
                eta: 1.0,
            })
        }
        Bsdf::Glass { ior, tint, .. } => smooth_dielectric(-wo, hit, ior, tint, || rng.next_1d()),
        Bsdf::Pbr { .. } => {
            let (uc, u) = (rng.next_1d(), rng.next_2d());
            pbr::sample(&pbr_of(b), hit, wo, uc, u)
        }
    }
}

/// A direction from a diffuse/glossy BSDF's sampling density.
fn sample_lobes(b: &Bsdf, n: Vec3, wo: Vec3, u0: f32, u1: f32, u2: f32) -> Option<Vec3> {
    let (p_d, _, exponent) = lobe_split(b)?;
    if u0 < p_d {
        return Some(cosine_sample(n, u1, u2));
    }
    // Blinn-Phong half vector: cos θ_h = u1^(1/(n+1)).
    let cos_h = u1.powf(1.0 / (exponent + 1.0));
    let sin_h = (1.0 - cos_h * cos_h).max(0.0).sqrt();
    let phi = 2.0 * PI * u2;
    let (t, bt) = n.any_orthonormal_pair();
    let h = (t * (sin_h * phi.cos()) + bt * (sin_h * phi.sin()) + n * cos_h).normalize();
    // A half vector facing away from `wo` (possible only when `wo` is
    // behind the shading normal) mirrors `wo` into a direction whose own
    // half vector is `−h`, where `pdf` has no lobe: no sample, rather than
    // one the density does not account for.
    if wo.dot(h) <= 0.0 {
        return None;
    }
    let wi = 2.0 * wo.dot(h) * h - wo;
    (n.dot(wi) > 0.0).then_some(wi)
}

/// Fresnel-weighted choice between reflection and refraction at smooth
/// glass of index `ior` for a ray arriving along `d`; `u` draws the one
/// random number, and is not called under total internal reflection (both
/// backends rely on that order).
fn smooth_dielectric(d: Vec3, hit: &SceneHit, ior: f32, tint: Vec3, u: impl FnOnce() -> f32) -> Option<BsdfSample> {
    let n = hit.n_shading;
    let eta = if hit.front_face { 1.0 / ior } else { ior };
    let cos_i = (-d.dot(n)).clamp(0.0, 1.0);
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i);
    if sin2_t < 1.0 {
        let cos_t = (1.0 - sin2_t).sqrt();
        let f = fresnel_dielectric(cos_i, cos_t, eta);
        if u() >= f {
            let t = eta * d + (eta * cos_i - cos_t) * n;
            return (t.dot(hit.n_geom) < 0.0).then(|| BsdfSample {
                wi: t.normalize(),
                weight: tint,
                pdf: 1.0,
                delta: true,
                transmission: true,
                eta,
            });
        }
    }
    let r = reflect(d, n);
    (r.dot(hit.n_geom) > 0.0).then_some(BsdfSample {
        wi: r,
        weight: Vec3::ONE,
        pdf: 1.0,
        delta: true,
        transmission: false,
        eta: 1.0,
    })
}

/// `b` as the path integrator shades it: a glossy BSDF whose albedo +
/// specular exceeds 1 in some channel would reflect more light than it
/// receives (the loader warns), so both are divided by the largest channel
/// sum; every other BSDF as it is. The twin of `plausible` in
/// `shaders/bsdf.wgsl`. (Whitted keeps the values: the original report's
/// scenes use such sums.)
pub fn plausible(b: Bsdf) -> Bsdf {
    match b {
        Bsdf::Glossy {
            albedo,
            specular,
            exponent,
        } => {
            let s = (albedo + specular).max_element();
            if s > 1.0 {
                Bsdf::Glossy {
                    albedo: albedo / s,
                    specular: specular / s,
                    exponent,
                }
            } else {
                b
            }
        }
        _ => b,
    }
}

/// A unit vector about `n` from the cosine-weighted hemisphere (density
/// `cos θ / π`).
pub fn cosine_sample(n: Vec3, u1: f32, u2: f32) -> Vec3 {
    let r = u1.sqrt();
    let phi = 2.0 * PI * u2;
    let (t, b) = n.any_orthonormal_pair();
    let z = (1.0 - u1).max(0.0).sqrt();
    (t * (r * phi.cos()) + b * (r * phi.sin()) + n * z).normalize()
}

/// Mirror direction of `d` about unit `n`.
pub fn reflect(d: Vec3, n: Vec3) -> Vec3 {
    d - 2.0 * d.dot(n) * n
}

/// Schlick's Fresnel approximation with tinted `f0`.
pub fn schlick(f0: Vec3, cos_i: f32) -> Vec3 {
    let m = 1.0 - cos_i;
    let m5 = (m * m) * (m * m) * m;
    f0 + (Vec3::ONE - f0) * m5
}

/// Unpolarized Fresnel reflectance of a smooth dielectric interface with
/// relative index `eta = η_i/η_t`, given both cosines (no TIR here).
pub fn fresnel_dielectric(cos_i: f32, cos_t: f32, eta: f32) -> f32 {
    let rs = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    // Both denominators are > 0 unless cos_i = cos_t = 0 (grazing into a
    // matched medium); clamp so a 0/0 never leaks a NaN.
    let f = 0.5 * (rs * rs + rp * rp);
    if f.is_finite() { f.clamp(0.0, 1.0) } else { 1.0 }
}

/// The colour of `b` regardless of light and view, in `[0, 1]`: the albedo
/// image Open Image Denoise takes ([`crate::aov`]). Diffuse: its albedo;
/// glossy: albedo + specular (a layered surface's weighted sum, OIDN's
/// advice), capped at 1; metal and mirror: the reflectance at normal
/// incidence; glass: its tint; pbr: its base colour. The WGSL twin is `bsdf_albedo` at the end of
/// `shaders/bsdf.wgsl`.
pub fn albedo(b: &Bsdf) -> Vec3 {
    let c = match *b {
        Bsdf::Diffuse { albedo } => albedo,
        Bsdf::Glossy { albedo, specular, .. } => albedo + specular,
        Bsdf::Metal { reflectance, .. } => reflectance,
        Bsdf::Glass { tint, .. } => tint,
        // The base colour, as Open Image Denoise wants for glTF's BRDF.
        Bsdf::Pbr { base_color, .. } => base_color,
    };
    c.clamp(Vec3::ZERO, Vec3::ONE)
}
