//! Environment maps (`[environment] map`): the scene keys and their errors,
//! importance sampling against the other strategies (z-tests), a constant
//! map against the constant background, GPU == CPU (both integrators), and
//! a 1e5 : 1 sun on both backends.

mod support;
use support::common::{add_quad, add_sphere, camera, scene};
use support::gpu_scenes;
use support::path_scenes::path_settings;
use support::stats::{PixelStats, Run, cpu_replicas, detectable, pilot_weights, strategies_agree};

use kdray::cpu::Strategy;
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene};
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
    sky_part(sun, rotate, (true, true))
}

/// [`sky`] with only its sky (`parts.0`), only its sun texel (`parts.1`),
/// or both: the sky is the sum of its two parts, texel by texel.
fn sky_part(sun: f32, rotate: f32, parts: (bool, bool)) -> EnvironmentMap {
    let (w, h) = (32u32, 16u32);
    let texels = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| {
            let t = y as f32 / (h - 1) as f32;
            let base = Vec3::new(0.3, 0.5, 0.9) * (0.2 + 0.8 * (1.0 - (2.0 * t - 1.0).abs()));
            match ((x, y) == (20, 4), parts) {
                (true, (_, true)) => Vec3::new(1.0, 0.95, 0.8) * sun,
                (false, (true, _)) => base,
                _ => Vec3::ZERO,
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

/// `s` rendered on the CPU with `strategy` as 8 replicas (`support::stats`).
fn stats_cpu(s: Scene, strategy: Strategy) -> PixelStats {
    cpu_replicas(&PreparedScene::new(s, AccelKind::Kd), 8, strategy)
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
/// agree pixel by pixel under a high-contrast sky (a 200 : 1 sun): the
/// weighted difference of `support::stats::strategies_agree` (weights from
/// independent pilot renders, variances from replicas) stays below 4 for
/// every pair, on the green channel. Power: a uniform difference of 0.6 %
/// between any two fails with 99 % probability (computed and asserted
/// ≤ 1 %). BSDF sampling finds the one-texel sun rarely (its one sample's
/// variance is 70 times next events'): it gets 2,048 samples a pixel, so
/// that the sun is found about ten times in each pixel it lights and its
/// variance is estimated, not missed (weights from its 512-sample pilot
/// are noisier; that costs power, not validity). Next events beat BSDF
/// sampling by far; MIS is within a little of the better one (the power
/// heuristic's bound, not a strict minimum: observed MIS 1.1 × next
/// events), so the bound is 1.25 × the better strategy.
#[test]
fn importance_sampling_agrees_with_bsdf_sampling() {
    let strategies = [Strategy::Mis, Strategy::LightOnly, Strategy::BsdfOnly];
    let spp = |s: Strategy| if s == Strategy::BsdfOnly { 2048 } else { 128 };
    let run = |strategy: Strategy, spp: u32, seed: u32| {
        let mut s = outdoor(sky(200.0, 30.0), Integrator::Path, 1, spp);
        s.settings.seed = seed;
        Run {
            stats: stats_cpu(s, strategy),
            spp,
        }
    };
    let mains: Vec<Run> = strategies.iter().map(|&s| run(s, spp(s), 0)).collect();
    let pilots: Vec<Run> = strategies.iter().map(|&s| run(s, spp(s) / 4, 1)).collect();
    strategies_agree(&strategies, &mains, &pilot_weights(&pilots, &mains, 1), 1, 0.01);
    // The variance of one sample, summed over the pixels.
    let var: Vec<f64> = mains
        .iter()
        .map(|r| r.stats.var.iter().map(|v| v.y).sum::<f64>() * r.spp as f64)
        .collect();
    eprintln!(
        "per-sample variance: MIS {:.4}, light {:.4}, BSDF {:.4}",
        var[0], var[1], var[2]
    );
    let (mis, light, bsdf) = (var[0], var[1], var[2]);
    assert!(
        mis <= 1.25 * light.min(bsdf),
        "variance: MIS {mis}, light {light}, BSDF {bsdf}"
    );
    assert!(light < bsdf / 10.0, "variance: light {light}, BSDF {bsdf}");
}

/// A map whose every texel is c lights like the constant background c: a
/// white furnace sphere renders c in expectation either way (the map's
/// sampling is uniform over the sphere, the background's cosine-weighted),
/// and so does every pixel around it. Per channel the image mean is c
/// within 4 standard errors (replicas); power: a bias of 0.8 % fails with
/// 99 % probability (computed and asserted ≤ 1 %).
#[test]
fn a_constant_map_is_the_constant_background() {
    let c = Vec3::new(0.3, 0.5, 0.8);
    let mut s = support::path_scenes::white_furnace_sphere(c, 24, 32);
    s.settings.background = Vec3::ZERO;
    s.environment = Some(Arc::new(
        EnvironmentMap::from_texels("c".into(), 8, 4, vec![c; 32], 0.0).unwrap(),
    ));
    let (mean, err) = stats_cpu(s, Strategy::Mis).image_mean();
    for ch in 0..3 {
        let (m, e, want) = (mean[ch], err[ch], c[ch] as f64);
        let det = detectable(4.0, e) / want;
        eprintln!(
            "channel {ch}: {m:.6} ± {e:.6}, expected {want}; detects {:.2} %",
            100.0 * det
        );
        assert!(
            (m - want).abs() < 4.0 * e + 1e-5,
            "channel {ch}: {m} ± {e}, expected {want}"
        );
        assert!(det <= 0.01, "channel {ch}: too noisy: detects {:.2} %", 100.0 * det);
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
/// CPU's, and MIS's image the sum of two renders that each sample their
/// part well (the image is linear in the map): the sky alone by MIS, and
/// the sun texel alone by next events. Neither strategy alone can render
/// the whole map at a testable noise: BSDF sampling finds the one-texel
/// sun (1e5 times as bright as the sky) almost never, and next events
/// spend 99.7 % of their samples on the sun and find the sky almost never.
/// Compared pixel by pixel (`support::stats::strategies_agree`, green
/// channel). Power: a uniform difference of 0.3 % between MIS and the
/// sum fails with 99 % probability (asserted ≤ 1 %).
#[test]
fn a_1e5_sun_stays_finite_on_both_backends() {
    let s = outdoor(sky(1e5, 0.0), Integrator::Path, 3, 4);
    gpu_scenes::agree("env_sun", s.clone(), AccelKind::Kd);
    let run = |parts: (bool, bool), strategy: Strategy, spp: u32, seed: u32| {
        let mut s = outdoor(sky_part(1e5, 0.0, parts), Integrator::Path, 3, spp);
        s.settings.seed = seed;
        stats_cpu(s, strategy)
    };
    let pair = |spp: u32, seed: u32| {
        let whole = run((true, true), Strategy::Mis, spp, seed);
        let sum = run((true, false), Strategy::Mis, spp, seed + 10).plus(&run(
            (false, true),
            Strategy::LightOnly,
            spp,
            seed + 20,
        ));
        [Run { stats: whole, spp }, Run { stats: sum, spp }]
    };
    let (mains, pilots) = (pair(64, 0), pair(16, 1));
    strategies_agree(
        &["MIS, whole map", "MIS sky + next events sun"],
        &mains,
        &pilot_weights(&pilots, &mains, 1),
        1,
        0.01,
    );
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
