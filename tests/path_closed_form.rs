//! The path integrator against closed forms and against itself: furnaces
//! whose answer is known exactly, and the three sampling strategies (next
//! events, BSDF sampling, both by MIS), which must agree in expectation.
//! On the CPU; the GPU's path integrator equals the CPU's to rounding
//! (tests/gpu_path.rs), and the stiff cases run on both (tests/extreme_path.rs).

mod support;
use support::common;

use common::*;
use kdray::cpu::{CpuRenderer, Strategy};
use kdray::image::Image;
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene, Renderer};
use kdray::scene::{AreaLight, Bsdf, Light, Scene};
use support::path_scenes::*;

fn render(scene: Scene, strategy: Strategy) -> Image {
    let prepared = PreparedScene::new(scene, AccelKind::Kd);
    let s = prepared.scene.settings.clone();
    let out = CpuRenderer { strategy }
        .render(&prepared, &s, &|_, _| {}, None)
        .unwrap();
    assert_eq!(out.image.non_finite_count(), 0);
    out.image
}

/// Mean and standard error of the mean of one channel over `pixels`
/// (independent: every pixel has its own random numbers).
fn mean_and_error(pixels: &[Vec3], channel: usize) -> (f64, f64) {
    let n = pixels.len() as f64;
    let v: Vec<f64> = pixels.iter().map(|p| p[channel] as f64).collect();
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// A diffuse sphere of albedo 1 under a constant environment c is c
/// everywhere (the white furnace). It is exact per sample, not only in
/// expectation: at the sphere's first vertex the environment's next event
/// and the BSDF ray have the same (cosine) density, so their MIS weights
/// are ½ + ½, and on a convex object neither ray is blocked. Any mismatch
/// between a sampled direction and the density the weights assume shows
/// up as noise far above the 1e-5 allowed for f32 rounding.
#[test]
fn white_furnace_sphere_is_the_environment_exactly() {
    let c = Vec3::new(0.3, 0.5, 0.8);
    let s = white_furnace_sphere(c, 24, 4);
    let img = render(s, Strategy::Mis);
    let worst = img
        .pixels
        .iter()
        .map(|p| ((*p - c) / c).abs().max_element())
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-5, "furnace pixel off by {worst} (relative)");
}

/// The camera inside a closed box whose walls all have albedo a and
/// emission Le sees Le/(1−a) in every direction (a geometric series of
/// bounces). With a = 0.5, Le = 1: 2, in expectation; the image mean must
/// lie within 4 standard errors of it (and the noise is real: Russian
/// roulette and light choice, so the test checks the estimator, not a
/// coincidence of weights). Paths up to 200 vertices: 0.5^200 is far below
/// the error bound.
#[test]
fn closed_emissive_box_furnace() {
    let (a, le) = (0.5f32, 1.0f32);
    let s = emissive_box(a, le, path_settings(32, 24, 8, 200, Vec3::ZERO));
    let img = render(s, Strategy::Mis);
    let expect = (le / (1.0 - a)) as f64;
    for ch in 0..3 {
        let (mean, err) = mean_and_error(&img.pixels, ch);
        assert!(
            (mean - expect).abs() < 4.0 * err + 1e-4,
            "channel {ch}: mean {mean} ± {err}, expected {expect}"
        );
        assert!(err < 0.05 * expect, "too noisy to test: ± {err}");
    }
}

