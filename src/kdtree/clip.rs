//! Primitive–box overlap and clipping ("perfect splits").
//!
//! The builder uses [`clip_prim_bounds`] (Sutherland–Hodgman for triangles,
//! Arvo for spheres) to give a straddling primitive its exact bounds inside
//! each child. The validator deliberately uses a *different* test for
//! triangles ([`tri_box_overlap`], Akenine-Möller's separating-axis test) so a
//! bug in one cannot hide in the other.

use super::BuildPrim;
use crate::math::{Aabb, Vec3};

/// Room for a triangle clipped by six planes (at most 3 + 6 vertices in exact
/// arithmetic; rounding can make the polygon very slightly non-convex, so keep
/// slack and fall back to conservative bounds if it is ever exhausted).
const POLY_CAP: usize = 16;

/// True when every coordinate of the primitive (and a sphere's radius) is
/// finite. Non-finite primitives are left out of the tree: no ray query can
/// return them (their hit distance is NaN or they are nowhere).
pub fn prim_is_finite(p: &BuildPrim) -> bool {
    match *p {
        BuildPrim::Triangle(v) => v.iter().all(|x| x.is_finite()),
        BuildPrim::Sphere { center, radius } => center.is_finite() && radius.is_finite(),
    }
}

/// True for primitives that can never be hit: zero-area triangles and
/// spheres of radius ≤ 0. The validator does not require them anywhere.
pub fn prim_is_degenerate(p: &BuildPrim) -> bool {
    match *p {
        BuildPrim::Triangle(v) => (v[1] - v[0]).cross(v[2] - v[0]).length_squared() == 0.0,
        BuildPrim::Sphere { radius, .. } => radius.is_nan() || radius <= 0.0,
    }
}

/// Arvo's test: the squared distance from the centre to the (closed) box is
/// at most `r²`.
#[inline]
pub fn sphere_box_overlap(center: Vec3, radius: f32, b: &Aabb) -> bool {
    let q = center.max(b.min).min(b.max);
    (center - q).length_squared() <= radius * radius
}

/// A polygon vertex and whether it is an input vertex (exact) or a computed
/// intersection point (a few ulps of error off its clip plane).
type PolyVert = (Vec3, bool);

/// Sutherland–Hodgman: clips the convex polygon `poly[..n]` against the six
/// faces of the closed box `b`, in place. Returns the new vertex count (0
/// when nothing is left). A face is skipped when the polygon is entirely on
/// its inner side (the common case for small triangles, which keeps this
/// cheap). Points on a face count as inside; intersection points get their
/// clip-axis coordinate set exactly to the plane.
fn clip_polygon(poly: &mut [PolyVert; POLY_CAP], mut n: usize, b: &Aabb) -> usize {
    let mut next = [(Vec3::ZERO, true); POLY_CAP];
    for axis in 0..3 {
        for upper in [false, true] {
            let c = if upper { b.max[axis] } else { b.min[axis] };
            // Signed distance to the face, ≥ 0 inside.
            let dist = |p: Vec3| if upper { c - p[axis] } else { p[axis] - c };
            let mut all_in = true;
            let mut any_in = false;
            for p in &poly[..n] {
                if dist(p.0) >= 0.0 {
                    any_in = true;
                } else {
                    all_in = false;
                }
            }
            if all_in {
                continue;
            }
            if !any_in {
                return 0;
            }
            let mut m = 0usize;
            for i in 0..n {
                let p = poly[i];
                let q = poly[if i + 1 == n { 0 } else { i + 1 }];
                let (dp, dq) = (dist(p.0), dist(q.0));
                if dp >= 0.0 {
                    next[m] = p;
                    m += 1;
                }
                // Strict crossing only: a vertex on the plane is kept as is
                // and produces no duplicate.
                if (dp < 0.0 && dq > 0.0) || (dp > 0.0 && dq < 0.0) {
                    next[m] = (crossing(p.0, q.0, dp, dq, axis, c), false);
                    m += 1;
                }
                if m + 2 > POLY_CAP {
                    // Cannot happen for a convex polygon (at most 3 + 6
                    // vertices); keep what we have rather than overflow.
                    break;
                }
            }
            n = m;
            poly[..n].copy_from_slice(&next[..n]);
        }
    }
    n
}

