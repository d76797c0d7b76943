//! Fuzzing entry points: arbitrary bytes in, no panic out.
//!
//! Each function feeds `data` to one input path of the library the way the
//! CLI would and then checks the invariants the renderers rely on. A panic
//! (or a hang) is a bug; an `Err` from a loader is the expected outcome for
//! most inputs. The same functions are driven by the `cargo fuzz` targets in
//! `fuzz/` (libFuzzer, nightly) and by the stable mutation fuzzer in
//! `tests/fuzz_stable.rs`, and the crash inputs found so far live in
//! `tests/bad_input/` as regression tests.

use crate::kdtree::{BuildOptions, BuildPrim, KdTree};
use crate::math::{Ray, Vec3};
use crate::render::{AccelKind, PreparedScene};
use crate::scene::{self, Bsdf, LoadedScene, Material, ObjOptions, Scene, Triangle};
use std::path::Path;

/// Scenes with more primitives than this are loaded and checked but not
/// built into a k-d tree (keeps one fuzz input well under a second).
const MAX_BUILD_PRIMS: usize = 4096;

/// A directory that does not exist: fuzzed scene and OBJ text is "located"
/// there, so relative mesh and MTL paths in it resolve to nothing.
const FUZZ_DIR: &str = "/nonexistent-kdray-fuzz";

/// The TOML scene parser on `data` (lossily decoded as UTF-8). A scene that
/// loads must have a usable camera and finite geometry, and its k-d tree
/// must validate.
pub fn fuzz_scene_toml(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let file = Path::new(FUZZ_DIR).join("fuzz.toml");
    if let Ok(loaded) = scene::parse_scene_str(&text, &file) {
        check_loaded(&loaded);
    }
}

/// The OBJ and MTL parsers. `data` is split at the first line `#MTL` into
/// OBJ text and MTL text (without such a line both are the whole input);
/// the first byte picks smooth or flat shading. A model that loads must be
/// finite and framed by a valid automatic scene.
pub fn fuzz_obj_mtl(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let (obj, mtl) = match text.find("\n#MTL\n") {
        Some(i) => (&text[..i], &text[i + 6..]),
        None => (&text[..], &text[..]),
    };
    let dir = Path::new(FUZZ_DIR);
    if let Ok((materials, _)) = scene::parse_mtl_str(mtl, &dir.join("fuzz.mtl")) {
        for m in &materials {
            assert!(!m.name.is_empty(), "empty MTL material name");
            check_bsdf(&m.bsdf);
            let e = m.emission;
            assert!(e.is_finite() && e.min_element() >= 0.0, "MTL emission {e}");
        }
    }
    let opts = ObjOptions {
        smooth: data.first().is_some_and(|b| b & 1 == 1),
        materials: true,
    };
    if let Ok(model) = scene::parse_obj_str(obj, &dir.join("fuzz.obj"), &opts) {
        check_model(model);
    }
}

/// The PLY reader on `data` (ASCII or binary); the first byte picks smooth
/// or flat shading. A model that loads must be finite and framed by a
/// valid automatic scene.
pub fn fuzz_ply(data: &[u8]) {
    let opts = mesh_opts(data);
    if let Ok(model) = scene::parse_ply_bytes(data, &Path::new(FUZZ_DIR).join("fuzz.ply"), &opts) {
        check_model(model);
    }
}

/// The STL reader on `data` (ASCII or binary), as [`fuzz_ply`].
pub fn fuzz_stl(data: &[u8]) {
    let opts = mesh_opts(data);
    if let Ok(model) = scene::parse_stl_bytes(data, &Path::new(FUZZ_DIR).join("fuzz.stl"), &opts) {
        check_model(model);
    }
}

/// The OFF reader on `data` (lossily decoded as UTF-8), as [`fuzz_ply`].
pub fn fuzz_off(data: &[u8]) {
    let opts = mesh_opts(data);
    let text = String::from_utf8_lossy(data);
    if let Ok(model) = scene::parse_off_str(&text, &Path::new(FUZZ_DIR).join("fuzz.off"), &opts) {
        check_model(model);
    }
}

