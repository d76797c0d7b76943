//! Tangent-space normal maps (issue 31: glTF `normalTexture`, tangents from
//! `TANGENT` or MikkTSpace), on both backends: the closed form (a plane
//! with a constant-tilt map lights as a plane whose normal is tilted),
//! GPU == CPU on `tests/data/gltf/normal_mapped.gltf` (written by
//! `scripts/make_pbr_test_models.py`), MikkTSpace's tangents against the
//! file's, the feature flag, and bad input.

mod support;

use kdray::gpu::FeatureSet;
use kdray::math::{Vec2, Vec3};
use kdray::render::AccelKind;
use kdray::scene::{
    Bsdf, Integrator, Light, NormalMap, Scene, Texture, TextureRef, Triangle, UvTransform, Wrap, load_scene_or_model,
};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use support::common::{camera, scene, settings};
use support::gpu_scenes::{agree, agreement, cpu_image as cpu, gpu_image as gpu};

fn model_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gltf/normal_mapped.gltf")
}

fn model_json() -> Value {
    serde_json::from_str(&std::fs::read_to_string(model_path()).unwrap()).unwrap()
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("kdray-normal-maps-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Loads `doc` written as `name` in `dir`; its warnings too.
fn load_with_warnings(dir: &Path, name: &str, doc: &Value) -> (Scene, Vec<String>) {
    let p = dir.join(name);
    std::fs::write(&p, doc.to_string()).unwrap();
    let loaded = load_scene_or_model(&p).unwrap_or_else(|e| panic!("{e}"));
    (loaded.scene, loaded.warnings)
}

fn load(dir: &Path, name: &str, doc: &Value, (w, h, spp): (u32, u32, u32), integrator: Integrator) -> Scene {
    let (mut s, warnings) = load_with_warnings(dir, name, doc);
    assert!(warnings.is_empty(), "{name}: {warnings:?}");
    s.settings.width = w;
    s.settings.height = h;
    s.settings.spp = spp;
    s.settings.max_depth = 2;
    s.settings.integrator = integrator;
    s
}

/// Standard base64 (RFC 4648, padded) of `b`, for a data URI.
fn base64(b: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in b.chunks(3) {
        let n = (c[0] as u32) << 16 | (*c.get(1).unwrap_or(&0) as u32) << 8 | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            s.push(if k <= c.len() {
                A[(n >> (18 - 6 * k) & 63) as usize] as char
            } else {
                '='
            });
        }
    }
    s
}

const ALBEDO: f32 = 0.8;
const INTENSITY: f32 = 50.0;

/// The light's position: distance 10 from the origin along `l`.
fn light_dir() -> Vec3 {
    Vec3::new(0.9, 0.6, 1.0).normalize()
}

/// A diffuse square `[-1, 1]²` in z = 0 facing the camera on +z, under a
/// point light 10 away along [`light_dir`]: with a normal map `map` (one
/// texel, 16-bit linear, and its scale; tangent +x, handedness `w`), or
/// with every shading normal `tilted` and no map.
fn plane(map: Option<([u16; 3], f32, f32)>, tilted: Option<Vec3>) -> Scene {
    let mut s = scene(
        camera(Vec3::new(0.0, 0.0, 4.0), Vec3::ZERO, Vec3::Y, 20.0),
        settings(15, 15, 4),
        vec![Bsdf::Diffuse {
            albedo: Vec3::splat(ALBEDO),
        }],
    );
    s.lights.push(Light::Point {
        position: 10.0 * light_dir(),
        intensity: Vec3::splat(INTENSITY),
    });
    let p = [
        Vec3::new(-1.0, -1.0, 0.0),
        Vec3::new(1.0, -1.0, 0.0),
        Vec3::new(1.0, 1.0, 0.0),
        Vec3::new(-1.0, 1.0, 0.0),
    ];
    // Image convention: v down, (0, 0) at the top-left corner.
    let uv = p.map(|q| Vec2::new((q.x + 1.0) * 0.5, (1.0 - q.y) * 0.5));
    let w = map.map_or(1.0, |m| m.2);
    for [a, b, c] in [[0, 1, 2], [0, 2, 3]] {
        s.triangles.push(Triangle {
            v: [p[a], p[b], p[c]],
            normals: Some([tilted.unwrap_or(Vec3::Z); 3]),
            uv: Some([uv[a], uv[b], uv[c]]),
            tangents: map.map(|_| [glam::Vec4::new(1.0, 0.0, 0.0, w); 3]),
            material: 0,
        });
    }
    if let Some((texel, scale, _)) = map {
        s.textures.push(Texture {
            name: "tilt".into(),
            width: 1,
            height: 1,
            wrap: [Wrap::Repeat; 2],
            texels: vec![texel],
            alpha: Vec::new(),
        });
        s.materials[0].maps.normal = Some(NormalMap {
            texture: TextureRef {
                texture: 0,
                transform: UvTransform::IDENTITY,
            },
            scale,
        });
    }
    s
}

/// The 16-bit texel encoding tangent-space `n` (0.5 + 0.5 n).
fn encode(n: Vec3) -> [u16; 3] {
    n.to_array().map(|c| ((0.5 + 0.5 * c as f64) * 65535.0).round() as u16)
}

/// A constant-tilt normal map lights the plane as a plane whose normal is
/// tilted: a texel encoding the tangent-space normal (sin θ, 0, cos θ)
/// (red: along the tangent +x), (0, sin θ, cos θ) (green: along the
/// bitangent n × t = +y; with handedness −1 along −y), and the first with
/// scale 0.5 (x and y halved before normalizing). Each renders (CPU and
/// GPU) as the unmapped plane with every shading normal the tilted one,
/// and its centre pixel is the closed form ρ/π · I · cos(n, l) / r² of a
/// Lambertian point at the origin lit from 10 away.
///
/// Tolerances: the texel is 16-bit, so the map's normal is the tilted one
/// to ~1e-5 (cosines to ~2e-5 relative); the images agree to 1e-4. The
/// centre pixel (15 × 15 pixels over 20°: a pixel is ~0.025 wide, at most
/// 0.02 from the origin with the camera's jitter) sees points up to 0.02
/// away from the origin, which changes cos / r² by at most ~0.3 %: 1 %.
/// Ignoring `scale`, or swapping tangent and bitangent, fails these.
#[test]
fn a_constant_tilt_map_lights_like_a_tilted_plane() {
    let th = 35f32.to_radians();
    let (s, c) = th.sin_cos();
    let half = Vec3::new(0.5 * s, 0.0, c).normalize();
    for (name, ts, scale, w, world) in [
        ("red tilt", Vec3::new(s, 0.0, c), 1.0, 1.0, Vec3::new(s, 0.0, c)),
        ("green tilt", Vec3::new(0.0, s, c), 1.0, 1.0, Vec3::new(0.0, s, c)),
        (
            "green tilt, w = -1",
            Vec3::new(0.0, s, c),
            1.0,
            -1.0,
            Vec3::new(0.0, -s, c),
        ),
        ("red tilt, scale 0.5", Vec3::new(s, 0.0, c), 0.5, 1.0, half),
    ] {
        let mapped = plane(Some((encode(ts), scale, w)), None);
        let tilted = plane(None, Some(world));
        assert!(FeatureSet::of_scene(&mapped).normal_maps && !FeatureSet::of_scene(&tilted).normal_maps);
        let (cm, ct) = (cpu(&mapped), cpu(&tilted));
        let centre = cm.pixels[(7 * cm.width + 7) as usize];
        let want = ALBEDO / std::f32::consts::PI * INTENSITY * world.dot(light_dir()) / 100.0;
        let rel = ((centre.x - want) / want).abs();
        assert!(
            rel < 0.01,
            "{name}: centre {centre}, closed form {want} (rel {rel:.2e})"
        );
        for (i, (a, b)) in cm.pixels.iter().zip(&ct.pixels).enumerate() {
            assert!(
                (*a - *b).abs().max_element() <= 1e-4 * b.max_element().max(1e-3),
                "{name}: pixel {i}: mapped {a} vs tilted {b}"
            );
        }
        // The untilted plane differs (the map does something).
        let flat = cpu(&plane(None, None));
        let cf = flat.pixels[(7 * flat.width + 7) as usize];
        assert!((cf.x - centre.x).abs() > 0.02 * want, "{name}: {cf} vs {centre}");
        let g = gpu(&mapped);
        agreement(&g, &cm).check(&format!("constant tilt map, {name} (GPU vs CPU)"));
    }
}

/// The normal-mapped model on both backends: a brick panel with its
/// TANGENT and a sphere with MikkTSpace's tangents, a transformed map and
/// scale 1.5; path (direct and one bounce) and Whitted.
#[test]
fn gpu_matches_cpu_on_the_normal_mapped_model() {
    let dir = temp_dir("agree");
    for integrator in [Integrator::Path, Integrator::Whitted] {
        let s = load(&dir, "model.gltf", &model_json(), (48, 48, 4), integrator);
        assert!(FeatureSet::of_scene(&s).normal_maps);
        agree(&format!("normal_mapped_{}", integrator.name()), s, AccelKind::Kd);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The panel's TANGENT, (1, 0, 0, 1), is what MikkTSpace generates for its
/// layout (u along +x, v down the image): without the attribute the model
/// renders the same (tangents equal to ~1e-7: images to 1e-5). With the
/// handedness −1 it renders differently (the bevels above and below the
/// bricks trade light), so the comparison can fail.
#[test]
fn mikktspace_tangents_equal_the_files() {
    let dir = temp_dir("mikk");
    let size = (40, 40, 2);
    let with = load(&dir, "with.gltf", &model_json(), size, Integrator::Whitted);
    let mut doc = model_json();
    let attrs = doc["meshes"][0]["primitives"][0]["attributes"].as_object_mut().unwrap();
    let tangent = attrs.remove("TANGENT").unwrap();
    let without = load(&dir, "without.gltf", &doc, size, Integrator::Whitted);
    let (a, b) = (cpu(&with), cpu(&without));
    assert!(a.mean().max_element() > 0.01, "the scene is lit");
    for (x, y) in a.pixels.iter().zip(&b.pixels) {
        assert!(
            (*x - *y).abs().max_element() <= 1e-5 * y.max_element().max(1e-2),
            "file's {x} vs MikkTSpace's {y}"
        );
    }
    // The TANGENT accessor's data, handedness flipped: a new buffer view of
    // four (1, 0, 0, -1).
    let mut doc = model_json();
    let bytes: Vec<u8> = (0..4)
        .flat_map(|_| [1f32, 0.0, 0.0, -1.0])
        .flat_map(f32::to_le_bytes)
        .collect();
    let uri = format!("data:application/octet-stream;base64,{}", base64(&bytes));
    let nb = doc["buffers"].as_array().unwrap().len();
    doc["buffers"]
        .as_array_mut()
        .unwrap()
        .push(json!({"byteLength": 64, "uri": uri}));
    let nv = doc["bufferViews"].as_array().unwrap().len();
    doc["bufferViews"]
        .as_array_mut()
        .unwrap()
        .push(json!({"buffer": nb, "byteOffset": 0, "byteLength": 64}));
    let acc = tangent.as_u64().unwrap() as usize;
    doc["accessors"][acc]["bufferView"] = json!(nv);
    doc["accessors"][acc].as_object_mut().unwrap().remove("byteOffset");
    let flipped = load(&dir, "flipped.gltf", &doc, size, Integrator::Whitted);
    let c = cpu(&flipped);
    let differ = a
        .pixels
        .iter()
        .zip(&c.pixels)
        .filter(|(x, y)| (**x - **y).abs().max_element() > 0.01 * y.max_element().max(1e-2))
        .count();
    assert!(differ > 20, "flipping the handedness changed only {differ} pixels");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A scene without normal maps leaves the feature off (and its kernel
/// without the code); the textured model of the other maps too.
#[test]
fn only_normal_mapped_scenes_pay_for_them() {
    let textured = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gltf/pbr_textured.gltf");
    let s = load_scene_or_model(&textured).unwrap().scene;
    assert!(!FeatureSet::of_scene(&s).normal_maps && FeatureSet::of_scene(&s).textures);
    assert!(s.triangles.iter().all(|t| t.tangents.is_none()));
    let m = load_scene_or_model(&model_path()).unwrap().scene;
    assert!(FeatureSet::of_scene(&m).normal_maps);
    // Tangents only on the normal-mapped triangles (all of this model's).
    assert!(m.triangles.iter().filter(|t| t.tangents.is_some()).count() > 100);
    assert!(
        m.triangles
            .iter()
            .filter(|t| t.tangents.is_some())
            .all(|t| t.normals.is_some() && t.uv.is_some())
    );
}

/// Bad input, each a warning naming the file: a normal map of one channel
/// (grey: a height map given as a normal map) is ignored, as is a normal
/// map on a primitive without texture coordinates.
#[test]
fn bad_normal_maps_are_warned_and_ignored() {
    let dir = temp_dir("bad");
    image::GrayImage::from_raw(2, 2, vec![10, 200, 30, 90])
        .unwrap()
        .save(dir.join("grey.png"))
        .unwrap();
    let mut doc = model_json();
    doc["images"][0]["uri"] = json!("grey.png");
    let (s, warnings) = load_with_warnings(&dir, "grey.gltf", &doc);
    let w = warnings.join("\n");
    assert!(
        w.contains("grey.gltf") && w.contains("normal texture") && w.contains("three channels"),
        "{w}"
    );
    assert!(!FeatureSet::of_scene(&s).normal_maps, "the map is ignored");

    let mut doc = model_json();
    let attrs = doc["meshes"][0]["primitives"][0]["attributes"].as_object_mut().unwrap();
    attrs.remove("TEXCOORD_0");
    let (s, warnings) = load_with_warnings(&dir, "nouv.gltf", &doc);
    let w = warnings.join("\n");
    assert!(
        w.contains("nouv.gltf") && w.contains("normalTexture") && w.contains("TEXCOORD"),
        "{w}"
    );
    // The panel's triangles have no tangents; the sphere keeps its map.
    assert_eq!(s.triangles.iter().filter(|t| t.uv.is_none()).count(), 2);
    assert!(
        s.triangles
            .iter()
            .filter(|t| t.uv.is_none())
            .all(|t| t.tangents.is_none())
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Standard base64 (RFC 4648, padded) decoded, for a data URI.
fn unbase64(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        _ => 63,
    } as u32;
    let mut out = Vec::new();
    for q in s.as_bytes().chunks(4) {
        let pad = q.iter().filter(|&&c| c == b'=').count();
        let n = q.iter().fold(0u32, |n, &c| n << 6 | if c == b'=' { 0 } else { val(c) });
        out.extend(&n.to_be_bytes()[1..4 - pad]);
    }
    out
}

/// Bad TANGENT values are an error naming the file, the primitive and the
/// vertex, checked on the file's values (a NaN x used to be normalized to
/// zero first and pass; a NaN w became +1): NaN x, NaN w, infinite y and
/// w = 0 at vertex 2 of the panel.
#[test]
fn bad_tangents_are_an_error_naming_the_vertex() {
    let dir = temp_dir("badtangent");
    let doc = model_json();
    let uri = doc["buffers"][0]["uri"].as_str().unwrap();
    let bytes = unbase64(uri.split_once(',').unwrap().1);
    assert_eq!(base64(&bytes), uri.split_once(',').unwrap().1, "decoder round trip");
    let acc = &doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["TANGENT"]
        .as_u64()
        .unwrap() as usize];
    let view = &doc["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
    let base = (view["byteOffset"].as_u64().unwrap_or(0) + acc["byteOffset"].as_u64().unwrap_or(0)) as usize;
    for (name, component, value) in [
        ("nan_x", 0, f32::NAN),
        ("nan_w", 3, f32::NAN),
        ("inf_y", 1, f32::INFINITY),
        ("zero_w", 3, 0.0),
    ] {
        let mut b = bytes.clone();
        let at = base + 2 * 16 + 4 * component;
        b[at..at + 4].copy_from_slice(&value.to_le_bytes());
        let mut d = doc.clone();
        d["buffers"][0]["uri"] = json!(format!("data:application/octet-stream;base64,{}", base64(&b)));
        let file = format!("{name}.gltf");
        let p = dir.join(&file);
        std::fs::write(&p, d.to_string()).unwrap();
        let e = match load_scene_or_model(&p) {
            Ok(_) => panic!("{name}: loaded"),
            Err(e) => format!("{e:#}"),
        };
        assert!(
            e.contains(&file) && e.contains("TANGENT of vertex 2") && e.contains("primitive"),
            "{name}: {e}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Back faces: the plane of [`a_constant_tilt_map_lights_like_a_tilted_plane`]
/// seen and lit from behind. The mapped shading normal flips to the
/// viewer's side as a whole (the frame (−t, −b, −n), glTF's rule for
/// double-sided materials), so the back renders as the back of the plane
/// with that tilted normal, and its centre pixel is the closed form with
/// the flipped normal −n_t (1 %, as there). Perturbing in the ray-side
/// frame instead (n flipped, t kept) fails it (centre 0.116 against 0.026).
#[test]
fn back_faces_flip_the_mapped_frame_as_a_whole() {
    let th = 35f32.to_radians();
    let (s, c) = th.sin_cos();
    let from_behind = |mut sc: Scene| {
        sc.camera = camera(Vec3::new(0.0, 0.0, -4.0), Vec3::ZERO, Vec3::Y, 20.0);
        let l = light_dir() * Vec3::new(1.0, 1.0, -1.0);
        sc.lights = vec![Light::Point {
            position: 10.0 * l,
            intensity: Vec3::splat(INTENSITY),
        }];
        (sc, l)
    };
    for (name, ts, world) in [
        ("red tilt", Vec3::new(s, 0.0, c), Vec3::new(s, 0.0, c)),
        ("green tilt", Vec3::new(0.0, s, c), Vec3::new(0.0, s, c)),
    ] {
        let (mapped, l) = from_behind(plane(Some((encode(ts), 1.0, 1.0)), None));
        let (tilted, _) = from_behind(plane(None, Some(world)));
        let (cm, ct) = (cpu(&mapped), cpu(&tilted));
        let centre = cm.pixels[(7 * cm.width + 7) as usize];
        let want = ALBEDO / std::f32::consts::PI * INTENSITY * (-world).dot(l) / 100.0;
        assert!(want > 0.0);
        let rel = ((centre.x - want) / want).abs();
        assert!(
            rel < 0.01,
            "{name}: centre {centre}, closed form {want} (rel {rel:.2e})"
        );
        for (i, (a, b)) in cm.pixels.iter().zip(&ct.pixels).enumerate() {
            assert!(
                (*a - *b).abs().max_element() <= 1e-4 * b.max_element().max(1e-3),
                "{name}: pixel {i}: mapped {a} vs tilted {b}"
            );
        }
        agreement(&gpu(&mapped), &cm).check(&format!("back face, {name} (GPU vs CPU)"));
    }
}

/// A grazing view below the perturbed normal: the camera 70° off the
/// plane's normal towards −x, the map tilted 35° towards +x (away from the
/// camera), so wo · p = cos 105° < 0 while wo is above the plane. The rule
/// (`normal_map::perturb`, `NORMAL_MAP_MIN_COS_WO`) keeps the unperturbed
/// normal: every pixel equals the unmapped plane's exactly (CPU) and the
/// centre pixel is the closed form ρ/π · I · cos(z, l) / r² of the flat
/// plane. Without the rule the centre pixel was 0.115 against 0.0864 (the
/// diffuse surface lit with the tilted normal from a view below its
/// horizon; a pbr surface's frame turns to −p there: black). Tolerance: the 4° view over 15 pixels
/// makes a pixel 0.019 wide at distance 4, stretched to 0.055 on the plane
/// by the 70° view; cos / r² changes by 3 · 0.6 / 10 ≈ 0.18 per unit of x,
/// so by < 1 % over the pixel: 2 %. GPU agrees with CPU.
#[test]
fn a_view_below_the_perturbed_normal_keeps_the_unperturbed_normal() {
    let th = 35f32.to_radians();
    let a = 70f32.to_radians();
    let eye = 4.0 * Vec3::new(-a.sin(), 0.0, a.cos());
    let grazing = |mut sc: Scene| {
        sc.camera = camera(eye, Vec3::ZERO, Vec3::Y, 4.0);
        sc
    };
    let ts = Vec3::new(th.sin(), 0.0, th.cos());
    let mapped = grazing(plane(Some((encode(ts), 1.0, 1.0)), None));
    let flat = grazing(plane(None, None));
    assert!(FeatureSet::of_scene(&mapped).normal_maps);
    let (cm, cf) = (cpu(&mapped), cpu(&flat));
    let centre = cm.pixels[(7 * cm.width + 7) as usize];
    let want = ALBEDO / std::f32::consts::PI * INTENSITY * Vec3::Z.dot(light_dir()) / 100.0;
    assert!(centre.is_finite() && centre.x > 0.0, "centre {centre}");
    let rel = ((centre.x - want) / want).abs();
    assert!(rel < 0.02, "centre {centre}, closed form {want} (rel {rel:.2e})");
    for (i, (a, b)) in cm.pixels.iter().zip(&cf.pixels).enumerate() {
        assert!(a.is_finite() && a == b, "pixel {i}: mapped {a} vs unmapped {b}");
    }
    // Seen from +x (towards the tilt) the map is kept: the test's scene
    // does exercise the map.
    let mut facing = mapped.clone();
    facing.camera = camera(eye * Vec3::new(-1.0, 1.0, 1.0), Vec3::ZERO, Vec3::Y, 4.0);
    let mut facing_flat = flat.clone();
    facing_flat.camera = facing.camera;
    let (kf, kff) = (cpu(&facing), cpu(&facing_flat));
    let (x, y) = (kf.pixels[112], kff.pixels[112]);
    assert!((x.x - y.x).abs() > 0.05 * y.x, "facing: mapped {x} vs flat {y}");
    agreement(&gpu(&mapped), &cm).check("grazing view below the perturbed normal (GPU vs CPU)");
}

/// A mirroring node transform (scale −1 in x) turns the frame's
/// handedness: the loader negates TANGENT's w with it. The mirrored panel,
/// lit by the mirrored light, renders as the mirror image of the panel
/// up to the camera samples' jitter, which is not mirrored and aliases the
/// 2-texel bevels (about two texels a pixel): the mean absolute difference
/// was 3.0 % of the mean at 8 spp and 1.6 % at 32 (falling as 1/√spp, so
/// noise), limit 4 %. Keeping w (the bevels above and below the bricks
/// trade light) measured 8.5 %.
#[test]
fn a_mirrored_node_mirrors_the_normal_map() {
    let dir = temp_dir("mirror");
    let mut doc = model_json();
    // The panel alone (no sphere), camera and light.
    doc["scenes"][0]["nodes"] = json!([0, 2, 3]);
    let plain = load(&dir, "plain.gltf", &doc, (64, 48, 32), Integrator::Whitted);
    doc["nodes"][0]["scale"] = json!([-1.0, 1.0, 1.0]);
    let x = doc["nodes"][3]["translation"][0].as_f64().unwrap();
    doc["nodes"][3]["translation"][0] = json!(-x);
    let mirrored = load(&dir, "mirrored.gltf", &doc, (64, 48, 32), Integrator::Whitted);
    let (a, b) = (cpu(&plain), cpu(&mirrored));
    let (w, h) = (a.width as usize, a.height as usize);
    let mut diff = 0.0f64;
    for y in 0..h {
        for x in 0..w {
            let p = a.pixels[y * w + x];
            let q = b.pixels[y * w + (w - 1 - x)];
            diff += (p - q).abs().element_sum() as f64 / 3.0;
        }
    }
    let mean = a.mean().element_sum() as f64 / 3.0;
    let rel = diff / (w * h) as f64 / mean;
    eprintln!("mirrored panel: mean |difference| {rel:.4} of the mean");
    assert!(rel < 0.04, "the mirrored panel is no mirror image: {rel:.4}");
    agreement(&gpu(&mirrored), &b).check("mirrored normal-mapped panel (GPU vs CPU)");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// MTL `norm`: an OBJ quad (z = 0, facing +z, `vt` with v up as OBJ has
/// it) with a one-colour 8-bit normal map renders as the same quad whose
/// `vn` is the map's decoded normal `normalize(2k/255 − 1)` (tangent +x,
/// bitangent +y for this layout, from MikkTSpace: OBJ has no tangents),
/// for a tilt along the red and along the green channel; without the map
/// it renders differently. Same framing and lights (the model is the
/// same; direct lighting only), so the images agree to rounding (1e-4).
/// MikkTSpace's handedness
/// reversed (no v flip) fails the green case.
#[test]
fn mtl_norm_is_a_tangent_space_normal_map() {
    let dir = temp_dir("mtl");
    let th = 35f32.to_radians();
    let (s, c) = th.sin_cos();
    for (name, n) in [("red", Vec3::new(s, 0.0, c)), ("green", Vec3::new(0.0, s, c))] {
        let k = n.to_array().map(|x| (255.0 * (0.5 + 0.5 * x)).round() as u8);
        image::RgbImage::from_raw(1, 1, k.to_vec())
            .unwrap()
            .save(dir.join("tilt.png"))
            .unwrap();
        let decoded = Vec3::from(k.map(|k| 2.0 * k as f32 / 255.0 - 1.0)).normalize();
        let obj = |vn: Vec3, mtl: &str| {
            format!(
                "mtllib {mtl}\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n\
                 vn {} {} {}\nusemtl m\nf 1/1/1 2/2/1 3/3/1 4/4/1\n",
                vn.x, vn.y, vn.z
            )
        };
        std::fs::write(dir.join("mapped.mtl"), "newmtl m\nKd 0.8 0.8 0.8\nnorm tilt.png\n").unwrap();
        std::fs::write(dir.join("plain.mtl"), "newmtl m\nKd 0.8 0.8 0.8\n").unwrap();
        std::fs::write(dir.join("mapped.obj"), obj(Vec3::Z, "mapped.mtl")).unwrap();
        std::fs::write(dir.join("tilted.obj"), obj(decoded, "plain.mtl")).unwrap();
        std::fs::write(dir.join("flat.obj"), obj(Vec3::Z, "plain.mtl")).unwrap();
        let render = |f: &str| {
            let loaded = load_scene_or_model(&dir.join(f)).unwrap_or_else(|e| panic!("{e}"));
            assert!(loaded.warnings.is_empty(), "{f}: {:?}", loaded.warnings);
            let mut sc = loaded.scene;
            sc.settings.width = 32;
            sc.settings.height = 24;
            sc.settings.spp = 2;
            // Primary rays only: rays from the framed ground reach the quad
            // at grazing angles where the view is below the mapped normal,
            // which `perturb` then leaves unperturbed while the tilted
            // smooth normal is kept (1 % apart at pixel 554 with the
            // default depth).
            sc.settings.max_depth = 1;
            (cpu(&sc), sc)
        };
        let ((a, sa), (b, _), (f, _)) = (render("mapped.obj"), render("tilted.obj"), render("flat.obj"));
        assert!(FeatureSet::of_scene(&sa).normal_maps, "{name}");
        for (i, (x, y)) in a.pixels.iter().zip(&b.pixels).enumerate() {
            assert!(
                (*x - *y).abs().max_element() <= 1e-4 * y.max_element().max(1e-2),
                "{name}: pixel {i}: mapped {x} vs tilted {y}"
            );
        }
        let differ = a
            .pixels
            .iter()
            .zip(&f.pixels)
            .filter(|(x, y)| (**x - **y).abs().max_element() > 1e-3)
            .count();
        assert!(differ > 50, "{name}: the map changed only {differ} pixels");
        agreement(&gpu(&sa), &a).check(&format!("MTL norm, {name} (GPU vs CPU)"));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// TOML `normal_map`: a quad (z = 0, facing the camera; the image as a
/// picture, bottom-left at `corner`, so the tangent is `edge_u` = +x and
/// the bitangent `edge_v` = +y, from MikkTSpace) with a one-colour 8-bit
/// map, under a point light 10 away: the centre pixel is the Lambert
/// closed form with the map's decoded normal (1 %, argued at
/// [`a_constant_tilt_map_lights_like_a_tilted_plane`]), for a red and a
/// green tilt; without the key it is the untilted value. GPU agrees.
#[test]
fn toml_normal_map_tilts_a_quad() {
    let dir = temp_dir("toml");
    let th = 35f32.to_radians();
    let (s, c) = th.sin_cos();
    let l = light_dir();
    for (name, n) in [("red", Vec3::new(s, 0.0, c)), ("green", Vec3::new(0.0, s, c))] {
        let k = n.to_array().map(|x| (255.0 * (0.5 + 0.5 * x)).round() as u8);
        image::RgbImage::from_raw(1, 1, k.to_vec())
            .unwrap()
            .save(dir.join("tilt.png"))
            .unwrap();
        let decoded = Vec3::from(k.map(|k| 2.0 * k as f32 / 255.0 - 1.0)).normalize();
        let scene = |key: &str| {
            format!(
                "[camera]\neye = [0, 0, 4]\nlook_at = [0, 0, 0]\nfov = 20\n[image]\nwidth = 15\nheight = 15\nspp = 4\n\
                 [[lights]]\ntype = \"point\"\nposition = [{}, {}, {}]\nintensity = {INTENSITY}\n\
                 [materials.m]\ntype = \"diffuse\"\nalbedo = {ALBEDO}\n{key}\n\
                 [[objects]]\ntype = \"quad\"\ncorner = [-1, -1, 0]\nedge_u = [2, 0, 0]\nedge_v = [0, 2, 0]\nmaterial = \"m\"\n",
                10.0 * l.x,
                10.0 * l.y,
                10.0 * l.z
            )
        };
        let render = |text: String| {
            let p = dir.join("scene.toml");
            std::fs::write(&p, text).unwrap();
            let loaded = load_scene_or_model(&p).unwrap_or_else(|e| panic!("{e}"));
            assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
            let img = cpu(&loaded.scene);
            (img.pixels[(7 * img.width + 7) as usize].x, img, loaded.scene)
        };
        let (mapped, img, sc) = render(scene("normal_map = \"tilt.png\""));
        assert!(FeatureSet::of_scene(&sc).normal_maps, "{name}");
        let (flat, _, _) = render(scene(""));
        let closed = |n: Vec3| ALBEDO / std::f32::consts::PI * INTENSITY * n.dot(l) / 100.0;
        let (want, want_flat) = (closed(decoded), closed(Vec3::Z));
        assert!(
            (mapped - want).abs() < 0.01 * want,
            "{name}: {mapped} vs closed form {want}"
        );
        assert!(
            (flat - want_flat).abs() < 0.01 * want_flat,
            "{name}: unmapped {flat} vs {want_flat}"
        );
        assert!((want - want_flat).abs() > 0.05 * want_flat);
        agreement(&gpu(&sc), &img).check(&format!("TOML normal_map, {name} (GPU vs CPU)"));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
