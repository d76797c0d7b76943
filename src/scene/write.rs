//! `render --write-scene`: the scene kdray generates around a bare model,
//! written as a TOML scene file that loads to the same scene, so it can be
//! edited and rendered again.
//!
//! Loading the file reproduces every triangle, light and setting bit for bit
//! (the test renders both and compares): numbers are written as the `f64`
//! of their `f32` (exact, and parsed back exactly), the mesh keeps its own
//! MTL materials (no `material` key) and is turned by the same exact `up`
//! permutation, and the ground quad is written with the corner and edges
//! [`super::frame_model`] built its triangles from. Material indices differ
//! (the scene file's named materials come before the mesh's), which no
//! renderer sees.

use super::frame::ground_quad;
use super::{Bsdf, Light, LoadedScene, UpAxis};
use crate::math::Vec3;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// The TOML text of `loaded`, a bare model's scene ([`super::frame_model`]
/// of the OBJ file `model`, turned by `up`), with its camera and settings
/// as they are now (the command line's changes included), for a scene file
/// written at `scene_file` (the mesh path is relative to its folder when
/// the model lies under it, else absolute).
pub fn model_scene_toml(loaded: &LoadedScene, model: &Path, up: UpAxis, scene_file: &Path) -> Result<String, String> {
    let s = &loaded.scene;
    if loaded.ground_triangles != 2 {
        return Err("only the scene of a bare model (its ground quad included) can be written".into());
    }
    let n_model = s.triangles.len() - 2;
    let ground_material = s.triangles[n_model].material as usize;
    let Bsdf::Diffuse { albedo: ground_albedo } = s.materials[ground_material].bsdf else {
        return Err("the ground of a bare model's scene is diffuse".into());
    };
    let (corner, edge_u, edge_v) = ground_quad(&s.triangles[..n_model]);
    let mesh = mesh_path(model, scene_file)?;

    let mut t = String::new();
    let w = &mut t;
    let _ = writeln!(
        w,
        "# Written by `kdray render {} --write-scene`: the scene kdray",
        model.display()
    );
    let _ = writeln!(
        w,
        "# generates around a bare model. Rendering this file gives the same image."
    );
    let c = &s.camera;
    let _ = writeln!(w, "\n[camera]");
    let _ = writeln!(w, "eye = {}", v3(c.eye));
    let _ = writeln!(w, "look_at = {}", v3(c.look_at));
    let _ = writeln!(w, "up = {}", v3(c.up));
    let _ = writeln!(w, "fov = {}", num(c.vfov_deg));
    let st = &s.settings;
    let _ = writeln!(w, "\n[image]");
    let _ = writeln!(w, "width = {}", st.width);
    let _ = writeln!(w, "height = {}", st.height);
    let _ = writeln!(w, "spp = {}", st.spp);
    let _ = writeln!(w, "max_depth = {}", st.max_depth);
    let _ = writeln!(w, "seed = {}", st.seed);
    let _ = writeln!(w, "\n[render]");
    let _ = writeln!(w, "integrator = \"{}\"", st.integrator.name());
    let _ = writeln!(w, "light_samples = {}", st.light_samples);
    let _ = writeln!(w, "shadows_through_glass = {}", st.shadows_through_glass);
    let _ = writeln!(w, "background = {}", v3(st.background));
    let _ = writeln!(
        w,
        "\n[materials.ground]\ntype = \"diffuse\"\nalbedo = {}",
        v3(ground_albedo)
    );
    for light in &s.lights {
        match *light {
            Light::Point { position, intensity } => {
                let _ = writeln!(w, "\n[[lights]]\ntype = \"point\"");
                let _ = writeln!(w, "position = {}\nintensity = {}", v3(position), v3(intensity));
            }
            Light::Area(a) => {
                let _ = writeln!(w, "\n[[lights]]\ntype = \"area\"");
                let _ = writeln!(w, "corner = {}\nedge_u = {}", v3(a.corner), v3(a.edge_u));
                let _ = writeln!(w, "edge_v = {}\nradiance = {}", v3(a.edge_v), v3(a.radiance));
            }
        }
    }
    // The model first, as kdray generated it (the renderers number
    // primitives in this order).
    let _ = writeln!(
        w,
        "\n[[objects]]\ntype = \"mesh\"\npath = {}",
        toml::Value::String(mesh)
    );
    if up != UpAxis::PosY {
        let _ = writeln!(w, "up = \"{}\"", up.name());
    }
    let _ = writeln!(w, "\n[[objects]]\ntype = \"quad\"\nmaterial = \"ground\"");
    let _ = writeln!(
        w,
        "corner = {}\nedge_u = {}\nedge_v = {}",
        v3(corner),
        v3(edge_u),
        v3(edge_v)
    );
    Ok(t)
}

/// `x` as TOML: the `f64` of the `f32`, which parses back to it exactly.
fn num(x: f32) -> String {
    format!("{:?}", x as f64)
}

fn v3(v: Vec3) -> String {
    format!("[{}, {}, {}]", num(v.x), num(v.y), num(v.z))
}

/// The model's path as the scene file at `scene_file` must name it.
fn mesh_path(model: &Path, scene_file: &Path) -> Result<String, String> {
    let model = std::fs::canonicalize(model).map_err(|e| format!("{}: {e}", model.display()))?;
    let dir = scene_file
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let dir = std::fs::canonicalize(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let path: PathBuf = model.strip_prefix(&dir).map(Path::to_path_buf).unwrap_or(model.clone());
    path.to_str().map(str::to_string).ok_or_else(|| {
        format!(
            "{}: the model's path is not UTF-8, so a scene file cannot name it",
            model.display()
        )
    })
}
