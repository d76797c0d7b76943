//! GPU renderer tests on the real adapter (lavapipe in CI): they fail, not
//! skip, when no adapter exists.

mod support;
use support::gpu_scenes;

use gpu_scenes::*;
use kdray::render::AccelKind;

#[test]
fn renders_every_material_without_nan() {
    let ctx = context();
    let out = render_gpu(&ctx, materials_scene(settings(80, 60, 4)), AccelKind::Kd);
    assert_eq!(out.image.non_finite_count(), 0);
    let m = out.image.mean();
    eprintln!("mean {m:?}, rays {}, {:.1} ms", out.rays, out.render_ms);
    assert!(m.x > 0.02 && m.x < 2.0, "mean {m:?}");
    // At least one camera ray per sample, plus shadow rays.
    assert!(out.rays > 80 * 60 * 4);
}

// The image of the materials scene for eyes: `cargo run --example
// dump_materials -- DIR` (examples/dump_materials.rs).

/// A diffuse floor under a point light, seen from straight above at one
/// sample per pixel: every pixel must match `albedo/π · I · cos θ / d²`
/// evaluated at the hit point of the jittered camera ray (same random
/// numbers as the kernel), up to f32 rounding.
#[test]
fn point_lit_floor_matches_the_analytic_radiance() {
    use kdray::math::Vec3;
    use kdray::scene::{Bsdf, Camera, Light};
    let ctx = context();
    let mut st = settings(48, 48, 1);
    st.background = Vec3::ZERO;
    st.max_depth = 1;
    let mut s = base_scene(st);
    s.camera = Camera {
        eye: Vec3::new(0.0, 2.0, 0.0),
        look_at: Vec3::ZERO,
        up: Vec3::new(0.0, 0.0, -1.0),
        vfov_deg: 60.0,
    };
    let albedo = 0.6;
    let m = add_material(
        &mut s,
        "grey",
        Bsdf::Diffuse {
            albedo: Vec3::splat(albedo),
        },
    );
    add_quad(
        &mut s,
        Vec3::new(-5.0, 0.0, 5.0),
        Vec3::new(10.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -10.0),
        m,
    );
    let lp = Vec3::new(0.3, 1.0, -0.2);
    s.lights.push(Light::Point {
        position: lp,
        intensity: Vec3::splat(2.0),
    });
    let frame = s.camera.frame(48, 48);
    let out = render_gpu(&ctx, s, AccelKind::None);
    assert_eq!(out.image.non_finite_count(), 0);
    let mut worst = 0.0f32;
    for y in 0..48 {
        for x in 0..48 {
            // The same jitter the renderers draw (dims 0, 1 of sample 0).
            let mut rng = kdray::rng::SampleStream::new(y * 48 + x, 0, 7);
            let (jx, jy) = rng.next_2d();
            let d = frame.direction(x as f32 + jx, y as f32 + jy, 48, 48);
            let p = frame.eye + d * (-frame.eye.y / d.y);
            let to_l = lp - p;
            let expect = albedo / std::f32::consts::PI * 2.0 * (to_l.normalize().y) / to_l.length_squared();
            let got = out.image.get(x, y);
            let rel = (got.x - expect).abs() / expect;
            worst = worst.max(rel);
            assert!(got.x == got.y && got.y == got.z);
        }
    }
    eprintln!("worst relative error {worst}");
    assert!(worst < 1e-4, "worst relative error {worst}");
    // One camera ray and one shadow ray per pixel.
    assert_eq!(out.rays, 2 * 48 * 48);
}

/// However the render is split into submissions (many small passes and
/// tiles of rows, or one pass), the image and ray count are identical, and
/// progress is reported after every submission up to the total.
#[test]
fn submission_split_does_not_change_the_image() {
    use kdray::gpu::GpuRenderer;
    use kdray::render::PreparedScene;
    use std::sync::Mutex;
    let ctx = context();
    let st = settings(40, 30, 3);
    let prepared = PreparedScene::new(materials_scene(st.clone()), AccelKind::Kd);
    let mut r = GpuRenderer::new(&ctx, &prepared).unwrap();
    let one = r.render(&st, &|_, _| {}).unwrap();
    // Estimated 3 rays per sample (two lights): 1000 rays makes tiles of 8
    // rows, 4 tiles per sample, one sample per pass.
    r.rays_per_submission = 1000;
    let calls = Mutex::new(Vec::new());
    let split = r
        .render(&st, &|done, total| calls.lock().unwrap().push((done, total)))
        .unwrap();
    let calls = calls.into_inner().unwrap();
    assert!(calls.len() >= 12, "{} submissions", calls.len());
    let total = 40 * 30 * 3;
    assert!(calls.iter().all(|&(_, t)| t == total));
    assert!(calls.windows(2).all(|c| c[0].0 < c[1].0), "progress must increase");
    assert_eq!(calls.last().unwrap().0, total);
    assert!(one.image == split.image, "split render differs");
    assert_eq!(one.rays, split.rays);
}

