//! Wavefront OBJ/MTL loading, and the automatic scene around a lone model.
//!
//! The parser is our own rather than `tobj`'s: every error must name its line
//! (tobj reports most errors without one), no input may panic (tobj 4.0.5
//! panics on an MTL line such as `Kd 0.5`), and a face without `vn` in a file
//! that has normals must not silently borrow another vertex's normal.
//!
//! Supported: `v` (extra values such as vertex colours are ignored), `vn`,
//! `vt` (texture coordinates, `v` flipped to the image convention of
//! [`super::Texture`]), `f` with `v`, `v/vt`, `v/vt/vn` and
//! `v//vn` elements, positive and negative (relative) indices, polygons of any
//! size (fan-triangulated, so they should be convex), `mtllib` and `usemtl`
//! (MTL files: [`super::mtl`]; their `map_Kd` images are loaded for the
//! materials faces use).
//! Everything else (`o`, `g`, `s`, `l`, `p`, curves, …) is ignored.

use super::error::parse_number;
use super::indexed::IndexedMesh;
use super::mtl::{MtlMaterial, MtlTexture, parse_mtl_str};
use super::{
    Bsdf, Channel, Encoding, MAX_TEXCOORD, Material, MaterialMaps, SceneError, Texture, TextureRef, Triangle,
    UvTransform, Wrap,
};
use crate::math::{Vec2, Vec3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// How OBJ geometry is turned into triangles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjOptions {
    /// Smooth shading: use the file's `vn` normals, or compute area-weighted
    /// vertex normals where a face has none. `false` gives flat shading
    /// (`Triangle::normals == None`) even when the file has normals.
    pub smooth: bool,
    /// Read `mtllib` files and honour `usemtl`. `false` puts every face on
    /// material 0 (the caller's override) and reads no MTL file.
    pub materials: bool,
}

impl Default for ObjOptions {
    fn default() -> Self {
        ObjOptions {
            smooth: true,
            materials: true,
        }
    }
}

/// An OBJ file's geometry in its own (object) space, with the materials its
/// faces use. `Triangle::material` indexes `materials`.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjModel {
    pub triangles: Vec<Triangle>,
    /// The materials (the MTL `newmtl` names; `"default"`
    /// ([`Material::default_grey`]) for faces with no or an unknown
    /// material), with their emission (MTL `Ke`) and texture (an index into
    /// `textures`).
    pub materials: Vec<Material>,
    /// Image textures (MTL `map_Kd`, glTF base colour) of the materials.
    pub textures: Vec<Texture>,
    /// Problems that did not stop loading (missing MTL file, unknown
    /// material, dropped degenerate faces), each a full sentence naming the
    /// file and what was substituted.
    pub warnings: Vec<String>,
}

/// Which axis of a model file points up. kdray's world is Y-up (cameras
/// default to `up = +y`, a bare model's ground plane is horizontal in x–z);
/// many CAD and Blender exports are Z-up, and render lying on their back
/// unless turned ([`ObjModel::reorient`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum UpAxis {
    PosX,
    NegX,
    #[default]
    PosY,
    NegY,
    PosZ,
    NegZ,
}

impl UpAxis {
    /// The axis as the command line and scene files spell it (`y`, `-z`).
    pub fn name(self) -> &'static str {
        match self {
            UpAxis::PosX => "x",
            UpAxis::NegX => "-x",
            UpAxis::PosY => "y",
            UpAxis::NegY => "-y",
            UpAxis::PosZ => "z",
            UpAxis::NegZ => "-z",
        }
    }

    /// `p` turned so that this axis becomes +Y: a rotation (determinant +1,
    /// so triangle winding and handedness are kept) that only permutes and
    /// negates coordinates, so it is exact.
    pub fn to_y_up(self, p: Vec3) -> Vec3 {
        match self {
            UpAxis::PosX => Vec3::new(-p.y, p.x, p.z),
            UpAxis::NegX => Vec3::new(p.y, -p.x, p.z),
            UpAxis::PosY => p,
            UpAxis::NegY => Vec3::new(p.x, -p.y, -p.z),
            UpAxis::PosZ => Vec3::new(p.x, p.z, -p.y),
            UpAxis::NegZ => Vec3::new(p.x, -p.z, p.y),
        }
    }
}

impl std::str::FromStr for UpAxis {
    type Err = String;

