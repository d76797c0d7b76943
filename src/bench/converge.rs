//! `kdray converge`: progressive rendering with error-versus-time
//! checkpoints at 1, 2, 4, … samples per pixel, and with `--adaptive` the
//! same for adaptive sampling ([`crate::progressive`]), so that the two
//! can be compared at equal time.
//!
//! Progress continues one sample sequence: batch `i` renders samples
//! `[spp, spp + n)` of every pixel ([`Region::samples`]) and its exact sums
//! are added to the ones before ([`crate::accum`]), so the image at a
//! checkpoint of `N` spp is the `--spp N` render, bit for bit.
//!
//! The adaptive curve runs one [`progressive::State`] with a threshold
//! that starts at [`ADAPTIVE_START`] and falls by √2 (the error of twice
//! the samples) each time every tile has reached it (tiles go on from where they stopped); a checkpoint is taken
//! at each threshold. Its time is the driver's wall time: the renders and
//! adaptive sampling's own work (sums, error estimates), which is its cost.
//!
//! A self-rendered reference `R` has noise of its own, which puts a floor
//! under the measured error: for a render `X` independent of it,
//! `E‖X − R‖² = MSE(X) + Var(R)`. The reference is therefore rendered as
//! two independent halves `R₁`, `R₂` (`R = (R₁ + R₂)/2`, other seeds than
//! the curves'), and `(R₁ − R₂)²/4` is an unbiased per-pixel estimate of
//! `Var(R)`, which is subtracted: the reported RMSE and relative MSE
//! estimate the error against the converged image, not against the
//! reference's noise. FLIP is a perceptual, non-additive metric and is
//! reported uncorrected. The reference's cost is estimated and said before
//! it is rendered, and it is kept in the output folder (`reference.exr`,
//! `reference.json`: the render's identity, samples and noise estimate), to
//! be reused by a later run of the same scene and settings.

use super::stats::fit_loglog;
use super::svg::{LogLogPlot, Series, guide_through};
use crate::image::Image;
use crate::metrics;
use crate::progressive::{self, Adaptive, State, Stop};
use crate::render::{AccelKind, Backend, PreparedScene, Region, RenderJob};
use crate::scene::RenderSettings;
use anyhow::{Context, Result, bail};
use std::fmt::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// What `kdray converge` runs.
#[derive(Clone, Debug)]
pub struct ConvergeOptions {
    /// Scene file (.toml) or model (.obj).
    pub scene: PathBuf,
    /// Reference image; `None` renders one on the CPU at `reference_spp`.
    pub reference: Option<PathBuf>,
    /// Backends to measure, each a curve.
    pub backends: Vec<Backend>,
    /// Render time per backend, in seconds: each backend's checkpoints
    /// stop before their summed render time would pass it (the last batch
    /// is shrunk to fit, from the previous batch's time per sample, and a
    /// batch that still ends past it is discarded). The reference render,
    /// GPU setup and the error computation are not counted; [`run`] returns
    /// them and the whole run's time.
    pub time_budget_s: f64,
    /// Stop a backend at this many samples per pixel even within budget.
    pub max_spp: u32,
    /// Samples per pixel of a self-rendered reference (two halves, see the
    /// module notes); checkpoints then stop at a quarter of it.
    pub reference_spp: u32,
    /// Image size overrides.
    pub width: Option<u32>,
    pub height: Option<u32>,
    /// Output folder (created).
    pub out: PathBuf,
    /// Also denoise every checkpoint (Open Image Denoise, feature
    /// `denoise`): a second curve per backend, its time the checkpoint's
    /// plus the AOV pass and the denoising ([`Denoised`]).
    pub denoise: bool,
    /// Also measure adaptive sampling (a second curve per backend, within
    /// the same budget of its own).
    pub adaptive: bool,
    /// Adaptive sampling's `min_spp`.
    pub min_spp: u32,
}

/// The adaptive curve's first threshold (divided by √2 at each checkpoint).
pub const ADAPTIVE_START: f32 = 0.5;

