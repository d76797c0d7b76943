// environment.wgsl — the environment map, twin of
// src/scene/environment.rs (mapping, piecewise-constant lookup, the 2-D
// sampling distribution; same operations in the same order, `atan2`,
// `acos`, `sin`, `cos` the driver's). Composed for kernels with
// HAS_ENVIRONMENT_MAP (environment_none.wgsl otherwise).

/// Texel (x, y) at y · env_width + x: radiance in xyz, the row's inclusive
/// conditional CDF at x in w; then env_height rows with the marginal CDF
/// in x (`arrays::environment_rows`).
@group(0) @binding(14) var<storage, read> environment: array<vec4<f32>>;

struct EnvTexel {
    col: u32,
    row: u32,
    sin_theta: f32,
}

/// `EnvironmentMap::texel_of`: the texel of unit world direction `d`.
fn env_texel_of(d: vec3<f32>) -> EnvTexel {
    let c = U.env_cos;
    let s = U.env_sin;
    let m = vec3<f32>(d.x * c - d.z * s, d.y, d.x * s + d.z * c);
    let y = clamp(m.y, -1.0, 1.0);
    let u = 0.5 + atan2(m.x, -m.z) * (0.5 / PI);
    let v = acos(y) * (1.0 / PI);
    var t: EnvTexel;
    t.col = min(u32(u * f32(U.env_width)), U.env_width - 1u);
    t.row = min(u32(v * f32(U.env_height)), U.env_height - 1u);
    // sin θ from the other two components (accurate near the poles).
    t.sin_theta = sqrt(m.x * m.x + m.z * m.z);
    return t;
}

/// True when the scene has a map (a kernel with HAS_ENVIRONMENT_MAP, the
/// all-features one, may render a scene without: env_width is 0 there,
/// and the constant background applies, as `Scene::environment` None on
/// the CPU).
fn has_environment_map() -> bool {
    return U.env_width != 0u && U.env_height != 0u;
}

/// Radiance arriving from unit direction `d` from outside the scene.
fn environment_radiance(d: vec3<f32>) -> vec3<f32> {
    if (!has_environment_map()) {
        return U.background;
    }
    let t = env_texel_of(d);
    return environment[t.row * U.env_width + t.col].xyz;
}

/// Step `i` of the marginal CDF.
/// (A branch, not `select`: `select` evaluates both sides, and the load at
/// `i - 1` would be out of bounds for i = 0.)
fn env_marginal_step(i: u32) -> f32 {
    let base = U.env_width * U.env_height;
    var lo = 0.0;
    if (i > 0u) {
        lo = environment[base + i - 1u].x;
    }
    return environment[base + i].x - lo;
}

/// Step `x` of row `y`'s conditional CDF.
fn env_conditional_step(y: u32, x: u32) -> f32 {
    let base = y * U.env_width;
    var lo = 0.0;
    if (x > 0u) {
        lo = environment[base + x - 1u].w;
    }
    return environment[base + x].w - lo;
}

/// `EnvironmentMap::texel_pdf`.
fn env_texel_pdf(t: EnvTexel) -> f32 {
    let p = env_marginal_step(t.row) * env_conditional_step(t.row, t.col);
    if (p <= 0.0 || t.sin_theta <= 0.0) {
        return 0.0;
    }
    return p * (f32(U.env_width) * f32(U.env_height)) / (2.0 * PI * PI * t.sin_theta);
}

/// Next events' solid-angle density of direction `d`.
fn environment_pdf(d: vec3<f32>) -> f32 {
    if (!has_environment_map()) {
        return 0.0;
    }
    return env_texel_pdf(env_texel_of(d));
}

struct EnvPick {
    index: u32,
    offset: f32,
    ok: bool,
}

/// The CDF value at entry `i` of the marginal (`marginal`) or of row
/// `row`'s conditional CDF.
fn env_cdf(marginal: bool, row: u32, i: u32) -> f32 {
    if (marginal) {
        return environment[U.env_width * U.env_height + i].x;
    }
    return environment[row * U.env_width + i].w;
}

/// `environment::pick`: the entry for uniform `u` (the first whose CDF
/// exceeds `u` times the last) and `u` remapped inside it. Charges its
/// search loop.
fn env_pick(marginal: bool, row: u32, n: u32, u: f32) -> EnvPick {
    var o: EnvPick;
    o.ok = false;
    loop_iterations += LOCKSTEP; // the search loop's exit iteration
    let last = env_cdf(marginal, row, n - 1u);
    if (last <= 0.0) {
        return o;
    }
    let x = u * last;
    var lo = 0u;
    var hi = n;
    while (lo < hi) {
        loop_iterations += LOCKSTEP;
        let mid = lo + (hi - lo) / 2u;
        if (env_cdf(marginal, row, mid) <= x) {
            lo = mid + 1u;
        } else {
            hi = mid;
        }
    }
    let i = min(lo, n - 1u);
    var below = 0.0;
    if (i > 0u) {
        below = env_cdf(marginal, row, i - 1u);
    }
    let p = env_cdf(marginal, row, i) - below;
    if (p <= 0.0) {
        return o;
    }
    o.index = i;
    o.offset = clamp((x - below) / p, 0.0, ONE_MINUS_EPSILON);
    o.ok = true;
    return o;
}

struct EnvSample {
    dir: vec3<f32>,
    le: vec3<f32>,
    pdf: f32,
    ok: bool,
}

/// `EnvironmentMap::sample`: a direction drawn in proportion to radiance ×
/// sin θ, its radiance and density. Charges both search loops.
fn environment_sample(u1: f32, u2: f32) -> EnvSample {
    var o: EnvSample;
    o.ok = false;
    if (!has_environment_map()) {
        loop_iterations += LOCKSTEP * 2u; // both search loops' exit iterations
        return o;
    }
    let yp = env_pick(true, 0u, U.env_height, u1);
    if (!yp.ok) {
        loop_iterations += LOCKSTEP; // the column search's exit iteration
        return o;
    }
    let xp = env_pick(false, yp.index, U.env_width, u2);
    if (!xp.ok) {
        return o;
    }
    let u = (f32(xp.index) + xp.offset) / f32(U.env_width);
    let v = (f32(yp.index) + yp.offset) / f32(U.env_height);
    let theta = v * PI;
    let phi = (u - 0.5) * (2.0 * PI);
    let sin_t = sin(theta);
    let cos_t = cos(theta);
    let m = vec3<f32>(sin_t * sin(phi), cos_t, -sin_t * cos(phi));
    let c = U.env_cos;
    let s = U.env_sin;
    let d = vec3<f32>(m.x * c + m.z * s, m.y, -m.x * s + m.z * c);
    let t = env_texel_of(d);
    o.pdf = env_texel_pdf(t);
    o.dir = d;
    o.le = environment[t.row * U.env_width + t.col].xyz;
    o.ok = o.pdf > 0.0;
    return o;
}
