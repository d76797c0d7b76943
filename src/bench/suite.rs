//! `kdray bench`: the size series (build and render tables, brute-force
//! comparison), ray throughput and the targets, written as `report.md`,
//! CSV files and SVG plots.

use super::machine::{Machine, command_line, cpu_steal_s, loadavg, utc_date};
use super::rays::{ray_sets, row_kernel, time_intersect, time_occluded};
use super::scenes::{BenchScene, grid_scene, mesh_scene};
use super::stats::{Order, Summary, fit_loglog};
use super::svg::{LogLogPlot, Series, guide_through};
use crate::cpu::SceneQuery;
use crate::gpu::{GpuContext, GpuRenderer, SpecializationFigures};
use crate::kdtree::bench::time_build;
use crate::kdtree::{BuildMethod, BuildOptions};
use crate::math::{Aabb, Ray, Vec3};
use crate::render::{AccelKind, Backend, PreparedScene};
use crate::scene::{Light, RenderSettings};
use anyhow::{Context, Result};
use std::fmt::Write;
use std::path::PathBuf;
use std::time::Instant;

/// What `kdray bench` runs.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Small sizes and one run: a smoke test (well under 2 minutes).
    pub quick: bool,
    /// Output folder (created).
    pub out: PathBuf,
    /// Timed repetitions per figure (median and min–max are reported).
    pub runs: usize,
    /// Samples per pixel of the size-series renders.
    pub spp: u32,
    /// Compare with peer libraries (needs the `peers` cargo feature).
    pub peers: bool,
}

impl BenchOptions {
    /// The defaults for a full or a `--quick` run.
    pub fn new(quick: bool, out: PathBuf) -> Self {
        BenchOptions {
            quick,
            out,
            runs: if quick { 1 } else { 3 },
            spp: if quick { 1 } else { 4 },
            peers: false,
        }
    }
}

const W: u32 = 320;
const H: u32 = 240;

/// Brute force's outcome for one backend.
#[derive(Clone, Debug)]
enum Outcome {
    Ms(Summary),
    NotRun(String),
}

impl Outcome {
    fn cell(&self, digits: usize) -> String {
        match self {
            Outcome::Ms(s) => s.fmt(digits),
            Outcome::NotRun(why) => why.clone(),
        }
    }
    fn median(&self) -> Option<f64> {
        match self {
            Outcome::Ms(s) => Some(s.median),
            Outcome::NotRun(_) => None,
        }
    }
}

/// One scene of the size series.
struct Row {
    name: String,
    source: String,
    prims: usize,
    build_ms: Summary,
    /// The same build with [`BuildMethod::Binned`], and its SAH cost.
    binned_ms: Summary,
    binned_sah: f64,
    nodes: usize,
    leaves: usize,
    depth: u32,
    sah: f64,
    prims_per_leaf: f64,
    gpu_ms: Outcome,
    cpu_ms: Summary,
    gpu_brute_ms: Outcome,
    /// Kernel (primary + 1 shadow ray per pixel): brute force on every
    /// `row_step`-th row, extrapolated to the full frame; the k-d tree on
    /// the whole frame.
    row_step: u32,
    kernel_kd_ms: Summary,
    kernel_brute_ms: Summary,
}

fn ms_summary(xs: &[f64]) -> Summary {
    Summary::of(xs).unwrap_or(Summary {
        median: f64::NAN,
        min: f64::NAN,
        max: f64::NAN,
        n: 0,
    })
}

fn gpu_error_cell(e: &anyhow::Error) -> String {
    let s = format!("{e:#}");
    if s.contains(crate::gpu::renderer::LOOP_LIMIT_MESSAGE) {
        "n/a (exceeds llvmpipe's loop limit)".into()
    } else {
        format!("n/a ({})", s.lines().next().unwrap_or("error"))
    }
}

