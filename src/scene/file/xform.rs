//! Mesh placement in a scene file: the affine transform of a `mesh`
//! object (scale, rotation, translation) applied to positions, shading
//! normals and winding.

use super::*;

/// An affine mesh placement: `p ↦ linear·p + translate`.
pub(in crate::scene) struct Xform {
    linear: Mat3,
    /// Inverse transpose of `linear`, for normals.
    normal: Mat3,
    translate: Vec3,
    /// `det(linear) < 0`: a mirroring transform, which reverses winding.
    flips: bool,
}

impl Xform {
    pub(in crate::scene) fn new(linear: Mat3, translate: Vec3) -> Self {
        Xform {
            linear,
            normal: linear.inverse().transpose(),
            translate,
            flips: linear.determinant() < 0.0,
        }
    }

    /// The triangle in world space. Shading normals go through the inverse
    /// transpose and are renormalized; a mirroring transform swaps two
    /// vertices so the geometric normal keeps agreeing with them.
    pub(in crate::scene) fn apply(&self, t: &Triangle, material: u32) -> Triangle {
        if self.linear == Mat3::IDENTITY && self.translate == Vec3::ZERO {
            // Exactly the file's triangle (no renormalized normals, no
            // `-0 + 0`): a written scene reloads bit for bit.
            return Triangle { material, ..*t };
        }
        let mut v = t.v.map(|p| self.linear * p + self.translate);
        let mut normals = t.normals.map(|ns| ns.map(|n| (self.normal * n).normalize()));
        let mut uv = t.uv;
        // Tangents are surface directions: the linear part itself, then
        // renormalized; a mirror turns the frame's handedness, so `w`
        // changes sign (b = w · n × t with n and t both transformed).
        let sign = if self.flips { -1.0 } else { 1.0 };
        let mut tangents = t
            .tangents
            .map(|ts| ts.map(|q| (self.linear * q.truncate()).normalize_or_zero().extend(q.w * sign)));
        if self.flips {
            if let Some(ts) = tangents.as_mut() {
                ts.swap(1, 2);
            }
            v.swap(1, 2);
            if let Some(ns) = normals.as_mut() {
                ns.swap(1, 2);
            }
            if let Some(uv) = uv.as_mut() {
                uv.swap(1, 2);
            }
        }
        Triangle {
            v,
            normals,
            uv,
            tangents,
            material,
        }
    }
}
