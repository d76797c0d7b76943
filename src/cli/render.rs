//! `kdray render`: load, override, build, render through
//! [`kdray::backend::open`], write the image and the stats.

use super::args::*;
use super::files::*;
use crate::{EXIT_INTERRUPTED, INTERRUPTED, install_interrupt_handler};
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use kdray::image::Image;
use kdray::metrics;
use kdray::render::{Backend, PreparedScene, RenderOutput, RenderStats};
use kdray::scene;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

pub(crate) fn cmd_render(mut args: RenderArgs) -> Result<()> {
    let shard = args
        .shard
        .as_deref()
        .map(|s| kdray::shard::ShardSpec::parse(s, args.shard_by))
        .transpose()
        .map_err(anyhow::Error::msg)?;
    args.output = match (&args.output_arg, shard) {
        (Some(p), _) => p.clone(),
        (None, Some(sh)) => default_part_output(&args.input, sh),
        (None, None) => default_output(&args.input),
    };
    let args = args;
    if shard.is_some() && args.output.extension().is_none_or(|e| !e.eq_ignore_ascii_case("exr")) {
        bail!(
            "{}: a shard is written as a part file for `kdray merge`, an OpenEXR image: name it .exr",
            args.output.display()
        );
    }
    let say = |s: String| {
        if !args.quiet {
            out!("{s}");
        }
    };
    check_output_path(&args.output)?;
    let mut inputs: Vec<(&str, &std::path::Path)> = vec![("input", &args.input)];
    if let Some(r) = &args.reference {
        inputs.push(("reference image", r));
    }
    check_distinct(&args.output, "output image", &inputs)?;
    if let Some(path) = &args.stats_json {
        check_file_path(path, "stats JSON")?;
        inputs.push(("output image", &args.output));
        check_distinct(path, "stats JSON", &inputs)?;
    }
    if let Some(path) = &args.write_scene {
        if !scene::is_model_file(&args.input) {
            bail!(
                "--write-scene writes the scene kdray generates around a model; {} is already a scene file \
                 (copy it and edit the copy)",
                args.input.display()
            );
        }
        if path.extension().is_none_or(|e| !e.eq_ignore_ascii_case("toml")) {
            bail!("{}: a scene file must end in .toml", path.display());
        }
        check_file_path(path, "scene file")?;
        inputs.push(("output image", &args.output));
        check_distinct(path, "scene file", &inputs)?;
    }
    install_interrupt_handler()?;
    let t0 = Instant::now();
    let mut loaded = load_input(&args.input, args.up)?;
    for w in &loaded.warnings {
        eprintln!("warning: {w}");
    }
    {
        let s = &mut loaded.scene.settings;
        s.width = args.width.unwrap_or(s.width);
        s.height = args.height.unwrap_or(s.height);
        s.spp = args.spp.unwrap_or(s.spp);
        s.seed = args.seed.unwrap_or(s.seed);
        s.max_depth = args.max_depth.unwrap_or(s.max_depth);
        s.integrator = args.integrator.unwrap_or(s.integrator);
        check_settings(s)?;
    }
    // `--integrator whitted` on a scene lit by its environment (the file
    // warns only about its own integrator).
    if args.integrator == Some(kdray::scene::Integrator::Whitted)
        && loaded.scene.environment.is_some()
        && loaded.scene.lights.is_empty()
    {
        eprintln!(
            "warning: whitted does not light surfaces by the environment map and this scene has no lights: \
             only mirrors, glass and the sky itself will show (use --integrator path)"
        );
    }
    let region = match shard {
        Some(sh) => sh
            .region(&loaded.scene.settings)
            .map_err(|e| anyhow::anyhow!("--shard {sh}: {e}"))?,
        None => kdray::render::Region::full(&loaded.scene.settings),
    };
    // A tile shard holds its own rows only.
    check_memory(
        &kdray::scene::RenderSettings {
            height: region.rows.len() as u32,
            ..loaded.scene.settings.clone()
        },
        args.reference.is_some(),
        shard.is_some(),
        match shard.map(|s| s.by) {
            Some(kdray::shard::ShardBy::Samples) => {
                "make the image smaller, or split it by rows (`--shard-by tiles`: a part then holds its rows only)"
            }
            _ => "make the image smaller",
        },
    )?;
    args.camera
        .change()
        .apply(&mut loaded)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.input.display()))?;
    if let Some(path) = &args.write_scene {
        if loaded.ground_triangles == 0 {
            bail!(
                "{}: --write-scene writes the scene kdray frames around a model; this glTF file has its own camera or \
                 lights, so it renders as a scene of its own and kdray generates none to write",
                args.input.display()
            );
        }
        let up = args.up.unwrap_or_default();
        let text = scene::model_scene_toml(&loaded, &args.input, up, path).map_err(anyhow::Error::msg)?;
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
        say(format!(
            "wrote     {} (the scene; `kdray render {}` renders it)",
            path.display(),
            path.display()
        ));
    }
    let loaded_ground = loaded.ground_triangles;
    let scene = loaded.scene;
    let load_ms = t0.elapsed().as_secs_f64() * 1e3;
    // The reference is read now, so that a wrong one fails before the render.
    let reference = match &args.reference {
        Some(path) => {
            let r = Image::load(path)?;
            let s = &scene.settings;
            if (r.width, r.height) != (s.width, s.height) {
                bail!(
                    "{}: the reference is {}×{}, the render {}×{} (set --width/--height to match)",
                    path.display(),
                    r.width,
                    r.height,
                    s.width,
                    s.height
                );
            }
            Some((path, r))
        }
        None => None,
    };
    let triangles = match loaded_ground {
        0 => plural(scene.triangles.len(), "triangle", "triangles"),
        g => format!(
            "{} + {g} ground",
            plural(scene.triangles.len() - g, "triangle", "triangles")
        ),
    };
    say(format!(
        "scene     {}: {triangles}, {}, {} (load {load_ms:.1} ms)",
        args.input.display(),
        plural(scene.spheres.len(), "sphere", "spheres"),
        plural(scene.lights.len(), "light", "lights")
    ));
    let build_opts = kdray::kdtree::BuildOptions {
        method: args.kd_build,
        ..Default::default()
    };
    let prepared = PreparedScene::with_options(scene, args.accel, &build_opts);
    if let Some(tree) = &prepared.tree {
        let st = &tree.stats;
        say(format!(
            "k-d tree  {}, {}, depth {}, SAH cost {:.1}, {:.2} prims/leaf (build {:.1} ms)",
            plural(st.nodes, "node", "nodes"),
            plural(st.leaves, "leaf", "leaves"),
            tree.max_depth,
            st.sah_cost,
            st.mean_prims_per_leaf,
            prepared.build_ms
        ));
    } else {
        say("k-d tree  none (brute force)".into());
    }

    let settings = prepared.scene.settings.clone();
    let total = settings.width as u64 * region.rows.len() as u64 * region.samples.len() as u64;
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::hidden());
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {percent}% eta {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    let shown = AtomicBool::new(false);
    let render_start = Instant::now();
    // Only renders that last more than a second get a progress bar.
    let progress = |done: u64, _total: u64| {
        if !args.quiet && render_start.elapsed() > Duration::from_secs(1) && !shown.swap(true, Ordering::Relaxed) {
            bar.set_draw_target(ProgressDrawTarget::stderr());
        }
        bar.set_position(done);
    };
    let RenderRun {
        backend,
        note: backend_note,
        adapter,
        features,
        setup_ms,
        mut out,
    } = render_with(&prepared, &settings, &region, args.backend, &progress, &say)?;
    bar.finish_and_clear();
    if out.cancelled {
        if shard.is_some() {
            eprintln!(
                "interrupted after {} of {} samples per pixel; the part {} was not written",
                out.spp_done,
                region.samples.len(),
                args.output.display()
            );
            std::process::exit(EXIT_INTERRUPTED);
        }
        if !args.save_partial {
            eprintln!(
                "interrupted after {} of {} samples per pixel; {} was not written (--save-partial keeps the samples so far)",
                out.spp_done,
                settings.spp,
                args.output.display()
            );
            std::process::exit(EXIT_INTERRUPTED);
        }
        out.image.save(&args.output)?;
        eprintln!(
            "interrupted after {} of {} samples per pixel ({:.1} ms): wrote the partial image to {}",
            out.spp_done,
            settings.spp,
            out.render_ms,
            args.output.display()
        );
        std::process::exit(EXIT_INTERRUPTED);
    }

    let nan_pixels = out.image.non_finite_count();
    if backend == Backend::Gpu {
        say(format!("gpu setup {setup_ms:.1} ms (device, uploads, kernel compile)"));
    }
    let rays_per_s = out.rays as f64 / (out.render_ms / 1e3).max(1e-9);
    let what = match shard {
        None => format!("{}×{}, {} spp", settings.width, settings.height, settings.spp),
        Some(sh) => format!(
            "{}×{}, {} spp, shard {sh} by {}: rows {}..{}, samples {}..{}",
            settings.width,
            settings.height,
            settings.spp,
            sh.by.name(),
            region.rows.start,
            region.rows.end,
            region.samples.start,
            region.samples.end
        ),
    };
    say(format!(
        "render    {}{}, {what}: {:.1} ms, {:.2} M rays ({:.2} M rays/s)",
        backend.name(),
        adapter.as_deref().map(|a| format!(" ({a})")).unwrap_or_default(),
        out.render_ms,
        out.rays as f64 / 1e6,
        rays_per_s / 1e6
    ));
    if nan_pixels > 0 {
        eprintln!("warning: {nan_pixels} pixels are NaN or infinite");
    }
    match shard {
        Some(spec) => kdray::shard::write_part(
            &args.output,
            &kdray::shard::Part::of_render(
                kdray::shard::identity(&prepared, backend),
                spec,
                &settings,
                &mut out,
                kdray::shard::rendered_on(backend, adapter.as_deref()),
                args.input.display().to_string(),
                kdray::shard::summary(&prepared),
            ),
        )?,
        None => out.image.save(&args.output)?,
    }
    let wrote = format!("wrote     {}", args.output.display());
    if args.output_arg.is_none() {
        // A name kdray chose: said even with --quiet.
        out!("{wrote}");
    } else {
        say(wrote);
    }
    let mut error = None;
    if let Some((path, r)) = &reference {
        let (m, _) = metrics::compare(&out.image, r).with_context(|| format!("comparing with {}", path.display()))?;
        // The result the user asked for: printed even with --quiet.
        out!("vs ref    {}: {m} at {:.1} ms", path.display(), out.render_ms);
        error = Some(m);
        if is_png(path) {
            say(format!("note      {} is 8-bit sRGB: {PNG_NOTE}", path.display()));
        }
    }

    if let Some(path) = &args.stats_json {
        let tree = prepared.tree.as_ref();
        let stats = RenderStats {
            scene: args.input.display().to_string(),
            backend,
            backend_requested: args.backend,
            backend_note,
            adapter,
            accel: args.accel,
            triangles: prepared.scene.triangles.len(),
            spheres: prepared.scene.spheres.len(),
            lights: prepared.scene.lights.len(),
            nodes: tree.map_or(0, |t| t.stats.nodes),
            leaves: tree.map_or(0, |t| t.stats.leaves),
            max_depth: tree.map_or(0, |t| t.max_depth),
            sah_cost: tree.map_or(0.0, |t| t.stats.sah_cost),
            kd_build: tree.map(|_| args.kd_build),
            load_ms,
            build_ms: prepared.build_ms,
            setup_ms,
            render_ms: out.render_ms,
            rays: out.rays,
            rays_per_s,
            integrator: settings.integrator,
            shard: shard.map(|s| format!("{s} by {}", s.by.name())),
            spp: settings.spp,
            width: settings.width,
            height: settings.height,
            nan_pixels,
            features,
            reference: reference.as_ref().map(|(p, _)| p.display().to_string()),
            error,
        };
        let json = serde_json::to_string_pretty(&stats)?;
        std::fs::write(path, json + "\n").with_context(|| format!("{}: cannot write stats", path.display()))?;
    }
    Ok(())
}

