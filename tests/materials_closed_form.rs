//! Closed-form checks of every material on both backends (issue 17, part 3).
//!
//! The goldens and the statistical reference are made by the CPU renderer
//! itself, so they cannot tell a shading bug that is in the CPU (and the GPU)
//! from the truth. These tests can: each renders a 1×1 image of a plane seen
//! through a very narrow field of view (the glass slab: 128×128 pixels at 1
//! spp in the same narrow view, averaged), where the radiance is a closed
//! form of the geometry (docs/transport.md gives the estimator), and
//! compares both backends' pixel with it.
//!
//! ## The pixel footprint
//!
//! A 1×1 image's camera rays are jittered over the whole pixel, i.e. over the
//! full field of view: `VFOV_DEG = 1e-4°`, so every primary ray is within
//! `atan(√2·tan(0.5e-4°)) ≈ 1.2e-6 rad` of the central ray. The expected
//! value is the closed form along the central ray; the footprint error is
//! bounded by evaluating the same closed form along the four rays through
//! the pixel's corners (the extremes of the jitter) and taking the largest
//! difference from the centre, per channel ([`footprint`]). Over a
//! footprint this small every closed form here is linear to far below f32
//! precision, so the corners bound it; in practice it is ≤ 1e-6 relative,
//! up to 2e-5 at the 80° view of the diffuse plane (the footprint on the
//! plane grows as 1/cos).
//!
//! ## Tolerances
//!
//! Deterministic checks (diffuse, glossy, metal, mirror, shadows): `|got −
//! expected| ≤ footprint + REL_TOL·|expected|` per channel. `REL_TOL` covers
//! the renderers' f32 arithmetic (see its comment). The simulated bugs the
//! tests are designed to catch (issue 17: glossy `specular` halved, mirror
//! reflectance × 8/9, metal's Schlick term dropped, a dropped cosine, a
//! swapped Fresnel branch) change the radiance by ≥ 5 %, thousands of times
//! the tolerance.
//!
//! The glass slab is stochastic (a Fresnel-weighted choice per interface):
//! its expectation and variance come from a recursion over the interfaces
//! and `max_depth` ([`slab_moments`]), and it is checked within `K_SIGMA`
//! standard deviations of the mean of `GLASS_SAMPLES` samples.
//!
//! GPU tests fail, never skip, without an adapter (lavapipe in CI).

mod support;
use support::gpu_scenes;

use glam::DVec3;
use gpu_scenes::{add_material, add_quad, context};
use kdray::gpu::GpuRenderer;
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene};
use kdray::scene::{AreaLight, Bsdf, Camera, Light, RenderSettings, Scene};
use std::f64::consts::PI;

/// Full vertical field of view of every camera here (see the module doc).
const VFOV_DEG: f32 = 1e-4;

/// Relative tolerance of the deterministic checks, on top of the footprint
/// bound. The renderers compute in f32 (unit roundoff 6e-8): the
/// normalizations, the BRDF's `powf`, the division by d² cost a few ulp
/// (≈ 1e-6 relative observed at normal views), and, on the GPU, FMA
/// contraction and the driver's `pow`/`inverseSqrt`/`sqrt` change the last
/// bits, not more (the two backends agree to ≤ 3e-6 relative here). The
/// largest error is the f32 hit point on a plane whose vertices are ~10 from
/// the origin, seen at 80° from its normal: the ray–triangle `t` is good to
/// a few ulp of the vertex magnitudes, which the grazing ray turns into a
/// displacement of the hit point along the plane; observed 1.4e-5 relative
/// (both backends, the same), every other view ≤ 8e-6 (printed by every test
/// as `rel`). 1e-4 is 7× the worst observed, for another libm or GPU, and
/// still 500× below the smallest simulated bug (5 %).
const REL_TOL: f64 = 1e-4;

