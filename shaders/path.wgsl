// path.wgsl — the path integrator, twin of src/cpu/path.rs
// (docs/transport.md, "Path tracing"): the same estimator with the same
// random numbers drawn in the same order, next events chosen from the same
// emitter table (`cpu::LightSampler`'s rows, uploaded into `lights` after
// the scene's lights), multiple importance sampling with the power
// heuristic, Russian roulette from vertex RR_START (pbrt-v4's: while the
// η-scaled throughput is below 1). Composed only into
// kernels with HAS_PATH (path_none.wgsl otherwise).
//
// Operations are written in the order the Rust code evaluates them
// (glam's `normalize` is `v * (1 / length)`, its orthonormal basis is
// Duff et al.'s), so the two backends round alike; `cos`, `sin` and `pow`
// are the driver's and may differ from the C library's in the last bits.
//
// No `return` inside a loop here (see `trace_any` on llvmpipe).

/// `path::power_heuristic`: the weight of density `a` against `b`, as a
/// ratio (no overflow of the squares); a non-positive or NaN density has
/// no weight.
fn power_heuristic(a: f32, b: f32) -> f32 {
    if (!(a > 0.0)) {
        return 0.0;
    }
    if (!(b > 0.0)) {
        return 1.0;
    }
    if (a > F32_MAX && b > F32_MAX) {
        return 0.5;
    }
    if (a >= b) {
        let r = b / a;
        return 1.0 / (1.0 + r * r);
    }
    let r = a / b;
    let r2 = r * r;
    return r2 / (1.0 + r2);
}

/// The emitter-table row of primitive `prim` plus one (0: not an emitter).
fn emitter_mark(prim: u32) -> u32 {
    if (HAS_TRIANGLES && (!HAS_SPHERES || prim < U.num_triangles)) {
        return triangles[prim].flags >> TRI_EMITTER_SHIFT;
    }
    if (HAS_SPHERES) {
        return spheres[prim - U.num_triangles].emitter;
    }
    return 0u;
}

/// Surface area of primitive `prim` (`0.5 |e1 × e2|`, `4π r²`).
fn prim_area(prim: u32) -> f32 {
    if (HAS_TRIANGLES && (!HAS_SPHERES || prim < U.num_triangles)) {
        let t = triangles[prim];
        let g = cross(t.v1 - t.v0, t.v2 - t.v0);
        return 0.5 * sqrt(dot(g, g));
    }
    let r = spheres[prim - U.num_triangles].radius;
    return 4.0 * PI * r * r;
}

/// `PathTracer::prim_pdf`: next events' solid-angle density of emissive
/// primitive `prim`, found at distance `t` along `d` with normal `n_g`.
fn prim_pdf(prim: u32, d: vec3<f32>, n_g: vec3<f32>, t: f32) -> f32 {
    let mark = emitter_mark(prim);
    if (mark == 0u) {
        return 0.0;
    }
    let prob = lights[mark - 1u].prob;
    if (prob <= 0.0) {
        return 0.0;
    }
    let c = abs(-dot(d, n_g));
    return prob * t * t / (c * prim_area(prim));
}

struct Pick {
    row: u32,
    prob: f32,
    ok: bool,
}

/// `LightSampler::pick`: the emitter-table row for uniform `u` (the first
/// whose CDF exceeds `u` times the last, as `partition_point`) and its
/// probability.
fn pick_emitter(u: f32) -> Pick {
    var o: Pick;
    o.ok = false;
    let n = U.num_emitters;
    // Loop rule: the search loop's exit iteration.
    loop_iterations += LOCKSTEP;
    if (n == 0u) {
        return o;
    }
    let last = lights[n - 1u].cdf;
    if (last <= 0.0) {
        return o;
    }
    let x = u * last;
    var lo = 0u;
    var hi = n;
    while (lo < hi) {
        loop_iterations += LOCKSTEP;
        let mid = lo + (hi - lo) / 2u;
        if (lights[mid].cdf <= x) {
            lo = mid + 1u;
        } else {
            hi = mid;
        }
    }
    o.row = min(lo, n - 1u);
    o.prob = lights[o.row].prob;
    o.ok = o.prob > 0.0;
    return o;
}

/// What a next event's shadow ray aims at (`path::Target`).
const TARGET_POINT: u32 = 0u;
const TARGET_AREA: u32 = 1u;
const TARGET_PRIM: u32 = 2u;

/// Geometry or an area light (either side; not light `except`) within
/// `t_max` along the ray from `o` in `d`. Traces one shadow ray.
fn blocked_along(o: vec3<f32>, d: vec3<f32>, t_max: f32, except: u32) -> bool {
    if (trace_any(o, d, t_max)) {
        loop_iterations += LOCKSTEP * LOOPS_LIGHT_HIT;
        return true;
    }
    return area_light_hit(o, d, t_max, except).index != NO_HIT;
}

