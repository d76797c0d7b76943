//! The path integrator on the CPU (`docs/transport.md`, "Path tracing"):
//! unidirectional path tracing with next-event estimation at every
//! non-delta vertex and BSDF sampling, combined by multiple importance
//! sampling with the power heuristic; unbiased Russian roulette from vertex
//! [`RR_START`].
//!
//! Lights: point lights (delta: next-event estimation only), area lights,
//! emissive triangles and spheres (a material's `emission`), chosen for
//! next-event estimation in proportion to their power by one CDF lookup
//! (O(log n) per vertex however many emitters there are), and the
//! environment, sampled separately at every vertex: the constant
//! background cosine-weighted about the shading normal, an environment map
//! by its own importance-sampling distribution
//! ([`crate::scene::EnvironmentMap`]).
//!
//! Depth: `max_depth = N` allows N scattering vertices; the ray leaving the
//! last one still collects emission (so N = 1 is direct lighting, NEE and
//! BSDF sampling combined). This is Mitsuba 3's `path` with
//! `max_depth = N + 1`.

use super::{LightHit, SceneHit, SceneQuery, SurfacePoint, bsdf};
use crate::lights::{Emitter, LightSampler};
use crate::math::{Ray, Vec3, offset_ray_origin, shadow_segment};
use crate::rng::SampleStream;
use crate::scene::{AreaLight, Light, RenderSettings};
use std::f32::consts::{FRAC_1_PI, PI};

/// The first vertex (1-based) after which Russian roulette may end a path:
/// shorter paths always continue. After each later vertex one number `u`
/// is drawn; while the η-scaled throughput's largest channel
/// `q = max(β · eta_scale)` is below 1 the path survives when `u < q` and
/// `β` is divided by `q` (pbrt-v4's rule), else it continues untouched.
/// `eta_scale` is the product of `(η_t/η_i)²` over the path's refractions,
/// which undoes the radiance scaling of `β` in glass, so entering glass
/// (β × 1/n²) does not start the roulette and leaving it (× n²) does not
/// stop it. A survivor's η-scaled throughput is then at most 1, so β stays
/// bounded and the estimator's variance finite (the older rule,
/// `q = min(max β, 0.95)`, let β grow by albedo / 0.95 a bounce: in a box of
/// albedo 0.99 the second moment diverged).
pub const RR_START: u32 = 5;

/// Which sampling strategies the estimator combines (tests compare them:
/// all three agree in expectation).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Strategy {
    /// Next-event estimation and BSDF sampling, power-heuristic weights.
    #[default]
    Mis,
    /// Next-event estimation only (emitters found by BSDF rays count 0,
    /// except after a delta vertex or from the camera).
    LightOnly,
    /// BSDF sampling only (no shadow rays for area lights, emitters or the
    /// environment; point lights, which BSDF rays never find, still use
    /// next-event estimation).
    BsdfOnly,
}

/// The power heuristic (β = 2) weight of a strategy with density `a`
/// against one with `b`.
#[inline]
fn power_heuristic(a: f32, b: f32) -> f32 {
    // As a ratio, so densities whose squares overflow f32 (a tiny emitter
    // seen edge-on) still weigh right; a NaN or non-positive density has
    // no weight.
    if a.is_nan() || a <= 0.0 {
        return 0.0;
    }
    if b.is_nan() || b <= 0.0 {
        return 1.0;
    }
    if a.is_infinite() && b.is_infinite() {
        return 0.5;
    }
    if a >= b {
        let r = b / a;
        1.0 / (1.0 + r * r)
    } else {
        let r = a / b;
        let r2 = r * r;
        r2 / (1.0 + r2)
    }
}

/// What a next event's shadow ray aims at: how far it runs and what it may
/// not count as an occluder ([`PathTracer::shadowed`]).
#[derive(Clone, Copy, Debug)]
enum Target {
    Point,
    /// `scene.lights[i]`.
    AreaLight(usize),
    /// An emissive triangle or sphere.
    Primitive,
}

/// The path integrator over one scene.
pub struct PathTracer<'a> {
    pub query: &'a SceneQuery<'a>,
    pub settings: &'a RenderSettings,
    pub lights: LightSampler,
    pub strategy: Strategy,
}

