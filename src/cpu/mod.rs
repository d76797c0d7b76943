//! The CPU reference renderer: the estimator of `docs/transport.md` in plain
//! Rust, parallel over tiles with rayon.
//!
//! Deterministic: every random number comes from the counter-based hash of
//! `(pixel, sample, dimension, seed)`, so the image does not depend on how
//! tiles are scheduled, and the GPU kernel draws the very same numbers.

pub mod bsdf;
pub mod microfacet;
mod path;
pub mod pbr;
mod scene_query;

pub use path::{PathTracer, RR_START, Strategy};
pub use scene_query::{LightHit, SceneHit, SceneQuery};

use crate::accum::PixelSum;
use crate::image::Image;
use crate::math::{MAX_GLASS_LAYERS, Ray, Vec3, offset_ray_origin, shadow_segment};
use crate::render::{Backend, PreparedScene, Progress, Region, RenderJob, RenderOutput, Renderer};
use crate::rng::SampleStream;
use crate::scene::{Bsdf, CameraFrame, Integrator as Transport, Light, RenderSettings};
use anyhow::{Result, bail};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

/// Edge length of the square tiles handed to worker threads.
const TILE: u32 = 16;

/// The CPU reference renderer behind [`Renderer`] (stateless: the scene is
/// read at every call), with the path integrator's sampling `strategy`
/// (tests compare the strategies; Whitted ignores it).
#[derive(Clone, Copy, Debug, Default)]
pub struct CpuRenderer {
    pub strategy: Strategy,
}

impl Renderer for CpuRenderer {
    /// Fails when a sample cannot be summed exactly
    /// ([`crate::accum::OVERFLOW_MESSAGE`]).
    fn render_region(&mut self, job: RenderJob) -> Result<RenderOutput> {
        render_job(&job, self.strategy)
    }

    fn backend(&self) -> Backend {
        Backend::Cpu
    }

    fn render_aovs(&mut self, prepared: &PreparedScene, settings: &RenderSettings) -> Result<Option<crate::aov::Aovs>> {
        Ok(Some(crate::aov::render_cpu(prepared, settings)))
    }
}

/// Renders `prepared` with `settings` on all CPU cores.
pub fn render(prepared: &PreparedScene, settings: &RenderSettings, progress: Option<Progress>) -> Result<RenderOutput> {
    render_cancellable(prepared, settings, progress, None)
}

/// How long one pass over the image should take: the granularity at which
/// a cancelled render stops.
const PASS_TARGET_S: f64 = 0.25;

/// One tile's running sums across passes.
struct TileAcc {
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
    /// Exact radiance sums ([`crate::accum`]), row-major within the tile.
    sum: Vec<PixelSum>,
    /// Samples per pixel accumulated in `sum`.
    samples: u32,
    rays: u64,
    /// Some sample could not be summed exactly (the render fails).
    overflow: bool,
}

/// [`render`], stoppable: the image is rendered in passes of a few samples
/// per pixel over all tiles, and once `cancel` is set no further tile is
/// started (every tile still gets its first pass, so no pixel is left
/// without samples). Each pixel is normalized by the samples it actually
/// got; [`RenderOutput::spp_done`] says how many that is (the fewest of any
/// tile) and [`RenderOutput::cancelled`] whether the render stopped early.
///
/// Pass boundaries do not change the result: samples are summed exactly
/// ([`crate::accum`]), so an uncancelled render is bit-identical to a
/// single pass, and to any split of its samples or rows ([`Region`]).
pub fn render_cancellable(
    prepared: &PreparedScene,
    settings: &RenderSettings,
    progress: Option<Progress>,
    cancel: Option<&AtomicBool>,
) -> Result<RenderOutput> {
    let no_progress = |_: u64, _: u64| {};
    CpuRenderer::default().render_region(RenderJob {
        prepared,
        settings,
        region: &Region::full(settings),
        progress: progress.unwrap_or(&no_progress),
        cancel,
    })
}

