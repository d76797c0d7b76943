// status.wgsl — proof that a dispatch ran. Before each submission the
// host clears the status word to 0, a sentinel no dispatch writes
// (`U.status_token` is never 0), and after it the word must hold the token
// of the submission's last dispatch (src/gpu/submit.rs); a word that comes
// back with the sentinel is a GPU fault, never an image. The writer is lane
// 0 of a dispatch's last workgroup: GPUs start workgroups in about linear
// order, so it is among the last to run, and a command buffer a watchdog
// cut short (Metal's can then "proceed as if successful") most likely never
// ran it. Tests replace this file with a hook that skips the write or
// stalls first (`gpu::fault::FaultHook`); the kernels users get never
// contain one.

fn report_render_done(last: bool, word: u32) {
    if (last) {
        accum[word] = U.status_token;
    }
}

fn report_rays_done(last: bool, i: u32) {
    if (last) {
        ray_hits[i].t_prim_u_v.y = U.status_token;
    }
}