/// One checkpoint of a curve.
#[derive(Clone, Copy, Debug)]
pub struct Checkpoint {
    /// Accumulated samples per pixel.
    pub spp: u32,
    /// Accumulated render time (seconds), error computation excluded.
    pub elapsed_s: f64,
    /// Error against the converged image: the reference's own variance is
    /// subtracted when it was self-rendered (module notes).
    pub rmse: f64,
    pub rel_mse: f64,
    /// Uncorrected RMSE against the reference.
    pub rmse_raw: f64,
    pub flip_mean: f64,
    /// Rays traced so far: a cost that, unlike time, does not depend on the
    /// machine's load (adaptive sampling's own work is not in it).
    pub rays: u64,
    /// With `--denoise`: the checkpoint denoised.
    pub denoised: Option<Denoised>,
}

/// A checkpoint's image denoised (`converge --denoise`).
#[derive(Clone, Copy, Debug)]
pub struct Denoised {
    /// The checkpoint's render time plus the AOV pass (once per backend)
    /// and this denoising: what the denoised image cost.
    pub elapsed_s: f64,
    /// As [`Checkpoint::rmse`] (the reference's variance subtracted).
    pub rmse: f64,
    pub flip_mean: f64,
}

/// The denoised counterpart of a checkpoint: `image` denoised with `aovs`
/// (made in `aov_s`), its error against `reference` (`ref_var` as for the
/// noisy curve) and its time.
fn denoise_checkpoint(
    denoiser: &crate::denoise::Denoiser,
    image: &Image,
    aovs: &crate::aov::Aovs,
    reference: &Image,
    ref_var: (f64, f64),
    elapsed: f64,
    aov_s: f64,
) -> Result<Denoised> {
    let t = Instant::now();
    let d = denoiser.denoise(image, &aovs.albedo, &aovs.normal)?;
    let denoise_s = t.elapsed().as_secs_f64();
    let (m, _) = metrics::compare(&d, reference)?;
    Ok(Denoised {
        elapsed_s: elapsed + aov_s + denoise_s,
        rmse: (m.rmse * m.rmse - ref_var.0).max(0.0).sqrt(),
        flip_mean: m.flip_mean,
    })
}

/// Per-pixel estimate of a self-rendered reference's variance, averaged as
/// `metrics::compare` averages squared errors: `(mse, rel_mse)` terms.
fn reference_variance_terms(r1: &Image, r2: &Image) -> (f64, f64) {
    let n = (r1.pixels.len() * 3).max(1) as f64;
    let (mut v, mut rel) = (0.0f64, 0.0f64);
    for (a, b) in r1.pixels.iter().zip(&r2.pixels) {
        for c in 0..3 {
            let (x, y) = (a[c] as f64, b[c] as f64);
            let var = (x - y) * (x - y) / 4.0;
            let m = 0.5 * (x + y);
            v += var;
            rel += var / (m * m + 0.01);
        }
    }
    (v / n, rel / n)
}

/// The checkpoints of one backend and the fitted log-log slopes against time.
#[derive(Clone, Debug)]
pub struct Curve {
    pub backend: Backend,
    /// Adaptive sampling's curve (`spp` is then the mean over the pixels,
    /// rounded, `thresholds` the threshold of each checkpoint and
    /// `spp_max` the most samples a tile had).
    pub adaptive: bool,
    pub thresholds: Vec<f32>,
    pub spp_max: Vec<u32>,
    pub points: Vec<Checkpoint>,
    /// Slope of log RMSE vs log time (−0.5 expected).
    pub rmse_slope: Option<f64>,
    /// Slope of log relMSE vs log time (−1 expected).
    pub rel_mse_slope: Option<f64>,
    /// Where this backend's time went (seconds).
    pub times: BackendTimes,
}

/// One backend's time in seconds: what the budget counts and what it does
/// not.
#[derive(Clone, Copy, Debug, Default)]
pub struct BackendTimes {
    /// The checkpoints' render time: what `--time-budget` bounds (the last
    /// checkpoint's `elapsed_s`).
    pub render_s: f64,
    /// Renders of a batch that ended past the budget, discarded (the
    /// prediction from the previous batch was short), and how many.
    pub discarded_s: f64,
    pub discarded_batches: u32,
    /// GPU device setup and pipeline build (0 on the CPU).
    pub setup_s: f64,
    /// Error computation against the reference at each checkpoint.
    pub metrics_s: f64,
}

