//! `kdray render SCENE -o OUT --stats-json FILE` run as a user would (the
//! built binary), on both backends: the JSON has the documented fields with
//! values that agree with the arguments, with each other and with the image.
//! The GPU run needs an adapter (lavapipe in CI) and fails without one.

use kdray::image::Image;
use kdray::scene::UpAxis;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn dir() -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli_render");
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Renders the default scene at 40×30, 2 spp on `backend` with `extra`
/// arguments, into files named after `tag` (unique per call: tests run in
/// parallel); returns the stats and the image.
fn render(tag: &str, backend: &str, extra: &[&str]) -> (Value, Image) {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/default.toml");
    let (png, json) = (dir().join(format!("{tag}.png")), dir().join(format!("{tag}.json")));
    let out = Command::new(env!("CARGO_BIN_EXE_kdray"))
        .arg("render")
        .arg(&scene)
        .args([
            "--backend",
            backend,
            "--width",
            "40",
            "--height",
            "30",
            "--spp",
            "2",
            "--quiet",
        ])
        .args(extra)
        .arg("-o")
        .arg(&png)
        .arg("--stats-json")
        .arg(&json)
        .output()
        .expect("run kdray");
    assert!(
        out.status.success(),
        "kdray render --backend {backend} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stats: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    (stats, Image::load(&png).unwrap())
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing or not a number in {v}"))
}

fn check_common(s: &Value, img: &Image, backend: &str) {
    assert_eq!(s["backend"], backend);
    assert_eq!((num(s, "width"), num(s, "height"), num(s, "spp")), (40.0, 30.0, 2.0));
    assert_eq!((img.width, img.height), (40, 30));
    // The cow on a floor quad, and spheres.
    assert!(num(s, "triangles") > 5800.0 && num(s, "spheres") > 0.0, "{s}");
    assert!(
        num(s, "nodes") > 1.0 && num(s, "leaves") > 1.0 && num(s, "tree_depth") > 0.0,
        "{s}"
    );
    // `max_depth` is the scene's key (default.toml says 8), not the tree's.
    assert_eq!(num(s, "max_depth"), 8.0, "{s}");
    assert!(num(s, "build_ms") > 0.0 && num(s, "render_ms") > 0.0, "{s}");
    // At least one camera ray per sample, and the rate is rays over time.
    let (rays, ms) = (num(s, "rays"), num(s, "render_ms"));
    assert!(rays >= 40.0 * 30.0 * 2.0, "{s}");
    let rate = rays / (ms / 1e3);
    assert!((num(s, "rays_per_s") - rate).abs() <= 1e-6 * rate, "{s}");
    assert_eq!(num(s, "nan_pixels"), 0.0);
    assert_eq!(img.non_finite_count(), 0);
}

#[test]
fn cpu_render_writes_stats_json() {
    let (s, img) = render("cpu", "cpu", &[]);
    check_common(&s, &img, "cpu");
    assert_eq!(s["kd_build"], "exact", "{s}");
    assert_eq!(num(&s, "setup_ms"), 0.0, "{s}");
    assert!(s["features"].is_null() && s["adapter"].is_null(), "{s}");
}

#[test]
fn gpu_render_writes_stats_json() {
    let (s, img) = render("gpu", "gpu", &[]);
    check_common(&s, &img, "gpu");
    // Setup (device, uploads, compile) is measured apart from the render.
    assert!(num(&s, "setup_ms") > 0.0, "{s}");
    assert!(s["adapter"].as_str().is_some_and(|a| !a.is_empty()), "{s}");
    // The specialized kernel's features: the default scene has all three.
    let f = &s["features"];
    for key in ["spheres", "triangles", "glass"] {
        assert_eq!(f[key].as_bool(), Some(true), "{key}: {s}");
    }
}

/// `--kd-build binned` builds another tree (recorded in the stats) of the
/// same scene, rendering the same picture.
#[test]
fn kd_build_binned_is_recorded_and_renders_the_same_scene() {
    let (exact, a) = render("exact", "cpu", &[]);
    let (binned, b) = render("binned", "cpu", &["--kd-build", "binned"]);
    check_common(&binned, &b, "cpu");
    assert_eq!(binned["kd_build"], "binned", "{binned}");
    assert_eq!(exact["kd_build"], "exact", "{exact}");
    // Same rays and seed: only rounding at different cell boundaries can
    // differ, never a primitive.
    let (m, _) = kdray::metrics::compare(&a, &b).unwrap();
    assert!(m.flip_mean < 1e-3, "{m:?}");
}

/// `--accel none` (brute force: every ray tests every primitive) is
/// recorded in the stats (no tree: 0 nodes) and renders the k-d tree's
/// image on both backends, for the Whitted Cornell box (12 triangles and
/// 2 spheres: brute force on lavapipe stays within its loop budget) and
/// the path-traced one at 40 × 30, 4 spp: the same rays and seed meet the
/// same primitives, so every pixel agrees to rounding (1e-4 relative), at
/// most 0.5 % of them otherwise (a hit within rounding of an edge, which
/// the two may resolve differently, and the path that follows it). A wrong
/// brute-force loop (a primitive skipped, the farthest hit kept) changes
/// hundreds of pixels.
#[test]
fn accel_none_renders_the_trees_image() {
    let run = |scene: &str, backend: &str, accel: &str| {
        let tag = format!("accel-{scene}-{backend}-{accel}");
        let (exr, json) = (dir().join(format!("{tag}.exr")), dir().join(format!("{tag}.json")));
        let out = Command::new(env!("CARGO_BIN_EXE_kdray"))
            .arg("render")
            .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(scene))
            .args([
                "--backend",
                backend,
                "--accel",
                accel,
                "--width",
                "40",
                "--height",
                "30",
            ])
            .args(["--spp", "4", "--quiet", "-o"])
            .arg(&exr)
            .arg("--stats-json")
            .arg(&json)
            .output()
            .unwrap();
        assert!(out.status.success(), "{tag}: {}", String::from_utf8_lossy(&out.stderr));
        let stats: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        assert_eq!(stats["accel"], accel, "{stats}");
        assert_eq!(stats["backend"], backend, "{stats}");
        assert_eq!(num(&stats, "nodes") == 0.0, accel == "none", "{stats}");
        Image::load(&exr).unwrap()
    };
    for scene in ["cornell.toml", "cornell_path.toml"] {
        for backend in ["cpu", "gpu"] {
            let (a, b) = (run(scene, backend, "kd"), run(scene, backend, "none"));
            let off = a
                .pixels
                .iter()
                .zip(&b.pixels)
                .filter(|(p, q)| ((**p - **q).abs() / p.abs().max(kdray::math::Vec3::splat(1e-2))).max_element() > 1e-4)
                .count();
            eprintln!(
                "{scene} {backend}: --accel none vs kd: {off} of {} pixels beyond rounding",
                a.pixels.len()
            );
            assert!(off * 200 <= a.pixels.len(), "{scene} {backend}: {off} pixels differ");
            assert!(a.mean().max_element() > 0.01, "{scene} {backend}: black image");
        }
    }
}

