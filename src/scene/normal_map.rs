//! Tangent-space normal maps (glTF's `normalTexture`): the map of a
//! material, the tangent frames of its triangles (a file's `TANGENT`, or
//! MikkTSpace's), and the perturbed shading normal both renderers use
//! (`perturb` here, `normal_mapped` in `shaders/normal_maps.wgsl`: the same
//! operations in the same order).
//!
//! Decisions:
//! - The texel is decoded linear ([`super::Encoding::Linear`]) and read as
//!   glTF says: `n_ts = normalize((2·rgb − 1) · (scale, scale, 1))`, x
//!   along the tangent, y along the bitangent, z along the normal.
//! - The frame at a hit: the interpolated tangent made perpendicular to the
//!   interpolated shading normal `n` (Gram-Schmidt), the bitangent
//!   `w · n × t` with `w` the sign of the interpolated handedness (glTF's
//!   `bitangent = cross(normal, tangent.xyz) * tangent.w`).
//! - Fallbacks, each exact (the unperturbed normal, never a NaN): a tangent
//!   parallel to the normal or of zero length (degenerate texture
//!   coordinates), a texel whose tangent-space normal is zero, and a
//!   perturbed normal on the other side of the geometric surface than `n`
//!   (a map texel with blue < 0.5, or a tilt past the horizon of a
//!   strongly curved smooth normal). The last would otherwise be mirrored
//!   to the ray's side by the hit record's shading-normal flip and light
//!   the surface from a direction the map never meant.
//! - Back faces: the perturbed normal is computed in the outward frame
//!   (t, b, n as the file gives them) and then flipped to the ray's side
//!   with the shading normal, i.e. the whole frame (−t, −b, −n) turns:
//!   glTF's rule for double-sided materials (every kdray surface is shaded
//!   on both sides).

use super::TextureRef;
use crate::math::{Vec2, Vec3};
use glam::Vec4;

/// The smallest squared length of the tangent's part perpendicular to the
/// normal, relative to the tangent's own, that makes a frame (a tangent
/// within 1e-3 rad of the normal is degenerate: [`perturb`] keeps the
/// normal). Shared with the kernel (`NORMAL_MAP_MIN_TANGENT2`).
pub const NORMAL_MAP_MIN_TANGENT2: f32 = 1e-6;

/// The smallest cosine between the view direction `wo` and the perturbed
/// normal (turned to the ray's side) that [`perturb`] keeps; below it, the
/// unperturbed normal. Why 1e-3 (0.06° above the horizon): any positive
/// margin removes the black pixels (wo below p); a margin far above f32
/// rounding of the cosine (~1e-7) makes the two backends, which round
/// differently, pick the same normal except on a set of measure ~1e-4 of
/// the cosine's range around the threshold, and 1e-3 is small enough that
/// the map is kept at every view the map's author could see it from
/// (Cycles' `ensure_valid_reflection` bends from 0.01). Shared with the
/// kernel (`NORMAL_MAP_MIN_COS_WO`).
pub const NORMAL_MAP_MIN_COS_WO: f32 = 1e-3;

/// A material's tangent-space normal map and its `scale` (glTF
/// `normalTexture.scale`: multiplies the map's x and y).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NormalMap {
    pub texture: TextureRef,
    pub scale: f32,
}

/// The shading normal perturbed by a normal-map texel `rgb` (linear, in
/// [0, 1]) in the frame of the unit shading normal `n` and the interpolated
/// tangent `t` (xyz; `w`: handedness, its sign used), on the side of the
/// geometric normal `n_g` where `n` is (both outward, before the flip to
/// the ray's side), seen from `wo` (minus the ray's direction, any
/// length). Returns `n` itself where the frame or the texel is
/// degenerate or `wo` is not above the perturbed normal (module notes). The twin of `normal_mapped` in
/// `shaders/normal_maps.wgsl`.
#[inline]
pub fn perturb(n: Vec3, n_g: Vec3, wo: Vec3, t: Vec4, rgb: Vec3, scale: f32) -> Vec3 {
    let t3 = t.truncate();
    let tp = t3 - n * n.dot(t3);
    let l2 = tp.dot(tp);
    // A tangent within ~1e-3 rad of the normal, or zero, or not finite
    // (the comparison is false for NaN).
    if !(l2 > NORMAL_MAP_MIN_TANGENT2 * t3.dot(t3) && l2.is_finite()) {
        return n;
    }
    let tu = tp / l2.sqrt();
    let sign = if t.w < 0.0 { -1.0 } else { 1.0 };
    let b = n.cross(tu) * sign;
    let ts = (rgb * 2.0 - Vec3::ONE) * Vec3::new(scale, scale, 1.0);
    let p = tu * ts.x + b * ts.y + n * ts.z;
    let p2 = p.dot(p);
    if !(p2 > 0.0 && p2.is_finite()) {
        return n;
    }
    let p = p / p2.sqrt();
    if p.dot(n_g) * n.dot(n_g) <= 0.0 {
        return n;
    }
    // `p` turned to the ray's side as `SceneQuery::hit_record` turns the
    // shading normal (front face: wo · n_g > 0, i.e. ray.dir · n_g < 0).
    let n_geom = if wo.dot(n_g) > 0.0 { n_g } else { -n_g };
    let p_side = if p.dot(n_geom) < 0.0 { -p } else { p };
    // False for NaN.
    if wo.dot(p_side) > NORMAL_MAP_MIN_COS_WO * wo.length() {
        p
    } else {
        n
    }
}