/// Submissions are sized by measured time: with a time target so small
/// that every budget is one block (after the first two, sized before any
/// submission was timed), a render makes a submission per 8×8 block and
/// sample; with a target so large that only the growth cap limits them,
/// a few. Either way the image and ray count are the default render's bit
/// for bit (exact sums: no split changes a bit), progress rises to the
/// total, and the first submissions are small.
#[test]
fn submissions_sized_by_time_give_the_same_bits() {
    use kdray::gpu::GpuRenderer;
    use kdray::render::PreparedScene;
    use std::sync::Mutex;
    let ctx = context();
    // 24 × 16: 3 × 2 blocks. 60 samples: a few more than the first two
    // submissions take (28 samples each: their estimate is 8 segments of a
    // camera and two shadow rays a sample), so that the 24 after them
    // take one block of one sample each.
    let st = settings(24, 16, 60);
    let prepared = PreparedScene::new(materials_scene(st.clone()), AccelKind::Kd);
    let mut r = GpuRenderer::new(&ctx, &prepared).unwrap();
    let default = r.render(&st, &|_, _| {}).unwrap();
    let default_stats = r.last_submissions();
    eprintln!("default: {default_stats:?}");
    r.target_submission_ms = 1e-9;
    let calls = Mutex::new(Vec::new());
    let tiny = r
        .render(&st, &|done, total| calls.lock().unwrap().push((done, total)))
        .unwrap();
    let tiny_stats = r.last_submissions();
    eprintln!("tiny target: {tiny_stats:?}");
    let calls = calls.into_inner().unwrap();
    let total = 24 * 16 * st.spp as u64;
    assert_eq!(calls.len(), tiny_stats.submissions as usize);
    assert!(calls.windows(2).all(|c| c[0].0 < c[1].0), "progress must increase");
    assert_eq!(calls.last().unwrap().0, total);
    // The first two submissions were sized before any timing (the same
    // size, less than the whole render), every later one is one block of
    // one sample.
    assert!(
        calls[0].0 < total / 2 && calls[1].0 == 2 * calls[0].0,
        "{:?}",
        &calls[..2]
    );
    let later: Vec<u64> = calls.windows(2).skip(1).map(|c| c[1].0 - c[0].0).collect();
    assert!(later.iter().all(|&d| d == 64), "{later:?}");
    assert_eq!(tiny_stats.submissions as u64, 2 + (total - 2 * calls[0].0) / 64);
    r.target_submission_ms = 1e9;
    let huge = r.render(&st, &|_, _| {}).unwrap();
    let huge_stats = r.last_submissions();
    eprintln!("huge target: {huge_stats:?}");
    assert!(huge_stats.submissions < tiny_stats.submissions / 5);
    for (name, out) in [("tiny target", &tiny), ("huge target", &huge)] {
        assert!(out.image == default.image, "{name}: the image differs");
        assert_eq!(out.rays, default.rays, "{name}");
    }
    // GPU time was measured for every submission (timestamps on lavapipe).
    assert!(tiny_stats.total_ms > 0.0 && tiny_stats.max_ms > 0.0);
}

