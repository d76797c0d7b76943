//! Denoising with Open Image Denoise (feature `denoise`; `.ci/run`
//! installs the library and runs this file): on a path-traced Cornell box
//! (`scenes/cornell_path.toml` with both spheres diffuse and the camera
//! tilted so the light is out of view, 320×320), the denoised 8-spp image
//! is closer to a 4096-spp reference than the noisy 64-spp image in RMSE,
//! relative MSE and FLIP, on the CPU and from a GPU render (its AOVs from
//! the GPU too). A denoiser that returned its input would fail: the noisy
//! 8-spp image is farther from the reference than the 64-spp one in all
//! three (asserted as the premise).
//!
//! Measured (CPU and lavapipe alike, these seeds): RMSE / relMSE / FLIP
//! noisy 8 spp 0.0243 / 0.0148 / 0.0742, noisy 64 spp 0.0086 / 0.0019 /
//! 0.0353, denoised 8 spp 0.0028 / 0.0002 / 0.0317.
//!
//! Why 320×320: FLIP (LDR, 67 pixels per degree) weighs the denoiser's
//! errors, which sit along edges (the spheres' silhouettes, the walls'
//! corners) and in low-frequency blotches a few pixels wide, more than the
//! 64-spp image's pixel-scale grain, and the share of edge pixels falls as
//! the resolution rises while the grain's FLIP does not. Measured with
//! `kdray render` on this scene, against a 256-spp reference (its noise
//! lifts both FLIPs by about the same 0.002–0.003): denoised 8 spp against
//! noisy 64 spp 0.051 / 0.035 at 96×96 (against 8192 spp), 0.041 / 0.038
//! at 160², 0.037 / 0.038 at 256², 0.036 / 0.038 at 320². At 320² the
//! margin is 10 % (above); at 256² it was 2 %, too little to hold when a
//! change of the sampler moves the noise.
//!
//! Why not the shipped box as it is: at 8 spp the visible emitter's edge
//! pixels (radiance 17 against a wall of 0.5, coverage in eighths) and the
//! glass sphere's caustic (a few fireflies) hold most of the squared error
//! of the HDR image, and the denoiser smooths both: measured at 64×64, the
//! denoised 8-spp RMSE was 0.203 against the 64-spp image's 0.064, its
//! five worst pixels (the light's edge) 55 % of its squared error, while
//! its relative MSE was 0.0096 against 0.063. A denoiser's weakness worth
//! knowing (README, "Looking at images"; docs/look/errors.txt), not what
//! this test is for.
//!
//! The reference `tests/golden/denoise_box-ref.exr` is rendered by this
//! file with `UPDATE_GOLDEN=1` (CPU, 4096 spp, seed 4242, 13.6 minutes on
//! two cores; its own noise variance is 1/64 of the 64-spp image's).
#![cfg(feature = "denoise")]

mod support;

use kdray::image::Image;
use kdray::metrics::{ErrorMetrics, compare};
use kdray::render::{AccelKind, PreparedScene, Renderer};

const W: u32 = 320;

const REF_SPP: u32 = 4096;

/// The test's box: cornell_path.toml, spheres diffuse, light out of view.
fn prepared() -> PreparedScene {
    let mut s = support::gpu_scenes::shipped("cornell_path.toml", W, W, 8);
    for m in &mut s.materials {
        if matches!(m.bsdf, kdray::scene::Bsdf::Glass { .. }) {
            m.bsdf = kdray::scene::Bsdf::Diffuse {
                albedo: kdray::math::Vec3::splat(0.75),
            };
        }
    }
    s.camera.look_at = kdray::math::Vec3::new(0.0, 0.75, 0.0);
    s.camera.vfov_deg = 30.0;
    PreparedScene::new(s, AccelKind::Kd)
}

fn reference() -> Image {
    let path = support::golden::golden_path("denoise_box-ref.exr");
    if support::golden::update_golden() {
        let p = prepared();
        let s = kdray::scene::RenderSettings {
            spp: REF_SPP,
            seed: 4242,
            ..p.scene.settings.clone()
        };
        let img = kdray::cpu::render(&p, &s, None).unwrap().image;
        img.save(&path).unwrap();
        eprintln!("UPDATE_GOLDEN=1: wrote {}", path.display());
    }
    support::golden::load_golden(&path)
}

