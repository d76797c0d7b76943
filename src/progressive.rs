//! Long renders: a render made of *steps* (a rectangle of tiles, a range of
//! samples), each one [`Renderer::render_region`] call whose exact sums
//! ([`crate::accum`]) are added into a [`State`]. Above both backends: it
//! uses the contract only. On it rest `render --time-limit` (whole passes
//! until the time is up), `--noise-threshold` (adaptive sampling), and
//! `--checkpoint`/`--resume` ([`crate::checkpoint`] writes a [`State`]).
//!
//! Why the results are exact: a sample's random numbers depend only on
//! (pixel, sample index, seed), and sums are integers, so how the samples
//! of a pixel are grouped into steps (and in which order, over how many
//! processes) does not change one bit of its sum. A render that is stopped,
//! written to a checkpoint and resumed therefore ends with the sums of the
//! uninterrupted one, and a uniform render through this driver has the
//! bits of the plain `render_region` of the whole image.
//!
//! # Adaptive sampling
//!
//! The image is cut into [`TILE`]-pixel tiles on a grid fixed to the whole
//! image (tile rows start at multiples of [`TILE`], whatever part of the
//! image a process renders). Each tile is sampled in *rounds* that end at
//! fixed sample counts ([`round_of`]: `min_spp`, then ×1.5 each round, up
//! to `spp`), and each round's samples are split into two halves: the first
//! half's sums also go into a second buffer (`half`), as Cycles' adaptive
//! sampling keeps a buffer of half the samples. At the end of a round, and
//! only there, the tile's error is estimated from its own sums
//! ([`State::tile_error`]); a tile whose error is below the threshold stops. A
//! decision thus depends on nothing but the tile's own exact sums at a
//! sample count fixed in advance: the render is deterministic for a seed,
//! `spp`, threshold and `min_spp`, on both backends, whatever the step
//! sizes (chosen from timings), the interruptions or the split over tile
//! shards (`--shard-by tiles`, whose bands are then whole tile rows,
//! [`crate::shard::ShardSpec::region_for`]).

use crate::accum::PixelSum;
use crate::image::Image;
use crate::render::{Cancel, PreparedScene, Progress, Region, RenderJob, Renderer};
use crate::scene::RenderSettings;
use anyhow::{Result, bail};
use std::ops::Range;
use std::time::{Duration, Instant};

/// Edge of the square tiles whose samples adaptive sampling decides on
/// together (and the granularity of a long render's steps).
pub const TILE: u32 = 32;

/// The default `--min-spp`: samples every pixel gets before its tile's
/// first decision.
pub const DEFAULT_MIN_SPP: u32 = 16;

/// Adaptive sampling's parameters (`--noise-threshold`, `--min-spp`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Adaptive {
    /// A tile stops once its error ([`State::tile_error`]) is below this.
    pub threshold: f32,
    /// Samples per pixel before the first decision (even, at least 2).
    pub min_spp: u32,
}

impl Adaptive {
    /// Checks the parameters: a finite threshold above 0, and a `min_spp`
    /// of at least 2 (rounded up to even: each round's two halves are
    /// equal).
    pub fn new(threshold: f32, min_spp: u32) -> Result<Adaptive> {
        if !(threshold.is_finite() && threshold > 0.0) {
            bail!("noise threshold {threshold}: expected a finite number above 0");
        }
        if min_spp < 2 {
            bail!("--min-spp {min_spp}: at least 2 (the error estimate compares two halves of the samples)");
        }
        Ok(Adaptive {
            threshold,
            min_spp: min_spp.next_multiple_of(2),
        })
    }

    /// `noise_threshold=X; min_spp=N`: what a checkpoint or part names.
    pub fn describe(&self) -> String {
        format!("noise_threshold={}; min_spp={}", self.threshold, self.min_spp)
    }
}

