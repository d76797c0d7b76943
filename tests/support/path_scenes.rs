//! Scenes of the path integrator's closed-form and stiff cases, shared by
//! the CPU tests (`tests/path_closed_form.rs`) and the same cases on the
//! GPU (`tests/extreme_path.rs`).

use super::common::{add_quad, add_sphere, camera, scene, set_emission, settings};
use kdray::math::Vec3;
use kdray::scene::{Bsdf, Integrator, RenderSettings, Scene};

pub fn path_settings(w: u32, h: u32, spp: u32, max_depth: u32, background: Vec3) -> RenderSettings {
    RenderSettings {
        max_depth,
        background,
        integrator: Integrator::Path,
        ..settings(w, h, spp)
    }
}

/// A diffuse sphere of albedo 1 under the constant environment `c`.
pub fn white_furnace_sphere(c: Vec3, w: u32, spp: u32) -> Scene {
    let mut s = scene(
        camera(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, Vec3::Y, 50.0),
        path_settings(w, w, spp, 50, c),
        vec![Bsdf::Diffuse { albedo: Vec3::ONE }],
    );
    add_sphere(&mut s, Vec3::ZERO, 1.0, 0);
    s
}

/// The camera inside a closed cube from -1 to 1 whose walls (normals
/// inward) all have albedo `a` and emission `le`: it sees `le / (1 − a)`.
pub fn emissive_box(a: f32, le: f32, settings: RenderSettings) -> Scene {
    let mut s = scene(
        camera(Vec3::new(0.1, -0.2, 0.3), Vec3::new(1.0, 0.3, -0.6), Vec3::Y, 70.0),
        settings,
        vec![Bsdf::Diffuse { albedo: Vec3::splat(a) }],
    );
    set_emission(&mut s, &[Vec3::splat(le)]);
    let (x, y, z) = (Vec3::X * 2.0, Vec3::Y * 2.0, Vec3::Z * 2.0);
    let (lo, hi) = (Vec3::splat(-1.0), Vec3::splat(1.0));
    for (corner, u, v) in [
        (lo, x, y),
        (lo, y, z),
        (lo, z, x),
        (hi, -x, -y),
        (hi, -y, -z),
        (hi, -z, -x),
    ] {
        add_quad(&mut s, corner, u, v, 0);
    }
    for t in &mut s.triangles {
        let centre = (t.v[0] + t.v[1] + t.v[2]) / 3.0;
        if t.geometric_normal().dot(-centre) < 0.0 {
            t.v.swap(1, 2);
        }
        assert!(t.geometric_normal().dot(-centre) > 0.0);
    }
    s
}

/// The camera inside a closed glass sphere of `ior` under the constant
/// environment `c`: it sees `ior² · c`.
pub fn camera_inside_glass(c: Vec3, ior: f32, settings: RenderSettings) -> Scene {
    let mut s = scene(
        camera(Vec3::new(0.3, -0.2, 0.1), Vec3::new(-1.0, 0.1, -0.4), Vec3::Y, 80.0),
        RenderSettings {
            background: c,
            ..settings
        },
        vec![Bsdf::Glass {
            ior,
            tint: Vec3::ONE,
            roughness: 0.0,
        }],
    );
    add_sphere(&mut s, Vec3::ZERO, 1.0, 0);
    s
}

/// A tiny (1e-4), very bright (1e8) emissive sphere over a sharp glossy
/// floor (exponent 5000) seen at a grazing angle, under a dim sky.
pub fn tiny_emitter_over_grazing_glossy(w: u32, h: u32, spp: u32) -> Scene {
    let mut s = scene(
        camera(Vec3::new(0.0, 0.01, 4.0), Vec3::new(0.0, 0.0, 0.0), Vec3::Y, 30.0),
        path_settings(w, h, spp, 8, Vec3::splat(0.05)),
        vec![
            Bsdf::Glossy {
                albedo: Vec3::splat(0.3),
                specular: Vec3::splat(0.7),
                exponent: 5000.0,
            },
            Bsdf::Diffuse { albedo: Vec3::ZERO },
        ],
    );
    set_emission(&mut s, &[Vec3::ZERO, Vec3::splat(1e8)]);
    add_quad(
        &mut s,
        Vec3::new(-50.0, 0.0, -50.0),
        Vec3::new(0.0, 0.0, 100.0),
        Vec3::new(100.0, 0.0, 0.0),
        0,
    );
    add_sphere(&mut s, Vec3::new(0.0, 0.5, -2.0), 1e-4, 1);
    s
}

/// Asserts that every two of `strategies`' estimates of one expectation,
/// `stats[k] = (mean, standard error, _)`, agree within z < 4 (a false
/// alarm about once in 16,000 pairs for Gaussian errors).
pub fn means_agree<S: std::fmt::Debug>(strategies: &[S], stats: &[(f64, f64, f64)]) {
    for i in 0..stats.len() {
        for j in i + 1..stats.len() {
            let ((mi, ei, _), (mj, ej, _)) = (stats[i], stats[j]);
            let z = (mi - mj).abs() / (ei * ei + ej * ej).sqrt();
            assert!(
                z < 4.0,
                "{:?} vs {:?}: {mi} vs {mj} (z = {z:.1})",
                strategies[i],
                strategies[j]
            );
        }
    }
}