/// Runs the suite and writes the report; returns the report's path.
pub fn run(opts: &BenchOptions) -> Result<PathBuf> {
    let started = Instant::now();
    let steal_start = cpu_steal_s();
    std::fs::create_dir_all(&opts.out).with_context(|| format!("creating {}", opts.out.display()))?;
    let machine = Machine::detect();
    let date = utc_date();
    let cmd = command_line();
    let gpu = GpuContext::new();
    let (adapter, ctx) = match gpu {
        Ok(c) => (c.adapter_name(), Some(c)),
        Err(e) => (format!("none ({e})"), None),
    };
    let llvmpipe = adapter.to_lowercase().contains("llvmpipe");
    let say = |s: &str| eprintln!("[bench {:6.1}s] {s}", started.elapsed().as_secs_f64());
    say(&format!("adapter: {adapter}"));

    // --- size series ---
    let files: &[&str] = if opts.quick {
        &["dragknob.obj", "cow.obj"]
    } else {
        &[
            "dragknob.obj",
            "cow.obj",
            "bear.obj",
            "man.obj",
            "bunny00.obj",
            "refined_elephant.obj",
        ]
    };
    let mut scenes: Vec<BenchScene> = Vec::new();
    let mut skipped = Vec::new();
    for f in files {
        match mesh_scene(f) {
            Ok(s) => scenes.push(s),
            Err(e) => skipped.push(format!("{f}: {e:#}")),
        }
    }
    if !opts.quick {
        if let Some(b) = scenes.iter().find(|s| s.name == "bunny00") {
            let g = grid_scene(b, 4);
            scenes.push(g);
        } else {
            skipped.push("bunny00 4×4 grid: bunny00.obj not found".into());
        }
    }
    let budget_s = if opts.quick { 1.0 } else { 8.0 };
    let gpu_brute_max = if opts.quick { 1_000 } else { 6_000 };
    let mut rows = Vec::new();
    for bs in &scenes {
        let prims = crate::render::build_prims(&bs.scene);
        say(&format!("{}: {} primitives", bs.name, prims.len()));
        let mut builds = Vec::new();
        let mut tree = None;
        for _ in 0..opts.runs {
            let (t, d) = time_build(&prims, &BuildOptions::default(), 1);
            builds.push(d.as_secs_f64() * 1e3);
            tree = Some(t);
        }
        let tree = tree.expect("runs ≥ 1");
        let binned_opts = BuildOptions {
            method: BuildMethod::Binned,
            ..Default::default()
        };
        let mut binned_builds = Vec::new();
        let mut binned_sah = f64::NAN;
        for _ in 0..opts.runs {
            let (t, d) = time_build(&prims, &binned_opts, 1);
            binned_builds.push(d.as_secs_f64() * 1e3);
            binned_sah = t.stats.sah_cost;
        }
        let mut scene = bs.scene.clone();
        scene.settings = RenderSettings {
            width: W,
            height: H,
            spp: opts.spp,
            ..scene.settings
        };
        let settings = scene.settings.clone();
        let st = tree.stats;
        let depth = tree.max_depth;
        let kd = PreparedScene {
            scene: scene.clone(),
            tree: Some(tree),
            build_ms: builds[0],
        };
        let brute = PreparedScene {
            scene,
            tree: None,
            build_ms: 0.0,
        };
        // GPU, k-d tree.
        let gpu_ms = match &ctx {
            None => Outcome::NotRun("n/a (no adapter)".into()),
            Some(ctx) => match time_renders(Backend::Gpu, Some(ctx), &kd, &settings, opts.runs) {
                Ok(v) => Outcome::Ms(ms_summary(&v)),
                Err(e) => Outcome::NotRun(gpu_error_cell(&e)),
            },
        };
        say(&format!("  gpu {}", gpu_ms.cell(1)));
        let cpu = time_renders(Backend::Cpu, None, &kd, &settings, opts.runs)?;
        let cpu_ms = ms_summary(&cpu);
        say(&format!("  cpu {}", cpu_ms.fmt(1)));
        let n = prims.len();
        let gpu_brute_ms = match &ctx {
            None => Outcome::NotRun("n/a (no adapter)".into()),
            // One ray testing every primitive exceeds llvmpipe's 65,535
            // iterations per loop: not run (the renderer would refuse it).
            Some(_) if llvmpipe && n > 65_535 => {
                Outcome::NotRun("not run (> llvmpipe's 65,535-iteration loop limit)".into())
            }
            Some(_) if n > gpu_brute_max => Outcome::NotRun(format!("not run (> {gpu_brute_max} prims)")),
            Some(ctx) => match time_renders(Backend::Gpu, Some(ctx), &brute, &settings, opts.runs) {
                Ok(v) => Outcome::Ms(ms_summary(&v)),
                Err(e) => Outcome::NotRun(gpu_error_cell(&e)),
            },
        };
        say(&format!("  gpu brute {}", gpu_brute_ms.cell(1)));
        // Brute-force kernel: calibrate on the middle row, then pick a row
        // step that fits the budget; time the k-d tree on the same rows.
        let (t_row, _) = row_kernel(&brute, W, H, &[H / 2]);
        let step = ((t_row * H as f64 * opts.runs as f64 / budget_s).ceil() as u32).clamp(1, H);
        let rows_sel: Vec<u32> = (step / 2..H).step_by(step as usize).collect();
        let scale = H as f64 / rows_sel.len() as f64;
        let kb: Vec<f64> = (0..opts.runs)
            .map(|_| row_kernel(&brute, W, H, &rows_sel).0 * 1e3 * scale)
            .collect();
        // The k-d tree is fast enough to trace the whole frame: no
        // extrapolation on that side.
        let all_rows: Vec<u32> = (0..H).collect();
        let kk: Vec<f64> = (0..opts.runs)
            .map(|_| row_kernel(&kd, W, H, &all_rows).0 * 1e3)
            .collect();
        let (kernel_brute_ms, kernel_kd_ms) = (ms_summary(&kb), ms_summary(&kk));
        say(&format!(
            "  kernel on 1 row in {step}: brute {} kd {}",
            kernel_brute_ms.fmt(1),
            kernel_kd_ms.fmt(2)
        ));
        rows.push(Row {
            name: bs.name.clone(),
            source: bs.source.clone(),
            prims: n,
            build_ms: ms_summary(&builds),
            binned_ms: ms_summary(&binned_builds),
            binned_sah,
            nodes: st.nodes,
            leaves: st.leaves,
            depth,
            sah: st.sah_cost,
            prims_per_leaf: st.mean_prims_per_leaf,
            gpu_ms,
            cpu_ms,
            gpu_brute_ms,
            row_step: step,
            kernel_kd_ms,
            kernel_brute_ms,
        });
    }

    // --- ray throughput ---
    let tp_name = if opts.quick { "cow.obj" } else { "bunny00.obj" };
    let throughput = match mesh_scene(tp_name) {
        Ok(bs) => Some(throughput(&bs, ctx.as_ref(), opts, &say)?),
        Err(e) => {
            skipped.push(format!("throughput: {e:#}"));
            None
        }
    };

    // --- shader specialization (issue 8) ---
    let special = specialization(ctx.as_ref(), opts, &say);

    // --- GPU bunny targets: the target scene (direct lighting) and the
    // full bunny scene, as shipped (320×240, 16 spp) ---
    let steal_before_targets = cpu_steal_s();
    let (bunny_target, bunny_full) = if opts.quick {
        (None, None)
    } else {
        (
            gpu_scene_target(ctx.as_ref(), "bunny_direct.toml", opts.runs, &say),
            gpu_scene_target(ctx.as_ref(), "bunny.toml", opts.runs, &say),
        )
    };

    let end_load = loadavg();
    let steal_end = cpu_steal_s();
    let steal = match (steal_start, steal_before_targets, steal_end) {
        (Some(a), Some(b), Some(c)) => {
            let targets_ran = bunny_target.is_some() || bunny_full.is_some();
            Some((c - a, targets_ran.then_some(c - b)))
        }
        _ => None,
    };
    write_outputs(
        opts,
        &Header {
            date,
            machine: &machine,
            cmd: &cmd,
            adapter: &adapter,
            end_load: &end_load,
            steal,
            total_s: started.elapsed().as_secs_f64(),
        },
        &rows,
        throughput.as_ref(),
        &special,
        [bunny_target.as_ref(), bunny_full.as_ref()],
        &skipped,
    )
}

struct Header<'a> {
    /// The run's start, `YYYY-MM-DD` (UTC).
    date: String,
    machine: &'a Machine,
    cmd: &'a str,
    adapter: &'a str,
    end_load: &'a str,
    /// CPU steal in seconds over the whole run and over the GPU bunny
    /// targets at its end (when they ran: not with `--quick` or without an
    /// adapter); `None` where
    /// `/proc/stat` has no steal column.
    steal: Option<(f64, Option<f64>)>,
    total_s: f64,
}