/// What [`run`] measured.
#[derive(Clone, Debug)]
pub struct ConvergeRun {
    pub curves: Vec<Curve>,
    /// Where the reference came from.
    pub note: String,
    /// Reading, reusing or rendering the reference (seconds).
    pub reference_s: f64,
    /// Loading the scene and building its tree (seconds).
    pub load_s: f64,
    /// The whole run, from loading the scene to writing the plot (seconds).
    pub total_s: f64,
    /// Adaptive against uniform sampling at equal time, per backend.
    pub equal_time: Vec<EqualTime>,
}

/// Adaptive against uniform sampling at the adaptive curve's last
/// checkpoint that lies within the uniform curve's time range and has no
/// tile at the sample cap yet (where every tile is at it, adaptive
/// sampling has taken the uniform render's samples); the uniform error is
/// interpolated there, log-log.
#[derive(Clone, Copy, Debug)]
pub struct EqualTime {
    pub backend: Backend,
    pub time_s: f64,
    pub uniform_rmse: f64,
    pub adaptive_rmse: f64,
    pub uniform_rel_mse: f64,
    pub adaptive_rel_mse: f64,
    /// Mean samples per pixel of each at that time.
    pub uniform_spp: f64,
    pub adaptive_spp: f64,
    /// The uniform RMSE at the adaptive checkpoint's ray count: the same
    /// comparison at equal rays, which the machine's load does not move.
    pub uniform_rmse_equal_rays: Option<f64>,
}

/// The value of the curve `points` (`(time, y)`, times rising) at `t` by
/// log-log interpolation; `None` outside its time range.
fn interpolate(points: &[(f64, f64)], t: f64) -> Option<f64> {
    let w = points.windows(2).find(|w| w[0].0 <= t && t <= w[1].0)?;
    let ((t0, y0), (t1, y1)) = (w[0], w[1]);
    if t1 <= t0 || y0 <= 0.0 || y1 <= 0.0 {
        return Some(y0);
    }
    let f = (t.ln() - t0.ln()) / (t1.ln() - t0.ln());
    Some((y0.ln() + f * (y1.ln() - y0.ln())).exp())
}

/// Adaptive against uniform at equal time ([`EqualTime`]).
fn equal_time(uniform: &Curve, adaptive: &Curve, cap: u32) -> Option<EqualTime> {
    let u = |f: fn(&Checkpoint) -> f64| uniform.points.iter().map(|p| (p.elapsed_s, f(p))).collect::<Vec<_>>();
    let (rmse, rel, spp) = (u(|p| p.rmse), u(|p| p.rel_mse), u(|p| p.spp as f64));
    let by_rays: Vec<(f64, f64)> = uniform.points.iter().map(|p| (p.rays as f64, p.rmse)).collect();
    let uncapped = adaptive.points.iter().zip(&adaptive.spp_max).filter(|(_, m)| **m < cap);
    uncapped.map(|(a, _)| a).rev().find_map(|a| {
        Some(EqualTime {
            backend: adaptive.backend,
            time_s: a.elapsed_s,
            uniform_rmse: interpolate(&rmse, a.elapsed_s)?,
            adaptive_rmse: a.rmse,
            uniform_rel_mse: interpolate(&rel, a.elapsed_s)?,
            adaptive_rel_mse: a.rel_mse,
            uniform_spp: interpolate(&spp, a.elapsed_s)?,
            adaptive_spp: a.spp as f64,
            uniform_rmse_equal_rays: interpolate(&by_rays, a.rays as f64),
        })
    })
}

/// The cached reference's description (`reference.json`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
struct CachedReference {
    /// [`crate::shard::identity`] of the scene on the CPU.
    identity: String,
    spp: u32,
    width: u32,
    height: u32,
    /// The reference's own noise ([`reference_variance_terms`]).
    var_mse: f64,
    var_rel_mse: f64,
    render_s: f64,
}

/// Seed of the self-rendered reference.
fn reference_seed(base: u32) -> u32 {
    base ^ 0x5A5A_C3C3
}

fn backend_name(b: Backend) -> &'static str {
    b.name()
}

