//! Long renders through `kdray::progressive` (the library side of
//! `render --time-limit`, `--noise-threshold`, `--checkpoint`/`--resume`),
//! on both backends (the GPU on lavapipe in CI; it fails without an
//! adapter): the driver's uniform render has the plain render's bits at any
//! step size; a render stopped after any step (a whole pass, or mid-pass
//! with part of the rows done), written to a checkpoint file, read back and
//! resumed by a fresh renderer ends with the uninterrupted bits (Whitted
//! and path); column regions add up to whole rows; adaptive sampling
//! reaches its threshold on a half-flat scene with fewer samples on the
//! flat half, its estimate agrees with the actual error against a
//! high-spp reference, and it is deterministic whatever the step sizes.

mod support;
use support::common::{add_quad, camera, scene};

use kdray::checkpoint::{self, Header};
use kdray::image::Image;
use kdray::math::Vec3;
use kdray::progressive::{self, Adaptive, RunOptions, State, Stop};
use kdray::render::{AccelKind, Backend, PreparedScene, Region, RenderJob, Renderer};
use kdray::scene::{AreaLight, Bsdf, Integrator, Light, load_scene_or_model};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

fn dir(tag: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("long_render").join(tag);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A shipped scene at 40×29 (an odd row count: a partial tile row) and 7
/// spp.
fn prepared(name: &str, integrator: Integrator) -> PreparedScene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name);
    let mut scene = load_scene_or_model(&path).unwrap().scene;
    let s = &mut scene.settings;
    (s.width, s.height, s.spp, s.integrator) = (40, 29, 7, integrator);
    PreparedScene::new(scene, AccelKind::Kd)
}

fn same_bits(a: &Image, b: &Image) -> bool {
    a.width == b.width
        && a.height == b.height
        && a.pixels
            .iter()
            .zip(&b.pixels)
            .all(|(p, q)| p.to_array().map(f32::to_bits) == q.to_array().map(f32::to_bits))
}

/// Runs `state` on; `stop_after` sets the cancel flag after that many
/// steps. `step` is the target step duration: 1 ns makes every step one
/// sample of one tile row (a pass in many steps).
fn drive(
    renderer: &mut dyn Renderer,
    prepared: &PreparedScene,
    state: &mut State,
    step: Duration,
    stop_after: Option<usize>,
) -> Stop {
    let cancel = AtomicBool::new(false);
    let mut steps = 0;
    let mut after = |_: &State, _: Duration| {
        steps += 1;
        if Some(steps) == stop_after {
            cancel.store(true, Ordering::Relaxed);
        }
        Ok(())
    };
    progressive::run(
        renderer,
        prepared,
        &prepared.scene.settings,
        state,
        RunOptions {
            time_limit: None,
            step_target: step,
            progress: &|_, _| {},
            cancel: Some(&cancel),
            after_step: &mut after,
        },
    )
    .unwrap()
}

fn whole(prepared: &PreparedScene, adaptive: Option<Adaptive>) -> State {
    let s = &prepared.scene.settings;
    State::new(
        s,
        &Region {
            keep_sums: true,
            ..Region::full(s)
        },
        adaptive,
    )
    .unwrap()
}

