//! glTF's metallic-roughness and emissive textures and
//! `KHR_texture_transform` (issue 31, step 1), on both backends:
//! closed forms (a constant metallic-roughness texture renders as its
//! factors; a transform that maps every point onto one texel renders as
//! that texel alone), next events against BSDF sampling on an emissive
//! textured panel, GPU == CPU on `tests/data/gltf/pbr_textured.gltf`
//! (written by `scripts/make_pbr_test_models.py`), the feature flags a
//! scene without these maps leaves off, and bad input.

mod support;

use kdray::cpu::Strategy;
use kdray::gpu::FeatureSet;
use kdray::image::Image;
use kdray::math::{Vec2, Vec3};
use kdray::render::{AccelKind, PreparedScene};
use kdray::scene::{
    Bsdf, Integrator, Scene, Texture, TextureRef, Triangle, UNORM16, UvTransform, Wrap, load_scene_or_model,
};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use support::common::{add_quad, camera, scene};
use support::gpu_scenes::{agree, agreement, cpu_image as cpu, gpu_image as gpu};
use support::path_scenes::path_settings;
use support::stats::{Run, cpu_replicas, pilot_weights, strategies_agree};

fn model_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gltf/pbr_textured.gltf")
}

fn model_json() -> Value {
    serde_json::from_str(&std::fs::read_to_string(model_path()).unwrap()).unwrap()
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("kdray-pbr-textures-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Writes an 8-bit RGB PNG `name` into `dir`; its URI relative to a glTF
/// file there.
fn png_uri(dir: &Path, name: &str, w: u32, h: u32, pixels: &[[u8; 3]]) -> String {
    image::RgbImage::from_raw(w, h, pixels.concat())
        .unwrap()
        .save(dir.join(name))
        .unwrap();
    name.to_string()
}

/// Writes `doc` as `name` in `dir` and loads it as a scene rendered at
/// `w × h`, `spp`, by `integrator` (path: direct and one bounce).
fn load(dir: &Path, name: &str, doc: &Value, (w, h, spp): (u32, u32, u32), integrator: Integrator) -> Scene {
    let p = dir.join(name);
    std::fs::write(&p, doc.to_string()).unwrap();
    let loaded = load_scene_or_model(&p).unwrap_or_else(|e| panic!("{e}"));
    assert!(loaded.warnings.is_empty(), "{name}: {:?}", loaded.warnings);
    let mut s = loaded.scene;
    s.settings.width = w;
    s.settings.height = h;
    s.settings.spp = spp;
    s.settings.max_depth = 2;
    s.settings.integrator = integrator;
    s
}

fn save(name: &str, img: &Image) {
    if let Some(dir) = std::env::var_os("KDRAY_TEST_OUT") {
        img.save(&Path::new(&dir).join(format!("{name}.png"))).unwrap();
    }
}

/// `KHR_texture_transform`'s map: offset + R · (scale ∘ uv), R the
/// rotation of the extension's own example ("offset [0, 1], rotation π/2,
/// scale [0.5, 0.5] utilizes only the lower left quadrant of the source
/// image", v = 1 being the bottom row): a quarter turn takes u = (1, 0) to
/// (0, −1), "counter-clockwise" in the v-down texture space; scale applies
/// first, offset last; the identity is exact. (The transposed matrix of
/// the extension's GLSL listing fails the example: it maps the unit square
/// to [−0.5, 0] × [1, 1.5].)
#[test]
fn texture_transform_is_the_extensions() {
    let example = UvTransform::khr([0.0, 1.0], std::f32::consts::FRAC_PI_2, [0.5, 0.5]);
    for (uv, want) in [
        (Vec2::new(0.0, 0.0), Vec2::new(0.0, 1.0)),
        (Vec2::new(1.0, 0.0), Vec2::new(0.0, 0.5)),
        (Vec2::new(0.0, 1.0), Vec2::new(0.5, 1.0)),
        (Vec2::new(1.0, 1.0), Vec2::new(0.5, 0.5)),
    ] {
        let got = example.apply(uv);
        assert!((got - want).abs().max_element() < 1e-6, "{uv} -> {got}, want {want}");
    }
    let q = UvTransform::khr([0.0, 0.0], std::f32::consts::FRAC_PI_2, [1.0, 1.0]);
    let close = |a: Vec2, b: Vec2| (a - b).abs().max_element() < 1e-6;
    assert!(close(q.apply(Vec2::new(1.0, 0.0)), Vec2::new(0.0, -1.0)), "{:?}", q);
    assert!(close(q.apply(Vec2::new(0.0, 1.0)), Vec2::new(1.0, 0.0)), "{:?}", q);
    let t = UvTransform::khr([0.5, -0.25], std::f32::consts::FRAC_PI_2, [2.0, 3.0]);
    // (1, 1) → scale (2, 3) → rotate (3, −2) → offset (3.5, −2.25).
    assert!(
        close(t.apply(Vec2::ONE), Vec2::new(3.5, -2.25)),
        "{:?}",
        t.apply(Vec2::ONE)
    );
    for uv in [Vec2::new(0.3, -7.1), Vec2::new(1e5, 1e-7)] {
        assert_eq!(UvTransform::IDENTITY.apply(uv), uv);
        assert_eq!(UvTransform::khr([0.0; 2], 0.0, [1.0; 2]).apply(uv), uv);
    }
}

/// The model loads with its three maps, each with its transform, and
/// turns the kernels' map features on; a scene with base-colour textures
/// only, or none, leaves them off (those kernels have no lookup of these
/// slots).
#[test]
fn the_model_loads_its_maps_and_only_it_pays_for_them() {
    let loaded = load_scene_or_model(&model_path()).unwrap();
    assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
    let s = &loaded.scene;
    let by_name = |n: &str| s.materials.iter().find(|m| m.name == n).unwrap();
    let mr = by_name("metal-rough sphere");
    assert!(mr.texture.is_none());
    let r = mr.maps.metal_rough.expect("a metallic-roughness map");
    assert_eq!(r.transform, UvTransform::khr([0.0; 2], 0.0, [2.0, 1.0]));
    let checker = by_name("checker metal-rough sphere");
    assert!(checker.texture.is_some() && checker.maps.metal_rough.is_some());
    assert_eq!(
        checker.maps.base_transform,
        UvTransform::khr([0.125, 0.0], 0.0, [6.0, 3.0])
    );
    let panel = by_name("emissive panel");
    assert_eq!(panel.emission, Vec3::splat(3.0));
    assert!(panel.maps.emission.is_some());
    // The metallic-roughness image is data: read linear (the 8-bit value
    // k is k·257 in 16 bits); top-left texel: G = round(255 · 0.1) = 26, B = 0.
    let t = &s.textures[r.texture as usize];
    assert_eq!(t.texels[0], [65535, 26 * 257, 0]);
    let f = FeatureSet::of_scene(s);
    assert!(f.textures && f.metal_rough_maps && f.emission_maps, "{:?}", f.names());
    // A map that cannot change the image brings no lookup: a
    // metallic-roughness map on a material that is not pbr (glass, say),
    // an emission map on a material
    // that does not emit.
    let mut quiet = s.clone();
    for m in &mut quiet.materials {
        if m.maps.metal_rough.is_some() {
            m.bsdf = Bsdf::Glass {
                ior: 1.5,
                tint: Vec3::ONE,
                roughness: 0.3,
            };
        }
        m.emission = Vec3::ZERO;
    }
    let f = FeatureSet::of_scene(&quiet);
    assert!(f.textures && !f.metal_rough_maps && !f.emission_maps, "{:?}", f.names());
    for other in ["tests/data/gltf/pbr_spheres.gltf", "tests/data/textured/textured.gltf"] {
        let o = load_scene_or_model(&Path::new(env!("CARGO_MANIFEST_DIR")).join(other)).unwrap();
        let f = FeatureSet::of_scene(&o.scene);
        assert!(!f.metal_rough_maps && !f.emission_maps, "{other}: {:?}", f.names());
    }
}

/// A constant metallic-roughness texture (G = 153, B = 51, linear) with
/// factors 1 renders exactly as the untextured material with metallic =
/// 51·257/65535 and roughness = 153·257/65535 (the f32 values the lookup
/// returns at any point of a constant texture): the CPU images are
/// bit-identical, the GPU's agree with each other to rounding (the map's
/// product and α = max(r², MIN_ALPHA) on the GPU against the loader's on
/// the CPU). Path and Whitted.
#[test]
fn a_constant_metal_rough_texture_renders_as_its_factors() {
    let dir = temp_dir("constant");
    let value = |k: u32| (k * 257) as f32 * UNORM16;
    let mut textured = model_json();
    textured["images"][0]["uri"] = json!(png_uri(&dir, "constant.png", 2, 2, &[[255, 153, 51]; 4]));
    let mut plain = textured.clone();
    for m in [0, 1] {
        textured["materials"][m]["pbrMetallicRoughness"]["metallicFactor"] = json!(1.0);
        textured["materials"][m]["pbrMetallicRoughness"]["roughnessFactor"] = json!(1.0);
        let p = &mut plain["materials"][m]["pbrMetallicRoughness"];
        p.as_object_mut().unwrap().remove("metallicRoughnessTexture");
        // f32 Display is the shortest decimal that reads back as the same f32.
        p["metallicFactor"] = serde_json::from_str(&format!("{}", value(51))).unwrap();
        p["roughnessFactor"] = serde_json::from_str(&format!("{}", value(153))).unwrap();
    }
    for integrator in [Integrator::Path, Integrator::Whitted] {
        let a = load(&dir, "textured.gltf", &textured, (40, 40, 4), integrator);
        let b = load(&dir, "plain.gltf", &plain, (40, 40, 4), integrator);
        assert!(FeatureSet::of_scene(&a).metal_rough_maps && !FeatureSet::of_scene(&b).metal_rough_maps);
        let (ca, cb) = (cpu(&a), cpu(&b));
        save(&format!("constant_mr_{}", integrator.name()), &ca);
        assert!(ca.mean().max_element() > 0.01, "the scene is lit");
        assert_eq!(ca.pixels, cb.pixels, "{}: CPU images differ", integrator.name());
        let (ga, gb) = (gpu(&a), gpu(&b));
        agreement(&ga, &gb).check(&format!("constant metallic-roughness map, {} (GPU)", integrator.name()));
        agreement(&ga, &ca).check(&format!(
            "constant metallic-roughness map, {} (GPU vs CPU)",
            integrator.name()
        ));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A texture transform with scale 0 maps every point onto its offset: at
/// (0.75, 0.25), the centre of texel (1, 0) of a 2 × 2 emissive texture,
/// the panel emits exactly that texel (the rotation, 0.7 rad, turns
/// nothing of a zero vector), so it renders, and lights the spheres,
/// exactly as a 1 × 1 texture of that texel without a transform: CPU
/// images bit-identical, the GPU's within rounding. With the offset at
/// texel (0, 1) instead, the image changes (the test can fail).
#[test]
fn a_transform_onto_one_texel_renders_that_texel() {
    let dir = temp_dir("onto");
    let texels = [[250, 40, 40], [40, 250, 40], [40, 40, 250], [200, 200, 60]];
    let with_offset = |offset: [f32; 2]| {
        let mut d = model_json();
        d["images"][1]["uri"] = json!(png_uri(&dir, "four.png", 2, 2, &texels));
        d["materials"][2]["emissiveTexture"]["extensions"]["KHR_texture_transform"] =
            json!({"offset": offset, "rotation": 0.7, "scale": [0.0, 0.0]});
        d
    };
    let mut one = model_json();
    one["images"][1]["uri"] = json!(png_uri(&dir, "one.png", 1, 1, &[texels[1]]));
    one["materials"][2]["emissiveTexture"]
        .as_object_mut()
        .unwrap()
        .remove("extensions");
    let a = load(
        &dir,
        "onto.gltf",
        &with_offset([0.75, 0.25]),
        (40, 40, 4),
        Integrator::Path,
    );
    let b = load(&dir, "one.gltf", &one, (40, 40, 4), Integrator::Path);
    let other = load(
        &dir,
        "other.gltf",
        &with_offset([0.25, 0.75]),
        (40, 40, 4),
        Integrator::Path,
    );
    let (ca, cb) = (cpu(&a), cpu(&b));
    save("onto_one_texel", &ca);
    assert_eq!(ca.pixels, cb.pixels, "CPU images differ");
    assert_ne!(ca.pixels, cpu(&other).pixels, "another texel renders the same");
    agreement(&gpu(&a), &ca).check("transform onto one texel (GPU vs CPU)");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The textured model on both backends: metallic-roughness maps on two
/// spheres (transformed), a transformed base-colour checker and an
/// emissive panel with a rotated, scaled and offset texture lighting
/// them; path (direct + one bounce) and Whitted.
#[test]
fn gpu_matches_cpu_on_the_textured_model() {
    let dir = temp_dir("agree");
    for integrator in [Integrator::Path, Integrator::Whitted] {
        let s = load(&dir, "model.gltf", &model_json(), (48, 48, 4), integrator);
        agree(&format!("pbr_textured_{}", integrator.name()), s, AccelKind::Kd);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A diffuse floor (16 × 12 pixels seen from above) lit only by a 1.5 × 1.5
/// emissive panel above it (emission 4 times a texture, transformed).
/// `max_depth` 2, so that MIS weighs next events against the BSDF ray that
/// finds the panel (at depth 1 it is next events alone); the panel's black
/// albedo ends every path there, so this is direct light only.
fn emissive_panel_scene(seed: u32, spp: u32) -> Scene {
    let mut st = path_settings(16, 12, spp, 2, Vec3::ZERO);
    st.seed = seed;
    let mut s = scene(
        camera(Vec3::new(0.0, 2.5, 3.0), Vec3::new(0.0, 0.0, 0.0), Vec3::Y, 50.0),
        st,
        vec![
            Bsdf::Diffuse {
                albedo: Vec3::splat(0.8),
            },
            Bsdf::Diffuse { albedo: Vec3::ZERO },
        ],
    );
    add_quad(
        &mut s,
        Vec3::new(-2.0, 0.0, 2.0),
        Vec3::new(4.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -4.0),
        0,
    );
    // The panel at y = 1, facing down (u × v = −y: it emits from the side
    // its geometric normal (v1 − v0) × (v2 − v0) points to), the camera
    // seeing its black back.
    let (c, u, v) = (
        Vec3::new(-0.75, 1.0, -0.75),
        Vec3::new(1.5, 0.0, 0.0),
        Vec3::new(0.0, 0.0, 1.5),
    );
    assert!(u.cross(v).y < 0.0);
    let (a, b, cc, d) = (c, c + u, c + u + v, c + v);
    let uv = [Vec2::ZERO, Vec2::new(1.0, 0.0), Vec2::ONE, Vec2::new(0.0, 1.0)];
    for (tri, tuv) in [([a, b, cc], [uv[0], uv[1], uv[2]]), ([a, cc, d], [uv[0], uv[2], uv[3]])] {
        s.triangles.push(Triangle {
            v: tri,
            normals: None,
            uv: Some(tuv),
            tangents: None,
            material: 1,
        });
    }
    let level = [65535u16, 16000, 0];
    s.textures.push(Texture {
        name: "pattern".into(),
        width: 4,
        height: 4,
        wrap: [Wrap::Repeat; 2],
        texels: (0..16)
            .map(|k| {
                let l = level[(k % 4 + k / 4) % 3];
                [l, l / 2, 65535 - l]
            })
            .collect(),
        alpha: Vec::new(),
    });
    s.materials[1].emission = Vec3::splat(4.0);
    s.materials[1].maps.emission = Some(TextureRef {
        texture: 0,
        transform: UvTransform::khr([0.1, 0.3], 0.6, [1.3, 0.8]),
    });
    s
}

/// The floor under the panel of [`emissive_panel_scene`], whose emission
/// texture (a rotated and scaled 4 × 4 pattern of bright, dim and black
/// cells, repeating) varies across it. Next events, which sample the panel
/// uniformly by area and read the texture at the point sampled, BSDF
/// sampling, which reads it where the ray lands, and their MIS
/// combination agree pixel by pixel (`support::stats::strategies_agree`,
/// green channel) over the whole image and in each quarter of it. Power
/// (printed): a uniform difference of 2.8 % between two strategies over
/// the image fails with 99 % probability (asserted ≤ 4 %), 3–12 % within a
/// quarter (the far quarter is dimmest; asserted ≤ 15 %). Breaking next
/// events fails it: reading the untextured factor there (T = −26 over the
/// image), or the texture at the wrong point of each triangle (corners 1
/// and 2's barycentrics swapped: T = 3.1 over the image, which passes,
/// and 6.1 in one quarter, which fails).
#[test]
fn next_events_and_bsdf_sampling_agree_on_an_emissive_textured_panel() {
    let strategies = [Strategy::Mis, Strategy::LightOnly, Strategy::BsdfOnly];
    let spp = |s: Strategy| if s == Strategy::BsdfOnly { 16384 } else { 2048 };
    let run = |s: Strategy, n: u32, seed: u32| Run {
        stats: cpu_replicas(&PreparedScene::new(emissive_panel_scene(seed, n), AccelKind::Kd), 8, s),
        spp: n,
    };
    let mains: Vec<Run> = strategies.iter().map(|&s| run(s, spp(s), 3)).collect();
    let pilots: Vec<Run> = strategies.iter().map(|&s| run(s, spp(s) / 4, 11)).collect();
    let (mean, _) = mains[0].stats.image_mean();
    assert!(mean.y > 0.02, "the floor is lit: {mean}");
    // The strategies differ (the floor's light comes from the sampling
    // compared, not from emitters the camera sees, which every strategy
    // counts alike).
    assert!(mains[0].stats.mean != mains[1].stats.mean && mains[1].stats.mean != mains[2].stats.mean);
    let weights = pilot_weights(&pilots, &mains, 1);
    strategies_agree(&strategies, &mains, &weights, 1, 0.04);
    // And in each quarter of the image on its own: a next event reading
    // the texture at the wrong point moves light across the floor without
    // changing its total, which only a local comparison sees.
    for quarter in 0..4 {
        let (w, h) = (16, 12);
        let local: Vec<f64> = (weights.iter().enumerate())
            .map(|(i, &x)| {
                let (px, py) = (i % w, i / w);
                if (px >= w / 2) as usize + 2 * (py >= h / 2) as usize == quarter {
                    x
                } else {
                    0.0
                }
            })
            .collect();
        eprintln!("quarter {quarter}:");
        strategies_agree(&strategies, &mains, &local, 1, 0.15);
    }
}

/// The same panel on the GPU: next events there read the texture at the
/// sampled point as the CPU does.
#[test]
fn gpu_matches_cpu_on_the_emissive_textured_panel() {
    agree("emissive_textured_panel", emissive_panel_scene(0, 8), AccelKind::Kd);
}

/// A metallic-roughness or emissive image that cannot be read is a
/// warning naming the glTF file, the material, the slot and the image
/// file, and the factors are used; a texture transform that is not finite
/// is an error naming the file and the material.
#[test]
fn bad_maps_name_the_file() {
    let dir = temp_dir("bad");
    let mut d = model_json();
    d["images"][0]["uri"] = json!("missing_mr.png");
    d["images"][1]["uri"] = json!("missing_emissive.png");
    let p = dir.join("missing.gltf");
    std::fs::write(&p, d.to_string()).unwrap();
    let loaded = load_scene_or_model(&p).unwrap();
    let w = loaded.warnings.join("\n");
    for (slot, material, image, fallback) in [
        (
            "metallic-roughness",
            "metal-rough sphere",
            "missing_mr.png",
            "its metallicFactor and roughnessFactor are used instead",
        ),
        (
            "emissive",
            "emissive panel",
            "missing_emissive.png",
            "its emissiveFactor is used instead",
        ),
    ] {
        let want = format!("{}: the {slot} texture of material `{material}`", p.display());
        assert!(
            w.contains(&want) && w.contains(&dir.join(image).display().to_string()) && w.contains(fallback),
            "{w}"
        );
    }
    let s = &loaded.scene;
    assert!(
        s.materials
            .iter()
            .all(|m| m.maps.metal_rough.is_none() && m.maps.emission.is_none())
    );
    let mut d = model_json();
    d["materials"][2]["emissiveTexture"]["extensions"]["KHR_texture_transform"]["scale"] = json!([1e39, 1.0]);
    let p = dir.join("transform.gltf");
    std::fs::write(&p, d.to_string()).unwrap();
    let e = load_scene_or_model(&p)
        .expect_err("an infinite scale is refused")
        .to_string();
    assert!(
        e.contains(&p.display().to_string()) && e.contains("emissive panel") && e.contains("KHR_texture_transform"),
        "{e}"
    );
    // Finite entries, each within the bound, that take the panel's
    // coordinates (in [0, 1]) past it: refused too, not one texel.
    let mut d = model_json();
    d["materials"][2]["emissiveTexture"]["extensions"]["KHR_texture_transform"] =
        json!({"offset": [9.5e5, 0.0], "scale": [9.0e5, 1.0]});
    let p = dir.join("far.gltf");
    std::fs::write(&p, d.to_string()).unwrap();
    let Err(e) = load_scene_or_model(&p).map(|_| ()) else {
        panic!("coordinates past the bound are refused")
    };
    let e = e.to_string();
    assert!(
        e.contains(&p.display().to_string()) && e.contains("emissive panel") && e.contains("beyond ±1e6"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// glTF alpha is read (`tests/alpha.rs` renders it): alphaMode MASK with
/// its alphaCutoff (default 0.5) and BLEND, each with the baseColorFactor
/// alpha, without a warning; OPAQUE ignores alpha; a negative alphaCutoff,
/// outside the schema, is an error naming the file and the material; an
/// unknown alphaMode is the glTF parser's error naming the file.
#[test]
fn alpha_modes_are_read_and_bad_cutoffs_refused() {
    use kdray::scene::Alpha;
    let dir = temp_dir("alpha");
    let write = |name: &str, f: &dyn Fn(&mut Value)| {
        let mut d = model_json();
        f(&mut d);
        let p = dir.join(name);
        std::fs::write(&p, d.to_string()).unwrap();
        p
    };
    let factor = model_json()["materials"][0]["pbrMetallicRoughness"]["baseColorFactor"][3]
        .as_f64()
        .unwrap_or(1.0) as f32;
    for (mode, cutoff, want) in [
        ("MASK", Some(0.3), Alpha::Mask { factor, cutoff: 0.3 }),
        ("MASK", None, Alpha::Mask { factor, cutoff: 0.5 }),
        ("BLEND", None, Alpha::Blend { factor }),
        ("OPAQUE", Some(0.3), Alpha::Opaque),
    ] {
        let p = write("mode.gltf", &|d| {
            d["materials"][0]["alphaMode"] = json!(mode);
            if let Some(c) = cutoff {
                d["materials"][0]["alphaCutoff"] = json!(c);
            }
        });
        let loaded = load_scene_or_model(&p).unwrap();
        assert!(loaded.warnings.is_empty(), "{mode}: {:?}", loaded.warnings);
        let m = loaded
            .scene
            .materials
            .iter()
            .find(|m| m.name == "metal-rough sphere")
            .unwrap();
        assert_eq!(m.maps.alpha, want, "{mode} {cutoff:?}");
    }
    let p = write("opaque.gltf", &|d| d["materials"][0]["alphaMode"] = json!("OPAQUE"));
    assert!(load_scene_or_model(&p).unwrap().warnings.is_empty());
    let p = write("negative.gltf", &|d| {
        d["materials"][0]["alphaMode"] = json!("MASK");
        d["materials"][0]["alphaCutoff"] = json!(-0.25);
    });
    let e = load_scene_or_model(&p)
        .expect_err("a negative cutoff is refused")
        .to_string();
    assert!(
        e.contains(&p.display().to_string()) && e.contains("metal-rough sphere") && e.contains("alphaCutoff -0.25"),
        "{e}"
    );
    let p = write("unknown.gltf", &|d| d["materials"][0]["alphaMode"] = json!("CUTOUT"));
    let e = load_scene_or_model(&p)
        .expect_err("an unknown mode is refused")
        .to_string();
    assert!(e.contains(&p.display().to_string()) && e.contains("alphaMode"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A glTF extension kdray does not read (clearcoat here) is one warning
/// naming the file and the extension; the ones it reads are not warned.
#[test]
fn unread_extensions_are_warned() {
    let dir = temp_dir("unread");
    let mut d = model_json();
    d["extensionsUsed"]
        .as_array_mut()
        .unwrap()
        .extend([json!("KHR_materials_clearcoat"), json!("KHR_materials_sheen")]);
    d["materials"][0]["extensions"] = json!({"KHR_materials_clearcoat": {"clearcoatFactor": 1.0}});
    let p = dir.join("clearcoat.gltf");
    std::fs::write(&p, d.to_string()).unwrap();
    let w = load_scene_or_model(&p).unwrap().warnings;
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].contains(&p.display().to_string())
            && w[0].contains("extensions KHR_materials_clearcoat, KHR_materials_sheen not read"),
        "{w:?}"
    );
    let plain = dir.join("plain.gltf");
    std::fs::write(&plain, model_json().to_string()).unwrap();
    assert!(load_scene_or_model(&plain).unwrap().warnings.is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}
