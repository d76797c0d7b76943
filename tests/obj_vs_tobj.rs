//! Differential test of our OBJ parser against `tobj`, the reference loader:
//! on well-formed files (the shipped meshes and the polygon/normal fixtures)
//! both must produce the same triangles with the same vertex positions and
//! normals, in the same order.

use kdray::math::Vec3;
use kdray::scene::{ObjOptions, load_obj};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Triangles of `path` as tobj sees them: fan-triangulated positions and,
/// where the file has them, normals. Zero-area triangles are left out, as
/// our loader drops them (with a warning).
fn tobj_triangles(path: &Path) -> Vec<([Vec3; 3], Option<[Vec3; 3]>)> {
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ..Default::default()
    };
    // Geometry only: tobj 4.0.5 panics on MTL lines such as `Kd 0.5` (one
    // grey value), which our fixtures use, so its MTL loader is not called.
    let mut reader = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let (models, _) =
        tobj::load_obj_buf(&mut reader, &opts, |_| Err(tobj::LoadError::OpenFileFailed)).expect("tobj loads the file");
    let mut out = Vec::new();
    for m in models {
        let mesh = &m.mesh;
        let pos = |i: u32| Vec3::from_slice(&mesh.positions[3 * i as usize..3 * i as usize + 3]);
        let nrm = |i: u32| Vec3::from_slice(&mesh.normals[3 * i as usize..3 * i as usize + 3]).normalize();
        for (t, face) in mesh.indices.chunks_exact(3).enumerate() {
            let v = [pos(face[0]), pos(face[1]), pos(face[2])];
            if (v[1] - v[0]).cross(v[2] - v[0]).length_squared() == 0.0 {
                continue;
            }
            let n = (!mesh.normal_indices.is_empty()).then(|| {
                let ni = &mesh.normal_indices[3 * t..3 * t + 3];
                [nrm(ni[0]), nrm(ni[1]), nrm(ni[2])]
            });
            out.push((v, n));
        }
    }
    out
}

/// `no_vn`: faces written without `vn` in a file that has normals. tobj
/// gives them the normals of other corners that share the position index;
/// we compute smooth normals instead, so their normals are not compared.
fn assert_same(path: &Path, no_vn: &[usize]) {
    let ours = load_obj(
        path,
        &ObjOptions {
            smooth: true,
            materials: false,
        },
    )
    .expect("our loader reads the file");
    let theirs = tobj_triangles(path);
    assert_eq!(
        ours.triangles.len(),
        theirs.len(),
        "{}: triangle counts differ",
        path.display()
    );
    for (i, (a, (v, n))) in ours.triangles.iter().zip(&theirs).enumerate() {
        assert_eq!(&a.v, v, "{}: triangle {i} positions differ", path.display());
        if let Some(n) = n.filter(|_| !no_vn.contains(&i)) {
            let an = a.normals.expect("file normals are kept");
            for k in 0..3 {
                assert!(
                    (an[k] - n[k]).length() < 1e-6,
                    "{}: triangle {i} normal {k}: {:?} vs {:?}",
                    path.display(),
                    an[k],
                    n[k]
                );
            }
        }
    }
}

#[test]
fn shipped_meshes_match_tobj() {
    let dir = root().join("scenes/meshes");
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).expect("scenes/meshes exists") {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "obj") {
            assert_same(&path, &[]);
            checked += 1;
        }
    }
    assert!(checked >= 3, "only {checked} meshes found in {}", dir.display());
}

#[test]
fn polygons_negative_indices_and_normals_match_tobj() {
    assert_same(&root().join("tests/data/polygons.obj"), &[]);
    assert_same(&root().join("tests/data/normals.obj"), &[2]);
}
