//! Golden-image regression suite: every scene of `scenes/` rendered small, at
//! a fixed seed, by the deterministic CPU reference and by the GPU kernel
//! (lavapipe in CI), compared with a stored golden image under
//! `tests/golden/`.
//!
//! * Goldens are made by the CPU reference. The CPU render must reproduce its
//!   golden to 8-bit rounding; the GPU render must agree with it to f32
//!   rounding (and the rare path that rounding sends another way), measured
//!   by counting the pixels one 8-bit code off and more than one code off,
//!   and with FLIP. Thresholds, at the level observed and with their
//!   margins, are declared at `CPU_EXACT` and `GPU_AGREE`.
//! * Every run writes `NAME-{cpu,gpu}-actual.png` and
//!   `NAME-{cpu,gpu}-difference.png` (FLIP error map, magma false colour)
//!   under `target/tmp/golden-output/` so a failure can be looked at.
//! * Goldens are (re)written only with `UPDATE_GOLDEN=1 cargo test --test
//!   golden`; that run skips the CPU comparison (it would compare the render
//!   with what it just wrote) and says so. A missing golden fails the test;
//!   it is never silently written.
//! * GPU tests fail, never skip, when there is no adapter.
//!
//! The statistical test of noisy renders (a per-pixel z-test against a
//! high-spp reference mean and variance) is in `tests/golden_stats.rs`.

mod support;
use support::golden as util;
// For its GPU-vs-CPU agreement criterion only (`agreement`).
use support::gpu_scenes;

use util::*;

/// What a render may differ from its golden by. The goldens are 8-bit PNGs,
/// so the comparison is on 8-bit sRGB codes, pixel by pixel: a pixel may
/// differ by one code (an f32 difference far below a code can still cross
/// a rounding boundary), a very few by more (a path that rounding sent
/// another way); FLIP catches what the counts do not weigh.
#[derive(Clone, Copy, Debug)]
struct Limits {
    /// Fraction of the pixels that may differ by exactly one code in some
    /// channel (and by no more in any).
    one_code: f64,
    /// Pixels that may differ by more than one code: this fraction of the
    /// image, at least one.
    outliers: f64,
    flip_mean: f64,
}

/// FLIP mean allowed on top of the counts: what the allowed outliers and
/// one-code pixels may add, not more. Measured by perturbing goldens (the
/// dragknob, cornell and glass PNGs): one pixel raised by 0.25 adds 3.4e-4
/// to 4.7e-4 to the FLIP mean, one pixel one code off 1e-4 (dragknob on
/// the GPU), so 0.1 % outliers and 0.5 % one-code pixels reach ≈ 4e-3.
const FLIP_MEAN_OF_ALLOWED: f64 = 5e-3;

/// The CPU renderer is deterministic: observed, every golden is reproduced
/// exactly (0 differing pixels, EXR identical). What could legitimately
/// change is another platform's libm rounding a `powf` or `tan` one ulp
/// differently (~1e-7 relative), which moves a channel across an 8-bit
/// rounding boundary only when it lies within ~1e-7 of one, and rarely a
/// path that such a rounding sends another way: the GPU, whose
/// transcendentals differ by more than that, moves 1 pixel in 4,800 (see
/// [`GPU_AGREE`]). The limits are those of the GPU, ≥ 20× that: far below
/// what a shading bug does to the pixels of its material (a reflectance
/// off by 1 % moves midtones by ≥ 1 code, an 11 % one by several).
const CPU_EXACT: Limits = Limits {
    one_code: 0.005,
    outliers: 0.001,
    flip_mean: FLIP_MEAN_OF_ALLOWED,
};

