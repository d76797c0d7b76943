//! Issue 8: the kernel specialized to a scene's features renders the same
//! image as the all-features kernel, pipelines are cached per feature set
//! (in the renderer, and on disk between runs), and a feature set that
//! lacks something the scene uses is refused.

mod support;
use support::gpu_scenes;

use gpu_scenes::*;
use kdray::gpu::{FeatureSet, GpuRenderer};
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene};
use kdray::scene::{AreaLight, Bsdf, Light, Scene};

/// Renders with the scene's own kernel and the all-features kernel.
fn same_image(name: &str, prepared: PreparedScene) {
    let ctx = context();
    let settings = prepared.scene.settings.clone();
    let mut r = GpuRenderer::new(&ctx, &prepared).unwrap_or_else(|e| panic!("{e:#}"));
    let features = r.features();
    assert_eq!(features, FeatureSet::of_scene(&prepared.scene));
    let s = r.render(&settings, &|_, _| {}).unwrap();
    r.set_features(FeatureSet::ALL).unwrap();
    let a = r.render(&settings, &|_, _| {}).unwrap();
    eprintln!("{name}: {features:?}: rays {} / {}", s.rays, a.rays);
    // Pixel by pixel to rounding (`Agreement`, as every GPU-vs-CPU test),
    // not a mean FLIP, which a wrong highlight on a few pixels passes.
    agreement(&s.image, &a.image).check(name);
    assert_eq!(s.rays, a.rays, "{name}: ray counts");
    // Back to the specialized kernel: cached, not rebuilt.
    r.set_features(features).unwrap();
    assert_eq!(r.cached_pipelines(), if features == FeatureSet::ALL { 1 } else { 2 });
}

#[test]
fn specialized_matches_all_features_on_shipped_scenes() {
    same_image("default", prepare_with_tree(shipped("default.toml", 64, 48, 2)));
    same_image("transforms", prepare_with_tree(shipped("transforms.toml", 64, 48, 2)));
    same_image("bunny", prepare_with_tree(shipped("bunny.toml", 48, 36, 1)));
}

#[test]
fn specialized_matches_all_features_on_small_scenes() {
    // Every material on spheres, with secondary rays.
    same_image(
        "materials",
        PreparedScene::new(materials_scene(settings(48, 36, 2)), AccelKind::Kd),
    );
    // Diffuse only, flat triangles, one point light, direct lighting.
    let mut st = settings(48, 36, 2);
    st.max_depth = 1;
    let mut s = base_scene(st);
    let m = add_material(
        &mut s,
        "grey",
        Bsdf::Diffuse {
            albedo: Vec3::splat(0.6),
        },
    );
    add_quad(
        &mut s,
        Vec3::new(-2.0, -1.0, -2.0),
        Vec3::new(0.0, 0.0, 4.0),
        Vec3::new(4.0, 0.0, 0.0),
        m,
    );
    s.lights.clear();
    s.lights.push(Light::Point {
        position: Vec3::new(0.0, 2.0, 0.0),
        intensity: Vec3::splat(4.0),
    });
    let f = FeatureSet::of_scene(&s);
    assert!(f.triangles && !f.spheres && !f.smooth_normals && f.diffuse && !f.glossy);
    assert!(f.point_lights && !f.area_lights && !f.secondary_rays);
    same_image("diffuse_point", PreparedScene::new(s, AccelKind::Kd));
}

#[test]
fn a_feature_set_missing_a_used_feature_is_refused() {
    let ctx = context();
    let prepared = PreparedScene::new(materials_scene(settings(16, 12, 1)), AccelKind::Kd);
    let mut r = GpuRenderer::new(&ctx, &prepared).unwrap();
    let mut f = r.features();
    assert!(f.glass);
    f.glass = false;
    assert!(r.set_features(f).is_err());
}