/// Every kind of scene the old ray estimate misjudged is sized alike
/// (Whitted with 3×3 strata per area light, a path-traced glass chain of
/// 16 vertices, emission only, brute force): the first submission's
/// estimate errs high (its real rays are at most `FIRST_SUBMISSION_RAYS`,
/// so it is short on any GPU; checked on a render it does not cover), and
/// a tiny time target with a one-unit cap (every submission one block of
/// one sample) gives the default render's bits and rays. The split is
/// checked on a smaller render: one-block submissions cost 1–25 ms each on
/// lavapipe.
#[test]
fn every_scene_kind_is_sized_by_time_to_the_same_bits() {
    use kdray::gpu::GpuRenderer;
    use kdray::gpu::submit::FIRST_SUBMISSION_RAYS;
    use kdray::render::PreparedScene;
    use kdray::scene::{Integrator, Scene};
    let ctx = context();
    /// A scene of the kind at `w × h`, `spp` samples.
    type Make = fn(u32, u32, u32) -> Scene;
    let kinds: [(&str, Make, AccelKind); 4] = [
        (
            "whitted 3x3 strata",
            |w, h, spp| {
                let mut s = materials_scene(settings(w, h, spp));
                s.settings.light_samples = 3;
                s
            },
            AccelKind::Kd,
        ),
        (
            "path glass chain",
            |w, h, spp| {
                let mut s = materials_scene(settings(w, h, spp));
                s.settings.integrator = Integrator::Path;
                s.settings.max_depth = 16;
                s
            },
            AccelKind::Kd,
        ),
        (
            "emission only",
            |w, h, spp| {
                let st = support::path_scenes::path_settings(w, h, spp, 8, kdray::math::Vec3::ZERO);
                support::path_scenes::emissive_box(0.5, 1.0, st)
            },
            AccelKind::Kd,
        ),
        (
            "brute force",
            |w, h, spp| materials_scene(settings(w, h, spp)),
            AccelKind::None,
        ),
    ];
    for (name, make, accel) in kinds {
        // 32 × 24 × 16: more than the first submission's estimate of every
        // kind (at most 14 samples of this image), so the first is sized
        // by it.
        let (w, h, spp) = (32, 24, 16);
        let prepared = PreparedScene::new(make(w, h, spp), accel);
        let mut r = GpuRenderer::new(&ctx, &prepared).unwrap_or_else(|e| panic!("{name}: {e:#}"));
        let out = r
            .render(&prepared.scene.settings, &|_, _| {})
            .unwrap_or_else(|e| panic!("{name}: {e:#}"));
        let stats = r.last_submissions();
        let first = stats.first_units;
        let rays_per_sample = out.rays as f64 / (w * h * spp) as f64;
        eprintln!("{name}: {rays_per_sample:.1} rays a sample, first submission {first} pixel-samples, {stats:?}");
        assert!(
            first < (w * h * spp) as u64 && stats.submissions > 1,
            "{name}: {stats:?}"
        );
        assert!(
            first as f64 * rays_per_sample <= FIRST_SUBMISSION_RAYS as f64,
            "{name}: the first submission traced about {} rays",
            first as f64 * rays_per_sample
        );

        // 16 × 16 × 3: 4 blocks of 3 samples.
        let prepared = PreparedScene::new(make(16, 16, 3), accel);
        let st = prepared.scene.settings.clone();
        let mut r = GpuRenderer::new(&ctx, &prepared).unwrap_or_else(|e| panic!("{name}: {e:#}"));
        let default = r.render(&st, &|_, _| {}).unwrap_or_else(|e| panic!("{name}: {e:#}"));
        let n_default = r.last_submissions().submissions;
        r.target_submission_ms = 1e-9;
        r.rays_per_submission = 1;
        let tiny = r.render(&st, &|_, _| {}).unwrap_or_else(|e| panic!("{name}: {e:#}"));
        let n = r.last_submissions().submissions;
        assert!(n_default == 1 && n == 12, "{name}: {n_default} then {n} submissions");
        assert!(tiny.image == default.image, "{name}: the split changed the image");
        assert_eq!(tiny.rays, default.rays, "{name}");
    }
}

/// A small image gets dispatch slices (copies of the accumulation, added
/// on the host) so a large GPU has enough workgroups: on lavapipe, which
/// needs none, they are forced on, and the image and rays are the one-copy
/// render's bit for bit.
#[test]
fn accumulation_copies_give_the_same_bits() {
    use kdray::gpu::GpuRenderer;
    use kdray::render::PreparedScene;
    let ctx = context();
    // 64 samples: after the first two submissions (about 14 samples each,
    // sized before any timing), passes of 32 samples (4 slices of 8).
    let st = settings(40, 30, 64);
    let prepared = PreparedScene::new(materials_scene(st.clone()), AccelKind::Kd);
    let mut r = GpuRenderer::new(&ctx, &prepared).unwrap();
    r.target_submission_ms = 1e9;
    let one = r.render(&st, &|_, _| {}).unwrap();
    let expected = if ctx.info.device_type == wgpu::DeviceType::Cpu {
        1
    } else {
        8
    };
    assert_eq!(r.last_submissions().copies, expected);
    r.max_accumulation_copies = 4;
    let four = r.render(&st, &|_, _| {}).unwrap();
    let stats = r.last_submissions();
    eprintln!("four copies: {stats:?}");
    assert_eq!(stats.copies, 4);
    // 5 × 4 blocks in four slices.
    assert_eq!(stats.max_workgroups, 80);
    assert!(four.image == one.image, "copies changed the image");
    assert_eq!(four.rays, one.rays);
}

