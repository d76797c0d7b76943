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
/// Status words after the pixels.
const STATUS_WORDS: u64 = 2;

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

/// One submission: `samples` samples starting at `sample_offset`, over rows
/// `y0 .. y0 + rows` of the full width.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pass {
    pub sample_offset: u32,
    pub samples: u32,
    pub y0: u32,
    pub rows: u32,
}

/// Splits a render into submissions of about `target` estimated rays
/// (`rays_per_sample` per camera sample): several samples per
/// pass for small images, tiles of whole rows (multiples of the workgroup
/// height) when one sample of the full frame is already too much.
pub fn plan_passes(w: u32, h: u32, spp: u32, rays_per_sample: u64, target: u64, max_samples: u32) -> Vec<Pass> {
    let target = target.max(1);
    let per_sample_frame = w as u64 * h as u64 * rays_per_sample.max(1);
    let mut out = Vec::new();
    if per_sample_frame <= target {
        let k = (target / per_sample_frame).clamp(1, spp.min(max_samples.max(1)) as u64) as u32;
        let mut s = 0;
        while s < spp {
            let n = k.min(spp - s);
            out.push(Pass {
                sample_offset: s,
                samples: n,
                y0: 0,
                rows: h,
            });
            s += n;
        }
    } else {
        let per_row = w as u64 * rays_per_sample.max(1);
        let rows = ((target / per_row).min(h as u64) as u32 / WORKGROUP_Y * WORKGROUP_Y).max(WORKGROUP_Y);
        for s in 0..spp {
            let mut y = 0;
            while y < h {
                let r = rows.min(h - y);
                out.push(Pass {
                    sample_offset: s,
                    samples: 1,
                    y0: y,
                    rows: r,
                });
                y += r;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gpu::renderer::RAYS_PER_SUBMISSION;

    fn covered(plan: &[Pass], w: u32, h: u32, spp: u32, r: u64, target: u64) -> bool {
        let mut count = vec![0u32; (h * spp) as usize];
        for p in plan {
            for s in p.sample_offset..p.sample_offset + p.samples {
                for y in p.y0..p.y0 + p.rows {
                    count[(s * h + y) as usize] += 1;
                }
            }
            // Within the target, unless one block of workgroup rows alone exceeds it.
            let rays = p.samples as u64 * p.rows as u64 * w as u64 * r;
            assert!(rays <= target.max(w as u64 * WORKGROUP_Y as u64 * r), "{p:?}");
        }
        count.iter().all(|&c| c == 1)
    }

    #[test]
    fn plans_cover_every_row_and_sample_once() {
        for (w, h, spp, r, target) in [
            (64, 48, 4, 2, RAYS_PER_SUBMISSION),
            (320, 240, 16, 2, RAYS_PER_SUBMISSION),
            (1920, 1080, 3, 5, RAYS_PER_SUBMISSION),
            (7, 3, 100, 1, RAYS_PER_SUBMISSION),
            (64, 48, 5, 3, 5000),
            (64, 48, 5, 3, 1),
        ] {
            let plan = plan_passes(w, h, spp, r, target, 64);
            assert!(plan.iter().all(|p| p.samples <= 64));
            assert!(covered(&plan, w, h, spp, r, target), "{w}x{h} {spp} spp: {plan:?}");
        }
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
        assert_eq!(band_rows(100, 10, 100 * 52 + 8), Some(1));
    }
}
