//! The speed targets of `kdray bench` (issue 21), each a ratio measured in
//! one run: kdray's CPU backend against Mitsuba 3's `llvm_ad_rgb` on
//! `scenes/bench_direct.toml` (render time, error, time to first image),
//! our k-d tree against obvhs on the same rays and triangles (`--peers`),
//! the build-time exponent, and the GPU backend's time as a ratio to the
//! CPU's. Written to the report and to `targets.json`.
//!
//! Decisions:
//! - A ratio's spread is the conservative one: ours' minimum over theirs'
//!   maximum to ours' maximum over theirs' minimum. `met` compares the
//!   ratio of the medians with the target; `decisive` says whether the
//!   whole spread lies on that side (otherwise the verdict is within the
//!   noise of these runs).
//! - Mitsuba runs through `scripts/mitsuba_bench.py` (the same scene
//!   translated to a Mitsuba dict) when `python3` can import `mitsuba` and
//!   set its `llvm_ad_rgb` variant; otherwise its targets say why they were
//!   not measured. Both renderers use every core.
//! - Render time is the render alone (kdray: `render_ms`; Mitsuba: render
//!   and readback after a warm-up render that compiles its kernels). Time
//!   to first image is a whole process (`kdray render … -o x.png` against
//!   the script's `--process`: import, load, render, write a PNG), after one
//!   untimed run of each (file and kernel caches warm for both).

use super::stats::Summary;
use super::suite::{BenchOptions, scene_path, time_renders};
use crate::gpu::GpuContext;
use crate::render::{AccelKind, Backend, PreparedScene};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// The scene of the Mitsuba comparison.
pub const DIRECT_SCENE: &str = "bench_direct.toml";

/// The path-traced scene of the Mitsuba comparison (render time and error
/// only).
pub const PATH_SCENE: &str = "cornell_path.toml";

/// Which side of the target a figure must lie on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Want {
    AtMost,
    AtLeast,
    /// Reported, no target.
    Report,
}

/// One line of `targets.json`.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Target {
    pub name: &'static str,
    pub description: String,
    /// The ratio of the medians (or the figure itself); `None` when not
    /// measured in this run.
    pub measured: Option<f64>,
    /// Its conservative spread over the runs, `[min, max]`.
    pub spread: Option<[f64; 2]>,
    pub target: Option<f64>,
    pub want: Want,
    /// The median against the target; `None` when not measured or only
    /// reported.
    pub met: Option<bool>,
    /// The whole spread is on the side of the verdict.
    pub decisive: bool,
    /// What was measured on what, or why it was not.
    pub note: String,
}

impl Target {
    fn new(name: &'static str, description: &str, target: Option<f64>, want: Want) -> Self {
        Target {
            name,
            description: description.into(),
            measured: None,
            spread: None,
            target,
            want,
            met: None,
            decisive: false,
            note: String::new(),
        }
    }

    /// Not measured in this run, and why.
    fn missing(mut self, why: impl Into<String>) -> Self {
        self.note = why.into();
        self
    }

    /// The figure `value` with spread `[lo, hi]`, judged against the target.
    fn measured(mut self, value: f64, [lo, hi]: [f64; 2], note: impl Into<String>) -> Self {
        self.measured = Some(value);
        self.spread = Some([lo, hi]);
        self.note = note.into();
        if let Some(t) = self.target {
            let (met, all) = match self.want {
                Want::AtMost => (value <= t, if value <= t { hi <= t } else { lo > t }),
                Want::AtLeast => (value >= t, if value >= t { lo >= t } else { hi < t }),
                Want::Report => return self,
            };
            self.met = Some(met);
            self.decisive = all;
        }
        self
    }

    /// `ours / theirs` of two summaries, with the conservative spread;
    /// never decisive from a single run on either side (one run has no
    /// spread to judge by).
    fn ratio(self, ours: &Summary, theirs: &Summary, note: impl Into<String>) -> Self {
        let r = |a: f64, b: f64| a / b.max(1e-12);
        let mut t = self.measured(
            r(ours.median, theirs.median),
            [r(ours.min, theirs.max), r(ours.max, theirs.min)],
            note,
        );
        t.decisive &= ours.n >= 2 && theirs.n >= 2;
        t
    }

