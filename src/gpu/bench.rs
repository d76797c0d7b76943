//! Specialized against all-features kernels (issue 8): what leaving out
//! unused features saves in shader compile time, pipeline creation time and
//! render time. `kdray bench` can call [`bench_specialization`].

use super::context::GpuContext;
use super::pipeline::BuildTimes;
use super::renderer::GpuRenderer;
use super::shader::FeatureSet;
use crate::render::PreparedScene;
use anyhow::Result;

/// The figures of one scene.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SpecializationFigures {
    /// The caller's name for the scene.
    pub scene: String,
    /// The scene's own feature set (the specialized kernel).
    pub features: FeatureSet,
    /// Build times of the specialized and of the all-features kernel.
    pub specialized_build: BuildTimes,
    pub all_build: BuildTimes,
    /// Render times (best of `repeats`) of the scene's own settings.
    pub specialized_render_ms: f64,
    pub all_render_ms: f64,
    /// Rays traced per render (the same for both kernels).
    pub rays: u64,
    /// Largest per-channel difference between the two images (0 when the
    /// kernels agree bit for bit).
    pub max_abs_diff: f32,
}

impl SpecializationFigures {
    /// all-features / specialized pipeline creation (driver compile) time.
    pub fn pipeline_ratio(&self) -> f64 {
        self.all_build.pipeline_ms / self.specialized_build.pipeline_ms.max(1e-9)
    }

    /// all-features / specialized render time.
    pub fn render_ratio(&self) -> f64 {
        self.all_render_ms / self.specialized_render_ms.max(1e-9)
    }
}

/// For each `(name, scene)`: builds the specialized and the all-features
/// kernel (each timed from scratch), renders the scene's own settings with
/// each `repeats` times (best time kept, the two kernels interleaved) and
/// compares the images.
pub fn bench_specialization(
    ctx: &GpuContext,
    scenes: &[(String, PreparedScene)],
    repeats: u32,
) -> Result<Vec<SpecializationFigures>> {
    let mut out = Vec::new();
    for (name, prepared) in scenes {
        let settings = prepared.scene.settings.clone();
        let mut r = GpuRenderer::new(ctx, prepared)?;
        let features = r.required_features();
        let specialized_build = r.time_pipeline_build(features)?;
        // Every feature in the scene's mode (path or Whitted).
        let all_build = r.time_pipeline_build(FeatureSet {
            path: features.path,
            ..FeatureSet::ALL
        })?;
        // Build (untimed) the all-features pipeline the renders below use.
        r.set_features(FeatureSet::ALL)?;
        let (mut best_s, mut best_a) = (f64::MAX, f64::MAX);
        let (mut img_s, mut img_a, mut rays) = (None, None, 0);
        for _ in 0..repeats.max(1) {
            r.set_features(features)?;
            let o = r.render(&settings, &|_, _| {})?;
            best_s = best_s.min(o.render_ms);
            rays = o.rays;
            img_s = Some(o.image);
            r.set_features(FeatureSet::ALL)?;
            let o = r.render(&settings, &|_, _| {})?;
            best_a = best_a.min(o.render_ms);
            img_a = Some(o.image);
        }
        let (a, b) = (img_s.unwrap(), img_a.unwrap());
        let max_abs_diff = a
            .pixels
            .iter()
            .zip(&b.pixels)
            .map(|(p, q)| (*p - *q).abs().max_element())
            .fold(0.0f32, f32::max);
        out.push(SpecializationFigures {
            scene: name.clone(),
            features,
            specialized_build,
            all_build,
            specialized_render_ms: best_s,
            all_render_ms: best_a,
            rays,
            max_abs_diff,
        });
    }
    Ok(out)
}