/// GPU vs CPU golden at equal seed: f32 rounding (FMA contraction, the
/// GPU's `pow`/`sqrt`/`inverseSqrt`, a few ulp) and the rare path that a
/// rounding difference sends another way (a glass Fresnel choice, a shadow
/// ray grazing an edge). Observed on lavapipe (Mesa 22.3.6): 8 of the 10
/// goldens identical; dragknob 1 pixel of 4,800 one code off (FLIP mean
/// 1e-4, p99 1.2e-3), many_lights 1 of 6,912 (FLIP mean 1.4e-5); no pixel
/// more than one code off, equal ray counts (no path went another way);
/// cornell's EXR within 1.8e-7 relative RMSE. Limits: one-code pixels
/// 0.5 % (24× the worst observed, 0.02 %), outliers 0.1 % (at least one: a
/// few paths sent another way on another adapter; none on lavapipe), and
/// the FLIP those may add ([`FLIP_MEAN_OF_ALLOWED`]). (Issue 17: under the
/// old limits, FLIP mean 0.01, p99 0.15, RMSE 0.02, simulated shading bugs
/// passed.)
const GPU_AGREE: Limits = Limits {
    one_code: 0.005,
    outliers: 0.001,
    flip_mean: FLIP_MEAN_OF_ALLOWED,
};

/// Renders `scene` (a file of `scenes/`) at `w×h`, `spp`, seed 1 on both
/// backends and checks both against `tests/golden/NAME.png` (and
/// `NAME.exr` when `exr`, for scenes whose radiance exceeds 1 where the
/// clamped PNG hides errors).
///
/// With `UPDATE_GOLDEN=1` the CPU render is written as the golden and its
/// comparison with it (itself) is skipped, saying so; the GPU render is
/// still checked against the new golden.
fn golden(name: &str, scene: &str, (w, h, spp): (u32, u32, u32), exr: bool, cpu: Limits, gpu: Limits) {
    let prepared = load(scene, w, h, spp, 1);
    let settings = prepared.scene.settings.clone();
    let c = kdray::cpu::render(&prepared, &settings, None).unwrap();
    eprintln!("{name}: cpu {:.0} ms", c.render_ms);
    assert_eq!(c.image.non_finite_count(), 0, "{name}: NaN/Inf pixels on the CPU");

    let png = golden_path(&format!("{name}.png"));
    let exr_path = golden_path(&format!("{name}.exr"));
    let golden_png;
    let golden_exr;
    if update_golden() {
        c.image.save(&png).unwrap();
        if exr {
            c.image.save(&exr_path).unwrap();
        }
        eprintln!(
            "{name}: UPDATE_GOLDEN=1: wrote {}{}; the CPU comparison is skipped (it would compare the \
             render with itself); the GPU is checked against the new golden",
            png.display(),
            if exr { " and the EXR" } else { "" }
        );
        golden_png = load_golden(&png);
        golden_exr = exr.then(|| load_golden(&exr_path));
    } else {
        golden_png = load_golden(&png);
        check(name, "cpu", &quantize(&c.image), &golden_png, cpu);
        golden_exr = exr.then(|| load_golden(&exr_path));
        if let Some(g) = &golden_exr {
            check_hdr(name, "cpu", &c.image, g);
        }
    }

    let ctx = context();
    let mut renderer = kdray::gpu::GpuRenderer::new(&ctx, &prepared).unwrap_or_else(|e| panic!("{e:#}"));
    let g = renderer
        .render(&settings, &|_, _| {})
        .unwrap_or_else(|e| panic!("{e:#}"));
    eprintln!("{name}: gpu {:.0} ms", g.render_ms);
    assert_eq!(g.image.non_finite_count(), 0, "{name}: NaN/Inf pixels on the GPU");
    check(name, "gpu", &quantize(&g.image), &golden_png, gpu);
    if let Some(gx) = &golden_exr {
        check_hdr(name, "gpu", &g.image, gx);
    }
}

