//! The other commands: `view`, `adapters`, `diff`, `bench`, `converge`.

use super::args::*;
use super::files::*;
use super::render::*;
use anyhow::{Context, Result, bail};
use kdray::image::Image;
use kdray::metrics;
use kdray::render::Backend;
use std::path::PathBuf;

pub(crate) fn cmd_view(a: ViewArgs) -> Result<()> {
    if cfg!(not(feature = "viewer")) {
        bail!("this kdray was built without the viewer (cargo feature `viewer`, on by default)");
    }
    use kdray::viewer::ViewOptions;
    if let Some(n) = a.frames {
        // An automated run reads no saved state, so it has no last scene.
        if a.input.is_none() {
            bail!("--frames {n} needs a scene file or model to view");
        }
    }
    if let Some(path) = &a.screenshot {
        check_output_path(path)?;
    }
    // On Linux and the BSDs a window needs X11 or Wayland (macOS and
    // Windows have no such variables).
    #[cfg(all(unix, not(target_os = "macos")))]
    if ["DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"]
        .iter()
        .all(|v| std::env::var_os(v).is_none())
    {
        bail!("kdray view needs a display (X11 or Wayland; none is set); for an automated run use xvfb-run");
    }
    let options = ViewOptions {
        input: a.input,
        width: a.width,
        height: a.height,
        backend: a.backend,
        mode: a.mode,
        frames: a.frames,
        screenshot: a.screenshot,
        timeout_s: a.timeout,
        up: a.up,
        camera: a.camera.change(),
        exposure: a.tone.exposure,
        tonemap: a.tone.tonemap,
    };
    #[cfg(feature = "viewer")]
    return kdray::viewer::run(options);
    #[cfg(not(feature = "viewer"))]
    {
        let _ = options;
        unreachable!("refused at the top")
    }
}

pub(crate) fn cmd_adapters() -> Result<()> {
    let adapters = kdray::gpu::list_adapters();
    if adapters.is_empty() {
        bail!(kdray::gpu::NO_ADAPTER);
    }
    for a in adapters {
        out!("{a}");
    }
    // The rule `--backend auto` follows (kdray::backend::open).
    let best = kdray::gpu::context::best_adapter_info().ok();
    out!(
        "auto      {} ({})",
        kdray::backend::auto_choice(best.as_ref()).name(),
        match &best {
            Some(i) if i.device_type == wgpu::DeviceType::Cpu => format!(
                "the best adapter, {}, is a software rasterizer: the CPU renderer is faster",
                i.name
            ),
            Some(i) => format!("the best adapter, {}, is a hardware GPU", i.name),
            None => "no adapter".into(),
        }
    );
    Ok(())
}

/// `kdray merge`: reads the parts, checks them ([`kdray::shard::merge`])
/// and writes the image.
pub(crate) fn cmd_merge(args: MergeArgs) -> Result<()> {
    check_output_path(&args.output)?;
    let inputs: Vec<(&str, &std::path::Path)> = args.parts.iter().map(|p| ("part", p.as_path())).collect();
    check_distinct(&args.output, "output image", &inputs)?;
    // The image's size, from the first part's header, for the memory check.
    let first = kdray::shard::read_part_header(&args.parts[0])?;
    check_memory_bytes(
        kdray::shard::merge_bytes(first.width, first.height),
        &format!("merging a {}×{} image", first.width, first.height),
        "merge on a machine with more memory (or raise KDRAY_MEMORY_LIMIT_MIB)",
    )?;
    let merged = kdray::shard::merge(&args.parts, args.allow_partial)?;
    for w in &merged.warnings {
        eprintln!("warning: {w}");
    }
    args.tone.tone_map().save(&merged.image, &args.output)?;
    if !args.quiet {
        out!(
            "merged    {} of {} parts by {} ({}×{}, {} spp): wrote {}",
            args.parts.len(),
            merged.spec_n,
            merged.by.name(),
            merged.image.width,
            merged.image.height,
            merged.spp,
            args.output.display()
        );
    }
    Ok(())
}

