//! The benchmark scenes: the shipped meshes framed by the OBJ loader's
//! default scene, and a 4×4 grid of bunnies for the million-triangle size.

use crate::math::{Aabb, Vec3};
use crate::scene::{self, Camera, Light, Material, RenderSettings, Scene, Triangle};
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
/// (camera, ground quad, one area light).
pub fn mesh_scene(file: &str) -> Result<BenchScene> {
    let path = find_mesh(file).ok_or_else(|| anyhow!("{file} not found in {:?}", mesh_dirs()))?;
    let loaded = scene::scene_for_model(&path)?;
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
    let mut materials = base.scene.materials.clone();
    let mut names = base.scene.material_names.clone();
    // The base's ground material is last; reuse it.
    if materials.is_empty() {
        materials.push(Material::DEFAULT);
        names.push("default".into());
    }
    let ground = (materials.len() - 1) as u32;
    let n = tris.len();
    let scene = frame(tris, materials, names, ground);
    BenchScene {
        name: format!("{} {k}×{k}", base.name),
        source: format!("{}×{} grid of {}", k, k, base.source),
        model_triangles: n,
        scene,
    }
}

/// The framing of `scene_for_model`: camera on +z, slightly above, the
/// bounding sphere filling ~85% of the height; ground quad; one area light.
fn frame(mut triangles: Vec<Triangle>, materials: Vec<Material>, material_names: Vec<String>, ground: u32) -> Scene {
    let bounds = triangles.iter().fold(Aabb::EMPTY, |b, t| b.union(&t.bounds()));
    let center = bounds.center();
    let radius = triangles
        .iter()
        .flat_map(|t| t.v)
        .map(|p| p.distance(center))
        .fold(0.0f32, f32::max)
        .max(1e-3);
    let vfov_deg = 40.0f32;
    let distance = radius / (vfov_deg.to_radians() * 0.5).sin() / 0.85;
    let camera = Camera {
        eye: center + distance * Vec3::new(0.0, 0.35, 1.0).normalize(),
        look_at: center,
        up: Vec3::Y,
        vfov_deg,
    };
    let half = 8.0 * radius;
    let c = Vec3::new(center.x - half, bounds.min.y, center.z - half);
    let (eu, ev) = (Vec3::new(0.0, 0.0, 2.0 * half), Vec3::new(2.0 * half, 0.0, 0.0));
    for v in [[c, c + eu, c + eu + ev], [c, c + eu + ev, c + ev]] {
        triangles.push(Triangle {
            v,
            normals: None,
            material: ground,
        });
    }
    let light_center = center + radius * Vec3::new(1.0, 3.0, 2.0);
    let n = (center - light_center).normalize();
    let u = n.cross(Vec3::Y).normalize();
    let v = n.cross(u);
    let (edge_u, edge_v) = (radius * u, radius * v);
    let d2 = light_center.distance_squared(center);
    Scene {
        camera,
        settings: RenderSettings::default(),
        materials,
        material_names,
        lights: vec![Light::Area {
            corner: light_center - 0.5 * (edge_u + edge_v),
            edge_u,
            edge_v,
            radiance: Vec3::splat(1.35 * d2 / (radius * radius)),
        }],
        triangles,
        spheres: Vec::new(),
    }
}

/// Centre of the scene's first light (area: the rectangle's centre), the
/// target of the benchmark's shadow rays.
pub fn light_target(scene: &Scene) -> Option<Vec3> {
    scene.lights.first().map(|l| match *l {
        Light::Point { position, .. } => position,
        Light::Area {
            corner, edge_u, edge_v, ..
        } => corner + 0.5 * (edge_u + edge_v),
    })
}
