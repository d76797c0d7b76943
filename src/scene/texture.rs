//! Image textures: decoding (the `image` crate: PNG, JPEG, OpenEXR),
//! sRGB → linear conversion, and the bilinear lookup both renderers use.
//!
//! Decisions:
//! - Texels are stored **linear, as 16-bit unsigned normalized** numbers
//!   (`value / 65535`): the sRGB curve is applied once here, in f64, so the
//!   GPU kernel (`shaders/textures.wgsl`) and the CPU renderer read the very
//!   same numbers and neither evaluates `pow`. 16 bits keep the darkest
//!   8-bit sRGB step (linear 3.0e-4) within 2.5 % where 8 linear bits would
//!   band; a texel costs 8 bytes on the GPU (two `u32`), half of `vec4<f32>`.
//! - Filtering is bilinear between texel centres with a wrap mode per axis,
//!   computed with the same operations in the same order on both sides
//!   (subtraction, product, `floor`, power-of-two scaling, each rounded
//!   once). A GPU compiler may fuse a product and a sum into one rounding
//!   (WGSL allows it), so other drivers can differ in the last bits; on
//!   lavapipe the tests see identical images. There is no mip-mapping: a texture seen from far away aliases (more camera
//!   samples average it out).
//! - Texture coordinates are stored in the image's convention: `(0, 0)` is
//!   the top-left corner of the first row. OBJ's `vt` has `v` pointing up
//!   and is flipped by its reader; glTF's already points down.
//! - A texture multiplies its material's base colour (glTF
//!   `baseColorFactor` times `baseColorTexture`; for MTL `map_Kd` times
//!   whatever the MTL mapping made the base colour: `Kd` for diffuse and
//!   glossy, `Ks` or `Kd` for metals, `Tf` or `Kd` for glass; `Kd` is 1
//!   when a `map_Kd` material has none): diffuse and glossy albedo, metal
//!   reflectance, glass tint.
//! - An image's alpha channel is kept ([`Texture::alpha`], linear 16-bit
//!   unorm like the colour, never through the sRGB curve, as glTF says of
//!   alpha) and read only by alpha-tested materials ([`crate::scene::Alpha`]:
//!   glTF's `MASK` and `BLEND`), through the same coordinates, wrap and
//!   bilinear filter as the colour ([`Texture::sample_alpha`]).
//! - A texture file that is missing or cannot be decoded is a warning, and
//!   the material keeps its base colour (what the issue asks and what
//!   other renderers do); a texture past [`MAX_TEXTURE_SIDE`] is one too.
//! - Data textures (glTF's metallic-roughness texture) are decoded
//!   [`Encoding::Linear`]: the 8- or 16-bit values themselves, `k/255`,
//!   no sRGB curve; colour textures (base colour, emission) as sRGB.
//! - A lookup may go through an affine map of the texture coordinates
//!   first ([`UvTransform`], glTF's `KHR_texture_transform`).

use crate::math::Vec3;
use glam::Vec2;
use std::path::Path;

/// Largest width or height of a texture (the decoder refuses larger images
/// before allocating them).
pub const MAX_TEXTURE_SIDE: u32 = 16384;

/// Largest decoder allocation for one texture (an RGBA 16-bit image of
/// 8192² is 512 MiB).
const MAX_DECODE_BYTES: u64 = 1 << 30;

/// One unit of a texel channel: texel value `k` means linear `k · UNORM16`.
/// Written as the f32 product both renderers use (never a division, which
/// GPUs may round differently).
pub const UNORM16: f32 = 1.0 / 65535.0;

/// How texture coordinates outside `[0, 1]` map into the image (glTF's
/// sampler wrap modes; MTL `-clamp on` is [`Wrap::Clamp`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Wrap {
    /// Tile the image (`fract`).
    #[default]
    Repeat,
    /// Extend the edge texels.
    Clamp,
    /// Tile with every other copy mirrored.
    Mirror,
}

impl Wrap {
    /// The number the GPU kernel reads (`TEX_WRAP_*` in the prelude).
    pub fn code(self) -> u32 {
        match self {
            Wrap::Repeat => 0,
            Wrap::Clamp => 1,
            Wrap::Mirror => 2,
        }
    }
}

