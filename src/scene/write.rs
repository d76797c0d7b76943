//! `render --write-scene`: the scene kdray generates around a bare model,
//! written as a TOML scene file that loads to the same scene, so it can be
//! edited and rendered again.
//!
//! Loading the file reproduces every triangle, light and setting bit for bit
//! (the test renders both and compares): numbers are written as the
//! shortest decimal that reads back to the same `f32` (`0.16`, not the
//! `0.1599999964237213` of its `f64`; checked as written, [`num`]), keys
//! the scene's integrator does not read are left out (`light_samples` and
//! `shadows_through_glass` under path), the mesh keeps its own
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
    // Whitted's keys only: the path integrator samples one light per
    // vertex and never lets shadow rays through glass.
    if st.integrator == super::Integrator::Whitted {
        let _ = writeln!(w, "light_samples = {}", st.light_samples);
        let _ = writeln!(w, "shadows_through_glass = {}", st.shadows_through_glass);
    }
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

/// `x` as a TOML float: the shortest decimal that reads back to the same
/// `f32` (Rust's `Display` for `f32`; the loader reads an `f64` and rounds
/// it to `f32`, so the round trip is checked, falling back to the `f64`'s
/// exact digits where the two roundings could differ), with a `.0` where
/// it would otherwise read as an integer.
pub(crate) fn num(x: f32) -> String {
    let short = format!("{x}");
    let text = match short.parse::<f64>() {
        Ok(v) if (v as f32).to_bits() == x.to_bits() => short,
        _ => format!("{:?}", x as f64),
    };
    if text.contains(['.', 'e', 'E', 'i', 'n']) {
        text
    } else {
        text + ".0"
    }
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

#[cfg(test)]
mod tests {
    use super::num;

    /// Short, exact, and a float for TOML: every `f32` of a sweep over
    /// the exponents and a set of awkward values reads back to its bits.
    #[test]
    fn numbers_are_short_and_exact() {
        assert_eq!(num(0.16), "0.16");
        assert_eq!(num(1.0), "1.0");
        assert_eq!(num(-2.5), "-2.5");
        assert_eq!(num(0.1 + 0.2), "0.3");
        assert_eq!(num(1e-7), "0.0000001");
        let mut x = f32::from_bits(1);
        let mut checked = 0;
        while x.is_finite() {
            for v in [x, -x, x * 1.1, x / 3.0, f32::from_bits(x.to_bits() + 1)] {
                let t = num(v);
                let back: f64 = t.parse().unwrap();
                assert_eq!((back as f32).to_bits(), v.to_bits(), "{v:e} written as {t}");
                assert!(
                    toml::from_str::<toml::Value>(&format!("k = {t}")).unwrap()["k"].is_float(),
                    "{t}"
                );
                checked += 1;
            }
            x *= 1.7;
        }
        assert!(checked > 1000);
    }
}
