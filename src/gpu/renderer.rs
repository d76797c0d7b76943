//! The GPU renderer: scene buffers, the compute pipeline, progressive
//! dispatch and the final read-back.
//!
//! A render is split into submissions of roughly [`RAYS_PER_SUBMISSION`]
//! estimated rays (a pass of several samples over one tile of full rows), so
//! each submission stays well under a second even on lavapipe and the
//! progress callback fires regularly. A pass is one or more dispatches in a
//! single command buffer, each with its own uniform block (dynamic offset),
//! so the samples one invocation traces per dispatch can be bounded
//! ([`LavapipeLimits`]). Every sample's random numbers are
//! a pure function of (pixel, sample, dim, seed), so the image does not
//! depend on how the work is split. Workgroup rows map to tile rows through
//! a permutation ([`workgroup_row_stride`]) that keeps llvmpipe's worker
//! threads equally busy.

use super::context::GpuContext;
use super::layout::{SceneArrays, Uniforms, base_uniforms, check_tree, workgroup_row_stride};
use super::shader::{
    ComposedShader, ENTRY_POINT, FeatureSet, RAY_ENTRY_POINT, ShaderConfig, StackKind, WORKGROUP_X, WORKGROUP_Y,
};
use crate::image::Image;
use crate::kdtree::KdTree;
use crate::math::Vec3;
use crate::render::{Cancel, PreparedScene, Progress, RenderOutput};
use crate::scene::{Light, RenderSettings};
use anyhow::{Context, Result, anyhow, bail};
use std::borrow::Cow;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;
use wgpu::util::DeviceExt;

/// The start of the error for work past llvmpipe's loop limit (render and
/// ray kernel alike; `kdray bench` recognizes it).
pub const LOOP_LIMIT_MESSAGE: &str = "the kernel's loops could pass llvmpipe's loop limit (llvmpipe silently cuts every loop \
     of a SIMD group short after 65535 iterations in all)";

/// Target work per submission (estimated rays).
pub const RAYS_PER_SUBMISSION: u64 = 2_000_000;

/// Most dispatches (uniform blocks) in one submission.
pub const MAX_DISPATCHES_PER_SUBMISSION: u32 = 64;

/// Why a path-traced render is refused on the GPU: the kernel implements
/// the Whitted model only (the path tracer is CPU-only, for now), and a
/// Whitted image in its place would be a wrong image.
pub const NO_PATH_TRACER: &str = "the GPU kernel has no path tracer yet (it renders integrator = \"whitted\" \
     only): render with --backend cpu, or --backend auto, which picks the CPU for the path integrator";

/// Work limits that keep llvmpipe (lavapipe) correct.
///
/// llvmpipe's shader compiler (gallivm) ends *every* loop of a shader once
/// one shared counter of loop iterations reaches
/// `LP_MAX_TGSI_LOOP_ITERATIONS = 65535` (Mesa `lp_bld_limits.h`; the counter
/// is per SIMD group of invocations, counting an iteration whenever any lane
/// runs one). Past it the kernel silently skips lights and truncates
/// traversals. So on llvmpipe every kernel charges every loop iteration
/// against the uniform `loop_budget` ([`super::loops::lane_budget`]; how the
/// lanes' charges bound the shared counter is in [`super::loops`]) and flags its output. A
/// flagged render is redone with one sample per invocation per dispatch,
/// and fails if even that exceeds the budget, instead of returning a wrong
/// image; a scene whose every lit point must exceed it is refused before
/// rendering. Other adapters have no such limit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LavapipeLimits {
    pub samples_per_invocation: u32,
    /// SIMD lanes sharing one loop counter; 0 on adapters without a limit.
    pub lanes: u32,
    /// What one invocation may charge ([`super::loops::lane_budget`];
    /// `u32::MAX` without a limit).
    pub loop_budget: u32,
}

impl LavapipeLimits {
    /// The limits for `info`'s adapter.
    pub fn of(info: &wgpu::AdapterInfo) -> Self {
        if !info.name.contains("llvmpipe") {
            return LavapipeLimits {
                samples_per_invocation: 4,
                lanes: 0,
                loop_budget: u32::MAX,
            };
        }
        // "llvmpipe (LLVM 15.0.6, 256 bits)": the SIMD width in f32 lanes.
        let bits = info
            .name
            .split(|c: char| !c.is_ascii_digit())
            .filter_map(|t| t.parse::<u32>().ok())
            .rfind(|&b| b >= 128 && b % 32 == 0)
            .unwrap_or(512);
        LavapipeLimits {
            samples_per_invocation: 8,
            lanes: bits / 32,
            loop_budget: super::loops::lane_budget(bits / 32),
        }
    }
}

/// How the shader module is created: wgpu/naga's injected runtime checks
/// (bounds checks on every buffer and array access, loop bounding, integer
/// division guards) on or off.
///
/// Turning the checks off gained about as much as the run-to-run noise on
/// lavapipe (measurements: `docs/bench/measurements.md`), so the default
/// stays [`BoundsChecks::Checked`]: no `unsafe`, and no proof to keep true
/// whenever the kernel changes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoundsChecks {
    /// `create_shader_module`: every access is checked (always safe).
    Checked,
    /// `create_shader_module_trusted` with `ShaderRuntimeChecks::unchecked()`.
    /// Sound only because every index the kernel follows is validated on the
    /// CPU first ([`check_tree`], [`SceneArrays::check_indices`]), the stack
    /// index is guarded against `KD_STACK_SIZE`, the pixel index is bounded
    /// by the tile test, and every loop terminates on validated data.
    Unchecked,
}

/// The checks mode used by [`GpuRenderer::new`] (see the measurements on
/// [`BoundsChecks`]).
pub const DEFAULT_BOUNDS_CHECKS: BoundsChecks = BoundsChecks::Checked;