/// Point where edge `p → q` (signed distances `dp`, `dq`) crosses the plane
/// `x[axis] = c`, with that coordinate set exactly.
#[inline]
fn crossing(p: Vec3, q: Vec3, dp: f32, dq: f32, axis: usize, c: f32) -> Vec3 {
    let t = dp / (dp - dq);
    let mut r = p + (q - p) * t;
    r[axis] = c;
    r
}

/// Grows `b` by the vertex; computed points are widened by their rounding
/// error (input vertices are exact, and widening them would turn contacts
/// at shared vertices into overlaps), so a cell is never denied a triangle
/// that really reaches into it.
#[inline]
fn add_vert(b: Aabb, (p, exact): PolyVert) -> Aabb {
    if exact {
        b.union_point(p)
    } else {
        let slack = 4.0 * f32::EPSILON * p.abs() + Vec3::splat(f32::MIN_POSITIVE);
        b.union(&Aabb::new(p - slack, p + slack))
    }
}

fn triangle_poly(v: &[Vec3; 3]) -> [PolyVert; POLY_CAP] {
    let mut poly = [(Vec3::ZERO, true); POLY_CAP];
    for i in 0..3 {
        poly[i] = (v[i], true);
    }
    poly
}

/// Bounds of the part of triangle `v` inside the closed box `b`, or `None`
/// when no part of it is inside (see [`clip_polygon`]). A triangle touching
/// the box in a point or edge yields flat bounds rather than `None`. The
/// result is clamped to `b`.
pub fn clip_triangle_bounds(v: &[Vec3; 3], b: &Aabb) -> Option<Aabb> {
    let mut poly = triangle_poly(v);
    let n = clip_polygon(&mut poly, 3, b);
    let pb = poly[..n].iter().fold(Aabb::EMPTY, |acc, &pv| add_vert(acc, pv));
    let pb = pb.intersection(b);
    (n > 0 && !pb.is_empty()).then_some(pb)
}

/// Perfect split of a triangle straddling the plane `x[axis] = c` of node
/// box `b`: the bounds of its parts in the below child (`x[axis] ≤ c`) and
/// the above child (`≥ c`), each `None` if the triangle misses that child.
/// Clips once against the node box, then splits the polygon in one pass
/// (cheaper than two full clips).
pub fn split_triangle_bounds(v: &[Vec3; 3], b: &Aabb, axis: usize, c: f32) -> (Option<Aabb>, Option<Aabb>) {
    let mut poly = triangle_poly(v);
    let n = clip_polygon(&mut poly, 3, b);
    let (mut lb, mut rb) = (Aabb::EMPTY, Aabb::EMPTY);
    let (mut any_l, mut any_r) = (false, false);
    for i in 0..n {
        let p = poly[i];
        let q = poly[if i + 1 == n { 0 } else { i + 1 }];
        let (dp, dq) = (p.0[axis] - c, q.0[axis] - c);
        if dp <= 0.0 {
            lb = add_vert(lb, p);
            any_l = true;
        }
        if dp >= 0.0 {
            rb = add_vert(rb, p);
            any_r = true;
        }
        if (dp < 0.0 && dq > 0.0) || (dp > 0.0 && dq < 0.0) {
            let x = (crossing(p.0, q.0, dp, dq, axis, c), false);
            lb = add_vert(lb, x);
            rb = add_vert(rb, x);
        }
    }
    let mut cl = *b;
    cl.max[axis] = c;
    let mut cr = *b;
    cr.min[axis] = c;
    let lb = lb.intersection(&cl);
    let rb = rb.intersection(&cr);
    (
        (any_l && !lb.is_empty()).then_some(lb),
        (any_r && !rb.is_empty()).then_some(rb),
    )
}

