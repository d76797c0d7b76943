//! No loop of the GPU kernel may be cut short silently (llvmpipe ends every
//! loop of a SIMD group past 65535 shared iterations: `src/gpu/loops.rs`).
//! At the sizes of issue 17 (128 and 256 light samples, 14,000 point
//! lights, 1,000 area lights) and across the budget's edge, every GPU render
//! either equals the CPU's or fails with the loop-limit error; none returns
//! a different image. GPU tests fail, never skip, without an adapter.

mod support;
use support::common;

use common::{add_quad, camera, scene, settings};
use kdray::gpu::{GpuContext, GpuRenderer};
use kdray::image::Image;
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene};
use kdray::scene::{AreaLight, Bsdf, Light, Material, Scene};

fn context() -> GpuContext {
    let ctx = GpuContext::new().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e:#}"));
    eprintln!("adapter: {}", ctx.adapter_name());
    ctx
}

fn on_llvmpipe(ctx: &GpuContext) -> bool {
    ctx.adapter_name().contains("llvmpipe")
}

/// A diffuse floor seen from above, lit by `lights`, at `k`×`k` samples per
/// area light; with `ceiling`, under a ceiling above the lights. Without
/// it (the issue's scene) shadow rays leave the flat root box at once, so
/// only the charges of the light loops themselves (not of traversal) stand
/// between llvmpipe and a darker image; with it shadow rays traverse the
/// tree, and the kernel's own count can exceed the budget where the
/// up-front floor does not.
fn floor_scene(w: u32, h: u32, k: u32, lights: Vec<Light>, ceiling: bool) -> Scene {
    let mut s = scene(
        camera(Vec3::new(0.0, 2.0, 2.0), Vec3::ZERO, Vec3::Y, 50.0),
        settings(w, h, 1),
        vec![Bsdf::Diffuse {
            albedo: Vec3::splat(0.7),
        }],
    );
    add_quad(
        &mut s,
        Vec3::new(-2.0, 0.0, 2.0),
        Vec3::new(4.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -4.0),
        0,
    );
    if ceiling {
        add_quad(
            &mut s,
            Vec3::new(-2.0, 3.0, -2.0),
            Vec3::new(4.0, 0.0, 0.0),
            Vec3::new(0.0, 0.0, 4.0),
            0,
        );
    }
    s.lights = lights;
    s.settings.light_samples = k;
    s
}

/// A mirror wall and a glass block on the floor, shadows through glass and
/// 8 segments: neighbouring pixels light the floor directly, after a
/// reflection, or through one or two glass surfaces.
fn specular_props(s: &mut Scene) {
    s.materials.push(Material::new(
        "metal",
        Bsdf::Metal {
            reflectance: Vec3::splat(0.9),
            fresnel: false,
            roughness: 0.0,
        },
    ));
    s.materials.push(Material::new(
        "glass",
        Bsdf::Glass {
            ior: 1.5,
            tint: Vec3::new(0.9, 1.0, 0.9),
            roughness: 0.0,
        },
    ));
    add_quad(
        s,
        Vec3::new(-1.5, 0.0, -1.0),
        Vec3::new(3.0, 0.0, 0.0),
        Vec3::new(0.0, 1.2, 0.0),
        1,
    );
    for (corner, u, v) in [
        (
            Vec3::new(-0.3, 0.0, 0.6),
            Vec3::new(0.0, 0.5, 0.0),
            Vec3::new(0.6, 0.0, 0.0),
        ),
        (
            Vec3::new(-0.3, 0.5, 0.6),
            Vec3::new(0.0, 0.0, -0.6),
            Vec3::new(0.6, 0.0, 0.0),
        ),
    ] {
        add_quad(s, corner, u, v, 2);
    }
    s.settings.max_depth = 8;
    s.settings.shadows_through_glass = true;
}

/// The issue's light: 0.4 × 0.4, facing down, 1.5 above the floor.
fn area_light(x: f32, z: f32, radiance: f32) -> Light {
    Light::Area(AreaLight {
        corner: Vec3::new(x - 0.2, 1.5, z - 0.2),
        edge_u: Vec3::new(0.4, 0.0, 0.0),
        edge_v: Vec3::new(0.0, 0.0, 0.4),
        radiance: Vec3::splat(radiance),
    })
}

/// `n` lights on a grid over the floor, each of `total / n` strength.
fn light_grid(n: usize, area: bool, total: f32) -> Vec<Light> {
    let side = (n as f32).sqrt().ceil() as usize;
    (0..n)
        .map(|i| {
            let x = -1.5 + 3.0 * ((i % side) as f32 + 0.5) / side as f32;
            let z = -1.5 + 3.0 * ((i / side) as f32 + 0.5) / side as f32;
            if area {
                area_light(x, z, total / n as f32)
            } else {
                Light::Point {
                    position: Vec3::new(x, 1.5, z),
                    intensity: Vec3::splat(total / n as f32),
                }
            }
        })
        .collect()
}

