//! The viewer's runtime core, free of UI code: a [`Session`] owns a
//! prepared scene and a backend, renders small progressive passes of the
//! current view and accumulates them, and restarts whenever the
//! [`RenderParams`] change. [`Worker`] runs a session on its own thread so
//! the UI never waits for a pass. Debug views (normals, depth, k-d tree
//! heatmaps) and picking are computed on the CPU with [`SceneQuery`].

use crate::cpu::CpuRenderer;
use crate::cpu::SceneQuery;
use crate::gpu::{GpuContext, GpuRenderer};
use crate::image::Image;
use crate::kdtree::TraversalStats;
use crate::math::{Ray, Vec3};
use crate::render::PreparedScene;
use crate::render::{Backend, Cancel, Renderer};
use crate::scene::{Camera, Integrator, Light, Material};
use anyhow::{Result, anyhow, bail};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// What the image shows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum ViewMode {
    /// The progressive path-traced render.
    #[default]
    Render,
    /// Shading normals of the first hit, mapped `n·0.5 + 0.5`.
    Normals,
    /// Distance to the first hit, near = white, far = black.
    Depth,
    /// k-d tree nodes visited per primary ray (heatmap).
    HeatNodes,
    /// Primitives tested per primary ray (heatmap).
    HeatPrims,
}

impl ViewMode {
    /// Every mode, in menu order.
    pub const ALL: [ViewMode; 5] = [
        ViewMode::Render,
        ViewMode::Normals,
        ViewMode::Depth,
        ViewMode::HeatNodes,
        ViewMode::HeatPrims,
    ];

    /// The command line's spelling (`kdray view --mode`).
    pub fn name(self) -> &'static str {
        match self {
            ViewMode::Render => "render",
            ViewMode::Normals => "normals",
            ViewMode::Depth => "depth",
            ViewMode::HeatNodes => "heat-nodes",
            ViewMode::HeatPrims => "heat-prims",
        }
    }

    /// Menu label.
    pub fn label(self) -> &'static str {
        match self {
            ViewMode::Render => "Render",
            ViewMode::Normals => "Normals",
            ViewMode::Depth => "Depth",
            ViewMode::HeatNodes => "Heatmap: nodes visited",
            ViewMode::HeatPrims => "Heatmap: primitives tested",
        }
    }

    /// Whether this is one of the heatmaps (which have a legend).
    pub fn is_heatmap(self) -> bool {
        matches!(self, ViewMode::HeatNodes | ViewMode::HeatPrims)
    }
}

/// Everything a pass depends on; any change restarts accumulation.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderParams {
    pub camera: Camera,
    pub materials: Vec<Material>,
    pub lights: Vec<Light>,
    /// Full-scale image size (the scene's `[image]` size).
    pub width: u32,
    pub height: u32,
    /// Fraction of `width × height` actually rendered (0.1 to 1).
    pub scale: f32,
    /// Samples per pixel of one pass.
    pub spp_per_pass: u32,
    pub max_depth: u32,
    /// The light transport (the path integrator renders on the CPU: `Auto`
    /// picks it, `Gpu` fails with the GPU's refusal).
    pub integrator: Integrator,
    /// `Auto` resolves as [`crate::backend::auto_choice`] does for the
    /// viewer's GPU context.
    pub backend: Backend,
    pub mode: ViewMode,
    /// Stop accumulating after this many samples per pixel.
    pub max_samples: u32,
    /// Grow the samples of a pass while the view rests (the window does;
    /// off: every pass has `spp_per_pass`).
    pub grow_passes: bool,
}

impl RenderParams {
    /// The parameters of `prepared`'s scene as loaded.
    pub fn of_scene(prepared: &PreparedScene) -> Self {
        let s = &prepared.scene;
        RenderParams {
            camera: s.camera,
            materials: s.materials.clone(),
            lights: s.lights.clone(),
            width: s.settings.width,
            height: s.settings.height,
            scale: 1.0,
            spp_per_pass: 1,
            max_depth: s.settings.max_depth,
            integrator: s.settings.integrator,
            backend: Backend::Auto,
            mode: ViewMode::Render,
            max_samples: 4096,
            grow_passes: false,
        }
    }