/// Largest image side, in pixels (the scene loader's limit).
pub(crate) const MAX_SIDE: u32 = scene::MAX_IMAGE_SIDE;

/// Command-line overrides bypass the scene loader's checks: repeat the
/// image-size bound (the option parsers only refuse zero and non-numbers).
pub(crate) fn check_settings(s: &kdray::scene::RenderSettings) -> Result<()> {
    if s.width == 0 || s.height == 0 || s.width > MAX_SIDE || s.height > MAX_SIDE {
        bail!(
            "image size {}×{} is out of range (1 to {MAX_SIDE} per side)",
            s.width,
            s.height
        );
    }
    Ok(())
}

/// Opens the renderer for `backend` ([`kdray::backend::open`], which owns
/// the choice and its fallback rules) and renders `region`.
pub(crate) fn render_with(
    prepared: &PreparedScene,
    settings: &kdray::scene::RenderSettings,
    region: &kdray::render::Region,
    backend: Backend,
    progress: &(dyn Fn(u64, u64) + Sync),
    say: &dyn Fn(String),
) -> Result<RenderRun> {
    let opened = kdray::backend::open(backend, prepared, None)?;
    if let Some(note) = &opened.note {
        say(format!("backend   {note}"));
    }
    let mut renderer = opened.renderer;
    let out = renderer.render_region(kdray::render::RenderJob {
        prepared,
        settings,
        region,
        progress,
        cancel: Some(&INTERRUPTED),
    })?;
    Ok(RenderRun {
        backend: renderer.backend(),
        note: opened.note,
        adapter: renderer.adapter(),
        features: renderer.features().map(serde_json::to_value).transpose()?,
        setup_ms: opened.setup_ms,
        out,
    })
}

/// What [`render_with`] ran, and its result.
pub(crate) struct RenderRun {
    backend: Backend,
    /// Why `auto` chose `backend`.
    note: Option<String>,
    adapter: Option<String>,
    features: Option<serde_json::Value>,
    /// GPU device, uploads and pipeline (the driver's compile included):
    /// the time before the first sample, not part of `out.render_ms`.
    setup_ms: f64,
    out: RenderOutput,
}

/// `1 light`, `3 lights`.
pub(crate) fn plural(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

/// True for a `.png` path (8-bit, clamped), by extension.
/// Why RMSE against a PNG is not the radiance error (`render --reference`,
/// `diff`).
pub(crate) const PNG_NOTE: &str = "a PNG holds radiance clamped to [0, 1], so RMSE and relMSE include the radiance above 1 \
                        it cannot hold (PSNR and FLIP compare clamped values); EXR images give the radiance error";

/// True for a `.png` path (any case).
pub(crate) fn is_png(path: &std::path::Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("png"))
}