/// How an 8- or 16-bit image's values are read.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Encoding {
    /// sRGB-encoded colour (base colour and emission textures).
    #[default]
    Srgb,
    /// Linear data: the value `k` of an n-bit channel is `k / (2^n − 1)`
    /// (glTF's metallic-roughness texture).
    Linear,
    /// A tangent-space normal map: [`Encoding::Linear`], and an image of
    /// fewer than three channels (grey, grey + alpha) is refused, as it
    /// cannot hold a direction (a height map given as a normal map).
    Normal,
}

/// An affine map of texture coordinates, `u' = u[0]·u + u[1]·v + u[2]`,
/// `v' = v[0]·u + v[1]·v + v[2]`, applied before the lookup with these
/// operations in this order on both backends (`uv_transform` in
/// `shaders/textures.wgsl`). The identity is exact (`1·u + 0·v + 0 = u`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UvTransform {
    pub u: [f32; 3],
    pub v: [f32; 3],
}

impl Default for UvTransform {
    fn default() -> Self {
        UvTransform::IDENTITY
    }
}

impl UvTransform {
    pub const IDENTITY: UvTransform = UvTransform {
        u: [1.0, 0.0, 0.0],
        v: [0.0, 1.0, 0.0],
    };

    /// glTF's `KHR_texture_transform`: `uv' = offset + R(rotation) · (scale ∘ uv)`
    /// with `R = [[cos, sin], [−sin, cos]]` (rows): "counter-clockwise" in
    /// glTF's v-down texture space (u = (1, 0) turns towards −v, up the
    /// image). This is the matrix the extension's own example needs: offset
    /// (0, 1), rotation π/2, scale (0.5, 0.5) "utilizes only the lower left
    /// quadrant of the source image" — here `uv' = (v/2, 1 − u/2)`, in
    /// [0, 0.5] × [0.5, 1], the lower left quadrant (v = 1 is the bottom
    /// row). The GLSL listing in the extension's text, read as GLSL's
    /// column-major `mat3`, is the transpose, which maps that example to
    /// [−0.5, 0] × [1, 1.5], outside the image. three.js's
    /// `Matrix3.setUvTransform` (row-major `set`) has this `R` too.
    /// `tests/pbr_textures.rs` checks the example.
    pub fn khr(offset: [f32; 2], rotation: f32, scale: [f32; 2]) -> UvTransform {
        let (s, c) = rotation.sin_cos();
        UvTransform {
            u: [c * scale[0], s * scale[1], offset[0]],
            v: [-s * scale[0], c * scale[1], offset[1]],
        }
    }

    #[inline]
    pub fn apply(&self, uv: Vec2) -> Vec2 {
        Vec2::new(
            self.u[0] * uv.x + self.u[1] * uv.y + self.u[2],
            self.v[0] * uv.x + self.v[1] * uv.y + self.v[2],
        )
    }

    pub fn is_finite(&self) -> bool {
        self.u.iter().chain(&self.v).all(|x| x.is_finite())
    }
}

/// A texture as a material slot reads it: which texture, and the map of
/// the triangle's coordinates before the lookup.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TextureRef {
    /// Index into `Scene::textures` (or the model's textures).
    pub texture: u32,
    pub transform: UvTransform,
}

/// A decoded texture, ready for both renderers.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    /// Where it came from (for messages and statistics).
    pub name: String,
    pub width: u32,
    pub height: u32,
    /// Wrap mode along `u` (columns) and `v` (rows).
    pub wrap: [Wrap; 2],
    /// Linear RGB as 16-bit unorm ([`UNORM16`]), `width · height` texels,
    /// row-major, top row first.
    pub texels: Vec<[u16; 3]>,
    /// The alpha channel as 16-bit unorm, texel for texel; empty when the
    /// image has none or every texel is opaque (alpha 1 everywhere).
    pub alpha: Vec<u16>,
}

/// Texture coordinates that may reach the renderers: the lookup reduces
/// them with `floor`, which is exact, but past 2^23 an f32 has no fraction
/// left and the whole image collapses to one texel. Loaders refuse larger.
pub const MAX_TEXCOORD: f32 = 1e6;

/// The sRGB electro-optical transfer function (IEC 61966-2-1), `x ∈ [0, 1]`.
pub(super) fn srgb_to_linear(x: f64) -> f64 {
    if x <= 0.04045 {
        x / 12.92
    } else {
        ((x + 0.055) / 1.055).powf(2.4)
    }
}

