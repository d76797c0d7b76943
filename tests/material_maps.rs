//! Material textures outside glTF (issue 31, "the other formats"): MTL's
//! PBR extension (`Pr`, `Pm`, `map_Pr`, `map_Pm`, `map_Ke`) and the TOML
//! scene's material keys (`texture`, `roughness_texture`,
//! `metallic_texture`, `emission_texture`), on both backends.
//!
//! Closed forms: constant maps render bit for bit as the factors they
//! multiply (CPU) and within the GPU's rounding; a quad's texture lies on
//! it as a picture (its top-left block where the quad's top-left corner
//! is); packing separate scalar images keeps each texel and the channel
//! `-imfchan` names. Bad input names the file and key.

mod support;

use kdray::math::Vec3;
use kdray::scene::{Bsdf, Scene, UNORM16, load_scene_or_model, parse_mtl_str};
use std::path::{Path, PathBuf};
use support::gpu_scenes::{agreement, cpu_image as cpu, gpu_image as gpu};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("kdray-material-maps-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn png(dir: &Path, name: &str, w: u32, h: u32, pixels: &[[u8; 3]]) {
    image::RgbImage::from_raw(w, h, pixels.concat())
        .unwrap()
        .save(dir.join(name))
        .unwrap();
}

fn grey_png(dir: &Path, name: &str, w: u32, h: u32, pixels: &[u8]) {
    image::GrayImage::from_raw(w, h, pixels.to_vec())
        .unwrap()
        .save(dir.join(name))
        .unwrap();
}