/// A scene uploaded to the GPU with its pipeline, ready to render.
pub struct GpuRenderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    ctx_errors: GpuErrors,
    /// The pipeline of `features` (a clone of the entry in `pipelines`).
    pipeline: wgpu::ComputePipeline,
    /// Every pipeline built so far, per feature set: switching back to a
    /// set (a material edit in the viewer) does not recompile.
    pipelines: HashMap<FeatureSet, wgpu::ComputePipeline>,
    /// What the active pipeline supports (a superset of `required`).
    features: FeatureSet,
    /// What the uploaded scene needs.
    required: FeatureSet,
    pipeline_layout: wgpu::PipelineLayout,
    checks: BoundsChecks,
    stack: StackKind,
    kd_stack_size: u32,
    /// SIMD lanes sharing llvmpipe's loop counter; 0 without a limit.
    lanes: u32,
    uniforms: wgpu::Buffer,
    nodes: wgpu::Buffer,
    prim_indices: wgpu::Buffer,
    triangles: wgpu::Buffer,
    normals: wgpu::Buffer,
    spheres: wgpu::Buffer,
    materials: wgpu::Buffer,
    lights: wgpu::Buffer,
    arrays_meta: SceneArrays,
    tree: KdTree,
    camera: crate::scene::Camera,
    /// The materials and lights last uploaded, so [`crate::render::Renderer::render`]
    /// re-uploads only when a scene's differ (the viewer's edits).
    uploaded: (Vec<crate::scene::Material>, Vec<Light>),
    shadow_rays_per_hit: u64,
    max_binding: u64,
    adapter: String,
    /// Bytes between per-dispatch uniform blocks (dynamic offsets).
    uniform_stride: u64,
    /// Camera samples one invocation traces per dispatch.
    samples_per_invocation: u32,
    /// Target estimated rays per submission (default
    /// [`RAYS_PER_SUBMISSION`]); smaller values give more frequent progress
    /// callbacks (an interactive viewer), never a different image.
    pub rays_per_submission: u64,
    /// The ray kernel ([`GpuRenderer::trace_rays`]), built at its first use.
    ray_pipeline: Option<wgpu::ComputePipeline>,
    /// Rays per invocation of the ray kernel: `samples_per_invocation`
    /// until a set exceeds llvmpipe's loop budget, then 1 for good.
    rays_per_invocation: u32,
}

/// A closest hit found by [`GpuRenderer::trace_rays`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayHit {
    pub t: f32,
    /// Primitive index: triangles first, then spheres (as the k-d tree's).
    pub prim: u32,
    /// Barycentrics of the triangle's second and third vertex.
    pub u: f32,
    pub v: f32,
}

/// What [`GpuRenderer::trace_rays`] returns.
#[derive(Clone, Debug)]
pub struct TracedRays {
    /// One entry per ray, `None` for a miss.
    pub hits: Vec<Option<RayHit>>,
    /// From the first submission to the mapped read-back, every attempt
    /// (the ray upload before it is not included).
    pub ms: f64,
    /// Rays each invocation traced: a render's samples per invocation, or 1
    /// after a retry past llvmpipe's loop budget (in this call or before).
    pub per_invocation: u32,
}

/// The context's asynchronous error sink, borrowed through a closure so the
/// renderer does not hold a reference to the context.
struct GpuErrors(Box<dyn Fn() -> Result<()> + Send + Sync>);

impl GpuRenderer {
    /// Uploads `prepared` and builds the pipeline with [`DEFAULT_BOUNDS_CHECKS`].
    pub fn new(ctx: &GpuContext, prepared: &PreparedScene) -> Result<GpuRenderer> {
        Self::with_checks(ctx, prepared, DEFAULT_BOUNDS_CHECKS)
    }

