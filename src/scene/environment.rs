//! The environment map (`[environment] map = "sky.hdr"`): an
//! equirectangular image of the radiance arriving from every direction,
//! and its importance-sampling distribution.
//!
//! Decisions:
//! - **Mapping.** A world direction `d` is first turned by `-rotate` about
//!   +Y (so the map turns by `+rotate`); then `φ = atan2(x, −z)`,
//!   `u = ½ + φ/2π`, `θ = acos(y)`, `v = θ/π`: +Y is the top row, −Z the
//!   centre of the image, +X three quarters across.
//! - **Lookup.** Piecewise constant (the texel `d` falls in, no filtering),
//!   so the sampling density over the image, `(u, v)`, is exactly
//!   proportional to each texel's channel mean times the `sin θ` of its
//!   row centre (in solid angle: that over the direction's own `sin θ`),
//!   and the two renderers (`shaders/environment.wgsl` is the twin)
//!   compute the same texel from the same floor.
//! - **Radiance.** Linear, as the file stores it (Radiance HDR and OpenEXR
//!   are linear; an 8-bit PNG or JPEG is decoded from sRGB), times
//!   `strength`. Negative (−inf included) and NaN values are 0 with a
//!   warning; +inf is refused. The decoder's 1 GiB allocation limit is the
//!   effective size limit (a float RGBA map of about 8192 × 8192).
//! - **Sampling.** pbrt's 2-D piecewise-constant distribution: a marginal
//!   CDF over rows (row weight = the sum of its texels' channel mean ×
//!   `sin θ` of the row centre), a conditional CDF per row; a row and a
//!   column are chosen by two numbers, which are then reused for the
//!   position inside the texel. Solid-angle density at `d`:
//!   `p_row · p_column · W · H / (2π² sin θ)`.

use super::texture::decode_file;
use crate::math::Vec3;
use std::f32::consts::PI;
use std::path::Path;

/// Largest width or height of an environment map.
pub const MAX_ENVIRONMENT_SIDE: u32 = 16384;

/// The largest f32 below 1: in-texel offsets stay inside their texel.
pub const ONE_MINUS_EPSILON: f32 = 1.0 - f32::EPSILON / 2.0;

/// An equirectangular environment map with its sampling distribution.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvironmentMap {
    /// The file it came from (for messages and the shard identity).
    pub name: String,
    pub width: u32,
    pub height: u32,
    /// Linear radiance × strength, row-major, top row (+Y) first.
    pub texels: Vec<Vec3>,
    /// `cos` and `sin` of the rotation about +Y.
    pub rotation: (f32, f32),
    /// Per row, the inclusive CDF of its texels' weights (normalized to end
    /// at 1; all 0 for a black row): `width · height` entries.
    pub conditional: Vec<f32>,
    /// The inclusive CDF of the rows' weights (normalized to end at 1; all
    /// 0 for a black map): `height` entries.
    pub marginal: Vec<f32>,
}

/// Step `i` of an inclusive CDF (its probability).
#[inline]
fn step(cdf: &[f32], i: usize) -> f32 {
    cdf[i] - if i > 0 { cdf[i - 1] } else { 0.0 }
}

/// The entry of inclusive CDF `cdf` for uniform `u` (the first whose value
/// exceeds `u` times the last, as `LightSampler::pick`), its probability
/// and `u` remapped to `[0, 1)` inside that entry; `None` when every entry
/// is 0.
fn pick(cdf: &[f32], u: f32) -> Option<(usize, f32, f32)> {
    let last = *cdf.last()?;
    if last <= 0.0 {
        return None;
    }
    let x = u * last;
    let i = cdf.partition_point(|&c| c <= x).min(cdf.len() - 1);
    let p = step(cdf, i);
    if p <= 0.0 {
        return None;
    }
    let lo = if i > 0 { cdf[i - 1] } else { 0.0 };
    Some((i, p, ((x - lo) / p).clamp(0.0, ONE_MINUS_EPSILON)))
}

