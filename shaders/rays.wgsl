// rays.wgsl — the traversal alone, for given rays: closest hits of a ray
// buffer, no camera and no shading (the GPU's ray-throughput figures and
// the traversal tests against `SceneQuery::intersect`; `GpuRenderer::trace_rays`
// in src/gpu/renderer.rs).
// A second entry point of the same module; the render kernel never uses
// these bindings.

/// One ray (`GpuRay` in src/gpu/layout.rs): origin and t_max, direction.
struct GpuRay {
    origin_t_max: vec4<f32>,
    dir: vec4<f32>,
}

/// One closest hit (`GpuRayHit`): (t, prim, u, v) with t, u, v as f32 bits
/// (integers, so no driver can flush or canonicalize them); prim = NO_HIT
/// on a miss.
struct GpuRayHit {
    t_prim_u_v: vec4<u32>,
}

@group(0) @binding(9) var<storage, read> rays: array<GpuRay>;

/// One hit per ray, and one status element at the end: its x is set to 1
/// when an invocation exceeded the uniform `loop_budget` (on llvmpipe,
/// where the driver would end its loops early and the hits could be
/// wrong), as `render` flags `accum`; its y is the status token
/// (status.wgsl).
@group(0) @binding(10) var<storage, read_write> ray_hits: array<GpuRayHit>;

/// A dispatch traces rays `U.ray_first .. U.ray_first + U.ray_count`, each
/// invocation `k = U.rays_per_invocation` of them: invocation `j` of `m`
/// takes rays `j, j + m, j + 2m, …`, so the lanes of a SIMD group trace
/// neighbouring rays together. Several rays per invocation amortize its fixed cost
/// (measured: docs/bench/measurements.md, "ray kernel").
@compute @workgroup_size(WORKGROUP_X * WORKGROUP_Y, 1, 1)
fn trace_rays(
    @builtin(global_invocation_id) id: vec3<u32>,
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    stack_init(lid);
    let n = arrayLength(&rays);
    let k = max(U.rays_per_invocation, 1u);
    let m = (U.ray_count + k - 1u) / k;
    // Lane 0 of the dispatch's last workgroup reports that it ran
    // (status.wgsl), whether or not it has rays.
    let last = lid == 0u && wg.x == groups.x - 1u;
    if (id.x < m) {
        // Loop rule (kdtree.wgsl).
        loop_iterations += LOCKSTEP * (1u + LOOPS_TRACE); // the exit iteration runs a trace (no lane)
        for (var r = 0u; r < k; r += 1u) {
            loop_iterations += LOCKSTEP;
            let local = id.x + r * m;
            let i = U.ray_first + local;
            if (local < U.ray_count && i < n) {
                let ray = rays[i];
                let hit = trace_closest(ray.origin_t_max.xyz, ray.dir.xyz, ray.origin_t_max.w);
                ray_hits[i].t_prim_u_v = vec4<u32>(bitcast<u32>(hit.t), hit.prim, bitcast<u32>(hit.u), bitcast<u32>(hit.v));
            } else {
                loop_iterations += LOCKSTEP * LOOPS_TRACE;
            }
        }
        // Only x: y holds the status token (no invocation may clear it).
        if (loop_iterations > U.loop_budget) {
            ray_hits[n].t_prim_u_v.x = 1u;
        }
    }
    report_rays_done(last, n);
}
