//! Glass at its limits, on both backends: total internal reflection and
//! IOR 2.5 seen from a camera inside a glass slab (against the closed-form
//! radiance), IOR exactly 1 (the sphere vanishes), nested glass spheres, a
//! camera inside a glass sphere, and glass resting on a diffuse floor
//! (no pixel brighter than the only light: glass cannot create energy).
//! See docs/robustness.md.

mod support;
use support::common;
use support::extreme as extreme_support;
use support::gpu_scenes;

use extreme_support::*;
use kdray::math::Vec3;
use kdray::scene::{AreaLight, Bsdf, Camera, Light, Material, RenderSettings, Scene, Sphere};

/// The closed box `lo..hi` as 6 quads with outward normals.
fn add_box(s: &mut Scene, lo: Vec3, hi: Vec3, m: u32) {
    let d = hi - lo;
    let (dx, dy, dz) = (Vec3::X * d.x, Vec3::Y * d.y, Vec3::Z * d.z);
    let q = gpu_scenes::add_quad;
    q(s, Vec3::new(lo.x, hi.y, lo.z), dz, dx, m);
    q(s, lo, dx, dz, m);
    q(s, Vec3::new(hi.x, lo.y, lo.z), dy, dz, m);
    q(s, lo, dz, dy, m);
    q(s, Vec3::new(lo.x, lo.y, hi.z), dx, dy, m);
    q(s, lo, dy, dx, m);
}

/// Unpolarized Fresnel reflectance leaving a medium of index `ior` into
/// air at incidence `theta` inside (1 under total internal reflection).
fn fresnel_out(ior: f64, theta: f64) -> f64 {
    let (ci, s2t) = (theta.cos(), ior * ior * theta.sin().powi(2));
    if s2t >= 1.0 {
        return 1.0;
    }
    let ct = (1.0 - s2t).sqrt();
    let rs = (ior * ci - ct) / (ior * ci + ct);
    let rp = (ci - ior * ct) / (ci + ior * ct);
    0.5 * (rs * rs + rp * rp)
}

