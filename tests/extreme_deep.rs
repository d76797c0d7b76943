//! Deep trees: a mesh of 1M thin triangles in a 1 mm box. The build
//! completes, validates, stays within MAX_DEPTH, and both backends render
//! it alike (the GPU traversal stack, sized from the tree's depth, never
//! drops an entry: a dropped entry would lose hits the CPU finds). A build
//! with a depth limit turns the nodes at the limit into leaves and still
//! renders like brute force. See docs/robustness.md.

mod support;
use support::extreme as extreme_support;

use extreme_support::*;
use kdray::kdtree::{BuildOptions, KdTree, MAX_DEPTH};
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene};
use kdray::scene::{Bsdf, Camera, Light, Material, RenderSettings, Scene, Triangle};
use std::time::Instant;

struct Rng(u64);
impl Rng {
    fn f(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 40) as f32) / (1u64 << 24) as f32
    }
}

/// `n` slivers 0.5–1 mm long, 2e-6 mm wide and tilted 1e-9 mm out of
/// z-planes (edge ratios 250–500 and 1e6) in the box [0, 1e-3]³, all along
/// x: x splits cannot separate them, so the tree is a deep subdivision in y
/// and z. Seen from +z they overlap ~1500 deep, so camera rays stop in the
/// top layers (lavapipe cuts shader loops off at 65,535 iterations; the
/// renderer reports that as an error rather than a wrong image).
fn slivers(n: usize) -> Scene {
    let mut rng = Rng(0xdeadbeef);
    let mut triangles = Vec::with_capacity(n);
    for _ in 0..n {
        let c = Vec3::new(0.0, rng.f(), rng.f()) * 1e-3;
        let l = 5e-4 + 5e-4 * rng.f();
        let (dir, off) = (Vec3::new(l, 0.0, 0.0), Vec3::new(0.0, 2e-6, 1e-9));
        triangles.push(Triangle {
            v: [c, c + dir, c + dir + off],
            normals: None,
            uv: None,
            tangents: None,
            material: 0,
        });
    }
    Scene {
        camera: Camera {
            eye: Vec3::new(0.7e-3, 0.3e-3, 3e-3),
            look_at: Vec3::splat(0.5e-3),
            up: Vec3::Y,
            vfov_deg: 35.0,
        },
        settings: RenderSettings {
            integrator: kdray::scene::Integrator::Whitted,
            width: 32,
            height: 24,
            spp: 1,
            max_depth: 2,
            seed: 2,
            light_samples: 1,
            shadows_through_glass: false,
            background: Vec3::new(0.2, 0.2, 0.25),
            sample_clamp: None,
        },
        materials: vec![Material::new(
            "grey",
            Bsdf::Diffuse {
                albedo: Vec3::splat(0.7),
            },
        )],
        lights: vec![Light::Point {
            position: Vec3::new(0.2e-3, 0.6e-3, 4e-3),
            intensity: Vec3::splat(2e-5),
        }],
        triangles,
        spheres: vec![],
        textures: Vec::new(),
        environment: None,
    }
}

#[test]
fn million_thin_triangles_build_validate_and_render_alike() {
    let ctx = context();
    let scene = slivers(1_000_000);
    let prims = kdray::render::build_prims(&scene);
    let t0 = Instant::now();
    let tree = KdTree::build(&prims, &BuildOptions::default());
    let build_s = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    tree.validate(&prims).unwrap_or_else(|e| panic!("validate: {e}"));
    let validate_s = t0.elapsed().as_secs_f64();
    eprintln!(
        "1M slivers: build {build_s:.1} s, validate {validate_s:.1} s, depth {}, {:?}",
        tree.max_depth, tree.stats
    );
    assert!(tree.max_depth <= MAX_DEPTH, "depth {} > {MAX_DEPTH}", tree.max_depth);
    let prepared = PreparedScene {
        scene,
        tree: Some(tree),
        build_ms: build_s * 1e3,
    };
    let c = cpu("deep_1m", &prepared);
    let g = gpu(&ctx, "deep_1m", &prepared);
    let f = flip(&g, &c);
    let covered = c
        .pixels
        .iter()
        .filter(|p| **p != prepared.scene.settings.background)
        .count();
    eprintln!("1M slivers: GPU vs CPU FLIP {f:.4}, {covered} of 768 pixels see the mesh");
    assert!(covered > 200, "the mesh is not in view");
    // Same bound as tests/gpu_vs_cpu.rs.
    assert!(f <= 0.01, "GPU vs CPU FLIP {f}");
}

/// Depth limits far below what the SAH wants: nodes at the limit become
/// (large) leaves, the tree validates, reports the limit as its depth, and
/// both backends render exactly what brute force renders.
#[test]
fn depth_limited_builds_make_leaves_not_broken_trees() {
    let ctx = context();
    let scene = slivers(2_000);
    let prims = kdray::render::build_prims(&scene);
    let brute = cpu("deep_limit_brute", &PreparedScene::new(scene.clone(), AccelKind::None));
    for limit in [0, 3, 9] {
        let tree = KdTree::build(
            &prims,
            &BuildOptions {
                max_depth: limit,
                ..Default::default()
            },
        );
        tree.validate(&prims).unwrap_or_else(|e| panic!("limit {limit}: {e}"));
        assert_eq!(tree.max_depth, limit);
        let prepared = PreparedScene {
            scene: scene.clone(),
            tree: Some(tree),
            build_ms: 0.0,
        };
        let c = cpu(&format!("deep_limit{limit}"), &prepared);
        let g = gpu(&ctx, &format!("deep_limit{limit}"), &prepared);
        let (m, _) = kdray::metrics::compare(&c, &brute).unwrap();
        let f = flip(&g, &brute);
        eprintln!(
            "depth limit {limit}: CPU vs brute RMSE {:.2e}, GPU vs brute FLIP {f:.4}",
            m.rmse
        );
        assert!(m.rmse < 1e-6, "limit {limit}: {m}");
        assert!(f <= 0.01, "limit {limit}: FLIP {f}");
    }
}