/// The tangent frames MikkTSpace generates for triangles with corner
/// positions, unit normals and texture coordinates (image convention: v
/// down, as kdray stores them), per corner. `None` when it fails (no
/// usable triangle).
///
/// kdray's (and glTF's) texture coordinates have v pointing down the image,
/// while MikkTSpace (Blender, the normal-map bakers) works with v up: it is
/// given `(u, 1 − v)`, which leaves the tangent (∂p/∂u) as it is and gives
/// the handedness glTF's `TANGENT` has for the same mesh (three.js does the
/// same by negating MikkTSpace's sign for glTF, `computeMikkTSpaceTangents`'
/// `negateSign`).
pub fn mikktspace_tangents(
    positions: &[[Vec3; 3]],
    normals: &[[Vec3; 3]],
    uvs: &[[Vec2; 3]],
) -> Option<Vec<[Vec4; 3]>> {
    struct Mesh<'a> {
        p: &'a [[Vec3; 3]],
        n: &'a [[Vec3; 3]],
        uv: &'a [[Vec2; 3]],
        out: Vec<[Vec4; 3]>,
    }
    impl mikktspace::Geometry for Mesh<'_> {
        fn num_faces(&self) -> usize {
            self.p.len()
        }
        fn num_vertices_of_face(&self, _: usize) -> usize {
            3
        }
        fn position(&self, f: usize, v: usize) -> [f32; 3] {
            self.p[f][v].to_array()
        }
        fn normal(&self, f: usize, v: usize) -> [f32; 3] {
            self.n[f][v].to_array()
        }
        fn tex_coord(&self, f: usize, v: usize) -> [f32; 2] {
            let uv = self.uv[f][v];
            [uv.x, 1.0 - uv.y]
        }
        fn set_tangent_encoded(&mut self, t: [f32; 4], f: usize, v: usize) {
            self.out[f][v] = Vec4::from_array(t);
        }
    }
    let n = positions.len();
    if normals.len() != n || uvs.len() != n || n == 0 {
        return None;
    }
    let mut mesh = Mesh {
        p: positions,
        n: normals,
        uv: uvs,
        out: vec![[Vec4::ZERO; 3]; n],
    };
    mikktspace::generate_tangents(&mut mesh).then_some(mesh.out)
}

/// The interpolated tangent at barycentrics `(u, v)` (weights `1 − u − v`,
/// `u`, `v` of corners 0, 1, 2, as the normals).
#[inline]
pub fn interpolate_tangent(t: &[Vec4; 3], u: f32, v: f32) -> Vec4 {
    let w = 1.0 - u - v;
    w * t[0] + u * t[1] + v * t[2]
}

