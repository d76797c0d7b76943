//! Ray packets (`kdtree::packet`, issue 29) against single rays: the same
//! closest hit (primitive, `t`, normals: every bit) and the same occlusion,
//! on the meshes, on hard rays (aimed at vertices and edges, grazing,
//! starting on surfaces and on split planes), and whole images with packets
//! on and off equal bit for bit, at ordinary and extreme scales.
//!
//! Broken on purpose once each, these tests fail: the below and above
//! intervals swapped for mixed-sign (any-hit) lanes, and the SIMD
//! rejection filter counting an edge function of 0 as positive. (Dropping
//! the `SLAB_WIDEN` widening of the near interval is not caught here: it
//! matters at rounding-sized distances from split planes, which the single
//! walk's own tests, `tests/extreme_watertight.rs`, aim at.)

mod support;

use kdray::bench::scenes::find_mesh;
use kdray::cpu::{CpuRenderer, SceneHit, SceneQuery};
use kdray::geometry::{WatertightRay, intersect_triangle};
use kdray::kdtree::{LANES, Packet};
use kdray::math::{Ray, Vec3};
use kdray::render::{AccelKind, PreparedScene, Renderer};
use kdray::scene::{Scene, load_scene_or_model};
use std::path::Path;
use support::xorshift::Rng;

/// A hit's primitive, `t`, geometric and shading normals and side, as bits.
type HitBits = (u32, u32, [u32; 3], [u32; 3], bool);

/// Every bit of what shading reads from a hit.
fn hit_bits(h: &Option<SceneHit>) -> Option<HitBits> {
    h.map(|h| {
        (
            h.prim,
            h.t.to_bits(),
            h.n_geom.to_array().map(f32::to_bits),
            h.n_shading.to_array().map(f32::to_bits),
            h.front_face,
        )
    })
}

/// What a set of packets exercised.
#[derive(Default, Debug)]
struct Tally {
    packets: u64,
    /// Packets that went through the tree together ([`Packet::coherent`]).
    coherent: u64,
    lanes: u64,
    hits: u64,
    occluded: u64,
}

/// Compares one packet with its rays one at a time: closest hits at
/// `t_max`, and occlusion at `t_max` and at each lane's own hit distance
/// (just short of it and exactly at it: the open end of the interval).
fn compare(q: &SceneQuery, rays: &[Ray; LANES], active: u8, t_max: [f32; LANES], what: &str, tally: &mut Tally) {
    let packet = Packet {
        rays: *rays,
        t_max,
        active,
    };
    tally.packets += 1;
    tally.coherent += packet.coherent() as u64;
    let got = q.intersect_packet(rays, t_max, active);
    let mut at_hit = t_max;
    for i in 0..LANES {
        let want = if active & (1 << i) != 0 {
            q.intersect(&rays[i], t_max[i])
        } else {
            None
        };
        assert_eq!(
            hit_bits(&got[i]),
            hit_bits(&want),
            "{what}: lane {i}, ray {:?}",
            rays[i]
        );
        if active & (1 << i) != 0 {
            tally.lanes += 1;
            tally.hits += want.is_some() as u64;
        }
        if let Some(h) = want {
            at_hit[i] = h.t;
        }
    }
    let short: [f32; LANES] = at_hit.map(|t| t * 0.999_999);
    for limit in [t_max, at_hit, short] {
        let blocked = q.occluded_packet(rays, limit, active);
        for i in 0..LANES {
            let want = active & (1 << i) != 0 && q.occluded(&rays[i], limit[i]);
            assert_eq!(
                blocked & (1 << i) != 0,
                want,
                "{what}: occlusion of lane {i} at {}, ray {:?}",
                limit[i],
                rays[i]
            );
            tally.occluded += want as u64;
        }
    }
}