    /// As [`GpuRenderer::new`] with an explicit runtime-checks mode.
    pub fn with_checks(ctx: &GpuContext, prepared: &PreparedScene, checks: BoundsChecks) -> Result<GpuRenderer> {
        let scene = &prepared.scene;
        let tree = match &prepared.tree {
            Some(t) => t.clone(),
            None => KdTree::single_leaf(&crate::render::build_prims(scene)),
        };
        check_tree(&tree, scene.primitive_count()).map_err(|e| anyhow!("invalid k-d tree: {e}"))?;
        let arrays = SceneArrays::new(scene);
        arrays.check_indices().map_err(|e| anyhow!("invalid scene: {e}"))?;

        let device = ctx.device.clone();
        let limits = device.limits();
        let max_binding = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
        let sizes: [(&str, u64); 7] = [
            ("k-d nodes", std::mem::size_of_val(tree.nodes.as_slice()) as u64),
            ("k-d primitive indices", 4 * tree.prim_indices.len().max(1) as u64),
            ("triangles", std::mem::size_of_val(arrays.triangles.as_slice()) as u64),
            (
                "vertex normals",
                std::mem::size_of_val(arrays.normals.as_slice()) as u64,
            ),
            ("spheres", std::mem::size_of_val(arrays.spheres.as_slice()) as u64),
            ("materials", std::mem::size_of_val(arrays.materials.as_slice()) as u64),
            ("lights", std::mem::size_of_val(arrays.lights.as_slice()) as u64),
        ];
        for (what, size) in sizes {
            check_size(what, size, max_binding, &ctx.info.name)?;
        }

        let storage = |label: &str, contents: &[u8]| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                // COPY_DST: materials and lights are rewritten by
                // `update_materials_and_lights`.
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            })
        };
        let prim_indices_data: Vec<u32> = if tree.prim_indices.is_empty() {
            vec![0]
        } else {
            tree.prim_indices.clone()
        };
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let nodes = storage("kdray k-d nodes", bytemuck::cast_slice(&tree.nodes));
        let prim_indices = storage("kdray k-d prim indices", bytemuck::cast_slice(&prim_indices_data));
        let triangles = storage("kdray triangles", bytemuck::cast_slice(&arrays.triangles));
        let normals = storage("kdray vertex normals", bytemuck::cast_slice(&arrays.normals));
        let spheres = storage("kdray spheres", bytemuck::cast_slice(&arrays.spheres));
        let materials = storage("kdray materials", bytemuck::cast_slice(&arrays.materials));
        let lights = storage("kdray lights", bytemuck::cast_slice(&arrays.lights));
        // One uniform block per dispatch of a submission, selected with a
        // dynamic offset (several dispatches share one command buffer).
        let align = limits.min_uniform_buffer_offset_alignment.max(1) as u64;
        let uniform_stride = (std::mem::size_of::<Uniforms>() as u64).div_ceil(align) * align;
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("kdray uniforms"),
            size: uniform_stride * MAX_DISPATCHES_PER_SUBMISSION as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let lavapipe = LavapipeLimits::of(&ctx.info);
        let bind_group_layout = bind_group_layout(&device, &RENDER_BINDINGS);
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("kdray pipeline layout"),
            bind_group_layouts: &[Some(&bind_group_layout)],
            immediate_size: 0,
        });

        let kd_stack_size = ShaderConfig::for_tree_depth(tree.max_depth).kd_stack_size;
        let stack = choose_stack(kd_stack_size, limits.max_compute_workgroup_storage_size);
        let required = FeatureSet::of_scene(scene);
        let features = if std::env::var_os(ALL_FEATURES_ENV).is_some() {
            FeatureSet::ALL
        } else {
            required
        };
        let (pipeline, _) = build_pipeline(
            &device,
            &ctx.queue,
            &pipeline_layout,
            &ShaderConfig {
                kd_stack_size,
                stack,
                features,
            },
            checks,
        )?;
        if let Some(e) = pollster::block_on(scope.pop()) {
            bail!("cannot create GPU resources on {}: {e}", ctx.info.name);
        }
        ctx.check_errors()?;

        let shadow_rays_per_hit: u64 = scene
            .lights
            .iter()
            .map(|l| match l {
                Light::Point { .. } => 1,
                Light::Area { .. } => (scene.settings.light_samples as u64).pow(2),
            })
            .sum();
        let errs = ctx_error_probe(ctx);
        Ok(GpuRenderer {
            device,
            queue: ctx.queue.clone(),
            ctx_errors: errs,
            pipelines: HashMap::from([(features, pipeline.clone())]),
            pipeline,
            features,
            required,
            pipeline_layout,
            checks,
            stack,
            kd_stack_size,
            lanes: lavapipe.lanes,
            uniforms,
            nodes,
            prim_indices,
            triangles,
            normals,
            spheres,
            materials,
            lights,
            arrays_meta: arrays,
            tree,
            camera: scene.camera,
            uploaded: (scene.materials.clone(), scene.lights.clone()),
            shadow_rays_per_hit,
            max_binding,
            adapter: ctx.adapter_name(),
            uniform_stride,
            samples_per_invocation: lavapipe.samples_per_invocation,
            rays_per_submission: RAYS_PER_SUBMISSION,
            ray_pipeline: None,
            rays_per_invocation: lavapipe.samples_per_invocation,
        })
    }

    /// The features the active pipeline supports (what the CLI writes to
    /// `--stats-json`): the scene's own [`FeatureSet`] unless a render's
    /// settings or [`GpuRenderer::set_features`] asked for more.
    pub fn features(&self) -> FeatureSet {
        self.features
    }

    /// Lowers the storage-binding size renders plan their accumulation
    /// bands with (never raises it above the device's): tests use it to
    /// split small images into bands.
    pub fn limit_binding(&mut self, bytes: u64) {
        self.max_binding = self.max_binding.min(bytes);
    }

    /// Where the traversal stack lives in this renderer's kernel.
    pub fn stack_kind(&self) -> StackKind {
        self.stack
    }

    /// Switches to the pipeline for `features`, building it unless it was
    /// built before (pipelines are cached per feature set). Fails if
    /// `features` lacks something the uploaded scene uses: that kernel would
    /// render a wrong image.
    pub fn set_features(&mut self, features: FeatureSet) -> Result<()> {
        if !features.covers(&self.required) {
            bail!(
                "feature set {features:?} lacks features the scene uses ({:?})",
                self.required
            );
        }
        if let Some(p) = self.pipelines.get(&features) {
            self.pipeline = p.clone();
        } else {
            let cfg = ShaderConfig {
                kd_stack_size: self.kd_stack_size,
                stack: self.stack,
                features,
            };
            let (p, _) = self.build(&cfg)?;
            self.pipelines.insert(features, p.clone());
            self.pipeline = p;
        }
        self.features = features;
        Ok(())
    }

    /// Times a from-scratch build of the kernel for `features` (for
    /// [`super::bench::bench_specialization`]) and throws the pipeline away;
    /// the renderer's state does not change.
    ///
    /// "From scratch" includes the driver's compile, which Mesa caches on
    /// disk by SPIR-V: the timed kernel's traversal stack is sized past
    /// [`crate::kdtree::MAX_DEPTH`] (no real kernel's is) and differently on
    /// every call in the process, so its SPIR-V is new and the compile is
    /// never a cache hit. The kernel's code is otherwise the same. A
    /// workgroup-memory stack that large may not fit: the timed kernel then
    /// uses the private stack.
    pub fn time_pipeline_build(&self, features: FeatureSet) -> Result<BuildTimes> {
        static TIMED_BUILDS: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let nth = TIMED_BUILDS.fetch_add(1, Ordering::Relaxed) + 1;
        let kd_stack_size = crate::kdtree::MAX_DEPTH + nth;
        let fits = self.stack.workgroup_bytes(kd_stack_size) <= self.device.limits().max_compute_workgroup_storage_size;
        let cfg = ShaderConfig {
            kd_stack_size,
            stack: if fits { self.stack } else { StackKind::Private },
            features,
        };
        let (_, times) = self.build(&cfg)?;
        Ok(times)
    }

    /// [`build_pipeline`] with this renderer's device, layout and checks,
    /// then the device's error check.
    fn build(&self, cfg: &ShaderConfig) -> Result<(wgpu::ComputePipeline, BuildTimes)> {
        let built = build_pipeline(&self.device, &self.queue, &self.pipeline_layout, cfg, self.checks)?;
        self.ctx_errors.check()?;
        Ok(built)
    }

    /// The features the uploaded scene uses ([`FeatureSet::of_scene`]).
    pub fn required_features(&self) -> FeatureSet {
        self.required
    }

    /// Pipelines built so far (one per feature set used).
    pub fn cached_pipelines(&self) -> usize {
        self.pipelines.len()
    }

    /// The adapter this renderer runs on (name, backend, type, driver).
    pub fn adapter(&self) -> &str {
        &self.adapter
    }

    /// Sets the camera of later renders (the viewer moves it between
    /// progressive passes; nothing is re-uploaded).
    pub fn set_camera(&mut self, camera: crate::scene::Camera) {
        self.camera = camera;
    }

    /// Re-uploads the materials and lights of `scene`, which must be the
    /// uploaded scene with only material and light parameters changed (same
    /// counts; the viewer's material and light editors). A material whose
    /// kind changed widens the kernel's feature set.
    pub fn update_materials_and_lights(&mut self, scene: &crate::scene::Scene) -> Result<()> {
        let arrays = SceneArrays::new(scene);
        if arrays.materials.len() != self.arrays_meta.materials.len()
            || arrays.lights.len() != self.arrays_meta.lights.len()
        {
            bail!("material or light count changed; build a new renderer instead");
        }
        // A material may have changed kind (diffuse → glass, say): widen the
        // kernel first, so the specialized one never meets a material it
        // was compiled without (a cached pipeline makes the switch cheap).
        let required = FeatureSet::of_scene(scene);
        if !self.features.covers(&required) {
            let widened = self.features.union(&required);
            self.required = self.required.union(&required);
            self.set_features(widened)?;
        }
        self.queue
            .write_buffer(&self.materials, 0, bytemuck::cast_slice(&arrays.materials));
        self.queue
            .write_buffer(&self.lights, 0, bytemuck::cast_slice(&arrays.lights));
        self.arrays_meta = arrays;
        self.uploaded = (scene.materials.clone(), scene.lights.clone());
        self.ctx_errors.check()
    }

    /// Renders `settings.spp` samples per pixel progressively and reads the
    /// image back once at the end. `progress(done, total)` is called after
    /// every completed submission, in pixel-samples (`total = w·h·spp`).
    ///
    /// On llvmpipe a render whose invocations would exceed the driver's loop
    /// limit is redone with one sample per invocation (progress then starts
    /// again from 0), and fails if it still would (see [`LavapipeLimits`]).
    pub fn render(&mut self, settings: &RenderSettings, progress: Progress) -> Result<RenderOutput> {
        self.render_cancellable(settings, progress, None)
    }

    /// [`GpuRenderer::render`], stoppable between submissions: once `cancel`
    /// is set no further submission is made (the first always is), and the
    /// image holds what accumulated, each row normalized by the samples it
    /// got ([`RenderOutput::spp_done`] is the fewest of any row).
    pub fn render_cancellable(
        &mut self,
        settings: &RenderSettings,
        progress: Progress,
        cancel: Option<&AtomicBool>,
    ) -> Result<RenderOutput> {
        let start = Instant::now();
        // Settings may ask for more than the scene's own (a deeper
        // max_depth, shadows through glass): widen the kernel if so.
        let mut need = self.features;
        need.secondary_rays |= settings.max_depth > 1;
        need.glass_shadows |= need.glass && settings.shadows_through_glass;
        if need != self.features {
            self.set_features(need)?;
        }
        self.check_loop_floor(settings)?;
        let spi = self.samples_per_invocation;
        let (out, over_budget) = self.render_attempt(settings, progress, spi, cancel)?;
        if !over_budget {
            return Ok(out);
        }
        if spi > 1 && !out.cancelled {
            let (mut out, over_budget) = self.render_attempt(settings, progress, 1, cancel)?;
            if !over_budget {
                // The time of both attempts: what the caller waited.
                out.render_ms = start.elapsed().as_secs_f64() * 1e3;
                return Ok(out);
            }
        }
        bail!(
            "{}: {LOOP_LIMIT_MESSAGE}: an invocation passed its budget even at one sample per \
             invocation, so the image could be wrong and is not returned; render with --backend cpu, or use \
             the k-d tree instead of brute force, or fewer lights or light samples",
            self.adapter
        )
    }

    /// The loop budget each invocation may charge (`u32::MAX` where the
    /// adapter has no loop limit; [`super::loops::lane_budget`]).
    fn loop_budget(&self) -> u32 {
        if self.lanes == 0 {
            u32::MAX
        } else {
            super::loops::lane_budget(self.lanes)
        }
    }

    /// Refuses, before any rendering, a render whose every lit surface point
    /// must exceed the loop budget ([`super::loops::min_iterations_per_shading`]):
    /// on llvmpipe its image would be wrong at any split of the work.
    fn check_loop_floor(&self, settings: &RenderSettings) -> Result<()> {
        if self.lanes == 0 {
            return Ok(());
        }
        // `lights` is padded to one entry: only the first `num_lights` count.
        let lights = &self.arrays_meta.lights[..self.arrays_meta.num_lights as usize];
        let area = lights.iter().filter(|l| l.kind == super::layout::LIGHT_AREA).count() as u64;
        let point = lights.len() as u64 - area;
        let need = super::loops::min_iterations_per_shading(point, area, settings.light_samples, &self.features);
        if need > self.loop_budget() as u64 {
            bail!(
                "{}: {LOOP_LIMIT_MESSAGE}: the render is refused: lighting one surface point of this scene ({point} point and {area} area \
                 light(s), {k}×{k} samples per area light) takes at least {need} loop iterations, and this adapter \
                 allows {} per invocation (its share of the limit), so the image could be wrong; render with --backend cpu, or use fewer \
                 lights or light samples",
                self.adapter,
                self.loop_budget(),
                k = settings.light_samples,
            );
        }
        Ok(())
    }

    /// One render with `spi` samples per invocation per dispatch; also
    /// returns whether any invocation exceeded the loop budget.
    /// Refuses what the kernel cannot render (the path integrator).
    fn check_transport(settings: &RenderSettings) -> Result<()> {
        if settings.integrator == crate::scene::Integrator::Path {
            bail!("{NO_PATH_TRACER}");
        }
        Ok(())
    }

    fn render_attempt(
        &mut self,
        settings: &RenderSettings,
        progress: Progress,
        spi: u32,
        cancel: Option<&AtomicBool>,
    ) -> Result<(RenderOutput, bool)> {
        Self::check_transport(settings)?;
        let (w, h) = (settings.width, settings.height);
        if w == 0 || h == 0 || settings.spp == 0 {
            bail!("empty render: {w}×{h} at {} spp", settings.spp);
        }
        let band = band_rows(w, h, self.max_binding).ok_or_else(|| row_too_wide(w, self.max_binding, &self.adapter))?;
        let accum_size = accumulation_bytes(w, band);
        let start = Instant::now();
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let (accum, readback) = self.output_buffers("kdray accumulation", accum_size);
        let layout = self.pipeline.get_bind_group_layout(0);
        let mut entries = vec![self.uniform_entry()];
        entries.extend(
            [
                &self.nodes,
                &self.prim_indices,
                &self.triangles,
                &self.normals,
                &self.spheres,
                &self.materials,
                &self.lights,
                &accum,
            ]
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32 + 1,
                resource: b.as_entire_binding(),
            }),
        );
        let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("kdray bind group"),
            layout: &layout,
            entries: &entries,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            bail!("cannot create render buffers: {e}");
        }

        let frame = self.camera.frame(w, h);
        let base = base_uniforms(&frame, settings, &self.arrays_meta, &self.tree);
        let max_pass_samples = spi * MAX_DISPATCHES_PER_SUBMISSION;
        let total = w as u64 * h as u64 * settings.spp as u64;
        let mut done = 0u64;
        // Samples accumulated per row (a cancelled render stops between
        // passes, which may cover only some rows).
        let mut row_samples = vec![0u32; h as usize];
        let mut image = Image::new(w, h);
        let mut rays = 0f64;
        let mut budget_exceeded = false;
        let mut cancelled = false;
        // Bands of rows, each accumulated whole in the one buffer and read
        // back before the next (one band unless the image is larger than a
        // storage binding).
        let mut y0 = 0;
        while y0 < h && !cancelled {
            let rows = band.min(h - y0);
            if y0 > 0 {
                let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("kdray band clear"),
                });
                enc.clear_buffer(&accum, 0, None);
                self.queue.submit([enc.finish()]);
            }
            let plan = plan_passes(
                w,
                rows,
                settings.spp,
                1 + self.shadow_rays_per_hit,
                self.rays_per_submission,
                max_pass_samples,
            );
            for pass in &plan {
                if done > 0 && cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                    cancelled = true;
                    break;
                }
                // One dispatch per `spi` samples, each with its own uniform
                // block.
                let mut blocks = Vec::new();
                let row_stride = workgroup_row_stride(pass.rows.div_ceil(WORKGROUP_Y));
                let mut s = 0;
                while s < pass.samples {
                    let n = spi.min(pass.samples - s);
                    let u = Uniforms {
                        sample_offset: pass.sample_offset + s,
                        samples_in_pass: n,
                        tile_x: 0,
                        tile_y: y0 + pass.y0,
                        tile_w: w,
                        tile_h: pass.rows,
                        row_stride,
                        loop_budget: self.loop_budget(),
                        accum_y0: y0,
                        accum_rows: rows,
                        ..base
                    };
                    let mut block = bytemuck::bytes_of(&u).to_vec();
                    block.resize(self.uniform_stride as usize, 0);
                    blocks.extend(block);
                    s += n;
                }
                let dispatches = blocks.len() as u64 / self.uniform_stride;
                self.queue.write_buffer(&self.uniforms, 0, &blocks);
                let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("kdray render pass encoder"),
                });
                {
                    let mut cpass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                        label: Some("kdray render pass"),
                        timestamp_writes: None,
                    });
                    cpass.set_pipeline(&self.pipeline);
                    for k in 0..dispatches {
                        cpass.set_bind_group(0, &bind_group, &[(k * self.uniform_stride) as u32]);
                        cpass.dispatch_workgroups(w.div_ceil(WORKGROUP_X), pass.rows.div_ceil(WORKGROUP_Y), 1);
                    }
                }
                self.queue.submit([enc.finish()]);
                self.wait()?;
                done += pass.samples as u64 * pass.rows as u64 * w as u64;
                let band_rows = &mut row_samples[(y0 + pass.y0) as usize..(y0 + pass.y0 + pass.rows) as usize];
                for r in band_rows {
                    *r += pass.samples;
                }
                progress(done, total);
            }
            let band_pixels = rows as usize * w as usize;
            let first = y0 as usize * w as usize;
            let out = &mut image.pixels[first..first + band_pixels];
            let samples = &row_samples[y0 as usize..(y0 + rows) as usize];
            let (band_rays, flagged) = self.read_back(&accum, &readback, accumulation_bytes(w, rows), |data| {
                let acc: &[[f32; 4]] = bytemuck::cast_slice(data);
                let mut rays = 0f64;
                for (i, (p, a)) in out.iter_mut().zip(acc).enumerate() {
                    let inv = 1.0 / samples[i / w as usize].max(1) as f32;
                    *p = Vec3::new(a[0], a[1], a[2]) * inv;
                    rays += a[3] as f64;
                }
                (rays, acc[band_pixels][0] != 0.0)
            })?;
            rays += band_rays;
            budget_exceeded |= flagged;
            y0 += rows;
        }
        let spp_done = row_samples.iter().copied().min().unwrap_or(0);
        self.ctx_errors.check()?;
        Ok((
            RenderOutput {
                image,
                rays: rays as u64,
                render_ms: start.elapsed().as_secs_f64() * 1e3,
                spp_done,
                cancelled: spp_done < settings.spp,
            },
            budget_exceeded,
        ))
    }

    /// Closest hits of `rays` (origin, unit direction, `t_max`) by the
    /// kernel's traversal alone, without camera or shading
    /// (`shaders/rays.wgsl`): the GPU's ray-throughput figures, and tests of
    /// the traversal with arbitrary rays against `SceneQuery::intersect`.
    /// Submissions of at most `rays_per_submission` rays, several rays per
    /// invocation (as many as a render's samples); on llvmpipe a set that
    /// exceeds the loop limit is traced again with one ray per invocation,
    /// and fails if it still does, rather than return hits the limit may
    /// have cut short.
    ///
    /// `ms` covers every attempt; after a retry the renderer keeps one ray
    /// per invocation.
    pub fn trace_rays(&mut self, rays: &[(crate::math::Ray, f32)]) -> Result<TracedRays> {
        let k = self.rays_per_invocation;
        let (hits, ms) = self.trace_rays_attempt(rays, k)?;
        if let Some(hits) = hits {
            return Ok(TracedRays {
                hits,
                ms,
                per_invocation: k,
            });
        }
        if k > 1 {
            self.rays_per_invocation = 1;
            let (hits, more) = self.trace_rays_attempt(rays, 1)?;
            if let Some(hits) = hits {
                return Ok(TracedRays {
                    hits,
                    ms: ms + more,
                    per_invocation: 1,
                });
            }
        }
        Err(self.ray_budget_error())
    }

    fn ray_budget_error(&self) -> anyhow::Error {
        anyhow!(
            "{}: {LOOP_LIMIT_MESSAGE} (one ray: a budget of {} loop iterations), so its hit could be wrong",
            self.adapter,
            self.loop_budget()
        )
    }

    /// [`Self::trace_rays`] with `per_invocation` rays per invocation: the
    /// hits (`None` when an invocation exceeded the loop budget) and the
    /// milliseconds it took.
    fn trace_rays_attempt(
        &mut self,
        rays: &[(crate::math::Ray, f32)],
        per_invocation: u32,
    ) -> Result<(Option<Vec<Option<RayHit>>>, f64)> {
        if rays.is_empty() {
            return Ok((Some(Vec::new()), 0.0));
        }
        let pipeline = match &self.ray_pipeline {
            Some(p) => p.clone(),
            None => {
                let layout = self.device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                    label: Some("kdray ray pipeline layout"),
                    bind_group_layouts: &[Some(&bind_group_layout(&self.device, &RAY_BINDINGS))],
                    immediate_size: 0,
                });
                let cfg = ShaderConfig {
                    kd_stack_size: self.kd_stack_size,
                    stack: self.stack,
                    features: self.features,
                };
                let (p, _) = build_kernel(
                    &self.device,
                    &self.queue,
                    &layout,
                    &cfg,
                    self.checks,
                    RAY_ENTRY_POINT,
                    &RAY_BINDINGS,
                )?;
                self.ctx_errors.check()?;
                self.ray_pipeline = Some(p.clone());
                p
            }
        };
        let n = rays.len() as u64;
        let rows: Vec<[f32; 4]> = rays
            .iter()
            .flat_map(|(r, t_max)| {
                let (o, d) = (r.origin, r.dir);
                [[o.x, o.y, o.z, *t_max], [d.x, d.y, d.z, 0.0]]
            })
            .collect();
        let hits_size = (n + 1) * 16;
        check_size("rays", n * 32, self.max_binding, &self.adapter)?;
        check_size("ray hits", hits_size, self.max_binding, &self.adapter)?;
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let ray_buf = self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("kdray rays"),
            contents: bytemuck::cast_slice(&rows),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let (hits, readback) = self.output_buffers("kdray ray hits", hits_size);
        let mut entries = vec![self.uniform_entry()];
        let scene_buffers = [
            &self.nodes,
            &self.prim_indices,
            &self.triangles,
            &self.spheres,
            &ray_buf,
            &hits,
        ];
        entries.extend(
            RAY_BINDINGS
                .iter()
                .zip(scene_buffers)
                .map(|(&(binding, _), b)| wgpu::BindGroupEntry {
                    binding,
                    resource: b.as_entire_binding(),
                }),
        );
        let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("kdray ray bind group"),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            bail!("cannot create ray buffers: {e}");
        }
        let frame = self.camera.frame(1, 1);
        let base = base_uniforms(&frame, &RenderSettings::default(), &self.arrays_meta, &self.tree);
        let group = (WORKGROUP_X * WORKGROUP_Y) as u64;
        // One dispatch per submission, at most 65,535 workgroups.
        let k = per_invocation.max(1) as u64;
        let per_submission = self.rays_per_submission.clamp(group, 65_535 * group * k);
        // The ray upload (a staging copy on a discrete GPU) is not timed.
        self.queue.submit([]);
        self.wait()?;
        let start = Instant::now();
        let mut first = 0u64;
        while first < n {
            let count = per_submission.min(n - first);
            let u = Uniforms {
                tile_x: first as u32,
                tile_w: count as u32,
                samples_in_pass: k as u32,
                loop_budget: self.loop_budget(),
                ..base
            };
            self.queue.write_buffer(&self.uniforms, 0, bytemuck::bytes_of(&u));
            let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("kdray ray encoder"),
            });
            {
                let mut cpass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("kdray ray pass"),
                    timestamp_writes: None,
                });
                cpass.set_pipeline(&pipeline);
                cpass.set_bind_group(0, &bind_group, &[0]);
                cpass.dispatch_workgroups(count.div_ceil(k).div_ceil(group) as u32, 1, 1);
            }
            self.queue.submit([enc.finish()]);
            self.wait()?;
            first += count;
        }
        let (hits, ms) = self.read_back(&hits, &readback, hits_size, |data| {
            let ms = start.elapsed().as_secs_f64() * 1e3;
            let rows: &[[u32; 4]] = bytemuck::cast_slice(data);
            if rows[n as usize][0] != 0 {
                return (None, ms);
            }
            let hits = rows[..n as usize]
                .iter()
                .map(|r| {
                    (r[1] != u32::MAX).then_some(RayHit {
                        t: f32::from_bits(r[0]),
                        prim: r[1],
                        u: f32::from_bits(r[2]),
                        v: f32::from_bits(r[3]),
                    })
                })
                .collect();
            (Some(hits), ms)
        })?;
        self.ctx_errors.check()?;
        Ok((hits, ms))
    }

    /// A kernel's output buffer of `size` bytes and its mappable twin for
    /// [`Self::read_back`].
    fn output_buffers(&self, label: &str, size: u64) -> (wgpu::Buffer, wgpu::Buffer) {
        let buffer = |label: &str, usage| {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage,
                mapped_at_creation: false,
            })
        };
        (
            buffer(
                label,
                wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
            ),
            buffer(
                &format!("{label} read-back"),
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
        )
    }

    /// Binding 0: one uniform block, chosen per dispatch by a dynamic offset.
    fn uniform_entry(&self) -> wgpu::BindGroupEntry<'_> {
        wgpu::BindGroupEntry {
            binding: 0,
            resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                buffer: &self.uniforms,
                offset: 0,
                size: wgpu::BufferSize::new(std::mem::size_of::<Uniforms>() as u64),
            }),
        }
    }

    /// Copies the first `size` bytes of `src` into the mappable `readback`,
    /// waits for the device and hands the mapped bytes to `read`.
    fn read_back<T>(
        &self,
        src: &wgpu::Buffer,
        readback: &wgpu::Buffer,
        size: u64,
        read: impl FnOnce(&[u8]) -> T,
    ) -> Result<T> {
        let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("kdray read-back encoder"),
        });
        enc.copy_buffer_to_buffer(src, 0, readback, 0, size);
        self.queue.submit([enc.finish()]);
        let slice = readback.slice(..size);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.wait()?;
        rx.recv()
            .context("read-back callback dropped")?
            .map_err(|e| anyhow!("cannot map the read-back buffer: {e}"))?;
        let data = slice
            .get_mapped_range()
            .map_err(|e| anyhow!("cannot read the mapped read-back buffer: {e}"))?;
        let out = read(&data);
        drop(data);
        readback.unmap();
        Ok(out)
    }

    fn wait(&self) -> Result<()> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| anyhow!("GPU wait failed: {e}"))?;
        self.ctx_errors.check()
    }
}

