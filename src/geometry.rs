//! Ray–primitive intersection routines used by the CPU renderer, the tree
//! builder's tests and (as WGSL twins in `shaders/intersect.wgsl`) the GPU.

use crate::math::{Ray, Vec3};
use wide::f32x8;

/// Per-ray constants of the watertight triangle test (Woop, Benthin & Wald,
/// "Watertight Ray/Triangle Intersection", JCGT 2013): the axis permutation
/// that makes the ray's dominant axis `z`, and the shear that maps the ray
/// onto the `+z` axis. Computing it once per ray and reusing it for every
/// triangle is what makes the test both fast and consistent: neighbouring
/// triangles see exactly the same transformed edge, so a ray cannot slip
/// between them.
///
/// The axes are kept as indices into 4-element arrays masked with `& 3`, so
/// selecting a component is one load with no bounds check: indexing a glam
/// `Vec3` by a run-time axis is a three-way branch per component, 44 % of
/// the f64 test's instructions in callgrind (`docs/bench/measurements.md`,
/// issue 29).
#[derive(Clone, Copy, Debug)]
pub struct WatertightRay {
    pub origin: Vec3,
    kx: usize,
    ky: usize,
    kz: usize,
    sx: f32,
    sy: f32,
    sz: f32,
}

impl WatertightRay {
    pub fn new(ray: &Ray) -> Self {
        let d = ray.dir;
        let a = d.abs();
        let kz = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        let d = lanes(d);
        // Keep the winding so that the sign of the determinant is stable.
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        WatertightRay {
            origin: ray.origin,
            kx,
            ky,
            kz,
            sx: d[kx & 3] / d[kz & 3],
            sy: d[ky & 3] / d[kz & 3],
            sz: 1.0 / d[kz & 3],
        }
    }
}

/// `v` as an array indexable by `k & 3` without a bounds check.
#[inline(always)]
fn lanes(v: Vec3) -> [f32; 4] {
    [v.x, v.y, v.z, 0.0]
}

/// Eight [`WatertightRay`]s side by side for [`WatertightPacket::rejects`],
/// the f32 rejection filter of [`intersect_triangle`] on eight rays at once
/// (issue 29, ray packets). Each lane keeps its own axis permutation; the
/// permuted components are chosen by masks rather than indexing.
#[derive(Clone, Copy, Debug)]
pub struct WatertightPacket {
    origin: [f32x8; 3],
    /// `is[k][a]`: lanes whose `k`-th permuted axis (`kx`, `ky`, `kz`) is
    /// axis `a` (a = 0, 1; axis 2 is the rest).
    is: [[f32x8; 2]; 3],
    s: [f32x8; 3],
}

impl WatertightPacket {
    pub fn new(rays: &[WatertightRay; 8]) -> Self {
        let lane = |f: &dyn Fn(&WatertightRay) -> f32| f32x8::from(std::array::from_fn::<f32, 8, _>(|i| f(&rays[i])));
        let axis_is = |k: &dyn Fn(&WatertightRay) -> usize, a: usize| {
            lane(&|r| if k(r) == a { f32::from_bits(u32::MAX) } else { 0.0 })
        };
        let perm: [&dyn Fn(&WatertightRay) -> usize; 3] = [&|r| r.kx, &|r| r.ky, &|r| r.kz];
        WatertightPacket {
            origin: [lane(&|r| r.origin.x), lane(&|r| r.origin.y), lane(&|r| r.origin.z)],
            is: perm.map(|k| [axis_is(k, 0), axis_is(k, 1)]),
            s: [lane(&|r| r.sx), lane(&|r| r.sy), lane(&|r| r.sz)],
        }
    }

