//! GPU kernel vs the CPU reference renderer at equal spp and seed: both draw
//! the same random numbers, so the images agree up to f32 rounding (and the
//! rare path that rounding sends another way). Mean FLIP must stay ≤ 0.01.

mod support;
use support::gpu_scenes;

use gpu_scenes::*;
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene};
use kdray::scene::{Bsdf, Camera, Light, Material, Scene, Sphere};

#[test]
fn spheres_of_every_material() {
    agree("materials", materials_scene(settings(96, 72, 4)), AccelKind::Kd);
}

#[test]
fn brute_force_matches_too() {
    agree("materials_brute", materials_scene(settings(64, 48, 2)), AccelKind::None);
}

#[test]
fn smooth_mesh_with_soft_shadows() {
    let mut st = settings(96, 72, 4);
    st.light_samples = 2;
    let mut s = base_scene(st);
    room(&mut s);
    let m = add_material(
        &mut s,
        "mesh",
        Bsdf::Diffuse {
            albedo: Vec3::new(0.8, 0.6, 0.3),
        },
    );
    let g = add_material(
        &mut s,
        "glossy",
        Bsdf::Glossy {
            albedo: Vec3::new(0.2, 0.3, 0.6),
            specular: Vec3::splat(0.6),
            exponent: 20.0,
        },
    );
    // ~600 smooth triangles.
    add_mesh_sphere(&mut s, Vec3::new(-0.6, 0.7, 0.0), 0.7, 14, 24, m);
    add_mesh_sphere(&mut s, Vec3::new(0.9, 0.5, 0.4), 0.5, 8, 12, g);
    agree("mesh", s, AccelKind::Kd);
}

#[test]
fn glass_with_total_internal_reflection() {
    let mut st = settings(80, 60, 4);
    st.max_depth = 10;
    let mut s = base_scene(st);
    room(&mut s);
    let glass = add_material(
        &mut s,
        "glass",
        Bsdf::Glass {
            ior: 1.6,
            tint: Vec3::new(0.9, 0.95, 1.0),
            roughness: 0.0,
        },
    );
    s.spheres.push(Sphere {
        center: Vec3::new(0.0, 0.8, 0.5),
        radius: 0.8,
        material: glass,
    });
    // A closed 45° glass prism (outward normals): rays inside meet the
    // hypotenuse and bottom beyond the critical angle (38.7° at ior 1.6) and
    // are totally internally reflected.
    add_prism(&mut s, glass);
    s.camera = Camera {
        eye: Vec3::new(0.3, 1.4, 3.5),
        look_at: Vec3::new(-0.2, 0.5, 0.0),
        up: Vec3::Y,
        vfov_deg: 50.0,
    };
    agree("glass", s.clone(), AccelKind::Kd);
    // Shadows through glass, same scene.
    s.settings.shadows_through_glass = true;
    s.lights.push(Light::Point {
        position: Vec3::new(0.5, 2.5, 2.0),
        intensity: Vec3::splat(4.0),
    });
    agree("glass_shadows", s, AccelKind::Kd);
}

/// Right prism: cross-section A(-1.9, 0.02), B(-0.7, 0.02), C(-1.9, 1.22) in
/// x-y (lifted off the floor: coplanar faces would make the hit a tie),
/// extruded over z ∈ [-0.3, 0.9]; every face wound to point outward.
fn add_prism(s: &mut Scene, material: u32) {
    use kdray::scene::Triangle;
    let (z0, z1) = (-0.3, 0.9);
    let a = |z: f32| Vec3::new(-1.9, 0.02, z);
    let b = |z: f32| Vec3::new(-0.7, 0.02, z);
    let c = |z: f32| Vec3::new(-1.9, 1.22, z);
    let depth = Vec3::new(0.0, 0.0, z1 - z0);
    add_quad(s, a(z0), Vec3::new(1.2, 0.0, 0.0), depth, material); // bottom, -y
    add_quad(s, a(z0), depth, Vec3::new(0.0, 1.2, 0.0), material); // left, -x
    add_quad(s, b(z0), c(z0) - b(z0), depth, material); // hypotenuse, +x+y
    for v in [[a(z1), b(z1), c(z1)], [a(z0), c(z0), b(z0)]] {
        s.triangles.push(Triangle {
            v,
            normals: None,
            uv: None,
            tangents: None,
            material,
        });
    }
}

