//! The viewer, driven headlessly: the progressive session (GPU on lavapipe
//! and CPU) converges, picking finds the object under the cursor, material
//! edits change the image, debug views render, and the real window runs
//! under Xvfb (`kdray view --frames N --screenshot FILE`).

use kdray::gpu::GpuContext;
use kdray::image::Image;
use kdray::render::Backend;
use kdray::render::PreparedScene;
use kdray::scene::Bsdf;
use kdray::viewer::session::{self, RenderParams, Session, ViewMode};
use std::path::Path;

const W: u32 = 48;
const H: u32 = 36;

fn prepared() -> PreparedScene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/default.toml");
    session::load(&path).expect("default scene loads").0
}

fn params(p: &PreparedScene, backend: Backend) -> RenderParams {
    RenderParams {
        width: W,
        height: H,
        backend,
        ..RenderParams::of_scene(p)
    }
}

fn rms(a: &Image, b: &Image) -> f64 {
    assert_eq!((a.width, a.height), (b.width, b.height));
    let s: f64 = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .map(|(x, y)| (*x - *y).length_squared() as f64)
        .sum();
    (s / a.pixels.len() as f64).sqrt()
}

/// Successive accumulated images must get closer: `d(k) = rms(I_{k+1} - I_k)`
/// falls like `1/k`.
fn assert_converges(session: &mut Session, passes: usize) {
    let mut images = Vec::new();
    for _ in 0..passes {
        session.step().expect("pass renders");
        images.push(session.image());
    }
    assert_eq!(session.samples() as usize, passes);
    let d: Vec<f64> = images.windows(2).map(|w| rms(&w[0], &w[1])).collect();
    let early = (d[0] + d[1] + d[2]) / 3.0;
    let late = (d[d.len() - 1] + d[d.len() - 2] + d[d.len() - 3]) / 3.0;
    assert!(early > 0.0, "successive images are identical: {d:?}");
    assert!(late * 3.0 < early, "no convergence: successive differences {d:?}");
    assert!(images.last().unwrap().mean().length() > 0.01, "image is black");
}

#[test]
fn gpu_session_converges_and_restarts_on_change() {
    let ctx = GpuContext::new().expect("a GPU adapter (lavapipe in CI)");
    let p = prepared();
    let mut s = Session::new(p, Some(std::sync::Arc::new(ctx)));
    assert!(s.gpu_error().is_none(), "{:?}", s.gpu_error());
    let params = params(s.prepared(), Backend::Gpu);
    s.set_params(params.clone());
    assert_converges(&mut s, 12);
    // Any change (here the field of view) restarts the accumulation.
    let mut moved = params;
    moved.camera.vfov_deg += 5.0;
    s.set_params(moved);
    assert_eq!(s.samples(), 0);
    s.step().unwrap();
    assert_eq!(s.samples(), 1);
}

/// A resting view's passes grow (`RenderParams::grow_passes`, as the
/// window renders): the first pass after a change is 1 sample, so a move
/// shows at once; on the GPU the next ones take at least the samples one
/// invocation renders per dispatch in `render` (8 on lavapipe), which is
/// what brings the viewer to `render`'s rays/s (`kdray bench --viewer`);
/// a change starts again at 1.
#[test]
fn gpu_resting_passes_grow_to_a_dispatch_of_samples() {
    let ctx = GpuContext::new().expect("a GPU adapter (lavapipe in CI)");
    let floor = kdray::gpu::renderer::LavapipeLimits::of(&ctx.info).samples_per_invocation;
    let mut s = Session::new(prepared(), Some(std::sync::Arc::new(ctx)));
    let mut p = params(s.prepared(), Backend::Gpu);
    p.grow_passes = true;
    s.set_params(p.clone());
    s.step().unwrap();
    assert_eq!(s.samples(), 1);
    s.step().unwrap();
    assert!(s.samples() > floor, "second pass: {} samples in all", s.samples());
    p.camera.vfov_deg += 5.0;
    s.set_params(p);
    s.step().unwrap();
    assert_eq!(s.samples(), 1);
}

#[test]
fn cpu_session_converges() {
    let p = prepared();
    let mut s = Session::new(p, None);
    let params = params(s.prepared(), Backend::Cpu);
    s.set_params(params);
    assert_converges(&mut s, 10);
}

