//! Benchmarks and convergence measurements (`kdray bench`, `kdray converge`):
//! the suite that reproduces the original report's tables, ray throughput,
//! progressive error-versus-time curves, and their CSV/SVG/Markdown output.

pub mod converge;
pub mod machine;
pub mod path;
#[cfg(feature = "peers")]
pub mod peers;
pub mod rays;
mod report;
pub mod scale;
pub mod scenes;
pub mod stats;
pub mod suite;
pub mod svg;
pub mod targets;
pub mod viewer;

pub use converge::{ConvergeOptions, run as run_converge};
pub use suite::{BenchOptions, run as run_bench};
