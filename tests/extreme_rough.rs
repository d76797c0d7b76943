//! Rough materials at their extremes (issue 30's stiff cases), rendered:
//!
//! - roughness 1e-4 (α = 1e-8, a lobe of 1e-4 rad), 1.0, IOR 1.0001 and 3,
//!   a coarse smooth-shaded mesh (shading normals facing away from the
//!   camera near its silhouette) and grazing incidence (cos ≈ 1e-6): no
//!   NaN or Inf on either backend, and the GPU's image equals the CPU's to
//!   rounding (the same random numbers; `support::gpu_scenes::agree`);
//! - roughness 1e-4 renders the delta BSDF's image within noise;
//! - no energy is gained: in a white furnace, every sample through rough
//!   metal and glass of reflectance 1 carries at most 1.
//!
//! The BSDF values themselves are checked per call at these inputs by
//! tests/bsdf_probe.rs (GPU == CPU) and tests/bsdf_sampling.rs (χ²).
//!
//! GPU tests fail, never skip, without an adapter (lavapipe in CI).

mod support;

use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene};
use kdray::scene::{Bsdf, Camera, Integrator, Scene, Sphere};
use support::gpu_scenes::{add_material, add_mesh_sphere, add_quad, agree, base_scene, room, settings};

/// Rough gold (Schlick Fresnel), a rough white mirror and rough glass of
/// `ior` as spheres, a coarse smooth-shaded mesh sphere of the same glass,
/// in the room of `support::gpu_scenes` (area light, floor, back wall) under
/// a dim sky; path traced, `max_depth` 8 (Russian roulette plays from
/// vertex 5).
fn rough_room(roughness: f32, ior: f32, width: u32, height: u32, spp: u32) -> Scene {
    let mut st = settings(width, height, spp);
    st.integrator = Integrator::Path;
    st.background = Vec3::splat(0.2);
    let mut s = base_scene(st);
    room(&mut s);
    let mats = [
        Bsdf::Metal {
            reflectance: Vec3::new(1.0, 0.78, 0.34),
            fresnel: true,
            roughness,
        },
        Bsdf::Metal {
            reflectance: Vec3::splat(0.9),
            fresnel: false,
            roughness,
        },
        Bsdf::Glass {
            ior,
            tint: Vec3::ONE,
            roughness,
        },
    ];
    for (i, m) in mats.iter().enumerate() {
        let id = add_material(&mut s, &format!("m{i}"), *m);
        s.spheres.push(Sphere {
            center: Vec3::new(-1.5 + i as f32, 0.45, 0.0),
            radius: 0.45,
            material: id,
        });
    }
    // 4 rings × 6 segments: vertex normals up to ~45° from the facets, so
    // near the silhouette the shading normal faces away from the camera.
    add_mesh_sphere(&mut s, Vec3::new(1.5, 0.5, 0.3), 0.5, 4, 6, 2);
    s
}

#[test]
fn stiff_rough_scenes_are_finite_and_gpu_equals_cpu() {
    for (name, roughness, ior) in [
        ("rough_1e-4", 1e-4, 1.5),
        ("rough_1", 1.0, 1.5),
        ("rough_ior_1.0001", 0.3, 1.0001),
        ("rough_ior_3", 0.3, 3.0),
        ("rough_1e-4_ior_3", 1e-4, 3.0),
    ] {
        agree(name, rough_room(roughness, ior, 32, 24, 4), AccelKind::Kd);
    }
}

