//! Mesh files other than OBJ: PLY (ASCII and binary, either endianness;
//! read by the `ply-rs-bw` crate), STL (ASCII and binary; `stl_io`) and OFF
//! (read here: a few lines of text). Each becomes an [`ObjModel`] through
//! the same triangle builder as OBJ ([`IndexedMesh`]), so normals,
//! degenerate faces and errors behave alike. These formats carry no
//! materials: their triangles get [`Material::default_grey`] (a scene's `mesh`
//! object can name one).

use super::error::{read_input, reject_binary};
use super::indexed::{Face, IndexedMesh};
use super::obj::{ObjModel, ObjOptions, load_obj};
use super::{MAX_MAGNITUDE, Material, SceneError};
use crate::math::Vec3;
use std::path::Path;

/// The model file extensions kdray reads (lower case), OBJ first.
pub const MODEL_EXTENSIONS: [&str; 6] = ["obj", "ply", "stl", "off", "gltf", "glb"];

/// True when `path` names a model file kdray reads (by extension, any case).
pub fn is_model_file(path: &Path) -> bool {
    extension(path).is_some_and(|e| MODEL_EXTENSIONS.contains(&e.as_str()))
}

fn extension(path: &Path) -> Option<String> {
    path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase)
}

/// Loads a mesh file of any kind kdray reads, chosen by its extension
/// (OBJ with its MTL materials when `opts.materials`).
pub fn load_mesh(path: &Path, opts: &ObjOptions) -> Result<ObjModel, SceneError> {
    match extension(path).as_deref() {
        Some("obj") => load_obj(path, opts),
        Some("ply") => load_ply(path, opts),
        Some("stl") => load_stl(path, opts),
        Some("off") => load_off(path, opts),
        Some("gltf" | "glb") => {
            // A mesh object takes the geometry and materials; the scene file
            // has its own camera and lights.
            let g = super::gltf::load_gltf(path, opts)?;
            let mut model = g.model;
            if g.camera.is_some() || !g.lights.is_empty() {
                model.warnings.push(format!(
                    "{}: the file's camera and lights are not used by a scene's mesh object (the scene file has its own)",
                    path.display()
                ));
            }
            Ok(model)
        }
        _ => Err(SceneError::in_file(
            path,
            "unknown mesh file type: expected .obj, .ply, .stl, .off, .gltf or .glb",
        )),
    }
}

fn model(mesh: IndexedMesh, file: &Path, what: &str, opts: &ObjOptions) -> Result<ObjModel, SceneError> {
    if mesh.faces.is_empty() {
        return Err(SceneError::in_file(file, format!("{what} contains no faces")));
    }
    mesh.into_model(file, what, opts.smooth, vec![Material::default_grey()], Vec::new())
}

/// Checks a vertex position (`which` names it in the error).
fn check_position(file: &Path, p: Vec3, which: impl FnOnce() -> String) -> Result<Vec3, SceneError> {
    if p.is_finite() && p.abs().max_element() <= MAX_MAGNITUDE {
        Ok(p)
    } else {
        Err(SceneError::in_file(
            file,
            format!(
                "{}: position {p} is not finite or exceeds {MAX_MAGNITUDE:e} in magnitude",
                which()
            ),
        ))
    }
}

/// Fan-triangulates polygon `poly` (vertex indices) into `faces`, checking
/// the indices against `n` vertices.
fn push_polygon(
    faces: &mut Vec<Face>,
    poly: &[i64],
    n: usize,
    err: impl Fn(String) -> SceneError,
) -> Result<(), SceneError> {
    if poly.len() < 3 {
        return Err(err(format!(
            "a face needs at least 3 vertices, this one has {}",
            poly.len()
        )));
    }
    let mut idx = Vec::with_capacity(poly.len());
    for &i in poly {
        if i < 0 || i as u64 >= n as u64 {
            return Err(err(format!(
                "vertex index {i} is out of range (the file has {n} vertices)"
            )));
        }
        idx.push(i as usize);
    }
    for k in 1..idx.len() - 1 {
        faces.push(([idx[0], idx[k], idx[k + 1]], None, 0));
    }
    Ok(())
}