/// An inclusive CDF of `w` normalized to end at 1 (f64 sums: a large map
/// summed in f32 would lose its dim texels); all 0 when `w` sums to 0.
fn cdf_of(w: &[f64]) -> Vec<f32> {
    let total: f64 = w.iter().sum();
    let mut acc = 0.0;
    w.iter()
        .map(|&x| {
            acc += x;
            if total > 0.0 { (acc / total) as f32 } else { 0.0 }
        })
        .collect()
}

impl EnvironmentMap {
    /// Reads `path` (anything the image crate decodes: Radiance HDR,
    /// OpenEXR, PNG, JPEG) and builds the map; warnings for values it had
    /// to change.
    pub fn load(path: &Path, strength: f32, rotate_deg: f32) -> Result<(EnvironmentMap, Vec<String>), String> {
        let img = decode_file(path)?;
        let (w, h) = (img.width(), img.height());
        if w == 0 || h == 0 {
            return Err("the image is empty".into());
        }
        if w > MAX_ENVIRONMENT_SIDE || h > MAX_ENVIRONMENT_SIDE {
            return Err(format!("{w}×{h} is larger than {MAX_ENVIRONMENT_SIDE} on a side"));
        }
        let float = matches!(
            img,
            image::DynamicImage::ImageRgb32F(_) | image::DynamicImage::ImageRgba32F(_)
        );
        let rgb = img.to_rgb32f();
        let mut warnings = Vec::new();
        let mut bad = 0usize;
        let mut texels = Vec::with_capacity(w as usize * h as usize);
        for p in rgb.pixels() {
            let mut c = [0.0f32; 3];
            for (o, &v) in c.iter_mut().zip(&p.0) {
                if v.is_infinite() && v > 0.0 {
                    return Err("it holds an infinite radiance".into());
                }
                // 8-bit files are sRGB-encoded; `to_rgb32f` scales only.
                let lin = if float {
                    v
                } else {
                    super::texture::srgb_to_linear(v as f64) as f32
                };
                if lin.is_nan() || lin < 0.0 {
                    bad += 1;
                } else {
                    *o = lin * strength;
                }
            }
            texels.push(Vec3::from(c));
        }
        if bad > 0 {
            warnings.push(format!("{bad} negative or NaN channel value(s) read as 0"));
        }
        let map = EnvironmentMap::from_texels(path.display().to_string(), w, h, texels, rotate_deg)?;
        Ok((map, warnings))
    }

    /// The map of `texels` (linear radiance, row-major, top row first).
    pub fn from_texels(
        name: String,
        width: u32,
        height: u32,
        texels: Vec<Vec3>,
        rotate_deg: f32,
    ) -> Result<EnvironmentMap, String> {
        if texels.len() != width as usize * height as usize || width == 0 || height == 0 {
            return Err(format!("{} texels for {width}×{height}", texels.len()));
        }
        // The kernel's u32 texel indices (and the decoder's limits) rely on it.
        if width > MAX_ENVIRONMENT_SIDE || height > MAX_ENVIRONMENT_SIDE {
            return Err(format!(
                "{width}×{height} is larger than {MAX_ENVIRONMENT_SIDE} on a side"
            ));
        }
        if texels.iter().any(|t| !t.is_finite() || t.min_element() < 0.0) {
            return Err("radiance values must be finite and not negative".into());
        }
        let (w, h) = (width as usize, height as usize);
        let mut conditional = Vec::with_capacity(w * h);
        let mut rows = Vec::with_capacity(h);
        for y in 0..h {
            let sin = ((y as f64 + 0.5) / h as f64 * std::f64::consts::PI).sin();
            let row: Vec<f64> = texels[y * w..(y + 1) * w]
                .iter()
                .map(|t| (t.x as f64 + t.y as f64 + t.z as f64) / 3.0 * sin)
                .collect();
            rows.push(row.iter().sum::<f64>());
            conditional.extend(cdf_of(&row));
        }
        let r = rotate_deg.to_radians();
        Ok(EnvironmentMap {
            name,
            width,
            height,
            texels,
            rotation: (r.cos(), r.sin()),
            conditional,
            marginal: cdf_of(&rows),
        })
    }

