//! Alpha-tested surfaces: glTF's `alphaMode` `MASK` and `BLEND` (issue 31),
//! on both backends the same decision (`shaders/alpha.wgsl` is the twin).
//!
//! A material's *coverage* at a hit is its alpha factor (glTF's
//! `baseColorFactor` alpha) times its base-colour texture's alpha there
//! ([`crate::scene::Texture::sample_alpha`]: the texture's coordinates,
//! transform, wrap and bilinear filter, as the colour), in that order.
//! - [`Alpha::Opaque`]: alpha is ignored (the specification's `OPAQUE`).
//! - [`Alpha::Mask`]: a hit whose coverage is below the cutoff is no hit.
//! - [`Alpha::Blend`]: *stochastic transparency*: a hit is kept with
//!   probability equal to its coverage, decided by [`alpha_hash`] of the
//!   ray's origin and direction (their f32 bits) and the primitive, a
//!   number uniform in [0, 1) that is the same for the same ray on both
//!   backends; kept when it is below the coverage. Each ray (camera, BSDF
//!   or shadow) decides afresh, so in expectation a surface of coverage `a`
//!   lets `1 − a` of what lies behind it through, for every kind of ray:
//!   unbiased, at the cost of noise. glTF's "over" compositing of a sorted
//!   blend is not what a path tracer can do; this is its expectation for
//!   a surface that is a fraction `a` of opaque.
//!
//! "No hit" holds for every ray: camera rays, BSDF rays and shadow rays
//! (next events towards point, area and emissive lights, and the
//! environment) pass through a cut-out, and the k-d traversal goes on
//! (the candidate is rejected, the best distance is unchanged). A next
//! event that samples a point on an alpha-tested emitter weights its
//! emission by the same test ([`crate::scene::Scene::alpha_visibility`]:
//! 0 or 1 for `MASK`, the coverage for `BLEND`, what a BSDF ray towards
//! that point sees in expectation), so MIS stays unbiased.
//!
//! Only triangles are alpha-tested (spheres come from scene files, which
//! have no alpha). `doubleSided` is not read: kdray's triangles are always
//! two-sided (both sides are hit, alpha-tested and shaded; emission is the
//! front side's only), which is glTF's `doubleSided: true`. A closed mesh
//! marked single-sided (`doubleSided: false`, the default) therefore
//! renders differently from a back-face-culling viewer wherever alpha lets
//! a ray into it: through a `MASK` hole kdray shows the mesh's inside (the
//! back faces of its far wall, shaded), the viewer what lies behind the
//! mesh; a ray crossing a closed `BLEND` mesh of coverage `a` meets two
//! surfaces and passes with probability `(1 − a)²`, where the viewer
//! composites the front surface only (`1 − a`). Without cut-outs the back
//! faces of a closed mesh are never seen and the image is the same.

use crate::math::Vec3;

/// How a material's alpha is used ([`crate::scene::MaterialMaps::alpha`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Alpha {
    /// Alpha ignored: every hit counts.
    #[default]
    Opaque,
    /// A hit counts where `factor · texture alpha ≥ cutoff`.
    Mask { factor: f32, cutoff: f32 },
    /// A hit counts with probability `factor · texture alpha`.
    Blend { factor: f32 },
}

/// `GpuMaterial::alpha_mode` values (prelude constants of the same names).
pub const ALPHA_OPAQUE: u32 = 0;
pub const ALPHA_MASK: u32 = 1;
pub const ALPHA_BLEND: u32 = 2;

impl Alpha {
    /// The GPU row: (`ALPHA_*`, cutoff, factor).
    pub fn gpu(self) -> (u32, f32, f32) {
        match self {
            Alpha::Opaque => (ALPHA_OPAQUE, 0.0, 1.0),
            Alpha::Mask { factor, cutoff } => (ALPHA_MASK, cutoff, factor),
            Alpha::Blend { factor } => (ALPHA_BLEND, 0.0, factor),
        }
    }

