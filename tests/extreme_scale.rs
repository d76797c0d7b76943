//! Extreme scales and offsets: the contact scene (`tests/scenes/extreme/
//! contact.toml`) scaled by 1e-4 and 1e5 and translated 1e5–1e6 from the
//! origin must render like the original, with no acne and no light leaking
//! into the contact shadows, on both backends (docs/robustness.md).

mod support;
use support::extreme as extreme_support;

use extreme_support::*;
use kdray::image::Image;
use kdray::math::Vec3;
use kdray::scene::{Bsdf, Light, Material, Scene};

/// (name, scale, translation) of every variant. A unit-size scene at 1e6
/// cannot keep its shape in f32 (ulp(1e6) = 0.0625), so the far
/// translations scale the scene up with them (10 and 100 units across).
const VARIANTS: [(&str, f32, [f32; 3]); 6] = [
    ("s1e-4", 1e-4, [0.0; 3]),
    ("s1e5", 1e5, [0.0; 3]),
    ("t1e5", 1.0, [1e5, 1e5, 1e5]),
    ("t3e5_s10", 10.0, [-3e5, 1e5, 2e5]),
    ("t1e6_s100", 100.0, [1e6, -1e6, 1e6]),
    ("s1e-4_t1e-1", 1e-4, [0.1, 0.1, 0.1]),
];

/// Of the pixels that are black in `reference` (full shadow: one point
/// light, no indirect light, black background), how many are lit in `img`.
fn leaked(reference: &Image, img: &Image) -> (usize, usize) {
    let dark: Vec<usize> = (0..reference.pixels.len())
        .filter(|&i| reference.pixels[i] == Vec3::ZERO)
        .collect();
    let lit = dark.iter().filter(|&&i| lum(img.pixels[i]) > 0.02).count();
    (lit, dark.len())
}

#[test]
fn contact_scene_matches_at_every_scale() {
    let ctx = context();
    let base = scene_file("contact.toml");
    let [ref_cpu, ref_gpu] = both(&ctx, "contact_ref", base.clone());
    let mut failures = Vec::new();
    for (name, s, t) in VARIANTS {
        let imgs = both(&ctx, &format!("contact_{name}"), transformed(&base, s, Vec3::from(t)));
        for (backend, img, reference) in [("cpu", &imgs[0], &ref_cpu), ("gpu", &imgs[1], &ref_gpu)] {
            let f = flip(img, reference);
            let (lit, dark) = leaked(reference, img);
            eprintln!("{name} {backend}: FLIP mean {f:.4}, shadow pixels lit {lit}/{dark}");
            // Same seed, same sub-pixel positions, geometry equal up to
            // rounding: only pixels on silhouettes and shadow edges may
            // differ. Before the fix: s1e5 FLIP 0.115 (acne over the
            // floor), t1e5 311 of 1609 shadow pixels lit.
            if f > 0.02 {
                failures.push(format!("{name} {backend}: FLIP mean {f:.4} > 0.02"));
            }
            // Edge pixels only: at most 1 % of the shadow (the 1e-4 scene's
            // shadow edges move by a pixel where rounding flips a sample).
            if lit * 100 > dark {
                failures.push(format!("{name} {backend}: {lit} of {dark} shadow pixels lit"));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// A square plane tilted 30° about x and 20° about y, seen head-on, lit by
/// a point light beside the camera: every pixel must match the analytic
/// `albedo/π · I cosθ / d²` at the point it sees. Acne (shadow rays hitting
/// the plane they start on) shows as black pixels.
fn tilted_plane(scale: f32, offset: Vec3, w: u32, h: u32) -> (Scene, Vec3, Vec3) {
    let rot = glam::Quat::from_rotation_y(20f32.to_radians()) * glam::Quat::from_rotation_x(30f32.to_radians());
    let n = rot * Vec3::Z;
    let (u, v) = (rot * Vec3::X, rot * Vec3::Y);
    let mut s = Scene {
        camera: kdray::scene::Camera {
            eye: offset + scale * 3.0 * n,
            look_at: offset,
            up: v,
            vfov_deg: 30.0,
        },
        settings: kdray::scene::RenderSettings {
            integrator: kdray::scene::Integrator::Whitted,
            width: w,
            height: h,
            spp: 1,
            max_depth: 2,
            seed: 1,
            light_samples: 1,
            shadows_through_glass: false,
            background: Vec3::ZERO,
            sample_clamp: None,
        },
        materials: vec![Material::new(
            "grey",
            Bsdf::Diffuse {
                albedo: Vec3::splat(0.5),
            },
        )],
        lights: vec![],
        triangles: vec![],
        spheres: vec![],
        textures: Vec::new(),
        environment: None,
    };
    let corner = offset - scale * 2.0 * (u + v);
    let (eu, ev) = (scale * 4.0 * u, scale * 4.0 * v);
    for t in [
        [corner, corner + eu, corner + eu + ev],
        [corner, corner + eu + ev, corner + ev],
    ] {
        s.triangles.push(kdray::scene::Triangle {
            v: t,
            normals: None,
            uv: None,
            tangents: None,
            material: 0,
        });
    }
    let light = offset + scale * (2.5 * n + 0.4 * u);
    s.lights.push(Light::Point {
        position: light,
        intensity: Vec3::splat(2.0 * scale * scale),
    });
    (s, n, light)
}

#[test]
fn lit_tilted_plane_has_no_acne_at_any_scale() {
    let ctx = context();
    let (w, h) = (48, 36);
    let mut failures = Vec::new();
    for (name, scale, offset) in [
        ("s1", 1.0, Vec3::ZERO),
        ("s1e-4", 1e-4, Vec3::ZERO),
        ("s1e5", 1e5, Vec3::ZERO),
        ("t1e5", 1.0, Vec3::splat(1e5)),
        ("t1e6_s100", 100.0, Vec3::new(1e6, -1e6, 1e6)),
    ] {
        let (scene, n, light) = tilted_plane(scale, offset, w, h);
        let frame = scene.camera.frame(w, h);
        let imgs = both(&ctx, &format!("plane_{name}"), scene);
        for (backend, img) in [("cpu", &imgs[0]), ("gpu", &imgs[1])] {
            // Expected radiance at each pixel centre (f64); jitter moves
            // the sample within the pixel, a < 1 % change here.
            let mut bad = 0;
            let mut worst = 0.0f64;
            for y in 0..h {
                for x in 0..w {
                    let d = frame.direction(x as f32 + 0.5, y as f32 + 0.5, w, h).as_dvec3();
                    let (e, o, nn, l) = (frame.eye.as_dvec3(), offset.as_dvec3(), n.as_dvec3(), light.as_dvec3());
                    let t = (o - e).dot(nn) / d.dot(nn);
                    let p = e + t * d;
                    let to = l - p;
                    let want = 0.5 / std::f64::consts::PI * 2.0 * (scale as f64).powi(2) * nn.dot(to.normalize())
                        / to.length_squared();
                    let got = img.get(x, y).x as f64;
                    let rel = (got - want).abs() / want;
                    worst = worst.max(rel);
                    // An acne pixel is black (rel = 1); 5 % allows for the
                    // jitter within a pixel.
                    if rel > 0.05 {
                        bad += 1;
                    }
                }
            }
            eprintln!("plane {name} {backend}: worst relative error {worst:.4}, {bad} pixels off by > 5 %");
            if bad > 0 {
                failures.push(format!("{name} {backend}: {bad} pixels off (worst {worst})"));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
