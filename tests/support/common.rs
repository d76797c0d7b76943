//! Scene-building helpers shared by integration tests (scenes made in code,
//! so tests don't depend on the file format they are not about).
#![allow(dead_code)]

use kdray::math::Vec3;
use kdray::scene::{AreaLight, Bsdf, Camera, Light, Material, RenderSettings, Scene, Sphere, Triangle};

/// An empty scene with the given camera and one material per BSDF (named
/// `m0`, `m1`, …).
pub fn scene(camera: Camera, settings: RenderSettings, bsdfs: Vec<Bsdf>) -> Scene {
    let materials = bsdfs
        .into_iter()
        .enumerate()
        .map(|(i, b)| Material::new(format!("m{i}"), b))
        .collect();
    Scene {
        camera,
        settings,
        materials,
        lights: vec![],
        triangles: vec![],
        spheres: vec![],
        textures: Vec::new(),
        environment: None,
    }
}

/// Material `i` of `s` emits `e[i]` (the materials past `e`'s end keep
/// theirs).
pub fn set_emission(s: &mut Scene, e: &[Vec3]) {
    for (m, &e) in s.materials.iter_mut().zip(e) {
        m.emission = e;
    }
}

pub fn camera(eye: Vec3, look_at: Vec3, up: Vec3, vfov_deg: f32) -> Camera {
    Camera {
        eye,
        look_at,
        up,
        vfov_deg,
    }
}

/// Adds the quad `corner + s·u + t·v` as two triangles wound so their
/// normal is `u × v`.
pub fn add_quad(scene: &mut Scene, corner: Vec3, u: Vec3, v: Vec3, material: u32) {
    let (a, b, c, d) = (corner, corner + u, corner + u + v, corner + v);
    scene.triangles.push(Triangle {
        v: [a, b, c],
        normals: None,
        uv: None,
        tangents: None,
        material,
    });
    scene.triangles.push(Triangle {
        v: [a, c, d],
        normals: None,
        uv: None,
        tangents: None,
        material,
    });
}

pub fn add_sphere(scene: &mut Scene, center: Vec3, radius: f32, material: u32) {
    scene.spheres.push(Sphere {
        center,
        radius,
        material,
    });
}

pub fn settings(width: u32, height: u32, spp: u32) -> RenderSettings {
    RenderSettings {
        width,
        height,
        spp,
        ..RenderSettings::default()
    }
}

/// A floor, spheres of every material kind, an area light and a point light:
/// the scene most agreement tests use.
pub fn material_spheres(width: u32, height: u32, spp: u32) -> Scene {
    let materials = vec![
        Bsdf::Diffuse {
            albedo: Vec3::new(0.7, 0.7, 0.7),
        },
        Bsdf::Diffuse {
            albedo: Vec3::new(0.8, 0.2, 0.1),
        },
        Bsdf::Glossy {
            albedo: Vec3::new(0.1, 0.3, 0.7),
            specular: Vec3::splat(0.5),
            exponent: 60.0,
        },
        Bsdf::Metal {
            reflectance: Vec3::new(1.0, 0.78, 0.34),
            fresnel: true,
            roughness: 0.0,
        },
        Bsdf::Metal {
            reflectance: Vec3::splat(0.9),
            fresnel: false,
            roughness: 0.0,
        },
        Bsdf::Glass {
            ior: 1.5,
            tint: Vec3::ONE,
            roughness: 0.0,
        },
    ];
    let mut s = scene(
        camera(Vec3::new(0.0, 1.6, 5.0), Vec3::new(0.0, 0.6, 0.0), Vec3::Y, 40.0),
        settings(width, height, spp),
        materials,
    );
    add_quad(
        &mut s,
        Vec3::new(-4.0, 0.0, 4.0),
        Vec3::new(8.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -8.0),
        0,
    );
    add_quad(
        &mut s,
        Vec3::new(-4.0, 0.0, -2.5),
        Vec3::new(8.0, 0.0, 0.0),
        Vec3::new(0.0, 4.0, 0.0),
        0,
    );
    for (i, m) in (1..=5).enumerate() {
        add_sphere(&mut s, Vec3::new(-2.0 + i as f32, 0.45, 0.3 * (i % 2) as f32), 0.45, m);
    }
    s.lights.push(Light::Area(AreaLight {
        corner: Vec3::new(-0.75, 3.0, -0.25),
        edge_u: Vec3::new(1.5, 0.0, 0.0),
        edge_v: Vec3::new(0.0, 0.0, 1.5),
        radiance: Vec3::splat(6.0),
    }));
    s.lights.push(Light::Point {
        position: Vec3::new(2.5, 2.5, 2.5),
        intensity: Vec3::splat(3.0),
    });
    s.settings.light_samples = 2;
    s
}