    /// The report's cell for the verdict.
    pub fn verdict(&self) -> &'static str {
        match (self.met, self.decisive) {
            (None, _) if self.want == Want::Report && self.measured.is_some() => "reported (no target)",
            (None, _) => "—",
            (Some(true), true) => "yes",
            (Some(false), true) => "**no**",
            (Some(true), false) => "yes, not decisive (one run, or the spread includes the target)",
            (Some(false), false) => "no, not decisive (one run, or the spread includes the target)",
        }
    }
}

/// What the Mitsuba script reported (`scripts/mitsuba_bench.py`).
#[derive(Clone, Debug, serde::Deserialize)]
struct MitsubaJson {
    version: String,
    variant: String,
    spp: u32,
    ref_spp: u32,
    render_s: Vec<f64>,
    spp_exrs: Vec<PathBuf>,
    ref_exr: PathBuf,
}

/// The figures of the direct-lighting scene on both renderers.
pub struct DirectFigures {
    pub kdray_render_ms: Summary,
    pub gpu_render_ms: Result<Summary, String>,
    pub kdray_process_s: Result<Summary, String>,
    pub mitsuba: Result<MitsubaFigures, String>,
    /// [`PATH_SCENE`]: kdray's CPU render time and Mitsuba's figures.
    pub path: Result<(Summary, MitsubaFigures), String>,
}

pub struct MitsubaFigures {
    pub version: String,
    pub variant: String,
    pub spp: u32,
    pub ref_spp: u32,
    pub render_ms: Summary,
    pub process_s: Result<Summary, String>,
    /// RMSE against Mitsuba's `ref_spp` reference of kdray's and Mitsuba's
    /// renders at `spp`, one per run (seeds 1, 2, …).
    pub kdray_rmse: Summary,
    pub mitsuba_rmse: Summary,
}

fn summary(xs: &[f64]) -> Summary {
    super::suite::ms_summary(xs)
}

/// `scripts/NAME` from the working directory or the source tree.
pub(super) fn script_path(name: &str) -> Option<PathBuf> {
    [
        PathBuf::from("scripts").join(name),
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts").join(name),
    ]
    .into_iter()
    .find(|p| p.is_file())
}

/// The wall time of `runs` runs of a process (after one untimed run that
/// warms the caches): [`run_processes`] keeping only the times.
fn time_process(cmd: impl FnMut() -> Command, runs: usize) -> Result<Summary, String> {
    let runs = run_processes(cmd, runs, |_| Ok(()))?;
    Ok(summary(&runs.iter().map(|(s, ())| *s).collect::<Vec<_>>()))
}

/// Runs `cmd` `runs + 1` times (the first, untimed, warms the file cache
/// and Dr.Jit's kernel cache), reading each timed run's figures with
/// `read(stdout)` right after it; returns (wall seconds, figures) per run.
/// A run that fails is an error naming its exit status and last line.
pub(super) fn run_processes<T>(
    mut cmd: impl FnMut() -> Command,
    runs: usize,
    mut read: impl FnMut(&[u8]) -> Result<T, String>,
) -> Result<Vec<(f64, T)>, String> {
    let mut out = Vec::new();
    for k in 0..=runs {
        let t0 = Instant::now();
        let o = cmd().output().map_err(|e| format!("cannot run: {e}"))?;
        let wall = t0.elapsed().as_secs_f64();
        if !o.status.success() {
            return Err(format!(
                "failed ({}): {}",
                o.status,
                String::from_utf8_lossy(&o.stderr).lines().last().unwrap_or("")
            ));
        }
        if k > 0 {
            out.push((wall, read(&o.stdout)?));
        }
    }
    Ok(out)
}