/// Runs the measurement, writes `converge.csv` (and `adaptive.csv`,
/// `summary.md` with `adaptive`) and `converge.svg` into `opts.out`, and
/// returns the curves, a note on the reference and the times the budget
/// does not count.
pub fn run(opts: &ConvergeOptions) -> Result<ConvergeRun> {
    let started = Instant::now();
    if opts.out.exists() && !opts.out.is_dir() {
        bail!("{}: --out names a folder, and this is a file", opts.out.display());
    }
    std::fs::create_dir_all(&opts.out).with_context(|| format!("creating {}", opts.out.display()))?;
    let loaded = crate::scene::load_scene_or_model(&opts.scene)?;
    let mut scene = loaded.scene;
    scene.settings.width = opts.width.unwrap_or(scene.settings.width);
    scene.settings.height = opts.height.unwrap_or(scene.settings.height);
    let prepared = PreparedScene::new(scene, AccelKind::Kd);
    let base = prepared.scene.settings.clone();
    let load_s = started.elapsed().as_secs_f64();
    let curves_per_backend = if opts.adaptive { 2 } else { 1 };
    eprintln!(
        "converge  {} at {}×{}: {} curve(s) of at most {} s of render time each{}; writing to {}",
        opts.scene.display(),
        base.width,
        base.height,
        opts.backends.len() * curves_per_backend,
        opts.time_budget_s,
        if opts.adaptive {
            " (uniform and adaptive per backend)"
        } else {
            ""
        },
        opts.out.display()
    );

    let reference_start = Instant::now();
    let (reference, ref_var, note) = match &opts.reference {
        Some(p) => (
            Image::load(p)?,
            (0.0, 0.0),
            format!("reference: {} (taken as converged)", p.display()),
        ),
        None => own_reference(opts, &prepared)?,
    };
    let reference_s = reference_start.elapsed().as_secs_f64();
    // Against a self-rendered reference, checkpoints stop at a quarter of
    // its sample count: beyond that its variance is most of the measured
    // MSE, and the subtracted estimate (noisy itself, heavy-tailed at edges
    // and highlights) would dominate the result.
    let max_spp = if opts.reference.is_none() {
        opts.max_spp.min((opts.reference_spp / 4).max(1))
    } else {
        opts.max_spp
    };
    if (reference.width, reference.height) != (base.width, base.height) {
        bail!(
            "{}: the reference is {}×{}, the render {}×{} (set --width/--height to match)",
            opts.reference
                .as_deref()
                .unwrap_or(std::path::Path::new("reference"))
                .display(),
            reference.width,
            reference.height,
            base.width,
            base.height
        );
    }

    let mut curves = Vec::new();
    let mut equal_times = Vec::new();
    let budget = opts.time_budget_s;
    let max_spp = max_spp.max(1);
    for &requested in &opts.backends {
        let mut times = BackendTimes::default();
        let opened = crate::backend::open(requested, &prepared, None)?;
        if let Some(note) = &opened.note {
            eprintln!("{note}");
        }
        let mut renderer = opened.renderer;
        let backend = renderer.backend();
        times.setup_s = opened.setup_ms / 1e3;
        // `--denoise`: the denoiser and the AOVs (16 spp, on this backend),
        // made once per backend.
        let denoising = if opts.denoise {
            let denoiser = crate::denoise::Denoiser::new()?;
            let t = Instant::now();
            let s = RenderSettings {
                spp: 16,
                ..base.clone()
            };
            let aovs = renderer
                .render_aovs(&prepared, &s)?
                .ok_or_else(|| anyhow::anyhow!("the {} renderer has no AOV pass", renderer.backend().name()))?;
            Some((denoiser, aovs, t.elapsed().as_secs_f64()))
        } else {
            None
        };
        // One sample sequence of `max_spp` samples, rendered in batches.
        let seq = RenderSettings {
            spp: max_spp,
            ..base.clone()
        };
        let mut acc = vec![crate::accum::PixelSum::default(); reference.pixels.len()];
        let (mut spp, mut elapsed, mut rays) = (0u32, 0.0f64, 0u64);
        // Seconds per sample per pixel of the latest batch: predicts the next.
        let mut per_spp: Option<f64> = None;
        let mut points = Vec::new();
        while spp < max_spp {
            // Doubling, but never past the cap, and (after the first
            // checkpoint, which is always taken) shrunk to what the budget
            // has left at the latest batch's pace.
            let mut n = spp.max(1).min(max_spp - spp);
            if let Some(per) = per_spp {
                let fits = ((budget - elapsed) / per).floor();
                if fits < 1.0 {
                    break;
                }
                if (n as f64) > fits {
                    n = fits as u32;
                }
            }
            let region = Region {
                samples: spp..spp + n,
                keep_sums: true,
                ..Region::full(&seq)
            };
            let out = renderer.render_region(RenderJob {
                prepared: &prepared,
                settings: &seq,
                region: &region,
                progress: &|_, _| {},
                cancel: None,
            })?;
            let t = out.render_ms / 1e3;
            if spp > 0 && elapsed + t > budget {
                // Slower than predicted: the checkpoint would pass the
                // budget, so it is not taken.
                times.discarded_s += t;
                times.discarded_batches += 1;
                eprintln!(
                    "{} batch of {n} spp took {t:.3} s, past the {budget} s budget: discarded",
                    backend_name(backend)
                );
                break;
            }
            elapsed += t;
            per_spp = Some(t / n as f64);
            for (a, s) in acc.iter_mut().zip(&out.sums) {
                if !a.merge(s) {
                    bail!("{}", crate::accum::OVERFLOW_MESSAGE);
                }
            }
            spp += n;
            let metrics_start = Instant::now();
            let img = Image {
                width: base.width,
                height: base.height,
                pixels: acc.iter().map(|s| s.mean(spp)).collect(),
            };
            rays += out.rays;
            let mut point = checkpoint(&img, &reference, ref_var, (spp, elapsed, rays))?;
            times.metrics_s += metrics_start.elapsed().as_secs_f64();
            if let Some((d, aovs, aov_s)) = &denoising {
                let dn = denoise_checkpoint(d, &img, aovs, &reference, ref_var, elapsed, *aov_s)?;
                eprintln!(
                    "{} {spp:5} spp denoised {:8.3} s  RMSE {:.5}  FLIP {:.4}",
                    backend_name(backend),
                    dn.elapsed_s,
                    dn.rmse,
                    dn.flip_mean
                );
                point.denoised = Some(dn);
            }
            eprintln!("{} {}", backend_name(backend), point.line());
            points.push(point);
        }
        times.render_s = elapsed;
        let uniform = curve(backend, (Vec::new(), Vec::new()), points, times);
        if opts.adaptive {
            let a = adaptive_curve(opts, &prepared, &seq, renderer.as_mut(), (&reference, ref_var))?;
            if let Some(e) = equal_time(&uniform, &a, max_spp) {
                equal_times.push(e);
            }
            curves.push(uniform);
            curves.push(a);
        } else {
            curves.push(uniform);
        }
    }

    let row = |c: &Curve, p: &Checkpoint| {
        let mut r = format!(
            "{},{},{:.6},{:.6e},{:.6e},{:.6e},{:.6},{}",
            backend_name(c.backend),
            p.spp,
            p.elapsed_s,
            p.rmse,
            p.rel_mse,
            p.rmse_raw,
            p.flip_mean,
            p.rays
        );
        if let Some(d) = &p.denoised {
            let _ = write!(r, ",{:.6},{:.6e},{:.6}", d.elapsed_s, d.rmse, d.flip_mean);
        }
        r
    };
    let mut csv = String::from("backend,spp,elapsed_s,rmse,rel_mse,rmse_raw,flip_mean,rays");
    if opts.denoise {
        csv += ",denoised_elapsed_s,denoised_rmse,denoised_flip_mean";
    }
    csv += "\n";
    for c in curves.iter().filter(|c| !c.adaptive) {
        for p in &c.points {
            let _ = writeln!(csv, "{}", row(c, p));
        }
    }
    std::fs::write(opts.out.join("converge.csv"), csv)?;
    if opts.adaptive {
        // The same columns (spp: the mean over the pixels), and the
        // threshold each checkpoint reached.
        let mut csv = String::from("backend,spp,elapsed_s,rmse,rel_mse,rmse_raw,flip_mean,rays,threshold\n");
        for c in curves.iter().filter(|c| c.adaptive) {
            for (p, t) in c.points.iter().zip(&c.thresholds) {
                let _ = writeln!(csv, "{},{t}", row(c, p));
            }
        }
        std::fs::write(opts.out.join("adaptive.csv"), csv)?;
        std::fs::write(opts.out.join("summary.md"), summary_markdown(opts, &equal_times))?;
    }
    let mut series: Vec<Series> = curves
        .iter()
        .map(|c| {
            Series::data(
                format!(
                    "{}{} RMSE (slope {})",
                    backend_name(c.backend),
                    if c.adaptive { " adaptive" } else { "" },
                    c.rmse_slope.map_or("n/a".into(), |s| format!("{s:.2}"))
                ),
                c.points.iter().map(|p| (p.elapsed_s, p.rmse)).collect(),
            )
        })
        .collect();
    series.extend(denoised_series(&curves));
    let all: Vec<&Checkpoint> = curves.iter().flat_map(|c| &c.points).collect();
    if let Some(first) = curves.first().and_then(|c| c.points.first()) {
        let tmin = all.iter().map(|p| p.elapsed_s).fold(f64::MAX, f64::min);
        let tmax = all.iter().map(|p| p.elapsed_s).fold(0.0, f64::max);
        series.push(Series::guide(
            "slope −1/2",
            guide_through(|t| t.powf(-0.5), tmin, tmax, first.elapsed_s, first.rmse),
        ));
    }
    let plot = LogLogPlot {
        title: format!("Convergence: {}", opts.scene.display()),
        x_label: "render time (s)".into(),
        y_label: if opts.reference.is_some() {
            "RMSE vs reference".into()
        } else {
            "RMSE (reference noise subtracted)".into()
        },
        series,
    };
    std::fs::write(opts.out.join("converge.svg"), plot.to_svg())?;
    Ok(ConvergeRun {
        curves,
        note,
        reference_s,
        load_s,
        total_s: started.elapsed().as_secs_f64(),
        equal_time: equal_times,
    })
}