impl<'a> PathTracer<'a> {
    pub fn new(query: &'a SceneQuery<'a>, settings: &'a RenderSettings) -> Self {
        PathTracer {
            query,
            settings,
            lights: LightSampler::for_scene(query.scene, query.area_frames().to_vec()),
            strategy: Strategy::Mis,
        }
    }

    fn env(&self) -> Vec3 {
        self.settings.background
    }

    /// Radiance along a camera ray, and the rays traced.
    pub fn trace(&self, mut ray: Ray, rng: &mut SampleStream) -> (Vec3, u32) {
        let scene = self.query.scene;
        let mut l = Vec3::ZERO;
        let mut beta = Vec3::ONE;
        // Product of (η_t/η_i)² over the refractions so far ([`RR_START`]).
        let mut eta_scale = 1.0f32;
        let mut rays = 1u32;
        // The previous vertex's BSDF density for `ray` and its shading
        // normal; `None` after the camera or a delta vertex (emission then
        // counts in full: no other strategy could find it).
        let mut prev: Option<(f32, Vec3)> = None;
        let max_vertices = self.settings.max_depth;
        for depth in 0..=max_vertices {
            let hit = self.query.intersect(&ray, f32::MAX);
            let t_hit = hit.as_ref().map_or(f32::MAX, |h| h.t);
            if let Some(LightHit { index: li, t, front }) = self.query.light_hit(&ray, t_hit, None) {
                // From behind, an area light is a black panel: the path ends.
                if let (Light::Area(AreaLight { radiance, .. }), true) = (scene.lights[li], front) {
                    let w = match prev {
                        None => 1.0,
                        Some((pdf_b, _)) => {
                            let frame = self.lights.frame(li).expect("an area light has a frame");
                            let cos_l = -ray.dir.dot(frame.normal);
                            let pdf_l = self.lights.light_prob(li) * t * t / (cos_l * frame.area);
                            self.weight_bsdf(pdf_b, pdf_l)
                        }
                    };
                    l += beta * radiance * w;
                }
                break;
            }
            let Some(hit) = hit else {
                if let Some(map) = &scene.environment {
                    let le = map.radiance(ray.dir);
                    if le != Vec3::ZERO {
                        let w = match prev {
                            None => 1.0,
                            Some((pdf_b, _)) => self.weight_bsdf(pdf_b, map.pdf(ray.dir)),
                        };
                        l += beta * le * w;
                    }
                    break;
                }
                let env = self.env();
                if env != Vec3::ZERO {
                    let w = match prev {
                        None => 1.0,
                        Some((pdf_b, n)) => self.weight_bsdf(pdf_b, n.dot(ray.dir).max(0.0) * FRAC_1_PI),
                    };
                    l += beta * env * w;
                }
                break;
            };
            // The emission texture read at the hit, as next events read it
            // at the point they sample (`sample_prim`).
            let e = scene.emission_at(hit.material, hit.uv);
            if e != Vec3::ZERO && hit.front_face {
                let w = match prev {
                    None => 1.0,
                    Some((pdf_b, _)) => {
                        let pdf_l = self.prim_pdf(hit.prim, &ray, &hit);
                        self.weight_bsdf(pdf_b, pdf_l)
                    }
                };
                l += beta * e * w;
            }
            if depth == max_vertices {
                break;
            }
            let p = ray.at(hit.t);
            let bsdf = bsdf::plausible(self.query.material(&hit));
            let wo = -ray.dir;
            if !bsdf::is_delta(&bsdf) {
                let at = SurfacePoint {
                    hit: &hit,
                    bsdf: &bsdf,
                    p,
                    wo,
                };
                let (direct, r) = self.next_event(at, rng);
                l += beta * direct;
                rays += r;
            }
            let Some(s) = bsdf::sample(&bsdf, &hit, wo, rng) else {
                break;
            };
            // Radiance scales by (η_i/η_t)² across a refraction (η_i: the
            // medium the camera ray comes from): a camera inside glass sees
            // the outside ior² brighter.
            beta *= if s.transmission {
                s.weight * (s.eta * s.eta)
            } else {
                s.weight
            };
            if s.transmission {
                eta_scale /= s.eta * s.eta;
            }
            prev = (!s.delta).then_some((s.pdf, hit.n_shading));
            let side = if s.transmission { -hit.n_geom } else { hit.n_geom };
            ray = Ray::new(offset_ray_origin(p, side, hit.p_err), s.wi);
            rays += 1;
            if depth + 1 >= RR_START {
                // Drawn whether or not it is used (the dimensions after it
                // do not depend on the throughput).
                let u = rng.next_1d();
                let q = (beta * eta_scale).max_element();
                if q < 1.0 {
                    if u >= q {
                        break;
                    }
                    beta /= q;
                }
            }
        }
        (l, rays)
    }