    /// The size actually rendered: the full size times `scale`, at least
    /// 8 pixels on the shorter side.
    pub fn scaled_size(&self) -> (u32, u32) {
        let s = self.scale.clamp(0.05, 1.0);
        let w = ((self.width as f32 * s).round() as u32).max(8).min(self.width.max(8));
        let h = ((self.height as f32 * s).round() as u32).max(8).min(self.height.max(8));
        (w, h)
    }
}

/// Figures of the latest pass.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PassStats {
    pub ms: f64,
    pub rays: u64,
    pub rays_per_s: f64,
}

/// A progressive render of one scene.
pub struct Session {
    prepared: PreparedScene,
    /// The context the GPU renderer is built on, the first time a pass
    /// runs on the GPU (so `auto` choosing the CPU never compiles the
    /// kernels on a software adapter).
    ctx: Option<Arc<GpuContext>>,
    gpu: Option<GpuRenderer>,
    gpu_error: Option<String>,
    /// What `Backend::Auto` means here: the GPU on a hardware adapter,
    /// unless building the GPU renderer failed.
    auto: Backend,
    /// Why the GPU renderer could not be built, once `auto` fell back.
    auto_failure: Option<String>,
    params: RenderParams,
    sum: Vec<Vec3>,
    size: (u32, u32),
    samples: u32,
    passes: u32,
    stats: PassStats,
    heat_max: u32,
    /// When the current accumulation's first pass started and its latest
    /// pass ended ([`Session::elapsed_s`]).
    span: Option<(Instant, Instant)>,
    /// Samples per pixel of the next pass while the view rests: doubled
    /// after every pass faster than [`PASS_TARGET_S`] (1 after a change, so
    /// the first image after a move comes at once), so a still view
    /// renders in fewer, longer passes (less per-pass overhead, fewer
    /// window repaints competing for the cores).
    pass_spp: u32,
}

/// What a pass of a resting view may take, in seconds, before it stops
/// growing ([`Session`]'s `pass_spp`).
pub const PASS_TARGET_S: f64 = 0.2;

/// The most samples per pixel one pass grows to.
pub const MAX_PASS_SPP: u32 = 64;

impl Session {
    /// A session on `prepared`; with `ctx`, the GPU backend is available
    /// (its renderer is built when the first GPU pass runs, and a failure
    /// to build is that pass's error).
    pub fn new(prepared: PreparedScene, ctx: Option<Arc<GpuContext>>) -> Self {
        let params = RenderParams::of_scene(&prepared);
        let auto = crate::backend::auto_choice(ctx.as_ref().map(|c| &c.info));
        let gpu_error = ctx.is_none().then(|| "no GPU context".to_string());
        Session {
            prepared,
            ctx,
            gpu: None,
            gpu_error,
            auto,
            auto_failure: None,
            params,
            sum: Vec::new(),
            size: (0, 0),
            samples: 0,
            passes: 0,
            stats: PassStats::default(),
            heat_max: 0,
            span: None,
            pass_spp: 1,
        }
    }

    /// The scene being rendered (with the current parameters applied).
    pub fn prepared(&self) -> &PreparedScene {
        &self.prepared
    }

    /// The parameters of the current accumulation.
    pub fn params(&self) -> &RenderParams {
        &self.params
    }

    /// Why the GPU backend is unavailable, if it is.
    pub fn gpu_error(&self) -> Option<&str> {
        self.gpu_error.as_deref()
    }

    /// The backend that renders the passes (`Auto` resolved).
    pub fn backend(&self) -> Backend {
        match self.params.backend {
            Backend::Auto => self.auto,
            b => b,
        }
    }

    /// The GPU adapter, when the GPU backend is available.
    pub fn adapter(&self) -> Option<&str> {
        self.ctx.as_ref().map(|c| c.info.name.as_str())
    }