/// A submission that comes back with its status word at the sentinel (the
/// test hook skips the kernel's status write, as a driver that drops or
/// cuts short a command buffer and reports success would) is a GPU fault:
/// an error naming it and `--backend cpu`, no image, and the renderer
/// refuses later renders. The ray kernel checks its status the same way,
/// and a kernel whose warm-up dispatch leaves the sentinel cannot be built
/// (what `--backend auto` falls back from, before any pixel).
#[test]
fn a_status_word_left_at_its_sentinel_is_a_gpu_fault() {
    use kdray::gpu::{FaultHook, GPU_FAULT_MESSAGE, GpuRenderer};
    use kdray::render::PreparedScene;
    let ctx = context();
    let st = settings(24, 16, 2);
    let prepared = PreparedScene::new(materials_scene(st.clone()), AccelKind::Kd);
    let mut r = GpuRenderer::new(&ctx, &prepared).unwrap();
    r.render(&st, &|_, _| {}).unwrap();
    r.set_fault_hook(Some(FaultHook::SkipStatus)).unwrap();
    let msg = format!(
        "{:#}",
        r.render(&st, &|_, _| {}).err().expect("a skipped status must fail")
    );
    eprintln!("{msg}");
    assert!(
        msg.contains(GPU_FAULT_MESSAGE) && msg.contains("sentinel") && msg.contains("--backend cpu"),
        "{msg}"
    );
    // Refused from now on, even with the normal kernel back.
    r.set_fault_hook(None).unwrap();
    let again = format!("{:#}", r.render(&st, &|_, _| {}).err().expect("refused"));
    assert!(again.contains("stopped after a GPU fault"), "{again}");
    // The ray kernel.
    let mut r = GpuRenderer::new(&ctx, &prepared).unwrap();
    r.set_fault_hook(Some(FaultHook::SkipStatus)).unwrap();
    let ray = kdray::math::Ray::new(kdray::math::Vec3::new(0.0, 1.0, 5.0), -kdray::math::Vec3::Z);
    let msg = format!("{:#}", r.trace_rays(&[(ray, f32::MAX)]).expect_err("must fail"));
    assert!(msg.contains(GPU_FAULT_MESSAGE) && msg.contains("sentinel"), "{msg}");
    // The warm-up dispatch of a build.
    let mut r = GpuRenderer::new(&ctx, &prepared).unwrap();
    let msg = format!(
        "{:#}",
        r.set_fault_hook(Some(FaultHook::SkipStatusAlways))
            .expect_err("must fail")
    );
    eprintln!("{msg}");
    assert!(
        msg.contains(GPU_FAULT_MESSAGE) && msg.contains("first dispatch"),
        "{msg}"
    );
}

/// A submission that does not finish within its wait's bound (the hook
/// makes every invocation spin, about 4 s for the one workgroup on
/// llvmpipe (`FaultHook::wgsl`), past a 200 ms bound) is a GPU fault, not a hang and not an
/// image; the same render without the hook and the same bound (10–30 ms
/// on the loaded 2-core machine) succeeds.
#[test]
fn a_stalled_submission_is_a_gpu_fault() {
    use kdray::gpu::{FaultHook, GPU_FAULT_MESSAGE, GpuRenderer};
    use kdray::render::PreparedScene;
    use std::time::Duration;
    let ctx = context();
    let st = settings(8, 8, 1);
    let prepared = PreparedScene::new(materials_scene(st.clone()), AccelKind::Kd);
    let mut r = GpuRenderer::new(&ctx, &prepared).unwrap();
    r.wait_floor = Duration::from_millis(200);
    r.render(&st, &|_, _| {}).unwrap();
    eprintln!("without the hook: {:?}", r.last_submissions());
    r.set_fault_hook(Some(FaultHook::Stall)).unwrap();
    let t = std::time::Instant::now();
    let msg = format!("{:#}", r.render(&st, &|_, _| {}).err().expect("a stall must fail"));
    eprintln!("after {:?}: {msg}", t.elapsed());
    assert!(
        msg.contains(GPU_FAULT_MESSAGE)
            && msg.contains("did not finish within 0.200 s")
            && msg.contains("--backend cpu"),
        "{msg}"
    );
}

