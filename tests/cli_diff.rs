//! `kdray diff A B [--out] [--json] [--max-flip]` run as a user would: the
//! built binary on two images written by the test.

use kdray::image::Image;
use kdray::math::Vec3;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dir() -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli_diff");
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A horizontal ramp with a bright square whose brightness is `square`.
fn picture(square: f32) -> Image {
    let mut img = Image::new(64, 48);
    for y in 0..48u32 {
        for x in 0..64u32 {
            let mut p = Vec3::splat(x as f32 / 64.0 * 0.8);
            if (20..40).contains(&x) && (14..34).contains(&y) {
                p = Vec3::new(square, 0.5 * square, 0.2);
            }
            img.pixels[(y * 64 + x) as usize] = p;
        }
    }
    img
}

/// Writes the reference and a test image (`square` brightness) as PNGs.
fn pair(tag: &str, square: f32) -> (PathBuf, PathBuf) {
    let (a, b) = (dir().join(format!("{tag}-a.png")), dir().join(format!("{tag}-b.png")));
    picture(square).save(&a).unwrap();
    picture(0.9).save(&b).unwrap();
    (a, b)
}

fn kdray(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kdray"))
        .arg("diff")
        .args(args)
        .output()
        .expect("run kdray")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn prints_metrics() {
    let (a, b) = pair("print", 0.3);
    let o = kdray(&[a.as_os_str(), b.as_os_str()]);
    assert!(o.status.success(), "{o:?}");
    let s = stdout(&o);
    for key in ["RMSE", "relMSE", "PSNR", "FLIP mean", "p95", "p99"] {
        assert!(s.contains(key), "missing {key} in {s}");
    }
    // PNGs hold clamped radiance: said, as `render --reference` says it.
    assert!(s.contains("note: a PNG holds radiance clamped to [0, 1]"), "{s}");
}

/// `--out` never replaces one of the compared images.
#[test]
fn out_never_overwrites_an_input() {
    let (a, b) = pair("overwrite", 0.3);
    let before = std::fs::read(&a).unwrap();
    let o = kdray(&[a.as_os_str(), b.as_os_str(), "--out".as_ref(), a.as_os_str()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("the difference image would overwrite the test image"),
        "{err}"
    );
    assert_eq!(std::fs::read(&a).unwrap(), before);
}

/// A file that is not a PNG or EXR image is named as such, not by the
/// image crate's "file extension `.\"obj\"` was not recognized".
#[test]
fn a_non_image_is_named() {
    let (a, _) = pair("nonimage", 0.3);
    let obj = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tri.obj");
    let o = kdray(&[a.as_os_str(), obj.as_os_str()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("tri.obj: not an image kdray reads (use .png or .exr)"),
        "{err}"
    );
}

#[test]
fn json_parses_and_agrees_with_the_library() {
    let (a, b) = pair("json", 0.3);
    let o = kdray(&[a.as_os_str(), b.as_os_str(), "--json".as_ref()]);
    assert!(o.status.success(), "{o:?}");
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).expect("valid JSON");
    let (m, _) = kdray::metrics::compare(&Image::load(&a).unwrap(), &Image::load(&b).unwrap()).unwrap();
    for (key, want) in [
        ("rmse", m.rmse),
        ("psnr", m.psnr),
        ("flip_mean", m.flip_mean),
        ("flip_p99", m.flip_p99),
    ] {
        let got = v[key].as_f64().unwrap_or_else(|| panic!("no number {key} in {v}"));
        assert!(
            (got - want).abs() <= 1e-9 * want.abs().max(1.0),
            "{key}: {got} vs {want}"
        );
    }
    assert!(m.flip_mean > 0.01, "the images differ visibly: {m}");
}

#[test]
fn out_writes_the_error_map() {
    let (a, b) = pair("out", 0.3);
    let map = dir().join("out-map.png");
    let _ = std::fs::remove_file(&map);
    let o = kdray(&[a.as_os_str(), b.as_os_str(), "--out".as_ref(), map.as_os_str()]);
    assert!(o.status.success(), "{o:?}");
    let img = Image::load(&map).expect("--out wrote a PNG");
    assert_eq!((img.width, img.height), (64, 48));
    // Magma: black-ish where equal (the ramp), bright where the square differs.
    let (same, differs) = (img.get(5, 5), img.get(30, 24));
    assert!(
        differs.x + differs.y + differs.z > 5.0 * (same.x + same.y + same.z) + 0.05,
        "{same:?} {differs:?}"
    );
}

#[test]
fn max_flip_sets_the_exit_code() {
    let (a, b) = pair("exit", 0.3);
    let json = kdray(&[a.as_os_str(), b.as_os_str(), "--json".as_ref()]);
    let flip = serde_json::from_str::<serde_json::Value>(&stdout(&json)).unwrap()["flip_mean"]
        .as_f64()
        .unwrap();
    let above = format!("{}", flip * 0.5);
    let below = format!("{}", flip * 2.0);
    let o = kdray(&[a.as_os_str(), b.as_os_str(), "--max-flip".as_ref(), above.as_ref()]);
    assert_eq!(o.status.code(), Some(1), "FLIP {flip} > {above} must exit 1: {o:?}");
    let o = kdray(&[a.as_os_str(), b.as_os_str(), "--max-flip".as_ref(), below.as_ref()]);
    assert_eq!(o.status.code(), Some(0), "FLIP {flip} < {below} must exit 0: {o:?}");
    // Identical images pass even the strictest threshold.
    let o = kdray(&[b.as_os_str(), b.as_os_str(), "--max-flip".as_ref(), "0".as_ref()]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
}

#[test]
fn bad_input_exits_2() {
    let (a, _) = pair("bad", 0.3);
    let small = dir().join("bad-small.png");
    Image::new(8, 8).save(&small).unwrap();
    let o = kdray(&[a.as_os_str(), small.as_os_str()]);
    assert_eq!(o.status.code(), Some(2), "size mismatch: {o:?}");
    let missing = dir().join("does-not-exist.png");
    let o = kdray(&[a.as_os_str(), missing.as_os_str()]);
    assert_eq!(o.status.code(), Some(2), "missing file: {o:?}");
}

/// A file that is not a PNG gets one clear line naming it, the cause said
/// once (the image crate's error repeats its cause in its own text).
#[test]
fn unreadable_image_is_named_and_the_cause_said_once() {
    let bad = dir().join("not-a-png.png");
    std::fs::write(&bad, b"this is not a PNG").unwrap();
    let o = kdray(&[bad.as_os_str(), bad.as_os_str()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with(&format!("error: {}: cannot read image", bad.display())),
        "{err}"
    );
    assert_eq!(err.matches("Invalid PNG signature").count(), 1, "{err}");
}

/// Identical images: PSNR is infinite, said in words (not "999.00 dB"),
/// `null` in JSON, and no threshold fails, `--max-flip 0` included.
#[test]
fn identical_images_have_infinite_psnr_and_pass_max_flip_0() {
    let (_, b) = pair("identical", 0.3);
    let copy = dir().join("identical-copy.png");
    std::fs::copy(&b, &copy).unwrap();
    let o = kdray(&[b.as_os_str(), copy.as_os_str(), "--max-flip".as_ref(), "0".as_ref()]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let s = stdout(&o);
    assert!(s.contains("PSNR infinite (identical images)"), "{s}");
    assert!(!s.contains("999"), "{s}");
    let o = kdray(&[b.as_os_str(), copy.as_os_str(), "--json".as_ref()]);
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).expect("valid JSON");
    assert!(v["psnr"].is_null(), "PSNR of identical images is null: {v}");
    assert_eq!(v["flip_mean"].as_f64(), Some(0.0), "{v}");
    assert_eq!(v["differing_pixels"].as_u64(), Some(0), "{v}");
    assert_eq!(v["pixels"].as_u64(), Some(64 * 48), "{v}");
}

/// Images one 8-bit step apart in one pixel are not identical: their FLIP
/// mean is tiny but above 0, so `--max-flip 0` fails, and the message
/// gives the figure and the differing pixels, not "FLIP mean 0.0000
/// exceeds --max-flip 0".
#[test]
fn a_tiny_difference_fails_max_flip_0_with_a_readable_message() {
    let a = dir().join("tiny-a.png");
    let b = dir().join("tiny-b.png");
    let img = picture(0.9);
    img.save(&a).unwrap();
    let mut bumped = Image::load(&a).unwrap();
    // One sRGB step up in one channel of one pixel (in the dark ramp).
    let byte = (kdray::image::linear_to_srgb(bumped.get(3, 3).x) * 255.0).round() as u8;
    bumped.pixels[3 * 64 + 3].x = kdray::image::srgb8_to_linear(byte + 1);
    bumped.save(&b).unwrap();
    let o = kdray(&[a.as_os_str(), b.as_os_str(), "--max-flip".as_ref(), "0".as_ref()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{o:?}");
    assert!(!err.contains("0.0000 exceeds"), "{err}");
    assert!(err.contains("exceeds --max-flip 0 (1 pixel of 3072 differ)"), "{err}");
    assert!(!stdout(&o).contains("identical"), "{}", stdout(&o));
}
