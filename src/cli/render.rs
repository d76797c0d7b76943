//! `kdray render`: check every output, load, override, build, render
//! through [`kdray::backend::open`] (in one call, or as a long render of
//! [`kdray::progressive`] steps: `--time-limit`, `--noise-threshold`,
//! `--checkpoint`, `--resume`), write the image and the stats.

use super::args::*;
use super::files::*;
use crate::{EXIT_INTERRUPTED, INTERRUPTED, install_interrupt_handler};
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use kdray::checkpoint;
use kdray::image::Image;
use kdray::metrics;
use kdray::progressive::{self, Adaptive, Stop};
use kdray::render::{Backend, OutputPaths, PreparedScene, Region, RenderStats, Renderer};
use kdray::scene;
use kdray::shard::ShardBy;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// `--checkpoint-every` without a value.
const DEFAULT_CHECKPOINT_EVERY_S: f64 = 60.0;

pub(crate) fn cmd_render(mut args: RenderArgs) -> Result<()> {
    let wall = Instant::now();
    if args.argv.is_empty() {
        args.argv = std::env::args_os().map(|a| a.to_string_lossy().into_owned()).collect();
    }
    let Some(input) = args.input.clone() else {
        return resume_command(args);
    };
    let shard = args
        .shard
        .as_deref()
        .map(|s| kdray::shard::ShardSpec::parse(s, args.shard_by))
        .transpose()
        .map_err(anyhow::Error::msg)?;
    args.output = match (&args.output_arg, shard) {
        (Some(p), _) => p.clone(),
        (None, Some(sh)) => default_part_output(&input, sh),
        (None, None) => default_output(&input),
    };
    let args = args;
    if shard.is_some() && args.output.extension().is_none_or(|e| !e.eq_ignore_ascii_case("exr")) {
        bail!(
            "{}: a shard is written as a part file for `kdray merge`, an OpenEXR image: name it .exr",
            args.output.display()
        );
    }
    let adaptive = args
        .noise_threshold
        .map(|t| Adaptive::new(t, args.min_spp.unwrap_or(progressive::DEFAULT_MIN_SPP)))
        .transpose()?;
    if adaptive.is_some() && shard.is_some_and(|s| s.by == ShardBy::Samples) {
        bail!(
            "--noise-threshold decides per tile from all of a tile's samples, so its render splits by tiles only \
             (--shard-by tiles), not by samples"
        );
    }
    // Checkpoints go to --checkpoint, or back into the file resumed.
    let checkpoint_path = args.checkpoint.clone().or(args.resume.clone());
    if args.checkpoint_every.is_some() && checkpoint_path.is_none() {
        bail!("--checkpoint-every needs --checkpoint FILE (or --resume FILE) to write to");
    }
    let long = args.time_limit.is_some() || adaptive.is_some() || checkpoint_path.is_some();
    let say = |s: String| {
        if !args.quiet {
            out!("{s}");
        }
    };

    // Every output is checked before the scene is loaded: a typo, a
    // read-only folder or a full disk must not cost a whole render.
    check_output_path(&args.output)?;
    args.outputs.check(&args.output)?;
    let mut inputs: Vec<(&str, &Path)> = vec![("input", &input)];
    if let Some(r) = &args.reference {
        inputs.push(("reference image", r));
    }
    check_distinct(&args.output, "output image", &inputs)?;
    if let Some(r) = &args.resume {
        kdray::image::check_input_file(r, "checkpoint to resume")?;
        check_distinct(r, "checkpoint", &[("output image", &args.output)])?;
    }
    let mut outputs: Vec<(&str, &Path)> = vec![("output image", &args.output)];
    if let Some(path) = &args.stats_json {
        check_file_path(path, "stats JSON")?;
        check_distinct(path, "stats JSON", &inputs)?;
        check_distinct(path, "stats JSON", &outputs)?;
        outputs.push(("stats JSON", path));
    }
    if let Some(path) = &args.write_scene {
        if !scene::is_model_file(&input) {
            bail!(
                "--write-scene writes the scene kdray generates around a model; {} is already a scene file \
                 (copy it and edit the copy)",
                input.display()
            );
        }
        if path.extension().is_none_or(|e| !e.eq_ignore_ascii_case("toml")) {
            bail!("{}: a scene file must end in .toml", path.display());
        }
        check_file_path(path, "scene file")?;
        check_distinct(path, "scene file", &inputs)?;
        check_distinct(path, "scene file", &outputs)?;
        outputs.push(("scene file", path));
    }
    if let Some(path) = &checkpoint_path {
        check_file_path(path, "checkpoint")?;
        check_distinct(path, "checkpoint", &inputs)?;
        check_distinct(path, "checkpoint", &outputs)?;
        outputs.push(("checkpoint", path));
    }
    for (what, path) in &outputs {
        check_writable(path, what)?;
    }

    install_interrupt_handler()?;
    let t0 = Instant::now();
    let mut loaded = load_input(&input, args.up)?;
    let file_integrator = loaded.scene.settings.integrator;
    {
        let s = &mut loaded.scene.settings;
        s.width = args.width.unwrap_or(s.width);
        s.height = args.height.unwrap_or(s.height);
        s.spp = args.spp.unwrap_or(s.spp);
        s.seed = args.seed.unwrap_or(s.seed);
        s.max_depth = args.max_depth.unwrap_or(s.max_depth);
        s.integrator = args.integrator.unwrap_or(s.integrator);
        s.sample_clamp = args.look.clamp.or(s.sample_clamp);
        check_settings(s)?;
    }
    let integrator = loaded.scene.settings.integrator;
    // One warning when whitted meets emission: the loader's for a whitted
    // scene file, this one where --integrator makes it whitted, none where
    // --integrator path renders the emission after all.
    if integrator != file_integrator {
        loaded
            .warnings
            .retain(|w| !w.contains(kdray::render::LOADER_WHITTED_EMISSION));
    }
    for w in &loaded.warnings {
        eprintln!("warning: {w}");
    }
    if let Some(w) = kdray::render::integrator_change_warning(&loaded.scene, file_integrator, integrator) {
        eprintln!("warning: {}: {w}", input.display());
    }
    if let Some(w) = kdray::render::whitted_transmission_warning(&loaded.scene, integrator) {
        eprintln!("warning: {}: {w}", input.display());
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
            .region_for(&loaded.scene.settings, adaptive.is_some())
            .map_err(|e| anyhow::anyhow!("--shard {sh}: {e}"))?,
        None => Region::full(&loaded.scene.settings),
    };
    // A tile shard holds its own rows only.
    let mem_settings = kdray::scene::RenderSettings {
        height: region.rows.len() as u32,
        ..loaded.scene.settings.clone()
    };
    let advice = match shard.map(|s| s.by) {
        Some(ShardBy::Samples) => {
            "make the image smaller, or split it by rows (`--shard-by tiles`: a part then holds its rows only)"
        }
        _ => "make the image smaller",
    };
    if long {
        check_memory_bytes(
            long_render_bytes(mem_settings.width, mem_settings.height, adaptive.is_some())
                + if args.reference.is_some() {
                    mem_settings.width as u64 * mem_settings.height as u64 * 12
                } else {
                    0
                },
            &format!("a {}×{} long render", mem_settings.width, mem_settings.height),
            advice,
        )?;
    } else {
        check_memory(&mem_settings, args.reference.is_some(), shard.is_some(), advice)?;
    }
    args.camera
        .change()
        .apply(&mut loaded)
        .map_err(|e| anyhow::anyhow!("{}: {e}", input.display()))?;
    if let Some(path) = &args.write_scene {
        if loaded.ground_triangles == 0 {
            bail!(
                "{}: --write-scene writes the scene kdray frames around a model; this glTF file has its own camera or \
                 lights, so it renders as a scene of its own and kdray generates none to write",
                input.display()
            );
        }
        let up = args.up.unwrap_or_default();
        let text = scene::model_scene_toml(&loaded, &input, up, path).map_err(anyhow::Error::msg)?;
        write_atomic(path, text.as_bytes(), "scene file")?;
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
        input.display(),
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
    let opened = kdray::backend::open(args.backend, &prepared, None)?;
    if let Some(note) = &opened.note {
        say(format!("backend   {note}"));
    }
    let mut renderer = opened.renderer;
    let backend = renderer.backend();
    let adapter = renderer.adapter();
    let features = renderer.features().map(serde_json::to_value).transpose()?;
    let job = Job {
        args: &args,
        input: &input,
        prepared: &prepared,
        region: &region,
        adaptive,
        backend,
        checkpoint: checkpoint_path.as_deref(),
        say: &say,
    };
    let mut run = if long {
        run_long(&job, renderer.as_mut(), &progress)?
    } else {
        run_plain(&job, renderer.as_mut(), &progress)?
    };
    bar.finish_and_clear();

    let nan_pixels = run.image.non_finite_count();
    if backend == Backend::Gpu {
        say(format!(
            "gpu setup {:.1} ms (device, uploads, kernel compile)",
            opened.setup_ms
        ));
    }
    let rays_per_s = run.rays as f64 / (run.render_ms / 1e3).max(1e-9);
    let samples = match &run.report {
        Some(r) if r.spp_min != r.spp_max => format!("{}–{} spp (mean {:.1})", r.spp_min, r.spp_max, r.spp_mean),
        _ => format!("{} spp", run.spp_done),
    };
    let of = if run.spp_done < settings.spp || run.report.is_some_and(|r| r.spp_max < settings.spp) {
        format!(" of {}", settings.spp)
    } else {
        String::new()
    };
    let what = match shard {
        None => format!("{}×{}, {samples}{of}", settings.width, settings.height),
        Some(sh) => format!(
            "{}×{}, {samples}{of}, shard {sh} by {}: rows {}..{}, samples {}..{}",
            settings.width,
            settings.height,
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
        run.render_ms,
        run.rays as f64 / 1e6,
        rays_per_s / 1e6
    ));
    if let (Some(a), Some(r)) = (&adaptive, &run.report) {
        let err = match (r.error_rms, r.error_max) {
            (Some(rms), Some(max)) => format!("error {rms:.4} rms over the image, {max:.4} the largest tile's"),
            _ => "error not yet estimated (no tile finished its first round)".into(),
        };
        // What the user asked for: printed even with --quiet.
        out!(
            "adaptive  noise threshold {}: {} of {} tiles reached it, {} stopped at {} spp; {err}",
            a.threshold,
            r.tiles_converged,
            r.tiles,
            r.tiles_capped,
            settings.spp
        );
    }
    if nan_pixels > 0 {
        eprintln!("warning: {nan_pixels} pixels are NaN or infinite");
    }

    // What is written depends on how the render ended.
    let write_image = match run.stopped {
        Stop::Interrupted => args.save_partial && shard.is_none(),
        _ => true,
    };
    if write_image {
        match shard {
            Some(spec) => kdray::shard::write_part(&args.output, &run.part(&job, spec, adapter.as_deref()))?,
            // A partial image through the tone map only; a finished one
            // also gets its AOV layers and denoising (`--aov`, `--denoise`).
            None if matches!(run.stopped, Stop::Interrupted) => {
                args.look.tone.tone_map().save(&run.image, &args.output)?
            }
            None => {
                let image = std::mem::replace(&mut run.image, Image::new(0, 0));
                let finished = args
                    .outputs
                    .finish(renderer.as_mut(), &prepared, &settings, image, &say)?;
                args.outputs.write(&finished, &args.output, &args.look.tone)?;
                run.image = finished.beauty;
            }
        }
    }
    let mut error = None;
    if write_image && let Some((path, r)) = &reference {
        let (m, _) = metrics::compare(&run.image, r).with_context(|| format!("comparing with {}", path.display()))?;
        // The result the user asked for: printed even with --quiet.
        out!("vs ref    {}: {m} at {:.1} ms", path.display(), run.render_ms);
        error = Some(m);
        if is_png(path) {
            say(format!("note      {} is 8-bit sRGB: {PNG_NOTE}", path.display()));
        }
    }
    if let Some(path) = &args.stats_json {
        let tree = prepared.tree.as_ref();
        let stats = RenderStats {
            version: env!("CARGO_PKG_VERSION").into(),
            build: kdray::shard::build_id().into(),
            scene: input.display().to_string(),
            backend,
            backend_requested: args.backend,
            backend_note: opened.note.clone(),
            adapter: adapter.clone(),
            accel: args.accel,
            triangles: prepared.scene.triangles.len(),
            spheres: prepared.scene.spheres.len(),
            lights: prepared.scene.lights.len(),
            nodes: tree.map_or(0, |t| t.stats.nodes),
            leaves: tree.map_or(0, |t| t.stats.leaves),
            tree_depth: tree.map_or(0, |t| t.max_depth),
            sah_cost: tree.map_or(0.0, |t| t.stats.sah_cost),
            kd_build: tree.map(|_| args.kd_build),
            load_ms,
            build_ms: prepared.build_ms,
            setup_ms: opened.setup_ms,
            render_ms: run.render_ms,
            render_ms_total: run.render_ms_total,
            wall_ms: wall.elapsed().as_secs_f64() * 1e3,
            rays: run.rays,
            rays_per_s,
            integrator: settings.integrator,
            max_depth: settings.max_depth,
            seed: settings.seed,
            shard: shard.map(|s| format!("{s} by {}", s.by.name())),
            spp: settings.spp,
            spp_done: run.spp_done,
            stopped: run.stopped.name().into(),
            image_written: write_image,
            checkpoint_written: run.checkpoint.stats(),
            time_limit_s: args.time_limit,
            adaptive: adaptive.map(|a| kdray::render::AdaptiveStats {
                noise_threshold: a.threshold,
                min_spp: a.min_spp,
                reached: run.report.expect("an adaptive run reports"),
            }),
            resumed_from: args.resume.as_ref().map(|p| p.display().to_string()),
            resumed_spp: run.resumed_spp,
            width: settings.width,
            height: settings.height,
            nan_pixels,
            peak_rss_bytes: kdray::bench::machine::peak_rss_bytes(),
            outputs: OutputPaths {
                image: args.output.display().to_string(),
                stats_json: Some(path.display().to_string()),
                scene_file: args.write_scene.as_ref().map(|p| p.display().to_string()),
                checkpoint: checkpoint_path.as_ref().map(|p| p.display().to_string()),
            },
            features,
            reference: reference.as_ref().map(|(p, _)| p.display().to_string()),
            error,
        };
        let json = serde_json::to_string_pretty(&stats)? + "\n";
        write_atomic(path, json.as_bytes(), "stats")?;
    }
    let resume_hint = || match &checkpoint_path {
        Some(c) if run.checkpoint.written() => format!(
            "; the checkpoint {} holds the samples so far (`--resume {}` continues)",
            c.display(),
            c.display()
        ),
        Some(c) => match run.checkpoint.failure(c) {
            Some(f) => format!("; the checkpoint was NOT written: {f}"),
            None => String::new(),
        },
        None => String::new(),
    };
    match run.stopped {
        Stop::Interrupted => {
            let what = if shard.is_some() {
                format!("the part {} was not written", args.output.display())
            } else if args.save_partial {
                format!("wrote the partial image to {}", args.output.display())
            } else {
                format!(
                    "{} was not written (--save-partial keeps the samples so far)",
                    args.output.display()
                )
            };
            let spp = if shard.is_some() {
                region.samples.len() as u32
            } else {
                settings.spp
            };
            eprintln!(
                "interrupted after {} of {spp} samples per pixel ({:.1} ms); {what}{}",
                run.spp_done,
                run.render_ms,
                resume_hint()
            );
            // The GPU device is let go before the process ends.
            drop(renderer);
            std::process::exit(EXIT_INTERRUPTED);
        }
        Stop::TimeLimit => {
            // Said even with --quiet: the image has fewer samples than the
            // scene asks for.
            out!(
                "time      --time-limit {}: stopped after {} of {} samples per pixel (whole passes){}",
                fmt_seconds(args.time_limit.unwrap_or(0.0)),
                run.spp_done,
                settings.spp,
                resume_hint()
            );
        }
        Stop::Complete | Stop::NoiseThreshold => {}
    }
    let wrote = format!("wrote     {}", args.output.display());
    if args.output_arg.is_none() {
        // A name kdray chose: said even with --quiet.
        out!("{wrote}");
    } else {
        say(wrote);
    }
    if let Some(c) = &checkpoint_path {
        if let Some(f) = run.checkpoint.failure(c) {
            // The image and stats are written; the checkpoint asked for is
            // not what it should be, and the exit status says so. (Under a
            // time limit the time-limit line above already told the same.)
            bail!(
                "the checkpoint was not written: {f} (the image {} was written)",
                args.output.display()
            );
        }
        if run.stopped.finished() && run.checkpoint.written() {
            say(format!(
                "checkpoint {} holds the finished render (delete it; `--resume` it to write the image again)",
                c.display()
            ));
        }
    }
    Ok(())
}

/// `1.5` → `1.5 s`, `90` → `90 s`.
fn fmt_seconds(s: f64) -> String {
    format!("{s} s")
}

/// What one `kdray render` renders (shared by [`run_plain`] and
/// [`run_long`]).
struct Job<'a> {
    args: &'a RenderArgs,
    input: &'a Path,
    prepared: &'a PreparedScene,
    region: &'a Region,
    adaptive: Option<Adaptive>,
    backend: Backend,
    checkpoint: Option<&'a Path>,
    say: &'a dyn Fn(String),
}

