//! How one render is split: bands of rows when the image is larger than
//! one storage binding, passes of a few samples over tiles of rows within a
//! band, and the size checks of GPU buffers.

use super::context::GpuContext;
use super::shader::WORKGROUP_Y;
use anyhow::{Result, anyhow, bail};

/// Refuses a buffer larger than one storage binding, with the figures and
/// the way out. Scene buffers (nodes, triangles, ...) are not split: a
/// scene that needs it (about 2.8 M triangles on lavapipe's 128 MiB) renders
/// on the CPU; images are split into bands instead ([`band_rows`]).
pub(super) fn check_size(what: &str, size: u64, max: u64, adapter: &str) -> Result<()> {
    if size > max {
        bail!(
            "the {what} need {:.1} MiB of GPU storage, more than the {:.1} MiB one buffer binding may have \
             on {adapter} (kdray does not split scene buffers): use --backend cpu, or a smaller scene",
            size as f64 / 1048576.0,
            max as f64 / 1048576.0
        );
    }
    Ok(())
}

/// Index, after the last pixel's words, of the status word set when an
/// invocation exceeded its loop budget.
pub const STATUS_BUDGET: u32 = 0;
/// Index, after the last pixel's words, of the status word set when a
/// sample could not be summed exactly ([`crate::accum::OVERFLOW_MESSAGE`]).
pub const STATUS_OVERFLOW: u32 = 1;
/// Index, after the last pixel's words, of the status word that holds the
/// token of the last dispatch that ran (`shaders/status.wgsl`; cleared to
/// the sentinel 0 before each submission).
pub const STATUS_DONE: u32 = 2;
/// Status words after the pixels.
const STATUS_WORDS: u64 = 3;

/// Bytes of one pixel in the accumulation buffer
/// ([`crate::accum::ACCUM_WORDS`] u32: exact RGB sums and rays).
const PIXEL_BYTES: u64 = crate::accum::ACCUM_WORDS as u64 * 4;

/// Bytes of the GPU accumulation buffer for `rows` rows of a `w`-pixel-wide
/// image: [`PIXEL_BYTES`] per pixel plus the status words.
pub fn accumulation_bytes(w: u32, rows: u32) -> u64 {
    w as u64 * rows as u64 * PIXEL_BYTES + STATUS_WORDS * 4
}

/// The most rows of a `w`-wide image one accumulation buffer of at most
/// `max_binding` bytes holds (all `h` when the image fits); `None` when not
/// even one row does. Larger images render band by band, so the image's
/// size is limited by host memory, not by one binding.
pub fn band_rows(w: u32, h: u32, max_binding: u64) -> Option<u32> {
    let per_row = w as u64 * PIXEL_BYTES;
    let rows = (max_binding.saturating_sub(STATUS_WORDS * 4) / per_row.max(1)).min(h as u64) as u32;
    (rows > 0).then_some(rows)
}

pub(super) fn row_too_wide(w: u32, max_binding: u64, adapter: &str) -> anyhow::Error {
    anyhow!(
        "one row of a {w}-pixel-wide image needs {:.1} MiB of GPU storage, more than the {:.1} MiB one buffer \
         binding may have on {adapter}: render a narrower image, or use --backend cpu",
        accumulation_bytes(w, 1) as f64 / 1048576.0,
        max_binding as f64 / 1048576.0
    )
}

/// Fails, stating the figures, when a `w × h` render cannot run on `ctx`'s
/// device because not even one image row fits a storage binding (checked
/// before the scene is uploaded and the kernel compiled). The host memory
/// the image needs is the caller's check (`kdray render` makes it).
pub fn check_image_fits(ctx: &GpuContext, w: u32, h: u32) -> Result<()> {
    let limits = ctx.device.limits();
    let max = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
    band_rows(w, h, max)
        .map(|_| ())
        .ok_or_else(|| row_too_wide(w, max, &ctx.info.name))
}