/// A material edit that changes a material's kind (diffuse → glass) widens
/// the specialized kernel: the image equals a fresh renderer's of the
/// edited scene, never the diffuse kernel's guess at a glass material.
#[test]
fn a_material_kind_edit_widens_the_kernel() {
    let ctx = context();
    let mut st = settings(32, 24, 2);
    st.max_depth = 4;
    let mut s = base_scene(st);
    let floor = add_material(
        &mut s,
        "floor",
        Bsdf::Diffuse {
            albedo: Vec3::splat(0.6),
        },
    );
    let ball = add_material(
        &mut s,
        "ball",
        Bsdf::Diffuse {
            albedo: Vec3::new(0.8, 0.2, 0.2),
        },
    );
    add_quad(
        &mut s,
        Vec3::new(-2.0, -1.0, -2.0),
        Vec3::new(0.0, 0.0, 4.0),
        Vec3::new(4.0, 0.0, 0.0),
        floor,
    );
    s.spheres.push(kdray::scene::Sphere {
        center: Vec3::new(0.0, -0.3, 0.0),
        radius: 0.7,
        material: ball,
    });
    let prepared = PreparedScene::new(s.clone(), AccelKind::Kd);
    let settings = prepared.scene.settings.clone();
    let mut r = GpuRenderer::new(&ctx, &prepared).unwrap();
    assert!(!r.features().glass);
    let before = r.render(&settings, &|_, _| {}).unwrap();

    let mut edited = s;
    edited.materials[ball as usize].bsdf = Bsdf::Glass {
        ior: 1.5,
        tint: Vec3::ONE,
        roughness: 0.0,
    };
    r.update_materials_and_lights(&edited).unwrap();
    assert!(r.features().glass, "the kernel was not widened");
    let after = r.render(&settings, &|_, _| {}).unwrap();
    let fresh = GpuRenderer::new(&ctx, &PreparedScene::new(edited, AccelKind::Kd))
        .unwrap()
        .render(&settings, &|_, _| {})
        .unwrap();
    agreement(&after.image, &fresh.image).check("edited vs fresh");
    let (d, _) = kdray::metrics::compare(&before.image, &after.image).unwrap();
    assert!(
        d.flip_mean > 0.01,
        "the edit did not change the image: FLIP {}",
        d.flip_mean
    );
}

