//! Statistical regression test for a noisy render (in the style of Mitsuba
//! 3's `chi2`/per-pixel z-tests): instead of asking a low-spp render to match
//! a golden bit for bit, ask whether it is a plausible sample of the right
//! distribution.
//!
//! ## The statistics
//!
//! A pixel of an `spp`-sample render is the mean `X̄ = (1/spp) Σ Xᵢ` of
//! independent camera samples `Xᵢ` (each draws its own random numbers, keyed
//! by pixel, sample index and seed; docs/transport.md). By the central limit
//! theorem `X̄` is close to normal with mean `μ` (the converged pixel) and
//! variance `σ²/spp`, where `σ²` is the variance of one sample.
//!
//! The reference (`tests/golden/stats_cornell-{mean,var}.exr`) is made by the
//! CPU renderer from `K` independent renders at `spp` samples each (seeds
//! `REF_SEED0 + k`): per pixel and channel it stores their mean `μ̂` (a
//! `K·spp`-sample estimate of `μ`) and their unbiased sample variance `v̂`,
//! which estimates `Var(X̄) = σ²/spp` directly. Estimating the variance of
//! the *`spp`-sample mean* rather than of one sample keeps the test right
//! even though samples inside a pixel are correlated by stratification.
//!
//! The test renders once more at `spp` with a seed the reference did not use.
//! Then `X̄ − μ̂` has variance `Var(X̄) + Var(μ̂) = v·(1 + 1/K)`, and
//!
//! ```text
//! z = (X̄ − μ̂) / sqrt(v̂ · (1 + 1/K))
//! ```
//!
//! is approximately standard normal under the hypothesis "the renderer is
//! unchanged". With `n = width·height·3` such tests, a per-test level `α₁`
//! gives a family-wise false-alarm probability of `1 − (1 − α₁)ⁿ`; the
//! Šidák correction chooses `α₁ = 1 − (1 − α)^(1/n)` so that the whole image
//! raises a false alarm with probability `α` only, and a channel fails when
//! `|z| > Φ⁻¹(1 − α₁/2)` (about 4.6 for n = 2,304 and α = 1 %).
//!
//! The central limit theorem is only approximate at `spp = 8` (a glass
//! pixel's Fresnel coin flip is two-valued; an edge pixel is a mixture), and
//! `v̂` is itself noisy (`K = 64` gives it a relative standard deviation of
//! `sqrt(2/(K−1)) ≈ 18 %`), so instead of demanding that every pixel pass we
//! pass the image when at least 99.5 % of its pixels pass (all three
//! channels); the family-wise α above is therefore the design level of the
//! per-channel threshold, not the false-alarm rate of the whole rule. A
//! real regression (a flipped normal, a wrong light pdf, a missing bounce)
//! moves hundreds of pixels by many standard deviations. A small bias
//! spread over every pixel can hide under the per-pixel threshold, so a
//! global statistic is checked too: the sum of the green channel's `z`
//! over the `m` noisy pixels, each weighted by its pixel's signal-to-noise
//! ratio `snr = μ̂ / √(v̂ (1 + 1/K))` (from the reference, so independent of
//! the render under test), `S = Σ snr·z / √(Σ snr²)` (each `z` clipped at
//! the per-pixel threshold, so that one firefly, already a failing pixel,
//! does not decide it), ≈ N(0, 1) under the hypothesis, must stay within
//! ±4. A uniform relative bias `δ` moves every `z` by `δ·snr`, so `S` by
//! `δ √(Σ snr²)`: `S` is the most powerful such sum against it, and it
//! detects `δ = (4 + 2.326) / √(Σ snr²)` with 99 % probability. Each test
//! prints that figure: the Whitted Cornell box 0.66 % (both backends: the
//! same samples; asserted ≤ 1 %), the path-traced one 4.8 % (asserted
//! ≤ 6 %: path tracing's noise at 8 samples; the path integrator's 1 %
//! test against an independent renderer is `tests/mitsuba_reference.rs`,
//! Cornell box included). The unweighted `Σ z / √m` this replaced moved by
//! about 1.1 under a 1 % bias (it detected 6 % with 99 % probability on
//! the Whitted box).
//!
//! Two cases: the Whitted Cornell box on both backends, and the path
//! integrator's Cornell box (`scenes/cornell_path.toml`) on the CPU, whose
//! fireflies need a looser pixel quota ([`MIN_PASS_PATH`]). Breaking the
//! path tracer on purpose by 7 % of its indirect light (each diffuse bounce
//! × 0.93) failed the former unweighted statistic (S = −5.15).
//!
//! Pixels with `v̂ = 0` (no noise: background, or light seen directly) must
//! match `μ̂` to a relative 1e-4.
//!
//! Regenerate the reference with `UPDATE_GOLDEN=1 cargo test --test
//! golden_stats` (it takes a few seconds of CPU); that run skips the CPU
//! z-test (the reference is then the CPU renderer's own) and says so, and
//! still tests the GPU against the new reference. A missing reference fails.