pub(crate) fn cmd_diff(args: DiffArgs) -> Result<()> {
    if let Some(out) = &args.out {
        check_output_path(out)?;
        check_distinct(
            out,
            "difference image",
            &[("test image", &args.a), ("reference image", &args.b)],
        )?;
    }
    let a = Image::load(&args.a)?;
    let b = Image::load(&args.b)?;
    let (m, map) = metrics::compare(&a, &b)
        .with_context(|| format!("comparing {} with {}", args.a.display(), args.b.display()))?;
    if args.json {
        out!("{}", serde_json::to_string_pretty(&m)?);
    } else {
        out!("{m}");
        if is_png(&args.a) || is_png(&args.b) {
            out!("note: {PNG_NOTE}");
        }
    }
    if let Some(out) = &args.out {
        let mut img = Image::new(a.width, a.height);
        for (p, c) in img.pixels.iter_mut().zip(map.chunks_exact(3)) {
            *p = kdray::math::Vec3::new(
                kdray::image::srgb8_to_linear(c[0]),
                kdray::image::srgb8_to_linear(c[1]),
                kdray::image::srgb8_to_linear(c[2]),
            );
        }
        img.save(out)?;
    }
    // Identical images have a FLIP error of exactly 0, which exceeds no
    // threshold; a mean too small for 4 decimals is printed in full, with
    // the number of pixels that differ (not as "0.0000 exceeds 0").
    if let Some(max) = args.max_flip
        && !m.identical()
        && m.flip_mean > max
    {
        eprintln!(
            "FLIP mean {} exceeds --max-flip {max} ({} of {} differ)",
            metrics::fmt_small(m.flip_mean, 4),
            plural(m.differing_pixels as usize, "pixel", "pixels"),
            m.pixels
        );
        std::process::exit(1);
    }
    Ok(())
}

/// Points Mesa's on-disk shader cache at a fresh, empty folder for this
/// process (unless the user set `MESA_SHADER_CACHE_DIR` themselves), so that
/// the bench's pipeline build times include the driver's compile: with a
/// warm cache a kernel compiled by an earlier run builds in ~60 ms instead
/// of ~0.5–1 s, and the specialization table compared cache states. Returns
/// the folder to remove afterwards.
///
/// Not `MESA_SHADER_CACHE_DISABLE`: with it llvmpipe recompiles kernels
/// while rendering (measured: `scenes/cornell.toml` 5.1 s instead of 1.4 s,
/// 56 % of the time in LLVM), which would falsify every render figure.
#[allow(unsafe_code)]
pub(crate) fn fresh_driver_shader_cache() -> Option<PathBuf> {
    if std::env::var_os("MESA_SHADER_CACHE_DIR").is_some() {
        return None;
    }
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let dir = std::env::temp_dir().join(format!("kdray-bench-mesa-cache-{}-{nanos}", std::process::id()));
    // A folder of that name can only be a leftover: it must not be reused.
    let _ = std::fs::remove_dir_all(&dir);
    // SAFETY: called at the start of `main`, before any other thread
    // exists (no GPU instance, no rayon pool yet), so nothing reads the
    // environment concurrently.
    unsafe { std::env::set_var("MESA_SHADER_CACHE_DIR", &dir) };
    Some(dir)
}

pub(crate) fn cmd_bench(args: BenchArgs) -> Result<()> {
    if let Some(scene) = &args.viewer {
        return bench_viewer(scene, &args);
    }
    let mut opts = kdray::bench::BenchOptions::new(args.quick, args.out);
    opts.runs = args.runs.map_or(opts.runs, |r| r as usize);
    opts.peers = args.peers;
    let report = kdray::bench::run_bench(&opts)?;
    out!("wrote     {}", report.display());
    Ok(())
}

/// `bench --viewer`: `--runs N` rounds (default 1), each `render` then
/// the viewer, so a load that changes over time moves both; with several,
/// the median of the rounds' ratios.
fn bench_viewer(scene: &std::path::Path, args: &BenchArgs) -> Result<()> {
    let mut ratios = Vec::new();
    for _ in 0..args.runs.unwrap_or(1) {
        let f = kdray::bench::viewer::compare(scene, args.viewer_backend, args.viewer_spp)?;
        out!("viewer    {}: {f}", scene.display());
        ratios.push(f.viewer_rays_per_s / f.render_rays_per_s.max(1e-9));
    }
    if ratios.len() > 1 {
        ratios.sort_by(f64::total_cmp);
        let n = ratios.len();
        let median = if n % 2 == 1 {
            ratios[n / 2]
        } else {
            (ratios[n / 2 - 1] + ratios[n / 2]) / 2.0
        };
        out!(
            "viewer    median of {n} rounds: viewer at {:.0} % of render (rounds {:.0}–{:.0} %)",
            100.0 * median,
            100.0 * ratios[0],
            100.0 * ratios[n - 1]
        );
    }
    Ok(())
}