/// An image larger than one storage binding renders band by band: with the
/// binding limited to 7 rows of a 40 × 30 image (bands of 7, 7, 7, 7, 2
/// rows, not multiples of the workgroup height, each split into passes),
/// the image and ray count are identical to the one-band render, progress
/// reaches the total, and the loop-budget flag of every band is read (the
/// render succeeds, so none was set). Before bands, an image over the limit
/// was refused (`--width 4000 --height 3000` on lavapipe's 128 MiB).
#[test]
fn images_larger_than_a_binding_render_in_bands() {
    use kdray::gpu::{GpuRenderer, accumulation_bytes};
    use kdray::render::PreparedScene;
    use std::sync::Mutex;
    let ctx = context();
    let st = settings(40, 30, 3);
    let prepared = PreparedScene::new(materials_scene(st.clone()), AccelKind::Kd);
    let mut r = GpuRenderer::new(&ctx, &prepared).unwrap();
    let one = r.render(&st, &|_, _| {}).unwrap();
    r.limit_binding(accumulation_bytes(40, 7));
    r.rays_per_submission = 1000;
    let calls = Mutex::new(Vec::new());
    let banded = r
        .render(&st, &|done, total| calls.lock().unwrap().push((done, total)))
        .unwrap();
    let calls = calls.into_inner().unwrap();
    assert!(calls.windows(2).all(|c| c[0].0 < c[1].0), "progress must increase");
    assert_eq!(calls.last().unwrap().0, 40 * 30 * 3);
    assert_eq!(banded.spp_done, 3);
    assert!(one.image == banded.image, "banded render differs");
    assert_eq!(one.rays, banded.rays);
    // Not even one row fits: refused with the figures, no image.
    r.limit_binding(accumulation_bytes(40, 1) - 1);
    let msg = format!("{:#}", r.render(&st, &|_, _| {}).err().expect("must fail"));
    assert!(
        msg.contains("one row of a 40-pixel-wide image") && msg.contains("MiB"),
        "{msg}"
    );
}

/// The up-front check accepts the largest image a scene may ask for
/// (16384², in bands) and refuses, with the figures, a row wider than a
/// binding.
#[test]
fn image_size_check_up_front() {
    let ctx = context();
    kdray::gpu::check_image_fits(&ctx, 16384, 16384).unwrap();
    let err = kdray::gpu::check_image_fits(&ctx, 1 << 30, 1).unwrap_err();
    let msg = format!("{err:#}");
    assert!(
        msg.contains("one row of a 1073741824-pixel-wide image") && msg.contains("narrower"),
        "{msg}"
    );
}

/// A lost device (here: destroyed under the renderer) makes the render fail
/// with an error; it never comes back as a black image.
#[test]
fn device_loss_is_an_error_not_a_black_image() {
    use kdray::gpu::GpuRenderer;
    use kdray::render::PreparedScene;
    let ctx = context();
    let st = settings(32, 24, 2);
    let prepared = PreparedScene::new(materials_scene(st.clone()), AccelKind::Kd);
    let mut r = GpuRenderer::new(&ctx, &prepared).unwrap();
    let ok = r.render(&st, &|_, _| {}).unwrap();
    assert!(ok.image.mean().max_element() > 0.0);
    ctx.device.destroy();
    let result = r.render(&st, &|_, _| {});
    match result {
        Ok(out) => panic!(
            "render on a destroyed device returned an image (mean {:?})",
            out.image.mean()
        ),
        Err(e) => {
            let msg = format!("{e:#}");
            eprintln!("render after device loss: {msg}");
            assert!(msg.contains(kdray::gpu::GPU_FAULT_MESSAGE), "{msg}");
        }
    }
}

/// A GPU render cancelled before it starts makes only its first
/// submission, says so, and is normalized by the samples it took: it equals
/// an uncancelled render with that many samples.
#[test]
fn cancelled_gpu_render_is_normalized_by_samples_taken() {
    use kdray::gpu::GpuRenderer;
    use kdray::render::PreparedScene;
    let ctx = context();
    let st = settings(16, 16, 4096);
    let prepared = PreparedScene::new(materials_scene(st.clone()), AccelKind::Kd);
    let mut r = GpuRenderer::new(&ctx, &prepared).unwrap();
    let cancel = std::sync::atomic::AtomicBool::new(true);
    let partial = r.render_cancellable(&st, &|_, _| {}, Some(&cancel)).unwrap();
    assert!(partial.cancelled, "4096 spp fit one submission");
    let k = partial.spp_done;
    assert!((1..4096).contains(&k), "{k} samples");
    let full_k = r
        .render(&kdray::scene::RenderSettings { spp: k, ..st.clone() }, &|_, _| {})
        .unwrap();
    assert!(!full_k.cancelled);
    assert_eq!(full_k.spp_done, k);
    for (a, b) in partial.image.pixels.iter().zip(&full_k.image.pixels) {
        assert!(
            (*a - *b).abs().max_element() <= 1e-5 * b.abs().max_element().max(1.0),
            "{a} vs {b}"
        );
    }
}

