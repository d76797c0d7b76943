//! Small geometric types shared by the tree builder, both renderers and the
//! scene loader: axis-aligned boxes, rays, and the two robustness helpers
//! (safe reciprocal directions and self-intersection-free ray origins) that
//! the WGSL side reproduces in the same order of operations.

pub use glam::{Vec2, Vec3};

/// Directions components smaller than this are clamped before taking the
/// reciprocal, so slab tests never see `1/0` (WGSL may assume no inf/NaN,
/// spec 15.7.2). 2^-80, as in Aila & Laine's traversal kernels.
pub const MIN_DIR_COMPONENT: f32 = 8.271806e-25; // 2^-80

/// `1 + 2·gamma(3)` with `gamma(n) = n·u / (1 - n·u)`, `u = 2^-24`: the
/// far-end widening of slab tests ([`Aabb::clip_ray`], the k-d traversal on
/// both backends).
pub const SLAB_WIDEN: f32 = 1.0 + 2.0 * (3.0 * 5.960_464_5e-8 / (1.0 - 3.0 * 5.960_464_5e-8));
/// `2 - SLAB_WIDEN` (exact): the matching factor for near ends. Computed
/// plane distances are within `SLAB_WIDEN` of the exact ones, so cell
/// intervals widened by both factors contain the ray's exact interval in the
/// cell: a ray passing within rounding of the line or point where several
/// split planes meet (a vertex shared by many triangles lies in every plane
/// the SAH puts through it) visits every cell it may really be in, not the
/// sequence the rounded distances happen to order. Before this, 88 of 17,000
/// rays aimed at the hub of a 5,000-triangle fan found no hit through the
/// tree while brute force found one (tests/extreme_watertight.rs).
pub const SLAB_SHRINK: f32 = 2.0 - SLAB_WIDEN;

/// Most glass surfaces a shadow ray passes through with
/// `shadows_through_glass` before it counts as blocked (both backends).
pub const MAX_GLASS_LAYERS: u32 = 16;

/// A shadow ray aimed at a light point `q` stops `SHADOW_END_SCALE ·
/// (max|q| + distance)` short of it ([`shadow_segment`]): what lies within
/// rounding of `q` is the light's own surface (an emissive primitive is in
/// the k-d tree) or in its plane (the neighbours of a tiled area light, a
/// ceiling it is flush with), which a BSDF ray towards `q` finds or not by
/// rounding alike. The rounding of `q` and of a hit distance is a few ulps
/// of those magnitudes; 2^-19 is 16 ulps. An absolute bound, not a fraction
/// of the distance: `1e-4 · distance`, used before, let light leak past an
/// occluder just in front of a distant emitter for next events only, and
/// was smaller than the ray origin's offset for an emitter close to the
/// surface, which then shadowed itself (issue 30, `tests/near_emitters.rs`).
pub const SHADOW_END_SCALE: f32 = 1.0 / 524_288.0;

/// The shadow ray from a surface point `p` (error bound `err`, geometric
/// normal `n_off` turned to the side of `q`) to a light point `q`: its
/// origin (`p` moved off the surface, [`offset_ray_origin`]), the unit
/// direction from there to `q`, and how far it runs: the distance to `q`
/// less [`SHADOW_END_SCALE`]'s margin. Both backends build every shadow ray
/// to a light point with it (WGSL `shadow_segment`).
pub fn shadow_segment(p: Vec3, n_off: Vec3, err: f32, q: Vec3) -> (Vec3, Vec3, f32) {
    let origin = offset_ray_origin(p, n_off, err);
    let to = q - origin;
    let dist = to.length();
    (
        origin,
        to / dist,
        dist - SHADOW_END_SCALE * (q.abs().max_element() + dist),
    )
}