    /// `x`, `+x`, `-x`, … `-z` (case-insensitive).
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "x" | "+x" => Ok(UpAxis::PosX),
            "-x" => Ok(UpAxis::NegX),
            "y" | "+y" => Ok(UpAxis::PosY),
            "-y" => Ok(UpAxis::NegY),
            "z" | "+z" => Ok(UpAxis::PosZ),
            "-z" => Ok(UpAxis::NegZ),
            _ => Err(format!("`{s}` is not an axis: expected x, y, z, -x, -y or -z")),
        }
    }
}

impl UpAxis {
    /// `t` turned so that this axis becomes +Y (positions and shading
    /// normals; see [`UpAxis::to_y_up`]).
    pub fn turn(self, t: &Triangle) -> Triangle {
        if self == UpAxis::PosY {
            return *t;
        }
        Triangle {
            v: t.v.map(|p| self.to_y_up(p)),
            normals: t.normals.map(|n| n.map(|p| self.to_y_up(p))),
            uv: t.uv,
            // A rotation (determinant +1): handedness kept.
            tangents: t.tangents.map(|ts| ts.map(|q| self.to_y_up(q.truncate()).extend(q.w))),
            material: t.material,
        }
    }
}

impl ObjModel {
    /// Turns the model so that its `up` axis becomes +Y ([`UpAxis::turn`]).
    pub fn reorient(&mut self, up: UpAxis) {
        for t in &mut self.triangles {
            *t = up.turn(t);
        }
    }
}

/// Loads an OBJ file (and, with `opts.materials`, the MTL files it names,
/// relative to its directory).
pub fn load_obj(path: &Path, opts: &ObjOptions) -> Result<ObjModel, SceneError> {
    let bytes = super::error::read_input(path, "OBJ file", u64::MAX)?;
    super::error::reject_binary(path, &bytes, "OBJ file")?;
    parse_obj_str(&String::from_utf8_lossy(&bytes), path, opts)
}

/// Parses OBJ text; `file` names it in errors and MTL paths resolve against
/// its directory.
pub fn parse_obj_str(text: &str, file: &Path, opts: &ObjOptions) -> Result<ObjModel, SceneError> {
    ObjParser::new(file, opts).parse(text)
}

/// One parsed face corner: position index and optional texture
/// coordinate and normal indices (0-based).
#[derive(Clone, Copy)]
struct Corner {
    v: usize,
    vt: Option<usize>,
    vn: Option<usize>,
}

struct ObjParser<'a> {
    file: &'a Path,
    opts: ObjOptions,
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    /// `vt` coordinates, `v` already flipped (`1 − v`).
    texcoords: Vec<Vec2>,
    /// Position indices, normal indices (all three or none), material.
    faces: Vec<([usize; 3], Option<[usize; 3]>, u32)>,
    /// Texture coordinate indices of `faces` (all three or none), same
    /// indices.
    face_texcoords: Vec<Option<[usize; 3]>>,
    /// Materials read from MTL files, by name.
    library: HashMap<String, MtlMaterial>,
    materials: Vec<Material>,
    /// Decoded textures (see [`ObjModel`]).
    textures: Vec<Texture>,
    /// Textures by file, wrap mode and encoding (`None`: failed, already
    /// warned), so materials sharing an image decode it once.
    texture_cache: HashMap<CacheKey, Option<u32>>,
    current: Option<u32>,
    warned_unknown: Vec<String>,
    /// Elements kdray does not render (`l`, `p`, free-form `curv`,
    /// `curv2`, `surf`): keyword, count and first line, for one warning
    /// each. Grouping, smoothing and other statements that draw nothing
    /// are ignored without one.
    unrendered: Vec<(&'static str, usize, usize)>,
    warnings: Vec<String>,
}

/// A texture statement's image as decoded: file, wrap mode, encoding and
/// the channel a scalar map reads.
type MapKey = (PathBuf, Wrap, Encoding, Channel);

/// A decoded texture's origin: one image, or the roughness and metallic
/// images packed into one ([`Texture::metal_rough_from_scalars`]).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
enum CacheKey {
    Image(MapKey),
    MetalRough(Option<MapKey>, Option<MapKey>),
}

/// OBJ elements with geometry kdray does not render, and what they are.
const UNRENDERED: [(&str, &str); 5] = [
    ("l", "line element"),
    ("p", "point element"),
    ("curv", "free-form curve"),
    ("curv2", "free-form curve"),
    ("surf", "free-form surface"),
];