/// What a render produced.
struct Run {
    image: Image,
    stopped: Stop,
    spp_done: u32,
    /// This run's render time and rays; the render time of every run of a
    /// resumed render.
    render_ms: f64,
    render_ms_total: f64,
    rays: u64,
    /// The exact sums of the region (for a part) and each pixel's sample
    /// count where they differ (adaptive).
    sums: Vec<kdray::accum::PixelSum>,
    pixel_samples: Vec<u32>,
    report: Option<progressive::Report>,
    resumed_spp: Option<u32>,
    checkpoint: CheckpointEnd,
}

/// What became of `--checkpoint` when the render stopped.
enum CheckpointEnd {
    NotAsked,
    /// The file holds the render as it stopped.
    Written,
    /// The last write failed (`error`, the whole chain, naming the path).
    /// The file holds `on_disk` samples per pixel of an earlier write (or
    /// of the checkpoint resumed), or nothing of this render. The image is
    /// still written where the render finished, and the command then
    /// fails: an output asked for is missing, which a script must see.
    Failed {
        error: String,
        on_disk: Option<u32>,
    },
}

impl CheckpointEnd {
    fn written(&self) -> bool {
        matches!(self, CheckpointEnd::Written)
    }

    /// For `--stats-json`: null without `--checkpoint`.
    fn stats(&self) -> Option<bool> {
        match self {
            CheckpointEnd::NotAsked => None,
            c => Some(c.written()),
        }
    }

