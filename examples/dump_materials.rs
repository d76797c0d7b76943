//! Renders the GPU tests' every-material scene (`materials_scene` in
//! `tests/support/gpu_scenes.rs`) at 320×240, 16 spp, on the GPU and on the CPU,
//! and writes `gpu_materials.png` and `cpu_materials.png` into a directory,
//! for eyes: `cargo run --release --example dump_materials -- [DIR]`
//! (default: the current directory).
//!
//! This was the `dump_materials_image` test of `tests/gpu.rs`, which passed
//! without doing anything unless an environment variable was set; the
//! checks on the same scene are the tests of `tests/gpu.rs` and
//! `tests/gpu_vs_cpu.rs`.

#[path = "../tests/support/mod.rs"]
mod support;

use support::gpu_scenes;

use kdray::render::{AccelKind, PreparedScene};
use std::path::PathBuf;

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run() -> anyhow::Result<()> {
    let dir = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| ".".into()));
    std::fs::create_dir_all(&dir)?;
    let scene = gpu_scenes::materials_scene(gpu_scenes::settings(320, 240, 16));
    let settings = scene.settings.clone();
    let prepared = PreparedScene::new(scene, AccelKind::Kd);
    let ctx = kdray::gpu::GpuContext::new()?;
    let mut gpu = kdray::gpu::GpuRenderer::new(&ctx, &prepared)?;
    let g = gpu.render(&settings, &|_, _| {})?;
    let c = kdray::cpu::render(&prepared, &settings, None).unwrap();
    for (name, out) in [("gpu_materials.png", &g), ("cpu_materials.png", &c)] {
        let path = dir.join(name);
        out.image.save(&path)?;
        println!("{}: {:.0} ms, {} rays", path.display(), out.render_ms, out.rays);
    }
    Ok(())
}