/// Measures [`DIRECT_SCENE`] on kdray's backends and, when Mitsuba is
/// importable, on Mitsuba; `mitsuba` false skips Mitsuba (no `--peers`).
pub fn direct_figures(
    ctx: Option<&GpuContext>,
    opts: &BenchOptions,
    mitsuba: bool,
    say: &dyn Fn(&str),
) -> anyhow::Result<DirectFigures> {
    let path = scene_path(DIRECT_SCENE).ok_or_else(|| anyhow::anyhow!("scenes/{DIRECT_SCENE} not found"))?;
    let loaded = crate::scene::load_scene_or_model(&path)?;
    let prepared = PreparedScene::new(loaded.scene, AccelKind::Kd);
    let settings = prepared.scene.settings.clone();
    let runs = if opts.quick { 1 } else { opts.runs.max(3) };
    let cpu = time_renders(Backend::Cpu, None, &prepared, &settings, runs)?;
    let kdray_render_ms = summary(&cpu);
    say(&format!("{DIRECT_SCENE}: cpu {} ms", kdray_render_ms.fmt(1)));
    let gpu_render_ms = match ctx {
        None => Err("n/a (no adapter)".to_string()),
        Some(ctx) => time_renders(Backend::Gpu, Some(ctx), &prepared, &settings, runs)
            .map(|v| summary(&v))
            .map_err(|e| super::suite::gpu_error_cell(&e)),
    };
    let out_png = opts.out.join("first_image.png");
    let kdray_process_s = std::env::current_exe().map_err(|e| e.to_string()).and_then(|exe| {
        time_process(
            || {
                let _ = std::fs::remove_file(&out_png);
                let mut c = Command::new(&exe);
                c.arg("render")
                    .arg(&path)
                    .args(["--backend", "cpu", "-q", "-o"])
                    .arg(&out_png);
                c
            },
            runs,
        )
    });
    let _ = std::fs::remove_file(&out_png);
    if let Ok(s) = &kdray_process_s {
        say(&format!("{DIRECT_SCENE}: kdray process {} s", s.fmt(2)));
    }
    let (mitsuba, path_figures) = if mitsuba {
        let direct = mitsuba_figures(&path, &prepared, opts, runs, say, true);
        let path_scene = || -> Result<(Summary, MitsubaFigures), String> {
            let file = scene_path(PATH_SCENE).ok_or_else(|| format!("scenes/{PATH_SCENE} not found"))?;
            let loaded = crate::scene::load_scene_or_model(&file).map_err(|e| e.to_string())?;
            let prepared = PreparedScene::new(loaded.scene, AccelKind::Kd);
            let settings = prepared.scene.settings.clone();
            let ms = time_renders(Backend::Cpu, None, &prepared, &settings, runs).map_err(|e| format!("{e:#}"))?;
            let ms = summary(&ms);
            say(&format!("{PATH_SCENE}: cpu {} ms", ms.fmt(1)));
            Ok((ms, mitsuba_figures(&file, &prepared, opts, runs, say, false)?))
        };
        (direct, path_scene())
    } else {
        let no = "not measured (no `--peers`)".to_string();
        (Err(no.clone()), Err(no))
    };
    Ok(DirectFigures {
        kdray_render_ms,
        gpu_render_ms,
        kdray_process_s,
        mitsuba,
        path: path_figures,
    })
}

/// `Ok` when `python3` imports Mitsuba with its `llvm_ad_rgb` variant (and
/// numpy, which the script reads images with), else why not.
pub(super) fn mitsuba_importable() -> Result<(), String> {
    let probe = Command::new("python3")
        .args(["-c", "import numpy, mitsuba; mitsuba.set_variant('llvm_ad_rgb')"])
        .output()
        .map_err(|e| format!("not measured (no python3: {e})"))?;
    if !probe.status.success() {
        return Err(format!(
            "not measured (Mitsuba's llvm_ad_rgb or numpy is not importable: {}; `pip install mitsuba numpy`, \
             `apt-get install libllvm19`)",
            String::from_utf8_lossy(&probe.stderr).lines().last().unwrap_or("")
        ));
    }
    Ok(())
}