    /// The weight of an emitter found by a BSDF ray of density `pdf_b`
    /// against next-event estimation's density `pdf_l` of the same point.
    fn weight_bsdf(&self, pdf_b: f32, pdf_l: f32) -> f32 {
        match self.strategy {
            Strategy::Mis => power_heuristic(pdf_b, pdf_l),
            Strategy::LightOnly => 0.0,
            Strategy::BsdfOnly => 1.0,
        }
    }

    /// The weight of a next-event sample of density `pdf_l` against the
    /// BSDF's `pdf_b`.
    fn weight_light(&self, pdf_l: f32, pdf_b: f32) -> f32 {
        match self.strategy {
            Strategy::Mis => power_heuristic(pdf_l, pdf_b),
            Strategy::LightOnly => 1.0,
            Strategy::BsdfOnly => 0.0,
        }
    }

    /// Next-event estimation's solid-angle density of the emissive
    /// primitive `hit` found along `ray`.
    fn prim_pdf(&self, prim: u32, ray: &Ray, hit: &SceneHit) -> f32 {
        let prob = self.lights.prim_prob(prim);
        if prob <= 0.0 {
            return 0.0;
        }
        let scene = self.query.scene;
        let nt = scene.triangles.len() as u32;
        let area = if prim < nt {
            0.5 * scene.triangles[prim as usize].geometric_normal().length()
        } else {
            let r = scene.spheres[(prim - nt) as usize].radius;
            4.0 * PI * r * r
        };
        let cos = (-ray.dir.dot(hit.n_geom)).abs();
        prob * hit.t * hit.t / (cos * area)
    }