fn quantize(linear: f64) -> u16 {
    (linear.clamp(0.0, 1.0) * 65535.0).round() as u16
}

impl Texture {
    /// Decodes the image at `path` (format from its contents). 8- and
    /// 16-bit images are taken as sRGB-encoded, floating-point ones (EXR)
    /// as linear; values above 1 are clamped, with a note in the returned
    /// warnings. Errors are one line without the path (the caller names
    /// the file and what refers to it).
    pub fn load(path: &Path, wrap: [Wrap; 2]) -> Result<(Texture, Vec<String>), String> {
        Texture::load_encoded(path, wrap, Encoding::Srgb)
    }

    /// [`Texture::load`] with the values read as `encoding` says.
    pub fn load_encoded(path: &Path, wrap: [Wrap; 2], encoding: Encoding) -> Result<(Texture, Vec<String>), String> {
        let img = decode_file(path)?;
        Texture::from_image(&path.display().to_string(), &img, wrap, encoding)
    }

    /// [`Texture::load`] for an image already decoded or in memory (glTF's
    /// embedded images).
    pub fn from_bytes(name: &str, bytes: &[u8], wrap: [Wrap; 2]) -> Result<(Texture, Vec<String>), String> {
        Texture::from_bytes_encoded(name, bytes, wrap, Encoding::Srgb)
    }

    /// [`Texture::from_bytes`] with the values read as `encoding` says.
    pub fn from_bytes_encoded(
        name: &str,
        bytes: &[u8],
        wrap: [Wrap; 2],
        encoding: Encoding,
    ) -> Result<(Texture, Vec<String>), String> {
        let img = decode(image::ImageReader::new(std::io::Cursor::new(bytes)))?;
        Texture::from_image(name, &img, wrap, encoding)
    }

    fn from_image(
        name: &str,
        img: &image::DynamicImage,
        wrap: [Wrap; 2],
        encoding: Encoding,
    ) -> Result<(Texture, Vec<String>), String> {
        let (width, height) = (img.width(), img.height());
        if width == 0 || height == 0 {
            return Err("the image is empty".into());
        }
        if encoding == Encoding::Normal && img.color().channel_count() < 3 {
            return Err(format!(
                "a normal map needs three channels (RGB: x, y, z), this image has {} (a height or grey map?)",
                img.color().channel_count()
            ));
        }
        let mut warnings = Vec::new();
        let texels: Vec<[u16; 3]> = if matches!(
            img,
            image::DynamicImage::ImageRgb32F(_) | image::DynamicImage::ImageRgba32F(_)
        ) {
            let rgb = img.to_rgb32f();
            let mut over = 0usize;
            let t = rgb
                .pixels()
                .map(|p| {
                    over += p.0.iter().any(|c| c.is_nan() || *c > 1.0 || *c < 0.0) as usize;
                    p.0.map(|c| quantize(if c.is_nan() { 0.0 } else { c as f64 }))
                })
                .collect();
            if over > 0 {
                warnings.push(format!(
                    "{over} texel(s) outside [0, 1] (a reflectance cannot exceed 1) clamped"
                ));
            }
            t
        } else {
            // 8-bit images are read as they are (no widened copy of a large
            // image), others through 16 bits; k/255 = (k·257)/65535, so the
            // 8-bit value k reads the 16-bit table at k·257.
            let lut: Vec<u16> = match encoding {
                Encoding::Srgb => (0..=65535u32)
                    .map(|k| quantize(srgb_to_linear(k as f64 / 65535.0)))
                    .collect(),
                Encoding::Linear | Encoding::Normal => (0..=65535u16).collect(),
            };
            let from8 = |c: u8| lut[c as usize * 257];
            match img {
                image::DynamicImage::ImageRgb8(b) => b.pixels().map(|p| p.0.map(from8)).collect(),
                image::DynamicImage::ImageRgba8(b) => {
                    b.pixels().map(|p| [from8(p[0]), from8(p[1]), from8(p[2])]).collect()
                }
                image::DynamicImage::ImageLuma8(b) => b.pixels().map(|p| [from8(p[0]); 3]).collect(),
                _ => img.to_rgb16().pixels().map(|p| p.0.map(|c| lut[c as usize])).collect(),
            }
        };
        let (alpha, bad_alpha) = image_alpha(img);
        if bad_alpha > 0 {
            warnings.push(format!(
                "{bad_alpha} texel(s) with alpha outside [0, 1] clamped or NaN read as 0 (transparent)"
            ));
        }
        Ok((
            Texture {
                name: name.to_owned(),
                width,
                height,
                wrap,
                texels,
                alpha,
            },
            warnings,
        ))
    }