/// The identity of a long render ([`crate::shard::identity`]: scene,
/// settings, tree, build, backend), with adaptive sampling's parameters
/// when it has them (they decide which samples are taken). A uniform
/// render's identity is the shard identity itself: its part merges with
/// parts rendered without this driver.
pub fn identity(prepared: &PreparedScene, backend: crate::render::Backend, adaptive: Option<&Adaptive>) -> String {
    let base = crate::shard::identity(prepared, backend);
    match adaptive {
        None => base,
        Some(a) => {
            let mut h = blake3::Hasher::new();
            h.update(format!("{base}\nadaptive {} {} tile {TILE}\n", a.threshold.to_bits(), a.min_spp).as_bytes());
            h.finalize().to_hex().to_string()
        }
    }
}

/// The render's settings as `key=value` text ([`crate::shard::summary`]),
/// with adaptive sampling's parameters.
pub fn summary(prepared: &PreparedScene, adaptive: Option<&Adaptive>) -> String {
    let base = crate::shard::summary(prepared);
    match adaptive {
        None => base,
        Some(a) => format!("{base}; {}", a.describe()),
    }
}

/// The round of adaptive sampling that sample count `n` lies in, as its
/// bounds `(start, end)` (`start ≤ n < end`, `end ≤ cap`): rounds end at
/// `min_spp`, then each adds half of what came before (rounded up to
/// even, so both halves of a round are equal), capped at `cap`.
/// Uniform sampling (`adaptive` `None`) is one round, `0..cap`.
pub fn round_of(n: u32, adaptive: Option<&Adaptive>, cap: u32) -> (u32, u32) {
    let Some(a) = adaptive else {
        return (0, cap);
    };
    let (mut start, mut end) = (0u32, a.min_spp.min(cap));
    while end <= n && end < cap {
        start = end;
        let step = (end / 2).next_multiple_of(2).max(2);
        end = end.saturating_add(step).min(cap);
    }
    (start, end)
}

/// What one tile has.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TileState {
    /// Samples per pixel so far (counted from the render's first sample).
    pub n: u32,
    /// Of those, the ones in the first halves of the rounds (adaptive).
    pub n_half: u32,
    /// Adaptive: stopped at its threshold, or at the cap; uniform: all
    /// samples taken.
    pub done: bool,
    /// The error at the end of the latest round (adaptive; `None` before
    /// the first).
    pub error: Option<f32>,
}

/// A long render's sums and what each tile has: what a checkpoint holds.
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    pub width: u32,
    pub height: u32,
    /// The rows and samples rendered (a shard's part, or the whole render).
    pub rows: Range<u32>,
    pub samples: Range<u32>,
    pub adaptive: Option<Adaptive>,
    /// Tiles across, and tile rows over `rows` (on the image's grid).
    pub tiles_x: u32,
    pub tiles_y: u32,
    /// Row-major over the tile grid of `rows`.
    pub tiles: Vec<TileState>,
    /// Exact sums, row-major over `rows` at the full width.
    pub sums: Vec<PixelSum>,
    /// Adaptive: the sums of every round's first half (same layout);
    /// empty for uniform sampling, which does not need them.
    pub half: Vec<PixelSum>,
    /// Rays traced and render time, over every session of the render.
    pub rays: u64,
    pub render_ms: f64,
}

/// How a long render run stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stop {
    /// Every pixel has all its samples.
    Complete,
    /// Adaptive: every tile reached the threshold or the sample cap.
    NoiseThreshold,
    /// `--time-limit`: the next pass would have ended past it.
    TimeLimit,
    /// Ctrl-C (or the viewer): the step under way was dropped.
    Interrupted,
}

impl Stop {
    /// Whether the image is the finished render.
    pub fn finished(self) -> bool {
        matches!(self, Stop::Complete | Stop::NoiseThreshold)
    }

    /// How the stats and messages say it.
    pub fn name(self) -> &'static str {
        match self {
            Stop::Complete => "complete",
            Stop::NoiseThreshold => "noise_threshold",
            Stop::TimeLimit => "time_limit",
            Stop::Interrupted => "interrupted",
        }
    }
}