/// The smallest scene whose feature set is `want` made realizable: a
/// material kind needs a primitive to carry it (triangles when `want` has
/// no primitive kind), smooth normals need triangles, glass shadows need
/// glass, textures a textured triangle, emission and the environment the
/// path integrator (emission an emissive primitive, the environment a
/// non-black background, which a path scene without it has black,
/// microfacets a rough metal, mirror or glass: their roughness, or a rough
/// metal when none is wanted, pbr a half-metallic rough pbr material, which
/// brings microfacets; a metallic-roughness map a transformed map on the
/// pbr material, which it brings, an emission map one on the first
/// material, which then emits).
/// Primitives cycle through the wanted material kinds so every kind is
/// used; each wanted light kind gets one light.
fn scene_with(want: FeatureSet) -> (Scene, FeatureSet) {
    let mut f = want;
    // A metallic-roughness map is read only on a pbr material, an emission
    // map only on an emitting one (`Material::metal_rough_map`,
    // `emission_map`), and either brings the texture code.
    f.pbr |= f.metal_rough_maps || f.pbr_transmission;
    f.textures |= f.metal_rough_maps || f.emission_maps;
    f.emission |= f.emission_maps && f.path;
    // A normal map is read on a textured triangle with normals and
    // tangents (`Scene::uses_normal_maps`).
    f.textures |= f.normal_maps;
    f.smooth_normals |= f.normal_maps;
    f.path |= f.emission || f.environment;
    f.triangles |= f.emission && !f.spheres;
    // Only triangles are alpha-tested.
    f.triangles |= f.alpha_cutout;
    // A pbr material brings the GGX code (`FeatureSet::closed`).
    f.microfacet |= f.pbr;
    f.metal |= f.microfacet && !(f.metal || f.mirror || f.glass || f.pbr);
    let rough = if f.microfacet { 0.4 } else { 0.0 };
    let has_material = f.diffuse || f.glossy || f.metal || f.mirror || f.glass || f.pbr;
    f.glass |= f.glass_shadows;
    f.triangles |= f.smooth_normals
        || f.textures
        || ((f.diffuse || f.glossy || f.metal || f.mirror || f.glass || f.pbr) && !f.spheres);
    if (f.triangles || f.spheres) && !has_material && !f.glass {
        f.diffuse = true;
    }
    let mut st = settings(24, 18, 1);
    st.max_depth = if f.secondary_rays { 4 } else { 1 };
    st.shadows_through_glass = f.glass_shadows;
    if f.path {
        st.integrator = kdray::scene::Integrator::Path;
        if !f.environment {
            st.background = Vec3::ZERO;
        }
    }
    let mut s = base_scene(st);
    let mut mats = Vec::new();
    let kinds = [
        (
            f.diffuse,
            Bsdf::Diffuse {
                albedo: Vec3::splat(0.6),
            },
        ),
        (
            f.glossy,
            Bsdf::Glossy {
                albedo: Vec3::new(0.5, 0.3, 0.2),
                specular: Vec3::splat(0.3),
                exponent: 8.0,
            },
        ),
        (
            f.metal,
            Bsdf::Metal {
                reflectance: Vec3::new(0.9, 0.6, 0.5),
                fresnel: true,
                roughness: rough,
            },
        ),
        (
            f.mirror,
            Bsdf::Metal {
                reflectance: Vec3::splat(0.9),
                fresnel: false,
                roughness: rough,
            },
        ),
        (
            f.glass,
            Bsdf::Glass {
                ior: 1.5,
                tint: Vec3::ONE,
                roughness: rough,
            },
        ),
        (
            f.pbr,
            Bsdf::Pbr {
                base_color: Vec3::new(0.8, 0.5, 0.3),
                metallic: 0.5,
                roughness: 0.4,
                ior: 1.5,
                // A transmitting one where the set wants it (thin-walled).
                transmission: if f.pbr_transmission { 0.5 } else { 0.0 },
                thin_walled: true,
            },
        ),
    ];
    let mut pbr_material = None;
    for (i, (on, m)) in kinds.into_iter().enumerate() {
        if on {
            mats.push(add_material(&mut s, &format!("m{i}"), m));
            if matches!(m, Bsdf::Pbr { .. }) {
                pbr_material = mats.last().copied();
            }
        }
    }
    for (k, &m) in mats.iter().enumerate() {
        let x = -1.5 + k as f32 * 0.8;
        if f.triangles {
            add_quad(
                &mut s,
                Vec3::new(x, -1.0, -1.0),
                Vec3::new(0.6, 0.0, 0.0),
                Vec3::new(0.0, 0.0, 2.0),
                m,
            );
        }
        if f.spheres {
            s.spheres.push(kdray::scene::Sphere {
                center: Vec3::new(x + 0.3, 0.0, 0.0),
                radius: 0.3,
                material: m,
            });
        }
    }
    if f.textures {
        // A 2×2 texture on the first material, coordinates on every triangle.
        s.textures.push(kdray::scene::Texture {
            name: "2x2".into(),
            width: 2,
            height: 2,
            wrap: [kdray::scene::Wrap::Repeat; 2],
            texels: vec![[65535, 0, 0], [0, 65535, 0], [0, 0, 65535], [40000; 3]],
            // Alpha (0, ½, 1) where the scene tests it.
            alpha: if f.alpha_cutout {
                vec![65535, 0, 32768, 65535]
            } else {
                Vec::new()
            },
        });
        s.materials[mats[0] as usize].texture = Some(0);
        for t in &mut s.triangles {
            t.uv = Some([kdray::math::Vec2::ZERO, kdray::math::Vec2::X, kdray::math::Vec2::ONE]);
        }
    }
    if f.environment_map {
        let texels = (0..32)
            .map(|i| Vec3::new(0.2, 0.3, 0.5) * (1.0 + (i % 7) as f32))
            .collect();
        s.environment = Some(std::sync::Arc::new(
            kdray::scene::EnvironmentMap::from_texels("test".into(), 8, 4, texels, 20.0).unwrap(),
        ));
    }
    if f.emission || f.emission_maps {
        s.materials[mats[0] as usize].emission = Vec3::splat(2.0);
    }
    // The maps read the 2×2 texture under a transform (a half turn).
    let map = kdray::scene::TextureRef {
        texture: 0,
        transform: kdray::scene::UvTransform::khr([0.25, 0.0], std::f32::consts::PI, [1.0, 2.0]),
    };
    if f.metal_rough_maps {
        let m = pbr_material.expect("a metallic-roughness map implies a pbr material");
        s.materials[m as usize].maps.metal_rough = Some(map);
    }
    if f.emission_maps {
        s.materials[mats[0] as usize].maps.emission = Some(map);
    }
    if f.alpha_cutout {
        // A cut-out on the first material: MASK through the texture's
        // alpha where there is one, else BLEND by its constant factor.
        s.materials[mats[0] as usize].maps.alpha = if f.textures {
            kdray::scene::Alpha::Mask {
                factor: 0.9,
                cutoff: 0.5,
            }
        } else {
            kdray::scene::Alpha::Blend { factor: 0.5 }
        };
    }
    if f.normal_maps {
        // The first material's triangles, tangent +x in their plane (their
        // normal is −y), with the maps' transformed texture as normal map.
        s.materials[mats[0] as usize].maps.normal = Some(kdray::scene::NormalMap {
            texture: map,
            scale: 0.8,
        });
        for t in s.triangles.iter_mut().filter(|t| t.material == mats[0]) {
            t.normals = Some([-Vec3::Y; 3]);
            t.tangents = Some([glam::Vec4::new(1.0, 0.0, 0.0, 1.0); 3]);
        }
    }
    if f.smooth_normals {
        let t = s.triangles.last_mut().expect("smooth normals imply triangles");
        t.normals = Some([Vec3::Y, Vec3::new(0.1, 1.0, 0.0).normalize(), Vec3::Y]);
    }
    s.lights.clear();
    if f.point_lights {
        s.lights.push(Light::Point {
            position: Vec3::new(0.0, 2.0, 1.0),
            intensity: Vec3::splat(4.0),
        });
    }
    if f.area_lights {
        s.lights.push(Light::Area(AreaLight {
            corner: Vec3::new(-0.5, 2.0, -0.5),
            edge_u: Vec3::new(1.0, 0.0, 0.0),
            edge_v: Vec3::new(0.0, 0.0, 1.0),
            radiance: Vec3::splat(3.0),
        }));
    }
    (s, f)
}

