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
    // STL is a triangle soup: the same triangles (welded by stl_io), in
    // the file's order.
    for (name, bytes) in [
        ("cube_ascii.stl", stl_ascii().into_bytes()),
        ("cube_bin.stl", stl_binary()),
    ] {
        assert_eq!(positions(&write(name, &bytes)), obj, "{name}");
    }
    // Smooth normals come from the welded vertices, as for OBJ.
    let stl = load_mesh(&dir().join("cube_bin.stl"), &ObjOptions::default()).unwrap();
    let o = load_mesh(&dir().join("cube.obj"), &ObjOptions::default()).unwrap();
    assert_eq!(
        stl.triangles.iter().map(|t| t.normals).collect::<Vec<_>>(),
        o.triangles.iter().map(|t| t.normals).collect::<Vec<_>>()
    );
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