/// Glossy (albedo + specular = 1, and 1.6, which the path integrator
/// scales down: `bsdf::plausible`) and metal spheres under a white
/// environment of radiance 1 never reflect more than they receive: the
/// image mean over the sphere stays at most 1 (plus 4 standard errors).
/// Without the scaling the 1.6 sphere's mean is about 1.5.
#[test]
fn glossy_and_metal_furnaces_do_not_exceed_one() {
    for m in [
        Bsdf::Glossy {
            albedo: Vec3::splat(0.5),
            specular: Vec3::splat(0.5),
            exponent: 30.0,
        },
        Bsdf::Glossy {
            albedo: Vec3::splat(0.8),
            specular: Vec3::splat(0.8),
            exponent: 30.0,
        },
        Bsdf::Metal {
            reflectance: Vec3::ONE,
            fresnel: true,
            roughness: 0.0,
        },
    ] {
        let mut s = scene(
            // Close enough that the sphere fills the view.
            camera(Vec3::new(0.0, 0.0, 1.6), Vec3::ZERO, Vec3::Y, 30.0),
            path_settings(24, 24, 8, 50, Vec3::ONE),
            vec![m],
        );
        add_sphere(&mut s, Vec3::ZERO, 1.0, 0);
        let img = render(s, Strategy::Mis);
        let (mean, err) = mean_and_error(&img.pixels, 1);
        assert!(mean <= 1.0 + 4.0 * err + 1e-5, "{m:?}: mean {mean} ± {err}");
        assert!(mean > 0.5, "{m:?}: mean {mean}: the sphere reflects the sky");
    }
}

/// A glossy floor under a small bright light and a large dim one (Veach's
/// MIS scene in miniature): next-event estimation alone, BSDF sampling
/// alone and MIS estimate the same image, so their means agree within 4
/// combined standard errors; MIS has the lowest variance of the three
/// (estimated per pixel from two renders with different seeds).
#[test]
fn sampling_strategies_agree_and_mis_is_best() {
    let build = |seed: u32| {
        let mut st = path_settings(32, 24, 16, 1, Vec3::ZERO);
        st.seed = seed;
        let mut s = scene(
            camera(Vec3::new(0.0, 1.5, 3.0), Vec3::new(0.0, 0.0, 0.0), Vec3::Y, 45.0),
            st,
            vec![Bsdf::Glossy {
                albedo: Vec3::splat(0.2),
                specular: Vec3::splat(0.6),
                exponent: 60.0,
            }],
        );
        add_quad(
            &mut s,
            Vec3::new(-2.0, 0.0, -2.0),
            Vec3::new(0.0, 0.0, 4.0),
            Vec3::new(4.0, 0.0, 0.0),
            0,
        );
        // Small and bright: next events find it; large and dim: the
        // glossy lobe does.
        let light = |c: Vec3, size: f32, radiance: f32| {
            Light::Area(AreaLight {
                corner: c - Vec3::new(size, 0.0, size) * 0.5,
                edge_u: Vec3::new(size, 0.0, 0.0),
                edge_v: Vec3::new(0.0, 0.0, size),
                radiance: Vec3::splat(radiance),
            })
        };
        s.lights = vec![
            light(Vec3::new(-0.7, 1.0, -0.5), 0.05, 400.0),
            light(Vec3::new(0.8, 1.2, -0.8), 1.5, 1.0),
        ];
        s
    };
    let strategies = [Strategy::Mis, Strategy::LightOnly, Strategy::BsdfOnly];
    let mut stats = Vec::new();
    for strategy in strategies {
        let (a, b) = (render(build(0), strategy), render(build(1), strategy));
        let both: Vec<Vec3> = a.pixels.iter().chain(&b.pixels).copied().collect();
        let (mean, err) = mean_and_error(&both, 1);
        // Per-pixel variance of one render: E[(a − b)²] / 2.
        let var = a
            .pixels
            .iter()
            .zip(&b.pixels)
            .map(|(x, y)| ((x.y - y.y) as f64).powi(2))
            .sum::<f64>()
            / (2.0 * a.pixels.len() as f64);
        eprintln!("{strategy:?}: mean {mean:.5} ± {err:.5}, per-pixel variance {var:.6}");
        stats.push((mean, err, var));
    }
    means_agree(&strategies, &stats);
    let (mis, light, bsdf) = (stats[0].2, stats[1].2, stats[2].2);
    assert!(
        mis < light && mis < bsdf,
        "MIS variance {mis} vs light {light}, BSDF {bsdf}"
    );
}

