//! `kdray view`: an interactive viewer that shows the GPU (or CPU) render
//! of a scene, accumulating progressively while the camera is still.
//!
//! - [`session`]: the runtime core without UI: progressive accumulation
//!   ([`Session`]), the render thread ([`Worker`]), debug views and picking.
//! - [`camera`]: orbit / pan / zoom / fly control and camera write-back.
//! - [`state`]: what persists between runs ([`ViewerSettings`]).
//! - [`app`]: the eframe UI.
//!
//! The tracer shares eframe's wgpu device when it has the limits the kernel
//! needs (eframe is asked for them), else opens its own device, else the
//! viewer renders on the CPU.

pub mod app;
pub mod camera;
pub mod session;
pub mod state;

pub use session::{RenderParams, Session, ViewMode, Worker};
pub use state::ViewerSettings;

use crate::gpu::GpuContext;
use anyhow::{Result, anyhow};
use eframe::egui;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

/// Command-line options of `kdray view`.
#[derive(Clone, Debug, Default)]
pub struct ViewOptions {
    /// Scene file or OBJ model (`None`: reopen the last one).
    pub input: Option<PathBuf>,
    /// Override of the scene's image size (what 100 % resolution means).
    pub width: Option<u32>,
    pub height: Option<u32>,
    /// Override of the persisted backend.
    pub backend: Option<crate::render::Backend>,
    /// Override of the persisted view mode.
    pub mode: Option<ViewMode>,
    /// Automated runs: quit once this many samples per pixel are
    /// accumulated (persisted state is neither read nor written).
    pub frames: Option<u32>,
    /// With `frames`: where to save the accumulated image before quitting.
    pub screenshot: Option<PathBuf>,
    /// With `frames`: fail when not done after this many seconds.
    pub timeout_s: u64,
}

/// Opens the viewer window and runs until it is closed. In `--frames` mode,
/// fails when the render failed or timed out.
pub fn run(options: ViewOptions) -> Result<()> {
    let mut native = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("kdray view")
            .with_inner_size([1100.0, 700.0])
            .with_drag_and_drop(true),
        ..Default::default()
    };
    if options.frames.is_some() {
        native.persist_window = false;
    }
    // Ask eframe for a device with the limits the tracer needs, so the two
    // can share it.
    if let eframe::egui_wgpu::WgpuSetup::CreateNew(create) = &mut native.wgpu_options.wgpu_setup {
        let base = create.device_descriptor.clone();
        create.device_descriptor = Arc::new(move |adapter| {
            let mut desc = base(adapter);
            if let Ok(need) = GpuContext::required_limits(adapter) {
                let l = &mut desc.required_limits;
                l.max_storage_buffers_per_shader_stage = l
                    .max_storage_buffers_per_shader_stage
                    .max(need.max_storage_buffers_per_shader_stage);
                l.max_storage_buffer_binding_size = l
                    .max_storage_buffer_binding_size
                    .max(need.max_storage_buffer_binding_size);
                l.max_buffer_size = l.max_buffer_size.max(need.max_buffer_size);
                l.max_compute_workgroups_per_dimension = l
                    .max_compute_workgroups_per_dimension
                    .max(need.max_compute_workgroups_per_dimension);
            }
            desc
        });
    }
    let outcome = Arc::new(Mutex::new(None));
    let o = outcome.clone();
    eframe::run_native(
        "kdray",
        native,
        Box::new(move |cc| Ok(Box::new(app::ViewerApp::new(cc, options, o)))),
    )
    .map_err(|e| anyhow!("viewer: {e}"))?;
    let result = outcome.lock().unwrap_or_else(|e| e.into_inner()).take();
    match result {
        Some(Err(e)) => Err(anyhow!(e)),
        _ => Ok(()),
    }
}
