//! OBJ/MTL loading: polygons, relative indices, normals, materials, warnings
//! and errors with line numbers.

use kdray::math::Vec3;
use kdray::scene::{Bsdf, Material, ObjOptions, load_obj, parse_obj_str};
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).abs().max_element() < 1e-5
}

#[test]
fn quads_and_ngons_with_negative_indices_are_triangulated() {
    let m = load_obj(&data("polygons.obj"), &ObjOptions::default()).unwrap();
    // quad → 2 triangles, pentagon → 3.
    assert_eq!(m.triangles.len(), 5);
    assert!(m.warnings.is_empty(), "{:?}", m.warnings);
    // -4 -3 -2 -1 after four vertices is 1 2 3 4.
    let t0 = &m.triangles[0];
    assert_eq!(t0.v, [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0)]);
    // The pentagon's triangles all lie in z = 1 and fan from its first vertex.
    for t in &m.triangles[2..] {
        assert!(t.v.iter().all(|p| p.z == 1.0));
        assert_eq!(t.v[0], Vec3::new(0.0, 0.0, 1.0));
    }
    // Computed smooth normals of a planar polygon are its plane normal.
    for t in &m.triangles {
        let ns = t.normals.expect("smooth normals computed");
        for n in ns {
            assert!(close(n, Vec3::Z), "{n}");
        }
    }
    // No MTL: everything is on the default material.
    assert_eq!(m.materials, vec![Material::default_grey()]);
}

#[test]
fn flat_shading_drops_normals() {
    let opts = ObjOptions {
        smooth: false,
        ..ObjOptions::default()
    };
    for file in ["polygons.obj", "normals.obj"] {
        let m = load_obj(&data(file), &opts).unwrap();
        assert!(m.triangles.iter().all(|t| t.normals.is_none()), "{file}");
    }
}

#[test]
fn file_normals_are_used_and_normalized_and_materials_read() {
    let m = load_obj(&data("normals.obj"), &ObjOptions::default()).unwrap();
    assert_eq!(m.triangles.len(), 3);
    let n = m.triangles[0].normals.unwrap();
    assert!(close(n[0], Vec3::Z) && close(n[1], Vec3::Z));
    assert!(close(n[2], Vec3::new(0.0, 0.6, 0.8)));
    let n = m.triangles[1].normals.unwrap();
    assert!(close(n[2], Vec3::new(0.0, 0.6, 0.8)));
    // The third face has no vn: computed area-weighted normals (all +z here).
    let n = m.triangles[2].normals.unwrap();
    assert!(n.iter().all(|&n| close(n, Vec3::Z)));

    let names: Vec<&str> = m.materials.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["red_plastic", "chrome", "default"]);
    assert_eq!(m.triangles.iter().map(|t| t.material).collect::<Vec<_>>(), [0, 1, 2]);
    assert_eq!(
        m.materials[0].bsdf,
        Bsdf::Glossy {
            albedo: Vec3::new(0.7, 0.1, 0.1),
            specular: Vec3::splat(0.3),
            exponent: 80.0
        }
    );
    // Unknown usemtl: a warning naming the file, line and substitute.
    assert_eq!(m.warnings.len(), 1, "{:?}", m.warnings);
    let w = &m.warnings[0];
    assert!(
        w.contains("normals.obj:15") && w.contains("no_such_material") && w.contains("default material"),
        "{w}"
    );
}

#[test]
fn mtl_mapping() {
    let m = load_obj(&data("all_materials.obj"), &ObjOptions::default()).unwrap();
    let get = |name: &str| m.materials[m.materials.iter().position(|m| m.name == name).unwrap()].bsdf;
    assert_eq!(
        get("matte"),
        Bsdf::Diffuse {
            albedo: Vec3::new(0.6, 0.5, 0.4)
        }
    );
    assert!(matches!(get("red_plastic"), Bsdf::Glossy { exponent: 80.0, .. }));
    assert_eq!(
        get("chrome"),
        Bsdf::Metal {
            reflectance: Vec3::splat(0.9),
            fresnel: false,
            roughness: 0.0
        }
    );
    assert_eq!(
        get("fresnel_gold"),
        Bsdf::Metal {
            reflectance: Vec3::new(1.0, 0.78, 0.34),
            fresnel: true,
            roughness: 0.0
        }
    );
    assert_eq!(
        get("polished"),
        Bsdf::Metal {
            reflectance: Vec3::splat(0.8),
            fresnel: true,
            roughness: 0.0
        }
    );
    assert_eq!(
        get("window"),
        Bsdf::Glass {
            ior: 1.45,
            tint: Vec3::new(0.8, 0.9, 1.0),
            roughness: 0.0
        }
    );
    assert_eq!(
        get("crystal"),
        Bsdf::Glass {
            ior: 2.4,
            tint: Vec3::new(0.9, 1.0, 0.9),
            roughness: 0.0
        }
    );
    assert_eq!(
        get("grey"),
        Bsdf::Diffuse {
            albedo: Vec3::splat(0.5)
        }
    );
    assert!(m.warnings.is_empty(), "{:?}", m.warnings);
}

