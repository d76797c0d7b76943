// common.wgsl — GPU data layout, bindings and shared helpers.
//
// Every struct here has a `#[repr(C)]` twin with the SAME name and field
// names in `src/gpu/layout.rs`; a unit test checks sizes and offsets with
// naga. Rows are packed `vec3 + scalar` so each row is exactly 16 bytes.
//
// The composer (`src/gpu/shader.rs`) prepends a generated prelude defining
// every constant Rust and WGSL share, from its one Rust definition
// (`shader::shared_constants`: `KD_STACK_SIZE`, the workgroup size, the
// material and light kinds, the k-d node bit layout, `NO_NORMALS`,
// `MIN_DIR_COMPONENT`, `SLAB_WIDEN`/`SLAB_SHRINK`, `HIT_ERROR_SCALE`,
// `SHADOW_END_SCALE`, `MAX_GLASS_LAYERS`, `F32_MAX`, the feature flags
// and the loop charges) before this file.
//
// Every loop in every kernel follows THE LOOP RULE (at `loop_iterations` in
// kdtree.wgsl; src/gpu/loops.rs): llvmpipe silently cuts loops short past a
// shared iteration limit, and a loop that is not charged can return a wrong
// image with no error.

/// One flattened k-d node (see `KdNode` in src/kdtree/mod.rs).
/// `flags` bits 0-1: split axis, or 3 for a leaf; bits 2-31: above-child
/// index (interior) or primitive count (leaf). `data`: split f32 bits
/// (interior) or first entry in `prim_indices` (leaf). Below child = node + 1.
struct KdNode {
    data: u32,
    flags: u32,
}

/// A triangle: vertex positions, material index, and the index into
/// `normals` of its per-vertex shading normals (`NO_NORMALS` when flat).
struct GpuTriangle {
    v0: vec3<f32>,
    material: u32,
    v1: vec3<f32>,
    normals: u32,
    v2: vec3<f32>,
    flags: u32,
}

/// Per-vertex shading normals of one smooth triangle.
struct GpuNormals {
    n0: vec3<f32>,
    /// 1: the next row holds the tangent frames (`GpuNormals`, layout.rs).
    tangent_row: u32,
    n1: vec3<f32>,
    pad1: u32,
    n2: vec3<f32>,
    pad2: u32,
}

struct GpuSphere {
    center: vec3<f32>,
    radius: f32,
    material: u32,
    /// 1 + the sphere's row in the emitter table, or 0 (TRI_EMITTER_SHIFT).
    emitter: u32,
    pad1: u32,
    pad2: u32,
}

/// `kind` is one of the MAT_* constants. `color` is albedo (diffuse,
/// glossy), reflectance (metal, mirror) or tint (glass); `param` is the
/// Blinn-Phong exponent (glossy) or the index of refraction (glass);
/// `alpha` the GGX α of a rough metal, mirror or glass (0: smooth).
struct GpuMaterial {
    color: vec3<f32>,
    kind: u32,
    specular: vec3<f32>,
    param: f32,
    /// Emitted radiance (path kernels read it).
    emission: vec3<f32>,
    alpha: f32,
    /// The alpha test (`scene::Alpha`, alpha.wgsl): ALPHA_* mode, the MASK
    /// cutoff, the factor of the base-colour texture's alpha.
    alpha_mode: u32,
    alpha_cutoff: f32,
    alpha_factor: f32,
    alpha_pad: u32,
}

/// `kind` is LIGHT_POINT or LIGHT_AREA. Point: `position`, `emission` =
/// intensity. Area: `position` = corner, edges, `emission` = radiance, and
/// the frame the reference renderer computes (`scene::AreaFrame`): `normal`
/// = (edge_u × edge_v) / area, `area` = |edge_u × edge_v|, and the hit
/// test's coordinates s = dot(q - corner, axis_u) / den_u, t likewise.
struct GpuLight {
    position: vec3<f32>,
    kind: u32,
    edge_u: vec3<f32>,
    area: f32,
    edge_v: vec3<f32>,
    den_u: f32,
    emission: vec3<f32>,
    den_v: f32,
    normal: vec3<f32>,
    /// Path kernels: the probability of choosing this row for a next
    /// event, the inclusive CDF at it, and a LIGHT_PRIM row's primitive.
    prob: f32,
    axis_u: vec3<f32>,
    cdf: f32,
    axis_v: vec3<f32>,
    prim: u32,
}

