//! Exact, order-independent sums of radiance samples: the accumulation both
//! backends use, so that a render split into any parts (passes, bands,
//! `--shard K/N` over machines) sums to the same bits as one render.
//!
//! Floating-point addition is not associative: summing a pixel's samples in
//! f32 gives a result that depends on how the samples were grouped (the
//! GPU's passes, shards by sample range). Each sample is therefore turned
//! into a 128-bit two's-complement fixed-point number with
//! [`FRACTION_BITS`] fraction bits (truncating toward zero), and those are
//! summed as integers, which is exact and associative. The mean is formed
//! once, from the integer sum ([`mean`]).
//!
//! Range and resolution: a sample must satisfy `|v| < 2^63` (≈ 9.2e18) and
//! a pixel's sum must stay below `2^63`; every f32 of magnitude at least
//! `2^-41` (≈ 4.5e-13) converts exactly, smaller ones lose bits below
//! `2^-64` (≈ 5.4e-20). A non-finite or out-of-range sample, or a sum that
//! overflows, is an error ([`OVERFLOW_MESSAGE`]), never a wrong pixel.
//!
//! `shaders/accum.wgsl` computes the same bits on the GPU (4 × u32 limbs,
//! least significant first).

use crate::math::Vec3;

/// Bits after the binary point of the fixed-point sums.
pub const FRACTION_BITS: u32 = 64;

/// u32 words of one pixel in the GPU accumulation buffer: 3 channels × 4
/// limbs (R limbs 0–3, G 4–7, B 8–11, least significant limb first), then
/// the rays traced for the pixel (word 12).
pub const ACCUM_WORDS: u32 = 13;

/// Why a render fails when a sample cannot be summed exactly.
pub const OVERFLOW_MESSAGE: &str = "a sample was not finite, or a pixel's radiance (a sample or the sum of its samples) \
     reached 2^63 ≈ 9.2e18, past what kdray sums exactly; the image would be wrong, so it is not written \
     (check the scene's light intensities and emission)";

/// One sample as fixed point: `trunc(v · 2^64)`; `None` when `v` is not
/// finite or `|v| ≥ 2^63`.
#[inline]
pub fn to_fixed(v: f32) -> Option<i128> {
    // f32 → f64 and the power-of-two scale are exact; `as` truncates toward
    // zero, as the WGSL conversion drops the bits below 2^-64.
    (v.is_finite() && v.abs() < 2f32.powi(63)).then(|| (v as f64 * 2f64.powi(FRACTION_BITS as i32)) as i128)
}

/// The mean of a fixed-point sum of `n` samples, as f32 (0 for `n = 0`).
#[inline]
pub fn mean(sum: i128, n: u32) -> f32 {
    if n == 0 {
        return 0.0;
    }
    (sum as f64 / 2f64.powi(FRACTION_BITS as i32) / n as f64) as f32
}

/// The fixed-point RGB sum of one pixel.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PixelSum(pub [i128; 3]);

impl PixelSum {
    /// Adds one sample; `false` (the sum unchanged in the failing channel)
    /// when it is not finite or the sum would leave the range.
    #[inline]
    #[must_use]
    pub fn add(&mut self, v: Vec3) -> bool {
        let mut ok = true;
        for (s, c) in self.0.iter_mut().zip([v.x, v.y, v.z]) {
            match to_fixed(c)
                .and_then(|f| s.checked_add(f))
                .filter(|t| t.unsigned_abs() < 1u128 << 127)
            {
                Some(t) => *s = t,
                None => ok = false,
            }
        }
        ok
    }

    /// Adds another pixel's sum (merging parts); `false` on overflow.
    #[must_use]
    pub fn merge(&mut self, o: &PixelSum) -> bool {
        let mut ok = true;
        for (s, t) in self.0.iter_mut().zip(o.0) {
            match s.checked_add(t) {
                Some(v) => *s = v,
                None => ok = false,
            }
        }
        ok
    }

    /// The mean of `n` samples.
    pub fn mean(&self, n: u32) -> Vec3 {
        Vec3::new(mean(self.0[0], n), mean(self.0[1], n), mean(self.0[2], n))
    }

    /// The four little-endian u32 limbs of each channel (the GPU's and the
    /// partial EXR's layout).
    pub fn limbs(&self) -> [u32; 12] {
        let mut out = [0u32; 12];
        for (c, s) in self.0.iter().enumerate() {
            let u = *s as u128;
            for l in 0..4 {
                out[c * 4 + l] = (u >> (32 * l)) as u32;
            }
        }
        out
    }