/// [`split_triangle_bounds`] for any primitive (spheres: Arvo against each
/// child, bounds = sphere AABB ∩ child box).
pub fn split_prim_bounds(p: &BuildPrim, b: &Aabb, axis: usize, c: f32) -> (Option<Aabb>, Option<Aabb>) {
    match *p {
        BuildPrim::Triangle(v) => split_triangle_bounds(&v, b, axis, c),
        BuildPrim::Sphere { .. } => {
            let mut cl = *b;
            cl.max[axis] = c;
            let mut cr = *b;
            cr.min[axis] = c;
            (clip_prim_bounds(p, &cl), clip_prim_bounds(p, &cr))
        }
    }
}

/// Bounds of the part of `p` inside `b` (exact for triangles up to rounding,
/// sphere AABB ∩ box for spheres), or `None` if `p` does not overlap `b`.
pub fn clip_prim_bounds(p: &BuildPrim, b: &Aabb) -> Option<Aabb> {
    match *p {
        BuildPrim::Triangle(v) => clip_triangle_bounds(&v, b),
        BuildPrim::Sphere { center, radius } => {
            if !sphere_box_overlap(center, radius, b) {
                return None;
            }
            let r = Vec3::splat(radius.max(0.0));
            let sb = Aabb::new(center - r, center + r).intersection(b);
            (!sb.is_empty()).then_some(sb)
        }
    }
}

/// Akenine-Möller's triangle–box overlap test ("Fast 3D Triangle-Box Overlap
/// Testing", 2001): separating axes are the three box normals, the triangle
/// normal and the nine edge × box-axis cross products. Closed sets: touching
/// counts as overlapping. Used by the validator as an independent check of
/// the builder's clipping.
pub fn tri_box_overlap(v: &[Vec3; 3], b: &Aabb) -> bool {
    let c = b.center();
    let h = 0.5 * (b.max - b.min);
    let p = [v[0] - c, v[1] - c, v[2] - c];
    for a in 0..3 {
        let lo = p[0][a].min(p[1][a]).min(p[2][a]);
        let hi = p[0][a].max(p[1][a]).max(p[2][a]);
        if lo > h[a] || hi < -h[a] {
            return false;
        }
    }
    let separated = |ax: Vec3| {
        let d0 = p[0].dot(ax);
        let d1 = p[1].dot(ax);
        let d2 = p[2].dot(ax);
        let r = h.x * ax.x.abs() + h.y * ax.y.abs() + h.z * ax.z.abs();
        d0.min(d1).min(d2) > r || d0.max(d1).max(d2) < -r
    };
    let e = [p[1] - p[0], p[2] - p[1], p[0] - p[2]];
    for ei in e {
        for a in [Vec3::X, Vec3::Y, Vec3::Z] {
            if separated(a.cross(ei)) {
                return false;
            }
        }
    }
    !separated(e[0].cross(e[1]))
}