/// Every feature set of `FeatureSet::covering()` (all, none, each feature
/// alone, all but each one; see its doc), each made realizable by
/// `scene_with`: the scene has exactly that feature set, and its
/// specialized kernel renders the all-features kernel's image.
#[test]
fn covering_feature_sets_render_like_all_features() {
    let ctx = context();
    for want in FeatureSet::covering() {
        let (scene, expect) = scene_with(want);
        assert_eq!(FeatureSet::of_scene(&scene), expect, "scene for {want:?}");
        let prepared = PreparedScene::new(scene, AccelKind::Kd);
        let settings = prepared.scene.settings.clone();
        let mut r = GpuRenderer::new(&ctx, &prepared).unwrap_or_else(|e| panic!("{expect:?}: {e:#}"));
        assert_eq!(r.features(), expect);
        let spec = r.render(&settings, &|_, _| {}).unwrap();
        r.set_features(FeatureSet::ALL).unwrap();
        let all = r.render(&settings, &|_, _| {}).unwrap();
        assert_eq!(spec.image.non_finite_count(), 0, "{expect:?}");
        // Leaving code out must not change a single pixel beyond rounding
        // (a mean FLIP would let a missing highlight on a few pixels by).
        let worst = spec
            .image
            .pixels
            .iter()
            .zip(&all.image.pixels)
            .map(|(a, b)| ((*a - *b).abs() / b.abs().max(Vec3::ONE)).max_element())
            .fold(0.0f32, f32::max);
        assert!(worst <= 1e-5, "{:?}: a pixel differs by {worst}", expect.names());
        assert_eq!(spec.rays, all.rays, "{:?}: ray counts", expect.names());
    }
}

