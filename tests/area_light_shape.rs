//! Area lights with skewed edges are parallelograms everywhere: the emitter
//! camera rays see has the shape and area of the one that is sampled for
//! lighting (issue 17, item 2), checked against closed forms on both
//! backends. GPU tests fail, never skip, without an adapter.

mod support;
use support::common;

use common::{add_quad, camera, scene, settings};
use kdray::gpu::{GpuContext, GpuRenderer};
use kdray::image::Image;
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene};
use kdray::scene::{AreaLight, Bsdf, Light, Scene};

fn context() -> GpuContext {
    GpuContext::new().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e:#}"))
}

fn both(ctx: &GpuContext, s: Scene) -> [Image; 2] {
    let settings = s.settings.clone();
    let p = PreparedScene::new(s, AccelKind::Kd);
    let c = kdray::cpu::render(&p, &settings, None).unwrap().image;
    let mut r = GpuRenderer::new(ctx, &p).unwrap();
    let g = r.render(&settings, &|_, _| {}).unwrap().image;
    [c, g]
}

/// The light: `edge_v` leans 0.8 along x. Normal `u × v` = −y.
const EDGE_U: Vec3 = Vec3::new(1.0, 0.0, 0.0);
const EDGE_V: Vec3 = Vec3::new(0.8, 0.0, 1.0);
const HEIGHT: f32 = 2.0;

fn skewed_light(radiance: f32) -> Light {
    Light::Area(AreaLight {
        corner: Vec3::new(-0.9, HEIGHT, -0.5),
        edge_u: EDGE_U,
        edge_v: EDGE_V,
        radiance: Vec3::splat(radiance),
    })
}

/// Looking straight up from the origin at the light, which lies in a plane
/// parallel to the image plane: the projection is a similarity, so the
/// emitter covers `area · (pixels per unit)²` pixels, where a unit at
/// distance `HEIGHT` spans `h / (2 · HEIGHT · tan(vfov / 2))` pixels.
/// Each pixel's value is radiance × the fraction of its samples that hit
/// the emitter, so the image sum over the radiance is that covered area.
#[test]
fn the_visible_emitter_has_the_parallelogram_area() {
    let ctx = context();
    let (w, h, fov) = (160, 120, 60.0f32);
    let mut s = scene(
        camera(Vec3::ZERO, Vec3::new(0.0, HEIGHT, 0.0), Vec3::Z, fov),
        settings(w, h, 16),
        vec![Bsdf::DEFAULT],
    );
    s.lights.push(skewed_light(1.0));
    s.settings.background = Vec3::ZERO;
    let per_unit = h as f64 / (2.0 * HEIGHT as f64 * (fov as f64 / 2.0).to_radians().tan());
    let expected = EDGE_U.cross(EDGE_V).length() as f64 * per_unit * per_unit;
    for (backend, img) in ["cpu", "gpu"].iter().zip(both(&ctx, s)) {
        let covered: f64 = img.pixels.iter().map(|p| p.x as f64).sum();
        eprintln!("{backend}: emitter covers {covered:.1} pixels, parallelogram {expected:.1}");
        // Only the boundary pixels are estimates: about the perimeter in
        // pixels (≈ 300) × a per-pixel error of ~1/√16 · ½, so ~40 pixels
        // at worst in sum and far less in practice (errors cancel). The
        // rectangle test of issue 17 covered ~1.6× the area.
        assert!(
            (covered - expected).abs() < 0.01 * expected,
            "{backend}: covered {covered}, expected {expected}"
        );
    }
}

/// Irradiance at `p` (normal +y) from a uniform one-sided polygon of unit
/// radiance: Lambert's formula, E = ½ Σ θ_i (n · ĝ_i), ĝ_i the unit normal
/// of the plane through p and edge i, for a polygon wound so it faces p.
fn polygon_irradiance(p: Vec3, corners: &[Vec3]) -> f64 {
    let n = Vec3::Y;
    let mut e = 0.0f64;
    for i in 0..corners.len() {
        let a = (corners[i] - p).normalize();
        let b = (corners[(i + 1) % corners.len()] - p).normalize();
        let theta = (a.dot(b) as f64).clamp(-1.0, 1.0).acos();
        let g = a.cross(b).normalize();
        e += theta * n.dot(g) as f64;
    }
    0.5 * e.abs()
}

