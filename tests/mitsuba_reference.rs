//! kdray's path integrator against an independent renderer: Mitsuba 3's
//! renders of four small scenes (`tests/data/mitsuba/*.toml`: the Cornell
//! box, a glass sphere under a sky and an area light, emissive meshes,
//! spheres and a point light, an environment map), made by
//! `scripts/mitsuba_references.py` at 16 × 1024 samples per pixel and
//! stored as the per-pixel mean and the variance of that mean
//! (`NAME-mean.exr`, `NAME-var.exr`; version, variant, seeds and command in
//! `references.json`). Every test here renders one scene file on one
//! backend exactly as Mitsuba rendered it (same file: camera, box pixel
//! filter, depth) and compares per pixel. Unlike the goldens, which kdray
//! made itself, these catch an error that both backends share.
//!
//! ## The statistics
//!
//! kdray renders [`SPP`] samples per pixel as [`K`] replicas
//! (`support::stats`): per pixel `i` and channel, the mean `x_i` and the
//! variance of that mean, from the replicas. The reference gives `m_i` and
//! its variance `v_i` (from Mitsuba's 16 replicas of 1,024 samples). Both
//! are independent estimates of the same pixel integral, so
//! `d_i = x_i − m_i` has mean 0 and variance `u_i + v_i`, where `u_i` is
//! kdray's variance: the replicas' estimate, but at least Mitsuba's
//! variance of one sample over kdray's sample count. Both renderers sample
//! a pixel alike (uniform jitter, next events and BSDF sampling by MIS),
//! and 64 samples underestimate a pixel's variance when a rare kind of
//! sample carries much of its value (a texel a mirror shows one sample in
//! twenty, light found through a distant bright patch): Mitsuba's 16,384
//! see those. (Without that floor the emissive scene failed 1.5 % of its
//! pixels, all dark ones whose 64 samples had missed half their light.)
//!
//! 1. **A uniform bias** (every light 1 % dimmer, a pdf 2 % high) moves
//!    every pixel by the same fraction `δ`: `E[d_i] = δ·μ_i`. Per channel
//!    the statistic is the weighted sum
//!    `T = Σ w_i d_i / √(Σ w_i² (u_i + v_i))`, ≈ N(0, 1) when kdray agrees
//!    with Mitsuba, with `E[T] = δ · Σ w_i μ_i / √(Σ w_i² (u_i + v_i))`
//!    under the bias. The weights `w_i = m_i / max(v_i, (10⁻³ m_i)²)`
//!    (the likelihood-ratio weights `μ/σ²`, with Mitsuba's variance
//!    standing in for kdray's, capped where Mitsuba's pixel is noiseless)
//!    come from the reference only, so they are independent of the render
//!    under test and `T` stays unbiased. The test fails at `|T| > 4`
//!    ([`Z_BIAS`]; a false alarm with probability 6e-5 per channel), so it
//!    detects a bias `δ ≥ (4 + 2.326) · √(Σ w²(u + v)) / Σ w m` with 99 %
//!    probability: each test computes this figure from its own variances,
//!    prints it, and fails unless it is at most 1 % in every channel
//!    ([`MAX_DETECTABLE`]). Observed (the GPU's figures are the CPU's: the
//!    same samples, to rounding): Cornell box 0.58–0.64 %, glass sphere
//!    0.60–0.70 %, emissive 0.64–0.94 %, environment map 0.62–0.72 % over
//!    the three channels; `|T|` at most 1.2 on every scene.
//! 2. **A local error** (a wrong texel, a missing caustic) moves some pixels
//!    by many standard errors: per pixel and channel
//!    `z_i = d_i / √(u_i + v_i)` against the Šidák threshold for
//!    `3 × pixels` tests at family-wise level 1 % (≈ 4.6 for 4,096
//!    pixels); a pixel fails when any channel does, and at least
//!    [`MIN_PASS`] of the pixels must pass (a variance from 16 replicas has
//!    15 degrees of freedom, so `z` has a Student-t tail: a few pixels fail
//!    by chance; observed 99.9–100 %). A pixel biased by `4.6 + 2.3` of its
//!    standard errors fails with 99 % probability; a map of the failing
//!    pixels is written to `target/tmp/mitsuba-reference/`.
//!
//! The image is linear in emission (light choice by relative power and
//! Russian roulette on the throughput do not depend on it), so a render
//! with every emitter 1 % dimmer is this render × 0.99 at the same seed:
//! every test also checks that its own render scaled by 0.99 fails the
//! bias test ([`PixelStats::scaled`]), and `scripts/mutations.py` makes the
//! same break in the code (`docs/mutations.md`: caught on both backends).

