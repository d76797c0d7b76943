//! Statistics of noisy renders, shared by every statistical test: error bars
//! from independent replicas (never from the spread across pixels, which
//! counts an image's contrast as noise), normal quantiles, and the power of
//! a test (the smallest bias it detects with 99 % probability).
//!
//! ## Replicas
//!
//! A render of `spp` samples is split into `k` disjoint sample ranges
//! (`Region::samples`), each rendered alone: a sample's random numbers
//! depend only on (pixel, sample index, seed), so the `k` images are
//! independent replicas of a `spp / k`-sample render, and their mean is
//! the `spp`-sample render itself. Per pixel and channel, their unbiased
//! sample variance divided by `k` estimates the variance of that mean
//! ([`PixelStats::var`]). Pixels are independent of each other too (their
//! random numbers differ), so the variance of a sum over pixels is the sum
//! of the pixels' variances: [`PixelStats::image_mean`].
//!
//! ## Power
//!
//! A two-sided test that fails when `|z| > c` detects a shift of the mean by
//! `Δ` standard errors with probability `Φ(Δ − c) + Φ(−Δ − c) ≥ Φ(Δ − c)`,
//! which is 99 % at `Δ = c + Φ⁻¹(0.99) = c + 2.326` ([`detectable`]).
#![allow(dead_code)]

use glam::DVec3;
use kdray::cpu::Strategy;
use kdray::image::Image;
use kdray::render::{PreparedScene, Region, RenderJob, Renderer};

/// `Φ⁻¹(0.99)`: a shift this many standard errors past a test's threshold
/// is detected with probability 99 %.
pub const Z_POWER_99: f64 = 2.326_347_874_040_841;

/// Complementary error function (Numerical Recipes `erfcc`, relative error
/// below 1.2e-7 everywhere).
pub fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    // Horner's rule over the coefficients of t^1..t^9 (as a loop: the
    // nested expression took rustfmt tens of seconds).
    const C: [f64; 9] = [
        1.000_023_68,
        0.374_091_96,
        0.096_784_18,
        -0.186_288_06,
        0.278_868_07,
        -1.135_203_98,
        1.488_515_87,
        -0.822_152_23,
        0.170_872_77,
    ];
    let poly = C.iter().rev().fold(0.0, |acc, &c| c + t * acc);
    let r = t * (-z * z - 1.265_512_23 + t * poly).exp();
    if x >= 0.0 { r } else { 2.0 - r }
}

/// The standard normal distribution function `Φ(x)`.
pub fn phi(x: f64) -> f64 {
    0.5 * erfc(-x / std::f64::consts::SQRT_2)
}

