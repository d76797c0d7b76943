//! What the viewer remembers between runs (eframe persistence, serde with
//! defaults so old or partial state always loads). Runtime state
//! (accumulation, dirty flags) lives in the app, not here.

use super::session::ViewMode;
use crate::render::Backend;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Persisted settings. The window geometry is persisted by eframe itself.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ViewerSettings {
    /// The scene opened last, reopened when `kdray view` gets no file.
    pub last_scene: Option<PathBuf>,
    /// Samples per pixel of one progressive pass.
    pub spp_per_pass: u32,
    /// Override of the scene's maximum path depth (`None`: the scene's).
    pub max_depth: Option<u32>,
    /// Override of the scene's integrator (`None`: the scene's).
    pub integrator: Option<crate::scene::Integrator>,
    /// Fraction of the scene's image size rendered while still.
    pub resolution_scale: f32,
    /// Extra factor on `resolution_scale` while the camera moves.
    pub moving_scale: f32,
    pub backend: Backend,
    pub mode: ViewMode,
    /// Fly speed in scene units per second, relative to the orbit distance.
    pub fly_speed: f32,
    /// Stop accumulating at this many samples per pixel.
    pub max_samples: u32,
    /// Whether the side panel is shown (P toggles it).
    pub panel_open: bool,
    /// Exposure and tone curve of the window and of PNG screenshots.
    pub tone: crate::tonemap::ToneMap,
    /// Show the accumulation denoised (Open Image Denoise) once the view
    /// rests.
    pub denoise: bool,
}

impl Default for ViewerSettings {
    fn default() -> Self {
        ViewerSettings {
            last_scene: None,
            spp_per_pass: 1,
            max_depth: None,
            integrator: None,
            resolution_scale: 1.0,
            moving_scale: 0.5,
            backend: Backend::Auto,
            mode: ViewMode::Render,
            fly_speed: 0.5,
            max_samples: 1024,
            panel_open: true,
            tone: crate::tonemap::ToneMap::default(),
            denoise: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partial_state_loads_with_defaults() {
        let s: ViewerSettings = serde_json::from_str(r#"{"spp_per_pass": 4, "unknown": 1}"#).unwrap();
        assert_eq!(s.spp_per_pass, 4);
        assert_eq!(s.resolution_scale, 1.0);
    }
}