    /// Why `Backend::Auto` renders where it does, in a few words.
    pub fn auto_reason(&self) -> String {
        if let Some(e) = &self.auto_failure {
            return format!("the GPU failed: {e}");
        }
        match (&self.ctx, self.auto) {
            (None, _) => "no GPU adapter".into(),
            (Some(c), Backend::Cpu) => format!("{} is a software rasterizer, slower than the CPU backend", c.info.name),
            (Some(c), _) => format!("hardware GPU {}", c.info.name),
        }
    }

    /// Builds the GPU renderer on first use.
    fn ensure_gpu(&mut self) -> Result<()> {
        if self.gpu.is_none() {
            if let Some(e) = &self.gpu_error {
                bail!("GPU backend unavailable: {e}");
            }
            let ctx = self.ctx.as_ref().expect("no error means a context");
            match GpuRenderer::new(ctx, &self.prepared) {
                Ok(mut r) => {
                    // Small submissions keep each pass short on lavapipe.
                    r.rays_per_submission = 500_000;
                    self.gpu = Some(r);
                }
                Err(e) => {
                    let e = crate::error_chain(&e);
                    self.gpu_error = Some(e.clone());
                    bail!("GPU backend unavailable: {e}");
                }
            }
        }
        Ok(())
    }

    /// Sets the parameters; restarts accumulation when they differ.
    pub fn set_params(&mut self, p: RenderParams) {
        if p != self.params {
            self.params = p;
            self.reset();
        }
    }

    /// Drops the accumulated samples.
    pub fn reset(&mut self) {
        self.samples = 0;
        self.passes = 0;
        self.sum.clear();
        self.span = None;
        self.pass_spp = 1;
    }

    /// Seconds from the start of the current accumulation's first pass to
    /// the end of its latest (0 before the first).
    pub fn elapsed_s(&self) -> f64 {
        self.span.map_or(0.0, |(a, b)| (b - a).as_secs_f64())
    }

    /// Samples per pixel accumulated so far.
    pub fn samples(&self) -> u32 {
        self.samples
    }

    /// Figures of the latest pass.
    pub fn stats(&self) -> PassStats {
        self.stats
    }

    /// The largest count in the current heatmap (its legend's top).
    pub fn heat_max(&self) -> u32 {
        self.heat_max
    }

    /// True when nothing is left to do until the parameters change (a debug
    /// view is done, or `max_samples` are accumulated).
    pub fn is_done(&self) -> bool {
        match self.params.mode {
            ViewMode::Render => self.samples >= self.params.max_samples,
            _ => self.samples > 0,
        }
    }

    /// Renders one pass of the current view and adds it to the accumulation.
    pub fn step(&mut self) -> Result<()> {
        self.step_cancellable(None)
    }

    /// [`Session::step`], stopping early (and adding nothing) once `cancel`
    /// is set.
    pub fn step_cancellable(&mut self, cancel: Cancel) -> Result<()> {
        if self.is_done() {
            return Ok(());
        }
        self.apply_params();
        let (w, h) = self.params.scaled_size();
        let start = Instant::now();
        let (image, rays, spp) = match self.params.mode {
            ViewMode::Render => match self.trace_pass(w, h, cancel)? {
                Some(pass) => pass,
                None => return Ok(()),
            },
            mode => {
                let (img, max) = debug_view(&self.prepared, mode, w, h);
                self.heat_max = max;
                (img, (w * h) as u64, 1)
            }
        };
        let ms = start.elapsed().as_secs_f64() * 1e3;
        if ms < 0.5 * PASS_TARGET_S * 1e3 {
            // From the samples this pass took (at least the resting floor).
            self.pass_spp = (self.pass_spp.max(spp) * 2).min(MAX_PASS_SPP);
        }
        self.stats = PassStats {
            ms,
            rays,
            rays_per_s: rays as f64 / (ms / 1e3).max(1e-9),
        };
        if self.size != (w, h) || self.sum.len() != image.pixels.len() {
            self.sum = vec![Vec3::ZERO; image.pixels.len()];
            self.size = (w, h);
            self.samples = 0;
        }
        let k = spp as f32;
        for (s, p) in self.sum.iter_mut().zip(&image.pixels) {
            // Guard the accumulation against the odd non-finite sample.
            if p.is_finite() {
                *s += *p * k;
            }
        }
        self.samples += spp;
        self.passes += 1;
        let first = match self.span {
            Some((first, _)) if self.samples > spp => first,
            _ => start,
        };
        self.span = Some((first, Instant::now()));
        Ok(())
    }

