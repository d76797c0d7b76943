//! Stiff lighting on both backends: a tiny area light of huge radiance
//! beside a large dim one of the same power, lights lying exactly in a
//! surface's plane, a point light on a surface, 700 point lights, and the
//! white furnace (a diffuse sphere of albedo 1 inside a closed box of
//! uniform emitters returns the emitters' radiance). See docs/robustness.md.

mod support;
use support::extreme as extreme_support;
use support::gpu_scenes;

use extreme_support::*;
use glam::DVec3;
use kdray::math::Vec3;
use kdray::scene::{AreaLight, Bsdf, Camera, Light, Material, RenderSettings, Scene, Sphere};
use std::f64::consts::PI;

fn base(camera: Camera, w: u32, h: u32, spp: u32, albedo: f32) -> Scene {
    Scene {
        camera,
        settings: RenderSettings {
            integrator: kdray::scene::Integrator::Whitted,
            width: w,
            height: h,
            spp,
            max_depth: 3,
            seed: 21,
            light_samples: 2,
            shadows_through_glass: false,
            background: Vec3::ZERO,
            sample_clamp: None,
        },
        materials: vec![Material::new(
            "white",
            Bsdf::Diffuse {
                albedo: Vec3::splat(albedo),
            },
        )],
        lights: vec![],
        triangles: vec![],
        spheres: vec![],
        textures: Vec::new(),
        environment: None,
    }
}

fn floor(s: &mut Scene, x0: f32, x1: f32) {
    gpu_scenes::add_quad(
        s,
        Vec3::new(x0, 0.0, 4.0),
        Vec3::new(x1 - x0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -8.0),
        0,
    );
}

/// Floor points seen through each pixel centre (None where the ray misses
/// the plane y = 0 or lands outside |x|, |z| ≤ 4).
fn floor_points(s: &Scene) -> Vec<Option<DVec3>> {
    let (w, h) = (s.settings.width, s.settings.height);
    let f = s.camera.frame(w, h);
    let mut out = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let d = f.direction(x as f32 + 0.5, y as f32 + 0.5, w, h).as_dvec3();
            let e = f.eye.as_dvec3();
            let t = -e.y / d.y;
            let p = e + t * d;
            out.push((t > 0.0 && p.x.abs() <= 4.0 && p.z.abs() <= 4.0).then_some(p));
        }
    }
    out
}

/// True when the segment from the camera to `p` passes within `r` of `c`
/// (the pixel may see the sphere instead of the floor).
fn behind_sphere(s: &Scene, p: DVec3, c: DVec3, r: f64) -> bool {
    let e = s.camera.eye.as_dvec3();
    let d = (p - e).normalize();
    let t = (c - e).dot(d).clamp(0.0, (p - e).length());
    (e + t * d - c).length() < r
}

/// Irradiance at floor point `p` (normal +y) from a downward-facing square
/// light of side `a` centred at `c` with radiance `l`, by a 64×64 midpoint
/// rule (exact to < 1e-4 here).
fn square_irradiance(p: DVec3, c: DVec3, a: f64, l: f64) -> f64 {
    let n = 64;
    let mut e = 0.0;
    for i in 0..n {
        for j in 0..n {
            let q = c + DVec3::new(
                a * ((i as f64 + 0.5) / n as f64 - 0.5),
                0.0,
                a * ((j as f64 + 0.5) / n as f64 - 0.5),
            );
            let v = q - p;
            let d2 = v.length_squared();
            let cos = v.y / d2.sqrt();
            e += l * cos * cos / d2;
        }
    }
    e * a * a / (n * n) as f64
}