/// Gives MikkTSpace tangents to the triangles that a normal map needs but
/// that have none: those with texture coordinates whose material has a
/// normal map (a scene file's `normal_map` on a quad, or on a mesh whose
/// own materials had none); the frame's normals are the triangle's, or
/// its flat normal, which then becomes its shading normal at each corner
/// (`Triangle::tangents` come with normals).
pub fn add_missing_tangents(triangles: &mut [super::Triangle], materials: &[super::Material]) {
    let mapped = |t: &super::Triangle| {
        t.tangents.is_none()
            && t.uv.is_some()
            && materials
                .get(t.material as usize)
                .is_some_and(|m| m.maps.normal.is_some())
    };
    let picked: Vec<usize> = (0..triangles.len()).filter(|&k| mapped(&triangles[k])).collect();
    if picked.is_empty() {
        return;
    }
    for &k in &picked {
        let t = &mut triangles[k];
        if t.normals.is_none() {
            let n = t.geometric_normal().normalize_or_zero();
            t.normals = Some([n; 3]);
        }
    }
    let p: Vec<[Vec3; 3]> = picked.iter().map(|&k| triangles[k].v).collect();
    let n: Vec<[Vec3; 3]> = picked
        .iter()
        .map(|&k| triangles[k].normals.unwrap_or_default())
        .collect();
    let uv: Vec<[Vec2; 3]> = picked.iter().map(|&k| triangles[k].uv.unwrap_or_default()).collect();
    if let Some(ts) = mikktspace_tangents(&p, &n, &uv) {
        for (&k, t) in picked.iter().zip(ts) {
            triangles[k].tangents = Some(t);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_texel_keeps_the_normal_and_a_tilt_turns_it() {
        let n = Vec3::Z;
        let t = Vec4::new(1.0, 0.0, 0.0, 1.0);
        // (0.5, 0.5, 1) encodes (0, 0, 1).
        let p = perturb(n, n, Vec3::Z, t, Vec3::new(0.5, 0.5, 1.0), 1.0);
        assert!((p - n).length() < 1e-6, "{p}");
        // +x in tangent space is +t; +y is +b = n × t = +y; w = −1 flips b.
        let tilt = Vec3::new(0.5 + 0.5 * 0.6, 0.5, 0.5 + 0.5 * 0.8);
        let p = perturb(n, n, Vec3::Z, t, tilt, 1.0);
        assert!((p - Vec3::new(0.6, 0.0, 0.8)).length() < 1e-4, "{p}");
        let p = perturb(n, n, Vec3::Z, t, Vec3::new(0.5, 0.5 + 0.5 * 0.6, 0.5 + 0.5 * 0.8), 1.0);
        assert!((p - Vec3::new(0.0, 0.6, 0.8)).length() < 1e-4, "{p}");
        let p = perturb(
            n,
            n,
            Vec3::Z,
            t * Vec4::new(1.0, 1.0, 1.0, -1.0),
            Vec3::new(0.5, 0.8, 0.9),
            1.0,
        );
        assert!(p.y < 0.0, "{p}");
        // scale multiplies x and y before normalizing.
        let p = perturb(n, n, Vec3::Z, t, tilt, 0.0);
        assert!((p - n).length() < 1e-6, "{p}");
    }

    #[test]
    fn degenerate_frames_fall_back_to_the_normal_exactly() {
        let n = Vec3::Z;
        let tilt = Vec3::new(0.9, 0.5, 0.7);
        for t in [
            Vec4::ZERO,
            Vec4::new(0.0, 0.0, 1.0, 1.0),
            Vec4::new(f32::NAN, 0.0, 0.0, 1.0),
            Vec4::new(f32::INFINITY, 0.0, 0.0, 1.0),
        ] {
            assert_eq!(perturb(n, n, Vec3::Z, t, tilt, 1.0), n, "{t}");
        }
        let t = Vec4::new(1.0, 0.0, 0.0, 1.0);
        // A texel with blue < 0.5 points below the surface; (0.5, 0.5, 0.5)
        // is the zero vector.
        assert_eq!(perturb(n, n, Vec3::Z, t, Vec3::new(0.5, 0.5, 0.2), 1.0), n);
        assert_eq!(perturb(n, n, Vec3::Z, t, Vec3::splat(0.5), 1.0), n);
        // A smooth normal tilted 80° from the geometric one, tilted 30° more
        // by the map: past the horizon, so the normal itself.
        let ns = Vec3::new(80f32.to_radians().sin(), 0.0, 80f32.to_radians().cos());
        let tn = Vec4::new(ns.z, 0.0, -ns.x, 1.0);
        let rgb = Vec3::new(0.5 + 0.5 * 0.5, 0.5, 0.5 + 0.5 * 0.866);
        assert_eq!(perturb(ns, Vec3::Z, Vec3::Z, tn, rgb, 1.0), ns);
    }

    #[test]
    fn a_view_below_the_perturbed_normal_keeps_the_normal_exactly() {
        // The map tilts 35° towards +x; wo 70° from the normal towards −x
        // is 15° below the perturbed normal's horizon (cos(105°) < 0).
        let (n, t) = (Vec3::Z, Vec4::new(1.0, 0.0, 0.0, 1.0));
        let th = 35f32.to_radians();
        let rgb = Vec3::new(0.5 + 0.5 * th.sin(), 0.5, 0.5 + 0.5 * th.cos());
        let a = 70f32.to_radians();
        let wo = Vec3::new(-a.sin(), 0.0, a.cos());
        assert_eq!(perturb(n, n, 3.0 * wo, t, rgb, 1.0), n);
        // Towards +x it is kept, from either length of wo.
        let wo = Vec3::new(a.sin(), 0.0, a.cos());
        let p = perturb(n, n, 3.0 * wo, t, rgb, 1.0);
        assert!((p - Vec3::new(th.sin(), 0.0, th.cos())).length() < 1e-4, "{p}");
        // Within 1e-3 of the horizon (cos 5e-4): the normal; 2e-3: kept.
        for (c, kept) in [(5e-4f32, false), (2e-3, true)] {
            let p_want = Vec3::new(th.sin(), 0.0, th.cos());
            let side = p_want.cross(Vec3::Y);
            let wo = c * p_want + (1.0 - c * c).sqrt() * side;
            assert!(wo.z > 0.0);
            assert_eq!(perturb(n, n, wo, t, rgb, 1.0) != n, kept, "cos {c}");
        }
        // From below the surface (a back face) the rule holds on the other
        // side: wo mirrored through the plane is below −p's horizon.
        let wo = Vec3::new(-a.sin(), 0.0, -a.cos());
        assert!(perturb(n, n, wo, t, rgb, 1.0) != n);
        let wo = Vec3::new(a.sin(), 0.0, -a.cos());
        assert_eq!(perturb(n, n, wo, t, rgb, 1.0), n);
        // NaN wo: the normal.
        assert_eq!(perturb(n, n, Vec3::NAN, t, rgb, 1.0), n);
    }

    /// Triangles built in code with tangents but no normals (or no texture
    /// coordinates) are not normal-mapped on the CPU either: the GPU writes
    /// a tangent row only after a normals row (`gpu::arrays`).
    #[test]
    fn tangents_without_normals_or_uv_are_not_mapped() {
        use crate::scene::{Bsdf, Camera, Material, RenderSettings, Scene, Texture, Triangle, UvTransform, Wrap};
        let th = 35f32.to_radians();
        let texel = [0.5 + 0.5 * th.sin(), 0.5, 0.5 + 0.5 * th.cos()].map(|c| (c * 65535.0).round() as u16);
        let mut material = Material::new("m", Bsdf::Diffuse { albedo: Vec3::ONE });
        material.maps.normal = Some(NormalMap {
            texture: TextureRef {
                texture: 0,
                transform: UvTransform::IDENTITY,
            },
            scale: 1.0,
        });
        let tri = |normals: bool, uv: bool| Triangle {
            v: [Vec3::ZERO, Vec3::X, Vec3::Y],
            normals: normals.then_some([Vec3::Z; 3]),
            uv: uv.then_some([Vec2::ZERO, Vec2::X, Vec2::Y]),
            tangents: Some([Vec4::new(1.0, 0.0, 0.0, 1.0); 3]),
            material: 0,
        };
        let scene = |t: Triangle| Scene {
            camera: Camera {
                eye: Vec3::new(0.0, 0.0, 3.0),
                look_at: Vec3::ZERO,
                up: Vec3::Y,
                vfov_deg: 40.0,
            },
            settings: RenderSettings::default(),
            materials: vec![material.clone()],
            lights: Vec::new(),
            triangles: vec![t],
            spheres: Vec::new(),
            textures: vec![Texture {
                name: "tilt".into(),
                width: 1,
                height: 1,
                wrap: [Wrap::Repeat; 2],
                texels: vec![texel],
                alpha: Vec::new(),
            }],
            environment: None,
        };
        let (n, uv) = (Vec3::Z, Vec2::splat(0.25));
        let bary = (0.25, 0.25);
        for (normals, has_uv, mapped) in [(true, true, true), (false, true, false), (true, false, false)] {
            let s = scene(tri(normals, has_uv));
            assert_eq!(s.uses_normal_maps(), mapped, "normals {normals}, uv {has_uv}");
            let p = s.normal_mapped(&s.triangles[0], n, n, Vec3::Z, bary, uv);
            assert_eq!(p != n, mapped, "normals {normals}, uv {has_uv}: {p}");
        }
    }

    #[test]
    fn mikktspace_gives_du_and_gltf_handedness_on_a_plane() {
        // A quad in z = 0, u along +x, v (down the image) along −y: the
        // glTF layout of an unmirrored texture, whose TANGENT is (1,0,0,1).
        let p = [
            [
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(1.0, 1.0, 0.0),
            ],
            [
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 1.0, 0.0),
                Vec3::new(0.0, 1.0, 0.0),
            ],
        ];
        let uv = p.map(|f| f.map(|q| Vec2::new(q.x, 1.0 - q.y)));
        let n = [[Vec3::Z; 3]; 2];
        let t = mikktspace_tangents(&p, &n, &uv).unwrap();
        for f in t {
            for c in f {
                assert!((c - Vec4::new(1.0, 0.0, 0.0, 1.0)).length() < 1e-5, "{c}");
            }
        }
        // Mirrored in u: the tangent turns, the handedness with it.
        let uv = p.map(|f| f.map(|q| Vec2::new(1.0 - q.x, 1.0 - q.y)));
        let t = mikktspace_tangents(&p, &n, &uv).unwrap();
        assert!(
            (t[0][0] - Vec4::new(-1.0, 0.0, 0.0, -1.0)).length() < 1e-5,
            "{}",
            t[0][0]
        );
    }
}