    fn apply_params(&mut self) {
        let s = &mut self.prepared.scene;
        s.camera = self.params.camera;
        s.materials.clone_from(&self.params.materials);
        s.lights.clone_from(&self.params.lights);
    }

    /// One pass's image, rays and samples per pixel; `None` when cancelled.
    fn trace_pass(&mut self, w: u32, h: u32, cancel: Cancel) -> Result<Option<(Image, u64, u32)>> {
        let mut settings = self.prepared.scene.settings.clone();
        settings.width = w;
        settings.height = h;
        settings.max_depth = self.params.max_depth.max(1);
        settings.integrator = self.params.integrator;
        // A new seed per pass: independent samples that average out.
        settings.seed = settings.seed.wrapping_add(self.passes.wrapping_mul(0x9E37_79B9));
        let mut cpu = CpuRenderer::default();
        if self.backend() == Backend::Gpu
            && let Err(e) = self.ensure_gpu()
        {
            if self.params.backend != Backend::Auto {
                return Err(e);
            }
            // Auto on a hardware GPU that cannot take the scene: the CPU
            // renders, as `backend::open` decides for the CLI.
            self.auto = Backend::Cpu;
            self.auto_failure = Some(crate::error_chain(&e));
        }
        // The user's samples per pass at least, more once the view rests,
        // never past the accumulation's end.
        let left = self.params.max_samples.saturating_sub(self.samples).max(1);
        let grown = if self.params.grow_passes {
            self.pass_spp.max(self.resting_floor())
        } else {
            1
        };
        settings.spp = self.params.spp_per_pass.max(grown).min(left).max(1);
        let renderer: &mut dyn Renderer = match self.backend() {
            Backend::Gpu => self.gpu.as_mut().expect("ensure_gpu built it"),
            _ => &mut cpu,
        };
        let out = renderer.render(&self.prepared, &settings, &|_, _| {}, cancel)?;
        if out.cancelled || cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
            return Ok(None);
        }
        Ok(Some((out.image, out.rays, settings.spp)))
    }

    /// The fewest samples of a pass once the view has rested for one: on
    /// the GPU, the samples one invocation takes per dispatch in `render`
    /// (`LavapipeLimits::samples_per_invocation`: 8 on lavapipe, 4
    /// elsewhere), since passes of fewer leave each invocation's fixed
    /// cost (stack set-up, camera ray, launch) to fewer samples:
    /// measured with `kdray bench --viewer scenes/outdoor.toml
    /// --viewer-backend gpu` on lavapipe, 1-sample passes ran at 82 % of
    /// `render`'s rays/s (docs/bench/measurements.md). The first pass after a
    /// change keeps 1 sample, so a move shows at once; the CPU renders a
    /// sample at a time per pixel anyway (1).
    fn resting_floor(&self) -> u32 {
        match (&self.ctx, self.backend()) {
            (Some(ctx), Backend::Gpu) if self.samples > 0 => {
                crate::gpu::renderer::LavapipeLimits::of(&ctx.info).samples_per_invocation
            }
            _ => 1,
        }
    }

    /// The AOVs ([`crate::aov`]) of the current view at the accumulation's
    /// size, `spp` samples, on the backend that renders the passes.
    pub fn aovs(&mut self, spp: u32) -> Result<crate::aov::Aovs> {
        self.apply_params();
        let (w, h) = if self.sum.is_empty() {
            self.params.scaled_size()
        } else {
            self.size
        };
        let mut settings = self.prepared.scene.settings.clone();
        settings.width = w;
        settings.height = h;
        settings.spp = spp.max(1);
        settings.max_depth = self.params.max_depth.max(1);
        settings.integrator = self.params.integrator;
        if self.backend() == Backend::Gpu {
            self.ensure_gpu()?;
            let gpu = self.gpu.as_mut().expect("ensure_gpu built it");
            return Ok(Renderer::render_aovs(gpu, &self.prepared, &settings)?.expect("the GPU has an AOV pass"));
        }
        Ok(crate::aov::render_cpu(&self.prepared, &settings))
    }

    /// The accumulated image (mean of all samples); black before the first
    /// pass.
    pub fn image(&self) -> Image {
        let (w, h) = if self.sum.is_empty() {
            self.params.scaled_size()
        } else {
            self.size
        };
        let mut img = Image::new(w, h);
        if self.samples > 0 {
            let inv = 1.0 / self.samples as f32;
            for (p, s) in img.pixels.iter_mut().zip(&self.sum) {
                *p = *s * inv;
            }
        }
        img
    }
}