/// A quiet GPU render on a machine without a desktop session prints
/// nothing at all: Mesa's device-select layer would otherwise make
/// libwayland print "error: XDG_RUNTIME_DIR is invalid or not set" twice
/// (`quiet_device_select_layer` in src/main.rs).
#[test]
fn quiet_gpu_render_without_a_session_prints_nothing() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/default.toml");
    let png = dir().join("quiet.png");
    let out = Command::new(env!("CARGO_BIN_EXE_kdray"))
        .arg("render")
        .arg(&scene)
        .args([
            "--backend",
            "gpu",
            "--width",
            "16",
            "--height",
            "12",
            "--spp",
            "1",
            "-q",
            "-o",
        ])
        .arg(&png)
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("DISPLAY")
        .env_remove("NODEVICE_SELECT")
        .env_remove("MESA_VK_DEVICE_SELECT")
        .env_remove("MESA_VK_DEVICE_SELECT_FORCE_DEFAULT_DEVICE")
        .env_remove("DRI_PRIME")
        .output()
        .expect("run kdray");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert_eq!(stderr, "", "a -q render should print nothing");
    assert!(out.stdout.is_empty(), "{}", String::from_utf8_lossy(&out.stdout));
}

/// Renders the default scene on the CPU at 40×30, 2 spp, into `out` with
/// `--reference reference` (not quiet); returns stdout.
fn render_against(reference: &Path, out: &str) -> String {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/default.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_kdray"))
        .arg("render")
        .arg(&scene)
        .args([
            "--backend",
            "cpu",
            "--width",
            "40",
            "--height",
            "30",
            "--spp",
            "2",
            "-o",
        ])
        .arg(dir().join(out))
        .arg("--reference")
        .arg(reference)
        .output()
        .expect("run kdray");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// `--reference x.png` reports the error and says that an 8-bit PNG clamps
/// radiance (so RMSE against it is not the radiance error).
#[test]
fn png_reference_gets_a_clamping_note() {
    // `standard`: the PNG is the radiance clamped to [0, 1] and sRGB
    // encoded (the default tone curve would map it otherwise), so reading
    // it back gives this render's clamped radiance.
    let (_, img) = render("ref_src", "cpu", &["--tonemap", "standard"]);
    let png = dir().join("ref_src_copy.png");
    img.save(&png).unwrap();
    let stdout = render_against(&png, "ref_test.png");
    assert!(
        stdout.contains("vs ref    ") && stdout.contains("FLIP mean"),
        "{stdout}"
    );
    assert!(
        stdout.contains("is 8-bit sRGB: a PNG holds radiance clamped to [0, 1]"),
        "{stdout}"
    );

    // An EXR reference holds the radiance: no note.
    let exr = dir().join("ref_src_copy.exr");
    img.save(&exr).unwrap();
    let stdout = render_against(&exr, "ref_test_exr.png");
    assert!(stdout.contains("vs ref    ") && !stdout.contains("8-bit"), "{stdout}");

    // --stats-json has the same figures, also with --quiet. The reference
    // is this render read back from its PNG: the same picture (FLIP 0), but
    // without the radiance above 1 the PNG clamped (RMSE > 0).
    let (s, _) = render("ref_json", "cpu", &["--reference", exr.to_str().unwrap()]);
    assert!(
        s["reference"].as_str().is_some_and(|p| p.ends_with("ref_src_copy.exr")),
        "{s}"
    );
    assert_eq!(num(&s["error"], "flip_mean"), 0.0, "{s}");
    assert!(num(&s["error"], "rmse") > 0.0 && num(&s["error"], "psnr") > 40.0, "{s}");
    assert!(num(&s["error"], "rel_mse") >= 0.0, "{s}");
    let (plain, _) = render("ref_none", "cpu", &[]);
    assert!(plain["reference"].is_null() && plain["error"].is_null(), "{plain}");
}

/// A reader that goes away (`kdray render … | head -1`) does not turn a
/// finished render into a panic: the image is still written and the exit
/// status is 0 (`println!` panics on a broken pipe, since Rust ignores
/// SIGPIPE).
#[test]
fn closed_stdout_still_writes_the_image() {
    use std::process::Stdio;
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tri.obj");
    let png = dir().join("closed_stdout.png");
    let _ = std::fs::remove_file(&png);
    let mut child = Command::new(env!("CARGO_BIN_EXE_kdray"))
        .arg("render")
        .arg(&model)
        .args([
            "--backend",
            "cpu",
            "--width",
            "16",
            "--height",
            "12",
            "--spp",
            "1",
            "-o",
        ])
        .arg(&png)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run kdray");
    // Close the read end before kdray prints anything.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{:?}: {stderr}", out.status);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(Image::load(&png).unwrap().width, 16);
}

/// `--up z` stands a Z-up model upright: its z extent becomes the height
/// above the ground plane, which the summary counts apart. A scene file
/// refuses `--up` (its meshes have `rotate`).
#[test]
fn up_axis_turns_an_obj_model() {
    let dir = dir().join("up");
    std::fs::create_dir_all(&dir).unwrap();
    // A thin, tall triangle along +z: upright only when z is up.
    let model = dir.join("tall_z.obj");
    std::fs::write(&model, "v -0.1 0 0\nv 0.1 0 0\nv 0 0 1\nf 1 2 3\n").unwrap();
    let run = |extra: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_kdray"))
            .arg("render")
            .arg(&model)
            .args(["--backend", "cpu", "--width", "8", "--height", "6", "--spp", "1"])
            .args(extra)
            .arg("-o")
            .arg(dir.join("out.png"))
            .arg("--stats-json")
            .arg(dir.join("s.json"))
            .output()
            .expect("run kdray");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let stdout = run(&[]);
    assert!(
        stdout.contains(": 1 triangle + 2 ground, 0 spheres, 2 lights"),
        "{stdout}"
    );

    let model_height = |up: UpAxis| {
        let loaded = kdray::scene::scene_for_model_up(&model, up).unwrap();
        let n = loaded.scene.triangles.len() - loaded.ground_triangles;
        let t = &loaded.scene.triangles[..n];
        let ys = t.iter().flat_map(|t| t.v.map(|p| p.y));
        let (lo, hi) = ys.fold((f32::MAX, f32::MIN), |(lo, hi), y| (lo.min(y), hi.max(y)));
        hi - lo
    };
    assert_eq!(model_height(UpAxis::PosY), 0.0);
    assert_eq!(model_height(UpAxis::PosZ), 1.0);
    assert_eq!(model_height(UpAxis::NegZ), 1.0);
    // +z up puts the tip (z = 1) on top, -z up below.
    let tip_y = |up: UpAxis| up.to_y_up(kdray::math::Vec3::new(0.0, 0.0, 1.0)).y;
    assert_eq!((tip_y(UpAxis::PosZ), tip_y(UpAxis::NegZ)), (1.0, -1.0));
    // The renders differ: the triangle stands (z up) or lies flat (y up).
    let image = || Image::load(&dir.join("out.png")).unwrap();
    run(&["--up", "z"]);
    let upright = image();
    run(&["--up", "y"]);
    let flat = image();
    let (m, _) = kdray::metrics::compare(&upright, &flat).unwrap();
    assert!(m.rmse > 1e-3, "--up z rendered the same image as --up y: {m:?}");
    run(&["--up", "-z"]);

    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/default.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_kdray"))
        .arg("render")
        .arg(&scene)
        .args(["--up", "z", "-o"])
        .arg(dir.join("never.png"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--up applies to models"), "{stderr}");
    assert!(!dir.join("never.png").exists());
}

/// A render compared with an identical image (the same scene, seed and
/// backend, saved as EXR) has no error: PSNR is infinite, printed as such
/// (not as a made-up 999 dB) and written as `null` in `--stats-json`.
#[test]
fn identical_reference_has_infinite_psnr() {
    // Any 40×30 image serves as the first run's reference.
    let black = dir().join("ident_black.exr");
    Image::new(40, 30).save(&black).unwrap();
    render_against(&black, "ident_src.exr");
    let exr = dir().join("ident_src.exr");
    let stdout = render_against(&exr, "ident_test.exr");
    assert!(stdout.contains("PSNR infinite (identical images)"), "{stdout}");
    assert!(!stdout.contains("999"), "{stdout}");
    let (s, _) = render("ident_json", "cpu", &["--reference", exr.to_str().unwrap()]);
    let e = &s["error"];
    assert_eq!(num(e, "rmse"), 0.0, "{s}");
    assert_eq!(num(e, "flip_mean"), 0.0, "{s}");
    assert!(e["psnr"].is_null(), "PSNR of identical images is null in JSON: {s}");
}

/// `--backend auto` (the default) renders on a hardware GPU and otherwise on
/// the CPU, saying which and why, and `--stats-json` records the request,
/// the choice and the reason; `--backend gpu` still uses a software GPU
/// (lavapipe in CI, where auto must pick the CPU); `kdray adapters` names
/// what auto would pick.
#[test]
fn auto_backend_prefers_the_cpu_to_a_software_gpu() {
    let dir = dir().join("auto");
    std::fs::create_dir_all(&dir).unwrap();
    let best = kdray::gpu::context::best_adapter_info().expect("GPU tests need an adapter (lavapipe in CI)");
    let software = best.device_type == wgpu::DeviceType::Cpu;
    let expect = if software { "cpu" } else { "gpu" };
    let run = |extra: &[&str], tag: &str| {
        let json = dir.join(format!("{tag}.json"));
        let out = Command::new(env!("CARGO_BIN_EXE_kdray"))
            .args([
                "render",
                "scenes/default.toml",
                "--width",
                "16",
                "--height",
                "12",
                "--spp",
                "1",
            ])
            .args(extra)
            .arg("-o")
            .arg(dir.join(format!("{tag}.png")))
            .arg("--stats-json")
            .arg(&json)
            .env("NODEVICE_SELECT", "1")
            .output()
            .expect("run kdray");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        (String::from_utf8_lossy(&out.stdout).into_owned(), v)
    };
    let (stdout, v) = run(&[], "default");
    assert_eq!(v["backend"], expect, "{stdout}");
    assert_eq!(v["backend_requested"], "auto");
    let note = v["backend_note"].as_str().expect("a reason for the choice");
    assert!(stdout.contains(&format!("backend   {note}")), "{stdout}");
    assert!(stdout.contains(&format!("render    {expect}")), "{stdout}");
    if software {
        assert!(
            note.contains("software rasterizer") && note.contains(&best.name),
            "{note}"
        );
    }
    let (stdout, v) = run(&["--backend", "gpu"], "gpu");
    assert_eq!(v["backend"], "gpu", "{stdout}");
    assert_eq!(v["backend_note"], Value::Null);
    assert!(!stdout.contains("backend   "), "{stdout}");

    let out = Command::new(env!("CARGO_BIN_EXE_kdray"))
        .arg("adapters")
        .env("NODEVICE_SELECT", "1")
        .output()
        .expect("run kdray");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains(&format!("auto      {expect} (")), "{stdout}");
}

/// Without `-o` the output is named after the input (`tall.obj` →
/// `tall.png`, in the current directory) and never overwrites a file: the
/// next render writes `tall-2.png`. `-q` still prints the `--reference`
/// error line, the result the user asked for.
#[test]
fn default_output_name_comes_from_the_input_and_never_overwrites() {
    let dir = dir().join("default_name");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("tall.obj"), "v -0.1 0 0\nv 0.1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let run = |extra: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_kdray"))
            .args([
                "render",
                "tall.obj",
                "--backend",
                "cpu",
                "--width",
                "8",
                "--height",
                "6",
                "--spp",
                "1",
            ])
            .args(extra)
            .current_dir(&dir)
            .output()
            .expect("run kdray");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    assert!(run(&[]).contains("wrote     tall.png"));
    let first = std::fs::read(dir.join("tall.png")).unwrap();
    assert!(run(&[]).contains("wrote     tall-2.png"));
    assert_eq!(
        std::fs::read(dir.join("tall.png")).unwrap(),
        first,
        "tall.png was overwritten"
    );
    let quiet = run(&["-q", "--reference", "tall.png", "-o", "q.png"]);
    assert!(quiet.starts_with("vs ref    tall.png: RMSE "), "{quiet}");
    assert_eq!(quiet.lines().count(), 1, "-q printed more than the error line: {quiet}");
}

