//! The path integrator against closed forms and against itself: furnaces
//! whose answer is known exactly, and the three sampling strategies (next
//! events, BSDF sampling, both by MIS), which must agree in expectation.
//! On the CPU; the GPU's path integrator equals the CPU's to rounding
//! (tests/gpu_path.rs), and the stiff cases run on both (tests/extreme_path.rs).
//!
//! Error bars: every statistical test here renders its samples as
//! independent replicas (`support::stats`) and takes the variance of an
//! image mean from the per-pixel variances of the replicas (pixels are
//! independent), never from the spread across pixels (which counts the
//! image's contrast as noise). Each test's doc states its power: the
//! smallest bias it detects with 99 % probability, `(4 + 2.326)` standard
//! errors for a test at `|z| < 4`; the test also computes that figure from
//! its own variances, prints it and fails if it is above the size the test
//! was built for (1 % on the CPU unless said otherwise).

mod support;
use support::common;

use common::*;
use kdray::cpu::{CpuRenderer, Strategy};
use kdray::image::Image;
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene, Renderer};
use kdray::scene::{AreaLight, Bsdf, Light, Scene};
use support::path_scenes::*;
use support::stats::{PixelStats, Run, cpu_replicas, detectable, means_agree, pilot_weights, strategies_agree};

fn render(scene: Scene, strategy: Strategy) -> Image {
    let prepared = PreparedScene::new(scene, AccelKind::Kd);
    let s = prepared.scene.settings.clone();
    let out = CpuRenderer {
        strategy,
        ..Default::default()
    }
    .render(&prepared, &s, &|_, _| {}, None)
    .unwrap();
    assert_eq!(out.image.non_finite_count(), 0);
    out.image
}

/// Replicas per statistical render.
const K: u32 = 8;
/// Samples per pixel of the strategy test: BSDF sampling alone, the others.
const SPP_BSDF: u32 = 1024;
const SPP_OTHER: u32 = 1024;
/// Threshold of the z-tests.
const Z: f64 = 4.0;

/// `scene`'s samples as [`K`] replicas with `strategy`.
fn stats(scene: Scene, strategy: Strategy) -> PixelStats {
    cpu_replicas(&PreparedScene::new(scene, AccelKind::Kd), K, strategy)
}

/// Channel `c`'s image mean and its standard error (from the replicas).
fn mean_and_error(s: &PixelStats, c: usize) -> (f64, f64) {
    let (m, e) = s.image_mean();
    (m[c], e[c])
}

/// Asserts the image mean of channel `c` is `expect` within [`Z`] standard
/// errors, and that the test detects a relative bias of `max_detectable`
/// with 99 % probability; returns that smallest detectable bias.
fn check_mean(what: &str, s: &PixelStats, c: usize, expect: f64, max_detectable: f64) -> f64 {
    let (mean, err) = mean_and_error(s, c);
    let det = detectable(Z, err) / expect;
    eprintln!(
        "{what}: channel {c}: {mean:.6} ± {err:.6}, expected {expect:.6} (z = {:.2}); detects a bias of {:.2} % \
         with 99 % probability",
        (mean - expect) / err,
        100.0 * det
    );
    assert!(
        (mean - expect).abs() < Z * err + 1e-6 * expect,
        "{what}: channel {c}: mean {mean} ± {err}, expected {expect}"
    );
    assert!(
        det <= max_detectable,
        "{what}: too few samples: detects {:.2} %, sized for {:.2} %",
        100.0 * det,
        100.0 * max_detectable
    );
    det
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
/// the error bound. Power: 32 × 24 pixels × 64 samples detect a bias of
/// 0.6 % (observed ± 0.09 %) with 99 % probability (the test fails above 1 %).
#[test]
fn closed_emissive_box_furnace() {
    let (a, le) = (0.5f32, 1.0f32);
    let s = stats(
        emissive_box(a, le, path_settings(32, 24, 64, 200, Vec3::ZERO)),
        Strategy::Mis,
    );
    let expect = (le / (1.0 - a)) as f64;
    for ch in 0..3 {
        check_mean("box 0.5", &s, ch, expect, 0.01);
    }
}

/// Glossy (albedo + specular = 1, and 1.6, which the path integrator
/// scales down: `bsdf::plausible`) and metal spheres under a white
/// environment of radiance 1 never reflect more than they receive: the
/// image mean over the sphere stays at most 1 (plus 4 standard errors,
/// from replicas). Without the scaling the 1.6 sphere's mean is about 1.5.
/// Power: a mean above 1 by 0.9 % (observed ± 0.14 %) fails with 99 % probability (the
/// printed figure per material; the metal sphere of reflectance 1 is 1 per
/// sample, so any excess fails). The Blinn-Phong lobe's exact
/// normalization and its closed form belong to the BSDF rewrite (issue
/// 30); this checks only the bound.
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
            path_settings(24, 24, 64, 50, Vec3::ONE),
            vec![m],
        );
        add_sphere(&mut s, Vec3::ZERO, 1.0, 0);
        let st = stats(s, Strategy::Mis);
        let (mean, err) = mean_and_error(&st, 1);
        eprintln!(
            "{m:?}: mean {mean:.5} ± {err:.5}; an excess of {:.3} % over 1 fails with 99 % probability",
            100.0 * detectable(Z, err)
        );
        assert!(mean <= 1.0 + Z * err + 1e-5, "{m:?}: mean {mean} ± {err}");
        assert!(mean > 0.5, "{m:?}: mean {mean}: the sphere reflects the sky");
        assert!(detectable(Z, err) <= 0.01, "{m:?}: too noisy: ± {err}");
    }
}

