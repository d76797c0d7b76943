//! Arbitrary output variables: per-pixel albedo, shading normal and depth
//! of what the camera sees, for `render --aov` (extra EXR layers) and as
//! Open Image Denoise's auxiliary images ([`crate::denoise`]).
//!
//! A pass of its own, apart from the integrators: the camera rays of the
//! render's own jittered samples (sample `s` of pixel `p` draws the same
//! first two numbers, so it is the same ray), each followed through
//! mirrors, metal and glass to the first non-delta surface (OIDN's advice
//! for specular chains), through the BSDF seam ([`bsdf::sample`]) and with
//! its random numbers: a glass surface reflects or refracts by Fresnel's
//! odds, as the integrators do, so a pixel's average over its samples is
//! the Fresnel blend of the reflected and refracted albedos OIDN
//! recommends (noisy at few samples; the denoiser prefilters it). Per
//! sample:
//!
//! - albedo: the product of the delta vertices' weights (a mirror's
//!   reflectance, a glass tint) times [`bsdf::albedo`] of the surface
//!   found; an area light or the sky seen along the chain gives its
//!   radiance capped at 1 instead (an area light seen from behind, an
//!   opaque black panel: 0); nothing after `max_depth` segments: 0;
//! - normal: that surface's shading normal in world space, towards the
//!   ray (an area light's normal, towards the ray; 0 for the sky);
//! - depth: the distance along the camera ray to its first hit (a glass or
//!   mirror surface included; an area light's too); 0 for a miss, as
//!   Mitsuba 3's `aov` integrator writes it.
//!
//! Each pixel's samples are summed in sample order in f32 and divided by
//! the count: the same operations in the same order as the GPU's.

use crate::cpu::{SceneQuery, bsdf};
use crate::image::Image;
use crate::math::{Ray, Vec3, offset_ray_origin};
use crate::render::PreparedScene;
use crate::rng::SampleStream;
use crate::scene::{Light, RenderSettings};
use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use std::path::Path;

/// One output variable (`--aov`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum AovKind {
    Albedo,
    Normal,
    Depth,
}

impl AovKind {
    pub const ALL: [AovKind; 3] = [AovKind::Albedo, AovKind::Normal, AovKind::Depth];

    /// The command line's spelling and the EXR layer's name.
    pub fn name(self) -> &'static str {
        match self {
            AovKind::Albedo => "albedo",
            AovKind::Normal => "normal",
            AovKind::Depth => "depth",
        }
    }

    /// Channel names in the EXR layer.
    fn channels(self) -> &'static [&'static str] {
        match self {
            AovKind::Albedo => &["R", "G", "B"],
            AovKind::Normal => &["X", "Y", "Z"],
            AovKind::Depth => &["Z"],
        }
    }

    /// `albedo,normal,depth` (any order, no repeats).
    pub fn parse_list(s: &str) -> Result<Vec<AovKind>, String> {
        let mut out = Vec::new();
        for part in s.split(',').map(str::trim) {
            let k = AovKind::ALL
                .into_iter()
                .find(|k| k.name() == part)
                .ok_or_else(|| format!("unknown AOV `{part}` (expected albedo, normal, depth)"))?;
            if out.contains(&k) {
                return Err(format!("AOV `{part}` named twice"));
            }
            out.push(k);
        }
        Ok(out)
    }
}

/// The three AOV images of one render (depth in every channel of its image).
#[derive(Clone, Debug, PartialEq)]
pub struct Aovs {
    pub albedo: Image,
    pub normal: Image,
    pub depth: Image,
}

impl Aovs {
    pub fn get(&self, k: AovKind) -> &Image {
        match k {
            AovKind::Albedo => &self.albedo,
            AovKind::Normal => &self.normal,
            AovKind::Depth => &self.depth,
        }
    }
}

