//! kdray: a k-d-tree-accelerated raytracer with a WGSL compute backend
//! (wgpu) and a pure-Rust CPU reference renderer implementing the same light
//! transport (`docs/transport.md`).
//!
//! Dependency direction: `math`/`rng`/`geometry` → `scene` (types, loading)
//! → `kdtree` (build, flatten, CPU traversal; no wgpu) → `cpu` and `gpu`
//! renderers → the `kdray` binary (CLI) on top.

pub mod bench;
pub mod cpu;
pub mod fuzz;
pub mod geometry;
pub mod gpu;
pub mod image;
pub mod kdtree;
pub mod math;
pub mod metrics;
pub mod render;
pub mod rng;
pub mod scene;
pub mod viewer;