    /// `what became of FILE`, after a failed last write: the error and
    /// what the file holds.
    fn failure(&self, path: &Path) -> Option<String> {
        let CheckpointEnd::Failed { error, on_disk } = self else {
            return None;
        };
        let holds = match on_disk {
            Some(spp) => format!("{} holds {spp} spp of an earlier write", path.display()),
            None => format!("{} holds nothing of this render", path.display()),
        };
        Some(format!("{error}; {holds}"))
    }
}

impl Run {
    /// The part file of shard `spec`.
    fn part(&mut self, job: &Job, spec: kdray::shard::ShardSpec, adapter: Option<&str>) -> kdray::shard::Part {
        let s = &job.prepared.scene.settings;
        kdray::shard::Part {
            identity: progressive::identity(job.prepared, job.backend, job.adaptive.as_ref()),
            spec,
            width: s.width,
            height: s.height,
            spp: s.spp,
            region: Region {
                keep_sums: true,
                ..job.region.clone()
            },
            sums: std::mem::take(&mut self.sums),
            samples: std::mem::take(&mut self.pixel_samples),
            rendered_on: kdray::shard::rendered_on(job.backend, adapter),
            scene: job.input.display().to_string(),
            settings: progressive::summary(job.prepared, job.adaptive.as_ref()),
        }
    }
}