/// The texture decoder (PNG, JPEG, OpenEXR by content) and the bilinear
/// lookup: a texture that decodes must have as many texels as its size
/// says, and every lookup (at coordinates from the input's last bytes,
/// every wrap mode) must be a colour in [0, 1]; its alpha channel, if
/// kept, has one value per texel and every alpha lookup is in [0, 1].
pub fn fuzz_texture(data: &[u8]) {
    use scene::{Texture, Wrap};
    let Ok((t, _)) = Texture::from_bytes("fuzz", data, [Wrap::Repeat, Wrap::Mirror]) else {
        return;
    };
    assert_eq!(t.texels.len(), t.width as usize * t.height as usize);
    assert!(t.alpha.is_empty() || t.alpha.len() == t.texels.len());
    let tail: Vec<f32> = data
        .rchunks(4)
        .take(8)
        .map(|c| {
            let mut b = [0u8; 4];
            b[..c.len()].copy_from_slice(c);
            f32::from_le_bytes(b).clamp(-scene::MAX_TEXCOORD, scene::MAX_TEXCOORD)
        })
        .collect();
    for wrap in [Wrap::Repeat, Wrap::Clamp, Wrap::Mirror] {
        let t = Texture {
            wrap: [wrap, Wrap::Repeat],
            ..t.clone()
        };
        for uv in tail.chunks_exact(2) {
            let c = t.sample(crate::math::Vec2::new(uv[0], uv[1]));
            assert!(
                c.is_finite() && c.min_element() >= 0.0 && c.max_element() <= 1.0,
                "{c} at {uv:?}"
            );
        }
        for uv in tail.chunks_exact(2) {
            let a = t.sample_alpha(crate::math::Vec2::new(uv[0], uv[1]));
            assert!((0.0..=1.0).contains(&a), "alpha {a} at {uv:?}");
        }
    }
}

fn mesh_opts(data: &[u8]) -> ObjOptions {
    ObjOptions {
        smooth: data.last().is_some_and(|b| b & 1 == 1),
        materials: true,
    }
}

/// The invariants of a model from any mesh reader, then of its framed
/// scene.
fn check_model(model: scene::ObjModel) {
    assert!(!model.triangles.is_empty(), "a model loaded without triangles");
    for m in &model.materials {
        check_material(m, model.textures.len());
    }
    for t in &model.triangles {
        assert!(
            (t.material as usize) < model.materials.len(),
            "material index out of range"
        );
        if let Some(n) = t.normals {
            assert!(
                n.iter().all(|n| n.is_finite() && (n.length() - 1.0).abs() < 1e-3),
                "{n:?}"
            );
        }
    }
    check_loaded(&scene::frame_model(model));
}

/// The glTF reader on `data` as a `.gltf` (JSON) or `.glb` file, with
/// buffers from the GLB chunk or data URIs only (no file is read). A model
/// that loads must be finite with valid material indices, its camera and
/// lights finite, and its automatic scene valid.
pub fn fuzz_gltf(data: &[u8]) {
    let file = Path::new(FUZZ_DIR).join("fuzz.gltf");
    // Smooth shading and the materials (or a scene's override) from two
    // bits of the input.
    let opts = ObjOptions {
        smooth: data.len().is_multiple_of(2),
        materials: data.last().is_none_or(|b| b & 1 == 0),
    };
    if let Ok(g) = scene::parse_gltf_bytes(data, &file, None, &opts) {
        let m = &g.model;
        assert!(!m.triangles.is_empty(), "a glTF model loaded without triangles");
        for t in &m.triangles {
            assert!((t.material as usize) < m.materials.len(), "material index out of range");
        }
        for mat in &m.materials {
            check_material(mat, m.textures.len());
        }
        if let Some(c) = &g.camera {
            assert!(c.eye.is_finite() && c.look_at.is_finite() && c.up.is_finite(), "{c:?}");
        }
        check_loaded(&scene::frame_gltf(g, scene::UpAxis::PosY));
    }
}