/// A camera inside a closed glass sphere under a constant environment c
/// sees n²·c: radiance divided by n² is what is conserved along rays and
/// across interfaces, so at equilibrium the glass holds n² times the
/// outside radiance, in every direction. Off centre, rays meet the surface
/// obliquely and many reflect totally inside before they leave; paths up
/// to 1000 vertices (Russian roulette ends them, unbiased). Without the
/// (η_i/η_t)² factor of refraction the image would be c, not 2.25 c.
#[test]
fn camera_inside_glass_sees_n_squared_times_the_outside() {
    let c = Vec3::splat(0.4);
    let ior = 1.5f32;
    let s = camera_inside_glass(c, ior, path_settings(24, 24, 16, 1000, c));
    let img = render(s, Strategy::Mis);
    let (mean, err) = mean_and_error(&img.pixels, 0);
    let expect = (ior * ior * c.x) as f64;
    assert!(
        (mean - expect).abs() < 4.0 * err + 1e-4,
        "mean {mean} ± {err}, expected n²c = {expect}"
    );
    assert!(err < 0.02 * expect, "too noisy: ± {err}");
}

/// Stiff cases: a closed box of albedo 0.99 at max_depth 1000 (Le/(1−a) =
/// 100 Le, a hundred bounces on average), a tiny bright emitter (1e-4 of
/// the scene's size, 1e8 as bright) over a glossy floor seen at grazing
/// angles with a sharp lobe: no NaN or infinity, and the box's mean within
/// its error of the closed form.
#[test]
fn stiff_path_cases_stay_finite_and_exact() {
    let (a, le) = (0.99f32, 0.01f32);
    let s = emissive_box(a, le, path_settings(16, 12, 8, 1000, Vec3::ZERO));
    let img = render(s, Strategy::Mis);
    let (mean, err) = mean_and_error(&img.pixels, 0);
    let expect = (le / (1.0 - a)) as f64;
    assert!(
        (mean - expect).abs() < 4.0 * err + 1e-4,
        "albedo 0.99 box: {mean} ± {err}, expected {expect}"
    );

    // A tiny, very bright emissive sphere and a grazing view of a sharp
    // glossy floor.
    let s = tiny_emitter_over_grazing_glossy(32, 16, 4);
    let img = render(s, Strategy::Mis);
    assert!(img.mean().is_finite());
}

/// An area light blocks what lies behind its front for every strategy: a
/// floor under a bright sky and a large black area light facing it. BSDF
/// rays stop at the light (adding its zero radiance); next events to the
/// sky must be stopped by it as well, or the sky behind the light is
/// counted and the strategies disagree (they did, before shadow rays
/// tested area lights).
#[test]
fn area_lights_block_the_environment_for_every_strategy() {
    let build = || {
        let mut s = scene(
            camera(Vec3::new(0.0, 1.0, 3.0), Vec3::new(0.0, 0.0, 0.0), Vec3::Y, 40.0),
            path_settings(24, 16, 16, 1, Vec3::ONE),
            vec![Bsdf::Diffuse {
                albedo: Vec3::splat(0.8),
            }],
        );
        add_quad(
            &mut s,
            Vec3::new(-2.0, 0.0, -2.0),
            Vec3::new(0.0, 0.0, 4.0),
            Vec3::new(4.0, 0.0, 0.0),
            0,
        );
        s.lights = vec![Light::Area(AreaLight {
            corner: Vec3::new(-3.0, 0.5, -3.0),
            edge_u: Vec3::new(6.0, 0.0, 0.0),
            edge_v: Vec3::new(0.0, 0.0, 6.0),
            radiance: Vec3::ZERO,
        })];
        s
    };
    let light = render(build(), Strategy::LightOnly);
    let bsdf = render(build(), Strategy::BsdfOnly);
    let (ml, el) = mean_and_error(&light.pixels, 1);
    let (mb, eb) = mean_and_error(&bsdf.pixels, 1);
    let z = (ml - mb).abs() / (el * el + eb * eb).sqrt().max(1e-9);
    assert!(z < 4.0, "next events {ml} ± {el} vs BSDF {mb} ± {eb} (z = {z:.1})");
}