#[test]
fn shipped_default_and_transforms_scenes() {
    // The SAH tree (brute force over the 5.8k-triangle cow exceeds
    // llvmpipe's loop limit).
    agree_prepared("default", prepare_with_tree(shipped("default.toml", 80, 60, 2)));
    agree_prepared("transforms", prepare_with_tree(shipped("transforms.toml", 80, 60, 2)));
}

/// Brute force over thousands of triangles: on llvmpipe the kernel would
/// exceed the driver's loop limit and must fail, not return a wrong image;
/// on other adapters it must agree with the CPU.
#[test]
fn brute_force_beyond_the_llvmpipe_loop_limit() {
    let s = shipped("default.toml", 32, 24, 1);
    let ctx = context();
    if ctx.info.name.contains("llvmpipe") {
        let prepared = PreparedScene::new(s, AccelKind::None);
        let mut r = kdray::gpu::GpuRenderer::new(&ctx, &prepared).unwrap();
        let err = r
            .render(&prepared.scene.settings, &|_, _| {})
            .err()
            .expect("must fail on llvmpipe");
        assert!(format!("{err:#}").contains("loop"), "{err:#}");
    } else {
        agree("default_brute", s, AccelKind::None);
    }
}

#[test]
fn shipped_bunny_scene() {
    // 75k triangles: needs a real tree on both sides.
    let s = shipped("bunny.toml", 64, 48, 1);
    let p = prepare_with_tree(s);
    agree_prepared("bunny", p);
}

/// The GPU traversal alone (`GpuRenderer::trace_rays`) finds the same
/// closest hits as the CPU's `SceneQuery::intersect` for rays no camera
/// makes: origins spread through the cow-and-spheres scene with uniform
/// directions, and rays along ±x, ±y, ±z (parallel to every split plane).
/// Hit or miss must agree on every ray, the distance to within 1e-4
/// relative; the primitive may differ only where two are hit at that same
/// distance (a shared edge).
#[test]
fn traced_rays_match_the_cpu_query() {
    use kdray::cpu::SceneQuery;
    use kdray::math::Ray;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/default.toml");
    let loaded = kdray::scene::load_scene_or_model(&path).unwrap();
    let prepared = PreparedScene::new(loaded.scene, AccelKind::Kd);
    let tree = prepared.tree.as_ref().unwrap();
    let (lo, ext) = (tree.bounds.min, tree.bounds.max - tree.bounds.min);
    let mut rays = Vec::new();
    let mut rng = kdray::rng::SampleStream::new(0, 0, 0x5EED);
    // 6001: neither a multiple of the workgroup (64) nor of the rays per
    // invocation, and the last of several submissions is partial.
    for i in 0..6001u32 {
        let (a, b) = rng.next_2d();
        let (c, d) = rng.next_2d();
        let o = lo + Vec3::new(a, b, c) * ext;
        let dir = if i % 5 == 0 {
            // Axis-parallel: ±x, ±y, ±z in turn.
            let mut v = Vec3::ZERO;
            v[(i as usize / 5) % 3] = if (i / 15) % 2 == 0 { 1.0 } else { -1.0 };
            v
        } else {
            let z = 1.0 - 2.0 * d;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = std::f32::consts::TAU * rng.next_1d();
            Vec3::new(r * phi.cos(), r * phi.sin(), z)
        };
        // Some rays end early (the t_max of shadow rays).
        let t_max = if i % 7 == 0 { 0.5 } else { f32::MAX };
        rays.push((Ray::new(o, dir), t_max));
    }
    let ctx = context();
    let mut gpu = kdray::gpu::GpuRenderer::new(&ctx, &prepared).unwrap_or_else(|e| panic!("{e:#}"));
    // Small submissions: the multi-submission path is part of the test.
    gpu.rays_per_submission = 999;
    let traced = gpu.trace_rays(&rays).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(traced.hits.len(), rays.len());
    // No rays, and one ray (the first, which the full set also traced).
    assert!(gpu.trace_rays(&[]).unwrap().hits.is_empty());
    let one = gpu.trace_rays(&rays[..1]).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(one.hits, traced.hits[..1]);
    let q = SceneQuery::new(&prepared);
    let (mut hits, mut other_prim) = (0, 0);
    for (i, ((ray, t_max), g)) in rays.iter().zip(&traced.hits).enumerate() {
        let c = q.intersect(ray, *t_max);
        match (g, &c) {
            (None, None) => {}
            (Some(g), Some(c)) => {
                hits += 1;
                assert!(
                    (g.t - c.t).abs() <= 1e-4 * c.t.max(1e-3),
                    "ray {i} {ray:?}: gpu t {} cpu t {}",
                    g.t,
                    c.t
                );
                other_prim += (g.prim != c.prim) as usize;
            }
            _ => panic!(
                "ray {i} {ray:?} (t_max {t_max}): gpu {g:?}, cpu {:?}",
                c.map(|c| (c.t, c.prim))
            ),
        }
    }
    eprintln!(
        "{} rays, {hits} hits, {other_prim} on another primitive at the same t, gpu {:.1} ms",
        rays.len(),
        traced.ms
    );
    assert!(hits > rays.len() / 4, "too few hits to test anything: {hits}");
    assert!(
        other_prim * 1000 <= hits,
        "{other_prim} of {hits} hits on another primitive"
    );
}