    /// `d` (world) in the map's frame: turned by `-rotate` about +Y.
    #[inline]
    fn to_map(&self, d: Vec3) -> Vec3 {
        let (c, s) = self.rotation;
        Vec3::new(d.x * c - d.z * s, d.y, d.x * s + d.z * c)
    }

    /// The texel of unit direction `d` (world), and `sin θ` in the map.
    #[inline]
    fn texel_of(&self, d: Vec3) -> (usize, usize, f32) {
        let m = self.to_map(d);
        let y = m.y.clamp(-1.0, 1.0);
        let u = 0.5 + m.x.atan2(-m.z) * (0.5 / PI);
        let v = y.acos() * (1.0 / PI);
        let col = ((u * self.width as f32) as u32).min(self.width - 1) as usize;
        let row = ((v * self.height as f32) as u32).min(self.height - 1) as usize;
        // sin θ from the other two components: accurate near the poles,
        // where 1 − y² rounds to 0 within 3e-4 rad.
        (col, row, (m.x * m.x + m.z * m.z).sqrt())
    }

    /// Radiance arriving from unit direction `d` (world).
    pub fn radiance(&self, d: Vec3) -> Vec3 {
        let (x, y, _) = self.texel_of(d);
        self.texels[y * self.width as usize + x]
    }

    /// Next events' solid-angle density of direction `d` (0 where the map
    /// is black).
    pub fn pdf(&self, d: Vec3) -> f32 {
        let (x, y, sin) = self.texel_of(d);
        self.texel_pdf(x, y, sin)
    }

    fn texel_pdf(&self, x: usize, y: usize, sin: f32) -> f32 {
        let w = self.width as usize;
        let p = step(&self.marginal, y) * step(&self.conditional[y * w..(y + 1) * w], x);
        if p <= 0.0 || sin <= 0.0 {
            return 0.0;
        }
        p * (self.width as f32 * self.height as f32) / (2.0 * PI * PI * sin)
    }

