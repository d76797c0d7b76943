//! Helpers shared by `tests/golden.rs` and `tests/golden_stats.rs`: scene
//! loading at test size, golden paths, the update switch, output images.
#![allow(dead_code)]

use kdray::image::Image;
use kdray::metrics::ErrorMetrics;
use kdray::render::{AccelKind, PreparedScene};
use std::path::{Path, PathBuf};

/// Loads `scenes/FILE` and overrides its size, spp and seed (the rest of its
/// settings, light samples and depth included, are the file's).
pub fn load(file: &str, width: u32, height: u32, spp: u32, seed: u32) -> PreparedScene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(file);
    let loaded = kdray::scene::load_scene_or_model(&path).unwrap_or_else(|e| panic!("{e}"));
    assert!(loaded.warnings.is_empty(), "{file}: {:?}", loaded.warnings);
    let mut scene = loaded.scene;
    scene.settings.width = width;
    scene.settings.height = height;
    scene.settings.spp = spp;
    scene.settings.seed = seed;
    PreparedScene::new(scene, AccelKind::Kd)
}

/// `tests/golden/NAME`.
pub fn golden_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden").join(name)
}

/// True when the goldens are to be rewritten (`UPDATE_GOLDEN=1`).
pub fn update_golden() -> bool {
    std::env::var("UPDATE_GOLDEN").is_ok_and(|v| v == "1")
}

/// Loads a golden, failing (never writing it) when it is missing.
pub fn load_golden(path: &Path) -> Image {
    assert!(
        path.exists(),
        "missing golden {}: render and inspect it with `UPDATE_GOLDEN=1 cargo test --test golden`",
        path.display()
    );
    Image::load(path).unwrap_or_else(|e| panic!("{e:#}"))
}

/// Where every run leaves its actual and difference images.
pub fn output_dir() -> PathBuf {
    // Cargo sets CARGO_TARGET_TMPDIR for tests (not for the example that
    // shares this module); the system's temporary folder otherwise.
    let tmp = option_env!("CARGO_TARGET_TMPDIR").map_or_else(std::env::temp_dir, PathBuf::from);
    let dir = tmp.join("golden-output");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `img` as it reads back from a PNG (8-bit sRGB, clamped).
pub fn quantize(img: &Image) -> Image {
    kdray::metrics::srgb8_image(img.width, img.height, &img.to_srgb8())
}

/// Compares `actual` with `golden` and writes `NAME-BACKEND-actual.png` and
/// `NAME-BACKEND-difference.png` (the FLIP map in magma false colour).
pub fn compare_and_write(name: &str, backend: &str, actual: &Image, golden: &Image) -> ErrorMetrics {
    let dir = output_dir();
    actual.save(&dir.join(format!("{name}-{backend}-actual.png"))).unwrap();
    let (m, map) = kdray::metrics::compare(actual, golden).unwrap_or_else(|e| panic!("{name}: {e:#}"));
    kdray::metrics::srgb8_image(actual.width, actual.height, &map)
        .save(&dir.join(format!("{name}-{backend}-difference.png")))
        .unwrap();
    m
}

/// The one GPU context helper (`support::context`).
#[allow(unused_imports)] // used by some of the test binaries
pub use super::context;
