// intersect.wgsl — ray/primitive tests, twins of src/geometry.rs.

/// Per-ray constants of the Woop–Benthin–Wald watertight test. The axis
/// permutation (kx, ky, kz) and the shear are folded into three row vectors
/// so that `dot(a, row_x) == a[kx] - sx·a[kz]`, `dot(a, row_z) == sz·a[kz]`:
/// the non-selected components are multiplied by exact zeros, so the values
/// equal the permuted form without dynamically indexing a vec3.
struct WatertightRay {
    origin: vec3<f32>,
    row_x: vec3<f32>,
    row_y: vec3<f32>,
    row_z: vec3<f32>,
}

fn unit_axis(k: u32) -> vec3<f32> {
    return vec3<f32>(select(0.0, 1.0, k == 0u), select(0.0, 1.0, k == 1u), select(0.0, 1.0, k == 2u));
}

fn make_watertight_ray(o: vec3<f32>, d: vec3<f32>) -> WatertightRay {
    let a = abs(d);
    var kz = 2u;
    if (a.x >= a.y && a.x >= a.z) {
        kz = 0u;
    } else if (a.y >= a.z) {
        kz = 1u;
    }
    var kx = (kz + 1u) % 3u;
    var ky = (kx + 1u) % 3u;
    let dz = select(select(d.z, d.y, kz == 1u), d.x, kz == 0u);
    // Keep the winding so that the sign of the determinant is stable.
    if (dz < 0.0) {
        let t = kx;
        kx = ky;
        ky = t;
    }
    let ex = unit_axis(kx);
    let ey = unit_axis(ky);
    let ez = unit_axis(kz);
    let dx = dot(d, ex);
    let dy = dot(d, ey);
    // |dz| is the largest component of a unit direction: never zero.
    let sx = dx / dz;
    let sy = dy / dz;
    let sz = 1.0 / dz;
    var wr: WatertightRay;
    wr.origin = o;
    wr.row_x = ex - sx * ez;
    wr.row_y = ey - sy * ez;
    wr.row_z = sz * ez;
    return wr;
}

/// A hit candidate: `t < 0` means none. `u`, `v` are the barycentrics of v1, v2.
struct TriHit {
    t: f32,
    u: f32,
    v: f32,
}

/// pbrt's gamma(n) = n·u/(1 − n·u), u = 2^-24 (geometry.rs GAMMA*).
const GAMMA2: f32 = 1.1920930376163766e-7;
const GAMMA3: f32 = 1.788139663006007e-7;
const GAMMA5: f32 = 2.9802331269482156e-7;

/// `a·b − c·d` with one rounding's worth of error (Kahan's algorithm:
/// `err` is the exact rounding error of `c·d`, recovered by fma), so its
/// sign is the exact sign. Where an implementation does not fuse `fma`, this
/// degrades to the plain expression.
fn diff_of_products(a: f32, b: f32, c: f32, d: f32) -> f32 {
    let cd = c * d;
    let err = fma(-c, d, cd);
    let dop = fma(a, b, -cd);
    return dop + err;
}

