//! glTF 2.0 input (`.gltf` with its `.bin` buffers or data URIs, and
//! `.glb`), parsed and validated by the `gltf` crate; kdray walks the
//! default scene's node hierarchy itself.
//!
//! What is read (the mapping is in the README, "glTF"):
//! - meshes under the nodes' world transforms: indexed or plain
//!   `TRIANGLES` primitives (other modes are warned and skipped), their
//!   normals when present (else computed, as for OBJ), mirrored transforms
//!   with their winding restored;
//! - PBR metallic-roughness materials as glTF's BRDF itself, `Bsdf::Pbr`
//!   ([`map_material`]), emission (`emissiveFactor` ×
//!   `KHR_materials_emissive_strength`), base-colour textures (PNG or
//!   JPEG, from a file, a data URI or a buffer view; the sampler's wrap
//!   modes; the texture coordinate set the material names), tangent-space
//!   normal maps (`normalTexture` with its scale; tangents from `TANGENT`
//!   or MikkTSpace's, [`super::normal_map`]);
//! - `doubleSided`: not read. kdray shades both sides of every surface
//!   (single-sided back faces render, as in Cycles and pbrt), and the
//!   shading normal of a back face, normal map included, is flipped to the
//!   viewer as a whole: what glTF asks of double-sided materials;
//! - the first camera met in the hierarchy (perspective; orthographic is
//!   warned and the framed camera used);
//! - `KHR_lights_punctual` point lights (candela → W/sr at 683 lm/W); spot
//!   and directional lights are warned and skipped.
//!
//! Hostile files: every accessor is checked (type, component type, count,
//! and that its elements lie inside its buffer view) before the crate's
//! reader touches it, every index against the vertex count, every number
//! for finiteness; external buffers must be regular files, and a hierarchy
//! that visits a node twice (a cycle or a shared child, which glTF forbids)
//! is an error, never a hang.

use super::error::read_input;
use super::indexed::{Face, IndexedMesh};
use super::obj::{ObjModel, ObjOptions};
use super::{
    Alpha, Bsdf, Camera, Encoding, Light, MAX_MAGNITUDE, MAX_TEXCOORD, Material, MaterialMaps, SceneError, Texture,
    TextureRef, UvTransform, Wrap,
};
use super::{NormalMap, mikktspace_tangents};
use crate::math::{Vec2, Vec3};
use glam::{Mat3, Mat4, Vec4};
use std::path::Path;

/// A glTF file as kdray reads it: the geometry and materials, and the
/// camera and lights it carries (if any).
#[derive(Clone, Debug)]
pub struct GltfModel {
    pub model: ObjModel,
    pub camera: Option<Camera>,
    pub lights: Vec<Light>,
}

/// Watts per lumen's inverse: glTF gives point lights in candela (lm/sr);
/// kdray's point intensity is radiometric (W/sr), at the 683 lm/W of the
/// photometric definition (what Blender's exporter uses the other way).
const LUMENS_PER_WATT: f32 = 683.0;

/// The most triangles a glTF scene may instance (meshes referenced by many
/// nodes count each time): past it the file is refused before memory runs
/// out (about 100 bytes a triangle once built).
const MAX_TRIANGLES: usize = 100_000_000;

/// Loads a `.gltf` or `.glb` file; external buffers resolve against its
/// directory.
pub fn load_gltf(path: &Path, opts: &ObjOptions) -> Result<GltfModel, SceneError> {
    let bytes = read_input(path, "glTF file", u64::MAX)?;
    parse_gltf_bytes(&bytes, path, path.parent(), opts)
}