/// The disk cache of compiled pipelines (`gpu::cache`): the first build of
/// a kernel writes its file, the next build (a second run of the scene)
/// reads it; a corrupted, truncated or foreign file is ignored with a note
/// naming it and replaced, never trusted; the kernel built through the
/// cache renders the image of one built without it.
#[test]
fn pipelines_are_cached_on_disk_and_bad_files_are_survived() {
    use kdray::gpu::{CacheUse, PipelineDiskCache};
    use std::sync::Arc;
    let mut ctx = context();
    let supported = ctx.device.features().contains(wgpu::Features::PIPELINE_CACHE);
    if ctx.info.name.contains("llvmpipe") {
        assert!(supported, "lavapipe offers PIPELINE_CACHE, and kdray must ask for it");
    }
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("pipeline-cache-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let prepared = PreparedScene::new(scene_with(FeatureSet::NONE).0, AccelKind::Kd);
    let settings = prepared.scene.settings.clone();
    // Without the disk cache.
    ctx.pipeline_cache = None;
    let mut plain = GpuRenderer::new(&ctx, &prepared).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(plain.rebuild_pipeline().unwrap().cache, CacheUse::Off);
    let reference = plain.render(&settings, &|_, _| {}).unwrap();
    if !supported {
        eprintln!("{}: no PIPELINE_CACHE: the disk cache is off", ctx.info.name);
        return;
    }
    let cache = Arc::new(PipelineDiskCache::at(dir.clone(), &ctx.info).expect("a Vulkan adapter has a cache key"));
    ctx.pipeline_cache = Some(cache.clone());
    // The first run: compiled, file written.
    let mut r = GpuRenderer::new(&ctx, &prepared).unwrap_or_else(|e| panic!("{e:#}"));
    let files = || -> Vec<std::path::PathBuf> {
        let mut v: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
        v.sort();
        v
    };
    let written = files();
    assert_eq!(written.len(), 1, "one file per kernel: {written:?}");
    let file = written[0].clone();
    assert_eq!(file.extension().unwrap(), "pipeline", "no temporary file left behind");
    // The second: read.
    let second = r.rebuild_pipeline().unwrap();
    eprintln!("second build: {second:?}");
    assert_eq!(second.cache, CacheUse::Loaded);
    assert!(cache.notes().is_empty(), "{:?}", cache.notes());
    let out = r.render(&settings, &|_, _| {}).unwrap();
    assert!(out.image == reference.image, "the cached kernel renders another image");
    // Damaged or foreign files: ignored with a note, replaced, then read.
    let good = std::fs::read(&file).unwrap();
    let mut flipped = good.clone();
    *flipped.last_mut().unwrap() ^= 0x40;
    let mut foreign = good.clone();
    foreign[20] ^= 1; // the key hash
    for (what, bytes) in [
        ("corrupted", flipped),
        ("truncated", good[..good.len() / 2].to_vec()),
        ("another adapter", foreign),
        ("not a kdray", b"garbage".repeat(20)),
    ] {
        std::fs::write(&file, &bytes).unwrap();
        let t = r.rebuild_pipeline().unwrap();
        assert_eq!(t.cache, CacheUse::Ignored, "{what}");
        let notes = cache.notes();
        let note = notes.last().unwrap();
        assert!(
            note.contains(what) && note.contains(&*file.to_string_lossy()),
            "{what}: {note}"
        );
        assert_eq!(std::fs::read(&file).unwrap().len(), good.len(), "{what}: not replaced");
        assert_eq!(r.rebuild_pipeline().unwrap().cache, CacheUse::Loaded, "{what}");
        assert_eq!(files(), written);
    }
    let out = r.render(&settings, &|_, _| {}).unwrap();
    assert!(out.image == reference.image);
    let _ = std::fs::remove_dir_all(&dir);
}