/// `PathTracer::shadowed`: the shadow ray from the surface point, moved
/// off it, to within rounding of the light point `q`
/// (`math::shadow_segment`), leaving out the area light aimed at (`aim`
/// TARGET_AREA, light row `light`).
fn shadowed(s: Surface, q: vec3<f32>, aim: u32, light: u32) -> bool {
    let n_off = select(-s.n_g, s.n_g, dot(s.n_g, q - s.p) >= 0.0);
    let seg = shadow_segment(s.p, n_off, s.p_err, q);
    let except = select(NO_HIT, light, aim == TARGET_AREA);
    return blocked_along(seg.o, seg.d, seg.t, except);
}

/// `PathTracer::blocked`: geometry or an area light along `wi` to
/// infinity (the environment's next events).
fn blocked(s: Surface, wi: vec3<f32>) -> bool {
    let n_off = select(-s.n_g, s.n_g, dot(s.n_g, wi) >= 0.0);
    return blocked_along(offset_ray(s.p, n_off, s.p_err), wi, F32_MAX, NO_HIT);
}

/// A point on an emitter for a next event: the point, the radiance it
/// sends towards the shading point, next events' density of it (solid
/// angle; `delta` for a point light, whose weight is its selection
/// probability alone) and the fraction of the distance the shadow ray
/// covers.
struct LightSample {
    q: vec3<f32>,
    le: vec3<f32>,
    pdf: f32,
    delta: bool,
    /// TARGET_*: what the shadow ray aims at.
    aim: u32,
    ok: bool,
}

/// `PathTracer::sample_prim`: uniform area sampling of emissive `prim`.
fn sample_prim(prim: u32, p: vec3<f32>, u1: f32, u2: f32) -> LightSample {
    var o: LightSample;
    o.ok = false;
    var q: vec3<f32>;
    var normal: vec3<f32>;
    var area: f32;
    var material: u32;
    var textured = false;
    var uv = vec2<f32>(0.0);
    var vis = 1.0;
    if (HAS_TRIANGLES && (!HAS_SPHERES || prim < U.num_triangles)) {
        let t = triangles[prim];
        let s = sqrt(u1);
        let b1 = 1.0 - s;
        let b2 = u2 * s;
        q = t.v0 * b1 + t.v1 * b2 + t.v2 * (1.0 - b1 - b2);
        let g = cross(t.v1 - t.v0, t.v2 - t.v0);
        let len = sqrt(dot(g, g));
        normal = g / len;
        area = 0.5 * len;
        material = t.material;
        // The emission texture at the sampled point, as a BSDF ray that
        // hits it reads it (barycentrics (b2, 1 - b1 - b2) of corners 1, 2).
        if (HAS_EMISSION_MAPS && (t.flags & TRI_FLAG_UV) != 0u) {
            textured = true;
            uv = surface_uv(prim, b2, 1.0 - b1 - b2);
        }
        // An alpha-tested emitter sends what a BSDF ray towards q finds
        // there in expectation (`Scene::alpha_visibility`).
        if (HAS_ALPHA_CUTOUT) {
            vis = alpha_visibility(t, prim, b2, 1.0 - b1 - b2);
        }
    } else {
        let sp = spheres[prim - U.num_triangles];
        let z = 1.0 - 2.0 * u1;
        let r = sqrt(max(1.0 - z * z, 0.0));
        let phi = 2.0 * PI * u2;
        normal = vec3<f32>(r * cos(phi), r * sin(phi), z);
        q = sp.center + sp.radius * normal;
        area = 4.0 * PI * sp.radius * sp.radius;
        material = sp.material;
    }
    let to = q - p;
    let dist2 = dot(to, to);
    let cos_l = -dot(normal, to) / sqrt(dist2);
    if (!(cos_l > 0.0) || !(area > 0.0)) {
        return o;
    }
    o.q = q;
    o.le = emission_at(material, textured, uv) * vis;
    o.pdf = dist2 / (cos_l * area);
    o.delta = false;
    o.aim = TARGET_PRIM;
    o.ok = true;
    return o;
}

