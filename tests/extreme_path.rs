//! The path integrator's stiff cases on both backends: a white furnace
//! (exact per sample), emissive boxes of albedo 0.5 and 0.99 up to 1000
//! vertices, a camera inside a closed glass sphere, and a tiny, very bright
//! emitter over a grazing sharp glossy floor. The GPU's images must be the
//! CPU's to rounding (`Agreement`), finite, and where a closed form exists,
//! equal to it; a GPU render that llvmpipe's loop limit would cut short
//! must fail with the loop-limit error instead of returning an image.

mod support;
use support::{gpu_scenes, path_scenes::*};

use kdray::image::Image;
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene};
use kdray::scene::Scene;

/// The GPU's and the CPU's images of `scene`, after checking that they
/// agree to rounding and are finite.
fn both(name: &str, scene: Scene) -> (Image, Image) {
    let ctx = support::context();
    let prepared = PreparedScene::new(scene, AccelKind::Kd);
    let s = prepared.scene.settings.clone();
    let mut gpu = kdray::gpu::GpuRenderer::new(&ctx, &prepared).unwrap_or_else(|e| panic!("{e:#}"));
    let g = gpu.render(&s, &|_, _| {}).unwrap_or_else(|e| panic!("{name}: {e:#}"));
    let c = kdray::cpu::render(&prepared, &s, None).unwrap();
    assert_eq!(g.image.non_finite_count(), 0, "{name}: NaN/Inf on the GPU");
    assert_eq!(c.image.non_finite_count(), 0, "{name}: NaN/Inf on the CPU");
    gpu_scenes::agreement(&g.image, &c.image).check(name);
    (g.image, c.image)
}

/// Mean and standard error of the mean of channel 0, for images whose
/// pixels all have the same expectation (the closed boxes, the camera
/// inside glass): their pixels are then independent, identically
/// distributed estimates of one value, so the spread across pixels is the
/// per-pixel noise (there is no contrast to count as noise).
fn mean_and_error(img: &Image) -> (f64, f64) {
    let v: Vec<f64> = img.pixels.iter().map(|p| p.x as f64).collect();
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

#[test]
fn white_furnace_is_exact_on_the_gpu() {
    let c = Vec3::new(0.3, 0.5, 0.8);
    let (g, _) = both("furnace", white_furnace_sphere(c, 24, 4));
    let worst = g
        .pixels
        .iter()
        .map(|p| ((*p - c) / c).abs().max_element())
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-5, "GPU furnace pixel off by {worst} (relative)");
}

/// The albedo-0.5 box sees Le/(1 − a) = 2 on the GPU too, within 4
/// standard errors. Power: 16 × 12 pixels × 64 samples detect a bias of
/// 1.2 % with 99 % probability (computed and asserted ≤ 2 %, the GPU's
/// bound on lavapipe).
#[test]
fn emissive_box_matches_its_closed_form_on_the_gpu() {
    let (a, le) = (0.5f32, 1.0f32);
    let (g, _) = both(
        "box_0.5",
        emissive_box(a, le, path_settings(16, 12, 64, 200, Vec3::ZERO)),
    );
    let (mean, err) = mean_and_error(&g);
    let expect = (le / (1.0 - a)) as f64;
    let det = support::stats::detectable(4.0, err) / expect;
    eprintln!("box 0.5 on the GPU: {mean:.5} ± {err:.5}; detects {:.2} %", 100.0 * det);
    assert!(
        (mean - expect).abs() < 4.0 * err + 1e-4,
        "{mean} ± {err}, expected {expect}"
    );
    assert!(det <= 0.02, "too noisy: detects {:.2} %", 100.0 * det);
}

/// The camera inside a glass sphere sees n²·c exactly per sample on the
/// GPU too (`path_closed_form::camera_inside_glass_sees_n_squared_times_the_outside`:
/// every path leaves with β = n², and roulette on the η-scaled throughput,
/// 1, never plays).
#[test]
fn camera_inside_glass_on_the_gpu() {
    let c = Vec3::splat(0.4);
    let (g, _) = both(
        "inside_glass",
        camera_inside_glass(c, 1.5, path_settings(16, 16, 8, 1000, c)),
    );
    let expect = 1.5 * 1.5 * c;
    let worst = g
        .pixels
        .iter()
        .map(|p| ((*p - expect) / expect).abs().max_element())
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-5, "a GPU pixel off n²c by {worst} (relative)");
}

/// Total internal reflection inside glass on the GPU, against the closed
/// form (`path_closed_form::total_internal_reflection_inside_glass`):
/// trapped pixels exactly 0, leaving ones n²·c to 1e-5.
#[test]
fn total_internal_reflection_inside_glass_on_the_gpu() {
    let s = camera_inside_glass_tir(Vec3::splat(0.4), 1.5, path_settings(32, 24, 2, 64, Vec3::ZERO));
    let (g, _) = both("inside_glass_tir", s.clone());
    check_tir_image("TIR inside glass (GPU)", &s, &g);
}