/// The viewer shows what `kdray render` renders: its pass `k` is one sample
/// per pixel at seed `seed + k · 0x9E3779B9` (wrapping), so after `n`
/// passes its image is the mean of `n` one-sample `kdray render` images at
/// those seeds, to f32 rounding of the sum (1e-6 relative), on the CPU
/// (4 passes) and the GPU (2; each `kdray render --backend gpu` builds its
/// kernel). A viewer that shaded, lit, sampled or normalized otherwise
/// than the renderer would differ by far more.
#[test]
fn viewer_image_is_kdray_renders() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("viewer-vs-render");
    std::fs::create_dir_all(&dir).unwrap();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/default.toml");
    for (backend, passes) in [(Backend::Cpu, 4u32), (Backend::Gpu, 2)] {
        let p = prepared();
        let seed = p.scene.settings.seed;
        let ctx = (backend == Backend::Gpu).then(|| std::sync::Arc::new(GpuContext::new().expect("a GPU adapter")));
        let mut s = Session::new(p, ctx);
        s.set_params(params(s.prepared(), backend));
        for _ in 0..passes {
            s.step().expect("pass renders");
        }
        let viewer = s.image();
        let mut sum = vec![kdray::math::Vec3::ZERO; (W * H) as usize];
        for k in 0..passes {
            let out = dir.join(format!("{}-{k}.exr", backend.name()));
            let status = std::process::Command::new(env!("CARGO_BIN_EXE_kdray"))
                .args(["render", "--backend", backend.name(), "--spp", "1", "-q"])
                .args(["--width", &W.to_string(), "--height", &H.to_string()])
                .args(["--seed", &seed.wrapping_add(k.wrapping_mul(0x9E37_79B9)).to_string()])
                .arg(&scene)
                .arg("-o")
                .arg(&out)
                .status()
                .unwrap();
            assert!(status.success());
            for (a, b) in sum.iter_mut().zip(&Image::load(&out).unwrap().pixels) {
                *a += *b;
            }
        }
        let inv = 1.0 / passes as f32;
        let worst = viewer
            .pixels
            .iter()
            .zip(&sum)
            .map(|(v, s)| ((*v - *s * inv).abs() / (*s * inv).abs().max(kdray::math::Vec3::splat(1e-3))).max_element())
            .fold(0.0f32, f32::max);
        eprintln!(
            "{}: viewer vs kdray render after {passes} passes: worst relative difference {worst:.2e}",
            backend.name()
        );
        assert!(viewer.mean().length() > 0.01, "black image");
        assert!(
            worst <= 1e-6,
            "{}: the viewer's image is not kdray render's ({worst})",
            backend.name()
        );
    }
}

#[test]
fn picking_and_material_edit_change_the_image() {
    let ctx = GpuContext::new().expect("a GPU adapter (lavapipe in CI)");
    let p = prepared();
    let names: Vec<String> = p.scene.materials.iter().map(|m| m.name.clone()).collect();
    // The cow stands in the middle of the default view, behind the gold
    // sphere in the front row.
    let (_, mat) = session::pick(&p, &p.scene.camera, 0.5, 0.45, W, H).expect("something under the centre");
    assert_eq!(names[mat as usize], "cow");
    let (_, gold) = session::pick(&p, &p.scene.camera, 0.5, 0.65, W, H).expect("the front row");
    assert_eq!(names[gold as usize], "gold");
    // The sky above is empty.
    assert!(session::pick(&p, &p.scene.camera, 0.5, 0.02, W, H).is_none());

    let mut s = Session::new(p, Some(std::sync::Arc::new(ctx)));
    let mut params = params(s.prepared(), Backend::Gpu);
    params.spp_per_pass = 4;
    s.set_params(params.clone());
    s.step().unwrap();
    let before = s.image();
    params.materials[mat as usize].bsdf = Bsdf::Diffuse {
        albedo: kdray::math::Vec3::new(0.9, 0.05, 0.05),
    };
    s.set_params(params);
    assert_eq!(s.samples(), 0, "a material edit restarts accumulation");
    s.step().unwrap();
    let after = s.image();
    // Where the cow is seen directly it turned red: green and blue fall by
    // far more than the noise of 4 spp, red stays.
    let cow: Vec<usize> = (0..W * H)
        .filter(|&i| {
            let (x, y) = (i % W, i / W);
            let (u, v) = ((x as f32 + 0.5) / W as f32, (y as f32 + 0.5) / H as f32);
            session::pick(s.prepared(), &s.prepared().scene.camera, u, v, W, H).map(|(_, m)| m) == Some(mat)
        })
        .map(|i| i as usize)
        .collect();
    assert!(cow.len() > 20, "the cow covers {} pixels", cow.len());
    let mean = |img: &Image| cow.iter().map(|&i| img.pixels[i]).sum::<kdray::math::Vec3>() / cow.len() as f32;
    let (mb, ma) = (mean(&before), mean(&after));
    assert!(
        ma.y < mb.y * 0.5 && ma.z < mb.z * 0.5,
        "cow pixels before {mb:?} after {ma:?}"
    );
    assert!(ma.x > mb.x * 0.5, "cow pixels before {mb:?} after {ma:?}");
}