/// Brute force over a strip of `n` small triangles in the plane z = 0, and
/// 512 rays straight down onto it.
fn brute_force_strip(n: usize) -> (PreparedScene, Vec<(kdray::math::Ray, f32)>) {
    let mut scene = base_scene(settings(8, 8, 1));
    scene.materials.push(Material::new(
        "diffuse",
        Bsdf::Diffuse {
            albedo: Vec3::splat(0.5),
        },
    ));
    for i in 0..n {
        let (x, y) = ((i % 50) as f32 * 0.04 - 1.0, (i / 50) as f32 * 0.04 - 0.6);
        scene.triangles.push(kdray::scene::Triangle {
            v: [
                Vec3::new(x, y, 0.0),
                Vec3::new(x + 0.03, y, 0.0),
                Vec3::new(x, y + 0.03, 0.0),
            ],
            normals: None,
            uv: None,
            tangents: None,
            material: 0,
        });
    }
    let rays = (0..512)
        .map(|i| {
            let (x, y) = ((i % 32) as f32 / 16.0 - 1.0, (i / 32) as f32 / 16.0 - 0.6);
            let ray = kdray::math::Ray::new(Vec3::new(x, y, 1.0), Vec3::new(0.0, 0.0, -1.0));
            (ray, f32::MAX)
        })
        .collect();
    (PreparedScene::new(scene, AccelKind::None), rays)
}

/// Brute force over more triangles than the rays of one invocation may
/// test within llvmpipe's loop budget (8,190 steps per lane at 256 bits),
/// but fewer than one ray may: `trace_rays` traces them again one per
/// invocation, and the hits still agree with the CPU. Past the budget even
/// one ray is too many: an error, not wrong hits. (Other adapters have no
/// budget: both sets simply trace.)
#[test]
fn traced_rays_retry_past_the_loop_budget() {
    let ctx = context();
    let limits = kdray::gpu::renderer::LavapipeLimits::of(&ctx.info);
    let llvmpipe = limits.loop_budget != u32::MAX;
    let (budget, k) = (limits.loop_budget as usize, limits.samples_per_invocation as usize);
    let n = if llvmpipe { (budget / k) * 3 / 2 } else { 1500 };
    assert!(
        !llvmpipe || (n * k > budget && n < budget),
        "{n} triangles, budget {budget}"
    );
    let (prepared, rays) = brute_force_strip(n);
    let mut gpu = kdray::gpu::GpuRenderer::new(&ctx, &prepared).unwrap_or_else(|e| panic!("{e:#}"));
    let traced = gpu.trace_rays(&rays).unwrap_or_else(|e| panic!("{e:#}"));
    if llvmpipe {
        assert_eq!(traced.per_invocation, 1, "the retry did not happen");
    }
    let q = kdray::cpu::SceneQuery::new(&prepared);
    let mut hits = 0;
    for ((ray, t_max), g) in rays.iter().zip(&traced.hits) {
        let c = q.intersect(ray, *t_max);
        assert_eq!(g.map(|g| g.prim), c.as_ref().map(|c| c.prim), "{ray:?}");
        hits += g.is_some() as usize;
    }
    assert!(hits > 100, "{hits} hits");

    // The renderer remembers: the next set starts at one per invocation.
    let again = gpu.trace_rays(&rays[..64]).unwrap_or_else(|e| panic!("{e:#}"));
    if llvmpipe {
        assert_eq!(again.per_invocation, 1);
    }

    if llvmpipe {
        let (prepared, rays) = brute_force_strip(budget + 500);
        let mut gpu = kdray::gpu::GpuRenderer::new(&ctx, &prepared).unwrap_or_else(|e| panic!("{e:#}"));
        let e = gpu.trace_rays(&rays).expect_err("over the loop budget");
        assert!(
            format!("{e:#}").contains(&format!("a budget of {budget} loop iterations")),
            "{e:#}"
        );
    }
}