/// Renders 64 spp and 8 spp (other seeds than the reference's) with
/// `renderer`, denoises the 8-spp image with `renderer`'s AOVs, and checks
/// the denoised image beats the 64-spp one against the reference.
fn check(backend: &str, renderer: &mut dyn Renderer) {
    let p = prepared();
    let r = reference();
    let at = |spp: u32, seed: u32| kdray::scene::RenderSettings {
        spp,
        seed,
        ..p.scene.settings.clone()
    };
    let render = |renderer: &mut dyn Renderer, s| renderer.render(&p, &s, &|_, _| {}, None).unwrap().image;
    let noisy64 = render(renderer, at(64, 1));
    let low = at(8, 2);
    let noisy8 = render(renderer, low.clone());
    let aovs = renderer.render_aovs(&p, &low).unwrap().expect("an AOV pass");
    let denoised = kdray::denoise::Denoiser::new()
        .unwrap()
        .denoise(&noisy8, &aovs.albedo, &aovs.normal)
        .unwrap();
    let m = |img: &Image| -> ErrorMetrics { compare(img, &r).unwrap().0 };
    let (m64, m8, md) = (m(&noisy64), m(&noisy8), m(&denoised));
    eprintln!(
        "{backend}: RMSE / relMSE / FLIP vs the {REF_SPP}-spp reference: noisy 8 spp {:.4} / {:.4} / {:.4}, \
         noisy 64 spp {:.4} / {:.4} / {:.4}, denoised 8 spp {:.4} / {:.4} / {:.4}",
        m8.rmse, m8.rel_mse, m8.flip_mean, m64.rmse, m64.rel_mse, m64.flip_mean, md.rmse, md.rel_mse, md.flip_mean
    );
    let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("denoise");
    std::fs::create_dir_all(&out).unwrap();
    for (name, img) in [
        ("noisy8", &noisy8),
        ("noisy64", &noisy64),
        ("denoised8", &denoised),
        ("reference", &r),
    ] {
        img.save(&out.join(format!("{backend}-{name}.exr"))).unwrap();
        kdray::tonemap::ToneMap::default()
            .save(img, &out.join(format!("{backend}-{name}.png")))
            .unwrap();
    }
    // The premise: 8 spp is noisier than 64.
    assert!(m8.rmse > m64.rmse && m8.rel_mse > m64.rel_mse && m8.flip_mean > m64.flip_mean);
    // Observed (CPU and lavapipe alike): RMSE 0.0028 against 0.0086,
    // relMSE 0.0002 against 0.0019: margins of 3× and 9×.
    assert!(
        md.rmse < m64.rmse,
        "{backend}: denoised RMSE {} ≥ 64-spp {}",
        md.rmse,
        m64.rmse
    );
    assert!(
        md.rel_mse < m64.rel_mse,
        "{backend}: denoised relMSE {} ≥ 64-spp {}",
        md.rel_mse,
        m64.rel_mse
    );
    // FLIP, the third figure: observed 0.0317 against 0.0353, a
    // 10 % margin (module notes on why it takes this resolution).
    assert!(
        md.flip_mean < m64.flip_mean,
        "{backend}: denoised FLIP {} ≥ 64-spp {}",
        md.flip_mean,
        m64.flip_mean
    );
}

#[test]
fn denoised_8_spp_beats_noisy_64_spp_on_the_cpu() {
    check("cpu", &mut kdray::cpu::CpuRenderer::default());
}

#[test]
fn denoised_8_spp_beats_noisy_64_spp_from_a_gpu_render() {
    let ctx = support::context();
    let p = prepared();
    let mut gpu = kdray::gpu::GpuRenderer::new(&ctx, &p).unwrap_or_else(|e| panic!("{e:#}"));
    check("gpu", &mut gpu);
}

/// Bad input to the denoiser is an error, not a wrong image: AOVs of
/// another size.
#[test]
fn mismatched_aovs_are_refused() {
    let d = kdray::denoise::Denoiser::new().unwrap();
    let e = d
        .denoise(&Image::new(8, 8), &Image::new(8, 4), &Image::new(8, 8))
        .unwrap_err();
    assert!(e.to_string().contains("the albedo image is 8×4, the render 8×8"), "{e}");
}