#[test]
fn tiny_bright_emitter_over_grazing_glossy_on_the_gpu() {
    let (g, _) = both("tiny_emitter", tiny_emitter_over_grazing_glossy(32, 16, 4));
    assert!(g.mean().is_finite());
}

/// Albedo 0.99 at max_depth 1000: a hundred vertices on average, some paths
/// many hundreds. On llvmpipe a lane that long may pass the loop budget; the
/// render is then retried with one sample per invocation and, if still
/// over, refused with the loop-limit error; an image, when there is one,
/// must be the CPU's estimate of the closed form.
///
/// Not pixel for pixel: along hundreds of vertices the backends' last-bit
/// differences (`cos`, `sin`, `pow`) compound until a Russian-roulette
/// decision (`u < q`, q = the throughput) or an edge hit goes the other
/// way. Observed on lavapipe with this scene: every pixel within 2.1e-5 at
/// max_depth 10, one pixel beyond 2e-3 at 30, four at 60, eight of 192 at
/// 120 and at 1000, with ray counts equal to ±2 of 33,900 and image means
/// 0.18 % apart. A loop cut short drops whole path tails: rays and the mean
/// fall by far more than the bounds here (0.1 % of the rays, 1 % of the
/// mean), and the closed form (1) is checked on the GPU's image itself.
/// Power of that closed-form check: 768 samples of paths a hundred
/// vertices long detect only a bias of about 20 % with 99 % probability
/// (the printed figure): a check of gross errors on the GPU; the CPU's
/// `path_closed_form::stiff_path_cases_stay_finite_and_exact` detects
/// 2.5 % over 21 seeds, and the GPU's mean must be the CPU's within 1 %.
#[test]
fn albedo_099_box_is_exact_or_refused_on_the_gpu() {
    let (a, le) = (0.99f32, 0.01f32);
    let scene = emissive_box(a, le, path_settings(16, 12, 4, 1000, Vec3::ZERO));
    let ctx = support::context();
    let prepared = PreparedScene::new(scene, AccelKind::Kd);
    let s = prepared.scene.settings.clone();
    let mut gpu = kdray::gpu::GpuRenderer::new(&ctx, &prepared).unwrap_or_else(|e| panic!("{e:#}"));
    match gpu.render(&s, &|_, _| {}) {
        Ok(g) => {
            let c = kdray::cpu::render(&prepared, &s, None).unwrap();
            assert_eq!(g.image.non_finite_count(), 0);
            let ((gm, ge), (cm, _)) = (mean_and_error(&g.image), mean_and_error(&c.image));
            eprintln!(
                "box_0.99: rays gpu {} cpu {}; means gpu {gm} ± {ge}, cpu {cm}; the closed-form check detects {:.1} %",
                g.rays,
                c.rays,
                100.0 * support::stats::detectable(4.0, ge)
            );
            let dr = (g.rays as f64 - c.rays as f64).abs() / c.rays as f64;
            assert!(dr <= 1e-3, "ray counts gpu {} cpu {}", g.rays, c.rays);
            assert!((gm - cm).abs() <= 1e-2 * cm, "means gpu {gm} cpu {cm}");
            let expect = (le / (1.0 - a)) as f64;
            assert!((gm - expect).abs() < 4.0 * ge + 1e-4, "{gm} ± {ge}, expected {expect}");
        }
        Err(e) => {
            let e = format!("{e:#}");
            eprintln!("box_0.99 refused: {e}");
            assert!(e.contains("loop limit"), "refused for another reason: {e}");
        }
    }
}

/// A glossy sphere whose albedo + specular is 1.6 under a white sky: the
/// path integrator scales it down (`bsdf::plausible`) on both backends
/// alike, and it reflects no more than it receives: the image mean is at
/// most 1 + 4 standard errors (every pixel sees the sphere or the sky,
/// whose expectations are both at most 1). Power: an excess of 2.1 % over
/// 1 fails with 99 % probability (printed; without the scaling the mean
/// is about 1.5; error bars from 8 replicas).
#[test]
fn implausible_glossy_is_scaled_on_the_gpu_too() {
    let mut s = white_furnace_sphere(Vec3::ONE, 16, 8);
    s.materials[0].bsdf = kdray::scene::Bsdf::Glossy {
        albedo: Vec3::splat(0.8),
        specular: Vec3::splat(0.8),
        exponent: 30.0,
    };
    let (_, _) = both("glossy_1.6", s.clone());
    // The sphere and the sky differ: error bars from replicas, not from the
    // spread across pixels.
    let st = support::stats::gpu_replicas(&support::context(), &PreparedScene::new(s, AccelKind::Kd), 8);
    let (m, e) = st.image_mean();
    let (mean, err) = (m.x, e.x);
    eprintln!(
        "glossy 1.6 on the GPU: {mean:.5} ± {err:.5}; an excess of {:.2} % fails",
        100.0 * support::stats::detectable(4.0, err)
    );
    assert!(mean <= 1.0 + 4.0 * err + 1e-5, "mean {mean} ± {err}");
}
