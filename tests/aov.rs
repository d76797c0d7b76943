//! AOVs (`kdray::aov`, `render --aov`): closed forms on both backends (a
//! flat diffuse quad's albedo and normal exactly; behind a mirror, the
//! reflected surface's; depth along the camera ray) and the GPU's AOV
//! kernel against the CPU's pass on a scene of every material kind.

mod support;

use kdray::aov::Aovs;
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene};
use kdray::scene::{Bsdf, Scene};
use support::common::{add_quad, camera, scene, settings};

/// Both backends' AOVs of `s`.
fn both(s: Scene) -> (Aovs, Aovs) {
    let p = PreparedScene::new(s, AccelKind::Kd);
    let cpu = kdray::aov::render_cpu(&p, &p.scene.settings);
    let ctx = support::context();
    let mut gpu = kdray::gpu::GpuRenderer::new(&ctx, &p).unwrap_or_else(|e| panic!("{e:#}"));
    let g = gpu.render_aovs(&p.scene.settings).unwrap_or_else(|e| panic!("{e:#}"));
    (cpu, g)
}

/// Albedo and normal of every pixel, exactly: albedos and normals whose
/// sums over 4 samples are exact in f32 (0.25, 0.5, 0.75; axis normals).
/// `gpu_tol`: the GPU's normalize and divisions may round differently
/// (observed: exact on lavapipe).
fn assert_every_pixel(name: &str, a: &Aovs, albedo: Vec3, normal: Vec3, gpu_tol: f32) {
    for (i, (al, n)) in a.albedo.pixels.iter().zip(&a.normal.pixels).enumerate() {
        let e = (*al - albedo)
            .abs()
            .max_element()
            .max((*n - normal).abs().max_element());
        assert!(e <= gpu_tol, "{name}: pixel {i}: albedo {al}, normal {n}");
    }
}

/// The camera faces a diffuse quad that fills the view: every pixel's
/// albedo is the quad's and its normal the quad's (towards the camera);
/// the depth is the distance along each camera ray, 3 / cos θ (3 at the
/// image centre), averaged over the pixel's samples.
#[test]
fn flat_diffuse_quad_gives_its_albedo_normal_and_depth() {
    let albedo = Vec3::new(0.25, 0.5, 0.75);
    let mut s = scene(
        camera(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, Vec3::Y, 40.0),
        settings(16, 12, 4),
        vec![Bsdf::Diffuse { albedo }],
    );
    add_quad(
        &mut s,
        Vec3::new(-10.0, -10.0, 0.0),
        Vec3::new(20.0, 0.0, 0.0),
        Vec3::new(0.0, 20.0, 0.0),
        0,
    );
    let (cpu, gpu) = both(s.clone());
    assert_every_pixel("cpu", &cpu, albedo, Vec3::Z, 0.0);
    assert_every_pixel("gpu", &gpu, albedo, Vec3::Z, 1e-6);
    let frame = s.camera.frame(16, 12);
    for (name, a) in [("cpu", &cpu), ("gpu", &gpu)] {
        for (i, d) in a.depth.pixels.iter().enumerate() {
            let (x, y) = (i as u32 % 16, i as u32 / 16);
            // The mean of 3 / cos θ over the pixel's four jittered camera
            // rays (the render's: the first two numbers of each sample's
            // stream), to rounding.
            let want = (0..4)
                .map(|k| {
                    let mut rng = kdray::rng::SampleStream::new(i as u32, k, s.settings.seed);
                    let (jx, jy) = rng.next_2d();
                    3.0 / frame.direction(x as f32 + jx, y as f32 + jy, 16, 12).dot(-Vec3::Z)
                })
                .sum::<f32>()
                / 4.0;
            assert!(
                (d.x - want).abs() < 1e-5 * want,
                "{name}: pixel ({x}, {y}): depth {} vs {want}",
                d.x
            );
        }
    }
}