/// Samples per pixel over the image and the error adaptive sampling
/// reached.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Report {
    pub spp_min: u32,
    pub spp_max: u32,
    pub spp_mean: f64,
    /// Tiles, and those stopped at the noise threshold (adaptive) and at
    /// the sample cap before reaching it.
    pub tiles: usize,
    pub tiles_converged: usize,
    pub tiles_capped: usize,
    /// Adaptive: the error of the tiles (root mean square over the image's
    /// pixels, and the largest tile's), from their sums now; `None` for
    /// uniform sampling or before the first round's end.
    pub error_rms: Option<f64>,
    pub error_max: Option<f64>,
}

/// One step: samples `samples` (counted from the render's first) of the
/// tiles `tiles`, which all have `samples.start` so far.
#[derive(Clone, Debug, PartialEq)]
struct Step {
    tiles: Vec<usize>,
    samples: Range<u32>,
    /// The samples belong to the first half of their round (adaptive).
    half: bool,
}

/// A rectangle of tiles `tx`, `ty` (indices on the tile grid of `rows`).
#[derive(Clone, Debug, PartialEq, Eq)]
struct Rect {
    tx: Range<u32>,
    ty: Range<u32>,
}

impl State {
    /// A render of `region` (its rows and samples; the columns must be
    /// whole rows) with `settings`, nothing sampled yet. Adaptive sampling
    /// needs `region.rows` to start on the tile grid (a tile shard's band
    /// of whole tile rows), so that its tiles are the whole render's.
    pub fn new(settings: &RenderSettings, region: &Region, adaptive: Option<Adaptive>) -> Result<State> {
        region.check(settings)?;
        if region.cols != (0..settings.width) {
            bail!("internal: a long render covers whole rows");
        }
        if adaptive.is_some() && (!region.rows.start.is_multiple_of(TILE) || region.samples != (0..settings.spp)) {
            bail!(
                "adaptive sampling decides per {TILE}-pixel tile: a part must start on a tile row and hold every \
                 sample (rows {:?}, samples {:?})",
                region.rows,
                region.samples
            );
        }
        let w = settings.width;
        let tiles_x = w.div_ceil(TILE);
        let tiles_y = region.rows.end.div_ceil(TILE) - region.rows.start / TILE;
        let pixels = region.pixels(w);
        Ok(State {
            width: w,
            height: settings.height,
            rows: region.rows.clone(),
            samples: region.samples.clone(),
            adaptive,
            tiles_x,
            tiles_y,
            tiles: vec![TileState::default(); (tiles_x * tiles_y) as usize],
            sums: vec![PixelSum::default(); pixels],
            half: if adaptive.is_some() {
                vec![PixelSum::default(); pixels]
            } else {
                Vec::new()
            },
            rays: 0,
            render_ms: 0.0,
        })
    }

    /// Samples per pixel each tile may get.
    pub fn cap(&self) -> u32 {
        self.samples.len() as u32
    }

    /// The image columns and rows of tile `i`.
    pub fn tile_rect(&self, i: usize) -> (Range<u32>, Range<u32>) {
        let (tx, ty) = (i as u32 % self.tiles_x, i as u32 / self.tiles_x);
        let gy = self.rows.start / TILE + ty;
        (
            tx * TILE..((tx + 1) * TILE).min(self.width),
            (gy * TILE).max(self.rows.start)..((gy + 1) * TILE).min(self.rows.end),
        )
    }

    fn tile_pixels(&self, i: usize) -> u64 {
        let (c, r) = self.tile_rect(i);
        c.len() as u64 * r.len() as u64
    }

    /// The image rows and columns of a rectangle of tiles.
    fn rect_region(&self, r: &Rect) -> (Range<u32>, Range<u32>) {
        let first = self.tile_rect((r.ty.start * self.tiles_x + r.tx.start) as usize);
        let last = self.tile_rect(((r.ty.end - 1) * self.tiles_x + r.tx.end - 1) as usize);
        (first.0.start..last.0.end, first.1.start..last.1.end)
    }

