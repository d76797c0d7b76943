//! What both backends share: the prepared scene (scene + acceleration
//! structure), render options, the output/statistics types and the
//! [`Renderer`] contract. Imports neither backend: `cpu` and `gpu`
//! implement the contract, and [`crate::backend::open`] chooses between
//! them for a [`Backend`]; the CLI, tests and viewer otherwise make the
//! same calls.

use crate::image::Image;
use crate::kdtree::{BuildOptions, BuildPrim, KdTree};
use crate::scene::{RenderSettings, Scene};
use anyhow::{Result, bail};
use serde::Serialize;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// Which renderer runs the light transport.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// A hardware GPU when one exists, else the CPU
    /// ([`crate::backend::open`] says which and why): a software rasterizer (llvmpipe, SwiftShader, WARP) is
    /// slower than the CPU renderer on the same cores.
    #[default]
    Auto,
    /// WGSL compute shader through wgpu (a real GPU, or lavapipe).
    #[serde(alias = "Gpu")]
    Gpu,
    /// The pure-Rust reference renderer (rayon over tiles).
    #[serde(alias = "Cpu")]
    Cpu,
}

impl Backend {
    /// Every choice, with [`Backend::name`] the command line's spelling.
    pub const ALL: [Backend; 3] = [Backend::Auto, Backend::Gpu, Backend::Cpu];

    /// The name the command line and reports use.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Auto => "auto",
            Backend::Gpu => "gpu",
            Backend::Cpu => "cpu",
        }
    }
}

/// What one [`Renderer::render_region`] call renders: the samples and rows
/// of `region` (of a `settings.width × settings.height` image,
/// `settings.spp` samples per pixel) of `prepared`, and how the caller
/// follows (`progress`) and stops (`cancel`) it.
#[derive(Clone, Copy)]
pub struct RenderJob<'a> {
    pub prepared: &'a PreparedScene,
    pub settings: &'a RenderSettings,
    pub region: &'a Region,
    pub progress: Progress<'a>,
    pub cancel: Cancel<'a>,
}

/// The contract both backends implement: render a prepared scene with
/// settings, reporting progress, stoppable between passes.
///
/// A renderer may keep state between calls (the GPU one keeps the uploaded
/// scene and its pipelines), so `prepared` must be the scene it was opened
/// with; only its camera, materials and lights may change between calls
/// (the viewer's edits), and the renderer picks the changes up itself.
pub trait Renderer {
    /// Renders `job` ([`RenderJob`]). Once its `cancel` is set no further
    /// pass is started; the output then says how many samples each pixel
    /// got. Any split of a render into regions sums
    /// ([`RenderOutput::sums`]) to the bits of the whole ([`crate::accum`]).
    fn render_region(&mut self, job: RenderJob) -> Result<RenderOutput>;

    /// Renders `settings.spp` samples per pixel of the whole image.
    fn render(&mut self, prepared: &PreparedScene, s: &RenderSettings, p: Progress, c: Cancel) -> Result<RenderOutput> {
        self.render_region(RenderJob {
            prepared,
            settings: s,
            region: &Region::full(s),
            progress: p,
            cancel: c,
        })
    }

    /// Which backend this is ([`Backend::Gpu`] or [`Backend::Cpu`]).
    fn backend(&self) -> Backend;

    /// The GPU adapter (name, backend, type, driver); `None` on the CPU.
    fn adapter(&self) -> Option<String> {
        None
    }

    /// The shader features of the GPU kernel in use (`gpu::FeatureSet` as
    /// JSON, for `--stats-json`); `None` on the CPU.
    fn features(&self) -> Option<serde_json::Value> {
        None
    }
}

/// Acceleration structure for ray queries.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AccelKind {
    /// SAH k-d tree.
    Kd,
    /// Brute force: every ray tests every primitive (for comparisons).
    None,
}

impl AccelKind {
    /// Every kind, with [`AccelKind::name`] the command line's spelling.
    pub const ALL: [AccelKind; 2] = [AccelKind::Kd, AccelKind::None];

    pub fn name(self) -> &'static str {
        match self {
            AccelKind::Kd => "kd",
            AccelKind::None => "none",
        }
    }
}

/// The primitives of `scene` in the form the k-d tree builder takes, in
/// primitive-id order (triangles, then spheres). Here, above both, so that
/// neither `scene` nor `kdtree` depends on the other.
pub fn build_prims(scene: &Scene) -> Vec<BuildPrim> {
    scene
        .triangles
        .iter()
        .map(|t| BuildPrim::Triangle(t.v))
        .chain(scene.spheres.iter().map(|s| BuildPrim::Sphere {
            center: s.center,
            radius: s.radius,
        }))
        .collect()
}

/// A scene ready to render: geometry plus its acceleration structure.
pub struct PreparedScene {
    pub scene: Scene,
    /// `None` means brute force (`--accel none`).
    pub tree: Option<KdTree>,
    pub build_ms: f64,
}

impl PreparedScene {
    /// Builds the acceleration structure for `scene` with the default
    /// [`BuildOptions`].
    pub fn new(scene: Scene, accel: AccelKind) -> Self {
        Self::with_options(scene, accel, &BuildOptions::default())
    }

    /// Builds the acceleration structure for `scene` with `opts` (k-d tree
    /// only).
    pub fn with_options(scene: Scene, accel: AccelKind, opts: &BuildOptions) -> Self {
        let start = Instant::now();
        let tree = match accel {
            AccelKind::Kd => Some(KdTree::build(&build_prims(&scene), opts)),
            AccelKind::None => None,
        };
        let build_ms = start.elapsed().as_secs_f64() * 1e3;
        PreparedScene { scene, tree, build_ms }
    }
}