/// The samples and rows of `job.region` ([`Region`]; the rest of the
/// image is black) with the path integrator's sampling `strategy`.
fn render_job(job: &RenderJob, strategy: Strategy) -> Result<RenderOutput> {
    let RenderJob {
        prepared,
        settings,
        region,
        progress,
        cancel,
    } = *job;
    let start = Instant::now();
    let (w, h) = (settings.width, settings.height);
    region.check(settings)?;
    let query = SceneQuery::new(prepared);
    let frame = prepared.scene.camera.frame(w, h);
    let path = (settings.integrator == Transport::Path).then(|| PathTracer {
        strategy,
        ..PathTracer::new(&query, settings)
    });
    let integrator = Integrator {
        query: &query,
        settings,
        frame,
        path,
    };
    let cancelled = || cancel.is_some_and(|c| c.load(Ordering::Relaxed));
    let (ry0, ry1) = (region.rows.start, region.rows.end);
    let (rx0, rx1) = (region.cols.start, region.cols.end);
    let spp = region.samples.len() as u32;

    let mut tiles: Vec<TileAcc> = (ry0 / TILE..ry1.div_ceil(TILE))
        .flat_map(|ty| (rx0 / TILE..rx1.div_ceil(TILE)).map(move |tx| (tx, ty)))
        .map(|(tx, ty)| {
            let (x0, y0) = ((tx * TILE).max(rx0), (ty * TILE).max(ry0));
            let (x1, y1) = ((tx * TILE + TILE).min(rx1), (ty * TILE + TILE).min(ry1));
            TileAcc {
                x0,
                y0,
                x1,
                y1,
                sum: vec![PixelSum::default(); ((x1 - x0) * (y1 - y0)) as usize],
                samples: 0,
                rays: 0,
                overflow: false,
            }
        })
        .collect();
    let done = AtomicU64::new(0);
    let total = region.rendered_pixels() * spp as u64;
    let mut first = 0u32;
    let mut per_pass = 1u32;
    while first < spp && !(first > 0 && cancelled()) {
        let n = per_pass.min(spp - first);
        let pass_start = Instant::now();
        let s0 = region.samples.start + first;
        tiles.par_iter_mut().for_each(|t| {
            if t.samples > 0 && cancelled() {
                return;
            }
            let mut i = 0;
            for y in t.y0..t.y1 {
                for x in t.x0..t.x1 {
                    for sample in s0..s0 + n {
                        let (l, r) = integrator.sample(x, y, sample);
                        let l = crate::render::clamp_sample(l, settings.sample_clamp);
                        t.overflow |= !t.sum[i].add(l);
                        t.rays += r as u64;
                    }
                    i += 1;
                }
            }
            t.samples += n;
            let k = i as u64 * n as u64;
            progress(done.fetch_add(k, Ordering::Relaxed) + k, total);
        });
        first += n;
        // Aim the next pass at PASS_TARGET_S, growing at most 2× a pass.
        let took = pass_start.elapsed().as_secs_f64().max(1e-6);
        let ideal = (n as f64 * PASS_TARGET_S / took).clamp(1.0, 2.0 * n as f64);
        per_pass = ideal as u32;
    }

    let mut image = Image::new(w, ry1 - ry0);
    let mut sums = if region.keep_sums {
        vec![PixelSum::default(); w as usize * (ry1 - ry0) as usize]
    } else {
        Vec::new()
    };
    let mut rays = 0;
    let mut spp_done = spp;
    for t in tiles {
        if t.overflow {
            bail!("{}", crate::accum::OVERFLOW_MESSAGE);
        }
        rays += t.rays;
        spp_done = spp_done.min(t.samples);
        let tw = t.x1 - t.x0;
        for (i, sum) in t.sum.into_iter().enumerate() {
            let (x, y) = (t.x0 + i as u32 % tw, t.y0 + i as u32 / tw);
            let i = ((y - ry0) * w + x) as usize;
            image.pixels[i] = sum.mean(t.samples);
            if let Some(s) = sums.get_mut(i) {
                *s = sum;
            }
        }
    }
    Ok(RenderOutput::finished(
        image,
        rays,
        start,
        (spp_done, spp),
        sums,
        region,
    ))
}

