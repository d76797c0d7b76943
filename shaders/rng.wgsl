// rng.wgsl — counter-based random numbers, twin of src/rng.rs.
// Every number is hash4(pixel, sample, dim, seed); `dim` counts the numbers
// drawn for the current camera sample, in the order of docs/transport.md.
// WGSL u32 arithmetic wraps, exactly like `wrapping_mul`/`wrapping_add`.

fn pcg_hash(v: u32) -> u32 {
    let state = v * 747796405u + 2891336453u;
    let word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

fn hash4(pixel: u32, sample: u32, dim: u32, seed: u32) -> u32 {
    return pcg_hash(pcg_hash(pcg_hash(pcg_hash(seed) ^ pixel) ^ sample) ^ dim);
}

/// Top 24 bits to [0, 1); exact, never 1.0.
fn to_unit_float(bits: u32) -> f32 {
    return f32(bits >> 8u) * (1.0 / 16777216.0);
}

/// The random stream of one camera sample (`SampleStream`).
struct Rng {
    pixel: u32,
    sample: u32,
    dim: u32,
}

/// The stream of camera sample `sample` of pixel `(x, y)` (`SampleStream::new`).
fn sample_stream(x: u32, y: u32, sample: u32) -> Rng {
    return Rng(y * U.width + x, sample, 0u);
}

fn next_1d(rng: ptr<function, Rng>) -> f32 {
    let v = to_unit_float(hash4((*rng).pixel, (*rng).sample, (*rng).dim, U.seed));
    (*rng).dim += 1u;
    return v;
}

fn next_2d(rng: ptr<function, Rng>) -> vec2<f32> {
    let a = next_1d(rng);
    let b = next_1d(rng);
    return vec2<f32>(a, b);
}