/// A glossy floor under two area lights, `(size, radiance)` each, seen by
/// a 32 × 24 camera at `spp` samples, direct light only.
fn two_lights(small: (f32, f32), large: (f32, f32), exponent: f32, spp: u32) -> Scene {
    let mut s = scene(
        camera(Vec3::new(0.0, 1.5, 3.0), Vec3::new(0.0, 0.0, 0.0), Vec3::Y, 45.0),
        path_settings(32, 24, spp, 1, Vec3::ZERO),
        vec![Bsdf::Glossy {
            albedo: Vec3::splat(0.2),
            specular: Vec3::splat(0.6),
            exponent,
        }],
    );
    add_quad(
        &mut s,
        Vec3::new(-2.0, 0.0, -2.0),
        Vec3::new(0.0, 0.0, 4.0),
        Vec3::new(4.0, 0.0, 0.0),
        0,
    );
    let light = |c: Vec3, (size, radiance): (f32, f32)| {
        Light::Area(AreaLight {
            corner: c - Vec3::new(size, 0.0, size) * 0.5,
            edge_u: Vec3::new(size, 0.0, 0.0),
            edge_v: Vec3::new(0.0, 0.0, size),
            radiance: Vec3::splat(radiance),
        })
    };
    s.lights = vec![
        light(Vec3::new(-0.7, 1.0, -0.5), small),
        light(Vec3::new(0.8, 1.2, -0.8), large),
    ];
    s
}

/// Next-event estimation alone, BSDF sampling alone and MIS estimate the
/// same image of a glossy floor (exponent 10) under a 2-wide light of
/// radiance 2 and a 3-wide one of radiance 0.5 (large, so that each
/// strategy alone is cheap enough to test), so every two of them agree
/// pixel by pixel: the weighted difference `T` of
/// `support::stats::strategies_agree` (weights from independent pilot
/// renders) stays below 4. Power: a uniform difference of 2.5 % between
/// two strategies fails with 99 % probability (the worst pair, next events
/// against BSDF sampling; computed and asserted ≤ 3 %). Sized for CI: each
/// strategy's one sample has a relative variance of 2 to 5 here, so 1 %
/// would take 25 times the 768 × 1,024 samples (some 40 s of CPU).
#[test]
fn sampling_strategies_agree() {
    let strategies = [Strategy::Mis, Strategy::LightOnly, Strategy::BsdfOnly];
    let run = |strategy: Strategy, spp: u32, seed: u32| {
        let mut s = two_lights((2.0, 2.0), (3.0, 0.5), 10.0, spp);
        s.settings.seed = seed;
        Run {
            stats: stats(s, strategy),
            spp,
        }
    };
    let spp = |s: Strategy| if s == Strategy::BsdfOnly { SPP_BSDF } else { SPP_OTHER };
    let mains: Vec<Run> = strategies.iter().map(|&s| run(s, spp(s), 0)).collect();
    let pilots: Vec<Run> = strategies.iter().map(|&s| run(s, spp(s) / 4, 1)).collect();
    let weights = pilot_weights(&pilots, &mains, 1);
    strategies_agree(&strategies, &mains, &weights, 1, 0.03);
}