/// One sample's albedo, normal and depth (module notes).
fn sample(query: &SceneQuery, settings: &RenderSettings, ray: Ray, rng: &mut SampleStream) -> (Vec3, Vec3, f32) {
    let scene = query.scene;
    let mut ray = ray;
    let mut weight = Vec3::ONE;
    let mut depth = 0.0;
    for segment in 0..settings.max_depth.max(1) {
        let hit = query.intersect(&ray, f32::MAX);
        let t_hit = hit.as_ref().map_or(f32::MAX, |h| h.t);
        if let Some(lh) = query.light_hit(&ray, t_hit, None) {
            if segment == 0 {
                depth = lh.t;
            }
            let Light::Area(a) = scene.lights[lh.index] else {
                unreachable!("only area lights are hit")
            };
            let n = query.area_frames()[lh.index]
                .as_ref()
                .expect("an area light has a frame")
                .normal;
            // An area light is an opaque panel, black from behind; its
            // normal towards the ray either way.
            return if lh.front {
                (weight * a.radiance.clamp(Vec3::ZERO, Vec3::ONE), n, depth)
            } else {
                (Vec3::ZERO, -n, depth)
            };
        }
        let Some(hit) = hit else {
            let env = match &scene.environment {
                Some(map) => map.radiance(ray.dir),
                None => settings.background,
            };
            return (weight * env.clamp(Vec3::ZERO, Vec3::ONE), Vec3::ZERO, depth);
        };
        if segment == 0 {
            depth = hit.t;
        }
        let b = query.material(&hit);
        if !bsdf::is_delta(&b) {
            return (weight * bsdf::albedo(&b), hit.n_shading, depth);
        }
        let Some(s) = bsdf::sample(&b, &hit, -ray.dir, rng) else {
            return (Vec3::ZERO, Vec3::ZERO, depth);
        };
        weight *= s.weight;
        let side = if s.transmission { -hit.n_geom } else { hit.n_geom };
        ray = Ray::new(offset_ray_origin(ray.at(hit.t), side, hit.p_err), s.wi);
    }
    (Vec3::ZERO, Vec3::ZERO, depth)
}

/// The AOVs of `prepared` at `settings` (its size, samples, seed and
/// `max_depth`) on all CPU cores.
pub fn render_cpu(prepared: &PreparedScene, settings: &RenderSettings) -> Aovs {
    let query = SceneQuery::new(prepared);
    let (w, h) = (settings.width, settings.height);
    let frame = prepared.scene.camera.frame(w, h);
    let spp = settings.spp.max(1);
    let pixels: Vec<[Vec3; 3]> = (0..w * h)
        .into_par_iter()
        .map(|pixel| {
            let (x, y) = (pixel % w, pixel / w);
            let mut sum = [Vec3::ZERO; 3];
            for s in 0..spp {
                let mut rng = SampleStream::new(pixel, s, settings.seed);
                let (jx, jy) = rng.next_2d();
                let dir = frame.direction(x as f32 + jx, y as f32 + jy, w, h);
                let (a, n, d) = sample(&query, settings, Ray::new(frame.eye, dir), &mut rng);
                sum[0] += a;
                sum[1] += n;
                sum[2] += Vec3::splat(d);
            }
            sum.map(|v| v / spp as f32)
        })
        .collect();
    let image = |k: usize| Image {
        width: w,
        height: h,
        pixels: pixels.iter().map(|p| p[k]).collect(),
    };
    Aovs {
        albedo: image(0),
        normal: image(1),
        depth: image(2),
    }
}

