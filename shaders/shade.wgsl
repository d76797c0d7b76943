// shade.wgsl — surfaces and Whitted's direct lighting (docs/transport.md,
// "Geometry" and "Direct lighting"); the materials are bsdf.wgsl's.

/// Shading data at a hit. `n_g` and `n_s` already face the incoming ray.
struct Surface {
    p: vec3<f32>,
    n_g: vec3<f32>,
    n_s: vec3<f32>,
    /// dot(d, unflipped n_g) < 0: the ray hit the front side (glass: entering).
    front: bool,
    material: u32,
    /// Bound on the distance of `p` from the surface (`math::hit_point_error`).
    p_err: f32,
    /// A triangle with texture coordinates in a textured kernel: `uv` holds
    /// them (`SceneHit::uv`).
    textured: bool,
    uv: vec2<f32>,
}

fn surface_at(o: vec3<f32>, d: vec3<f32>, hit: Hit) -> Surface {
    var s: Surface;
    s.p = o + hit.t * d;
    var n_g: vec3<f32>;
    var n_s: vec3<f32>;
    n_g = vec3<f32>(0.0, 0.0, 1.0);
    s.material = 0u;
    var magnitude = 0.0;
    if (HAS_TRIANGLES && (!HAS_SPHERES || hit.prim < U.num_triangles)) {
        let tri = triangles[hit.prim];
        n_g = normalize(cross(tri.v1 - tri.v0, tri.v2 - tri.v0));
        n_s = n_g;
        if (HAS_SMOOTH_NORMALS && tri.normals != NO_NORMALS) {
            let nn = normals[tri.normals];
            let w = 1.0 - hit.u - hit.v;
            let interp = w * nn.n0 + hit.u * nn.n1 + hit.v * nn.n2;
            let len2 = dot(interp, interp);
            if (len2 > 0.0) {
                n_s = interp * inverseSqrt(len2);
            }
        }
        s.material = tri.material;
        if (HAS_TEXTURES && (tri.flags & TRI_FLAG_UV) != 0u) {
            s.textured = true;
            s.uv = surface_uv(hit.prim, hit.u, hit.v);
            // The normal map, in the outward frame (flipped to the ray's
            // side below with the rest: `scene::normal_map`, back faces).
            if (HAS_NORMAL_MAPS && tri.normals != NO_NORMALS) {
                n_s = normal_mapped(tri.normals, tri.material, n_s, n_g, -d, hit.u, hit.v, s.uv);
            }
        }
        magnitude = max_abs3(max(max(abs(tri.v0), abs(tri.v1)), abs(tri.v2)));
    } else if (HAS_SPHERES) {
        let sp = spheres[hit.prim - U.num_triangles];
        // As the reference: divide by r, then renormalize.
        n_g = normalize((s.p - sp.center) / sp.radius);
        n_s = n_g;
        s.material = sp.material;
        magnitude = max_abs3(sp.center) + sp.radius;
    }
    s.p_err = HIT_ERROR_SCALE * ((max_abs3(o) + hit.t * max_abs3(d)) + magnitude);
    s.front = dot(d, n_g) < 0.0;
    if (!s.front) {
        n_g = -n_g;
    }
    // The shading normal goes to the side of the (flipped) geometric one.
    if (dot(n_s, n_g) < 0.0) {
        n_s = -n_s;
    }
    s.n_g = n_g;
    s.n_s = n_s;
    return s;
}

/// `cpu::facing_cos`: cos θ_i of a light direction for Whitted's direct
/// lighting, turned positive for a light below a surface that transmits
/// (rough glass).
fn facing_cos(m: GpuMaterial, s: Surface, wi: vec3<f32>) -> f32 {
    let c = dot(s.n_s, wi);
    if (c < 0.0 && bsdf_has_transmission(m) && dot(wi, s.n_g) < 0.0) {
        return -c;
    }
    return c;
}

/// Transmittance of the shadow segment from `o` along unit `d` up to
/// `t_max` (0 or 1, or a product of glass tints with shadows_through_glass).
/// `rays` is incremented once per traced shadow ray.
fn shadow_transmittance(o_in: vec3<f32>, d: vec3<f32>, t_max_in: f32) -> vec3<f32> {
    // Loop rule (kdtree.wgsl): each path charges the loops of the other
    // (the glass path's layer loop and its trace_closest: 1 + LOOPS_TRACE).
    if (!HAS_GLASS_SHADOWS || U.shadows_through_glass == 0u) {
        loop_iterations += LOCKSTEP * (select(0u, 1u + LOOPS_TRACE, HAS_GLASS_SHADOWS));
        return select(vec3<f32>(1.0), vec3<f32>(0.0), trace_any(o_in, d, t_max_in));
    }
    loop_iterations += LOCKSTEP * (LOOPS_TRACE + 1u + LOOPS_TRACE); // trace_any skipped; the layer loop's exit runs a trace
    // As `cpu::Integrator::shadow`: up to MAX_GLASS_LAYERS glass surfaces,
    // each multiplying the tint; a further hit (of anything) blocks.
    var o = o_in;
    var remaining = t_max_in;
    var tr = vec3<f32>(1.0);
    // No `return` inside the loop (see `trace_any`): `blocked` and `break`.
    var blocked = true;
    for (var layer = 0u; layer < MAX_GLASS_LAYERS; layer += 1u) {
        loop_iterations += LOCKSTEP;
        let hit = trace_closest(o, d, remaining);
        if (hit.prim == NO_HIT) {
            blocked = false;
            break;
        }
        let s = surface_at(o, d, hit);
        let m = material_at(s);
        if (m.kind != MAT_GLASS) {
            break;
        }
        tr *= m.color;
        remaining -= hit.t;
        // Continue on the far side; n_g faces the incoming ray.
        o = offset_ray(s.p, -s.n_g, s.p_err);
    }
    return select(tr, vec3<f32>(0.0), blocked);
}