    /// A direction (world) for uniform `u1, u2`, drawn in proportion to
    /// radiance × `sin θ`, with its radiance and solid-angle density;
    /// `None` for a black map.
    pub fn sample(&self, u1: f32, u2: f32) -> Option<(Vec3, Vec3, f32)> {
        let w = self.width as usize;
        let (y, _, dv) = pick(&self.marginal, u1)?;
        let (x, _, du) = pick(&self.conditional[y * w..(y + 1) * w], u2)?;
        let u = (x as f32 + du) / self.width as f32;
        let v = (y as f32 + dv) / self.height as f32;
        let theta = v * PI;
        let phi = (u - 0.5) * (2.0 * PI);
        let (sin_t, cos_t) = (theta.sin(), theta.cos());
        let m = Vec3::new(sin_t * phi.sin(), cos_t, -sin_t * phi.cos());
        // Back to the world: turned by +rotate.
        let (c, s) = self.rotation;
        let d = Vec3::new(m.x * c + m.z * s, m.y, -m.x * s + m.z * c);
        // The density and radiance of the texel the direction lands in
        // (the chosen one but where rounding crosses a border).
        let pdf = self.pdf(d);
        (pdf > 0.0).then(|| (d, self.radiance(d), pdf))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(w: u32, h: u32, f: impl Fn(u32, u32) -> Vec3) -> EnvironmentMap {
        let texels = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .map(|(x, y)| f(x, y))
            .collect();
        EnvironmentMap::from_texels("test".into(), w, h, texels, 0.0).unwrap()
    }

    /// The mapping's axes: +Y is the top row, −Z the image centre, +X three
    /// quarters across, +Z the left and right edges.
    #[test]
    fn directions_land_in_their_texels() {
        let m = map(8, 4, |x, y| Vec3::new(x as f32, y as f32, 0.0));
        assert_eq!(m.radiance(Vec3::Y).y, 0.0);
        assert_eq!(m.radiance(-Vec3::Y).y, 3.0);
        assert_eq!(m.radiance(Vec3::new(0.01, 0.0, -1.0)).x, 4.0);
        assert_eq!(m.radiance(Vec3::X).x, 6.0);
        assert_eq!(m.radiance(Vec3::new(0.01, 0.0, 1.0)).x, 7.0);
        assert_eq!(m.radiance(Vec3::new(-0.01, 0.0, 1.0)).x, 0.0);
        // The map turns by +rotate about +Y (right-handed): at 90° what it
        // showed at +X appears at −Z.
        let r = EnvironmentMap::from_texels("r".into(), 8, 4, m.texels.clone(), 90.0).unwrap();
        assert_eq!(r.radiance(-Vec3::Z), m.radiance(Vec3::X));
        assert_eq!(
            r.radiance(Vec3::new(1.0, 0.0, 0.1)),
            m.radiance(Vec3::new(-0.1, 0.0, 1.0))
        );
    }

    /// The density integrates to 1 over the sphere, and sampled directions
    /// follow it: a histogram of 200k samples over the texels matches the
    /// texels' probabilities.
    #[test]
    fn sampling_follows_the_density() {
        let m = map(16, 8, |x, y| {
            Vec3::splat(if (x, y) == (3, 2) { 1000.0 } else { 1.0 + x as f32 })
        });
        // ∫ pdf dω by a fine midpoint rule in (θ, φ).
        let (nt, np) = (400, 800);
        let mut total = 0.0f64;
        for i in 0..nt {
            for j in 0..np {
                let t = (i as f64 + 0.5) / nt as f64 * std::f64::consts::PI;
                let p = (j as f64 + 0.5) / np as f64 * 2.0 * std::f64::consts::PI;
                let d = Vec3::new((t.sin() * p.sin()) as f32, t.cos() as f32, (-t.sin() * p.cos()) as f32);
                total += m.pdf(d) as f64
                    * t.sin()
                    * (std::f64::consts::PI / nt as f64)
                    * (2.0 * std::f64::consts::PI / np as f64);
            }
        }
        assert!((total - 1.0).abs() < 2e-3, "∫ pdf = {total}");
        let mut hist = vec![0usize; 16 * 8];
        let n = 200_000;
        let mut s = crate::rng::SampleStream::new(1, 2, 3);
        for _ in 0..n {
            let (u1, u2) = s.next_2d();
            // `None` only exactly at a pole (density 0 there for both
            // strategies, so dropping it is exact).
            let (d, l, pdf) = m.sample(u1, u2).expect("a lit map");
            assert!(pdf > 0.0 && l == m.radiance(d));
            let (x, y, _) = m.texel_of(d);
            hist[y * 16 + x] += 1;
        }
        for y in 0..8 {
            for x in 0..16 {
                let p = (step(&m.marginal, y) * step(&m.conditional[y * 16..(y + 1) * 16], x)) as f64;
                let got = hist[y * 16 + x] as f64 / n as f64;
                let sd = (p * (1.0 - p) / n as f64).sqrt();
                assert!((got - p).abs() < 5.0 * sd + 1e-6, "texel ({x}, {y}): {got} vs {p}");
            }
        }
    }

    #[test]
    fn empty_and_oversized_maps_are_refused() {
        assert!(EnvironmentMap::from_texels("e".into(), 4, 0, Vec::new(), 0.0).is_err());
        assert!(EnvironmentMap::from_texels("e".into(), 0, 4, Vec::new(), 0.0).is_err());
        assert!(EnvironmentMap::from_texels("e".into(), 2, 2, vec![Vec3::ONE; 3], 0.0).is_err());
        assert!(EnvironmentMap::from_texels("e".into(), 1, 1, vec![Vec3::splat(-1.0)], 0.0).is_err());
    }

    #[test]
    fn a_black_map_has_no_samples() {
        let m = map(4, 2, |_, _| Vec3::ZERO);
        assert!(m.sample(0.3, 0.7).is_none());
        assert_eq!(m.pdf(Vec3::Y), 0.0);
    }
}
