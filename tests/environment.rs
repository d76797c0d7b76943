//! Environment maps (`[environment] map`): the scene keys and their errors,
//! importance sampling against the other strategies (z-tests), a constant
//! map against the constant background, GPU == CPU (both integrators), and
//! a 1e5 : 1 sun on both backends.

mod support;
use support::common::{add_quad, add_sphere, camera, scene};
use support::gpu_scenes;
use support::path_scenes::{means_agree, path_settings};

use kdray::cpu::{CpuRenderer, Strategy};
use kdray::image::Image;
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene, Renderer};
use kdray::scene::{Bsdf, EnvironmentMap, Integrator, Scene};
use std::path::PathBuf;
use std::sync::Arc;

fn tmp(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("environment")
        .join(name);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A 32 × 16 sky: a blue gradient, brighter at the horizon, and a sun of
/// `sun` times the sky's brightest texel at one texel.
fn sky(sun: f32, rotate: f32) -> EnvironmentMap {
    let (w, h) = (32u32, 16u32);
    let texels = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| {
            let t = y as f32 / (h - 1) as f32;
            let base = Vec3::new(0.3, 0.5, 0.9) * (0.2 + 0.8 * (1.0 - (2.0 * t - 1.0).abs()));
            if (x, y) == (20, 4) {
                Vec3::new(1.0, 0.95, 0.8) * sun
            } else {
                base
            }
        })
        .collect();
    EnvironmentMap::from_texels("sky".into(), w, h, texels, rotate).unwrap()
}

/// A glossy floor and a diffuse sphere under `map`.
fn outdoor(map: EnvironmentMap, integrator: Integrator, max_depth: u32, spp: u32) -> Scene {
    let mut st = path_settings(32, 24, spp, max_depth, Vec3::ZERO);
    st.integrator = integrator;
    let mut s = scene(
        camera(Vec3::new(0.0, 1.2, 3.5), Vec3::new(0.0, 0.3, 0.0), Vec3::Y, 50.0),
        st,
        vec![
            Bsdf::Glossy {
                albedo: Vec3::splat(0.4),
                specular: Vec3::splat(0.3),
                exponent: 30.0,
            },
            Bsdf::Diffuse {
                albedo: Vec3::new(0.7, 0.5, 0.3),
            },
        ],
    );
    add_quad(
        &mut s,
        Vec3::new(-3.0, 0.0, 3.0),
        Vec3::new(6.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -6.0),
        0,
    );
    add_sphere(&mut s, Vec3::new(0.0, 0.6, 0.0), 0.6, 1);
    s.environment = Some(Arc::new(map));
    s
}

fn render_cpu(s: Scene, strategy: Strategy) -> Image {
    let prepared = PreparedScene::new(s, AccelKind::Kd);
    let st = prepared.scene.settings.clone();
    let out = CpuRenderer { strategy }
        .render(&prepared, &st, &|_, _| {}, None)
        .unwrap();
    assert_eq!(out.image.non_finite_count(), 0);
    out.image
}

