//! `kdray bench --viewer SCENE`: the viewer's progressive passes against
//! `kdray render` on the same scene, backend and image size, both rates
//! printed (issue 32: the viewer rendered at a third of `render`'s rays/s).
//!
//! The render side is one `Renderer::render` of `spp` samples per pixel
//! (setup and a first, untimed 1-sample render excluded); the viewer side is a headless
//! [`Session`] stepping its passes until it holds as many samples, timed
//! from after its first pass (which builds the GPU renderer) to its last,
//! the CPU accumulation and the image the window would show included.

use crate::render::{Backend, PreparedScene};
use crate::viewer::Session;
use anyhow::Result;
use std::time::Instant;

/// Both rates of one comparison.
#[derive(Clone, Debug)]
pub struct ViewerFigures {
    pub backend: Backend,
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    /// `render`: rays per second of one render of `spp` samples.
    pub render_rays_per_s: f64,
    /// The viewer: rays per second over its passes after the first.
    pub viewer_rays_per_s: f64,
    /// The viewer's passes after the first and their mean samples each.
    pub passes: u32,
    pub samples_per_pass: f64,
}

impl std::fmt::Display for ViewerFigures {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} {}×{}, {} spp: render {:.3} M rays/s, viewer {:.3} M rays/s ({:.0} % of render; {} passes of {:.1} spp)",
            self.backend.name(),
            self.width,
            self.height,
            self.spp,
            self.render_rays_per_s / 1e6,
            self.viewer_rays_per_s / 1e6,
            100.0 * self.viewer_rays_per_s / self.render_rays_per_s.max(1e-9),
            self.passes,
            self.samples_per_pass
        )
    }
}

/// Measures `scene` (a scene file or model) on `backend` (gpu or cpu) at
/// its own image size: `render` at `spp` samples, then the viewer's
/// session up to as many.
pub fn compare(scene: &std::path::Path, backend: Backend, spp: u32) -> Result<ViewerFigures> {
    let (prepared, _) = crate::viewer::session::load(scene)?;
    let copy = PreparedScene {
        scene: prepared.scene.clone(),
        tree: prepared.tree.clone(),
        build_ms: prepared.build_ms,
    };
    let s = &prepared.scene.settings;
    let (width, height) = (s.width, s.height);
    let settings = crate::scene::RenderSettings { spp, ..s.clone() };
    let opened = crate::backend::open(backend, &prepared, None)?;
    let mut renderer = opened.renderer;
    // A 1-sample render first, untimed, as the viewer's first pass is: a
    // driver's first dispatch may compile or cache the shader (lavapipe:
    // seconds), which neither side should count.
    let warm = crate::scene::RenderSettings { spp: 1, ..s.clone() };
    renderer.render(&prepared, &warm, &|_, _| {}, None)?;
    let out = renderer.render(&prepared, &settings, &|_, _| {}, None)?;
    let render_rays_per_s = out.rays as f64 / (out.render_ms / 1e3).max(1e-9);
    drop(renderer);

    let ctx = match backend {
        Backend::Cpu => None,
        _ => Some(std::sync::Arc::new(crate::gpu::GpuContext::new()?)),
    };
    let mut session = Session::new(copy, ctx);
    let mut params = session.params().clone();
    params.backend = backend;
    params.max_samples = spp;
    // As the window renders a resting view.
    params.grow_passes = true;
    session.set_params(params);
    session.step()?;
    let (first_samples, mut rays, mut passes) = (session.samples(), 0u64, 0u32);
    let start = Instant::now();
    while !session.is_done() {
        session.step()?;
        // What the window does with every pass: the mean image.
        let _ = session.image();
        rays += session.stats().rays;
        passes += 1;
    }
    let secs = start.elapsed().as_secs_f64();
    Ok(ViewerFigures {
        backend: session.backend(),
        width,
        height,
        spp,
        render_rays_per_s,
        viewer_rays_per_s: rays as f64 / secs.max(1e-9),
        passes,
        samples_per_pass: (session.samples() - first_samples) as f64 / passes.max(1) as f64,
    })
}
