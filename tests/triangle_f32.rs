//! The watertight triangle test with its f32 early rejection
//! (`geometry::intersect_triangle`, issue 29) against the f64 test alone
//! (`intersect_triangle_f64`): the same result bit for bit (hit or miss,
//! `t`, barycentrics) and the same closest hits, on the project's meshes
//! and on the hard rays (aimed exactly at vertices and edges, grazing along
//! a triangle's plane, axis-parallel, starting on a surface). Removing the
//! filter's exactness (e.g. treating an f32 edge function that rounded to 0
//! as negative) makes it fail.

mod support;

use kdray::bench::scenes::find_mesh;
use kdray::geometry::{TriHit, WatertightRay, intersect_triangle, intersect_triangle_f64};
use kdray::kdtree::bench::read_obj_triangles;
use kdray::kdtree::{BuildOptions, BuildPrim, KdTree, TraversalStats};
use kdray::math::{Ray, Vec3};
use support::xorshift::Rng;

/// Rays of six kinds, `per_kind` each, over triangles `tris` in `lo..hi`.
fn hard_rays(tris: &[[Vec3; 3]], lo: Vec3, hi: Vec3, per_kind: usize, rng: &mut Rng) -> Vec<(&'static str, Ray)> {
    let ext = hi - lo;
    let outside = |rng: &mut Rng| lo - 0.5 * ext + 2.0 * ext * rng.v();
    let mut out = Vec::new();
    for _ in 0..per_kind {
        let tri = tris[(rng.f() * tris.len() as f32) as usize % tris.len()];
        let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize_or_zero();
        // Random through the bounds (incoherent).
        out.push(("random", Ray::new(lo + ext * rng.v(), rng.dir())));
        // Exactly at a vertex and at an edge's midpoint: edge functions 0.
        let o = outside(rng);
        let vtx = tri[(rng.f() * 3.0) as usize % 3];
        out.push(("vertex", Ray::new(o, (vtx - o).normalize())));
        let mid = 0.5 * (tri[0] + tri[1]);
        out.push(("edge", Ray::new(o, (mid - o).normalize())));
        // Grazing: along the plane, tilted by 1e-3 or 1e-6 rad, through
        // the triangle's centroid.
        let c = (tri[0] + tri[1] + tri[2]) / 3.0;
        let tangent = (tri[1] - tri[0]).normalize_or_zero();
        let tilt = if rng.f() < 0.5 { 1e-3 } else { 1e-6 };
        let d = (tangent + tilt * n).normalize_or_zero();
        if d != Vec3::ZERO {
            out.push(("grazing", Ray::new(c - 0.5 * ext.length() * d, d)));
        }
        // Axis-parallel from a random point of the bounds, and through the
        // centroid (its dominant-axis shear is exactly 0).
        let axis = [Vec3::X, Vec3::Y, Vec3::Z, -Vec3::X, -Vec3::Y, -Vec3::Z][(rng.f() * 6.0) as usize % 6];
        out.push(("axis", Ray::new(lo + ext * rng.v(), axis)));
        out.push(("axis", Ray::new(c - ext.length() * axis, axis)));
        // From a point on the surface (a bounce), into the hemisphere of
        // either side.
        let (s, t) = (rng.f(), rng.f());
        let (s, t) = if s + t > 1.0 { (1.0 - s, 1.0 - t) } else { (s, t) };
        let p = tri[0] + s * (tri[1] - tri[0]) + t * (tri[2] - tri[0]);
        out.push(("surface", Ray::new(p, rng.dir())));
    }
    out
}

/// How the two tests compared over a set of rays.
#[derive(Default, Debug)]
struct Tally {
    /// (ray, triangle) pairs the traversal met, those the f64 test hit, and
    /// those where the two results differ in any bit.
    pairs: u64,
    pair_hits: u64,
    pair_differ: u64,
    /// Closest hits: rays, those hitting, and those whose closest
    /// (primitive, t) differs.
    rays: u64,
    ray_hits: u64,
    ray_differ: u64,
}

/// Bit for bit: the f32 edge functions only reject what the f64 ones
/// reject (see `intersect_triangle`), and every other triangle gets the f64
/// test itself, so no tolerance applies.
fn same(a: Option<TriHit>, b: Option<TriHit>) -> bool {
    let bits = |h: Option<TriHit>| h.map(|h| [h.t.to_bits(), h.u.to_bits(), h.v.to_bits()]);
    bits(a) == bits(b)
}

