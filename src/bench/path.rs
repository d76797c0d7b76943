//! Path-traced scenes in `kdray bench`: the Cornell box with the classic
//! colours (`scenes/cornell_path.toml`) and the bunny under a sky (the
//! bare-model framing of `bunny00.obj`, whose default integrator is path),
//! on both backends at the same settings: render time and rays per second.
//! The two backends trace the same rays (`tests/gpu_path.rs`), so their
//! times compare equal work.

use super::scenes::find_mesh;
use super::stats::Summary;
use super::suite::{BenchOptions, gpu_error_cell, ms_summary, scene_path};
use crate::gpu::GpuContext;
use crate::render::{AccelKind, Backend, PreparedScene};
use crate::scene::RenderSettings;
use anyhow::Result;

/// One backend's figures: render ms over the runs and rays per second at
/// the median.
#[derive(Clone, Debug)]
pub struct BackendFigures {
    pub ms: Summary,
    pub mrays_per_s: f64,
}

/// One path-traced scene's row.
#[derive(Clone, Debug)]
pub struct PathFigures {
    pub scene: String,
    pub prims: usize,
    pub settings: RenderSettings,
    pub gpu: Result<BackendFigures, String>,
    pub cpu: Result<BackendFigures, String>,
}

/// Renders `prepared` `runs` times on `backend` (after one untimed warm-up
/// on the GPU): each render's ms and the rays of one.
fn timed(
    backend: Backend,
    ctx: Option<&GpuContext>,
    prepared: &PreparedScene,
    s: &RenderSettings,
    runs: usize,
) -> Result<BackendFigures> {
    let mut r = crate::backend::open(backend, prepared, ctx)?.renderer;
    if backend == Backend::Gpu {
        r.render(prepared, s, &|_, _| {}, None)?;
    }
    let mut ms = Vec::new();
    let mut rays = 0;
    for _ in 0..runs {
        let out = r.render(prepared, s, &|_, _| {}, None)?;
        ms.push(out.render_ms);
        rays = out.rays;
    }
    let ms = ms_summary(&ms);
    Ok(BackendFigures {
        mrays_per_s: rays as f64 / (ms.median * 1e3),
        ms,
    })
}

/// The path-traced scenes' figures (`--quick`: the Cornell box only, small).
pub fn path_figures(ctx: Option<&GpuContext>, opts: &BenchOptions, say: &dyn Fn(&str)) -> Vec<PathFigures> {
    let mut scenes = Vec::new();
    let (w, h, spp) = if opts.quick { (64, 64, 4) } else { (256, 256, 16) };
    match scene_path("cornell_path.toml").map(|p| crate::scene::load_scene(&p)) {
        Some(Ok(l)) => scenes.push(("cornell_path".to_string(), l.scene)),
        Some(Err(e)) => say(&format!("cornell_path.toml: {e}")),
        None => say("scenes/cornell_path.toml not found"),
    }
    if !opts.quick {
        match find_mesh("bunny00.obj").map(|p| crate::scene::scene_for_model(&p)) {
            Some(Ok(l)) => scenes.push(("bunny00 under a sky".to_string(), l.scene)),
            Some(Err(e)) => say(&format!("bunny00.obj: {e:#}")),
            None => say("bunny00.obj not found: the bunny under a sky is not measured"),
        }
    }
    let mut figs = Vec::new();
    for (name, mut scene) in scenes {
        scene.settings.width = w;
        scene.settings.height = h;
        scene.settings.spp = spp;
        scene.settings.integrator = crate::scene::Integrator::Path;
        let prepared = PreparedScene::new(scene, AccelKind::Kd);
        let s = prepared.scene.settings.clone();
        let gpu = match ctx {
            None => Err("n/a (no adapter)".to_string()),
            Some(c) => timed(Backend::Gpu, Some(c), &prepared, &s, opts.runs).map_err(|e| gpu_error_cell(&e)),
        };
        let cpu = timed(Backend::Cpu, None, &prepared, &s, opts.runs).map_err(|e| format!("{e:#}"));
        let cell = |r: &Result<BackendFigures, String>| match r {
            Ok(f) => format!("{} ms, {:.2} Mrays/s", f.ms.fmt(1), f.mrays_per_s),
            Err(e) => e.clone(),
        };
        say(&format!("path {name}: gpu {}; cpu {}", cell(&gpu), cell(&cpu)));
        figs.push(PathFigures {
            scene: name,
            prims: prepared.scene.primitive_count(),
            settings: s,
            gpu,
            cpu,
        });
    }
    figs
}