/// Issue 29's scale targets (`super::scale`): render time, peak memory and
/// time to first image against Mitsuba's, and load + build reported.
pub fn scale_targets(figures: Option<&Result<super::scale::ScaleFigures, String>>, opts: &BenchOptions) -> Vec<Target> {
    let scene = "64 × bunny00 (4.83 M triangles, generated by `src/bench/scale.rs`)";
    let rows = [
        (
            "scale_render_vs_mitsuba_llvm",
            "CPU render time / Mitsuba llvm_ad_rgb render time (warm)",
            Some(1.0),
            Want::AtMost,
        ),
        (
            "scale_peak_memory_vs_mitsuba",
            "kdray process's peak memory / Mitsuba's",
            Some(1.5),
            Want::AtMost,
        ),
        (
            "scale_time_to_first_image_vs_mitsuba",
            "time to first image, kdray / Mitsuba: kdray's whole process as its parent times it (exit and freeing \
             included), Mitsuba's from process start to PNG written (`/proc` start time; python3, import, load, \
             render with Dr.Jit's kernel cache warm from an untimed first run)",
            Some(1.0),
            Want::AtMost,
        ),
        (
            "scale_load_build_vs_mitsuba",
            "kdray load + k-d build / Mitsuba's scene load (Embree build included)",
            None,
            Want::Report,
        ),
    ];
    let targets = rows.map(|(name, what, target, want)| Target::new(name, &format!("{what}, {scene}"), target, want));
    let why = match figures {
        None if opts.quick => "not measured (`--quick`)".to_string(),
        None => "not measured (no `--peers`)".to_string(),
        Some(Err(e)) => format!("not measured ({e})"),
        Some(Ok(f)) => match &f.mitsuba {
            Err(e) => format!("kdray measured, Mitsuba {e}"),
            Ok(m) => {
                let mb = |s: &Summary| Summary {
                    median: s.median / 1e6,
                    min: s.min / 1e6,
                    max: s.max / 1e6,
                    n: s.n,
                };
                let [render, memory, first, load] = targets;
                return vec![
                    render.ratio(
                        &f.kdray_render_ms,
                        &m.render_ms,
                        format!(
                            "kdray {} ms, Mitsuba {} {} ms",
                            f.kdray_render_ms.fmt(1),
                            m.version,
                            m.render_ms.fmt(1)
                        ),
                    ),
                    memory.ratio(
                        &f.kdray_peak_bytes,
                        &m.peak_bytes,
                        format!(
                            "kdray {} MB ({:.0} bytes a triangle), Mitsuba {} MB",
                            mb(&f.kdray_peak_bytes).fmt(0),
                            f.kdray_peak_bytes.median / f.triangles as f64,
                            mb(&m.peak_bytes).fmt(0)
                        ),
                    ),
                    first.ratio(
                        &f.kdray_process_s,
                        &m.first_image_s,
                        format!(
                            "kdray {} s, Mitsuba {} s",
                            f.kdray_process_s.fmt(2),
                            m.first_image_s.fmt(2)
                        ),
                    ),
                    load.ratio(
                        &f.kdray_load_build_ms,
                        &m.load_ms,
                        format!(
                            "kdray {} ms, Mitsuba {} ms",
                            f.kdray_load_build_ms.fmt(0),
                            m.load_ms.fmt(0)
                        ),
                    ),
                ];
            }
        },
    };
    targets.into_iter().map(|t| t.missing(why.clone())).collect()
}

/// Mitsuba on `scene` (render time, error against its reference, and with
/// `process` its whole process), and kdray's error on the same reference.
fn mitsuba_figures(
    scene: &Path,
    prepared: &PreparedScene,
    opts: &BenchOptions,
    runs: usize,
    say: &dyn Fn(&str),
    process: bool,
) -> Result<MitsubaFigures, String> {
    let script = script_path("mitsuba_bench.py").ok_or("scripts/mitsuba_bench.py not found")?;
    mitsuba_importable()?;
    // Mitsuba's images are inputs of the error figures, not results:
    // a scratch folder, removed afterwards.
    let dir = std::env::temp_dir().join(format!("kdray-bench-mitsuba-{}", std::process::id()));
    let result = mitsuba_in(scene, prepared, opts, runs, say, &script, &dir, process);
    let _ = std::fs::remove_dir_all(&dir);
    result
}