mod support;
use support::golden as util;

use kdray::image::Image;
use kdray::math::Vec3;
use util::*;

const W: u32 = 32;
const H: u32 = 24;
const SPP: u32 = 8;
/// Independent renders averaged into the reference.
const K: u32 = 64;
const REF_SEED0: u32 = 1000;
/// The test render's seed (not among the reference's).
const TEST_SEED: u32 = 3;
/// Family-wise false-alarm probability over all pixels and channels.
const ALPHA: f64 = 0.01;
/// Fraction of pixels that must pass.
const MIN_PASS: f64 = 0.995;
/// The same for the path integrator: fireflies (paths light → glass →
/// diffuse wall found by BSDF sampling, rare and bright: heavy tails that
/// 64 renders estimate poorly) fail a few pixels at any seed. Observed on
/// test seeds 3–9: 99.35–100 % pass (the worst, seed 6, 4 of 768 pixels
/// fail); 99 % allows 7. A real regression moves hundreds.
const MIN_PASS_PATH: f64 = 0.99;
/// Bound on the global bias statistic `S = Σ snr·z / √(Σ snr²)` over the
/// green channel of the noisy pixels (independent pixels: `S ≈ N(0, 1)`
/// under the hypothesis; `P(|S| > 4) ≈ 6e-5`). The per-pixel test alone
/// lets a small bias spread over the whole image through (each pixel moves
/// by a fraction of σ); `S` adds them up.
const MAX_BIAS_Z: f64 = 4.0;
/// The smallest uniform bias the Whitted and the path test must detect
/// with 99 % probability (see the module doc).
const MAX_DETECTABLE: f64 = 0.01;
const MAX_DETECTABLE_PATH: f64 = 0.06;

/// Complementary error function (Numerical Recipes `erfcc`, relative error
/// below 1.2e-7 everywhere).
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 { r } else { 2.0 - r }
}

