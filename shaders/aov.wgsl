// aov.wgsl — the AOV kernel, twin of `aov::render_cpu` (src/aov.rs): per
// pixel, one camera sample of the render's jittered samples per dispatch,
// followed through delta surfaces (bsdf_sample, the same random numbers)
// to the first non-delta one: its albedo (times the chain's weights),
// shading normal, and the depth of the camera ray's first hit. A second
// entry point of the render module, on the render layout: its output is
// binding 8 (`accum`, here AOV_WORDS f32 bits a pixel, summed in sample
// order across dispatches, then the render's status words), never a
// render's.
// No `return` inside the segment loop (see `trace_any` on llvmpipe).

/// Words a pixel: albedo RGB, normal XYZ, depth (`gpu::aov::AOV_WORDS`).
const AOV_WORDS: u32 = 7u;

@compute @workgroup_size(WORKGROUP_X, WORKGROUP_Y, 1)
fn aov_main(
    @builtin(global_invocation_id) id: vec3<u32>,
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    stack_init(lid);
    let x = id.x;
    let y = id.y;
    // The dispatch's last workgroup reports that it ran (status.wgsl), as
    // the render kernel does: its lane 0 is inside the image.
    let last = lid == 0u && all(wg == groups - vec3<u32>(1u));
    if (x >= U.width || y >= U.height) {
        return;
    }
    var rng = sample_stream(x, y, U.sample_offset);
    var o = U.eye;
    var d = jittered_camera_direction(x, y, &rng);
    var weight = vec3<f32>(1.0);
    var albedo = vec3<f32>(0.0);
    var normal = vec3<f32>(0.0);
    var depth = 0.0;
    // Loop rule (kdtree.wgsl): the exit iteration runs the body (a trace
    // and the area-light hit loop), no lane.
    loop_iterations += LOCKSTEP * (1u + LOOPS_TRACE + LOOPS_LIGHT_HIT);
    // No samples (the pipeline's warm-up dispatch, placeholder buffers):
    // nothing traced, only the status written.
    let segments = select(0u, max(U.max_depth, 1u), U.samples_in_pass > 0u);
    for (var segment = 0u; segment < segments; segment += 1u) {
        loop_iterations += LOCKSTEP;
        let hit = trace_closest(o, d, F32_MAX);
        let lh = area_light_hit(o, d, hit.t, NO_HIT);
        if (lh.index != NO_HIT) {
            if (segment == 0u) {
                depth = lh.t;
            }
            // Opaque, black from behind; the normal towards the ray.
            let light = lights[lh.index];
            albedo = select(vec3<f32>(0.0), weight * clamp(light.emission, vec3<f32>(0.0), vec3<f32>(1.0)), lh.front);
            normal = select(-light.normal, light.normal, lh.front);
            break;
        }
        if (hit.prim == NO_HIT) {
            albedo = weight * clamp(environment_radiance(d), vec3<f32>(0.0), vec3<f32>(1.0));
            break;
        }
        if (segment == 0u) {
            depth = hit.t;
        }
        let s = surface_at(o, d, hit);
        let m = material_at(s);
        if (!bsdf_is_delta(m)) {
            albedo = weight * bsdf_albedo(m);
            normal = s.n_s;
            break;
        }
        let bs = bsdf_sample(m, s, -d, &rng);
        if (!bs.ok) {
            break;
        }
        weight *= bs.weight;
        o = offset_ray(s.p, select(s.n_g, -s.n_g, (bs.flags & BSDF_TRANSMISSION) != 0u), s.p_err);
        d = bs.wi;
    }
    // Summed in sample order (one sample a dispatch), as the CPU's.
    let base = (y * U.width + x) * AOV_WORDS;
    accum[base] = bitcast<u32>(bitcast<f32>(accum[base]) + albedo.x);
    accum[base + 1u] = bitcast<u32>(bitcast<f32>(accum[base + 1u]) + albedo.y);
    accum[base + 2u] = bitcast<u32>(bitcast<f32>(accum[base + 2u]) + albedo.z);
    accum[base + 3u] = bitcast<u32>(bitcast<f32>(accum[base + 3u]) + normal.x);
    accum[base + 4u] = bitcast<u32>(bitcast<f32>(accum[base + 4u]) + normal.y);
    accum[base + 5u] = bitcast<u32>(bitcast<f32>(accum[base + 5u]) + normal.z);
    accum[base + 6u] = bitcast<u32>(bitcast<f32>(accum[base + 6u]) + depth);
    // Status words after the sums (at `U.accum_status`, as the render's).
    if (loop_iterations > U.loop_budget) {
        accum[U.accum_status + ACCUM_STATUS_BUDGET] = 1u;
    }
    report_render_done(last, U.accum_status + ACCUM_STATUS_DONE);
}