/// `--denoise`: each backend's denoised RMSE against its time (a series
/// beside the noisy one; none without denoising).
fn denoised_series(curves: &[Curve]) -> Vec<Series> {
    curves
        .iter()
        .filter(|c| c.points.iter().any(|p| p.denoised.is_some()))
        .map(|c| {
            Series::data(
                format!("{} denoised RMSE", backend_name(c.backend)),
                c.points
                    .iter()
                    .filter_map(|p| p.denoised.map(|d| (d.elapsed_s, d.rmse)))
                    .collect(),
            )
        })
        .collect()
}

impl Checkpoint {
    /// The progress line of a checkpoint (after the backend's name).
    fn line(&self) -> String {
        format!(
            "{:5} spp {:8.3} s  RMSE {:.5} (raw {:.5})  relMSE {:.5}  FLIP {:.4}",
            self.spp, self.elapsed_s, self.rmse, self.rmse_raw, self.rel_mse, self.flip_mean
        )
    }
}

/// The checkpoint of `img` at `spp` and `elapsed` seconds against
/// `reference`, its own noise `ref_var` subtracted.
fn checkpoint(
    img: &Image,
    reference: &Image,
    ref_var: (f64, f64),
    (spp, elapsed, rays): (u32, f64, u64),
) -> Result<Checkpoint> {
    let (m, _) = metrics::compare(img, reference)?;
    Ok(Checkpoint {
        spp,
        elapsed_s: elapsed,
        rmse: (m.rmse * m.rmse - ref_var.0).max(0.0).sqrt(),
        rel_mse: (m.rel_mse - ref_var.1).max(0.0),
        rmse_raw: m.rmse,
        flip_mean: m.flip_mean,
        rays,
        denoised: None,
    })
}