/// Runs `kdray render ARGS` and returns (exit code, stdout, stderr).
fn kdray_render(args: &[&std::ffi::OsStr]) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_kdray"))
        .arg("render")
        .args(args)
        .output()
        .expect("run kdray");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The cow, stored Z-up (`y` and `z` swapped, winding kept), so that
/// `--up z` and the written mesh's `up` key have work to do.
fn z_up_cow(dir: &Path) -> PathBuf {
    let cow = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/meshes/cow.obj")).unwrap();
    let text: String = cow
        .lines()
        .map(|l| match l.split_whitespace().collect::<Vec<_>>()[..] {
            ["v", x, y, z] => format!("v {x} {} {y}\n", -z.parse::<f64>().unwrap()),
            _ => format!("{l}\n"),
        })
        .collect();
    let path = dir.join("cow_z_up.obj");
    std::fs::write(&path, text).unwrap();
    path
}

/// `--write-scene` writes the scene generated around a bare model, with the
/// camera flags' changes, and rendering the written file gives the same
/// image, bit for bit (EXR), on the CPU (path, a bare model's default) and
/// on the GPU (whitted).
#[test]
fn written_scene_renders_the_same_image() {
    let dir = dir().join("write_scene");
    std::fs::create_dir_all(&dir).unwrap();
    let model = z_up_cow(&dir);
    let scene = dir.join("cow.toml");
    let _ = std::fs::remove_file(&scene);
    let small = ["--width", "48", "--height", "36", "--spp", "2", "-q"].map(std::ffi::OsStr::new);
    for backend in ["cpu", "gpu"] {
        let (a, b) = (
            dir.join(format!("a_{backend}.exr")),
            dir.join(format!("b_{backend}.exr")),
        );
        let mut args: Vec<&std::ffi::OsStr> = vec![model.as_os_str()];
        args.extend(
            [
                "--up",
                "z",
                "--azimuth",
                "130",
                "--elevation",
                "30",
                "--backend",
                backend,
            ]
            .map(std::ffi::OsStr::new),
        );
        args.extend(small);
        // The GPU renders whitted only (a bare model's default is path).
        if backend == "gpu" {
            args.extend(["--integrator", "whitted"].map(std::ffi::OsStr::new));
        }
        args.extend([
            "--write-scene".as_ref(),
            scene.as_os_str(),
            "-o".as_ref(),
            a.as_os_str(),
        ]);
        let (code, _, err) = kdray_render(&args);
        assert_eq!(code, Some(0), "{err}");
        let text = std::fs::read_to_string(&scene).unwrap();
        assert!(
            text.contains("up = \"z\"") && text.contains("type = \"mesh\""),
            "{text}"
        );
        // Numbers are the shortest decimals of their f32 (at most 9
        // significant digits; the f64 of an f32 has up to 17), and keys the
        // integrator does not read are left out.
        for token in text.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-')) {
            let mantissa = token.split('e').next().unwrap_or_default();
            let digits: String = mantissa.chars().filter(char::is_ascii_digit).collect();
            let significant = digits.trim_start_matches('0').trim_end_matches('0').len();
            assert!(significant <= 9, "`{token}` is not a shortest f32 decimal in:\n{text}");
        }
        let whitted = backend == "gpu";
        assert_eq!(text.contains("light_samples"), whitted, "{backend}:\n{text}");
        assert_eq!(text.contains("shadows_through_glass"), whitted, "{backend}:\n{text}");
        let (code, _, err) = kdray_render(&[
            scene.as_os_str(),
            "--backend".as_ref(),
            backend.as_ref(),
            "-q".as_ref(),
            "-o".as_ref(),
            b.as_os_str(),
        ]);
        assert_eq!(code, Some(0), "{err}");
        let (ia, ib) = (Image::load(&a).unwrap(), Image::load(&b).unwrap());
        assert!(ia.mean().length() > 0.01, "black render");
        assert!(ia == ib, "{backend}: the written scene renders a different image");
    }
    // The orbit moved the camera: 130° round from the front (+z), 30° up.
    let loaded = kdray::scene::load_scene(&scene).unwrap();
    let c = loaded.scene.camera;
    let d = (c.eye - c.look_at).normalize();
    assert!((d.y - 0.5).abs() < 1e-5, "elevation: {d}");
    let az = d.x.atan2(d.z).to_degrees();
    assert!((az - 130.0).abs() < 1e-3, "azimuth {az}");

    // A scene file is already a scene: refused before anything is written.
    let toml_in = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/default.toml");
    let never = dir.join("never.toml");
    let (code, _, err) = kdray_render(&[toml_in.as_os_str(), "--write-scene".as_ref(), never.as_os_str()]);
    assert_ne!(code, Some(0));
    assert!(err.contains("is already a scene file"), "{err}");
    assert!(!never.exists());
}

