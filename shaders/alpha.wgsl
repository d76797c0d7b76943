// alpha.wgsl — alpha-tested surfaces (glTF MASK and BLEND), twin of
// src/scene/alpha.rs (the decisions and the hash) and
// `Scene::alpha_coverage` / `alpha_keeps` / `alpha_visibility`. Composed
// only into kernels with HAS_ALPHA_CUTOUT (alpha_none.wgsl otherwise).
// No loops: the loop rule has nothing to charge.

/// `alpha::pcg`: PCG's output permutation of one LCG step (u32 products
/// wrap, as Rust's wrapping_mul).
fn alpha_pcg(x: u32) -> u32 {
    let state = x * 747796405u + 2891336453u;
    let word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

/// `alpha::alpha_hash`: the BLEND test's number in [0, 1) for the ray
/// (o, d) meeting primitive `prim`.
fn alpha_hash(o: vec3<f32>, d: vec3<f32>, prim: u32) -> f32 {
    var h = alpha_pcg(prim ^ 0x9e3779b9u);
    h = alpha_pcg(h ^ bitcast<u32>(o.x));
    h = alpha_pcg(h ^ bitcast<u32>(o.y));
    h = alpha_pcg(h ^ bitcast<u32>(o.z));
    h = alpha_pcg(h ^ bitcast<u32>(d.x));
    h = alpha_pcg(h ^ bitcast<u32>(d.y));
    h = alpha_pcg(h ^ bitcast<u32>(d.z));
    return f32(h >> 8u) * (1.0 / 16777216.0);
}

/// `Scene::alpha_coverage` of triangle `tri` (row `prim`) at barycentrics
/// (u, v): the factor times the base-colour texture's alpha there (read
/// only in textured kernels, for triangles with coordinates).
fn alpha_coverage(m: GpuMaterial, tri: GpuTriangle, prim: u32, u: f32, v: f32) -> f32 {
    var a = m.alpha_factor;
    if (HAS_TEXTURES && (tri.flags & TRI_FLAG_UV) != 0u) {
        a = a * base_texture_alpha(tri.material, surface_uv(prim, u, v));
    }
    return a;
}

/// `Scene::alpha_keeps`: whether the ray (o, d) hits triangle `tri` (row
/// `prim`) at barycentrics (u, v); false for a cut-out (`intersect_prim`
/// then rejects the candidate and the traversal goes on).
fn alpha_keeps(tri: GpuTriangle, prim: u32, u: f32, v: f32, o: vec3<f32>, d: vec3<f32>) -> bool {
    let m = materials[tri.material];
    if (m.alpha_mode == ALPHA_OPAQUE) {
        return true;
    }
    let a = alpha_coverage(m, tri, prim, u, v);
    if (m.alpha_mode == ALPHA_MASK) {
        return a >= m.alpha_cutoff;
    }
    return alpha_hash(o, d, prim) < a;
}

/// `Scene::alpha_visibility`: the fraction of its emission a point of
/// triangle `tri` at barycentrics (u, v) sends to a next event.
fn alpha_visibility(tri: GpuTriangle, prim: u32, u: f32, v: f32) -> f32 {
    let m = materials[tri.material];
    if (m.alpha_mode == ALPHA_OPAQUE) {
        return 1.0;
    }
    let a = alpha_coverage(m, tri, prim, u, v);
    if (m.alpha_mode == ALPHA_MASK) {
        return select(0.0, 1.0, a >= m.alpha_cutoff);
    }
    return a;
}
