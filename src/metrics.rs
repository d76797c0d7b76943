//! Image error metrics: RMSE, relative MSE, PSNR and NVIDIA's FLIP, and the
//! false-colour difference image. Used by `kdray diff`, `render --reference`,
//! `converge` and the regression tests.

use crate::image::Image;
use anyhow::{Result, bail};
use serde::Serialize;

/// Errors of a test image against a reference.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct ErrorMetrics {
    /// Root mean squared error over all channels, on linear values.
    pub rmse: f64,
    /// Mean of `(a-b)² / (b² + 0.01)` (Rousselle et al.), scale independent.
    pub rel_mse: f64,
    /// Peak signal-to-noise ratio in dB on the clamped `[0, 1]` linear range:
    /// `f64::INFINITY` when the clamped images are identical, written as
    /// `null` in JSON (JSON has no infinity) and as "infinite" by `Display`.
    #[serde(serialize_with = "finite_or_null")]
    pub psnr: f64,
    /// Mean FLIP error (LDR FLIP on the sRGB images), in `[0, 1]`.
    pub flip_mean: f64,
    /// 50th, 95th and 99th percentiles of the per-pixel FLIP error.
    pub flip_p50: f64,
    pub flip_p95: f64,
    pub flip_p99: f64,
    /// Pixels whose value differs in any channel (0: identical images).
    pub differing_pixels: u64,
    /// Pixels compared (width × height).
    pub pixels: u64,
}

/// Compares `test` with `reference`; also returns the FLIP error map rendered
/// with the magma colour map (sRGB8 RGB, same size).
pub fn compare(test: &Image, reference: &Image) -> Result<(ErrorMetrics, Vec<u8>)> {
    if (test.width, test.height) != (reference.width, reference.height) {
        bail!(
            "image sizes differ: {}×{} vs {}×{}",
            test.width,
            test.height,
            reference.width,
            reference.height
        );
    }
    let n = (test.pixels.len() * 3).max(1) as f64;
    let (mut se, mut rel, mut se_clamped) = (0.0f64, 0.0f64, 0.0f64);
    let mut differing_pixels = 0u64;
    for (a, b) in test.pixels.iter().zip(&reference.pixels) {
        // By value (-0 equals 0), with NaN equal to NaN.
        if (0..3).any(|c| a[c] != b[c] && !(a[c].is_nan() && b[c].is_nan())) {
            differing_pixels += 1;
        }
        for c in 0..3 {
            let (x, y) = (a[c] as f64, b[c] as f64);
            let d = x - y;
            se += d * d;
            rel += d * d / (y * y + 0.01);
            let dc = x.clamp(0.0, 1.0) - y.clamp(0.0, 1.0);
            se_clamped += dc * dc;
        }
    }
    let mse_c = se_clamped / n;
    let psnr = if mse_c == 0.0 {
        f64::INFINITY
    } else {
        -10.0 * mse_c.log10()
    };

    let (w, h) = (test.width, test.height);
    let ref_img = nv_flip::FlipImageRgb8::with_data(w, h, &reference.to_srgb8());
    let test_img = nv_flip::FlipImageRgb8::with_data(w, h, &test.to_srgb8());
    let error_map = nv_flip::flip(ref_img, test_img, nv_flip::DEFAULT_PIXELS_PER_DEGREE);
    let mut pool = nv_flip::FlipPool::from_image(&error_map);
    let metrics = ErrorMetrics {
        rmse: (se / n).sqrt(),
        rel_mse: rel / n,
        psnr,
        flip_mean: pool.mean() as f64,
        flip_p50: pool.get_percentile(0.50, false) as f64,
        flip_p95: pool.get_percentile(0.95, false) as f64,
        flip_p99: pool.get_percentile(0.99, false) as f64,
        differing_pixels,
        pixels: test.pixels.len() as u64,
    };
    let colours = error_map.apply_color_lut(&nv_flip::magma_lut()).to_vec();
    Ok((metrics, colours))
}