/// Rays per second of each kind, per backend.
struct Throughput {
    scene: String,
    prims: usize,
    image: (u32, u32),
    cpu_primary: Summary,
    cpu_shadow: Summary,
    cpu_random: Summary,
    counts: (usize, usize, usize),
    gpu: Result<GpuThroughput, String>,
    gpu_spp: u32,
    /// `--peers`: our k-d tree against obvhs on the same rays.
    peers: Result<PeerTable, String>,
}

/// GPU rays per second (Mrays/s).
struct GpuThroughput {
    /// Full renders without lights (primary rays only).
    render_primary: Summary,
    /// Full renders with one point light (primary + shadow rays).
    render_shadow: Summary,
    /// Shadow rays alone, estimated from the two renders' times.
    shadow_estimate: Option<f64>,
    /// The ray kernel (`GpuRenderer::trace_rays`) on the CPU's primary and
    /// random ray sets: traversal alone, closest hit (its own result: a
    /// failure here leaves the render figures standing).
    kernel: Result<(Summary, Summary), String>,
}

#[cfg(feature = "peers")]
type PeerTable = super::peers::PeerFigures;
#[cfg(not(feature = "peers"))]
type PeerTable = std::convert::Infallible;

#[cfg(feature = "peers")]
fn peer_figures(
    bs: &BenchScene,
    sets: &super::rays::RaySets,
    runs: usize,
    say: &dyn Fn(&str),
) -> Result<PeerTable, String> {
    let tris: Vec<[Vec3; 3]> = bs.scene.triangles[..bs.model_triangles].iter().map(|t| t.v).collect();
    // Every other pixel in x and y of the (640×480) primary set: the whole
    // view at 320×240, not its top rows; the same number of random rays.
    let w = sets.width as usize;
    let primary: Vec<crate::math::Ray> = sets
        .primary
        .iter()
        .enumerate()
        .filter(|(i, _)| (i % w).is_multiple_of(2) && (i / w).is_multiple_of(2))
        .map(|(_, r)| *r)
        .collect();
    let random = &sets.random[..primary.len().min(sets.random.len())];
    let f = super::peers::compare(&tris, &primary, random, runs);
    for r in &f.rows {
        say(&format!(
            "peers {}: build {} ms, primary {}, random {} Mrays/s",
            r.name,
            r.build_ms.fmt(1),
            r.primary_mrays.fmt(2),
            r.random_mrays.fmt(2)
        ));
    }
    Ok(f)
}

/// The peer comparison alone, as `kdray bench --peers` runs it, on `bs`
/// with its primary rays at `w×h` (the report subsamples them to every
/// other pixel) and `runs` timed runs: the report's "Peers" section and its
/// line of the targets table. A cheap way to run the `peers` code (CI does,
/// on a small mesh).
#[cfg(feature = "peers")]
pub fn peer_report(bs: &BenchScene, w: u32, h: u32, runs: usize) -> Result<(super::peers::PeerFigures, String)> {
    let prepared = PreparedScene::new(bs.scene.clone(), AccelKind::Kd);
    let sets = super::rays::ray_sets(&prepared, w, h, model_bounds(bs));
    let peers = peer_figures(bs, &sets, runs, &|_| {});
    let mut md = String::new();
    write_peers(&mut md, Some(&peers));
    let _ = writeln!(md, "\n| target | measured | met? |\n|---|---|---|");
    write_peer_target(&mut md, Some(&peers));
    Ok((peers.map_err(anyhow::Error::msg)?, md))
}

#[cfg(not(feature = "peers"))]
fn peer_figures(_: &BenchScene, _: &super::rays::RaySets, _: usize, _: &dyn Fn(&str)) -> Result<PeerTable, String> {
    Err("not built: `cargo build --release --features peers`".into())
}

/// The bounds of `bs`'s model (its ground left out): where random rays start.
fn model_bounds(bs: &BenchScene) -> Aabb {
    bs.scene.triangles[..bs.model_triangles]
        .iter()
        .fold(Aabb::EMPTY, |b, t| b.union(&t.bounds()))
}

