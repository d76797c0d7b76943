//! The support module of the integration tests, one for all of them
//! (`mod support;` in a test file): scenes built in code (`common`,
//! `gpu_scenes`, `path_scenes`), statistics of noisy renders (`stats`: replicas, power), the extreme suite's render-and-check helpers (`extreme`),
//! the golden images' loading and comparison (`golden`), and the one GPU
//! context helper. Each test binary uses part of it.
#![allow(dead_code)]

pub mod chi2;
pub mod common;
pub mod extreme;
pub mod golden;
pub mod gpu_scenes;
pub mod path_scenes;
pub mod stats;
pub mod xorshift;

use kdray::gpu::GpuContext;

/// The GPU context for a test: FAILS (never skips) without an adapter, and
/// prints the adapter so CI logs show what ran.
pub fn context() -> GpuContext {
    let ctx = GpuContext::new().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e:#}"));
    eprintln!("adapter: {}", ctx.adapter_name());
    ctx
}
