// normal_maps.wgsl — tangent-space normal maps (src/scene/normal_map.rs,
// whose `perturb` is the twin of `normal_mapped` here: same operations in
// the same order). Composed only into kernels with HAS_NORMAL_MAPS (which
// implies HAS_TEXTURES: texture_sample is textures.wgsl's); others get
// normal_maps_none.wgsl. The tangent frames are the row after a triangle's
// normals row in `normals` (`GpuNormals::tangent_row`): no binding of its own.

/// The shading normal `n` (unit, outward) of the smooth triangle whose
/// normals row is `row`, of material `material`, at barycentrics (u, v) and
/// texture coordinates `uv`, perturbed by the material's normal map;
/// `n_g` the unit outward geometric normal, `wo` minus the ray's direction.
/// `n` itself where the triangle has no tangent row, the material no map,
/// the frame or texel is degenerate or `wo` is not above the perturbed
/// normal (`normal_map::perturb`).
fn normal_mapped(row: u32, material: u32, n: vec3<f32>, n_g: vec3<f32>, wo: vec3<f32>, u: f32, v: f32, uv: vec2<f32>) -> vec3<f32> {
    if (normals[row].tangent_row == 0u) {
        return n;
    }
    let tex = textures[TEX_SLOTS * material + TEX_SLOT_NORMAL];
    if (tex.width == 0u) {
        return n;
    }
    let tr = normals[row + 1u];
    let w = 1.0 - u - v;
    // `interpolate_tangent`: the xyz and the handedness alike.
    let t3 = w * tr.n0 + u * tr.n1 + v * tr.n2;
    let tw = w * bitcast<f32>(tr.tangent_row) + u * bitcast<f32>(tr.pad1) + v * bitcast<f32>(tr.pad2);
    let rgb = texture_sample(tex, uv_transform(tex, uv));
    let scale = tex.xform_u.w;
    let tp = t3 - n * dot(n, t3);
    let l2 = dot(tp, tp);
    // False for NaN; an infinite l2 is refused by `l2 <= F32_MAX`.
    if (!(l2 > NORMAL_MAP_MIN_TANGENT2 * dot(t3, t3) && l2 <= F32_MAX)) {
        return n;
    }
    let tu = tp / sqrt(l2);
    let sign = select(1.0, -1.0, tw < 0.0);
    let b = cross(n, tu) * sign;
    let ts = (rgb * 2.0 - vec3<f32>(1.0)) * vec3<f32>(scale, scale, 1.0);
    let p = tu * ts.x + b * ts.y + n * ts.z;
    let p2 = dot(p, p);
    if (!(p2 > 0.0 && p2 <= F32_MAX)) {
        return n;
    }
    let pn = p / sqrt(p2);
    if (dot(pn, n_g) * dot(n, n_g) <= 0.0) {
        return n;
    }
    // `pn` turned to the ray's side as `surface_at` turns the shading normal.
    let n_geom = select(-n_g, n_g, dot(wo, n_g) > 0.0);
    let p_side = select(pn, -pn, dot(pn, n_geom) < 0.0);
    // False for NaN.
    if (!(dot(wo, p_side) > NORMAL_MAP_MIN_COS_WO * length(wo))) {
        return n;
    }
    return pn;
}
