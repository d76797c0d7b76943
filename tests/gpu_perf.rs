//! The performance scene of the brief: the 75k-triangle bunny at 320×240,
//! one area light, direct lighting, 16 spp. By default a reduced run (CI
//! time on lavapipe); `KDRAY_GPU_BENCH=1` renders the full configuration
//! and prints the figures (`cargo test --release --test gpu_perf -- --nocapture`).
//! Either way the GPU's image must be the CPU's to rounding (`Agreement`);
//! the full run also checks that naga's checked and unchecked kernels
//! render the same image (CI's one mode has nothing to compare that with).

mod support;
use support::gpu_scenes;

use gpu_scenes::*;
use kdray::gpu::{BoundsChecks, GpuRenderer};
use kdray::math::Vec3;
use kdray::scene::{AreaLight, Bsdf, Camera, Light};

fn bunny_scene(width: u32, height: u32, spp: u32, light_samples: u32) -> kdray::scene::Scene {
    let mut st = settings(width, height, spp);
    st.light_samples = light_samples;
    st.max_depth = 1;
    st.background = Vec3::splat(0.04);
    let mut s = base_scene(st);
    s.camera = Camera {
        eye: Vec3::new(0.3, 1.1, 3.0),
        look_at: Vec3::new(0.0, 0.45, 0.0),
        up: Vec3::Y,
        vfov_deg: 38.0,
    };
    let ground = add_material(
        &mut s,
        "ground",
        Bsdf::Diffuse {
            albedo: Vec3::splat(0.5),
        },
    );
    let bunny = add_material(
        &mut s,
        "bunny",
        Bsdf::Glossy {
            albedo: Vec3::new(0.7, 0.62, 0.5),
            specular: Vec3::splat(0.15),
            exponent: 30.0,
        },
    );
    add_quad(
        &mut s,
        Vec3::new(-5.0, 0.0, -5.0),
        Vec3::new(0.0, 0.0, 10.0),
        Vec3::new(10.0, 0.0, 0.0),
        ground,
    );
    // The shipped bunny (scenes/meshes, or KDRAY_BUNNY=path); without it a
    // generated smooth sphere of about the same triangle count (75.6k).
    let shipped = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/meshes/bunny00.obj");
    let mesh = std::env::var_os("KDRAY_BUNNY")
        .map(std::path::PathBuf::from)
        .or(shipped.exists().then_some(shipped));
    match mesh {
        Some(path) => add_obj(&mut s, &path, Vec3::new(0.0, 0.4934, -0.2), bunny),
        None => {
            eprintln!("bunny00.obj not found: using a generated 75k-triangle sphere");
            add_mesh_sphere(&mut s, Vec3::new(0.0, 0.45, -0.2), 0.45, 137, 276, bunny);
        }
    }
    s.lights.push(Light::Area(AreaLight {
        corner: Vec3::new(-0.6, 2.6, -0.2),
        edge_u: Vec3::new(1.2, 0.0, 0.0),
        edge_v: Vec3::new(0.0, 0.0, 1.2),
        radiance: Vec3::splat(5.0),
    }));
    s
}

