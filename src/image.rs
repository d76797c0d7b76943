//! Linear-radiance images: the common output type of both renderers, and
//! PNG/EXR reading and writing.

use crate::math::Vec3;
use anyhow::{Context, Result, bail};
use std::path::Path;

/// A linear RGB image, row-major from the top-left pixel.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<Vec3>,
}

impl Image {
    pub fn new(width: u32, height: u32) -> Self {
        Image {
            width,
            height,
            pixels: vec![Vec3::ZERO; width as usize * height as usize],
        }
    }

    pub fn get(&self, x: u32, y: u32) -> Vec3 {
        self.pixels[(y * self.width + x) as usize]
    }

    /// Number of pixels with a NaN or infinite channel (checked on the linear
    /// values, before any tone mapping hides them).
    pub fn non_finite_count(&self) -> usize {
        self.pixels.iter().filter(|p| !p.is_finite()).count()
    }

    /// Mean of all pixels.
    pub fn mean(&self) -> Vec3 {
        let sum = self.pixels.iter().fold(glam::DVec3::ZERO, |s, p| s + p.as_dvec3());
        (sum / self.pixels.len().max(1) as f64).as_vec3()
    }

    /// 8-bit sRGB bytes (RGB), clamping each channel to `[0, 1]` first.
    pub fn to_srgb8(&self) -> Vec<u8> {
        self.pixels
            .iter()
            .flat_map(|p| [p.x, p.y, p.z].map(linear_to_srgb8))
            .collect()
    }

    /// Writes PNG (sRGB, clamped) or OpenEXR (linear f32) by the extension of
    /// `path`. The file is written to a temporary sibling and renamed into
    /// place, so a failed write never leaves a truncated file or destroys an
    /// existing one. (`kdray render` writes its PNGs through a tone map
    /// instead: [`crate::tonemap::ToneMap::save`].)
    ///
    /// Fails (without touching the disk) on an image whose pixel buffer does
    /// not match its size.
    pub fn save(&self, path: &Path) -> Result<()> {
        self.save_with(path, None)
    }

    /// Writes `rgb` (8-bit sRGB RGB bytes of this image's size, e.g. a tone
    /// mapped rendering of it) as the PNG `path`, atomically as
    /// [`Image::save`]; fails on a path that does not end in `.png`.
    pub fn save_srgb8(&self, path: &Path, rgb: &[u8]) -> Result<()> {
        self.save_with(path, Some(rgb))
    }

    fn save_with(&self, path: &Path, srgb8: Option<&[u8]>) -> Result<()> {
        if self.pixels.len() as u64 != self.width as u64 * self.height as u64 || self.width == 0 || self.height == 0 {
            bail!(
                "{}: cannot write a {}×{} image with {} pixels",
                path.display(),
                self.width,
                self.height,
                self.pixels.len()
            );
        }
        if srgb8.is_some_and(|b| b.len() != self.pixels.len() * 3) {
            bail!("{}: the 8-bit image does not match the image's size", path.display());
        }
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        let tmp = temp_sibling(path);
        let result = match (ext.as_deref(), srgb8) {
            (Some("png"), bytes) => image::save_buffer_with_format(
                &tmp,
                bytes.unwrap_or(&self.to_srgb8()),
                self.width,
                self.height,
                image::ExtendedColorType::Rgb8,
                image::ImageFormat::Png,
            ),
            (Some("exr"), None) => {
                let data: Vec<f32> = self.pixels.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
                match image::Rgb32FImage::from_raw(self.width, self.height, data) {
                    Some(buf) => buf.save_with_format(&tmp, image::ImageFormat::OpenExr),
                    None => bail!("{}: image buffer does not match its size", path.display()),
                }
            }
            (_, Some(_)) => bail!("{}: 8-bit output is written as .png", path.display()),
            _ => bail!("{}: unsupported output format (use .png or .exr)", path.display()),
        };
        if let Err(e) = result {
            let _ = std::fs::remove_file(&tmp);
            return Err(e).with_context(|| format!("{}: cannot write image", path.display()));
        }
        std::fs::rename(&tmp, path).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            anyhow::Error::new(e).context(format!("{}: cannot move {} into place", path.display(), tmp.display()))
        })
    }

    /// Reads a PNG (decoded from sRGB to linear) or an EXR (linear).
    pub fn load(path: &Path) -> Result<Image> {
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        if !matches!(ext.as_deref(), Some("png" | "exr")) {
            anyhow::bail!("{}: not an image kdray reads (use .png or .exr)", path.display());
        }
        check_input_file(path, "image")?;
        let img = image::open(path).with_context(|| format!("{}: cannot read image", path.display()))?;
        let is_exr = ext.as_deref() == Some("exr");
        let (width, height) = (img.width(), img.height());
        let pixels = if is_exr {
            img.to_rgb32f().pixels().map(|p| Vec3::new(p[0], p[1], p[2])).collect()
        } else {
            img.to_rgb8()
                .pixels()
                .map(|p| Vec3::new(srgb8_to_linear(p[0]), srgb8_to_linear(p[1]), srgb8_to_linear(p[2])))
                .collect()
        };
        Ok(Image { width, height, pixels })
    }
}

fn temp_sibling(path: &Path) -> std::path::PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    // Keep the extension last so the encoder is chosen by it.
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.tmp.{ext}", std::process::id()))
}

/// The sRGB transfer function (IEC 61966-2-1) on a clamped linear value.
pub fn linear_to_srgb(c: f32) -> f32 {
    let c = if c.is_nan() { 0.0 } else { c.clamp(0.0, 1.0) };
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

fn linear_to_srgb8(c: f32) -> u8 {
    (linear_to_srgb(c) * 255.0 + 0.5) as u8
}

/// Inverse of [`linear_to_srgb`] for 8-bit values.
pub fn srgb8_to_linear(v: u8) -> f32 {
    let c = v as f32 / 255.0;
    if c <= 0.040_45 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Fails, naming `path`, unless it is an existing regular file: not found,
/// a directory, or a FIFO or device (whose read could block forever).
/// `what` names the file's role in the message.
pub fn check_input_file(path: &Path, what: &str) -> Result<()> {
    let meta = std::fs::metadata(path).with_context(|| format!("{}: cannot read the {what}", path.display()))?;
    if meta.is_dir() {
        anyhow::bail!("{}: cannot read the {what}: it is a directory", path.display());
    }
    if !meta.is_file() {
        anyhow::bail!(
            "{}: cannot read the {what}: it is not a regular file (a FIFO, device or socket)",
            path.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_round_trips_every_byte() {
        for v in 0..=255u8 {
            assert_eq!(linear_to_srgb8(srgb8_to_linear(v)), v);
        }
    }

    #[test]
    fn png_and_exr_round_trip_atomically() {
        let dir = std::env::temp_dir().join(format!("kdray-img-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut img = Image::new(4, 3);
        for (i, p) in img.pixels.iter_mut().enumerate() {
            *p = Vec3::new(i as f32 / 12.0, 0.5, 2.0);
        }
        let exr = dir.join("a.exr");
        img.save(&exr).unwrap();
        assert_eq!(Image::load(&exr).unwrap(), img);
        let png = dir.join("a.png");
        img.save(&png).unwrap();
        let back = Image::load(&png).unwrap();
        assert_eq!(back.get(3, 2).z, 1.0, "clamped");
        assert!((back.get(1, 0).x - 1.0 / 12.0).abs() < 0.01);
        // An unsupported extension fails before touching the disk.
        assert!(img.save(&dir.join("a.bmp")).is_err());
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp."))
            .collect();
        assert!(leftovers.is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