/// The two-sided critical value: `z` with `P(|N(0,1)| > z) = p`, by
/// bisection on `erfc(z/√2) = p`.
fn two_sided_critical(p: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 40.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if erfc(mid / std::f64::consts::SQRT_2) > p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Šidák-corrected per-test level for `n` tests at family-wise level `alpha`.
fn sidak(alpha: f64, n: usize) -> f64 {
    // 1 − (1 − α)^(1/n), computed without cancellation.
    -((1.0 - alpha).ln() / n as f64).exp_m1()
}

/// The reference of `tag` (`stats_{tag}-{mean,var}.exr`) for `scene`.
fn reference(scene: &str, tag: &str) -> (Image, Image) {
    let (mean_path, var_path) = (
        golden_path(&format!("stats_{tag}-mean.exr")),
        golden_path(&format!("stats_{tag}-var.exr")),
    );
    if update_golden() {
        let mut sum = vec![glam::DVec3::ZERO; (W * H) as usize];
        let mut sum2 = sum.clone();
        for k in 0..K {
            let p = load(scene, W, H, SPP, REF_SEED0 + k);
            let out = kdray::cpu::render(&p, &p.scene.settings, None).unwrap();
            for (i, px) in out.image.pixels.iter().enumerate() {
                let d = px.as_dvec3();
                sum[i] += d;
                sum2[i] += d * d;
            }
        }
        let kf = K as f64;
        let mut mean = Image::new(W, H);
        let mut var = Image::new(W, H);
        for i in 0..sum.len() {
            let m = sum[i] / kf;
            mean.pixels[i] = m.as_vec3();
            // Unbiased sample variance of the K spp-sample means.
            var.pixels[i] = ((sum2[i] - sum[i] * m) / (kf - 1.0)).max(glam::DVec3::ZERO).as_vec3();
        }
        mean.save(&mean_path).unwrap();
        var.save(&var_path).unwrap();
        // A viewable copy of the converged reference (not used by the test).
        mean.save(&output_dir().join(format!("stats_{tag}-reference.png")))
            .unwrap();
    }
    (load_golden(&mean_path), load_golden(&var_path))
}

/// Runs the per-pixel z-test of `img` against the reference; returns the
/// fraction of pixels passing and the global bias statistic `S` (see
/// [`MAX_BIAS_Z`]), and writes a map of the failing pixels.
fn z_test(tag: &str, backend: &str, img: &Image, mean: &Image, var: &Image) -> (f64, f64, f64) {
    let n = (W * H * 3) as usize;
    let alpha1 = sidak(ALPHA, n);
    let z_crit = two_sided_critical(alpha1);
    let kf = K as f64;
    let mut fail_map = Image::new(W, H);
    let mut passed = 0usize;
    let mut worst = 0.0f64;
    let (mut z_sum, mut snr2, mut z_count) = (0.0f64, 0.0f64, 0usize);
    for i in 0..img.pixels.len() {
        let (x, m, v) = (img.pixels[i], mean.pixels[i], var.pixels[i]);
        let mut ok = true;
        for c in 0..3 {
            let (x, m, v) = (x[c] as f64, m[c] as f64, v[c] as f64);
            if v > 0.0 {
                let z = (x - m) / (v * (1.0 + 1.0 / kf)).sqrt();
                worst = worst.max(z.abs());
                if c == 1 {
                    // Clipped at the per-pixel threshold: one firefly (a
                    // rare bright path the K renders' variance barely saw;
                    // |z| up to 300 observed) is already a failing pixel
                    // and must not swamp the sum of the others.
                    // Weighted by the pixel's signal-to-noise ratio μ/σ
                    // (from the reference: independent of this render).
                    let snr = m.abs() / (v * (1.0 + 1.0 / kf)).sqrt();
                    z_sum += snr * z.clamp(-z_crit, z_crit);
                    snr2 += snr * snr;
                    z_count += 1;
                }
                ok &= z.abs() <= z_crit;
            } else {
                ok &= (x - m).abs() <= 1e-4 * m.abs().max(1.0);
            }
        }
        if ok {
            passed += 1;
        } else {
            fail_map.pixels[i] = Vec3::new(1.0, 0.0, 0.0);
        }
    }
    let dir = output_dir();
    img.save(&dir.join(format!("stats_{tag}-{backend}-actual.png")))
        .unwrap();
    fail_map
        .save(&dir.join(format!("stats_{tag}-{backend}-failing.png")))
        .unwrap();
    let frac = passed as f64 / img.pixels.len() as f64;
    let bias = z_sum / snr2.max(1e-300).sqrt();
    let detect = support::stats::detectable(MAX_BIAS_Z, 1.0) / snr2.sqrt();
    eprintln!(
        "stats_{tag} {backend}: {:.2} % of pixels pass (Šidák α₁ = {alpha1:.2e}, |z| ≤ {z_crit:.3}; worst |z| {worst:.2}); \
         bias S = {bias:.2} over {z_count} pixels (detects a uniform bias of {:.2} % with 99 % probability)",
        100.0 * frac,
        100.0 * detect
    );
    (frac, bias, detect)
}

#[test]
fn critical_values_are_right() {
    // Φ⁻¹(0.975) = 1.959964, Φ⁻¹(0.9995) = 3.290527.
    assert!((two_sided_critical(0.05) - 1.959_964).abs() < 1e-5);
    assert!((two_sided_critical(0.001) - 3.290_527).abs() < 1e-5);
    // Šidák: n tests at α₁ give family-wise α back.
    let a1 = sidak(0.01, 2304);
    assert!((1.0 - (1.0 - a1).powi(2304) - 0.01).abs() < 1e-12);
}

#[test]
fn cornell_low_spp_is_a_sample_of_the_reference() {
    let (mean, var) = reference("cornell.toml", "cornell");
    let p = load("cornell.toml", W, H, SPP, TEST_SEED);
    let settings = p.scene.settings.clone();
    // With UPDATE_GOLDEN=1 the reference was just made by this CPU renderer:
    // testing the CPU against it would test the renderer against itself.
    let cpu_result = if update_golden() {
        eprintln!(
            "stats_cornell: UPDATE_GOLDEN=1: wrote the reference; the CPU z-test is skipped (the reference is this \
             renderer's own), the GPU is tested against the new reference"
        );
        None
    } else {
        let cpu = kdray::cpu::render(&p, &settings, None).unwrap();
        Some(z_test("cornell", "cpu", &cpu.image, &mean, &var))
    };

    let ctx = context();
    let mut renderer = kdray::gpu::GpuRenderer::new(&ctx, &p).unwrap_or_else(|e| panic!("{e:#}"));
    let gpu = renderer
        .render(&settings, &|_, _| {})
        .unwrap_or_else(|e| panic!("{e:#}"));
    let (gpu_frac, gpu_bias, gpu_detect) = z_test("cornell", "gpu", &gpu.image, &mean, &var);

    let dir = output_dir().display().to_string();
    if let Some((cpu_frac, cpu_bias, cpu_detect)) = cpu_result {
        assert!(
            cpu_frac >= MIN_PASS,
            "CPU: only {:.2} % pass (failing pixels: {dir})",
            100.0 * cpu_frac
        );
        assert!(cpu_bias.abs() <= MAX_BIAS_Z, "CPU: global bias S = {cpu_bias:.2}");
        assert!(cpu_detect <= MAX_DETECTABLE, "CPU: detects only {cpu_detect}");
    }
    assert!(
        gpu_frac >= MIN_PASS,
        "GPU: only {:.2} % pass (failing pixels: {dir})",
        100.0 * gpu_frac
    );
    assert!(gpu_bias.abs() <= MAX_BIAS_Z, "GPU: global bias S = {gpu_bias:.2}");
    assert!(gpu_detect <= MAX_DETECTABLE, "GPU: detects only {gpu_detect}");
}

/// The path integrator (CPU) on the Cornell box (an area light, a glass
/// sphere, indirect light; `scenes/cornell_path.toml`) against its
/// own 512-sample statistical reference: a regression test of the path
/// tracer's distribution (its agreement with an independent renderer is
/// `docs/bench/mitsuba.md`). On the CPU; the GPU agrees with it to rounding
/// (tests/gpu_path.rs).
#[test]
fn cornell_path_low_spp_is_a_sample_of_the_reference() {
    let (mean, var) = reference("cornell_path.toml", "cornell_path");
    if update_golden() {
        eprintln!("stats_cornell_path: UPDATE_GOLDEN=1: wrote the reference; the z-test is skipped");
        return;
    }
    let p = load("cornell_path.toml", W, H, SPP, TEST_SEED);
    assert_eq!(p.scene.settings.integrator, kdray::scene::Integrator::Path);
    let cpu = kdray::cpu::render(&p, &p.scene.settings, None).unwrap();
    let (frac, bias, detect) = z_test("cornell_path", "cpu", &cpu.image, &mean, &var);
    let dir = output_dir().display().to_string();
    assert!(
        frac >= MIN_PASS_PATH,
        "CPU path: only {:.2} % pass (failing pixels: {dir})",
        100.0 * frac
    );
    assert!(bias.abs() <= MAX_BIAS_Z, "CPU path: global bias S = {bias:.2}");
    assert!(detect <= MAX_DETECTABLE_PATH, "CPU path: detects only {detect}");
}