#[test]
fn tiny_bright_and_large_dim_lights_of_equal_power() {
    let ctx = context();
    let cam = Camera {
        eye: Vec3::new(0.0, 1.2, 2.5),
        look_at: Vec3::new(0.0, 0.0, 0.0),
        up: Vec3::Y,
        vfov_deg: 50.0,
    };
    let (c, power_per_sr) = (DVec3::new(0.0, 2.0, 0.0), 2.0f64); // L·A
    let mut means = Vec::new();
    for (name, a) in [("large", 1.0f64), ("tiny", 1e-3)] {
        let l = power_per_sr / (a * a);
        let mut s = base(cam, 48, 36, 4, 0.5);
        floor(&mut s, -4.0, 4.0);
        s.lights.push(Light::Area(AreaLight {
            corner: (c - DVec3::new(a / 2.0, 0.0, a / 2.0)).as_vec3(),
            edge_u: Vec3::new(a as f32, 0.0, 0.0),
            edge_v: Vec3::new(0.0, 0.0, a as f32),
            radiance: Vec3::splat(l as f32),
        }));
        let pts = floor_points(&s);
        let want = pts
            .iter()
            .map(|p| p.map_or(0.0, |p| 0.5 / PI * square_irradiance(p, c, a, l)))
            .sum::<f64>()
            / pts.len() as f64;
        let imgs = both(&ctx, &format!("lights_{name}"), s);
        for (backend, img) in [("cpu", &imgs[0]), ("gpu", &imgs[1])] {
            let mean = img.mean().x as f64;
            eprintln!("{name} light (L = {l:.0e}) {backend}: mean {mean:.5}, expected {want:.5}");
            // 6912 pixel samples × 4 strata: the estimate's noise is < 0.2 %.
            assert!(
                (mean - want).abs() < 0.01 * want,
                "{name} {backend}: mean {mean} vs {want}"
            );
        }
        means.push((imgs[0].mean().x as f64, want));
    }
    let (got, want) = (means[1].0 / means[0].0, means[1].1 / means[0].1);
    eprintln!("tiny/large mean brightness: {got:.4} (geometry alone: {want:.4})");
    assert!(
        (got - want).abs() < 0.01,
        "equal power, unequal brightness: {got} vs {want}"
    );
}

/// Area lights lying exactly in the floor's plane (beside the floor, which
/// leaves a hole for them), facing up and facing down. Floor points see
/// them at cos θ = 0: the floor gets no light from them, whatever rounding
/// does to the cosines near the light's edge; the sphere above the
/// upward light is lit from below.
#[test]
fn lights_in_a_surface_plane() {
    let ctx = context();
    for (name, up) in [("facing_up", true), ("facing_down", false)] {
        let mut s = base(
            Camera {
                eye: Vec3::new(0.0, 1.5, 3.0),
                look_at: Vec3::new(0.0, 0.2, 0.0),
                up: Vec3::Y,
                vfov_deg: 50.0,
            },
            48,
            36,
            2,
            0.8,
        );
        floor(&mut s, -4.0, -0.5);
        floor(&mut s, 0.5, 4.0);
        let (u, v) = (Vec3::new(0.0, 0.0, 1.0), Vec3::new(1.0, 0.0, 0.0));
        let (edge_u, edge_v) = if up { (u, v) } else { (v, u) };
        s.lights.push(Light::Area(AreaLight {
            corner: Vec3::new(-0.5, 0.0, -0.5),
            edge_u,
            edge_v,
            radiance: Vec3::splat(5.0),
        }));
        s.spheres.push(Sphere {
            center: Vec3::new(0.0, 0.6, 0.0),
            radius: 0.3,
            material: 0,
        });
        // Floor pixels clear of the light (by a pixel footprint) and of the
        // sphere's image.
        let pts: Vec<Option<DVec3>> = floor_points(&s)
            .into_iter()
            .map(|p| {
                p.filter(|p| {
                    (p.x.abs() > 0.65 || p.z.abs() > 0.65) && !behind_sphere(&s, *p, DVec3::new(0.0, 0.6, 0.0), 0.4)
                })
            })
            .collect();
        let imgs = both(&ctx, &format!("light_in_plane_{name}"), s);
        for (backend, img) in [("cpu", &imgs[0]), ("gpu", &imgs[1])] {
            // Floor pixels away from the sphere's image (it hides the
            // floor for some rows): those whose floor point is not under it.
            let worst = pts
                .iter()
                .zip(&img.pixels)
                .filter(|(p, _)| p.is_some())
                .map(|(_, c)| c.max_element())
                .fold(0.0f32, f32::max);
            let brightest = img.pixels.iter().map(|p| p.max_element()).fold(0.0f32, f32::max);
            eprintln!("light in plane {name} {backend}: brightest floor pixel {worst:e}, brightest pixel {brightest}");
            // Analytically 0, and exactly 0 since lights within the hit
            // point's error bound of the plane are skipped.
            assert!(
                worst == 0.0,
                "{name} {backend}: floor lit by an in-plane light ({worst})"
            );
            if up {
                assert!(brightest > 0.1, "{name} {backend}: the sphere is not lit");
            }
        }
    }
}

