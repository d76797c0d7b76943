//! The triangle builder every mesh reader shares (OBJ, PLY, STL, OFF,
//! glTF): an indexed mesh as a file gave it becomes [`Triangle`]s with the
//! file's normals, computed smooth normals or flat shading, and texture
//! coordinates where the format has them.

use super::obj::ObjModel;
use super::{Material, SceneError, Triangle};
use crate::math::{Vec2, Vec3};
use std::path::Path;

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
    /// Texture coordinates (image convention), indexed by `face_texcoords`.
    pub texcoords: Vec<Vec2>,
    /// Each face's texture coordinate indices (all three or none); empty
    /// when the format has none.
    pub face_texcoords: Vec<Option<[usize; 3]>>,
    /// Each face's corner tangent frames for a normal map
    /// ([`Triangle::tangents`]); empty when no face has one.
    pub face_tangents: Vec<Option<[glam::Vec4; 3]>>,
}

impl IndexedMesh {
    /// A mesh without texture coordinates (PLY, STL, OFF); `normals` may be
    /// empty.
    pub(super) fn untextured(positions: Vec<Vec3>, normals: Vec<Vec3>, faces: Vec<Face>) -> Self {
        IndexedMesh {
            positions,
            normals,
            faces,
            texcoords: Vec::new(),
            face_texcoords: Vec::new(),
            face_tangents: Vec::new(),
        }
    }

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
            let ns = ns.map(unit_or_zero);
            ns.iter().all(|n| *n != Vec3::ZERO).then_some(ns)
        };
        let mut degenerate = 0usize;
        let mut triangles = Vec::with_capacity(self.faces.len());
        for (k, (v, vn, material)) in self.faces.iter().enumerate() {
            let p = v.map(|i| pos[i]);
            let n_g = (p[1] - p[0]).cross(p[2] - p[0]);
            if n_g == Vec3::ZERO || !n_g.is_finite() {
                degenerate += 1;
                continue;
            }
            let mut normals = if !smooth {
                None
            } else if let Some(vn) = vn {
                unit_all(vn.map(|i| self.normals[i]))
            } else {
                unit_all(v.map(|i| computed[i]))
            };
            let uv = self
                .face_texcoords
                .get(k)
                .copied()
                .flatten()
                .map(|t| t.map(|i| self.texcoords[i]));
            // Tangents only with texture coordinates, and always with
            // normals (the frame's n): a flat-shaded normal-mapped face gets
            // its geometric normal at each corner.
            let tangents = self.face_tangents.get(k).copied().flatten().filter(|_| uv.is_some());
            if tangents.is_some() && normals.is_none() {
                normals = Some([unit_or_zero(n_g); 3]);
            }
            triangles.push(Triangle {
                v: p,
                normals,
                uv,
                tangents,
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
            textures: Vec::new(),
            warnings,
        })
    }
}

/// `n / |n|`, or zero for a zero or non-finite `n`. Where `|n|²` leaves
/// f32's normal range (the area-weighted normal of a mesh at a 1e-20 scale
/// is ~1e-40, subnormal, with a few bits of precision left; one near 1e19
/// overflows) the vector is first scaled by its largest component, so
/// the result is unit length at any scale. Elsewhere exactly
/// `normalize_or_zero`.
fn unit_or_zero(n: Vec3) -> Vec3 {
    let l2 = n.length_squared();
    if l2.is_finite() && l2 >= f32::MIN_POSITIVE {
        return n.normalize_or_zero();
    }
    let m = n.abs().max_element();
    if !(m.is_finite() && m > 0.0) {
        return Vec3::ZERO;
    }
    (n / m).normalize_or_zero()
}
