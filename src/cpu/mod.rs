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
use crate::kdtree::{LANES, LaneMask};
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

/// The pixel block of one camera-ray packet ([`LANES`] = 4 × 2 pixels):
/// wide rather than tall because tiles are walked row by row.
const BLOCK_W: u32 = 4;
const BLOCK_H: u32 = 2;

/// The CPU reference renderer behind [`Renderer`] (stateless: the scene is
/// read at every call), with the path integrator's sampling `strategy`
/// (tests compare the strategies; Whitted ignores it).
#[derive(Clone, Copy, Debug)]
pub struct CpuRenderer {
    pub strategy: Strategy,
    /// Trace camera and shadow rays in packets of eight where the
    /// integrator allows it (Whitted with opaque shadows): the same image
    /// bit for bit, faster (issue 29; `tests/packets.rs`). Default on; off
    /// only to compare.
    pub packets: bool,
}

impl Default for CpuRenderer {
    fn default() -> Self {
        CpuRenderer {
            strategy: Strategy::default(),
            packets: true,
        }
    }
}

impl Renderer for CpuRenderer {
    /// Fails when a sample cannot be summed exactly
    /// ([`crate::accum::OVERFLOW_MESSAGE`]).
    fn render_region(&mut self, job: RenderJob) -> Result<RenderOutput> {
        render_job(&job, self.strategy, self.packets)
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
fn render_job(job: &RenderJob, strategy: Strategy, packets: bool) -> Result<RenderOutput> {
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
    let packets = packets && integrator.packets();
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
            let tw = t.x1 - t.x0;
            let add = |t: &mut TileAcc, x: u32, y: u32, (l, r): (Vec3, u32)| {
                let l = crate::render::clamp_sample(l, settings.sample_clamp);
                let i = ((y - t.y0) * tw + (x - t.x0)) as usize;
                t.overflow |= !t.sum[i].add(l);
                t.rays += r as u64;
            };
            if packets {
                // 4 × 2 pixel blocks (partial at the tile's edges).
                let mut shadows = Vec::new();
                for by in (t.y0..t.y1).step_by(BLOCK_H as usize) {
                    for bx in (t.x0..t.x1).step_by(BLOCK_W as usize) {
                        let mut pixels = [(bx, by); LANES];
                        let mut active: LaneMask = 0;
                        for (k, p) in pixels.iter_mut().enumerate() {
                            let (x, y) = (bx + k as u32 % BLOCK_W, by + k as u32 / BLOCK_W);
                            if x < t.x1 && y < t.y1 {
                                *p = (x, y);
                                active |= 1 << k;
                            }
                        }
                        for sample in s0..s0 + n {
                            let out = integrator.sample_block(&pixels, active, sample, &mut shadows);
                            for k in (0..LANES).filter(|k| active & (1 << k) != 0) {
                                add(t, pixels[k].0, pixels[k].1, out[k]);
                            }
                        }
                    }
                }
            } else {
                for y in t.y0..t.y1 {
                    for x in t.x0..t.x1 {
                        for sample in s0..s0 + n {
                            add(t, x, y, integrator.sample(x, y, sample));
                        }
                    }
                }
            }
            t.samples += n;
            let k = t.sum.len() as u64 * n as u64;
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
    fn trace(&self, ray: Ray, rng: &mut SampleStream) -> (Vec3, u32) {
        let first = self.query.intersect(&ray, f32::MAX);
        let mut l = Vec3::ZERO;
        let end = self.trace_from(ray, first, rng, &mut |s: ShadowTest| {
            let tr = self.transmittance(&s);
            if tr != Vec3::ZERO {
                l += s.contribution(tr);
            }
        });
        match end {
            PathEnd::Radiance(radiance, rays) => (radiance, rays),
            PathEnd::Lit { throughput, rays } => (throughput * l, rays),
        }
    }

    /// [`Self::trace`] from its first hit `first` (of `ray`), handing each
    /// shadow ray of the direct lighting to `shadow` in the order its
    /// contribution is summed: the caller tests them at once
    /// ([`Self::trace`]) or later, in packets ([`Self::sample_block`]).
    fn trace_from(
        &self,
        mut ray: Ray,
        first: Option<SceneHit>,
        rng: &mut SampleStream,
        shadow: &mut impl FnMut(ShadowTest),
    ) -> PathEnd {
        let mut throughput = Vec3::ONE;
        let mut rays = 1u32;
        let mut hit = first;
        for segment in 0..self.settings.max_depth {
            if segment > 0 {
                hit = self.query.intersect(&ray, f32::MAX);
            }
            let t_hit = hit.as_ref().map_or(f32::MAX, |h| h.t);
            if let Some(radiance) = self.query.area_light_hit(&ray, t_hit) {
                return PathEnd::Radiance(throughput * radiance, rays);
            }
            let Some(hit) = hit else {
                let env = match &self.query.scene.environment {
                    Some(map) => map.radiance(ray.dir),
                    None => self.settings.background,
                };
                return PathEnd::Radiance(throughput * env, rays);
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
                let r = self.direct_lighting(at, rng, shadow);
                return PathEnd::Lit {
                    throughput,
                    rays: rays + r,
                };
            }
            let Some(s) = bsdf::sample(&bsdf, &hit, wo, rng) else {
                return PathEnd::Radiance(Vec3::ZERO, rays);
            };
            throughput *= s.weight;
            let side = if s.transmission { -hit.n_geom } else { hit.n_geom };
            ray = Ray::new(offset_ray_origin(p, side, hit.p_err), s.wi);
            rays += 1;
        }
        PathEnd::Radiance(Vec3::ZERO, rays)
    }

    /// Camera sample `sample` of the pixels `pixels` (the lanes of
    /// `active`) as one packet: camera rays through the k-d tree together,
    /// each lane's path on its own, then all lanes' shadow rays in packets
    /// of eight. The same numbers as [`Self::sample`] of each pixel, bit for
    /// bit: the same rays and hits (`kdtree::packet`), and each lane's light
    /// summed in the same order. Only with plain occlusion shadows
    /// ([`Self::packets`]).
    fn sample_block(
        &self,
        pixels: &[(u32, u32); LANES],
        active: LaneMask,
        sample: u32,
        shadows: &mut Vec<(usize, ShadowTest)>,
    ) -> [(Vec3, u32); LANES] {
        let s = self.settings;
        let mut rngs: [SampleStream; LANES] = std::array::from_fn(|i| {
            let (x, y) = pixels[i];
            SampleStream::new(y * s.width + x, sample, s.seed)
        });
        let rays: [Ray; LANES] = std::array::from_fn(|i| {
            let (x, y) = pixels[i];
            let (jx, jy) = rngs[i].next_2d();
            Ray::new(
                self.frame.eye,
                self.frame.direction(x as f32 + jx, y as f32 + jy, s.width, s.height),
            )
        });
        let hits = self.query.intersect_packet(&rays, [f32::MAX; LANES], active);
        shadows.clear();
        let mut out = [(Vec3::ZERO, 0); LANES];
        let mut lit = [None; LANES];
        for i in (0..LANES).filter(|i| active & (1 << i) != 0) {
            match self.trace_from(rays[i], hits[i], &mut rngs[i], &mut |t| shadows.push((i, t))) {
                PathEnd::Radiance(l, r) => out[i] = (l, r),
                PathEnd::Lit { throughput, rays } => lit[i] = Some((throughput, rays)),
            }
        }
        let mut l = [Vec3::ZERO; LANES];
        for chunk in shadows.chunks(LANES) {
            let probe: [Ray; LANES] = std::array::from_fn(|k| chunk.get(k).map_or(chunk[0].1.ray, |c| c.1.ray));
            let t_max: [f32; LANES] = std::array::from_fn(|k| chunk.get(k).map_or(0.0, |c| c.1.dist));
            let lanes = ((1u32 << chunk.len()) - 1) as LaneMask;
            let blocked = self.query.occluded_packet(&probe, t_max, lanes);
            // In order: a lane's shadow rays are summed as `trace` sums them.
            for (k, (i, t)) in chunk.iter().enumerate() {
                if blocked & (1 << k) == 0 {
                    l[*i] += t.contribution(Vec3::ONE);
                }
            }
        }
        for i in 0..LANES {
            if let Some((throughput, rays)) = lit[i] {
                out[i] = (throughput * l[i], rays);
            }
        }
        out
    }

    /// Whether [`Self::sample_block`] may stand in for [`Self::sample`]:
    /// Whitted with opaque shadows (glass-tinted shadows trace each shadow
    /// ray through its glass layers, one at a time).
    fn packets(&self) -> bool {
        self.path.is_none() && !self.settings.shadows_through_glass
    }

    /// Direct lighting from every light at `at`: each light sample that can
    /// light it goes to `shadow` as a [`ShadowTest`] (whose contribution is
    /// the reflected radiance towards `at.wo` where the shadow ray is
    /// clear); returns the shadow rays made.
    fn direct_lighting(&self, at: SurfacePoint, rng: &mut SampleStream, shadow: &mut impl FnMut(ShadowTest)) -> u32 {
        let SurfacePoint { hit, bsdf, p, wo } = at;
        let scene = &self.query.scene;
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
                        shadow(ShadowTest::new(
                            hit,
                            p,
                            position,
                            bsdf::eval(bsdf, hit, wo, wi),
                            intensity,
                            cos / dist2,
                        ));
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
                                shadow(ShadowTest::new(
                                    hit,
                                    p,
                                    q,
                                    bsdf::eval(bsdf, hit, wo, wi),
                                    a.radiance,
                                    cos * cos_l * scale / dist2,
                                ));
                            }
                        }
                    }
                }
            }
        }
        rays
    }

    /// Transmittance of a shadow ray (Whitted's lights block no light, only
    /// geometry does): 1 if unoccluded, 0 if blocked, the product of glass
    /// tints when `shadows_through_glass` lets it pass through glass.
    fn transmittance(&self, s: &ShadowTest) -> Vec3 {
        let (wi, dist) = (s.ray.dir, s.dist);
        if !self.settings.shadows_through_glass {
            return if self.query.occluded(&s.ray, dist) {
                Vec3::ZERO
            } else {
                Vec3::ONE
            };
        }
        let mut ray = s.ray;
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

/// How a Whitted path ended: with its radiance, or at a lit surface whose
/// light is `throughput` times the sum of its clear shadow tests'
/// contributions. Both carry the rays traced (shadow rays included).
enum PathEnd {
    Radiance(Vec3, u32),
    Lit { throughput: Vec3, rays: u32 },
}

/// One light sample's shadow ray from a shading point to within rounding
/// of the light point ([`shadow_segment`]), and what it adds where clear:
/// `tr · eval · radiance · factor`, multiplied in that order whether the
/// ray is tested at once or later in a packet (so both sum the same bits).
#[derive(Clone, Copy, Debug)]
struct ShadowTest {
    ray: Ray,
    dist: f32,
    eval: Vec3,
    radiance: Vec3,
    factor: f32,
}

impl ShadowTest {
    /// The shadow ray from `p` (moved off the surface on the side facing
    /// `q`) to the light point `q`.
    fn new(hit: &SceneHit, p: Vec3, q: Vec3, eval: Vec3, radiance: Vec3, factor: f32) -> Self {
        let n_off = if hit.n_geom.dot(q - p) >= 0.0 {
            hit.n_geom
        } else {
            -hit.n_geom
        };
        let (origin, wi, dist) = shadow_segment(p, n_off, hit.p_err, q);
        ShadowTest {
            ray: Ray::new(origin, wi),
            dist,
            eval,
            radiance,
            factor,
        }
    }

    /// The light this sample adds through transmittance `tr`.
    #[inline]
    fn contribution(&self, tr: Vec3) -> Vec3 {
        tr * self.eval * self.radiance * self.factor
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