#[test]
fn debug_views_render() {
    let p = prepared();
    let (normals, _) = session::debug_view(&p, ViewMode::Normals, W, H);
    assert!(normals.mean().length() > 0.1);
    let (depth, _) = session::debug_view(&p, ViewMode::Depth, W, H);
    assert!(depth.mean().length() > 0.05);
    let (heat, max_nodes) = session::debug_view(&p, ViewMode::HeatNodes, W, H);
    assert!(max_nodes > 1, "a k-d tree traversal visits several nodes");
    assert!(heat.mean().length() > 0.01);
    let (_, max_prims) = session::debug_view(&p, ViewMode::HeatPrims, W, H);
    assert!(max_prims >= 1);
    // The session shows debug views as one finished pass.
    let mut s = Session::new(prepared(), None);
    let mut params = params(s.prepared(), Backend::Cpu);
    params.mode = ViewMode::HeatNodes;
    s.set_params(params);
    s.step().unwrap();
    assert!(s.is_done() && s.heat_max() > 1);
}

/// The real window under a virtual X server: it must open, accumulate the
/// requested samples, save the render and exit cleanly; a bad file must be
/// reported, not crash.
#[cfg(feature = "viewer")]
#[test]
fn window_runs_under_xvfb() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("viewer");
    std::fs::create_dir_all(&dir).unwrap();
    let shot = dir.join("view.png");
    let _ = std::fs::remove_file(&shot);
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/default.toml");
    let run = |args: &[&std::ffi::OsStr]| {
        std::process::Command::new("xvfb-run")
            .arg("-a")
            .arg(env!("CARGO_BIN_EXE_kdray"))
            .arg("view")
            .args(args)
            .env("HOME", &dir) // no persisted state from elsewhere
            .output()
            .expect("xvfb-run (apt-get install xvfb)")
    };
    let out = run(&[
        scene.as_os_str(),
        "--width".as_ref(),
        "48".as_ref(),
        "--height".as_ref(),
        "36".as_ref(),
        "--frames".as_ref(),
        "4".as_ref(),
        "--screenshot".as_ref(),
        shot.as_os_str(),
    ]);
    assert!(
        out.status.success(),
        "kdray view failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let img = Image::load(&shot).expect("screenshot written");
    assert_eq!((img.width, img.height), (W, H));
    assert!(img.mean().length() > 0.01, "screenshot is black");

    // The GPU backend: the window must end the render thread (which holds
    // the shared lavapipe device) before eframe tears the device down; a
    // thread left running crashed the process after the screenshot, more
    // often on a loaded machine (3 of 16 runs under `yes` loops).
    let out = run(&[
        scene.as_os_str(),
        "--backend".as_ref(),
        "gpu".as_ref(),
        "--width".as_ref(),
        "48".as_ref(),
        "--height".as_ref(),
        "36".as_ref(),
        "--frames".as_ref(),
        "2".as_ref(),
        "--screenshot".as_ref(),
        shot.as_os_str(),
    ]);
    assert!(
        out.status.success(),
        "kdray view --backend gpu failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );

    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[camera\n").unwrap();
    let out = run(&[
        bad.as_os_str(),
        "--frames".as_ref(),
        "1".as_ref(),
        "--timeout".as_ref(),
        "60".as_ref(),
    ]);
    assert!(!out.status.success(), "a bad scene must fail the --frames run");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml:1:"), "error names the file and line: {err}");
    // Once: the loader's error already starts with the file.
    assert!(!err.contains("bad.toml: "), "file named twice: {err}");
    assert_eq!(err.matches("bad.toml:1:").count(), 1, "error printed twice: {err}");

    // A debug view is complete after one pass, whatever --frames asks.
    let normals = dir.join("normals.png");
    let _ = std::fs::remove_file(&normals);
    let out = run(&[
        scene.as_os_str(),
        "--width".as_ref(),
        "32".as_ref(),
        "--height".as_ref(),
        "24".as_ref(),
        "--frames".as_ref(),
        "3".as_ref(),
        "--mode".as_ref(),
        "normals".as_ref(),
        "--timeout".as_ref(),
        "60".as_ref(),
        "--screenshot".as_ref(),
        normals.as_os_str(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "normals view: {err}");
    assert!(Image::load(&normals).is_ok(), "normals screenshot");
    // xvfb-run sets DISPLAY but no session: Mesa's device-select layer stays
    // off and prints nothing (see `quiet_device_select_layer`).
    assert!(!err.contains("XDG_RUNTIME_DIR"), "{err}");

    // A screenshot that passes the up-front checks (an existing directory,
    // a .png name) but cannot be written fails the run, with the reason.
    #[cfg(target_os = "linux")]
    {
        let out = run(&[
            scene.as_os_str(),
            "--width".as_ref(),
            "32".as_ref(),
            "--height".as_ref(),
            "24".as_ref(),
            "--frames".as_ref(),
            "1".as_ref(),
            "--screenshot".as_ref(),
            "/proc/kdray-view-test.png".as_ref(),
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains("screenshot failed: /proc/kdray-view-test.png"), "{err}");
    }
}

/// Mistakes in `view`'s options fail at once, before any window opens:
/// an automated run with nothing to view, a screenshot format kdray cannot
/// write, `--screenshot` without `--frames`, a size past the limit.
#[cfg(feature = "viewer")]
#[test]
fn bad_view_options_fail_up_front() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("viewer_opts");
    std::fs::create_dir_all(&dir).unwrap();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/default.toml");
    let s = scene.to_str().unwrap();
    let jpg = dir.join("s.jpg");
    for (args, msg) in [
        (vec!["--frames", "1"], "--frames 1 needs a scene file or model"),
        (
            vec![s, "--frames", "1", "--screenshot", jpg.to_str().unwrap()],
            "unsupported output format",
        ),
        (vec![s, "--screenshot", "x.png"], "required arguments were not provided"),
        (
            vec![s, "--frames", "1", "--width", "20000"],
            "20000 is above the maximum, 16384",
        ),
        (vec![s, "--frames", "1", "--height", "4"], "4 is below the minimum, 8"),
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_kdray"))
            .arg("view")
            .args(&args)
            .env("HOME", &dir)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(msg), "{args:?}: expected `{msg}` in {err}");
    }
}

/// `kdray view`'s --up and camera flags reach the viewer's scene (the same
/// [`kdray::scene::CameraChange`] as `render`'s); a refused camera is a
/// load error naming the file.
#[test]
fn view_camera_flags_apply_to_the_input() {
    use kdray::scene::{CameraChange, UpAxis};
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/meshes/cow.obj");
    let (plain, _) = session::load(&model).unwrap();
    let change = CameraChange {
        azimuth_deg: Some(180.0),
        fov_deg: Some(30.0),
        ..Default::default()
    };
    let (turned, _) = session::load_with(&model, Some(UpAxis::PosY), &change).unwrap();
    let (a, b) = (plain.scene.camera, turned.scene.camera);
    assert_eq!(b.vfov_deg, 30.0);
    // From the front (+z) to behind (-z), same distance and height.
    assert!(a.eye.z > a.look_at.z && b.eye.z < b.look_at.z, "{a:?} {b:?}");
    assert!((a.eye.distance(a.look_at) - b.eye.distance(b.look_at)).abs() < 1e-4);
    let bad = CameraChange {
        elevation_deg: Some(91.0),
        ..Default::default()
    };
    let err = format!("{:#}", session::load_with(&model, None, &bad).err().expect("refused"));
    assert!(err.contains("cow.obj") && err.contains("--elevation 91"), "{err}");
}

/// The path integrator in the viewer: `auto` picks as for Whitted (the
/// CPU over lavapipe), and both the CPU and a forced GPU session
/// accumulate it.
#[test]
fn path_integrator_session() {
    let ctx = GpuContext::new().expect("a GPU adapter (lavapipe in CI)");
    let mut s = Session::new(prepared(), Some(std::sync::Arc::new(ctx)));
    let mut p = params(s.prepared(), Backend::Auto);
    p.integrator = kdray::scene::Integrator::Path;
    s.set_params(p.clone());
    assert_eq!(s.backend(), Backend::Cpu);
    assert!(s.auto_reason().contains("software rasterizer"), "{}", s.auto_reason());
    assert_converges(&mut s, 16);
    p.backend = Backend::Gpu;
    s.set_params(p);
    assert_eq!(s.backend(), Backend::Gpu);
    assert_converges(&mut s, 16);
}