/// A curve with its fitted slopes.
fn curve(
    backend: Backend,
    (thresholds, spp_max): (Vec<f32>, Vec<u32>),
    points: Vec<Checkpoint>,
    times: BackendTimes,
) -> Curve {
    let fit = |f: &dyn Fn(&Checkpoint) -> f64| {
        fit_loglog(&points.iter().map(|p| (p.elapsed_s, f(p))).collect::<Vec<_>>()).map(|x| x.0)
    };
    Curve {
        backend,
        adaptive: !thresholds.is_empty(),
        thresholds,
        spp_max,
        rmse_slope: fit(&|p| p.rmse),
        rel_mse_slope: fit(&|p| p.rel_mse),
        points,
        times,
    }
}

/// Adaptive sampling's curve on `renderer` (module notes): one state, the
/// threshold divided by √2 at each checkpoint, until the budget or every tile at
/// the sample cap (`seq.spp`).
fn adaptive_curve(
    opts: &ConvergeOptions,
    prepared: &PreparedScene,
    seq: &RenderSettings,
    renderer: &mut dyn crate::render::Renderer,
    (reference, ref_var): (&Image, (f64, f64)),
) -> Result<Curve> {
    let backend = renderer.backend();
    let mut threshold = ADAPTIVE_START;
    let region = Region {
        keep_sums: true,
        ..Region::full(seq)
    };
    let mut state = State::new(seq, &region, Some(Adaptive::new(threshold, opts.min_spp)?))?;
    let (mut points, mut thresholds, mut spp_max) = (Vec::new(), Vec::new(), Vec::new());
    let mut times = BackendTimes::default();
    let mut elapsed = 0.0f64;
    let budget = opts.time_budget_s;
    while elapsed < budget {
        let t = Instant::now();
        // 2 % short of what is left: the driver stops before a step it
        // predicts past its limit, and the wall time around it is a little
        // more than its own.
        let left = Duration::from_secs_f64(((budget - elapsed) * 0.98).min(1e9));
        let stop = progressive::run(
            renderer,
            prepared,
            seq,
            &mut state,
            progressive::RunOptions {
                time_limit: Some(left),
                step_target: Duration::from_millis(500),
                progress: &|_, _| {},
                cancel: None,
                after_step: &mut |_, _| Ok(()),
            },
        )?;
        let took = t.elapsed().as_secs_f64();
        if elapsed + took > budget && !points.is_empty() {
            // Slower than the driver predicted: past the budget, not taken.
            times.discarded_s += took;
            times.discarded_batches += 1;
            break;
        }
        elapsed += took;
        let report = state.report();
        let done = stop != Stop::NoiseThreshold || report.spp_min == seq.spp;
        if points
            .last()
            .is_some_and(|p: &Checkpoint| p.spp == report.spp_mean.round() as u32)
            && !done
        {
            // Every tile was already below the lowered threshold: nothing
            // rendered, no new checkpoint.
            threshold /= std::f32::consts::SQRT_2;
            state.lower_threshold(threshold);
            continue;
        }
        let metrics_start = Instant::now();
        let point = checkpoint(
            &state.image(),
            reference,
            ref_var,
            (report.spp_mean.round() as u32, elapsed, state.rays),
        )?;
        times.metrics_s += metrics_start.elapsed().as_secs_f64();
        eprintln!(
            "{} adaptive {} (threshold {threshold}, spp {}–{})",
            backend_name(backend),
            point.line(),
            report.spp_min,
            report.spp_max
        );
        points.push(point);
        thresholds.push(threshold);
        spp_max.push(report.spp_max);
        if done {
            break;
        }
        threshold /= std::f32::consts::SQRT_2;
        state.lower_threshold(threshold);
    }
    times.render_s = elapsed;
    Ok(curve(backend, (thresholds, spp_max), points, times))
}

