// camera.wgsl — primary rays, twin of `CameraFrame::direction`.

/// Unit direction through image position (sx, sy) in pixels from the
/// top-left corner of the full image.
fn camera_direction(sx: f32, sy: f32) -> vec3<f32> {
    let ndc_x = 2.0 * sx / f32(U.width) - 1.0;
    let ndc_y = 1.0 - 2.0 * sy / f32(U.height);
    return normalize(U.forward + ndc_x * U.tan_half_w * U.right + ndc_y * U.tan_half_h * U.up);
}

/// The camera ray through pixel `(x, y)` jittered by the stream's first two
/// numbers (`Integrator::sample` on the CPU).
fn jittered_camera_direction(x: u32, y: u32, rng: ptr<function, Rng>) -> vec3<f32> {
    let j = next_2d(rng);
    return camera_direction(f32(x) + j.x, f32(y) + j.y);
}
