//! Display transforms for 8-bit output: exposure and a tone curve from
//! linear radiance to sRGB-encoded bytes (PNG files, the viewer's window).
//!
//! Only what a person looks at goes through here. Linear data never does:
//! EXR files, goldens, `kdray diff`, `--reference` and every error metric
//! compare the renderer's linear radiance ([`crate::image::Image`]), and
//! [`Image::save`] keeps writing PNGs with the plain clamp (the library's
//! own PNGs: goldens' actual images, FLIP maps).
//!
//! The curves, all applied after the exposure scale `2^EV` to linear
//! Rec. 709 / sRGB-primaries radiance:
//!
//! - [`ToneCurve::Standard`]: clamp to `[0, 1]` (what kdray wrote before
//!   tone mapping existed, and what Mitsuba 3 writes when it converts a
//!   render to an sRGB PNG).
//! - [`ToneCurve::Agx`]: Troy Sobotka's AgX as Blender 4 ships it (its
//!   default view transform), in the analytic fit three.js uses
//!   (`AgXToneMapping` in three.js r160+ `tonemapping_pars_fragment`, after
//!   Filament's `AgXToneMapper`, after Blender's OCIO config): Rec. 2020
//!   inset matrix, log2 encoding over [−12.47393, 4.026069] EV around
//!   middle grey, the 6th-order polynomial sigmoid fit
//!   (`agxDefaultContrastApprox`), outset matrix, 2.2 power, back to
//!   Rec. 709, clamp. No look (Blender's "None" look).
//! - [`ToneCurve::Aces`]: Krzysztof Narkowicz's fit of the ACES RRT + ODT
//!   ("ACES Filmic Tone Mapping Curve", 2016):
//!   `x (2.51 x + 0.03) / (x (2.43 x + 0.59) + 0.14)` per channel,
//!   clamped; the fit as published, without the 0.6 pre-scale some ports
//!   add (use `--exposure -0.737` for it).
//! - [`ToneCurve::Reinhard`]: Reinhard et al. 2002, "Photographic Tone
//!   Reproduction for Digital Images", eq. 4 (the extended operator with a
//!   white point): `L_d = L (1 + L / L_w²) / (1 + L)` on the Rec. 709
//!   luminance `L`, colour scaled by `L_d / L`, with the fixed white point
//!   [`REINHARD_WHITE`] (after exposure), then clamped.
//!
//! Every curve's output is linear display light in `[0, 1]`, encoded with
//! the sRGB transfer function ([`crate::image::linear_to_srgb`]) into bytes.

use crate::image::{Image, linear_to_srgb};
use crate::math::Vec3;
use anyhow::{Result, bail};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The luminance (after exposure) that [`ToneCurve::Reinhard`] maps to
/// white: 4, two stops above a diffuse white of 1.
pub const REINHARD_WHITE: f32 = 4.0;

/// A tone curve (`--tonemap`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ToneCurve {
    /// Clamp to `[0, 1]`.
    Standard,
    /// Blender's AgX (three.js's fit); the default, as in Blender 4.
    #[default]
    Agx,
    /// Narkowicz's ACES fit.
    Aces,
    /// Extended Reinhard with white point [`REINHARD_WHITE`].
    Reinhard,
}

impl ToneCurve {
    /// Every curve, with [`ToneCurve::name`] the command line's spelling.
    pub const ALL: [ToneCurve; 4] = [
        ToneCurve::Standard,
        ToneCurve::Agx,
        ToneCurve::Aces,
        ToneCurve::Reinhard,
    ];

    pub fn name(self) -> &'static str {
        match self {
            ToneCurve::Standard => "standard",
            ToneCurve::Agx => "agx",
            ToneCurve::Aces => "aces",
            ToneCurve::Reinhard => "reinhard",
        }
    }

    /// The curve at linear `c` (exposure already applied): linear display
    /// light in `[0, 1]`. A non-finite channel maps to 0 (as
    /// [`linear_to_srgb`] does), so a NaN pixel shows black, not garbage;
    /// `render` warns about such pixels from the linear image.
    pub fn apply(self, c: Vec3) -> Vec3 {
        let c = Vec3::new(finite_or_zero(c.x), finite_or_zero(c.y), finite_or_zero(c.z));
        let out = match self {
            ToneCurve::Standard => c,
            ToneCurve::Agx => agx(c),
            ToneCurve::Aces => {
                let f = |x: f32| {
                    let x = x.max(0.0);
                    (x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14)
                };
                Vec3::new(f(c.x), f(c.y), f(c.z))
            }
            ToneCurve::Reinhard => {
                let l = luminance(c);
                if l > 0.0 {
                    let ld = l * (1.0 + l / (REINHARD_WHITE * REINHARD_WHITE)) / (1.0 + l);
                    c * (ld / l)
                } else {
                    Vec3::ZERO
                }
            }
        };
        out.clamp(Vec3::ZERO, Vec3::ONE)
    }
}

fn finite_or_zero(x: f32) -> f32 {
    if x.is_finite() { x } else { 0.0 }
}

