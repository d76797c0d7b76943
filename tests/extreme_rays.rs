//! Awkward ray directions and origins, rendered on both backends:
//! axis-parallel camera rays (exactly zero direction components, and
//! components below the 2^-80 clamp), an eye exactly on the k-d tree's split
//! planes, rays grazing a plane (an eye in the floor plane), and rays inside
//! spheres (radius 1 and 1e6). The ray-query versions (vs brute force) are in
//! tests/kdtree.rs (`check_queries`: axis-parallel rays, rays starting on
//! and lying in split planes). See docs/robustness.md.

mod support;
use support::extreme as extreme_support;
use support::gpu_scenes;

use extreme_support::*;
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene};
use kdray::scene::{Bsdf, Camera, Light, Material, RenderSettings, Scene, Sphere};

fn settings(w: u32, h: u32, spp: u32) -> RenderSettings {
    RenderSettings {
        integrator: kdray::scene::Integrator::Whitted,
        width: w,
        height: h,
        spp,
        max_depth: 4,
        seed: 11,
        light_samples: 1,
        shadows_through_glass: false,
        background: Vec3::new(0.1, 0.2, 0.3),
        sample_clamp: None,
    }
}

fn scene(camera: Camera, settings: RenderSettings) -> Scene {
    Scene {
        camera,
        settings,
        materials: vec![
            Material::new(
                "grey",
                Bsdf::Diffuse {
                    albedo: Vec3::splat(0.6),
                },
            ),
            Material::new(
                "mirror",
                Bsdf::Metal {
                    reflectance: Vec3::splat(0.9),
                    fresnel: false,
                    roughness: 0.0,
                },
            ),
        ],
        lights: vec![],
        triangles: vec![],
        spheres: vec![],
        textures: Vec::new(),
        environment: None,
    }
}

/// Axis-aligned unit cubes on a lattice: their faces are where the SAH
/// splits, and one face lies in the plane x = 0.25 the camera rays run in.
fn add_lattice(s: &mut Scene) {
    for i in 0..4 {
        for j in 0..3 {
            let c = Vec3::new(0.25 + 0.5 * i as f32, -1.0 + 0.75 * j as f32, -0.6);
            gpu_scenes::add_quad(s, c, Vec3::new(0.25, 0.0, 0.0), Vec3::new(0.0, 0.25, 0.0), 0);
            gpu_scenes::add_quad(s, c, Vec3::new(0.0, 0.25, 0.0), Vec3::new(0.0, 0.0, 0.25), 0);
            gpu_scenes::add_quad(s, c, Vec3::new(0.0, 0.0, 0.25), Vec3::new(0.25, 0.0, 0.0), 0);
        }
    }
}