pub(crate) fn cmd_converge(args: ConvergeArgs) -> Result<()> {
    let backends = match args.backend.as_str() {
        "auto" => vec![Backend::Auto],
        "gpu" => vec![Backend::Gpu],
        "cpu" => vec![Backend::Cpu],
        _ => vec![Backend::Gpu, Backend::Cpu],
    };
    let out = args.out.clone().unwrap_or_else(|| {
        let stem = args
            .scene
            .file_stem()
            .map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned());
        PathBuf::from(format!("{stem}-converge"))
    });
    let opts = kdray::bench::ConvergeOptions {
        scene: args.scene,
        reference: args.reference,
        backends,
        time_budget_s: args.time_budget,
        max_spp: args.max_spp,
        reference_spp: args.reference_spp,
        width: args.width,
        height: args.height,
        out,
        adaptive: args.adaptive,
        min_spp: args.min_spp,
        denoise: args.denoise,
    };
    let run = kdray::bench::run_converge(&opts)?;
    let curves = &run.curves;
    out!("{}", run.note);
    for c in curves {
        let fmt = |s: Option<f64>| s.map_or("n/a".to_string(), |v| format!("{v:.3}"));
        out!(
            "{}{}: {}, log-log slope vs time: RMSE {} (ideal -0.5), relMSE {} (ideal -1)",
            c.backend.name(),
            if c.adaptive { " adaptive" } else { "" },
            plural(c.points.len(), "checkpoint", "checkpoints"),
            fmt(c.rmse_slope),
            fmt(c.rel_mse_slope)
        );
    }
    for e in &run.equal_time {
        out!(
            "equal time {} at {:.2} s: adaptive RMSE {:.4e} vs uniform {:.4e} (×{:.2}), relMSE {:.4e} vs {:.4e} (×{:.2}); \
             mean spp {:.0} vs {:.0}; at equal rays RMSE ×{}",
            e.backend.name(),
            e.time_s,
            e.adaptive_rmse,
            e.uniform_rmse,
            e.adaptive_rmse / e.uniform_rmse,
            e.adaptive_rel_mse,
            e.uniform_rel_mse,
            e.adaptive_rel_mse / e.uniform_rel_mse,
            e.adaptive_spp,
            e.uniform_spp,
            e.uniform_rmse_equal_rays
                .map_or("n/a".into(), |u| format!("{:.2}", e.adaptive_rmse / u))
        );
    }
    if opts.adaptive && run.equal_time.len() < curves.len() / 2 {
        out!("equal time: the adaptive curve ended outside the uniform curve's time range (no comparison)");
    }
    out!("{}", converge_time_summary(&run, opts.time_budget_s));
    for f in ["converge.csv", "converge.svg"].into_iter().chain(
        opts.adaptive
            .then_some(["adaptive.csv", "summary.md"])
            .into_iter()
            .flatten(),
    ) {
        out!("wrote     {}", opts.out.join(f).display());
    }
    Ok(())
}

/// What `--time-budget` counted and what it did not, then where the time
/// went: the budget bounds each curve's render time, not the command's;
/// the parts add up to the whole command's time.
pub(crate) fn converge_time_summary(run: &kdray::bench::converge::ConvergeRun, budget: f64) -> String {
    let mut s = if budget.is_finite() {
        format!(
            "budget    --time-budget {budget} s of render time per backend; counted: the checkpoints' render time; \
             not counted: the reference, GPU setup, error computation\n"
        )
    } else {
        "budget    none (--time-budget inf): checkpoints stop at --max-spp\n".to_owned()
    };
    s += "time     ";
    let mut parts = run.reference_s + run.load_s;
    let mut setups = std::collections::BTreeSet::new();
    for c in &run.curves {
        let t = &c.times;
        s += " ";
        s += c.backend.name();
        if c.adaptive {
            s += " adaptive";
        }
        s += &format!(" render {:.2} s", t.render_s);
        if t.render_s > budget {
            s += " (the first checkpoint alone passed the budget)";
        }
        if c.backend == Backend::Gpu && !c.adaptive {
            s += &format!(", setup {:.2} s", t.setup_s);
        }
        s += &format!(", error computation {:.2} s", t.metrics_s);
        if t.discarded_batches > 0 {
            s += &format!(
                ", {:.2} s in {} that ended past the budget (discarded)",
                t.discarded_s,
                plural(t.discarded_batches as usize, "batch", "batches")
            );
        }
        s += ";";
        parts += t.render_s + t.metrics_s + t.discarded_s;
        if setups.insert(c.backend.name()) {
            parts += t.setup_s;
        }
    }
    s += &format!(
        " reference {:.2} s; loading {:.2} s; other {:.2} s; whole command {:.2} s",
        run.reference_s,
        run.load_s,
        (run.total_s - parts).max(0.0),
        run.total_s
    );
    s
}