/// Mean and standard error of the channel means over the pixels.
fn mean_and_error(img: &Image) -> (f64, f64) {
    let v: Vec<f64> = img
        .pixels
        .iter()
        .map(|p| (p.x as f64 + p.y as f64 + p.z as f64) / 3.0)
        .collect();
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

#[test]
fn scene_keys_load_the_map_and_reject_what_is_wrong() {
    let dir = tmp("keys");
    // 4 × 2 OpenEXR and Radiance HDR files (linear f32).
    let mut img = image::Rgb32FImage::new(4, 2);
    for (x, y, p) in img.enumerate_pixels_mut() {
        *p = image::Rgb([x as f32 + 1.0, y as f32, 0.5]);
    }
    img.save(dir.join("sky.exr")).unwrap();
    image::DynamicImage::ImageRgb32F(img.clone())
        .save(dir.join("sky.hdr"))
        .unwrap();
    let head = "[camera]\neye = [0, 0, 3]\nlook_at = [0, 0, 0]\n[render]\nintegrator = \"path\"\n";
    let load = |name: &str, body: &str| {
        let p = dir.join(name);
        std::fs::write(&p, format!("{head}{body}")).unwrap();
        kdray::scene::load_scene(&p)
    };
    for file in ["sky.exr", "sky.hdr"] {
        let l = load(
            "ok.toml",
            &format!("[environment]\nmap = \"{file}\"\nstrength = 2\nrotate = 90\n"),
        )
        .unwrap_or_else(|e| panic!("{file}: {e}"));
        let m = l.scene.environment.as_ref().expect("a map");
        assert_eq!((m.width, m.height), (4, 2));
        // Texel (3, 1) = (4, 1, 0.5) × strength 2 (HDR's RGBE keeps these
        // values exactly: small integers and halves).
        assert_eq!(m.texels[7], Vec3::new(8.0, 2.0, 1.0), "{file}");
        assert!((m.rotation.0).abs() < 1e-6 && (m.rotation.1 - 1.0).abs() < 1e-6);
        assert_eq!(l.scene.settings.background, Vec3::ZERO);
        let f = kdray::gpu::FeatureSet::of_scene(&l.scene);
        assert!(f.environment_map && f.path);
    }
    // With whitted the map does not light surfaces: said (and only then).
    let l = load("path.toml", "[environment]\nmap = \"sky.exr\"\n").unwrap();
    assert!(l.warnings.is_empty(), "a path scene with a map: {:?}", l.warnings);
    let p = dir.join("whitted.toml");
    std::fs::write(
        &p,
        "[camera]\neye = [0, 0, 3]\nlook_at = [0, 0, 0]\n[environment]\nmap = \"sky.exr\"\n",
    )
    .unwrap();
    let l = kdray::scene::load_scene(&p).unwrap();
    assert!(
        l.warnings.iter().any(|w| w.contains("lights the scene only with")),
        "{:?}",
        l.warnings
    );
    // A constant radiance is the background.
    let l = load("c.toml", "[environment]\nradiance = [0.1, 0.2, 0.3]\n").unwrap();
    assert_eq!(l.scene.settings.background, Vec3::new(0.1, 0.2, 0.3));
    assert!(l.scene.environment.is_none());
    for (name, body, want) in [
        ("missing.toml", "[environment]\nmap = \"nope.exr\"\n", "nope.exr"),
        (
            "both.toml",
            "background = [1, 1, 1]\n[environment]\nradiance = [1, 1, 1]\n",
            "repeats",
        ),
        (
            "exclusive.toml",
            "[environment]\nradiance = [1, 1, 1]\nmap = \"sky.exr\"\n",
            "exclude",
        ),
        (
            "strength.toml",
            "[environment]\nstrength = 2\n",
            "`strength` applies to a `map`",
        ),
        (
            "negative.toml",
            "[environment]\nmap = \"sky.exr\"\nstrength = -1\n",
            "not negative",
        ),
        ("unknown.toml", "[environment]\nmapp = \"sky.exr\"\n", "mapp"),
        (
            "notimage.toml",
            "[environment]\nmap = \"notimage.toml\"\n",
            "environment map",
        ),
    ] {
        let err = load(name, body)
            .err()
            .unwrap_or_else(|| panic!("{name}: loaded"))
            .to_string();
        assert!(err.contains(name) && err.contains(want), "{name}: {err}");
        assert!(err.contains(':'), "{name}: no line in {err}");
    }
}

/// Next events from the map's distribution, BSDF sampling, and both by MIS
/// agree in expectation under a high-contrast sky (a 200 : 1 sun). Next
/// events beat BSDF sampling by far (the sun is small); MIS is within a
/// little of the better one (the power heuristic's bound, not a strict
/// minimum: observed 0.0304 against next events' 0.0271, 1.12×, and BSDF
/// sampling's 2.36), so the bound is 1.25× the better strategy.
#[test]
fn importance_sampling_agrees_with_bsdf_sampling() {
    let strategies = [Strategy::Mis, Strategy::LightOnly, Strategy::BsdfOnly];
    let mut stats = Vec::new();
    for strategy in strategies {
        let render = |seed: u32| {
            let mut s = outdoor(sky(200.0, 30.0), Integrator::Path, 1, 16);
            s.settings.seed = seed;
            render_cpu(s, strategy)
        };
        let (a, b) = (render(0), render(1));
        let both = Image {
            width: a.width,
            height: 2 * a.height,
            pixels: a.pixels.iter().chain(&b.pixels).copied().collect(),
        };
        let (mean, err) = mean_and_error(&both);
        let var = a
            .pixels
            .iter()
            .zip(&b.pixels)
            .map(|(x, y)| ((x.x + x.y + x.z - y.x - y.y - y.z) as f64 / 3.0).powi(2))
            .sum::<f64>()
            / (2.0 * a.pixels.len() as f64);
        eprintln!("{strategy:?}: mean {mean:.5} ± {err:.5}, per-pixel variance {var:.6}");
        stats.push((mean, err, var));
    }
    means_agree(&strategies, &stats);
    let (mis, light, bsdf) = (stats[0].2, stats[1].2, stats[2].2);
    assert!(
        mis <= 1.25 * light.min(bsdf),
        "variance: MIS {mis}, light {light}, BSDF {bsdf}"
    );
    assert!(light < bsdf / 10.0, "variance: light {light}, BSDF {bsdf}");
}

/// A map whose every texel is c lights like the constant background c: a
/// white furnace sphere renders c in expectation either way (the map's
/// sampling is uniform over the sphere, the background's cosine-weighted).
#[test]
fn a_constant_map_is_the_constant_background() {
    let c = Vec3::new(0.3, 0.5, 0.8);
    let mut s = support::path_scenes::white_furnace_sphere(c, 24, 16);
    s.settings.background = Vec3::ZERO;
    s.environment = Some(Arc::new(
        EnvironmentMap::from_texels("c".into(), 8, 4, vec![c; 32], 0.0).unwrap(),
    ));
    let img = render_cpu(s, Strategy::Mis);
    for ch in 0..3 {
        let v: Vec<f64> = img.pixels.iter().map(|p| p[ch] as f64).collect();
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let err = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
        assert!(
            (mean - c[ch] as f64).abs() < 4.0 * err + 1e-5,
            "channel {ch}: {mean} ± {err}, expected {}",
            c[ch]
        );
    }
}

/// The GPU renders a map like the CPU: Whitted (misses look it up) and
/// path (next events and MIS), a rotated map, to rounding.
#[test]
fn gpu_matches_cpu_under_a_map() {
    gpu_scenes::agree(
        "env_whitted",
        outdoor(sky(50.0, 37.0), Integrator::Whitted, 4, 2),
        AccelKind::Kd,
    );
    gpu_scenes::agree(
        "env_path",
        outdoor(sky(50.0, 37.0), Integrator::Path, 4, 4),
        AccelKind::Kd,
    );
}

/// A 1e5 : 1 sun: no NaN or infinity on either backend, the GPU's image the
/// CPU's, and MIS's mean that of BSDF sampling alone.
#[test]
fn a_1e5_sun_stays_finite_on_both_backends() {
    let s = outdoor(sky(1e5, 0.0), Integrator::Path, 3, 4);
    gpu_scenes::agree("env_sun", s.clone(), AccelKind::Kd);
    let (mis, bsdf) = (render_cpu(s.clone(), Strategy::Mis), render_cpu(s, Strategy::BsdfOnly));
    let ((a, ea), (b, eb)) = (mean_and_error(&mis), mean_and_error(&bsdf));
    let z = (a - b).abs() / (ea * ea + eb * eb).sqrt();
    assert!(z < 4.0, "MIS {a} ± {ea} vs BSDF {b} ± {eb}");
}

/// Odd map sizes (one texel, one row, a non-power-of-two size) and a black
/// map: GPU == CPU, both integrators' paths through the map code.
#[test]
fn odd_and_black_maps_on_both_backends() {
    type Texel = fn(u32) -> Vec3;
    let maps: [(u32, u32, Texel); 4] = [
        (1, 1, |_| Vec3::new(0.4, 0.5, 0.6)),
        (7, 1, |i| Vec3::splat(0.1 + i as f32)),
        (5, 3, |i| Vec3::new(1.0 + (i % 4) as f32, 0.5, 0.2 * i as f32)),
        (6, 4, |_| Vec3::ZERO),
    ];
    for (w, h, f) in maps {
        let texels = (0..w * h).map(f).collect();
        let map = EnvironmentMap::from_texels(format!("{w}x{h}"), w, h, texels, 15.0).unwrap();
        gpu_scenes::agree(
            &format!("env_{w}x{h}"),
            outdoor(map, Integrator::Path, 3, 2),
            AccelKind::Kd,
        );
    }
}

/// The map kernel without naga's runtime checks renders the checked
/// kernel's image (every index it follows is in bounds: the CDF steps'
/// "entry before" is loaded only after a branch, never by `select`).
#[test]
fn unchecked_map_kernel_matches_the_checked_one() {
    let ctx = support::context();
    let prepared = PreparedScene::new(outdoor(sky(50.0, 10.0), Integrator::Path, 3, 2), AccelKind::Kd);
    let st = prepared.scene.settings.clone();
    let mut images = Vec::new();
    for checks in [kdray::gpu::BoundsChecks::Checked, kdray::gpu::BoundsChecks::Unchecked] {
        let mut r = kdray::gpu::GpuRenderer::with_checks(&ctx, &prepared, checks).unwrap_or_else(|e| panic!("{e:#}"));
        images.push(r.render(&st, &|_, _| {}).unwrap_or_else(|e| panic!("{e:#}")).image);
    }
    assert!(images[0] == images[1], "checked and unchecked images differ");
}

/// A GPU renderer refuses a scene whose environment map is not the one it
/// uploaded (never the old map's image).
#[test]
fn a_renderer_refuses_another_map() {
    let ctx = support::context();
    let a = PreparedScene::new(outdoor(sky(50.0, 0.0), Integrator::Path, 2, 1), AccelKind::Kd);
    let b = PreparedScene::new(outdoor(sky(50.0, 90.0), Integrator::Path, 2, 1), AccelKind::Kd);
    let mut r = kdray::backend::open(kdray::render::Backend::Gpu, &a, Some(&ctx))
        .unwrap()
        .renderer;
    let st = a.scene.settings.clone();
    r.render(&a, &st, &|_, _| {}, None).unwrap();
    let err = r.render(&b, &st, &|_, _| {}, None).err().expect("refused");
    assert!(format!("{err:#}").contains("environment map differs"), "{err:#}");
}

/// `kdray render --integrator whitted` on a scene lit only by its map says
/// that surfaces will be dark, rather than leaving the user to guess.
#[test]
fn whitted_override_on_a_map_lit_scene_warns() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_kdray"))
        .args([
            "render",
            "scenes/outdoor.toml",
            "--integrator",
            "whitted",
            "--backend",
            "cpu",
        ])
        .args(["--width", "8", "--height", "6", "--spp", "1", "-q", "-o"])
        .arg(tmp("cli").join("whitted.png"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("NODEVICE_SELECT", "1")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("whitted does not light surfaces by the environment map"),
        "{err}"
    );
}