/// Veach's MIS scene in miniature: a sharp glossy floor (exponent 60) under
/// a small bright light (0.05 wide, radiance 400: next events find it) and
/// a large dim one (1.5 wide, radiance 1: the glossy lobe does). MIS has
/// the lowest variance of the three strategies (the variance of one sample
/// summed over the pixels, from replicas at 64 samples; observed MIS 2.9,
/// next events 4.1, BSDF sampling about 2,300). Not a test of the means
/// (BSDF sampling of the small light would need a million samples a pixel
/// to detect 1 %): `sampling_strategies_agree` is.
#[test]
fn mis_has_the_lowest_variance() {
    let strategies = [Strategy::Mis, Strategy::LightOnly, Strategy::BsdfOnly];
    let variances: Vec<f64> = strategies
        .iter()
        .map(|&strategy| {
            let st = stats(two_lights((0.05, 400.0), (1.5, 1.0), 60.0, 64), strategy);
            let var = st.var.iter().map(|v| v.y).sum::<f64>() * 64.0;
            eprintln!("{strategy:?}: per-sample variance (pixel sum) {var:.3}");
            var
        })
        .collect();
    let (mis, light, bsdf) = (variances[0], variances[1], variances[2]);
    assert!(
        mis < light && mis < bsdf,
        "MIS variance {mis} vs light {light}, BSDF {bsdf}"
    );
}

/// A camera inside a closed glass sphere under a constant environment c
/// sees n²·c: radiance divided by n² is what is conserved along rays and
/// across interfaces, so at equilibrium the glass holds n² times the
/// outside radiance, in every direction. Exact per sample: every path
/// reflects inside (Fresnel) until it refracts out with β = (η_i/η_t)² = n²,
/// and its η-scaled throughput stays 1, so Russian roulette never plays
/// (paths up to 1000 vertices; one needing more has probability about
/// F¹⁰⁰⁰). The eye, |eye| = 0.37 < 1/n from the centre, sees no total
/// internal reflection (a ray from it meets the sphere at most asin(0.37)
/// off the normal): `total_internal_reflection_inside_glass` covers that.
/// Without the (η_i/η_t)² factor of refraction the image would be c, not
/// 2.25 c; with roulette on the raw throughput (n² > 1 after leaving) it
/// would be noisy, not exact.
#[test]
fn camera_inside_glass_sees_n_squared_times_the_outside() {
    let c = Vec3::splat(0.4);
    let ior = 1.5f32;
    let img = render(
        camera_inside_glass(c, ior, path_settings(24, 24, 8, 1000, c)),
        Strategy::Mis,
    );
    let expect = ior * ior * c;
    let worst = img
        .pixels
        .iter()
        .map(|p| ((*p - expect) / expect).abs().max_element())
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-5, "a pixel off n²c by {worst} (relative)");
}

/// Total internal reflection inside glass, against its closed form: the
/// camera inside a glass sphere (ior 1.5) with its eye 0.8 from the centre,
/// beyond 1/n (`path_scenes::camera_inside_glass_tir`). A ray whose impact
/// parameter exceeds 1/n is totally reflected at every hit and never
/// leaves (its pixel is exactly 0 after the 64 vertices: TIR must neither
/// leak light nor lose it to roulette, which its η-scaled throughput of 1
/// never starts); one below leaves with β = n² (its pixel is n²·c to
/// 1e-5). A quarter of the image at least is of each kind.
#[test]
fn total_internal_reflection_inside_glass() {
    let s = camera_inside_glass_tir(Vec3::splat(0.4), 1.5, path_settings(32, 24, 4, 64, Vec3::ZERO));
    let img = render(s.clone(), Strategy::Mis);
    check_tir_image("TIR inside glass (CPU)", &s, &img);
}