mod support;
use support::stats::*;

use glam::DVec3;
use kdray::cpu::Strategy;
use kdray::image::Image;
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene};
use std::path::{Path, PathBuf};

/// Samples per pixel of kdray's render, in [`K`] replicas.
const SPP: u32 = 64;
/// Replicas (independent sample ranges) the per-pixel variance comes from.
const K: u32 = 16;
/// Threshold of the bias statistic `T` (two-sided, per channel).
const Z_BIAS: f64 = 4.0;
/// Family-wise level of the per-pixel z-test.
const ALPHA: f64 = 0.01;
/// Fraction of pixels that must pass the per-pixel test.
const MIN_PASS: f64 = 0.99;
/// The smallest uniform bias each test must detect with 99 % probability.
const MAX_DETECTABLE: f64 = 0.01;
/// Relative floor of a pixel's standard error: pixels that neither
/// renderer sees noise in (the light seen directly) must agree to f32
/// rounding and the translation's exactness, not to zero.
const REL_FLOOR: f64 = 1e-4;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/mitsuba")
        .join(name)
}

/// Mitsuba's mean and variance-of-the-mean images, and its sample count.
struct Reference {
    mean: Vec<DVec3>,
    var: Vec<DVec3>,
    spp: u32,
}

/// The scene `NAME.toml` at [`SPP`] samples, and its reference.
fn load(name: &str) -> (PreparedScene, Reference) {
    let loaded = kdray::scene::load_scene(&data(&format!("{name}.toml"))).unwrap_or_else(|e| panic!("{e}"));
    assert!(loaded.warnings.is_empty(), "{name}: {:?}", loaded.warnings);
    let mut scene = loaded.scene;
    scene.settings.spp = SPP;
    let read = |suffix: &str| {
        let p = data(&format!("{name}-{suffix}.exr"));
        let img = Image::load(&p).unwrap_or_else(|e| panic!("{e:#} (scripts/mitsuba_references.py writes it)"));
        assert_eq!(
            (img.width, img.height),
            (scene.settings.width, scene.settings.height),
            "{}: not the scene's size",
            p.display()
        );
        img.pixels.iter().map(|p| p.as_dvec3()).collect::<Vec<_>>()
    };
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data("references.json")).unwrap()).unwrap();
    let spp = meta["scenes"][name]["spp"]
        .as_u64()
        .unwrap_or_else(|| panic!("references.json: no spp for {name}")) as u32;
    let reference = Reference {
        mean: read("mean"),
        var: read("var"),
        spp,
    };
    (PreparedScene::new(scene, AccelKind::Kd), reference)
}

/// The two tests' figures for one render.
#[derive(Debug)]
struct Outcome {
    /// The bias statistic per channel.
    t: DVec3,
    /// The smallest uniform relative bias detected with 99 % probability,
    /// per channel.
    detectable: DVec3,
    /// Fraction of pixels passing the per-pixel test.
    pass: f64,
    worst_z: f64,
}

