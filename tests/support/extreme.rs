//! Shared by `tests/extreme_*.rs`: render one prepared scene on both
//! backends, check every image for NaN/Inf on the linear f32 output, and
//! write PNGs under `target/extreme/` for people to look at.
#![allow(dead_code)]

use kdray::gpu::GpuContext;
use kdray::image::Image;
use kdray::math::Vec3;
use kdray::render::{AccelKind, Backend, PreparedScene};
use kdray::scene::{AreaLight, Light, Scene};
use std::path::{Path, PathBuf};

/// The one GPU context helper (`support::context`).
#[allow(unused_imports)] // used by some of the test binaries
pub use super::context;

pub fn out_dir() -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/extreme");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

pub fn scene_file(name: &str) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/scenes/extreme")
        .join(name);
    kdray::scene::load_scene(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .scene
}

/// Asserts 0 NaN and 0 Inf pixels (linear values, before tone mapping).
pub fn assert_finite(name: &str, backend: &str, img: &Image) {
    let bad = img.non_finite_count();
    assert_eq!(bad, 0, "{name}: {bad} NaN/Inf pixels on the {backend}");
}

/// `prepared` rendered with its own settings through the renderer contract
/// (`kdray::backend::open`), saved and checked finite.
fn render_on(backend: Backend, ctx: Option<&GpuContext>, name: &str, prepared: &PreparedScene) -> Image {
    let settings = prepared.scene.settings.clone();
    let mut r = kdray::backend::open(backend, prepared, ctx)
        .unwrap_or_else(|e| panic!("{name}: {e:#}"))
        .renderer;
    assert_eq!(r.backend(), backend, "{name}");
    let img = r
        .render(prepared, &settings, &|_, _| {}, None)
        .unwrap_or_else(|e| panic!("{name}: {e:#}"))
        .image;
    let tag = backend.name();
    img.save(&out_dir().join(format!("{name}_{tag}.png"))).unwrap();
    assert_finite(name, &tag.to_uppercase(), &img);
    img
}

pub fn cpu(name: &str, prepared: &PreparedScene) -> Image {
    render_on(Backend::Cpu, None, name, prepared)
}

pub fn gpu(ctx: &GpuContext, name: &str, prepared: &PreparedScene) -> Image {
    render_on(Backend::Gpu, Some(ctx), name, prepared)
}

/// Both backends' images of `scene` (k-d tree), each checked finite.
pub fn both(ctx: &GpuContext, name: &str, scene: Scene) -> [Image; 2] {
    let p = PreparedScene::new(scene, AccelKind::Kd);
    [cpu(name, &p), gpu(ctx, name, &p)]
}

/// Mean of the channel means.
pub fn lum(v: Vec3) -> f64 {
    (v.x as f64 + v.y as f64 + v.z as f64) / 3.0
}

/// FLIP mean of `a` against reference `b` (both tone-clamped to [0, 1]).
pub fn flip(a: &Image, b: &Image) -> f64 {
    kdray::metrics::compare(a, b).unwrap().0.flip_mean
}

/// The scene with every position mapped by `p -> s·p + t` and point-light
/// intensities multiplied by `s²` so irradiance is unchanged: the image of
/// the transformed scene is the image of the original one.
pub fn transformed(scene: &Scene, s: f32, t: Vec3) -> Scene {
    let mut out = scene.clone();
    let map = |p: Vec3| p * s + t;
    for tri in &mut out.triangles {
        tri.v = tri.v.map(map);
    }
    for sp in &mut out.spheres {
        sp.center = map(sp.center);
        sp.radius *= s;
    }
    for l in &mut out.lights {
        match l {
            Light::Point { position, intensity } => {
                *position = map(*position);
                *intensity *= s * s;
            }
            Light::Area(AreaLight {
                corner, edge_u, edge_v, ..
            }) => {
                *corner = map(*corner);
                *edge_u *= s;
                *edge_v *= s;
            }
        }
    }
    out.camera.eye = map(out.camera.eye);
    out.camera.look_at = map(out.camera.look_at);
    out
}