#[allow(clippy::too_many_arguments)]
fn mitsuba_in(
    scene: &Path,
    prepared: &PreparedScene,
    opts: &BenchOptions,
    runs: usize,
    say: &dyn Fn(&str),
    script: &Path,
    dir: &Path,
    process: bool,
) -> Result<MitsubaFigures, String> {
    let name = scene
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let spp = prepared.scene.settings.spp;
    let ref_spp = if opts.quick { 64 } else { 1024 };
    let out = Command::new("python3")
        .arg(script)
        .arg(scene)
        .args(["--spp", &spp.to_string(), "--runs", &runs.to_string()])
        .args(["--ref-spp", &ref_spp.to_string(), "--variant", "llvm_ad_rgb", "--out"])
        .arg(dir)
        .output()
        .map_err(|e| format!("cannot run {}: {e}", script.display()))?;
    if !out.status.success() {
        // The line that says what failed (an LLVM error comes with a
        // page of its selection DAG), else the last one.
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        let line = err
            .lines()
            .find(|l| l.contains("ERROR") || l.contains("Error"))
            .or_else(|| err.lines().rfind(|l| !l.trim().is_empty()))
            .unwrap_or("")
            .trim()
            .to_owned();
        return Err(format!("{} failed: {line}", script.display()));
    }
    let j: MitsubaJson = serde_json::from_slice(&out.stdout).map_err(|e| format!("unreadable script output: {e}"))?;
    let render_ms = summary(&j.render_s.iter().map(|s| s * 1e3).collect::<Vec<_>>());
    say(&format!("{name}: mitsuba {} render {} ms", j.variant, render_ms.fmt(1)));
    let load = |p: &Path| crate::image::Image::load(p).map_err(|e| format!("{e:#}"));
    let reference = load(&j.ref_exr)?;
    let rmse = |img: &crate::image::Image| {
        crate::metrics::compare(img, &reference)
            .map(|(m, _)| m.rmse)
            .map_err(|e| format!("{e:#}"))
    };
    let mut theirs = Vec::new();
    for p in &j.spp_exrs {
        theirs.push(rmse(&load(p)?)?);
    }
    let mut ours = Vec::new();
    for seed in 1..=j.spp_exrs.len() as u32 {
        let settings = crate::scene::RenderSettings {
            seed,
            ..prepared.scene.settings.clone()
        };
        let img = crate::cpu::render(prepared, &settings, None)
            .map_err(|e| format!("{e:#}"))?
            .image;
        ours.push(rmse(&img)?);
    }
    let (kdray_rmse, mitsuba_rmse) = (summary(&ours), summary(&theirs));
    let png = dir.join("first_image.png");
    let process_s = if !process {
        Err("not measured for this scene".to_string())
    } else {
        time_process(
            || {
                let _ = std::fs::remove_file(&png);
                let mut c = Command::new("python3");
                c.arg(script)
                    .arg(scene)
                    .args(["--spp", &spp.to_string(), "--process"])
                    .arg(&png);
                c
            },
            runs,
        )
    };
    if let Ok(s) = &process_s {
        say(&format!("{name}: mitsuba process {} s", s.fmt(2)));
    }
    Ok(MitsubaFigures {
        version: j.version,
        variant: j.variant,
        spp: j.spp,
        ref_spp: j.ref_spp,
        render_ms,
        process_s,
        kdray_rmse,
        mitsuba_rmse,
    })
}

/// The peers' figures kdray's targets need, from obvhs's comparison:
/// (ours, theirs) for primary and random rays (Mrays/s), single-threaded
/// and all-cores builds (ms), and the triangle count.
pub struct PeerRatios {
    pub triangles: usize,
    pub primary: (Summary, Summary),
    pub random: (Summary, Summary),
    pub build_one: (Summary, Summary),
    pub build_all: (Summary, Summary),
}

/// A peer target: name, description, target, side, the figures it
/// compares, their unit.
type PeerLine = (
    &'static str,
    &'static str,
    f64,
    Want,
    fn(&PeerRatios) -> &(Summary, Summary),
    &'static str,
);

