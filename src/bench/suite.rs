//! `kdray bench`: measuring the size series (build and render tables,
//! brute-force comparison), ray throughput, GPU specialization and the
//! peers; [`super::report`] writes them as `report.md`, CSV files and SVG
//! plots.

use super::machine::{Machine, command_line, cpu_steal_s, loadavg, utc_date};
use super::rays::{ray_sets, row_kernel, time_intersect, time_occluded};
use super::report::*;
pub use super::report::{preface, verdict};
use super::scenes::{BenchScene, grid_scene, mesh_scene};
use super::stats::Summary;
use crate::cpu::SceneQuery;
use crate::gpu::{GpuContext, GpuRenderer, SpecializationFigures};
use crate::kdtree::bench::{time_build, time_build_all_cores};
use crate::kdtree::{BuildMethod, BuildOptions};
use crate::math::{Aabb, Ray, Vec3};
use crate::render::{AccelKind, Backend, PreparedScene};
use crate::scene::{Light, RenderSettings};
use anyhow::{Context, Result};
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

pub(super) const W: u32 = 320;
pub(super) const H: u32 = 240;

/// Brute force's outcome for one backend.
#[derive(Clone, Debug)]
pub(super) enum Outcome {
    Ms(Summary),
    NotRun(String),
}

impl Outcome {
    pub(super) fn cell(&self, digits: usize) -> String {
        match self {
            Outcome::Ms(s) => s.fmt(digits),
            Outcome::NotRun(why) => why.clone(),
        }
    }
    pub(super) fn median(&self) -> Option<f64> {
        match self {
            Outcome::Ms(s) => Some(s.median),
            Outcome::NotRun(_) => None,
        }
    }
}

/// One scene of the size series.
pub(super) struct Row {
    pub(super) name: String,
    pub(super) source: String,
    pub(super) prims: usize,
    pub(super) build_ms: Summary,
    /// The same build on every core (subtrees in parallel; the same tree).
    pub(super) build_all_cores_ms: Summary,
    /// The same build with [`BuildMethod::Binned`], and its SAH cost.
    pub(super) binned_ms: Summary,
    pub(super) binned_sah: f64,
    pub(super) nodes: usize,
    pub(super) leaves: usize,
    pub(super) depth: u32,
    pub(super) sah: f64,
    pub(super) prims_per_leaf: f64,
    pub(super) gpu_ms: Outcome,
    pub(super) cpu_ms: Summary,
    pub(super) gpu_brute_ms: Outcome,
    /// Kernel (primary + 1 shadow ray per pixel): brute force on every
    /// `row_step`-th row, extrapolated to the full frame; the k-d tree on
    /// the whole frame.
    pub(super) row_step: u32,
    pub(super) kernel_kd_ms: Summary,
    pub(super) kernel_brute_ms: Summary,
}

pub(super) fn ms_summary(xs: &[f64]) -> Summary {
    super::stats::summary_or_nan(xs.iter().copied())
}

pub(super) fn gpu_error_cell(e: &anyhow::Error) -> String {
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
        let all_cores: Vec<f64> = (0..opts.runs)
            .map(|_| {
                time_build_all_cores(&prims, &BuildOptions::default(), 1)
                    .1
                    .as_secs_f64()
                    * 1e3
            })
            .collect();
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
            build_all_cores_ms: ms_summary(&all_cores),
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

    // --- path-traced scenes on both backends ---
    let path = super::path::path_figures(ctx.as_ref(), opts, &say);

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

    // --- speed targets (issue 21): the Mitsuba scene, the peers' ratios ---
    let direct = super::targets::direct_figures(ctx.as_ref(), opts, opts.peers, &say);
    let peer_ratios = throughput.as_ref().map(|t| peer_ratios(&t.peers));
    let exponent = super::report::build_exponent(&rows).map(|e| (e, rows.iter().any(|r| r.prims >= 1_000_000)));
    // Issue 29's scale scene (minutes: `--peers` full runs only).
    let scale = if opts.peers && !opts.quick {
        let script = super::targets::script_path("mitsuba_bench.py")
            .ok_or_else(|| "scripts/mitsuba_bench.py not found".to_string());
        let script = script.and_then(|s| super::targets::mitsuba_importable().map(|()| s));
        Some(super::scale::scale_figures(opts, script, &say))
    } else {
        None
    };
    let mut targets = super::targets::targets(Some(&direct), peer_ratios.as_ref(), exponent);
    targets.extend(super::targets::scale_targets(scale.as_ref(), opts));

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
        &path,
        [bunny_target.as_ref(), bunny_full.as_ref()],
        &targets,
        &skipped,
    )
}

