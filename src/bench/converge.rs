//! `kdray converge`: progressive rendering with error-versus-time
//! checkpoints at 1, 2, 4, … samples per pixel.
//!
//! Neither renderer takes a sample offset, so progress is made of
//! independent batches (1, 1, 2, 4, 8, … spp) with distinct seeds, averaged
//! with weights equal to their sample counts. For an unbiased Monte Carlo
//! estimator this is the same as continuing one sequence: every batch's
//! samples are independent draws of the same per-pixel distribution.
//!
//! A self-rendered reference `R` has noise of its own, which puts a floor
//! under the measured error: for a render `X` independent of it,
//! `E‖X − R‖² = MSE(X) + Var(R)`. The reference is therefore rendered as
//! two independent halves `R₁`, `R₂` (`R = (R₁ + R₂)/2`), and
//! `(R₁ − R₂)²/4` is an unbiased per-pixel estimate of `Var(R)`, which is
//! subtracted: the reported RMSE and relative MSE estimate the error
//! against the converged image, not against the reference's noise. FLIP is
//! a perceptual, non-additive metric and is reported uncorrected.

use super::stats::fit_loglog;
use super::svg::{LogLogPlot, Series, guide_through};
use crate::image::Image;
use crate::math::Vec3;
use crate::metrics;
use crate::render::{AccelKind, Backend, PreparedScene};
use crate::scene::RenderSettings;
use anyhow::{Context, Result, bail};
use std::fmt::Write;
use std::path::PathBuf;
use std::time::Instant;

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
}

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
    /// Reading or rendering the reference (seconds).
    pub reference_s: f64,
    /// The whole run, from loading the scene to writing the plot (seconds).
    pub total_s: f64,
}

/// Seed of progressive batch `i` (distinct from the reference's).
fn batch_seed(base: u32, i: u32) -> u32 {
    base.wrapping_add(0x9E37_79B9u32.wrapping_mul(i + 1))
}

/// Seed of the self-rendered reference.
fn reference_seed(base: u32) -> u32 {
    base ^ 0x5A5A_C3C3
}

fn backend_name(b: Backend) -> &'static str {
    b.name()
}

/// Runs the measurement, writes `converge.csv` and `converge.svg` into
/// `opts.out`, and returns the curves, a note on the reference and the
/// times the budget does not count.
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

    let reference_start = Instant::now();
    let (reference, ref_var, note) = match &opts.reference {
        Some(p) => (
            Image::load(p)?,
            (0.0, 0.0),
            format!("reference: {} (taken as converged)", p.display()),
        ),
        None => {
            let half = (opts.reference_spp / 2).max(1);
            eprintln!(
                "no --reference: rendering one on the CPU at {} spp, as two independent halves \
                 whose difference estimates its own noise (subtracted from the error)",
                2 * half
            );
            let render_half = |k: u32| {
                let s = RenderSettings {
                    spp: half,
                    seed: reference_seed(base.seed).wrapping_add(k),
                    ..base.clone()
                };
                crate::cpu::render(&prepared, &s, None)
            };
            let (r1, r2) = (render_half(0)?, render_half(1)?);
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
            let path = opts.out.join("reference.exr");
            image.save(&path)?;
            let note = format!(
                "reference: rendered by this run on the CPU at {} spp in {:.1} s (saved as {}); \
                 its estimated variance (RMSE {:.2e}) is subtracted from each checkpoint's MSE",
                2 * half,
                (r1.render_ms + r2.render_ms) / 1e3,
                path.display(),
                var.0.sqrt()
            );
            (image, var, note)
        }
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
        let mut acc: Vec<Vec3> = vec![Vec3::ZERO; reference.pixels.len()];
        let (mut spp, mut elapsed, mut batch) = (0u32, 0.0f64, 0u32);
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
            let s = RenderSettings {
                spp: n,
                seed: batch_seed(base.seed, batch),
                ..base.clone()
            };
            let out = renderer.render(&prepared, &s, &|_, _| {}, None)?;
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
            let w_new = n as f32 / (spp + n) as f32;
            for (a, p) in acc.iter_mut().zip(&out.image.pixels) {
                *a += (*p - *a) * w_new;
            }
            spp += n;
            batch += 1;
            let metrics_start = Instant::now();
            let img = Image {
                width: base.width,
                height: base.height,
                pixels: acc.clone(),
            };
            let (m, _) = metrics::compare(&img, &reference)?;
            times.metrics_s += metrics_start.elapsed().as_secs_f64();
            let rmse = (m.rmse * m.rmse - ref_var.0).max(0.0).sqrt();
            let rel_mse = (m.rel_mse - ref_var.1).max(0.0);
            eprintln!(
                "{} {spp:5} spp {elapsed:8.3} s  RMSE {rmse:.5} (raw {:.5})  relMSE {rel_mse:.5}  FLIP {:.4}",
                backend_name(backend),
                m.rmse,
                m.flip_mean
            );
            points.push(Checkpoint {
                spp,
                elapsed_s: elapsed,
                rmse,
                rel_mse,
                rmse_raw: m.rmse,
                flip_mean: m.flip_mean,
            });
        }
        times.render_s = elapsed;
        let fit = |f: &dyn Fn(&Checkpoint) -> f64| {
            fit_loglog(&points.iter().map(|p| (p.elapsed_s, f(p))).collect::<Vec<_>>()).map(|x| x.0)
        };
        curves.push(Curve {
            backend,
            rmse_slope: fit(&|p| p.rmse),
            rel_mse_slope: fit(&|p| p.rel_mse),
            points,
            times,
        });
    }

    let mut csv = String::from("backend,spp,elapsed_s,rmse,rel_mse,rmse_raw,flip_mean\n");
    for c in &curves {
        for p in &c.points {
            let _ = writeln!(
                csv,
                "{},{},{:.6},{:.6e},{:.6e},{:.6e},{:.6}",
                backend_name(c.backend),
                p.spp,
                p.elapsed_s,
                p.rmse,
                p.rel_mse,
                p.rmse_raw,
                p.flip_mean
            );
        }
    }
    std::fs::write(opts.out.join("converge.csv"), csv)?;
    let mut series: Vec<Series> = curves
        .iter()
        .map(|c| {
            Series::data(
                format!(
                    "{} RMSE (slope {})",
                    backend_name(c.backend),
                    c.rmse_slope.map_or("n/a".into(), |s| format!("{s:.2}"))
                ),
                c.points.iter().map(|p| (p.elapsed_s, p.rmse)).collect(),
            )
        })
        .collect();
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
        total_s: started.elapsed().as_secs_f64(),
    })
}
