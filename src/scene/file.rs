//! The TOML scene format.

use super::{Scene, SceneError, SourceLoc};
use std::path::Path;

/// Loads and validates a TOML scene file.
pub fn load_scene(path: &Path) -> Result<Scene, SceneError> {
    Err(SceneError {
        loc: SourceLoc {
            file: path.into(),
            line: None,
            column: None,
        },
        message: "scene files are not supported yet".into(),
    })
}

/// Parses scene text; `file` names it in errors and relative paths resolve
/// against its directory.
pub fn parse_scene_str(text: &str, file: &Path) -> Result<Scene, SceneError> {
    let _ = text;
    load_scene(file)
}
