//! Emitters close to a surface against the closed form (issue 30: "emitters
//! very close to a surface come out dark"): a square emitter of side `s`,
//! facing down at height `d` above a diffuse plane of albedo ρ, lights the
//! point below its centre with
//!
//! `L = ρ · Le · F`, `F = 4 · F_corner(s/2, s/2, d)`,
//! `F_corner(a, b, d) = (1/2π) [a/√(a²+d²) · atan(b/√(a²+d²)) + b/√(b²+d²) · atan(a/√(b²+d²))]`
//!
//! (the form factor from a point to a parallel rectangle over one corner).
//! The camera sits in the gap, half way up, looking straight down through a
//! 1e-4° field of view, so every camera ray meets the plane at that point;
//! direct lighting only (path integrator, `max_depth = 1`: next events and
//! BSDF rays by MIS). `d/s` runs from 1e-3 to 10, for an emissive quad (two
//! triangles in the k-d tree) and for an area light, both far from the
//! origin (coordinates ~3, as in a Cornell box), on both backends.
//!
//! Error bars: all pixels see the same point, so the spread across them is
//! the estimator's own; the mean of 256² one-sample pixels must lie within
//! 4.5 standard errors of the closed form. Power: printed per case (the
//! relative bias detected with 99 % probability).
//!
//! GPU tests fail, never skip, without an adapter (lavapipe in CI).

mod support;

use kdray::backend::open;
use kdray::math::Vec3;
use kdray::render::{AccelKind, Backend, PreparedScene};
use kdray::scene::{AreaLight, Bsdf, Integrator, Light, RenderSettings};
use std::f64::consts::PI;
use support::common::{add_quad, camera, scene, set_emission};

fn f_corner(a: f64, b: f64, d: f64) -> f64 {
    let (ra, rb) = ((a * a + d * d).sqrt(), (b * b + d * d).sqrt());
    (a / ra * (b / ra).atan() + b / rb * (a / rb).atan()) / (2.0 * PI)
}

const ALBEDO: f32 = 0.8;
const LE: f32 = 2.0;
/// Where the setup sits: far enough from the origin that rounding is that
/// of a scene of size ~3.
const CENTRE: Vec3 = Vec3::new(2.7, 1.9, -2.3);

/// The scene at height `d` for a light of side `side`: an emissive quad
/// (`area = false`) or an area light.
fn near(d: f32, side: f32, area: bool) -> PreparedScene {
    let settings = RenderSettings {
        width: 256,
        height: 256,
        spp: 1,
        max_depth: 1,
        seed: 2,
        light_samples: 1,
        shadows_through_glass: false,
        background: Vec3::ZERO,
        integrator: Integrator::Path,
        sample_clamp: None,
    };
    let eye = CENTRE + Vec3::new(0.0, 0.5 * d, 0.0);
    let mut s = scene(
        camera(eye, CENTRE, Vec3::Z, 1e-4),
        settings,
        vec![
            Bsdf::Diffuse {
                albedo: Vec3::splat(ALBEDO),
            },
            Bsdf::Diffuse { albedo: Vec3::ZERO },
        ],
    );
    // The plane, 40 sides across, facing up.
    let w = 20.0 * side;
    add_quad(
        &mut s,
        CENTRE + Vec3::new(-w, 0.0, -w),
        Vec3::new(0.0, 0.0, 2.0 * w),
        Vec3::new(2.0 * w, 0.0, 0.0),
        0,
    );
    // The emitter, facing down (edge_u × edge_v = −y).
    let corner = CENTRE + Vec3::new(-0.5 * side, d, -0.5 * side);
    let (eu, ev) = (Vec3::new(side, 0.0, 0.0), Vec3::new(0.0, 0.0, side));
    if area {
        s.lights.push(Light::Area(AreaLight {
            corner,
            edge_u: eu,
            edge_v: ev,
            radiance: Vec3::splat(LE),
        }));
    } else {
        set_emission(&mut s, &[Vec3::ZERO, Vec3::splat(LE)]);
        add_quad(&mut s, corner, eu, ev, 1);
    }
    PreparedScene::new(s, AccelKind::Kd)
}