/// Stiff cases: a closed box of albedo 0.99 at max_depth 1000 (Le/(1−a) =
/// 100 Le, a hundred bounces on average), a tiny bright emitter (1e-4 of
/// the scene's size, 1e8 as bright) over a glossy floor seen at grazing
/// angles with a sharp lobe: no NaN or infinity, and the box's mean within
/// 4 standard errors (replicas) of the closed form at the test's seed and
/// at 20 others (seeds 1–20), each at 16 × 12 pixels × 16 samples (twice
/// the former test's 1,536 samples, with which the former roulette, whose
/// variance diverged here, failed 10 seeds in 40 in the model).
/// Power: per seed, a bias of 11.5 % fails with 99 % probability (asserted
/// ≤ 15 %); the 21 seeds pooled, 2.5 % (asserted ≤ 3 %). Observed: |z| ≤
/// 2.6 over the 21 seeds (seed 6).
#[test]
fn stiff_path_cases_stay_finite_and_exact() {
    let (a, le) = (0.99f32, 0.01f32);
    let expect = (le / (1.0 - a)) as f64;
    let (mut sum, mut var) = (0.0f64, 0.0f64);
    for seed in 0..=20u32 {
        let mut settings = path_settings(16, 12, 16, 1000, Vec3::ZERO);
        settings.seed = seed;
        let s = stats(emissive_box(a, le, settings), Strategy::Mis);
        check_mean(&format!("albedo 0.99 box, seed {seed}"), &s, 0, expect, 0.15);
        let (m, e) = mean_and_error(&s, 0);
        sum += m;
        var += e * e;
    }
    let (mean, err) = (sum / 21.0, var.sqrt() / 21.0);
    eprintln!(
        "albedo 0.99 box, 21 seeds: {mean:.6} ± {err:.6} (z = {:.2}); detects {:.2} %",
        (mean - expect) / err,
        100.0 * detectable(Z, err) / expect
    );
    assert!(
        (mean - expect).abs() < Z * err,
        "21 seeds: {mean} ± {err}, expected {expect}"
    );
    assert!(detectable(Z, err) / expect <= 0.03, "21 seeds: too noisy: ± {err}");

    // A tiny, very bright emissive sphere and a grazing view of a sharp
    // glossy floor.
    let s = tiny_emitter_over_grazing_glossy(32, 16, 4);
    let img = render(s, Strategy::Mis);
    assert!(img.mean().is_finite());
}

/// An area light blocks what lies behind it for every strategy: a floor
/// under a bright sky and a 3 × 3 black area light facing it at height
/// 0.5, the camera between them looking straight down (every pixel sees
/// the floor, lit only by the sky beyond the light's edges: mean 0.068).
/// BSDF rays stop at the light (adding its zero radiance); next events to
/// the sky must be stopped by it as well, or the sky behind the light is
/// counted (about 0.8 here) and the strategies disagree (they did, before
/// shadow rays tested area lights). Power: a difference of 3.3 % of the
/// mean fails with 99 % probability (computed and asserted ≤ 4 %; the
/// error it guards against is tenfold, and 1 % would cost 20 s of CPU).
/// (The camera used to look at the floor through the light's back, which
/// is black since area lights became opaque: the test saw no floor.)
#[test]
fn area_lights_block_the_environment_for_every_strategy() {
    let build = || {
        let mut s = scene(
            camera(Vec3::new(0.0, 0.4, 0.0), Vec3::new(0.0, 0.0, 0.0), Vec3::Z, 40.0),
            path_settings(24, 16, 2048, 1, Vec3::ONE),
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
            corner: Vec3::new(-1.5, 0.5, -1.5),
            edge_u: Vec3::new(3.0, 0.0, 0.0),
            edge_v: Vec3::new(0.0, 0.0, 3.0),
            radiance: Vec3::ZERO,
        })];
        s
    };
    let strategies = [Strategy::LightOnly, Strategy::BsdfOnly];
    let means: Vec<(f64, f64)> = strategies
        .iter()
        .map(|&s| mean_and_error(&stats(build(), s), 1))
        .collect();
    means_agree(&strategies, &means, 0.04);
}
