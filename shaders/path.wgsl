// path.wgsl — the path integrator, twin of src/cpu/path.rs
// (docs/transport.md, "Path tracing"): the same estimator with the same
// random numbers drawn in the same order, next events chosen from the same
// emitter table (`cpu::LightSampler`'s rows, uploaded into `lights` after
// the scene's lights), multiple importance sampling with the power
// heuristic, Russian roulette from vertex RR_START. Composed only into
// kernels with HAS_PATH (path_none.wgsl otherwise).
//
// Operations are written in the order the Rust code evaluates them
// (glam's `normalize` is `v * (1 / length)`, its orthonormal basis is
// Duff et al.'s), so the two backends round alike; `cos`, `sin` and `pow`
// are the driver's and may differ from the C library's in the last bits.
//
// No `return` inside a loop here (see `trace_any` on llvmpipe).

/// Average of the three channels (`path::weight`).
fn channel_mean(c: vec3<f32>) -> f32 {
    return (c.x + c.y + c.z) / 3.0;
}

/// glam's `normalize`: `v * (1 / |v|)`.
fn normalize_glam(v: vec3<f32>) -> vec3<f32> {
    return v * (1.0 / sqrt(dot(v, v)));
}

/// glam's `normalize_or_zero`.
fn normalize_or_zero(v: vec3<f32>) -> vec3<f32> {
    let rcp = 1.0 / sqrt(dot(v, v));
    if (rcp > 0.0 && rcp <= F32_MAX) {
        return v * rcp;
    }
    return vec3<f32>(0.0);
}

struct Basis {
    t: vec3<f32>,
    b: vec3<f32>,
}

