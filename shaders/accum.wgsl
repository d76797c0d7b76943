// accum.wgsl — exact sums of samples (src/accum.rs, whose bits these
// must be): a sample becomes a 128-bit two's-complement fixed-point number
// with FIXED_FRACTION_BITS (64) fraction bits, truncated toward zero, held
// as four u32 limbs, least significant first (x = bits 0..31). Integer
// sums do not depend on how samples are grouped into passes, bands or
// shards. Straight-line code: no loop, so nothing is charged to the loop
// budget (kdtree.wgsl's rule).

/// Two's-complement negation: !a + 1.
fn fixed_neg(a: vec4<u32>) -> vec4<u32> {
    let n = ~a;
    let x = n.x + 1u;
    let cx = select(0u, 1u, x == 0u);
    let y = n.y + cx;
    let cy = select(0u, 1u, cx == 1u && y == 0u);
    let z = n.z + cy;
    let cz = select(0u, 1u, cy == 1u && z == 0u);
    return vec4<u32>(x, y, z, n.w + cz);
}

/// `trunc(v · 2^64)` as fixed point; sets `*overflow` (and returns 0) when
/// `v` is not finite or `|v| >= 2^63`.
fn fixed_from_f32(v: f32, overflow: ptr<function, bool>) -> vec4<u32> {
    let bits = bitcast<u32>(v);
    let e = i32((bits >> 23u) & 0xffu);
    // Subnormals are below 2^-126: they truncate to 0.
    if (e == 0) {
        return vec4<u32>(0u);
    }
    // v = m · 2^(e − 150); in fixed point m · 2^(e − 150 + 64): `lsb` is the
    // bit index of m's lowest bit, m's highest is lsb + 23, which must stay
    // below the sign bit 127 (e = 255 is inf/NaN, far past it).
    let m = (bits & 0x7fffffu) | 0x800000u;
    let lsb = e - 150 + i32(FIXED_FRACTION_BITS);
    if (lsb + 23 >= 127) {
        *overflow = true;
        return vec4<u32>(0u);
    }
    var r = vec4<u32>(0u);
    if (lsb <= -24) {
        return r;
    }
    if (lsb < 0) {
        r.x = m >> u32(-lsb);
    } else {
        let limb = u32(lsb) / 32u;
        let off = u32(lsb) % 32u;
        r[limb] = m << off;
        // The bits shifted past the limb go to the next one (none when
        // `off` is 0; limb 3 cannot spill: its top bit is at most 126).
        if (off > 0u && limb < 3u) {
            r[limb + 1u] = m >> (32u - off);
        }
    }
    if ((bits >> 31u) != 0u) {
        r = fixed_neg(r);
    }
    return r;
}

/// a + b with carries; sets `*overflow` on signed overflow (operands of one
/// sign, a result of the other).
fn fixed_add(a: vec4<u32>, b: vec4<u32>, overflow: ptr<function, bool>) -> vec4<u32> {
    let x = a.x + b.x;
    let cx = select(0u, 1u, x < a.x);
    let y0 = a.y + b.y;
    let y = y0 + cx;
    let cy = select(0u, 1u, y0 < a.y) + select(0u, 1u, y < y0);
    let z0 = a.z + b.z;
    let z = z0 + cy;
    let cz = select(0u, 1u, z0 < a.z) + select(0u, 1u, z < z0);
    let w = a.w + b.w + cz;
    let sa = a.w >> 31u;
    if (sa == (b.w >> 31u) && (w >> 31u) != sa) {
        *overflow = true;
    }
    return vec4<u32>(x, y, z, w);
}

/// The fixed-point sums of one pixel's samples in a pass.
struct PixelSum {
    r: vec4<u32>,
    g: vec4<u32>,
    b: vec4<u32>,
}

fn pixel_sum_add(s: ptr<function, PixelSum>, v: vec3<f32>, overflow: ptr<function, bool>) {
    (*s).r = fixed_add((*s).r, fixed_from_f32(v.x, overflow), overflow);
    (*s).g = fixed_add((*s).g, fixed_from_f32(v.y, overflow), overflow);
    (*s).b = fixed_add((*s).b, fixed_from_f32(v.z, overflow), overflow);
}