/// Parses glTF bytes (JSON or binary). `base` is the folder external buffer
/// URIs resolve against; `None` refuses external buffers (the fuzzers).
pub fn parse_gltf_bytes(
    bytes: &[u8],
    file: &Path,
    base: Option<&Path>,
    opts: &ObjOptions,
) -> Result<GltfModel, SceneError> {
    let err = |m: String| SceneError::in_file(file, m);
    let invalid = |e: gltf::Error| {
        err(format!(
            "not a valid glTF 2.0 file: {}",
            e.to_string().trim_end_matches(';')
        ))
    };
    // The crate subtracts the header size from the GLB's declared length
    // unchecked (gltf 1.4.1, binary.rs:252): a length below 12 is refused
    // here.
    if bytes.starts_with(b"glTF")
        && let Some(len) = bytes.get(8..12).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        && len < 12
    {
        return Err(err(format!(
            "not a valid glTF 2.0 file: its GLB header declares {len} bytes, less than the header's 12"
        )));
    }
    let gltf::Gltf { document, blob } = gltf::Gltf::from_slice_without_validation(bytes).map_err(invalid)?;
    // The crate's validation indexes the accessors by each primitive's
    // POSITION attribute without a bounds check (gltf-json 1.4.1,
    // mesh.rs:151): out-of-range attribute references are refused first.
    let json = document.into_json();
    if !json.asset.version.starts_with("2.") {
        return Err(err(format!(
            "a glTF {} file: kdray reads glTF 2.0 (re-export it as glTF 2.0)",
            json.asset.version
        )));
    }
    for (m, mesh) in json.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            if let Some(bad) = prim.attributes.values().find(|i| i.value() >= json.accessors.len()) {
                return Err(err(format!(
                    "not a valid glTF 2.0 file: meshes[{m}].primitives[{p}] refers to accessor {}, but there are {}",
                    bad.value(),
                    json.accessors.len()
                )));
            }
        }
    }
    let document = gltf::Document::from_json(json).map_err(invalid)?;
    let buffers = load_buffers(&document, blob, file, base)?;
    let mut warnings = Vec::new();
    // Extensions the file uses that kdray does not read (clearcoat, sheen,
    // …): said once, so their effect missing from the image is not silent.
    let unread: Vec<&str> = document
        .extensions_used()
        .filter(|e| !READ_EXTENSIONS.contains(e))
        .collect();
    if !unread.is_empty() {
        warnings.push(format!(
            "{}: glTF extension{} {} not read: the image lacks what {} add",
            file.display(),
            if unread.len() == 1 { "" } else { "s" },
            unread.join(", "),
            if unread.len() == 1 { "it would" } else { "they would" },
        ));
    }

    let (materials, names, emission, notes, slots) = if opts.materials {
        materials(&document, file)?
    } else {
        // A scene's `material` override: every face on material 0.
        Default::default()
    };
    let default_material = materials.len() as u32;
    let alphas = if opts.materials {
        let (alphas, notes) = alpha_modes(&document, file)?;
        warnings.extend(notes);
        alphas
    } else {
        Vec::new()
    };

    let scene = document
        .default_scene()
        .or_else(|| document.scenes().next())
        .ok_or_else(|| err("the glTF file has no scene".into()))?;
    let mut mesh = IndexedMesh {
        positions: Vec::new(),
        normals: Vec::new(),
        faces: Vec::new(),
        texcoords: Vec::new(),
        face_texcoords: Vec::new(),
        face_tangents: Vec::new(),
    };
    let mut camera = None;
    let mut lights = Vec::new();
    let mut visited = vec![false; document.nodes().len()];
    let mut skipped_modes = 0usize;
    // Reversed onto the stack, so nodes are visited in document order (the
    // first camera met is the first in the file's hierarchy).
    let mut stack: Vec<(gltf::Node, Mat4)> = scene.nodes().map(|n| (n, Mat4::IDENTITY)).collect();
    stack.reverse();
    let mut camera_seen = false;
    while let Some((node, parent)) = stack.pop() {
        let seen = visited
            .get_mut(node.index())
            .ok_or_else(|| err(format!("node {} does not exist", node.index())))?;
        if std::mem::replace(seen, true) {
            return Err(err(format!(
                "node {} is reached twice in the hierarchy (a cycle, or a node with two parents, which glTF forbids)",
                node.index()
            )));
        }
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        let world = parent * local;
        if !world.is_finite() {
            return Err(err(format!("node {}: its transform is not finite", node.index())));
        }
        if let Some(m) = node.mesh() {
            for p in m.primitives() {
                if p.mode() != gltf::mesh::Mode::Triangles {
                    skipped_modes += 1;
                    continue;
                }
                let material = match p.material().index() {
                    Some(i) if opts.materials => i as u32,
                    _ => default_material,
                };
                // The coordinate set the material's textures read.
                let uv_set = slots.get(material as usize).and_then(uv_set_of);
                let normal_mapped = slots.get(material as usize).is_some_and(|s| s[SLOT_NORMAL].is_some());
                add_primitive(
                    &mut mesh,
                    &p,
                    &buffers,
                    world,
                    (material, uv_set, normal_mapped),
                    file,
                    node.index(),
                )?;
            }
        }
        if let Some(c) = node.camera()
            && !std::mem::replace(&mut camera_seen, true)
        {
            camera = camera_of(&c, world, file, node.index(), &mut warnings)?;
        }
        if let Some(l) = node.light() {
            lights.extend(light_of(&l, world, file, node.index(), &mut warnings)?);
        }
        let first_child = stack.len();
        stack.extend(node.children().map(|c| (c, world)));
        stack[first_child..].reverse();
    }
    if skipped_modes > 0 {
        warnings.push(format!(
            "{}: skipped {skipped_modes} primitive(s) that are not triangle lists (points, lines, strips or fans)",
            file.display()
        ));
    }
    if mesh.faces.is_empty() {
        return Err(err("the glTF scene has no triangles".into()));
    }
    // Notes and emission of the materials some triangle uses only (a file
    // may define materials nothing uses).
    let mut used = vec![false; materials.len() + 1];
    for f in &mesh.faces {
        used[f.2 as usize] = true;
    }
    for (k, note) in notes.into_iter().enumerate() {
        if let (true, Some(note)) = (used[k], note) {
            warnings.push(format!("{}: material `{}`: {note}", file.display(), names[k]));
        }
    }
    // Decode the textures of the materials in use, each image, wrap mode
    // and encoding once.
    let mut textures = Vec::new();
    let mut material_textures: Vec<[Option<TextureRef>; SLOT_COUNT]> = vec![[None; SLOT_COUNT]; materials.len()];
    let mut decoded = std::collections::HashMap::new();
    for (k, material_slots) in slots.iter().enumerate() {
        if !used[k] {
            continue;
        }
        for (slot, info) in material_slots.iter().enumerate() {
            let Some(info) = info else { continue };
            let Some(texture) = document.textures().nth(info.texture) else {
                continue;
            };
            let sampler = texture.sampler();
            let wrap = [wrap_mode(sampler.wrap_s()), wrap_mode(sampler.wrap_t())];
            let encoding = SLOTS[slot].encoding;
            let key = (texture.source().index(), wrap, encoding);
            let index = match decoded.get(&key) {
                Some(&i) => i,
                None => {
                    let i = match image_texture(&texture.source(), &buffers, file, base, wrap, encoding) {
                        Ok((t, notes)) => {
                            warnings.extend(
                                notes
                                    .into_iter()
                                    .map(|n| format!("{}: image {}: {n}", file.display(), key.0)),
                            );
                            textures.push(t);
                            Some((textures.len() - 1) as u32)
                        }
                        Err(e) => {
                            warnings.push(format!(
                                "{}: the {} texture of material `{}` (image {}) cannot be used: {e}; {} used instead",
                                file.display(),
                                SLOTS[slot].name,
                                names[k],
                                key.0,
                                SLOTS[slot].fallback
                            ));
                            None
                        }
                    };
                    decoded.insert(key, i);
                    i
                }
            };
            material_textures[k][slot] = index.map(|texture| TextureRef {
                texture,
                transform: info.transform,
            });
        }
    }
    let textured = |m: u32| {
        material_textures
            .get(m as usize)
            .is_some_and(|s| s.iter().any(Option::is_some))
    };
    let bare = (mesh.faces.iter().zip(&mesh.face_texcoords))
        .filter(|(f, t)| textured(f.2) && t.is_none())
        .count();
    if bare > 0 {
        warnings.push(format!(
            "{}: {bare} triangle(s) use a textured material but their primitive has no TEXCOORD attribute for it; \
             they show the base colour factor",
            file.display()
        ));
    }
    // A normal map without texture coordinates cannot be read: ignored on
    // those triangles, said (their shading normal is the mesh's own).
    let unmapped = (mesh.faces.iter().zip(&mesh.face_texcoords))
        .filter(|(f, t)| {
            t.is_none()
                && material_textures
                    .get(f.2 as usize)
                    .is_some_and(|s| s[SLOT_NORMAL].is_some())
        })
        .count();
    if unmapped > 0 {
        warnings.push(format!(
            "{}: {unmapped} triangle(s) use a material with a normalTexture but their primitive has no TEXCOORD \
             attribute for it; the normal map is ignored on them",
            file.display()
        ));
    }
    // Emission only where some triangle uses the material (a file may
    // define emissive materials nothing uses: they are no lights).
    let mut all_materials: Vec<Material> = materials
        .into_iter()
        .zip(names)
        .zip(emission)
        .enumerate()
        .map(|(k, ((bsdf, name), e))| {
            let [base, metal_rough, emission, normal] = material_textures[k];
            let normal_scale = slots[k][SLOT_NORMAL].map_or(1.0, |s| s.scale);
            Material {
                texture: base.map(|r| r.texture),
                maps: MaterialMaps {
                    base_transform: base.map_or(UvTransform::IDENTITY, |r| r.transform),
                    metal_rough,
                    emission,
                    normal: normal.map(|texture| NormalMap {
                        texture,
                        scale: normal_scale,
                    }),
                    ..MaterialMaps::default()
                },
                ..Material::new(name, bsdf).emitting(if used[k] { e } else { Vec3::ZERO })
            }
        })
        .collect();
    for (m, alpha) in all_materials.iter_mut().zip(&alphas) {
        m.maps.alpha = *alpha;
    }
    if mesh.faces.iter().any(|f| f.2 == default_material) {
        all_materials.push(Material::default_grey());
    }
    let mut model = mesh.into_model(file, "glTF file", opts.smooth, all_materials, warnings)?;
    check_transformed_texcoords(&model, file)?;
    if material_textures.iter().flatten().any(Option::is_some) {
        model.textures = textures;
    }
    Ok(GltfModel { model, camera, lights })
}