    /// Every tile is done.
    pub fn finished(&self) -> bool {
        self.tiles.iter().all(|t| t.done)
    }

    /// The image of the sums so far: `rows` at the full width, each pixel
    /// the mean of its tile's samples (black where there are none).
    pub fn image(&self) -> Image {
        let mut img = Image::new(self.width, self.rows.len() as u32);
        for (i, t) in self.tiles.iter().enumerate() {
            let (cols, rows) = self.tile_rect(i);
            for y in rows {
                for x in cols.clone() {
                    let k = self.index(x, y);
                    img.pixels[k] = self.sums[k].mean(t.n);
                }
            }
        }
        img
    }

    /// Each pixel's sample count (row-major like [`State::sums`]).
    pub fn pixel_samples(&self) -> Vec<u32> {
        let mut out = vec![0; self.sums.len()];
        for (i, t) in self.tiles.iter().enumerate() {
            let (cols, rows) = self.tile_rect(i);
            for y in rows {
                for x in cols.clone() {
                    out[self.index(x, y)] = t.n;
                }
            }
        }
        out
    }

    fn index(&self, x: u32, y: u32) -> usize {
        (y - self.rows.start) as usize * self.width as usize + x as usize
    }

    /// Samples, tiles and the error now.
    pub fn report(&self) -> Report {
        let (mut min, mut max, mut total, mut pixels) = (u32::MAX, 0u32, 0f64, 0u64);
        let (mut sq, mut err_pixels, mut err_max) = (0f64, 0u64, None::<f64>);
        let (mut converged, mut capped) = (0, 0);
        for (i, t) in self.tiles.iter().enumerate() {
            let p = self.tile_pixels(i);
            min = min.min(t.n);
            max = max.max(t.n);
            total += t.n as f64 * p as f64;
            pixels += p;
            if let Some(e) = t.error {
                sq += (e as f64) * (e as f64) * p as f64;
                err_pixels += p;
                err_max = Some(err_max.map_or(e as f64, |m: f64| m.max(e as f64)));
            }
            if let (Some(a), true) = (&self.adaptive, t.done) {
                if t.error.is_some_and(|e| e < a.threshold) {
                    converged += 1;
                } else {
                    capped += 1;
                }
            }
        }
        let all_measured = err_pixels == pixels && self.adaptive.is_some();
        Report {
            spp_min: if self.tiles.is_empty() { 0 } else { min },
            spp_max: max,
            spp_mean: total / pixels.max(1) as f64,
            tiles: self.tiles.len(),
            tiles_converged: converged,
            tiles_capped: capped,
            error_rms: all_measured.then(|| (sq / err_pixels.max(1) as f64).sqrt()),
            error_max: if all_measured { err_max } else { None },
        }
    }

    /// Adaptive: lowers the threshold to `t` (`kdray converge --adaptive`
    /// halves it each time every tile reached it); tiles stopped above `t`
    /// go on at the round they stopped at.
    pub fn lower_threshold(&mut self, t: f32) {
        let cap = self.cap();
        if let Some(a) = &mut self.adaptive {
            a.threshold = t;
            for tile in &mut self.tiles {
                if tile.done && tile.n < cap && tile.error.is_some_and(|e| e >= t) {
                    tile.done = false;
                }
            }
        }
    }

