//! Renders a scene on the GPU backend N times in one process and prints
//! each render time, the fastest and the median:
//! `cargo run --release --example gpu_repeat -- SCENE.toml [N]`.
//!
//! One process, one pipeline, one scene upload: the figures differ only by
//! the render itself, which makes A/B comparisons of kernel changes on a
//! noisy machine less noisy than separate `kdray render` runs (build the
//! example once per variant, then alternate the binaries).
//!
//! Without a desktop session Mesa's device-select layer prints two
//! "XDG_RUNTIME_DIR is invalid" lines; `NODEVICE_SELECT=1` silences them, as
//! `kdray` itself does.

use kdray::gpu::{GpuContext, GpuRenderer};
use kdray::render::{AccelKind, PreparedScene};

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let Some(path) = args.get(1) else {
        anyhow::bail!("usage: gpu_repeat SCENE.toml [N]");
    };
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10);
    let loaded = kdray::scene::load_scene_or_model(std::path::Path::new(path))?;
    let settings = loaded.scene.settings.clone();
    let prepared = PreparedScene::new(loaded.scene, AccelKind::Kd);
    let ctx = GpuContext::new()?;
    let mut r = GpuRenderer::new(&ctx, &prepared)?;
    let mut times = Vec::new();
    for _ in 0..n.max(1) {
        times.push(r.render(&settings, &|_, _| {})?.render_ms);
    }
    let line: Vec<String> = times.iter().map(|t| format!("{t:.1}")).collect();
    println!("{}", line.join(" "));
    times.sort_by(f64::total_cmp);
    println!(
        "min {:.1} ms, median {:.1} ms ({} renders)",
        times[0],
        times[times.len() / 2],
        times.len()
    );
    Ok(())
}