fn load_ply(path: &Path, opts: &ObjOptions) -> Result<ObjModel, SceneError> {
    let bytes = read_input(path, "PLY file", u64::MAX)?;
    parse_ply_bytes(&bytes, path, opts)
}

/// Parses a PLY file's bytes (ASCII or binary; `path` only names it in
/// messages): `vertex` elements with `x y z` (and `nx ny nz`), `face`
/// elements with a `vertex_indices` (or `vertex_index`) list.
pub fn parse_ply_bytes(bytes: &[u8], path: &Path, opts: &ObjOptions) -> Result<ObjModel, SceneError> {
    use ply_rs_bw::parser::Parser;
    use ply_rs_bw::ply::{DefaultElement, Property};
    let parser = Parser::<DefaultElement>::new();
    let ply = parser
        .read_ply(&mut &bytes[..])
        .map_err(|e| ply_error(path, bytes, &e.to_string()))?;
    let scalar = |p: &Property| p.to_f32_lossy();
    let vertices = ply
        .payload
        .get("vertex")
        .ok_or_else(|| SceneError::in_file(path, "PLY file has no `vertex` element"))?;
    let mut positions = Vec::with_capacity(vertices.len());
    let mut normals = Vec::new();
    let has_normals = vertices
        .first()
        .is_some_and(|v| ["nx", "ny", "nz"].iter().all(|k| v.contains_key(*k)));
    for (i, v) in vertices.iter().enumerate() {
        let get = |k: &str| v.get(k).and_then(scalar);
        let (Some(x), Some(y), Some(z)) = (get("x"), get("y"), get("z")) else {
            return Err(SceneError::in_file(
                path,
                format!("PLY vertex {i} lacks a numeric x, y or z property"),
            ));
        };
        positions.push(check_position(path, Vec3::new(x, y, z), || format!("PLY vertex {i}"))?);
        if has_normals {
            normals.push(Vec3::new(
                get("nx").unwrap_or(0.0),
                get("ny").unwrap_or(0.0),
                get("nz").unwrap_or(0.0),
            ));
        }
    }
    let mut faces = Vec::new();
    if let Some(elements) = ply.payload.get("face") {
        for (f, e) in elements.iter().enumerate() {
            let list = e.get("vertex_indices").or_else(|| e.get("vertex_index"));
            let poly: Vec<i64> = match list {
                Some(Property::ListChar(v)) => v.iter().map(|&i| i as i64).collect(),
                Some(Property::ListUChar(v)) => v.iter().map(|&i| i as i64).collect(),
                Some(Property::ListShort(v)) => v.iter().map(|&i| i as i64).collect(),
                Some(Property::ListUShort(v)) => v.iter().map(|&i| i as i64).collect(),
                Some(Property::ListInt(v)) => v.iter().map(|&i| i as i64).collect(),
                Some(Property::ListUInt(v)) => v.iter().map(|&i| i as i64).collect(),
                _ => {
                    return Err(SceneError::in_file(
                        path,
                        format!("PLY face {f} has no integer `vertex_indices` list"),
                    ));
                }
            };
            push_polygon(&mut faces, &poly, positions.len(), |m| {
                SceneError::in_file(path, format!("PLY face {f}: {m}"))
            })?;
        }
    }
    // Vertex normals apply per vertex: the faces' normal indices are their
    // position indices.
    if has_normals {
        for f in &mut faces {
            f.1 = Some(f.0);
        }
    }
    let mut model = model(
        IndexedMesh::untextured(positions, normals, faces),
        path,
        "PLY file",
        opts,
    )?;
    let ignored: Vec<&str> = ["red", "green", "blue"]
        .into_iter()
        .filter(|k| vertices.first().is_some_and(|v| v.contains_key(*k)))
        .collect();
    if !ignored.is_empty() {
        model.warnings.push(format!(
            "{}: PLY vertex colours are not rendered; the mesh uses one material",
            path.display()
        ));
    }
    Ok(model)
}

