//! The xorshift generator of the ray tests (`tests/packets.rs`,
//! `tests/triangle_f32.rs`): reproducible points and directions, no
//! dependency.

use kdray::math::Vec3;

pub struct Rng(pub u64);

impl Rng {
    /// Uniform in `[0, 1)` (24 bits).
    pub fn f(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 40) as u32) as f32 / (1u32 << 24) as f32
    }

    /// Uniform in the unit cube.
    pub fn v(&mut self) -> Vec3 {
        Vec3::new(self.f(), self.f(), self.f())
    }

    /// A uniform unit direction (rejection from the ball).
    pub fn dir(&mut self) -> Vec3 {
        loop {
            let d = 2.0 * self.v() - Vec3::ONE;
            if d.length_squared() > 1e-4 && d.length_squared() <= 1.0 {
                return d.normalize();
            }
        }
    }
}
