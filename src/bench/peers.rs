//! `kdray bench --peers`: the same mesh and the same rays through a peer
//! library's acceleration structure, next to our k-d tree (feature
//! `peers`).
//!
//! Peer: [obvhs](https://crates.io/crates/obvhs) 0.4, a PLOC-built
//! compressed 8-wide BVH (CWBVH) with SIMD traversal, built with its
//! `medium_build` preset ("around the same build time as Embree") and its
//! own Möller–Trumbore triangle test. Both sides run single-threaded on the
//! same triangles (the model only) and the same ray sets, closest hit.
//! Agreement counts rays whose hit/miss and distance (relative 1e-4) agree;
//! the two triangle tests differ on exact edge hits, so a few disagreements
//! on shared edges are expected.

use super::stats::{Summary, summary_or_nan as summary};
use crate::geometry::{WatertightRay, intersect_triangle};
use crate::kdtree::{BuildOptions, BuildPrim, KdTree, TraversalStats};
use crate::math::{Ray, Vec3};
use glam_obvhs::Vec3A;
use obvhs::BvhBuildParams;
use obvhs::cwbvh::builder::build_cwbvh_from_tris;
use obvhs::ray::RayHit;
use std::time::{Duration, Instant};

/// One acceleration structure's figures, each over the runs (median and
/// min–max).
#[derive(Clone, Debug)]
pub struct PeerRow {
    pub name: String,
    /// Build time, single-threaded (ms).
    pub build_ms: Summary,
    /// Build time on every core of rayon's global pool (ms).
    pub build_all_cores_ms: Summary,
    /// Closest-hit throughput, single-threaded (million rays per second):
    /// primary and random rays.
    pub primary_mrays: Summary,
    pub random_mrays: Summary,
}

/// Our k-d tree and obvhs's CWBVH on the same input.
#[derive(Clone, Debug)]
pub struct PeerFigures {
    pub triangles: usize,
    pub rows: Vec<PeerRow>,
    /// Rays (primary + random) on which both agree, and the total.
    pub agree: usize,
    pub total: usize,
}

fn va(v: Vec3) -> Vec3A {
    Vec3A::new(v.x, v.y, v.z)
}

/// The time in seconds of each of `runs` calls of `f` (at least one), and
/// the last result.
fn timed<T>(runs: usize, mut f: impl FnMut() -> T) -> (Vec<f64>, T) {
    let mut secs = Vec::new();
    let mut out = None;
    for _ in 0..runs.max(1) {
        let t0 = Instant::now();
        let r = f();
        secs.push(t0.elapsed().as_secs_f64());
        out = Some(r);
    }
    (secs, out.expect("runs ≥ 1"))
}

/// Builds both structures over `tris` and traces `primary` and `random`
/// (closest hit) through each, `runs` times (each run timed on its own).
pub fn compare(tris: &[[Vec3; 3]], primary: &[Ray], random: &[Ray], runs: usize) -> PeerFigures {
    let prims: Vec<BuildPrim> = tris.iter().map(|t| BuildPrim::Triangle(*t)).collect();
    // One thread, as obvhs's build here (`kdray bench`'s build table has
    // the all-cores figure).
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");
    let (kd_build, tree) = timed(runs, || one.install(|| KdTree::build(&prims, &BuildOptions::default())));
    let (kd_build_all, _) = timed(runs, || KdTree::build(&prims, &BuildOptions::default()));
    let kd_trace = |rays: &[Ray]| -> Vec<Option<f32>> {
        rays.iter()
            .map(|r| {
                let wr = WatertightRay::new(r);
                let mut st = TraversalStats::default();
                tree.intersect(r, f32::MAX, &mut st, |p, t_best| {
                    intersect_triangle(&wr, &tris[p as usize], 0.0, t_best).map(|h| h.t)
                })
                .map(|(_, t)| t)
            })
            .collect()
    };
    let (kd_p, kd_hits_p) = timed(runs, || kd_trace(primary));
    let (kd_r, kd_hits_r) = timed(runs, || kd_trace(random));

    let otris: Vec<obvhs::triangle::Triangle> = tris
        .iter()
        .map(|t| obvhs::triangle::Triangle {
            v0: va(t[0]),
            v1: va(t[1]),
            v2: va(t[2]),
        })
        .collect();
    let build = || build_cwbvh_from_tris(&otris, BvhBuildParams::medium_build(), &mut Duration::default());
    // obvhs's `parallel` feature builds on rayon's current pool: one thread
    // inside `one`, every core outside it.
    let (bvh_build, bvh) = timed(runs, || one.install(build));
    let (bvh_build_all, _) = timed(runs, build);
    let bvh_trace = |rays: &[Ray]| -> Vec<Option<f32>> {
        rays.iter()
            .map(|r| {
                let ray = obvhs::ray::Ray::new(va(r.origin), va(r.dir), 0.0, f32::INFINITY);
                let mut hit = RayHit::none();
                bvh.ray_traverse(ray, &mut hit, |ray, id| {
                    otris[bvh.primitive_indices[id] as usize].intersect(ray)
                })
                .then_some(hit.t)
            })
            .collect()
    };
    let (bvh_p, bvh_hits_p) = timed(runs, || bvh_trace(primary));
    let (bvh_r, bvh_hits_r) = timed(runs, || bvh_trace(random));

    let same = |a: &Option<f32>, b: &Option<f32>| match (a, b) {
        (None, None) => true,
        (Some(x), Some(y)) => (x - y).abs() <= 1e-4 * x.abs().max(y.abs()).max(1e-6),
        _ => false,
    };
    let agree = kd_hits_p.iter().zip(&bvh_hits_p).filter(|(a, b)| same(a, b)).count()
        + kd_hits_r.iter().zip(&bvh_hits_r).filter(|(a, b)| same(a, b)).count();
    let ms = |secs: &[f64]| summary(secs.iter().map(|s| s * 1e3));
    let mrays = |n: usize, secs: &[f64]| summary(secs.iter().map(|s| n as f64 / s.max(1e-12) / 1e6));
    // Seconds of: the serial build, the all-cores build, the primary rays,
    // the random rays.
    let row = |name: &str, [build, build_all, p, r]: [&[f64]; 4]| PeerRow {
        name: name.into(),
        build_ms: ms(build),
        build_all_cores_ms: ms(build_all),
        primary_mrays: mrays(primary.len(), p),
        random_mrays: mrays(random.len(), r),
    };
    PeerFigures {
        triangles: tris.len(),
        rows: vec![
            row(
                "kdray k-d tree (SAH, Wald–Havran, watertight test)",
                [&kd_build, &kd_build_all, &kd_p, &kd_r],
            ),
            row(
                "obvhs 0.4 CWBVH (PLOC, medium_build, Möller–Trumbore)",
                [&bvh_build, &bvh_build_all, &bvh_p, &bvh_r],
            ),
        ],
        agree,
        total: primary.len() + random.len(),
    }
}