fn prepared(path: &Path) -> PreparedScene {
    let scene = load_scene_or_model(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .scene;
    PreparedScene::new(scene, AccelKind::Kd)
}

/// Packets of the kinds a renderer makes and the hard cases, on `scene`.
fn packets_on(scene: &PreparedScene, per_kind: usize, seed: u64) -> Tally {
    let q = SceneQuery::new(scene);
    let tris = &scene.scene.triangles;
    let tree = scene.tree.as_ref().unwrap();
    let (lo, hi) = (tree.bounds.min, tree.bounds.max);
    let ext = hi - lo;
    let mut rng = Rng(seed);
    let mut tally = Tally::default();
    let all = u8::MAX;
    for _ in 0..per_kind {
        let k = (rng.f() * tris.len() as f32) as usize % tris.len();
        let near = |j: usize| &tris[(k + j) % tris.len()];
        let o = lo - 0.5 * ext + 2.0 * ext * rng.v();
        // Camera-like: one origin, eight directions into a small cone
        // around a triangle (neighbours in the file are near in space).
        let c = (near(0).v[0] + near(0).v[1] + near(0).v[2]) / 3.0;
        let spread = 0.01 * ext.length();
        let rays = std::array::from_fn(|_| Ray::new(o, (c + spread * (rng.v() - 0.5) - o).normalize()));
        compare(&q, &rays, all, [f32::MAX; LANES], "camera", &mut tally);
        // A partial camera packet (a block at the image's edge), its
        // unused lanes holding NaN rays that must stay masked off.
        let partial = 0b0110_1101u8;
        let rays = std::array::from_fn(|i| {
            if partial & (1 << i) != 0 {
                rays[i]
            } else {
                Ray::new(Vec3::NAN, Vec3::NAN)
            }
        });
        compare(&q, &rays, partial, [f32::MAX; LANES], "partial camera", &mut tally);
        // Exactly at vertices and edge midpoints of neighbouring
        // triangles (edge functions 0), from one origin.
        let rays = std::array::from_fn(|j| {
            let t = near(j / 2);
            let target = if j % 2 == 0 {
                t.v[j / 2 % 3]
            } else {
                0.5 * (t.v[0] + t.v[1])
            };
            Ray::new(o, (target - o).normalize())
        });
        compare(&q, &rays, all, [f32::MAX; LANES], "vertex/edge", &mut tally);
        // Grazing: parallel rays along a triangle's plane, tilted by 1e-3
        // or 1e-6, through points spread over it.
        let t = near(0);
        let n = (t.v[1] - t.v[0]).cross(t.v[2] - t.v[0]).normalize_or_zero();
        let tangent = (t.v[1] - t.v[0]).normalize_or_zero();
        let tilt = if rng.f() < 0.5 { 1e-3 } else { 1e-6 };
        let d = (tangent + tilt * n).normalize_or_zero();
        if d != Vec3::ZERO {
            let rays = std::array::from_fn(|_| {
                let (s, u) = (rng.f() * 0.5, rng.f() * 0.5);
                let p = t.v[0] + s * (t.v[1] - t.v[0]) + u * (t.v[2] - t.v[0]);
                Ray::new(p - 0.5 * ext.length() * d, d)
            });
            compare(&q, &rays, all, [f32::MAX; LANES], "grazing", &mut tally);
        }
        // Bounce-like: from points on neighbouring triangles into one
        // hemisphere, with finite and infinite ends.
        let w = rng.dir();
        let rays = std::array::from_fn(|j| {
            let t = near(j);
            let (s, u) = (rng.f() * 0.5, rng.f() * 0.5);
            let p = t.v[0] + s * (t.v[1] - t.v[0]) + u * (t.v[2] - t.v[0]);
            Ray::new(p, (w + 0.2 * (rng.v() - 0.5)).normalize())
        });
        let t_max = std::array::from_fn(|j| if j % 2 == 0 { f32::MAX } else { rng.f() * ext.length() });
        compare(&q, &rays, all, t_max, "surface", &mut tally);
        // Shadow-like: from points on the surface to points of a panel
        // (any directions: occlusion packets mix signs).
        let panel = hi + Vec3::new(0.0, 0.5 * ext.y, 0.0);
        let rays = std::array::from_fn(|j| {
            let t = near(j);
            let p = (t.v[0] + t.v[1] + t.v[2]) / 3.0;
            let to = panel - ext * Vec3::new(rng.f(), 0.0, rng.f()) - p;
            Ray::new(p + 1e-4 * ext.length() * n, to.normalize())
        });
        compare(&q, &rays, all, [f32::MAX; LANES], "shadow", &mut tally);
        // Axis-parallel (|d| = 0 on two axes: single rays, by
        // `Packet::coherent`, for closest hits; packets for occlusion),
        // and a partial packet.
        let axis = [Vec3::X, Vec3::Y, Vec3::Z, -Vec3::X, -Vec3::Y, -Vec3::Z][(rng.f() * 6.0) as usize % 6];
        let rays = std::array::from_fn(|_| Ray::new(lo + ext * rng.v(), axis));
        compare(&q, &rays, all, [f32::MAX; LANES], "axis", &mut tally);
        compare(&q, &rays, 0b1010_0110, [f32::MAX; LANES], "partial", &mut tally);
    }
    tally
}

#[test]
fn packets_find_the_single_rays_hits_on_the_meshes() {
    let mut used = Vec::new();
    for (i, name) in [
        "dragknob.obj",
        "eight.obj",
        "cow.obj",
        "bear.obj",
        "man.obj",
        "bunny00.obj",
    ]
    .iter()
    .enumerate()
    {
        let Some(path) = find_mesh(name) else { continue };
        used.push(*name);
        let tally = packets_on(&prepared(&path), 150, 0x5EED + i as u64);
        println!("{name}: {tally:?}");
        // The packet path itself must have run, and found things.
        assert!(
            tally.coherent * 3 > tally.packets,
            "{name}: few coherent packets: {tally:?}"
        );
        assert!(tally.hits * 3 > tally.lanes, "{name}: too few hits to test: {tally:?}");
        assert!(tally.occluded > 0, "{name}: {tally:?}");
    }
    // The repository's own scenes/meshes hold five of them.
    assert!(used.len() >= 5, "meshes found: {used:?}");
}

/// Scales and offsets that stress the arithmetic: a tiny mesh, a huge one,
/// and a small one far from the origin.
#[test]
fn packets_find_the_single_rays_hits_at_extreme_scales() {
    let path = find_mesh("cow.obj").expect("scenes/meshes/cow.obj");
    let base = load_scene_or_model(&path).unwrap().scene;
    for (s, t) in [
        (1e-4f32, Vec3::ZERO),
        (1e4, Vec3::ZERO),
        (1e-1, Vec3::new(1e3, -2e3, 5e2)),
    ] {
        let scene = support::extreme::transformed(&base, s, t);
        let tally = packets_on(&PreparedScene::new(scene, AccelKind::Kd), 60, 7);
        println!("scale {s}, offset {t}: {tally:?}");
        assert!(
            tally.coherent * 3 > tally.packets && tally.hits * 3 > tally.lanes,
            "{tally:?}"
        );
    }
}

/// Lanes that start exactly on a split plane leave a closest-hit packet
/// (`Walk::retrace`) and are traced alone; any-hit packets keep them. Both
/// give the single rays' answers.
#[test]
fn lanes_starting_on_a_split_plane_get_the_single_rays_hits() {
    let path = find_mesh("cow.obj").expect("scenes/meshes/cow.obj");
    let scene = prepared(&path);
    let q = SceneQuery::new(&scene);
    let tree = scene.tree.as_ref().unwrap();
    let verts: Vec<[Vec3; 3]> = scene.scene.triangles.iter().map(|t| t.v).collect();
    let mut rng = Rng(11);
    let mut retraced = 0;
    let mut tally = Tally::default();
    // The first interior nodes' planes.
    let planes: Vec<(usize, f32)> = tree
        .nodes
        .iter()
        .filter(|n| !n.is_leaf())
        .take(40)
        .map(|n| (n.axis(), n.split()))
        .collect();
    for &(axis, split) in &planes {
        let c = 0.5 * (tree.bounds.min + tree.bounds.max);
        let mut o = c + 0.3 * (tree.bounds.max - tree.bounds.min) * (rng.v() - 0.5);
        o[axis] = split;
        let w = rng.dir();
        let rays: [Ray; LANES] = std::array::from_fn(|j| {
            let mut oj = o + 0.01 * (rng.v() - 0.5);
            // Half the lanes exactly on the plane.
            if j % 2 == 0 {
                oj[axis] = split;
            }
            Ray::new(oj, (w + 0.1 * (rng.v() - 0.5)).normalize())
        });
        let packet = Packet {
            rays,
            t_max: [f32::MAX; LANES],
            active: u8::MAX,
        };
        if packet.coherent() {
            let wr: [WatertightRay; LANES] = std::array::from_fn(|i| WatertightRay::new(&rays[i]));
            let mut t_best = [f32::MAX; LANES];
            let walk = tree.intersect_packet(&packet, &mut t_best, |prim, lanes, t_best| {
                for i in (0..LANES).filter(|i| lanes & (1 << i) != 0) {
                    if let Some(h) = intersect_triangle(&wr[i], &verts[prim as usize], 0.0, t_best[i]) {
                        t_best[i] = t_best[i].min(h.t);
                    }
                }
                0
            });
            retraced += walk.retrace.count_ones();
        }
        compare(&q, &rays, u8::MAX, [f32::MAX; LANES], "on a split plane", &mut tally);
    }
    println!("{tally:?}, {retraced} lanes retraced");
    assert!(retraced > 0, "no lane met its split plane: {tally:?}");
    assert!(tally.coherent > 0 && tally.hits > 0, "{tally:?}");
}

/// Whole renders: packets change no pixel's bits (Whitted scenes with area
/// and point lights, mirrors and glass, spheres and meshes; the bunny
/// scene also at extreme scales). Glass-tinted shadows keep single rays.
#[test]
fn renders_with_packets_equal_renders_without_bit_for_bit() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let load = |file: &str| {
        let mut s = load_scene_or_model(&root.join(file))
            .unwrap_or_else(|e| panic!("{file}: {e}"))
            .scene;
        // Not multiples of the 16-pixel tiles and 4 × 2 blocks: partial
        // packets at the right and bottom edges.
        s.settings.width = 50;
        s.settings.height = 37;
        s.settings.spp = 2;
        s
    };
    let mut scenes: Vec<(String, Scene)> = [
        "bench_direct.toml",
        "default.toml",
        "cornell.toml",
        "glass.toml",
        "many_lights.toml",
        "transforms.toml",
        "bunny.toml",
    ]
    .iter()
    .map(|f| (f.to_string(), load(f)))
    .collect();
    // glass.toml asks for glass-tinted shadows: once without (packets), and
    // once as it is (single rays) below.
    for (name, s) in &mut scenes {
        if name == "glass.toml" {
            s.settings.shadows_through_glass = false;
        }
    }
    let bunny = load("bench_direct.toml");
    for (s, t) in [(1e-4f32, Vec3::ZERO), (1e4, Vec3::splat(3e4))] {
        scenes.push((
            format!("bench_direct at scale {s}, offset {t}"),
            support::extreme::transformed(&bunny, s, t),
        ));
    }
    let mut with_glass_shadows = load("glass.toml");
    with_glass_shadows.settings.shadows_through_glass = true;
    scenes.push(("glass.toml, shadows through glass".into(), with_glass_shadows));
    for (name, scene) in scenes {
        if scene.settings.integrator != kdray::scene::Integrator::Whitted {
            continue;
        }
        let p = PreparedScene::new(scene, AccelKind::Kd);
        let render = |packets: bool| {
            CpuRenderer {
                packets,
                ..Default::default()
            }
            .render(&p, &p.scene.settings, &|_, _| {}, None)
            .unwrap()
        };
        let (a, b) = (render(true), render(false));
        let bits = |img: &kdray::image::Image| {
            img.pixels
                .iter()
                .map(|v| v.to_array().map(f32::to_bits))
                .collect::<Vec<_>>()
        };
        let differ = bits(&a.image)
            .iter()
            .zip(bits(&b.image))
            .filter(|(x, y)| **x != *y)
            .count();
        assert_eq!(differ, 0, "{name}: {differ} pixels differ");
        assert_eq!(a.rays, b.rays, "{name}: rays traced");
        let lit = a.image.pixels.iter().filter(|v| v.max_element() > 0.0).count();
        println!("{name}: identical, {lit} lit pixels, {} rays", a.rays);
        assert!(lit > 0, "{name}: black image");
    }
}

