//! The path integrator on the GPU against the CPU's (`shaders/path.wgsl`
//! vs `src/cpu/path.rs`): the same estimator with the same random numbers,
//! so the images agree to rounding pixel by pixel (`Agreement`), not to a
//! loose statistical bound. Scenes cover every material, every emitter kind
//! (point and area lights, emissive triangles and spheres, the constant
//! environment), Russian roulette, a camera inside glass, and a renderer
//! switching integrators between renders.

mod support;
use support::gpu_scenes;

use gpu_scenes::*;
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene};
use kdray::scene::{AreaLight, Bsdf, Camera, Integrator, Light, Scene, Sphere};

fn path(mut s: Scene, max_depth: u32) -> Scene {
    s.settings.integrator = Integrator::Path;
    s.settings.max_depth = max_depth;
    s
}

/// Sets material `m`'s emission.
fn emit(s: &mut Scene, m: u32, e: Vec3) {
    s.materials[m as usize].emission = e;
}

#[test]
fn cornell_box() {
    // Area light, diffuse walls, paths past RR_START (max_depth 8).
    let s = shipped("cornell_path.toml", 40, 40, 4);
    assert_eq!(s.settings.integrator, Integrator::Path);
    agree("path_cornell", s, AccelKind::Kd);
}

#[test]
fn every_material_and_emitter() {
    let mut s = path(materials_scene(settings(64, 48, 4)), 6);
    // An area light, a point light (materials_scene), an emissive sphere,
    // an emissive quad and the background as environment.
    s.lights.push(Light::Area(AreaLight {
        corner: Vec3::new(-0.5, 2.4, -0.5),
        edge_u: Vec3::new(1.0, 0.0, 0.0),
        edge_v: Vec3::new(0.0, 0.0, 1.0),
        radiance: Vec3::splat(3.0),
    }));
    let lamp = add_material(
        &mut s,
        "lamp",
        Bsdf::Diffuse {
            albedo: Vec3::splat(0.5),
        },
    );
    emit(&mut s, lamp, Vec3::new(4.0, 3.0, 2.0));
    s.spheres.push(Sphere {
        center: Vec3::new(1.6, 1.4, -0.6),
        radius: 0.2,
        material: lamp,
    });
    let panel = add_material(&mut s, "panel", Bsdf::Diffuse { albedo: Vec3::ZERO });
    emit(&mut s, panel, Vec3::new(0.5, 1.0, 2.0));
    add_quad(
        &mut s,
        Vec3::new(-2.4, 0.2, -1.0),
        Vec3::new(0.0, 0.0, 0.8),
        Vec3::new(0.0, 0.8, 0.0),
        panel,
    );
    let f = kdray::gpu::FeatureSet::of_scene(&s);
    assert!(f.path && f.emission && f.environment, "{f:?}");
    agree("path_materials", s.clone(), AccelKind::Kd);
    // The same without a k-d tree (brute-force kernel path).
    s.settings.spp = 2;
    agree("path_materials_brute", s, AccelKind::None);
}

#[test]
fn camera_inside_glass_under_a_sky() {
    let mut st = settings(48, 36, 4);
    st.background = Vec3::new(0.6, 0.7, 0.9);
    let mut s = path(base_scene(st), 12);
    room(&mut s);
    let glass = add_material(
        &mut s,
        "glass",
        Bsdf::Glass {
            ior: 1.5,
            tint: Vec3::ONE,
            roughness: 0.0,
        },
    );
    s.spheres.push(Sphere {
        center: Vec3::new(0.0, 1.0, 3.5),
        radius: 1.0,
        material: glass,
    });
    s.camera = Camera {
        eye: Vec3::new(0.0, 1.0, 3.5),
        look_at: Vec3::new(0.0, 0.6, 0.0),
        up: Vec3::Y,
        vfov_deg: 60.0,
    };
    agree("path_inside_glass", s, AccelKind::Kd);
}

/// One GPU renderer renders path, then Whitted, then path again (the
/// viewer's integrator choice): each image is the CPU's for the same
/// settings, so the kernel follows the integrator both ways.
#[test]
fn one_renderer_switches_integrators() {
    let ctx = support::context();
    let mut s = materials_scene(settings(32, 24, 2));
    let lamp = add_material(
        &mut s,
        "lamp",
        Bsdf::Diffuse {
            albedo: Vec3::splat(0.5),
        },
    );
    emit(&mut s, lamp, Vec3::splat(3.0));
    s.spheres.push(Sphere {
        center: Vec3::new(0.0, 2.0, 0.0),
        radius: 0.3,
        material: lamp,
    });
    let prepared = PreparedScene::new(s, AccelKind::Kd);
    let mut gpu = kdray::gpu::GpuRenderer::new(&ctx, &prepared).unwrap_or_else(|e| panic!("{e:#}"));
    let mut whitted = prepared.scene.settings.clone();
    whitted.max_depth = 4;
    let mut path = whitted.clone();
    path.integrator = Integrator::Path;
    let mut images = Vec::new();
    for (name, st) in [("path", &path), ("whitted", &whitted), ("path again", &path)] {
        let g = gpu.render(st, &|_, _| {}).unwrap_or_else(|e| panic!("{e:#}"));
        let c = kdray::cpu::render(&prepared, st, None).unwrap();
        agreement(&g.image, &c.image).check(name);
        images.push(g.image);
    }
    let (m, _) = kdray::metrics::compare(&images[0], &images[1]).unwrap();
    assert!(
        m.rmse > 1e-3,
        "path and Whitted images are the same: the integrator was not switched"
    );
    assert_eq!(
        images[0].pixels, images[2].pixels,
        "the same settings gave another image"
    );
}