    /// The next step: the tiles not done with the fewest samples, up to
    /// the end of their round's half (adaptive) or the cap, and at most
    /// `budget` pixel-samples (at least one sample of one tile row).
    fn next_step(&self, budget: Option<u64>) -> Option<Step> {
        let n = self.tiles.iter().filter(|t| !t.done).map(|t| t.n).min()?;
        let cap = self.cap();
        let (start, end) = round_of(n, self.adaptive.as_ref(), cap);
        let (half, end) = match &self.adaptive {
            Some(_) => {
                let mid = start + (end - start) / 2;
                if n < mid { (true, mid) } else { (false, end) }
            }
            None => (false, end),
        };
        let mut tiles: Vec<usize> = (0..self.tiles.len())
            .filter(|&i| !self.tiles[i].done && self.tiles[i].n == n)
            .collect();
        let mut k = end - n;
        if let Some(budget) = budget {
            let pixels: u64 = tiles.iter().map(|&i| self.tile_pixels(i)).sum();
            if pixels * k as u64 > budget {
                k = (budget / pixels.max(1)).clamp(1, k as u64) as u32;
            }
            if pixels > budget {
                // Whole tile rows while they fit, at least one.
                let mut taken = 0u64;
                let mut keep = 0;
                while keep < tiles.len() {
                    let row = tiles[keep] as u32 / self.tiles_x;
                    let row_end = tiles[keep..]
                        .iter()
                        .position(|&i| i as u32 / self.tiles_x != row)
                        .map_or(tiles.len(), |p| keep + p);
                    let row_pixels: u64 = tiles[keep..row_end].iter().map(|&i| self.tile_pixels(i)).sum();
                    if keep > 0 && taken + row_pixels > budget {
                        break;
                    }
                    taken += row_pixels;
                    keep = row_end;
                }
                tiles.truncate(keep);
            }
        }
        Some(Step {
            tiles,
            samples: n..n + k,
            half,
        })
    }

    /// Rectangles covering `tiles` (sorted tile indices) once: runs of
    /// adjacent tiles in each tile row, merged down the rows where a run
    /// repeats (one rectangle for the whole image when every tile is in).
    fn rects(&self, tiles: &[usize]) -> Vec<Rect> {
        let mut rows: Vec<Vec<Range<u32>>> = vec![Vec::new(); self.tiles_y as usize];
        for &i in tiles {
            let (tx, ty) = (i as u32 % self.tiles_x, i as u32 / self.tiles_x);
            let runs = &mut rows[ty as usize];
            match runs.last_mut() {
                Some(r) if r.end == tx => r.end += 1,
                _ => runs.push(tx..tx + 1),
            }
        }
        let mut done: Vec<Rect> = Vec::new();
        let mut open: Vec<Rect> = Vec::new();
        for (ty, runs) in rows.iter().enumerate() {
            let ty = ty as u32;
            let mut next = Vec::new();
            for run in runs {
                match open.iter().position(|r| r.tx == *run && r.ty.end == ty) {
                    Some(p) => {
                        let mut r = open.swap_remove(p);
                        r.ty.end += 1;
                        next.push(r);
                    }
                    None => next.push(Rect {
                        tx: run.clone(),
                        ty: ty..ty + 1,
                    }),
                }
            }
            done.append(&mut open);
            open = next;
        }
        done.append(&mut open);
        done.sort_by_key(|r| (r.ty.start, r.tx.start));
        done
    }

    /// Adds the sums of `out` (a render of `rect`'s pixels at samples
    /// `step.samples`) and advances its tiles, deciding those at the end of
    /// a round.
    fn apply(&mut self, step: &Step, rect: &Rect, out_sums: &[PixelSum], out_rows: &Range<u32>) -> Result<()> {
        let (cols, rows) = self.rect_region(rect);
        let w = self.width as usize;
        for y in rows {
            for x in cols.clone() {
                let s = &out_sums[(y - out_rows.start) as usize * w + x as usize];
                let k = self.index(x, y);
                let ok = self.sums[k].merge(s) && (!step.half || self.half[k].merge(s));
                if !ok {
                    bail!("{}", crate::accum::OVERFLOW_MESSAGE);
                }
            }
        }
        let k = step.samples.len() as u32;
        let cap = self.cap();
        for ty in rect.ty.clone() {
            for tx in rect.tx.clone() {
                let i = (ty * self.tiles_x + tx) as usize;
                let t = &mut self.tiles[i];
                debug_assert_eq!(t.n, step.samples.start);
                t.n += k;
                if step.half {
                    t.n_half += k;
                }
                let n = t.n;
                let round_end = round_of(n - 1, self.adaptive.as_ref(), cap).1;
                if n == cap {
                    self.tiles[i].done = true;
                }
                if let Some(a) = self.adaptive
                    && n == round_end
                {
                    let e = self.tile_error(i);
                    let t = &mut self.tiles[i];
                    t.error = Some(e);
                    if e < a.threshold {
                        t.done = true;
                    }
                }
            }
        }
        Ok(())
    }