/// The camera 1e-6 above a rough metal floor and a rough glass slab,
/// looking along them: primary rays meet them at cos ≈ 1e-6 to 1e-3.
#[test]
fn grazing_incidence_on_rough_surfaces() {
    for (name, roughness) in [("grazing_rough_0.05", 0.05f32), ("grazing_rough_1", 1.0)] {
        let mut st = settings(32, 16, 4);
        st.integrator = Integrator::Path;
        st.background = Vec3::new(0.6, 0.7, 0.9);
        let mut s = base_scene(st);
        s.camera = Camera {
            eye: Vec3::new(0.0, 1e-6, 0.0),
            look_at: Vec3::new(0.0, 1e-6, -1.0),
            up: Vec3::Y,
            vfov_deg: 0.2,
        };
        let metal = add_material(
            &mut s,
            "metal",
            Bsdf::Metal {
                reflectance: Vec3::new(0.95, 0.64, 0.54),
                fresnel: true,
                roughness,
            },
        );
        let glass = add_material(
            &mut s,
            "glass",
            Bsdf::Glass {
                ior: 1.5,
                tint: Vec3::ONE,
                roughness,
            },
        );
        // Left half: metal floor at y = 0; right half: the top of a glass
        // slab at y = 0 (its bottom at -0.01).
        add_quad(
            &mut s,
            Vec3::new(-1e3, 0.0, 0.0),
            Vec3::new(1e3, 0.0, 0.0),
            Vec3::new(0.0, 0.0, -1e3),
            metal,
        );
        add_quad(
            &mut s,
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1e3, 0.0, 0.0),
            Vec3::new(0.0, 0.0, -1e3),
            glass,
        );
        add_quad(
            &mut s,
            Vec3::new(0.0, -0.01, -1e3),
            Vec3::new(1e3, 0.0, 0.0),
            Vec3::new(0.0, 0.0, 1e3),
            glass,
        );
        agree(name, s, AccelKind::Kd);
    }
}

/// Roughness 1e-4 against the delta BSDF, CPU: a mirror, a glass and a gold
/// sphere over a floor of emissive coloured strips under a dim sky, so the
/// spheres' reflections and refractions carry sharp edges and little noise
/// (no diffuse surface). `δ₁`, `δ₂`: the delta image at two seeds, `ρ₁` the
/// rough one at the first seed. If the two BSDFs give the same image,
/// `RMSE(ρ₁, δ₂)` and `RMSE(δ₁, δ₂)` are two draws of the same noise;
/// their ratio was observed at 0.980-1.001 (seeds 1-3 against 2). Its
/// sensitivity, measured by rendering `ρ` at other roughnesses: 0.05 gives
/// 0.998 (its lobe, ~0.15°, is below a pixel's 0.8°: within noise indeed),
/// 0.1 gives 1.015 and 0.2 gives 1.184. The limit, 1.08, is four times the
/// observed spread above 1, and fails roughness 0.2.
#[test]
fn roughness_1e_4_renders_the_delta_image() {
    let scene = |roughness: f32, seed: u32| {
        let mut st = settings(64, 48, 16);
        st.integrator = Integrator::Path;
        st.background = Vec3::splat(0.3);
        st.seed = seed;
        let mut s = base_scene(st);
        s.camera.eye = Vec3::new(0.0, 1.2, 3.0);
        s.camera.look_at = Vec3::new(0.0, 0.4, 0.0);
        let colours = [
            Vec3::new(0.8, 0.1, 0.1),
            Vec3::new(0.1, 0.7, 0.1),
            Vec3::new(0.1, 0.1, 0.8),
            Vec3::splat(0.8),
        ];
        for i in 0..16 {
            let m = add_material(&mut s, &format!("strip{i}"), Bsdf::Diffuse { albedo: Vec3::ZERO });
            s.materials[m as usize].emission = colours[i % 4];
            let x = -4.0 + 0.5 * i as f32;
            add_quad(
                &mut s,
                Vec3::new(x, 0.0, 3.0),
                Vec3::new(0.5, 0.0, 0.0),
                Vec3::new(0.0, 0.0, -8.0),
                m,
            );
        }
        let mats = [
            Bsdf::Metal {
                reflectance: Vec3::splat(0.9),
                fresnel: false,
                roughness,
            },
            Bsdf::Glass {
                ior: 1.5,
                tint: Vec3::ONE,
                roughness,
            },
            Bsdf::Metal {
                reflectance: Vec3::new(1.0, 0.78, 0.34),
                fresnel: true,
                roughness,
            },
        ];
        for (i, m) in mats.iter().enumerate() {
            let id = add_material(&mut s, &format!("m{i}"), *m);
            s.spheres.push(Sphere {
                center: Vec3::new(-1.0 + i as f32, 0.45, 0.0),
                radius: 0.45,
                material: id,
            });
        }
        let prepared = PreparedScene::new(s, AccelKind::Kd);
        let st = prepared.scene.settings.clone();
        let img = kdray::cpu::render(&prepared, &st, None).unwrap().image;
        assert_eq!(img.non_finite_count(), 0, "roughness {roughness}: NaN/Inf");
        img
    };
    let rmse = |a: &kdray::image::Image, b: &kdray::image::Image| kdray::metrics::compare(a, b).unwrap().0.rmse;
    let (d1, d2, r1) = (scene(0.0, 1), scene(0.0, 2), scene(1e-4, 1));
    let noise = rmse(&d1, &d2);
    let ratio = rmse(&r1, &d2) / noise;
    eprintln!("RMSE(delta, delta') {noise:.5}, RMSE(rough 1e-4, delta') / that = {ratio:.4}");
    assert!(noise > 0.0);
    assert!(
        ratio < 1.08,
        "roughness 1e-4 differs from the delta BSDF: RMSE ratio {ratio}"
    );
}