/// The k-d tree builder on arbitrary primitives. `data` is read as a list of
/// records: a tag byte, then 9 (triangle) or 4 (sphere) coordinates, each a
/// signed byte on a coarse grid (many coplanar and degenerate cases) or, with
/// tag bit 1, a raw little-endian `f32` (NaN, infinities, huge values). The
/// tree must validate and ray queries through it must not panic.
pub fn fuzz_kdtree_build(data: &[u8]) {
    let prims = decode_prims(data);
    let tree = KdTree::build(&prims, &BuildOptions::default());
    if let Err(e) = tree.validate(&prims) {
        panic!("k-d tree of {} primitives does not validate: {e}", prims.len());
    }
    crate::gpu::arrays::check_tree(&tree, prims.len())
        .unwrap_or_else(|e| panic!("k-d tree fails the GPU layout check: {e}"));
    // Ray queries through the renderer's scene query, on the finite
    // primitives (the loaders never produce others).
    let mut scene = empty_scene();
    for p in prims.iter().filter(|p| crate::kdtree::clip::prim_is_finite(p)) {
        match *p {
            BuildPrim::Triangle(v) => scene.triangles.push(Triangle {
                v,
                normals: None,
                uv: None,
                tangents: None,
                material: 0,
            }),
            BuildPrim::Sphere { center, radius } if radius > 0.0 => scene.spheres.push(scene::Sphere {
                center,
                radius,
                material: 0,
            }),
            BuildPrim::Sphere { .. } => {}
        }
    }
    let prepared = PreparedScene::new(scene, AccelKind::Kd);
    shoot_rays(&prepared);
}

/// Decodes [`fuzz_kdtree_build`]'s records.
fn decode_prims(data: &[u8]) -> Vec<BuildPrim> {
    let mut prims = Vec::new();
    let mut rest = data;
    while let Some((&tag, tail)) = rest.split_first() {
        let raw = tag & 2 != 0;
        let n = if tag & 1 == 0 { 9 } else { 4 };
        let width = if raw { 4 } else { 1 };
        if tail.len() < n * width || prims.len() >= MAX_BUILD_PRIMS {
            break;
        }
        let c: Vec<f32> = (0..n)
            .map(|k| {
                let b = &tail[k * width..(k + 1) * width];
                if raw {
                    f32::from_le_bytes([b[0], b[1], b[2], b[3]])
                } else {
                    b[0] as i8 as f32 * 0.25
                }
            })
            .collect();
        rest = &tail[n * width..];
        prims.push(if n == 9 {
            BuildPrim::Triangle([
                Vec3::new(c[0], c[1], c[2]),
                Vec3::new(c[3], c[4], c[5]),
                Vec3::new(c[6], c[7], c[8]),
            ])
        } else {
            BuildPrim::Sphere {
                center: Vec3::new(c[0], c[1], c[2]),
                radius: c[3],
            }
        });
    }
    prims
}

fn empty_scene() -> Scene {
    Scene {
        camera: scene::Camera {
            eye: Vec3::new(0.0, 0.0, 5.0),
            look_at: Vec3::ZERO,
            up: Vec3::Y,
            vfov_deg: 40.0,
        },
        settings: scene::RenderSettings::default(),
        materials: vec![Material::default_grey()],
        lights: Vec::new(),
        triangles: Vec::new(),
        spheres: Vec::new(),
        textures: Vec::new(),
        environment: None,
    }
}