fn compare(k: &PixelStats, r: &Reference, fail_map: Option<&Path>) -> Outcome {
    let n = k.mean.len();
    // Mitsuba's variance of one sample, scaled to kdray's sample count.
    let to_kdray = r.spp as f64 / SPP as f64;
    let z_crit = two_sided_critical(sidak(ALPHA, 3 * n));
    let (mut num, mut den, mut wm) = (DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
    let (mut passed, mut worst) = (0usize, 0.0f64);
    let mut map = Image::new(k.width, k.height);
    for i in 0..n {
        let (x, u, m, v) = (k.mean[i], k.var[i], r.mean[i], r.var[i]);
        let mut ok = true;
        for c in 0..3 {
            let floor = (REL_FLOOR * m[c].abs()).powi(2) + 1e-12;
            let var = u[c].max(v[c] * to_kdray) + v[c] + floor;
            let z = (x[c] - m[c]) / var.sqrt();
            worst = worst.max(z.abs());
            ok &= z.abs() <= z_crit;
            let w = m[c] / v[c].max((1e-3 * m[c]).powi(2)).max(1e-12);
            num[c] += w * (x[c] - m[c]);
            den[c] += w * w * var;
            wm[c] += w * m[c];
        }
        if ok {
            passed += 1;
        } else {
            map.pixels[i] = Vec3::new(1.0, 0.0, 0.0);
        }
    }
    if let Some(p) = fail_map {
        map.save(p).unwrap();
    }
    let se = DVec3::new(den.x.sqrt(), den.y.sqrt(), den.z.sqrt());
    Outcome {
        t: num / se,
        detectable: DVec3::new(
            detectable(Z_BIAS, se.x) / wm.x,
            detectable(Z_BIAS, se.y) / wm.y,
            detectable(Z_BIAS, se.z) / wm.z,
        ),
        pass: passed as f64 / n as f64,
        worst_z: worst,
    }
}

fn fails_bias(o: &Outcome) -> bool {
    o.t.abs().max_element() > Z_BIAS
}

/// Renders `name` on `backend` and runs both tests, and the bias test on
/// the render scaled by 0.99 (which must fail).
fn check(name: &str, backend: &str) {
    let (prepared, reference) = load(name);
    let stats = match backend {
        "cpu" => cpu_replicas(&prepared, K, Strategy::Mis),
        _ => gpu_replicas(&support::context(), &prepared, K),
    };
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("mitsuba-reference");
    std::fs::create_dir_all(&dir).unwrap();
    stats.image().save(&dir.join(format!("{name}-{backend}.exr"))).unwrap();
    let map = dir.join(format!("{name}-{backend}-failing.png"));
    let o = compare(&stats, &reference, Some(&map));
    let dim = compare(&stats.scaled(0.99), &reference, None);
    eprintln!(
        "{name} {backend}: T = {:.2?} (|T| ≤ {Z_BIAS}); detects a uniform bias of {:.2?} % with 99 % probability; \
         {:.2} % of pixels pass (worst |z| {:.1}); × 0.99: T = {:.2?}",
        o.t.to_array(),
        (o.detectable * 100.0).to_array(),
        100.0 * o.pass,
        o.worst_z,
        dim.t.to_array()
    );
    assert!(
        o.detectable.max_element() <= MAX_DETECTABLE,
        "{name} {backend}: too noisy to detect a 1 % bias: {:?}",
        o.detectable
    );
    assert!(
        !fails_bias(&o),
        "{name} {backend}: biased against Mitsuba: T = {:?} (|T| ≤ {Z_BIAS})",
        o.t
    );
    assert!(
        o.pass >= MIN_PASS,
        "{name} {backend}: only {:.2} % of pixels agree with Mitsuba (failing pixels: {})",
        100.0 * o.pass,
        map.display()
    );
    assert!(
        fails_bias(&dim),
        "{name} {backend}: a 1 % dimmer render passes: T = {:?}",
        dim.t
    );
}

#[test]
fn cornell_box_cpu() {
    check("cornell", "cpu");
}

#[test]
fn cornell_box_gpu() {
    check("cornell", "gpu");
}

#[test]
fn glass_sphere_cpu() {
    check("glass", "cpu");
}

#[test]
fn glass_sphere_gpu() {
    check("glass", "gpu");
}

#[test]
fn emissive_mesh_sphere_and_point_light_cpu() {
    check("emissive", "cpu");
}

#[test]
fn emissive_mesh_sphere_and_point_light_gpu() {
    check("emissive", "gpu");
}

#[test]
fn environment_map_cpu() {
    check("envmap", "cpu");
}

#[test]
fn environment_map_gpu() {
    check("envmap", "gpu");
}
