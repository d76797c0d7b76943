//! The `kdray` binary's modules: [`args`] parses, the others run a command
//! each; `main.rs` only dispatches.

pub(crate) mod args;
pub(crate) mod commands;
pub(crate) mod files;
pub(crate) mod look;
pub(crate) mod render;
