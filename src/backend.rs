//! Choosing a backend: [`open`] is the one place that picks the renderer
//! for a [`Backend`] choice and owns the fallback rules (`--backend auto`),
//! above both renderers (`render` holds the contract they implement and
//! imports neither).

use crate::cpu::CpuRenderer;
use crate::gpu::{GpuContext, GpuRenderer};
use crate::render::{Backend, PreparedScene, Renderer};
use anyhow::Result;
use std::time::Instant;

/// A renderer opened by [`open`], with what the choice took.
pub struct Opened {
    pub renderer: Box<dyn Renderer>,
    /// Device creation, scene upload and the kernel's build (GPU; 0 on the
    /// CPU): the time before the first sample.
    pub setup_ms: f64,
    /// Why `auto` chose what it chose (`None` when the backend was named).
    pub note: Option<String>,
}

/// Opens the renderer for `choice` on `prepared`: the one place that
/// chooses a backend and owns the fallback rules.
///
/// - [`Backend::Cpu`]: the CPU renderer.
/// - [`Backend::Gpu`]: the GPU kernel on `ctx`, or on the best adapter
///   found ([`GpuContext::new`]); an error when there is none (never a
///   silent switch to the CPU).
/// - [`Backend::Auto`]: the GPU when the best adapter is a hardware GPU
///   (discrete, integrated or virtual), else the CPU, with a note saying
///   why: no adapter, only a software rasterizer (wgpu's
///   `DeviceType::Cpu`: llvmpipe/lavapipe, SwiftShader, WARP), which
///   renders kdray's scenes slower than the CPU renderer on the same cores,
///   or a hardware GPU that failed to open or take the scene (its device,
///   limits, the image size, the upload, the kernel's build or the checked
///   warm-up dispatch that proves the GPU runs it: a GPU fault there). That
///   fallback happens here, before any pixel is rendered; once the GPU has
///   started the render, a GPU fault is an error that says so and names
///   `--backend cpu`, never a silent switch (`gpu::fault`). An adapter
///   named by `KDRAY_ADAPTER` is used whatever its type (as `gpu`).
pub fn open(choice: Backend, prepared: &PreparedScene, ctx: Option<&GpuContext>) -> Result<Opened> {
    let start = Instant::now();
    let cpu = |note| Opened {
        renderer: Box::new(CpuRenderer::default()),
        setup_ms: 0.0,
        note,
    };
    if choice == Backend::Cpu {
        return Ok(cpu(None));
    }
    let named = std::env::var_os(crate::gpu::context::ADAPTER_ENV).is_some();
    if choice == Backend::Gpu || named {
        // A GPU asked for, by `--backend gpu` or by naming an adapter
        // (`KDRAY_ADAPTER`, whose typo is an error, not a silent CPU).
        let note =
            (choice == Backend::Auto).then(|| format!("auto: GPU (named by {})", crate::gpu::context::ADAPTER_ENV));
        return open_gpu(prepared, ctx, note, start);
    }
    // Auto: decided from the adapter's type, before any device is opened.
    let info = match ctx {
        Some(c) => Ok(c.info.clone()),
        None => crate::gpu::context::best_adapter_info(),
    };
    let info = match info {
        Err(e) => return Ok(cpu(Some(format!("auto: CPU ({e:#})")))),
        Ok(i) if auto_choice(Some(&i)) == Backend::Cpu => {
            return Ok(cpu(Some(format!(
                "auto: CPU (the best GPU adapter, {}, is a software rasterizer, slower than the CPU \
                 renderer; --backend gpu uses it)",
                i.name
            ))));
        }
        Ok(i) => i,
    };
    match open_gpu(prepared, ctx, Some(format!("auto: GPU ({})", info.name)), start) {
        Ok(o) => Ok(o),
        // The hardware GPU failed (device, limits, image size, upload,
        // kernel, warm-up): the CPU renders, and says why.
        Err(e) => Ok(cpu(Some(fallback_note(&info.name, &e)))),
    }
}

/// The note of `auto` falling back to the CPU because the GPU `name`
/// failed with `e` before rendering.
fn fallback_note(name: &str, e: &anyhow::Error) -> String {
    format!(
        "auto: CPU (the GPU {name} failed before rendering, so the CPU renders instead: {})",
        crate::error_chain(e)
    )
}

/// The GPU renderer on `ctx` (or on the best adapter's new device).
fn open_gpu(
    prepared: &PreparedScene,
    ctx: Option<&GpuContext>,
    note: Option<String>,
    start: Instant,
) -> Result<Opened> {
    let owned;
    let ctx = match ctx {
        Some(c) => c,
        None => {
            owned = GpuContext::new()?;
            &owned
        }
    };
    // The scene's image must fit the device: refused before the upload and
    // the kernel's compile (the render checks again at its own size).
    let st = &prepared.scene.settings;
    crate::gpu::check_image_fits(ctx, st.width, st.height)?;
    let renderer = GpuRenderer::new(ctx, prepared)?;
    Ok(Opened {
        renderer: Box::new(renderer),
        setup_ms: start.elapsed().as_secs_f64() * 1e3,
        note,
    })
}

/// What [`open`] would choose for [`Backend::Auto`] with `info` as the best
/// adapter (`kdray adapters` prints it).
pub fn auto_choice(info: Option<&wgpu::AdapterInfo>) -> Backend {
    match info {
        Some(i) if i.device_type != wgpu::DeviceType::Cpu => Backend::Gpu,
        _ => Backend::Cpu,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A GPU fault while opening (the kernel's warm-up) makes `auto` fall
    /// back, and the note says so and why.
    #[test]
    fn the_fallback_note_says_it_falls_back_and_why() {
        let e = crate::gpu::fault::gpu_fault("Some GPU", "the `render` kernel's first dispatch: it did not run");
        let note = fallback_note("Some GPU", &e);
        assert!(
            note.starts_with("auto: CPU (the GPU Some GPU failed before rendering, so the CPU renders instead")
                && note.contains(crate::gpu::GPU_FAULT_MESSAGE)
                && note.contains("first dispatch"),
            "{note}"
        );
    }
}
