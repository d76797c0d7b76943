//! The emitter table of the path integrators: the finite lights (point and
//! area lights, emissive triangles and spheres) with a CDF over their
//! power, so next-event estimation chooses one by one lookup (O(log n) per
//! vertex however many emitters there are). Built once per scene here and
//! used by both backends: the CPU samples it (`cpu::PathTracer`), the GPU
//! uploads its rows (`gpu::arrays`), so both choose the same emitter for
//! the same number.

use crate::math::Vec3;
use crate::scene::{AreaFrame, AreaLight, Light, Scene};
use std::f32::consts::PI;

/// One light next-event estimation can choose.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Emitter {
    /// Index into `scene.lights`.
    Light(u32),
    /// An emissive primitive (triangle or sphere id).
    Prim(u32),
}

/// The finite lights with a CDF over their power.
pub struct LightSampler {
    emitters: Vec<Emitter>,
    /// Inclusive prefix sums of the emitters' power, normalized to end at 1.
    cdf: Vec<f32>,
    /// Selection probability of `scene.lights[i]` (0 for none).
    light_prob: Vec<f32>,
    /// Selection probability of emissive primitive `prim` (empty when no
    /// primitive emits).
    prim_prob: Vec<f32>,
    frames: Vec<Option<AreaFrame>>,
}

/// Average of the three channels: the power weight of a colour.
pub fn weight(c: Vec3) -> f32 {
    (c.x + c.y + c.z) / 3.0
}

impl LightSampler {
    /// The sampler of `scene`, whose lights have the area frames `frames`
    /// ([`AreaFrame::of_lights`]).
    pub fn for_scene(scene: &Scene, frames: Vec<Option<AreaFrame>>) -> Self {
        let mut emitters = Vec::new();
        let mut power = Vec::new();
        for (i, (light, frame)) in scene.lights.iter().zip(&frames).enumerate() {
            let p = match (*light, frame) {
                (Light::Point { intensity, .. }, _) => 4.0 * PI * weight(intensity),
                (Light::Area(AreaLight { radiance, .. }), Some(f)) => PI * f.area * weight(radiance),
                _ => 0.0,
            };
            emitters.push(Emitter::Light(i as u32));
            power.push(p);
        }
        let mut prim_emitters = false;
        if scene.has_emission() {
            let nt = scene.triangles.len();
            for prim in 0..scene.primitive_count() {
                let (material, area) = if prim < nt {
                    let t = &scene.triangles[prim];
                    (t.material, 0.5 * t.geometric_normal().length())
                } else {
                    let s = &scene.spheres[prim - nt];
                    (s.material, 4.0 * PI * s.radius * s.radius)
                };
                let e = weight(scene.emission(material));
                if e > 0.0 && area > 0.0 {
                    emitters.push(Emitter::Prim(prim as u32));
                    power.push(PI * area * e);
                    prim_emitters = true;
                }
            }
        }
        // Prefix sums in f64: 100k emitters summed in f32 would lose the
        // small ones.
        let total: f64 = power.iter().map(|&p| p as f64).sum();
        let mut cdf = Vec::with_capacity(power.len());
        let mut acc = 0.0f64;
        for &p in &power {
            acc += p as f64;
            cdf.push(if total > 0.0 { (acc / total) as f32 } else { 0.0 });
        }
        let mut light_prob = vec![0.0; scene.lights.len()];
        let mut prim_prob = if prim_emitters {
            vec![0.0; scene.primitive_count()]
        } else {
            Vec::new()
        };
        if total > 0.0 {
            // The probabilities next-event estimation really uses (the f32
            // CDF's steps, as `pick` returns them), so both MIS sides
            // weigh an emitter alike, and one that can never be picked
            // (a step of 0) gets all its weight from BSDF rays.
            for (i, e) in emitters.iter().enumerate() {
                let prob = cdf[i] - if i > 0 { cdf[i - 1] } else { 0.0 };
                match *e {
                    Emitter::Light(i) => light_prob[i as usize] = prob,
                    Emitter::Prim(p) => prim_prob[p as usize] = prob,
                }
            }
        }
        LightSampler {
            emitters,
            cdf,
            light_prob,
            prim_prob,
            frames,
        }
    }

    /// The emitter for uniform `u`, and its selection probability.
    pub fn pick(&self, u: f32) -> Option<(Emitter, f32)> {
        let last = *self.cdf.last()?;
        if last <= 0.0 {
            return None;
        }
        let i = self.cdf.partition_point(|&c| c <= u * last).min(self.cdf.len() - 1);
        let prob = self.cdf[i] - if i > 0 { self.cdf[i - 1] } else { 0.0 };
        (prob > 0.0).then_some((self.emitters[i], prob))
    }

    /// Every emitter in CDF order with its inclusive CDF value and its
    /// selection probability (the CDF's step): the rows the GPU searches.
    pub fn rows(&self) -> impl Iterator<Item = (Emitter, f32, f32)> + '_ {
        self.emitters.iter().enumerate().map(|(i, &e)| {
            let prob = self.cdf[i] - if i > 0 { self.cdf[i - 1] } else { 0.0 };
            (e, self.cdf[i], prob)
        })
    }

    /// Selection probability of `scene.lights[i]`.
    pub fn light_prob(&self, i: usize) -> f32 {
        self.light_prob[i]
    }

    /// The area frame of `scene.lights[i]` (`None` for a point light).
    pub fn frame(&self, i: usize) -> Option<AreaFrame> {
        self.frames[i]
    }

    /// Selection probability of emissive primitive `prim` (0 for one that
    /// does not emit).
    pub fn prim_prob(&self, prim: u32) -> f32 {
        self.prim_prob.get(prim as usize).copied().unwrap_or(0.0)
    }
}
