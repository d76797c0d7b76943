//! Building the kernels: the bind group layouts, shader modules and compute
//! pipelines, the warm-up dispatch that makes llvmpipe compile, and the
//! choice of traversal stack.

use super::cache::{CacheUse, PipelineDiskCache};
use super::fault::gpu_fault;
use super::layout::Uniforms;
use super::renderer::BoundsChecks;
use super::shader::ENTRY_POINT;
use super::shader::{ComposedShader, ShaderConfig, StackKind};
use super::submit::BUILD_WAIT;
use crate::accum::ACCUM_WORDS;
use anyhow::bail;
use anyhow::{Result, anyhow};
use std::borrow::Cow;
use std::time::Instant;
use wgpu::util::DeviceExt;

/// Setting this environment variable makes [`super::GpuRenderer::new`] build the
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
pub(super) fn choose_stack(slots: u32, max_workgroup_bytes: u32) -> StackKind {
    match std::env::var(STACK_ENV).as_deref() {
        Ok("workgroup") if StackKind::Workgroup.workgroup_bytes(slots) <= max_workgroup_bytes => StackKind::Workgroup,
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
    /// What the build did with the disk cache ([`super::cache`]).
    pub cache: CacheUse,
}

/// Storage bindings of the render kernel (binding, writable), after the
/// uniform block at binding 0: the scene arrays 1–7 and the accumulation
/// buffer 8 (`shaders/common.wgsl`).
pub(super) const RENDER_BINDINGS: [(u32, bool); 8] = [
    (1, false),
    (2, false),
    (3, false),
    (4, false),
    (5, false),
    (6, false),
    (7, false),
    (8, true),
];

/// Storage bindings of the texture buffers (`shaders/textures.wgsl`):
/// texture coordinates 11, per-material headers 12, texels 13. Part of
/// the render layout on devices with room for them ([`render_bindings`]).
pub(super) const TEXTURE_BINDINGS: [(u32, bool); 3] = [(11, false), (12, false), (13, false)];

/// Storage binding of the environment map (`shaders/environment.wgsl`).
pub(super) const ENVIRONMENT_BINDING: (u32, bool) = (14, false);

/// The render kernel's storage bindings on a device allowing `max_storage`
/// storage buffers per stage: [`RENDER_BINDINGS`], plus
/// [`TEXTURE_BINDINGS`] when they fit, plus [`ENVIRONMENT_BINDING`] when it
/// fits too. Every kernel then shares one layout (a kernel may leave
/// bindings of its layout unused).
pub(super) fn render_bindings(max_storage: u32) -> Vec<(u32, bool)> {
    let mut b = RENDER_BINDINGS.to_vec();
    if max_storage as usize >= RENDER_BINDINGS.len() + TEXTURE_BINDINGS.len() {
        b.extend(TEXTURE_BINDINGS);
    }
    if max_storage as usize > b.len() {
        b.push(ENVIRONMENT_BINDING);
    }
    b
}

/// Storage bindings of the ray kernel (`shaders/rays.wgsl`): what the
/// traversal reads (nodes, primitive indices, triangles, spheres), the
/// rays (9) and the hits (10). Six, within wgpu's default limit of eight
/// storage buffers per stage.
pub(super) const RAY_BINDINGS: [(u32, bool); 6] =
    [(1, false), (2, false), (3, false), (5, false), (9, false), (10, true)];

/// The bind group layout of a kernel: the uniform block at binding 0
/// (one block per dispatch, a dynamic offset), then `storage`.
pub(super) fn bind_group_layout(device: &wgpu::Device, storage: &[(u32, bool)]) -> wgpu::BindGroupLayout {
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

/// Where a kernel is built: the device and queue (the warm-up dispatch),
/// the pipeline layout, the bounds-check mode of its shader module, and
/// the disk cache of compiled pipelines (none: compile from scratch).
#[derive(Clone, Copy)]
pub(super) struct KernelTarget<'a> {
    pub device: &'a wgpu::Device,
    pub queue: &'a wgpu::Queue,
    pub layout: &'a wgpu::PipelineLayout,
    pub checks: BoundsChecks,
    pub cache: Option<&'a PipelineDiskCache>,
    /// The adapter, as errors name it.
    pub adapter: &'a str,
}

/// Composes, validates and builds the render kernel for `cfg`.
pub(super) fn build_pipeline(
    target: KernelTarget,
    cfg: &ShaderConfig,
    bindings: &[(u32, bool)],
) -> Result<(wgpu::ComputePipeline, BuildTimes)> {
    let device = target.device;
    if cfg.features.textures && !bindings.contains(&TEXTURE_BINDINGS[0]) {
        bail!(
            "textures need {} storage buffers per shader stage; this device allows {}",
            RENDER_BINDINGS.len() + TEXTURE_BINDINGS.len(),
            device.limits().max_storage_buffers_per_shader_stage
        );
    }
    if cfg.features.environment_map && !bindings.contains(&ENVIRONMENT_BINDING) {
        bail!(
            "an environment map needs one more storage buffer per shader stage than this device allows ({})",
            device.limits().max_storage_buffers_per_shader_stage
        );
    }
    build_kernel(target, cfg, ENTRY_POINT, bindings)
}

/// Composes, validates and builds entry point `entry` of the kernel for
/// `cfg`, whose storage bindings are `bindings`.
pub(super) fn build_kernel(
    target: KernelTarget,
    cfg: &ShaderConfig,
    entry: &str,
    bindings: &[(u32, bool)],
) -> Result<(wgpu::ComputePipeline, BuildTimes)> {
    let KernelTarget {
        device,
        queue,
        layout,
        checks,
        cache,
        adapter,
    } = target;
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
    // The kernel's identity in the disk cache: everything that makes its
    // compiled code (the composed source holds the features, the stack and
    // its size, the fault hook).
    let kernel_key = [
        shader.source.as_bytes(),
        b"\0",
        entry.as_bytes(),
        b"\0",
        format!("{checks:?}").as_bytes(),
    ]
    .concat();
    let (pipeline_cache, cache_use) = match cache {
        Some(c) => {
            let (pc, used) = c.load(device, &kernel_key);
            (Some(pc), used)
        }
        None => (None, CacheUse::Off),
    };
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
        cache: pipeline_cache.as_ref(),
    });
    // The AOV kernel (`gpu::aov`) runs on the render layout and reports
    // like the render kernel.
    let on_render_layout = entry == ENTRY_POINT || entry == super::shader::AOV_ENTRY_POINT;
    let warmed = warm_up(device, queue, &pipeline, bindings, on_render_layout);
    let t3 = Instant::now();
    if let Some(e) = pollster::block_on(scope.pop()) {
        bail!("cannot create the `{entry}` pipeline: {e}");
    }
    warmed.map_err(|e| gpu_fault(adapter, format!("the `{entry}` kernel's first dispatch: {e}")))?;
    if let (Some(c), Some(pc)) = (cache, &pipeline_cache)
        && cache_use != CacheUse::Loaded
    {
        c.store(pc, &kernel_key);
    }
    let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
    Ok((
        pipeline,
        BuildTimes {
            compose_ms: ms(t0, t1),
            module_ms: ms(t1, t2),
            pipeline_ms: ms(t2, t3),
            cache: cache_use,
        },
    ))
}

