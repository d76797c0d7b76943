//! Images people want to look at (issue 32): the tone map of 8-bit output
//! (PNG bytes from the command line = the library's tone map of the linear
//! EXR; EXR untouched), the firefly clamp on both backends, the glass
//! scene's red ball under Whitted, and a bare model's generated lights
//! turning with the camera.

mod support;

use kdray::image::Image;
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene};
use kdray::scene::Integrator;
use kdray::tonemap::{ToneCurve, ToneMap};
use std::path::{Path, PathBuf};
use std::process::Command;

fn dir(tag: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("look").join(tag);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn kdray(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_kdray"))
        .args(args)
        .output()
        .expect("run kdray");
    assert!(
        out.status.success(),
        "kdray {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn scene(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name)
        .display()
        .to_string()
}

/// A PNG of `render` holds the tone map (default AgX, exposure 0; or the
/// flags') of the linear image, which the EXR of the same render holds
/// untouched; `--tonemap standard` is the plain clamp of `Image::save`.
#[test]
fn png_output_is_the_tone_map_of_the_linear_exr() {
    let d = dir("tone");
    let cornell = scene("cornell.toml");
    let base = [
        "render",
        &cornell,
        "--backend",
        "cpu",
        "--width",
        "40",
        "--height",
        "30",
        "--spp",
        "2",
        "-q",
    ];
    let exr = d.join("c.exr");
    kdray(&[&base[..], &["-o", exr.to_str().unwrap()]].concat());
    let linear = Image::load(&exr).unwrap();
    // The area light (radiance 22 > 1) is in view: the curves differ.
    assert!(linear.pixels.iter().any(|p| p.max_element() > 1.0));
    let cases: [(&[&str], ToneMap); 4] = [
        (&[], ToneMap::default()),
        (&["--tonemap", "standard"], ToneMap::STANDARD),
        (
            &["--tonemap", "aces", "--exposure", "-1.5"],
            ToneMap {
                exposure: -1.5,
                curve: ToneCurve::Aces,
            },
        ),
        (
            &["--exposure", "2"],
            ToneMap {
                exposure: 2.0,
                curve: ToneCurve::Agx,
            },
        ),
    ];
    let mut seen = Vec::new();
    for (i, (flags, tone)) in cases.iter().enumerate() {
        let png = d.join(format!("c{i}.png"));
        kdray(&[&base[..], flags, &["-o", png.to_str().unwrap()]].concat());
        let bytes = image::open(&png).unwrap().to_rgb8().into_raw();
        assert_eq!(bytes, tone.to_srgb8(&linear), "{flags:?}");
        seen.push(bytes);
    }
    assert_eq!(seen[1], linear.to_srgb8(), "standard = the library's clamp");
    assert_ne!(seen[0], seen[1], "AgX is not the clamp");
    // The EXR of a render with tone flags is the same linear image.
    let exr2 = d.join("c2.exr");
    kdray(
        &[
            &base[..],
            &["--tonemap", "reinhard", "--exposure", "3", "-o", exr2.to_str().unwrap()],
        ]
        .concat(),
    );
    assert_eq!(Image::load(&exr2).unwrap(), linear);
}

/// `--clamp X`: no sample adds more than X (so no pixel's channel sum
/// exceeds it), the image is darker where bright paths carried the light,
/// and the GPU applies it as the CPU does (pixel by pixel to rounding).
#[test]
fn clamp_bites_and_the_gpu_agrees() {
    let mut s = support::gpu_scenes::shipped("cornell_path.toml", 40, 30, 8);
    let free = kdray::cpu::render(&PreparedScene::new(s.clone(), AccelKind::Kd), &s.settings, None).unwrap();
    s.settings.sample_clamp = Some(0.5);
    let prepared = PreparedScene::new(s, AccelKind::Kd);
    let clamped = kdray::cpu::render(&prepared, &prepared.scene.settings, None).unwrap();
    let sum = |p: &Vec3| p.x.abs() + p.y.abs() + p.z.abs();
    let most = clamped.image.pixels.iter().map(sum).fold(0.0f32, f32::max);
    // A mean of samples each at most 0.5 (plus the rounding of the scale).
    assert!(most <= 0.5 * (1.0 + 1e-6), "largest channel sum {most}");
    let (mf, mc) = (free.image.mean(), clamped.image.mean());
    assert!(sum(&mc) < 0.9 * sum(&mf), "clamped mean {mc} vs {mf}");
    support::gpu_scenes::agree_prepared("clamp 0.5", prepared);
}

/// `scenes/glass.toml` at its defaults (Whitted): the red ball inside the
/// big glass sphere is lit (it rendered black while shadow rays stopped at
/// glass: every one from the ball meets the sphere around it). The ball's
/// centre is the sphere's, so the camera ray through it passes the glass
/// undeviated.
#[test]
fn red_ball_inside_glass_is_lit_under_whitted() {
    let s = support::gpu_scenes::shipped("glass.toml", 160, 120, 4);
    assert_eq!(s.settings.integrator, Integrator::Whitted);
    let centre = Vec3::new(-0.85, 0.45, 0.0);
    let frame = s.camera.frame(160, 120);
    // Project the ball's centre to pixel coordinates (the inverse of
    // `CameraFrame::direction`).
    let d = (centre - frame.eye).normalize();
    let z = d.dot(frame.forward);
    let ndc_x = d.dot(frame.right) / z / frame.tan_half_w;
    let ndc_y = d.dot(frame.up) / z / frame.tan_half_h;
    let (px, py) = (((ndc_x + 1.0) * 80.0) as u32, ((1.0 - ndc_y) * 60.0) as u32);
    let prepared = PreparedScene::new(s, AccelKind::Kd);
    let img = kdray::cpu::render(&prepared, &prepared.scene.settings, None)
        .unwrap()
        .image;
    let mut red = Vec3::ZERO;
    for y in py - 1..=py + 1 {
        for x in px - 1..=px + 1 {
            red += img.get(x, y) / 9.0;
        }
    }
    // Lit red diffuse (albedo 0.8, 0.08, 0.05): red well above black and
    // well above green and blue. Observed ≈ (0.35, 0.04, 0.03).
    assert!(
        red.x > 0.05 && red.x > 3.0 * red.y && red.x > 3.0 * red.z,
        "ball at ({px}, {py}): {red}"
    );
}

/// A cube framed as a bare model, seen from the front (azimuth 0) and from
/// behind (azimuth 180): the generated key and fill lights turn with the
/// camera, so the two views are the same picture turned by 180° about the
/// cube's vertical axis (the ground is a square about it): the same mean
/// up to noise. Lights left where they were light the back view from
/// behind (backlit: 26 % darker here, measured with the turn removed).
#[test]
fn framed_lights_turn_with_the_orbit() {
    let d = dir("orbit");
    let obj = d.join("cube.obj");
    std::fs::write(
        &obj,
        "v -1 0 -1\nv 1 0 -1\nv 1 2 -1\nv -1 2 -1\nv -1 0 1\nv 1 0 1\nv 1 2 1\nv -1 2 1\n\
         f 1 4 3 2\nf 5 6 7 8\nf 1 5 8 4\nf 2 3 7 6\nf 4 8 7 3\nf 1 2 6 5\n",
    )
    .unwrap();
    let mean = |azimuth: f32| {
        let mut loaded = kdray::scene::load_scene_or_model(&obj).unwrap();
        assert!(loaded.framed_lights);
        let before = loaded.scene.lights.clone();
        kdray::scene::CameraChange {
            azimuth_deg: Some(azimuth),
            ..Default::default()
        }
        .apply(&mut loaded)
        .unwrap();
        let turned = (before, loaded.scene.lights.clone());
        let mut s = loaded.scene;
        s.settings.width = 48;
        s.settings.height = 36;
        s.settings.spp = 16;
        let p = PreparedScene::new(s, AccelKind::Kd);
        let img = kdray::cpu::render(&p, &p.scene.settings, None).unwrap().image;
        let m = img.mean();
        ((m.x + m.y + m.z) as f64 / 3.0, turned)
    };
    let ((front, _), (back, (before, after))) = (mean(0.0), mean(180.0));
    let rel = (front - back).abs() / front;
    eprintln!("front {front:.5}, back {back:.5}: {:.2} % apart", 100.0 * rel);
    // The same picture turned, but not the same noise: the BSDF samples'
    // tangent frames (`any_orthonormal_pair`) differ between a face and its
    // opposite. Observed 1.3 % apart; lights left in place: see above.
    assert!(rel < 0.04, "front {front:.4}, back {back:.4}: {:.1} %", 100.0 * rel);
    // Turned by 180° about the vertical through the cube's centre (0, 1, 0).
    for (a, b) in before.iter().zip(&after) {
        let (kdray::scene::Light::Area(a), kdray::scene::Light::Area(b)) = (a, b) else {
            panic!("generated lights are area lights");
        };
        let want = Vec3::new(-a.corner.x, a.corner.y, -a.corner.z);
        assert!(b.corner.distance(want) < 1e-4, "{} vs {want}", b.corner);
    }
}