/// The primary ray through `(u, v)` (fractions of the image, from the
/// top-left) of a `width × height` view of `camera`.
pub fn primary_ray(camera: &Camera, u: f32, v: f32, width: u32, height: u32) -> Ray {
    let f = camera.frame(width, height);
    Ray::new(f.eye, f.direction(u * width as f32, v * height as f32, width, height))
}

/// What a click at `(u, v)` hits: the primitive id and its material index.
pub fn pick(prepared: &PreparedScene, camera: &Camera, u: f32, v: f32, width: u32, height: u32) -> Option<(u32, u32)> {
    let ray = primary_ray(camera, u, v, width, height);
    SceneQuery::new(prepared)
        .intersect(&ray, f32::INFINITY)
        .map(|h| (h.prim, h.material))
}

/// The heatmap colour ramp (black → blue → magenta → orange → white) at
/// `t ∈ [0, 1]`, in linear RGB.
pub fn heat_color(t: f32) -> Vec3 {
    const STOPS: [[f32; 3]; 5] = [
        [0.0, 0.0, 0.0],
        [0.05, 0.05, 0.6],
        [0.7, 0.05, 0.5],
        [1.0, 0.45, 0.0],
        [1.0, 1.0, 0.9],
    ];
    let x = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f32;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f32;
    let a = Vec3::from(STOPS[i]);
    let b = Vec3::from(STOPS[i + 1]);
    a + (b - a) * f
}

/// A CPU-computed debug image of `mode` (not [`ViewMode::Render`]) at
/// `w × h`, one ray per pixel centre, and the largest heat count (0 for
/// normals and depth).
pub fn debug_view(prepared: &PreparedScene, mode: ViewMode, w: u32, h: u32) -> (Image, u32) {
    let query = SceneQuery::new(prepared);
    let frame = prepared.scene.camera.frame(w, h);
    let per_pixel: Vec<(Option<(f32, Vec3)>, TraversalStats)> = (0..w * h)
        .into_par_iter()
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let ray = Ray::new(frame.eye, frame.direction(x as f32 + 0.5, y as f32 + 0.5, w, h));
            let mut st = TraversalStats::default();
            let hit = query.intersect_counted(&ray, f32::INFINITY, &mut st);
            (hit.map(|h| (h.t, h.n_shading)), st)
        })
        .collect();
    let count = |st: &TraversalStats| match mode {
        ViewMode::HeatPrims => st.prims_tested,
        _ => st.nodes_visited,
    };
    let heat_max = per_pixel.iter().map(|(_, st)| count(st)).max().unwrap_or(0);
    let (t_min, t_max) = per_pixel
        .iter()
        .filter_map(|(h, _)| h.map(|h| h.0))
        .fold((f32::INFINITY, 0.0f32), |(a, b), t| (a.min(t), b.max(t)));
    let mut img = Image::new(w, h);
    for (p, (hit, st)) in img.pixels.iter_mut().zip(&per_pixel) {
        *p = match mode {
            ViewMode::Normals => hit.map_or(Vec3::ZERO, |(_, n)| n * 0.5 + Vec3::splat(0.5)),
            ViewMode::Depth => hit.map_or(Vec3::ZERO, |(t, _)| {
                let d = if t_max > t_min {
                    (t - t_min) / (t_max - t_min)
                } else {
                    0.0
                };
                Vec3::splat(1.0 - 0.9 * d)
            }),
            _ => heat_color(count(st) as f32 / heat_max.max(1) as f32),
        };
    }
    let reported = if mode.is_heatmap() { heat_max } else { 0 };
    (img, reported)
}