#[test]
fn bunny_direct_lighting() {
    let bench = std::env::var_os("KDRAY_GPU_BENCH").is_some();
    let ctx = context();
    let (w, h, spp) = if bench { (320, 240, 16) } else { (64, 48, 1) };
    let scene = bunny_scene(w, h, spp, 1);
    let settings = scene.settings.clone();
    let prepared = prepare_with_tree(scene);
    let tree = prepared.tree.as_ref().unwrap();
    eprintln!(
        "{} triangles, tree: {} nodes, max depth {}, {} prim refs",
        prepared.scene.triangles.len(),
        tree.nodes.len(),
        tree.max_depth,
        tree.prim_indices.len()
    );
    // KDRAY_GPU_BENCH_QUICK=1: only the default mode, no CPU comparison.
    let quick = std::env::var_os("KDRAY_GPU_BENCH_QUICK").is_some();
    let modes: &[BoundsChecks] = if quick {
        &[kdray::gpu::renderer::DEFAULT_BOUNDS_CHECKS]
    } else if bench {
        &[BoundsChecks::Checked, BoundsChecks::Unchecked]
    } else {
        &[BoundsChecks::Checked]
    };
    // Renderers for every mode first, then the runs interleaved (A B A B
    // ...) so that load from other processes hits every mode alike.
    let mut renderers: Vec<(BoundsChecks, GpuRenderer, f64)> = modes
        .iter()
        .map(|&checks| {
            let t = std::time::Instant::now();
            let r = GpuRenderer::with_checks(&ctx, &prepared, checks).unwrap_or_else(|e| panic!("{e:#}"));
            (checks, r, t.elapsed().as_secs_f64() * 1e3)
        })
        .collect();
    let runs = if bench { 5 } else { 1 };
    let mut best = vec![f64::MAX; renderers.len()];
    let mut best_cpu = vec![f64::MAX; renderers.len()];
    let mut outs = Vec::new();
    for run in 0..runs {
        for (k, (_, r, _)) in renderers.iter_mut().enumerate() {
            let c0 = process_cpu_ms();
            let o = r.render(&settings, &|_, _| {}).unwrap_or_else(|e| panic!("{e:#}"));
            best_cpu[k] = best_cpu[k].min(process_cpu_ms() - c0);
            best[k] = best[k].min(o.render_ms);
            if run == runs - 1 {
                outs.push(o);
            }
        }
    }
    for (k, ((checks, _, setup_ms), out)) in renderers.iter().zip(&outs).enumerate() {
        assert_eq!(out.image.non_finite_count(), 0);
        assert!(out.image.mean().x > 0.01, "bunny scene is lit");
        eprintln!(
            "{checks:?}: {w}×{h} {spp} spp: best of {runs} {:.1} ms ({:.2} Mrays/s, {} rays), \
             process CPU time {:.0} ms, setup {setup_ms:.0} ms",
            best[k],
            out.rays as f64 / best[k] / 1e3,
            out.rays,
            best_cpu[k]
        );
    }
    // With several modes (the full run), every mode renders the same image;
    // CI runs one mode (naga's checks on and off are tests/gpu_bounds_checks.rs).
    if outs.len() > 1 {
        assert!(outs.windows(2).all(|p| p[0].image == p[1].image), "modes disagree");
    }
    let out = &outs[0];
    if !quick {
        // The image is right, not only lit: the CPU's, pixel by pixel to
        // rounding (`Agreement`), in CI and in the full run.
        let c = kdray::cpu::render(&prepared, &settings, None).unwrap();
        agreement(&out.image, &c.image).check("bunny_perf");
        let (m, _) = kdray::metrics::compare(&out.image, &c.image).unwrap();
        eprintln!(
            "CPU reference: {:.1} ms ({:.2} Mrays/s); GPU vs CPU FLIP mean {:.5}",
            c.render_ms,
            c.rays as f64 / c.render_ms / 1e3,
            m.flip_mean
        );
    }
    if let Some(dir) = std::env::var_os("KDRAY_TEST_OUT") {
        out.image
            .save(&std::path::Path::new(&dir).join("bunny_gpu.png"))
            .unwrap();
    }
}

/// User + system CPU time of this process so far (Linux `/proc/self/stat`,
/// 10 ms ticks; 0 elsewhere). Less sensitive than wall time to other load on
/// the machine, since lavapipe's worker threads are part of the process.
fn process_cpu_ms() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // Fields after the parenthesised command name; utime and stime are the
    // 14th and 15th fields overall.
    let rest = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 =
        f.get(11).and_then(|x| x.parse().ok()).unwrap_or(0.0) + f.get(12).and_then(|x| x.parse().ok()).unwrap_or(0.0);
    ticks * 10.0
}