/// glam's `any_orthonormal_pair` (Duff et al. 2017) for unit `n`, with
/// `f32::signum`'s sign (-1 for -0.0: the sign bit).
fn orthonormal_pair(n: vec3<f32>) -> Basis {
    let sign = select(1.0, -1.0, (bitcast<u32>(n.z) >> 31u) != 0u);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    var o: Basis;
    o.t = vec3<f32>(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
    o.b = vec3<f32>(b, sign + n.y * n.y * a, -n.y);
    return o;
}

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

/// `path::cosine_sample`: a unit vector about `n`, density cos θ / π.
fn cosine_sample(n: vec3<f32>, u1: f32, u2: f32) -> vec3<f32> {
    let r = sqrt(u1);
    let phi = 2.0 * PI * u2;
    let tb = orthonormal_pair(n);
    let z = sqrt(max(1.0 - u1, 0.0));
    return normalize_glam(tb.t * (r * cos(phi)) + tb.b * (r * sin(phi)) + n * z);
}

/// `path::plausible`: a glossy material whose albedo + specular exceeds 1
/// divided by its largest channel sum (no surface reflects more than it
/// receives).
fn plausible(m_in: GpuMaterial) -> GpuMaterial {
    var m = m_in;
    if (HAS_GLOSSY && m.kind == MAT_GLOSSY) {
        let t = m.color + m.specular;
        let s = max(t.x, max(t.y, t.z));
        if (s > 1.0) {
            m.color = m.color / s;
            m.specular = m.specular / s;
        }
    }
    return m;
}

/// `path::lobe_split`: the probabilities of sampling the diffuse and the
/// Blinn-Phong lobe; `ok` false when the material reflects nothing (or is
/// not diffuse or glossy).
struct Lobes {
    p_d: f32,
    p_s: f32,
    exponent: f32,
    ok: bool,
}

fn lobe_split(m: GpuMaterial) -> Lobes {
    var o: Lobes;
    o.ok = false;
    if (m.kind == MAT_DIFFUSE) {
        o.ok = channel_mean(m.color) > 0.0;
        o.p_d = 1.0;
    } else if (HAS_GLOSSY && m.kind == MAT_GLOSSY) {
        let d = channel_mean(m.color);
        let s = channel_mean(m.specular);
        if (d + s > 0.0) {
            o.ok = true;
            o.p_d = d / (d + s);
            o.p_s = s / (d + s);
            o.exponent = m.param;
        }
    }
    return o;
}

/// `path::bsdf_pdf`: the solid-angle density of sampling `wi`.
fn bsdf_pdf(m: GpuMaterial, n: vec3<f32>, wo: vec3<f32>, wi: vec3<f32>) -> f32 {
    let lobes = lobe_split(m);
    if (!lobes.ok) {
        return 0.0;
    }
    let c = dot(n, wi);
    if (c <= 0.0) {
        return 0.0;
    }
    var pdf = lobes.p_d * c * INV_PI;
    if (lobes.p_s > 0.0) {
        let h = normalize_or_zero(wi + wo);
        let cos_h = dot(n, h);
        let wo_h = dot(wo, h);
        if (cos_h > 0.0 && wo_h > 0.0) {
            pdf += lobes.p_s * (lobes.exponent + 1.0) / (2.0 * PI) * pow(cos_h, lobes.exponent) / (4.0 * wo_h);
        }
    }
    return pdf;
}

struct Sampled {
    dir: vec3<f32>,
    ok: bool,
}

/// `path::bsdf_sample`: a direction from the material's density.
fn bsdf_sample(m: GpuMaterial, n: vec3<f32>, wo: vec3<f32>, u0: f32, u1: f32, u2: f32) -> Sampled {
    var o: Sampled;
    o.ok = false;
    let lobes = lobe_split(m);
    if (!lobes.ok) {
        return o;
    }
    if (u0 < lobes.p_d) {
        o.dir = cosine_sample(n, u1, u2);
        o.ok = true;
        return o;
    }
    // Blinn-Phong half vector: cos θ_h = u1^(1/(n+1)).
    let cos_h = pow(u1, 1.0 / (lobes.exponent + 1.0));
    let sin_h = sqrt(max(1.0 - cos_h * cos_h, 0.0));
    let phi = 2.0 * PI * u2;
    let tb = orthonormal_pair(n);
    let h = normalize_glam(tb.t * (sin_h * cos(phi)) + tb.b * (sin_h * sin(phi)) + n * cos_h);
    let wi = 2.0 * dot(wo, h) * h - wo;
    o.dir = wi;
    o.ok = dot(n, wi) > 0.0;
    return o;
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

/// `PathTracer::occluded`: geometry or the front of an area light within
/// `dist` of the surface point along `wi`. Traces one shadow ray.
fn occluded(s: Surface, wi: vec3<f32>, dist: f32) -> bool {
    let n_off = select(-s.n_g, s.n_g, dot(s.n_g, wi) >= 0.0);
    let o = offset_ray(s.p, n_off, s.p_err);
    if (trace_any(o, wi, dist)) {
        loop_iterations += LOCKSTEP * LOOPS_LIGHT_HIT;
        return true;
    }
    return area_light_hit(o, wi, dist).index != NO_HIT;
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
    shorten: f32,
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
    o.le = materials[material].emission;
    o.pdf = dist2 / (cos_l * area);
    o.delta = false;
    o.shorten = 1.0 - AREA_SHADOW_SHORTEN;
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
        o.shorten = 1.0;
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
            o.shorten = 1.0 - AREA_SHADOW_SHORTEN;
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
            let c = dot(n, wi);
            var w = 1.0;
            if (!ls.delta) {
                w = power_heuristic(ls.pdf, bsdf_pdf(m, n, wo, wi));
            }
            // Above the geometric surface too, as BSDF samples must be.
            if (c > 0.0 && w > 0.0 && dot(wi, s.n_g) > 0.0 && abs(dot(s.n_g, to)) > s.p_err) {
                *rays += 1u;
                traced = true;
                if (!occluded(s, wi, dist * ls.shorten)) {
                    let f = brdf(m, n, wo, wi);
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
            let c = dot(n, es.dir);
            if (c > 0.0 && dot(es.dir, s.n_g) > 0.0) {
                let w = power_heuristic(es.pdf, bsdf_pdf(m, n, wo, es.dir));
                *rays += 1u;
                env_traced = true;
                if (!occluded(s, es.dir, F32_MAX)) {
                    l += brdf(m, n, wo, es.dir) * es.le * (c * w / es.pdf);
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
                let w = power_heuristic(pdf_l, bsdf_pdf(m, n, wo, wi));
                *rays += 1u;
                env_traced = true;
                if (!occluded(s, wi, F32_MAX)) {
                    l += brdf(m, n, wo, wi) * env * (c * w / pdf_l);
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
        let lh = area_light_hit(o, d, hit.t);
        if (lh.index != NO_HIT) {
            let light = lights[lh.index];
            var w = 1.0;
            if (has_prev) {
                let cos_l = -dot(d, light.normal);
                let pdf_l = light.prob * lh.t * lh.t / (cos_l * light.area);
                w = power_heuristic(prev_pdf, pdf_l);
            }
            l += beta * light.emission * w;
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
            let e = materials[s.material].emission;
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
        let n = s.n_s;
        if ((HAS_DIFFUSE && m.kind == MAT_DIFFUSE) || (HAS_GLOSSY && m.kind == MAT_GLOSSY)) {
            let wo = -d;
            l += beta * next_event(s, m, wo, &rng, &rays);
            let u0 = next_1d(&rng);
            let u12 = next_2d(&rng);
            let bs = bsdf_sample(m, n, wo, u0, u12.x, u12.y);
            if (!bs.ok) {
                break;
            }
            let wi = bs.dir;
            let pdf = bsdf_pdf(m, n, wo, wi);
            if (!(pdf > 0.0) || dot(wi, s.n_g) <= 0.0) {
                break;
            }
            beta *= brdf(m, n, wo, wi) * (dot(n, wi) / pdf);
            has_prev = true;
            prev_pdf = pdf;
            prev_n = n;
            o = offset_ray(s.p, s.n_g, s.p_err);
            d = wi;
        } else {
            loop_iterations += LOCKSTEP * LOOPS_NEXT_EVENT;
            let cos_i = clamp(-dot(d, n), 0.0, 1.0);
            if ((HAS_METAL && m.kind == MAT_METAL) || (HAS_MIRROR && m.kind == MAT_MIRROR)) {
                beta *= select(m.color, schlick(m.color, cos_i), m.kind == MAT_METAL);
                let r = reflect_dir(d, n);
                if (dot(r, s.n_g) <= 0.0) {
                    break;
                }
                has_prev = false;
                o = offset_ray(s.p, s.n_g, s.p_err);
                d = r;
            } else if (HAS_GLASS && m.kind == MAT_GLASS) {
                has_prev = false;
                // `cpu::glass_scatter`.
                let eta = select(m.param, 1.0 / m.param, s.front);
                let sin2_t = eta * eta * (1.0 - cos_i * cos_i);
                var refracted = false;
                var absorbed = false;
                if (sin2_t < 1.0) {
                    let cos_t = sqrt(1.0 - sin2_t);
                    let f = fresnel_dielectric(cos_i, cos_t, eta);
                    if (next_1d(&rng) >= f) {
                        let t = eta * d + (eta * cos_i - cos_t) * n;
                        if (dot(t, s.n_g) >= 0.0) {
                            absorbed = true;
                        } else {
                            refracted = true;
                            // Radiance scales by (η_i/η_t)² across the
                            // interface.
                            beta *= m.color * (eta * eta);
                            o = offset_ray(s.p, -s.n_g, s.p_err);
                            d = normalize_glam(t);
                        }
                    }
                }
                if (!refracted && !absorbed) {
                    let r = reflect_dir(d, n);
                    if (dot(r, s.n_g) <= 0.0) {
                        absorbed = true;
                    } else {
                        o = offset_ray(s.p, s.n_g, s.p_err);
                        d = r;
                    }
                }
                if (absorbed) {
                    break;
                }
            } else {
                break;
            }
        }
        rays += 1u;
        if (depth + 1u >= RR_START) {
            let q = min(max(beta.x, max(beta.y, beta.z)), 0.95);
            if (next_1d(&rng) >= q) {
                break;
            }
            beta = beta / q;
        }
    }
    return vec4<f32>(l, f32(rays));
}