    /// Lanes (bit `i`: ray `i`) for which [`intersect_triangle`] surely
    /// misses `v`: its f32 edge-function rejection, computed with the same
    /// f32 operations in the same order, so a lane is set exactly when the
    /// scalar test returns `None` before its f64 part. (The scalar test of
    /// the other lanes decides; `tests/packets.rs` checks the equivalence.)
    #[inline]
    pub fn rejects(&self, v: &[Vec3; 3]) -> u8 {
        let sheared = |p: Vec3| {
            let rel = [
                f32x8::splat(p.x) - self.origin[0],
                f32x8::splat(p.y) - self.origin[1],
                f32x8::splat(p.z) - self.origin[2],
            ];
            let pick = |k: usize| self.is[k][0].select(rel[0], self.is[k][1].select(rel[1], rel[2]));
            let (px, py, pz) = (pick(0), pick(1), pick(2));
            (px - self.s[0] * pz, py - self.s[1] * pz)
        };
        let (ax, ay) = sheared(v[0]);
        let (bx, by) = sheared(v[1]);
        let (cx, cy) = sheared(v[2]);
        let u = cx * by - cy * bx;
        let vv = ax * cy - ay * cx;
        let w = bx * ay - by * ax;
        let zero = f32x8::ZERO;
        let neg = u.simd_lt(zero) | vv.simd_lt(zero) | w.simd_lt(zero);
        let pos = u.simd_gt(zero) | vv.simd_gt(zero) | w.simd_gt(zero);
        (neg & pos).to_bitmask() as u8
    }
}

/// A triangle hit: distance and the barycentrics of `v1` and `v2`
/// (the point is `(1-u-v)·v0 + u·v1 + v·v2`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriHit {
    pub t: f32,
    pub u: f32,
    pub v: f32,
}

/// `gamma(n) = n·u / (1 - n·u)` for f32 (`u = 2^-24`), pbrt's rounding-error
/// factors; the same values as `GAMMA*` in `shaders/intersect.wgsl`.
const U: f64 = 5.960_464_477_539_063e-8;
const GAMMA2: f64 = 2.0 * U / (1.0 - 2.0 * U);
const GAMMA3: f64 = 3.0 * U / (1.0 - 3.0 * U);
const GAMMA5: f64 = 5.0 * U / (1.0 - 5.0 * U);

/// The triangle's vertices relative to the ray origin, permuted and sheared
/// so that the ray runs along `+z` (Woop et al.'s steps 1–2, in f32): `x`
/// and `y` of each vertex, and `z` scaled by `1/d[kz]`.
#[inline(always)]
fn shear(wr: &WatertightRay, v: &[Vec3; 3]) -> [[f32; 3]; 3] {
    let a = lanes(v[0] - wr.origin);
    let b = lanes(v[1] - wr.origin);
    let c = lanes(v[2] - wr.origin);
    let (kx, ky, kz) = (wr.kx & 3, wr.ky & 3, wr.kz & 3);
    [
        [a[kx] - wr.sx * a[kz], b[kx] - wr.sx * b[kz], c[kx] - wr.sx * c[kz]],
        [a[ky] - wr.sy * a[kz], b[ky] - wr.sy * b[kz], c[ky] - wr.sy * c[kz]],
        [wr.sz * a[kz], wr.sz * b[kz], wr.sz * c[kz]],
    ]
}

/// Watertight ray–triangle test. Returns the hit with `tmin < t < tmax`
/// and `t` above its own rounding-error bound.
///
/// Edges and vertices are inclusive (a ray through a shared edge hits both
/// triangles; the closer-hit logic keeps one), so closed meshes have no
/// cracks. Degenerate (zero-area) triangles never report a hit. No division
/// happens before the hit is known to exist, and none can be by zero.
///
/// Issue 29 (the f64 test was 15 % of a CPU render): the edge functions are
/// first computed in f32, and only a triangle they do not reject goes on to
/// the f64 test [`intersect_triangle_f64`], so the result is the f64 test's,
/// bit for bit, for every input. The f32 rejection is exact: each edge
/// function `a·b − c·d` is two separately rounded f32 products and a
/// rounded difference (Rust never contracts them into an fma), and
/// rounding is monotonic, so `a·b > c·d` gives `fl(a·b) ≥ fl(c·d)` and a
/// difference `≥ 0`: a nonzero f32 sign is the exact sign (also under
/// underflow, and an overflowed product is ±∞ with its sign; ∞ − ∞ is NaN,
/// which counts as neither). A triangle is rejected only on two strictly
/// opposite f32 signs, which the exact (f64) signs then also have. (An f32
/// `t` and error bound for the survivors, pbrt-v4's, were tried: on sliver
/// triangles their error over the small `det` put hit points 1.5e-4 off
/// the plane, far past `hit_point_error`; `tests/extreme_watertight.rs`'s
/// 5000-triangle fan caught it.)
#[inline]
pub fn intersect_triangle(wr: &WatertightRay, v: &[Vec3; 3], tmin: f32, tmax: f32) -> Option<TriHit> {
    let s = shear(wr, v);
    let ([ax, bx, cx], [ay, by, cy]) = (s[0], s[1]);
    let u = cx * by - cy * bx;
    let vv = ax * cy - ay * cx;
    let w = bx * ay - by * ax;
    if (u < 0.0 || vv < 0.0 || w < 0.0) && (u > 0.0 || vv > 0.0 || w > 0.0) {
        return None;
    }
    finish_f64(&s, tmin, tmax)
}