/// The camera flags reach the camera (read back from the written scene),
/// change the image, and impossible cameras are refused with the value.
#[test]
fn camera_flags_place_the_camera() {
    let dir = dir().join("camera_flags");
    std::fs::create_dir_all(&dir).unwrap();
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/meshes/cow.obj");
    let scene = dir.join("s.toml");
    let run = |extra: &[&str], out: &str| {
        let png = dir.join(out);
        let mut args: Vec<&std::ffi::OsStr> = vec![model.as_os_str()];
        args.extend(
            [
                "--backend",
                "cpu",
                "--width",
                "32",
                "--height",
                "24",
                "--spp",
                "1",
                "-q",
            ]
            .map(std::ffi::OsStr::new),
        );
        args.extend(extra.iter().map(std::ffi::OsStr::new));
        args.extend([
            "--write-scene".as_ref(),
            scene.as_os_str(),
            "-o".as_ref(),
            png.as_os_str(),
        ]);
        let r = kdray_render(&args);
        (r, png)
    };
    let ((code, _, err), front) = run(&[], "front.png");
    assert_eq!(code, Some(0), "{err}");
    let framed = kdray::scene::load_scene(&scene).unwrap().scene.camera;
    let ((code, _, err), placed) = run(
        &["--eye", "1,2,-3", "--look-at", "0,0.1,0", "--fov", "25"],
        "placed.png",
    );
    assert_eq!(code, Some(0), "{err}");
    let c = kdray::scene::load_scene(&scene).unwrap().scene.camera;
    use kdray::math::Vec3;
    assert_eq!(
        (c.eye, c.look_at, c.vfov_deg),
        (Vec3::new(1.0, 2.0, -3.0), Vec3::new(0.0, 0.1, 0.0), 25.0)
    );
    // --distance is in bounding-sphere radii: 3.44 is about the framing's.
    let ((code, _, err), _) = run(&["--distance", "6.88"], "far.png");
    assert_eq!(code, Some(0), "{err}");
    let far = kdray::scene::load_scene(&scene).unwrap().scene.camera;
    let ratio = far.eye.distance(far.look_at) / framed.eye.distance(framed.look_at);
    assert!((ratio - 2.0).abs() < 0.01, "distance ratio {ratio}");
    let (a, b) = (Image::load(&front).unwrap(), Image::load(&placed).unwrap());
    assert!(
        kdray::metrics::compare(&a, &b).unwrap().0.rmse > 1e-3,
        "the camera did not move"
    );

    for (extra, want) in [
        (&["--elevation", "90"][..], "--elevation 90 is out of range"),
        (&["--fov", "0"][..], "--fov 0 is out of range"),
        (&["--distance", "-1"][..], "--distance -1 must be a positive"),
        (&["--eye", "0,1"][..], "is not three numbers"),
        (
            &["--eye", "0,5,0", "--look-at", "0,0,0"][..],
            "parallel to the camera's up",
        ),
        (&["--eye", "1,1,1", "--azimuth", "3"][..], "cannot be used with"),
    ] {
        let ((code, _, err), _) = run(extra, "never.png");
        assert_ne!(code, Some(0), "{extra:?}");
        assert!(err.contains(want), "{extra:?}: {err}");
    }
}