/// Rec. 709 luminance of linear RGB.
pub fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// `m · v` for a matrix given as its three columns (GLSL's `mat3(c0, c1,
/// c2)`, how three.js writes them).
fn mul_cols(cols: [[f32; 3]; 3], v: Vec3) -> Vec3 {
    Vec3::from(cols[0]) * v.x + Vec3::from(cols[1]) * v.y + Vec3::from(cols[2]) * v.z
}

/// three.js `AgXToneMapping` (exposure 1): linear sRGB in, linear sRGB out.
/// The matrices are written with the source's digits (rounded to f32).
#[allow(clippy::excessive_precision)]
fn agx(c: Vec3) -> Vec3 {
    const SRGB_TO_REC2020: [[f32; 3]; 3] = [
        [0.6274, 0.0691, 0.0164],
        [0.3293, 0.9195, 0.0880],
        [0.0433, 0.0113, 0.8956],
    ];
    const REC2020_TO_SRGB: [[f32; 3]; 3] = [
        [1.6605, -0.1246, -0.0182],
        [-0.5876, 1.1329, -0.1006],
        [-0.0728, -0.0083, 1.1187],
    ];
    const INSET: [[f32; 3]; 3] = [
        [0.856627153315983, 0.137318972929847, 0.11189821299995],
        [0.0951212405381588, 0.761241990602591, 0.0767994186031903],
        [0.0482516061458583, 0.101439036467562, 0.811302368396859],
    ];
    const OUTSET: [[f32; 3]; 3] = [
        [1.1271005818144368, -0.1413297634984383, -0.14132976349843826],
        [-0.11060664309660323, 1.157823702216272, -0.11060664309660294],
        [-0.016493938717834573, -0.016493938717834257, 1.2519364065950405],
    ];
    // log2(2^-10 · 0.18) and log2(2^6.5 · 0.18).
    const MIN_EV: f32 = -12.47393;
    const MAX_EV: f32 = 4.026069;
    let v = mul_cols(INSET, mul_cols(SRGB_TO_REC2020, c));
    let encode = |x: f32| ((x.max(1e-10).log2() - MIN_EV) / (MAX_EV - MIN_EV)).clamp(0.0, 1.0);
    let sigmoid = |x: f32| {
        let x2 = x * x;
        let x4 = x2 * x2;
        15.5 * x4 * x2 - 40.14 * x4 * x + 31.96 * x4 - 6.868 * x2 * x + 0.4298 * x2 + 0.1191 * x - 0.00232
    };
    let v = Vec3::new(sigmoid(encode(v.x)), sigmoid(encode(v.y)), sigmoid(encode(v.z)));
    let v = mul_cols(OUTSET, v);
    let v = Vec3::new(v.x.max(0.0).powf(2.2), v.y.max(0.0).powf(2.2), v.z.max(0.0).powf(2.2));
    mul_cols(REC2020_TO_SRGB, v)
}

/// Exposure and curve: what turns linear radiance into what a display shows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ToneMap {
    /// Stops: radiance is multiplied by `2^exposure` before the curve.
    pub exposure: f32,
    pub curve: ToneCurve,
}

impl ToneMap {
    /// The plain clamp at exposure 0: what [`Image::to_srgb8`] writes.
    pub const STANDARD: ToneMap = ToneMap {
        exposure: 0.0,
        curve: ToneCurve::Standard,
    };

    /// Linear display light in `[0, 1]` for linear radiance `c`.
    pub fn display(&self, c: Vec3) -> Vec3 {
        self.curve.apply(c * self.exposure.exp2())
    }

    /// The sRGB-encoded byte of each channel of `c`.
    pub fn srgb8(&self, c: Vec3) -> [u8; 3] {
        let d = self.display(c);
        [d.x, d.y, d.z].map(|v| (linear_to_srgb(v) * 255.0 + 0.5) as u8)
    }

    /// `image` as 8-bit sRGB RGB bytes, row-major.
    pub fn to_srgb8(&self, image: &Image) -> Vec<u8> {
        image.pixels.iter().flat_map(|&p| self.srgb8(p)).collect()
    }

    /// Writes `image` to `path`: a PNG through this tone map, an EXR as the
    /// linear radiance it is ([`Image::save`]; no exposure, no curve).
    pub fn save(&self, image: &Image, path: &Path) -> Result<()> {
        let png = path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("png"));
        if !png {
            return image.save(path);
        }
        image.save_srgb8(path, &self.to_srgb8(image))
    }
}