    /// Alpha at texture coordinates `uv`, bilinearly filtered exactly as
    /// [`Texture::sample`] filters the colour (the twin of
    /// `texture_sample_alpha` in `shaders/textures.wgsl`); 1 for a texture
    /// without alpha.
    pub fn sample_alpha(&self, uv: Vec2) -> f32 {
        let n = self.width as usize * self.height as usize;
        if self.width == 0 || self.height == 0 || self.alpha.len() < n {
            return 1.0;
        }
        let (x0, x1, fx) = axis(uv.x, self.width, self.wrap[0]);
        let (y0, y1, fy) = axis(uv.y, self.height, self.wrap[1]);
        let a = |x: u32, y: u32| self.alpha[(y as usize) * self.width as usize + x as usize] as f32 * UNORM16;
        let top = a(x0, y0) + (a(x1, y0) - a(x0, y0)) * fx;
        let bottom = a(x0, y1) + (a(x1, y1) - a(x0, y1)) * fx;
        top + (bottom - top) * fy
    }

    /// Linear RGB at texture coordinates `uv`, bilinearly filtered. The
    /// twin of `texture_sample` in `shaders/textures.wgsl`: same operations,
    /// same order. An empty texture (no loader makes one) is black.
    pub fn sample(&self, uv: Vec2) -> Vec3 {
        if self.width == 0 || self.height == 0 || self.texels.len() < self.width as usize * self.height as usize {
            return Vec3::ZERO;
        }
        let (x0, x1, fx) = axis(uv.x, self.width, self.wrap[0]);
        let (y0, y1, fy) = axis(uv.y, self.height, self.wrap[1]);
        let texel = |x: u32, y: u32| {
            let t = self.texels[(y as usize) * self.width as usize + x as usize];
            Vec3::new(t[0] as f32, t[1] as f32, t[2] as f32) * UNORM16
        };
        let top = lerp(texel(x0, y0), texel(x1, y0), fx);
        let bottom = lerp(texel(x0, y1), texel(x1, y1), fx);
        lerp(top, bottom, fy)
    }
}

/// Which channel of an image a scalar texture reads (MTL's `-imfchan`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Channel {
    R,
    G,
    B,
    /// Rec. 709 luminance of the linear values (`0.2126 R + 0.7152 G +
    /// 0.0722 B`, what Blender's colour-to-float conversion takes): a grey
    /// image's value itself. The default, as in the MTL specification.
    #[default]
    Luminance,
}

impl Channel {
    fn of(self, t: [u16; 3]) -> u16 {
        match self {
            Channel::R => t[0],
            Channel::G => t[1],
            Channel::B => t[2],
            Channel::Luminance if t[0] == t[1] && t[1] == t[2] => t[0],
            Channel::Luminance => (0.2126 * t[0] as f64 + 0.7152 * t[1] as f64 + 0.0722 * t[2] as f64).round() as u16,
        }
    }
}