/// Progress callback: `(done, total)` in pixel-samples (`width·height·spp`
/// in all); called from worker threads as work completes.
pub type Progress<'a> = &'a (dyn Fn(u64, u64) + Sync);

/// Set by another thread (Ctrl-C, the viewer) to stop a render between
/// passes; `None`: not stoppable.
pub type Cancel<'a> = Option<&'a AtomicBool>;

/// A finished render.
pub struct RenderOutput {
    pub image: Image,
    /// Rays traced (camera, secondary and shadow rays).
    pub rays: u64,
    pub render_ms: f64,
    /// Samples per pixel in `image`: the requested count, or after a
    /// cancelled render the fewest any pixel got (each pixel is normalized
    /// by its own count).
    pub spp_done: u32,
    /// The render was stopped before every pixel had all its samples.
    pub cancelled: bool,
    /// With [`Region::keep_sums`]: the exact sums of the region's pixels,
    /// row-major over its rows at full width (what `--shard` writes and
    /// `kdray merge` adds); empty otherwise.
    pub sums: Vec<crate::accum::PixelSum>,
    /// What was rendered: `image` holds `region.rows` only (its height is
    /// their count; the whole image for [`Region::full`]).
    pub region: Region,
}

impl RenderOutput {
    /// The output of a render of `region` that started at `start` and gave
    /// every pixel at least `spp_done` of the `spp` samples it asked for.
    pub fn finished(
        image: Image,
        rays: u64,
        start: std::time::Instant,
        (spp_done, spp): (u32, u32),
        sums: Vec<crate::accum::PixelSum>,
        region: &Region,
    ) -> Self {
        RenderOutput {
            image,
            rays,
            render_ms: start.elapsed().as_secs_f64() * 1e3,
            spp_done,
            cancelled: spp_done < spp,
            sums,
            region: region.clone(),
        }
    }
}

/// The part of a render one call computes: samples `samples` (global
/// sample indices) of every pixel in image rows `rows`. A sample's random
/// numbers depend only on (pixel, sample index, seed), and sums are exact,
/// so regions that cover a render once add up to its bits.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Region {
    pub samples: std::ops::Range<u32>,
    pub rows: std::ops::Range<u32>,
    /// Return the exact sums ([`RenderOutput::sums`]): for parts that are
    /// merged later. Off for a plain image, which then needs 48 bytes a
    /// pixel less host memory.
    pub keep_sums: bool,
}

impl Region {
    /// Every sample of every pixel, as an image (no sums kept).
    pub fn full(s: &RenderSettings) -> Region {
        Region {
            samples: 0..s.spp,
            rows: 0..s.height,
            keep_sums: false,
        }
    }

    /// Fails unless the region is a non-empty part of a render with `s`.
    pub fn check(&self, s: &RenderSettings) -> Result<()> {
        if s.width == 0 || self.samples.is_empty() || self.rows.is_empty() {
            bail!(
                "empty render: {}×{} pixels (rows {:?}) at {} samples ({:?})",
                s.width,
                self.rows.len(),
                self.rows,
                self.samples.len(),
                self.samples
            );
        }
        if self.samples.end > s.spp || self.rows.end > s.height {
            bail!(
                "region (samples {:?}, rows {:?}) outside the render ({} spp, {} rows)",
                self.samples,
                self.rows,
                s.spp,
                s.height
            );
        }
        Ok(())
    }

    /// Pixels in the region's rows at width `w`.
    pub fn pixels(&self, w: u32) -> usize {
        w as usize * self.rows.len()
    }
}

/// Machine-readable figures of one render (`--stats-json`).
#[derive(Clone, Debug, Serialize)]
pub struct RenderStats {
    pub scene: String,
    /// The backend that rendered (`gpu` or `cpu`).
    pub backend: Backend,
    /// The backend asked for (`--backend`, default `auto`) and, for `auto`,
    /// why it chose `backend`.
    pub backend_requested: Backend,
    pub backend_note: Option<String>,
    pub adapter: Option<String>,
    pub accel: AccelKind,
    pub triangles: usize,
    pub spheres: usize,
    pub lights: usize,
    pub nodes: usize,
    pub leaves: usize,
    pub max_depth: u32,
    pub sah_cost: f64,
    /// How the k-d tree's planes were chosen (`--kd-build`); null without one.
    pub kd_build: Option<crate::kdtree::BuildMethod>,
    pub load_ms: f64,
    pub build_ms: f64,
    /// GPU only (0 on the CPU): device creation, buffer uploads and the
    /// kernel's pipeline including the driver's compile, before rendering.
    pub setup_ms: f64,
    /// Tracing the samples and reading the image back; no setup.
    pub render_ms: f64,
    pub rays: u64,
    pub rays_per_s: f64,
    /// The light transport (`whitted` or `path`).
    pub integrator: crate::scene::Integrator,
    /// `K/N by samples|tiles` for a part (`--shard`), else null.
    pub shard: Option<String>,
    pub spp: u32,
    pub width: u32,
    pub height: u32,
    pub nan_pixels: usize,
    /// GPU only: the shader features the specialized kernel was built with
    /// (`gpu::FeatureSet`); what a scene does not use is left out.
    pub features: Option<serde_json::Value>,
    /// `--reference`: the reference image and the render's error against
    /// it (null without one).
    pub reference: Option<String>,
    pub error: Option<crate::metrics::ErrorMetrics>,
}
