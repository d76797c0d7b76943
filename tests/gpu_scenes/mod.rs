//! Scenes built in code for the GPU tests (shared by `tests/gpu*.rs`).
#![allow(dead_code)]

use kdray::gpu::{GpuContext, GpuRenderer};
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene, RenderOutput};
use kdray::scene::{Camera, Light, Material, RenderSettings, Scene, Sphere, Triangle};

/// The GPU context for a test: FAILS (never skips) without an adapter, and
/// prints the adapter so CI logs show what ran.
pub fn context() -> GpuContext {
    let ctx = GpuContext::new().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e:#}"));
    eprintln!("adapter: {}", ctx.adapter_name());
    ctx
}

pub fn settings(width: u32, height: u32, spp: u32) -> RenderSettings {
    RenderSettings {
        width,
        height,
        spp,
        max_depth: 8,
        seed: 7,
        light_samples: 1,
        shadows_through_glass: false,
        background: Vec3::new(0.1, 0.12, 0.15),
    }
}

pub fn base_scene(settings: RenderSettings) -> Scene {
    Scene {
        camera: Camera {
            eye: Vec3::new(0.0, 1.0, 4.0),
            look_at: Vec3::new(0.0, 0.7, 0.0),
            up: Vec3::Y,
            vfov_deg: 50.0,
        },
        settings,
        materials: Vec::new(),
        material_names: Vec::new(),
        lights: Vec::new(),
        triangles: Vec::new(),
        spheres: Vec::new(),
    }
}

pub fn add_material(s: &mut Scene, name: &str, m: Material) -> u32 {
    s.materials.push(m);
    s.material_names.push(name.to_string());
    (s.materials.len() - 1) as u32
}

/// Two triangles `corner, corner+u, corner+u+v, corner+v` (normal u × v).
pub fn add_quad(s: &mut Scene, corner: Vec3, u: Vec3, v: Vec3, material: u32) {
    let q = [corner, corner + u, corner + u + v, corner + v];
    for t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
        s.triangles.push(Triangle {
            v: t,
            normals: None,
            material,
        });
    }
}

/// A UV sphere of `2·rings·segments` smooth-shaded triangles.
pub fn add_mesh_sphere(s: &mut Scene, c: Vec3, r: f32, rings: u32, segments: u32, material: u32) {
    let p = |i: u32, j: u32| {
        let th = std::f32::consts::PI * i as f32 / rings as f32;
        let ph = 2.0 * std::f32::consts::PI * j as f32 / segments as f32;
        Vec3::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin())
    };
    for i in 0..rings {
        for j in 0..segments {
            let (a, b, cc, d) = (p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1));
            for t in [[a, cc, b], [a, d, cc]] {
                if (t[1] - t[0]).cross(t[2] - t[0]).length() < 1e-9 {
                    continue;
                }
                s.triangles.push(Triangle {
                    v: t.map(|n| c + r * n),
                    normals: Some(t),
                    material,
                });
            }
        }
    }
}

/// A floor, a back wall, one area light above.
pub fn room(s: &mut Scene) {
    let white = add_material(s, "white", Material::Diffuse { albedo: Vec3::splat(0.75) });
    let red = add_material(s, "red", Material::Diffuse { albedo: Vec3::new(0.7, 0.15, 0.1) });
    add_quad(s, Vec3::new(-3.0, 0.0, 3.0), Vec3::new(6.0, 0.0, 0.0), Vec3::new(0.0, 0.0, -6.0), white);
    add_quad(s, Vec3::new(-3.0, 0.0, -2.0), Vec3::new(6.0, 0.0, 0.0), Vec3::new(0.0, 4.0, 0.0), red);
    s.lights.push(Light::Area {
        corner: Vec3::new(-0.75, 3.0, -0.5),
        // edge_u × edge_v points down (-y), towards the room.
        edge_u: Vec3::new(1.5, 0.0, 0.0),
        edge_v: Vec3::new(0.0, 0.0, 1.5),
        radiance: Vec3::splat(6.0),
    });
}

/// Spheres of every material over the room, lit by an area and a point light.
pub fn materials_scene(settings: RenderSettings) -> Scene {
    let mut s = base_scene(settings);
    room(&mut s);
    let mats = [
        Material::Diffuse { albedo: Vec3::new(0.2, 0.6, 0.3) },
        Material::Glossy {
            albedo: Vec3::new(0.3, 0.3, 0.7),
            specular: Vec3::splat(0.5),
            exponent: 40.0,
        },
        Material::Metal {
            reflectance: Vec3::new(0.95, 0.7, 0.3),
            fresnel: true,
        },
        Material::Metal {
            reflectance: Vec3::splat(0.9),
            fresnel: false,
        },
        Material::Glass {
            ior: 1.5,
            tint: Vec3::new(0.95, 0.98, 0.9),
        },
    ];
    for (i, m) in mats.iter().enumerate() {
        let id = add_material(&mut s, &format!("m{i}"), *m);
        s.spheres.push(Sphere {
            center: Vec3::new(-2.0 + i as f32, 0.45, 0.3 * (i % 2) as f32),
            radius: 0.45,
            material: id,
        });
    }
    s.lights.push(Light::Point {
        position: Vec3::new(2.0, 2.5, 2.0),
        intensity: Vec3::splat(3.0),
    });
    s
}

pub fn render_gpu(ctx: &GpuContext, scene: Scene, accel: AccelKind) -> RenderOutput {
    let settings = scene.settings.clone();
    let prepared = PreparedScene::new(scene, accel);
    let mut r = GpuRenderer::new(ctx, &prepared).unwrap_or_else(|e| panic!("{e:#}"));
    r.render(&settings, &|_, _| {}).unwrap_or_else(|e| panic!("{e:#}"))
}
