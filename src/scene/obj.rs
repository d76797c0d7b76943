//! Wavefront OBJ/MTL loading, and the automatic scene around a lone model.
//!
//! The parser is our own rather than `tobj`'s: every error must name its line
//! (tobj reports most errors without one), no input may panic (tobj 4.0.5
//! panics on an MTL line such as `Kd 0.5`), and a face without `vn` in a file
//! that has normals must not silently borrow another vertex's normal.
//!
//! Supported: `v` (extra values such as vertex colours are ignored), `vn`,
//! `vt` (counted for index checks only), `f` with `v`, `v/vt`, `v/vt/vn` and
//! `v//vn` elements, positive and negative (relative) indices, polygons of any
//! size (fan-triangulated, so they should be convex), `mtllib` and `usemtl`.
//! Everything else (`o`, `g`, `s`, `l`, `p`, curves, …) is ignored.

use super::error::parse_number;
use super::{Material, SceneError, Triangle};
use crate::math::Vec3;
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
    pub materials: Vec<Material>,
    /// Names of `materials` (the MTL `newmtl` names; `"default"` for
    /// [`Material::DEFAULT`], used by faces with no or an unknown material).
    pub material_names: Vec<String>,
    /// Emitted radiance of `materials` (MTL `Ke`), same indices; empty
    /// when nothing emits.
    pub emission: Vec<Vec3>,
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

/// One parsed face corner: position index and optional normal index (0-based).
#[derive(Clone, Copy)]
struct Corner {
    v: usize,
    vn: Option<usize>,
}