/// The workgroup-memory traversal stack (`StackKind::Workgroup`, chosen by
/// `KDRAY_GPU_STACK=workgroup` when the adapter's workgroup memory holds it)
/// renders exactly the image of the default private stack, with the same
/// ray count, and so agrees with the CPU. The variable is read when a
/// renderer is made, so the workgroup half runs in a child process of this
/// test binary: setting it here would change the renderers of the other
/// tests running in this process (and `set_var` is unsound while other
/// threads read the environment).
#[test]
fn workgroup_stack_matches_the_private_stack_and_the_cpu() {
    use kdray::gpu::STACK_ENV;
    use kdray::gpu::{GpuRenderer, StackKind};
    const CHILD_OUT: &str = "KDRAY_TEST_WORKGROUP_STACK_OUT";
    const NAME: &str = "workgroup_stack_matches_the_private_stack_and_the_cpu";
    // The cow and spheres: a tree deep enough that the stack is used.
    let prepared = prepare_with_tree(shipped("default.toml", 48, 36, 2));
    let settings = prepared.scene.settings.clone();
    let ctx = context();
    let mut r = GpuRenderer::new(&ctx, &prepared).unwrap_or_else(|e| panic!("{e:#}"));
    if let Some(out) = std::env::var_os(CHILD_OUT) {
        assert_eq!(
            r.stack_kind(),
            StackKind::Workgroup,
            "{STACK_ENV}=workgroup did not select the workgroup stack (tree depth {}, adapter limit {} bytes)",
            prepared.tree.as_ref().unwrap().max_depth,
            ctx.device.limits().max_compute_workgroup_storage_size
        );
        let g = r.render(&settings, &|_, _| {}).unwrap_or_else(|e| panic!("{e:#}"));
        eprintln!("child: {:?} stack, {} rays", r.stack_kind(), g.rays);
        let out = std::path::PathBuf::from(out);
        g.image.save(&out).unwrap();
        std::fs::write(out.with_extension("rays"), g.rays.to_string()).unwrap();
        return;
    }
    assert_eq!(
        r.stack_kind(),
        StackKind::Private,
        "the default stack is the private one (is {STACK_ENV} set?)"
    );
    let private = r.render(&settings, &|_, _| {}).unwrap_or_else(|e| panic!("{e:#}"));
    let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("gpu-workgroup-stack.exr");
    let _ = std::fs::remove_file(&out);
    let child = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["--exact", NAME, "--nocapture", "--test-threads", "1"])
        .env(STACK_ENV, "workgroup")
        .env(CHILD_OUT, &out)
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&child.stderr).into_owned() + &String::from_utf8_lossy(&child.stdout);
    assert!(child.status.success(), "the workgroup-stack render failed:\n{log}");
    assert!(
        log.contains("child: Workgroup stack"),
        "the child did not render with the workgroup stack:\n{log}"
    );
    for line in log.lines().filter(|l| l.starts_with("child:")) {
        eprintln!("{line}");
    }
    let workgroup = kdray::image::Image::load(&out).unwrap_or_else(|e| panic!("{e:#}\n{log}"));
    let rays: u64 = std::fs::read_to_string(out.with_extension("rays"))
        .unwrap()
        .parse()
        .unwrap();
    let (m, _) = kdray::metrics::compare(&workgroup, &private.image).unwrap();
    eprintln!("workgroup vs private stack: {m}; rays {rays} / {}", private.rays);
    assert!(
        workgroup == private.image,
        "the workgroup-stack image differs from the private-stack one: {m}"
    );
    assert_eq!(rays, private.rays, "ray counts differ between the stacks");
    let cpu = kdray::cpu::render(&prepared, &settings, None).unwrap();
    agreement(&workgroup, &cpu.image).check("workgroup stack vs cpu");
}