/// The status token of warm-up dispatches (never 0, the sentinel).
const WARM_UP_TOKEN: u32 = 0x5741_524d;

/// Dispatches `pipeline` (`render` when `render`, else the ray kernel)
/// once over one pixel with no samples (or no rays) and placeholder
/// buffers, waits for it with the bound [`BUILD_WAIT`], and checks that it
/// wrote its status token: the kernel's first proof that the GPU runs it
/// (a failure here is what `--backend auto` falls back from, before any
/// pixel is rendered).
///
/// llvmpipe JIT-compiles a compute kernel at its first dispatch (Mesa keeps
/// the result in its on-disk shader cache): about 0.35 s for the bunny's
/// kernel, measured as a first render of 740 ms against 370 ms once cached.
/// Doing it here puts that time in the pipeline build, so a render's time
/// does not depend on the state of the driver's cache.
pub(super) fn warm_up(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    pipeline: &wgpu::ComputePipeline,
    bindings: &[(u32, bool)],
    render: bool,
) -> Result<()> {
    let u = Uniforms {
        width: 1,
        height: 1,
        tile_w: 1,
        tile_h: 1,
        row_stride: 1,
        pass_rows: 1,
        block_step_x: 1,
        block_step_y: 1,
        accum_rows: 1,
        accum_copy_words: ACCUM_WORDS,
        accum_status: ACCUM_WORDS,
        loop_budget: u32::MAX,
        rays_per_invocation: 1,
        status_token: WARM_UP_TOKEN,
        ..bytemuck::Zeroable::zeroed()
    };
    let uniforms = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("kdray warm-up uniforms"),
        contents: bytemuck::bytes_of(&u),
        usage: wgpu::BufferUsages::UNIFORM,
    });
    // Large enough for one element of every array the kernel binds; one
    // buffer for all read-only bindings, one per writable binding (the
    // accumulation, or the ray hits: one each).
    let placeholder = |label: &str, usage| {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: WARM_UP_BYTES,
            usage,
            mapped_at_creation: false,
        })
    };
    let read_only = placeholder("kdray warm-up inputs", wgpu::BufferUsages::STORAGE);
    let writable: Vec<wgpu::Buffer> = bindings
        .iter()
        .filter(|b| b.1)
        .map(|_| {
            placeholder(
                "kdray warm-up output",
                wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            )
        })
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
    let readback = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("kdray warm-up status"),
        size: 4,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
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
    // The status word: after the one pixel's words (render), or the `y`
    // of the element after the last ray (the read-only placeholder holds
    // WARM_UP_BYTES / 32 rays).
    let word = if render {
        (ACCUM_WORDS + super::passes::STATUS_DONE) as u64 * 4
    } else {
        WARM_UP_BYTES / std::mem::size_of::<super::layout::GpuRay>() as u64
            * std::mem::size_of::<super::layout::GpuRayHit>() as u64
            + 4
    };
    if let Some(out) = writable.first() {
        enc.copy_buffer_to_buffer(out, word, &readback, 0, 4);
    }
    let index = queue.submit([enc.finish()]);
    let (tx, rx) = std::sync::mpsc::channel();
    readback.slice(..).map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    match device.poll(wgpu::PollType::Wait {
        submission_index: Some(index),
        timeout: Some(BUILD_WAIT),
    }) {
        Ok(_) => {}
        Err(wgpu::PollError::Timeout) => bail!("it did not finish within {} s", BUILD_WAIT.as_secs()),
        Err(e) => bail!("waiting for it failed: {e}"),
    }
    rx.try_recv()
        .map_err(|_| anyhow!("its status was never delivered"))?
        .map_err(|e| anyhow!("cannot read its status: {e}"))?;
    let token = {
        let data = readback
            .slice(..)
            .get_mapped_range()
            .map_err(|e| anyhow!("cannot read its status: {e}"))?;
        bytemuck::cast_slice::<u8, u32>(&data)[0]
    };
    readback.unmap();
    if token != WARM_UP_TOKEN {
        bail!(
            "its status word holds {token:#x}, not its token {WARM_UP_TOKEN:#x}: the kernel did not run \
             (a driver that skips a dispatch and reports success leaves this)"
        );
    }
    Ok(())
}

/// Bytes of each warm-up placeholder buffer.
const WARM_UP_BYTES: u64 = 256;

#[allow(unsafe_code)]
pub(super) fn create_unchecked_module(device: &wgpu::Device, desc: wgpu::ShaderModuleDescriptor) -> wgpu::ShaderModule {
    // SAFETY: see `BoundsChecks::Unchecked`: every buffer index the kernel
    // uses is validated on the CPU before upload (tree children, leaf
    // ranges, primitive ids, material and normal indices), array indices are
    // guarded (stack) or bounded by uniform counts, and all loops terminate.
    unsafe { device.create_shader_module_trusted(desc, wgpu::ShaderRuntimeChecks::unchecked()) }
}
