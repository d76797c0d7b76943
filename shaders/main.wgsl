// main.wgsl — the compute entry point: one invocation per pixel of the
// pass's blocks of the tile and slice of the dispatch, `samples_in_pass`
// camera samples (fewer in the last slice), summed exactly into the slice's
// copy of `accum` (accum.wgsl).

/// An area light hit (`cpu::LightHit`): the light's index (NO_HIT: none),
/// distance, and whether the ray met its front (its back is black).
struct LightHit {
    index: u32,
    t: f32,
    front: bool,
}

/// `SceneQuery::light_hit`: the closest area-light hit (either side)
/// nearer than `t_max`, leaving out light `except` (NO_HIT: none).
fn area_light_hit(o: vec3<f32>, d: vec3<f32>, t_max: f32, except: u32) -> LightHit {
    var best_t = t_max;
    var best = NO_HIT;
    var front = false;
    if (!HAS_AREA_LIGHTS) {
        return LightHit(best, best_t, front);
    }
    loop_iterations += LOCKSTEP;
    for (var li = 0u; li < U.num_lights; li += 1u) {
        loop_iterations += LOCKSTEP;
        let light = lights[li];
        if (light.kind == LIGHT_AREA && li != except) {
            let t = intersect_area_light(o, d, light, best_t);
            if (t > 0.0) {
                best_t = t;
                best = li;
                front = dot(d, light.normal) < 0.0;
            }
        }
    }
    return LightHit(best, best_t, front);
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
        let lh = area_light_hit(o, d, hit.t, NO_HIT);
        if (lh.index != NO_HIT) {
            // From behind, an area light is black: the path ends.
            if (lh.front) {
                l += throughput * lights[lh.index].emission;
            }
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

/// `--clamp` (twin of `render::clamp_sample`): a sample whose channel sum
/// exceeds `U.sample_clamp` scaled down to it (Cycles' rule); 0 is off.
/// A NaN sum compares false and is left for the overflow check to report.
fn clamp_sample(l: vec3<f32>) -> vec3<f32> {
    let sum = abs(l.x) + abs(l.y) + abs(l.z);
    if (U.sample_clamp > 0.0 && sum > U.sample_clamp) {
        return l * (U.sample_clamp / sum);
    }
    return l;
}

@compute @workgroup_size(WORKGROUP_X, WORKGROUP_Y, 1)
fn render(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
    @builtin(local_invocation_id) local: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    stack_init(lid);
    // A pass shades some of the tile's 8×8 blocks (src/gpu/passes.rs:
    // all of them, or one interleaved subset of them when one sample of the
    // whole tile is more than a submission should take): block column
    // `block_x0 + wg.x · block_step_x`, block row `block_y0 + j ·
    // block_step_y`. Workgroup rows are permuted (`j = wg.y · row_stride mod
    // pass_rows`) so that each llvmpipe worker thread's contiguous block
    // of workgroups covers the whole image (`workgroup_row_stride` in
    // src/gpu/arrays.rs). The product stays far below 2^32: both factors
    // are below the pass's block rows (at most 2048).
    let j = (wg.y * U.row_stride) % max(U.pass_rows, 1u);
    let gx = (U.block_x0 + wg.x * U.block_step_x) * WORKGROUP_X + local.x;
    let gy = (U.block_y0 + j * U.block_step_y) * WORKGROUP_Y + local.y;
    // The dispatch's last workgroup reports that it ran (status.wgsl): its
    // lane 0 is inside the tile (every dispatched block meets the tile).
    let last = lid == 0u && all(wg == groups - vec3<u32>(1u));
    if (gx >= U.tile_w || gy >= U.tile_h) {
        return;
    }
    let x = U.tile_x + gx;
    let y = U.tile_y + gy;
    // Slice `wg.z` of the dispatch: its samples, into its own copy of the
    // accumulation (the host adds the copies: exact integer sums, so the
    // split changes no bit). Every slice has at least one sample
    // (`sample_end > first`), except in the warm-up dispatch (none at all).
    let first = U.sample_offset + wg.z * U.samples_in_pass;
    let count = min(U.samples_in_pass, U.sample_end - min(first, U.sample_end));
    // Lanes outside the tile return above: the group then runs the loops
    // below at least once for them, a fixed cost far below any budget
    // (`loops::LoopCharges::sample_zero_lanes`), so they need no charge.
    var sum: PixelSum;
    var rays = 0u;
    var overflow = false;
    loop_iterations += LOCKSTEP * (1u + LOOPS_SAMPLE); // the exit iteration runs a sample (no lane)
    for (var s = 0u; s < count; s += 1u) {
        loop_iterations += LOCKSTEP;
        var c: vec4<f32>;
        if (HAS_PATH) {
            c = path_sample(x, y, first + s);
        } else {
            c = camera_sample(x, y, first + s);
        }
        pixel_sum_add(&sum, clamp_sample(c.xyz), &overflow);
        rays += u32(c.w);
    }
    // Exact: integer sums, in any order (accum.wgsl).
    let base = wg.z * U.accum_copy_words + ((y - U.accum_y0) * U.width + x) * ACCUM_WORDS;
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
    // Status words after the last copy; every writer of a flag stores the
    // same value: no race on the outcome.
    let status = U.accum_status;
    if (loop_iterations > U.loop_budget) {
        accum[status + ACCUM_STATUS_BUDGET] = 1u;
    }
    if (overflow) {
        accum[status + ACCUM_STATUS_OVERFLOW] = 1u;
    }
    report_render_done(last, status + ACCUM_STATUS_DONE);
}