/// `ply-rs-bw`'s error as one line. Its `Line N: ` prefix is a line of the
/// file for ASCII PLY and becomes the error's location; in a binary file
/// it counts header lines only and is dropped. Continuation lines
/// (`Error: …`, `String: '…'`) are joined with `; `.
fn ply_error(path: &Path, bytes: &[u8], message: &str) -> SceneError {
    let one_line = message
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && *l != "'")
        .collect::<Vec<_>>()
        .join("; ");
    let ascii = bytes.windows(12).take(256).any(|w| w == b"format ascii");
    let located = one_line.strip_prefix("Line ").and_then(|rest| {
        let (n, msg) = rest.split_once(": ")?;
        Some((n.parse::<usize>().ok()?, msg.to_owned()))
    });
    match located {
        Some((line, msg)) if ascii => SceneError::at_line(path, line, format!("not a valid PLY file: {msg}")),
        Some((_, msg)) => SceneError::in_file(path, format!("not a valid PLY file: {msg}")),
        None => SceneError::in_file(path, format!("not a valid PLY file: {one_line}")),
    }
}

fn load_stl(path: &Path, opts: &ObjOptions) -> Result<ObjModel, SceneError> {
    let bytes = read_input(path, "STL file", u64::MAX)?;
    parse_stl_bytes(&bytes, path, opts)
}

/// Parses an STL file's bytes (ASCII or binary; `path` only names it in
/// messages). Vertices are welded by `stl_io` (exactly equal positions).
pub fn parse_stl_bytes(bytes: &[u8], path: &Path, opts: &ObjOptions) -> Result<ObjModel, SceneError> {
    let mesh = stl_io::read_stl(&mut std::io::Cursor::new(bytes))
        .map_err(|e| SceneError::in_file(path, format!("not a valid STL file: {e}")))?;
    let mut positions = Vec::with_capacity(mesh.vertices.len());
    for (i, v) in mesh.vertices.iter().enumerate() {
        let p = Vec3::from(v.0);
        positions.push(check_position(path, p, || {
            format!("STL vertex {i} (counting distinct vertices in file order)")
        })?);
    }
    let n = positions.len();
    let mut faces = Vec::with_capacity(mesh.faces.len());
    for (f, t) in mesh.faces.iter().enumerate() {
        let poly = t.vertices.map(|i| i as i64);
        push_polygon(&mut faces, &poly, n, |m| {
            SceneError::in_file(path, format!("STL facet {f}: {m}"))
        })?;
    }
    // The facet normals are per face (flat): shading uses the welded
    // vertices' area-weighted normals instead, as for OBJ without normals.
    model(
        IndexedMesh::untextured(positions, Vec::new(), faces),
        path,
        "STL file",
        opts,
    )
}

fn load_off(path: &Path, opts: &ObjOptions) -> Result<ObjModel, SceneError> {
    let bytes = read_input(path, "OFF file", u64::MAX)?;
    reject_binary(path, &bytes, "OFF file")?;
    let text = String::from_utf8_lossy(&bytes);
    parse_off_str(&text, path, opts)
}