    /// The inverse of [`PixelSum::limbs`].
    pub fn from_limbs(w: &[u32]) -> PixelSum {
        let mut s = [0i128; 3];
        for (c, v) in s.iter_mut().enumerate() {
            let mut u = 0u128;
            for l in 0..4 {
                u |= (w[c * 4 + l] as u128) << (32 * l);
            }
            *v = u as i128;
        }
        PixelSum(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fixed-point value of every f32 class: exact above 2^-41,
    /// truncated toward zero below, `None` past the range.
    #[test]
    fn conversion_is_exact_where_it_claims() {
        let one = 1i128 << 64;
        assert_eq!(to_fixed(1.0), Some(one));
        assert_eq!(to_fixed(-1.5), Some(-(one + one / 2)));
        assert_eq!(to_fixed(0.0), Some(0));
        assert_eq!(to_fixed(-0.0), Some(0));
        // 2^-64 is the last bit; half of it truncates to 0 (either sign).
        assert_eq!(to_fixed(2f32.powi(-64)), Some(1));
        assert_eq!(to_fixed(2f32.powi(-65)), Some(0));
        assert_eq!(to_fixed(-2f32.powi(-65)), Some(0));
        // 1.5 · 2^-64 truncates to 1; subnormals to 0.
        assert_eq!(to_fixed(1.5 * 2f32.powi(-64)), Some(1));
        assert_eq!(to_fixed(f32::from_bits(1)), Some(0));
        // Every f32 from 2^-41 converts exactly: back to the same float.
        for v in [
            2f32.powi(-41),
            0.1,
            1.0 / 3.0,
            12345.678,
            1e18,
            f32::from_bits(0x5EFF_FFFF),
        ] {
            let f = to_fixed(v).unwrap();
            assert_eq!((f as f64 / 2f64.powi(64)) as f32, v);
        }
        // The largest f32 below 2^63 fits; 2^63, inf and NaN do not.
        assert!(to_fixed(f32::from_bits(0x5EFF_FFFF)).is_some());
        assert_eq!(to_fixed(2f32.powi(63)), None);
        assert_eq!(to_fixed(f32::INFINITY), None);
        assert_eq!(to_fixed(f32::NAN), None);
    }

    /// Any grouping of the same samples sums to the same bits (the
    /// property shards rely on), unlike f32 summation.
    #[test]
    fn sums_do_not_depend_on_grouping() {
        let samples: Vec<Vec3> = (0..1000)
            .map(|i| {
                let x = crate::rng::to_unit_float(crate::rng::pcg_hash(i));
                Vec3::new(x, x * 1e6, x * 1e-9)
            })
            .collect();
        let sum = |range: &[Vec3]| {
            let mut s = PixelSum::default();
            for &v in range {
                assert!(s.add(v));
            }
            s
        };
        let whole = sum(&samples);
        for split in [1, 333, 500, 999] {
            let mut a = sum(&samples[..split]);
            assert!(a.merge(&sum(&samples[split..])));
            assert_eq!(a, whole, "split at {split}");
        }
        // f32 addition in two groups differs from one pass (why this
        // module exists).
        let f = |r: &[Vec3]| r.iter().fold(Vec3::ZERO, |a, &b| a + b);
        let grouped = f(&samples[..333]) + f(&samples[333..]);
        assert_ne!(grouped, f(&samples));
        assert_eq!(PixelSum::from_limbs(&whole.limbs()), whole);
        assert_eq!(PixelSum(whole.0.map(|c| -c)).limbs().len(), 12);
        let neg = PixelSum(whole.0.map(|c| -c));
        assert_eq!(PixelSum::from_limbs(&neg.limbs()), neg);
    }

    /// A sum that would leave i128 (in fixed point: reach 2^63) is refused.
    #[test]
    fn overflow_is_reported() {
        let big = f32::from_bits(0x5EFF_FFFF); // just below 2^63
        let mut s = PixelSum::default();
        assert!(s.add(Vec3::splat(big)));
        assert!(!s.add(Vec3::splat(big)));
        let mut t = PixelSum::default();
        assert!(!t.add(Vec3::new(1.0, f32::NAN, 1.0)));
        assert_eq!(t.mean(1), Vec3::new(1.0, 0.0, 1.0));
    }
}
