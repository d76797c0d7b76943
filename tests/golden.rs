//! Golden-image regression suite: every scene of `scenes/` rendered small, at
//! a fixed seed, by the deterministic CPU reference and by the GPU kernel
//! (lavapipe in CI), compared with a stored golden image under
//! `tests/golden/`.
//!
//! * Goldens are made by the CPU reference. The CPU render must reproduce its
//!   golden to 8-bit rounding; the GPU render must agree with it to f32
//!   rounding (and the rare path that rounding sends another way), measured
//!   with FLIP (mean and 99th percentile) plus RMSE and PSNR. Thresholds are
//!   declared next to each test.
//! * Every run writes `NAME-{cpu,gpu}-actual.png` and
//!   `NAME-{cpu,gpu}-difference.png` (FLIP error map, magma false colour)
//!   under `target/tmp/golden-output/` so a failure can be looked at.
//! * Goldens are (re)written only with `UPDATE_GOLDEN=1 cargo test --test
//!   golden`. A missing golden fails the test; it is never silently written.
//! * GPU tests fail, never skip, when there is no adapter.
//!
//! The statistical test of noisy renders (a per-pixel z-test against a
//! high-spp reference mean and variance) is in `tests/golden_stats.rs`.

#[path = "golden/util.rs"]
mod util;

use util::*;

/// What a render may differ from its golden by.
#[derive(Clone, Copy, Debug)]
struct Limits {
    flip_mean: f64,
    flip_p99: f64,
    /// Max RMSE on the 8-bit image; for EXR goldens also the max RMSE
    /// relative to the golden's mean radiance.
    rmse: f64,
    psnr_min: f64,
}

/// The CPU renderer is deterministic: against its own golden only the 8-bit
/// quantisation of the PNG remains (the actual image is compared after the
/// same quantisation, so this is exact in practice; the slack allows a
/// different libm rounding a `powf` or `sqrt` differently).
const CPU_EXACT: Limits = Limits {
    flip_mean: 0.002,
    flip_p99: 0.05,
    rmse: 0.003,
    psnr_min: 45.0,
};

/// GPU vs CPU golden at equal seed: f32 rounding, and the few paths a
/// rounding difference sends another way (a glass Fresnel choice, a shadow
/// ray grazing an edge), which show as isolated pixels in the p99 tail.
const GPU_AGREE: Limits = Limits {
    flip_mean: 0.01,
    flip_p99: 0.15,
    rmse: 0.02,
    psnr_min: 35.0,
};

/// Renders `scene` (a file of `scenes/`) at `w×h`, `spp`, seed 1 on both
/// backends and checks both against `tests/golden/NAME.png` (and
/// `NAME.exr` when `exr`, for scenes whose radiance exceeds 1 where the
/// clamped PNG hides errors).
fn golden(name: &str, scene: &str, (w, h, spp): (u32, u32, u32), exr: bool, cpu: Limits, gpu: Limits) {
    let prepared = load(scene, w, h, spp, 1);
    let settings = prepared.scene.settings.clone();
    let c = kdray::cpu::render(&prepared, &settings, None);
    eprintln!("{name}: cpu {:.0} ms", c.render_ms);
    assert_eq!(c.image.non_finite_count(), 0, "{name}: NaN/Inf pixels on the CPU");

    let png = golden_path(&format!("{name}.png"));
    let exr_path = golden_path(&format!("{name}.exr"));
    if update_golden() {
        c.image.save(&png).unwrap();
        if exr {
            c.image.save(&exr_path).unwrap();
        }
        eprintln!("{name}: wrote {}", png.display());
    }
    let golden_png = load_golden(&png);
    check(name, "cpu", &quantize(&c.image), &golden_png, cpu);
    let golden_exr = exr.then(|| load_golden(&exr_path));
    if let Some(g) = &golden_exr {
        check_hdr(name, "cpu", &c.image, g, cpu.rmse);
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
        check_hdr(name, "gpu", &g.image, gx, gpu.rmse);
    }
}

/// LDR comparison with FLIP, RMSE and PSNR; writes the actual image and the
/// FLIP map first so they exist when the assertions fail.
fn check(name: &str, backend: &str, actual: &kdray::image::Image, golden: &kdray::image::Image, l: Limits) {
    let m = compare_and_write(name, backend, actual, golden);
    eprintln!("{name} {backend}: {m}");
    let what = format!("{name} {backend} vs golden (see {})", output_dir().display());
    assert!(
        m.flip_mean <= l.flip_mean,
        "{what}: FLIP mean {} > {}",
        m.flip_mean,
        l.flip_mean
    );
    assert!(
        m.flip_p99 <= l.flip_p99,
        "{what}: FLIP p99 {} > {}",
        m.flip_p99,
        l.flip_p99
    );
    assert!(m.rmse <= l.rmse, "{what}: RMSE {} > {}", m.rmse, l.rmse);
    assert!(m.psnr >= l.psnr_min, "{what}: PSNR {} < {}", m.psnr, l.psnr_min);
}

/// HDR comparison on linear radiance: RMSE relative to the golden's mean.
fn check_hdr(name: &str, backend: &str, actual: &kdray::image::Image, golden: &kdray::image::Image, max_rel_rmse: f64) {
    let (m, _) = kdray::metrics::compare(actual, golden).unwrap();
    let mean = golden.mean();
    let rel = m.rmse / ((mean.x + mean.y + mean.z) as f64 / 3.0).max(1e-6);
    eprintln!("{name} {backend} EXR: RMSE {:.3e}, relative {rel:.3e}", m.rmse);
    assert!(
        rel <= max_rel_rmse,
        "{name} {backend} vs golden EXR: relative RMSE {rel} > {max_rel_rmse}"
    );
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