/// Every target of issues 21 and 29 (issue 29's limits where they
/// differ), from what this run measured.
pub fn targets(
    direct: Option<&anyhow::Result<DirectFigures>>,
    peers: Option<&Result<PeerRatios, String>>,
    exponent: Option<(f64, bool)>,
) -> Vec<Target> {
    let mut v = Vec::new();
    let scene = format!("`scenes/{DIRECT_SCENE}`");
    let direct = match direct {
        None => Err("not measured in this run".to_string()),
        Some(Err(e)) => Err(format!("not measured ({e:#})")),
        Some(Ok(d)) => Ok(d),
    };
    let mitsuba = direct
        .as_ref()
        .map_err(Clone::clone)
        .and_then(|d| d.mitsuba.as_ref().map_err(Clone::clone));
    let direct_pair = match (&direct, &mitsuba) {
        (Ok(d), Ok(m)) => Ok((d.kdray_render_ms, *m)),
        (Err(e), _) | (_, Err(e)) => Err(e.clone()),
    };
    v.extend(render_and_error(
        ["cpu_render_vs_mitsuba_llvm", "cpu_error_vs_mitsuba_llvm"],
        &scene,
        direct_pair,
    ));
    let path_pair = match &direct {
        Ok(d) => d.path.as_ref().map(|(k, m)| (*k, m)).map_err(Clone::clone),
        Err(e) => Err(e.clone()),
    };
    v.push(path_efficiency(path_pair.clone()));
    v.extend(render_and_error(
        ["cpu_path_render_vs_mitsuba_llvm", "cpu_path_error_vs_mitsuba_llvm"],
        &format!("`scenes/{PATH_SCENE}` (path integrator)"),
        path_pair,
    ));
    let t = Target::new(
        "time_to_first_image_vs_mitsuba",
        &format!("whole process (load, build, render, write PNG) / Mitsuba's whole process, {scene}"),
        Some(0.8),
        Want::AtMost,
    );
    v.push(match (&direct, &mitsuba) {
        (Ok(d), Ok(m)) => match (&d.kdray_process_s, &m.process_s) {
            (Ok(k), Ok(ms)) => t.ratio(
                k,
                ms,
                format!(
                    "kdray {} s, Mitsuba {} s (python3, import, load, render, PNG)",
                    k.fmt(2),
                    ms.fmt(2)
                ),
            ),
            (Err(e), _) | (_, Err(e)) => t.missing(e.clone()),
        },
        (_, Err(e)) => t.missing(e.clone()),
        (Err(e), _) => t.missing(e.clone()),
    });
    let peer_err = |p: Option<&Result<PeerRatios, String>>| match p {
        None => "not measured in this run".to_string(),
        Some(Err(e)) => e.clone(),
        Some(Ok(_)) => unreachable!(),
    };
    let lines: [PeerLine; 4] = [
        (
            "random_rays_vs_obvhs",
            "random (incoherent) rays, closest hit, single-threaded: k-d tree Mrays/s / obvhs CWBVH",
            1.0,
            Want::AtLeast,
            |p| &p.random,
            "Mrays/s",
        ),
        (
            "primary_rays_vs_obvhs",
            "primary rays, closest hit, single-threaded: k-d tree Mrays/s / obvhs CWBVH",
            1.5,
            Want::AtLeast,
            |p| &p.primary,
            "Mrays/s",
        ),
        (
            "build_all_cores_vs_obvhs",
            "build of the throughput scene's model (bunny00 in a full run) on every core: k-d tree ms / obvhs \
             (its parallel feature)",
            1.5,
            Want::AtMost,
            |p| &p.build_all,
            "ms",
        ),
        (
            "build_single_thread_vs_obvhs",
            "build of the throughput scene's model (bunny00 in a full run) on one thread: k-d tree ms / obvhs",
            3.0,
            Want::AtMost,
            |p| &p.build_one,
            "ms",
        ),
    ];
    for (name, what, target, want, pick, unit) in lines {
        let t = Target::new(name, what, Some(target), want);
        v.push(match peers {
            Some(Ok(p)) => {
                let (a, b) = pick(p);
                t.ratio(
                    a,
                    b,
                    format!("{} vs {} {unit} ({} triangles)", a.fmt(2), b.fmt(2), p.triangles),
                )
            }
            other => t.missing(peer_err(other)),
        });
    }
    let t = Target::new(
        "build_time_exponent",
        "exponent of build time against primitives, least squares over the scenes with ≥ 10k (to 1.2 M)",
        Some(1.15),
        Want::AtMost,
    );
    v.push(match exponent {
        // One least-squares fit of the medians: no spread of its own, never
        // decisive.
        Some((e, full)) => {
            let mut t = t.measured(
                e,
                [e, e],
                if full {
                    "a fit to the size series' medians, up to the 1.2 M-triangle grid".to_string()
                } else {
                    "no 1.2 M scene in this run (`--quick`)".to_string()
                },
            );
            t.decisive = false;
            t
        }
        None => t.missing("not measured in this run"),
    });
    let t = Target::new(
        "gpu_vs_cpu_render",
        &format!("GPU render time / CPU render time, {scene}, this machine's adapter"),
        None,
        Want::Report,
    );
    v.push(match &direct {
        Ok(d) => match &d.gpu_render_ms {
            Ok(g) => t.ratio(
                g,
                &d.kdray_render_ms,
                format!("GPU {} ms, CPU {} ms", g.fmt(1), d.kdray_render_ms.fmt(1)),
            ),
            Err(e) => t.missing(e.clone()),
        },
        Err(e) => t.missing(e.clone()),
    });
    v
}