fn throughput(
    bs: &BenchScene,
    ctx: Option<&GpuContext>,
    opts: &BenchOptions,
    say: &dyn Fn(&str),
) -> Result<Throughput> {
    let prepared = PreparedScene::new(bs.scene.clone(), AccelKind::Kd);
    let (w, h) = if opts.quick { (320, 240) } else { (640, 480) };
    let sets = ray_sets(&prepared, w, h, model_bounds(bs));
    let q = SceneQuery::new(&prepared);
    let rate = |n: usize, secs: Vec<f64>| ms_summary(&secs.iter().map(|s| n as f64 / s / 1e6).collect::<Vec<_>>());
    let runs = opts.runs.max(3);
    let cpu_primary = rate(
        sets.primary.len(),
        (0..runs).map(|_| time_intersect(&q, &sets.primary)).collect(),
    );
    let cpu_shadow = rate(
        sets.shadow.len(),
        (0..runs).map(|_| time_occluded(&q, &sets.shadow)).collect(),
    );
    let cpu_random = rate(
        sets.random.len(),
        (0..runs).map(|_| time_intersect(&q, &sets.random)).collect(),
    );
    say(&format!(
        "throughput cpu: primary {} shadow {} random {} Mrays/s",
        cpu_primary.fmt(2),
        cpu_shadow.fmt(2),
        cpu_random.fmt(2)
    ));
    // GPU: primary only (no lights, max_depth 1) vs one point light at the
    // area light's centre (primary + one shadow ray per hit).
    let gpu_spp = if opts.quick { 1 } else { 4 };
    let gpu = match ctx {
        None => Err("n/a (no adapter)".to_string()),
        Some(ctx) => {
            let mut settings = RenderSettings {
                width: 320,
                height: 240,
                spp: gpu_spp,
                max_depth: 1,
                light_samples: 1,
                ..prepared.scene.settings.clone()
            };
            settings.seed = 7;
            let measure = |lights: Vec<Light>| -> Result<(Vec<f64>, u64, f64)> {
                let mut scene = prepared.scene.clone();
                scene.lights = lights;
                let p = PreparedScene {
                    scene,
                    tree: prepared.tree.clone(),
                    build_ms: 0.0,
                };
                let mut r = GpuRenderer::new(ctx, &p)?;
                // One untimed warm-up render (first-use costs).
                r.render(&settings, &|_, _| {})?;
                let mut rates = Vec::new();
                let mut times = Vec::new();
                let mut rays = 0;
                for _ in 0..runs {
                    let o = r.render(&settings, &|_, _| {})?;
                    rates.push(o.rays as f64 / (o.render_ms / 1e3) / 1e6);
                    times.push(o.render_ms);
                    rays = o.rays;
                }
                Ok((rates, rays, ms_summary(&times).median))
            };
            let target = super::scenes::light_target(&prepared.scene).unwrap_or(Vec3::Y);
            let point = Light::Point {
                position: target,
                intensity: Vec3::ONE,
            };
            // The ray kernel on the CPU's ray sets (closest hit, no t_max).
            let kernel = || -> Result<(Summary, Summary)> {
                let mut r = GpuRenderer::new(ctx, &prepared)?;
                let mut rate = |rays: &[Ray]| -> Result<Summary> {
                    let rays: Vec<(Ray, f32)> = rays.iter().map(|r| (*r, f32::MAX)).collect();
                    // Untimed first call: builds the ray pipeline.
                    r.trace_rays(&rays[..rays.len().min(4096)])?;
                    let mut rates = Vec::new();
                    for _ in 0..runs {
                        let t = r.trace_rays(&rays)?;
                        rates.push(rays.len() as f64 / (t.ms / 1e3) / 1e6);
                    }
                    Ok(ms_summary(&rates))
                };
                Ok((rate(&sets.primary)?, rate(&sets.random)?))
            };
            match (measure(Vec::new()), measure(vec![point])) {
                (Ok(a), Ok(b)) => {
                    // Shadow-ray estimate from the difference of the median
                    // times (rays are the same every run). The two kernels
                    // also differ by the point-light code, which is in Δt.
                    let shadow = match b.1.checked_sub(a.1) {
                        Some(d) if d > 0 && b.2 > a.2 => Some(d as f64 / ((b.2 - a.2) / 1e3) / 1e6),
                        _ => None,
                    };
                    let kernel = kernel().map_err(|e| gpu_error_cell(&e));
                    if let Ok((kp, kr)) = &kernel {
                        say(&format!(
                            "throughput gpu kernel: primary {} random {} Mrays/s",
                            kp.fmt(2),
                            kr.fmt(2)
                        ));
                    }
                    Ok(GpuThroughput {
                        render_primary: ms_summary(&a.0),
                        render_shadow: ms_summary(&b.0),
                        shadow_estimate: shadow,
                        kernel,
                    })
                }
                (Err(e), _) | (_, Err(e)) => Err(gpu_error_cell(&e)),
            }
        }
    };
    // Peers: the model's triangles and a 320×240 subsample of the same
    // rays, single-threaded on both sides.
    let peers = if !opts.peers {
        Err("not measured (no `--peers`)".to_string())
    } else {
        peer_figures(bs, &sets, opts.runs.max(3), say)
    };
    Ok(Throughput {
        peers,
        scene: bs.name.clone(),
        prims: bs.scene.primitive_count(),
        image: (w, h),
        cpu_primary,
        cpu_shadow,
        cpu_random,
        counts: (sets.primary.len(), sets.shadow.len(), sets.random.len()),
        gpu,
        gpu_spp,
    })
}

/// `scenes/NAME` from the working directory or the source tree.
fn scene_path(name: &str) -> Option<PathBuf> {
    [
        PathBuf::from("scenes").join(name),
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenes")
            .join(name),
    ]
    .into_iter()
    .find(|p| p.is_file())
}

/// Scenes of the specialization comparison (issue 8): a diffuse-only mesh
/// under one area light, the glass scene, and the Cornell box with every
/// material kind; `--quick` keeps the first and shrinks the image.
const SPECIALIZATION_SCENES: [&str; 3] = ["bunny_direct.toml", "glass.toml", "cornell.toml"];

/// Specialized vs all-features kernels on [`SPECIALIZATION_SCENES`]: build
/// (compose, module, pipeline) and render times, see
/// [`crate::gpu::bench_specialization`].
fn specialization(
    ctx: Option<&GpuContext>,
    opts: &BenchOptions,
    say: &dyn Fn(&str),
) -> Result<Vec<SpecializationFigures>, String> {
    let ctx = ctx.ok_or("n/a (no adapter)")?;
    let names: &[&str] = if opts.quick {
        &SPECIALIZATION_SCENES[..1]
    } else {
        &SPECIALIZATION_SCENES
    };
    let (w, h, spp) = if opts.quick { (64, 48, 1) } else { (W, H, 4) };
    let mut scenes = Vec::new();
    for name in names {
        let path = scene_path(name).ok_or_else(|| format!("scenes/{name} not found"))?;
        let loaded = crate::scene::load_scene_or_model(&path).map_err(|e| format!("{e:#}"))?;
        let mut scene = loaded.scene;
        scene.settings.width = w;
        scene.settings.height = h;
        scene.settings.spp = spp;
        scenes.push((
            name.trim_end_matches(".toml").to_string(),
            PreparedScene::new(scene, AccelKind::Kd),
        ));
    }
    let figs =
        crate::gpu::bench_specialization(ctx, &scenes, opts.runs.max(2) as u32).map_err(|e| gpu_error_cell(&e))?;
    for f in &figs {
        say(&format!(
            "specialization {}: pipeline {:.0} vs {:.0} ms, render {:.1} vs {:.1} ms",
            f.scene, f.specialized_build.pipeline_ms, f.all_build.pipeline_ms, f.specialized_render_ms, f.all_render_ms
        ));
    }
    Ok(figs)
}

/// A shipped scene on the GPU at its own settings: build ms and render ms
/// summaries (`None` when the file is not found).
fn gpu_scene_target(
    ctx: Option<&GpuContext>,
    name: &str,
    runs: usize,
    say: &dyn Fn(&str),
) -> Option<Result<(f64, Summary), String>> {
    let path = scene_path(name)?;
    let ctx = match ctx {
        Some(c) => c,
        None => return Some(Err("n/a (no adapter)".into())),
    };
    let run = || -> Result<(f64, Summary)> {
        let loaded = crate::scene::load_scene_or_model(&path)?;
        let p = PreparedScene::new(loaded.scene, AccelKind::Kd);
        let settings = p.scene.settings.clone();
        let v = time_renders(Backend::Gpu, Some(ctx), &p, &settings, runs.max(3))?;
        Ok((p.build_ms, ms_summary(&v)))
    };
    let res = run().map_err(|e| gpu_error_cell(&e));
    if let Ok((_, s)) = &res {
        say(&format!("gpu {name}: {} ms", s.fmt(1)));
    }
    Some(res)
}