/// Exact primitive–box overlap as the validator sees it.
pub fn prim_box_overlap(p: &BuildPrim, b: &Aabb) -> bool {
    match *p {
        BuildPrim::Triangle(v) => tri_box_overlap(&v, b),
        BuildPrim::Sphere { center, radius } => sphere_box_overlap(center, radius, b),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(s: &mut u64) -> f32 {
        *s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((*s >> 40) as f32) / (1u64 << 24) as f32
    }

    #[test]
    fn clipping_agrees_with_sat() {
        let b = Aabb::new(Vec3::splat(0.25), Vec3::splat(0.75));
        let mut s = 7u64;
        let mut hits = 0;
        for _ in 0..20000 {
            let mut r = || Vec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s));
            let v = [r(), r(), r()];
            let clip = clip_triangle_bounds(&v, &b);
            let sat = tri_box_overlap(&v, &b);
            assert_eq!(clip.is_some(), sat, "{v:?}");
            if let Some(cb) = clip {
                hits += 1;
                // Clipped bounds lie inside both the box and the triangle's AABB.
                let tb = Aabb::from_points(&v);
                assert!(cb.min.cmpge(b.min).all() && cb.max.cmple(b.max).all());
                assert!(cb.min.cmpge(tb.min - 1e-6).all() && cb.max.cmple(tb.max + 1e-6).all());
            }
        }
        assert!(hits > 1000 && hits < 19000, "{hits}");
    }

    #[test]
    fn split_matches_two_clips() {
        let b = Aabb::new(Vec3::splat(0.2), Vec3::splat(0.9));
        let mut s = 9u64;
        for i in 0..20000 {
            let mut r = || Vec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s));
            let v = [r(), r(), r()];
            let axis = i % 3;
            let c = 0.3 + 0.4 * lcg(&mut s);
            let (l, rr) = split_triangle_bounds(&v, &b, axis, c);
            let mut lbx = b;
            lbx.max[axis] = c;
            let mut rbx = b;
            rbx.min[axis] = c;
            for (got, bx) in [(l, lbx), (rr, rbx)] {
                let want = clip_triangle_bounds(&v, &bx);
                assert_eq!(got.is_some(), want.is_some(), "{v:?} axis {axis} at {c}");
                if let (Some(g), Some(w)) = (got, want) {
                    assert!((g.min - w.min).abs().max_element() < 1e-5 && (g.max - w.max).abs().max_element() < 1e-5);
                }
            }
        }
    }

    #[test]
    fn clipping_tightens_bounds_of_a_diagonal_triangle() {
        // A long thin triangle along the box diagonal: its AABB covers the
        // whole box, but it only passes through a narrow band.
        let v = [Vec3::ZERO, Vec3::new(2.0, 2.0, 0.0), Vec3::new(2.0, 2.0, 0.01)];
        let b = Aabb::new(Vec3::ZERO, Vec3::new(1.0, 0.5, 1.0));
        let cb = clip_triangle_bounds(&v, &b).unwrap();
        assert!(cb.max.x <= 0.5 + 1e-6 && cb.max.y <= 0.5 + 1e-6, "{cb:?}");
        // Entirely outside a corner box although the AABBs overlap.
        let corner = Aabb::new(Vec3::new(1.5, 0.0, 0.0), Vec3::new(2.0, 0.5, 1.0));
        assert!(clip_triangle_bounds(&v, &corner).is_none());
        assert!(!tri_box_overlap(&v, &corner));
    }

    #[test]
    fn touching_counts_and_spheres_follow_arvo() {
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
        // Triangle in the face plane x = 1.
        let v = [
            Vec3::new(1.0, 0.2, 0.2),
            Vec3::new(1.0, 0.8, 0.2),
            Vec3::new(1.0, 0.2, 0.8),
        ];
        let cb = clip_triangle_bounds(&v, &b).unwrap();
        assert_eq!(cb.min.x, 1.0);
        assert!(tri_box_overlap(&v, &b));
        // Sphere near a corner: AABBs overlap but the sphere misses the box.
        let c = Vec3::splat(1.5);
        assert!(!sphere_box_overlap(c, 0.8, &b));
        assert!(sphere_box_overlap(c, 0.9, &b));
        let sb = clip_prim_bounds(&BuildPrim::Sphere { center: c, radius: 0.9 }, &b).unwrap();
        assert_eq!(sb.max, Vec3::ONE);
        assert!(prim_is_degenerate(&BuildPrim::Sphere { center: c, radius: 0.0 }));
        assert!(prim_is_degenerate(&BuildPrim::Triangle([
            Vec3::ZERO,
            Vec3::X,
            Vec3::X * 2.0
        ])));
    }
}