/// The ratios the targets need from the peer comparison.
#[cfg(feature = "peers")]
fn peer_ratios(p: &Result<PeerTable, String>) -> Result<super::targets::PeerRatios, String> {
    let f = p.as_ref().map_err(Clone::clone)?;
    let (kd, bvh) = (&f.rows[0], &f.rows[1]);
    Ok(super::targets::PeerRatios {
        triangles: f.triangles,
        primary: (kd.primary_mrays, bvh.primary_mrays),
        random: (kd.random_mrays, bvh.random_mrays),
        build_one: (kd.build_ms, bvh.build_ms),
        build_all: (kd.build_all_cores_ms, bvh.build_all_cores_ms),
    })
}

#[cfg(not(feature = "peers"))]
fn peer_ratios(p: &Result<PeerTable, String>) -> Result<super::targets::PeerRatios, String> {
    match p {
        Err(e) => Err(e.clone()),
        Ok(never) => match *never {},
    }
}

pub(super) struct Header<'a> {
    /// The run's start, `YYYY-MM-DD` (UTC).
    pub(super) date: String,
    pub(super) machine: &'a Machine,
    pub(super) cmd: &'a str,
    pub(super) adapter: &'a str,
    pub(super) end_load: &'a str,
    /// CPU steal in seconds over the whole run and over the GPU bunny
    /// targets at its end (when they ran: not with `--quick` or without an
    /// adapter); `None` where
    /// `/proc/stat` has no steal column.
    pub(super) steal: Option<(f64, Option<f64>)>,
    pub(super) total_s: f64,
}

/// Rays per second of each kind, per backend.
pub(super) struct Throughput {
    pub(super) scene: String,
    pub(super) prims: usize,
    pub(super) image: (u32, u32),
    pub(super) cpu_primary: Summary,
    pub(super) cpu_shadow: Summary,
    pub(super) cpu_random: Summary,
    pub(super) counts: (usize, usize, usize),
    pub(super) gpu: Result<GpuThroughput, String>,
    pub(super) gpu_spp: u32,
    /// `--peers`: our k-d tree against obvhs on the same rays.
    pub(super) peers: Result<PeerTable, String>,
}

/// GPU rays per second (Mrays/s).
pub(super) struct GpuThroughput {
    /// Full renders without lights (primary rays only).
    pub(super) render_primary: Summary,
    /// Full renders with one point light (primary + shadow rays).
    pub(super) render_shadow: Summary,
    /// Shadow rays alone, estimated from the two renders' times.
    pub(super) shadow_estimate: Option<f64>,
    /// The ray kernel (`GpuRenderer::trace_rays`) on the CPU's primary and
    /// random ray sets: traversal alone, closest hit (its own result: a
    /// failure here leaves the render figures standing).
    pub(super) kernel: Result<(Summary, Summary), String>,
}

#[cfg(feature = "peers")]
pub(super) type PeerTable = super::peers::PeerFigures;
#[cfg(not(feature = "peers"))]
pub(super) type PeerTable = std::convert::Infallible;

/// The peer comparison on `bs`'s model; without the `peers` feature, an
/// error saying how to build with it.
pub(super) fn peer_figures(
    bs: &BenchScene,
    sets: &super::rays::RaySets,
    runs: usize,
    say: &dyn Fn(&str),
) -> Result<PeerTable, String> {
    #[cfg(not(feature = "peers"))]
    {
        let _ = (bs, sets, runs, say);
        Err("not built: `cargo build --release --features peers`".into())
    }
    #[cfg(feature = "peers")]
    {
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
    use std::fmt::Write;
    let mut md = String::new();
    write_peers(&mut md, Some(&peers));
    let _ = writeln!(md, "\n| target | measured | met? |\n|---|---|---|");
    write_peer_target(&mut md, Some(&peers));
    Ok((peers.map_err(anyhow::Error::msg)?, md))
}

/// The bounds of `bs`'s model (its ground left out): where random rays start.
pub(super) fn model_bounds(bs: &BenchScene) -> Aabb {
    bs.scene.triangles[..bs.model_triangles]
        .iter()
        .fold(Aabb::EMPTY, |b, t| b.union(&t.bounds()))
}

pub(super) fn throughput(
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
pub(super) fn scene_path(name: &str) -> Option<PathBuf> {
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
pub(super) const SPECIALIZATION_SCENES: [&str; 4] =
    ["bunny_direct.toml", "glass.toml", "cornell.toml", "cornell_path.toml"];

/// Specialized vs all-features kernels on [`SPECIALIZATION_SCENES`]: build
/// (compose, module, pipeline) and render times, see
/// [`crate::gpu::bench_specialization`].
pub(super) fn specialization(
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
pub(super) fn gpu_scene_target(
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
pub(super) fn time_renders(
    backend: Backend,
    ctx: Option<&crate::gpu::GpuContext>,
    prepared: &PreparedScene,
    settings: &crate::scene::RenderSettings,
    runs: usize,
) -> Result<Vec<f64>> {
    let mut r = crate::backend::open(backend, prepared, ctx)?.renderer;
    let mut once = || r.render(prepared, settings, &|_, _| {}, None).map(|o| o.render_ms);
    if backend == Backend::Gpu {
        once()?;
    }
    (0..runs).map(|_| once()).collect()
}