/// The equal-time comparison as a Markdown table (`summary.md`).
fn summary_markdown(opts: &ConvergeOptions, rows: &[EqualTime]) -> String {
    let mut md = format!(
        "Adaptive against uniform sampling at equal render time: {} ({} s budget per curve, min_spp {}).\n\n\
         | backend | time (s) | uniform spp | adaptive mean spp | uniform RMSE | adaptive RMSE | RMSE ratio | \
         uniform relMSE | adaptive relMSE | relMSE ratio | RMSE ratio at equal rays |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
        opts.scene.display(),
        opts.time_budget_s,
        opts.min_spp
    );
    for e in rows {
        let _ = writeln!(
            md,
            "| {} | {:.2} | {:.0} | {:.0} | {:.4e} | {:.4e} | {:.2} | {:.4e} | {:.4e} | {:.2} | {} |",
            e.backend.name(),
            e.time_s,
            e.uniform_spp,
            e.adaptive_spp,
            e.uniform_rmse,
            e.adaptive_rmse,
            e.adaptive_rmse / e.uniform_rmse,
            e.uniform_rel_mse,
            e.adaptive_rel_mse,
            e.adaptive_rel_mse / e.uniform_rel_mse,
            e.uniform_rmse_equal_rays
                .map_or("n/a".into(), |u| format!("{:.2}", e.adaptive_rmse / u))
        );
    }
    md
}