impl GpuErrors {
    fn check(&self) -> Result<()> {
        (self.0)()
    }
}

fn ctx_error_probe(ctx: &GpuContext) -> GpuErrors {
    let sink = ctx.error_sink();
    GpuErrors(Box::new(move || super::context::drain_errors(&sink)))
}

/// Setting this environment variable makes [`GpuRenderer::new`] build the
/// all-features kernel instead of the scene's specialized one (for
/// comparisons).
pub const ALL_FEATURES_ENV: &str = "KDRAY_GPU_ALL_FEATURES";

/// `KDRAY_GPU_STACK=workgroup` selects the workgroup-memory traversal stack.
pub const STACK_ENV: &str = "KDRAY_GPU_STACK";

/// The private stack unless `KDRAY_GPU_STACK=workgroup` asks for the
/// workgroup-memory one and the adapter's workgroup memory holds it.
///
/// The workgroup stack was slower than the private one on lavapipe
/// (measurements: `docs/bench/measurements.md`), so private stays the
/// default.
fn choose_stack(kd_stack_size: u32, max_workgroup_bytes: u32) -> StackKind {
    match std::env::var(STACK_ENV).as_deref() {
        Ok("workgroup") if StackKind::Workgroup.workgroup_bytes(kd_stack_size) <= max_workgroup_bytes => {
            StackKind::Workgroup
        }
        _ => StackKind::Private,
    }
}

