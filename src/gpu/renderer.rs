//! The GPU renderer: scene buffers and their uploads, the kernel chosen
//! for the scene's features (pipelines cached per feature set), and the
//! [`crate::render::Renderer`] contract. The render loop is in
//! [`super::dispatch`], pipeline builds in [`super::pipeline`], pass and
//! band planning in [`super::passes`], the ray kernel in [`super::rays`].
//!
//! A render is split into submissions sized by the time the previous ones
//! took ([`super::submit`]: about [`super::submit::TARGET_SUBMISSION_MS`]
//! each, far inside a driver watchdog's limit, the first two small), the
//! next queued before the last is waited for. A submission is a pass of
//! whole samples over every 8×8 block of a band of rows, or one sample of
//! an interleaved subset of the blocks ([`super::passes::BandPlan`]); it is
//! one or more dispatches in a single command buffer, each with its own
//! uniform block (dynamic offset), so the samples one invocation traces per
//! dispatch can be bounded ([`LavapipeLimits`]); a dispatch's slices (its
//! `z`) trace different samples into copies of the accumulation, so a small
//! image still gives a large GPU enough workgroups. Every sample's random
//! numbers are a pure function of (pixel, sample, dim, seed) and sums are
//! exact integers, so the image does not depend on how the work is split.
//! Workgroup rows map to block rows through a permutation
//! ([`super::arrays::workgroup_row_stride`]) that keeps llvmpipe's worker
//! threads equally busy.
//!
//! A submission is checked when it is done (its status word, its wait's
//! bound, the device): a GPU fault is an error ([`super::fault`]), never an
//! image, and the renderer refuses further renders.

use super::arrays::{SceneArrays, TextureArrays, check_tree, nonempty_bytes};
use super::context::GpuContext;
use super::layout::Uniforms;
use super::passes::check_size;
use super::pipeline::{
    ALL_FEATURES_ENV, BuildTimes, KernelTarget, bind_group_layout, build_pipeline, choose_stack, render_bindings,
};
use super::shader::{FeatureSet, ShaderConfig, StackKind, StackPush};
use crate::kdtree::KdTree;
use crate::render::{PreparedScene, RenderOutput};
use crate::scene::Light;
use anyhow::{Result, anyhow, bail};
use std::collections::HashMap;
use std::sync::atomic::Ordering;
use wgpu::util::DeviceExt;

/// The start of the error for work past llvmpipe's loop limit (render and
/// ray kernel alike; `kdray bench` recognizes it).
pub const LOOP_LIMIT_MESSAGE: &str = "the kernel's loops could pass llvmpipe's loop limit (llvmpipe silently cuts every loop \
     of a SIMD group short after 65535 iterations in all)";

/// Most dispatches (uniform blocks) in one submission.
pub const MAX_DISPATCHES_PER_SUBMISSION: u32 = 64;

/// Workgroups a dispatch should have to keep a large GPU full: an H100
/// holds about 4,200 workgroups of 64 invocations at once (132 SMs × 2,048
/// threads), and twice that keeps the dispatch's tail (its last
/// workgroups, while the rest of the GPU has finished) a small part of it.
/// A band with fewer blocks gets more dispatch slices (copies of the
/// accumulation), up to [`MAX_ACCUMULATION_COPIES`].
pub const TARGET_WORKGROUPS: u64 = 8192;

/// Most accumulation copies (dispatch slices) on a hardware GPU. A CPU
/// adapter (llvmpipe) gets one: its few threads are full with any image,
/// and each copy is memory to clear, fill and add up.
pub const MAX_ACCUMULATION_COPIES: u32 = 8;

