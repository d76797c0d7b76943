//! The GPU figures of `scripts/gpu_bench.sh` that `kdray render` does not
//! print (build it with `cargo build --release --example gpu_hw`):
//!
//! - `gpu_hw rays [MESH.obj] [W H]`: closest-hit rays per second of the
//!   GPU ray kernel and of the CPU (all cores) on the same rays: one
//!   jittered camera ray per pixel of a `W × H` image (primary, coherent)
//!   and as many from random points of the model's bounds in random
//!   directions (incoherent), the `kdray bench` ray sets. Default: the
//!   bunny at 640 × 480.
//! - `gpu_hw render SCENE.toml W H SPP MAX_DEPTH OUT.exr`: a GPU render of
//!   the scene file at that size, written as EXR (for `kdray diff` against
//!   `kdray render --backend cpu`), and one JSON line with its render
//!   time, rays and submissions (how the renderer split the work: count,
//!   longest GPU time, accumulation copies, workgroups per dispatch).
//!   `KDRAY_GPU_STACK=workgroup`, `KDRAY_GPU_STACK_PUSH=branch-free|conditional`
//!   and `KDRAY_GPU_ALL_FEATURES=1` apply as for `kdray render`.
//!
//! One JSON object per line on stdout; the adapter in each.

use kdray::gpu::{GpuContext, GpuRenderer};
use kdray::math::{Aabb, Ray};
use kdray::render::{AccelKind, PreparedScene};
use std::path::Path;

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("rays") => rays(&args[1..]),
        Some("render") => render(&args[1..]),
        _ => anyhow::bail!("usage: gpu_hw rays [MESH.obj] [W H] | gpu_hw render SCENE.toml W H SPP MAX_DEPTH OUT.exr"),
    }
}

fn arg<T: std::str::FromStr>(args: &[String], i: usize, what: &str) -> anyhow::Result<T> {
    args.get(i)
        .ok_or_else(|| anyhow::anyhow!("missing {what}"))?
        .parse()
        .map_err(|_| anyhow::anyhow!("bad {what}: {}", args[i]))
}

fn rays(args: &[String]) -> anyhow::Result<()> {
    let mesh = args.first().map(String::as_str).unwrap_or("bunny00.obj");
    let (w, h) = if args.len() >= 3 {
        (arg(args, 1, "width")?, arg(args, 2, "height")?)
    } else {
        (640, 480)
    };
    let bs = kdray::bench::scenes::mesh_scene(mesh)?;
    let bounds = bs.scene.triangles[..bs.model_triangles]
        .iter()
        .fold(Aabb::EMPTY, |b, t| b.union(&t.bounds()));
    let prepared = PreparedScene::new(bs.scene.clone(), AccelKind::Kd);
    let sets = kdray::bench::rays::ray_sets(&prepared, w, h, bounds);
    let ctx = GpuContext::new()?;
    let mut r = GpuRenderer::new(&ctx, &prepared)?;
    let q = kdray::cpu::SceneQuery::new(&prepared);
    let runs = 5;
    for (name, set) in [("primary", &sets.primary), ("random", &sets.random)] {
        let rays: Vec<(Ray, f32)> = set.iter().map(|r| (*r, f32::MAX)).collect();
        // Untimed: builds the ray pipeline.
        r.trace_rays(&rays[..rays.len().min(4096)])?;
        let (mut gpu, mut cpu) = (0.0f64, 0.0f64);
        for _ in 0..runs {
            let t = r.trace_rays(&rays)?;
            gpu = gpu.max(rays.len() as f64 / (t.ms / 1e3) / 1e6);
            cpu = cpu.max(rays.len() as f64 / kdray::bench::rays::time_intersect(&q, set) / 1e6);
        }
        println!(
            "{{\"rays\": \"{name}\", \"mesh\": \"{mesh}\", \"count\": {}, \"gpu_mrays_per_s\": {gpu:.3}, \
             \"cpu_mrays_per_s\": {cpu:.3}, \"cpu_threads\": {}, \"gpu_submissions\": {}, \"adapter\": {:?}}}",
            rays.len(),
            rayon::current_num_threads(),
            r.last_submissions().submissions,
            ctx.adapter_name()
        );
    }
    Ok(())
}

fn render(args: &[String]) -> anyhow::Result<()> {
    let path = args.first().ok_or_else(|| anyhow::anyhow!("missing SCENE.toml"))?;
    let mut loaded = kdray::scene::load_scene_or_model(Path::new(path))?;
    let s = &mut loaded.scene.settings;
    s.width = arg(args, 1, "width")?;
    s.height = arg(args, 2, "height")?;
    s.spp = arg(args, 3, "spp")?;
    s.max_depth = arg(args, 4, "max_depth")?;
    let out: String = arg(args, 5, "output")?;
    let settings = s.clone();
    let prepared = PreparedScene::new(loaded.scene, AccelKind::Kd);
    let ctx = GpuContext::new()?;
    let t = std::time::Instant::now();
    let mut r = GpuRenderer::new(&ctx, &prepared)?;
    let setup_ms = t.elapsed().as_secs_f64() * 1e3;
    let o = r.render(&settings, &|_, _| {})?;
    o.image.save(Path::new(&out))?;
    let st = r.last_submissions();
    println!(
        "{{\"scene\": {path:?}, \"width\": {}, \"height\": {}, \"spp\": {}, \"max_depth\": {}, \
         \"render_ms\": {:.3}, \"rays\": {}, \"mrays_per_s\": {:.3}, \"setup_ms\": {setup_ms:.1}, \
         \"submissions\": {}, \"longest_submission_ms\": {:.3}, \"timestamps\": {}, \"copies\": {}, \
         \"max_workgroups\": {}, \"samples_per_invocation\": {}, \"attempts\": {}, \"stack\": \"{:?}\", \"push\": \"{:?}\", \"features\": {:?}, \"adapter\": {:?}}}",
        settings.width,
        settings.height,
        settings.spp,
        settings.max_depth,
        o.render_ms,
        o.rays,
        o.rays as f64 / o.render_ms / 1e3,
        st.submissions,
        st.max_ms,
        st.timestamps,
        st.copies,
        st.max_workgroups,
        st.samples_per_invocation,
        st.attempts,
        r.stack_kind(),
        r.stack_push(),
        r.features().names().join(" "),
        ctx.adapter_name()
    );
    Ok(())
}