/// A `t_plane` that underflows to 0 off the plane (origin 0, split at the
/// smallest subnormal, `d.x = 4`): the single walk takes it as "plane
/// behind" and visits the origin's side only, and so must an any-hit
/// packet (a review found it entering both). Hand-built tree: the split
/// on x, primitive 0 below, primitive 1 above; only primitive 1 "blocks".
#[test]
fn an_underflowed_plane_distance_visits_what_the_single_walk_visits() {
    use kdray::kdtree::{KdNode, KdTree, TraversalStats};
    use kdray::math::Aabb;
    let split = f32::from_bits(1);
    let tree = KdTree {
        nodes: vec![KdNode::interior(0, split, 2), KdNode::leaf(0, 1), KdNode::leaf(1, 1)],
        prim_indices: vec![0, 1],
        bounds: Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0)),
        max_depth: 1,
        stats: Default::default(),
    };
    let ray = Ray::new(Vec3::ZERO, Vec3::new(4.0, 0.5, 0.25));
    assert_eq!((split - 0.0) * (1.0 / 4.0), 0.0, "t_plane must underflow");
    let single = tree.occluded(&ray, 10.0, &mut TraversalStats::default(), |prim, _| prim == 1);
    let packet = Packet {
        rays: [ray; LANES],
        t_max: [10.0; LANES],
        active: u8::MAX,
    };
    let blocked = tree.occluded_packet(&packet, |prim, lanes, _| if prim == 1 { lanes } else { 0 });
    assert!(!single, "the single walk visits the origin's side only");
    assert_eq!(blocked, 0, "the packet entered the far side");
    // Closest hit: the lanes are retraced alone, and say so.
    let mut t_best = [10.0; LANES];
    let walk = tree.intersect_packet(&packet, &mut t_best, |_, _, _| 0);
    assert_eq!(walk.retrace, u8::MAX);
}