mod data;

use data::{check_accessor, load_buffers, percent_decode};

/// The glTF extensions kdray reads (some in part: `KHR_materials_volume`'s
/// thickness but not its attenuation, each gap warned where a file uses it).
const READ_EXTENSIONS: [&str; 6] = [
    "KHR_lights_punctual",
    "KHR_materials_emissive_strength",
    "KHR_materials_ior",
    "KHR_materials_transmission",
    "KHR_materials_volume",
    "KHR_texture_transform",
];

/// Appends one triangle-list primitive under `world`.
fn add_primitive(
    mesh: &mut IndexedMesh,
    p: &gltf::Primitive,
    buffers: &[Vec<u8>],
    world: Mat4,
    (material, uv_set, normal_mapped): (u32, Option<u32>, bool),
    file: &Path,
    node: usize,
) -> Result<(), SceneError> {
    use gltf::accessor::{DataType as T, Dimensions as D};
    let err = |m: String| SceneError::in_file(file, format!("node {node}, mesh primitive {}: {m}", p.index()));
    let pos_acc = p
        .get(&gltf::Semantic::Positions)
        .ok_or_else(|| err("has no POSITION attribute".into()))?;
    check_accessor(&pos_acc, buffers, &[D::Vec3], &[T::F32], "POSITION", file)?;
    let normal_acc = p.get(&gltf::Semantic::Normals);
    if let Some(a) = &normal_acc {
        check_accessor(a, buffers, &[D::Vec3], &[T::F32], "NORMAL", file)?;
    }
    if let Some(a) = p.indices() {
        check_accessor(&a, buffers, &[D::Scalar], &[T::U8, T::U16, T::U32], "indices", file)?;
    }
    let uv_acc = uv_set.and_then(|set| p.get(&gltf::Semantic::TexCoords(set)));
    if let Some(a) = &uv_acc {
        check_accessor(a, buffers, &[D::Vec2], &[T::F32, T::U8, T::U16], "TEXCOORD", file)?;
        if !a.normalized() && a.data_type() != T::F32 {
            return Err(err(
                "TEXCOORD of unsigned bytes or shorts must be normalized (glTF 2.0, 3.7.2.1)".into(),
            ));
        }
    }
    let new_tris = p.indices().map_or(pos_acc.count(), |a| a.count()) / 3;
    if mesh.faces.len() + new_tris > MAX_TRIANGLES {
        return Err(err(format!(
            "the scene instances more than {MAX_TRIANGLES} triangles (meshes count once per node that uses them)"
        )));
    }
    let reader = p.reader(|b| buffers.get(b.index()).map(|d| d.as_slice()));
    let base = mesh.positions.len();
    let positions: Vec<Vec3> = reader
        .read_positions()
        .ok_or_else(|| err("cannot read POSITION".into()))?
        .map(Vec3::from)
        .collect();
    let n = positions.len();
    for (i, &q) in positions.iter().enumerate() {
        let w = world.transform_point3(q);
        if !w.is_finite() || w.abs().max_element() > MAX_MAGNITUDE {
            return Err(err(format!(
                "vertex {i} at {q} (world {w}) is not finite or exceeds {MAX_MAGNITUDE:e} in magnitude"
            )));
        }
        mesh.positions.push(w);
    }
    // Normals by the inverse transpose; a mirroring transform flips the
    // winding, which is restored so front faces stay front faces.
    let linear = Mat3::from_mat4(world);
    let mirrored = linear.determinant() < 0.0;
    let normal_matrix = linear.inverse().transpose();
    let has_normals = match (&normal_acc, reader.read_normals()) {
        (Some(_), Some(ns)) => {
            let ns: Vec<Vec3> = ns
                .map(|v| (normal_matrix * Vec3::from(v)).normalize_or_zero())
                .collect();
            if ns.len() != n {
                return Err(err(format!("{} normals for {n} positions", ns.len())));
            }
            // Normal indices equal position indices; pad earlier primitives'.
            mesh.normals.resize(base, Vec3::ZERO);
            mesh.normals.extend(ns);
            normal_matrix.is_finite()
        }
        _ => false,
    };
    let has_uvs = match (uv_set, &uv_acc) {
        (Some(set), Some(_)) => {
            let uvs: Vec<Vec2> = reader
                .read_tex_coords(set)
                .ok_or_else(|| err(format!("cannot read TEXCOORD_{set}")))?
                .into_f32()
                .map(Vec2::from)
                .collect();
            if uvs.len() != n {
                return Err(err(format!("{} texture coordinates for {n} positions", uvs.len())));
            }
            if let Some((i, uv)) = uvs
                .iter()
                .enumerate()
                .find(|(_, uv)| !uv.is_finite() || uv.abs().max_element() > MAX_TEXCOORD)
            {
                return Err(err(format!(
                    "texture coordinate {i} is {uv}: not finite or beyond ±{MAX_TEXCOORD:e}"
                )));
            }
            // Indices equal position indices, as for normals.
            mesh.texcoords.resize(base, Vec2::ZERO);
            mesh.texcoords.extend(uvs);
            true
        }
        _ => false,
    };
    let indices: Vec<u32> = match reader.read_indices() {
        Some(i) => i.into_u32().collect(),
        None => (0..n as u32).collect(),
    };
    if !indices.len().is_multiple_of(3) {
        return Err(err(format!(
            "{} indices are not a whole number of triangles",
            indices.len()
        )));
    }
    let first_face = mesh.faces.len();
    for (t, tri) in indices.chunks_exact(3).enumerate() {
        if let Some(&bad) = tri.iter().find(|&&i| i as usize >= n) {
            return Err(err(format!("triangle {t} uses vertex {bad}, but there are {n}")));
        }
        let mut v = [tri[0] as usize + base, tri[1] as usize + base, tri[2] as usize + base];
        if mirrored {
            v.swap(1, 2);
        }
        let face: Face = (v, has_normals.then_some(v), material);
        mesh.faces.push(face);
        mesh.face_texcoords.push(has_uvs.then_some(v));
    }
    if normal_mapped && has_uvs {
        let tangents = primitive_tangents(
            mesh,
            p,
            &reader,
            buffers,
            (linear, mirrored),
            first_face,
            has_normals,
            (file, &err),
        )?;
        mesh.face_tangents.resize(first_face, None);
        mesh.face_tangents.extend(tangents.into_iter().map(Some));
    }
    Ok(())
}