/// The uniform driver at any step size has the plain render's bits; a
/// render stopped after step k (k = 1: the first sample; 3: mid-pass, some
/// tile rows one sample ahead; and later), checkpointed to a file and
/// resumed by a new renderer ends with them too.
fn check_resume(tag: &str, prepared: &PreparedScene, open: &mut dyn FnMut() -> Box<dyn Renderer>) {
    let s = prepared.scene.settings.clone();
    let plain = open().render(prepared, &s, &|_, _| {}, None).unwrap();
    assert!(!plain.cancelled && plain.image.non_finite_count() == 0);
    let backend = open().backend();
    for step in [Duration::from_secs(10), Duration::from_nanos(1)] {
        let mut st = whole(prepared, None);
        assert_eq!(drive(open().as_mut(), prepared, &mut st, step, None), Stop::Complete);
        assert!(
            same_bits(&st.image(), &plain.image),
            "{tag}: the driver at step {step:?} differs from the plain render"
        );
    }
    let d = dir(tag);
    let path = d.join("render.kdck");
    let identity = progressive::identity(prepared, backend, None);
    let summary = progressive::summary(prepared, None);
    // 40×29 is 2 tile columns, 1 tile row; 1-ns steps take one tile row of
    // one sample each: a pass is one step here, so a mid-pass stop needs
    // a taller image (below).
    for stop_after in [1, 2, 5] {
        let mut st = whole(prepared, None);
        let how = drive(
            open().as_mut(),
            prepared,
            &mut st,
            Duration::from_nanos(1),
            Some(stop_after),
        );
        assert_eq!(how, Stop::Interrupted, "{tag}");
        let done = st.tiles[0].n;
        assert!(
            done as usize == stop_after && done < s.spp,
            "{tag}: {done} samples after {stop_after} steps"
        );
        let header = Header::new(backend, identity.clone(), tag.into(), summary.clone(), s.spp);
        checkpoint::write(&path, &header, &st).unwrap();
        let back = checkpoint::read(&path).unwrap();
        assert_eq!((&back.header, &back.state), (&header, &st));
        back.header
            .check_same_render(&back.state, &header, &whole(prepared, None), &path)
            .unwrap();
        let mut st = back.state;
        assert_eq!(
            drive(open().as_mut(), prepared, &mut st, Duration::from_millis(50), None),
            Stop::Complete
        );
        assert!(
            same_bits(&st.image(), &plain.image),
            "{tag}: resumed after {stop_after} steps differs from the uninterrupted render"
        );
    }
    // Mid-pass: 40×70 is three tile rows, one step each at 1 ns.
    let mut tall = PreparedScene {
        scene: prepared.scene.clone(),
        tree: prepared.tree.clone(),
        build_ms: 0.0,
    };
    tall.scene.settings.height = 70;
    let plain = open().render(&tall, &tall.scene.settings, &|_, _| {}, None).unwrap();
    for stop_after in [2, 3] {
        let mut st = whole(&tall, None);
        drive(
            open().as_mut(),
            &tall,
            &mut st,
            Duration::from_nanos(1),
            Some(stop_after),
        );
        let counts: Vec<u32> = st.tiles.iter().map(|t| t.n).collect();
        assert!(
            counts.iter().min() != counts.iter().max(),
            "{tag}: stopped mid-pass, tile rows hold different counts: {counts:?}"
        );
        let header = Header::new(backend, identity.clone(), tag.into(), summary.clone(), s.spp);
        checkpoint::write(&path, &header, &st).unwrap();
        let mut st = checkpoint::read(&path).unwrap().state;
        drive(open().as_mut(), &tall, &mut st, Duration::from_secs(10), None);
        assert!(
            same_bits(&st.image(), &plain.image),
            "{tag}: resumed mid-pass after {stop_after} steps differs from the uninterrupted render"
        );
    }
}

#[test]
fn resumed_renders_are_bit_identical_on_the_cpu() {
    for (name, integrator) in [
        ("cornell.toml", Integrator::Whitted),
        ("cornell_path.toml", Integrator::Path),
    ] {
        let p = prepared(name, integrator);
        check_resume(&format!("cpu-{name}"), &p, &mut || {
            Box::new(kdray::cpu::CpuRenderer::default())
        });
    }
}

#[test]
fn resumed_renders_are_bit_identical_on_the_gpu() {
    let ctx = support::context();
    for (name, integrator) in [
        ("cornell.toml", Integrator::Whitted),
        ("cornell_path.toml", Integrator::Path),
    ] {
        let p = prepared(name, integrator);
        // The settings (the taller image of `check_resume`) come with each
        // job; the renderer keeps the scene.
        check_resume(&format!("gpu-{name}"), &p, &mut || {
            kdray::backend::open(Backend::Gpu, &p, Some(&ctx)).unwrap().renderer
        });
    }
}