/// Render times (ms) of `runs` renders of `prepared` on `backend` (through
/// the renderer contract), after one untimed warm-up render on the GPU
/// (pipeline compilation and other first-use costs).
fn time_renders(
    backend: Backend,
    ctx: Option<&crate::gpu::GpuContext>,
    prepared: &PreparedScene,
    settings: &crate::scene::RenderSettings,
    runs: usize,
) -> Result<Vec<f64>> {
    let mut r = crate::render::open(backend, prepared, ctx)?.renderer;
    let mut once = || r.render(prepared, settings, &|_, _| {}, None).map(|o| o.render_ms);
    if backend == Backend::Gpu {
        once()?;
    }
    (0..runs).map(|_| once()).collect()
}

fn fmt_int(n: usize) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

fn csv_num(x: Option<f64>) -> String {
    x.map_or(String::new(), |v| format!("{v:.4}"))
}

fn write_outputs(
    opts: &BenchOptions,
    hd: &Header,
    rows: &[Row],
    tp: Option<&Throughput>,
    special: &Result<Vec<SpecializationFigures>, String>,
    [bunny, bunny_full]: [Option<&Result<(f64, Summary), String>>; 2],
    skipped: &[String],
) -> Result<PathBuf> {
    let out = &opts.out;
    let write = |name: &str, text: &str| -> Result<()> {
        let p = out.join(name);
        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))
    };
    // CSV.
    let mut csv = String::from(
        "scene,prims,build_ms_median,build_ms_min,build_ms_max,nodes,leaves,max_depth,sah_cost,prims_per_leaf,binned_build_ms_median,binned_sah_cost\n",
    );
    for r in rows {
        let _ = writeln!(
            csv,
            "{},{},{:.4},{:.4},{:.4},{},{},{},{:.4},{:.4},{:.4},{:.4}",
            r.name,
            r.prims,
            r.build_ms.median,
            r.build_ms.min,
            r.build_ms.max,
            r.nodes,
            r.leaves,
            r.depth,
            r.sah,
            r.prims_per_leaf,
            r.binned_ms.median,
            r.binned_sah
        );
    }
    write("build.csv", &csv)?;
    let mut csv = String::from(
        "scene,prims,width,height,spp,gpu_ms,cpu_ms,gpu_brute_ms,row_step,kernel_kd_ms,kernel_brute_ms,speedup\n",
    );
    for r in rows {
        let _ = writeln!(
            csv,
            "{},{},{W},{H},{},{},{:.4},{},{},{:.4},{:.4},{:.4}",
            r.name,
            r.prims,
            opts.spp,
            csv_num(r.gpu_ms.median()),
            r.cpu_ms.median,
            csv_num(r.gpu_brute_ms.median()),
            r.row_step,
            r.kernel_kd_ms.median,
            r.kernel_brute_ms.median,
            r.kernel_brute_ms.median / r.kernel_kd_ms.median
        );
    }
    write("render.csv", &csv)?;
    if let Some(t) = tp {
        let mut csv = String::from("backend,kind,mrays_per_s_median,min,max\n");
        for (k, s) in [
            ("primary", &t.cpu_primary),
            ("shadow", &t.cpu_shadow),
            ("random", &t.cpu_random),
        ] {
            let _ = writeln!(csv, "cpu,{k},{:.4},{:.4},{:.4}", s.median, s.min, s.max);
        }
        if let Ok(g) = &t.gpu {
            let mut rows = vec![
                ("primary_render", &g.render_primary),
                ("primary_shadow_render", &g.render_shadow),
            ];
            if let Ok((p, r)) = &g.kernel {
                rows.extend([("primary_kernel", p), ("random_kernel", r)]);
            }
            for (k, s) in rows {
                let _ = writeln!(csv, "gpu,{k},{:.4},{:.4},{:.4}", s.median, s.min, s.max);
            }
        }
        write("throughput.csv", &csv)?;
    }

    // Plots.
    let pts = |f: &dyn Fn(&Row) -> Option<f64>| -> Vec<(f64, f64)> {
        rows.iter().filter_map(|r| f(r).map(|y| (r.prims as f64, y))).collect()
    };
    let (nmin, nmax) = (
        rows.iter().map(|r| r.prims).min().unwrap_or(1) as f64,
        rows.iter().map(|r| r.prims).max().unwrap_or(10) as f64,
    );
    let build_pts = pts(&|r| Some(r.build_ms.median));
    let mut series = vec![
        Series::data("k-d tree build, exact (median)", build_pts.clone()),
        Series::data("k-d tree build, binned (median)", pts(&|r| Some(r.binned_ms.median))),
    ];
    if let Some(&(x, y)) = build_pts.last() {
        series.push(Series::guide(
            "N log N",
            guide_through(|n| n * n.ln(), nmin, nmax, x, y),
        ));
        series.push(Series::guide("N", guide_through(|n| n, nmin, nmax, x, y)));
    }
    let plot = LogLogPlot {
        title: "SAH k-d tree build time".into(),
        x_label: "primitives".into(),
        y_label: "build time (ms)".into(),
        series,
    };
    write("build_time.svg", &plot.to_svg())?;
    let mut series = vec![
        Series::data("GPU render (k-d)", pts(&|r| r.gpu_ms.median())),
        Series::data("CPU render (k-d)", pts(&|r| Some(r.cpu_ms.median))),
        Series::data("CPU kernel k-d", pts(&|r| Some(r.kernel_kd_ms.median))),
        Series::data(
            "CPU kernel brute force (extrapolated)",
            pts(&|r| Some(r.kernel_brute_ms.median)),
        ),
        Series::data("GPU render brute force", pts(&|r| r.gpu_brute_ms.median())),
    ];
    // Guides through the largest brute-force figure: brute force is linear
    // in N per ray; N log N is drawn as the reference.
    if let Some(r) = rows.last() {
        let (x, y) = (r.prims as f64, r.kernel_brute_ms.median);
        series.push(Series::guide(
            "N log N",
            guide_through(|n| n * n.ln(), nmin, nmax, x, y),
        ));
        series.push(Series::guide("N", guide_through(|n| n, nmin, nmax, x, y)));
    }
    let plot = LogLogPlot {
        title: format!("Render time, {W}×{H}"),
        x_label: "primitives".into(),
        y_label: "time (ms)".into(),
        series,
    };
    write("render_time.svg", &plot.to_svg())?;
    let plot = LogLogPlot {
        title: "Speed-up of the k-d tree over brute force".into(),
        x_label: "primitives".into(),
        y_label: "speed-up (×)".into(),
        series: vec![
            Series::data(
                "CPU kernel",
                pts(&|r| Some(r.kernel_brute_ms.median / r.kernel_kd_ms.median)),
            ),
            Series::data(
                "GPU render",
                pts(&|r| Some(r.gpu_brute_ms.median()? / r.gpu_ms.median()?)),
            ),
        ],
    };
    write("speedup.svg", &plot.to_svg())?;

    // Report.
    let m = hd.machine;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# kdray benchmark report{}\n",
        if opts.quick { " (--quick)" } else { "" }
    );
    let _ = writeln!(md, "{}\n", preface(opts, &hd.date));
    let _ = writeln!(md, "- command: `{}`", hd.cmd);
    let _ = writeln!(md, "- build: {}", build_description());
    let _ = writeln!(md, "- CPU: {} ({} logical cores), {}", m.cpu_model, m.cores, m.os);
    let _ = writeln!(
        md,
        "- load average (1/5/15 min): {} at start, {} at end — other processes share these cores, so timings are noisy",
        m.loadavg, hd.end_load
    );
    if let Some((all, targets)) = hd.steal {
        let during = targets.map_or(String::new(), |t| {
            format!(", {t:.1} s of it during the GPU bunny targets")
        });
        let _ = writeln!(
            md,
            "- CPU steal (core time the hypervisor gave to other guests, all cores): {all:.1} s over the run{during}"
        );
    }
    let _ = writeln!(md, "- GPU adapter (name, backend, type, driver): {}", hd.adapter);
    let _ = writeln!(
        md,
        "- runs per figure: {} (`--runs`; see above for the sections that take more); total wall time {:.1} s",
        opts.runs, hd.total_s
    );
    for s in skipped {
        let _ = writeln!(md, "- skipped: {s}");
    }
    let _ = writeln!(md, "\n## Build (single-threaded, default SAH options)\n");
    let _ = writeln!(
        md,
        "Primitives include the 2 ground triangles of the OBJ loader's default scene.\n"
    );
    let _ = writeln!(
        md,
        "| scene | primitives | build ms | nodes | leaves | max depth | SAH cost | prims/leaf | µs/prim | binned build ms | binned SAH cost |"
    );
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {} | {:.2} |",
            r.name,
            fmt_int(r.prims),
            r.build_ms.fmt(1),
            fmt_int(r.nodes),
            fmt_int(r.leaves),
            r.depth,
            r.sah,
            r.prims_per_leaf,
            r.build_ms.median * 1e3 / r.prims as f64,
            r.binned_ms.fmt(1),
            r.binned_sah
        );
    }
    let _ = writeln!(
        md,
        "\nThe default build is the exact SAH sweep; the last two columns are `--kd-build binned` (binned SAH at every node, see `BuildMethod::Binned`)."
    );
    let big: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.prims >= 10_000)
        .map(|r| (r.prims as f64, r.build_ms.median))
        .collect();
    let exponent = fit_loglog(&big).map(|f| f.0);
    if let Some(e) = exponent {
        let _ = writeln!(
            md,
            "\nBuild time exponent (least squares, log-log, scenes with ≥ 10k primitives): **{e:.3}**"
        );
    }
    let _ = writeln!(md, "\n![build time](build_time.svg)\n");

    let _ = writeln!(md, "## Render, {W}×{H}, {} spp\n", opts.spp);
    let _ = writeln!(
        md,
        "GPU and CPU: the full renderers (default scene settings: max depth 8, 1 light sample), time of \
         `render()` only (the GPU's includes upload of the image buffers and read-back, not the scene upload).  \n\
         Brute force on the CPU is measured with a **ray kernel**, not the full renderer: one primary ray per \
         pixel centre plus one shadow ray to the light's centre per hit, on every k-th image row (column \"rows\"), \
         extrapolated to the full frame (× 240 / rows traced; parallel over the pixels). The same kernel over the \
         whole frame with the k-d tree gives the speed-up. GPU brute force is the full renderer with \
         `--accel none`. Per-ray columns: brute force in ns per pixel and primitive (the cost of one \
         ray–primitive test, shadow ray included), the k-d tree in µs per pixel.\n"
    );
    let _ = writeln!(
        md,
        "| scene | primitives | GPU ms | CPU ms | GPU brute ms | rows | CPU kernel k-d ms | CPU kernel brute ms (extrap.) | speed-up | brute ns/(pixel·prim) | k-d µs/pixel |"
    );
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for r in rows {
        let traced = (r.row_step / 2..H).step_by(r.row_step as usize).count();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {:.0}× | {:.2} | {:.2} |",
            r.name,
            fmt_int(r.prims),
            r.gpu_ms.cell(1),
            r.cpu_ms.fmt(1),
            r.gpu_brute_ms.cell(1),
            if r.row_step == 1 {
                "all".to_string()
            } else {
                format!("{traced} (every {})", r.row_step)
            },
            r.kernel_kd_ms.fmt(2),
            r.kernel_brute_ms.fmt(1),
            r.kernel_brute_ms.median / r.kernel_kd_ms.median,
            r.kernel_brute_ms.median * 1e6 / (W as f64 * H as f64 * r.prims as f64),
            r.kernel_kd_ms.median * 1e3 / (W as f64 * H as f64)
        );
    }
    let _ = writeln!(md, "\n![render time](render_time.svg)\n\n![speed-up](speedup.svg)\n");

    let _ = writeln!(md, "## Against the original report\n");
    let _ = writeln!(
        md,
        "The original report's figures (its own machine and scenes; different renderer settings) next to the closest scene here.\n"
    );
    let _ = writeln!(
        md,
        "| original scene | original figures | here | build ms | GPU ms | CPU ms |"
    );
    let _ = writeln!(md, "|---|---|---|---:|---:|---:|");
    for (orig, figs, ours) in [
        (
            "humanoid (106 objects)",
            "build 95 ms, render 37 s, unaccelerated 79 s",
            "dragknob",
        ),
        ("teddy (3,203)", "unaccelerated 2181 s", "cow"),
        ("bunny (69,676)", "build 4.6 s, render 49.9 s", "bunny00"),
        ("dragon (100k)", "build 10.9 s, render 139 s", "refined_elephant"),
    ] {
        if let Some(r) = rows.iter().find(|r| r.name == ours) {
            let _ = writeln!(
                md,
                "| {orig} | {figs} | {ours} ({}) | {:.1} | {} | {:.1} |",
                fmt_int(r.prims),
                r.build_ms.median,
                r.gpu_ms.cell(1),
                r.cpu_ms.median
            );
        }
    }

    if let Some(t) = tp {
        let _ = writeln!(
            md,
            "\n## Ray throughput ({}, {} primitives)\n",
            t.scene,
            fmt_int(t.prims)
        );
        let _ = writeln!(
            md,
            "CPU: `SceneQuery::intersect`/`occluded` over rayon on all cores, prebuilt ray sets: {} jittered \
             primary rays ({}×{}), {} shadow rays (primary hits → light centre, any-hit), {} random rays \
             (origins uniform in the model's bounds, uniform directions; closest hit).\n",
            fmt_int(t.counts.0),
            t.image.0,
            t.image.1,
            fmt_int(t.counts.1),
            fmt_int(t.counts.2)
        );
        let _ = writeln!(md, "| backend | rays | Mrays/s |");
        let _ = writeln!(md, "|---|---|---:|");
        let _ = writeln!(md, "| CPU | primary | {} |", t.cpu_primary.fmt(2));
        let _ = writeln!(md, "| CPU | shadow | {} |", t.cpu_shadow.fmt(2));
        let _ = writeln!(md, "| CPU | random | {} |", t.cpu_random.fmt(2));
        match &t.gpu {
            Ok(g) => {
                let _ = writeln!(
                    md,
                    "| GPU | primary only (render, no lights) | {} |",
                    g.render_primary.fmt(2)
                );
                let _ = writeln!(
                    md,
                    "| GPU | primary + shadow (render, 1 point light) | {} |",
                    g.render_shadow.fmt(2)
                );
                let _ = writeln!(
                    md,
                    "| GPU | shadow (estimate: Δrays / Δ median time of the two; Δt includes the point-light code) | {} |",
                    g.shadow_estimate.map_or("n/a".into(), |v| format!("{v:.2}"))
                );
                let (kp, kr) = match &g.kernel {
                    Ok((p, r)) => (p.fmt(2), r.fmt(2)),
                    Err(e) => (e.clone(), e.clone()),
                };
                let _ = writeln!(md, "| GPU | primary (ray kernel) | {kp} |");
                let _ = writeln!(md, "| GPU | random (ray kernel) | {kr} |");
                let _ = writeln!(
                    md,
                    "\nGPU renders: 320×240, {} spp, max depth 1 (rays counted by the renderer / `render()` time, \
                     including dispatch and read-back overhead). GPU ray kernel: `GpuRenderer::trace_rays` on the \
                     CPU's primary and random ray sets, closest hit, traversal alone (no camera, no shading), \
                     including the hits' read-back but not the rays' upload.",
                    t.gpu_spp
                );
            }
            Err(e) => {
                let _ = writeln!(md, "| GPU | all | {e} |");
            }
        }
    }

    write_peers(&mut md, tp.map(|t| &t.peers));
    let _ = writeln!(md, "\n## Targets\n");
    let _ = writeln!(md, "| target | measured | met? |");
    let _ = writeln!(md, "|---|---|---|");
    match rows.iter().find(|r| r.name == "bunny00") {
        Some(r) => {
            let _ = writeln!(
                md,
                "| bunny00 build ≤ 50 ms single-threaded | {} ms (binned: {} ms) | {} |",
                r.build_ms.fmt(1),
                r.binned_ms.fmt(1),
                verdict(r.build_ms.order_to(50.0), Order::Below)
            );
        }
        None => {
            let _ = writeln!(
                md,
                "| bunny00 build ≤ 50 ms single-threaded | not measured in this run | — |"
            );
        }
    }
    write_peer_target(&mut md, tp.map(|t| &t.peers));
    match exponent {
        Some(e) if rows.iter().any(|r| r.prims >= 1_000_000) => {
            let _ = writeln!(
                md,
                "| build time exponent ≤ 1.15 over 10k–1.2M | {e:.3} | {} |",
                yes_no(e <= 1.15)
            );
        }
        Some(e) => {
            let _ = writeln!(
                md,
                "| build time exponent ≤ 1.15 over 10k–1.2M | {e:.3} (no 1.2M scene in this run) | — |"
            );
        }
        None => {
            let _ = writeln!(
                md,
                "| build time exponent ≤ 1.15 over 10k–1.2M | not measured in this run | — |"
            );
        }
    }
    let target = "GPU bunny 320×240 16 spp, one area light, direct lighting ≤ 0.12 s (`scenes/bunny_direct.toml`)";
    match bunny {
        Some(Ok((_, s))) => {
            let _ = writeln!(
                md,
                "| {target} | {} ms | {} |",
                s.fmt(1),
                verdict(s.order_to(120.0), Order::Below)
            );
        }
        Some(Err(e)) => {
            let _ = writeln!(md, "| {target} | {e} | — |");
        }
        None => {
            let _ = writeln!(md, "| {target} | not measured in this run | — |");
        }
    }
    if let Some(Ok((_, s))) = bunny_full {
        let _ = writeln!(
            md,
            "| (for comparison, not a target) `scenes/bunny.toml`: five spheres of every material, max depth 8, 3×3 light samples | {} ms | — |",
            s.fmt(1)
        );
    }
    write_specialization(&mut md, special);
    let _ = writeln!(
        md,
        "\nFiles: build.csv, render.csv, throughput.csv, build_time.svg, render_time.svg, speedup.svg."
    );
    if let Some(r) = rows.first() {
        let _ = writeln!(md, "\nMesh sources: {} …", r.source);
    }
    write("report.md", &md)?;
    Ok(out.join("report.md"))
}