    /// The error of tile `i` now: the root mean square over its pixels of
    /// [`pixel_error`].
    pub fn tile_error(&self, i: usize) -> f32 {
        let t = self.tiles[i];
        let (cols, rows) = self.tile_rect(i);
        let (mut sq, mut count) = (0f64, 0u64);
        for y in rows {
            for x in cols.clone() {
                let k = self.index(x, y);
                let e = pixel_error(&self.sums[k], &self.half[k], t.n, t.n_half);
                sq += e * e;
                count += 1;
            }
        }
        (sq / count.max(1) as f64).sqrt() as f32
    }
}

/// The estimated error of a pixel whose `n` samples sum to `sum`, the
/// first `n_half` of them (one half of each round) to `half`: Cycles'
/// adaptive-sampling estimate, `Σ_c |I_c − A_c| / (10⁻⁴ + √(Σ_c I_c))`
/// with `I` the mean of all samples and `A` of the half, generalized to
/// unequal halves as the standard error of the mean estimated from the two
/// halves' means `A` and `B`: `|A − B| · √(n_A·n_B) / n` per channel
/// (which is `|I − A|` when `n_A = n_B`). The square root of the
/// brightness in the denominator weighs errors as the eye does, between
/// absolute and relative. 0 when either half is empty.
pub fn pixel_error(sum: &PixelSum, half: &PixelSum, n: u32, n_half: u32) -> f64 {
    let n_b = n.saturating_sub(n_half);
    if n_half == 0 || n_b == 0 {
        return 0.0;
    }
    let scale = 2f64.powi(-(crate::accum::FRACTION_BITS as i32));
    let (mut diff, mut bright) = (0f64, 0f64);
    for c in 0..3 {
        let (s, a) = (sum.0[c] as f64 * scale, half.0[c] as f64 * scale);
        let (mean_a, mean_b) = (a / n_half as f64, (s - a) / n_b as f64);
        diff += (mean_a - mean_b).abs();
        bright += s / n as f64;
    }
    diff * (n_half as f64 * n_b as f64).sqrt() / n as f64 / (1e-4 + bright.max(0.0).sqrt())
}

/// How [`run`] runs: its limits and hooks.
pub struct RunOptions<'a> {
    /// Stop before a pass (uniform) or step (adaptive) that would end past
    /// this much render time in this run.
    pub time_limit: Option<Duration>,
    /// The wall time a step aims at: the granularity of checkpoints and of
    /// what an interruption drops.
    pub step_target: Duration,
    pub progress: Progress<'a>,
    /// Set to stop between steps; the step under way is dropped (its
    /// samples are not added: no pixel ends between two counts).
    pub cancel: Cancel<'a>,
    /// Called after every step with the state and the predicted duration
    /// of the next step (the checkpoint writer decides from it).
    pub after_step: &'a mut dyn FnMut(&State, Duration) -> Result<()>,
}

