//! The GPU backend: a WGSL compute kernel (`shaders/*.wgsl`) that traverses
//! the flattened k-d tree and shades with the estimator of
//! `docs/transport.md`, driven through wgpu without a window.
//!
//! - [`context`]: adapter choice and device setup ([`GpuContext`]).
//! - [`layout`]: the `#[repr(C)]` twins of the WGSL structs.
//! - [`shader`]: the WGSL composer and naga validation.
//! - [`renderer`]: buffers, pipeline, progressive dispatch, read-back.

pub mod bench;
pub mod context;
pub mod layout;
pub mod loops;
pub mod renderer;
pub mod shader;

pub use bench::{SpecializationFigures, bench_specialization};
pub use context::{GpuContext, NO_ADAPTER, list_adapters};
pub use renderer::{
    BoundsChecks, BuildTimes, GpuRenderer, NO_PATH_TRACER, RayHit, TracedRays, accumulation_bytes, check_image_fits,
};
pub use shader::{FeatureSet, StackKind};