/// The latest result a [`Worker`] published.
#[derive(Clone)]
pub struct WorkerFrame {
    /// The accumulated image so far.
    pub image: Arc<Image>,
    pub samples: u32,
    pub stats: PassStats,
    pub heat_max: u32,
    /// Seconds the accumulation of `image` took ([`Session::elapsed_s`]).
    pub elapsed_s: f64,
    /// `image` denoised at `denoised.1` samples per pixel (with `denoise`
    /// on), in `denoised.2` ms (AOVs included); or why it could not be.
    pub denoised: Option<(Arc<Image>, u32, f64)>,
    pub denoise_error: Option<String>,
    /// Set while the current parameters fail to render.
    pub error: Option<String>,
    /// The parameters `image` was rendered with.
    pub params: RenderParams,
    /// Counts published frames (a new number means a new image).
    pub serial: u64,
}

/// What the worker tells the UI besides frames.
#[derive(Clone, Debug, Default)]
pub struct WorkerInfo {
    /// The GPU adapter, when the GPU backend is available.
    pub adapter: Option<String>,
    /// Why the GPU renderer could not be built.
    pub gpu_error: Option<String>,
    /// The backend rendering the passes (`Auto` resolved).
    pub backend: Backend,
    /// Why `auto` means that backend here.
    pub auto_reason: String,
    /// Whether the render thread has started.
    pub ready: bool,
}

enum Msg {
    Params(RenderParams),
    /// Denoise when the view rests (on or off).
    Denoise(bool),
    /// Denoise the accumulation now.
    DenoiseNow,
    Quit,
}

