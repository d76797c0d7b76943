//! Image textures (MTL `map_Kd`, glTF base-colour textures) on the CPU:
//! what lands where and in which colour against values computed from the
//! files' bytes, the readers' options and coordinate sets, and every
//! problem a texture can have (a warning and the base colour, or an error
//! naming the file and line for bad coordinates). GPU == CPU on the same
//! files is in `tests/gpu_vs_cpu.rs`. Test files: `tests/data/textured/`,
//! written by `scripts/make_texture_test_files.py`.

mod support;
use support::common;

use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene};
use kdray::scene::{
    Bsdf, Light, ObjOptions, Scene, Wrap, load_mesh, load_scene_or_model, parse_mtl_str, parse_scene_str,
};
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/textured")
        .join(name)
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("kdray-textures-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The IEC 61966-2-1 decoding of an 8-bit sRGB value, in f64: the
/// reference the loader's 16-bit table is checked against.
fn srgb(c: u8) -> f64 {
    let x = c as f64 / 255.0;
    if x <= 0.04045 {
        x / 12.92
    } else {
        ((x + 0.055) / 1.055).powf(2.4)
    }
}

/// `quad.obj` (the quadrants texture on the square [-1, 1]² facing +z)
/// seen straight on from z = 4, lit by a point light at the eye, Whitted,
/// direct light only.
fn quad_scene() -> Scene {
    let model = load_mesh(&data("quad.obj"), &ObjOptions::default()).unwrap();
    assert!(model.warnings.is_empty(), "{:?}", model.warnings);
    let eye = Vec3::new(0.0, 0.0, 4.0);
    let mut s = common::scene(
        common::camera(eye, Vec3::ZERO, Vec3::Y, 40.0),
        kdray::scene::RenderSettings {
            max_depth: 1,
            ..common::settings(64, 64, 4)
        },
        Vec::new(),
    );
    s.materials = model.materials;
    s.triangles = model.triangles;
    s.textures = model.textures;
    s.lights.push(Light::Point {
        position: eye,
        intensity: Vec3::splat(20.0),
    });
    s
}

fn render(scene: Scene) -> kdray::image::Image {
    let prepared = PreparedScene::new(scene, AccelKind::Kd);
    let settings = prepared.scene.settings.clone();
    kdray::cpu::render(&prepared, &settings, None).unwrap().image
}

/// Each quadrant of the texture lands in its own corner of the image (u to
/// the right, OBJ's v up), with its colour decoded from sRGB: the textured
/// render divided by the same render with a white material is the texel's
/// linear value. The texture is 16 texels over about 44 pixels, the pixels
/// tested are 4 texels from any colour edge, so no filtering reaches them.
#[test]
fn obj_texture_lands_where_and_in_the_colour_the_file_says() {
    let scene = quad_scene();
    assert!(scene.uses_textures());
    let mut white = scene.clone();
    for m in &mut white.materials {
        m.texture = None;
    }
    let (tex, plain) = (render(scene), render(white));
    // scripts/make_texture_test_files.py: RED, GREEN, BLUE, GREY.
    let corners = [
        ("top left", 21, 21, [200, 30, 30]),
        ("top right", 43, 21, [30, 200, 30]),
        ("bottom left", 21, 43, [30, 30, 200]),
        ("bottom right", 43, 43, [230, 230, 230]),
    ];
    for (name, x, y, rgb) in corners {
        let (t, p) = (tex.get(x, y), plain.get(x, y));
        assert!(p.min_element() > 0.05, "{name}: the quad is not lit there ({p})");
        for c in 0..3 {
            let ratio = (t[c] / p[c]) as f64;
            let want = srgb(rgb[c]);
            // 16-bit linear texels: ≤ 0.5/65535 off the exact value; the
            // ratio of two f32 renders adds ~1e-6 relative.
            assert!(
                (ratio - want).abs() < 2e-5,
                "{name} channel {c}: textured / white = {ratio}, the texel is {want}"
            );
        }
    }
}

/// A face of a textured material without `vt` shows the base colour, with
/// a warning; so does a material whose image is missing.
#[test]
fn faces_without_coordinates_and_missing_images_use_the_base_colour() {
    let dir = temp_dir("bare");
    std::fs::copy(data("quadrants.png"), dir.join("q.png")).unwrap();
    std::fs::write(
        dir.join("m.mtl"),
        "newmtl t\nKd 0.5 0.25 1\nmap_Kd q.png\nnewmtl gone\nKd 0.3 0.3 0.3\nmap_Kd nowhere.png\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("m.obj"),
        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nusemtl t\nf 1 2 3\nusemtl gone\nf 1/1 2/1 3/1\n",
    )
    .unwrap();
    let m = load_mesh(&dir.join("m.obj"), &ObjOptions::default()).unwrap();
    let all = m.warnings.join("\n");
    assert!(
        all.contains("m.obj: 1 face(s) use a textured material but have no texture coordinates"),
        "{all}"
    );
    assert!(
        all.contains("nowhere.png: texture of material `gone` (`map_Kd`, line 6 of its MTL file): cannot read it")
            && all.contains("the material's `Kd` is used instead"),
        "{all}"
    );
    assert_eq!(m.textures.len(), 1);
    assert_eq!(
        m.materials.iter().map(|m| m.texture).collect::<Vec<_>>(),
        [Some(0), None]
    );
    assert!(m.triangles[0].uv.is_none() && m.triangles[1].uv.is_some());
    let mut s = common::scene(
        common::camera(Vec3::new(0.3, 0.3, 3.0), Vec3::new(0.3, 0.3, 0.0), Vec3::Y, 30.0),
        common::settings(8, 8, 1),
        Vec::new(),
    );
    s.materials = m.materials.clone();
    s.triangles = m.triangles;
    s.textures = m.textures;
    // The textured material is on the face without coordinates only.
    assert!(!s.uses_textures());
    assert_eq!(s.material_at(0, None), m.materials[0].bsdf);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// An image that is a directory, not an image, corrupt, or declares a size
/// past the limit is a warning naming it (no panic, no allocation of the
/// declared size); other maps (`map_Ks`) are warned as not supported.
#[test]
fn broken_images_are_warnings_naming_the_file() {
    let dir = temp_dir("broken");
    std::fs::create_dir(dir.join("folder.png")).unwrap();
    std::fs::write(dir.join("text.png"), "not an image at all").unwrap();
    let good = std::fs::read(data("quadrants.png")).unwrap();
    std::fs::write(dir.join("cut.png"), &good[..good.len() / 2]).unwrap();
    // A valid PNG header declaring 100000 × 100000 pixels, then nothing.
    let mut huge = good[..33].to_vec();
    huge[16..20].copy_from_slice(&100_000u32.to_be_bytes());
    huge[20..24].copy_from_slice(&100_000u32.to_be_bytes());
    let crc = crc32(&huge[12..29]);
    huge[29..33].copy_from_slice(&crc.to_be_bytes());
    std::fs::write(dir.join("huge.png"), huge).unwrap();
    let mut mtl = String::new();
    let mut obj = String::from("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n");
    for name in ["folder", "text", "cut", "huge"] {
        mtl += &format!("newmtl {name}\nKd 0.5 0.5 0.5\nmap_Kd {name}.png\nmap_Ks {name}.png\n");
        obj += &format!("usemtl {name}\nf 1/1 2/2 3/3\n");
    }
    std::fs::write(dir.join("m.mtl"), mtl).unwrap();
    std::fs::write(dir.join("m.obj"), obj).unwrap();
    let m = load_mesh(&dir.join("m.obj"), &ObjOptions::default()).unwrap();
    let all = m.warnings.join("\n");
    for (name, why) in [
        ("folder", "it is a directory"),
        ("text", "Invalid PNG signature"),
        ("cut", ""),
        ("huge", "limit"),
    ] {
        let line = all
            .lines()
            .find(|l| l.contains(&format!("{name}.png: texture of material `{name}`")))
            .unwrap_or_else(|| panic!("no warning for {name}.png in:\n{all}"));
        assert!(line.contains(why), "{name}: `{why}` not in {line}");
    }
    assert!(
        all.contains("texture maps other than `map_Kd`, `map_Pr`, `map_Pm`, `map_Ke` and `norm`")
            && all.contains("such as `map_Ks folder.png`"),
        "{all}"
    );
    assert!(m.textures.is_empty() && m.materials.iter().all(|m| m.texture.is_none()));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// CRC-32 (ISO 3309, as PNG chunks use), bit by bit.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

/// `map_Kd` options: `-clamp on` is the clamp wrap mode; options kdray does
/// not apply are named in a warning; the file name is what follows them
/// and may contain spaces.
#[test]
fn map_kd_options_and_names_with_spaces() {
    let text = "newmtl a\nmap_Kd -clamp on -s 2 2 1 -bm 0.5 my wood.png\nnewmtl b\nmap_Kd -o 0.5 b.jpg\n\
                newmtl c\nmap_Kd\n";
    let e = parse_mtl_str(text, Path::new("x/o.mtl")).unwrap_err();
    assert_eq!(e.to_string(), "x/o.mtl:6: `map_Kd` needs an image file name");
    let (m, warnings) = parse_mtl_str(&text[..text.find("newmtl c").unwrap()], Path::new("x/o.mtl")).unwrap();
    let a = m[0].texture.as_ref().unwrap();
    assert_eq!(
        (a.path.as_path(), a.wrap, a.line),
        (Path::new("x/my wood.png"), Wrap::Clamp, 2)
    );
    let b = m[1].texture.as_ref().unwrap();
    assert_eq!((b.path.as_path(), b.wrap), (Path::new("x/b.jpg"), Wrap::Repeat));
    assert_eq!(
        warnings,
        [
            "x/o.mtl:2: `map_Kd` option(s) -s, -bm of material `a` are not supported; ignored",
            "x/o.mtl:4: `map_Kd` option(s) -o of material `b` are not supported; ignored",
        ]
    );
}

/// Texture coordinates that are not numbers or lie past ±1e6 (where f32
/// keeps no position inside an image) are errors at their line.
#[test]
fn bad_texture_coordinates_are_errors_at_their_line() {
    for (vt, msg) in [
        ("vt nan 0", "texture coordinate `nan` is not a finite number"),
        ("vt 0 2e6", "texture coordinate 2e6 is beyond ±1e6"),
        ("vt", "texture coordinate has no values"),
    ] {
        let text = format!("v 0 0 0\nv 1 0 0\nv 0 1 0\n{vt}\nf 1/1 2/1 3/1\n");
        let e = kdray::scene::parse_obj_str(&text, Path::new("t.obj"), &ObjOptions::default()).unwrap_err();
        assert!(e.to_string().starts_with("t.obj:4: "), "{e}");
        assert!(e.to_string().contains(msg), "{e}");
    }
    // One value is u alone (v = 0, flipped to 1 in image terms).
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0.25\nf 1/1 2/1 3/1\n";
    let m = kdray::scene::parse_obj_str(text, Path::new("t.obj"), &ObjOptions::default()).unwrap();
    assert_eq!(m.triangles[0].uv.unwrap()[0], kdray::math::Vec2::new(0.25, 1.0));
}

/// JPEG textures decode (the `image` crate's decoder), close to the colour
/// they were written with (JPEG is lossy).
#[test]
fn jpeg_textures_decode() {
    let dir = temp_dir("jpeg");
    let img = image::RgbImage::from_pixel(16, 16, image::Rgb([180, 90, 40]));
    img.save(dir.join("t.jpg")).unwrap();
    std::fs::write(dir.join("m.mtl"), "newmtl j\nmap_Kd t.jpg\n").unwrap();
    std::fs::write(
        dir.join("m.obj"),
        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0.5 0.5\nusemtl j\nf 1/1 2/1 3/1\n",
    )
    .unwrap();
    let m = load_mesh(&dir.join("m.obj"), &ObjOptions::default()).unwrap();
    assert!(m.warnings.is_empty(), "{:?}", m.warnings);
    let c = m.textures[0].sample(kdray::math::Vec2::new(0.5, 0.5));
    let want = Vec3::new(srgb(180) as f32, srgb(90) as f32, srgb(40) as f32);
    assert!((c - want).abs().max_element() < 0.02, "{c} vs {want}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The glTF sample: each material's texture, sampler wrap modes and
/// coordinate set; `.glb` (images in buffer views) loads exactly what
/// `.gltf` (image files) does.
#[test]
fn gltf_textures_samplers_and_coordinate_sets() {
    let gltf = load_scene_or_model(&data("textured.gltf")).unwrap();
    assert!(gltf.warnings.is_empty(), "{:?}", gltf.warnings);
    let s = &gltf.scene;
    let by_name = |n: &str| s.materials.iter().position(|m| m.name == n).unwrap() as u32;
    let wrap = |n: &str| s.texture_of(by_name(n)).map(|t| (t.width, t.wrap));
    assert_eq!(wrap("tiles"), Some((8, [Wrap::Repeat; 2])));
    assert_eq!(wrap("photo"), Some((16, [Wrap::Clamp, Wrap::Mirror])));
    assert_eq!(wrap("glossy photo"), Some((16, [Wrap::Repeat; 2])));
    assert_eq!(wrap("red"), None);
    // The glossy cube reads TEXCOORD_1: the generator's shift of
    // TEXCOORD_0 by (0.25, -0.5).
    let first = |m: u32| s.triangles.iter().find(|t| t.material == m).unwrap().uv.unwrap();
    let (photo, glossy) = (first(by_name("photo")), first(by_name("glossy photo")));
    for k in 0..3 {
        assert_eq!(glossy[k], photo[k] + kdray::math::Vec2::new(0.25, -0.5));
    }
    // Coordinates are read only for the set a material's texture uses.
    assert!(
        s.triangles
            .iter()
            .filter(|t| t.material == by_name("red"))
            .all(|t| t.uv.is_none())
    );
    let glb = load_scene_or_model(&data("textured.glb")).unwrap();
    assert!(glb.warnings.is_empty(), "{:?}", glb.warnings);
    assert_eq!(glb.scene.triangles, s.triangles);
    assert_eq!(glb.scene.materials, s.materials);
    let texels = |sc: &Scene| sc.textures.iter().map(|t| t.texels.clone()).collect::<Vec<_>>();
    assert_eq!(texels(&glb.scene), texels(s));
}

/// A scene file placing textured models: each mesh object's materials keep
/// their own textures after the scene's materials and the other meshes'.
#[test]
fn scene_mesh_objects_keep_their_textures() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/textured");
    let text = r#"
[camera]
eye = [0, 1, 6]
look_at = [0, 0, 0]
[materials.plain]
type = "diffuse"
albedo = [0.5, 0.5, 0.5]
[materials.override]
type = "metal"
reflectance = [0.9, 0.9, 0.9]
[[lights]]
type = "point"
position = [0, 3, 3]
intensity = [10, 10, 10]
[[objects]]
type = "sphere"
center = [0, -101, 0]
radius = 100
material = "plain"
[[objects]]
type = "mesh"
path = "textured.gltf"
[[objects]]
type = "mesh"
path = "quad.obj"
[[objects]]
type = "mesh"
path = "quad.obj"
translate = [3, 0, 0]
[[objects]]
type = "mesh"
path = "quad.obj"
translate = [-3, 0, 0]
material = "override"
"#;
    let loaded = parse_scene_str(text, &dir.join("placed.toml")).unwrap();
    let s = &loaded.scene;
    let name_of = |t: &kdray::scene::Texture| Path::new(&t.name).file_name().unwrap().to_owned();
    let texture = |material: &str| {
        let m = s.materials.iter().position(|m| m.name == material).unwrap() as u32;
        s.texture_of(m).map(name_of)
    };
    assert_eq!(texture("plain"), None);
    assert_eq!(texture("override"), None);
    assert_eq!(texture("quad/photo").unwrap(), "quadrants.png");
    assert_eq!(texture("quad/tiles").unwrap(), "checker.png");
    assert_eq!(texture("textured/red"), None);
    assert_eq!(texture("textured/tiles").unwrap(), "checker.png");
    // The overridden copy has no texture: its triangles use `override`.
    let over = s.materials.iter().position(|m| m.name == "override").unwrap() as u32;
    assert_eq!(s.triangles.iter().filter(|t| t.material == over).count(), 4);
    assert!(s.uses_textures());
    assert!(kdray::gpu::shader::FeatureSet::of_scene(s).textures);
}

/// Textures multiply the base colour of every material kind.
#[test]
fn textures_scale_every_base_colour() {
    let c = Vec3::new(0.5, 0.25, 1.0);
    let cases = [
        (Bsdf::Diffuse { albedo: Vec3::ONE }, Bsdf::Diffuse { albedo: c }),
        (
            Bsdf::Glossy {
                albedo: Vec3::splat(0.8),
                specular: Vec3::splat(0.2),
                exponent: 10.0,
            },
            Bsdf::Glossy {
                albedo: Vec3::splat(0.8) * c,
                specular: Vec3::splat(0.2),
                exponent: 10.0,
            },
        ),
        (
            Bsdf::Metal {
                reflectance: Vec3::ONE,
                fresnel: true,
                roughness: 0.0,
            },
            Bsdf::Metal {
                reflectance: c,
                fresnel: true,
                roughness: 0.0,
            },
        ),
        (
            Bsdf::Glass {
                ior: 1.5,
                tint: Vec3::ONE,
                roughness: 0.0,
            },
            Bsdf::Glass {
                ior: 1.5,
                tint: c,
                roughness: 0.0,
            },
        ),
    ];
    for (m, want) in cases {
        assert_eq!(m.with_base_color_scaled(c), want);
    }
}

/// A shard's identity covers texture coordinates and texels: parts of a
/// render with another image (or other coordinates) are foreign.
#[test]
fn shard_identity_covers_textures() {
    let id = |s: &Scene| {
        kdray::shard::identity(
            &PreparedScene::new(s.clone(), AccelKind::Kd),
            kdray::render::Backend::Cpu,
        )
    };
    let scene = quad_scene();
    let mut texel = scene.clone();
    texel.textures[0].texels[5][1] ^= 1;
    let mut uv = scene.clone();
    uv.triangles[0].uv.as_mut().unwrap()[1].x += 1.0 / 1024.0;
    let mut wrap = scene.clone();
    wrap.textures[0].wrap[0] = Wrap::Clamp;
    let base = id(&scene);
    for (what, other) in [("a texel", texel), ("a coordinate", uv), ("a wrap mode", wrap)] {
        assert_ne!(id(&other), base, "{what} changed, the identity did not");
    }
    assert_eq!(id(&scene.clone()), base);
}

/// A `map_Kd` material without `Kd` shows the texture's own colours (a
/// white base), not the default grey times the texture.
#[test]
fn map_kd_without_kd_has_a_white_base() {
    let (m, _) = parse_mtl_str(
        "newmtl a\nmap_Kd a.png\nnewmtl b\nKd 0.5\nmap_Kd b.png\n",
        Path::new("m.mtl"),
    )
    .unwrap();
    assert_eq!(m[0].bsdf, Bsdf::Diffuse { albedo: Vec3::ONE });
    assert_eq!(
        m[1].bsdf,
        Bsdf::Diffuse {
            albedo: Vec3::splat(0.5)
        }
    );
}

/// The GPU's texture buffers: refused with the sizes before they are
/// allocated when they exceed a binding, and texture coordinates flagged
/// only in a scene that uses textures (its uv buffer has a row per
/// triangle; an untextured scene's has one).
#[test]
fn gpu_texture_arrays_check_sizes_and_flags() {
    use kdray::gpu::arrays::{SceneArrays, TextureArrays};
    use kdray::gpu::layout::TRI_FLAG_UV;
    let scene = quad_scene();
    let e = TextureArrays::new(&scene, 1024)
        .err()
        .expect("16×16 + 8×8 texels do not fit 1 KiB");
    assert!(
        e.contains("the textures need") && e.contains("more than the 0.0 MiB"),
        "{e}"
    );
    let ok = TextureArrays::new(&scene, 1 << 20).unwrap();
    assert_eq!(ok.uvs.len(), scene.triangles.len());
    assert_eq!(ok.texels.len(), 2 * (16 * 16 + 8 * 8));
    let flagged = |s: &Scene| {
        SceneArrays::new(s)
            .triangles
            .iter()
            .filter(|t| t.flags & TRI_FLAG_UV != 0)
            .count()
    };
    assert_eq!(flagged(&scene), scene.triangles.len());
    let mut plain = scene.clone();
    for m in &mut plain.materials {
        m.texture = None;
    }
    assert!(plain.triangles.iter().all(|t| t.uv.is_some()));
    assert_eq!(flagged(&plain), 0, "uv rows are not uploaded without textures");
    let mut broken = scene;
    broken.textures[0].texels.pop();
    let e = TextureArrays::new(&broken, 1 << 20)
        .err()
        .expect("a short texel list is refused");
    assert!(e.contains("has 255 texels for 16×16"), "{e}");
}

/// `KHR_texture_transform` on a base-colour texture is read, without a
/// warning (it used to be warned and not applied; `tests/pbr_textures.rs`
/// checks what it does to the image).
#[test]
fn gltf_texture_transform_is_read() {
    let dir = temp_dir("transform");
    for f in ["quadrants.png", "checker.png"] {
        std::fs::copy(data(f), dir.join(f)).unwrap();
    }
    let mut doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data("textured.gltf")).unwrap()).unwrap();
    doc["materials"][1]["pbrMetallicRoughness"]["baseColorTexture"]["extensions"] =
        serde_json::json!({"KHR_texture_transform": {"offset": [0.5, 0.0], "scale": [2.0, 2.0]}});
    doc["extensionsUsed"] = serde_json::json!(["KHR_lights_punctual", "KHR_texture_transform"]);
    std::fs::write(dir.join("t.gltf"), doc.to_string()).unwrap();
    let loaded = load_scene_or_model(&dir.join("t.gltf")).unwrap();
    assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
    let photo = loaded.scene.materials.iter().find(|m| m.name == "photo").unwrap();
    assert!(photo.texture.is_some());
    assert_eq!(
        photo.maps.base_transform,
        kdray::scene::UvTransform::khr([0.5, 0.0], 0.0, [2.0, 2.0])
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