/// The corner tangent frames of the faces from `first_face` on (this
/// primitive's, already in `mesh`, in world space): its `TANGENT` attribute
/// (xyz by the node's linear map `linear`, renormalized; w negated under a
/// mirroring transform, as the frame's handedness turns) when it has one,
/// else MikkTSpace's ([`mikktspace_tangents`]) from the world-space
/// positions, texture coordinates and normals — the file's, or the flat
/// face normal where it gives none (what glTF says a client computes then).
#[allow(clippy::too_many_arguments)]
fn primitive_tangents<'a, 's, F: Clone + Fn(gltf::Buffer<'a>) -> Option<&'s [u8]>>(
    mesh: &IndexedMesh,
    p: &gltf::Primitive,
    reader: &gltf::mesh::Reader<'a, 's, F>,
    buffers: &[Vec<u8>],
    (linear, mirrored): (Mat3, bool),
    first_face: usize,
    has_normals: bool,
    (file, err): (&Path, &dyn Fn(String) -> SceneError),
) -> Result<Vec<[Vec4; 3]>, SceneError> {
    use gltf::accessor::{DataType as T, Dimensions as D};
    let faces = &mesh.faces[first_face..];
    let uv_of = |k: usize| mesh.face_texcoords[first_face + k].map(|t| t.map(|i| mesh.texcoords[i]));
    if let (Some(acc), Some(read)) = (p.get(&gltf::Semantic::Tangents), reader.read_tangents()) {
        check_accessor(&acc, buffers, &[D::Vec4], &[T::F32], "TANGENT", file)?;
        let sign = if mirrored { -1.0 } else { 1.0 };
        let raw: Vec<[f32; 4]> = read.collect();
        // The file's values, checked before they are transformed (where
        // normalize_or_zero would turn a NaN into zero) and before the
        // handedness is reduced to its sign (a NaN w would become +1): xyz
        // finite, w finite and not 0 (glTF says ±1; its sign is used).
        if let Some((i, t)) = raw
            .iter()
            .enumerate()
            .find(|(_, t)| !(t.iter().all(|c| c.is_finite()) && t[3] != 0.0))
        {
            return Err(err(format!(
                "TANGENT of vertex {i} is {t:?}: not finite, or its w (handedness) is 0 (glTF: w is 1 or -1)"
            )));
        }
        let ts: Vec<Vec4> = raw
            .iter()
            .map(|t| {
                let v = (linear * Vec3::new(t[0], t[1], t[2])).normalize_or_zero();
                v.extend(if t[3] < 0.0 { -sign } else { sign })
            })
            .collect();
        // This primitive's vertices are the last `n` positions.
        let n = p.get(&gltf::Semantic::Positions).map_or(0, |a| a.count());
        if ts.len() != n {
            return Err(err(format!("{} tangents for {n} positions", ts.len())));
        }
        let first_vertex = mesh.positions.len() - n;
        // A finite tangent whose transform overflows (a huge node scale).
        if let Some((i, t)) = ts.iter().enumerate().find(|(_, t)| !t.is_finite()) {
            return Err(err(format!(
                "TANGENT of vertex {i} is {t} after the node's transform: not finite"
            )));
        }
        return Ok(faces.iter().map(|f| f.0.map(|i| ts[i - first_vertex])).collect());
    }
    let positions: Vec<[Vec3; 3]> = faces.iter().map(|f| f.0.map(|i| mesh.positions[i])).collect();
    let normals: Vec<[Vec3; 3]> = faces
        .iter()
        .zip(&positions)
        .map(|(f, q)| match (has_normals, f.1) {
            (true, Some(n)) => n.map(|i| mesh.normals[i]),
            _ => [(q[1] - q[0]).cross(q[2] - q[0]).normalize_or_zero(); 3],
        })
        .collect();
    let uvs: Vec<[Vec2; 3]> = (0..faces.len()).map(|k| uv_of(k).unwrap_or_default()).collect();
    mikktspace_tangents(&positions, &normals, &uvs)
        .ok_or_else(|| err("MikkTSpace could not generate tangents for its normal map (no usable triangle)".into()))
}

/// A texture slot of a material as the file gives it: the texture, the
/// coordinate set it reads and its `KHR_texture_transform`.
#[derive(Clone, Copy, Debug)]
struct SlotInfo {
    texture: usize,
    set: u32,
    transform: UvTransform,
    /// `normalTexture.scale` (1 for the other slots).
    scale: f32,
}

/// What kdray reads from each texture slot, in slot order (base colour,
/// metallic-roughness, emission: `gpu::layout::TEX_SLOT_*`).
struct Slot {
    name: &'static str,
    /// What is used when the texture cannot be (for the warning).
    fallback: &'static str,
    encoding: Encoding,
}

/// The slots: base colour, metallic-roughness, emission, normal map.
const SLOT_COUNT: usize = 4;
/// The normal map's slot (`gpu::layout::TEX_SLOT_NORMAL`).
const SLOT_NORMAL: usize = 3;

const SLOTS: [Slot; SLOT_COUNT] = [
    Slot {
        name: "base-colour",
        fallback: "its baseColorFactor is",
        encoding: Encoding::Srgb,
    },
    Slot {
        name: "metallic-roughness",
        fallback: "its metallicFactor and roughnessFactor are",
        encoding: Encoding::Linear,
    },
    Slot {
        name: "emissive",
        fallback: "its emissiveFactor is",
        encoding: Encoding::Srgb,
    },
    Slot {
        name: "normal",
        fallback: "the shading normal is not perturbed",
        encoding: Encoding::Normal,
    },
];

/// The coordinate set a material's textures read: its first slot's (all
/// slots read the same one; [`materials`] warns where the file differs).
fn uv_set_of(slots: &[Option<SlotInfo>; SLOT_COUNT]) -> Option<u32> {
    slots.iter().flatten().next().map(|s| s.set)
}

/// kdray's materials for the document's (same indices), their names,
/// emission, mapping notes and texture slots.
type Materials = (
    Vec<Bsdf>,
    Vec<String>,
    Vec<Vec3>,
    Vec<Option<String>>,
    Vec<[Option<SlotInfo>; SLOT_COUNT]>,
);

/// A texture slot's texture, coordinate set and transform (its
/// `KHR_texture_transform` `texCoord` replacing the slot's own).
fn slot_info(
    info: Option<gltf::texture::Info>,
    file: &Path,
    material: &str,
    slot: usize,
) -> Result<Option<SlotInfo>, SceneError> {
    let Some(info) = info else { return Ok(None) };
    let mut set = info.tex_coord();
    let mut transform = UvTransform::IDENTITY;
    if let Some(t) = info.texture_transform() {
        transform = UvTransform::khr(t.offset(), t.rotation(), t.scale());
        set = t.tex_coord().unwrap_or(set);
        let bound = |x: &f32| x.is_finite() && x.abs() <= MAX_TEXCOORD;
        if !transform.u.iter().chain(&transform.v).all(bound) {
            return Err(SceneError::in_file(
                file,
                format!(
                    "material `{material}`: the {} texture's KHR_texture_transform (offset {:?}, rotation {}, scale \
                     {:?}) is not finite or exceeds ±{MAX_TEXCOORD:e}",
                    SLOTS[slot].name,
                    t.offset(),
                    t.rotation(),
                    t.scale()
                ),
            ));
        }
    }
    Ok(Some(SlotInfo {
        texture: info.texture().index(),
        set,
        transform,
        scale: 1.0,
    }))
}

/// [`slot_info`] for the normal map, with its `scale`. The `gltf` crate
/// gives a `normalTexture` no `KHR_texture_transform` accessor: its
/// extension object is read here, with the extension's defaults (offset
/// 0, rotation 0, scale 1) and the same bounds.
fn normal_slot_info(
    info: Option<gltf::material::NormalTexture>,
    file: &Path,
    material: &str,
) -> Result<Option<SlotInfo>, SceneError> {
    let Some(info) = info else { return Ok(None) };
    let mut set = info.tex_coord();
    let mut transform = UvTransform::IDENTITY;
    let bad = |what: String| {
        SceneError::in_file(
            file,
            format!("material `{material}`: the normal texture's KHR_texture_transform {what}"),
        )
    };
    if let Some(t) = info.extensions().and_then(|e| e.get("KHR_texture_transform")) {
        let pair = |key: &str, default: [f32; 2]| -> Result<[f32; 2], SceneError> {
            match t.get(key) {
                None => Ok(default),
                Some(v) => match v.as_array().map(|a| a.iter().map(|x| x.as_f64()).collect::<Vec<_>>()) {
                    Some(a) if a.len() == 2 && a.iter().all(Option::is_some) => {
                        Ok([a[0].unwrap_or(0.0) as f32, a[1].unwrap_or(0.0) as f32])
                    }
                    _ => Err(bad(format!("has `{key}` {v}, not two numbers"))),
                },
            }
        };
        let offset = pair("offset", [0.0, 0.0])?;
        let scale = pair("scale", [1.0, 1.0])?;
        let rotation = match t.get("rotation") {
            None => 0.0,
            Some(v) => v
                .as_f64()
                .ok_or_else(|| bad(format!("has `rotation` {v}, not a number")))? as f32,
        };
        if let Some(v) = t.get("texCoord") {
            set = v
                .as_u64()
                .and_then(|k| u32::try_from(k).ok())
                .ok_or_else(|| bad(format!("has `texCoord` {v}, not a coordinate set")))?;
        }
        transform = UvTransform::khr(offset, rotation, scale);
        let bound = |x: &f32| x.is_finite() && x.abs() <= MAX_TEXCOORD;
        if !transform.u.iter().chain(&transform.v).all(bound) {
            return Err(bad(format!(
                "(offset {offset:?}, rotation {rotation}, scale {scale:?}) is not finite or exceeds ±{MAX_TEXCOORD:e}"
            )));
        }
    }
    let scale = info.scale();
    if !scale.is_finite() || scale.abs() > MAX_MAGNITUDE {
        return Err(SceneError::in_file(
            file,
            format!("material `{material}`: normalTexture.scale {scale} is not finite or exceeds {MAX_MAGNITUDE:e}"),
        ));
    }
    Ok(Some(SlotInfo {
        texture: info.texture().index(),
        set,
        transform,
        scale,
    }))
}

fn materials(doc: &gltf::Document, file: &Path) -> Result<Materials, SceneError> {
    let mut out: Materials = Default::default();
    for m in doc.materials() {
        let name = m
            .name()
            .map_or_else(|| format!("material{}", m.index().unwrap_or(0)), str::to_string);
        let (material, note) = map_material(&m);
        let mut notes: Vec<String> = note.into_iter().collect();
        let pbr = m.pbr_metallic_roughness();
        let slots = [
            slot_info(pbr.base_color_texture(), file, &name, 0)?,
            slot_info(pbr.metallic_roughness_texture(), file, &name, 1)?,
            slot_info(m.emissive_texture(), file, &name, 2)?,
            normal_slot_info(m.normal_texture(), file, &name)?,
        ];
        if let Some(set) = uv_set_of(&slots) {
            for (slot, info) in slots.iter().enumerate() {
                if let Some(info) = info
                    && info.set != set
                {
                    notes.push(format!(
                        "its {} texture reads TEXCOORD_{} but kdray reads one coordinate set per material: \
                         TEXCOORD_{set}, that of its first texture",
                        SLOTS[slot].name, info.set
                    ));
                }
            }
        }
        let strength = m.emissive_strength().unwrap_or(1.0);
        let e = Vec3::from(m.emissive_factor()) * strength;
        out.0.push(material);
        out.1.push(name);
        out.2.push(if e.is_finite() { e.max(Vec3::ZERO) } else { Vec3::ZERO });
        out.3.push((!notes.is_empty()).then(|| notes.join("; ")));
        out.4.push(slots);
    }
    Ok(out)
}

/// Each material's [`Alpha`] (same indices as [`materials`]) and the
/// warnings of its factor: `alphaMode` with `alphaCutoff` (default 0.5)
/// and the `baseColorFactor` alpha (clamped into [0, 1], NaN → 1, with a
/// warning). A negative or NaN cutoff is an error whatever the mode: it is
/// outside the schema (minimum 0; JSON has no NaN, but a NaN is refused
/// too). An unknown `alphaMode` never gets here: the gltf crate's
/// validation refuses the file (`tests/bad_input.rs`).
fn alpha_modes(doc: &gltf::Document, file: &Path) -> Result<(Vec<Alpha>, Vec<String>), SceneError> {
    let mut out = Vec::new();
    let mut warnings = Vec::new();
    for m in doc.materials() {
        let name = m
            .name()
            .map_or_else(|| format!("material{}", m.index().unwrap_or(0)), str::to_string);
        if let Some(c) = m.alpha_cutoff()
            && (c.is_nan() || c < 0.0)
        {
            return Err(SceneError::in_file(
                file,
                format!("material `{name}`: alphaCutoff {c} is negative or not a number (it must be at least 0)"),
            ));
        }
        let raw = m.pbr_metallic_roughness().base_color_factor()[3];
        let factor = if raw.is_nan() { 1.0 } else { raw.clamp(0.0, 1.0) };
        let mode = m.alpha_mode();
        if factor != raw && mode != gltf::material::AlphaMode::Opaque {
            warnings.push(format!(
                "{}: material `{name}`: baseColorFactor alpha {raw} is outside [0, 1]: {factor} is used",
                file.display()
            ));
        }
        out.push(match mode {
            gltf::material::AlphaMode::Opaque => Alpha::Opaque,
            gltf::material::AlphaMode::Mask => Alpha::Mask {
                factor,
                cutoff: m.alpha_cutoff().unwrap_or(0.5),
            },
            gltf::material::AlphaMode::Blend => Alpha::Blend { factor },
        });
    }
    Ok((out, warnings))
}

fn wrap_mode(m: gltf::texture::WrappingMode) -> Wrap {
    match m {
        gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
        gltf::texture::WrappingMode::ClampToEdge => Wrap::Clamp,
        gltf::texture::WrappingMode::MirroredRepeat => Wrap::Mirror,
    }
}

/// Decodes one glTF image: a buffer view (GLB), a data URI, or a file
/// relative to the glTF file (regular files only, no URLs, no absolute
/// paths, as for buffers). The error is a phrase for a warning.
fn image_texture(
    image: &gltf::Image,
    buffers: &[Vec<u8>],
    file: &Path,
    base: Option<&Path>,
    wrap: [Wrap; 2],
    encoding: Encoding,
) -> Result<(Texture, Vec<String>), String> {
    let name = format!("{} image {}", file.display(), image.index());
    match image.source() {
        gltf::image::Source::View { view, .. } => {
            let bytes = buffers
                .get(view.buffer().index())
                .and_then(|b| b.get(view.offset()..view.offset().checked_add(view.length())?))
                .ok_or("its buffer view lies outside its buffer")?;
            Texture::from_bytes_encoded(&name, bytes, wrap, encoding)
        }
        gltf::image::Source::Uri { uri, .. } if uri.starts_with("data:") => {
            let bytes = gltf::buffer::Data::from_source_and_blob(gltf::buffer::Source::Uri(uri), None, &mut None)
                .map_err(|e| format!("cannot decode its data URI: {e}"))?
                .0;
            Texture::from_bytes_encoded(&name, &bytes, wrap, encoding)
        }
        gltf::image::Source::Uri { uri, .. } => {
            let base = base.ok_or("external images are not available here")?;
            if uri.contains("://") {
                return Err(format!("`{uri}` is not a relative file name (kdray reads no URLs)"));
            }
            let rel = percent_decode(uri);
            if Path::new(&rel).is_absolute() {
                return Err(format!(
                    "`{uri}` is an absolute path (glTF images are relative to the file)"
                ));
            }
            let path = base.join(&rel);
            Texture::load_encoded(&path, wrap, encoding).map_err(|e| format!("{}: {e}", path.display()))
        }
    }
}

/// One glTF material as kdray's (and a note when the mapping changes
/// something):
/// glTF's metallic-roughness BRDF as the specification defines it,
/// [`Bsdf::Pbr`] (base colour, metallic, roughness and the
/// `KHR_materials_ior` index, default 1.5), no approximation, with
/// `KHR_materials_transmission`'s factor: thin-walled where
/// `KHR_materials_volume` is absent or its `thicknessFactor` is 0 (as the
/// extension specifies), the refracting rough dielectric otherwise. Not
/// applied, each with a note: `transmissionTexture` (the factor alone is
/// used) and the volume's `attenuationColor`/`attenuationDistance` and
/// `thicknessTexture`.
///
/// Factors outside their range (or not finite) are clamped into it, or
/// given glTF's default, with a note.
pub fn map_material(m: &gltf::Material) -> (Bsdf, Option<String>) {
    let pbr = m.pbr_metallic_roughness();
    let c = pbr.base_color_factor();
    let raw = Vec3::new(c[0], c[1], c[2]);
    let base = if raw.is_finite() {
        raw.clamp(Vec3::ZERO, Vec3::ONE)
    } else {
        Vec3::splat(0.7)
    };
    let mut notes = Vec::new();
    if base != raw {
        notes.push(format!("baseColorFactor {raw} is outside [0, 1]: {base} is used"));
    }
    // `clamp` keeps a NaN: the default (1, as glTF's) replaces it.
    let unit = |name: &str, x: f32, notes: &mut Vec<String>| {
        let v = if x.is_finite() { x.clamp(0.0, 1.0) } else { 1.0 };
        if v != x {
            notes.push(format!("{name} {x} is outside [0, 1]: {v} is used"));
        }
        v
    };
    let metallic = unit("metallicFactor", pbr.metallic_factor(), &mut notes);
    let roughness = unit("roughnessFactor", pbr.roughness_factor(), &mut notes);
    let raw_ior = m.ior().unwrap_or(1.5);
    let ior = if raw_ior.is_finite() && raw_ior >= 1.0 {
        raw_ior
    } else {
        1.5
    };
    if ior != raw_ior {
        notes.push(format!("KHR_materials_ior {raw_ior} is below 1: 1.5 is used"));
    }
    let mut transmission = 0.0;
    if let Some(t) = m.transmission() {
        transmission = unit("transmissionFactor", t.transmission_factor(), &mut notes);
        if t.transmission_texture().is_some() {
            notes.push(format!(
                "its transmissionTexture is not applied: the transmissionFactor {transmission} is used everywhere"
            ));
        }
    }
    // Thin-walled unless a volume with a thickness: glTF's rule (a
    // negative or non-finite thickness is outside the schema: thin).
    let volume = m
        .volume()
        .filter(|v| v.thickness_factor() > 0.0 && v.thickness_factor().is_finite());
    if let Some(v) = &volume
        && transmission > 0.0
    {
        if v.attenuation_distance().is_finite() && v.attenuation_color() != [1.0; 3] {
            notes.push(format!(
                "its KHR_materials_volume attenuation (colour {:?}, distance {}) is not applied: the volume is clear",
                v.attenuation_color(),
                v.attenuation_distance()
            ));
        }
        if v.thickness_texture().is_some() {
            notes.push("its KHR_materials_volume thicknessTexture is not applied".to_string());
        }
    }
    let note = (!notes.is_empty()).then(|| notes.join("; "));
    (
        Bsdf::Pbr {
            base_color: base,
            metallic,
            roughness,
            ior,
            transmission,
            thin_walled: volume.is_none(),
        },
        note,
    )
}

/// The camera of a camera node: perspective only (orthographic is warned:
/// `None`).
fn camera_of(
    c: &gltf::Camera,
    world: Mat4,
    file: &Path,
    node: usize,
    warnings: &mut Vec<String>,
) -> Result<Option<Camera>, SceneError> {
    let gltf::camera::Projection::Perspective(p) = c.projection() else {
        warnings.push(format!(
            "{}: node {node}: orthographic cameras are not rendered: the framed camera is used",
            file.display()
        ));
        return Ok(None);
    };
    let eye = world.transform_point3(Vec3::ZERO);
    let forward = world.transform_vector3(-Vec3::Z).normalize_or_zero();
    let up = world.transform_vector3(Vec3::Y).normalize_or_zero();
    let vfov_deg = p.yfov().to_degrees();
    if forward == Vec3::ZERO || up == Vec3::ZERO || forward.cross(up).length() < 1e-3 || !eye.is_finite() {
        return Err(SceneError::in_file(
            file,
            format!("node {node}: the camera's transform has no usable view direction and up vector"),
        ));
    }
    if !(vfov_deg > 0.0 && vfov_deg < 180.0) {
        return Err(SceneError::in_file(
            file,
            format!("node {node}: camera yfov {} rad is outside (0, π)", p.yfov()),
        ));
    }
    // The world's +Y as the up vector when the camera has no roll (the
    // same frame, and the axis the orbit flags turn about, as for a scene
    // file's camera); its own up only when it is rolled or looks along Y.
    let right = forward.cross(up);
    let up = if right.y.abs() < 1e-4 && up.y > 0.0 && forward.cross(Vec3::Y).length() > 1e-3 {
        Vec3::Y
    } else {
        up
    };
    // Unit distance; [`super::frame`] moves the look-at point to the
    // model's depth so orbit flags turn about it.
    Ok(Some(Camera {
        eye,
        look_at: eye + forward,
        up,
        vfov_deg,
    }))
}

/// The kdray light of a `KHR_lights_punctual` node (point lights only).
fn light_of(
    l: &gltf::khr_lights_punctual::Light,
    world: Mat4,
    file: &Path,
    node: usize,
    warnings: &mut Vec<String>,
) -> Result<Option<Light>, SceneError> {
    use gltf::khr_lights_punctual::Kind;
    match l.kind() {
        Kind::Point => {
            let intensity = Vec3::from(l.color()) * l.intensity() / LUMENS_PER_WATT;
            let position = world.transform_point3(Vec3::ZERO);
            if !intensity.is_finite() || intensity.min_element() < 0.0 || !position.is_finite() {
                return Err(SceneError::in_file(
                    file,
                    format!("node {node}: point light with a non-finite or negative intensity or position"),
                ));
            }
            Ok(Some(Light::Point { position, intensity }))
        }
        Kind::Directional | Kind::Spot { .. } => {
            warnings.push(format!(
                "{}: node {node}: {} lights are not rendered (kdray has point and area lights): skipped",
                file.display(),
                if matches!(l.kind(), Kind::Directional) {
                    "directional"
                } else {
                    "spot"
                }
            ));
            Ok(None)
        }
    }
}

/// Refuses texture coordinates that a material's `KHR_texture_transform`
/// takes past ±[`MAX_TEXCOORD`]: bounding the transform's entries and the
/// file's coordinates separately leaves their product unbounded (scale 1e6
/// on a coordinate of 1e6), and past 2^23 an f32 has no fraction left, so
/// the texture would silently collapse to one texel.
fn check_transformed_texcoords(model: &ObjModel, file: &Path) -> Result<(), SceneError> {
    for (i, t) in model.triangles.iter().enumerate() {
        let (Some(uv), Some(m)) = (t.uv, model.materials.get(t.material as usize)) else {
            continue;
        };
        let maps = &m.maps;
        let transforms = [
            Some(maps.base_transform),
            maps.metal_rough.map(|r| r.transform),
            maps.emission.map(|r| r.transform),
        ];
        for x in transforms.into_iter().flatten() {
            if let Some(c) = uv
                .iter()
                .map(|&c| x.apply(c))
                .find(|c| !c.is_finite() || c.abs().max_element() > MAX_TEXCOORD)
            {
                return Err(SceneError::in_file(
                    file,
                    format!(
                        "material `{}`: its KHR_texture_transform takes a texture coordinate of triangle {i} to {c}, \
                         beyond ±{MAX_TEXCOORD:e} (where f32 keeps no position within the image)",
                        m.name
                    ),
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod alpha_tests {
    use super::*;

    /// One material, `alphaMode` MASK, with the cutoff `cutoff`.
    fn doc(cutoff: f32) -> gltf::Document {
        let mut root: gltf::json::Root = serde_json::from_str(
            r#"{"asset": {"version": "2.0"}, "materials": [{"name": "leaf", "alphaMode": "MASK",
                "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 0.25]}}]}"#,
        )
        .unwrap();
        root.materials[0].alpha_cutoff = Some(gltf::json::material::AlphaCutoff(cutoff));
        gltf::Document::from_json_without_validation(root)
    }

    /// JSON has no NaN, so no file can hold one; a document built in
    /// memory can, and its NaN cutoff is an error naming the file and the
    /// material, like a negative one.
    #[test]
    fn a_nan_or_negative_cutoff_is_an_error_naming_file_and_material() {
        let file = Path::new("leaf.gltf");
        for c in [f32::NAN, -0.5] {
            let e = alpha_modes(&doc(c), file).unwrap_err().to_string();
            assert!(
                e.contains("leaf.gltf") && e.contains("material `leaf`") && e.contains("alphaCutoff"),
                "{e}"
            );
        }
        let (a, w) = alpha_modes(&doc(0.3), file).unwrap();
        assert_eq!(
            a,
            vec![Alpha::Mask {
                factor: 0.25,
                cutoff: 0.3
            }]
        );
        assert!(w.is_empty());
    }
}