/// vfov 0: every camera ray is exactly (0, 0, -1), two zero components;
/// vfov 1e-28°: components ~1e-30, below `MIN_DIR_COMPONENT` (2^-80), so the
/// slab tests run on the clamped reciprocal. All rays run along the line
/// x = 0.25, y = 0.25: in the plane x = 0.25 of lattice faces (a split
/// plane), between their y ranges, to a wall lit head-on by a point light
/// on the same line (the shadow rays run in the plane too): every pixel is
/// `albedo/π · I / d²`.
#[test]
fn axis_parallel_camera_rays_both_backends() {
    let ctx = context();
    let mut failures = Vec::new();
    for (name, vfov) in [("zero_components", 0.0f32), ("tiny_components", 1e-28)] {
        let eye = Vec3::new(0.25, 0.25, 5.0);
        let mut s = scene(
            Camera {
                eye,
                look_at: Vec3::new(0.25, 0.25, 0.0),
                up: Vec3::Y,
                vfov_deg: vfov,
            },
            settings(32, 24, 2),
        );
        add_lattice(&mut s);
        gpu_scenes::add_quad(
            &mut s,
            Vec3::new(-3.0, -3.0, -1.0),
            Vec3::new(6.0, 0.0, 0.0),
            Vec3::new(0.0, 6.0, 0.0),
            0,
        );
        s.lights.push(Light::Point {
            position: Vec3::new(0.25, 0.25, 2.0),
            intensity: Vec3::splat(9.0),
        });
        let d = s.camera.frame(32, 24).direction(3.3, 7.7, 32, 24);
        assert!(d.x.abs() < 8.3e-25 && d.y.abs() < 8.3e-25 && d.z == -1.0, "{d:?}");
        let want = 0.6 / std::f64::consts::PI * 9.0 / 9.0;
        let imgs = both(&ctx, &format!("axis_{name}"), s);
        for (backend, img) in [("cpu", &imgs[0]), ("gpu", &imgs[1])] {
            let worst = img
                .pixels
                .iter()
                .map(|p| (p.x as f64 - want).abs() / want)
                .fold(0.0, f64::max);
            eprintln!("{name} {backend}: worst relative error {worst:.2e}");
            // One point, seen by every ray: only f32 rounding.
            if worst > 1e-5 {
                failures.push(format!("{name} {backend}: worst relative error {worst}"));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The eye placed exactly on split planes of the built tree (one per axis):
/// the k-d renders of both backends must match the brute-force one.
#[test]
fn eye_on_split_planes_matches_brute_force() {
    let ctx = context();
    let mut s = scene(
        Camera {
            eye: Vec3::ZERO,
            look_at: Vec3::new(0.8, -0.4, -0.6),
            up: Vec3::Y,
            vfov_deg: 70.0,
        },
        settings(48, 36, 2),
    );
    add_lattice(&mut s);
    gpu_scenes::add_quad(
        &mut s,
        Vec3::new(-3.0, -1.0, 3.0),
        Vec3::new(6.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -6.0),
        1,
    );
    s.lights.push(Light::Point {
        position: Vec3::new(0.6, 1.5, 1.0),
        intensity: Vec3::splat(4.0),
    });
    let tree = PreparedScene::new(s.clone(), AccelKind::Kd).tree.unwrap();
    // The first split found on each axis, walking the nodes in order.
    let mut eye = Vec3::new(0.3, 0.1, 0.2);
    for axis in 0..3 {
        let split = tree
            .nodes
            .iter()
            .find(|n| !n.is_leaf() && n.axis() == axis)
            .map(|n| n.split())
            .unwrap_or_else(|| panic!("no split on axis {axis}"));
        eye[axis] = split;
    }
    eprintln!("eye on split planes: {eye:?}");
    s.camera.eye = eye;
    s.camera.look_at = eye + Vec3::new(0.8, -0.4, -0.6);
    let kd = PreparedScene::new(s.clone(), AccelKind::Kd);
    let brute = PreparedScene::new(s, AccelKind::None);
    let c = cpu("split_eye_kd", &kd);
    let b = cpu("split_eye_brute", &brute);
    let g = gpu(&ctx, "split_eye_kd", &kd);
    let (m, _) = kdray::metrics::compare(&c, &b).unwrap();
    let f = flip(&g, &b);
    eprintln!(
        "eye on split planes: CPU kd vs brute RMSE {:.2e}, GPU kd vs CPU brute FLIP {f:.4}",
        m.rmse
    );
    // Same rays, same primitives: the tree may only change the order of
    // equal-distance ties, which never changes a pixel here.
    assert!(m.rmse < 1e-6, "CPU kd vs brute force: {m}");
    // GPU vs CPU: the agreement bound of tests/gpu_vs_cpu.rs.
    assert!(f <= 0.01, "GPU kd vs brute force: FLIP {f}");
}

/// The eye exactly in the plane y = 0 of a large floor, looking along it:
/// rays going down start on the plane and must not hit it at t ≈ 0 (the
/// floor is seen edge-on: zero area). Every pixel is background except the
/// lit sphere's. Then the eye 1e-3 above the floor: grazing rays at
/// angles down to ~1e-4 rad, k-d vs brute force and GPU vs CPU.
#[test]
fn grazing_rays_along_the_floor_plane() {
    let ctx = context();
    let build = |eye_y: f32| {
        let mut s = scene(
            Camera {
                eye: Vec3::new(0.0, eye_y, 4.0),
                look_at: Vec3::new(0.0, eye_y, 0.0),
                up: Vec3::Y,
                vfov_deg: 40.0,
            },
            settings(48, 36, 2),
        );
        gpu_scenes::add_quad(
            &mut s,
            Vec3::new(-50.0, 0.0, 50.0),
            Vec3::new(100.0, 0.0, 0.0),
            Vec3::new(0.0, 0.0, -100.0),
            0,
        );
        s.spheres.push(Sphere {
            center: Vec3::new(0.0, 0.5, 0.0),
            radius: 0.4,
            material: 0,
        });
        s.lights.push(Light::Point {
            position: Vec3::new(1.0, 2.0, 3.0),
            intensity: Vec3::splat(6.0),
        });
        s
    };
    let s = build(0.0);
    let bg = s.settings.background;
    let (center, radius) = (Vec3::new(0.0, 0.5, 0.0).as_dvec3(), 0.4f64);
    let frame = s.camera.frame(48, 36);
    let imgs = both(&ctx, "graze_in_plane", s);
    for (backend, img) in [("cpu", &imgs[0]), ("gpu", &imgs[1])] {
        let mut floor_pixels = 0;
        for y in 0..36 {
            for x in 0..48 {
                // Pixels whose whole footprint misses the sphere (a margin
                // of one pixel for the jitter) must be background.
                let d = frame.direction(x as f32 + 0.5, y as f32 + 0.5, 48, 36).as_dvec3();
                let oc = frame.eye.as_dvec3() - center;
                let b = oc.dot(d);
                let dist2 = oc.length_squared() - b * b;
                let margin = 0.05;
                if dist2.sqrt() > radius + margin && img.get(x, y) != bg {
                    floor_pixels += 1;
                }
            }
        }
        eprintln!("eye in the floor plane, {backend}: {floor_pixels} non-background pixels off the sphere");
        assert_eq!(floor_pixels, 0, "{backend}: the edge-on floor was hit");
        let sphere_pixels = img.pixels.iter().filter(|p| **p != bg).count();
        assert!(
            sphere_pixels > 50,
            "{backend}: the sphere is missing ({sphere_pixels} pixels)"
        );
    }
    let s = build(1e-3);
    let kd = PreparedScene::new(s.clone(), AccelKind::Kd);
    let brute = PreparedScene::new(s, AccelKind::None);
    let c = cpu("graze_1e-3", &kd);
    let b = cpu("graze_1e-3_brute", &brute);
    let g = gpu(&ctx, "graze_1e-3", &kd);
    let (m, _) = kdray::metrics::compare(&c, &b).unwrap();
    let f = flip(&g, &c);
    eprintln!("grazing 1e-3: kd vs brute RMSE {:.2e}, GPU vs CPU FLIP {f:.4}", m.rmse);
    assert!(m.rmse < 1e-6, "{m}");
    assert!(f <= 0.01, "GPU vs CPU FLIP {f}");
}

/// The camera inside a diffuse sphere with a point light at its centre:
/// every point of the inside is at distance r from the light and faces it,
/// so the image is uniform, `albedo/π · I / r²`. Radius 1 and 1e6 (the
/// intensity scaled by r², so the expected value is the same).
#[test]
fn rays_inside_spheres_see_a_uniform_wall() {
    let ctx = context();
    let mut failures = Vec::new();
    for (name, r) in [("r1", 1.0f32), ("r1e6", 1e6)] {
        let c = Vec3::new(0.3, -0.2, 0.1) * r;
        let mut s = scene(
            Camera {
                eye: c + Vec3::new(0.5, 0.2, -0.1) * r,
                look_at: c + Vec3::new(-1.0, 0.3, 0.2) * r,
                up: Vec3::Y,
                vfov_deg: 90.0,
            },
            settings(32, 24, 1),
        );
        s.spheres.push(Sphere {
            center: c,
            radius: r,
            material: 0,
        });
        s.lights.push(Light::Point {
            position: c,
            intensity: Vec3::splat(3.0 * r * r),
        });
        let want = 0.6 / std::f64::consts::PI * 3.0;
        let imgs = both(&ctx, &format!("inside_sphere_{name}"), s);
        for (backend, img) in [("cpu", &imgs[0]), ("gpu", &imgs[1])] {
            let worst = img
                .pixels
                .iter()
                .map(|p| (p.x as f64 - want).abs() / want)
                .fold(0.0, f64::max);
            eprintln!("inside sphere {name} {backend}: worst relative error {worst:.2e}");
            // f32 rounding of |p - c|² only; a self-shadowed pixel is 0.
            if worst > 1e-3 {
                failures.push(format!("{name} {backend}: worst relative error {worst}"));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Every camera ray exactly (0, 1, 0) (vfov 0), lying in the root split
/// plane x = 0.5 of a hand-built tree whose only triangle touches that
/// plane with an edge from the *above* side: the ray is below-first by the
/// tie rule, and only the "ray starts on the plane: visit both sides over
/// the same interval" rule reaches the triangle. Every pixel must see it,
/// on both backends (tests/kdtree.rs
/// `ray_lying_in_split_plane_reaches_prims_touching_it` is the CPU query
/// version).
#[test]
fn rays_lying_in_a_split_plane_reach_its_other_side() {
    use kdray::kdtree::{BuildOptions, BuildStats, KdNode, KdTree};
    let ctx = context();
    let mut s = scene(
        Camera {
            eye: Vec3::new(0.5, 0.0, 0.0),
            look_at: Vec3::new(0.5, 1.0, 0.0),
            up: Vec3::Z,
            vfov_deg: 0.0,
        },
        settings(16, 12, 1),
    );
    s.triangles.push(kdray::scene::Triangle {
        v: [
            Vec3::new(0.5, 0.5, -1.0),
            Vec3::new(0.5, 0.5, 1.0),
            Vec3::new(1.0, 0.5, 0.0),
        ],
        normals: None,
        uv: None,
        tangents: None,
        material: 0,
    });
    s.lights.push(Light::Point {
        position: Vec3::new(0.7, -1.0, 0.0),
        intensity: Vec3::splat(2.0),
    });
    let prims = kdray::render::build_prims(&s);
    let mut tree = KdTree::build(&prims, &BuildOptions::default());
    tree.bounds.min.x = 0.0;
    tree.nodes = vec![KdNode::interior(0, 0.5, 2), KdNode::leaf(0, 0), KdNode::leaf(0, 1)];
    tree.prim_indices = vec![0];
    tree.max_depth = 1;
    tree.stats = BuildStats {
        nodes: 3,
        leaves: 2,
        empty_leaves: 1,
        prim_refs: 1,
        max_depth: 1,
        ..tree.stats
    };
    tree.validate(&prims).unwrap();
    let bg = s.settings.background;
    let prepared = PreparedScene {
        scene: s,
        tree: Some(tree),
        build_ms: 0.0,
    };
    for (backend, img) in [
        ("cpu", cpu("in_split_plane", &prepared)),
        ("gpu", gpu(&ctx, "in_split_plane", &prepared)),
    ] {
        let missed = img.pixels.iter().filter(|p| **p == bg).count();
        eprintln!("rays in the split plane, {backend}: {missed} of 192 pixels missed the triangle");
        assert_eq!(
            missed, 0,
            "{backend}: rays in the split plane missed the triangle beyond it"
        );
        assert!(img.pixels[0].x > 0.0, "{backend}: the triangle is not lit");
    }
}