/// A point light exactly on the floor (y = 0): floor points see it at
/// cos θ = 0 and distances down to ~0, where `I cos θ / d²` is 0 / 0 in the
/// limit. The floor must stay black (no fireflies, no NaN), the sphere lit.
#[test]
fn point_light_on_a_surface() {
    let ctx = context();
    let mut s = base(
        Camera {
            eye: Vec3::new(0.0, 1.0, 2.0),
            look_at: Vec3::ZERO,
            up: Vec3::Y,
            vfov_deg: 50.0,
        },
        48,
        36,
        4,
        0.8,
    );
    floor(&mut s, -4.0, 4.0);
    s.lights.push(Light::Point {
        position: Vec3::ZERO,
        intensity: Vec3::splat(3.0),
    });
    s.spheres.push(Sphere {
        center: Vec3::new(0.4, 0.3, -0.2),
        radius: 0.3,
        material: 0,
    });
    let c = DVec3::new(0.4, 0.3, -0.2);
    let pts: Vec<Option<DVec3>> = floor_points(&s)
        .into_iter()
        .map(|p| p.filter(|p| !behind_sphere(&s, *p, c, 0.4) && (*p - DVec3::new(c.x, 0.0, c.z)).length() > 0.4))
        .collect();
    let imgs = both(&ctx, "point_light_on_floor", s);
    for (backend, img) in [("cpu", &imgs[0]), ("gpu", &imgs[1])] {
        let worst = pts
            .iter()
            .zip(&img.pixels)
            .filter(|(p, _)| p.is_some())
            .map(|(_, c)| c.max_element())
            .fold(0.0f32, f32::max);
        let brightest = img.pixels.iter().map(|p| p.max_element()).fold(0.0f32, f32::max);
        eprintln!("point light on the floor {backend}: brightest floor pixel {worst:e}, brightest pixel {brightest}");
        // Analytically 0. Before the in-plane rule: 5e-5 (CPU) and 1.9e-4
        // (GPU) from rounding-sized cosines at distances near 0.
        assert!(worst == 0.0, "{backend}: floor lit by a light in its plane ({worst})");
        assert!(brightest > 0.1, "{backend}: the sphere is not lit");
    }
}

/// 700 point lights on a grid 2 above the floor, 1/700 of the power each:
/// every floor pixel must match the analytic sum (f64, no occluders).
/// (2,000 lights used to render here; the loop count that keeps llvmpipe
/// from cutting the light loop short refuses them on 256-bit llvmpipe, see
/// `tests/gpu_loop_limits.rs`; 700 fit its budget with margin. The CPU
/// renders any number.)
#[test]
fn seven_hundred_point_lights() {
    let ctx = context();
    let mut s = base(
        Camera {
            eye: Vec3::new(0.0, 3.0, 3.0),
            look_at: Vec3::ZERO,
            up: Vec3::Y,
            vfov_deg: 40.0,
        },
        32,
        24,
        1,
        0.5,
    );
    floor(&mut s, -4.0, 4.0);
    let mut lights = Vec::new();
    for i in 0..50 {
        for j in 0..14 {
            let p = Vec3::new(-2.0 + 4.0 * i as f32 / 49.0, 2.0, -2.0 + 4.0 * j as f32 / 13.0);
            lights.push(p.as_dvec3());
            s.lights.push(Light::Point {
                position: p,
                intensity: Vec3::splat(8.0 / 700.0),
            });
        }
    }
    let frame = s.camera.frame(32, 24);
    let imgs = both(&ctx, "lights_700", s);
    for (backend, img) in [("cpu", &imgs[0]), ("gpu", &imgs[1])] {
        let mut worst = 0.0f64;
        for y in 0..24 {
            for x in 0..32 {
                // The jittered sample: recompute its floor point exactly.
                let mut rng = kdray::rng::SampleStream::new(y * 32 + x, 0, 21);
                let (jx, jy) = rng.next_2d();
                let d = frame.direction(x as f32 + jx, y as f32 + jy, 32, 24).as_dvec3();
                let e = frame.eye.as_dvec3();
                let p = e + (-e.y / d.y) * d;
                let want: f64 = lights
                    .iter()
                    .map(|l| {
                        let v = *l - p;
                        0.5 / PI * (8.0 / 700.0) * (v.y / v.length()) / v.length_squared()
                    })
                    .sum();
                worst = worst.max((img.get(x, y).x as f64 - want).abs() / want);
            }
        }
        eprintln!("700 lights {backend}: worst relative error {worst:.2e}");
        // f32 sums of 700 terms: ~1e-5; a lost or doubled light: 5e-4.
        assert!(worst < 1e-4, "{backend}: worst relative error {worst}");
    }
}