/// The emitter of row `row` (chosen with probability `prob`) sampled for
/// shading point `p`.
fn sample_emitter(row: u32, prob: f32, p: vec3<f32>, u1: f32, u2: f32) -> LightSample {
    var o: LightSample;
    o.ok = false;
    let light = lights[row];
    if (HAS_POINT_LIGHTS && light.kind == LIGHT_POINT) {
        let to = light.position - p;
        let dist2 = dot(to, to);
        o.q = light.position;
        o.le = light.emission / dist2;
        o.pdf = prob;
        o.delta = true;
        o.aim = TARGET_POINT;
        o.ok = true;
    } else if (HAS_AREA_LIGHTS && light.kind == LIGHT_AREA) {
        let q = light.position + u1 * light.edge_u + u2 * light.edge_v;
        let to = q - p;
        let dist2 = dot(to, to);
        let cos_l = -dot(light.normal, to) / sqrt(dist2);
        if (cos_l > 0.0) {
            o.q = q;
            o.le = light.emission;
            o.pdf = prob * dist2 / (cos_l * light.area);
            o.delta = false;
            o.aim = TARGET_AREA;
            o.ok = true;
        }
    } else if (HAS_EMISSION && light.kind == LIGHT_PRIM) {
        o = sample_prim(light.prim, p, u1, u2);
        o.pdf = prob * o.pdf;
    }
    return o;
}

/// `PathTracer::next_event` at a diffuse/glossy surface: one emitter chosen
/// by power, plus the environment. Draws five numbers whether it uses them
/// or not; adds one to `rays` per shadow ray.
fn next_event(s: Surface, m: GpuMaterial, wo: vec3<f32>, rng: ptr<function, Rng>, rays: ptr<function, u32>) -> vec3<f32> {
    let n = s.n_s;
    var l = vec3<f32>(0.0);
    let u_pick = next_1d(rng);
    let u = next_2d(rng);
    let e = next_2d(rng);
    let pick = pick_emitter(u_pick);
    var traced = false;
    if (pick.ok) {
        let ls = sample_emitter(pick.row, pick.prob, s.p, u.x, u.y);
        if (ls.ok) {
            let to = ls.q - s.p;
            let dist = sqrt(dot(to, to));
            let wi = to / dist;
            var w = 1.0;
            if (!ls.delta) {
                w = power_heuristic(ls.pdf, bsdf_pdf(m, s, wo, wi));
            }
            // On a side the BSDF scatters from, by both normals, as BSDF
            // samples must be (`bsdf::lit_cosine`).
            let c = bsdf_lit_cosine(m, s, wi);
            if (c > 0.0 && w > 0.0 && abs(dot(s.n_g, to)) > s.p_err) {
                *rays += 1u;
                traced = true;
                if (!shadowed(s, ls.q, ls.aim, pick.row)) {
                    let f = bsdf_eval(m, s, wo, wi) * bsdf_radiance_scale(m, s, wi);
                    l += f * ls.le * (c * w / ls.pdf);
                }
            }
        }
    }
    if (!traced) {
        loop_iterations += LOCKSTEP * LOOPS_OCCLUDED;
    }
    if (HAS_ENVIRONMENT_MAP && has_environment_map()) {
        // The map's own distribution (`EnvironmentMap::sample`).
        let es = environment_sample(e.x, e.y);
        var env_traced = false;
        if (es.ok) {
            let c = bsdf_lit_cosine(m, s, es.dir);
            if (c > 0.0) {
                let w = power_heuristic(es.pdf, bsdf_pdf(m, s, wo, es.dir));
                *rays += 1u;
                env_traced = true;
                if (!blocked(s, es.dir)) {
                    let f = bsdf_eval(m, s, wo, es.dir) * bsdf_radiance_scale(m, s, es.dir);
                    l += f * es.le * (c * w / es.pdf);
                }
            }
        }
        if (!env_traced) {
            loop_iterations += LOCKSTEP * LOOPS_OCCLUDED;
        }
    } else if (HAS_ENVIRONMENT || HAS_ENVIRONMENT_MAP) {
        // Loop rule: a map kernel without a map skips the map's two
        // search loops.
        if (HAS_ENVIRONMENT_MAP) {
            loop_iterations += LOCKSTEP * 2u;
        }
        let env = U.background;
        var env_traced = false;
        if (HAS_ENVIRONMENT && any(env != vec3<f32>(0.0))) {
            let wi = cosine_sample(n, e.x, e.y);
            let c = dot(n, wi);
            let pdf_l = c * INV_PI;
            if (pdf_l > 0.0 && dot(wi, s.n_g) > 0.0) {
                let w = power_heuristic(pdf_l, bsdf_pdf(m, s, wo, wi));
                *rays += 1u;
                env_traced = true;
                if (!blocked(s, wi)) {
                    l += bsdf_eval(m, s, wo, wi) * env * (c * w / pdf_l);
                }
            }
        }
        if (!env_traced) {
            loop_iterations += LOCKSTEP * LOOPS_OCCLUDED;
        }
    }
    return l;
}