/// The glTF sample (tests/data/gltf: node transforms, a mirrored node,
/// glossy, metal and glass cubes, its camera and point light) with the
/// Whitted transport, which both backends render.
#[test]
fn gltf_scene_with_nodes_and_camera() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gltf/nodes_camera.gltf");
    let mut scene = kdray::scene::load_scene_or_model(&path).unwrap().scene;
    scene.settings = kdray::scene::RenderSettings {
        integrator: kdray::scene::Integrator::Whitted,
        ..settings(64, 48, 2)
    };
    agree("gltf_nodes_camera", scene, AccelKind::Kd);
}

/// Textured models (tests/data/textured): the OBJ quad framed as a bare
/// model (its area lights, smooth normals, a glossy tiled material with
/// coordinates from -1.5 to 2.5) and the glTF sample (node transforms,
/// samplers with clamp, mirror and repeat, a second coordinate set, its
/// camera and point light), Whitted on both backends.
#[test]
fn textured_obj_and_gltf() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/textured");
    for (name, file) in [("textured_obj", "quad.obj"), ("textured_gltf", "textured.gltf")] {
        let mut scene = kdray::scene::load_scene_or_model(&dir.join(file)).unwrap().scene;
        assert!(scene.uses_textures(), "{file}");
        scene.settings = kdray::scene::RenderSettings {
            integrator: kdray::scene::Integrator::Whitted,
            light_samples: 2,
            ..settings(64, 48, 2)
        };
        agree(name, scene, AccelKind::Kd);
    }
}

/// Textures on a metal's reflectance and a glass's tint (also in shadows
/// through glass), and a camera far enough that texels shrink below a
/// pixel (the lookups alias, the same way on both backends).
#[test]
fn textured_metal_and_glass() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/textured/quad.obj");
    let mut scene = kdray::scene::load_scene_or_model(&path).unwrap().scene;
    let photo = scene.materials.iter().position(|m| m.name == "photo").unwrap();
    let tiles = scene.materials.iter().position(|m| m.name == "tiles").unwrap();
    scene.materials[photo].bsdf = Bsdf::Glass {
        ior: 1.5,
        tint: Vec3::ONE,
        roughness: 0.0,
    };
    scene.materials[tiles].bsdf = Bsdf::Metal {
        reflectance: Vec3::splat(0.9),
        fresnel: true,
        roughness: 0.0,
    };
    scene.settings = kdray::scene::RenderSettings {
        integrator: kdray::scene::Integrator::Whitted,
        shadows_through_glass: true,
        ..settings(64, 48, 2)
    };
    agree("textured_metal_glass", scene.clone(), AccelKind::Kd);
    let far = scene.camera.look_at + (scene.camera.eye - scene.camera.look_at) * 8.0;
    scene.camera.eye = far;
    agree("textured_far", scene, AccelKind::Kd);
}

/// KHR_materials_transmission (tests/data/gltf/transmission_sphere.gltf,
/// scripts/make_pbr_test_models.py): thin-walled shells, smooth and
/// frosted, and a volume's refracting glass ball before a textured wall
/// under an emissive panel, path-traced (several bounces through the
/// shells, next events lighting them from both sides), on both backends.
/// Deliberate break tried: the WGSL thin lobe weighted by `1 − T`: FLIP
/// mean 0.143 > 5e-3.
#[test]
fn gltf_transmission_spheres() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gltf/transmission_sphere.gltf");
    let mut scene = kdray::scene::load_scene_or_model(&path).unwrap().scene;
    scene.settings = kdray::scene::RenderSettings {
        integrator: kdray::scene::Integrator::Path,
        max_depth: 6,
        ..settings(48, 32, 2)
    };
    assert!(kdray::gpu::FeatureSet::of_scene(&scene).pbr_transmission);
    agree("gltf_transmission_spheres", scene, AccelKind::Kd);
}