/// Times of one pipeline build (see [`build_pipeline`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct BuildTimes {
    /// Composing the WGSL and validating it with naga.
    pub compose_ms: f64,
    /// `create_shader_module` (wgpu's own naga front end and validation).
    pub module_ms: f64,
    /// `create_compute_pipeline` (translation to SPIR-V and the driver's
    /// compile) and one empty dispatch, up to the device being idle again:
    /// llvmpipe compiles the kernel with LLVM at its first dispatch, not at
    /// pipeline creation (see [`warm_up`]).
    pub pipeline_ms: f64,
}

/// Storage bindings of the render kernel (binding, writable), after the
/// uniform block at binding 0: the scene arrays 1–7 and the accumulation
/// buffer 8 (`shaders/common.wgsl`).
const RENDER_BINDINGS: [(u32, bool); 8] = [
    (1, false),
    (2, false),
    (3, false),
    (4, false),
    (5, false),
    (6, false),
    (7, false),
    (8, true),
];

/// Storage bindings of the ray kernel (`shaders/rays.wgsl`): what the
/// traversal reads (nodes, primitive indices, triangles, spheres), the
/// rays (9) and the hits (10). Six, within wgpu's default limit of eight
/// storage buffers per stage.
const RAY_BINDINGS: [(u32, bool); 6] = [(1, false), (2, false), (3, false), (5, false), (9, false), (10, true)];

