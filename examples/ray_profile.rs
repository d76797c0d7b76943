//! One thread tracing `kdray bench`'s ray sets through the k-d tree, for
//! instruction counts (issue 29):
//! `cargo run --release --example ray_profile -- [MESH.obj] [W H]`
//! (default bunny00.obj at 160 × 120). Prints each set's rays, hits,
//! Mrays/s, a hash of the hit primitives and the sum of the hit distances,
//! so two builds can be shown to find the same hits. The work is in
//! `trace_set` (never inlined), which callgrind can count alone:
//!
//! ```text
//! valgrind --tool=callgrind --collect-atstart=no --toggle-collect='*trace_set*' \
//!     target/release/examples/ray_profile
//! ```

use kdray::bench::rays::ray_sets;
use kdray::bench::scenes::mesh_scene;
use kdray::cpu::SceneQuery;
use kdray::math::{Aabb, Ray};
use kdray::render::{AccelKind, PreparedScene};
use std::time::Instant;

/// Closest hits (`t_max = None`) or any-hit queries of every ray, one
/// thread: (hits, a hash of the hit primitives in ray order, the sum of
/// the hit distances).
#[inline(never)]
fn trace_set(q: &SceneQuery, rays: &[(Ray, f32)], closest: bool) -> (u64, u64, f64) {
    let (mut hits, mut prims, mut sum) = (0u64, 0u64, 0.0f64);
    for (r, t_max) in rays {
        if closest {
            if let Some(h) = q.intersect(r, *t_max) {
                hits += 1;
                prims = prims.wrapping_mul(31).wrapping_add(h.prim as u64);
                sum += h.t as f64;
            }
        } else if q.occluded(r, *t_max) {
            hits += 1;
        }
    }
    (hits, prims, sum)
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let mesh = args.get(1).map_or("bunny00.obj", String::as_str);
    let w: u32 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(160);
    let h: u32 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(120);
    let bs = mesh_scene(mesh)?;
    let bounds = bs.scene.triangles[..bs.model_triangles]
        .iter()
        .fold(Aabb::EMPTY, |b, t| b.union(&t.bounds()));
    let prepared = PreparedScene::new(bs.scene.clone(), AccelKind::Kd);
    let sets = ray_sets(&prepared, w, h, bounds);
    let q = SceneQuery::new(&prepared);
    let far = |rays: &[Ray]| rays.iter().map(|r| (*r, f32::MAX)).collect::<Vec<_>>();
    for (name, rays, closest) in [
        ("primary", far(&sets.primary), true),
        ("shadow", sets.shadow.clone(), false),
        ("random", far(&sets.random), true),
    ] {
        let t0 = Instant::now();
        let (hits, prims, sum) = trace_set(&q, &rays, closest);
        let s = t0.elapsed().as_secs_f64();
        println!(
            "{name}: {} rays, {hits} hits, {:.2} Mrays/s, prims {prims:016x}, sum t {sum:.6}",
            rays.len(),
            rays.len() as f64 / s / 1e6
        );
    }
    Ok(())
}