/// Bytes of an accumulation buffer holding `copies` copies of `rows` rows
/// of a `w`-pixel-wide image (one per dispatch slice) and the status words.
pub(super) fn accumulation_bytes_copies(w: u32, rows: u32, copies: u32) -> u64 {
    copies as u64 * w as u64 * rows as u64 * PIXEL_BYTES + STATUS_WORDS * 4
}

/// One submission of a band: samples `samples` (indices into the
/// region's samples) of the band's 8×8 blocks `(x0 + i · step_x, y0 + j ·
/// step_y)` for `i < cols`, `j < rows` (every block, or one interleaved
/// subset of them).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pass {
    pub samples: std::ops::Range<u32>,
    pub x0: u32,
    pub y0: u32,
    pub step_x: u32,
    pub step_y: u32,
    /// Blocks per row and block rows of the pass (the dispatch's size).
    pub cols: u32,
    pub rows: u32,
    /// Pixels of the band the pass shades (edge blocks are partial).
    pub pixels: u64,
    /// After this pass every pixel of the band has `samples.end` samples
    /// (a whole-band pass, or the last subset of a sample).
    pub completes: bool,
}

/// The passes of one band, made one at a time so each can be sized by the
/// time the previous ones took ([`super::submit::Sizer`]).
///
/// Samples are taken in order. At a sample boundary a pass is either whole
/// samples of every block of the band (as many as the budget holds), or,
/// when one sample of the band is more than the budget, the first of `f`
/// interleaved subsets of one sample: block rows `ry + j · sy` and block
/// columns `rx + i · sx` for the `sy · sx = f` residues `(ry, rx)`, so that
/// each subset spreads over the whole band and costs about the same (a
/// sky above a model does not make one subset cheap and the next slow).
/// `f` is kept until that sample is done. Every (pixel, sample) of the
/// band is in exactly one pass (`tests::plans_cover_every_pixel_and_sample_once`).
#[derive(Clone, Debug)]
pub struct BandPlan {
    w: u32,
    h: u32,
    spp: u32,
    blocks_x: u32,
    blocks_y: u32,
    /// Samples `0 .. next_sample` are done (or planned) for every block.
    next_sample: u32,
    /// The current sample's subsets (rows, columns), and the next one.
    split: (u32, u32),
    residue: u32,
}

impl BandPlan {
    /// The plan of a `w × h` band at `spp` samples.
    pub fn new(w: u32, h: u32, spp: u32) -> Self {
        BandPlan {
            w,
            h,
            spp,
            blocks_x: w.div_ceil(super::shader::WORKGROUP_X).max(1),
            blocks_y: h.div_ceil(WORKGROUP_Y).max(1),
            next_sample: 0,
            split: (1, 1),
            residue: 0,
        }
    }

    /// Every pass has been made.
    pub fn done(&self) -> bool {
        self.next_sample >= self.spp
    }

    /// No sample is half done: a cancelled render may stop here.
    pub fn at_sample_boundary(&self) -> bool {
        self.residue == 0
    }

    /// Pixels of one sample of the band.
    pub fn frame_pixels(&self) -> u64 {
        self.w as u64 * self.h as u64
    }