/// `--exposure`: a finite number of stops within ±64 (2^±64 keeps every
/// f32 radiance finite or zero, and no display needs more).
pub fn parse_exposure(s: &str) -> Result<f32> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && v.abs() <= 64.0 => Ok(v),
        Ok(v) => bail!("--exposure {v} is out of range (-64 to 64 stops)"),
        Err(_) => bail!("`{s}` is not a number of stops"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each curve is non-decreasing in radiance along grey, channel by
    /// channel, from 0 to 1e4 (log steps); standard, ACES and Reinhard also
    /// along each primary and an orange. AgX is checked there on the
    /// luminance only, within 1e-4: the published fit's channels cross-talk
    /// through its outset matrix, so along a saturated primary a channel
    /// falls by up to 1.1e-3 while another saturates, and along pure green
    /// the luminance by 3.5e-5 (measured in float64 with
    /// `scripts/tonemap_reference.py`'s `agx`: the formula's, not this
    /// code's). Exposure +1 is the same as twice the radiance.
    #[test]
    fn curves_are_monotonic_and_exposure_is_a_power_of_two() {
        for curve in ToneCurve::ALL {
            for dir in [Vec3::ONE, Vec3::X, Vec3::Y, Vec3::Z, Vec3::new(1.0, 0.6, 0.25)] {
                let per_channel = dir == Vec3::ONE || curve != ToneCurve::Agx;
                let mut prev = Vec3::ZERO;
                for i in 0..=600 {
                    let x = if i == 0 {
                        0.0
                    } else {
                        10f32.powf(-6.0 + 10.0 * i as f32 / 600.0)
                    };
                    let y = curve.apply(dir * x);
                    if per_channel {
                        assert!(
                            y.cmpge(prev - Vec3::splat(1e-6)).all(),
                            "{curve:?} {dir} at {x}: {y} after {prev}"
                        );
                    } else {
                        assert!(
                            luminance(y) >= luminance(prev) - 1e-4,
                            "{curve:?} {dir} at {x}: {y} after {prev}"
                        );
                    }
                    assert!(y.cmpge(Vec3::ZERO).all() && y.cmple(Vec3::ONE).all());
                    prev = y;
                }
            }
            let c = Vec3::new(0.3, 0.07, 1.9);
            for ev in [-3.0f32, -1.0, 1.0, 2.5] {
                let a = ToneMap { exposure: ev, curve }.display(c);
                let b = ToneMap { exposure: 0.0, curve }.display(c * ev.exp2());
                assert!((a - b).abs().max_element() < 1e-6, "{curve:?} {ev}: {a} vs {b}");
            }
        }
        // Exactly a power of two in linear: the standard curve at +1 EV
        // doubles an unclamped value.
        let t = ToneMap {
            exposure: 1.0,
            curve: ToneCurve::Standard,
        };
        assert_eq!(t.display(Vec3::splat(0.125)), Vec3::splat(0.25));
        // A channel that is not finite reads as 0.
        for curve in ToneCurve::ALL {
            let bad = curve.apply(Vec3::new(f32::NAN, f32::INFINITY, 1.0));
            assert_eq!(bad, curve.apply(Vec3::new(0.0, 0.0, 1.0)), "{curve:?}");
        }
    }

    /// Known input → output values printed by `scripts/tonemap_reference.py`
    /// (the published formulas in float64, written independently of this
    /// module). Tolerance 2e-5: f32 against f64 through a log2, a sixth
    /// power and a 2.2 power (observed at most 6e-6).
    #[test]
    fn curves_match_the_reference_formulas() {
        type Row = ([f32; 3], ToneCurve, [f32; 3]);
        let rows: [Row; 12] = [
            ([0.18; 3], ToneCurve::Agx, [0.214549, 0.214502, 0.214499]),
            ([0.18; 3], ToneCurve::Aces, [0.266899; 3]),
            ([0.18; 3], ToneCurve::Reinhard, [0.154258; 3]),
            ([1.0; 3], ToneCurve::Agx, [0.590229, 0.590136, 0.590102]),
            ([1.0; 3], ToneCurve::Aces, [0.803797; 3]),
            ([1.0; 3], ToneCurve::Reinhard, [0.531250; 3]),
            ([8.0, 5.0, 2.0], ToneCurve::Agx, [0.947133, 0.886612, 0.789399]),
            ([8.0, 5.0, 2.0], ToneCurve::Aces, [1.0, 0.985276, 0.914855]),
            ([8.0, 5.0, 2.0], ToneCurve::Reinhard, [1.0, 1.0, 0.417001]),
            ([0.02, 0.5, 3.0], ToneCurve::Agx, [0.265791, 0.529840, 0.911882]),
            ([0.02, 0.5, 3.0], ToneCurve::Aces, [0.010499, 0.616307, 0.953743]),
            ([16.0; 3], ToneCurve::Agx, [0.995212, 0.995098, 0.995009]),
        ];
        for (input, curve, want) in rows {
            let got = curve.apply(Vec3::from(input));
            let err = (got - Vec3::from(want)).abs().max_element();
            assert!(err < 2e-5, "{curve:?} {input:?}: {got} vs {want:?} (error {err:e})");
        }
        // The orange emitter of issue 32 stays orange under AgX (red > green
        // > blue, not white), where the clamp makes it white-yellow.
        let std = ToneCurve::Standard.apply(Vec3::new(8.0, 5.0, 2.0));
        assert_eq!(std, Vec3::ONE);
    }

    #[test]
    fn exposure_parser_refuses_what_is_not_finite() {
        assert_eq!(parse_exposure("-1.5").unwrap(), -1.5);
        assert!(parse_exposure("inf").is_err());
        assert!(parse_exposure("NaN").is_err());
        assert!(parse_exposure("65").is_err());
        assert!(parse_exposure("two").is_err());
    }
}