struct Integrator<'a> {
    query: &'a SceneQuery<'a>,
    settings: &'a RenderSettings,
    frame: CameraFrame,
    /// The path integrator, when the settings ask for it.
    path: Option<PathTracer<'a>>,
}

impl Integrator<'_> {
    /// Radiance of camera sample `sample` of pixel `(x, y)`, and the rays
    /// traced for it.
    fn sample(&self, x: u32, y: u32, sample: u32) -> (Vec3, u32) {
        let s = self.settings;
        let pixel = y * s.width + x;
        let mut rng = SampleStream::new(pixel, sample, s.seed);
        let (jx, jy) = rng.next_2d();
        let dir = self.frame.direction(x as f32 + jx, y as f32 + jy, s.width, s.height);
        match &self.path {
            Some(path) => path.trace(Ray::new(self.frame.eye, dir), &mut rng),
            None => self.trace(Ray::new(self.frame.eye, dir), &mut rng),
        }
    }

    /// One camera sample: the explicit specular loop of `docs/transport.md`.
    fn trace(&self, mut ray: Ray, rng: &mut SampleStream) -> (Vec3, u32) {
        let mut throughput = Vec3::ONE;
        let mut rays = 1u32;
        for _segment in 0..self.settings.max_depth {
            let hit = self.query.intersect(&ray, f32::MAX);
            let t_hit = hit.as_ref().map_or(f32::MAX, |h| h.t);
            if let Some(radiance) = self.query.area_light_hit(&ray, t_hit) {
                return (throughput * radiance, rays);
            }
            let Some(hit) = hit else {
                let env = match &self.query.scene.environment {
                    Some(map) => map.radiance(ray.dir),
                    None => self.settings.background,
                };
                return (throughput * env, rays);
            };
            let p = ray.at(hit.t);
            let bsdf = self.query.material(&hit);
            let wo = -ray.dir;
            if !bsdf::is_delta(&bsdf) {
                let at = SurfacePoint {
                    hit: &hit,
                    bsdf: &bsdf,
                    p,
                    wo,
                };
                let (l, r) = self.direct_lighting(at, rng);
                return (throughput * l, rays + r);
            }
            let Some(s) = bsdf::sample(&bsdf, &hit, wo, rng) else {
                return (Vec3::ZERO, rays);
            };
            throughput *= s.weight;
            let side = if s.transmission { -hit.n_geom } else { hit.n_geom };
            ray = Ray::new(offset_ray_origin(p, side, hit.p_err), s.wi);
            rays += 1;
        }
        (Vec3::ZERO, rays)
    }

    /// Direct lighting from every light at `at`; returns the reflected
    /// radiance towards `at.wo` and the shadow rays traced.
    fn direct_lighting(&self, at: SurfacePoint, rng: &mut SampleStream) -> (Vec3, u32) {
        let SurfacePoint { hit, bsdf, p, wo } = at;
        let scene = &self.query.scene;
        let mut l = Vec3::ZERO;
        let mut rays = 0;
        for (light, frame) in scene.lights.iter().zip(self.query.area_frames()) {
            match *light {
                Light::Point { position, intensity } => {
                    let to = position - p;
                    let dist2 = to.length_squared();
                    let dist = dist2.sqrt();
                    let wi = to / dist;
                    let cos = facing_cos(bsdf, hit, wi);
                    // A light within the hit point's error bound of the
                    // surface plane is in the plane as far as f32 can tell
                    // (a point light on a floor): no light, rather than
                    // rounding-sized cosines over distances near 0.
                    if cos > 0.0 && in_front(hit, to) {
                        rays += 1;
                        let tr = self.shadow(p, hit.n_geom, hit.p_err, position);
                        if tr != Vec3::ZERO {
                            l += tr * bsdf::eval(bsdf, hit, wo, wi) * intensity * (cos / dist2);
                        }
                    }
                }
                Light::Area(a) => {
                    let k = self.settings.light_samples;
                    // Computed once per scene (`SceneQuery`), not per shading point.
                    let frame = frame.as_ref().expect("area lights have frames");
                    let n_l = frame.normal;
                    let scale = frame.area / (k * k) as f32;
                    for j in 0..k {
                        for i in 0..k {
                            let (u1, u2) = rng.next_2d();
                            let q = a.point((i as f32 + u1) / k as f32, (j as f32 + u2) / k as f32);
                            let to = q - p;
                            let dist2 = to.length_squared();
                            let dist = dist2.sqrt();
                            let wi = to / dist;
                            let cos = facing_cos(bsdf, hit, wi);
                            let cos_l = -n_l.dot(wi);
                            if cos > 0.0 && cos_l > 0.0 && in_front(hit, to) {
                                rays += 1;
                                let tr = self.shadow(p, hit.n_geom, hit.p_err, q);
                                if tr != Vec3::ZERO {
                                    l +=
                                        tr * bsdf::eval(bsdf, hit, wo, wi) * a.radiance * (cos * cos_l * scale / dist2);
                                }
                            }
                        }
                    }
                }
            }
        }
        (l, rays)
    }

    /// Transmittance of the shadow ray from `p` (moved off the surface) to
    /// within rounding of the light point `q` ([`shadow_segment`]; Whitted's
    /// lights block no light, only geometry does): 1 if unoccluded, 0
    /// if blocked, the product of glass tints when `shadows_through_glass`
    /// lets it pass through glass.
    fn shadow(&self, p: Vec3, n_geom: Vec3, p_err: f32, q: Vec3) -> Vec3 {
        let n_off = if n_geom.dot(q - p) >= 0.0 { n_geom } else { -n_geom };
        let (origin, wi, dist) = shadow_segment(p, n_off, p_err, q);
        let ray = Ray::new(origin, wi);
        if !self.settings.shadows_through_glass {
            return if self.query.occluded(&ray, dist) {
                Vec3::ZERO
            } else {
                Vec3::ONE
            };
        }
        let mut ray = ray;
        let mut remaining = dist;
        let mut tr = Vec3::ONE;
        for _ in 0..MAX_GLASS_LAYERS {
            let Some(h) = self.query.intersect(&ray, remaining) else {
                return tr;
            };
            let Bsdf::Glass { tint, .. } = self.query.material(&h) else {
                return Vec3::ZERO;
            };
            tr *= tint;
            remaining -= h.t;
            let q = ray.at(h.t);
            ray = Ray::new(offset_ray_origin(q, -h.n_geom, h.p_err), wi);
        }
        Vec3::ZERO
    }
}