/// A perfect mirror (reflectance 1) fills the view; behind the camera a
/// diffuse quad faces it: every pixel's albedo is that quad's and its
/// normal that quad's (towards the reflected rays), not the mirror's; the
/// depth is the mirror's distance (the first hit along the camera ray).
#[test]
fn behind_a_mirror_the_reflected_surface_gives_the_albedo() {
    let albedo = Vec3::new(0.75, 0.5, 0.25);
    let mut s = scene(
        camera(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, Vec3::Y, 40.0),
        settings(16, 12, 4),
        vec![
            Bsdf::Metal {
                reflectance: Vec3::ONE,
                fresnel: false,
                roughness: 0.0,
            },
            Bsdf::Diffuse { albedo },
        ],
    );
    add_quad(
        &mut s,
        Vec3::new(-10.0, -10.0, 0.0),
        Vec3::new(20.0, 0.0, 0.0),
        Vec3::new(0.0, 20.0, 0.0),
        0,
    );
    // At z = 10 facing -z (u × v = -z), far wider than the reflected view.
    add_quad(
        &mut s,
        Vec3::new(-40.0, -40.0, 10.0),
        Vec3::new(0.0, 80.0, 0.0),
        Vec3::new(80.0, 0.0, 0.0),
        1,
    );
    let (cpu, gpu) = both(s);
    assert_every_pixel("cpu", &cpu, albedo, -Vec3::Z, 0.0);
    assert_every_pixel("gpu", &gpu, albedo, -Vec3::Z, 1e-6);
    let centre = |a: &Aovs| (a.depth.get(7, 5).x + a.depth.get(8, 6).x) / 2.0;
    assert!((centre(&cpu) - 3.0).abs() < 0.01, "mirror depth {}", centre(&cpu));
}

/// A rough metal or rough glass (GGX, roughness 0.3) is not a delta
/// surface (`bsdf::is_delta`): the chain stops at it, so every pixel shows
/// its own colour (reflectance, tint) and normal, not the quad the smooth
/// one reflects (the test above) or the sky behind the glass.
#[test]
fn the_chain_stops_at_a_rough_metal_or_glass() {
    let behind = Vec3::new(0.75, 0.5, 0.25);
    let own = Vec3::new(0.5, 0.25, 0.75);
    for (name, front) in [
        (
            "rough metal",
            Bsdf::Metal {
                reflectance: own,
                fresnel: false,
                roughness: 0.3,
            },
        ),
        (
            "rough glass",
            Bsdf::Glass {
                ior: 1.5,
                tint: own,
                roughness: 0.3,
            },
        ),
    ] {
        let mut s = scene(
            camera(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, Vec3::Y, 40.0),
            settings(16, 12, 4),
            vec![front, Bsdf::Diffuse { albedo: behind }],
        );
        add_quad(
            &mut s,
            Vec3::new(-10.0, -10.0, 0.0),
            Vec3::new(20.0, 0.0, 0.0),
            Vec3::new(0.0, 20.0, 0.0),
            0,
        );
        add_quad(
            &mut s,
            Vec3::new(-40.0, -40.0, 10.0),
            Vec3::new(0.0, 80.0, 0.0),
            Vec3::new(80.0, 0.0, 0.0),
            1,
        );
        let (cpu, gpu) = both(s);
        assert_every_pixel(&format!("{name} cpu"), &cpu, own, Vec3::Z, 0.0);
        assert_every_pixel(&format!("{name} gpu"), &gpu, own, Vec3::Z, 1e-6);
    }
}

/// Every material kind (diffuse, glossy, metal, mirror, glass with TIR;
/// metal and glass smooth, then rough), area and point lights, the sky:
/// the GPU kernel's AOVs agree with the CPU pass's pixel by pixel to rounding (the criterion of the renders,
/// `support::gpu_scenes::agreement`), glass choosing the same branches.
#[test]
fn gpu_aovs_agree_with_the_cpu() {
    for roughness in [0.0, 0.3] {
        gpu_aovs_agree_on_material_spheres(roughness);
    }
}

/// [`gpu_aovs_agree_with_the_cpu`] with every metal and glass at
/// `roughness` (0: delta chains; 0.3: the chain stops at them).
fn gpu_aovs_agree_on_material_spheres(roughness: f32) {
    let mut s = support::common::material_spheres(48, 36, 8);
    for m in &mut s.materials {
        if let Bsdf::Metal { roughness: r, .. } | Bsdf::Glass { roughness: r, .. } = &mut m.bsdf {
            *r = roughness;
        }
    }
    let (cpu, gpu) = both(s);
    for (name, c, g) in [
        ("albedo", &cpu.albedo, &gpu.albedo),
        ("normal", &cpu.normal, &gpu.normal),
        ("depth", &cpu.depth, &gpu.depth),
    ] {
        assert!(c.pixels.iter().any(|p| *p != Vec3::ZERO), "{name}: all zero");
        let a = support::gpu_scenes::agreement(g, c);
        eprintln!("roughness {roughness}: {name}: {a:?}");
        a.check(&format!("aov {name} (roughness {roughness})"));
    }
    if roughness > 0.0 {
        return;
    }
    // Smooth glass and mirrors are followed: some pixels' albedo is not a
    // sphere's first-hit colour but what they show.
    assert!(
        cpu.albedo
            .pixels
            .iter()
            .any(|p| p.max_element() > 0.0 && p.max_element() < 1.0)
    );
}