/// The render in one [`Renderer::render_region`] call (no long-render
/// option given): as before long renders existed, with nothing kept but
/// what the output needs.
fn run_plain(job: &Job, renderer: &mut dyn Renderer, progress: &(dyn Fn(u64, u64) + Sync)) -> Result<Run> {
    let settings = &job.prepared.scene.settings;
    let out = renderer.render_region(kdray::render::RenderJob {
        prepared: job.prepared,
        settings,
        region: job.region,
        progress,
        cancel: Some(&INTERRUPTED),
    })?;
    Ok(Run {
        stopped: if out.cancelled {
            Stop::Interrupted
        } else {
            Stop::Complete
        },
        spp_done: out.spp_done,
        render_ms: out.render_ms,
        render_ms_total: out.render_ms,
        rays: out.rays,
        image: out.image,
        sums: out.sums,
        pixel_samples: Vec::new(),
        report: None,
        resumed_spp: None,
        checkpoint: CheckpointEnd::NotAsked,
    })
}

/// The render as steps of [`progressive::run`]: from a resumed checkpoint
/// or from nothing, writing checkpoints as it goes and when it stops
/// early.
fn run_long(job: &Job, renderer: &mut dyn Renderer, progress: &(dyn Fn(u64, u64) + Sync)) -> Result<Run> {
    let args = job.args;
    let prepared = job.prepared;
    let settings = &prepared.scene.settings;
    let region = Region {
        keep_sums: true,
        ..job.region.clone()
    };
    let fresh = progressive::State::new(settings, &region, job.adaptive)?;
    let mut header = checkpoint::Header::new(
        job.backend,
        progressive::identity(prepared, job.backend, job.adaptive.as_ref()),
        job.input.display().to_string(),
        progressive::summary(prepared, job.adaptive.as_ref()),
        settings.spp,
    );
    header.command = without_resume(&args.argv);
    header.cwd = std::env::current_dir()
        .map(|d| d.to_string_lossy().into_owned())
        .unwrap_or_default();
    let (mut state, resumed_spp) = match &args.resume {
        Some(path) => {
            let ck = checkpoint::read(path)?;
            ck.header.check_same_render(&ck.state, &header, &fresh, path)?;
            let r = ck.state.report();
            (job.say)(format!(
                "resume    {}: {} spp so far ({:.1} s of render time)",
                path.display(),
                if r.spp_min == r.spp_max {
                    r.spp_min.to_string()
                } else {
                    format!("{}–{}", r.spp_min, r.spp_max)
                },
                ck.state.render_ms / 1e3
            ));
            (ck.state, Some(r.spp_min))
        }
        None => (fresh, None),
    };
    let (ms_before, rays_before) = (state.render_ms, state.rays);
    let every = Duration::from_secs_f64(args.checkpoint_every.unwrap_or(DEFAULT_CHECKPOINT_EVERY_S));
    // Steps of about a second (a quarter of the checkpoint interval when
    // that is shorter): what an interruption drops, and how closely the
    // checkpoints follow the interval.
    let step_target = match job.checkpoint {
        Some(_) => Duration::from_secs(1).min(every / 4),
        None => Duration::from_secs(1),
    };
    let mut last_write = Instant::now();
    // The samples per pixel the checkpoint file holds now (from this run's
    // writes, or the file resumed when it is the same), for what is said
    // when a write fails.
    let mut on_disk = match (&args.resume, job.checkpoint) {
        (Some(r), Some(c)) if r == c => resumed_spp,
        _ => None,
    };
    let mut write_failed = false;
    let mut after = |st: &progressive::State, next: Duration| -> Result<()> {
        let Some(path) = job.checkpoint else {
            return Ok(());
        };
        // Written when the next step would end past the interval: a kill
        // at any moment loses less than the interval.
        if last_write.elapsed() + next < every {
            return Ok(());
        }
        match checkpoint::write(path, &header, st) {
            Ok(()) => on_disk = Some(st.report().spp_min),
            Err(e) if !write_failed => {
                // The render goes on (its image is not at stake); the
                // previous checkpoint is intact. The write at the end says
                // whether the file holds the render in the end.
                eprintln!("warning: {} (the render goes on)", kdray::error_chain(&e));
                write_failed = true;
            }
            Err(_) => {}
        }
        last_write = Instant::now();
        Ok(())
    };
    let stopped = progressive::run(
        renderer,
        prepared,
        settings,
        &mut state,
        progressive::RunOptions {
            time_limit: args.time_limit.map(Duration::from_secs_f64),
            step_target,
            progress,
            cancel: Some(&INTERRUPTED),
            after_step: &mut after,
        },
    )?;
    // The end state, whatever the interval: nothing is lost on a stop. A
    // failure (the disk filled or the folder went away since the check)
    // does not cost the image, which is still written; the command then
    // fails naming the checkpoint (see `CheckpointEnd`).
    let checkpoint = match job.checkpoint {
        None => CheckpointEnd::NotAsked,
        Some(path) => match checkpoint::write(path, &header, &state) {
            Ok(()) => CheckpointEnd::Written,
            Err(e) => CheckpointEnd::Failed {
                error: kdray::error_chain(&e),
                on_disk,
            },
        },
    };
    let report = state.report();
    Ok(Run {
        image: state.image(),
        stopped,
        spp_done: report.spp_min,
        render_ms: state.render_ms - ms_before,
        render_ms_total: state.render_ms,
        rays: state.rays - rays_before,
        pixel_samples: if job.adaptive.is_some() {
            state.pixel_samples()
        } else {
            Vec::new()
        },
        sums: std::mem::take(&mut state.sums),
        report: job.adaptive.is_some().then_some(report),
        resumed_spp,
        checkpoint,
    })
}