/// Statistics of the last render's submissions ([`GpuRenderer::last_submissions`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct SubmissionStats {
    /// Submissions made (render passes; not the read-backs).
    pub submissions: u32,
    /// The longest submission's GPU time, and all of them together (ms).
    pub max_ms: f64,
    pub total_ms: f64,
    /// Times came from GPU timestamps (else the wall clock).
    pub timestamps: bool,
    /// Accumulation copies (dispatch slices) of the last band.
    pub copies: u32,
    /// The most workgroups one dispatch had.
    pub max_workgroups: u64,
    /// Pixel-samples (renders) or rays (the ray kernel) of the first
    /// submission, sized before any was timed.
    pub first_units: u64,
    /// Samples an invocation traced per dispatch at most, and the render
    /// attempts it took (llvmpipe: an attempt past the loop budget stops
    /// at once and the next has half the samples per invocation).
    pub samples_per_invocation: u32,
    pub attempts: u32,
}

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
/// flagged render stops at the first flagged submission and is redone with
/// half the samples per invocation per dispatch, down to one, and fails if
/// even one exceeds the budget, instead of returning a wrong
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
    pub(super) device: wgpu::Device,
    pub(super) queue: wgpu::Queue,
    pub(super) ctx_errors: GpuErrors,
    /// The pipeline of `features` (a clone of the entry in `pipelines`).
    pub(super) pipeline: wgpu::ComputePipeline,
    /// Every pipeline built so far, per feature set: switching back to a
    /// set (a material edit in the viewer) does not recompile.
    pub(super) pipelines: HashMap<FeatureSet, wgpu::ComputePipeline>,
    /// What the active pipeline supports (a superset of `required`).
    pub(super) features: FeatureSet,
    /// What the uploaded scene needs.
    pub(super) required: FeatureSet,
    /// Some primitive of the uploaded scene emits ([`FeatureSet::emits`]).
    pub(super) emits: bool,
    pub(super) pipeline_layout: wgpu::PipelineLayout,
    /// The storage bindings of `pipeline_layout` (with the texture buffers
    /// where the device has room: [`render_bindings`]).
    pub(super) render_bindings: Vec<(u32, bool)>,
    pub(super) checks: BoundsChecks,
    pub(super) stack: StackKind,
    pub(super) push: StackPush,
    pub(super) kd_stack_size: u32,
    /// SIMD lanes sharing llvmpipe's loop counter; 0 without a limit.
    pub(super) lanes: u32,
    pub(super) uniforms: wgpu::Buffer,
    pub(super) nodes: wgpu::Buffer,
    pub(super) prim_indices: wgpu::Buffer,
    pub(super) triangles: wgpu::Buffer,
    pub(super) normals: wgpu::Buffer,
    pub(super) spheres: wgpu::Buffer,
    pub(super) materials: wgpu::Buffer,
    pub(super) lights: wgpu::Buffer,
    /// The texture buffers (`arrays::TextureArrays`): uvs, headers, texels.
    pub(super) texture_buffers: [wgpu::Buffer; 3],
    /// The environment map (`arrays::environment_rows`).
    pub(super) environment: wgpu::Buffer,
    pub(super) arrays_meta: SceneArrays,
    pub(super) tree: KdTree,
    pub(super) camera: crate::scene::Camera,
    /// The materials and lights last uploaded, so [`crate::render::Renderer::render`]
    /// re-uploads only when a scene's differ (the viewer's edits).
    pub(super) uploaded: (Vec<crate::scene::Material>, Vec<Light>),
    /// The environment map uploaded to binding 14.
    pub(super) uploaded_environment: Option<std::sync::Arc<crate::scene::EnvironmentMap>>,
    pub(super) shadow_rays_per_hit: u64,
    pub(super) max_binding: u64,
    pub(super) adapter: String,
    /// Bytes between per-dispatch uniform blocks (dynamic offsets).
    pub(super) uniform_stride: u64,
    /// Camera samples one invocation traces per dispatch.
    pub(super) samples_per_invocation: u32,
    /// The most estimated rays (camera rays plus one shadow ray per light
    /// sample) a submission may have; unlimited by default, where the
    /// time target alone sizes submissions. Smaller values give more
    /// frequent progress callbacks (an interactive viewer) and, in tests,
    /// many submissions; never a different image.
    pub rays_per_submission: u64,
    /// The GPU time a submission is sized to take (default
    /// [`super::submit::TARGET_SUBMISSION_MS`], on a CPU adapter
    /// [`super::submit::CPU_ADAPTER_TARGET_MS`]); never a different image.
    pub target_submission_ms: f64,
    /// The least time a submission is waited for before it is a GPU fault
    /// (default [`super::submit::WAIT_FLOOR`], on a CPU adapter
    /// [`super::submit::CPU_ADAPTER_WAIT_FLOOR`]; tests lower it).
    pub wait_floor: std::time::Duration,
    /// Most accumulation copies (dispatch slices) per band: 1 on a CPU
    /// adapter, [`MAX_ACCUMULATION_COPIES`] elsewhere; never a different
    /// image (tests raise it on lavapipe).
    pub max_accumulation_copies: u32,
    /// Read-back slots and timestamp queries of the submissions.
    pub(super) submit_res: super::submit::SubmitResources,
    /// The disk cache of compiled pipelines (the context's).
    pub(super) disk_cache: Option<std::sync::Arc<super::cache::PipelineDiskCache>>,
    /// A test's fault hook in every kernel built from now on.
    pub(super) fault_hook: Option<super::fault::FaultHook>,
    /// The GPU fault that ended a render: every later render is refused.
    pub(super) faulted: Option<String>,
    /// The last status token handed out (tokens are never 0).
    pub(super) token: u32,
    /// The last render's submissions.
    pub(super) stats: SubmissionStats,
    /// The ray kernel ([`GpuRenderer::trace_rays`]), built at its first use.
    pub(super) ray_pipeline: Option<wgpu::ComputePipeline>,
    /// Rays per invocation of the ray kernel: `samples_per_invocation`
    /// until a set exceeds llvmpipe's loop budget, then 1 for good.
    pub(super) rays_per_invocation: u32,
}