/// A [`Session`] on a background thread: the UI sends parameters and picks
/// up the latest accumulated frame, never blocking on a pass.
pub struct Worker {
    tx: Sender<Msg>,
    latest: Arc<Mutex<Option<WorkerFrame>>>,
    info: Arc<Mutex<WorkerInfo>>,
    /// Set to stop the pass in flight (a CPU pass stops between tiles, a
    /// GPU pass between submissions).
    cancel: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl Worker {
    /// Starts a worker for `prepared` (the GPU renderer is built on the
    /// worker thread); `repaint` is called after each published frame.
    pub fn spawn(
        prepared: PreparedScene,
        gpu: Option<Arc<GpuContext>>,
        params: RenderParams,
        repaint: Arc<dyn Fn() + Send + Sync>,
    ) -> Worker {
        let (tx, rx) = channel();
        let latest = Arc::new(Mutex::new(None));
        let info = Arc::new(Mutex::new(WorkerInfo::default()));
        let cancel = Arc::new(AtomicBool::new(false));
        let shared = Shared {
            latest: latest.clone(),
            info: info.clone(),
            cancel: cancel.clone(),
            repaint,
        };
        let handle = std::thread::Builder::new()
            .name("kdray-view-render".into())
            .spawn(move || worker_loop(prepared, gpu, params, rx, shared))
            .expect("spawn the render thread");
        Worker {
            tx,
            latest,
            info,
            cancel,
            handle: Some(handle),
        }
    }

    /// Stops the pass in flight and waits for the thread to end, so that
    /// everything it holds (the GPU renderer and its device) is released
    /// now. The window calls this as it closes: a render thread still
    /// inside the driver while the process exits crashed llvmpipe
    /// (a segmentation fault after the screenshot of a `--frames` run).
    pub fn stop(self) {
        if let Some(h) = self.retire() {
            let _ = h.join();
        }
    }

    /// Asks the thread to stop without waiting; the handle lets the caller
    /// join it later (the window joins retired workers as it closes).
    pub fn retire(mut self) -> Option<std::thread::JoinHandle<()>> {
        self.cancel.store(true, Ordering::Relaxed);
        let _ = self.tx.send(Msg::Quit);
        self.handle.take()
    }

    /// Replaces the parameters (accumulation restarts if they changed).
    pub fn set_params(&self, p: RenderParams) {
        let _ = self.tx.send(Msg::Params(p));
    }

    /// Denoise the accumulated image whenever the view rests (its samples
    /// reach 4, 16, 64, … and when it is done), or stop doing so.
    pub fn set_denoise(&self, on: bool) {
        let _ = self.tx.send(Msg::Denoise(on));
    }

    /// Denoise the accumulated image now (once).
    pub fn denoise_now(&self) {
        let _ = self.tx.send(Msg::DenoiseNow);
    }

    /// The latest published frame.
    pub fn latest(&self) -> Option<WorkerFrame> {
        self.latest.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// Adapter and readiness.
    pub fn info(&self) -> WorkerInfo {
        self.info.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
}

/// Dropping a worker asks its thread to quit and does not wait for it:
/// the UI thread drops the old worker when a new scene opens, and joining
/// there would freeze the window until the current pass (seconds on
/// lavapipe, or a pipeline build) finished. The thread owns everything it
/// uses (its session and an `Arc` of the GPU context), so it can finish its
/// pass and exit on its own.
impl Drop for Worker {
    fn drop(&mut self) {
        self.cancel.store(true, Ordering::Relaxed);
        let _ = self.tx.send(Msg::Quit);
        drop(self.handle.take());
    }
}

/// What the render thread shares with the UI.
struct Shared {
    latest: Arc<Mutex<Option<WorkerFrame>>>,
    info: Arc<Mutex<WorkerInfo>>,
    cancel: Arc<AtomicBool>,
    repaint: Arc<dyn Fn() + Send + Sync>,
}

fn worker_loop(
    prepared: PreparedScene,
    gpu: Option<Arc<GpuContext>>,
    params: RenderParams,
    rx: Receiver<Msg>,
    sh: Shared,
) {
    let mut session = Session::new(prepared, gpu);
    session.set_params(params);
    let publish_info = |session: &Session| {
        let mut i = sh.info.lock().unwrap_or_else(|e| e.into_inner());
        i.adapter = session.adapter().map(str::to_string);
        i.gpu_error = session.gpu_error().map(str::to_string);
        i.backend = session.backend();
        i.auto_reason = session.auto_reason();
        i.ready = true;
    };
    publish_info(&session);
    (sh.repaint)();
    let mut serial = 0u64;
    let mut failed = false;
    let mut dn = DenoiseState::default();
    loop {
        // Idle (done or failed): wait for new parameters; else just drain.
        let mut next = None;
        if session.is_done() || failed {
            match rx.recv_timeout(Duration::from_millis(200)) {
                Ok(m) => next = Some(m),
                Err(RecvTimeoutError::Timeout) => continue,
                Err(RecvTimeoutError::Disconnected) => return,
            }
        }
        let mut newest = None;
        for m in next.into_iter().chain(rx.try_iter()) {
            match m {
                Msg::Quit => return,
                Msg::Params(p) => newest = Some(p),
                Msg::Denoise(on) => dn.enabled = on,
                Msg::DenoiseNow => dn.now = true,
            }
        }
        if let Some(p) = newest {
            if p != *session.params() {
                failed = false;
                dn.reset();
            }
            session.set_params(p);
        }
        if dn.due(&session) {
            dn.run(&mut session);
            serial += 1;
            publish(&session, &sh, &dn, serial, None);
            continue;
        }
        if session.is_done() || failed {
            continue;
        }
        let error = match session.step_cancellable(Some(&sh.cancel)) {
            Ok(()) => None,
            Err(e) => {
                failed = true;
                Some(crate::error_chain(&e))
            }
        };
        if sh.cancel.load(Ordering::Relaxed) {
            return;
        }
        publish_info(&session);
        serial += 1;
        publish(&session, &sh, &dn, serial, error);
    }
}

/// Publishes the session's accumulated image (and the latest denoised one).
fn publish(session: &Session, sh: &Shared, dn: &DenoiseState, serial: u64, error: Option<String>) {
    {
        let frame = WorkerFrame {
            image: Arc::new(session.image()),
            samples: session.samples(),
            stats: session.stats(),
            heat_max: session.heat_max(),
            elapsed_s: session.elapsed_s(),
            denoised: dn.denoised.clone(),
            denoise_error: dn.error.clone(),
            error,
            params: session.params().clone(),
            serial,
        };
        *sh.latest.lock().unwrap_or_else(|e| e.into_inner()) = Some(frame);
        (sh.repaint)();
    }
}

/// The worker's denoising: on or off, what was denoised last, the device.
#[derive(Default)]
struct DenoiseState {
    enabled: bool,
    now: bool,
    /// Samples per pixel of the latest denoised image (0: none yet).
    at: u32,
    denoised: Option<(Arc<Image>, u32, f64)>,
    error: Option<String>,
    denoiser: Option<crate::denoise::Denoiser>,
}

impl DenoiseState {
    /// The parameters changed: the denoised image is of another view.
    fn reset(&mut self) {
        self.at = 0;
        self.denoised = None;
    }

    /// Asked for now, or on and the view at rest: its samples reached 4× the
    /// last denoised image's (4 at first), or the accumulation is done.
    fn due(&self, s: &Session) -> bool {
        let n = s.samples();
        if n == 0 || s.params().mode != ViewMode::Render {
            return false;
        }
        if self.now {
            return true;
        }
        self.enabled && n > self.at && (n >= (4 * self.at).max(4) || s.is_done())
    }

    fn run(&mut self, s: &mut Session) {
        self.now = false;
        let start = Instant::now();
        let n = s.samples();
        let result = (|| -> Result<Image> {
            if self.denoiser.is_none() {
                self.denoiser = Some(crate::denoise::Denoiser::new()?);
            }
            // The auxiliaries need few samples: their noise is edges and
            // glass, which the denoiser prefilters.
            let aovs = s.aovs(n.min(16))?;
            let image = s.image();
            self.denoiser
                .as_ref()
                .expect("made above")
                .denoise(&image, &aovs.albedo, &aovs.normal)
        })();
        self.at = n;
        match result {
            Ok(img) => {
                self.denoised = Some((Arc::new(img), n, start.elapsed().as_secs_f64() * 1e3));
                self.error = None;
            }
            Err(e) => {
                self.error = Some(crate::error_chain(&e));
                // Without the library it will not work later either.
                self.enabled = false;
            }
        }
    }
}

/// Loads a scene file or model (OBJ, PLY, STL, OFF) and builds its k-d tree, for the viewer
/// (warnings are returned, not printed).
pub fn load(path: &std::path::Path) -> Result<(PreparedScene, Vec<String>)> {
    load_with(path, None, &crate::scene::CameraChange::default())
}

/// [`load`], a model turned by `up`, the camera changed by `camera`.
pub fn load_with(
    path: &std::path::Path,
    up: Option<crate::scene::UpAxis>,
    camera: &crate::scene::CameraChange,
) -> Result<(PreparedScene, Vec<String>)> {
    let is_model = crate::scene::is_model_file(path);
    let mut loaded = match up {
        Some(up) if is_model => crate::scene::scene_for_model_up(path, up),
        Some(_) => bail!(
            "--up applies to models (.obj, .ply, .stl, .off, .gltf, .glb), not scene files ({})",
            path.display()
        ),
        None => crate::scene::load_scene_or_model(path),
    }
    .map_err(|e| anyhow!("{e}"))?;
    camera
        .apply(&mut loaded)
        .map_err(|e| anyhow!("{}: {e}", path.display()))?;
    let prepared = PreparedScene::new(loaded.scene, crate::render::AccelKind::Kd);
    Ok((prepared, loaded.warnings))
}