impl<'a> ObjParser<'a> {
    fn new(file: &'a Path, opts: &ObjOptions) -> Self {
        ObjParser {
            file,
            opts: *opts,
            positions: Vec::new(),
            normals: Vec::new(),
            texcoords: Vec::new(),
            faces: Vec::new(),
            face_texcoords: Vec::new(),
            textures: Vec::new(),
            texture_cache: HashMap::new(),
            library: HashMap::new(),
            materials: Vec::new(),
            current: None,
            warned_unknown: Vec::new(),
            unrendered: Vec::new(),
            warnings: Vec::new(),
        }
    }

    fn err(&self, line: usize, msg: impl Into<String>) -> SceneError {
        SceneError::at_line(self.file, line, msg)
    }

    fn parse(mut self, text: &str) -> Result<ObjModel, SceneError> {
        for (i, raw) in text.lines().enumerate() {
            let line_no = i + 1;
            let content = raw.split('#').next().unwrap_or("");
            let mut words = content.split_whitespace();
            let Some(keyword) = words.next() else { continue };
            match keyword {
                "v" => {
                    let p = self.floats3(&mut words, line_no, "vertex")?;
                    self.positions.push(p);
                }
                "vn" => {
                    let n = self.floats3(&mut words, line_no, "normal")?;
                    self.normals.push(n);
                }
                "vt" => {
                    let uv = self.texcoord(&mut words, line_no)?;
                    self.texcoords.push(uv);
                }
                "f" => self.face(words, line_no)?,
                "mtllib" if self.opts.materials => {
                    let rest = content.trim_start()["mtllib".len()..].trim();
                    self.mtllib(rest, line_no)?;
                }
                "usemtl" if self.opts.materials => {
                    let name = content.trim_start()["usemtl".len()..].trim();
                    if name.is_empty() {
                        return Err(self.err(line_no, "`usemtl` needs a material name"));
                    }
                    self.usemtl(name, line_no);
                }
                other => {
                    if let Some(&(k, _)) = UNRENDERED.iter().find(|(k, _)| *k == other) {
                        match self.unrendered.iter_mut().find(|(u, _, _)| *u == k) {
                            Some(entry) => entry.1 += 1,
                            None => self.unrendered.push((k, 1, line_no)),
                        }
                    }
                }
            }
        }
        for &(k, n, first) in &self.unrendered {
            let what = UNRENDERED.iter().find(|(u, _)| *u == k).map_or(k, |(_, w)| *w);
            self.warnings.push(format!(
                "{}:{first}: {} (`{k}`) ignored, the first here: kdray renders faces only",
                self.file.display(),
                count_of(n, what)
            ));
        }
        self.finish()
    }