/// The glass renders are `GLASS_SIDE²` pixels at 1 sample each, all inside
/// the same 1e-4° cone (the field of view is that of the whole image, so
/// the footprint bound is the same as a 1×1 image's), and the check is on
/// their mean: `GLASS_SAMPLES` samples in one dispatch, where as many
/// samples of one pixel would take 2,000 dispatches on lavapipe (8 samples
/// per invocation) and half a minute. The mean has standard deviation
/// `σ/√GLASS_SAMPLES` (= σ/128).
const GLASS_SIDE: u32 = 128;
const GLASS_SAMPLES: u32 = GLASS_SIDE * GLASS_SIDE;

/// Glass checks pass within `K_SIGMA` standard deviations of the mean. The
/// samples are independent (each draws its numbers from the hash of pixel,
/// sample index, dimension and seed) and the mean of 16384 of them is normal
/// to high accuracy, so a correct renderer fails one check with probability
/// `P(|Z| > 5) = 5.7e-7`; there are 12 checks per backend (channels of one
/// check are correlated, not independent), so the whole test raises a false
/// alarm with probability < 1e-5 for a random seed (the seed is fixed, so in
/// fact it passes or fails deterministically; observed, the worst of the 24
/// checks is 2.8 σ, most are below 1.5 σ). The swapped Fresnel branch moves
/// the normal-incidence mean by > 100 σ.
const K_SIGMA: f64 = 5.0;

// ---- scene and camera helpers -------------------------------------------

/// 1×1 pixel at `spp`.
fn settings(spp: u32, max_depth: u32, background: DVec3) -> RenderSettings {
    RenderSettings {
        integrator: kdray::scene::Integrator::Whitted,
        width: 1,
        height: 1,
        spp,
        max_depth,
        seed: 11,
        light_samples: 1,
        shadows_through_glass: false,
        background: background.as_vec3(),
        sample_clamp: None,
    }
}

fn empty_scene(settings: RenderSettings) -> Scene {
    Scene {
        camera: look(DVec3::new(0.0, 1.0, 1.0), DVec3::ZERO),
        settings,
        materials: Vec::new(),
        lights: Vec::new(),
        triangles: Vec::new(),
        spheres: Vec::new(),
        textures: Vec::new(),
        environment: None,
    }
}

/// The plane y = 0, normal +y, 20 × 20 around the origin. Its diagonal (the
/// shared edge of its two triangles) runs along z = −3 − x, away from every
/// point the tests look at.
fn add_floor(s: &mut Scene, material: u32) {
    add_quad(
        s,
        Vec3::new(-10.0, 0.0, 7.0),
        Vec3::new(20.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -20.0),
        material,
    );
}

/// A camera at `eye` looking at `target` through [`VFOV_DEG`].
fn look(eye: DVec3, target: DVec3) -> Camera {
    let dir = (target - eye).normalize();
    let up = if dir.y.abs() > 0.9 { Vec3::Z } else { Vec3::Y };
    Camera {
        eye: eye.as_vec3(),
        look_at: target.as_vec3(),
        up,
        vfov_deg: VFOV_DEG,
    }
}

/// A camera `dist` from `target` on the plane y = 0, at `theta_deg` from the
/// normal (+y), in the vertical plane of azimuth `azimuth_deg`.
fn look_at_angle(target: DVec3, theta_deg: f64, azimuth_deg: f64, dist: f64) -> Camera {
    let (t, a) = (theta_deg.to_radians(), azimuth_deg.to_radians());
    let eye = target + dist * DVec3::new(t.sin() * a.cos(), t.cos(), t.sin() * a.sin());
    look(eye, target)
}

/// `f` along the camera's central ray, and the footprint bound: the largest
/// per-channel difference of `f` along the rays through the image's corners
/// from that value (see the module doc; images here are square, so the
/// corners are those of the 1×1 image's pixel).
fn footprint(cam: &Camera, f: impl Fn(DVec3, DVec3) -> DVec3) -> (DVec3, DVec3) {
    let frame = cam.frame(1, 1);
    let o = frame.eye.as_dvec3();
    let ray = |sx: f32, sy: f32| frame.direction(sx, sy, 1, 1).as_dvec3().normalize();
    let centre = f(o, ray(0.5, 0.5));
    let spread = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
        .into_iter()
        .map(|(x, y)| (f(o, ray(x, y)) - centre).abs())
        .fold(DVec3::ZERO, DVec3::max);
    (centre, spread)
}

