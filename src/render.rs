//! What both backends share: the prepared scene (scene + acceleration
//! structure), render options, and the output/statistics types. The CLI,
//! tests and viewer choose a backend with [`Backend`] and otherwise make the
//! same calls.

use crate::image::Image;
use crate::kdtree::{BuildOptions, KdTree};
use crate::scene::Scene;
use serde::Serialize;
use std::time::Instant;

/// Which renderer runs the light transport.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// WGSL compute shader through wgpu (a real GPU, or lavapipe).
    Gpu,
    /// The pure-Rust reference renderer (rayon over tiles).
    Cpu,
}

/// Acceleration structure for ray queries.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AccelKind {
    /// SAH k-d tree.
    Kd,
    /// Brute force: every ray tests every primitive (for comparisons).
    None,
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
            AccelKind::Kd => Some(KdTree::build(&scene.build_prims(), opts)),
            AccelKind::None => None,
        };
        let build_ms = start.elapsed().as_secs_f64() * 1e3;
        PreparedScene { scene, tree, build_ms }
    }
}

/// Progress callback: `(done, total)` in pixel-samples (`width·height·spp`
/// in all); called from worker threads as work completes.
pub type Progress<'a> = &'a (dyn Fn(u64, u64) + Sync);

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
}

/// Machine-readable figures of one render (`--stats-json`).
#[derive(Clone, Debug, Serialize)]
pub struct RenderStats {
    pub scene: String,
    pub backend: Backend,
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