/// The bind group layout of a kernel: the uniform block at binding 0
/// (one block per dispatch, a dynamic offset), then `storage`.
fn bind_group_layout(device: &wgpu::Device, storage: &[(u32, bool)]) -> wgpu::BindGroupLayout {
    let mut entries = vec![wgpu::BindGroupLayoutEntry {
        binding: 0,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: true,
            min_binding_size: wgpu::BufferSize::new(std::mem::size_of::<Uniforms>() as u64),
        },
        count: None,
    }];
    entries.extend(storage.iter().map(|&(binding, writable)| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only: !writable },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }));
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("kdray bind group layout"),
        entries: &entries,
    })
}

/// Composes, validates and builds the render kernel for `cfg`.
fn build_pipeline(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    layout: &wgpu::PipelineLayout,
    cfg: &ShaderConfig,
    checks: BoundsChecks,
) -> Result<(wgpu::ComputePipeline, BuildTimes)> {
    build_kernel(device, queue, layout, cfg, checks, ENTRY_POINT, &RENDER_BINDINGS)
}

/// Composes, validates and builds entry point `entry` of the kernel for
/// `cfg`, whose storage bindings are `bindings`.
#[allow(clippy::too_many_arguments)]
fn build_kernel(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    layout: &wgpu::PipelineLayout,
    cfg: &ShaderConfig,
    checks: BoundsChecks,
    entry: &str,
    bindings: &[(u32, bool)],
) -> Result<(wgpu::ComputePipeline, BuildTimes)> {
    let t0 = Instant::now();
    let shader = ComposedShader::compose(cfg);
    // Validate with naga first: errors then name the WGSL file and line.
    shader.validate().map_err(|e| anyhow!("kdray shader: {e}"))?;
    let t1 = Instant::now();
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let desc = wgpu::ShaderModuleDescriptor {
        label: Some("kdray kernel"),
        source: wgpu::ShaderSource::Wgsl(Cow::Borrowed(&shader.source)),
    };
    let module = match checks {
        BoundsChecks::Checked => device.create_shader_module(desc),
        BoundsChecks::Unchecked => create_unchecked_module(device, desc),
    };
    let t2 = Instant::now();
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(if entry == ENTRY_POINT {
            "kdray render pipeline"
        } else {
            "kdray ray pipeline"
        }),
        layout: Some(layout),
        module: &module,
        entry_point: Some(entry),
        compilation_options: wgpu::PipelineCompilationOptions {
            constants: &[],
            zero_initialize_workgroup_memory: false,
        },
        cache: None,
    });
    warm_up(device, queue, &pipeline, bindings);
    let _ = device.poll(wgpu::PollType::wait_indefinitely());
    let t3 = Instant::now();
    if let Some(e) = pollster::block_on(scope.pop()) {
        bail!("cannot create the `{entry}` pipeline: {e}");
    }
    let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
    Ok((
        pipeline,
        BuildTimes {
            compose_ms: ms(t0, t1),
            module_ms: ms(t1, t2),
            pipeline_ms: ms(t2, t3),
        },
    ))
}

