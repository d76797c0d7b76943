//! The GPU backend: a WGSL compute kernel (`shaders/*.wgsl`) that traverses
//! the flattened k-d tree and shades with the estimator of
//! `docs/transport.md`, driven through wgpu without a window.
//!
//! - [`context`]: adapter choice and device setup ([`GpuContext`]).
//! - [`layout`]: the `#[repr(C)]` twins of the WGSL structs; [`arrays`]:
//!   the scene as those rows, index checks and the uniform block.
//! - [`shader`]: the WGSL composer and naga validation.
//! - [`renderer`]: scene buffers, uploads, the kernel for the scene's
//!   features; [`dispatch`]: the render loop and read-back; [`passes`]:
//!   bands, passes and buffer-size checks; [`submit`]: submissions sized by
//!   measured time, queued ahead, checked and waited for with a bound;
//!   [`fault`]: GPU faults and the test hooks that cause them;
//!   [`pipeline`]: kernel builds; [`cache`]: compiled kernels kept on disk;
//!   [`rays`]: the ray kernel; [`probe`]: the BSDF probe kernel (tests).

pub mod aov;
pub mod arrays;
pub mod bench;
pub mod cache;
pub mod context;
mod dispatch;
pub mod fault;
pub mod layout;
pub mod loops;
pub mod passes;
mod pipeline;
pub mod probe;
pub mod rays;
pub mod renderer;
pub mod shader;
pub mod submit;

pub use bench::{SpecializationFigures, bench_specialization};
pub use cache::{CacheUse, PipelineDiskCache};
pub use context::{GpuContext, NO_ADAPTER, list_adapters};
pub use fault::{FaultHook, GPU_FAULT_MESSAGE};
pub use passes::{accumulation_bytes, check_image_fits};
pub use pipeline::{ALL_FEATURES_ENV, BuildTimes, STACK_ENV};
pub use rays::{RayHit, TracedRays};
pub use renderer::{BoundsChecks, GpuRenderer, SubmissionStats};
pub use shader::{FeatureSet, STACK_PUSH_ENV, StackKind, StackPush};