/// An image of sRGB8 RGB bytes (such as [`compare`]'s error map), decoded
/// to linear so that saving it as PNG writes the same bytes back.
pub fn srgb8_image(width: u32, height: u32, rgb: &[u8]) -> Image {
    assert_eq!(rgb.len(), width as usize * height as usize * 3, "buffer size");
    let f = crate::image::srgb8_to_linear;
    Image {
        width,
        height,
        pixels: rgb
            .chunks_exact(3)
            .map(|c| crate::math::Vec3::new(f(c[0]), f(c[1]), f(c[2])))
            .collect(),
    }
}

/// A finite number as itself, anything else (PSNR's infinity) as `null`.
fn finite_or_null<S: serde::Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
    if x.is_finite() {
        s.serialize_f64(*x)
    } else {
        s.serialize_none()
    }
}

impl ErrorMetrics {
    /// True when every channel of every pixel is equal.
    pub fn identical(&self) -> bool {
        self.differing_pixels == 0
    }
}

/// `x` with `digits` decimals, or in scientific notation when it is not 0
/// but would print as 0 (a FLIP mean of 3.9e-6 is not "0.0000").
pub fn fmt_small(x: f64, digits: usize) -> String {
    if x != 0.0 && x.abs() < 0.5 * 10f64.powi(-(digits as i32)) {
        format!("{x:.1e}")
    } else {
        format!("{x:.digits$}")
    }
}

impl std::fmt::Display for ErrorMetrics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let psnr = if self.psnr.is_finite() {
            format!("{:.2} dB", self.psnr)
        } else if self.identical() {
            "infinite (identical images)".to_owned()
        } else {
            // Radiance above 1 differs, but not the clamped values PSNR sees.
            "infinite (identical after clamping to [0, 1])".to_owned()
        };
        write!(
            f,
            "RMSE {}  relMSE {}  PSNR {psnr}  FLIP mean {} (p50 {}, p95 {}, p99 {})",
            fmt_small(self.rmse, 5),
            fmt_small(self.rel_mse, 5),
            fmt_small(self.flip_mean, 4),
            fmt_small(self.flip_p50, 4),
            fmt_small(self.flip_p95, 4),
            fmt_small(self.flip_p99, 4)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec3;

    fn ramp(offset: f32) -> Image {
        let mut img = Image::new(32, 16);
        for (i, p) in img.pixels.iter_mut().enumerate() {
            *p = Vec3::splat((i % 32) as f32 / 32.0 + offset);
        }
        img
    }

    #[test]
    fn identical_images_have_zero_error() {
        let (m, map) = compare(&ramp(0.0), &ramp(0.0)).unwrap();
        assert_eq!(m.rmse, 0.0);
        assert_eq!(m.psnr, f64::INFINITY);
        assert!(m.identical() && m.differing_pixels == 0 && m.pixels == 32 * 16);
        assert_eq!(m.flip_mean, 0.0);
        assert!(m.to_string().contains("PSNR infinite (identical images)"), "{m}");
        let json = serde_json::to_value(m).unwrap();
        assert!(json["psnr"].is_null() && json["rmse"] == 0.0, "{json}");
        assert_eq!(map.len(), 32 * 16 * 3);
    }

    #[test]
    fn error_grows_with_difference() {
        let (small, _) = compare(&ramp(0.01), &ramp(0.0)).unwrap();
        let (large, _) = compare(&ramp(0.2), &ramp(0.0)).unwrap();
        assert!((small.rmse - 0.01).abs() < 1e-4, "{}", small.rmse);
        assert!(large.rmse > small.rmse && large.flip_mean > small.flip_mean && large.psnr < small.psnr);
        assert!(compare(&Image::new(2, 2), &Image::new(3, 2)).is_err());
        assert_eq!(small.differing_pixels, 32 * 16);
    }

    #[test]
    fn tiny_errors_do_not_print_as_zero() {
        assert_eq!(fmt_small(3.9e-6, 4), "3.9e-6");
        assert_eq!(fmt_small(0.0, 4), "0.0000");
        assert_eq!(fmt_small(0.01234, 4), "0.0123");
        // One pixel one 8-bit step brighter: not identical, and not "0.0000".
        let (a, mut b) = (ramp(0.0), ramp(0.0));
        b.pixels[7].x += 0.01;
        let (m, _) = compare(&a, &b).unwrap();
        assert!(!m.identical() && m.differing_pixels == 1 && m.psnr.is_finite(), "{m}");
        assert!(!m.to_string().contains("RMSE 0.00000"), "{m}");
    }
}
