//! The window: eframe's native options, the shared wgpu device, and the
//! `--frames` run's outcome (cargo feature `viewer`).

use super::ViewOptions;
use crate::gpu::GpuContext;
use anyhow::{Result, anyhow};
use eframe::egui;
use std::sync::{Arc, Mutex};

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
        Box::new(move |cc| Ok(Box::new(super::app::ViewerApp::new(cc, options, o)))),
    )
    .map_err(|e| anyhow!("viewer: {e}"))?;
    let result = outcome.lock().unwrap_or_else(|e| e.into_inner()).take();
    match result {
        Some(Err(e)) => Err(anyhow!(e)),
        _ => Ok(()),
    }
}
