//! Measures naga's injected runtime checks: the same scene rendered with a
//! checked shader module and with `create_shader_module_trusted` +
//! `ShaderRuntimeChecks::unchecked()`. Both must give the identical image;
//! the timings are printed (run with `--nocapture`) and recorded in
//! `src/gpu/renderer.rs` next to `DEFAULT_BOUNDS_CHECKS`.

mod support;
use support::gpu_scenes;

use gpu_scenes::*;
use kdray::gpu::{BoundsChecks, GpuRenderer};
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene};
use kdray::scene::Bsdf;

#[test]
fn checked_and_unchecked_modules_agree_and_are_timed() {
    let ctx = context();
    // Tiny by default (CI time); KDRAY_GPU_BENCH=1 gives the measurement size.
    let bench = std::env::var_os("KDRAY_GPU_BENCH").is_some();
    let st = if bench {
        settings(160, 120, 4)
    } else {
        settings(40, 30, 1)
    };
    let runs = if bench { 3 } else { 1 };
    let mut s = materials_scene(st.clone());
    let m = add_material(
        &mut s,
        "mesh",
        Bsdf::Diffuse {
            albedo: Vec3::new(0.6, 0.5, 0.4),
        },
    );
    let (rings, segments) = if bench { (24, 48) } else { (8, 12) };
    add_mesh_sphere(&mut s, Vec3::new(0.0, 1.6, -0.5), 0.6, rings, segments, m);
    let accel = if std::env::var_os("KDRAY_BRUTE").is_some() {
        AccelKind::None
    } else {
        AccelKind::Kd
    };
    let prepared = PreparedScene::new(s, accel);
    let mut images = Vec::new();
    for checks in [BoundsChecks::Checked, BoundsChecks::Unchecked] {
        let mut r = GpuRenderer::with_checks(&ctx, &prepared, checks).unwrap_or_else(|e| panic!("{e:#}"));
        let mut best = f64::MAX;
        let mut last = None;
        for _ in 0..runs {
            let out = r.render(&st, &|_, _| {}).unwrap_or_else(|e| panic!("{e:#}"));
            best = best.min(out.render_ms);
            last = Some(out);
        }
        let out = last.unwrap();
        eprintln!(
            "{checks:?}: best of {runs} {best:.1} ms, {} rays, {:.2} Mrays/s ({} triangles, {:?})",
            out.rays,
            out.rays as f64 / best / 1e3,
            prepared.scene.triangles.len(),
            accel
        );
        images.push(out.image);
    }
    assert_eq!(images[0].non_finite_count(), 0);
    assert!(images[0] == images[1], "checked and unchecked images differ");
}