impl Texture {
    /// A metallic-roughness texture in glTF's layout (green: roughness,
    /// blue: metallic, red unused) from separate scalar images, each decoded
    /// [`Encoding::Linear`] (MTL's `map_Pr` / `map_Pm`, a TOML scene's
    /// `roughness_texture` / `metallic_texture`). A missing image reads 1
    /// in its channel, so the material's factor is kept where only the
    /// other one has a map.
    ///
    /// Both images on one grid keep every texel exactly, and the bilinear
    /// lookup of the packed texture equals the lookups of the two images.
    /// Images of different sizes cannot be packed exactly: the metallic
    /// image is resampled onto the roughness image's texel centres by its
    /// own bilinear lookup, and the returned warning says so. The packed
    /// texture has the roughness image's wrap modes (else the metallic's).
    pub fn metal_rough_from_scalars(
        roughness: Option<(&Texture, Channel)>,
        metallic: Option<(&Texture, Channel)>,
    ) -> (Texture, Vec<String>) {
        let mut warnings = Vec::new();
        let (grid, _) = roughness.or(metallic).expect("metal_rough_from_scalars needs an image");
        let (w, h) = (grid.width, grid.height);
        let name = [roughness, metallic]
            .iter()
            .flatten()
            .map(|(t, _)| t.name.as_str())
            .collect::<Vec<_>>()
            .join(" + ");
        let read = |img: Option<(&Texture, Channel)>, warnings: &mut Vec<String>| -> Vec<u16> {
            let Some((t, ch)) = img else {
                return vec![u16::MAX; (w * h) as usize];
            };
            if (t.width, t.height) == (w, h) {
                return t.texels.iter().map(|&x| ch.of(x)).collect();
            }
            warnings.push(format!(
                "{}: {}×{} pixels, not the {w}×{h} of {}: resampled onto that image's texels (bilinear)",
                t.name, t.width, t.height, grid.name
            ));
            (0..h)
                .flat_map(|y| (0..w).map(move |x| (x, y)))
                .map(|(x, y)| {
                    let uv = Vec2::new((x as f32 + 0.5) / w as f32, (y as f32 + 0.5) / h as f32);
                    let c = t.sample(uv) * 65535.0;
                    ch.of([c.x, c.y, c.z].map(|v| v.round().clamp(0.0, 65535.0) as u16))
                })
                .collect()
        };
        let rough = read(roughness, &mut warnings);
        let metal = read(metallic, &mut warnings);
        let texels = rough.iter().zip(&metal).map(|(&r, &m)| [0, r, m]).collect();
        (
            Texture {
                name,
                width: w,
                height: h,
                wrap: grid.wrap,
                texels,
                alpha: Vec::new(),
            },
            warnings,
        )
    }
}

/// The alpha channel of `img` as 16-bit unorm (8-bit `k` → `k·257`, float
/// clamped to [0, 1], NaN → 0), or empty when it has none or it is 1
/// everywhere (then nothing is stored or uploaded for it); and how many
/// float texels were clamped or NaN (the caller warns, as for colour).
fn image_alpha(img: &image::DynamicImage) -> (Vec<u16>, usize) {
    if !img.color().has_alpha() {
        return (Vec::new(), 0);
    }
    let mut bad = 0usize;
    let alpha: Vec<u16> = match img {
        image::DynamicImage::ImageRgba8(b) => b.pixels().map(|p| p[3] as u16 * 257).collect(),
        image::DynamicImage::ImageLumaA8(b) => b.pixels().map(|p| p[1] as u16 * 257).collect(),
        image::DynamicImage::ImageRgba32F(b) => b
            .pixels()
            .map(|p| {
                let a = p[3];
                bad += (a.is_nan() || !(0.0..=1.0).contains(&a)) as usize;
                quantize(if a.is_nan() { 0.0 } else { a as f64 })
            })
            .collect(),
        _ => img.to_rgba16().pixels().map(|p| p[3]).collect(),
    };
    if alpha.iter().all(|&a| a == u16::MAX) {
        (Vec::new(), bad)
    } else {
        (alpha, bad)
    }
}

/// Decodes the image file `path` ([`decode`]), first checking that it is a
/// regular file: a FIFO would block the decoder forever, so say what the
/// path is instead.
pub(super) fn decode_file(path: &Path) -> Result<image::DynamicImage, String> {
    match std::fs::metadata(path) {
        Err(e) => return Err(format!("cannot read it: {e}")),
        Ok(m) if m.is_dir() => return Err("it is a directory".into()),
        Ok(m) if !m.is_file() => return Err("it is not a regular file".into()),
        Ok(_) => {}
    }
    decode(image::ImageReader::open(path).map_err(|e| e.to_string())?)
}

/// Decodes with the format guessed from the contents and the size limits
/// checked before any pixel is allocated.
pub(super) fn decode<R: std::io::BufRead + std::io::Seek>(
    reader: image::ImageReader<R>,
) -> Result<image::DynamicImage, String> {
    let mut reader = reader.with_guessed_format().map_err(|e| e.to_string())?;
    if reader.format().is_none() {
        return Err("not an image kdray can read (PNG, JPEG, OpenEXR or Radiance HDR)".into());
    }
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_TEXTURE_SIDE);
    limits.max_image_height = Some(MAX_TEXTURE_SIDE);
    limits.max_alloc = Some(MAX_DECODE_BYTES);
    reader.limits(limits);
    reader.decode().map_err(|e| e.to_string())
}