    /// Next-event estimation at `at`: one finite light chosen by power,
    /// plus the environment; the reflected radiance towards `at.wo` and the
    /// shadow rays traced.
    fn next_event(&self, at: SurfacePoint, rng: &mut SampleStream) -> (Vec3, u32) {
        let SurfacePoint { hit, bsdf, p, wo } = at;
        let scene = self.query.scene;
        let n = hit.n_shading;
        let mut l = Vec3::ZERO;
        let mut rays = 0;
        // Always draw the same numbers, used or not, so one strategy's
        // choices do not shift the other's.
        let u_pick = rng.next_1d();
        let (u1, u2) = rng.next_2d();
        let (e1, e2) = rng.next_2d();
        if let Some((emitter, prob)) = self.lights.pick(u_pick) {
            // A point q with emitted radiance `le` towards p, the density
            // of having chosen it (solid angle, or None for a delta light)
            // and what the shadow ray aims at.
            let sample = match emitter {
                Emitter::Light(i) => match scene.lights[i as usize] {
                    Light::Point { position, intensity } => {
                        let to = position - p;
                        let dist2 = to.length_squared();
                        Some((position, intensity / dist2, None, Target::Point))
                    }
                    Light::Area(a) => {
                        let frame = self.lights.frame(i as usize).expect("an area light has a frame");
                        let q = a.point(u1, u2);
                        let to = q - p;
                        let dist2 = to.length_squared();
                        let cos_l = -frame.normal.dot(to) / dist2.sqrt();
                        (cos_l > 0.0).then(|| {
                            let pdf = prob * dist2 / (cos_l * frame.area);
                            (q, a.radiance, Some(pdf), Target::AreaLight(i as usize))
                        })
                    }
                },
                Emitter::Prim(prim) => self
                    .sample_prim(prim, p, u1, u2)
                    .map(|(q, le, pdf_area_to_solid)| (q, le, Some(prob * pdf_area_to_solid), Target::Primitive)),
            };
            if let Some((q, le, pdf_l, target)) = sample {
                let to = q - p;
                let dist = to.length();
                let wi = to / dist;
                let w = match pdf_l {
                    None => 1.0, // delta light: no other strategy
                    Some(pdf_l) => self.weight_light(pdf_l, bsdf::pdf(bsdf, hit, wo, wi)),
                };
                // On a side the BSDF scatters from, by the shading and the
                // geometric normal alike, as the BSDF side requires of its
                // directions (else the two strategies would disagree near
                // a smooth-shaded terminator).
                if let Some(cos) = bsdf::lit_cosine(bsdf, hit, wi)
                    && w > 0.0
                    && super::in_front(hit, to)
                {
                    rays += 1;
                    if !self.shadowed(p, hit, q, target) {
                        let f = bsdf::eval(bsdf, hit, wo, wi) * bsdf::radiance_scale(bsdf, hit, wi);
                        // A delta light's density is its selection
                        // probability alone.
                        l += f * le * (cos * w / pdf_l.unwrap_or(prob));
                    }
                }
            }
        }
        if let Some(map) = &scene.environment {
            if self.strategy != Strategy::BsdfOnly
                && let Some((wi, le, pdf_l)) = map.sample(e1, e2)
                && let Some(cos) = bsdf::lit_cosine(bsdf, hit, wi)
            {
                let w = self.weight_light(pdf_l, bsdf::pdf(bsdf, hit, wo, wi));
                rays += 1;
                if !self.blocked(p, hit, wi) {
                    let f = bsdf::eval(bsdf, hit, wo, wi) * bsdf::radiance_scale(bsdf, hit, wi);
                    l += f * le * (cos * w / pdf_l);
                }
            }
            return (l, rays);
        }
        // The constant background: cosine-weighted about the shading
        // normal, so only above the surface (light a rough glass transmits
        // from below is found by BSDF rays, at full weight: this density
        // is 0 there).
        let env = self.env();
        if env != Vec3::ZERO && self.strategy != Strategy::BsdfOnly {
            let wi = bsdf::cosine_sample(n, e1, e2);
            let cos = n.dot(wi);
            let pdf_l = cos * FRAC_1_PI;
            if pdf_l > 0.0 && wi.dot(hit.n_geom) > 0.0 {
                let w = self.weight_light(pdf_l, bsdf::pdf(bsdf, hit, wo, wi));
                rays += 1;
                if !self.blocked(p, hit, wi) {
                    l += bsdf::eval(bsdf, hit, wo, wi) * env * (cos * w / pdf_l);
                }
            }
        }
        (l, rays)
    }