/// Watertight test with `tmin < t < tmax`; edges inclusive, degenerate
/// triangles never hit, no division before the hit is known.
fn intersect_triangle(wr: WatertightRay, v0: vec3<f32>, v1: vec3<f32>, v2: vec3<f32>, tmin: f32, tmax: f32) -> TriHit {
    var miss: TriHit;
    miss.t = -1.0;
    let a = v0 - wr.origin;
    let b = v1 - wr.origin;
    let c = v2 - wr.origin;
    let ax = dot(a, wr.row_x);
    let ay = dot(a, wr.row_y);
    let bx = dot(b, wr.row_x);
    let by = dot(b, wr.row_y);
    let cx = dot(c, wr.row_x);
    let cy = dot(c, wr.row_y);
    // Edge functions with a correctly signed a·b − c·d (see
    // `diff_of_products`): two of them rounding to 0 on a tiny triangle far
    // from the origin would otherwise read as a vertex hit
    // (`geometry::intersect_triangle` does the same in f64).
    let u = diff_of_products(cx, by, cy, bx);
    let vv = diff_of_products(ax, cy, ay, cx);
    let w = diff_of_products(bx, ay, by, ax);
    if ((u < 0.0 || vv < 0.0 || w < 0.0) && (u > 0.0 || vv > 0.0 || w > 0.0)) {
        return miss;
    }
    let det = u + vv + w;
    if (det == 0.0) {
        return miss;
    }
    let az = dot(a, wr.row_z);
    let bz = dot(b, wr.row_z);
    let cz = dot(c, wr.row_z);
    let t_scaled = u * az + vv * bz + w * cz;
    let neg = det < 0.0;
    let ts = select(t_scaled, -t_scaled, neg);
    let ds = select(det, -det, neg);
    if (ts <= tmin * ds || ts >= tmax * ds) {
        return miss;
    }
    let rcp = 1.0 / det;
    let t = t_scaled * rcp;
    // pbrt-v3 §3.9.6, as geometry::intersect_triangle: no hit closer than
    // the rounding-error bound of t (a ray starting in the plane).
    let xs = max(abs(ax), max(abs(bx), abs(cx)));
    let ys = max(abs(ay), max(abs(by), abs(cy)));
    let zs = max(abs(az), max(abs(bz), abs(cz)));
    let delta_z = GAMMA3 * zs;
    let delta_x = GAMMA5 * (xs + zs);
    let delta_y = GAMMA5 * (ys + zs);
    let delta_e = 2.0 * (GAMMA2 * xs * ys + delta_y * xs + delta_x * ys);
    let max_e = max(abs(u), max(abs(vv), abs(w)));
    let delta_t = 3.0 * (GAMMA3 * max_e * zs + delta_e * zs + delta_z * max_e) * abs(rcp);
    if (t <= delta_t) {
        return miss;
    }
    var hit: TriHit;
    hit.t = t;
    hit.u = vv * rcp;
    hit.v = w * rcp;
    return hit;
}

/// Nearest sphere root in (tmin, tmax), or -1. Haines et al.'s stable form
/// (`geometry::intersect_sphere`).
fn intersect_sphere(o: vec3<f32>, d: vec3<f32>, center: vec3<f32>, radius: f32, tmin: f32, tmax: f32) -> f32 {
    if (!(radius > 0.0)) {
        return -1.0;
    }
    let f = o - center;
    let a = dot(d, d);
    let b = -dot(f, d);
    let l = f + (b / a) * d;
    let r2 = radius * radius;
    let disc = a * (r2 - dot(l, l));
    if (disc < 0.0) {
        return -1.0;
    }
    let c = dot(f, f) - r2;
    // copysign(sqrt(disc), b): b's sign bit, as Rust's copysign.
    let sq = sqrt(disc);
    let q = b + select(sq, -sq, (bitcast<u32>(b) & 0x80000000u) != 0u);
    var t0 = 0.0;
    var t1 = 0.0;
    if (q != 0.0) {
        let x = c / q;
        let y = q / a;
        t0 = min(x, y);
        t1 = max(x, y);
    }
    if (t0 > tmin && t0 < tmax) {
        return t0;
    }
    if (t1 > tmin && t1 < tmax) {
        return t1;
    }
    return -1.0;
}

/// One-sided area-light parallelogram `corner + s·edge_u + t·edge_v`: hit
/// only from the front (`dot(d, normal) < 0`), with `0 < t < tmax`; (s, t)
/// from the dual axes (`scene::AreaFrame::coords`). Returns t or -1.
fn intersect_area_light(o: vec3<f32>, d: vec3<f32>, light: GpuLight, tmax: f32) -> f32 {
    // Either side: an area light is an opaque panel (it emits from its
    // front only; `area_light_hit` says which side was met).
    let denom = dot(d, light.normal);
    if (!(denom != 0.0)) {
        return -1.0;
    }
    let t = dot(light.position - o, light.normal) / denom;
    if (!(t > 0.0 && t < tmax)) {
        return -1.0;
    }
    let rel = o + t * d - light.position;
    let s = dot(rel, light.axis_u) / light.den_u;
    let r = dot(rel, light.axis_v) / light.den_v;
    if (s >= 0.0 && s <= 1.0 && r >= 0.0 && r <= 1.0) {
        return t;
    }
    return -1.0;
}
