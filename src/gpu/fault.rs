//! GPU faults: the error a render gives when the GPU cannot be trusted
//! (a submission that comes back with its status sentinel, a wait past
//! its bound, a lost device), and the test-only hooks that make the kernel
//! misbehave on purpose so those paths can be tested on lavapipe.
//!
//! A fault is never an image: nothing the GPU computed in that render is
//! returned, and the renderer refuses further renders (a new one must be
//! opened), since a device that hung or skipped work once may do so again.

use std::fmt::Display;

/// The words every GPU-fault error contains (tests and `kdray bench`
/// recognize it).
pub const GPU_FAULT_MESSAGE: &str = "GPU fault";

/// The error of a GPU fault on `adapter`: what happened, that no image is
/// returned, and the way out.
///
/// Under `--backend auto` the CPU takes over only when the GPU fails before
/// the render starts (`backend::open` builds the kernel and runs its
/// checked warm-up dispatch first); once the GPU has rendered, a fault is
/// this error, never a silent switch.
pub(crate) fn gpu_fault(adapter: &str, what: impl Display) -> anyhow::Error {
    anyhow::anyhow!(
        "{adapter}: {GPU_FAULT_MESSAGE}: {what}; no image is returned (nothing the GPU computed in this render \
         can be trusted): render with --backend cpu (--backend auto falls back to the CPU only when the GPU \
         fails before the render starts)"
    )
}

/// A test-only misbehaviour of the kernel, composed in place of
/// `shaders/status.wgsl` ([`super::shader::ShaderConfig::fault`]). Every
/// kernel a user gets is composed with `None`: the hook's code is then not
/// in its source at all (`shader::tests::user_kernels_have_no_fault_hook`).
///
/// The warm-up dispatch of a pipeline build (no samples) reports as
/// usual under [`FaultHook::SkipStatus`] and [`FaultHook::Stall`], so the
/// renderer opens and the render's own submissions misbehave.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FaultHook {
    /// Render and ray dispatches leave the status word at its sentinel
    /// (what a driver that skips or cuts short a command buffer, then
    /// reports success, leaves behind).
    SkipStatus,
    /// As `SkipStatus`, in the warm-up dispatch too: the renderer fails to
    /// open (what `--backend auto` falls back from).
    SkipStatusAlways,
    /// Every invocation of a render or ray dispatch spins before the
    /// status write (a hung or very slow kernel): the wait's bound passes.
    Stall,
}

impl FaultHook {
    /// The hook's WGSL, replacing `shaders/status.wgsl`. The stall is one
    /// loop of 65,535 iterations (llvmpipe ends every loop of a group past
    /// that many in all, so more would not stall longer there) of 512
    /// dependent multiply-adds each: 33.5 M a lane. At 128 a workgroup took
    /// about half a second on llvmpipe, but under 200 ms (the tests' bound)
    /// on some runs of a loaded 2-core machine, and the stall test failed;
    /// 512 gives at least 4× that shortest stall.
    pub(crate) fn wgsl(self) -> String {
        let (render_skip, rays_skip) = match self {
            FaultHook::SkipStatus | FaultHook::Stall => ("U.samples_in_pass != 0u", "U.ray_count != 0u"),
            FaultHook::SkipStatusAlways => ("true", "true"),
        };
        let stall = self == FaultHook::Stall;
        let (render_skip, rays_skip) = if stall {
            ("false", "false")
        } else {
            (render_skip, rays_skip)
        };
        let spin = |cond: &str| {
            if stall {
                format!(
                    "    if ({cond}) {{\n        var x = f32(word_or_index + 1u);\n        \
                     for (var i = 0u; i < 65535u; i += 1u) {{\n{}        }}\n        \
                     if (x == 0.5) {{\n            return;\n        }}\n    }}\n",
                    "            x = fma(x, 0.999999, 0.000001);\n".repeat(512)
                )
            } else {
                String::new()
            }
        };
        format!(
            "// {HOOK_MARK} {self:?} (gpu::fault::FaultHook), composed in place of status.wgsl.\n\
             fn report_render_done(last: bool, word_or_index: u32) {{\n{}    if (last && !({render_skip})) {{\n        \
             accum[word_or_index] = U.status_token;\n    }}\n}}\n\n\
             fn report_rays_done(last: bool, word_or_index: u32) {{\n{}    if (last && !({rays_skip})) {{\n        \
             ray_hits[word_or_index].t_prim_u_v.y = U.status_token;\n    }}\n}}\n",
            spin("U.samples_in_pass != 0u"),
            spin("U.ray_count != 0u"),
        )
    }
}

/// The text every hook's WGSL starts with (what user kernels must not
/// contain).
pub(crate) const HOOK_MARK: &str = "TEST-ONLY FAULT HOOK";