/// A camera inside a 100 × 1 × 100 glass slab looks up at angle θ from the
/// normal (0.5° field of view) towards a huge emitter of radiance L above.
/// Each visit to the top face transmits 1 - F to the light; a reflection
/// goes to the bottom face, where 1 - F leaves into the black below and F
/// comes back up: the pixel is `L (1 - F) Σ F^2k = L / (1 + F)`. Beyond the
/// critical angle F = 1 (total internal reflection): the path bounces until
/// max_depth and the pixel is exactly 0.
#[test]
fn total_internal_reflection_and_high_ior_in_a_slab() {
    let ctx = context();
    let l = 4.0f64;
    let mut failures = Vec::new();
    for (ior, deg) in [(1.5f32, 30.0f64), (1.5, 50.0), (2.5, 15.0), (2.5, 30.0)] {
        let th = deg.to_radians();
        let mut s = Scene {
            camera: Camera {
                eye: Vec3::ZERO,
                look_at: Vec3::new(th.sin() as f32, th.cos() as f32, 0.0),
                up: Vec3::Z,
                vfov_deg: 0.5,
            },
            settings: RenderSettings {
                integrator: kdray::scene::Integrator::Whitted,
                width: 32,
                height: 24,
                spp: 8,
                max_depth: 24,
                seed: 4,
                light_samples: 1,
                shadows_through_glass: false,
                background: Vec3::ZERO,
                sample_clamp: None,
            },
            materials: vec![Material::new(
                "glass",
                Bsdf::Glass {
                    ior,
                    tint: Vec3::ONE,
                    roughness: 0.0,
                },
            )],
            lights: vec![Light::Area(AreaLight {
                corner: Vec3::new(-100.0, 5.0, -100.0),
                edge_u: Vec3::new(200.0, 0.0, 0.0),
                edge_v: Vec3::new(0.0, 0.0, 200.0),
                radiance: Vec3::splat(l as f32),
            })],
            triangles: vec![],
            spheres: vec![],
            textures: Vec::new(),
            environment: None,
        };
        add_box(&mut s, Vec3::new(-50.0, -0.5, -50.0), Vec3::new(50.0, 0.5, 50.0), 0);
        let f = fresnel_out(ior as f64, th);
        let want = l / (1.0 + f);
        let name = format!("slab_ior{ior}_{deg}deg");
        let imgs = both(&ctx, &name, s);
        for (backend, img) in [("cpu", &imgs[0]), ("gpu", &imgs[1])] {
            let mean = img.mean().x as f64;
            let max = img.pixels.iter().map(|p| p.x).fold(0.0f32, f32::max);
            eprintln!("{name} {backend}: F {f:.4}, mean {mean:.4}, expected {want:.4}, max {max}");
            if f == 1.0 {
                // TIR: nothing may get out (one leaked path would show).
                if max != 0.0 {
                    failures.push(format!("{name} {backend}: TIR leaked, max {max}"));
                }
            } else {
                // 6144 Bernoulli-like samples of L or 0: std error < 0.7 %
                // of L; 3 % is > 4σ.
                if (mean - want).abs() > 0.03 * want {
                    failures.push(format!("{name} {backend}: mean {mean} vs {want}"));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// tests/cpu_render.rs `index_matched_glass_vanishes`, on both backends.
#[test]
fn ior_one_glass_vanishes_on_both_backends() {
    let ctx = context();
    let build = |with_glass: bool| {
        let mut s = common::material_spheres(48, 32, 16);
        s.spheres.clear();
        s.settings.shadows_through_glass = true;
        s.materials.push(Material::new(
            "glass",
            Bsdf::Glass {
                ior: 1.0,
                tint: Vec3::ONE,
                roughness: 0.0,
            },
        ));
        let glass = s.materials.len() as u32 - 1;
        if with_glass {
            common::add_sphere(&mut s, Vec3::new(0.0, 0.8, 0.5), 0.7, glass);
        }
        s
    };
    let with = both(&ctx, "ior1_with", build(true));
    let without = both(&ctx, "ior1_without", build(false));
    for (backend, a, b) in [("cpu", &with[0], &without[0]), ("gpu", &with[1], &without[1])] {
        let (m, _) = kdray::metrics::compare(a, b).unwrap();
        eprintln!("IOR 1 {backend}: {m}");
        // Same bounds as the CPU test: only noise from the Fresnel draw
        // (F = 0 at IOR 1, but the draw still happens) may differ.
        assert!(m.rmse < 0.01 && m.flip_mean < 0.02, "{backend}: {m}");
    }
}

/// Nested glass spheres (IOR 1.5 around 1.33), a glass sphere resting on
/// the diffuse floor, and a camera inside a glass sphere; one area light of
/// radiance 6 is the only source, the background is black, tints are 1:
/// every pixel is at most 6 (specular paths carry throughput ≤ 1, diffuse
/// points see at most the light's radiance times albedo < 1).
#[test]
fn nested_glass_glass_on_diffuse_and_camera_inside_glass() {
    let ctx = context();
    let build = |eye: Vec3, inside: bool| {
        let mut s = gpu_scenes::base_scene(gpu_scenes::settings(64, 48, 4));
        s.settings.background = Vec3::ZERO;
        s.settings.max_depth = 12;
        s.camera.eye = eye;
        gpu_scenes::room(&mut s);
        let g15 = gpu_scenes::add_material(
            &mut s,
            "glass15",
            Bsdf::Glass {
                ior: 1.5,
                tint: Vec3::ONE,
                roughness: 0.0,
            },
        );
        let g133 = gpu_scenes::add_material(
            &mut s,
            "glass133",
            Bsdf::Glass {
                ior: 1.33,
                tint: Vec3::ONE,
                roughness: 0.0,
            },
        );
        for (center, radius, material) in [
            // Nested pair.
            (Vec3::new(-0.8, 0.6, 0.0), 0.6, g15),
            (Vec3::new(-0.8, 0.6, 0.0), 0.35, g133),
            // Resting on the floor (y = 0).
            (Vec3::new(0.8, 0.45, 0.3), 0.45, g15),
        ] {
            s.spheres.push(Sphere {
                center,
                radius,
                material,
            });
        }
        if inside {
            // Around the camera.
            s.spheres.push(Sphere {
                center: Vec3::new(0.0, 1.0, 2.5),
                radius: 0.5,
                material: g15,
            });
        }
        s
    };
    for (name, eye, inside) in [
        ("glass_scene", Vec3::new(0.0, 1.0, 4.0), false),
        ("camera_in_glass", Vec3::new(0.0, 1.0, 2.6), true),
    ] {
        let imgs = both(&ctx, name, build(eye, inside));
        let f = flip(&imgs[1], &imgs[0]);
        for (backend, img) in [("cpu", &imgs[0]), ("gpu", &imgs[1])] {
            let max = img.pixels.iter().map(|p| p.max_element()).fold(0.0f32, f32::max);
            eprintln!("{name} {backend}: max {max}, mean {:?}", img.mean());
            assert!(
                max <= 6.0 * (1.0 + 1e-5),
                "{name} {backend}: pixel {max} > the light's radiance"
            );
        }
        eprintln!("{name}: GPU vs CPU FLIP {f:.4}");
        assert!(f <= 0.01, "{name}: GPU vs CPU FLIP {f}");
    }
}
