//! `kdray view`: an interactive viewer that shows the GPU (or CPU) render
//! of a scene, accumulating progressively while the camera is still.
//!
//! - [`session`]: the runtime core without UI: progressive accumulation
//!   ([`Session`]), the render thread ([`Worker`]), debug views and picking.
//! - [`camera`]: orbit / pan / zoom / fly control and camera write-back.
//! - [`state`]: what persists between runs ([`ViewerSettings`]).
//! - `app`: the eframe UI, with [`run`] (cargo feature `viewer`, on by
//!   default; the rest builds without eframe).
//!
//! The tracer shares eframe's wgpu device when it has the limits the kernel
//! needs (eframe is asked for them), else opens its own device, else the
//! viewer renders on the CPU.

#[cfg(feature = "viewer")]
pub mod app;
pub mod camera;
#[cfg(feature = "viewer")]
mod panel;
pub mod session;
pub mod state;

pub use session::{RenderParams, Session, ViewMode, Worker};
pub use state::ViewerSettings;

use std::path::PathBuf;

/// Command-line options of `kdray view`.
#[derive(Clone, Debug, Default)]
pub struct ViewOptions {
    /// Scene file or model (`None`: reopen the last one).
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
    /// For a model `input`: its axis that points up.
    pub up: Option<crate::scene::UpAxis>,
    /// Changes to `input`'s camera (the command line's camera flags).
    pub camera: crate::scene::CameraChange,
    /// Overrides of the persisted exposure and tone curve (`--exposure`,
    /// `--tonemap`).
    pub exposure: Option<f32>,
    pub tonemap: Option<crate::tonemap::ToneCurve>,
}

#[cfg(feature = "viewer")]
mod window;
#[cfg(feature = "viewer")]
pub use window::run;