/// The two Mitsuba targets of one scene: render time and RMSE ratios, from
/// kdray's CPU render times and Mitsuba's figures.
fn render_and_error(
    names: [&'static str; 2],
    scene: &str,
    figures: Result<(Summary, &MitsubaFigures), String>,
) -> [Target; 2] {
    let time = Target::new(
        names[0],
        &format!("CPU render time / Mitsuba llvm_ad_rgb render time, {scene}, same spp"),
        Some(1.0),
        Want::AtMost,
    );
    let error = Target::new(
        names[1],
        &format!("CPU RMSE / Mitsuba RMSE against a Mitsuba reference, {scene}, same spp"),
        Some(1.0),
        Want::AtMost,
    );
    match figures {
        Ok((kdray_ms, m)) => [
            time.ratio(
                &kdray_ms,
                &m.render_ms,
                format!(
                    "kdray {} ms, Mitsuba {} {} {} ms at {} spp",
                    kdray_ms.fmt(1),
                    m.version,
                    m.variant,
                    m.render_ms.fmt(1),
                    m.spp
                ),
            ),
            error.ratio(
                &m.kdray_rmse,
                &m.mitsuba_rmse,
                format!(
                    "RMSE kdray {}, Mitsuba {} against Mitsuba at {} spp ({} render(s) each, seeds 1, 2, …)",
                    m.kdray_rmse.fmt(5),
                    m.mitsuba_rmse.fmt(5),
                    m.ref_spp,
                    m.kdray_rmse.n
                ),
            ),
        ],
        Err(e) => [time.missing(e.clone()), error.missing(e)],
    }
}

/// Issue 29's path-tracing efficiency: (MSE × render time) of kdray over
/// Mitsuba's, same spp, both against the same Mitsuba reference. Equal
/// efficiency means equal error at equal time (MSE falls as 1/time), so
/// this is the ratio of times to reach the same error — up to the 1024-spp
/// reference's own noise, which adds the same small constant to both
/// MSEs (at 64 spp, about 1/16 of them) and so pulls the ratio towards 1
/// by a few percent. The spread pairs
/// each side's extremes (best kdray run against worst Mitsuba run and the
/// reverse), as [`Target::ratio`] does.
fn path_efficiency(figures: Result<(Summary, &MitsubaFigures), String>) -> Target {
    let t = Target::new(
        "cpu_path_efficiency_vs_mitsuba_llvm",
        &format!(
            "path-tracing efficiency: (MSE × render time) of the CPU / of Mitsuba llvm_ad_rgb, `scenes/{PATH_SCENE}`, \
             same spp, same Mitsuba reference"
        ),
        Some(1.0),
        Want::AtMost,
    );
    match figures {
        Ok((ms, m)) => {
            let product = |rmse: &Summary, time: &Summary| Summary {
                median: rmse.median * rmse.median * time.median,
                min: rmse.min * rmse.min * time.min,
                max: rmse.max * rmse.max * time.max,
                n: rmse.n.min(time.n),
            };
            let (ours, theirs) = (product(&m.kdray_rmse, &ms), product(&m.mitsuba_rmse, &m.render_ms));
            t.ratio(
                &ours,
                &theirs,
                format!(
                    "MSE × ms: kdray {:.4} ({:.4}–{:.4}), Mitsuba {:.4} ({:.4}–{:.4}) at {} spp",
                    ours.median, ours.min, ours.max, theirs.median, theirs.min, theirs.max, m.spp
                ),
            )
        }
        Err(e) => t.missing(e),
    }
}

/// The report's section of [`targets`].
pub fn write_section(md: &mut String, targets: &[Target]) {
    use std::fmt::Write;
    let _ = writeln!(
        md,
        "\n## Speed targets (ratios in this run; also `targets.json`)\n\n| target | measured (spread) | target | met? | \
         what |\n|---|---|---|---|---|"
    );
    for t in targets {
        let measured = match (t.measured, t.spread) {
            (Some(m), Some([lo, hi])) if lo != hi => format!("{m:.3} ({lo:.3}–{hi:.3})"),
            (Some(m), _) => format!("{m:.3}"),
            _ => "not measured".into(),
        };
        let target = match (t.target, t.want) {
            (Some(x), Want::AtMost) => format!("≤ {x}"),
            (Some(x), Want::AtLeast) => format!("≥ {x}"),
            _ => "—".into(),
        };
        let _ = writeln!(
            md,
            "| {} | {measured} | {target} | {} | {}: {} |",
            t.name,
            t.verdict(),
            t.description,
            t.note
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(min: f64, median: f64, max: f64) -> Summary {
        Summary { median, min, max, n: 3 }
    }

    #[test]
    fn path_efficiency_is_mse_times_time() {
        let sum = |median: f64, min: f64, max: f64| Summary { median, min, max, n: 3 };
        let m = MitsubaFigures {
            version: "3".into(),
            variant: "llvm_ad_rgb".into(),
            spp: 64,
            ref_spp: 1024,
            render_ms: sum(100.0, 90.0, 110.0),
            process_s: Err("n/a".into()),
            kdray_rmse: sum(0.02, 0.02, 0.02),
            mitsuba_rmse: sum(0.01, 0.01, 0.01),
        };
        // Twice the RMSE (4× the MSE) in 1.5× the time: 6×, not met.
        let t = path_efficiency(Ok((sum(150.0, 150.0, 150.0), &m)));
        assert!((t.measured.unwrap() - 6.0).abs() < 1e-12, "{:?}", t.measured);
        let [lo, hi] = t.spread.unwrap();
        assert!((lo - 4.0 * 150.0 / 110.0).abs() < 1e-9 && (hi - 4.0 * 150.0 / 90.0).abs() < 1e-9);
        assert_eq!((t.met, t.decisive), (Some(false), true));
    }

    #[test]
    fn verdicts_follow_the_median_and_the_spread() {
        let t = || Target::new("t", "t", Some(1.0), Want::AtMost);
        let clear = t().ratio(&s(8.0, 9.0, 10.0), &s(10.0, 11.0, 12.0), "");
        assert_eq!((clear.met, clear.decisive), (Some(true), true));
        let noisy = t().ratio(&s(8.0, 9.0, 13.0), &s(10.0, 11.0, 12.0), "");
        assert_eq!((noisy.met, noisy.decisive), (Some(true), false));
        let lost = t().ratio(&s(20.0, 21.0, 22.0), &s(10.0, 11.0, 12.0), "");
        assert_eq!((lost.met, lost.decisive), (Some(false), true));
        let at_least = Target::new("t", "t", Some(1.0), Want::AtLeast).ratio(&s(5.0, 6.0, 7.0), &s(1.0, 2.0, 3.0), "");
        assert_eq!((at_least.met, at_least.decisive), (Some(true), true));
        assert_eq!(at_least.spread, Some([5.0 / 3.0, 7.0]));
        let missing = t().missing("why");
        assert_eq!((missing.met, missing.verdict()), (None, "—"));
        let json = serde_json::to_string(&clear).unwrap();
        assert!(
            json.contains("\"want\":\"at_most\"") && json.contains("\"met\":true"),
            "{json}"
        );
    }
}