    /// The next pass, of about `budget` pixel-samples (at least one block
    /// of one sample, at most `max_samples` samples). Call while
    /// `!self.done()`.
    pub fn next(&mut self, budget: u64, max_samples: u32) -> Pass {
        debug_assert!(!self.done());
        let frame = self.frame_pixels();
        let budget = budget.max(1);
        if self.residue == 0 {
            if budget >= frame {
                let k = (budget / frame).min((self.spp - self.next_sample).min(max_samples.max(1)) as u64) as u32;
                let s = self.next_sample;
                self.next_sample += k;
                return Pass {
                    samples: s..s + k,
                    x0: 0,
                    y0: 0,
                    step_x: 1,
                    step_y: 1,
                    cols: self.blocks_x,
                    rows: self.blocks_y,
                    pixels: frame,
                    completes: true,
                };
            }
            // The fewest subsets whose largest (the first: ceil rows and
            // columns, full blocks at most) fits the budget; the sizes of
            // the subsets differ by at most one block row and column.
            let (bx, by) = (self.blocks_x as u64, self.blocks_y as u64);
            let block = (super::shader::WORKGROUP_X * WORKGROUP_Y) as u64;
            let mut f = frame.div_ceil(budget).max(2);
            self.split = loop {
                let sy = f.min(by);
                let sx = f.div_ceil(sy).min(bx);
                let largest = by.div_ceil(sy) * bx.div_ceil(sx) * block;
                if largest <= budget || (sy == by && sx == bx) {
                    break (sy as u32, sx as u32);
                }
                // At least one more subset; about the overshoot more.
                f = (f + 1).max(f * largest / budget.max(1) / 2);
            };
        }
        let (sy, sx) = self.split;
        let (ry, rx) = (self.residue % sy, self.residue / sy);
        let cols = (self.blocks_x - rx).div_ceil(sx);
        let rows = (self.blocks_y - ry).div_ceil(sy);
        // Block b covers pixels [8b, min(8b + 8, size)).
        let extent = |first: u32, step: u32, n: u32, size: u32, edge: u32| -> u64 {
            (0..n)
                .map(|i| {
                    let b = first + i * step;
                    (size - b * edge).min(edge) as u64
                })
                .sum()
        };
        let pixels =
            extent(rx, sx, cols, self.w, super::shader::WORKGROUP_X) * extent(ry, sy, rows, self.h, WORKGROUP_Y);
        let s = self.next_sample;
        self.residue += 1;
        let completes = self.residue == sy * sx;
        if completes {
            self.residue = 0;
            self.next_sample += 1;
        }
        Pass {
            samples: s..s + 1,
            x0: rx,
            y0: ry,
            step_x: sx,
            step_y: sy,
            cols,
            rows,
            pixels,
            completes,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs a plan to the end with budgets from `budget(k)` and checks that
    /// every (pixel, sample) is shaded exactly once, that passes stay within
    /// the budget (of the sample's start, for its subsets) unless one block
    /// of one sample exceeds it, and that
    /// `completes` marks exactly the passes after which every pixel has
    /// the same count.
    fn check_plan(w: u32, h: u32, spp: u32, max_samples: u32, budget: impl Fn(usize) -> u64) -> usize {
        let mut plan = BandPlan::new(w, h, spp);
        let mut count = vec![0u32; (w * h) as usize];
        let mut n = 0;
        // A sample's subsets are chosen at its start: the budget then is
        // the one they keep to.
        let mut split_budget = 0;
        while !plan.done() {
            let b = budget(n);
            if plan.at_sample_boundary() {
                split_budget = b;
            }
            let p = plan.next(b, max_samples);
            n += 1;
            assert!(p.samples.len() as u32 <= max_samples.max(1), "{p:?}");
            let mut pixels = 0u64;
            for j in 0..p.rows {
                for i in 0..p.cols {
                    let (bx, by) = (p.x0 + i * p.step_x, p.y0 + j * p.step_y);
                    assert!(bx * 8 < w && by * 8 < h, "{p:?}: block ({bx}, {by}) outside");
                    for y in by * 8..(by * 8 + 8).min(h) {
                        for x in bx * 8..(bx * 8 + 8).min(w) {
                            count[(y * w + x) as usize] += p.samples.len() as u32;
                            pixels += 1;
                        }
                    }
                }
            }
            assert_eq!(pixels, p.pixels, "{p:?}");
            let cost = pixels * p.samples.len() as u64;
            assert!(cost <= split_budget.max(64), "{p:?} over the budget {split_budget}");
            let uniform = count.iter().all(|&c| c == count[0]);
            assert_eq!(p.completes, uniform && count[0] == p.samples.end, "{p:?}");
        }
        assert!(count.iter().all(|&c| c == spp), "{w}x{h} {spp} spp");
        n
    }

    #[test]
    fn plans_cover_every_pixel_and_sample_once() {
        for (w, h, spp, max, budget) in [
            (64, 48, 4, 64, 1u64 << 30),
            (320, 240, 16, 512, 76_800 * 3),
            (7, 3, 100, 8, 1 << 20),
            (64, 48, 5, 64, 500),
            (64, 48, 5, 64, 1),
            (100, 37, 3, 64, 999),
            (1, 1, 3, 1, 1),
            (19, 81, 2, 4, 64 * 3 + 1),
        ] {
            check_plan(w, h, spp, max, |_| budget);
        }
        // Budgets that change from pass to pass (the time-based sizing).
        let mut passes = 0;
        for seed in 0..20u64 {
            passes += check_plan(83, 45, 7, 16, |k| {
                let x = (seed * 7919 + k as u64 * 104_729) % 10_007;
                1 + x * x % 20_000
            });
        }
        // Mostly subsets of one sample (83 × 45 = 3,735 pixels).
        assert!(passes > 20 * 7, "{passes}");
    }

    /// A sample too large for the budget is split into interleaved subsets
    /// that each reach every quarter of the band (cost about the same when
    /// the top is cheap and the bottom dear).
    #[test]
    fn subsets_spread_over_the_band() {
        // A tenth of 1080p: 135 block rows in 10 subsets would make the
        // first 14 rows (over the budget), so 11 of 12 or 13 rows.
        let budget = 1920 * 1080 / 10;
        let mut plan = BandPlan::new(1920, 1080, 1);
        let p = plan.next(budget, 1);
        assert_eq!((p.step_y, p.step_x, p.cols), (11, 1, 240));
        assert!(p.pixels <= budget && p.rows == 13);
        // Its rows reach every quarter of the image.
        for q in 0..4 {
            assert!((0..p.rows).any(|j| (p.y0 + j * p.step_y) * 4 / 135 == q));
        }
        let mut n = 1;
        while !plan.done() {
            assert!(plan.next(budget, 1).pixels <= budget);
            n += 1;
        }
        assert_eq!(n, 11);
        let mut plan = BandPlan::new(64, 16, 1);
        let p = plan.next(64, 1);
        assert_eq!((p.step_y, p.step_x, p.rows, p.cols), (2, 8, 1, 1));
    }

    /// A scene buffer over the binding limit is refused with both figures
    /// and the way out.
    #[test]
    fn oversized_scene_buffers_are_refused_with_the_figures() {
        // 3 M triangles of 48 bytes against lavapipe's 128 MiB.
        let err = check_size("triangles", 3_000_000 * 48, 128 << 20, "llvmpipe").unwrap_err();
        let msg = format!("{err:#}");
        assert!(
            msg.contains("the triangles need 137.3 MiB")
                && msg.contains("the 128.0 MiB one buffer binding may have on llvmpipe")
                && msg.contains("--backend cpu"),
            "{msg}"
        );
        check_size("triangles", 128 << 20, 128 << 20, "llvmpipe").unwrap();
    }

    /// Bands hold as many rows as one binding allows, and every band's
    /// buffer (status element included) fits it.
    #[test]
    fn bands_fit_the_binding() {
        const MIB128: u64 = 128 << 20;
        // A 4000 × 3000 image (595 MiB of exact sums) in five bands on
        // lavapipe: 128 MiB / (4000 · 52 B) = 645 rows.
        let band = band_rows(4000, 3000, MIB128).unwrap();
        assert_eq!(band, 645);
        assert!(accumulation_bytes(4000, band) <= MIB128 && accumulation_bytes(4000, band + 1) > MIB128);
        assert_eq!(3000u32.div_ceil(band), 5);
        // An image that fits is one band; a row that does not is refused.
        assert_eq!(band_rows(640, 480, MIB128), Some(480));
        assert_eq!(band_rows(16384, 16384, MIB128), Some(157));
        assert_eq!(band_rows(100, 10, 100 * 52), None);
        assert_eq!(band_rows(100, 10, 100 * 52 + 12), Some(1));
    }
}