/// The "met?" cell of a target whose figure must lie `want` (above or
/// below) a limit or a peer's figure, from how their min–max ranges lie
/// ([`Summary::order`]): "yes", "**no**", or, where the ranges overlap,
/// that the comparison is within the noise of these runs.
pub fn verdict(order: Order, want: Order) -> &'static str {
    match order {
        Order::Overlap => "within noise (the min–max ranges overlap)",
        o if o == want => "yes",
        _ => "**no**",
    }
}

/// The report's opening paragraph: how it was made and what its figures
/// are. Every word of `report.md` comes from this module; nothing in it is
/// edited by hand (issue 17: a hand-written preface had picked one of
/// several runs).
pub fn preface(opts: &BenchOptions, date: &str) -> String {
    let runs = opts.runs;
    format!(
        "Written by `kdray bench` on {date} (UTC), entirely: no line of this file is edited by hand. It is \
         regenerated with `cargo run --release --features peers -- bench --peers --out docs/bench` (this run's own \
         command, machine and load are listed below). Each timing is the median (min–max) of runs timed one by one, \
         every run kept, none picked: {runs} (`--runs`) for the build and render tables and the build target; {} for \
         the ray throughput, the peers and the GPU scene targets. The shader specialization section is the \
         exception: it times each pipeline build once (from an empty shader cache) and gives the fastest of {} \
         renders. A cell with one figure gives the median (or the only run). A target's verdict compares the whole \
         min–max range with the target: where the range includes the limit, or overlaps the peer's range, the \
         verdict says the comparison is within the noise of these runs. Other processes share the machine, so \
         figures differ between reports by more than one report's ranges show.",
        runs.max(3),
        runs.max(2)
    )
}