fn compare(tris: &[[Vec3; 3]], tree: &KdTree, rays: &[(&'static str, Ray)], tally: &mut Tally) {
    for (kind, ray) in rays {
        let wr = WatertightRay::new(ray);
        let mut st = TraversalStats::default();
        // Every pair the traversal meets, at the full interval.
        tree.intersect(ray, f32::MAX, &mut st, |p, _| {
            let v = &tris[p as usize];
            let a = intersect_triangle(&wr, v, 0.0, f32::MAX);
            let b = intersect_triangle_f64(&wr, v, 0.0, f32::MAX);
            tally.pairs += 1;
            tally.pair_hits += b.is_some() as u64;
            if !same(a, b) {
                tally.pair_differ += 1;
                eprintln!("{kind} ray {ray:?}, triangle {p}: f32 {a:?}, f64 {b:?}");
            }
            None
        });
        let closest = |f: fn(&WatertightRay, &[Vec3; 3], f32, f32) -> Option<TriHit>| {
            tree.intersect(ray, f32::MAX, &mut TraversalStats::default(), |p, tb| {
                f(&wr, &tris[p as usize], 0.0, tb).map(|h| h.t)
            })
        };
        let (a, b) = (closest(intersect_triangle), closest(intersect_triangle_f64));
        tally.rays += 1;
        tally.ray_hits += b.is_some() as u64;
        if a.map(|(p, t)| (p, t.to_bits())) != b.map(|(p, t)| (p, t.to_bits())) {
            tally.ray_differ += 1;
            eprintln!("{kind} ray {ray:?}: closest f32 {a:?}, f64 {b:?}");
        }
    }
}

fn mesh_triangles(prims: &[BuildPrim]) -> Vec<[Vec3; 3]> {
    prims
        .iter()
        .filter_map(|p| match *p {
            BuildPrim::Triangle(v) => Some(v),
            BuildPrim::Sphere { .. } => None,
        })
        .collect()
}

#[test]
fn f32_triangle_test_finds_the_f64_hits_on_the_meshes() {
    let mut used = Vec::new();
    let mut total = Tally::default();
    for (i, name) in [
        "dragknob.obj",
        "eight.obj",
        "cow.obj",
        "bear.obj",
        "man.obj",
        "bunny00.obj",
        "refined_elephant.obj",
    ]
    .iter()
    .enumerate()
    {
        let Some(path) = find_mesh(name) else { continue };
        used.push(*name);
        let prims = read_obj_triangles(&path).unwrap();
        let tris = mesh_triangles(&prims);
        let tree = KdTree::build(&prims, &BuildOptions::default());
        let (lo, hi) = (tree.bounds.min, tree.bounds.max);
        let rays = hard_rays(&tris, lo, hi, 600, &mut Rng(0x9E37_79B9 + i as u64));
        let mut tally = Tally::default();
        compare(&tris, &tree, &rays, &mut tally);
        println!("{name}: {tally:?}");
        assert_eq!(tally.pair_differ, 0, "{name}: results differ (above)");
        assert_eq!(tally.ray_differ, 0, "{name}: closest hits differ (above)");
        assert!(
            tally.ray_hits * 4 > tally.rays,
            "{name}: too few hits to test: {tally:?}"
        );
        total.pairs += tally.pairs;
        total.pair_hits += tally.pair_hits;
        total.rays += tally.rays;
        total.ray_hits += tally.ray_hits;
    }
    // The repository's own scenes/meshes hold five of them.
    assert!(used.len() >= 5, "meshes found: {used:?}");
    println!("all: {used:?}, {total:?}");
}

/// Scales and offsets that stress the f32 products: tiny triangles far from
/// the ray origin (the case that made the test f64), huge coordinates, a
/// mesh near 1e-20 whose products are subnormal or 0, and one near 1e19
/// whose products overflow f32 (±∞, or NaN for ∞ − ∞).
#[test]
fn f32_triangle_test_finds_the_f64_hits_at_extreme_scales() {
    let path = find_mesh("cow.obj").expect("scenes/meshes/cow.obj");
    let prims = read_obj_triangles(&path).unwrap();
    for (scale, offset) in [
        (1e-4f32, Vec3::ZERO),
        (1e-4, Vec3::splat(1.0)),
        (1e-3, Vec3::new(1e3, -2e3, 5e2)),
        (1e4, Vec3::ZERO),
        (1e-20, Vec3::ZERO),
        (1e15, Vec3::splat(3e15)),
        (1e19, Vec3::ZERO),
    ] {
        let moved: Vec<BuildPrim> = prims
            .iter()
            .map(|p| match *p {
                BuildPrim::Triangle(v) => BuildPrim::Triangle(v.map(|x| x * scale + offset)),
                s => s,
            })
            .collect();
        let tris = mesh_triangles(&moved);
        let tree = KdTree::build(&moved, &BuildOptions::default());
        let (lo, hi) = (tree.bounds.min, tree.bounds.max);
        let rays = hard_rays(&tris, lo, hi, 300, &mut Rng(0xC0FF_EE00 ^ scale.to_bits() as u64));
        let mut tally = Tally::default();
        compare(&tris, &tree, &rays, &mut tally);
        println!("cow × {scale} + {offset:?}: {tally:?}");
        assert_eq!(tally.pair_differ, 0, "scale {scale}: results differ (above)");
        assert_eq!(tally.ray_differ, 0, "scale {scale}: closest hits differ (above)");
        assert!(
            tally.ray_hits * 8 > tally.rays,
            "scale {scale}: too few hits: {tally:?}"
        );
    }
}