/// LDR comparison on 8-bit codes and FLIP; writes the actual image and the
/// FLIP map first so they exist when the assertions fail.
fn check(name: &str, backend: &str, actual: &kdray::image::Image, golden: &kdray::image::Image, l: Limits) {
    let m = compare_and_write(name, backend, actual, golden);
    let (a, g) = (actual.to_srgb8(), golden.to_srgb8());
    let (mut one_code, mut outliers, mut worst) = (0usize, 0usize, 0u8);
    for (pa, pg) in a.chunks_exact(3).zip(g.chunks_exact(3)) {
        let d = pa.iter().zip(pg).map(|(x, y)| x.abs_diff(*y)).max().unwrap();
        worst = worst.max(d);
        match d {
            0 => {}
            1 => one_code += 1,
            _ => outliers += 1,
        }
    }
    let n = a.len() / 3;
    let max_one = (l.one_code * n as f64) as usize;
    let max_out = ((l.outliers * n as f64) as usize).max(1);
    eprintln!(
        "{name} {backend}: {m}; {one_code} of {n} pixels one 8-bit code off (max {max_one}), {outliers} more \
         (max {max_out}, worst {worst} codes)"
    );
    let what = format!("{name} {backend} vs golden (see {})", output_dir().display());
    assert!(
        one_code <= max_one,
        "{what}: {one_code} of {n} pixels one code off, more than {max_one}"
    );
    assert!(
        outliers <= max_out,
        "{what}: {outliers} of {n} pixels more than one code off (worst {worst}), more than {max_out}"
    );
    assert!(
        m.flip_mean <= l.flip_mean,
        "{what}: FLIP mean {} > {}",
        m.flip_mean,
        l.flip_mean
    );
}

/// HDR comparison on linear radiance, pixel by pixel, with the GPU-vs-CPU
/// agreement criterion of `tests/gpu_scenes` (rounding-level agreement on
/// all but 0.1 % of the pixels; observed: CPU identical, GPU ≤ 1.8e-7
/// relative RMSE, no outlier).
fn check_hdr(name: &str, backend: &str, actual: &kdray::image::Image, golden: &kdray::image::Image) {
    gpu_scenes::agreement(actual, golden).check(&format!("{name} {backend} vs golden EXR"));
}

// ---- the scene library, small -------------------------------------------

/// Every material kind, area light visible (HDR: radiance 22 > 1, so the
/// EXR golden is checked too).
#[test]
fn cornell() {
    golden("cornell", "cornell.toml", (96, 72, 8), true, CPU_EXACT, GPU_AGREE);
}

/// Glass: refraction, Fresnel, TIR in the prism, nested spheres.
#[test]
fn glass() {
    golden("glass", "glass.toml", (96, 72, 8), false, CPU_EXACT, GPU_AGREE);
}

/// 16 point lights and 4 area lights.
#[test]
fn many_lights() {
    golden(
        "many_lights",
        "many_lights.toml",
        (96, 72, 4),
        false,
        CPU_EXACT,
        GPU_AGREE,
    );
}

/// The default scene (cow and spheres).
#[test]
fn default_scene() {
    golden("default", "default.toml", (96, 72, 4), false, CPU_EXACT, GPU_AGREE);
}

/// ≈300 triangles.
#[test]
fn dragknob() {
    golden("dragknob", "dragknob.toml", (80, 60, 4), false, CPU_EXACT, GPU_AGREE);
}

/// ≈5k triangles.
#[test]
fn cow() {
    golden("cow", "cow.toml", (80, 60, 4), false, CPU_EXACT, GPU_AGREE);
}

/// ≈28k triangles.
#[test]
fn bear() {
    golden("bear", "bear.toml", (80, 60, 4), false, CPU_EXACT, GPU_AGREE);
}

/// ≈75k triangles.
#[test]
fn bunny() {
    golden("bunny", "bunny.toml", (80, 60, 4), false, CPU_EXACT, GPU_AGREE);
}

/// ≈89k triangles.
#[test]
fn elephant() {
    golden("elephant", "elephant.toml", (80, 60, 4), false, CPU_EXACT, GPU_AGREE);
}

/// Mesh and sphere transforms.
#[test]
fn transforms() {
    golden(
        "transforms",
        "transforms.toml",
        (80, 60, 4),
        false,
        CPU_EXACT,
        GPU_AGREE,
    );
}