/// Dispatches `pipeline` once over an empty tile (all-zero uniforms:
/// `tile_w = 0`, so every invocation returns at once) with placeholder
/// buffers.
///
/// llvmpipe JIT-compiles a compute kernel at its first dispatch (Mesa keeps
/// the result in its on-disk shader cache): about 0.35 s for the bunny's
/// kernel, measured as a first render of 740 ms against 370 ms once cached.
/// Doing it here puts that time in the pipeline build, so a render's time
/// does not depend on the state of the driver's cache.
fn warm_up(device: &wgpu::Device, queue: &wgpu::Queue, pipeline: &wgpu::ComputePipeline, bindings: &[(u32, bool)]) {
    let uniforms = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("kdray warm-up uniforms"),
        contents: &[0u8; std::mem::size_of::<Uniforms>()],
        usage: wgpu::BufferUsages::UNIFORM,
    });
    // Large enough for one element of every array the kernel binds; one
    // buffer for all read-only bindings, one per writable binding.
    let placeholder = |label: &str| {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: 256,
            usage: wgpu::BufferUsages::STORAGE,
            mapped_at_creation: false,
        })
    };
    let read_only = placeholder("kdray warm-up inputs");
    let writable: Vec<wgpu::Buffer> = bindings
        .iter()
        .filter(|b| b.1)
        .map(|_| placeholder("kdray warm-up output"))
        .collect();
    let mut outputs = writable.iter();
    let mut entries = vec![wgpu::BindGroupEntry {
        binding: 0,
        resource: uniforms.as_entire_binding(),
    }];
    entries.extend(bindings.iter().map(|&(binding, w)| wgpu::BindGroupEntry {
        binding,
        resource: if w {
            outputs
                .next()
                .expect("one buffer per writable binding")
                .as_entire_binding()
        } else {
            read_only.as_entire_binding()
        },
    }));
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("kdray warm-up bind group"),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &entries,
    });
    let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
        label: Some("kdray warm-up encoder"),
    });
    {
        let mut cpass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("kdray warm-up pass"),
            timestamp_writes: None,
        });
        cpass.set_pipeline(pipeline);
        cpass.set_bind_group(0, &bind_group, &[0]);
        cpass.dispatch_workgroups(1, 1, 1);
    }
    queue.submit([enc.finish()]);
}

#[allow(unsafe_code)]
fn create_unchecked_module(device: &wgpu::Device, desc: wgpu::ShaderModuleDescriptor) -> wgpu::ShaderModule {
    // SAFETY: see `BoundsChecks::Unchecked`: every buffer index the kernel
    // uses is validated on the CPU before upload (tree children, leaf
    // ranges, primitive ids, material and normal indices), array indices are
    // guarded (stack) or bounded by uniform counts, and all loops terminate.
    unsafe { device.create_shader_module_trusted(desc, wgpu::ShaderRuntimeChecks::unchecked()) }
}

/// Refuses a buffer larger than one storage binding, with the figures and
/// the way out. Scene buffers (nodes, triangles, ...) are not split: a
/// scene that needs it (about 2.8 M triangles on lavapipe's 128 MiB) renders
/// on the CPU; images are split into bands instead ([`band_rows`]).
fn check_size(what: &str, size: u64, max: u64, adapter: &str) -> Result<()> {
    if size > max {
        bail!(
            "the {what} need {:.1} MiB of GPU storage, more than the {:.1} MiB one buffer binding may have \
             on {adapter} (kdray does not split scene buffers): use --backend cpu, or a smaller scene",
            size as f64 / 1048576.0,
            max as f64 / 1048576.0
        );
    }
    Ok(())
}

/// Bytes of the GPU accumulation buffer for `rows` rows of a `w`-pixel-wide
/// image: one `vec4<f32>` per pixel plus one status element (the
/// loop-budget flag).
pub fn accumulation_bytes(w: u32, rows: u32) -> u64 {
    (w as u64 * rows as u64 + 1) * 16
}

/// The most rows of a `w`-wide image one accumulation buffer of at most
/// `max_binding` bytes holds (all `h` when the image fits); `None` when not
/// even one row does. Larger images render band by band, so the image's
/// size is limited by host memory, not by one binding.
pub fn band_rows(w: u32, h: u32, max_binding: u64) -> Option<u32> {
    let per_row = w as u64 * 16;
    let rows = (max_binding.saturating_sub(16) / per_row.max(1)).min(h as u64) as u32;
    (rows > 0).then_some(rows)
}