/// The watertight test with its edge functions, `t` and error bound in
/// f64 alone: the reference [`intersect_triangle`] is checked against
/// (`tests/triangle_f32.rs`).
pub fn intersect_triangle_f64(wr: &WatertightRay, v: &[Vec3; 3], tmin: f32, tmax: f32) -> Option<TriHit> {
    finish_f64(&shear(wr, v), tmin, tmax)
}

/// Steps 3– of the watertight test in f64 on the sheared vertices.
#[inline]
fn finish_f64(s: &[[f32; 3]; 3], tmin: f32, tmax: f32) -> Option<TriHit> {
    let [ax, bx, cx] = s[0].map(f64::from);
    let [ay, by, cy] = s[1].map(f64::from);
    let [az, bz, cz] = s[2].map(f64::from);
    // Scaled barycentrics: 2D edge functions in the sheared space, in f64.
    // The product of two f32 is exact in f64 and the difference rounds once,
    // so each sign is the exact sign for the sheared f32 vertices. In f32 a
    // tiny triangle far from the ray origin (its sheared vertices a few ulps
    // apart) can round two edge functions to 0 and leave the third with
    // either sign, which reads as a hit on a vertex: a "hit" metres away
    // from the triangle (the f32 filter passes those on). The WGSL twin
    // uses an fma-based difference of products.
    let u = cx * by - cy * bx;
    let vv = ax * cy - ay * cx;
    let w = bx * ay - by * ax;
    if (u < 0.0 || vv < 0.0 || w < 0.0) && (u > 0.0 || vv > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + vv + w;
    if det == 0.0 {
        return None;
    }
    let t_scaled = u * az + vv * bz + w * cz;
    // Compare in the scaled domain (sign of det folded in) before dividing.
    let (ts, ds) = if det < 0.0 { (-t_scaled, -det) } else { (t_scaled, det) };
    if ts <= tmin as f64 * ds || ts >= tmax as f64 * ds {
        return None;
    }
    let rcp = 1.0 / det;
    // pbrt-v3 §3.9.6: reject hits closer than the error bound of `t`, so a
    // ray starting on the triangle's plane (an eye exactly in a floor plane,
    // a ray grazing along it) does not hit it at a rounding-sized `t`. The
    // bound is that of the f32 shear (deltaX/Y/Z) and edge functions; ours
    // are exact-signed, which only makes it more conservative.
    let t = t_scaled * rcp;
    let (xs, ys) = (
        ax.abs().max(bx.abs()).max(cx.abs()),
        ay.abs().max(by.abs()).max(cy.abs()),
    );
    let zs = az.abs().max(bz.abs()).max(cz.abs());
    let delta_z = GAMMA3 * zs;
    let delta_x = GAMMA5 * (xs + zs);
    let delta_y = GAMMA5 * (ys + zs);
    let delta_e = 2.0 * (GAMMA2 * xs * ys + delta_y * xs + delta_x * ys);
    let max_e = u.abs().max(vv.abs()).max(w.abs());
    let delta_t = 3.0 * (GAMMA3 * max_e * zs + delta_e * zs + delta_z * max_e) * rcp.abs();
    if t <= delta_t {
        return None;
    }
    let t = t as f32;
    // A hit a few f64 ulps beyond `tmin` can round onto it in f32 (a ray
    // starting on the triangle's plane): keep the interval open.
    if t <= tmin {
        return None;
    }
    Some(TriHit {
        t,
        u: (vv * rcp) as f32,
        v: (w * rcp) as f32,
    })
}

/// Ray–sphere test returning the nearest root in `(tmin, tmax)`.
///
/// Uses the numerically stable form of Haines et al. ("Precision Improvements
/// for Ray/Sphere Intersection", Ray Tracing Gems ch. 7): the discriminant is
/// computed from the squared distance of the sphere centre to the ray line
/// rather than from `b² - 4ac`, and the near root via `c/q`, so huge and
/// far-away spheres keep their precision. Spheres of radius ≤ 0 never hit.
#[inline]
pub fn intersect_sphere(ray: &Ray, center: Vec3, radius: f32, tmin: f32, tmax: f32) -> Option<f32> {
    // Also rejects NaN radii.
    if radius.is_nan() || radius <= 0.0 {
        return None;
    }
    let f = ray.origin - center;
    let a = ray.dir.dot(ray.dir);
    let b = -f.dot(ray.dir); // half of -b in the textbook form
    let l = f + (b / a) * ray.dir; // centre-to-line vector
    let r2 = radius * radius;
    let disc = a * (r2 - l.dot(l));
    if disc < 0.0 {
        return None;
    }
    let c = f.dot(f) - r2;
    let q = b + disc.sqrt().copysign(b);
    let (t0, t1) = if q == 0.0 {
        (0.0, 0.0)
    } else {
        let x = c / q;
        let y = q / a;
        if x < y { (x, y) } else { (y, x) }
    };
    if t0 > tmin && t0 < tmax {
        Some(t0)
    } else if t1 > tmin && t1 < tmax {
        Some(t1)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri_hit(o: Vec3, d: Vec3, v: &[Vec3; 3]) -> Option<TriHit> {
        let r = Ray::new(o, d);
        intersect_triangle(&WatertightRay::new(&r), v, 0.0, f32::MAX)
    }

    const TRI: [Vec3; 3] = [
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
    ];

    #[test]
    fn triangle_interior_hit_and_barycentrics() {
        let h = tri_hit(Vec3::new(0.25, 0.25, 1.0), -Vec3::Z, &TRI).unwrap();
        assert!((h.t - 1.0).abs() < 1e-6);
        assert!((h.u - 0.25).abs() < 1e-6 && (h.v - 0.25).abs() < 1e-6);
        // From behind too (no back-face culling).
        let h = tri_hit(Vec3::new(0.25, 0.25, -2.0), Vec3::Z, &TRI).unwrap();
        assert!((h.t - 2.0).abs() < 1e-6);
    }

    #[test]
    fn triangle_edges_and_vertices_are_inclusive() {
        for p in [
            Vec3::new(0.5, 0.0, 1.0),
            Vec3::new(0.0, 0.5, 1.0),
            Vec3::new(0.5, 0.5, 1.0),
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(1.0, 0.0, 1.0),
        ] {
            assert!(tri_hit(p, -Vec3::Z, &TRI).is_some(), "missed boundary point {p:?}");
        }
        assert!(tri_hit(Vec3::new(0.51, 0.51, 1.0), -Vec3::Z, &TRI).is_none());
        assert!(tri_hit(Vec3::new(-0.01, 0.5, 1.0), -Vec3::Z, &TRI).is_none());
    }

    /// A 2.4e-6 triangle near the origin, seen almost edge-on by a ray from
    /// (1, 1, 1.1) that passes 2.4 units away from it. Its sheared vertices
    /// are a few ulps apart; in f32 two edge functions round to exactly 0
    /// and the third is negative, which the sign test reads as a vertex hit
    /// at t = 1.372. (Found by the k-d tree's brute-force comparison; the
    /// f32 edge functions failed this test before the f64 fix.)
    #[test]
    fn tiny_far_triangle_is_not_hit_by_rounding() {
        let v = [
            Vec3::new(0.000_172_089_03, 0.000_197_880_81, 0.000_207_338_5),
            Vec3::new(0.000_174_530_43, 0.000_197_880_81, 0.000_207_338_5),
            Vec3::new(0.000_172_089_03, 0.000_200_322_22, 0.000_209_779_9),
        ];
        let o = Vec3::new(0.971_496_34, 0.980_199_3, 1.099_377_8);
        let d = Vec3::new(-0.707_893_13, 0.473_197_5, 0.524_377_1);
        assert_eq!(tri_hit(o, d, &v), None);
        // The same triangle is still hit head-on at its centroid.
        let c = (v[0] + v[1] + v[2]) / 3.0;
        let n = (v[1] - v[0]).cross(v[2] - v[0]).normalize();
        let h = tri_hit(c + 1e-3 * n, -n, &v).expect("head-on ray must hit");
        assert!((h.t - 1e-3).abs() < 1e-8, "{h:?}");
    }

    #[test]
    fn triangle_respects_interval_and_degenerates() {
        assert!(
            tri_hit(Vec3::new(0.25, 0.25, 1.0), Vec3::Z, &TRI).is_none(),
            "behind origin"
        );
        let r = Ray::new(Vec3::new(0.25, 0.25, 1.0), -Vec3::Z);
        assert!(intersect_triangle(&WatertightRay::new(&r), &TRI, 0.0, 0.5).is_none());
        let degenerate = [Vec3::ZERO, Vec3::X, Vec3::X * 2.0];
        assert!(tri_hit(Vec3::new(0.5, 0.0, 1.0), -Vec3::Z, &degenerate).is_none());
        let point = [Vec3::ONE; 3];
        assert!(tri_hit(Vec3::new(1.0, 1.0, 2.0), -Vec3::Z, &point).is_none());
    }

    #[test]
    fn shared_edge_of_two_triangles_is_watertight() {
        // A quad split along its diagonal; rays along the diagonal, from
        // random-ish oblique directions, must hit one of the two.
        let q = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.3], [1.0, 1.0, 0.0], [0.0, 1.0, -0.2]].map(Vec3::from_array);
        let t0 = [q[0], q[1], q[2]];
        let t1 = [q[0], q[2], q[3]];
        let mut misses = 0;
        // Interior points of the diagonal only: its end points are corners of
        // the open quad, where a ray rounded a hair outside rightly misses.
        for i in 1..1000 {
            let s = i as f32 / 1000.0;
            let target = q[0] + s * (q[2] - q[0]);
            for (k, d) in [
                Vec3::new(0.3, -0.2, -1.0),
                Vec3::new(-0.7, 0.1, -0.5),
                Vec3::new(0.01, 0.02, 1.0),
            ]
            .iter()
            .enumerate()
            {
                let d = d.normalize();
                let o = target - (3.0 + k as f32) * d;
                if tri_hit(o, d, &t0).is_none() && tri_hit(o, d, &t1).is_none() {
                    misses += 1;
                }
            }
        }
        assert_eq!(misses, 0);
    }

    #[test]
    fn sphere_hits_outside_inside_and_far() {
        let r = Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::Z);
        assert!((intersect_sphere(&r, Vec3::ZERO, 1.0, 0.0, f32::MAX).unwrap() - 4.0).abs() < 1e-5);
        let inside = Ray::new(Vec3::ZERO, Vec3::X);
        assert!((intersect_sphere(&inside, Vec3::ZERO, 2.0, 0.0, f32::MAX).unwrap() - 2.0).abs() < 1e-5);
        assert!(intersect_sphere(&r, Vec3::new(0.0, 1.5, 0.0), 1.0, 0.0, f32::MAX).is_none());
        assert!(intersect_sphere(&r, Vec3::ZERO, 0.0, 0.0, f32::MAX).is_none());
        // A huge sphere far away: the hit lands on the surface to f32 precision.
        let c = Vec3::new(0.0, 0.0, 3.0e6);
        let h = intersect_sphere(&r, c, 1.0e6, 0.0, f32::MAX).unwrap();
        let p = r.at(h);
        assert!(((p - c).length() - 1.0e6).abs() / 1.0e6 < 1e-6, "{p:?}");
        // A tiny sphere far from the origin.
        let c = Vec3::new(1.0e5, 0.0, 0.0);
        let r = Ray::new(Vec3::new(1.0e5, 0.0, -1.0), Vec3::Z);
        let h = intersect_sphere(&r, c, 1.0e-2, 0.0, f32::MAX).unwrap();
        assert!((h - 0.99).abs() < 1e-4, "{h}");
    }
}