/// Where the ray `o + t·d` meets the plane y = `y`.
fn hit_plane_y(o: DVec3, d: DVec3, y: f64) -> DVec3 {
    o + d * ((y - o.y) / d.y)
}

/// One check: a camera, the settings of its render, the expected value of
/// the image's mean (its pixel, for 1×1) and the per-channel tolerance.
struct View {
    name: String,
    camera: Camera,
    settings: RenderSettings,
    expected: DVec3,
    tol: DVec3,
}

impl View {
    /// A deterministic check: tolerance = footprint + [`REL_TOL`]·|expected|.
    fn exact(name: String, camera: Camera, settings: RenderSettings, f: impl Fn(DVec3, DVec3) -> DVec3) -> View {
        let (expected, spread) = footprint(&camera, f);
        View {
            name,
            camera,
            settings,
            expected,
            tol: spread + REL_TOL * expected.abs(),
        }
    }
}

/// Renders every view on the CPU and the GPU (one renderer, the camera set
/// per view) and checks each pixel against its expectation; reports every
/// failure of both backends, then fails.
fn check_views(test: &str, scene: Scene, views: &[View]) {
    let mut prepared = PreparedScene::new(scene, AccelKind::Kd);
    let ctx = context();
    let mut gpu = GpuRenderer::new(&ctx, &prepared).unwrap_or_else(|e| panic!("{test}: {e:#}"));
    let mut failures = Vec::new();
    for v in views {
        prepared.scene.camera = v.camera;
        let cpu = kdray::cpu::render(&prepared, &v.settings, None).unwrap().image;
        gpu.set_camera(v.camera);
        let g = gpu
            .render(&v.settings, &|_, _| {})
            .unwrap_or_else(|e| panic!("{test} {}: {e:#}", v.name))
            .image;
        for (backend, img) in [("cpu", cpu), ("gpu", g)] {
            let got = img.pixels.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / img.pixels.len() as f64;
            let err = (got - v.expected).abs();
            let rel = err / v.expected.abs().max(DVec3::splat(1e-30));
            let ok = err.cmple(v.tol).all() && got.is_finite();
            eprintln!(
                "{test} {} {backend}: got {got:.7}, expected {:.7}, |err| {} (rel {}), tol {}{}",
                v.name,
                v.expected,
                sci(err, 2),
                sci(rel, 2),
                sci(v.tol, 2),
                if ok { "" } else { "  FAIL" }
            );
            if !ok {
                failures.push(format!(
                    "{} {backend}: got {got:.7}, expected {:.7} ± {}",
                    v.name,
                    v.expected,
                    sci(v.tol, 2)
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{test}:\n  {}", failures.join("\n  "));
}

/// `[x, y, z]` in `{:.Ne}` notation.
fn sci(v: DVec3, digits: usize) -> String {
    format!("[{:.digits$e}, {:.digits$e}, {:.digits$e}]", v.x, v.y, v.z)
}

fn rgb(r: f64, g: f64, b: f64) -> DVec3 {
    DVec3::new(r, g, b)
}

// ---- diffuse --------------------------------------------------------------

/// A Lambertian plane under a point light at an oblique angle (cos θ ≈ 0.47
/// at the origin): `L = albedo/π · I · cos θ / d²` (intensity in W/sr),
/// whatever the viewing direction; seen from straight above, obliquely and
/// nearly grazing (80°). Catches a dropped or doubled surface cosine, a
/// wrong 1/π or 1/d², a channel mix-up.
#[test]
fn diffuse_plane_under_a_point_light() {
    let albedo = rgb(0.8, 0.5, 0.25);
    let (lp, intensity) = (DVec3::new(1.6, 0.9, -0.5), rgb(3.0, 2.5, 2.0));
    let mut s = empty_scene(settings(1, 8, DVec3::splat(0.3)));
    let m = add_material(
        &mut s,
        "diffuse",
        Bsdf::Diffuse {
            albedo: albedo.as_vec3(),
        },
    );
    add_floor(&mut s, m);
    s.lights.push(Light::Point {
        position: lp.as_vec3(),
        intensity: intensity.as_vec3(),
    });
    let radiance = |o: DVec3, d: DVec3| {
        let p = hit_plane_y(o, d, 0.0);
        let to = lp - p;
        let d2 = to.length_squared();
        albedo / PI * intensity * (to.y / d2.sqrt()) / d2
    };
    let targets = [
        (DVec3::ZERO, 0.0, 0.0),
        (DVec3::ZERO, 55.0, 150.0),
        (DVec3::new(0.3, 0.0, 0.4), 80.0, -60.0),
        (DVec3::new(-0.7, 0.0, 0.2), 35.0, 20.0),
    ];
    let views: Vec<View> = targets
        .iter()
        .map(|&(t, theta, az)| {
            View::exact(
                format!("target {t} view {theta}°"),
                look_at_angle(t, theta, az, 2.5),
                s.settings.clone(),
                radiance,
            )
        })
        .collect();
    check_views("diffuse_point", s, &views);
}

/// `∫ cos θ · cos θ_l / d² dA` over the parallelogram `corner + s·u + t·v`
/// as seen from `p` on the plane y = 0 (normal +y), by the midpoint rule on
/// `m × m` cells; also the light-sampling bound of a `k × k` stratified
/// estimate of it (see [`diffuse_plane_under_a_tilted_area_light`]).
fn area_light_integral(p: DVec3, corner: DVec3, u: DVec3, v: DVec3, m: usize, k: usize) -> (f64, f64) {
    let cross = u.cross(v);
    let (area, n_l) = (cross.length(), cross.normalize());
    let g = |a: f64, b: f64| {
        let to = corner + a * u + b * v - p;
        let d2 = to.length_squared();
        let wi = to / d2.sqrt();
        (wi.y.max(0.0) * (-n_l.dot(wi)).max(0.0)) / d2
    };
    let mut integral = 0.0;
    for i in 0..m {
        for j in 0..m {
            integral += g((i as f64 + 0.5) / m as f64, (j as f64 + 0.5) / m as f64);
        }
    }
    integral *= area / (m * m) as f64;
    // Each stratum's sample lies in the stratum, so its term is within the
    // integrand's range over the stratum: the stratified estimate is within
    // Σ_strata (max − min) · area/k² of the integral. The integrand is
    // smooth and, over a stratum 1/400 of the distance across, linear to
    // 1e-6 of its range, so the range is attained at the stratum's corners
    // (sampled here on a 3 × 3 grid to be safe).
    let mut bound = 0.0;
    for i in 0..k {
        for j in 0..k {
            let vals: Vec<f64> = (0..9)
                .map(|c| {
                    g(
                        (i as f64 + (c % 3) as f64 / 2.0) / k as f64,
                        (j as f64 + (c / 3) as f64 / 2.0) / k as f64,
                    )
                })
                .collect();
            let (lo, hi) = vals
                .iter()
                .fold((f64::MAX, f64::MIN), |(lo, hi), &x| (lo.min(x), hi.max(x)));
            bound += (hi - lo) * area / (k * k) as f64;
        }
    }
    (integral, bound)
}

/// A Lambertian plane under a small tilted area light (0.01 × 0.01, about
/// 1.6 away; cos θ ≈ 0.59 at the surface, cos θ_l ≈ 0.47 at the light):
/// `L = albedo/π · L_e · ∫ cos θ cos θ_l / d² dA`, the integral by a fine
/// midpoint rule. The renderers' stratified estimate (4 × 4 strata) lies
/// within a computable bound of the integral (see [`area_light_integral`]):
/// ≈ 0.3 % of it here, 200× below the effect of a dropped cosine at the
/// light (× 2.1) or at the surface (× 1.7).
#[test]
fn diffuse_plane_under_a_tilted_area_light() {
    let albedo = rgb(0.8, 0.5, 0.25);
    let le = rgb(2.0e5, 1.5e5, 1.0e5);
    let k = 4usize;
    let size = 0.01;
    // edge_u × edge_v = size² · (0.15, −1, 0): facing down and tilted.
    let (u, v) = (size * DVec3::new(1.0, 0.15, 0.0), size * DVec3::new(0.0, 0.0, 1.0));
    let corner = DVec3::new(1.2, 0.9, 0.3) - 0.5 * (u + v);
    let mut st = settings(16, 8, DVec3::splat(0.3));
    st.light_samples = k as u32;
    let mut s = empty_scene(st);
    let m = add_material(
        &mut s,
        "diffuse",
        Bsdf::Diffuse {
            albedo: albedo.as_vec3(),
        },
    );
    add_floor(&mut s, m);
    s.lights.push(Light::Area(AreaLight {
        corner: corner.as_vec3(),
        edge_u: u.as_vec3(),
        edge_v: v.as_vec3(),
        radiance: le.as_vec3(),
    }));
    let targets = [(DVec3::ZERO, 30.0, 200.0), (DVec3::new(0.4, 0.0, -0.3), 70.0, 120.0)];
    let views: Vec<View> = targets
        .iter()
        .map(|&(t, theta, az)| {
            let camera = look_at_angle(t, theta, az, 2.5);
            let radiance = |o: DVec3, d: DVec3| {
                let p = hit_plane_y(o, d, 0.0);
                albedo / PI * le * area_light_integral(p, corner, u, v, 200, k).0
            };
            let (expected, spread) = footprint(&camera, radiance);
            let (_, light_bound) = area_light_integral(t, corner, u, v, 200, k);
            let tol = spread + albedo / PI * le * light_bound + REL_TOL * expected;
            View {
                name: format!("target {t} view {theta}°"),
                camera,
                settings: s.settings.clone(),
                expected,
                tol,
            }
        })
        .collect();
    check_views("diffuse_area", s, &views);
}

// ---- glossy ---------------------------------------------------------------

/// Energy-normalized Blinn-Phong under a point light:
/// `L = (albedo/π + specular·c(e)·cos^e θ_h) · I · cos θ / d²` (`c(e)` the
/// exact normalization, `(e+2)(e+4) / (8π (2^(−e/2) + e))`; its albedo is
/// checked against a quadrature of the lobe in tests/bsdf_closed_form.rs), with
/// `h = normalize(wi + wo)` (src/cpu/mod.rs `brdf`). Views at the exact
/// mirror direction of the light (cos θ_h = 1, where the lobe is 10× the
/// diffuse term), two views a few degrees off it, and one far off (diffuse
/// only). Catches a
/// halved `specular` (−45 % at the peak), a wrong normalization or exponent.
#[test]
fn glossy_plane_under_a_point_light() {
    let (albedo, specular, e) = (rgb(0.2, 0.3, 0.4), rgb(0.5, 0.4, 0.3), 30.0f64);
    let (lp, intensity) = (DVec3::new(1.6, 0.9, -0.5), rgb(3.0, 2.5, 2.0));
    let mut s = empty_scene(settings(1, 8, DVec3::splat(0.3)));
    let m = add_material(
        &mut s,
        "glossy",
        Bsdf::Glossy {
            albedo: albedo.as_vec3(),
            specular: specular.as_vec3(),
            exponent: e as f32,
        },
    );
    add_floor(&mut s, m);
    s.lights.push(Light::Point {
        position: lp.as_vec3(),
        intensity: intensity.as_vec3(),
    });
    let radiance = |o: DVec3, d: DVec3| {
        let p = hit_plane_y(o, d, 0.0);
        let to = lp - p;
        let d2 = to.length_squared();
        let wi = to / d2.sqrt();
        let h = (wi - d).normalize();
        let c = (e + 2.0) * (e + 4.0) / (8.0 * PI * ((-0.5 * e).exp2() + e));
        let f = albedo / PI + specular * (c * h.y.max(0.0).powf(e));
        f * intensity * wi.y / d2
    };
    // The light seen from the origin: θ = acos(0.9/|lp|), azimuth of (x, z).
    let theta_l = (lp.y / lp.length()).acos().to_degrees();
    let az_l = lp.z.atan2(lp.x).to_degrees();
    let views: Vec<View> = [
        ("mirror direction", theta_l, az_l + 180.0),
        ("mirror direction, θ − 6°", theta_l - 6.0, az_l + 180.0),
        ("mirror direction, θ + 5°, azimuth + 25°", theta_l + 5.0, az_l + 205.0),
        ("far off (the light's side)", 20.0, az_l),
    ]
    .iter()
    .map(|&(name, theta, az)| {
        View::exact(
            name.to_string(),
            look_at_angle(DVec3::ZERO, theta, az, 2.5),
            s.settings.clone(),
            radiance,
        )
    })
    .collect();
    check_views("glossy_point", s, &views);
}

// ---- metal and mirror -----------------------------------------------------

/// Cosines of incidence of the metal and mirror views: normal to grazing.
const COS_I: [f64; 6] = [1.0, 0.8, 0.5, 0.2, 0.05, 0.02];

/// A plane of `material` reflecting the uniform background `b`, at every
/// angle of [`COS_I`] (expected `reflectance(cos_i) · b`), and with
/// `max_depth = 1` (the reflected ray is not traced: black).
fn reflecting_plane(test: &str, material: Bsdf, b: DVec3, reflectance: impl Fn(f64) -> DVec3) {
    let mut s = empty_scene(settings(1, 8, b));
    let m = add_material(&mut s, "specular", material);
    add_floor(&mut s, m);
    let mut views: Vec<View> = COS_I
        .iter()
        .enumerate()
        .map(|(i, &c)| {
            View::exact(
                format!("cos_i {c}"),
                look_at_angle(DVec3::new(0.2, 0.0, -0.1), c.acos().to_degrees(), 40.0 * i as f64, 2.0),
                s.settings.clone(),
                |_, d| reflectance(-d.y) * b,
            )
        })
        .collect();
    views.push(View {
        name: "max_depth 1".into(),
        camera: look_at_angle(DVec3::ZERO, 30.0, 0.0, 2.0),
        settings: settings(1, 1, b),
        expected: DVec3::ZERO,
        tol: DVec3::ZERO,
    });
    check_views(test, s, &views);
}

/// Metal with Schlick Fresnel: `L = (F0 + (1 − F0)(1 − cos_i)^5) · B`. At
/// normal incidence that is F0; at cos_i = 0.05 the blue channel reflects
/// 0.81 instead of F0 = 0.25: dropping the Schlick term (metal → mirror) is
/// off by 3× there.
#[test]
fn metal_plane_follows_schlick_at_set_angles() {
    let f0 = rgb(0.9, 0.6, 0.25);
    reflecting_plane(
        "metal",
        Bsdf::Metal {
            reflectance: f0.as_vec3(),
            fresnel: true,
            roughness: 0.0,
        },
        rgb(0.8, 1.0, 0.6),
        |c| f0 + (DVec3::ONE - f0) * (1.0 - c).powi(5),
    );
}

/// Mirror: `L = R · B` at every angle (no Fresnel). A reflectance scaled by
/// 8/9 is off by 11 %.
#[test]
fn mirror_plane_reflects_its_reflectance_at_every_angle() {
    let r = rgb(0.9, 0.75, 0.5);
    reflecting_plane(
        "mirror",
        Bsdf::Metal {
            reflectance: r.as_vec3(),
            fresnel: false,
            roughness: 0.0,
        },
        rgb(0.8, 1.0, 0.6),
        |_| r,
    );
}

// ---- glass ----------------------------------------------------------------

/// Unpolarized dielectric Fresnel reflectance, `eta = η_i/η_t`
/// (docs/transport.md), in f64.
fn fresnel(cos_i: f64, cos_t: f64, eta: f64) -> f64 {
    let rs = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    0.5 * (rs * rs + rp * rp)
}

/// First and second moments of one camera sample's radiance for a ray that
/// meets a parallel glass slab (index `ior`, `tint` per refraction) at
/// `cos_i` from above, with nothing else in the scene but the background
/// `b`, and `max_depth` segments.
///
/// Every interface the path meets is a coin flip, reflect with probability
/// F, refract (× tint) with 1 − F; in a parallel slab the inside angle is
/// the refraction angle at both faces, below the critical angle, so there
/// is no total internal reflection, and F inside equals F outside (computed
/// from the inside cosines anyway). Each interface costs one segment, and
/// the final escape one more (docs/transport.md: exhausting `max_depth`
/// adds nothing). A path's value is `tint^n · b`, so its square is
/// `(tint²)^n · b²`: the same recursion with squared values gives E[X²].
fn slab_moments(cos_i: f64, ior: f64, tint: DVec3, b: DVec3, max_depth: u32) -> (DVec3, DVec3) {
    let eta = 1.0 / ior;
    let cos_t = (1.0 - eta * eta * (1.0 - cos_i * cos_i)).sqrt();
    let f_out = fresnel(cos_i, cos_t, eta);
    let f_in = fresnel(cos_t, cos_i, ior);
    fn escape(d: u32, b: DVec3) -> DVec3 {
        if d >= 1 { b } else { DVec3::ZERO }
    }
    fn inside(d: u32, f: f64, t: DVec3, b: DVec3) -> DVec3 {
        if d == 0 {
            return DVec3::ZERO;
        }
        f * inside(d - 1, f, t, b) + (1.0 - f) * t * escape(d - 1, b)
    }
    let outside = |t: DVec3, b: DVec3| {
        if max_depth == 0 {
            return DVec3::ZERO;
        }
        f_out * escape(max_depth - 1, b) + (1.0 - f_out) * t * inside(max_depth - 1, f_in, t, b)
    };
    (outside(tint, b), outside(tint * tint, b * b))
}

/// A glass slab (two parallel quads 0.2 apart, ior 1.5, tint per
/// refraction) against a uniform background, at normal incidence, 45°, 75°
/// and 85°, with `max_depth` 8 (transmission through both faces and the
/// internal reflections: at normal incidence `E ≈ F·B + (1−F)²·T²·B/(1 −
/// F²)`), 3 (reflection, and transmission without internal reflection) and
/// 2 (the first reflection only: `F·B`). 16384 samples each, within
/// `K_SIGMA` σ of the recursion's expectation (σ from its second moment).
/// Catches a swapped Fresnel branch, a tint applied once or not at all, a
/// wrong index, a wrong segment count.
#[test]
fn glass_slab_matches_the_interface_recursion() {
    let (ior, tint, b) = (1.5, rgb(0.9, 0.75, 0.5), rgb(1.0, 0.9, 0.8));
    let glass_settings = |max_depth| RenderSettings {
        width: GLASS_SIDE,
        height: GLASS_SIDE,
        ..settings(1, max_depth, b)
    };
    let mut s = empty_scene(glass_settings(8));
    let m = add_material(
        &mut s,
        "glass",
        Bsdf::Glass {
            ior: ior as f32,
            tint: tint.as_vec3(),
            roughness: 0.0,
        },
    );
    // Top face y = 0 facing +y, bottom face y = −0.2 facing −y.
    add_floor(&mut s, m);
    add_quad(
        &mut s,
        Vec3::new(-10.0, -0.2, 7.0),
        Vec3::new(0.0, 0.0, -20.0),
        Vec3::new(20.0, 0.0, 0.0),
        m,
    );
    let mut views = Vec::new();
    for (i, theta) in [0.0f64, 45.0, 75.0, 85.0].into_iter().enumerate() {
        for max_depth in [8, 3, 2] {
            let camera = look_at_angle(DVec3::new(0.1, 0.0, 0.2), theta, 70.0 * i as f64, 2.0);
            let (expected, spread) = footprint(&camera, |_, d| slab_moments(-d.y, ior, tint, b, max_depth).0);
            let second = slab_moments(theta.to_radians().cos(), ior, tint, b, max_depth).1;
            let sigma = ((second - expected * expected).max(DVec3::ZERO) / GLASS_SAMPLES as f64).powf(0.5);
            views.push(View {
                name: format!("θ {theta}° max_depth {max_depth} (σ of the mean {})", sci(sigma, 1)),
                camera,
                settings: glass_settings(max_depth),
                expected,
                tol: K_SIGMA * sigma + spread + REL_TOL * expected,
            });
        }
    }
    check_views("glass_slab", s, &views);
}

// ---- shadows through glass ----------------------------------------------

/// `shadows_through_glass = true`: a diffuse floor under a point light, with
/// a glass slab (two horizontal quads at y = 0.9 and 1.0 over x, z ∈ [−0.5,
/// 0.5]) in between. Each glass surface a shadow ray passes multiplies it by
/// the tint (src/cpu/mod.rs `shadow`), so under the slab `L = albedo/π · I ·
/// cos θ / d² · tint²`, beside it the same without the tint. With
/// `shadows_through_glass = false` the slab blocks: black. The camera sees
/// the floor from below the slab.
#[test]
fn shadows_through_glass_are_tinted_once_per_surface() {
    let albedo = rgb(0.8, 0.6, 0.4);
    let tint = rgb(0.9, 0.7, 0.5);
    let (lp, intensity) = (DVec3::new(0.4, 2.0, 0.3), rgb(3.0, 2.5, 2.0));
    let mut st = settings(1, 8, DVec3::splat(0.3));
    st.shadows_through_glass = true;
    let mut s = empty_scene(st);
    let floor = add_material(
        &mut s,
        "floor",
        Bsdf::Diffuse {
            albedo: albedo.as_vec3(),
        },
    );
    let glass = add_material(
        &mut s,
        "glass",
        Bsdf::Glass {
            ior: 1.5,
            tint: tint.as_vec3(),
            roughness: 0.0,
        },
    );
    add_floor(&mut s, floor);
    let slab_y = [0.9, 1.0];
    add_quad(
        &mut s,
        Vec3::new(-0.5, 0.9, -0.5),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, 1.0),
        glass,
    );
    add_quad(
        &mut s,
        Vec3::new(-0.5, 1.0, 0.5),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -1.0),
        glass,
    );
    s.lights.push(Light::Point {
        position: lp.as_vec3(),
        intensity: intensity.as_vec3(),
    });
    // Glass surfaces on the segment from p to the light, counted here.
    let crossings = |p: DVec3| {
        slab_y
            .iter()
            .filter(|&&y| {
                let q = p + (lp - p) * ((y - p.y) / (lp.y - p.y));
                q.x.abs() < 0.5 && q.z.abs() < 0.5
            })
            .count() as i32
    };
    let lit = |o: DVec3, d: DVec3| {
        let p = hit_plane_y(o, d, 0.0);
        let to = lp - p;
        let d2 = to.length_squared();
        albedo / PI * intensity * (to.y / d2.sqrt()) / d2 * tint.powf(crossings(p) as f64)
    };
    let under = DVec3::new(0.1, 0.0, 0.2);
    let beside = DVec3::new(-1.5, 0.0, -1.0);
    assert_eq!((crossings(under), crossings(beside)), (2, 0));
    // Views from the side, below the slab (the eye is at most 0.75 high).
    let cam_under = look(DVec3::new(3.0, 0.3, 0.5), under);
    let cam_beside = look(DVec3::new(-1.5, 0.75, 1.8), beside);
    let mut opaque = s.settings.clone();
    opaque.shadows_through_glass = false;
    let views = vec![
        View::exact("under the slab".into(), cam_under, s.settings.clone(), lit),
        View::exact("beside the slab".into(), cam_beside, s.settings.clone(), lit),
        View {
            name: "under the slab, shadows_through_glass = false".into(),
            camera: cam_under,
            settings: opaque.clone(),
            expected: DVec3::ZERO,
            tol: DVec3::ZERO,
        },
        View::exact(
            "beside the slab, shadows_through_glass = false".into(),
            cam_beside,
            opaque,
            lit,
        ),
    ];
    check_views("glass_shadows", s, &views);
}