/// A shading point with a non-delta BSDF, as both integrators' light
/// sampling sees it.
#[derive(Clone, Copy)]
struct SurfacePoint<'a> {
    hit: &'a SceneHit,
    bsdf: &'a Bsdf,
    /// The hit point.
    p: Vec3,
    /// Unit direction back along the incoming ray.
    wo: Vec3,
}

/// `cos θ_i` of a light direction `wi` for Whitted's direct lighting:
/// `n·wi`, positive when the light is above the surface; for a BSDF that
/// transmits (rough glass) also `−n·wi` for a light below it (seen through
/// the surface; by the geometric normal too). No radiance factor `η²`:
/// Whitted leaves it out, as for smooth glass.
#[inline]
fn facing_cos(bsdf: &Bsdf, hit: &SceneHit, wi: Vec3) -> f32 {
    let cos = hit.n_shading.dot(wi);
    if cos < 0.0 && bsdf::has_transmission(bsdf) && wi.dot(hit.n_geom) < 0.0 {
        -cos
    } else {
        cos
    }
}

/// True when the light point at offset `to` from the hit lies farther from
/// the surface plane than the hit point's error bound (either side: the
/// shading normal decides which side is lit).
#[inline]
fn in_front(hit: &SceneHit, to: Vec3) -> bool {
    hit.n_geom.dot(to).abs() > hit.p_err
}
