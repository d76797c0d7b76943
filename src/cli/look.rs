//! The command line's flags for how an image looks (issue 32): exposure and
//! tone curve of 8-bit output (`render`, `merge`, `view`), and `render`'s
//! firefly clamp. Kept apart from `args.rs` so they are one `flatten` line
//! in each command.

use clap::Args;
use kdray::tonemap::{ToneCurve, ToneMap};

/// `--exposure` and `--tonemap`: how a PNG (and the viewer) shows the
/// linear radiance. EXR output is linear and takes neither.
#[derive(Args, Clone, Copy, Debug)]
pub(crate) struct ToneArgs {
    /// Exposure in stops for 8-bit output (PNG, the viewer): radiance is
    /// multiplied by 2^EV before the tone curve. EXR is written linear,
    /// without it.
    #[arg(long, value_name = "EV", allow_negative_numbers = true, value_parser = parse_exposure)]
    pub(crate) exposure: Option<f32>,
    /// Tone curve of 8-bit output (PNG, the viewer): agx (Blender's default
    /// view transform, the default here), standard (clamp to [0, 1]), aces
    /// (Narkowicz's fit) or reinhard (extended, white point 4). EXR is
    /// written linear, without it.
    #[arg(long, value_parser = super::args::choice(&ToneCurve::ALL, ToneCurve::name))]
    pub(crate) tonemap: Option<ToneCurve>,
}

impl ToneArgs {
    /// The tone map asked for, the defaults (exposure 0, AgX) where not.
    pub(crate) fn tone_map(&self) -> ToneMap {
        ToneMap {
            exposure: self.exposure.unwrap_or(0.0),
            curve: self.tonemap.unwrap_or_default(),
        }
    }
}

fn parse_exposure(s: &str) -> Result<f32, String> {
    kdray::tonemap::parse_exposure(s).map_err(|e| e.to_string())
}

/// `render`'s look flags: the tone map of its PNG and the firefly clamp.
#[derive(Args, Clone, Copy, Debug)]
pub(crate) struct RenderLookArgs {
    #[command(flatten)]
    pub(crate) tone: ToneArgs,
    /// Firefly clamp (as Cycles' "Clamp"): no camera sample adds more than
    /// this channel sum (|r| + |g| + |b|); brighter samples are scaled down
    /// to it, keeping their colour. Biased (bright, rare light such as
    /// caustics is darkened); off by default. Both backends, the same.
    #[arg(long, value_name = "X", allow_negative_numbers = true, value_parser = parse_clamp)]
    pub(crate) clamp: Option<f32>,
}

/// `--clamp`: a finite number above 0.
fn parse_clamp(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(v) => Err(format!("--clamp {v}: expected a finite radiance above 0")),
        Err(_) => Err(format!("`{s}` is not a number")),
    }
}

/// `render`'s AOV and denoising flags.
#[derive(Args, Clone, Debug)]
pub(crate) struct OutputArgs {
    /// Extra EXR layers: any of albedo, normal, depth (comma-separated):
    /// the albedo and shading normal of the first non-delta surface along
    /// each camera sample (through mirrors and glass), the distance to the
    /// first hit along the camera ray (0 for the sky). Needs an .exr output.
    #[arg(long, value_name = "LIST", value_parser = parse_aovs, conflicts_with = "shard")]
    pub(crate) aov: Option<AovList>,
    /// Denoise with Intel Open Image Denoise (RT filter, prefiltered albedo
    /// and normal, HDR). An EXR output keeps the noisy image as its layer
    /// `noisy`. Needs a kdray built with `--features denoise` (README,
    /// "Denoising").
    #[arg(long, conflicts_with = "shard")]
    pub(crate) denoise: bool,
}

/// `--aov`'s list (a newtype: clap would take a `Vec` for repeated flags).
#[derive(Clone, Debug)]
pub(crate) struct AovList(pub(crate) Vec<kdray::aov::AovKind>);

fn parse_aovs(s: &str) -> Result<AovList, String> {
    kdray::aov::AovKind::parse_list(s).map(AovList)
}

/// The image `render` writes and what goes with it.
pub(crate) struct Finished {
    /// The image written (denoised with `--denoise`).
    pub(crate) beauty: kdray::image::Image,
    /// The render itself, when `beauty` is its denoised version.
    pub(crate) noisy: Option<kdray::image::Image>,
    pub(crate) aovs: Option<kdray::aov::Aovs>,
}

impl OutputArgs {
    /// Refuses, before the render, what cannot be written: AOVs without an
    /// EXR output, `--denoise` in a build without it.
    pub(crate) fn check(&self, output: &std::path::Path) -> anyhow::Result<()> {
        let exr = output.extension().is_some_and(|e| e.eq_ignore_ascii_case("exr"));
        if self.aov.is_some() && !exr {
            anyhow::bail!(
                "{}: --aov writes the AOVs as layers of an OpenEXR image: name the output .exr",
                output.display()
            );
        }
        if self.denoise && cfg!(not(feature = "denoise")) {
            anyhow::bail!("--denoise: {}", kdray::denoise::NOT_BUILT);
        }
        Ok(())
    }

    /// The AOV pass (when AOVs are asked for or the denoiser needs them)
    /// and the denoised image.
    pub(crate) fn finish(
        &self,
        renderer: &mut dyn kdray::render::Renderer,
        prepared: &kdray::render::PreparedScene,
        settings: &kdray::scene::RenderSettings,
        image: kdray::image::Image,
        say: &dyn Fn(String),
    ) -> anyhow::Result<Finished> {
        if self.aov.is_none() && !self.denoise {
            return Ok(Finished {
                beauty: image,
                noisy: None,
                aovs: None,
            });
        }
        let t = std::time::Instant::now();
        let aovs = match renderer.render_aovs(prepared, settings)? {
            Some(a) => a,
            None => anyhow::bail!("the {} renderer has no AOV pass", renderer.backend().name()),
        };
        say(format!(
            "aov       albedo, normal, depth on the {}: {:.1} ms",
            renderer.backend().name(),
            t.elapsed().as_secs_f64() * 1e3
        ));
        if !self.denoise {
            return Ok(Finished {
                beauty: image,
                noisy: None,
                aovs: Some(aovs),
            });
        }
        let t = std::time::Instant::now();
        let denoised = kdray::denoise::Denoiser::new()?.denoise(&image, &aovs.albedo, &aovs.normal)?;
        say(format!(
            "denoise   Open Image Denoise RT (prefiltered albedo and normal, HDR): {:.1} ms",
            t.elapsed().as_secs_f64() * 1e3
        ));
        Ok(Finished {
            beauty: denoised,
            noisy: Some(image),
            aovs: Some(aovs),
        })
    }

    /// Writes `f` to `path`: an EXR with its layers, or a PNG of the
    /// beauty through `tone`.
    pub(crate) fn write(&self, f: &Finished, path: &std::path::Path, tone: &ToneArgs) -> anyhow::Result<()> {
        let exr = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("exr"));
        if exr && (f.noisy.is_some() || self.aov.is_some()) {
            let kinds = self.aov.clone().map(|a| a.0).unwrap_or_default();
            return kdray::aov::save_exr(path, &f.beauty, f.noisy.as_ref(), f.aovs.as_ref(), &kinds);
        }
        tone.tone_map().save(&f.beauty, path)
    }
}
