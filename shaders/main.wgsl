// main.wgsl — the compute entry point: one invocation per pixel of the
// current tile, `samples_in_pass` camera samples starting at global sample
// index `sample_offset`, summed exactly into `accum` (accum.wgsl).

/// An area light hit: the light's index (NO_HIT: none) and distance.
struct LightHit {
    index: u32,
    t: f32,
}

/// Closest front-facing area-light hit nearer than `t_max`.
fn area_light_hit(o: vec3<f32>, d: vec3<f32>, t_max: f32) -> LightHit {
    var best_t = t_max;
    var best = NO_HIT;
    if (!HAS_AREA_LIGHTS) {
        return LightHit(best, best_t);
    }
    loop_iterations += LOCKSTEP;
    for (var li = 0u; li < U.num_lights; li += 1u) {
        loop_iterations += LOCKSTEP;
        let light = lights[li];
        if (light.kind == LIGHT_AREA) {
            let t = intersect_area_light(o, d, light, best_t);
            if (t > 0.0) {
                best_t = t;
                best = li;
            }
        }
    }
    return LightHit(best, best_t);
}

/// One camera sample (the explicit loop of docs/transport.md). Returns
/// radiance in xyz and the number of rays traced in w.
fn camera_sample(x: u32, y: u32, sample: u32) -> vec4<f32> {
    var rng = sample_stream(x, y, sample);
    var o = U.eye;
    var d = jittered_camera_direction(x, y, &rng);
    var throughput = vec3<f32>(1.0);
    var l = vec3<f32>(0.0);
    var rays = 1u;
    // Without secondary rays the loop runs at most once (max_depth <= 1).
    let segments = select(min(U.max_depth, 1u), U.max_depth, HAS_SECONDARY_RAYS);
    // Loop rule (kdtree.wgsl): a segment that does not light a surface
    // charges the lighting's loops (LOOPS_DIRECT), which the group runs
    // whether or not a lane needs them.
    loop_iterations += LOCKSTEP * (1u + LOOPS_SEGMENT); // the exit iteration runs the body (no lane)
    for (var segment = 0u; segment < segments; segment += 1u) {
        loop_iterations += LOCKSTEP;
        let hit = trace_closest(o, d, F32_MAX);
        let light = area_light_hit(o, d, hit.t).index;
        if (light != NO_HIT) {
            l += throughput * lights[light].emission;
            loop_iterations += LOCKSTEP * LOOPS_DIRECT;
            break;
        }
        if (hit.prim == NO_HIT) {
            l += throughput * environment_radiance(d);
            loop_iterations += LOCKSTEP * LOOPS_DIRECT;
            break;
        }
        let s = surface_at(o, d, hit);
        let m = material_at(s);
        if (!bsdf_is_delta(m)) {
            l += throughput * direct_lighting(s, m, -d, &rng, &rays);
            break;
        }
        loop_iterations += LOCKSTEP * LOOPS_DIRECT;
        // A shading normal can send the ray below the surface: the path
        // ends there, adding nothing (docs/transport.md). `break`, not
        // `return`: see `trace_any` on llvmpipe and returns in loops.
        let bs = bsdf_sample(m, s, -d, &rng);
        if (!bs.ok) {
            break;
        }
        throughput *= bs.weight;
        o = offset_ray(s.p, select(s.n_g, -s.n_g, (bs.flags & BSDF_TRANSMISSION) != 0u), s.p_err);
        d = bs.wi;
        rays += 1u;
    }
    return vec4<f32>(l, f32(rays));
}

@compute @workgroup_size(WORKGROUP_X, WORKGROUP_Y, 1)
fn render(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(local_invocation_id) local: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    stack_init(lid);
    // Workgroup rows are permuted so that each llvmpipe worker thread's
    // contiguous block of workgroups covers the whole image
    // (`workgroup_row_stride` in src/gpu/arrays.rs). The product stays far
    // below 2^32: both factors are below the number of tile rows.
    let tile_rows = max((U.tile_h + WORKGROUP_Y - 1u) / WORKGROUP_Y, 1u);
    let row = (wg.y * U.row_stride) % tile_rows;
    let gx = wg.x * WORKGROUP_X + local.x;
    let gy = row * WORKGROUP_Y + local.y;
    if (gx >= U.tile_w || gy >= U.tile_h) {
        return;
    }
    let x = U.tile_x + gx;
    let y = U.tile_y + gy;
    // Lanes outside the tile return above: the group then runs the loops
    // below at least once for them, a fixed cost far below any budget
    // (`loops::LoopCharges::sample_zero_lanes`), so they need no charge.
    var sum: PixelSum;
    var rays = 0u;
    var overflow = false;
    loop_iterations += LOCKSTEP * (1u + LOOPS_SAMPLE); // the exit iteration runs a sample (no lane)
    for (var s = 0u; s < U.samples_in_pass; s += 1u) {
        loop_iterations += LOCKSTEP;
        var c: vec4<f32>;
        if (HAS_PATH) {
            c = path_sample(x, y, U.sample_offset + s);
        } else {
            c = camera_sample(x, y, U.sample_offset + s);
        }
        pixel_sum_add(&sum, c.xyz, &overflow);
        rays += u32(c.w);
    }
    // Exact: integer sums, in any order (accum.wgsl).
    let base = ((y - U.accum_y0) * U.width + x) * ACCUM_WORDS;
    let r = fixed_add(vec4<u32>(accum[base], accum[base + 1u], accum[base + 2u], accum[base + 3u]), sum.r, &overflow);
    let g = fixed_add(vec4<u32>(accum[base + 4u], accum[base + 5u], accum[base + 6u], accum[base + 7u]), sum.g, &overflow);
    let b = fixed_add(vec4<u32>(accum[base + 8u], accum[base + 9u], accum[base + 10u], accum[base + 11u]), sum.b, &overflow);
    accum[base] = r.x;
    accum[base + 1u] = r.y;
    accum[base + 2u] = r.z;
    accum[base + 3u] = r.w;
    accum[base + 4u] = g.x;
    accum[base + 5u] = g.y;
    accum[base + 6u] = g.z;
    accum[base + 7u] = g.w;
    accum[base + 8u] = b.x;
    accum[base + 9u] = b.y;
    accum[base + 10u] = b.z;
    accum[base + 11u] = b.w;
    accum[base + 12u] = accum[base + 12u] + rays;
    // Status words after the last pixel; every writer stores the same
    // value: no race on the outcome.
    let status = U.width * U.accum_rows * ACCUM_WORDS;
    if (loop_iterations > U.loop_budget) {
        accum[status + ACCUM_STATUS_BUDGET] = 1u;
    }
    if (overflow) {
        accum[status + ACCUM_STATUS_OVERFLOW] = 1u;
    }
}