enum Outcome {
    /// The GPU image, which matched the CPU's.
    Matched,
    /// Refused before rendering (`GpuRenderer::check_loop_floor`).
    RefusedUpFront,
    /// Rendered, found over budget (also at one sample per invocation), failed.
    FailedAfterRender,
}

/// Renders `s` on the GPU; an image must equal the CPU's, an error must be
/// the loop-limit error.
fn gpu_or_loud(ctx: &GpuContext, name: &str, s: Scene, cpu_too: bool) -> Outcome {
    let settings = s.settings.clone();
    let prepared = PreparedScene::new(s, AccelKind::Kd);
    let mut r = GpuRenderer::new(ctx, &prepared).unwrap_or_else(|e| panic!("{name}: {e:#}"));
    match r.render(&settings, &|_, _| {}) {
        Ok(g) => {
            assert!(cpu_too, "{name}: the GPU rendered a scene expected to be refused");
            let c = kdray::cpu::render(&prepared, &settings, None).unwrap();
            assert_same(name, &g.image, &c.image);
            assert_eq!(g.rays, c.rays, "{name}: ray counts differ");
            eprintln!("{name}: GPU == CPU ({} rays)", g.rays);
            Outcome::Matched
        }
        Err(e) => {
            let msg = format!("{e:#}");
            eprintln!("{name}: {msg}");
            assert!(
                msg.contains("could pass llvmpipe's loop limit"),
                "{name}: unexpected error {msg}"
            );
            assert!(on_llvmpipe(ctx), "{name}: only llvmpipe has a loop limit: {msg}");
            if msg.contains("the render is refused") {
                assert!(msg.contains("--backend cpu"), "{name}: no way out named: {msg}");
                Outcome::RefusedUpFront
            } else {
                Outcome::FailedAfterRender
            }
        }
    }
}

/// GPU and CPU images agree. Observed: bit-identical on every scene here
/// (lavapipe compiles the same f32 operations; the floor's direct lighting
/// has no branch a rounding could flip). A truncated loop darkens pixels by
/// whole lights or strata (issue 17: FLIP 0.125), so the bound, 1e-5
/// relative per pixel, separates the two by orders of magnitude.
fn assert_same(name: &str, a: &Image, b: &Image) {
    assert_eq!((a.width, a.height), (b.width, b.height));
    let mut worst = 0.0f32;
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        let d = (*p - *q).abs().max_element() / q.abs().max_element().max(1e-3);
        worst = worst.max(d);
    }
    assert!(
        worst <= 1e-5,
        "{name}: GPU differs from CPU by {worst} (relative, worst pixel)"
    );
}

/// The issue's reproductions: 128 light samples (and the loader's most,
/// 256) on one area light; 14,000 point lights; 1,000 area lights at 3×3.
/// On llvmpipe each is refused before any rendering (its loops over lights
/// and strata alone exceed the budget); elsewhere it renders the CPU's
/// image.
#[test]
fn the_issue_sizes_are_refused_up_front_on_llvmpipe() {
    let ctx = context();
    if !on_llvmpipe(&ctx) {
        eprintln!("not llvmpipe: no loop limit to test against");
    }
    let cases = [
        (
            "strata_128",
            floor_scene(64, 48, 128, vec![area_light(0.0, 0.0, 9.0)], false),
        ),
        (
            "strata_256",
            floor_scene(64, 48, 256, vec![area_light(0.0, 0.0, 9.0)], false),
        ),
        (
            "point_14000",
            floor_scene(64, 48, 1, light_grid(14_000, false, 30.0), false),
        ),
        (
            "area_1000_k3",
            floor_scene(64, 48, 3, light_grid(1_000, true, 900.0), false),
        ),
    ];
    for (name, s) in cases {
        let refused = on_llvmpipe(&ctx);
        let out = gpu_or_loud(&ctx, name, s, !refused);
        if refused {
            assert!(matches!(out, Outcome::RefusedUpFront), "{name}: not refused up front");
        }
    }
}

