//! Headless wgpu device setup (no window, no surface).

use super::cache::PipelineDiskCache;
use anyhow::{Result, anyhow, bail};
use std::sync::{Arc, Mutex};

/// Storage buffers bound by the kernel (nodes, prim_indices, triangles,
/// normals, spheres, materials, lights, accum).
pub const STORAGE_BUFFERS: u32 = 8;

/// Storage buffers per stage the render layout holds at most (the three
/// texture buffers and the environment map more); requested where the
/// adapter has them.
pub const TEXTURED_STORAGE_BUFFERS: u32 = 12;

/// Environment variable that picks an adapter by (case-insensitive) name
/// substring, e.g. `KDRAY_ADAPTER=llvmpipe`.
pub const ADAPTER_ENV: &str = "KDRAY_ADAPTER";

/// The error returned when no adapter exists at all.
pub const NO_ADAPTER: &str = "no GPU adapter found; install Mesa's lavapipe: apt-get install mesa-vulkan-drivers";

/// A device and queue on the chosen adapter, plus the sink that collects
/// asynchronous errors (uncaptured validation errors, device loss) so that
/// the renderer can turn them into `Err` instead of returning a black image.
pub struct GpuContext {
    pub instance: wgpu::Instance,
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    /// Where compiled pipelines are kept between runs ([`PipelineDiskCache`]:
    /// the user's cache directory on devices with `PIPELINE_CACHE`, else
    /// none). Renderers opened on this context use it; a test may point it
    /// elsewhere first.
    pub pipeline_cache: Option<Arc<PipelineDiskCache>>,
    errors: ErrorSink,
}

/// Optional device features kdray uses where the adapter has them:
/// timestamp queries time each submission on the GPU (else wall time:
/// `super::submit`), and the pipeline cache keeps compiled kernels between
/// runs (`super::cache`).
pub const OPTIONAL_FEATURES: wgpu::Features = wgpu::Features::TIMESTAMP_QUERY.union(wgpu::Features::PIPELINE_CACHE);

/// The instance every kdray device and adapter list comes from: Vulkan
/// (real GPUs and lavapipe), Metal and DX12 only. GL is left out on
/// purpose: its EGL probe prints "XDG_RUNTIME_DIR is invalid" noise to stderr
/// on headless machines, and the kernel's storage-buffer needs are met by
/// lavapipe on Vulkan anyway. `WGPU_BACKEND` (e.g. `WGPU_BACKEND=gl`) still
/// overrides the choice for debugging.
fn instance() -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle().with_env();
    if std::env::var_os("WGPU_BACKEND").is_none() {
        desc.backends = DEFAULT_BACKENDS;
    }
    wgpu::Instance::new(desc)
}

/// Backends of [`instance`] unless `WGPU_BACKEND` says otherwise.
pub const DEFAULT_BACKENDS: wgpu::Backends = wgpu::Backends::VULKAN
    .union(wgpu::Backends::METAL)
    .union(wgpu::Backends::DX12);

fn all_adapters(instance: &wgpu::Instance) -> Vec<wgpu::Adapter> {
    pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()))
}

/// One line per adapter: name, backend, device type, driver.
pub fn describe(info: &wgpu::AdapterInfo) -> String {
    format!(
        "{} ({:?}, {:?}, driver: {} {})",
        info.name, info.backend, info.device_type, info.driver, info.driver_info
    )
}

/// Every adapter of the [`DEFAULT_BACKENDS`] instance (every adapter kdray
/// can render on), described as by [`describe`] (for `kdray adapters`).
pub fn list_adapters() -> Vec<String> {
    all_adapters(&instance())
        .iter()
        .map(|a| describe(&a.get_info()))
        .collect()
}

/// Preference order: a real GPU over a virtual one over a CPU (lavapipe).
fn rank(t: wgpu::DeviceType) -> u32 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Cpu => 3,
        wgpu::DeviceType::Other => 4,
    }
}

/// The adapter [`GpuContext::new`] would open: the best ranked, or the one
/// named by `KDRAY_ADAPTER`.
fn pick_adapter(instance: &wgpu::Instance) -> Result<wgpu::Adapter> {
    let mut adapters = all_adapters(instance);
    if adapters.is_empty() {
        bail!(NO_ADAPTER);
    }
    if let Ok(want) = std::env::var(ADAPTER_ENV) {
        let want = want.to_lowercase();
        adapters.retain(|a| a.get_info().name.to_lowercase().contains(&want));
        if adapters.is_empty() {
            bail!(
                "{ADAPTER_ENV}={want}: no such adapter (available: {:?})",
                list_adapters()
            );
        }
    }
    adapters.sort_by_key(|a| rank(a.get_info().device_type));
    Ok(adapters.swap_remove(0))
}

/// What [`GpuContext::new`] would open, without opening a device (an error
/// when there is no adapter).
pub fn best_adapter_info() -> Result<wgpu::AdapterInfo> {
    Ok(pick_adapter(&instance())?.get_info())
}