/// An axis-aligned bounding box. An *empty* box has `min > max` on some axis;
/// [`Aabb::EMPTY`] is the identity of [`Aabb::union`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    /// The empty box: union identity, contains nothing.
    pub const EMPTY: Aabb = Aabb {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };

    pub fn new(min: Vec3, max: Vec3) -> Self {
        Aabb { min, max }
    }

    /// The smallest box holding all `points` (empty for no points).
    pub fn from_points(points: &[Vec3]) -> Self {
        points.iter().fold(Aabb::EMPTY, |b, &p| b.union_point(p))
    }

    pub fn union(&self, o: &Aabb) -> Aabb {
        Aabb::new(self.min.min(o.min), self.max.max(o.max))
    }

    pub fn union_point(&self, p: Vec3) -> Aabb {
        Aabb::new(self.min.min(p), self.max.max(p))
    }

    /// Intersection of two boxes; may be empty.
    pub fn intersection(&self, o: &Aabb) -> Aabb {
        Aabb::new(self.min.max(o.min), self.max.min(o.max))
    }

    /// True when the box contains no point (`min > max` on some axis).
    /// A flat box (`min == max` on an axis) is not empty.
    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x || self.min.y > self.max.y || self.min.z > self.max.z
    }

    pub fn extent(&self) -> Vec3 {
        if self.is_empty() {
            Vec3::ZERO
        } else {
            self.max - self.min
        }
    }

    pub fn center(&self) -> Vec3 {
        0.5 * (self.min + self.max)
    }

    /// Surface area (0 for empty and degenerate boxes).
    pub fn surface_area(&self) -> f32 {
        let e = self.extent();
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }

    /// Index of the axis with the largest extent (0 = x, 1 = y, 2 = z).
    pub fn longest_axis(&self) -> usize {
        let e = self.extent();
        if e.x >= e.y && e.x >= e.z {
            0
        } else if e.y >= e.z {
            1
        } else {
            2
        }
    }

    pub fn contains_point(&self, p: Vec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// Slab test: the parametric interval `[t0, t1]` of the ray inside the box,
    /// clipped to `[tmin, tmax]`, or `None` when the ray misses it.
    /// `inv_dir` must come from [`safe_inverse`] so no component is infinite.
    pub fn clip_ray(&self, origin: Vec3, inv_dir: Vec3, tmin: f32, tmax: f32) -> Option<(f32, f32)> {
        let t_lo = (self.min - origin) * inv_dir;
        let t_hi = (self.max - origin) * inv_dir;
        let t_near = t_lo.min(t_hi);
        let t_far = t_lo.max(t_hi);
        // Widen the far end by 2·gamma(3) (pbrt-v3 §3.9.2) so rays that graze
        // a face or corner are not lost to rounding of the slab distances.
        let t0 = tmin.max(t_near.max_element());
        let t1 = tmax.min(t_far.min_element() * SLAB_WIDEN);
        (t0 <= t1).then_some((t0, t1))
    }
}

/// A ray `origin + t * dir`. `dir` need not be normalized, but every renderer
/// in kdray passes unit directions so `t` is a distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: Vec3,
    pub dir: Vec3,
}

impl Ray {
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        Ray { origin, dir }
    }

    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + t * self.dir
    }
}

/// Component-wise reciprocal with tiny components clamped to
/// `±MIN_DIR_COMPONENT` first (sign kept, +0 and -0 alike go to +), so the
/// result is always finite. Identical in `shaders/kdtree.wgsl`.
pub fn safe_inverse(d: Vec3) -> Vec3 {
    let clamp = |c: f32| {
        if c.abs() < MIN_DIR_COMPONENT {
            if c.is_sign_negative() && c != 0.0 {
                -MIN_DIR_COMPONENT
            } else {
                MIN_DIR_COMPONENT
            }
        } else {
            c
        }
    };
    Vec3::new(1.0 / clamp(d.x), 1.0 / clamp(d.y), 1.0 / clamp(d.z))
}

/// Relative size of the hit-point error bound, `2^-21` (8 units of f32
/// roundoff): see [`hit_point_error`].
pub const HIT_ERROR_SCALE: f32 = 4.768_371_6e-7; // 2^-21

/// A bound on how far the computed hit point `origin + t·dir` can lie from
/// the true surface, for a primitive whose coordinates are at most
/// `prim_magnitude` in absolute value (triangles: the largest vertex
/// coordinate; spheres: `max|centre| + radius`).
///
/// Every quantity the intersection tests round is a difference or a sum of
/// coordinates of the ray origin, the hit (`t·dir`) and the primitive, so
/// the absolute error of the hit point along the normal is a few units of
/// roundoff of the largest of them (pbrt-v4 §6.8 bounds the same terms
/// separately). The bound is *absolute* and *scale-covariant*: a scene
/// scaled by `s` gets `s` times the bound, and a coordinate that happens to
/// be 0 (a floor through the origin seen from 10⁵ away) still gets the
/// bound of the numbers that produced it. The WGSL twin is in
/// `surface_at` (`shaders/shade.wgsl`), evaluated in the same order.
pub fn hit_point_error(origin: Vec3, dir: Vec3, t: f32, prim_magnitude: f32) -> f32 {
    HIT_ERROR_SCALE * ((origin.abs().max_element() + t * dir.abs().max_element()) + prim_magnitude)
}