/// Renders `state` on with `renderer` until every tile is done, the time
/// limit, or `cancel`; returns why it stopped. `settings` must be the
/// settings the state was made for (the caller checks a resumed state's
/// identity).
pub fn run(
    renderer: &mut dyn Renderer,
    prepared: &PreparedScene,
    settings: &RenderSettings,
    state: &mut State,
    opts: RunOptions,
) -> Result<Stop> {
    let started = Instant::now();
    let cap = state.cap();
    let total: u64 = (0..state.tiles.len()).map(|i| state.tile_pixels(i) * cap as u64).sum();
    // Seconds per pixel-sample, from the latest step.
    let mut rate: Option<f64> = None;
    let cancelled = || {
        opts.cancel
            .is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed))
    };
    loop {
        let done_so_far: u64 = (0..state.tiles.len())
            .map(|i| state.tile_pixels(i) * if state.tiles[i].done { cap } else { state.tiles[i].n } as u64)
            .sum();
        (opts.progress)(done_so_far, total);
        // Near a time limit, steps shrink to a quarter of what is left: a
        // step that runs slower than predicted passes the limit by little.
        let target = match opts.time_limit {
            Some(l) => opts
                .step_target
                .min(l.saturating_sub(started.elapsed()) / 4)
                .max(Duration::from_micros(1)),
            None => opts.step_target,
        };
        let budget = rate.map(|r| ((target.as_secs_f64() / r) as u64).max(1));
        let Some(mut step) = state.next_step(budget) else {
            return Ok(if state.adaptive.is_some() {
                Stop::NoiseThreshold
            } else {
                Stop::Complete
            });
        };
        if rate.is_none() {
            // The first step: one sample, to time the next.
            step.samples.end = step.samples.start + 1;
        } else if cancelled() {
            return Ok(Stop::Interrupted);
        }
        if let (Some(limit), Some(r)) = (opts.time_limit, rate) {
            let left = limit.as_secs_f64() - started.elapsed().as_secs_f64();
            let fits = (left / r).max(0.0) as u64;
            if state.adaptive.is_none() {
                // Whole passes: decided where every pixel has the same
                // count; a pass is one sample of the whole image.
                if state.tiles.iter().all(|t| t.n == state.tiles[0].n) {
                    let pass: u64 = (0..state.tiles.len()).map(|i| state.tile_pixels(i)).sum();
                    if pass > fits {
                        return Ok(Stop::TimeLimit);
                    }
                    let passes = (fits / pass) as u32;
                    if passes < step.samples.len() as u32 {
                        step.samples.end = step.samples.start + passes.max(1);
                    }
                }
            } else {
                let pixels: u64 = step.tiles.iter().map(|&i| state.tile_pixels(i)).sum();
                if pixels > fits {
                    return Ok(Stop::TimeLimit);
                }
                let k = (fits / pixels) as u32;
                if k < step.samples.len() as u32 {
                    step.samples.end = step.samples.start + k.max(1);
                }
            }
        }
        let step_start = Instant::now();
        let mut step_pixels = 0u64;
        for rect in state.rects(&step.tiles) {
            let (cols, rows) = state.rect_region(&rect);
            let region = Region {
                samples: state.samples.start + step.samples.start..state.samples.start + step.samples.end,
                rows: rows.clone(),
                cols,
                keep_sums: true,
            };
            let base = done_so_far + step_pixels * step.samples.len() as u64;
            let progress = |d: u64, _: u64| (opts.progress)(base + d, total);
            // The first step always runs whole: every pixel gets a sample.
            let cancel = if rate.is_some() { opts.cancel } else { None };
            if cancel.is_some() && cancelled() {
                return Ok(Stop::Interrupted);
            }
            let out = renderer.render_region(RenderJob {
                prepared,
                settings,
                region: &region,
                progress: &progress,
                cancel,
            })?;
            if out.cancelled {
                return Ok(Stop::Interrupted);
            }
            state.apply(&step, &rect, &out.sums, &rows)?;
            state.rays += out.rays;
            state.render_ms += out.render_ms;
            step_pixels += region.rendered_pixels();
        }
        let took = step_start.elapsed().as_secs_f64();
        rate = Some((took / (step_pixels * step.samples.len() as u64).max(1) as f64).max(1e-12));
        // The next step's duration if it is like this one.
        let next = state
            .next_step(rate.map(|r| ((opts.step_target.as_secs_f64() / r) as u64).max(1)))
            .map_or(0.0, |s| {
                let p: u64 = s.tiles.iter().map(|&i| state.tile_pixels(i)).sum();
                p as f64 * s.samples.len() as f64 * rate.unwrap_or(0.0)
            });
        (opts.after_step)(state, Duration::from_secs_f64(next))?;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn adaptive(min_spp: u32) -> Adaptive {
        Adaptive::new(0.01, min_spp).unwrap()
    }

    /// Rounds tile the samples once, from `min_spp` growing by half, each
    /// with two equal halves (an even count) except where the cap cuts it.
    #[test]
    fn rounds_cover_the_samples_once() {
        for (min, cap) in [(16, 4096), (2, 7), (16, 10), (4, 1000), (16, 16)] {
            let a = adaptive(min);
            let mut n = 0;
            let mut ends = Vec::new();
            while n < cap {
                let (s, e) = round_of(n, Some(&a), cap);
                assert_eq!(s, n, "rounds start where the last ended");
                assert!(e > s && e <= cap);
                assert!((e - s) % 2 == 0 || e == cap, "{min} {cap}: {s}..{e}");
                for m in s..e {
                    assert_eq!(round_of(m, Some(&a), cap), (s, e));
                }
                ends.push(e);
                n = e;
            }
            assert_eq!(ends[0], min.min(cap));
            for w in ends.windows(2) {
                assert!(w[1] as f64 <= w[0] as f64 * 1.5 + 2.0);
            }
        }
        assert_eq!(
            (0..5)
                .scan(0, |n, _| {
                    *n = round_of(*n, Some(&adaptive(16)), 4096).1;
                    Some(*n)
                })
                .collect::<Vec<_>>(),
            [16, 24, 36, 54, 82]
        );
        assert_eq!(round_of(5, None, 64), (0, 64));
    }

    /// The estimate is the standard error of the mean for equal halves
    /// (Cycles' |I − A|), 0 for identical halves, and finite for black.
    #[test]
    fn pixel_error_estimates_the_standard_error() {
        let sum = |vals: &[f32]| {
            let mut s = PixelSum::default();
            for &v in vals {
                assert!(s.add(crate::math::Vec3::splat(v)));
            }
            s
        };
        // Halves of means 1 and 3 over 2 + 2 samples: I = 2, |I − A| = 1
        // per channel, three channels, √(3·2) brightness.
        let all = sum(&[1.0, 1.0, 3.0, 3.0]);
        let a = sum(&[1.0, 1.0]);
        let e = pixel_error(&all, &a, 4, 2);
        assert!((e - 3.0 / (1e-4 + 6f64.sqrt())).abs() < 1e-9, "{e}");
        assert_eq!(pixel_error(&sum(&[2.0; 4]), &sum(&[2.0; 2]), 4, 2), 0.0);
        assert_eq!(pixel_error(&sum(&[0.0; 4]), &sum(&[0.0; 2]), 4, 2), 0.0);
        assert_eq!(pixel_error(&all, &a, 4, 0), 0.0);
    }

    /// Rectangles cover the chosen tiles once, merging rows with the same
    /// runs.
    #[test]
    fn rects_cover_the_tiles_once() {
        let s = RenderSettings {
            width: 200,
            height: 150,
            spp: 4,
            ..Default::default()
        };
        let state = State::new(&s, &Region::full(&s), None).unwrap();
        assert_eq!((state.tiles_x, state.tiles_y), (7, 5));
        let all: Vec<usize> = (0..35).collect();
        assert_eq!(state.rects(&all), vec![Rect { tx: 0..7, ty: 0..5 }]);
        let some = [0, 1, 3, 7, 8, 10, 20, 34];
        let rects = state.rects(&some);
        let mut covered: Vec<usize> = rects
            .iter()
            .flat_map(|r| {
                r.ty.clone()
                    .flat_map(move |y| r.tx.clone().map(move |x| (y * 7 + x) as usize))
            })
            .collect();
        covered.sort();
        assert_eq!(covered, some);
        assert!(rects.contains(&Rect { tx: 0..2, ty: 0..2 }), "{rects:?}");
        // The last tiles are clipped to the image.
        assert_eq!(state.tile_rect(34), (192..200, 128..150));
    }
}