/// Regions of a column range each add up, with the others, to whole rows
/// (what adaptive sampling's tile rectangles rely on), on both backends.
#[test]
fn column_regions_add_up_to_whole_rows() {
    let ctx = support::context();
    let p = prepared("cornell.toml", Integrator::Whitted);
    let s = p.scene.settings.clone();
    let mut cpu = kdray::cpu::CpuRenderer::default();
    let mut gpu = kdray::backend::open(Backend::Gpu, &p, Some(&ctx)).unwrap().renderer;
    for r in [&mut cpu as &mut dyn Renderer, gpu.as_mut()] {
        let full = Region {
            keep_sums: true,
            ..Region::full(&s)
        };
        fn job<'a>(p: &'a PreparedScene, s: &'a kdray::scene::RenderSettings, region: &'a Region) -> RenderJob<'a> {
            RenderJob {
                prepared: p,
                settings: s,
                region,
                progress: &|_, _| {},
                cancel: None,
            }
        }
        let whole = r.render_region(job(&p, &s, &full)).unwrap();
        let mut sums = vec![kdray::accum::PixelSum::default(); whole.sums.len()];
        for cols in [0..7, 7..32, 32..40] {
            let part = Region {
                cols: cols.clone(),
                rows: 3..29,
                ..full.clone()
            };
            let out = r.render_region(job(&p, &s, &part)).unwrap();
            assert_eq!(out.image.height, 26);
            for (i, v) in out.sums.iter().enumerate() {
                let (x, y) = (i as u32 % 40, i as u32 / 40 + 3);
                if !cols.contains(&x) {
                    assert_eq!(
                        *v,
                        Default::default(),
                        "{:?}: pixel outside the columns summed",
                        r.backend()
                    );
                    assert_eq!(out.image.pixels[i], Vec3::ZERO);
                }
                assert!(sums[(y * 40 + x) as usize].merge(v));
            }
        }
        assert_eq!(sums[3 * 40..], whole.sums[3 * 40..], "{:?}", r.backend());
    }
}

/// A scene whose left half is a diffuse wall under a large, close area
/// light sampled once per shading point (noisy), and whose right half sees
/// only the constant background (every sample the same: no noise).
fn half_flat(width: u32, height: u32, spp: u32) -> PreparedScene {
    let mut settings = support::common::settings(width, height, spp);
    settings.light_samples = 1;
    settings.background = Vec3::new(0.3, 0.4, 0.5);
    let mut s = scene(
        camera(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, Vec3::Y, 40.0),
        settings,
        vec![Bsdf::Diffuse {
            albedo: Vec3::splat(0.8),
        }],
    );
    // The wall: x from -3 to -0.05, left of the image's middle (x = 0);
    // the light off to the left, outside the view.
    add_quad(
        &mut s,
        Vec3::new(-3.0, -3.0, 0.0),
        Vec3::new(2.95, 0.0, 0.0),
        Vec3::new(0.0, 6.0, 0.0),
        0,
    );
    s.lights.push(Light::Area(AreaLight {
        corner: Vec3::new(-4.0, -1.0, 1.5),
        edge_u: Vec3::new(0.0, 2.0, 0.0),
        edge_v: Vec3::new(2.0, 0.0, 0.0),
        radiance: Vec3::splat(1.0),
    }));
    PreparedScene::new(s, AccelKind::Kd)
}