/// Direct lighting at a surface with a non-delta BSDF: the sum over lights
/// of docs/transport.md. Draws 2·k² numbers per area light from `rng`, and
/// adds one to `rays` per traced shadow ray.
fn direct_lighting(s: Surface, m: GpuMaterial, wo: vec3<f32>, rng: ptr<function, Rng>, rays: ptr<function, u32>) -> vec3<f32> {
    var l = vec3<f32>(0.0);
    // Loop rule (kdtree.wgsl): the exit iteration, one per light, and the
    // LOOPS_* of every skipped region with loops (the other light kind's
    // branch, a shadow ray not traced).
    loop_iterations += LOCKSTEP * LOOPS_DIRECT; // the exit iteration runs both branches (no lane)
    for (var li = 0u; li < U.num_lights; li += 1u) {
        loop_iterations += LOCKSTEP;
        let light = lights[li];
        if (HAS_POINT_LIGHTS && (!HAS_AREA_LIGHTS || light.kind == LIGHT_POINT)) {
            loop_iterations += LOCKSTEP * (select(0u, LOOPS_AREA_LIGHT, HAS_AREA_LIGHTS));
            let to_l = light.position - s.p;
            let d2 = dot(to_l, to_l);
            // A light exactly on the surface contributes nothing (the
            // reference would divide by zero).
            if (!(d2 > 0.0)) {
                loop_iterations += LOCKSTEP * LOOPS_SHADOW;
                continue;
            }
            let dist = sqrt(d2);
            let wi = to_l / dist;
            let c = facing_cos(m, s, wi);
            // A light within the hit point's error bound of the surface
            // plane is in the plane as far as f32 can tell: no light (as
            // cpu::Integrator::direct_lighting).
            if (c > 0.0 && abs(dot(s.n_g, to_l)) > s.p_err) {
                let n_off = select(-s.n_g, s.n_g, dot(s.n_g, wi) >= 0.0);
                *rays += 1u;
                let seg = shadow_segment(s.p, n_off, s.p_err, light.position);
                let tr = shadow_transmittance(seg.o, seg.d, seg.t);
                l += tr * bsdf_eval(m, s, wo, wi) * light.emission * (c / d2);
            } else {
                loop_iterations += LOCKSTEP * LOOPS_SHADOW;
            }
        } else if (HAS_AREA_LIGHTS) {
            loop_iterations += LOCKSTEP * (select(0u, LOOPS_SHADOW, HAS_POINT_LIGHTS));
            let k = U.light_samples;
            let kf = f32(k);
            let scale = light.area / f32(k * k);
            loop_iterations += LOCKSTEP * LOOPS_AREA_LIGHT; // the exit iteration runs the i loop and a shadow ray
            for (var j = 0u; j < k; j += 1u) {
                loop_iterations += LOCKSTEP * (2u + LOOPS_SHADOW); // j iteration; the i loop's exit runs a shadow ray
                for (var i = 0u; i < k; i += 1u) {
                    loop_iterations += LOCKSTEP;
                    let xi = next_2d(rng);
                    let q = light.position + ((f32(i) + xi.x) / kf) * light.edge_u + ((f32(j) + xi.y) / kf) * light.edge_v;
                    let to_l = q - s.p;
                    let d2 = dot(to_l, to_l);
                    if (!(d2 > 0.0)) {
                        loop_iterations += LOCKSTEP * LOOPS_SHADOW;
                        continue;
                    }
                    let dist = sqrt(d2);
                    let wi = to_l / dist;
                    let c = facing_cos(m, s, wi);
                    let c_l = -dot(light.normal, wi);
                    if (c > 0.0 && c_l > 0.0 && abs(dot(s.n_g, to_l)) > s.p_err) {
                        let n_off = select(-s.n_g, s.n_g, dot(s.n_g, wi) >= 0.0);
                        *rays += 1u;
                        // Whitted's lights block no light, only geometry
                        // does (`cpu` `shadow`).
                        let seg = shadow_segment(s.p, n_off, s.p_err, q);
                        let tr = shadow_transmittance(seg.o, seg.d, seg.t);
                        l += tr * bsdf_eval(m, s, wo, wi) * light.emission * (c * c_l * scale / d2);
                    } else {
                        loop_iterations += LOCKSTEP * LOOPS_SHADOW;
                    }
                }
            }
        }
    }
    return l;
}