/// The context's asynchronous error sink, borrowed through a closure so the
/// renderer does not hold a reference to the context.
pub(super) struct GpuErrors(Box<dyn Fn() -> Result<()> + Send + Sync>);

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
        let tex = TextureArrays::new(scene, max_binding)
            .map_err(|e| anyhow!("cannot upload the textures to {}: {e}", ctx.info.name))?;
        let env_rows = super::arrays::environment_rows(scene);
        let sizes: [(&str, u64); 11] = [
            (
                "environment map (16 bytes a texel)",
                std::mem::size_of_val(env_rows.as_slice()) as u64,
            ),
            ("k-d nodes", std::mem::size_of_val(tree.nodes.as_slice()) as u64),
            ("k-d primitive indices", nonempty_bytes(&tree.prim_indices).len() as u64),
            ("triangles", nonempty_bytes(&arrays.triangles).len() as u64),
            ("vertex normals", nonempty_bytes(&arrays.normals).len() as u64),
            ("spheres", nonempty_bytes(&arrays.spheres).len() as u64),
            ("materials", nonempty_bytes(&arrays.materials).len() as u64),
            ("lights", nonempty_bytes(&arrays.lights).len() as u64),
            ("texture coordinates", std::mem::size_of_val(tex.uvs.as_slice()) as u64),
            ("texture headers", std::mem::size_of_val(tex.textures.as_slice()) as u64),
            (
                "texels (8 bytes each, all textures)",
                std::mem::size_of_val(tex.texels.as_slice()) as u64,
            ),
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
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let nodes = storage("kdray k-d nodes", bytemuck::cast_slice(&tree.nodes));
        let prim_indices = storage("kdray k-d prim indices", &nonempty_bytes(&tree.prim_indices));
        let triangles = storage("kdray triangles", &nonempty_bytes(&arrays.triangles));
        let normals = storage("kdray vertex normals", &nonempty_bytes(&arrays.normals));
        let spheres = storage("kdray spheres", &nonempty_bytes(&arrays.spheres));
        let materials = storage("kdray materials", &nonempty_bytes(&arrays.materials));
        let lights = storage("kdray lights", &nonempty_bytes(&arrays.lights));
        let texture_buffers = [
            storage("kdray texture coordinates", bytemuck::cast_slice(&tex.uvs)),
            storage("kdray texture headers", bytemuck::cast_slice(&tex.textures)),
            storage("kdray texels", bytemuck::cast_slice(&tex.texels)),
        ];
        let environment = storage("kdray environment map", bytemuck::cast_slice(&env_rows));
        // One uniform block per dispatch of a submission, selected with a
        // dynamic offset (several dispatches share one command buffer).
        let align = limits.min_uniform_buffer_offset_alignment.max(1) as u64;
        let uniform_stride = (std::mem::size_of::<Uniforms>() as u64).div_ceil(align) * align;
        // Two regions of blocks: a submission writes one while the one
        // queued before it may still read the other.
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("kdray uniforms"),
            size: uniform_stride * MAX_DISPATCHES_PER_SUBMISSION as u64 * super::submit::IN_FLIGHT as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let lavapipe = LavapipeLimits::of(&ctx.info);
        let render_bindings = render_bindings(limits.max_storage_buffers_per_shader_stage);
        let bind_group_layout = bind_group_layout(&device, &render_bindings);
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("kdray pipeline layout"),
            bind_group_layouts: &[Some(&bind_group_layout)],
            immediate_size: 0,
        });

        let kd_stack_size = ShaderConfig::for_tree_depth(tree.max_depth).kd_stack_size;
        let push = StackPush::for_adapter(&ctx.info);
        let stack = choose_stack(push.slots(kd_stack_size), limits.max_compute_workgroup_storage_size);
        let required = FeatureSet::of_scene(scene);
        let features = if std::env::var_os(ALL_FEATURES_ENV).is_some() {
            fit_bindings(FeatureSet::ALL, required, &render_bindings)
        } else {
            required
        };
        let adapter = ctx.adapter_name();
        let target = KernelTarget {
            device: &device,
            queue: &ctx.queue,
            layout: &pipeline_layout,
            checks,
            cache: ctx.pipeline_cache.as_deref(),
            adapter: &adapter,
        };
        let (pipeline, _) = build_pipeline(
            target,
            &ShaderConfig {
                kd_stack_size,
                stack,
                push,
                features,
                fault: None,
            },
            &render_bindings,
        )
        .map_err(|e| anyhow!("{e:#} (on {})", ctx.info.name))?;
        if let Some(e) = pollster::block_on(scope.pop()) {
            bail!("cannot create GPU resources on {}: {e}", ctx.info.name);
        }
        ctx.check_errors()?;

        let shadow_rays_per_hit: u64 = scene
            .lights
            .iter()
            .map(|l| match l {
                Light::Point { .. } => 1,
                Light::Area(_) => (scene.settings.light_samples as u64).pow(2),
            })
            .sum();
        let errs = ctx_error_probe(ctx);
        let submit_res = super::submit::SubmitResources::new(&device, &ctx.queue);
        Ok(GpuRenderer {
            device,
            queue: ctx.queue.clone(),
            ctx_errors: errs,
            pipelines: HashMap::from([(features, pipeline.clone())]),
            pipeline,
            features,
            required,
            emits: FeatureSet::emits(scene),
            pipeline_layout,
            render_bindings,
            checks,
            stack,
            push,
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
            texture_buffers,
            environment,
            arrays_meta: arrays,
            tree,
            camera: scene.camera,
            uploaded: (scene.materials.clone(), scene.lights.clone()),
            uploaded_environment: scene.environment.clone(),
            shadow_rays_per_hit,
            max_binding,
            adapter,
            uniform_stride,
            samples_per_invocation: lavapipe.samples_per_invocation,
            rays_per_submission: u64::MAX,
            target_submission_ms: if ctx.info.device_type == wgpu::DeviceType::Cpu {
                super::submit::CPU_ADAPTER_TARGET_MS
            } else {
                super::submit::TARGET_SUBMISSION_MS
            },
            wait_floor: if ctx.info.device_type == wgpu::DeviceType::Cpu {
                super::submit::CPU_ADAPTER_WAIT_FLOOR
            } else {
                super::submit::WAIT_FLOOR
            },
            max_accumulation_copies: if ctx.info.device_type == wgpu::DeviceType::Cpu {
                1
            } else {
                MAX_ACCUMULATION_COPIES
            },
            submit_res,
            disk_cache: ctx.pipeline_cache.clone(),
            fault_hook: None,
            faulted: None,
            token: 0,
            stats: SubmissionStats::default(),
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

    /// How this renderer's traversal pushes ([`StackPush::for_adapter`]).
    pub fn stack_push(&self) -> StackPush {
        self.push
    }

    /// Switches to the pipeline for `features`, building it unless it was
    /// built before (pipelines are cached per feature set). Fails if
    /// `features` lacks something the uploaded scene uses: that kernel would
    /// render a wrong image. `features.path` is not taken from the caller:
    /// the integrator is a mode of the render settings, not a capability
    /// (a path kernel cannot render Whitted), so the kernel keeps the mode
    /// of the last render (of the scene's settings before the first);
    /// `FeatureSet::ALL` is then every feature in that mode.
    pub fn set_features(&mut self, features: FeatureSet) -> Result<()> {
        self.set_kernel(FeatureSet {
            path: self.features.path,
            ..features
        })
    }

    /// [`Self::set_features`] with the mode as given (`render_uploaded`
    /// switches it to the settings').
    pub(super) fn set_kernel(&mut self, features: FeatureSet) -> Result<()> {
        let features = fit_bindings(features, self.required, &self.render_bindings);
        // The mode is the settings' (either integrator renders the scene).
        let required = FeatureSet {
            path: features.path,
            ..self.required
        };
        if !features.covers(&required) {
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
                push: self.push,
                features,
                fault: self.fault_hook,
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
        let fits = self.stack.workgroup_bytes(self.push.slots(kd_stack_size))
            <= self.device.limits().max_compute_workgroup_storage_size;
        let cfg = ShaderConfig {
            kd_stack_size,
            stack: if fits { self.stack } else { StackKind::Private },
            push: self.push,
            features,
            fault: None,
        };
        // Not from the disk cache (the timing is of a compile), and not
        // into it (a kernel no render uses).
        let target = KernelTarget {
            cache: None,
            ..self.kernel_target(&self.pipeline_layout)
        };
        let built = build_pipeline(target, &cfg, &self.render_bindings)?;
        self.ctx_errors.check()?;
        Ok(built.1)
    }

    /// Kernels of this renderer's device, bounds checks and disk cache on
    /// `layout`.
    pub(super) fn kernel_target<'a>(&'a self, layout: &'a wgpu::PipelineLayout) -> KernelTarget<'a> {
        KernelTarget {
            device: &self.device,
            queue: &self.queue,
            layout,
            checks: self.checks,
            cache: self.disk_cache.as_deref(),
            adapter: &self.adapter,
        }
    }

    /// [`build_pipeline`] with this renderer's device, layout and checks,
    /// then the device's error check.
    fn build(&self, cfg: &ShaderConfig) -> Result<(wgpu::ComputePipeline, BuildTimes)> {
        let built = build_pipeline(self.kernel_target(&self.pipeline_layout), cfg, &self.render_bindings)?;
        self.ctx_errors.check()?;
        Ok(built)
    }

    /// Builds the active kernel again from scratch: its build times and
    /// what the disk cache gave it (`tests/gpu_specialize.rs` checks that a
    /// second build reads the file the first wrote).
    pub fn rebuild_pipeline(&mut self) -> Result<BuildTimes> {
        let cfg = ShaderConfig {
            kd_stack_size: self.kd_stack_size,
            stack: self.stack,
            push: self.push,
            features: self.features,
            fault: self.fault_hook,
        };
        let (p, times) = self.build(&cfg)?;
        self.pipelines.insert(self.features, p.clone());
        self.pipeline = p;
        Ok(times)
    }

    /// Test only: builds every later kernel with `hook`
    /// ([`super::fault::FaultHook`]; `None`: the normal kernels) and the
    /// active one now, forgetting the pipelines built before. Fails as a
    /// GPU fault when the hook makes the build's warm-up dispatch fail.
    #[doc(hidden)]
    pub fn set_fault_hook(&mut self, hook: Option<super::fault::FaultHook>) -> Result<()> {
        self.fault_hook = hook;
        self.pipelines.clear();
        self.ray_pipeline = None;
        self.rebuild_pipeline().map(|_| ())
    }

    /// Builds every later kernel, and the active one now, with `push`
    /// instead of [`StackPush::for_adapter`]'s choice (the two give the same
    /// image: `tests/gpu_deep_tree.rs` compares them). Fails when a
    /// workgroup-memory stack would no longer fit.
    pub fn set_stack_push(&mut self, push: StackPush) -> Result<()> {
        let bytes = self.stack.workgroup_bytes(push.slots(self.kd_stack_size));
        if bytes > self.device.limits().max_compute_workgroup_storage_size {
            bail!("a {push:?} workgroup stack needs {bytes} bytes of workgroup memory, more than the device has");
        }
        self.push = push;
        self.pipelines.clear();
        self.ray_pipeline = None;
        self.rebuild_pipeline().map(|_| ())
    }

    /// The submissions of the last render or ray batch.
    pub fn last_submissions(&self) -> SubmissionStats {
        self.stats
    }

    /// Fails when an earlier render ended in a GPU fault.
    pub(super) fn check_usable(&self) -> Result<()> {
        match &self.faulted {
            Some(f) => {
                bail!("this GPU renderer stopped after a GPU fault ({f}); open a new one, or render with --backend cpu")
            }
            None => Ok(()),
        }
    }

    /// Remembers a GPU fault in `r` (later renders are refused) and
    /// passes `r` on.
    pub(super) fn note_fault<T>(&mut self, r: Result<T>) -> Result<T> {
        if let Err(e) = &r {
            let msg = format!("{e:#}");
            if msg.contains(super::fault::GPU_FAULT_MESSAGE) {
                self.faulted = Some(msg);
            }
        }
        r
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
        let mut arrays = SceneArrays::new(scene);
        if arrays.materials.len() != self.arrays_meta.materials.len()
            || arrays.lights.len() != self.arrays_meta.lights.len()
        {
            bail!("material or light count changed; build a new renderer instead");
        }
        // The emitter table's primitive rows are pointed to by the uploaded
        // triangles and spheres: another set of emissive primitives (of the
        // same count) would leave those marks stale.
        let prims =
            |a: &SceneArrays| -> Vec<u32> { a.lights[a.num_lights as usize..].iter().map(|l| l.prim).collect() };
        if prims(&arrays) != prims(&self.arrays_meta) {
            bail!("the set of emissive primitives changed; build a new renderer instead");
        }
        // The environment map is uploaded once (`render_region` refuses
        // another): keep its size and rotation.
        arrays.environment = self.arrays_meta.environment;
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
            .write_buffer(&self.materials, 0, &nonempty_bytes(&arrays.materials));
        self.queue
            .write_buffer(&self.lights, 0, &nonempty_bytes(&arrays.lights));
        self.arrays_meta = arrays;
        self.uploaded = (scene.materials.clone(), scene.lights.clone());
        self.ctx_errors.check()
    }
}

impl GpuErrors {
    pub(super) fn check(&self) -> Result<()> {
        (self.0)()
    }
}

/// `features` without the texture code when the device's layout has no
/// texture bindings and the scene does not need them (the all-features
/// kernel then still builds on an 8-storage-buffer device; a textured
/// scene there fails in [`build_pipeline`] with the reason). The map flags
/// go with it: each brings the texture code back ([`FeatureSet::closed`]),
/// and a scene that uses a map uses textures, so `required.textures`
/// covers them.
fn fit_bindings(mut features: FeatureSet, required: FeatureSet, bindings: &[(u32, bool)]) -> FeatureSet {
    if !required.textures && !bindings.contains(&super::pipeline::TEXTURE_BINDINGS[0]) {
        features.textures = false;
        features.metal_rough_maps = false;
        features.emission_maps = false;
        features.normal_maps = false;
    }
    if !required.environment_map && !bindings.contains(&super::pipeline::ENVIRONMENT_BINDING) {
        features.environment_map = false;
    }
    features
}

fn ctx_error_probe(ctx: &GpuContext) -> GpuErrors {
    let sink = ctx.error_sink();
    GpuErrors(Box::new(move || super::context::drain_errors(&sink)))
}

impl crate::render::Renderer for GpuRenderer {
    /// Renders with `prepared`'s camera, materials and lights, uploading
    /// those that changed since the last call; its geometry must be the
    /// uploaded scene's (same primitive counts, else an error).
    fn render_region(&mut self, job: crate::render::RenderJob) -> Result<RenderOutput> {
        let scene = &job.prepared.scene;
        if scene.triangles.len() != self.arrays_meta.triangles.len()
            || scene.spheres.len() != self.arrays_meta.spheres.len()
        {
            bail!("this GPU renderer was opened for another scene (primitive counts differ)");
        }
        let same_map = match (&scene.environment, &self.uploaded_environment) {
            (None, None) => true,
            (Some(a), Some(b)) => std::sync::Arc::ptr_eq(a, b) || a == b,
            _ => false,
        };
        if !same_map {
            bail!("this GPU renderer was opened for another scene (the environment map differs)");
        }
        if self.uploaded.0 != scene.materials || self.uploaded.1 != scene.lights {
            self.update_materials_and_lights(scene)?;
        }
        self.set_camera(scene.camera);
        self.render_uploaded(job.settings, job.region, job.progress, job.cancel)
    }

    fn backend(&self) -> crate::render::Backend {
        crate::render::Backend::Gpu
    }

    /// [`GpuRenderer::render_aovs`] with `prepared`'s camera (its geometry
    /// must be the uploaded scene's, as for a render).
    fn render_aovs(
        &mut self,
        prepared: &PreparedScene,
        settings: &crate::scene::RenderSettings,
    ) -> Result<Option<crate::aov::Aovs>> {
        let scene = &prepared.scene;
        if self.uploaded.0 != scene.materials || self.uploaded.1 != scene.lights {
            self.update_materials_and_lights(scene)?;
        }
        self.set_camera(scene.camera);
        GpuRenderer::render_aovs(self, settings).map(Some)
    }

    fn adapter(&self) -> Option<String> {
        Some(self.adapter.clone())
    }

    fn features(&self) -> Option<serde_json::Value> {
        serde_json::to_value(GpuRenderer::features(self)).ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a device without the texture bindings (8 storage buffers), the
    /// all-features kernel fitted to a scene without textures has no
    /// texture code once closed: the map flags do not bring it back.
    #[test]
    fn fitted_all_features_kernel_needs_no_texture_bindings() {
        let eight = super::super::pipeline::render_bindings(8);
        let fitted = fit_bindings(FeatureSet::ALL, FeatureSet::NONE, &eight).closed();
        assert!(!fitted.textures && !fitted.environment_map, "{fitted:?}");
        let sixteen = super::super::pipeline::render_bindings(16);
        let fitted = fit_bindings(FeatureSet::ALL, FeatureSet::NONE, &sixteen).closed();
        assert!(fitted.textures && fitted.environment_map, "{fitted:?}");
    }
}
