//! Counter-based random numbers, identical on the CPU and in WGSL
//! (`shaders/rng.wgsl`).
//!
//! Every random number is a pure function of `(pixel, sample, dimension,
//! seed)`: no state is carried between pixels, tiles, threads or dispatches,
//! so a render is bit-identical however it is scheduled, and the GPU kernel
//! draws exactly the numbers the CPU reference draws. The hash is the PCG
//! output permutation used as a hash (Jarzynski & Olano, "Hash Functions for
//! GPU Rendering", JCGT 2020), chained once per key word.

/// One round of the PCG-RXS-M-XS hash on 32 bits.
#[inline]
pub fn pcg_hash(v: u32) -> u32 {
    let state = v.wrapping_mul(747_796_405).wrapping_add(2_891_336_453);
    let word = ((state >> ((state >> 28) + 4)) ^ state).wrapping_mul(277_803_737);
    (word >> 22) ^ word
}

/// Hash of the full key. Each word is folded in by xor before the next round
/// so that the four key words cannot cancel each other.
#[inline]
pub fn hash4(pixel: u32, sample: u32, dim: u32, seed: u32) -> u32 {
    pcg_hash(pcg_hash(pcg_hash(pcg_hash(seed) ^ pixel) ^ sample) ^ dim)
}

/// Maps 32 random bits to a float in `[0, 1)` using the top 24 bits, so every
/// value is exactly representable and 1.0 is never returned.
#[inline]
pub fn to_unit_float(bits: u32) -> f32 {
    (bits >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// The random stream of one camera sample: dimensions are handed out in the
/// order the integrator consumes them (see `docs/transport.md`), which the
/// GPU kernel follows exactly.
#[derive(Clone, Debug)]
pub struct SampleStream {
    pixel: u32,
    sample: u32,
    seed: u32,
    dim: u32,
}

impl SampleStream {
    pub fn new(pixel: u32, sample: u32, seed: u32) -> Self {
        SampleStream {
            pixel,
            sample,
            seed,
            dim: 0,
        }
    }

    /// Next uniform number in `[0, 1)`.
    #[inline]
    pub fn next_1d(&mut self) -> f32 {
        let v = to_unit_float(hash4(self.pixel, self.sample, self.dim, self.seed));
        self.dim += 1;
        v
    }

    /// Next two uniform numbers (two consecutive dimensions).
    #[inline]
    pub fn next_2d(&mut self) -> (f32, f32) {
        let a = self.next_1d();
        (a, self.next_1d())
    }

    /// Number of dimensions consumed so far.
    pub fn dimension(&self) -> u32 {
        self.dim
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values_pin_the_hash() {
        // Pinned so that a change to the hash (which would silently break
        // CPU/GPU agreement and every golden image) fails here first.
        assert_eq!(pcg_hash(0), 129_708_002);
        assert_eq!(pcg_hash(1), 2_831_084_092);
    }

    #[test]
    fn unit_floats_are_in_range_and_roughly_uniform() {
        let n = 100_000u32;
        let mut sum = 0.0f64;
        let mut buckets = [0u32; 10];
        for i in 0..n {
            let x = to_unit_float(hash4(i % 317, i / 317, 3, 7));
            assert!((0.0..1.0).contains(&x));
            sum += x as f64;
            buckets[(x * 10.0) as usize] += 1;
        }
        let mean = sum / n as f64;
        assert!((mean - 0.5).abs() < 0.005, "mean {mean}");
        for b in buckets {
            assert!((b as f64 - 10_000.0).abs() < 500.0, "bucket {b}");
        }
    }

    #[test]
    fn stream_is_deterministic_and_keyed() {
        let mut a = SampleStream::new(5, 2, 9);
        let mut b = SampleStream::new(5, 2, 9);
        let mut c = SampleStream::new(5, 3, 9);
        let va: Vec<f32> = (0..8).map(|_| a.next_1d()).collect();
        let vb: Vec<f32> = (0..8).map(|_| b.next_1d()).collect();
        let vc: Vec<f32> = (0..8).map(|_| c.next_1d()).collect();
        assert_eq!(va, vb);
        assert_ne!(va, vc);
        assert_eq!(a.dimension(), 8);
    }
}
