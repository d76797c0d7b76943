//! CPU ray kernels over [`SceneQuery`], parallel with rayon: the
//! brute-force comparison kernel (primary + one shadow ray per pixel on a
//! subset of rows) and the ray-throughput sets (primary, shadow, random).

use super::scenes::light_target;
use crate::cpu::SceneQuery;
use crate::math::{Ray, Vec3, offset_ray_origin};
use crate::render::PreparedScene;
use crate::rng::SampleStream;
use rayon::prelude::*;
use std::time::Instant;

/// Shadow ray from a hit point towards `target`, stopping just short of it.
fn shadow_ray(p: Vec3, n_geom: Vec3, p_err: f32, target: Vec3) -> (Ray, f32) {
    let o = offset_ray_origin(p, n_geom, p_err);
    let d = target - o;
    let dist = d.length();
    (Ray::new(o, d / dist.max(1e-20)), dist * 0.999)
}

/// Traces, for every pixel of the given image rows, one primary ray through
/// the pixel centre and, if it hits, one shadow ray to the first light's
/// centre. Parallel over the pixels (not the rows), so a single row keeps
/// every core busy. Returns (seconds, rays traced).
pub fn row_kernel(prepared: &PreparedScene, width: u32, height: u32, rows: &[u32]) -> (f64, u64) {
    let q = SceneQuery::new(prepared);
    let frame = prepared.scene.camera.frame(width, height);
    let target = light_target(&prepared.scene);
    let pixels: Vec<(u32, u32)> = rows.iter().flat_map(|&y| (0..width).map(move |x| (x, y))).collect();
    let t0 = Instant::now();
    let rays: u64 = pixels
        .par_iter()
        .with_min_len(16)
        .map(|&(x, y)| {
            let dir = frame.direction(x as f32 + 0.5, y as f32 + 0.5, width, height);
            let ray = Ray::new(frame.eye, dir);
            if let (Some(h), Some(t)) = (q.intersect(&ray, f32::MAX), target) {
                let (s, tmax) = shadow_ray(ray.at(h.t), h.n_geom, h.p_err, t);
                std::hint::black_box(q.occluded(&s, tmax));
                2
            } else {
                1
            }
        })
        .sum();
    (t0.elapsed().as_secs_f64(), rays)
}

/// The three ray sets of the throughput benchmark.
pub struct RaySets {
    /// Image width of `primary` (row-major).
    pub width: u32,
    /// Jittered camera rays, one per pixel of a `w×h` image.
    pub primary: Vec<Ray>,
    /// From every primary hit towards the first light (with `t_max`).
    pub shadow: Vec<(Ray, f32)>,
    /// Origins uniform in the model's bounds, directions uniform on the
    /// sphere (incoherent).
    pub random: Vec<Ray>,
}

/// Generates the ray sets for `prepared` (deterministic). `model_bounds`
/// is where random rays start.
pub fn ray_sets(prepared: &PreparedScene, w: u32, h: u32, model_bounds: crate::math::Aabb) -> RaySets {
    let frame = prepared.scene.camera.frame(w, h);
    let primary: Vec<Ray> = (0..w * h)
        .into_par_iter()
        .map(|i| {
            let mut rng = SampleStream::new(i, 0, 0x00BE_7C11);
            let (jx, jy) = rng.next_2d();
            let dir = frame.direction((i % w) as f32 + jx, (i / w) as f32 + jy, w, h);
            Ray::new(frame.eye, dir)
        })
        .collect();
    let q = SceneQuery::new(prepared);
    let target = light_target(&prepared.scene);
    let shadow: Vec<(Ray, f32)> = match target {
        Some(t) => primary
            .par_iter()
            .filter_map(|r| {
                q.intersect(r, f32::MAX)
                    .map(|h| shadow_ray(r.at(h.t), h.n_geom, h.p_err, t))
            })
            .collect(),
        None => Vec::new(),
    };
    let random: Vec<Ray> = (0..w * h)
        .into_par_iter()
        .map(|i| {
            let mut rng = SampleStream::new(i, 1, 0x0A11_D0E5);
            let (a, b) = rng.next_2d();
            let (c, d) = rng.next_2d();
            let o = model_bounds.min + Vec3::new(a, b, c) * model_bounds.extent();
            let z = 1.0 - 2.0 * d;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = 2.0 * std::f32::consts::PI * rng.next_1d();
            Ray::new(o, Vec3::new(r * phi.cos(), r * phi.sin(), z))
        })
        .collect();
    RaySets {
        width: w,
        primary,
        shadow,
        random,
    }
}

/// Seconds to find the closest hit of every ray (all cores).
pub fn time_intersect(q: &SceneQuery, rays: &[Ray]) -> f64 {
    let t0 = Instant::now();
    let hits = rays.par_iter().filter(|r| q.intersect(r, f32::MAX).is_some()).count();
    std::hint::black_box(hits);
    t0.elapsed().as_secs_f64()
}

/// Seconds to answer the any-hit query of every ray (all cores).
pub fn time_occluded(q: &SceneQuery, rays: &[(Ray, f32)]) -> f64 {
    let t0 = Instant::now();
    let hits = rays.par_iter().filter(|(r, t)| q.occluded(r, *t)).count();
    std::hint::black_box(hits);
    t0.elapsed().as_secs_f64()
}