/// `argv` without its `--resume FILE` (a checkpoint records the command
/// that renders, which a resume gives its own `--resume`).
fn without_resume(argv: &[String]) -> Vec<String> {
    let mut out = Vec::new();
    let mut skip = false;
    for a in argv {
        if std::mem::take(&mut skip) {
            continue;
        }
        if a == "--resume" {
            skip = true;
        } else if !a.starts_with("--resume=") {
            out.push(a.clone());
        }
    }
    out
}

/// `kdray render --resume FILE` without a scene: the command line that
/// wrote the checkpoint, run in the folder it ran in, with this command
/// line's options after it (a repeated option takes its last value).
fn resume_command(args: RenderArgs) -> Result<()> {
    let path = args.resume.clone().expect("clap asks for a scene or --resume");
    let header = checkpoint::read_header(&path)?;
    let Some(render_at) = header.command.iter().position(|a| a == "render") else {
        bail!(
            "{}: the checkpoint does not record the command that wrote it: give the scene and options again",
            path.display()
        );
    };
    let abs = std::path::absolute(&path).with_context(|| format!("{}", path.display()))?;
    let mut argv: Vec<String> = header.command[..=render_at].to_vec();
    argv.extend(header.command[render_at + 1..].iter().cloned());
    // This command line's options, after `render`.
    let now: Vec<String> = args.argv.clone();
    if let Some(at) = now.iter().position(|a| a == "render") {
        argv.extend(now[at + 1..].iter().cloned());
    }
    argv.push("--resume".into());
    argv.push(abs.to_string_lossy().into_owned());
    if !header.cwd.is_empty() && Path::new(&header.cwd).is_dir() {
        std::env::set_current_dir(&header.cwd)
            .with_context(|| format!("cannot change to {}, where the render ran", header.cwd))?;
    }
    let cli = <super::args::Cli as clap::Parser>::try_parse_from(&argv).map_err(|e| {
        anyhow::anyhow!(
            "{}: its command line does not parse with these options ({}): {}",
            path.display(),
            argv.join(" "),
            e.to_string().lines().next().unwrap_or_default()
        )
    })?;
    let super::args::Command::Render(again) = cli.command else {
        bail!("{}: its command line is not a render", path.display());
    };
    let mut again = *again;
    if again.input.is_none() {
        bail!("{}: its command line names no scene", path.display());
    }
    if !again.quiet {
        out!("resume    {} (in {})", argv[1..].join(" "), header.cwd);
    }
    again.argv = argv;
    cmd_render(again)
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

/// `1 light`, `3 lights`.
pub(crate) fn plural(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

/// Why RMSE against a PNG is not the radiance error (`render --reference`,
/// `diff`).
pub(crate) const PNG_NOTE: &str = "a PNG holds radiance clamped to [0, 1], so RMSE and relMSE include the radiance above 1 \
                        it cannot hold (PSNR and FLIP compare clamped values); EXR images give the radiance error";

/// True for a `.png` path (any case).
pub(crate) fn is_png(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("png"))
}