/// Values outside what a material can be are used clamped, as exporters
/// write them, but never silently (a TOML scene refuses them outright).
#[test]
fn out_of_range_mtl_values_are_warnings() {
    let text = "newmtl a\nKd 2 0 0\nNs -5\nNi 0\nd 1.5\nnewmtl b\nKd 0.5 0.5 0.5\nKs 1 1 1\nNs 10\n";
    let (materials, warnings) = kdray::scene::parse_mtl_str(text, Path::new("w.mtl")).unwrap();
    assert_eq!(
        warnings,
        [
            "w.mtl:2: `Kd` 2 0 0 clamped to [0, 1]",
            "w.mtl:3: `Ns` -5 is negative; 0 used",
            "w.mtl:4: `Ni` 0 is not a positive index of refraction; 1.5 used for glass",
            "w.mtl:5: `d` 1.5 clamped to [0, 1]",
        ]
    );
    assert_eq!(
        materials[0].bsdf,
        Bsdf::Diffuse {
            albedo: Vec3::new(1.0, 0.0, 0.0)
        }
    );
}

/// MTL `Ke` is read as the material's emission (rendered by the path
/// integrator): one number is grey, a negative value is 0 with a warning,
/// `Ke 0 0 0` (which exporters write into every material) emits nothing.
/// Numbers too large for f32 are "too large", not "not finite".
#[test]
fn mtl_emission_is_read() {
    let text = "newmtl a\nKd 0.5\nKe 0 0 0\nnewmtl lamp\nKe 5 5 4\nnewmtl b\nKe 1\nnewmtl c\nKe -1 2 3\n";
    let (materials, warnings) = kdray::scene::parse_mtl_str(text, Path::new("e.mtl")).unwrap();
    assert_eq!(materials.len(), 4);
    let emission: Vec<Vec3> = materials.iter().map(|m| m.emission).collect();
    assert_eq!(
        emission,
        [
            Vec3::ZERO,
            Vec3::new(5.0, 5.0, 4.0),
            Vec3::ONE,
            Vec3::new(0.0, 2.0, 3.0)
        ]
    );
    assert_eq!(warnings, ["e.mtl:9: `Ke` -1 2 3 is negative; 0 used"]);
    let e = kdray::scene::parse_mtl_str("newmtl a\nNs 1e39\n", Path::new("e.mtl")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "e.mtl:2: `Ns` value `1e39` is too large: it exceeds the limit of 1e15 in magnitude"
    );
}

#[test]
fn material_override_ignores_mtl() {
    let opts = ObjOptions {
        materials: false,
        ..ObjOptions::default()
    };
    let m = load_obj(&data("missing_mtl.obj"), &opts).unwrap();
    assert!(m.warnings.is_empty(), "no MTL is read: {:?}", m.warnings);
    assert!(m.triangles.iter().all(|t| t.material == 0));
}

#[test]
fn missing_mtl_is_a_warning() {
    let m = load_obj(&data("missing_mtl.obj"), &ObjOptions::default()).unwrap();
    assert_eq!(m.triangles.len(), 1);
    assert_eq!(m.materials, vec![Material::default_grey()]);
    let w = m.warnings.join("\n");
    assert!(
        w.contains("missing_mtl.obj:1") && w.contains("does_not_exist.mtl") && w.contains("default material"),
        "{w}"
    );
}

fn obj_err(name: &str) -> String {
    load_obj(&data(name), &ObjOptions::default()).unwrap_err().to_string()
}

#[test]
fn index_out_of_range_names_the_line() {
    let e = obj_err("bad_index.obj");
    assert!(
        e.contains("bad_index.obj:6:") && e.contains("index 7 out of range"),
        "{e}"
    );
}

#[test]
fn non_numeric_vertex_names_the_line() {
    let e = obj_err("bad_vertex.obj");
    assert!(
        e.contains("bad_vertex.obj:3:") && e.contains("`one` is not a number"),
        "{e}"
    );
}

#[test]
fn empty_mesh_is_an_error() {
    let e = obj_err("no_faces.obj");
    assert!(e.contains("no_faces.obj") && e.contains("no faces"), "{e}");
}

#[test]
fn bad_mtl_names_the_mtl_line() {
    let e = obj_err("bad_mtl.obj");
    assert!(
        e.contains("bad.mtl:2:") && e.contains("`Kd` needs 1 or 3 numbers"),
        "{e}"
    );
}

