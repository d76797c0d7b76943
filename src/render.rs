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

    /// The AOVs ([`crate::aov`]: albedo, normal, depth) of `prepared`'s
    /// camera samples at `settings`, on this backend (the same camera
    /// rays as its render; `None`: this renderer has no AOV pass).
    fn render_aovs(&mut self, prepared: &PreparedScene, settings: &RenderSettings) -> Result<Option<crate::aov::Aovs>> {
        let _ = (prepared, settings);
        Ok(None)
    }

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

/// `--clamp X` (Cycles' sample clamp): a camera sample whose channel sum
/// `|r| + |g| + |b|` exceeds `X` is scaled down to it, keeping its colour.
/// It trades fireflies for bias (the image is darker where bright, rare
/// paths carry the light: caustics, small lights seen through glass), so
/// it is off unless asked for. A NaN sum is left as it is (the exact sums
/// then refuse the sample, loudly). The WGSL twin is `clamp_sample` in
/// `shaders/main.wgsl`, with the same operations in the same order.
#[inline]
pub fn clamp_sample(l: crate::math::Vec3, clamp: Option<f32>) -> crate::math::Vec3 {
    let Some(limit) = clamp else { return l };
    let sum = l.x.abs() + l.y.abs() + l.z.abs();
    if limit > 0.0 && sum > limit {
        l * (limit / sum)
    } else {
        l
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
/// sample indices) of every pixel in image rows `rows` and columns `cols`.
/// A sample's random numbers depend only on (pixel, sample index, seed),
/// and sums are exact, so regions that cover a render once add up to its
/// bits.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Region {
    pub samples: std::ops::Range<u32>,
    pub rows: std::ops::Range<u32>,
    /// The columns rendered (`0..width` for whole rows): a rectangle of
    /// tiles, as adaptive sampling ([`crate::progressive`]) renders the
    /// tiles that have not reached their noise threshold. The output still
    /// holds `rows` at the full width; pixels outside `cols` are black and
    /// their sums zero.
    pub cols: std::ops::Range<u32>,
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
            cols: 0..s.width,
            keep_sums: false,
        }
    }

    /// Fails unless the region is a non-empty part of a render with `s`.
    pub fn check(&self, s: &RenderSettings) -> Result<()> {
        if s.width == 0 || self.samples.is_empty() || self.rows.is_empty() || self.cols.is_empty() {
            bail!(
                "empty render: {}×{} pixels (columns {:?}, rows {:?}) at {} samples ({:?})",
                self.cols.len(),
                self.rows.len(),
                self.cols,
                self.rows,
                self.samples.len(),
                self.samples
            );
        }
        if self.samples.end > s.spp || self.rows.end > s.height || self.cols.end > s.width {
            bail!(
                "region (samples {:?}, rows {:?}, columns {:?}) outside the render ({} spp, {}×{})",
                self.samples,
                self.rows,
                self.cols,
                s.spp,
                s.width,
                s.height
            );
        }
        Ok(())
    }

    /// Pixels in the region's rows at width `w` (the output's size).
    pub fn pixels(&self, w: u32) -> usize {
        w as usize * self.rows.len()
    }

    /// Pixels actually rendered: the rectangle `cols × rows`.
    pub fn rendered_pixels(&self) -> u64 {
        self.cols.len() as u64 * self.rows.len() as u64
    }
}

/// Machine-readable figures of one render (`--stats-json`), written also
/// when it was interrupted or ran out of time (`stopped` says which).
#[derive(Clone, Debug, Serialize)]
pub struct RenderStats {
    /// kdray's version and build fingerprint (`KDRAY_BUILD_ID`).
    pub version: String,
    pub build: String,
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
    /// The k-d tree's depth (0 without one). (Until issue 33 this was
    /// `max_depth`, which now is the scene's key.)
    pub tree_depth: u32,
    pub sah_cost: f64,
    /// How the k-d tree's planes were chosen (`--kd-build`); null without one.
    pub kd_build: Option<crate::kdtree::BuildMethod>,
    pub load_ms: f64,
    pub build_ms: f64,
    /// GPU only (0 on the CPU): device creation, buffer uploads and the
    /// kernel's pipeline including the driver's compile, before rendering.
    pub setup_ms: f64,
    /// Tracing the samples and reading the image back in this run; no
    /// setup.
    pub render_ms: f64,
    /// Over every run of a resumed render (`render_ms` otherwise).
    pub render_ms_total: f64,
    /// The whole command, from start to the stats.
    pub wall_ms: f64,
    /// Rays traced in this run, and per second of `render_ms`.
    pub rays: u64,
    pub rays_per_s: f64,
    /// The light transport (`whitted` or `path`).
    pub integrator: crate::scene::Integrator,
    /// The scene's `[image] max_depth` (after `--max-depth`).
    pub max_depth: u32,
    pub seed: u32,
    /// `K/N by samples|tiles` for a part (`--shard`), else null.
    pub shard: Option<String>,
    /// Samples per pixel asked for, and the fewest any pixel got.
    pub spp: u32,
    pub spp_done: u32,
    /// Why the render ended: `complete`, `noise_threshold` (adaptive: every
    /// tile reached it or `spp`), `time_limit` or `interrupted`.
    pub stopped: String,
    /// Whether the image (or part) was written.
    pub image_written: bool,
    /// Whether `--checkpoint` holds the render as it stopped (false: its
    /// last write failed, and the command exits non-zero); null without.
    pub checkpoint_written: Option<bool>,
    pub time_limit_s: Option<f64>,
    /// Adaptive sampling's parameters and what it reached; null without.
    pub adaptive: Option<AdaptiveStats>,
    /// The checkpoint this run resumed, and the samples per pixel it held.
    pub resumed_from: Option<String>,
    pub resumed_spp: Option<u32>,
    pub width: u32,
    pub height: u32,
    pub nan_pixels: usize,
    /// The process's peak resident memory when the stats were written
    /// (Linux `VmHWM`; null elsewhere): what the scale benchmark compares.
    pub peak_rss_bytes: Option<u64>,
    /// Every file this render writes (null where not asked for).
    pub outputs: OutputPaths,
    /// GPU only: the shader features the specialized kernel was built with
    /// (`gpu::FeatureSet`); what a scene does not use is left out.
    pub features: Option<serde_json::Value>,
    /// `--reference`: the reference image and the render's error against
    /// it (null without one).
    pub reference: Option<String>,
    pub error: Option<crate::metrics::ErrorMetrics>,
}

