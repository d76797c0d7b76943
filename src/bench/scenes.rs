//! The benchmark scenes: the shipped meshes framed by the OBJ loader's
//! default scene, and a 4×4 grid of bunnies for the million-triangle size.

use crate::math::{Aabb, Vec3};
use crate::scene::{self, AreaLight, Light, Scene, Triangle};
use anyhow::{Result, anyhow};
use std::path::{Path, PathBuf};

/// A scene of the size series.
pub struct BenchScene {
    /// Short name (`bunny00`, `bunny00 4×4`, …).
    pub name: String,
    /// Where it came from, for the report.
    pub source: String,
    /// Model triangles (without the 2 ground triangles).
    pub model_triangles: usize,
    pub scene: Scene,
}

/// Directories searched for a mesh, in order: `$KDRAY_MESHES`,
/// `scenes/meshes` (working directory, then this crate's), `/work/shared/meshes`.
pub fn mesh_dirs() -> Vec<PathBuf> {
    let mut d = Vec::new();
    if let Some(p) = std::env::var_os("KDRAY_MESHES") {
        d.push(PathBuf::from(p));
    }
    d.push(PathBuf::from("scenes/meshes"));
    d.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/meshes"));
    d.push(PathBuf::from("/work/shared/meshes"));
    d
}

/// Finds `file` in [`mesh_dirs`].
pub fn find_mesh(file: &str) -> Option<PathBuf> {
    mesh_dirs().into_iter().map(|d| d.join(file)).find(|p| p.is_file())
}

/// Loads `file` (e.g. `cow.obj`) with the OBJ loader's default scene
/// (camera, ground quad, key and fill lights), rendered with the Whitted
/// integrator: the bench compares the backends, and the GPU kernel renders
/// Whitted only.
pub fn mesh_scene(file: &str) -> Result<BenchScene> {
    let path = find_mesh(file).ok_or_else(|| anyhow!("{file} not found in {:?}", mesh_dirs()))?;
    let mut loaded = scene::scene_for_model(&path)?;
    loaded.scene.settings.integrator = scene::Integrator::Whitted;
    let name = file.trim_end_matches(".obj").to_string();
    Ok(BenchScene {
        name,
        source: path.display().to_string(),
        model_triangles: loaded.scene.triangles.len() - 2,
        scene: loaded.scene,
    })
}

/// `k × k` copies of `base`'s model on the ground plane (x–z), spaced 1.2×
/// the model's largest horizontal extent, reframed like
/// [`scene::scene_for_model`] frames a single model.
pub fn grid_scene(base: &BenchScene, k: usize) -> BenchScene {
    let model = &base.scene.triangles[..base.model_triangles];
    let b = model.iter().fold(Aabb::EMPTY, |b, t| b.union(&t.bounds()));
    let e = b.extent();
    let step = 1.2 * e.x.max(e.z);
    let mut tris = Vec::with_capacity(model.len() * k * k);
    for i in 0..k {
        for j in 0..k {
            let d = Vec3::new(step * i as f32, 0.0, step * j as f32);
            tris.extend(model.iter().map(|t| Triangle {
                v: [t.v[0] + d, t.v[1] + d, t.v[2] + d],
                ..*t
            }));
        }
    }
    // The base's materials without its ground (the last one): the loader's
    // framing adds its own.
    let keep = base.scene.materials.len().saturating_sub(1);
    let n = tris.len();
    let mut scene = scene::frame_model(scene::ObjModel {
        triangles: tris,
        materials: base.scene.materials[..keep].to_vec(),
        textures: Vec::new(),
        warnings: Vec::new(),
    })
    .scene;
    scene.settings.integrator = base.scene.settings.integrator;
    BenchScene {
        name: format!("{} {k}×{k}", base.name),
        source: format!("{}×{} grid of {}", k, k, base.source),
        model_triangles: n,
        scene,
    }
}

/// Centre of the scene's first light (area: the rectangle's centre), the
/// target of the benchmark's shadow rays.
pub fn light_target(scene: &Scene) -> Option<Vec3> {
    scene.lights.first().map(|l| match *l {
        Light::Point { position, .. } => position,
        Light::Area(AreaLight {
            corner, edge_u, edge_v, ..
        }) => corner + 0.5 * (edge_u + edge_v),
    })
}