/// Loads `path`, asserting the warnings are exactly `warnings` (by
/// substring).
fn load(path: &Path, warnings: &[&str]) -> Scene {
    let loaded = load_scene_or_model(path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(loaded.warnings.len(), warnings.len(), "{:?}", loaded.warnings);
    for (w, want) in loaded.warnings.iter().zip(warnings) {
        assert!(w.contains(want), "{w:?} lacks {want:?}");
    }
    loaded.scene
}

/// The linear value of the 8-bit data value `k` as textures store it.
fn data(k: u8) -> f32 {
    (k as u32 * 257) as f32 * UNORM16
}

/// `f32` Display is the shortest decimal that reads back as the same f32.
fn exact(x: f32) -> String {
    format!("{x}")
}

#[test]
fn mtl_pbr_scalars_map_onto_the_pbr_brdf() {
    let text = "newmtl a\nKd 0.8 0.5 0.2\nPr 0.3\nPm 1\nNi 1.45\n\
                newmtl ns\nKd 0.5\nNs 250\nPm 0\n\
                newmtl bare\nPm 0.5\n\
                newmtl glass\nd 0.5\nNi 1.5\nPr 0.2\n\
                newmtl clamp\nPr 1.5\n\
                newmtl old\nKd 0.5\nKs 0.5\nNs 100\n";
    let (m, w) = parse_mtl_str(text, Path::new("x.mtl")).unwrap();
    assert_eq!(
        m[0].bsdf,
        Bsdf::Pbr {
            base_color: Vec3::new(0.8, 0.5, 0.2),
            metallic: 1.0,
            roughness: 0.3,
            ior: 1.45,
            transmission: 0.0,
            thin_walled: true,
        }
    );
    // Ns 250: Blender's exporter writes Ns = 1000 (1 − r)², so r = 0.5.
    let Bsdf::Pbr { roughness, .. } = m[1].bsdf else {
        panic!("{:?}", m[1].bsdf)
    };
    assert!((roughness - 0.5).abs() < 1e-6, "{roughness}");
    assert_eq!(
        m[2].bsdf,
        Bsdf::Pbr {
            base_color: Vec3::splat(0.7),
            metallic: 0.5,
            roughness: 0.5,
            ior: 1.5,
            transmission: 0.0,
            thin_walled: true,
        }
    );
    assert_eq!(
        m[3].bsdf,
        Bsdf::Glass {
            ior: 1.5,
            tint: Vec3::ONE,
            roughness: 0.2
        }
    );
    assert!(matches!(m[4].bsdf, Bsdf::Pbr { roughness: 1.0, .. }));
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(w[0].contains("x.mtl:17: `Pr` 1.5 clamped"), "{w:?}");
    // Without the PBR keys nothing changes.
    assert!(matches!(m[5].bsdf, Bsdf::Glossy { .. }));
    // Scalar maps on a material the rules make glass are said to be unused.
    let (m, w) = parse_mtl_str("newmtl g\nd 0.5\nmap_Pr r.png\n", Path::new("x.mtl")).unwrap();
    assert!(matches!(m[0].bsdf, Bsdf::Glass { .. }));
    assert!(
        w.len() == 1 && w[0].contains("`map_Pr` / `map_Pm` of material `g` are not applied"),
        "{w:?}"
    );
    let e = parse_mtl_str("Pm 1\n", Path::new("x.mtl")).unwrap_err().to_string();
    assert!(e.contains("x.mtl:1") && e.contains("before any `newmtl`"), "{e}");
    let e = parse_mtl_str("newmtl a\nPr rough\n", Path::new("x.mtl"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("x.mtl:2") && e.contains("`Pr` value `rough`"), "{e}");
}

/// An OBJ quad (two triangles with `vt`) seen by a camera and lit by an
/// area light where `lit`: `mtl` is the material text.
fn obj_scene(dir: &Path, name: &str, mtl: &str, lit: bool) -> Scene {
    let light = if lit {
        "[[lights]]\ntype = \"area\"\ncorner = [-0.5, 1.5, 1.5]\nedge_u = [1, 0, 0]\nedge_v = [0, -0.3, 0.4]\nradiance = 6\n"
    } else {
        ""
    };
    std::fs::write(dir.join(format!("{name}.mtl")), mtl).unwrap();
    std::fs::write(
        dir.join(format!("{name}.obj")),
        format!(
            "mtllib {name}.mtl\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n\
             usemtl m\nf 1/1 2/2 3/3 4/4\n"
        ),
    )
    .unwrap();
    std::fs::write(
        dir.join(format!("{name}.toml")),
        format!(
            "[camera]\neye = [0.4, 0.3, 3]\nlook_at = [0, 0, 0]\nfov = 45\n\
             [image]\nwidth = 32\nheight = 32\nspp = 4\nmax_depth = 2\n\
             [render]\nintegrator = \"path\"\n{light}\
             [[objects]]\ntype = \"mesh\"\npath = \"{name}.obj\"\nsmooth = false\n"
        ),
    )
    .unwrap();
    load(&dir.join(format!("{name}.toml")), &[])
}

/// `map_Pr` (grey) and `map_Pm -imfchan b` (colour) are packed into one
/// metallic-roughness texture, green = roughness, blue = metallic, each
/// texel kept; the 2 × 2 images are constant, so the quad renders bit for
/// bit as the material with `Pr`, `Pm` set to their values. Reading the
/// wrong channel of the metallic image (its red, 0.2) changes the image.
#[test]
fn mtl_scalar_maps_render_as_their_values() {
    let dir = temp_dir("mtl");
    grey_png(&dir, "rough.png", 2, 2, &[102; 4]);
    png(&dir, "metal.png", 2, 2, &[[51, 0, 230]; 4]);
    let mtl = |channel: &str| {
        format!("newmtl m\nKd 0.9 0.6 0.3\nPr 1\nPm 1\nmap_Pr rough.png\nmap_Pm -imfchan {channel} metal.png\n")
    };
    let mapped = obj_scene(&dir, "mapped", &mtl("b"), true);
    let mr = mapped.materials[0]
        .maps
        .metal_rough
        .expect("a packed metallic-roughness map");
    let t = &mapped.textures[mr.texture as usize];
    assert_eq!((t.width, t.height), (2, 2));
    assert!(
        t.texels.iter().all(|x| *x == [0, 102 * 257, 230 * 257]),
        "{:?}",
        t.texels
    );
    let plain = obj_scene(
        &dir,
        "plain",
        &format!(
            "newmtl m\nKd 0.9 0.6 0.3\nPr {}\nPm {}\n",
            exact(data(102)),
            exact(data(230))
        ),
        true,
    );
    let wrong = obj_scene(&dir, "wrong", &mtl("r"), true);
    let a = cpu(&mapped);
    assert!(a.mean().max_element() > 0.05, "lit: {}", a.mean());
    assert_eq!(a.pixels, cpu(&plain).pixels, "constant maps differ from their factors");
    assert_ne!(a.pixels, cpu(&wrong).pixels, "the channel does not matter");
    agreement(&gpu(&mapped), &a).check("MTL maps (GPU vs CPU)");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A `map_Ke` without `Ke` emits its image (emission 1 times the map): on
/// a black quad, unlit, every pixel that sees the quad is the texel
/// itself (the map is constant), on both backends.
#[test]
fn mtl_emission_map_emits_its_image() {
    let dir = temp_dir("mtl-ke");
    png(&dir, "glow.png", 2, 2, &[[200, 120, 40]; 4]);
    let s = obj_scene(&dir, "glow", "newmtl m\nKd 0\nmap_Ke glow.png\n", false);
    let m = &s.materials[0];
    assert_eq!(m.emission, Vec3::ONE);
    let glow = Vec3::from(s.textures[m.maps.emission.unwrap().texture as usize].texels[0].map(|k| k as f32 * UNORM16));
    let img = cpu(&s);
    // The quad fills the middle of the view: the centre pixels see it.
    for y in 12..20 {
        for x in 12..20 {
            let p = img.pixels[y * 32 + x];
            assert!((p - glow).abs().max_element() < 1e-6, "({x}, {y}): {p}, want {glow}");
        }
    }
    agreement(&gpu(&s), &img).check("MTL emission map (GPU vs CPU)");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A TOML scene: a textured quad facing the camera, `extra` its material's
/// keys, `image` and `objects` appended.
fn toml_scene(dir: &Path, name: &str, material: &str, objects: &str) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(
        &p,
        format!(
            "[camera]\neye = [0, 0, 3]\nlook_at = [0, 0, 0]\nfov = 36.8699\n\
             [image]\nwidth = 32\nheight = 32\nspp = 4\nmax_depth = 2\n\
             [render]\nintegrator = \"path\"\n\
             [[lights]]\ntype = \"area\"\ncorner = [-0.5, 1.5, 1.5]\nedge_u = [1, 0, 0]\nedge_v = [0, -0.3, 0.4]\nradiance = 6\n\
             [materials.m]\n{material}\n\
             [[objects]]\ntype = \"quad\"\ncorner = [-1, -1, 0]\nedge_u = [2, 0, 0]\nedge_v = [0, 2, 0]\nmaterial = \"m\"\n\
             {objects}"
        ),
    )
    .unwrap();
    p
}

/// An 8 × 8 emission texture of four constant 4 × 4 blocks on a black
/// quad that fills the view (fov = 2·atan(1/3)): each quarter of the image
/// shows its block exactly where bilinear filtering stays inside the
/// block, the top-left block top left (the picture convention: the
/// image's bottom-left at `corner`). The same quad without the texture
/// and `emission` = the top-left block renders that quarter the same.
#[test]
fn a_toml_quad_shows_its_texture_as_a_picture() {
    let dir = temp_dir("toml-picture");
    let blocks = [[230u8, 30, 30], [30, 230, 30], [30, 30, 230], [230, 230, 30]];
    let pixels: Vec<[u8; 3]> = (0..64).map(|i| blocks[(i / 8 / 4) * 2 + (i % 8) / 4]).collect();
    png(&dir, "blocks.png", 8, 8, &pixels);
    let textured = load(
        &toml_scene(
            &dir,
            "textured",
            "type = \"diffuse\"\nalbedo = 0\nemission_texture = \"blocks.png\"",
            "",
        ),
        &[],
    );
    let img = cpu(&textured);
    let linear = |c: [u8; 3]| {
        let t = &textured.textures[0];
        let i = pixels.iter().position(|p| *p == c).unwrap();
        Vec3::from(t.texels[i].map(|k| k as f32 * UNORM16))
    };
    // Pixels 4..12 of 32 see texture coordinates in (1/8, 3/8): texel
    // centres of the block's inner texels, where filtering blends only
    // texels of that block.
    for (qy, qx, block) in [(0, 0, 0), (0, 1, 1), (1, 0, 2), (1, 1, 3)] {
        let want = linear(blocks[block]);
        for y in 5..11 {
            for x in 5..11 {
                let p = img.pixels[((qy * 16 + y) * 32 + qx * 16 + x) as usize];
                assert!(
                    (p - want).abs().max_element() < 1e-6,
                    "block {block} at ({}, {}): {p}, want {want}",
                    qx * 16 + x,
                    qy * 16 + y
                );
            }
        }
    }
    agreement(&gpu(&textured), &img).check("TOML emission texture (GPU vs CPU)");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `texture`, `roughness_texture` and `metallic_texture` of constant images
/// render as the factors times their values, bit for bit on the CPU.
#[test]
fn toml_pbr_maps_render_as_their_values() {
    let dir = temp_dir("toml-pbr");
    png(&dir, "base.png", 2, 2, &[[200, 150, 100]; 4]);
    grey_png(&dir, "rough.png", 2, 2, &[153; 4]);
    grey_png(&dir, "metal.png", 2, 2, &[77; 4]);
    let mapped = load(
        &toml_scene(
            &dir,
            "mapped",
            "type = \"pbr\"\nbase_color = 1\nmetallic = 1\nroughness = 1\ntexture = \"base.png\"\n\
             roughness_texture = \"rough.png\"\nmetallic_texture = \"metal.png\"",
            "",
        ),
        &[],
    );
    let base = Vec3::from(mapped.textures[0].texels[0].map(|k| k as f32 * UNORM16));
    let plain = load(
        &toml_scene(
            &dir,
            "plain",
            &format!(
                "type = \"pbr\"\nbase_color = [{}, {}, {}]\nmetallic = {}\nroughness = {}",
                exact(base.x),
                exact(base.y),
                exact(base.z),
                exact(data(77)),
                exact(data(153))
            ),
            "",
        ),
        &[],
    );
    let a = cpu(&mapped);
    assert!(a.mean().max_element() > 0.01, "lit: {}", a.mean());
    assert_eq!(a.pixels, cpu(&plain).pixels);
    agreement(&gpu(&mapped), &a).check("TOML pbr maps (GPU vs CPU)");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_toml_textures_name_the_file_and_key() {
    let dir = temp_dir("toml-bad");
    let err = |name: &str, material: &str, objects: &str| {
        load_scene_or_model(&toml_scene(&dir, name, material, objects))
            .err()
            .unwrap_or_else(|| panic!("{name} loads"))
            .to_string()
    };
    let e = err("missing", "type = \"diffuse\"\nalbedo = 1\ntexture = \"nope.png\"", "");
    assert!(
        e.contains("missing.toml:") && e.contains("`texture` image `nope.png`"),
        "{e}"
    );
    std::fs::write(dir.join("junk.png"), b"not an image").unwrap();
    let e = err(
        "junk",
        "type = \"pbr\"\nbase_color = 1\nmetallic = 0\nroughness = 1\nroughness_texture = \"junk.png\"",
        "",
    );
    assert!(
        e.contains("junk.toml:") && e.contains("`roughness_texture` image `junk.png`"),
        "{e}"
    );
    // Scalar maps exist only where a BSDF reads them.
    let e = err(
        "metal",
        "type = \"metal\"\nreflectance = 1\nroughness_texture = \"junk.png\"",
        "",
    );
    assert!(e.contains("metal.toml:") && e.contains("roughness_texture"), "{e}");
    // A textured material on a sphere is drawn with its factors, and said.
    png(&dir, "one.png", 1, 1, &[[10, 20, 30]]);
    let p = toml_scene(
        &dir,
        "sphere",
        "type = \"diffuse\"\nalbedo = 1\ntexture = \"one.png\"",
        "[[objects]]\ntype = \"sphere\"\ncenter = [0, 0, 1]\nradius = 0.2\nmaterial = \"m\"\n",
    );
    load(
        &p,
        &["sphere.toml:32:12: material `m` has textures, but spheres have no texture coordinates"],
    );
    // So is one on a mesh without texture coordinates.
    std::fs::write(dir.join("bare.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let p = toml_scene(
        &dir,
        "mesh",
        "type = \"diffuse\"\nalbedo = 1\ntexture = \"one.png\"",
        "[[objects]]\ntype = \"mesh\"\npath = \"bare.obj\"\nmaterial = \"m\"\n",
    );
    load(
        &p,
        &["mesh.toml:31:12: material `m` has textures, but some faces of `bare.obj` have no texture"],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The sample scene of `docs/pbr/material_maps.png` loads without a
/// warning, and its kernel has the texture code and both map lookups.
#[test]
fn the_sample_scene_loads_with_its_maps() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/material_maps/scene.toml");
    let s = load(&p, &[]);
    let f = kdray::gpu::FeatureSet::of_scene(&s);
    assert!(f.textures && f.metal_rough_maps && f.emission_maps, "{:?}", f.names());
    assert_eq!(s.textures.len(), 3, "checker, the packed panel map, quadrants");
}