/// Writes an OpenEXR file (linear f32, one part): `beauty` as its `R`,
/// `G`, `B` channels, then the `noisy` image when denoised and the AOVs
/// `kinds` of `aovs` as channels `LAYER.CHANNEL` (the OpenEXR layer
/// convention Blender and OIIO read): `noisy.R` …, `albedo.R` …,
/// `normal.X` …, `depth.Z`. Atomic, as [`Image::save`].
pub fn save_exr(
    path: &Path,
    beauty: &Image,
    noisy: Option<&Image>,
    aovs: Option<&Aovs>,
    kinds: &[AovKind],
) -> Result<()> {
    let mut layers: Vec<(&str, &Image)> = Vec::new();
    if let Some(n) = noisy {
        layers.push(("noisy", n));
    }
    let mut depth_layers = Vec::new();
    if let Some(a) = aovs {
        for &k in kinds {
            if k == AovKind::Depth {
                depth_layers.push(a.get(k));
            } else {
                layers.push((k.name(), a.get(k)));
            }
        }
    }
    save_layers_with_depth(path, beauty, &layers, depth_layers.first().copied())
}

fn save_layers_with_depth(path: &Path, beauty: &Image, layers: &[(&str, &Image)], depth: Option<&Image>) -> Result<()> {
    use exr::prelude::{AnyChannel, AnyChannels, Encoding, FlatSamples, Layer, LayerAttributes, WritableImage};
    let (w, h) = (beauty.width as usize, beauty.height as usize);
    let mut channels: Vec<AnyChannel<FlatSamples>> = Vec::new();
    let mut push = |name: String, img: &Image, c: usize| -> Result<()> {
        if (img.width, img.height) != (beauty.width, beauty.height) {
            bail!(
                "{}: layer {name} is {}×{}, the image {w}×{h}",
                path.display(),
                img.width,
                img.height
            );
        }
        channels.push(AnyChannel::new(
            name.as_str(),
            FlatSamples::F32(img.pixels.iter().map(|p| p[c]).collect()),
        ));
        Ok(())
    };
    for (c, n) in ["R", "G", "B"].iter().enumerate() {
        push(n.to_string(), beauty, c)?;
    }
    for (layer, img) in layers {
        let names = if *layer == "normal" {
            AovKind::Normal.channels()
        } else {
            AovKind::Albedo.channels()
        };
        for (c, n) in names.iter().enumerate() {
            push(format!("{layer}.{n}"), img, c)?;
        }
    }
    if let Some(d) = depth {
        push("depth.Z".into(), d, 0)?;
    }
    let layer = Layer::new(
        (w, h),
        LayerAttributes::default(),
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(channels.into()),
    );
    let image = exr::image::Image::from_layer(layer);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp.exr", std::process::id()));
    if let Err(e) = image.write().to_file(&tmp) {
        let _ = std::fs::remove_file(&tmp);
        bail!("{}: cannot write image: {e}", path.display());
    }
    std::fs::rename(&tmp, path).with_context(|| format!("{}: cannot move {} into place", path.display(), tmp.display()))
}

/// Reads the channels `LAYER.*` of an EXR written by [`save_exr`] as an
/// image (`depth`: its one channel in all three); the beauty is
/// `Image::load`'s.
pub fn load_exr_layer(path: &Path, layer: &str) -> Result<Image> {
    use exr::prelude::{ReadChannels, ReadLayers, read};
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(|e| anyhow::anyhow!("{}: cannot read EXR: {e}", path.display()))?;
    let l = &image.layer_data;
    let (w, h) = (l.size.width() as u32, l.size.height() as u32);
    let channel = |n: &str| -> Result<Vec<f32>> {
        let name = format!("{layer}.{n}");
        let ch = l
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == name)
            .ok_or_else(|| anyhow::anyhow!("{}: no channel {name}", path.display()))?;
        Ok(ch.sample_data.values_as_f32().collect())
    };
    let names: &[&str] = match layer {
        "normal" => &["X", "Y", "Z"],
        "depth" => &["Z"],
        _ => &["R", "G", "B"],
    };
    let data: Vec<Vec<f32>> = names.iter().map(|n| channel(n)).collect::<Result<_>>()?;
    let pixels = (0..(w * h) as usize)
        .map(|i| {
            let c = |k: usize| data[k.min(data.len() - 1)][i];
            Vec3::new(c(0), c(1), c(2))
        })
        .collect();
    Ok(Image {
        width: w,
        height: h,
        pixels,
    })
}