/// The binary's build: profile, cargo features and version.
fn build_description() -> String {
    format!(
        "kdray {}, {}, features: {}",
        env!("CARGO_PKG_VERSION"),
        if cfg!(debug_assertions) {
            "debug assertions on (not a `--release` build: timings are not representative)"
        } else {
            "release build"
        },
        if cfg!(feature = "peers") { "peers" } else { "none" }
    )
}

/// The peer comparison's line in the targets table.
fn write_peer_target(md: &mut String, peers: Option<&Result<PeerTable, String>>) {
    let what = "CPU primary-ray throughput ≥ obvhs BVH on the same rays";
    match peers {
        None => {
            let _ = writeln!(md, "| {what} | not measured in this run | — |");
        }
        Some(Err(e)) => {
            let _ = writeln!(md, "| {what} | {e} | — |");
        }
        #[allow(unreachable_patterns)]
        Some(Ok(f)) => {
            #[cfg(feature = "peers")]
            {
                let (kd, bvh) = (&f.rows[0].primary_mrays, &f.rows[1].primary_mrays);
                let ratio = kd.median / bvh.median.max(1e-12);
                // ≥: a tie within the ranges is not a loss, but it is no
                // win either; say so rather than let noise decide.
                let _ = writeln!(
                    md,
                    "| {what} | {} vs {} Mrays/s (medians: {ratio:.2}×) | {} |",
                    kd.fmt(2),
                    bvh.fmt(2),
                    verdict(kd.order(bvh), Order::Above)
                );
            }
            #[cfg(not(feature = "peers"))]
            match *f {}
        }
    }
}