#[test]
fn missing_obj_file_is_an_error() {
    let e = obj_err("nope.obj");
    assert!(e.contains("nope.obj") && e.contains("cannot read OBJ file"), "{e}");
}

#[test]
fn malformed_lines_are_errors_not_panics() {
    let f = Path::new("inline.obj");
    let o = ObjOptions::default();
    let cases = [
        ("v 0 0\nf 1 1 1\n", 1, "2 coordinates"),
        ("v 0 0 nan\n", 1, "not a finite number"),
        // 1e39 is finite (only too large for f32): said as such.
        ("v 0 0 1e39\n", 1, "`1e39` is too large: it exceeds the limit of 1e15"),
        (
            "v 0 0 -1e400\n",
            1,
            "`-1e400` is too large: it exceeds the limit of 1e15",
        ),
        ("v 0 0 -inf\n", 1, "`-inf` is not a finite number"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", 4, "index 0 is invalid"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -4 1 2\n", 4, "out of range"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", 4, "at least 3"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", 4, "not an integer"),
        (
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1//1 2//1 3//1\n",
            4,
            "normal index 1 out of range",
        ),
        (
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1 2/1 3/1\n",
            4,
            "texture coordinate index 1 out of range",
        ),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/// 2 3\n", 4, "more than 3 parts"),
        (
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 99999999999999999999 2 3\n",
            4,
            "index 99999999999999999999 out of range",
        ),
        (
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -9223372036854775808 2 3\n",
            4,
            "out of range",
        ),
        ("usemtl\n", 1, "needs a material name"),
        ("mtllib\n", 1, "needs a file name"),
    ];
    for (text, line, phrase) in cases {
        let e = parse_obj_str(text, f, &o).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("inline.obj:{line}:")) && e.contains(phrase),
            "{text:?}: {e}"
        );
    }
}

#[test]
fn degenerate_faces_are_dropped_with_a_warning() {
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\n";
    let m = parse_obj_str(text, Path::new("d.obj"), &ObjOptions::default()).unwrap();
    assert_eq!(m.triangles.len(), 1);
    assert!(m.warnings[0].contains("1 degenerate"), "{:?}", m.warnings);
    // Comments, CRLF line ends, unknown statements and vertex colours are fine.
    let text =
        "# c\r\nv 0 0 0 1 0 0\r\nv 1 0 0 # trailing\r\nv 0 1 0\r\no thing\r\ng grp\r\ns 1\r\nl 1 2\r\nf 1 2 3\r\n";
    let m = parse_obj_str(text, Path::new("c.obj"), &ObjOptions::default()).unwrap();
    assert_eq!(m.triangles.len(), 1);
    // Grouping and smoothing draw nothing: no warning. The `l` element has
    // geometry kdray leaves out: one warning, at its line.
    assert_eq!(
        m.warnings,
        ["c.obj:8: 1 line element (`l`) ignored, the first here: kdray renders faces only"]
    );
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\np 1\nl 1 2\np 2 3\nl 2 3\nl 3 1\nf 1 2 3\n";
    let m = parse_obj_str(text, Path::new("e.obj"), &ObjOptions::default()).unwrap();
    assert_eq!(
        m.warnings,
        [
            "e.obj:4: 2 point elements (`p`) ignored, the first here: kdray renders faces only",
            "e.obj:5: 3 line elements (`l`) ignored, the first here: kdray renders faces only",
        ]
    );
}

#[test]
fn smooth_normals_are_area_weighted() {
    // Vertex 1 is shared by a big triangle facing +z and a small one facing -x.
    let text = "v 0 0 0\nv 4 0 0\nv 0 4 0\nv 0 0 -1\nv 0 1 0\nf 1 2 3\nf 1 5 4\n";
    let m = parse_obj_str(text, Path::new("w.obj"), &ObjOptions::default()).unwrap();
    let n = m.triangles[0].normals.unwrap()[0];
    // Areas 8 and 0.5: the weighted sum is (-0.5·2, 0, 8·2) → mostly +z.
    assert!(close(n, Vec3::new(-1.0, 0.0, 16.0).normalize()), "{n}");
    assert!((n.length() - 1.0).abs() < 1e-6);
}

#[test]
fn shipped_meshes_load() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/meshes");
    for (name, tris) in [("cow.obj", 5804), ("dragknob.obj", 318), ("bunny00.obj", 75408)] {
        let m = load_obj(&dir.join(name), &ObjOptions::default()).unwrap();
        assert!(
            m.triangles.len() <= tris && m.triangles.len() > tris * 99 / 100,
            "{name}"
        );
        assert!(m.triangles.iter().all(|t| {
            t.normals
                .is_some_and(|ns| ns.iter().all(|n| (n.length() - 1.0).abs() < 1e-4))
        }));
    }
}
