//! CPU reference renderer: analytic answers, determinism, energy.

mod support;
use support::common;

use common::*;
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene};
use kdray::scene::{AreaLight, Bsdf, Light, Material};
use std::f64::consts::PI;

fn render(scene: kdray::scene::Scene, accel: AccelKind) -> kdray::render::RenderOutput {
    let prepared = PreparedScene::new(scene, accel);
    let settings = prepared.scene.settings.clone();
    kdray::cpu::render(&prepared, &settings, None).unwrap()
}

/// A diffuse plane lit by a point light straight above: every pixel must
/// match `albedo/π · I·h / (h² + r²)^{3/2}` at the point it sees.
#[test]
fn point_light_over_diffuse_plane_matches_inverse_square_law() {
    let (h, intensity, albedo) = (2.0f64, 4.0f64, 0.5f64);
    let mut s = scene(
        camera(Vec3::new(0.0, 1.0, 0.0), Vec3::ZERO, Vec3::Z, 60.0),
        settings(33, 33, 4),
        vec![Bsdf::Diffuse {
            albedo: Vec3::splat(albedo as f32),
        }],
    );
    add_quad(
        &mut s,
        Vec3::new(-10.0, 0.0, 10.0),
        Vec3::new(20.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -20.0),
        0,
    );
    s.lights.push(Light::Point {
        position: Vec3::new(0.0, h as f32, 0.0),
        intensity: Vec3::splat(intensity as f32),
    });
    let frame = s.camera.frame(33, 33);
    let out = render(s, AccelKind::Kd);
    let mut worst = 0.0f64;
    for y in 0..33 {
        for x in 0..33 {
            let d = frame.direction(x as f32 + 0.5, y as f32 + 0.5, 33, 33);
            let t = -frame.eye.y / d.y;
            let p = frame.eye + t * d;
            let r2 = (p.x * p.x + p.z * p.z) as f64;
            let expected = albedo / PI * intensity * h / (h * h + r2).powf(1.5);
            let got = out.image.get(x, y).x as f64;
            worst = worst.max((got - expected).abs() / expected);
        }
    }
    // The only error is the pixel-footprint average of a smooth function.
    assert!(worst < 0.01, "worst relative error {worst}");
}

/// Irradiance under the centre of a parallel square emitter of side `a` at
/// height `c`: `E = π L F` with the closed-form differential-area-to-
/// rectangle form factor (four corner rectangles of side a/2).
fn square_light_irradiance(radiance: f64, a: f64, c: f64) -> f64 {
    let (x, y) = (a / 2.0 / c, a / 2.0 / c);
    let corner = ((x / (1.0 + x * x).sqrt()) * (y / (1.0 + x * x).sqrt()).atan()
        + (y / (1.0 + y * y).sqrt()) * (x / (1.0 + y * y).sqrt()).atan())
        / (2.0 * PI);
    PI * radiance * 4.0 * corner
}

#[test]
fn square_area_light_matches_form_factor() {
    let (a, c, radiance, albedo) = (1.0f32, 1.0f32, 3.0f32, 0.8f32);
    let mut s = scene(
        camera(Vec3::new(0.0, 0.5, 0.0), Vec3::ZERO, Vec3::Z, 2.0),
        settings(8, 8, 64),
        vec![Bsdf::Diffuse {
            albedo: Vec3::splat(albedo),
        }],
    );
    add_quad(
        &mut s,
        Vec3::new(-5.0, 0.0, 5.0),
        Vec3::new(10.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -10.0),
        0,
    );
    // edge_u × edge_v = -y: the light faces the floor. The camera sits under
    // it, so the light is not in view.
    s.lights.push(Light::Area(AreaLight {
        corner: Vec3::new(-a / 2.0, c, -a / 2.0),
        edge_u: Vec3::new(a, 0.0, 0.0),
        edge_v: Vec3::new(0.0, 0.0, a),
        radiance: Vec3::splat(radiance),
    }));
    s.settings.light_samples = 4;
    let out = render(s, AccelKind::Kd);
    let mean = out.image.mean().x as f64;
    let expected = albedo as f64 / PI * square_light_irradiance(radiance as f64, a as f64, c as f64);
    // 8·8·64 samples × 16 strata: the estimate's standard error is < 0.2 %.
    let rel = (mean - expected).abs() / expected;
    assert!(rel < 0.005, "mean {mean} vs {expected} (rel {rel})");
}

#[test]
fn renders_are_deterministic_and_accel_independent() {
    let a = render(material_spheres(48, 32, 4), AccelKind::Kd);
    // A larger view of the same scene, kept for people to look at.
    let look = render(material_spheres(320, 240, 16), AccelKind::Kd);
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    look.image.save(&dir.join("cpu-material-spheres.png")).unwrap();
    let b = render(material_spheres(48, 32, 4), AccelKind::Kd);
    assert_eq!(a.image, b.image, "same seed must give bit-identical images");
    assert_eq!(a.rays, b.rays);
    assert_eq!(a.image.non_finite_count(), 0);
    let brute = render(material_spheres(48, 32, 4), AccelKind::None);
    let (m, _) = kdray::metrics::compare(&brute.image, &a.image).unwrap();
    assert!(m.rmse < 1e-4, "k-d tree and brute force disagree: {m}");
    let mut other_seed = material_spheres(48, 32, 4);
    other_seed.settings.seed = 1;
    assert_ne!(render(other_seed, AccelKind::Kd).image, a.image);
}

/// A glass sphere of IOR 1 bends nothing and reflects nothing: the image
/// must equal the scene without it, up to noise. (Its shadow only vanishes
/// when shadow rays may pass through glass: Whitted shadow rays otherwise
/// treat every surface as opaque.)
#[test]
fn index_matched_glass_vanishes() {
    let build = |with_glass: bool| {
        let mut s = material_spheres(48, 32, 16);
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
            add_sphere(&mut s, Vec3::new(0.0, 0.8, 0.5), 0.7, glass);
        }
        s
    };
    let with = render(build(true), AccelKind::Kd);
    let without = render(build(false), AccelKind::Kd);
    let (m, _) = kdray::metrics::compare(&with.image, &without.image).unwrap();
    assert!(m.rmse < 0.01 && m.flip_mean < 0.02, "{m}");
    assert_eq!(with.image.non_finite_count(), 0);
}

/// The mirror sphere reflects the lit floor: its pixels are not black, and
/// with max_depth 1 (no secondary rays) they are.
#[test]
fn max_depth_one_disables_reflection() {
    let mut s = material_spheres(48, 32, 2);
    s.materials = vec![
        Material::new(
            "m0",
            Bsdf::Diffuse {
                albedo: Vec3::splat(0.7),
            },
        ),
        Material::new(
            "m1",
            Bsdf::Metal {
                reflectance: Vec3::ONE,
                fresnel: false,
                roughness: 0.0,
            },
        ),
    ];
    s.spheres.clear();
    add_sphere(&mut s, Vec3::new(0.0, 0.9, 0.0), 0.9, 1);
    let centre = |img: &kdray::image::Image| img.get(24, 20);
    let deep = render(s.clone(), AccelKind::Kd);
    s.settings.max_depth = 1;
    let shallow = render(s, AccelKind::Kd);
    assert!(centre(&deep.image).x > 0.01, "{:?}", centre(&deep.image));
    assert_eq!(centre(&shallow.image), Vec3::ZERO);
    assert!(deep.rays > shallow.rays);
}