/// A diffuse floor point under the light's skewed part, seen through a
/// one-pixel camera with a field of view of 0.02° (footprint ~1e-3 across,
/// over which the irradiance changes by < 1e-3 relative): radiance =
/// albedo/π · L · E, E from the closed form above. 16×16 stratified light
/// samples × 64 camera samples leave a Monte Carlo error well under 0.5 %.
#[test]
fn skewed_light_illuminates_as_its_parallelogram() {
    let ctx = context();
    let albedo = 0.8f32;
    let radiance = 5.0f32;
    for target in [
        Vec3::new(0.6, 0.0, 0.4),
        Vec3::new(-0.2, 0.0, 0.0),
        Vec3::new(1.3, 0.0, 1.2),
    ] {
        let mut s = scene(
            camera(target + Vec3::new(0.0, 0.5, 1.5), target, Vec3::Y, 0.02),
            settings(1, 1, 64),
            vec![Bsdf::Diffuse {
                albedo: Vec3::splat(albedo),
            }],
        );
        add_quad(
            &mut s,
            Vec3::new(-3.0, 0.0, 3.0),
            Vec3::new(6.0, 0.0, 0.0),
            Vec3::new(0.0, 0.0, -6.0),
            0,
        );
        s.lights.push(skewed_light(radiance));
        s.settings.light_samples = 16;
        let c0 = Vec3::new(-0.9, HEIGHT, -0.5);
        let corners = [c0, c0 + EDGE_U, c0 + EDGE_U + EDGE_V, c0 + EDGE_V];
        let expected = albedo as f64 / std::f64::consts::PI * radiance as f64 * polygon_irradiance(target, &corners);
        for (backend, img) in ["cpu", "gpu"].iter().zip(both(&ctx, s)) {
            let got = img.pixels[0].x as f64;
            eprintln!("{backend} at {target}: {got:.6}, closed form {expected:.6}");
            assert!(
                (got - expected).abs() < 0.005 * expected,
                "{backend} at {target}: {got}, expected {expected}"
            );
        }
    }
}

/// The frame's coordinates invert the parallelogram's parametrization for
/// skewed, rectangular and huge or tiny edges (the loader's range, 1e15).
#[test]
fn area_frame_coordinates_invert_the_parametrization() {
    use kdray::scene::AreaFrame;
    let cases = [
        (EDGE_U, EDGE_V),
        (Vec3::new(2.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 3.0)),
        (Vec3::new(1.0, 0.3, -0.2), Vec3::new(-0.4, 1.0, 0.9)),
        (Vec3::new(1e15, 0.0, 0.0), Vec3::new(5e14, 0.0, 1e15)),
        (Vec3::new(1e-6, 0.0, 0.0), Vec3::new(5e-7, 0.0, 1e-6)),
    ];
    for (u, v) in cases {
        let f = AreaFrame::new(u, v);
        assert!(f.normal.is_finite() && f.area > 0.0, "{u} {v}: {f:?}");
        for (s, t) in [(0.0, 0.0), (1.0, 1.0), (0.25, 0.75), (1.2, 0.5), (0.5, -0.1)] {
            let (gs, gt) = f.coords(s * u + t * v);
            assert!(
                (gs - s).abs() < 1e-5 && (gt - t).abs() < 1e-5,
                "{u} {v}: ({s}, {t}) → ({gs}, {gt})"
            );
        }
    }
    let degenerate = AreaFrame::new(EDGE_U, 2.0 * EDGE_U);
    assert_eq!(degenerate.normal, Vec3::ZERO);
    assert!(degenerate.coords(EDGE_U).0.is_finite());
}