    /// Whether a hit of coverage `coverage` counts; `u` is the ray's
    /// [`alpha_hash`] (read only for `Blend`). `alpha_keeps` in
    /// `shaders/alpha.wgsl`.
    #[inline]
    pub fn keeps(self, coverage: f32, u: impl FnOnce() -> f32) -> bool {
        match self {
            Alpha::Opaque => true,
            Alpha::Mask { cutoff, .. } => coverage >= cutoff,
            Alpha::Blend { .. } => u() < coverage,
        }
    }

    /// The fraction of an emitter's radiance a point of coverage
    /// `coverage` sends (next events): 1, 0 or 1 by the cutoff, or the
    /// coverage.
    #[inline]
    pub fn visibility(self, coverage: f32) -> f32 {
        match self {
            Alpha::Opaque => 1.0,
            Alpha::Mask { cutoff, .. } => {
                if coverage >= cutoff {
                    1.0
                } else {
                    0.0
                }
            }
            Alpha::Blend { .. } => coverage,
        }
    }

    /// The factor the texture alpha is multiplied by.
    pub fn factor(self) -> f32 {
        match self {
            Alpha::Opaque => 1.0,
            Alpha::Mask { factor, .. } | Alpha::Blend { factor } => factor,
        }
    }
}

/// PCG's output permutation of one LCG step (Jarzynski & Olano 2020,
/// "pcg"): a good 32-bit integer hash. `alpha_pcg` in WGSL.
#[inline]
fn pcg(x: u32) -> u32 {
    let state = x.wrapping_mul(747_796_405).wrapping_add(2_891_336_453);
    let word = ((state >> ((state >> 28) + 4)) ^ state).wrapping_mul(277_803_737);
    (word >> 22) ^ word
}

/// The `BLEND` test's number in [0, 1) for the ray from `origin` along
/// `dir` meeting primitive `prim`: the primitive and the six coordinates'
/// bits chained through [`pcg`], its top 24 bits · 2⁻²⁴ (exact in f32).
/// Integer arithmetic only, so the WGSL twin (`alpha_hash`) gives the same
/// number for the same bits.
#[inline]
pub fn alpha_hash(origin: Vec3, dir: Vec3, prim: u32) -> f32 {
    let mut h = pcg(prim ^ 0x9e37_79b9);
    for c in [origin.x, origin.y, origin.z, dir.x, dir.y, dir.z] {
        h = pcg(h ^ c.to_bits());
    }
    (h >> 8) as f32 * (1.0 / 16_777_216.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hash is uniform enough for the estimator: over 200k rays the
    /// fraction below a is a within 5 standard deviations (sd = sqrt(a(1-a)/n)
    /// ≤ 0.0011), and it depends on the primitive.
    #[test]
    fn hash_is_uniform_and_depends_on_everything() {
        let n = 200_000;
        for a in [0.1f32, 0.25, 0.5, 0.9] {
            let mut below = 0;
            for i in 0..n {
                let o = Vec3::new(i as f32 * 1e-3, 0.5, -2.0);
                let d = Vec3::new(0.0, (i % 7) as f32 * 0.01, 1.0).normalize();
                below += (alpha_hash(o, d, 7) < a) as u32;
            }
            let f = below as f64 / n as f64;
            let sd = (a as f64 * (1.0 - a as f64) / n as f64).sqrt();
            assert!((f - a as f64).abs() < 5.0 * sd, "a {a}: {f}");
        }
        let (o, d) = (Vec3::ONE, Vec3::Z);
        assert_ne!(alpha_hash(o, d, 1), alpha_hash(o, d, 2));
        assert_ne!(alpha_hash(o, d, 1), alpha_hash(o + Vec3::X * 1e-6, d, 1));
        assert!((0.0..1.0).contains(&alpha_hash(o, d, 3)));
    }
}
