//! The traversal stack is sized from the tree's `max_depth`: a hand-built
//! tree of the maximum depth, where rays push an entry at every level,
//! renders exactly like brute force (no overflow, no lost geometry), with
//! either way of pushing (`StackPush`: branch-free or conditional).

mod support;
use support::gpu_scenes;

use gpu_scenes::*;
use kdray::gpu::{GpuRenderer, StackPush};
use kdray::kdtree::{KdNode, KdTree, MAX_DEPTH};
use kdray::math::{Aabb, Vec3};
use kdray::render::{AccelKind, PreparedScene};
use kdray::scene::{Bsdf, Camera, Light, Sphere};

/// A chain of `depth` interior nodes splitting x at `1 - i/depth` (each
/// inside the previous one's below side); every above child is an empty
/// leaf and the deepest below child holds every primitive. All geometry
/// lies at x < 0, below every plane, so the tree is exact. A ray travelling
/// in +x from the below side pushes one entry per level.
fn chain_tree(depth: u32, prims: u32, bounds: Aabb) -> KdTree {
    let mut nodes = Vec::new();
    for i in 0..depth {
        let split = 1.0 - i as f32 / depth as f32;
        nodes.push(KdNode::interior(0, split, depth + 1 + i));
    }
    nodes.push(KdNode::leaf(0, prims));
    for _ in 0..depth {
        nodes.push(KdNode::leaf(0, 0));
    }
    let mut tree = KdTree::single_leaf(&[]);
    tree.nodes = nodes;
    tree.prim_indices = (0..prims).collect();
    tree.bounds = bounds;
    tree.max_depth = depth;
    tree
}

#[test]
fn maximum_depth_tree_renders_like_brute_force() {
    let ctx = context();
    let st = settings(64, 48, 2);
    let mut s = base_scene(st.clone());
    // Camera on the below side of every plane, looking +x.
    s.camera = Camera {
        eye: Vec3::new(-6.0, 0.5, 0.0),
        look_at: Vec3::new(0.0, 0.5, 0.0),
        up: Vec3::Y,
        vfov_deg: 60.0,
    };
    let diffuse = add_material(
        &mut s,
        "d",
        Bsdf::Diffuse {
            albedo: Vec3::splat(0.7),
        },
    );
    let mirror = add_material(
        &mut s,
        "m",
        Bsdf::Metal {
            reflectance: Vec3::splat(0.8),
            fresnel: false,
            roughness: 0.0,
        },
    );
    for (i, z) in [-1.2f32, 0.0, 1.2].iter().enumerate() {
        s.spheres.push(Sphere {
            center: Vec3::new(-2.0, 0.5, *z),
            radius: 0.5,
            material: if i == 1 { mirror } else { diffuse },
        });
    }
    add_mesh_sphere(&mut s, Vec3::new(-1.0, 1.5, 0.0), 0.4, 6, 10, diffuse);
    s.lights.push(Light::Point {
        position: Vec3::new(-4.0, 3.0, 1.0),
        intensity: Vec3::splat(8.0),
    });
    let prims = s.primitive_count() as u32;
    let bounds = s
        .bounds()
        .union(&Aabb::new(Vec3::new(-3.0, -1.0, -2.0), Vec3::new(2.0, 2.0, 2.0)));
    let tree = chain_tree(MAX_DEPTH, prims, bounds);

    let brute = render_gpu(&ctx, s.clone(), AccelKind::None);
    let prepared = PreparedScene {
        scene: s,
        tree: Some(tree),
        build_ms: 0.0,
    };
    let t = std::time::Instant::now();
    let mut r = GpuRenderer::new(&ctx, &prepared).unwrap_or_else(|e| panic!("{e:#}"));
    eprintln!(
        "pipeline for depth {MAX_DEPTH}: {:.0} ms",
        t.elapsed().as_secs_f64() * 1e3
    );
    let deep = r.render(&st, &|_, _| {}).unwrap_or_else(|e| panic!("{e:#}"));
    eprintln!(
        "deep render {:.0} ms, brute force {:.0} ms",
        deep.render_ms, brute.render_ms
    );
    assert_eq!(deep.image.non_finite_count(), 0);
    assert!(brute.image.mean().x > 0.01, "scene is lit");
    let differing = brute
        .image
        .pixels
        .iter()
        .zip(&deep.image.pixels)
        .filter(|(a, b)| a != b)
        .count();
    assert_eq!(
        differing, 0,
        "deep tree image differs from brute force in {differing} pixels"
    );
    assert_eq!(deep.rays, brute.rays);
    // The other way of pushing: the same entries, a full stack included.
    let other = match r.stack_push() {
        StackPush::BranchFree => StackPush::Conditional,
        StackPush::Conditional => StackPush::BranchFree,
    };
    r.set_stack_push(other).unwrap_or_else(|e| panic!("{e:#}"));
    let again = r.render(&st, &|_, _| {}).unwrap_or_else(|e| panic!("{e:#}"));
    assert!(
        again.image == deep.image,
        "{other:?} push: the deep tree's image differs"
    );
    assert_eq!(again.rays, deep.rays);
}

/// Both ways of pushing render a shipped scene's real tree (the cow and
/// spheres, Whitted, and the path-traced Cornell box) to the same bits
/// and rays.
#[test]
fn both_push_modes_render_the_same_bits() {
    let ctx = context();
    for (name, w, h) in [("default.toml", 48, 36), ("cornell_path.toml", 32, 32)] {
        let prepared = prepare_with_tree(shipped(name, w, h, 2));
        let st = prepared.scene.settings.clone();
        let mut r = GpuRenderer::new(&ctx, &prepared).unwrap_or_else(|e| panic!("{e:#}"));
        let mut outs = Vec::new();
        for push in [StackPush::BranchFree, StackPush::Conditional] {
            r.set_stack_push(push).unwrap_or_else(|e| panic!("{e:#}"));
            outs.push(r.render(&st, &|_, _| {}).unwrap_or_else(|e| panic!("{e:#}")));
        }
        assert!(outs[0].image == outs[1].image, "{name}: the push modes' images differ");
        assert_eq!(outs[0].rays, outs[1].rays, "{name}");
        eprintln!("{name}: same bits, {} rays", outs[0].rays);
    }
}

/// A tree whose recorded `max_depth` understates its real depth would let
/// the stack overflow; the renderer refuses it.
#[test]
fn understated_depth_is_rejected() {
    let ctx = context();
    let mut s = base_scene(settings(8, 8, 1));
    let m = add_material(&mut s, "d", Bsdf::Diffuse { albedo: Vec3::ONE });
    s.spheres.push(Sphere {
        center: Vec3::new(-1.0, 0.0, 0.0),
        radius: 0.5,
        material: m,
    });
    let mut tree = chain_tree(10, 1, s.bounds());
    tree.max_depth = 3;
    let prepared = PreparedScene {
        scene: s,
        tree: Some(tree),
        build_ms: 0.0,
    };
    let err = GpuRenderer::new(&ctx, &prepared).err().expect("must be rejected");
    assert!(format!("{err:#}").contains("max_depth"), "{err:#}");
}