/// The invariants of a loaded scene: what the renderers assume without
/// checking.
fn check_loaded(loaded: &LoadedScene) {
    let s = &loaded.scene;
    let st = &s.settings;
    assert!(st.width >= 1 && st.height >= 1 && st.spp >= 1 && st.max_depth >= 1);
    for m in &s.materials {
        check_material(m, s.textures.len());
    }
    let frame = s.camera.frame(st.width, st.height);
    for v in [frame.eye, frame.forward, frame.right, frame.up] {
        assert!(v.is_finite(), "camera frame is not finite: {frame:?}");
    }
    assert!(frame.tan_half_h.is_finite() && frame.tan_half_h > 0.0);
    for t in &s.triangles {
        assert!(t.v.iter().all(|p| p.is_finite()), "non-finite triangle {t:?}");
        assert!((t.material as usize) < s.materials.len(), "material index out of range");
    }
    for sp in &s.spheres {
        assert!(sp.center.is_finite() && sp.radius.is_finite() && sp.radius > 0.0);
        assert!(
            (sp.material as usize) < s.materials.len(),
            "material index out of range"
        );
    }
    if s.primitive_count() <= MAX_BUILD_PRIMS {
        let prims = crate::render::build_prims(s);
        let prepared = PreparedScene::new(s.clone(), AccelKind::Kd);
        if let Some(tree) = &prepared.tree {
            tree.validate(&prims)
                .unwrap_or_else(|e| panic!("k-d tree does not validate: {e}"));
        }
        shoot_rays(&prepared);
    }
}

/// A material row: its BSDF, a finite non-negative emission, a texture
/// index within the `textures` textures.
fn check_material(m: &Material, textures: usize) {
    check_bsdf(&m.bsdf);
    let e = m.emission;
    assert!(
        e.is_finite() && e.min_element() >= 0.0,
        "material `{}` emission {e}",
        m.name
    );
    assert!(
        m.texture.is_none_or(|t| (t as usize) < textures),
        "texture index out of range"
    );
    for r in [m.maps.metal_rough, m.maps.emission].into_iter().flatten() {
        assert!((r.texture as usize) < textures, "texture index out of range");
    }
    for x in [m.maps.base_transform].into_iter().chain(
        [m.maps.metal_rough, m.maps.emission]
            .into_iter()
            .flatten()
            .map(|r| r.transform),
    ) {
        assert!(x.is_finite(), "texture transform {x:?}");
    }
}

fn check_bsdf(m: &Bsdf) {
    let unit = |c: Vec3| c.is_finite() && c.min_element() >= 0.0 && c.max_element() <= 1.0;
    let ok = match *m {
        Bsdf::Diffuse { albedo } => unit(albedo),
        Bsdf::Glossy {
            albedo,
            specular,
            exponent,
        } => unit(albedo) && unit(specular) && exponent.is_finite() && exponent >= 0.0,
        Bsdf::Metal {
            reflectance, roughness, ..
        } => unit(reflectance) && (0.0..=1.0).contains(&roughness),
        Bsdf::Glass { ior, tint, roughness } => {
            ior.is_finite() && ior > 0.0 && unit(tint) && (0.0..=1.0).contains(&roughness)
        }
        Bsdf::Pbr {
            base_color,
            metallic,
            roughness,
            ior,
            transmission,
            ..
        } => {
            unit(base_color)
                && (0.0..=1.0).contains(&metallic)
                && (0.0..=1.0).contains(&roughness)
                && ior.is_finite()
                && ior >= 1.0
                && (0.0..=1.0).contains(&transmission)
        }
    };
    assert!(ok, "invalid material {m:?}");
}

/// A few rays from the camera and along the axes through the scene bounds:
/// hits must be at positive finite distances.
fn shoot_rays(prepared: &PreparedScene) {
    let query = crate::cpu::SceneQuery::new(prepared);
    let b = prepared.scene.bounds();
    let center = if b.min.is_finite() && b.max.is_finite() {
        (b.min + b.max) * 0.5
    } else {
        Vec3::ZERO
    };
    let eye = prepared.scene.camera.eye;
    let mut rays = vec![Ray::new(eye, (center - eye).normalize_or(Vec3::Z))];
    for d in [Vec3::X, Vec3::Y, Vec3::Z, Vec3::NEG_X, Vec3::NEG_Y, Vec3::NEG_Z] {
        rays.push(Ray::new(center, d));
        rays.push(Ray::new(center - 1e3 * d, d));
    }
    for r in &rays {
        if !r.origin.is_finite() {
            continue;
        }
        if let Some(hit) = query.intersect(r, f32::MAX) {
            assert!(hit.t.is_finite() && hit.t > 0.0, "hit at t = {}", hit.t);
        }
        let _ = query.occluded(r, 1e6);
    }
}
