//! Degenerate geometry in one rendered scene: zero-area (collinear and
//! point) triangles, duplicate vertices, coplanar overlapping triangles,
//! triangles lying exactly in split planes, thousands of primitives at one
//! point, spheres of radius 0 and 1e6. The tree builds, validates, stays
//! within MAX_DEPTH; both backends render it without NaN and like brute
//! force. The build-only versions (with NaN and infinite primitives too)
//! are in tests/kdtree.rs (`coincident_and_degenerate_inputs`,
//! `flat_scenes_and_prims_in_split_planes`). See docs/robustness.md.

mod support;
use support::extreme as extreme_support;
use support::gpu_scenes;

use extreme_support::*;
use kdray::kdtree::MAX_DEPTH;
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene};
use kdray::scene::{AreaLight, Bsdf, Camera, Light, Material, RenderSettings, Scene, Sphere, Triangle};

fn tri(s: &mut Scene, v: [Vec3; 3], material: u32) {
    s.triangles.push(Triangle {
        v,
        normals: None,
        uv: None,
        tangents: None,
        material,
    });
}

fn degenerate_scene() -> Scene {
    let mut s = Scene {
        camera: Camera {
            eye: Vec3::new(0.2, 1.4, 3.5),
            look_at: Vec3::new(0.0, 0.4, 0.0),
            up: Vec3::Y,
            vfov_deg: 45.0,
        },
        settings: RenderSettings {
            integrator: kdray::scene::Integrator::Whitted,
            width: 64,
            height: 48,
            spp: 2,
            max_depth: 4,
            seed: 9,
            light_samples: 2,
            shadows_through_glass: false,
            background: Vec3::new(0.1, 0.1, 0.15),
            sample_clamp: None,
        },
        materials: vec![
            Material::new(
                "grey",
                Bsdf::Diffuse {
                    albedo: Vec3::splat(0.7),
                },
            ),
            Material::new(
                "red",
                Bsdf::Diffuse {
                    albedo: Vec3::new(0.8, 0.3, 0.2),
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
        lights: vec![
            Light::Area(AreaLight {
                corner: Vec3::new(-0.5, 2.5, -0.5),
                edge_u: Vec3::new(1.0, 0.0, 0.0),
                edge_v: Vec3::new(0.0, 0.0, 1.0),
                radiance: Vec3::splat(5.0),
            }),
            Light::Point {
                position: Vec3::new(-1.5, 1.5, 1.5),
                intensity: Vec3::splat(2.0),
            },
        ],
        triangles: vec![],
        spheres: vec![],
        textures: Vec::new(),
        environment: None,
    };
    // The ground: a sphere of radius 1e6 whose top is y = 0.
    s.spheres.push(Sphere {
        center: Vec3::new(0.0, -1e6, 0.0),
        radius: 1e6,
        material: 0,
    });
    // Zero-area triangles in view: collinear, a point, two equal vertices.
    for k in 0..200 {
        let c = Vec3::new(-1.0 + 0.01 * k as f32, 0.3 + 0.002 * k as f32, 0.5);
        tri(
            &mut s,
            [c, c + Vec3::new(0.1, 0.05, 0.0), c + Vec3::new(0.2, 0.1, 0.0)],
            1,
        );
        tri(&mut s, [c; 3], 1);
        tri(&mut s, [c, c, c + Vec3::Y * 0.1], 1);
    }
    // Coplanar overlapping triangles: a quad, the same quad triangulated
    // the other way, and a shifted copy, all in z = -0.5 (one material, so
    // which of the tied hits wins does not change a pixel).
    let (q0, u, v) = (
        Vec3::new(-0.9, 0.0, -0.5),
        Vec3::new(0.8, 0.0, 0.0),
        Vec3::new(0.0, 0.8, 0.0),
    );
    gpu_scenes::add_quad(&mut s, q0, u, v, 1);
    tri(&mut s, [q0, q0 + u, q0 + v], 1);
    tri(&mut s, [q0 + u, q0 + u + v, q0 + v], 1);
    gpu_scenes::add_quad(&mut s, q0 + 0.3 * u + 0.2 * v, u, v, 1);
    // Axis-aligned quads on the lattice x, y, z = k/4: exactly in the
    // planes the SAH splits at. A mirror box of them on the right.
    for k in 0..4 {
        let c = Vec3::new(0.25 + 0.25 * k as f32, 0.0, -0.25);
        gpu_scenes::add_quad(&mut s, c, Vec3::new(0.0, 0.5, 0.0), Vec3::new(0.0, 0.0, 0.5), 2);
        gpu_scenes::add_quad(
            &mut s,
            c,
            Vec3::new(0.25, 0.0, 0.0),
            Vec3::new(0.0, 0.25 * (k + 1) as f32, 0.0),
            0,
        );
    }
    // Thousands of primitives at one point: 3000 point triangles, 1000
    // radius-0 spheres, and 2000 copies of one small real triangle.
    let p = Vec3::new(0.0, 0.5, 0.4);
    for _ in 0..3000 {
        tri(&mut s, [p; 3], 1);
    }
    for _ in 0..1000 {
        s.spheres.push(Sphere {
            center: p,
            radius: 0.0,
            material: 1,
        });
    }
    for _ in 0..2000 {
        tri(
            &mut s,
            [p, p + Vec3::new(0.1, 0.0, 0.0), p + Vec3::new(0.0, 0.1, 0.05)],
            0,
        );
    }
    // A radius-0 sphere elsewhere, and a normal sphere touching the ground.
    s.spheres.push(Sphere {
        center: Vec3::new(-0.5, 0.3, 1.0),
        radius: 0.0,
        material: 0,
    });
    s.spheres.push(Sphere {
        center: Vec3::new(-0.6, 0.3, 0.9),
        radius: 0.3,
        material: 2,
    });
    s
}

#[test]
fn degenerate_geometry_builds_validates_and_renders() {
    let ctx = context();
    let scene = degenerate_scene();
    let prims = kdray::render::build_prims(&scene);
    let kd = PreparedScene::new(scene.clone(), AccelKind::Kd);
    let tree = kd.tree.as_ref().unwrap();
    tree.validate(&prims).unwrap_or_else(|e| panic!("validate: {e}"));
    eprintln!(
        "degenerate: {} prims, depth {}, {:?}",
        prims.len(),
        tree.max_depth,
        tree.stats
    );
    assert!(tree.max_depth <= MAX_DEPTH);
    // The radius-1e6 ground must not stop the tree from subdividing the
    // 1 m scene on it: before the builder's MIN_GAIN fix this tree had 11
    // nodes (6 leaves for 6,625 primitives) and the GPU render ran past
    // lavapipe's loop limit.
    assert!(tree.stats.nodes > 100, "{:?}", tree.stats);
    let c = cpu("degenerate", &kd);
    let g = gpu(&ctx, "degenerate", &kd);
    let b = cpu("degenerate_brute", &PreparedScene::new(scene, AccelKind::None));
    let fb = flip(&c, &b);
    let f = flip(&g, &c);
    eprintln!("degenerate: CPU kd vs brute FLIP {fb:.4}, GPU vs CPU FLIP {f:.4}");
    // Not bit-equal: the coplanar copies tie, the tree and brute force pick
    // different ones, and their error bounds (so their ray offsets) differ;
    // near the ground's contacts that decides shadow rays, because the
    // radius-1e6 sphere's surface is only defined to ~0.06 (ulp(1e6)) in
    // f32. Both within the GPU/CPU agreement bound of tests/gpu_vs_cpu.rs.
    assert!(fb <= 0.01, "kd vs brute force: FLIP {fb}");
    assert!(f <= 0.01, "GPU vs CPU: FLIP {f}");
}