/// The two-sided critical value: `z` with `P(|N(0,1)| > z) = p`, by
/// bisection on `erfc(z/√2) = p`.
pub fn two_sided_critical(p: f64) -> f64 {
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
pub fn sidak(alpha: f64, n: usize) -> f64 {
    // 1 − (1 − α)^(1/n), computed without cancellation.
    -((1.0 - alpha).ln() / n as f64).exp_m1()
}

/// The smallest shift of a test statistic, in units of its standard error
/// `se`, that a two-sided test with threshold `z_crit` detects with 99 %
/// probability: `(z_crit + 2.326) · se`.
pub fn detectable(z_crit: f64, se: f64) -> f64 {
    (z_crit + Z_POWER_99) * se
}

/// Per pixel and channel, the mean of `replicas` independent renders and
/// the variance of that mean (estimated from the replicas).
#[derive(Clone, Debug)]
pub struct PixelStats {
    pub width: u32,
    pub height: u32,
    pub replicas: u32,
    pub mean: Vec<DVec3>,
    /// Variance of `mean` (the replicas' unbiased sample variance / `replicas`).
    pub var: Vec<DVec3>,
}

impl PixelStats {
    /// The statistics of independent, equally sampled `images` (at least 2).
    pub fn of_replicas(images: &[Image]) -> PixelStats {
        let k = images.len();
        assert!(k >= 2, "variance needs at least two replicas");
        let (w, h) = (images[0].width, images[0].height);
        let n = images[0].pixels.len();
        let mut mean = vec![DVec3::ZERO; n];
        let mut var = vec![DVec3::ZERO; n];
        for img in images {
            assert_eq!((img.width, img.height), (w, h));
            assert_eq!(img.non_finite_count(), 0, "a replica has NaN or infinite pixels");
            for (m, p) in mean.iter_mut().zip(&img.pixels) {
                *m += p.as_dvec3() / k as f64;
            }
        }
        for img in images {
            for ((v, m), p) in var.iter_mut().zip(&mean).zip(&img.pixels) {
                let d = p.as_dvec3() - *m;
                *v += d * d / ((k - 1) as f64 * k as f64);
            }
        }
        PixelStats {
            width: w,
            height: h,
            replicas: k as u32,
            mean,
            var,
        }
    }

    /// The mean image (f32).
    pub fn image(&self) -> Image {
        Image {
            width: self.width,
            height: self.height,
            pixels: self.mean.iter().map(|m| m.as_vec3()).collect(),
        }
    }

    /// The mean over all pixels per channel and its standard error: pixels
    /// are independent, so `Var(Σ x_i / n) = Σ Var(x_i) / n²`.
    pub fn image_mean(&self) -> (DVec3, DVec3) {
        let n = self.mean.len() as f64;
        let m = self.mean.iter().sum::<DVec3>() / n;
        let v = self.var.iter().sum::<DVec3>() / (n * n);
        (m, DVec3::new(v.x.sqrt(), v.y.sqrt(), v.z.sqrt()))
    }

    /// The statistics of the sum of this render and an independent one
    /// (means and variances add).
    pub fn plus(&self, o: &PixelStats) -> PixelStats {
        assert_eq!((self.width, self.height), (o.width, o.height));
        PixelStats {
            mean: self.mean.iter().zip(&o.mean).map(|(a, b)| *a + *b).collect(),
            var: self.var.iter().zip(&o.var).map(|(a, b)| *a + *b).collect(),
            replicas: self.replicas.min(o.replicas),
            ..self.clone()
        }
    }

    /// Every pixel times `s`: the statistics a render with every emitter
    /// scaled by `s` would have at the same seed (the path integrator's
    /// image is linear in emission: light choice by relative power and
    /// Russian roulette on the throughput do not depend on its scale), to
    /// show a test failing on a uniform bias without rendering again.
    pub fn scaled(&self, s: f64) -> PixelStats {
        PixelStats {
            mean: self.mean.iter().map(|m| *m * s).collect(),
            var: self.var.iter().map(|v| *v * (s * s)).collect(),
            ..self.clone()
        }
    }
}

/// `k` replicas of `prepared`'s render (`settings.spp` samples split into
/// `k` equal ranges) by `render(samples)`.
pub fn replicas(prepared: &PreparedScene, k: u32, mut render: impl FnMut(Region) -> Image) -> PixelStats {
    let s = &prepared.scene.settings;
    assert!(
        k >= 2 && s.spp.is_multiple_of(k),
        "{} spp do not split into {k} replicas",
        s.spp
    );
    let per = s.spp / k;
    let images: Vec<Image> = (0..k)
        .map(|r| {
            render(Region {
                samples: r * per..(r + 1) * per,
                ..Region::full(s)
            })
        })
        .collect();
    PixelStats::of_replicas(&images)
}

/// [`replicas`] on the CPU with `strategy`.
pub fn cpu_replicas(prepared: &PreparedScene, k: u32, strategy: Strategy) -> PixelStats {
    let s = prepared.scene.settings.clone();
    let mut cpu = kdray::cpu::CpuRenderer {
        strategy,
        ..Default::default()
    };
    replicas(prepared, k, |region| {
        Renderer::render_region(
            &mut cpu,
            RenderJob {
                prepared,
                settings: &s,
                region: &region,
                progress: &|_, _| {},
                cancel: None,
            },
        )
        .unwrap_or_else(|e| panic!("{e:#}"))
        .image
    })
}

/// [`replicas`] on the GPU (`ctx`); the renderer is opened once.
pub fn gpu_replicas(ctx: &kdray::gpu::GpuContext, prepared: &PreparedScene, k: u32) -> PixelStats {
    let s = prepared.scene.settings.clone();
    let mut gpu = kdray::gpu::GpuRenderer::new(ctx, prepared).unwrap_or_else(|e| panic!("{e:#}"));
    replicas(prepared, k, |region| {
        Renderer::render_region(
            &mut gpu,
            RenderJob {
                prepared,
                settings: &s,
                region: &region,
                progress: &|_, _| {},
                cancel: None,
            },
        )
        .unwrap_or_else(|e| panic!("{e:#}"))
        .image
    })
}

/// Estimates of one scalar (mean, standard error) by several strategies
/// agree pairwise: `|a − b| / √(se_a² + se_b²) < 4` (a false alarm about
/// once in 16,000 pairs for Gaussian errors). Returns, and prints, the
/// test's power: the smallest difference between two strategies, relative
/// to their mean, that it detects with 99 % probability (the largest over
/// the pairs), which must not exceed `max_detectable` (the test is sized
/// to catch that).
pub fn means_agree<S: std::fmt::Debug>(strategies: &[S], stats: &[(f64, f64)], max_detectable: f64) -> f64 {
    const Z: f64 = 4.0;
    let mut worst = 0.0f64;
    for i in 0..stats.len() {
        for j in i + 1..stats.len() {
            let ((mi, ei), (mj, ej)) = (stats[i], stats[j]);
            let se = (ei * ei + ej * ej).sqrt();
            let z = (mi - mj).abs() / se;
            let rel = detectable(Z, se) / (0.5 * (mi + mj)).abs();
            worst = worst.max(rel);
            eprintln!(
                "{:?} {mi:.6} ± {ei:.6} vs {:?} {mj:.6} ± {ej:.6}: z = {z:.2}; detects {:.2} % with 99 % probability",
                strategies[i],
                strategies[j],
                100.0 * rel
            );
            assert!(
                z < Z,
                "{:?} vs {:?}: {mi} vs {mj} (z = {z:.1})",
                strategies[i],
                strategies[j]
            );
        }
    }
    assert!(
        worst <= max_detectable,
        "too few samples: the test detects only {:.2} % (sized for {:.2} %)",
        100.0 * worst,
        100.0 * max_detectable
    );
    worst
}

/// One render of a strategy for [`strategies_agree`]: its statistics and
/// samples per pixel.
pub struct Run {
    pub stats: PixelStats,
    pub spp: u32,
}

/// Per-pixel weights for comparing the renders of `mains` of one image by
/// [`strategies_agree`], from independent `pilots` (renders of the same
/// strategies with other seeds, so that the weights do not depend on the
/// data they weigh): `w_i = μ_i / Σ_s σ²_s,i / n_s`, the likelihood-ratio
/// weights against a uniform relative bias (`μ` the pilots' mean, `σ²_s`
/// strategy `s`'s variance of one sample, `n_s` the samples of its main
/// render), capped at the weight of a relative standard error of 10⁻³. A
/// pixel no pilot sees noise in gets no weight: strategies of one
/// integrator coincide there (the sky seen directly), so it holds no
/// evidence about them.
pub fn pilot_weights(pilots: &[Run], mains: &[Run], channel: usize) -> Vec<f64> {
    let n = pilots[0].stats.mean.len();
    (0..n)
        .map(|i| {
            let mu = pilots.iter().map(|p| p.stats.mean[i][channel]).sum::<f64>() / pilots.len() as f64;
            let var: f64 = pilots
                .iter()
                .zip(mains)
                .map(|(p, m)| p.stats.var[i][channel] * p.spp as f64 / m.spp as f64)
                .sum();
            if var > 0.0 {
                mu / var.max((1e-3 * mu).powi(2))
            } else {
                0.0
            }
        })
        .collect()
}

/// Renders of one image by several strategies agree pixel by pixel in the
/// weighted sense: for every pair `(a, b)`,
/// `T = Σ w_i (a_i − b_i) / √(Σ w_i² (u_a,i + u_b,i))` (`u` the variance of
/// a pixel's mean, from its replicas; `w` from [`pilot_weights`]) must stay
/// below 4. Under a uniform relative difference `δ` between the two,
/// `E[T] = δ Σ w_i μ_i / √(…)`, so the pair detects
/// `δ = (4 + 2.326) · √(Σ w²(u_a + u_b)) / Σ w μ` with 99 % probability: the
/// largest such figure over the pairs is returned and printed, and must not
/// exceed `max_detectable`.
pub fn strategies_agree<S: std::fmt::Debug>(
    strategies: &[S],
    mains: &[Run],
    weights: &[f64],
    channel: usize,
    max_detectable: f64,
) -> f64 {
    const Z: f64 = 4.0;
    let mut worst = 0.0f64;
    for i in 0..mains.len() {
        for j in i + 1..mains.len() {
            let (a, b) = (&mains[i].stats, &mains[j].stats);
            let (mut num, mut den, mut wm) = (0.0, 0.0, 0.0);
            for (p, &w) in weights.iter().enumerate() {
                num += w * (a.mean[p][channel] - b.mean[p][channel]);
                den += w * w * (a.var[p][channel] + b.var[p][channel]);
                wm += w * 0.5 * (a.mean[p][channel] + b.mean[p][channel]);
            }
            let t = num / den.sqrt();
            let rel = detectable(Z, den.sqrt()) / wm.abs();
            worst = worst.max(rel);
            eprintln!(
                "{:?} vs {:?}: weighted T = {t:.2}; detects a uniform difference of {:.2} % with 99 % probability",
                strategies[i],
                strategies[j],
                100.0 * rel
            );
            assert!(t.abs() < Z, "{:?} vs {:?}: T = {t:.2}", strategies[i], strategies[j]);
        }
    }
    assert!(
        worst <= max_detectable,
        "too few samples: the test detects only {:.2} % (sized for {:.2} %)",
        100.0 * worst,
        100.0 * max_detectable
    );
    worst
}
