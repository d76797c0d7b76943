//! Nothing lost: Ctrl-C (SIGINT) during `kdray render` writes the samples so
//! far with `--save-partial` and leaves the output untouched without it;
//! cancelled renders are normalized by the samples actually taken; image
//! files are replaced atomically.

use kdray::image::Image;
use kdray::render::{AccelKind, PreparedScene};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("kdray-interrupt-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn scene_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell.toml")
}

/// Starts a CPU render long enough to interrupt (64×48 at 1,000,000 spp),
/// waits until it is rendering, sends SIGINT and returns (exit code,
/// stderr, seconds from signal to exit).
fn interrupted_render(out: &Path, save_partial: bool) -> (Option<i32>, String, f64) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_kdray"));
    cmd.args([
        "render",
        "--backend",
        "cpu",
        "--width",
        "64",
        "--height",
        "48",
        "--spp",
        "1000000",
    ])
    .arg(scene_path())
    .arg("-o")
    .arg(out)
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    if save_partial {
        cmd.arg("--save-partial");
    }
    let mut child = cmd.spawn().unwrap();
    // The handler is installed before the scene is loaded; the k-d tree line
    // comes just before rendering starts.
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    loop {
        line.clear();
        assert!(
            stdout.read_line(&mut line).unwrap() > 0,
            "kdray exited before rendering"
        );
        if line.starts_with("k-d tree") {
            break;
        }
    }
    std::thread::sleep(Duration::from_millis(700));
    assert!(
        child.try_wait().unwrap().is_none(),
        "the render finished before the signal"
    );
    // The shell's `kill` builtin: minimal systems may lack /usr/bin/kill.
    let status = Command::new("sh")
        .args(["-c", &format!("kill -INT {}", child.id())])
        .status()
        .unwrap();
    assert!(status.success());
    let sent = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if sent.elapsed() > Duration::from_secs(20) {
            let _ = child.kill();
            panic!("kdray did not stop within 20 s of SIGINT");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let took = sent.elapsed().as_secs_f64();
    let out = child.wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        took,
    )
}

fn no_temp_files(dir: &Path) {
    let left: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp."))
        .collect();
    assert!(left.is_empty(), "temporary files left: {left:?}");
}