/// The files a render writes.
#[derive(Clone, Debug, Default, Serialize)]
pub struct OutputPaths {
    pub image: String,
    pub stats_json: Option<String>,
    pub scene_file: Option<String>,
    pub checkpoint: Option<String>,
}

/// Adaptive sampling in `--stats-json`.
#[derive(Clone, Debug, Serialize)]
pub struct AdaptiveStats {
    pub noise_threshold: f32,
    pub min_spp: u32,
    #[serde(flatten)]
    pub reached: crate::progressive::Report,
}

/// The names of `scene`'s materials that `pick` selects, for a Whitted
/// render (`None` under another integrator or when none is picked): how
/// many, and the first four joined with "and N more".
fn whitted_materials(
    scene: &Scene,
    integrator: crate::scene::Integrator,
    pick: impl Fn(&crate::scene::Material) -> bool,
) -> Option<(usize, String)> {
    if integrator != crate::scene::Integrator::Whitted {
        return None;
    }
    let names: Vec<&str> = scene
        .materials
        .iter()
        .filter(|m| pick(m))
        .map(|m| m.name.as_str())
        .collect();
    if names.is_empty() {
        return None;
    }
    let shown = names[..names.len().min(4)].join(", ");
    let more = match names.len() {
        n if n > 4 => format!(" and {} more", n - 4),
        _ => String::new(),
    };
    Some((names.len(), shown + &more))
}

/// The warning for a Whitted render of a scene whose materials emit: what
/// it does not render. `None` unless `integrator` is Whitted and some
/// material has an emission.
pub fn whitted_emission_warning(scene: &Scene, integrator: crate::scene::Integrator) -> Option<String> {
    let (n, names) = whitted_materials(scene, integrator, |m| m.emission != crate::math::Vec3::ZERO)?;
    let one = n == 1;
    Some(format!(
        "the whitted integrator does not render emission: {n} emissive material{} ({names}) will show only the \
         light {} reflect{}, not {} own (use the path integrator: --integrator path, or `[render] integrator = \
         \"path\"`)",
        if one { "" } else { "s" },
        if one { "it" } else { "they" },
        if one { "s" } else { "" },
        if one { "its" } else { "their" },
    ))
}

/// The warning for a Whitted render of a scene with transmissive `pbr`
/// materials (glTF's `KHR_materials_transmission`, a TOML `pbr` with
/// `transmission`): their BSDF is never a delta, so whitted traces no ray
/// through them and they show their direct lighting only, not what is
/// behind them. `None` unless `integrator` is Whitted and some material
/// transmits (metallic below 1, transmission above 0). Said wherever a
/// render starts, since no loader knows the integrator a render will use.
pub fn whitted_transmission_warning(scene: &Scene, integrator: crate::scene::Integrator) -> Option<String> {
    let transmits = |m: &crate::scene::Material| matches!(m.bsdf, crate::scene::Bsdf::Pbr { transmission, metallic, .. } if transmission > 0.0 && metallic < 1.0);
    let (n, names) = whitted_materials(scene, integrator, transmits)?;
    let one = n == 1;
    Some(format!(
        "the whitted integrator traces no rays through transmissive pbr materials: {n} material{} ({names}) will \
         show only {} direct lighting, not what is behind {} (use the path integrator: --integrator path, or \
         `[render] integrator = \"path\"`)",
        if one { "" } else { "s" },
        if one { "its" } else { "their" },
        if one { "it" } else { "them" },
    ))
}

/// The warning when the integrator is changed from the scene's own
/// (`file`) to `now` (`--integrator`, the viewer's switch) and `now` is
/// Whitted on a scene that emits ([`whitted_emission_warning`]); `None`
/// when the integrator is the scene's (the loader has warned) or renders
/// the emission.
pub fn integrator_change_warning(
    scene: &Scene,
    file: crate::scene::Integrator,
    now: crate::scene::Integrator,
) -> Option<String> {
    (file != now).then(|| whitted_emission_warning(scene, now)).flatten()
}

/// The scene loader's own warning for a Whitted scene file with emission
/// (`scene::file`), recognised by this text: it is replaced by
/// [`whitted_emission_warning`] where the integrator is overridden (one
/// warning, and none when `--integrator path` renders the emission).
pub const LOADER_WHITTED_EMISSION: &str = "materials with `emission` emit only with `integrator = \"path\"`";