/// A white furnace (sky 1, no lights) around rough spheres that absorb
/// nothing (white mirror, glass of IOR 1.0001, 1.5 and 3, no tint) at
/// roughness 0.05, 0.3 and 1, sampled by the BSDF alone (CPU,
/// `Strategy::BsdfOnly`): single-scattering microfacets lose energy and
/// never gain it, and each sampled weight is `F·G2/G1` or `(1−F)·G2/G1`
/// over the choice probability, at most 1 (the η² of entering glass
/// cancels on leaving it); with Russian roulette out of play
/// (`max_depth` = `RR_START` − 1 = 4) every camera sample, hence every
/// pixel, is at most 1 up to f32 rounding (1e-5 allows ~80 ulps). (Under
/// MIS a single sample may exceed 1 — the two strategies' weighted terms
/// add — so the bound is per sample only for BSDF sampling; the GPU's
/// weights equal the CPU's per call, tests/bsdf_probe.rs.) Tried: keeping
/// the η² of leaving glass but not the 1/η² of entering it (path.rs's β
/// update, `(eta·eta).max(1)`) puts pixels at 9.0.
#[test]
fn rough_furnace_never_gains_energy() {
    use kdray::cpu::{CpuRenderer, Strategy};
    use kdray::render::Renderer;
    for roughness in [0.05f32, 0.3, 1.0] {
        let mut st = settings(48, 16, 8);
        st.integrator = Integrator::Path;
        st.background = Vec3::ONE;
        // Roulette plays at vertex index RR_START - 1 and later.
        st.max_depth = kdray::cpu::RR_START - 1;
        let mut s = base_scene(st);
        s.camera.eye = Vec3::new(0.0, 0.0, 6.0);
        s.camera.look_at = Vec3::ZERO;
        s.camera.vfov_deg = 20.0;
        let mats = [
            Bsdf::Metal {
                reflectance: Vec3::ONE,
                fresnel: false,
                roughness,
            },
            Bsdf::Glass {
                ior: 1.0001,
                tint: Vec3::ONE,
                roughness,
            },
            Bsdf::Glass {
                ior: 1.5,
                tint: Vec3::ONE,
                roughness,
            },
            Bsdf::Glass {
                ior: 3.0,
                tint: Vec3::ONE,
                roughness,
            },
        ];
        for (i, m) in mats.iter().enumerate() {
            let id = add_material(&mut s, &format!("m{i}"), *m);
            s.spheres.push(Sphere {
                center: Vec3::new(-1.5 + i as f32, 0.0, 0.0),
                radius: 0.45,
                material: id,
            });
        }
        let prepared = PreparedScene::new(s, AccelKind::Kd);
        let img = CpuRenderer {
            strategy: Strategy::BsdfOnly,
            ..Default::default()
        }
        .render(&prepared, &prepared.scene.settings, &|_, _| {}, None)
        .unwrap()
        .image;
        assert_eq!(img.non_finite_count(), 0, "roughness {roughness}: NaN/Inf");
        let max = img.pixels.iter().map(|p| p.max_element()).fold(0.0f32, f32::max);
        let min = img.pixels.iter().map(|p| p.min_element()).fold(f32::MAX, f32::min);
        eprintln!("roughness {roughness}: pixels in [{min:.4}, {max:.6}]");
        assert!(max <= 1.0 + 1e-5, "roughness {roughness}: a pixel at {max} > 1");
        // Not all black either: the furnace is seen around and through
        // the spheres.
        assert!(
            min >= 0.0 && max > 0.9,
            "roughness {roughness}: pixels in [{min}, {max}]"
        );
    }
}