struct ObjParser<'a> {
    file: &'a Path,
    opts: ObjOptions,
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    texcoords: usize,
    /// Position indices, normal indices (all three or none), material.
    faces: Vec<([usize; 3], Option<[usize; 3]>, u32)>,
    /// Materials read from MTL files, by name, with their emission (`Ke`).
    library: HashMap<String, (Material, Vec3)>,
    materials: Vec<Material>,
    /// Emission of `materials`, same indices.
    emission: Vec<Vec3>,
    material_names: Vec<String>,
    current: Option<u32>,
    warned_unknown: Vec<String>,
    /// Elements kdray does not render (`l`, `p`, free-form `curv`,
    /// `curv2`, `surf`): keyword, count and first line, for one warning
    /// each. Grouping, smoothing and other statements that draw nothing
    /// are ignored without one.
    unrendered: Vec<(&'static str, usize, usize)>,
    warnings: Vec<String>,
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
            texcoords: 0,
            faces: Vec::new(),
            library: HashMap::new(),
            emission: Vec::new(),
            materials: Vec::new(),
            material_names: Vec::new(),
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
                "vt" => self.texcoords += 1,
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
            if let Some(t) = parts.next()
                && !t.is_empty()
            {
                self.index(t, self.texcoords, "texture coordinate", line)?;
            }
            let vn = match parts.next() {
                Some(n) if !n.is_empty() => Some(self.index(n, self.normals.len(), "normal", line)?),
                _ => None,
            };
            if parts.next().is_some() {
                return Err(self.err(line, format!("face element `{w}` has more than 3 parts")));
            }
            corners.push(Corner { v, vn });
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
            let vn = match tri.map(|c| c.vn) {
                [Some(a), Some(b), Some(c)] => Some([a, b, c]),
                _ => None,
            };
            self.faces.push((v, vn, material));
        }
        Ok(())
    }

    /// Index of [`Material::DEFAULT`] in the model's list, adding it on first use.
    fn default_material(&mut self) -> u32 {
        self.material_index("default", Material::DEFAULT, Vec3::ZERO)
    }

    fn material_index(&mut self, name: &str, m: Material, emission: Vec3) -> u32 {
        if let Some(i) = self.material_names.iter().position(|n| n == name) {
            return i as u32;
        }
        self.materials.push(m);
        self.material_names.push(name.to_owned());
        self.emission.push(emission);
        (self.materials.len() - 1) as u32
    }

    fn usemtl(&mut self, name: &str, line: usize) {
        self.current = Some(match self.library.get(name).copied() {
            Some((m, e)) => self.material_index(name, m, e),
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
                    for (n, m, e) in mats {
                        self.library.insert(n, (m, e));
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

    fn finish(mut self) -> Result<ObjModel, SceneError> {
        if self.faces.is_empty() {
            return Err(SceneError::in_file(self.file, "OBJ file contains no faces"));
        }
        if !self.opts.materials {
            self.materials = vec![Material::DEFAULT];
            self.material_names = vec!["default".into()];
            self.emission = vec![Vec3::ZERO];
            for f in &mut self.faces {
                f.2 = 0;
            }
        }
        if self.emission.iter().all(|e| *e == Vec3::ZERO) {
            self.emission.clear();
        }
        let mesh = IndexedMesh {
            positions: self.positions,
            normals: self.normals,
            faces: self.faces,
        };
        let mut model = mesh.into_model(
            self.file,
            "OBJ file",
            self.opts.smooth,
            self.materials,
            self.material_names,
            self.warnings,
        )?;
        model.emission = self.emission;
        Ok(model)
    }
}

/// One face of an [`IndexedMesh`]: position indices, normal indices (all
/// three or none), material.
pub(super) type Face = ([usize; 3], Option<[usize; 3]>, u32);

/// An indexed triangle mesh as a reader produced it, before triangles are
/// built: the one place every format's faces become [`Triangle`]s.
pub(super) struct IndexedMesh {
    pub positions: Vec<Vec3>,
    /// Normals the file gave (indexed by the faces' normal indices).
    pub normals: Vec<Vec3>,
    pub faces: Vec<Face>,
}

impl IndexedMesh {
    /// The model: triangles with the file's normals where given, else (with
    /// `smooth`) area-weighted vertex normals, flat shading otherwise;
    /// zero-area triangles dropped with one warning; an error when none is
    /// left. `what` names the kind of file ("PLY file").
    pub(super) fn into_model(
        self,
        file: &Path,
        what: &str,
        smooth: bool,
        materials: Vec<Material>,
        material_names: Vec<String>,
        mut warnings: Vec<String>,
    ) -> Result<ObjModel, SceneError> {
        let pos = &self.positions;
        // Area-weighted vertex normals: the sum of the unnormalized face
        // normals (twice the face area times the unit normal) around a vertex.
        let mut computed = Vec::new();
        if smooth && self.faces.iter().any(|f| f.1.is_none()) {
            computed = vec![Vec3::ZERO; pos.len()];
            for (v, _, _) in &self.faces {
                let n = (pos[v[1]] - pos[v[0]]).cross(pos[v[2]] - pos[v[0]]);
                if n.is_finite() {
                    for &i in v {
                        computed[i] += n;
                    }
                }
            }
        }
        let unit_all = |ns: [Vec3; 3]| {
            let ns = ns.map(|n| n.normalize_or_zero());
            ns.iter().all(|n| *n != Vec3::ZERO).then_some(ns)
        };
        let mut degenerate = 0usize;
        let mut triangles = Vec::with_capacity(self.faces.len());
        for (v, vn, material) in &self.faces {
            let p = v.map(|i| pos[i]);
            let n_g = (p[1] - p[0]).cross(p[2] - p[0]);
            if n_g == Vec3::ZERO || !n_g.is_finite() {
                degenerate += 1;
                continue;
            }
            let normals = if !smooth {
                None
            } else if let Some(vn) = vn {
                unit_all(vn.map(|i| self.normals[i]))
            } else {
                unit_all(v.map(|i| computed[i]))
            };
            triangles.push(Triangle {
                v: p,
                normals,
                material: *material,
            });
        }
        if degenerate > 0 {
            warnings.push(format!(
                "{}: dropped {degenerate} degenerate (zero-area) triangle{}",
                file.display(),
                if degenerate == 1 { "" } else { "s" }
            ));
        }
        if triangles.is_empty() {
            return Err(SceneError::in_file(
                file,
                format!("{what} contains only degenerate faces"),
            ));
        }
        Ok(ObjModel {
            triangles,
            materials,
            material_names,
            emission: Vec::new(),
            warnings,
        })
    }
}

/// The MTL statements we read for one material.
#[derive(Clone, Copy, Debug, Default)]
struct MtlRaw {
    kd: Option<Vec3>,
    ke: Option<Vec3>,
    ks: Option<Vec3>,
    tf: Option<Vec3>,
    ns: Option<f32>,
    ni: Option<f32>,
    d: Option<f32>,
    illum: Option<u32>,
}

/// Named materials read from one MTL file with their emission (`Ke`),
/// plus its warnings.
pub type MtlLibrary = (Vec<(String, Material, Vec3)>, Vec<String>);

/// Parses MTL text into named materials (mapped by [`mtl_material`]) plus
/// warnings. Syntax errors (a non-numeric `Kd`, a property before `newmtl`)
/// are errors naming the MTL file and line. `file` only names the text in
/// messages; nothing is read.
pub fn parse_mtl_str(text: &str, file: &Path) -> Result<MtlLibrary, SceneError> {
    let err = |line: usize, msg: String| SceneError::at_line(file, line, msg);
    let mut out: Vec<(String, MtlRaw)> = Vec::new();
    let mut warnings = Vec::new();
    let mut warned_texture = false;
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let content = raw.split('#').next().unwrap_or("");
        let mut words = content.split_whitespace();
        let Some(key) = words.next() else { continue };
        if key == "newmtl" {
            let name = content.trim_start()["newmtl".len()..].trim();
            if name.is_empty() {
                return Err(err(line, "`newmtl` needs a material name".into()));
            }
            out.push((name.to_owned(), MtlRaw::default()));
            continue;
        }
        if key.starts_with("map_") || matches!(key, "bump" | "disp" | "decal" | "refl" | "norm") {
            // Texture maps are not rendered: say so once per file, naming
            // what replaces them, whether or not the image exists.
            if !warned_texture {
                warned_texture = true;
                let image = content.split_whitespace().last().unwrap_or("");
                let image_path = file.parent().unwrap_or(Path::new("")).join(image);
                let missing = if image_path.is_file() {
                    ""
                } else {
                    " (and the file is missing)"
                };
                warnings.push(format!(
                    "{}:{line}: texture maps such as `{key} {image}`{missing} are not supported; \
                     materials use their constant colours (Kd, Ks) instead",
                    file.display()
                ));
            }
            continue;
        }
        if !matches!(key, "Kd" | "Ks" | "Tf" | "Ke" | "Ns" | "Ni" | "d" | "Tr" | "illum") {
            continue; // Ka, …: not used by the renderer
        }
        let Some((_, m)) = out.last_mut() else {
            return Err(err(line, format!("`{key}` before any `newmtl`")));
        };
        let args: Vec<&str> = words.collect();
        let number = |w: &str| -> Result<f32, SceneError> {
            parse_number(w).map_err(|e| err(line, format!("`{key}` value `{w}` {}", e.describe())))
        };
        let single = || -> Result<f32, SceneError> {
            match args.as_slice() {
                [w] => number(w),
                _ => Err(err(line, format!("`{key}` needs exactly one number"))),
            }
        };
        match key {
            "Kd" | "Ks" | "Tf" | "Ke" => {
                if matches!(args.first(), Some(&"spectral") | Some(&"xyz")) {
                    warnings.push(format!(
                        "{}:{line}: `{key} {}` colours are not supported; ignored",
                        file.display(),
                        args[0]
                    ));
                    continue;
                }
                // `Kd r [g b]`: a single value is grey.
                let c = match args.as_slice() {
                    [r] => Vec3::splat(number(r)?),
                    [r, g, b] => Vec3::new(number(r)?, number(g)?, number(b)?),
                    _ => return Err(err(line, format!("`{key}` needs 1 or 3 numbers"))),
                };
                if key == "Ke" {
                    // Emission (rendered by the path integrator); any
                    // non-negative radiance. Exporters write `Ke 0 0 0`
                    // into every material.
                    if c.min_element() < 0.0 {
                        warnings.push(format!(
                            "{}:{line}: `Ke` {} is negative; 0 used",
                            file.display(),
                            args.join(" ")
                        ));
                    }
                    m.ke = Some(c.max(Vec3::ZERO));
                    continue;
                }
                let clamped = c.clamp(Vec3::ZERO, Vec3::ONE);
                if clamped != c {
                    // Reflectances above 1 would create energy; TOML
                    // scenes refuse them, exporters write them.
                    warnings.push(format!(
                        "{}:{line}: `{key}` {} clamped to [0, 1]",
                        file.display(),
                        args.join(" ")
                    ));
                }
                match key {
                    "Kd" => m.kd = Some(clamped),
                    "Ks" => m.ks = Some(clamped),
                    _ => m.tf = Some(clamped),
                }
            }
            "Ns" => {
                let ns = single()?;
                if ns < 0.0 {
                    warnings.push(format!("{}:{line}: `Ns` {ns} is negative; 0 used", file.display()));
                }
                m.ns = Some(ns.max(0.0));
            }
            "Ni" => {
                let ni = single()?;
                if ni <= 0.0 {
                    warnings.push(format!(
                        "{}:{line}: `Ni` {ni} is not a positive index of refraction; 1.5 used for glass",
                        file.display()
                    ));
                }
                m.ni = Some(ni);
            }
            "d" | "Tr" => {
                let v = single()?;
                if !(0.0..=1.0).contains(&v) {
                    warnings.push(format!("{}:{line}: `{key}` {v} clamped to [0, 1]", file.display()));
                }
                let v = v.clamp(0.0, 1.0);
                m.d = Some(if key == "d" { v } else { 1.0 - v });
            }
            _ => {
                let [w] = args.as_slice() else {
                    return Err(err(line, "`illum` needs exactly one integer".into()));
                };
                m.illum = Some(
                    w.parse()
                        .map_err(|_| err(line, format!("`illum` value `{w}` is not a non-negative integer")))?,
                );
            }
        }
    }
    Ok((
        out.into_iter()
            .map(|(n, r)| (n, mtl_material(&r), r.ke.unwrap_or(Vec3::ZERO)))
            .collect(),
        warnings,
    ))
}

/// Maps MTL parameters onto our materials, first match wins:
///
/// 1. **Glass** if `illum` is 4, 6 or 7, or `d < 1` (or `Tr > 0`): `ior = Ni`
///    (1.5 when absent or not positive), `tint = Tf`, else `Kd`, else white.
/// 2. **Metal** (Schlick Fresnel, F0 = `Ks`) for `illum 5`; **mirror**
///    (`fresnel: false`, reflectance `Ks`) for `illum 3`. When `Ks` is absent
///    or black, `Kd` (else white) is the reflectance.
/// 3. **Metal** for a "polished" material: `Ns ≥ 900` and `Ks ≥ 0.5` in
///    every channel with `Kd` under 0.1 (a dark base under a strong mirror
///    lobe is how exporters write metals); F0 = `Ks`.
/// 4. **Glossy** if `Ks` is non-black, `Ns > 0` and `illum` is not 0 or 1
///    (those models have no highlight): albedo `Kd`, specular `Ks`, exponent `Ns`.
/// 5. **Diffuse** with albedo `Kd` (0.7 grey when absent).
///
/// All colours are clamped to `[0, 1]`.
fn mtl_material(m: &MtlRaw) -> Material {
    let kd = m.kd;
    let ks = m.ks.unwrap_or(Vec3::ZERO);
    let illum = m.illum.unwrap_or(2);
    if matches!(illum, 4 | 6 | 7) || m.d.is_some_and(|d| d < 1.0) {
        let ior = m.ni.filter(|&n| n > 0.0).unwrap_or(1.5);
        return Material::Glass {
            ior,
            tint: m.tf.or(kd).unwrap_or(Vec3::ONE),
        };
    }
    if matches!(illum, 3 | 5) {
        let reflectance = if ks.max_element() > 0.0 {
            ks
        } else {
            kd.unwrap_or(Vec3::ONE)
        };
        return Material::Metal {
            reflectance,
            fresnel: illum == 5,
        };
    }
    let ns = m.ns.unwrap_or(0.0);
    if ns >= 900.0 && ks.min_element() >= 0.5 && kd.unwrap_or(Vec3::ZERO).max_element() < 0.1 {
        return Material::Metal {
            reflectance: ks,
            fresnel: true,
        };
    }
    let albedo = kd.unwrap_or(Vec3::splat(0.7));
    if ks.max_element() > 0.0 && ns > 0.0 && illum >= 2 {
        return Material::Glossy {
            albedo,
            specular: ks,
            exponent: ns,
        };
    }
    Material::Diffuse { albedo }
}

/// The two triangles of the parallelogram `corner + s·edge_u + t·edge_v`,
/// wound so their geometric normal is along `edge_u × edge_v`.
pub(super) fn quad_triangles(corner: Vec3, edge_u: Vec3, edge_v: Vec3, material: u32) -> [Triangle; 2] {
    let (a, b, c, d) = (corner, corner + edge_u, corner + edge_u + edge_v, corner + edge_v);
    [
        Triangle {
            v: [a, b, c],
            normals: None,
            material,
        },
        Triangle {
            v: [a, c, d],
            normals: None,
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