/// Across the edge of the budget: light samples, point-light and area-light
/// counts from comfortably inside to past it. Each render matches the CPU
/// or fails loudly; on llvmpipe the sweeps reach both outcomes, and some
/// failures are found only by the kernel's own count (after rendering),
/// which is the check that guards data-dependent loops (traversal).
#[test]
fn sizes_across_the_budget_match_the_cpu_or_fail_loudly() {
    let ctx = context();
    let (w, h) = (24, 16);
    let mut outcomes = Vec::new();
    for ceiling in [false, true] {
        for k in [2, 8, 16, 24, 32, 40, 41] {
            let name = format!("strata_{k}_ceiling_{ceiling}");
            let lights = vec![area_light(0.0, 0.0, 9.0)];
            outcomes.push(gpu_or_loud(&ctx, &name, floor_scene(w, h, k, lights, ceiling), true));
        }
        for n in [10, 100, 400, 1_200, 1_700] {
            let name = format!("point_{n}_ceiling_{ceiling}");
            let lights = light_grid(n, false, 30.0);
            outcomes.push(gpu_or_loud(&ctx, &name, floor_scene(w, h, 1, lights, ceiling), true));
        }
        for n in [10, 100, 400, 1_000] {
            let name = format!("area_{n}_ceiling_{ceiling}");
            let lights = light_grid(n, true, 900.0);
            outcomes.push(gpu_or_loud(&ctx, &name, floor_scene(w, h, 1, lights, ceiling), true));
        }
    }
    // Lanes that light surfaces in different segments (directly, after a
    // mirror, through glass, with shadows through glass): the group runs
    // the light loops once per such segment, which the budget must cover.
    for n in [5, 10, 20, 40, 60, 150] {
        let name = format!("specular_area_{n}");
        let mut s = floor_scene(w, h, 2, light_grid(n, true, 900.0), true);
        specular_props(&mut s);
        outcomes.push(gpu_or_loud(&ctx, &name, s, true));
    }
    if on_llvmpipe(&ctx) {
        let count = |f: fn(&Outcome) -> bool| outcomes.iter().filter(|o| f(o)).count();
        let matched = count(|o| matches!(o, Outcome::Matched));
        let up_front = count(|o| matches!(o, Outcome::RefusedUpFront));
        let after = count(|o| matches!(o, Outcome::FailedAfterRender));
        eprintln!("matched {matched}, refused up front {up_front}, failed after rendering {after}");
        assert!(matched >= 14, "too few renders fit the budget: {matched}");
        assert!(up_front >= 1 && after >= 1, "the sweep missed an outcome");
    }
}

/// The path kernel across the budget's edge: every trace and shadow ray
/// tests all area lights (a loop the group runs in lockstep), three
/// vertices, a sky (a second shadow ray per vertex), mirror and glass props
/// and emissive panels. Each render matches the CPU to rounding (the path
/// kernel's `cos`/`sin` differ from the C library's in the last bits, so
/// `Agreement` and equal ray counts rather than `assert_same`) or fails
/// loudly; on llvmpipe the sweep reaches both outcomes.
#[test]
fn path_kernel_across_the_budget_matches_the_cpu_or_fails_loudly() {
    let ctx = context();
    let mut outcomes = Vec::new();
    for n in [10, 60, 150, 300, 600, 1_200, 5_000] {
        let name = format!("path_area_{n}");
        let mut s = floor_scene(24, 16, 1, light_grid(n, true, 900.0), true);
        specular_props(&mut s);
        s.settings.integrator = kdray::scene::Integrator::Path;
        s.settings.max_depth = 3;
        s.settings.background = Vec3::new(0.2, 0.3, 0.4);
        s.materials
            .push(Material::new("panel", Bsdf::Diffuse { albedo: Vec3::ZERO }).emitting(Vec3::splat(2.0)));
        add_quad(
            &mut s,
            Vec3::new(1.2, 0.0, -1.0),
            Vec3::new(0.0, 0.0, 0.5),
            Vec3::new(0.0, 0.5, 0.0),
            3,
        );
        let settings = s.settings.clone();
        let prepared = PreparedScene::new(s, AccelKind::Kd);
        let mut r = GpuRenderer::new(&ctx, &prepared).unwrap_or_else(|e| panic!("{name}: {e:#}"));
        let out = match r.render(&settings, &|_, _| {}) {
            Ok(g) => {
                let c = kdray::cpu::render(&prepared, &settings, None).unwrap();
                support::gpu_scenes::agreement(&g.image, &c.image).check(&name);
                assert_eq!(g.rays, c.rays, "{name}: ray counts differ");
                Outcome::Matched
            }
            Err(e) => {
                let msg = format!("{e:#}");
                eprintln!("{name}: {msg}");
                assert!(msg.contains("could pass llvmpipe's loop limit"), "{name}: {msg}");
                assert!(on_llvmpipe(&ctx), "{name}: only llvmpipe has a loop limit: {msg}");
                if msg.contains("the render is refused") {
                    Outcome::RefusedUpFront
                } else {
                    Outcome::FailedAfterRender
                }
            }
        };
        outcomes.push(out);
    }
    if on_llvmpipe(&ctx) {
        let matched = outcomes.iter().filter(|o| matches!(o, Outcome::Matched)).count();
        let failed = outcomes.len() - matched;
        eprintln!("path: matched {matched}, failed loudly {failed}");
        assert!(matched >= 2 && failed >= 1, "the sweep missed an outcome");
    }
}