/// `--integrator` reaches the render and its stats on both backends; a
/// bare model is path traced by default; the GPU's path image is the
/// CPU's (never a Whitted image instead).
#[test]
fn integrator_flag_on_both_backends() {
    let (s, _) = render("integrator_path", "cpu", &["--integrator", "path"]);
    assert_eq!(s["integrator"], "path");
    let (s, _) = render("integrator_whitted", "cpu", &[]);
    assert_eq!(s["integrator"], "whitted", "a scene file without the key is whitted");
    let (s, cpu_png) = render("integrator_path_cpu", "cpu", &["--integrator", "path"]);
    assert_eq!(s["integrator"], "path");
    let (s, gpu_png) = render("integrator_path_gpu", "gpu", &["--integrator", "path"]);
    assert_eq!(
        (s["integrator"].as_str(), s["backend"].as_str()),
        (Some("path"), Some("gpu"))
    );
    // 8-bit PNGs of images equal to rounding: FLIP 0 but for a rare
    // quantization step.
    let (m, _) = kdray::metrics::compare(&gpu_png, &cpu_png).unwrap();
    assert!(
        m.flip_mean < 1e-3,
        "GPU and CPU path images differ: FLIP {}",
        m.flip_mean
    );
    let (s, _) = render("integrator_auto", "auto", &["--integrator", "path"]);
    assert_eq!(s["backend"], "cpu");
    assert!(
        s["backend_note"].as_str().unwrap().contains("software rasterizer"),
        "{s}"
    );

    let dir = dir();

    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/meshes/cow.obj");
    let json = dir.join("bare_model.json");
    let png = dir.join("bare_model.png");
    let (code, _, err) = kdray_render(&[
        model.as_os_str(),
        "--backend".as_ref(),
        "cpu".as_ref(),
        "--width".as_ref(),
        "16".as_ref(),
        "--height".as_ref(),
        "12".as_ref(),
        "--spp".as_ref(),
        "1".as_ref(),
        "-q".as_ref(),
        "-o".as_ref(),
        png.as_os_str(),
        "--stats-json".as_ref(),
        json.as_os_str(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    let s: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(s["integrator"], "path");
}

/// Whitted traces no ray through a transmissive pbr material (it is never
/// a delta BSDF): a render with whitted says so, naming the materials, on
/// the transmission model with `--integrator whitted`; with the path
/// integrator it does not.
#[test]
fn whitted_warns_about_transmissive_pbr() {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gltf/transmission_sphere.gltf");
    let run = |integrator: &str| {
        let png = dir().join(format!("transmission_{integrator}.png"));
        let out = Command::new(env!("CARGO_BIN_EXE_kdray"))
            .arg("render")
            .arg(&model)
            .args(["--backend", "cpu", "--width", "8", "--height", "8", "--spp", "1", "-q"])
            .args(["--integrator", integrator, "-o"])
            .arg(&png)
            .output()
            .expect("run kdray");
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(out.status.success(), "{stderr}");
        stderr
    };
    let w = run("whitted");
    let line = w
        .lines()
        .find(|l| l.contains("traces no rays through transmissive pbr materials"))
        .unwrap_or_else(|| panic!("no warning in {w}"));
    assert!(
        line.contains("transmission_sphere.gltf") && line.contains("3 materials (thin amber"),
        "{line}"
    );
    let p = run("path");
    assert!(!p.contains("transmissive"), "{p}");
}
