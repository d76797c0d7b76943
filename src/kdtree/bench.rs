//! Helpers for build benchmarks (`kdray bench`, the timing tests): a minimal
//! mesh reader and scene multipliers, independent of the scene loader.

use super::{BuildOptions, BuildPrim, KdTree};
use crate::math::Vec3;
use std::time::{Duration, Instant};

/// Reads the triangles of an OBJ file that uses only `v` and `f` lines
/// (polygons are fanned; `v/vt/vn` references and negative indices are
/// accepted; everything else is ignored).
pub fn read_obj_triangles(path: &std::path::Path) -> Result<Vec<BuildPrim>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut verts: Vec<Vec3> = Vec::new();
    let mut tris = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let c: Vec<f32> = it.take(3).map(|s| s.parse().unwrap_or(f32::NAN)).collect();
                if c.len() != 3 || c.iter().any(|x| x.is_nan()) {
                    return Err(format!("{}:{}: bad vertex", path.display(), ln + 1));
                }
                verts.push(Vec3::new(c[0], c[1], c[2]));
            }
            Some("f") => {
                let mut idx = Vec::new();
                for s in it {
                    let i: i64 = s
                        .split('/')
                        .next()
                        .and_then(|x| x.parse().ok())
                        .ok_or_else(|| format!("{}:{}: bad face", path.display(), ln + 1))?;
                    let i = if i < 0 { verts.len() as i64 + i } else { i - 1 };
                    if i < 0 || i as usize >= verts.len() {
                        return Err(format!("{}:{}: index out of range", path.display(), ln + 1));
                    }
                    idx.push(i as usize);
                }
                for k in 2..idx.len() {
                    tris.push(BuildPrim::Triangle([verts[idx[0]], verts[idx[k - 1]], verts[idx[k]]]));
                }
            }
            _ => {}
        }
    }
    Ok(tris)
}

/// `k³` copies of `prims` on a grid, spaced 1.5× the scene's largest extent
/// apart (a simple way to get million-primitive scenes from one mesh).
pub fn replicate_grid(prims: &[BuildPrim], k: usize) -> Vec<BuildPrim> {
    let b = prims
        .iter()
        .fold(crate::math::Aabb::EMPTY, |b, p| b.union(&super::build::prim_bounds(p)));
    let step = 1.5 * b.extent().max_element().max(1e-3);
    let mut out = Vec::with_capacity(prims.len() * k * k * k);
    for x in 0..k {
        for y in 0..k {
            for z in 0..k {
                let d = step * Vec3::new(x as f32, y as f32, z as f32);
                out.extend(prims.iter().map(|p| match *p {
                    BuildPrim::Triangle(v) => BuildPrim::Triangle([v[0] + d, v[1] + d, v[2] + d]),
                    BuildPrim::Sphere { center, radius } => BuildPrim::Sphere {
                        center: center + d,
                        radius,
                    },
                }));
            }
        }
    }
    out
}

/// Builds `reps` times (at least once) on one thread and returns the last
/// tree and the fastest wall-clock build time (the minimum filters out
/// interference from other processes).
pub fn time_build(prims: &[BuildPrim], opts: &BuildOptions, reps: usize) -> (KdTree, Duration) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");
    pool.install(|| time_build_all_cores(prims, opts, reps))
}

/// [`time_build`] with the default build on every core of rayon's pool
/// (its subtrees in parallel; the same tree).
pub fn time_build_all_cores(prims: &[BuildPrim], opts: &BuildOptions, reps: usize) -> (KdTree, Duration) {
    let mut best = Duration::MAX;
    let mut tree = None;
    for _ in 0..reps.max(1) {
        let t0 = Instant::now();
        let t = KdTree::build(prims, opts);
        best = best.min(t0.elapsed());
        tree = Some(t);
    }
    (tree.unwrap(), best)
}