fn row_too_wide(w: u32, max_binding: u64, adapter: &str) -> anyhow::Error {
    anyhow!(
        "one row of a {w}-pixel-wide image needs {:.1} MiB of GPU storage, more than the {:.1} MiB one buffer \
         binding may have on {adapter}: render a narrower image, or use --backend cpu",
        accumulation_bytes(w, 1) as f64 / 1048576.0,
        max_binding as f64 / 1048576.0
    )
}

/// Fails, stating the figures, when a `w × h` render cannot run on `ctx`'s
/// device because not even one image row fits a storage binding (checked
/// before the scene is uploaded and the kernel compiled). The host memory
/// the image needs is the caller's check (`kdray render` makes it).
pub fn check_image_fits(ctx: &GpuContext, w: u32, h: u32) -> Result<()> {
    let limits = ctx.device.limits();
    let max = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
    band_rows(w, h, max)
        .map(|_| ())
        .ok_or_else(|| row_too_wide(w, max, &ctx.info.name))
}

/// One submission: `samples` samples starting at `sample_offset`, over rows
/// `y0 .. y0 + rows` of the full width.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pass {
    pub sample_offset: u32,
    pub samples: u32,
    pub y0: u32,
    pub rows: u32,
}

/// Splits a render into submissions of about `target` estimated rays
/// (`rays_per_sample` per camera sample): several samples per
/// pass for small images, tiles of whole rows (multiples of the workgroup
/// height) when one sample of the full frame is already too much.
pub fn plan_passes(w: u32, h: u32, spp: u32, rays_per_sample: u64, target: u64, max_samples: u32) -> Vec<Pass> {
    let target = target.max(1);
    let per_sample_frame = w as u64 * h as u64 * rays_per_sample.max(1);
    let mut out = Vec::new();
    if per_sample_frame <= target {
        let k = (target / per_sample_frame).clamp(1, spp.min(max_samples.max(1)) as u64) as u32;
        let mut s = 0;
        while s < spp {
            let n = k.min(spp - s);
            out.push(Pass {
                sample_offset: s,
                samples: n,
                y0: 0,
                rows: h,
            });
            s += n;
        }
    } else {
        let per_row = w as u64 * rays_per_sample.max(1);
        let rows = ((target / per_row).min(h as u64) as u32 / WORKGROUP_Y * WORKGROUP_Y).max(WORKGROUP_Y);
        for s in 0..spp {
            let mut y = 0;
            while y < h {
                let r = rows.min(h - y);
                out.push(Pass {
                    sample_offset: s,
                    samples: 1,
                    y0: y,
                    rows: r,
                });
                y += r;
            }
        }
    }
    out
}

impl crate::render::Renderer for GpuRenderer {
    /// Renders with `prepared`'s camera, materials and lights, uploading
    /// those that changed since the last call; its geometry must be the
    /// uploaded scene's (same primitive counts, else an error).
    fn render(&mut self, prepared: &PreparedScene, s: &RenderSettings, p: Progress, c: Cancel) -> Result<RenderOutput> {
        let scene = &prepared.scene;
        if scene.triangles.len() as u32 != self.arrays_meta.num_triangles
            || scene.spheres.len() as u32 != self.arrays_meta.num_spheres
        {
            bail!("this GPU renderer was opened for another scene (primitive counts differ)");
        }
        if self.uploaded.0 != scene.materials || self.uploaded.1 != scene.lights {
            self.update_materials_and_lights(scene)?;
        }
        self.set_camera(scene.camera);
        self.render_cancellable(s, p, c)
    }

    fn backend(&self) -> crate::render::Backend {
        crate::render::Backend::Gpu
    }

    fn adapter(&self) -> Option<String> {
        Some(self.adapter.clone())
    }

    fn features(&self) -> Option<FeatureSet> {
        Some(GpuRenderer::features(self))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn covered(plan: &[Pass], w: u32, h: u32, spp: u32, r: u64, target: u64) -> bool {
        let mut count = vec![0u32; (h * spp) as usize];
        for p in plan {
            for s in p.sample_offset..p.sample_offset + p.samples {
                for y in p.y0..p.y0 + p.rows {
                    count[(s * h + y) as usize] += 1;
                }
            }
            // Within the target, unless one block of workgroup rows alone exceeds it.
            let rays = p.samples as u64 * p.rows as u64 * w as u64 * r;
            assert!(rays <= target.max(w as u64 * WORKGROUP_Y as u64 * r), "{p:?}");
        }
        count.iter().all(|&c| c == 1)
    }

    #[test]
    fn plans_cover_every_row_and_sample_once() {
        for (w, h, spp, r, target) in [
            (64, 48, 4, 2, RAYS_PER_SUBMISSION),
            (320, 240, 16, 2, RAYS_PER_SUBMISSION),
            (1920, 1080, 3, 5, RAYS_PER_SUBMISSION),
            (7, 3, 100, 1, RAYS_PER_SUBMISSION),
            (64, 48, 5, 3, 5000),
            (64, 48, 5, 3, 1),
        ] {
            let plan = plan_passes(w, h, spp, r, target, 64);
            assert!(plan.iter().all(|p| p.samples <= 64));
            assert!(covered(&plan, w, h, spp, r, target), "{w}x{h} {spp} spp: {plan:?}");
        }
    }

    /// A scene buffer over the binding limit is refused with both figures
    /// and the way out.
    #[test]
    fn oversized_scene_buffers_are_refused_with_the_figures() {
        // 3 M triangles of 48 bytes against lavapipe's 128 MiB.
        let err = check_size("triangles", 3_000_000 * 48, 128 << 20, "llvmpipe").unwrap_err();
        let msg = format!("{err:#}");
        assert!(
            msg.contains("the triangles need 137.3 MiB")
                && msg.contains("the 128.0 MiB one buffer binding may have on llvmpipe")
                && msg.contains("--backend cpu"),
            "{msg}"
        );
        check_size("triangles", 128 << 20, 128 << 20, "llvmpipe").unwrap();
    }

    /// Bands hold as many rows as one binding allows, and every band's
    /// buffer (status element included) fits it.
    #[test]
    fn bands_fit_the_binding() {
        const MIB128: u64 = 128 << 20;
        // The 4000 × 3000 image (183 MiB) in two bands on lavapipe.
        let band = band_rows(4000, 3000, MIB128).unwrap();
        assert_eq!(band, 2097);
        assert!(accumulation_bytes(4000, band) <= MIB128 && accumulation_bytes(4000, band + 1) > MIB128);
        assert_eq!(3000u32.div_ceil(band), 2);
        // An image that fits is one band; a row that does not is refused.
        assert_eq!(band_rows(640, 480, MIB128), Some(480));
        assert_eq!(band_rows(16384, 16384, MIB128), Some(511));
        assert_eq!(band_rows(100, 10, 100 * 16), None);
        assert_eq!(band_rows(100, 10, 100 * 16 + 16), Some(1));
    }
}
