//! PLY (ASCII, binary little and big endian), STL (ASCII and binary) and
//! OFF files of one mesh load to the same triangles as its OBJ, as bare
//! models, as scene `mesh` objects and on the command line; broken files are
//! errors naming the file (and, for OFF, the line).

use kdray::math::Vec3;
use kdray::scene::{ObjOptions, load_mesh, load_scene_or_model};
use std::path::{Path, PathBuf};

fn dir() -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("mesh_formats");
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A unit cube's 8 corners and 6 quads, wound outwards.
fn cube() -> (Vec<[f32; 3]>, Vec<[usize; 4]>) {
    let v = (0..8)
        .map(|i| {
            [
                (i & 1) as f32,
                ((i >> 1) & 1) as f32 - 0.25,
                ((i >> 2) & 1) as f32 * 1.5,
            ]
        })
        .collect();
    let f = vec![
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    (v, f)
}

fn write(name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir().join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn obj_text() -> String {
    let (v, f) = cube();
    let mut s = String::new();
    for p in &v {
        s += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    for q in &f {
        s += &format!("f {} {} {} {}\n", q[0] + 1, q[1] + 1, q[2] + 1, q[3] + 1);
    }
    s
}

fn ply_ascii() -> String {
    let (v, f) = cube();
    let mut s = format!(
        "ply\nformat ascii 1.0\ncomment a cube\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        v.len(),
        f.len()
    );
    for p in &v {
        s += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    for q in &f {
        s += &format!("4 {} {} {} {}\n", q[0], q[1], q[2], q[3]);
    }
    s
}

fn ply_binary(big: bool) -> Vec<u8> {
    let (v, f) = cube();
    let fmt = if big {
        "binary_big_endian"
    } else {
        "binary_little_endian"
    };
    let mut b = format!(
        "ply\nformat {fmt} 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        v.len(),
        f.len()
    )
    .into_bytes();
    for p in &v {
        for c in p {
            b.extend(if big { c.to_be_bytes() } else { c.to_le_bytes() });
        }
    }
    for q in &f {
        b.push(4);
        for &i in q {
            let i = i as i32;
            b.extend(if big { i.to_be_bytes() } else { i.to_le_bytes() });
        }
    }
    b
}

/// The cube's triangles as OBJ's fan triangulation makes them.
fn triangles() -> Vec<[[f32; 3]; 3]> {
    let (v, f) = cube();
    f.iter()
        .flat_map(|q| [[v[q[0]], v[q[1]], v[q[2]]], [v[q[0]], v[q[2]], v[q[3]]]])
        .collect()
}

fn stl_ascii() -> String {
    let mut s = "solid cube\n".to_string();
    for t in triangles() {
        s += "facet normal 0 0 0\nouter loop\n";
        for p in t {
            s += &format!("vertex {} {} {}\n", p[0], p[1], p[2]);
        }
        s += "endloop\nendfacet\n";
    }
    s + "endsolid cube\n"
}

fn stl_binary() -> Vec<u8> {
    let t = triangles();
    let mut b = vec![0u8; 80];
    b.extend((t.len() as u32).to_le_bytes());
    for tri in t {
        b.extend([0u8; 12]);
        for p in tri {
            for c in p {
                b.extend(c.to_le_bytes());
            }
        }
        b.extend([0u8; 2]);
    }
    b
}

fn off_text() -> String {
    let (v, f) = cube();
    let mut s = format!("OFF\n# a cube\n{} {} 0\n", v.len(), f.len());
    for p in &v {
        s += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    for q in &f {
        // A colour after the indices is allowed and ignored.
        s += &format!("4 {} {} {} {} 255 0 0\n", q[0], q[1], q[2], q[3]);
    }
    s
}

/// The cube as glTF: its 8 vertices and the OBJ's fan triangles as u32
/// indices in one buffer (positions, then indices), and the JSON naming it
/// by `uri` (`None`: the GLB binary chunk).
fn gltf_cube(uri: Option<&str>) -> (String, Vec<u8>) {
    let (v, f) = cube();
    let mut bin: Vec<u8> = v.iter().flatten().flat_map(|c| c.to_le_bytes()).collect();
    let pos_len = bin.len();
    let mut n = 0;
    for q in &f {
        for t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
            bin.extend(t.iter().flat_map(|&i| (i as u32).to_le_bytes()));
            n += 3;
        }
    }
    let buffer = match uri {
        Some(u) => format!(r#"{{"byteLength": {}, "uri": "{u}"}}"#, bin.len()),
        None => format!(r#"{{"byteLength": {}}}"#, bin.len()),
    };
    let json = format!(
        r#"{{"asset": {{"version": "2.0"}}, "scene": 0, "scenes": [{{"nodes": [0]}}], "nodes": [{{"mesh": 0}}],
  "meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0}}, "indices": 1}}]}}],
  "buffers": [{buffer}],
  "bufferViews": [{{"buffer": 0, "byteLength": {pos_len}}}, {{"buffer": 0, "byteOffset": {pos_len}, "byteLength": {}}}],
  "accessors": [{{"bufferView": 0, "componentType": 5126, "count": 8, "type": "VEC3", "min": [0, -0.25, 0], "max": [1, 0.75, 1.5]}},
                {{"bufferView": 1, "componentType": 5125, "count": {n}, "type": "SCALAR"}}]}}"#,
        bin.len() - pos_len
    );
    (json, bin)
}

/// A GLB container: header, the JSON chunk and the BIN chunk, each padded
/// to 4 bytes.
fn glb(json: &str, bin: &[u8]) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    j.resize(j.len().div_ceil(4) * 4, b' ');
    let mut b = bin.to_vec();
    b.resize(b.len().div_ceil(4) * 4, 0);
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut out = Vec::new();
    out.extend(b"glTF");
    out.extend(2u32.to_le_bytes());
    out.extend((total as u32).to_le_bytes());
    out.extend((j.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(j);
    out.extend((b.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(b);
    out
}

fn positions(path: &Path) -> Vec<[Vec3; 3]> {
    let m = load_mesh(path, &ObjOptions::default()).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(m.warnings.is_empty(), "{:?}", m.warnings);
    m.triangles.iter().map(|t| t.v).collect()
}

#[test]
fn every_format_loads_the_same_triangles() {
    let obj = positions(&write("cube.obj", obj_text().as_bytes()));
    assert_eq!(obj.len(), 12);
    for (name, bytes) in [
        ("cube_ascii.ply", ply_ascii().into_bytes()),
        ("cube_le.ply", ply_binary(false)),
        ("cube_be.ply", ply_binary(true)),
        ("cube.off", off_text().into_bytes()),
    ] {
        assert_eq!(positions(&write(name, &bytes)), obj, "{name}");
    }
    // glTF with an external .bin, and as GLB.
    let (json, bin) = gltf_cube(Some("cube%20data.bin"));
    write("cube data.bin", &bin);
    assert_eq!(positions(&write("cube.gltf", json.as_bytes())), obj, "cube.gltf");
    let (json, bin) = gltf_cube(None);
    assert_eq!(positions(&write("cube.glb", &glb(&json, &bin))), obj, "cube.glb");
    // STL is a triangle soup: the same triangles (welded by stl_io), in
    // the file's order.
    for (name, bytes) in [
        ("cube_ascii.stl", stl_ascii().into_bytes()),
        ("cube_bin.stl", stl_binary()),
    ] {
        assert_eq!(positions(&write(name, &bytes)), obj, "{name}");
    }
    // Smooth normals come from the welded vertices, as for OBJ.
    let o = load_mesh(&dir().join("cube.obj"), &ObjOptions::default()).unwrap();
    for name in ["cube_bin.stl", "cube.glb"] {
        let m = load_mesh(&dir().join(name), &ObjOptions::default()).unwrap();
        assert_eq!(
            m.triangles.iter().map(|t| t.normals).collect::<Vec<_>>(),
            o.triangles.iter().map(|t| t.normals).collect::<Vec<_>>(),
            "{name}"
        );
    }
}

/// PLY vertex normals (`nx ny nz`) are the shading normals, per vertex, as
/// the file gives them (normalized): a quad whose four vertices carry four
/// different, tilted, non-unit normals loads as two triangles whose
/// normals are those of their vertices, and as the same triangles as an
/// OBJ with the same `vn` normals. (Without normals in the file, smooth
/// normals come from the welded vertices: `every_format_loads_the_same_triangles`.)
#[test]
fn ply_vertex_normals_are_the_shading_normals() {
    let v = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
    let n = [[0.0f32, 0.0, 2.0], [0.3, 0.0, 1.0], [0.3, 0.4, 1.0], [-0.2, 0.5, 3.0]];
    let mut ply = String::from(
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n\
         property float nx\nproperty float ny\nproperty float nz\nelement face 1\n\
         property list uchar int vertex_indices\nend_header\n",
    );
    for (p, q) in v.iter().zip(&n) {
        ply += &format!("{} {} {} {} {} {}\n", p[0], p[1], p[2], q[0], q[1], q[2]);
    }
    ply += "4 0 1 2 3\n";
    let mut obj = String::new();
    for p in &v {
        obj += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    for q in &n {
        obj += &format!("vn {} {} {}\n", q[0], q[1], q[2]);
    }
    obj += "f 1//1 2//2 3//3 4//4\n";
    let from_ply = load_mesh(&write("normals.ply", ply.as_bytes()), &ObjOptions::default()).unwrap();
    let from_obj = load_mesh(&write("normals.obj", obj.as_bytes()), &ObjOptions::default()).unwrap();
    assert_eq!(from_ply.triangles.len(), 2);
    let unit: Vec<Vec3> = n.iter().map(|q| Vec3::from(*q).normalize()).collect();
    for t in &from_ply.triangles {
        let normals = t.normals.expect("the file's vertex normals");
        for (p, nn) in t.v.iter().zip(normals) {
            let k = v.iter().position(|q| Vec3::from(*q) == *p).expect("a file vertex");
            assert!(
                (nn - unit[k]).length() < 1e-6,
                "vertex {k}: normal {nn}, file says {}",
                unit[k]
            );
        }
    }
    let key = |m: &kdray::scene::ObjModel| m.triangles.iter().map(|t| (t.v, t.normals)).collect::<Vec<_>>();
    assert_eq!(key(&from_ply), key(&from_obj), "PLY and OBJ with the same normals");
}

#[test]
fn models_render_as_bare_models_and_scene_meshes() {
    let off = write("bare.off", off_text().as_bytes());
    let loaded = load_scene_or_model(&off).unwrap();
    assert_eq!(loaded.ground_triangles, 2);
    assert_eq!(loaded.scene.triangles.len(), 14);
    let ply = write("scene_mesh.ply", ply_ascii().as_bytes());
    let scene = format!(
        "[camera]\neye = [0, 1, 5]\nlook_at = [0, 0, 0]\n[[lights]]\ntype = \"point\"\nposition = [0, 5, 5]\n\
         intensity = 10\n[[objects]]\ntype = \"mesh\"\npath = \"{}\"\nup = \"z\"\n",
        ply.file_name().unwrap().to_str().unwrap()
    );
    let toml = write("with_ply.toml", scene.as_bytes());
    let l = load_scene_or_model(&toml).unwrap();
    assert_eq!(l.scene.triangles.len(), 12);
    // On the command line, with --up and the default output name.
    let out = dir().join("bare.png");
    let _ = std::fs::remove_file(&out);
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_kdray"))
        .current_dir(dir())
        .args([
            "render", "bare.off", "--up", "z", "--width", "16", "--height", "12", "--spp", "1", "-q",
        ])
        .args(["--backend", "cpu"])
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    assert!(out.exists(), "bare.off renders to bare.png");
}

#[test]
fn broken_files_are_errors_naming_the_file() {
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "index.ply",
            ply_ascii().replace("4 0 2 3 1", "4 0 2 3 99").into_bytes(),
            "PLY face 0: vertex index 99 is out of range (the file has 8 vertices)",
        ),
        (
            "garbage.ply",
            b"ply\nformat ascii 1.0\nelement vertex x\n".to_vec(),
            "not a valid PLY file",
        ),
        (
            "novertex.ply",
            b"ply\nformat ascii 1.0\nend_header\n".to_vec(),
            "no `vertex` element",
        ),
        ("short.stl", stl_binary()[..100].to_vec(), "not a valid STL file"),
        (
            "header.off",
            b"COFF\n1 0 0\n0 0 0\n".to_vec(),
            "header.off:1: `COFF` files",
        ),
        (
            "count.off",
            b"OFF\n8 x 0\n".to_vec(),
            "count.off:2: the face count `x` is not a whole number",
        ),
        (
            "range.off",
            b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n".to_vec(),
            "range.off:6: face 0: vertex index 7 is out of range",
        ),
        (
            "huge.off",
            b"OFF\n99999999999 1 0\n".to_vec(),
            "huge.off:2: 99999999999 vertices cannot fit",
        ),
        (
            "nan.off",
            b"OFF\n3 1 0\n0 0 nan\n1 0 0\n0 1 0\n3 0 1 2\n".to_vec(),
            "nan.off:3: vertex 0: a coordinate",
        ),
        (
            "flat.off",
            b"OFF\n3 1 0\n0 0 0\n1 0 0\n2 0 0\n3 0 1 2\n".to_vec(),
            "contains only degenerate faces",
        ),
    ];
    for (name, bytes, want) in cases {
        let p = write(name, &bytes);
        let err = load_mesh(&p, &ObjOptions::default())
            .err()
            .unwrap_or_else(|| panic!("{name} loaded"));
        let msg = err.to_string();
        assert!(msg.contains(name) && msg.contains(want), "{name}: {msg}");
    }
}

/// The glTF sample of `tests/data/gltf` (scripts/make_gltf_test_files.py):
/// the node hierarchy's transforms (a mirroring one included, its winding
/// restored), the material mapping, the camera, the point light at 1/683
/// W/sr per candela, and warnings for what is skipped.
#[test]
fn gltf_scene_reads_nodes_materials_camera_and_lights() {
    use kdray::scene::{Bsdf, Light};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gltf/nodes_camera.gltf");
    let loaded = load_scene_or_model(&path).unwrap();
    let w = loaded.warnings.join("\n");
    for want in [
        "spot lights are not rendered",
        "skipped 1 primitive(s) that are not triangle lists",
    ] {
        assert!(w.contains(want), "`{want}` not in:\n{w}");
    }
    let s = &loaded.scene;
    // The same scene as GLB (the buffer in the binary chunk).
    let glb = load_scene_or_model(&path.with_extension("glb")).unwrap();
    assert_eq!(glb.scene, loaded.scene);
    // Three cubes of 12, the floor's 2 and the lamp's 2; no ground added
    // (the file has a camera and lights).
    assert_eq!((s.triangles.len(), loaded.ground_triangles), (40, 0));
    let name = |t: &kdray::scene::Triangle| s.materials[t.material as usize].name.as_str();
    let cube =
        |m: &str| -> Vec<kdray::scene::Triangle> { s.triangles.iter().filter(|t| name(t) == m).copied().collect() };
    for (m, center, half) in [
        ("red", Vec3::new(-1.2, 0.5, 0.0), 0.5),
        ("gold", Vec3::new(1.2, 0.5, 0.0), 0.5),
        ("glass", Vec3::new(0.0, 0.5, -1.2), 0.4),
    ] {
        let tris = cube(m);
        assert_eq!(tris.len(), 12, "{m}");
        for t in &tris {
            let c = (t.v[0] + t.v[1] + t.v[2]) / 3.0;
            // Every face's winding faces out of its cube (the mirrored gold
            // cube's too), and its shading normals agree.
            let n = t.geometric_normal();
            assert!(n.dot(c - center) > 0.0, "{m}: a face wound inwards at {c}");
            assert!(t.normals.unwrap().iter().all(|sn| sn.dot(n) > 0.0), "{m}");
            for p in t.v {
                // The 45° turn puts the gold cube's corners at radius √2 · 0.5 in x–z.
                let r = if m == "gold" {
                    half * std::f32::consts::SQRT_2
                } else {
                    half
                };
                assert!((p - center).abs().max_element() <= r + 1e-5, "{m}: {p}");
            }
        }
    }
    let gold = cube("gold");
    assert!(
        gold.iter().any(|t| t.v.iter().any(|p| (p.x - 1.2).abs() > 0.69)),
        "the gold cube is turned 45°"
    );
    // glTF's metallic-roughness BRDF as written (no lossy mapping).
    assert_eq!(
        s.materials[cube("red")[0].material as usize].bsdf,
        Bsdf::Pbr {
            base_color: Vec3::new(0.8, 0.1, 0.1),
            metallic: 0.0,
            roughness: 0.5,
            ior: 1.5,
            transmission: 0.0,
            thin_walled: true,
        }
    );
    assert_eq!(
        s.materials[gold[0].material as usize].bsdf,
        Bsdf::Pbr {
            base_color: Vec3::new(1.0, 0.78, 0.34),
            metallic: 1.0,
            roughness: 0.1,
            ior: 1.5,
            transmission: 0.0,
            thin_walled: true,
        }
    );
    // KHR_materials_transmission without KHR_materials_volume: thin-walled.
    assert_eq!(
        s.materials[cube("glass")[0].material as usize].bsdf,
        Bsdf::Pbr {
            base_color: Vec3::ONE,
            metallic: 0.0,
            roughness: 0.0,
            ior: 1.5,
            transmission: 1.0,
            thin_walled: true,
        }
    );
    assert_eq!(
        s.materials[s.materials.iter().position(|m| m.name == "lamp").unwrap()].emission,
        Vec3::new(4.0, 3.6, 3.2)
    );
    // The camera: at its node, 12° down, yfov 0.7 rad.
    assert!(
        (s.camera.eye - Vec3::new(0.0, 1.5, 5.0)).length() < 1e-6,
        "{:?}",
        s.camera
    );
    let f = (s.camera.look_at - s.camera.eye).normalize();
    assert!((f.y + 12f32.to_radians().sin()).abs() < 1e-5, "{f}");
    assert!((s.camera.vfov_deg - 0.7f32.to_degrees()).abs() < 1e-4);
    assert_eq!(
        s.lights,
        vec![Light::Point {
            position: Vec3::new(1.0, 3.0, 2.0),
            intensity: Vec3::splat(5.0)
        }]
    );
}

/// A glTF mesh object with a `material` override puts every face on it
/// (not the file's material indices), and materials no face uses give no
/// warnings and no emission.
#[test]
fn gltf_mesh_objects_take_a_material_override() {
    let gltf = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gltf/nodes_camera.glb");
    let scene = format!(
        "[camera]\neye = [0, 1, 6]\nlook_at = [0, 0.5, 0]\n[materials.green]\ntype = \"diffuse\"\nalbedo = [0.1, 0.6, 0.1]\n\
         [[lights]]\ntype = \"point\"\nposition = [0, 5, 5]\nintensity = 10\n\
         [[objects]]\ntype = \"mesh\"\npath = \"{}\"\nmaterial = \"green\"\n",
        gltf.display()
    );
    let l = load_scene_or_model(&write("gltf_override.toml", scene.as_bytes())).unwrap();
    assert_eq!(l.scene.triangles.len(), 40);
    assert!(
        l.scene
            .triangles
            .iter()
            .all(|t| l.scene.materials[t.material as usize].name == "green")
    );
    assert!(!l.scene.has_emission(), "{:?}", l.scene.materials);
}

/// glTF 1.0 is named as such; `--write-scene` on a glTF file with its own
/// camera says why there is nothing to write.
#[test]
fn gltf_refusals_say_why() {
    let old = write("old.gltf", br#"{"asset": {"version": "1.0"}, "scenes": []}"#);
    let e = load_scene_or_model(&old).unwrap_err().to_string();
    assert!(
        e.contains("old.gltf") && e.contains("a glTF 1.0 file: kdray reads glTF 2.0"),
        "{e}"
    );
    let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gltf/nodes_camera.gltf");
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_kdray"))
        .current_dir(dir())
        .arg("render")
        .arg(&sample)
        .args([
            "--backend",
            "cpu",
            "-q",
            "--write-scene",
            "from_gltf.toml",
            "-o",
            "from_gltf.png",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success(), "{err}");
    assert!(
        err.contains("nodes_camera.gltf: --write-scene") && err.contains("its own camera or lights"),
        "{err}"
    );
}

/// The metallic × roughness sphere grid (scripts/make_pbr_test_models.py)
/// loads without a warning, every material as written: `Bsdf::Pbr` with
/// its factors (no lossy mapping).
#[test]
fn gltf_pbr_sphere_grid_maps_exactly() {
    use kdray::scene::Bsdf;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gltf/pbr_spheres.gltf");
    let loaded = load_scene_or_model(&path).unwrap();
    assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
    let s = &loaded.scene;
    let mut seen = 0;
    for m in &s.materials {
        let Some(rest) = m.name.strip_prefix("metallic ") else {
            continue;
        };
        let (metallic, roughness) = rest.split_once(" roughness ").unwrap();
        assert_eq!(
            m.bsdf,
            Bsdf::Pbr {
                base_color: Vec3::new(0.9, 0.55, 0.25),
                metallic: metallic.parse().unwrap(),
                roughness: roughness.parse().unwrap(),
                ior: 1.5,
                transmission: 0.0,
                thin_walled: true,
            },
            "{}",
            m.name
        );
        seen += 1;
    }
    assert_eq!(seen, 25);
}

/// The transmission model (scripts/make_pbr_test_models.py) loads without
/// a warning, `KHR_materials_transmission` mapped exactly onto
/// `Bsdf::Pbr`: thin-walled without `KHR_materials_volume`, the volume's
/// refracting dielectric with one (thickness 1); a `transmissionTexture`
/// and a volume's attenuation, which kdray does not apply, are each
/// warned naming the file and the material. Deliberate break tried: the
/// thin-walled flag inverted in the loader: fails at the first material.
#[test]
fn gltf_transmission_maps_exactly_and_warns_what_it_leaves_out() {
    use kdray::scene::Bsdf;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gltf/transmission_sphere.gltf");
    let loaded = load_scene_or_model(&path).unwrap();
    assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
    let by_name = |n: &str| {
        loaded
            .scene
            .materials
            .iter()
            .find(|m| m.name == n)
            .unwrap_or_else(|| panic!("no material {n}"))
            .bsdf
    };
    let pbr = |base_color: Vec3, roughness: f32, thin_walled: bool| Bsdf::Pbr {
        base_color,
        metallic: 0.0,
        roughness,
        ior: 1.5,
        transmission: 1.0,
        thin_walled,
    };
    assert_eq!(by_name("thin amber"), pbr(Vec3::new(1.0, 0.75, 0.45), 0.0, true));
    assert_eq!(
        by_name("thin frosted tinted"),
        pbr(Vec3::new(0.5, 0.8, 1.0), 0.35, true)
    );
    assert_eq!(
        by_name("glass ball (volume)"),
        pbr(Vec3::new(1.0, 0.9, 0.7), 0.02, false)
    );
    // What is not applied: said, never silent.
    let mut doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    doc["materials"][0]["extensions"]["KHR_materials_transmission"]["transmissionTexture"] =
        serde_json::json!({"index": 0});
    doc["materials"][2]["extensions"]["KHR_materials_volume"]["attenuationColor"] = serde_json::json!([1, 0.5, 0.2]);
    doc["materials"][2]["extensions"]["KHR_materials_volume"]["attenuationDistance"] = serde_json::json!(0.5);
    let dir = std::env::temp_dir().join(format!("kdray-transmission-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("warned.gltf");
    std::fs::write(&p, doc.to_string()).unwrap();
    let loaded = load_scene_or_model(&p).unwrap();
    let all = loaded.warnings.join("\n");
    println!("{all}");
    assert!(
        loaded.warnings.iter().any(|w| w.contains("warned.gltf")
            && w.contains("thin amber")
            && w.contains("transmissionTexture is not applied")),
        "{all}"
    );
    assert!(
        loaded.warnings.iter().any(|w| w.contains("warned.gltf")
            && w.contains("glass ball")
            && w.contains("attenuation")
            && w.contains("not applied")),
        "{all}"
    );
    // The factor is still used.
    assert_eq!(
        loaded
            .scene
            .materials
            .iter()
            .find(|m| m.name == "thin amber")
            .unwrap()
            .bsdf,
        pbr(Vec3::new(1.0, 0.75, 0.45), 0.0, true)
    );
    let _ = std::fs::remove_dir_all(&dir);
}