/// The "Peers" section of the report (only with `--peers`).
#[cfg(feature = "peers")]
fn write_peers(md: &mut String, peers: Option<&Result<PeerTable, String>>) {
    let Some(Ok(f)) = peers else {
        return;
    };
    let runs = f.rows[0].build_ms.n;
    let _ = writeln!(
        md,
        "\n## Peers ({} triangles, single-threaded)\n\nThe model's triangles only; the primary rays above at every other \
         pixel in x and y (the whole view at half resolution) and as many of the random rays, closest hit, one thread on \
         each side; median (min–max) of {runs} runs, each timed on its own. Agreement (hit/miss and distance within 1e-4 \
         relative): {} of {} rays ({:.3} %); the triangle tests differ on exact edge hits.\n",
        f.triangles,
        f.agree,
        f.total,
        100.0 * f.agree as f64 / f.total.max(1) as f64
    );
    let _ = writeln!(md, "| structure | build ms | primary Mrays/s | random Mrays/s |");
    let _ = writeln!(md, "|---|---:|---:|---:|");
    for r in &f.rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} |",
            r.name,
            r.build_ms.fmt(1),
            r.primary_mrays.fmt(2),
            r.random_mrays.fmt(2)
        );
    }
    let (kd, bvh) = (&f.rows[0], &f.rows[1]);
    let overlap = |a: &Summary, b: &Summary| match a.order(b) {
        Order::Overlap => " (ranges overlap)",
        _ => "",
    };
    let _ = writeln!(
        md,
        "\nRatios of the medians, k-d tree / obvhs: build time {:.2}{}, primary throughput {:.2}{}, random throughput {:.2}{}.",
        kd.build_ms.median / bvh.build_ms.median.max(1e-9),
        overlap(&kd.build_ms, &bvh.build_ms),
        kd.primary_mrays.median / bvh.primary_mrays.median.max(1e-12),
        overlap(&kd.primary_mrays, &bvh.primary_mrays),
        kd.random_mrays.median / bvh.random_mrays.median.max(1e-12),
        overlap(&kd.random_mrays, &bvh.random_mrays)
    );
}

#[cfg(not(feature = "peers"))]
fn write_peers(_: &mut String, _: Option<&Result<PeerTable, String>>) {}

/// The "Shader specialization" section of the report.
fn write_specialization(md: &mut String, special: &Result<Vec<SpecializationFigures>, String>) {
    let _ = writeln!(md, "\n## Shader specialization\n");
    let figs = match special {
        Ok(f) => f,
        Err(e) => {
            let _ = writeln!(md, "Not measured: {e}");
            return;
        }
    };
    let _ = writeln!(
        md,
        "Each scene's own kernel (only the features it uses, `FeatureSet`) against the all-features kernel, \
         same scene, same settings. Build times are from scratch: compose + naga validation, \
         `create_shader_module`, `create_compute_pipeline` and one empty dispatch (the driver's compile: \
         llvmpipe compiles at the first dispatch; `kdray bench` starts Mesa's shader cache empty unless \
         `MESA_SHADER_CACHE_DIR` is set). Render: best of the runs, \
         the two kernels interleaved. *max |Δ|*: largest per-channel difference between the two images.\n"
    );
    let _ = writeln!(
        md,
        "| scene | features | compose ms (spec / all) | module ms | pipeline ms | pipeline ratio | render ms (spec / all) | render ratio | max abs diff |"
    );
    let _ = writeln!(md, "|---|---|---:|---:|---:|---:|---:|---:|---:|");
    for f in figs {
        let (s, a) = (&f.specialized_build, &f.all_build);
        let _ = writeln!(
            md,
            "| {} | {} | {:.1} / {:.1} | {:.1} / {:.1} | {:.0} / {:.0} | {:.2}× | {:.1} / {:.1} | {:.2}× | {:.1e} |",
            f.scene,
            f.features.names().join(", "),
            s.compose_ms,
            a.compose_ms,
            s.module_ms,
            a.module_ms,
            s.pipeline_ms,
            a.pipeline_ms,
            f.pipeline_ratio(),
            f.specialized_render_ms,
            f.all_render_ms,
            f.render_ratio(),
            f.max_abs_diff
        );
    }
}

fn yes_no(b: bool) -> &'static str {
    if b { "yes" } else { "**no**" }
}