/// The self-rendered reference (module notes): reused from `opts.out` when
/// its `reference.json` names this scene, settings and sample count, else
/// rendered on the CPU after saying what it will cost (timed from a probe
/// of 2 spp), and kept there.
fn own_reference(opts: &ConvergeOptions, prepared: &PreparedScene) -> Result<(Image, (f64, f64), String)> {
    let base = &prepared.scene.settings;
    let half = (opts.reference_spp / 2).max(1);
    let (exr, json) = (opts.out.join("reference.exr"), opts.out.join("reference.json"));
    let want = |var_mse, var_rel_mse, render_s| CachedReference {
        identity: crate::shard::identity(prepared, Backend::Cpu),
        spp: 2 * half,
        width: base.width,
        height: base.height,
        var_mse,
        var_rel_mse,
        render_s,
    };
    let cached = std::fs::read_to_string(&json)
        .ok()
        .and_then(|t| serde_json::from_str::<CachedReference>(&t).ok())
        .filter(|c| {
            let w = want(c.var_mse, c.var_rel_mse, c.render_s);
            *c == w
        });
    if let Some(c) = cached
        && let Ok(image) = Image::load(&exr)
        && (image.width, image.height) == (base.width, base.height)
    {
        eprintln!(
            "reference: reusing {} ({} spp of this scene and settings, rendered in {:.1} s by an earlier run; \
             delete it to render it again)",
            exr.display(),
            c.spp,
            c.render_s
        );
        let note = format!(
            "reference: {} reused ({} spp, its estimated variance RMSE {:.2e} subtracted from each checkpoint's MSE)",
            exr.display(),
            c.spp,
            c.var_mse.sqrt()
        );
        return Ok((image, (c.var_mse, c.var_rel_mse), note));
    }
    if json.exists() {
        eprintln!(
            "reference: {} is of another scene, settings, sample count or kdray build (or unreadable): it is \
             rendered again",
            exr.display()
        );
    }
    let render_half = |k: u32, spp: u32| {
        let s = RenderSettings {
            spp,
            seed: reference_seed(base.seed).wrapping_add(k),
            ..base.clone()
        };
        crate::cpu::render(prepared, &s, None)
    };
    let probe = render_half(0, 2.min(half))?;
    let estimate = probe.render_ms / 1e3 / 2f64.min(half as f64) * (2 * half) as f64;
    eprintln!(
        "reference: no --reference, so one is rendered on the CPU at {} spp as two independent halves whose \
         difference estimates its own noise (subtracted from the error): about {estimate:.1} s (timed from {} spp \
         in {:.2} s), not counted in the budget; it is kept as {} for later runs of the same scene and settings",
        2 * half,
        2.min(half),
        probe.render_ms / 1e3,
        exr.display()
    );
    let (r1, r2) = (render_half(0, half)?, render_half(1, half)?);
    let var = reference_variance_terms(&r1.image, &r2.image);
    let image = Image {
        width: r1.image.width,
        height: r1.image.height,
        pixels: r1
            .image
            .pixels
            .iter()
            .zip(&r2.image.pixels)
            .map(|(a, b)| 0.5 * (*a + *b))
            .collect(),
    };
    image.save(&exr)?;
    let render_s = (r1.render_ms + r2.render_ms) / 1e3;
    std::fs::write(
        &json,
        serde_json::to_string_pretty(&want(var.0, var.1, render_s))? + "\n",
    )?;
    let note = format!(
        "reference: rendered by this run on the CPU at {} spp in {render_s:.1} s (estimated {estimate:.1} s; saved as \
         {}); its estimated variance (RMSE {:.2e}) is subtracted from each checkpoint's MSE",
        2 * half,
        exr.display(),
        var.0.sqrt()
    );
    Ok((image, var, note))
}