/// Adaptive sampling on the half-flat scene: every tile reaches the
/// threshold; the flat tiles stop at `min_spp`, the noisy ones take more;
/// (CPU) the estimate is the actual error (against an 8192-spp reference)
/// to within a factor the test states; and the image is the same bits at any
/// step size, resumed or not.
fn check_adaptive(tag: &str, open: &mut dyn FnMut(&PreparedScene) -> Box<dyn Renderer>, with_reference: bool) {
    let p = half_flat(128, 64, 4096);
    let a = Adaptive::new(0.02, 16).unwrap();
    let mut st = whole(&p, Some(a));
    let stop = drive(open(&p).as_mut(), &p, &mut st, Duration::from_millis(200), None);
    assert_eq!(stop, Stop::NoiseThreshold, "{tag}");
    let rep = st.report();
    assert_eq!(
        (rep.tiles, rep.tiles_converged, rep.tiles_capped),
        (8, 8, 0),
        "{tag}: {rep:?}"
    );
    assert!(rep.error_max.unwrap() < 0.02, "{tag}: {rep:?}");
    // Tiles 2, 3 and 6, 7 see the background only (x ≥ 64).
    for (i, t) in st.tiles.iter().enumerate() {
        let flat = i % 4 >= 2;
        if flat {
            assert_eq!((t.n, t.error), (16, Some(0.0)), "{tag}: flat tile {i}: {t:?}");
        } else {
            assert!(t.n >= 54, "{tag}: noisy tile {i} stopped at {} samples: {t:?}", t.n);
        }
    }
    let img = st.image();
    // Bits: another step size, and a stop after 3 steps resumed.
    let mut again = whole(&p, Some(a));
    drive(open(&p).as_mut(), &p, &mut again, Duration::from_nanos(1), Some(3));
    drive(open(&p).as_mut(), &p, &mut again, Duration::from_secs(5), None);
    assert_eq!(
        again.tiles, st.tiles,
        "{tag}: the tiles' counts depend on the step size"
    );
    assert!(
        same_bits(&again.image(), &img),
        "{tag}: adaptive image depends on step size"
    );

    if !with_reference {
        return;
    }
    // The estimate against the actual error (Cycles' normalization) of the
    // noisy tiles, from a reference of 8192 samples (its own error is
    // about √(n/8192) ≤ 0.28 of the image's for the ≤ 630 spp the tiles
    // took, adding at most 4 % in quadrature).
    let mut rs = p.scene.settings.clone();
    rs.spp = 8192;
    let left = Region {
        cols: 0..64,
        ..Region::full(&rs)
    };
    let reference = kdray::cpu::CpuRenderer::default()
        .render_region(RenderJob {
            prepared: &p,
            settings: &rs,
            region: &left,
            progress: &|_, _| {},
            cancel: None,
        })
        .unwrap()
        .image;
    for (i, t) in st.tiles.iter().enumerate().filter(|(i, _)| i % 4 < 2) {
        let (cols, rows) = st.tile_rect(i);
        let (mut sq, mut n) = (0f64, 0f64);
        for y in rows {
            for x in cols.clone() {
                let (v, r) = (img.get(x, y), reference.get(x, y));
                let e: f64 = (0..3).map(|c| (v[c] as f64 - r[c] as f64).abs()).sum::<f64>()
                    / (1e-4 + (r.x + r.y + r.z).max(0.0).sqrt() as f64);
                sq += e * e;
                n += 1.0;
            }
        }
        let actual = (sq / n).sqrt();
        let estimate = t.error.unwrap() as f64;
        eprintln!(
            "{tag}: tile {i}: {} spp, estimated error {estimate:.4}, actual {actual:.4}",
            t.n
        );
        // Observed actual/estimate 0.92–1.04 (both are RMS over 1024
        // pixels of nearly independent per-pixel errors, ±2 % each). A
        // factor 1.25 either way fails an estimate off by √2 (one half's
        // samples taken for all of them, the bug it guards) and leaves
        // room for the reference's 4 %.
        assert!(
            (estimate / 1.25..estimate * 1.25).contains(&actual) && actual < 0.03,
            "{tag}: tile {i}: estimated error {estimate:.4}, actual {actual:.4}"
        );
    }
}

#[test]
fn adaptive_sampling_reaches_its_threshold_on_the_cpu() {
    check_adaptive("cpu", &mut |_| Box::new(kdray::cpu::CpuRenderer::default()), true);
}

#[test]
fn adaptive_sampling_reaches_its_threshold_on_the_gpu() {
    let ctx = support::context();
    // The estimate's accuracy is the CPU test's (the same arithmetic on
    // the sums); here: the threshold reached and the determinism.
    check_adaptive(
        "gpu",
        &mut |p| kdray::backend::open(Backend::Gpu, p, Some(&ctx)).unwrap().renderer,
        false,
    );
}