/// `--save-partial` writes the samples so far, each pixel normalized by its
/// own count. The CPU renders in passes over tiles, and a pass interrupted
/// midway leaves a tile with the `N` samples the message names or with one
/// pass more, so: every pixel of a tile with `N` samples is bit for bit the
/// `N`-sample render's (samples `0..N`, same seed: EXR keeps the f32),
/// at least one tile is (`N` is the fewest any pixel got; 64 pixels are
/// asked for, a quarter of a 16 × 16 tile), and every other
/// pixel is a mean of more of the same samples, so its image mean is the
/// `N`-sample render's within 3 % (observed well inside: the Cornell box's
/// image mean at `N` ≥ 8 samples is known to about 0.3 %). A partial image
/// normalized by the samples asked for (10⁶) would be black, one
/// normalized by `N` where a tile had more would be brighter by
/// `(N + n) / N` for the extra pass of `n` (passes grow up to twice, so
/// about 2): neither passes. Observed: `N` = 24, 2,384 of 3,072 pixels
/// exact, the others' mean 1.004 of the 24-sample render's.
#[test]
fn sigint_with_save_partial_writes_the_samples_so_far() {
    let dir = temp_dir("partial");
    let out = dir.join("partial.exr");
    let (code, stderr, took) = interrupted_render(&out, true);
    assert_eq!(code, Some(130), "{stderr}");
    assert!(took < 5.0, "took {took} s to stop");
    let msg = stderr
        .lines()
        .find(|l| l.starts_with("interrupted after "))
        .unwrap_or_else(|| panic!("no partial-save message in: {stderr}"));
    assert!(
        msg.contains("of 1000000 samples per pixel") && msg.contains("wrote the partial image to"),
        "{msg}"
    );
    let spp: u32 = msg["interrupted after ".len()..]
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((1..1_000_000).contains(&spp), "{msg}");
    let img = Image::load(&out).unwrap();
    assert_eq!((img.width, img.height), (64, 48));
    let scene = kdray::scene::load_scene(&scene_path()).unwrap().scene;
    let prepared = PreparedScene::new(scene, AccelKind::Kd);
    let settings = kdray::scene::RenderSettings {
        width: 64,
        height: 48,
        spp,
        ..prepared.scene.settings.clone()
    };
    let n_spp = kdray::cpu::render(&prepared, &settings, None).unwrap().image;
    let exact: Vec<bool> = img.pixels.iter().zip(&n_spp.pixels).map(|(a, b)| a == b).collect();
    let exact_count = exact.iter().filter(|&&e| e).count();
    let (mut sum_p, mut sum_n) = (0.0f64, 0.0f64);
    for ((p, n), e) in img.pixels.iter().zip(&n_spp.pixels).zip(&exact) {
        if !e {
            sum_p += (p.x + p.y + p.z) as f64;
            sum_n += (n.x + n.y + n.z) as f64;
        }
    }
    eprintln!(
        "partial after {spp} spp: {exact_count} of {} pixels are the {spp}-sample render's; the others' mean is {:.4} of it",
        exact.len(),
        if sum_n > 0.0 { sum_p / sum_n } else { 1.0 }
    );
    assert!(
        exact_count >= 64,
        "no whole tile is the {spp}-sample render ({exact_count} pixels)"
    );
    assert!(
        sum_n == 0.0 || (sum_p / sum_n - 1.0).abs() < 0.03,
        "pixels with more samples: {sum_p} vs {sum_n}"
    );
    no_temp_files(&dir);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sigint_without_save_partial_leaves_the_output_alone() {
    let dir = temp_dir("discard");
    let out = dir.join("keep.png");
    std::fs::write(&out, b"the previous image").unwrap();
    let (code, stderr, took) = interrupted_render(&out, false);
    assert_eq!(code, Some(130), "{stderr}");
    assert!(took < 5.0, "took {took} s to stop");
    assert!(
        stderr.contains("was not written (--save-partial keeps the samples so far)"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(&out).unwrap(), b"the previous image");
    no_temp_files(&dir);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A render cancelled before it starts still does its first pass (one
/// sample per pixel) and is exactly the 1-spp render: partial images are
/// normalized by the samples taken, not the samples asked for.
#[test]
fn cancelled_cpu_render_is_normalized_by_samples_taken() {
    let scene = kdray::scene::load_scene(&scene_path()).unwrap().scene;
    let prepared = PreparedScene::new(scene, AccelKind::Kd);
    let mut settings = prepared.scene.settings.clone();
    settings.width = 40;
    settings.height = 30;
    settings.spp = 64;
    let cancel = AtomicBool::new(true);
    let partial = kdray::cpu::render_cancellable(&prepared, &settings, None, Some(&cancel)).unwrap();
    assert!(partial.cancelled);
    assert_eq!(partial.spp_done, 1);
    let one = kdray::cpu::render(
        &prepared,
        &kdray::scene::RenderSettings {
            spp: 1,
            ..settings.clone()
        },
        None,
    )
    .unwrap();
    assert!(!one.cancelled);
    assert_eq!(one.spp_done, 1);
    assert_eq!(partial.image, one.image);
    // Not cancelled: every sample, flagged complete.
    let full = kdray::cpu::render_cancellable(&prepared, &settings, None, Some(&AtomicBool::new(false))).unwrap();
    assert!(!full.cancelled);
    assert_eq!(full.spp_done, 64);
}

/// `Image::save` writes a temporary sibling and renames it: a failed save
/// leaves the previous file intact and no temporary file behind, and a
/// successful one replaces it whole.
#[test]
fn image_save_is_atomic() {
    let dir = temp_dir("atomic");
    let path = dir.join("img.png");
    let mut img = Image::new(8, 4);
    img.pixels[0] = kdray::math::Vec3::ONE;
    img.save(&path).unwrap();
    let before = std::fs::read(&path).unwrap();
    // An image whose pixel buffer does not match its size is refused
    // before anything is written.
    let broken = Image {
        width: 1 << 20,
        height: 1 << 20,
        pixels: vec![],
    };
    let e = broken.save(&path).unwrap_err().to_string();
    assert!(e.contains("cannot write a 1048576×1048576 image with 0 pixels"), "{e}");
    assert_eq!(std::fs::read(&path).unwrap(), before, "the previous image was touched");
    // A failure after the temporary file is written (the rename onto a
    // non-empty directory fails) removes the temporary file and leaves the
    // target alone.
    let target = dir.join("occupied.png");
    std::fs::create_dir_all(&target).unwrap();
    std::fs::write(target.join("inside"), b"x").unwrap();
    let e = format!("{:#}", img.save(&target).unwrap_err());
    assert!(e.contains("cannot move") && e.contains("into place"), "{e}");
    assert_eq!(std::fs::read(target.join("inside")).unwrap(), b"x");
    no_temp_files(&dir);
    // The EXR path too.
    let exr = dir.join("img.exr");
    img.save(&exr).unwrap();
    let exr_before = std::fs::read(&exr).unwrap();
    assert!(broken.save(&exr).is_err());
    assert_eq!(std::fs::read(&exr).unwrap(), exr_before);
    assert!(img.save(&dir.join("occupied.exr")).is_ok());
    no_temp_files(&dir);
    // A successful save replaces the file.
    img.pixels[1] = kdray::math::Vec3::ONE;
    img.save(&path).unwrap();
    assert_eq!(Image::load(&path).unwrap().get(1, 0), kdray::math::Vec3::ONE);
    assert_ne!(std::fs::read(&path).unwrap(), before);
    std::fs::remove_dir_all(&dir).unwrap();
}