#[inline]
fn lerp(a: Vec3, b: Vec3, f: f32) -> Vec3 {
    a + (b - a) * f
}

/// The two texel indices along one axis of `n` texels and the weight of
/// the second, for coordinate `c` (texel `i` covers `[i/n, (i+1)/n)`, its
/// centre at `(i + 0.5)/n`).
///
/// The coordinate is first reduced to `[0, 1]` by the wrap mode (`floor`
/// and power-of-two scaling: exact), then scaled; the neighbour of the last
/// texel is the first for repeat and the last itself otherwise.
#[inline]
pub fn axis(c: f32, n: u32, wrap: Wrap) -> (u32, u32, f32) {
    // NaN (cannot come from a loader; a degenerate interpolation) → 0.
    let c = if c.is_nan() { 0.0 } else { c };
    let r = match wrap {
        Wrap::Repeat => c - c.floor(),
        Wrap::Clamp => c.clamp(0.0, 1.0),
        Wrap::Mirror => {
            let t = c - 2.0 * (c * 0.5).floor();
            if t > 1.0 { 2.0 - t } else { t }
        }
    };
    let x = r * n as f32 - 0.5;
    let xf = x.floor();
    let f = x - xf;
    let last = n as i32 - 1;
    let i0 = xf as i32; // in [-1, n]: r ∈ [0, 1]
    let (a, b) = match wrap {
        Wrap::Repeat => (i0.rem_euclid(n as i32), (i0 + 1).rem_euclid(n as i32)),
        _ => (i0.clamp(0, last), (i0 + 1).clamp(0, last)),
    };
    (a as u32, b as u32, f)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tex(w: u32, h: u32, wrap: Wrap, texels: Vec<[u16; 3]>) -> Texture {
        Texture {
            name: "t".into(),
            width: w,
            height: h,
            wrap: [wrap; 2],
            texels,
            alpha: Vec::new(),
        }
    }

    #[test]
    fn texel_centres_give_the_texels_exactly() {
        let texels: Vec<[u16; 3]> = (0..12u16).map(|k| [k * 1000, 65535 - k * 1000, k]).collect();
        for wrap in [Wrap::Repeat, Wrap::Clamp, Wrap::Mirror] {
            let t = tex(4, 3, wrap, texels.clone());
            for y in 0..3 {
                for x in 0..4 {
                    let uv = Vec2::new((x as f32 + 0.5) / 4.0, (y as f32 + 0.5) / 3.0);
                    let want = texels[y * 4 + x].map(|c| c as f32 * UNORM16);
                    let got = t.sample(uv);
                    assert!(
                        (got - Vec3::from(want)).abs().max_element() < 1e-6,
                        "{wrap:?} {x},{y}: {got}"
                    );
                }
            }
        }
    }

    #[test]
    fn wrap_modes_at_the_edges() {
        // Two texels, 0 and 1: at u = 0 repeat blends the last and first
        // halfway, clamp and mirror give the first.
        let t = |wrap| tex(2, 1, wrap, vec![[0; 3], [65535; 3]]);
        assert_eq!(t(Wrap::Repeat).sample(Vec2::new(0.0, 0.5)).x, 0.5);
        assert_eq!(t(Wrap::Clamp).sample(Vec2::new(0.0, 0.5)).x, 0.0);
        assert_eq!(t(Wrap::Mirror).sample(Vec2::new(0.0, 0.5)).x, 0.0);
        // One period later repeat is the same; mirror has flipped.
        assert_eq!(t(Wrap::Repeat).sample(Vec2::new(1.25, 0.5)).x, 0.0);
        assert_eq!(t(Wrap::Mirror).sample(Vec2::new(1.25, 0.5)).x, 1.0);
        assert_eq!(t(Wrap::Clamp).sample(Vec2::new(-7.0, 0.5)).x, 0.0);
        assert_eq!(t(Wrap::Clamp).sample(Vec2::new(7.0, 0.5)).x, 1.0);
        // Negative coordinates repeat too (-0.75 ≡ 0.25: first texel).
        assert_eq!(t(Wrap::Repeat).sample(Vec2::new(-0.75, 0.5)).x, 0.0);
        // Every reduced index is in range, also at the largest coordinates
        // the loaders pass and just below 0 (c − floor(c) rounds to 1).
        for wrap in [Wrap::Repeat, Wrap::Clamp, Wrap::Mirror] {
            for c in [
                -MAX_TEXCOORD,
                -1e-9,
                -0.0,
                0.0,
                0.999_999_94,
                1.0,
                MAX_TEXCOORD,
                f32::NAN,
            ] {
                let (a, b, f) = axis(c, 7, wrap);
                assert!(a < 7 && b < 7 && (0.0..=1.0).contains(&f), "{wrap:?} {c}: {a} {b} {f}");
            }
        }
    }

    /// The alpha channel is kept as linear 16-bit (never through the sRGB
    /// curve) and filtered like the colour; an image without alpha, or
    /// opaque everywhere, stores none and reads 1.
    #[test]
    fn alpha_is_kept_linear_and_filtered() {
        let png = |px: Vec<u8>| {
            let mut out = Vec::new();
            image::DynamicImage::ImageRgba8(image::RgbaImage::from_raw(2, 1, px).unwrap())
                .write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
                .unwrap();
            out
        };
        let (t, _) = Texture::from_bytes("mem", &png(vec![10, 20, 30, 0, 40, 50, 60, 128]), [Wrap::Clamp; 2]).unwrap();
        assert_eq!(t.alpha, vec![0, 128 * 257]);
        assert_eq!(t.sample_alpha(Vec2::new(0.25, 0.5)), 0.0);
        assert_eq!(t.sample_alpha(Vec2::new(0.75, 0.5)), (128 * 257) as f32 * UNORM16);
        // Halfway between the texel centres: the mean.
        let mid = t.sample_alpha(Vec2::new(0.5, 0.5));
        assert!((mid - 0.5 * 128.0 / 255.0).abs() < 1e-6, "{mid}");
        let (opaque, _) = Texture::from_bytes("mem", &png(vec![1, 2, 3, 255, 4, 5, 6, 255]), [Wrap::Clamp; 2]).unwrap();
        assert!(opaque.alpha.is_empty());
        assert_eq!(opaque.sample_alpha(Vec2::new(0.3, 0.5)), 1.0);
    }

    /// Float alpha outside [0, 1] or NaN is clamped / read as 0 and
    /// counted in a warning, as colour is; in-range alpha warns nothing.
    #[test]
    fn float_alpha_out_of_range_is_counted_and_warned() {
        let img = |a: [f32; 4]| {
            let px = a.iter().flat_map(|&a| [0.5, 0.5, 0.5, a]).collect();
            image::DynamicImage::ImageRgba32F(image::Rgba32FImage::from_raw(4, 1, px).unwrap())
        };
        let (t, w) = Texture::from_image(
            "mem",
            &img([f32::NAN, 2.0, -0.5, 0.25]),
            [Wrap::Clamp; 2],
            Encoding::Linear,
        )
        .unwrap();
        assert_eq!(t.alpha, vec![0, 65535, 0, quantize(0.25)]);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].starts_with("3 texel(s) with alpha"), "{w:?}");
        let (_, w) =
            Texture::from_image("mem", &img([0.0, 1.0, 0.5, 0.25]), [Wrap::Clamp; 2], Encoding::Linear).unwrap();
        assert!(w.is_empty(), "{w:?}");
    }

    #[test]
    fn srgb_decoding_matches_the_standard() {
        assert_eq!(quantize(srgb_to_linear(0.0)), 0);
        assert_eq!(quantize(srgb_to_linear(1.0)), 65535);
        // sRGB 128/255 is linear 0.21586.
        assert!((srgb_to_linear(128.0 / 255.0) - 0.215_861).abs() < 1e-5);
        let mut png = Vec::new();
        let img = image::RgbImage::from_raw(2, 1, vec![0, 128, 255, 10, 20, 30]).unwrap();
        image::DynamicImage::ImageRgb8(img)
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .unwrap();
        let (t, w) = Texture::from_bytes("mem", &png, [Wrap::Repeat; 2]).unwrap();
        assert!(w.is_empty());
        assert_eq!((t.width, t.height), (2, 1));
        assert_eq!(t.texels[0], [0, quantize(srgb_to_linear(128.0 / 255.0)), 65535]);
        let e = Texture::from_bytes("mem", b"not an image", [Wrap::Repeat; 2]).unwrap_err();
        assert!(e.contains("not an image"), "{e}");
    }
}