/// Parses OFF text (`OFF`, then `vertices faces edges`, the vertices, and
/// the faces as `n i0 i1 …`; `#` comments; colours after a face's indices
/// are ignored). Errors name the line.
pub fn parse_off_str(text: &str, path: &Path, opts: &ObjOptions) -> Result<ObjModel, SceneError> {
    // Every word with its line number, comments removed.
    let mut words = text
        .lines()
        .enumerate()
        .flat_map(|(i, l)| {
            let l = l.split('#').next().unwrap_or("");
            l.split_whitespace().map(move |w| (i + 1, w))
        })
        .peekable();
    let err = |line: usize, m: String| SceneError::at_line(path, line, m);
    match words.next() {
        Some((_, "OFF")) => {}
        Some((line, w)) if w.ends_with("OFF") => {
            return Err(err(
                line,
                format!(
                    "`{w}` files (colours, normals or texture coordinates per vertex) are not read; kdray reads plain `OFF`"
                ),
            ));
        }
        Some((line, w)) => return Err(err(line, format!("expected the `OFF` header, found `{w}`"))),
        None => return Err(SceneError::in_file(path, "empty OFF file")),
    }
    let mut count = |what: &str| -> Result<(usize, u64), SceneError> {
        match words.next() {
            Some((line, w)) => w
                .parse::<u64>()
                .map(|v| (line, v))
                .map_err(|_| err(line, format!("the {what} count `{w}` is not a whole number"))),
            None => Err(SceneError::in_file(
                path,
                format!("OFF file ends before its {what} count"),
            )),
        }
    };
    let (line_nv, nv) = count("vertex")?;
    let (line_nf, nf) = count("face")?;
    count("edge")?;
    // A count larger than the file could hold is a broken header, refused
    // before any allocation (each vertex needs at least 6 bytes: "0 0 0\n").
    if nv > text.len() as u64 / 6 + 1 {
        return Err(err(
            line_nv,
            format!("{nv} vertices cannot fit in a {}-byte file", text.len()),
        ));
    }
    if nf > text.len() as u64 / 4 + 1 {
        return Err(err(
            line_nf,
            format!("{nf} faces cannot fit in a {}-byte file", text.len()),
        ));
    }
    let number = |words: &mut dyn Iterator<Item = (usize, &str)>, what: &str| -> Result<(usize, f64), SceneError> {
        match words.next() {
            Some((line, w)) => w
                .parse::<f64>()
                .map(|v| (line, v))
                .map_err(|_| err(line, format!("{what}: `{w}` is not a number"))),
            None => Err(SceneError::in_file(path, format!("OFF file ends inside {what}"))),
        }
    };
    let mut positions = Vec::with_capacity(nv as usize);
    for i in 0..nv {
        let what = format!("vertex {i}");
        let (line, x) = number(&mut words, &what)?;
        let (_, y) = number(&mut words, &what)?;
        let (_, z) = number(&mut words, &what)?;
        let p = Vec3::new(x as f32, y as f32, z as f32);
        if !(x.abs() <= MAX_MAGNITUDE as f64 && y.abs() <= MAX_MAGNITUDE as f64 && z.abs() <= MAX_MAGNITUDE as f64) {
            return Err(err(
                line,
                format!("vertex {i}: a coordinate is not finite or exceeds {MAX_MAGNITUDE:e}"),
            ));
        }
        positions.push(p);
    }
    let mut faces = Vec::new();
    for f in 0..nf {
        let what = format!("face {f}");
        let (line, k) = number(&mut words, &what)?;
        if k.fract() != 0.0 || !(3.0..=1e6).contains(&k) {
            return Err(err(
                line,
                format!("face {f}: a face needs a whole number of at least 3 vertices, not {k}"),
            ));
        }
        let mut poly = Vec::with_capacity(k as usize);
        for _ in 0..k as usize {
            let (_, i) = number(&mut words, &what)?;
            if i.fract() != 0.0 {
                return Err(err(line, format!("face {f}: vertex index {i} is not a whole number")));
            }
            poly.push(i as i64);
        }
        push_polygon(&mut faces, &poly, positions.len(), |m| {
            err(line, format!("face {f}: {m}"))
        })?;
        // Anything after the indices on the face's line (a colour) is
        // skipped: the next face starts on a later line.
        while words.peek().is_some_and(|(l, _)| *l == line) {
            words.next();
        }
    }
    model(
        IndexedMesh::untextured(positions, Vec::new(), faces),
        path,
        "OFF file",
        opts,
    )
}