/// Moves a surface point off the surface along the geometric normal `n`
/// (unit, facing the side the new ray leaves from) by the hit point's error
/// bound `err` ([`hit_point_error`]), so the new ray cannot hit the surface
/// it starts on. The WGSL twin is `offset_ray` in `shaders/common.wgsl`.
///
/// This replaces Wächter & Binder's per-coordinate offsets (Ray Tracing
/// Gems ch. 6: 256 ulps of each coordinate, or 1/65536 absolute within 1/32
/// of 0), which are not scale-invariant: a unit-size scene translated to
/// 10⁵ got offsets of 2 units (contact shadows vanished), a scene scaled
/// by 10⁵ whose floor lies in y = 0 got 1.5e-5 against a hit-point error of
/// 8e-3 (acne over the whole floor), and a scene scaled by 10⁻⁴ got offsets
/// of 15 % of its size (tests/extreme_scale.rs, docs/robustness.md).
pub fn offset_ray_origin(p: Vec3, n: Vec3, err: f32) -> Vec3 {
    p + err * n
}

/// Builds an orthonormal basis around unit `n` (Duff et al. 2017, branchless).
pub fn orthonormal_basis(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1.0f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        Vec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn safe_inverse_is_finite_for_zero_components() {
        let inv = safe_inverse(Vec3::new(0.0, -0.0, 1e-30));
        assert!(inv.is_finite());
        assert!(inv.x > 0.0 && inv.y > 0.0);
        let inv = safe_inverse(Vec3::new(-1e-30, 2.0, -4.0));
        assert!(inv.x < 0.0);
        assert_eq!(inv.y, 0.5);
        assert_eq!(inv.z, -0.25);
    }

    #[test]
    fn offset_moves_to_the_normal_side_at_every_scale() {
        let n = Vec3::new(0.0, 1.0, 0.0);
        for &s in &[1e-6f32, 1e-3, 1.0, 1e3, 1e6] {
            let p = Vec3::new(s, s, -s);
            let err = hit_point_error(Vec3::splat(2.0 * s), Vec3::Y, s, s);
            let q = offset_ray_origin(p, n, err);
            assert!(q.y > p.y, "scale {s}: {q:?} not above {p:?}");
            assert_eq!(q.x, p.x);
            assert_eq!(q.z, p.z);
            // The offset scales with the scene: a few ulps of its coordinates.
            assert!((q.y - p.y) / s < 1e-5, "scale {s}: offset {}", q.y - p.y);
        }
    }

    #[test]
    fn clip_ray_axis_parallel() {
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let d = Vec3::new(1.0, 0.0, 0.0);
        let inv = safe_inverse(d);
        let (t0, t1) = b.clip_ray(Vec3::new(-1.0, 0.5, 0.5), inv, 0.0, f32::MAX).unwrap();
        assert!((t0 - 1.0).abs() < 1e-6 && (t1 - 2.0).abs() < 1e-5);
        // Parallel and outside the slab: miss.
        assert!(b.clip_ray(Vec3::new(-1.0, 1.5, 0.5), inv, 0.0, f32::MAX).is_none());
    }

    #[test]
    fn basis_is_orthonormal() {
        for n in [
            Vec3::X,
            Vec3::Y,
            Vec3::Z,
            -Vec3::Z,
            Vec3::new(1.0, 2.0, -3.0).normalize(),
        ] {
            let (t, b) = orthonormal_basis(n);
            assert!(t.dot(n).abs() < 1e-5 && b.dot(n).abs() < 1e-5 && t.dot(b).abs() < 1e-5);
            assert!((t.length() - 1.0).abs() < 1e-5 && (b.length() - 1.0).abs() < 1e-5);
        }
    }
}