/// White furnace: a closed 4×4×4 box of six inward-facing area lights of
/// radiance L around a diffuse sphere (analytic, and a flat-shaded mesh
/// sphere) and the camera. The camera sees L on the walls; a sphere point
/// of albedo ρ sees L over its whole hemisphere, so its radiance is ρ·L.
#[test]
fn white_furnace() {
    let ctx = context();
    let l = 1.5f32;
    for (name, albedo, mesh) in [
        ("sphere_albedo1", 1.0f32, false),
        ("mesh_albedo1", 1.0, true),
        ("sphere_albedo05", 0.5, false),
    ] {
        let mut s = base(
            Camera {
                eye: Vec3::new(0.3, 0.2, 1.9),
                look_at: Vec3::ZERO,
                up: Vec3::Y,
                vfov_deg: 80.0,
            },
            48,
            36,
            16,
            albedo,
        );
        s.settings.light_samples = 3;
        let (lo, e) = (Vec3::splat(-2.0), 4.0);
        let (x, y, z) = (Vec3::X * e, Vec3::Y * e, Vec3::Z * e);
        for (corner, u, v) in [
            (lo, z, x),
            (lo + y, x, z),
            (lo, y, z),
            (lo + x, z, y),
            (lo, x, y),
            (lo + z, y, x),
        ] {
            s.lights.push(Light::Area(AreaLight {
                corner,
                edge_u: u,
                edge_v: v,
                radiance: Vec3::splat(l),
            }));
        }
        if mesh {
            gpu_scenes::add_mesh_sphere(&mut s, Vec3::ZERO, 1.0, 24, 48, 0);
            for t in &mut s.triangles {
                t.normals = None;
            }
        } else {
            s.spheres.push(Sphere {
                center: Vec3::ZERO,
                radius: 1.0,
                material: 0,
            });
        }
        // Pixels whose whole footprint sees the sphere (its centre ray
        // passes within r - 0.1 of the centre; the footprint is ~0.07).
        let frame = s.camera.frame(48, 36);
        let miss: Vec<f64> = (0..36 * 48)
            .map(|i| {
                let d = frame
                    .direction((i % 48) as f32 + 0.5, (i / 48) as f32 + 0.5, 48, 36)
                    .as_dvec3();
                let e = frame.eye.as_dvec3();
                (e - e.dot(d) * d).length()
            })
            .collect();
        let on_sphere: Vec<bool> = miss.iter().map(|&m| m < 0.9).collect();
        let imgs = both(&ctx, &format!("furnace_{name}"), s);
        for (backend, img) in [("cpu", &imgs[0]), ("gpu", &imgs[1])] {
            let want = (albedo * l) as f64;
            let walls = img
                .pixels
                .iter()
                .zip(&miss)
                .filter(|(p, m)| **m > 1.1 && p.x != l)
                .count();
            let sphere: Vec<f64> = img
                .pixels
                .iter()
                .zip(&on_sphere)
                .filter(|(_, on)| **on)
                .map(|(p, _)| p.x as f64)
                .collect();
            // Pixels clear of the sphere see a wall: exactly L (no crack
            // between the six lights, no light leaking past them).
            assert_eq!(walls, 0, "{name} {backend}: {walls} wall pixels differ from L");
            let mean = sphere.iter().sum::<f64>() / sphere.len() as f64;
            let worst = sphere.iter().map(|v| (v - want).abs() / want).fold(0.0, f64::max);
            let rms = (sphere.iter().map(|v| ((v - want) / want).powi(2)).sum::<f64>() / sphere.len() as f64).sqrt();
            eprintln!(
                "furnace {name} {backend}: {} pixels, mean {mean:.5} (expected {want}), worst pixel {worst:.3}, rms {rms:.4}",
                sphere.len()
            );
            // Stated tolerance: 1 % on the mean over ~390 pixels × 16 spp ×
            // 54 light samples (its noise is ~0.25 %), and 8 % RMS per
            // pixel (the estimator's per-pixel noise, measured below; single
            // pixels stray further where a wall is close and 1/d² peaks). A lost light
            // face is -17 % on the mean, an albedo or π slip far more.
            assert!(
                (mean - want).abs() < 0.01 * want,
                "furnace {name} {backend}: mean {mean} vs {want}"
            );
            assert!(rms < 0.08, "furnace {name} {backend}: per-pixel RMS error {rms}");
        }
    }
}