    fn floats3<'w>(
        &self,
        words: &mut impl Iterator<Item = &'w str>,
        line: usize,
        what: &str,
    ) -> Result<Vec3, SceneError> {
        let mut c = [0.0f32; 3];
        for (k, slot) in c.iter_mut().enumerate() {
            let Some(w) = words.next() else {
                return Err(self.err(line, format!("{what} has {k} coordinates, expected 3")));
            };
            *slot = parse_number(w).map_err(|e| self.err(line, format!("{what} coordinate `{w}` {}", e.describe())))?;
        }
        Ok(Vec3::from(c))
    }

    /// `vt u [v [w]]` (`v` defaults to 0, `w` is ignored), as
    /// `(u, 1 − v)`: OBJ's `v` points up the image.
    fn texcoord<'w>(&self, words: &mut impl Iterator<Item = &'w str>, line: usize) -> Result<Vec2, SceneError> {
        let mut c = [0.0f32; 2];
        for (k, slot) in c.iter_mut().enumerate() {
            let Some(w) = words.next() else {
                if k == 0 {
                    return Err(self.err(line, "texture coordinate has no values"));
                }
                break;
            };
            let x =
                parse_number(w).map_err(|e| self.err(line, format!("texture coordinate `{w}` {}", e.describe())))?;
            if x.abs() > MAX_TEXCOORD {
                return Err(self.err(
                    line,
                    format!("texture coordinate {w} is beyond ±{MAX_TEXCOORD:e}, where f32 keeps no position within the image"),
                ));
            }
            *slot = x;
        }
        Ok(Vec2::new(c[0], 1.0 - c[1]))
    }

    /// Resolves a 1-based (or negative, relative) OBJ index against `count`
    /// elements defined so far.
    fn index(&self, s: &str, count: usize, what: &str, line: usize) -> Result<usize, SceneError> {
        let i: i64 = match s.parse() {
            Ok(i) => i,
            // Too many digits for i64: out of range rather than "not an integer".
            Err(_) if s.strip_prefix('-').unwrap_or(s).bytes().all(|b| b.is_ascii_digit()) && s.len() > 1 => {
                return Err(self.err(
                    line,
                    format!(
                        "face {what} index {s} out of range ({} defined so far)",
                        count_of(count, what)
                    ),
                ));
            }
            Err(_) => return Err(self.err(line, format!("face {what} index `{s}` is not an integer"))),
        };
        let resolved = match i {
            0 => return Err(self.err(line, format!("face {what} index 0 is invalid (OBJ indices start at 1)"))),
            i if i > 0 => i - 1,
            i => count as i64 + i,
        };
        if resolved < 0 || resolved >= count as i64 {
            return Err(self.err(
                line,
                format!(
                    "face {what} index {i} out of range ({} defined so far)",
                    count_of(count, what)
                ),
            ));
        }
        Ok(resolved as usize)
    }

    fn face<'w>(&mut self, words: impl Iterator<Item = &'w str>, line: usize) -> Result<(), SceneError> {
        let mut corners = Vec::with_capacity(4);
        for w in words {
            let mut parts = w.split('/');
            let v = self.index(parts.next().unwrap_or(""), self.positions.len(), "vertex", line)?;
            let vt = match parts.next() {
                Some(t) if !t.is_empty() => Some(self.index(t, self.texcoords.len(), "texture coordinate", line)?),
                _ => None,
            };
            let vn = match parts.next() {
                Some(n) if !n.is_empty() => Some(self.index(n, self.normals.len(), "normal", line)?),
                _ => None,
            };
            if parts.next().is_some() {
                return Err(self.err(line, format!("face element `{w}` has more than 3 parts")));
            }
            corners.push(Corner { v, vt, vn });
        }
        if corners.len() < 3 {
            return Err(self.err(line, format!("face has {} vertices, at least 3 needed", corners.len())));
        }
        let material = match self.current {
            Some(m) => m,
            None => self.default_material(),
        };
        for k in 1..corners.len() - 1 {
            let tri = [corners[0], corners[k], corners[k + 1]];
            let v = tri.map(|c| c.v);
            let all = |ix: [Option<usize>; 3]| match ix {
                [Some(a), Some(b), Some(c)] => Some([a, b, c]),
                _ => None,
            };
            self.faces.push((v, all(tri.map(|c| c.vn)), material));
            self.face_texcoords.push(all(tri.map(|c| c.vt)));
        }
        Ok(())
    }

    /// Index of [`Material::default_grey`] in the model's list, adding it on first use.
    fn default_material(&mut self) -> u32 {
        let m = MtlMaterial {
            name: "default".into(),
            bsdf: Bsdf::DEFAULT,
            emission: Vec3::ZERO,
            texture: None,
            maps: Default::default(),
        };
        self.material_index(&m)
    }

    /// The index of material `m`, adding it (and decoding its textures)
    /// on first use.
    fn material_index(&mut self, m: &MtlMaterial) -> u32 {
        let name = m.name.as_str();
        if let Some(i) = self.materials.iter().position(|x| x.name == name) {
            return i as u32;
        }
        let texture = m
            .texture
            .as_ref()
            .and_then(|t| self.texture(name, "map_Kd", "`Kd`", t, Encoding::Srgb));
        let emission = m
            .maps
            .emission
            .as_ref()
            .and_then(|t| self.texture(name, "map_Ke", "`Ke`", t, Encoding::Srgb));
        let metal_rough = self.metal_rough(name, m.maps.roughness.as_ref(), m.maps.metallic.as_ref());
        let normal = m
            .maps
            .normal
            .as_ref()
            .and_then(|t| self.texture(name, "norm", "its unperturbed shading normal", t, Encoding::Normal));
        let r = |texture| TextureRef {
            texture,
            transform: UvTransform::IDENTITY,
        };
        self.materials.push(Material {
            texture,
            maps: MaterialMaps {
                metal_rough: metal_rough.map(r),
                emission: emission.map(r),
                normal: normal.map(|t| super::NormalMap {
                    texture: r(t),
                    scale: 1.0,
                }),
                ..MaterialMaps::default()
            },
            ..Material::new(name, m.bsdf).emitting(m.emission)
        });
        (self.materials.len() - 1) as u32
    }

    fn key(t: &MtlTexture, encoding: Encoding) -> MapKey {
        (t.path.clone(), t.wrap, encoding, t.channel)
    }

    /// Decodes `t`, or warns (naming material `name`, statement `key`
    /// and what is used instead) and gives `None`.
    fn decode(&mut self, name: &str, key: &str, instead: &str, t: &MtlTexture, encoding: Encoding) -> Option<Texture> {
        match Texture::load_encoded(&t.path, [t.wrap; 2], encoding) {
            Ok((texture, notes)) => {
                for n in notes {
                    self.warnings.push(format!("{}: {n}", t.path.display()));
                }
                Some(texture)
            }
            Err(e) => {
                self.warnings.push(format!(
                    "{}: texture of material `{name}` (`{key}`, line {} of its MTL file): {e}; the material's \
                     {instead} is used instead",
                    t.path.display(),
                    t.line
                ));
                None
            }
        }
    }

    /// The decoded image of material `name`'s statement `key` (cached
    /// per file), or a warning and `None` when it cannot be read.
    fn texture(&mut self, name: &str, key: &str, instead: &str, t: &MtlTexture, encoding: Encoding) -> Option<u32> {
        let cache_key = CacheKey::Image(Self::key(t, encoding));
        if let Some(&cached) = self.texture_cache.get(&cache_key) {
            return cached;
        }
        let index = self.decode(name, key, instead, t, encoding).map(|texture| {
            self.textures.push(texture);
            (self.textures.len() - 1) as u32
        });
        self.texture_cache.insert(cache_key, index);
        index
    }

    /// `map_Pr` and `map_Pm` packed into one metallic-roughness texture
    /// (cached per pair); `None` when neither is given or can be read.
    fn metal_rough(&mut self, name: &str, rough: Option<&MtlTexture>, metal: Option<&MtlTexture>) -> Option<u32> {
        if rough.is_none() && metal.is_none() {
            return None;
        }
        let [r, m] = [rough, metal].map(|t| t.map(|t| Self::key(t, Encoding::Linear)));
        let cache_key = CacheKey::MetalRough(r, m);
        if let Some(&cached) = self.texture_cache.get(&cache_key) {
            return cached;
        }
        let rough = rough.and_then(|t| Some((self.decode(name, "map_Pr", "`Pr`", t, Encoding::Linear)?, t.channel)));
        let metal = metal.and_then(|t| Some((self.decode(name, "map_Pm", "`Pm`", t, Encoding::Linear)?, t.channel)));
        let index = (rough.is_some() || metal.is_some()).then(|| {
            let (packed, notes) = Texture::metal_rough_from_scalars(
                rough.as_ref().map(|(t, c)| (t, *c)),
                metal.as_ref().map(|(t, c)| (t, *c)),
            );
            self.warnings.extend(notes);
            self.textures.push(packed);
            (self.textures.len() - 1) as u32
        });
        self.texture_cache.insert(cache_key, index);
        index
    }

    fn usemtl(&mut self, name: &str, line: usize) {
        self.current = Some(match self.library.get(name).cloned() {
            Some(m) => self.material_index(&m),
            None => {
                if !self.warned_unknown.iter().any(|n| n == name) {
                    self.warned_unknown.push(name.to_owned());
                    self.warnings.push(format!(
                        "{}:{line}: material `{name}` is not defined in any MTL file; using the default material",
                        self.file.display()
                    ));
                }
                self.default_material()
            }
        });
    }

    fn mtllib(&mut self, rest: &str, line: usize) -> Result<(), SceneError> {
        if rest.is_empty() {
            return Err(self.err(line, "`mtllib` needs a file name"));
        }
        let dir = self.file.parent().unwrap_or(Path::new(""));
        // The name may contain spaces; if the whole rest of the line is not a
        // file, treat it as the standard's whitespace-separated list.
        let names: Vec<&str> = if dir.join(rest).is_file() {
            vec![rest]
        } else {
            rest.split_whitespace().collect()
        };
        for name in names {
            let path = dir.join(name);
            match super::error::read_input(&path, "material library", super::MAX_SCENE_FILE_BYTES) {
                Ok(bytes) => {
                    let (mats, warns) = parse_mtl_str(&String::from_utf8_lossy(&bytes), &path)?;
                    self.warnings.extend(warns);
                    for m in mats {
                        self.library.insert(m.name.clone(), m);
                    }
                }
                Err(e) => self.warnings.push(format!(
                    "{}:{line}: {}; its materials are replaced by the default material",
                    self.file.display(),
                    e
                )),
            }
        }
        Ok(())
    }

    /// The corner tangents of the faces whose material has a normal map
    /// (`norm`) and that have texture coordinates: MikkTSpace's
    /// ([`super::mikktspace_tangents`]; OBJ has no tangents) from the
    /// positions, coordinates and the faces' `vn` normals, or the flat
    /// face normal where a face has none. Empty when no face needs them.
    fn normal_map_tangents(&self) -> Vec<Option<[glam::Vec4; 3]>> {
        let mapped = |m: u32| self.materials.get(m as usize).is_some_and(|m| m.maps.normal.is_some());
        let faces: Vec<usize> = (0..self.faces.len())
            .filter(|&k| mapped(self.faces[k].2) && self.face_texcoords.get(k).copied().flatten().is_some())
            .collect();
        if faces.is_empty() {
            return Vec::new();
        }
        let (mut p, mut n, mut uv) = (Vec::new(), Vec::new(), Vec::new());
        for &k in &faces {
            let (v, vn, _) = self.faces[k];
            let q = v.map(|i| self.positions[i]);
            p.push(q);
            n.push(match vn {
                Some(vn) => vn.map(|i| self.normals[i].normalize_or_zero()),
                None => [(q[1] - q[0]).cross(q[2] - q[0]).normalize_or_zero(); 3],
            });
            let t = self.face_texcoords[k].unwrap_or_default();
            uv.push(t.map(|i| self.texcoords[i]));
        }
        let mut out = vec![None; self.faces.len()];
        if let Some(ts) = super::mikktspace_tangents(&p, &n, &uv) {
            for (&k, t) in faces.iter().zip(ts) {
                out[k] = Some(t);
            }
        }
        out
    }

    fn finish(mut self) -> Result<ObjModel, SceneError> {
        if self.faces.is_empty() {
            return Err(SceneError::in_file(self.file, "OBJ file contains no faces"));
        }
        if !self.opts.materials {
            self.materials = vec![Material::default_grey()];
            for f in &mut self.faces {
                f.2 = 0;
            }
        }
        let has_texture = |m: &Material| {
            m.texture.is_some() || m.maps.metal_rough.is_some() || m.maps.emission.is_some() || m.maps.normal.is_some()
        };
        let face_tangents = self.normal_map_tangents();
        if !self.materials.iter().any(has_texture) {
            self.textures.clear();
        } else {
            let textured = |m: u32| self.materials.get(m as usize).is_some_and(has_texture);
            let bare = (self.faces.iter().zip(&self.face_texcoords))
                .filter(|(f, t)| textured(f.2) && t.is_none())
                .count();
            if bare > 0 {
                self.warnings.push(format!(
                    "{}: {bare} face(s) use a textured material but have no texture coordinates (`f v/vt`); \
                     they show the material's base colour",
                    self.file.display()
                ));
            }
        }
        let mesh = IndexedMesh {
            positions: self.positions,
            normals: self.normals,
            faces: self.faces,
            texcoords: self.texcoords,
            face_texcoords: self.face_texcoords,
            face_tangents,
        };
        let mut model = mesh.into_model(self.file, "OBJ file", self.opts.smooth, self.materials, self.warnings)?;
        model.textures = self.textures;
        Ok(model)
    }
}

/// The two triangles of the parallelogram `corner + s·edge_u + t·edge_v`,
/// wound so their geometric normal is along `edge_u × edge_v`.
pub(super) fn quad_triangles(corner: Vec3, edge_u: Vec3, edge_v: Vec3, material: u32) -> [Triangle; 2] {
    let (a, b, c, d) = (corner, corner + edge_u, corner + edge_u + edge_v, corner + edge_v);
    [
        Triangle {
            v: [a, b, c],
            normals: None,
            uv: None,
            tangents: None,
            material,
        },
        Triangle {
            v: [a, c, d],
            normals: None,
            uv: None,
            tangents: None,
            material,
        },
    ]
}

/// Where a mesh path in a scene file points: relative to the scene's directory.
pub(super) fn resolve(scene_file: &Path, mesh: &str) -> PathBuf {
    scene_file.parent().unwrap_or(Path::new("")).join(mesh)
}

/// `1 vertex`, `3 vertices`, `2 normals`: the count in an index error.
fn count_of(n: usize, what: &str) -> String {
    match (n, what) {
        (1, _) => format!("1 {what}"),
        (_, "vertex") => format!("{n} vertices"),
        _ => format!("{n} {what}s"),
    }
}
