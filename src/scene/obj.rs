//! Wavefront OBJ/MTL loading.

use super::{Scene, SceneError, SourceLoc};
use std::path::Path;

/// How OBJ geometry is turned into triangles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjOptions {
    /// Compute smooth vertex normals when the file has none.
    pub smooth: bool,
}

/// Loads an OBJ file as a scene fragment (triangles and their materials).
pub fn load_obj(path: &Path, opts: &ObjOptions) -> Result<Scene, SceneError> {
    let _ = opts;
    Err(SceneError {
        loc: SourceLoc {
            file: path.into(),
            line: None,
            column: None,
        },
        message: "OBJ loading is not supported yet".into(),
    })
}

/// A complete scene around one model: camera framed on its bounding sphere,
/// a ground plane, one area light, a default material.
pub fn scene_for_model(path: &Path) -> Result<Scene, SceneError> {
    load_obj(path, &ObjOptions { smooth: true })
}