/// Spheres of glTF's metallic-roughness BRDF (`Bsdf::Pbr`) over metallic
/// × roughness (`smooth` for the smoothest two) and a smooth-shaded coarse
/// mesh sphere in the room.
fn pbr_room(integrator: Integrator, smooth: f32) -> Scene {
    let mut st = settings(48, 24, 4);
    st.integrator = integrator;
    st.background = Vec3::splat(0.2);
    let mut s = base_scene(st);
    room(&mut s);
    let base = Vec3::new(0.9, 0.55, 0.25);
    for (i, (metallic, roughness)) in [(0.0, smooth), (0.0, 0.5), (0.5, 0.2), (1.0, smooth), (1.0, 0.6)]
        .into_iter()
        .enumerate()
    {
        let id = add_material(
            &mut s,
            &format!("pbr{i}"),
            Bsdf::Pbr {
                base_color: base,
                metallic,
                roughness,
                ior: 1.5,
                transmission: 0.0,
                thin_walled: true,
            },
        );
        s.spheres.push(Sphere {
            center: Vec3::new(-2.0 + i as f32, 0.45, 0.0),
            radius: 0.45,
            material: id,
        });
    }
    let mesh = add_material(
        &mut s,
        "pbr mesh",
        Bsdf::Pbr {
            base_color: Vec3::splat(0.8),
            metallic: 0.0,
            roughness: 0.3,
            ior: 1.5,
            transmission: 0.0,
            thin_walled: true,
        },
    );
    add_mesh_sphere(&mut s, Vec3::new(1.5, 0.5, 0.9), 0.5, 4, 6, mesh);
    s
}

/// The pbr room path traced and Whitted (where a pbr surface is lit
/// directly, as glossy): finite, and the GPU's image equals the CPU's to
/// rounding (`agree`; observed relative RMSE 1.9e-6 path, 1.7e-7 Whitted).
/// The per-call twin check is tests/bsdf_probe.rs.
#[test]
fn pbr_spheres_are_finite_and_gpu_equals_cpu() {
    for integrator in [Integrator::Path, Integrator::Whitted] {
        agree(
            &format!("pbr_{integrator:?}"),
            pbr_room(integrator, 0.05),
            AccelKind::Kd,
        );
    }
}

/// Roughness 0 (α = 1e-12, a lobe one f32 direction wide): finite on both
/// backends and no pixel beyond rounding, but the near-delta lobe
/// amplifies rounding (a 1-ulp change of a half vector moves `D` by orders
/// of magnitude, and with it the MIS weights of the light samples that
/// meet the highlight): observed relative RMSE 2.8e-5 over the agreeing
/// pixels (path), against 1.9e-6 at roughness 0.05 (the `agree` limit is
/// 2e-5); 1e-4 is 3.5× the observed, still 10× below a 1e-3 error on
/// every pixel.
#[test]
fn pbr_roughness_zero_is_finite_and_gpu_equals_cpu_to_its_rounding() {
    let ctx = support::context();
    for integrator in [Integrator::Path, Integrator::Whitted] {
        let prepared = PreparedScene::new(pbr_room(integrator, 0.0), AccelKind::Kd);
        let settings = prepared.scene.settings.clone();
        let mut gpu = kdray::gpu::GpuRenderer::new(&ctx, &prepared).unwrap();
        let g = gpu.render(&settings, &|_, _| {}).unwrap();
        let c = kdray::cpu::render(&prepared, &settings, None).unwrap();
        assert_eq!(
            g.image.non_finite_count() + c.image.non_finite_count(),
            0,
            "{integrator:?}: NaN/Inf"
        );
        let a = support::gpu_scenes::agreement(&g.image, &c.image);
        eprintln!("pbr roughness 0 {integrator:?}: {a:?}");
        assert_eq!(a.outliers, 0, "{integrator:?}: {a:?}");
        assert!(a.rel_rmse <= 1e-4, "{integrator:?}: {a:?}");
    }
}