/// One camera sample of the path integrator (`PathTracer::trace`):
/// radiance in xyz, rays traced in w.
fn path_sample(x: u32, y: u32, sample: u32) -> vec4<f32> {
    var rng = sample_stream(x, y, sample);
    var o = U.eye;
    var d = jittered_camera_direction(x, y, &rng);
    var l = vec3<f32>(0.0);
    var beta = vec3<f32>(1.0);
    // Product of (η_t/η_i)² over the refractions so far (`RR_START`).
    var eta_scale = 1.0;
    var rays = 1u;
    // The previous vertex's BSDF density and shading normal; `has_prev`
    // false after the camera or a delta vertex (emission counts in full).
    var has_prev = false;
    var prev_pdf = 0.0;
    var prev_n = vec3<f32>(0.0);
    // `max_depth` scattering vertices; the ray leaving the last one still
    // collects emission.
    // `depth <= max_depth`, as the CPU's inclusive range (any max_depth the
    // scene format allows; Russian roulette ends long paths).
    loop_iterations += LOCKSTEP * (1u + LOOPS_VERTEX); // the exit iteration runs the body (no lane)
    for (var depth = 0u; depth <= U.max_depth; depth += 1u) {
        loop_iterations += LOCKSTEP;
        let hit = trace_closest(o, d, F32_MAX);
        let lh = area_light_hit(o, d, hit.t, NO_HIT);
        if (lh.index != NO_HIT) {
            // From behind, an area light is a black panel: the path ends.
            if (lh.front) {
                let light = lights[lh.index];
                var w = 1.0;
                if (has_prev) {
                    let cos_l = -dot(d, light.normal);
                    let pdf_l = light.prob * lh.t * lh.t / (cos_l * light.area);
                    w = power_heuristic(prev_pdf, pdf_l);
                }
                l += beta * light.emission * w;
            }
            loop_iterations += LOCKSTEP * LOOPS_NEXT_EVENT;
            break;
        }
        if (hit.prim == NO_HIT) {
            if (HAS_ENVIRONMENT_MAP && has_environment_map()) {
                let le = environment_radiance(d);
                if (any(le != vec3<f32>(0.0))) {
                    var w = 1.0;
                    if (has_prev) {
                        w = power_heuristic(prev_pdf, environment_pdf(d));
                    }
                    l += beta * le * w;
                }
            } else if (HAS_ENVIRONMENT) {
                var w = 1.0;
                if (has_prev) {
                    w = power_heuristic(prev_pdf, max(dot(prev_n, d), 0.0) * INV_PI);
                }
                l += beta * U.background * w;
            }
            loop_iterations += LOCKSTEP * LOOPS_NEXT_EVENT;
            break;
        }
        let s = surface_at(o, d, hit);
        if (HAS_EMISSION) {
            let e = emission_at(s.material, s.textured, s.uv);
            if (any(e != vec3<f32>(0.0)) && s.front) {
                var w = 1.0;
                if (has_prev) {
                    w = power_heuristic(prev_pdf, prim_pdf(hit.prim, d, s.n_g, hit.t));
                }
                l += beta * e * w;
            }
        }
        if (depth == U.max_depth) {
            loop_iterations += LOCKSTEP * LOOPS_NEXT_EVENT;
            break;
        }
        let m = plausible(material_at(s));
        let wo = -d;
        if (!bsdf_is_delta(m)) {
            l += beta * next_event(s, m, wo, &rng, &rays);
        } else {
            loop_iterations += LOCKSTEP * LOOPS_NEXT_EVENT;
        }
        let bs = bsdf_sample(m, s, wo, &rng);
        if (!bs.ok) {
            break;
        }
        // Radiance scales by (η_i/η_t)² across a refraction.
        let transmission = (bs.flags & BSDF_TRANSMISSION) != 0u;
        if (transmission) {
            beta *= bs.weight * (bs.eta * bs.eta);
            eta_scale = eta_scale / (bs.eta * bs.eta);
        } else {
            beta *= bs.weight;
        }
        has_prev = (bs.flags & BSDF_DELTA) == 0u;
        prev_pdf = bs.pdf;
        prev_n = s.n_s;
        o = offset_ray(s.p, select(s.n_g, -s.n_g, transmission), s.p_err);
        d = bs.wi;
        rays += 1u;
        // pbrt-v4's roulette (`path::RR_START`): only while the η-scaled
        // throughput is below 1, surviving with that probability; the number
        // is drawn either way.
        if (depth + 1u >= RR_START) {
            let u = next_1d(&rng);
            let rb = beta * eta_scale;
            let q = max(rb.x, max(rb.y, rb.z));
            if (q < 1.0) {
                if (u >= q) {
                    break;
                }
                beta = beta / q;
            }
        }
    }
    return vec4<f32>(l, f32(rays));
}