/// Per-submission constants (rewritten before every dispatch).
struct Uniforms {
    eye: vec3<f32>,
    tan_half_w: f32,
    forward: vec3<f32>,
    tan_half_h: f32,
    right: vec3<f32>,
    width: u32,
    up: vec3<f32>,
    height: u32,
    background: vec3<f32>,
    /// `--clamp`: the largest channel sum one camera sample may add (the
    /// sample is scaled down to it); 0: off (`render::clamp_sample`).
    sample_clamp: f32,
    bounds_min: vec3<f32>,
    sample_offset: u32,
    bounds_max: vec3<f32>,
    samples_in_pass: u32,
    max_depth: u32,
    seed: u32,
    light_samples: u32,
    shadows_through_glass: u32,
    num_triangles: u32,
    num_spheres: u32,
    num_lights: u32,
    /// Rows of the emitter table in `lights` (path kernels): the scene's
    /// lights, then one LIGHT_PRIM row per emissive primitive.
    num_emitters: u32,
    tile_x: u32,
    tile_y: u32,
    tile_w: u32,
    tile_h: u32,
    row_stride: u32,
    /// Loop iterations each invocation may charge before its output is
    /// flagged (u32 max = no limit; `loops::lane_budget`).
    loop_budget: u32,
    /// The accumulation buffer holds image rows `accum_y0 .. accum_y0 +
    /// accum_rows`, its status element after them (an image larger than
    /// one storage binding renders band by band).
    accum_y0: u32,
    accum_rows: u32,
    /// The ray kernel (rays.wgsl): rays `ray_first .. ray_first +
    /// ray_count` in this dispatch, `rays_per_invocation` per invocation.
    ray_first: u32,
    ray_count: u32,
    rays_per_invocation: u32,
    /// Written by each dispatch's last workgroup to its status word (never
    /// 0, the sentinel the host clears it to: status.wgsl).
    status_token: u32,
    /// The environment map's size (0 × 0: none) and the cos, sin of its
    /// rotation about +Y (environment.wgsl).
    env_width: u32,
    env_height: u32,
    env_cos: f32,
    env_sin: f32,
    /// The pass's 8×8 blocks of the tile: (block_x0 + i·block_step_x,
    /// block_y0 + j·block_step_y), j = (r·row_stride) % pass_rows for
    /// workgroup (i, r) (main.wgsl `render`).
    block_x0: u32,
    block_y0: u32,
    block_step_x: u32,
    block_step_y: u32,
    pass_rows: u32,
    /// Slice z of a dispatch: samples sample_offset + z·samples_in_pass up
    /// to sample_end, into the accumulation copy at word z·accum_copy_words.
    sample_end: u32,
    accum_copy_words: u32,
    /// The first status word, after every copy's pixels.
    accum_status: u32,
}

@group(0) @binding(0) var<uniform> U: Uniforms;
/// The nodes as `vec2<u32>` (data, flags) rather than `array<KdNode>`, read
/// through `load_node`: llvmpipe turns every load of a per-lane address into
/// a scalar loop over the SIMD lanes, one loop per load instruction, and a
/// struct load is one instruction per member while a vector is one.
@group(0) @binding(1) var<storage, read> nodes: array<vec2<u32>>;
@group(0) @binding(2) var<storage, read> prim_indices: array<u32>;
@group(0) @binding(3) var<storage, read> triangles: array<GpuTriangle>;
@group(0) @binding(4) var<storage, read> normals: array<GpuNormals>;
@group(0) @binding(5) var<storage, read> spheres: array<GpuSphere>;
@group(0) @binding(6) var<storage, read> materials: array<GpuMaterial>;
@group(0) @binding(7) var<storage, read> lights: array<GpuLight>;
/// ACCUM_WORDS u32 per pixel (src/accum.rs): the exact fixed-point sums of
/// its samples' radiance (R, G, B, four limbs each, accum.wgsl), then the
/// rays traced for it; one such copy of the tile per dispatch slice
/// (`U.accum_copy_words` apart, summed on the host). Three status words
/// after the last copy (at `U.accum_status`): ACCUM_STATUS_BUDGET != 0 when
/// some invocation exceeded `U.loop_budget`, ACCUM_STATUS_OVERFLOW != 0
/// when a sample could not be summed exactly, ACCUM_STATUS_DONE the token
/// of the last dispatch that ran (status.wgsl).
@group(0) @binding(8) var<storage, read_write> accum: array<u32>;

const PI: f32 = 3.14159265358979323846;
const INV_PI: f32 = 0.318309886183790671538;

/// Reciprocal with tiny components clamped to ±MIN_DIR_COMPONENT first (sign
/// kept; +0 and -0 both go to +), so the result is always finite. Twin of
/// `math::safe_inverse`: the sign test reads the bit pattern, as
/// `is_sign_negative() && c != 0.0` does.
fn safe_inverse(d: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(1.0 / clamp_component(d.x), 1.0 / clamp_component(d.y), 1.0 / clamp_component(d.z));
}

fn clamp_component(c: f32) -> f32 {
    if (abs(c) < MIN_DIR_COMPONENT) {
        let negative = (bitcast<u32>(c) & 0x80000000u) != 0u && c != 0.0;
        return select(MIN_DIR_COMPONENT, -MIN_DIR_COMPONENT, negative);
    }
    return c;
}


/// As `math::offset_ray_origin`: move `p` by the hit point's error bound
/// `err` along the unit normal `n` (the side the new ray leaves from).
fn offset_ray(p: vec3<f32>, n: vec3<f32>, err: f32) -> vec3<f32> {
    return p + err * n;
}

/// A shadow ray (`math::shadow_segment`): origin, unit direction, how far
/// it runs.
struct Segment {
    o: vec3<f32>,
    d: vec3<f32>,
    t: f32,
}

/// `math::shadow_segment`: from `p` moved off the surface (along `n_off`,
/// turned to `q`'s side) to within rounding of the light point `q`
/// (SHADOW_END_SCALE).
fn shadow_segment(p: vec3<f32>, n_off: vec3<f32>, err: f32, q: vec3<f32>) -> Segment {
    let o = offset_ray(p, n_off, err);
    let to = q - o;
    let t = sqrt(dot(to, to));
    return Segment(o, to / t, t - SHADOW_END_SCALE * (max_abs3(q) + t));
}

fn max_abs3(v: vec3<f32>) -> f32 {
    let a = abs(v);
    return max(max(a.x, a.y), a.z);
}