#[test]
fn a_square_emitter_lights_the_point_below_it_as_the_form_factor_says_at_every_height() {
    let ctx = support::context();
    let side = 0.3f32;
    let mut failures = Vec::new();
    for area in [false, true] {
        for ratio in [1e-3f32, 1e-2, 0.1, 1.0, 10.0] {
            let d = ratio * side;
            let want = ALBEDO as f64 * LE as f64 * 4.0 * f_corner(0.5 * side as f64, 0.5 * side as f64, d as f64);
            let prepared = near(d, side, area);
            for backend in [Backend::Cpu, Backend::Gpu] {
                let mut r = open(backend, &prepared, Some(&ctx)).unwrap().renderer;
                let img = r
                    .render(&prepared, &prepared.scene.settings, &|_, _| {}, None)
                    .unwrap()
                    .image;
                let v: Vec<f64> = img.pixels.iter().map(|p| p.y as f64).collect();
                let n = v.len() as f64;
                let mean = v.iter().sum::<f64>() / n;
                let se = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
                let what = format!(
                    "{} at d/s = {ratio} on the {}",
                    if area { "area light" } else { "emissive quad" },
                    backend.name()
                );
                println!(
                    "{what}: {mean:.5} ± {se:.5}, closed form {want:.5} ({:+.2} %); detects {:.2} % with 99 % power",
                    100.0 * (mean / want - 1.0),
                    100.0 * 6.83 * se / want
                );
                if (mean - want).abs() > 4.5 * se + 1e-6 * want {
                    failures.push(format!("{what}: {mean} ± {se}, want {want}"));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Mean and standard error of the green channel over the image.
fn mean_se(img: &kdray::image::Image) -> (f64, f64) {
    let v: Vec<f64> = img.pixels.iter().map(|p| p.y as f64).collect();
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    (
        mean,
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt(),
    )
}

/// An occluder just in front of a distant emitter blocks it for every
/// strategy (issue 30: next events' shadow rays stopped `1e-4 · distance`
/// short of the light, BSDF rays did not, so next events saw past an
/// occluder within that gap). The emitter (an area light, then an emissive
/// quad) is 10 above the point; a black panel larger than it hangs 5e-4
/// below it. Every strategy must show 0 (the gap is 5e-5 of the distance).
#[test]
fn an_occluder_just_in_front_of_a_distant_emitter_blocks_every_strategy() {
    use kdray::cpu::{CpuRenderer, Strategy};
    use kdray::render::Renderer;
    let ctx = support::context();
    for area in [true, false] {
        let side = 1.0f32;
        let mut prepared = near(10.0, side, area);
        prepared.scene.settings.width = 32;
        prepared.scene.settings.height = 32;
        // A black panel that emits nothing (material 1 may be the
        // emitter's).
        let black = prepared.scene.materials.len() as u32;
        prepared.scene.materials.push(kdray::scene::Material::new(
            "blocker",
            Bsdf::Diffuse { albedo: Vec3::ZERO },
        ));
        let blocker = CENTRE + Vec3::new(-side, 10.0 - 5e-4, -side);
        add_quad(
            &mut prepared.scene,
            blocker,
            Vec3::new(2.0 * side, 0.0, 0.0),
            Vec3::new(0.0, 0.0, 2.0 * side),
            black,
        );
        let prepared = PreparedScene::new(prepared.scene, AccelKind::Kd);
        let what = if area { "area light" } else { "emissive quad" };
        for strategy in [Strategy::Mis, Strategy::LightOnly, Strategy::BsdfOnly] {
            let img = CpuRenderer {
                strategy,
                ..Default::default()
            }
            .render(&prepared, &prepared.scene.settings, &|_, _| {}, None)
            .unwrap()
            .image;
            let (mean, _) = mean_se(&img);
            assert_eq!(
                mean, 0.0,
                "{what}, {strategy:?}: light leaks past the occluder ({mean})"
            );
        }
        let mut r = open(Backend::Gpu, &prepared, Some(&ctx)).unwrap().renderer;
        let img = r
            .render(&prepared, &prepared.scene.settings, &|_, _| {}, None)
            .unwrap()
            .image;
        assert_eq!(mean_se(&img).0, 0.0, "{what} on the GPU: light leaks past the occluder");
    }
}

/// An area light is an opaque panel, black from behind (as Mitsuba 3's
/// emitter shapes; `docs/transport.md`): a panel facing up (away from the
/// plane) at height `d` under a uniform white sky shadows the point below
/// it, which sees `ρ · (1 − F)` (F: the panel's form factor from there);
/// seen from below it is black. Both backends. Before, area lights were
/// transparent from behind and the point saw ρ.
#[test]
fn an_area_light_is_black_and_opaque_from_behind() {
    let ctx = support::context();
    let side = 0.3f32;
    let d = 0.3f32;
    let mut prepared = near(d, side, true);
    {
        let s = &mut prepared.scene;
        s.settings.background = Vec3::ONE;
        // Turn the panel to face up: swap its edges.
        if let Light::Area(a) = &mut s.lights[0] {
            std::mem::swap(&mut a.edge_u, &mut a.edge_v);
        }
    }
    let want = ALBEDO as f64 * (1.0 - 4.0 * f_corner(0.5 * side as f64, 0.5 * side as f64, d as f64));
    for backend in [Backend::Cpu, Backend::Gpu] {
        let mut r = open(backend, &prepared, Some(&ctx)).unwrap().renderer;
        let img = r
            .render(&prepared, &prepared.scene.settings, &|_, _| {}, None)
            .unwrap()
            .image;
        let (mean, se) = mean_se(&img);
        println!(
            "shadow of a light's back on the {}: {mean:.5} ± {se:.5}, closed form {want:.5}",
            backend.name()
        );
        assert!(
            (mean - want).abs() < 4.5 * se + 1e-6,
            "{}: {mean} ± {se}, want {want}",
            backend.name()
        );
        // The camera turned up, at the point: the panel's back fills the view.
        let mut up = prepared.scene.clone();
        up.camera.look_at = up.camera.eye + Vec3::Y;
        let up = PreparedScene::new(up, AccelKind::Kd);
        let mut r = open(backend, &up, Some(&ctx)).unwrap().renderer;
        let img = r.render(&up, &up.scene.settings, &|_, _| {}, None).unwrap().image;
        assert_eq!(
            mean_se(&img).0,
            0.0,
            "{}: a light seen from behind is not black",
            backend.name()
        );
    }
}