    /// A point on emissive primitive `prim` for shading point `p`: the
    /// point, its emitted radiance towards `p` (zero from its back; an
    /// emission texture read at the point, as a BSDF ray that hits it
    /// reads it) and the solid-angle density of uniform area sampling, or
    /// `None`. The density is uniform over the area whatever the texture:
    /// it is positive wherever the material's factor is, and the texture
    /// only scales that, so both strategies see the same radiance and
    /// density at every point and MIS stays unbiased (only the variance
    /// depends on how well the power matches the texture).
    fn sample_prim(&self, prim: u32, p: Vec3, u1: f32, u2: f32) -> Option<(Vec3, Vec3, f32)> {
        let scene = self.query.scene;
        let nt = scene.triangles.len() as u32;
        let mut uv = None;
        let (q, normal, area, material) = if prim < nt {
            let t = &scene.triangles[prim as usize];
            let s = u1.sqrt();
            let (b1, b2) = (1.0 - s, u2 * s);
            let q = t.v[0] * b1 + t.v[1] * b2 + t.v[2] * (1.0 - b1 - b2);
            let g = t.geometric_normal();
            let len = g.length();
            if self.query.textured()
                && let Some(c) = t.uv
            {
                // `SceneQuery::hit_record`'s interpolation at barycentrics
                // (u, v) = (b2, 1 − b1 − b2) of corners 1 and 2.
                let (u, v) = (b2, 1.0 - b1 - b2);
                let w = 1.0 - u - v;
                uv = Some(w * c[0] + u * c[1] + v * c[2]);
            }
            (q, g / len, 0.5 * len, t.material)
        } else {
            let s = &scene.spheres[(prim - nt) as usize];
            let z = 1.0 - 2.0 * u1;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = 2.0 * PI * u2;
            let n = Vec3::new(r * phi.cos(), r * phi.sin(), z);
            (s.center + s.radius * n, n, 4.0 * PI * s.radius * s.radius, s.material)
        };
        let to = q - p;
        let dist2 = to.length_squared();
        let cos_l = -normal.dot(to) / dist2.sqrt();
        if cos_l.is_nan() || cos_l <= 0.0 || area.is_nan() || area <= 0.0 {
            return None;
        }
        // An alpha-tested emitter sends what a BSDF ray towards q finds
        // there in expectation (`Scene::alpha_visibility`).
        let mut le = scene.emission_at(material, uv);
        if self.query.alpha() && prim < nt {
            le *= scene.alpha_visibility(material, uv);
        }
        Some((q, le, dist2 / (cos_l * area)))
    }

    /// True when something blocks the shadow ray from the hit at `p` to
    /// the light point `q` of `target`: geometry (glass included: the path
    /// integrator finds light through glass by BSDF sampling) or an area
    /// light (either side: it ends a BSDF ray too), as a BSDF ray towards
    /// `q` would find them. The ray runs from `p` moved off the surface to
    /// within rounding of `q` ([`shadow_segment`]); an area light aimed at
    /// is left out of the light test.
    fn shadowed(&self, p: Vec3, hit: &SceneHit, q: Vec3, target: Target) -> bool {
        let to = q - p;
        let n_off = if hit.n_geom.dot(to) >= 0.0 {
            hit.n_geom
        } else {
            -hit.n_geom
        };
        let (origin, dir, t_max) = shadow_segment(p, n_off, hit.p_err, q);
        let except = match target {
            Target::AreaLight(i) => Some(i),
            Target::Point | Target::Primitive => None,
        };
        let ray = Ray::new(origin, dir);
        self.query.occluded(&ray, t_max) || self.query.light_hit(&ray, t_max, except).is_some()
    }

    /// True when something blocks the ray from the hit at `p` along `wi` to
    /// infinity (the environment's next events): geometry or an area light.
    fn blocked(&self, p: Vec3, hit: &SceneHit, wi: Vec3) -> bool {
        let n_off = if hit.n_geom.dot(wi) >= 0.0 {
            hit.n_geom
        } else {
            -hit.n_geom
        };
        let ray = Ray::new(offset_ray_origin(p, n_off, hit.p_err), wi);
        self.query.occluded(&ray, f32::MAX) || self.query.light_hit(&ray, f32::MAX, None).is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::power_heuristic;

    /// The weights of two strategies sum to 1, also where the densities'
    /// squares overflow f32 (a tiny emitter seen edge-on), and a strategy
    /// that cannot sample the point has none.
    #[test]
    fn power_heuristic_is_exact_at_the_extremes() {
        for (a, b) in [
            (1.0f32, 1.0f32),
            (3.0, 1.0),
            (1e30, 1.0),
            (1.0, 1e30),
            (1e-30, 2e-30),
            (f32::MAX, 1e38),
        ] {
            let (wa, wb) = (power_heuristic(a, b), power_heuristic(b, a));
            assert!((wa + wb - 1.0).abs() < 1e-6, "{a} {b}: {wa} + {wb}");
        }
        assert_eq!(power_heuristic(1e30, 1.0), 1.0);
        assert_eq!(power_heuristic(1.0, 1.0), 0.5);
        assert_eq!(power_heuristic(0.0, 1.0), 0.0);
        assert_eq!(power_heuristic(1.0, 0.0), 1.0);
        assert_eq!(power_heuristic(f32::NAN, 1.0), 0.0);
    }
}