impl GpuContext {
    /// Picks the best adapter (real GPU, else lavapipe / another CPU
    /// adapter; or the one named by `KDRAY_ADAPTER`) and opens a device with
    /// the limits the kernel needs.
    pub fn new() -> Result<GpuContext> {
        let instance = instance();
        let adapter = pick_adapter(&instance)?;
        let info = adapter.get_info();
        let limits = Self::required_limits(&adapter)?;
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("kdray device"),
            required_features: adapter.features() & OPTIONAL_FEATURES,
            required_limits: limits,
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| anyhow!("cannot open a device on {}: {e}", describe(&info)))?;
        Ok(Self::with_error_sink(instance, adapter, device, queue))
    }

    /// The context of `device`, with the asynchronous error sink installed:
    /// uncaptured errors and a device loss are collected and fail the next
    /// [`GpuContext::check_errors`] (one setup for [`GpuContext::new`] and
    /// [`GpuContext::from_device`], which drifted apart once: the shared
    /// device lacked the device-lost callback).
    fn with_error_sink(
        instance: wgpu::Instance,
        adapter: wgpu::Adapter,
        device: wgpu::Device,
        queue: wgpu::Queue,
    ) -> GpuContext {
        let errors = Arc::new(Mutex::new(Vec::new()));
        let sink = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            sink.lock().unwrap().push(format!("wgpu error: {e}"));
        }));
        let sink = errors.clone();
        device.set_device_lost_callback(move |reason, msg| {
            sink.lock().unwrap().push(format!("device lost ({reason:?}): {msg}"));
        });
        let info = adapter.get_info();
        GpuContext {
            pipeline_cache: PipelineDiskCache::for_adapter(&info, device.features()).map(Arc::new),
            info,
            instance,
            adapter,
            device,
            queue,
            errors,
        }
    }

    /// The limits kdray's kernel needs on `adapter` (what [`GpuContext::new`]
    /// requests), for callers that open the device themselves, e.g. the
    /// viewer asking eframe for a device it can share with the tracer.
    /// Fails when the adapter has too few storage buffers per stage.
    pub fn required_limits(adapter: &wgpu::Adapter) -> Result<wgpu::Limits> {
        let have = adapter.limits();
        if have.max_storage_buffers_per_shader_stage < STORAGE_BUFFERS {
            bail!(
                "adapter {} supports {} storage buffers per stage, kdray needs {STORAGE_BUFFERS}",
                adapter.get_info().name,
                have.max_storage_buffers_per_shader_stage
            );
        }
        let mut limits = wgpu::Limits::downlevel_defaults();
        limits.max_storage_buffers_per_shader_stage =
            TEXTURED_STORAGE_BUFFERS.min(have.max_storage_buffers_per_shader_stage);
        limits.max_storage_buffer_binding_size = have.max_storage_buffer_binding_size;
        limits.max_buffer_size = have.max_buffer_size;
        limits.max_compute_workgroups_per_dimension = have.max_compute_workgroups_per_dimension;
        // The workgroup-memory traversal stack (`StackKind::Workgroup`)
        // uses as much as the adapter has when the tree is deep.
        limits.max_compute_workgroup_storage_size = have.max_compute_workgroup_storage_size;
        Ok(limits)
    }

    /// Wraps a device someone else opened (the viewer shares eframe's), so
    /// the tracer renders on it. The device must have been requested with
    /// at least [`GpuContext::required_limits`]. Installs the same
    /// asynchronous error sink as [`GpuContext::new`] (replacing any
    /// uncaptured-error handler and device-lost callback the device had).
    pub fn from_device(
        instance: wgpu::Instance,
        adapter: wgpu::Adapter,
        device: wgpu::Device,
        queue: wgpu::Queue,
    ) -> Result<GpuContext> {
        let info = adapter.get_info();
        let have = device.limits().max_storage_buffers_per_shader_stage;
        if have < STORAGE_BUFFERS {
            bail!(
                "the shared device on {} allows {have} storage buffers per stage, kdray needs {STORAGE_BUFFERS}",
                info.name
            );
        }
        Ok(Self::with_error_sink(instance, adapter, device, queue))
    }

    /// The chosen adapter, described as by [`describe`].
    pub fn adapter_name(&self) -> String {
        describe(&self.info)
    }

    /// Fails with every asynchronous error reported since the last call.
    pub fn check_errors(&self) -> Result<()> {
        drain_errors(&self.errors)
    }

    /// The shared sink of asynchronous errors (for renderers that outlive
    /// a borrow of the context).
    pub(crate) fn error_sink(&self) -> ErrorSink {
        self.errors.clone()
    }
}

/// Asynchronous error messages (uncaptured errors, device loss).
pub(crate) type ErrorSink = Arc<Mutex<Vec<String>>>;

/// Fails with, and clears, every message collected in `sink`.
pub(crate) fn drain_errors(sink: &ErrorSink) -> Result<()> {
    let mut e = sink.lock().unwrap_or_else(|p| p.into_inner());
    if e.is_empty() {
        Ok(())
    } else {
        let msg = e.join("; ");
        e.clear();
        Err(anyhow!(msg))
    }
}
