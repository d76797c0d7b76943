//! The `kdray` command line: parses (`cli::args`) and dispatches to the
//! commands (`cli::render`, `cli::commands`); every decision lives in the
//! library.

use anyhow::{Context, Result};
use clap::Parser;
use kdray::error_chain;
use std::sync::atomic::{AtomicBool, Ordering};

/// `println!` that ignores write errors. stdout carries summaries, and a
/// reader that goes away (`kdray render … | head -1`) must not turn a
/// finished render into a panic: Rust ignores SIGPIPE, so `println!` would
/// panic on the broken pipe, before the image is written.
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout().lock(), $($t)*);
    }};
}

mod cli;

use cli::args::{Cli, Command};
use cli::commands::*;
use cli::render::cmd_render;

/// Mesa's implicit Vulkan layer `VK_LAYER_MESA_device_select` connects to
/// the Wayland display while listing GPUs, to put the display's GPU first;
/// without a session (`XDG_RUNTIME_DIR` unset: CI, ssh, containers)
/// libwayland prints "error: XDG_RUNTIME_DIR is invalid or not set" twice
/// per process, which reads like a kdray error. kdray ranks adapters
/// itself, so the layer is switched off (`NODEVICE_SELECT=1`, its
/// documented off switch) unless there is a session it can use
/// (`XDG_RUNTIME_DIR`, a Wayland display) or the user steers the layer
/// (`MESA_VK_DEVICE_SELECT`, `DRI_PRIME`). An X11 `DISPLAY` alone (xvfb-run,
/// ssh -X) does not keep it: the layer tries Wayland first and prints the
/// same lines.
#[allow(unsafe_code)]
fn quiet_device_select_layer() {
    // Any sign of a display, or of a wish to steer the layer, keeps it on.
    let keep = [
        "XDG_RUNTIME_DIR",
        "WAYLAND_DISPLAY",
        "WAYLAND_SOCKET",
        "NODEVICE_SELECT",
        "MESA_VK_DEVICE_SELECT",
        "MESA_VK_DEVICE_SELECT_FORCE_DEFAULT_DEVICE",
        "DRI_PRIME",
    ];
    if keep.iter().all(|v| std::env::var_os(v).is_none()) {
        // SAFETY: called at the start of `main`, before anything that starts
        // a thread, so nothing reads the environment concurrently.
        unsafe { std::env::set_var("NODEVICE_SELECT", "1") };
    }
}

fn main() {
    quiet_device_select_layer();
    let cli = Cli::parse();
    let bench_cache = match cli.command {
        Command::Bench(_) => fresh_driver_shader_cache(),
        _ => None,
    };
    let result = match cli.command {
        Command::Render(args) => cmd_render(*args),
        Command::Diff(args) => cmd_diff(args),
        Command::Adapters => cmd_adapters(),
        Command::Bench(args) => cmd_bench(args),
        Command::Converge(args) => cmd_converge(args),
        Command::View(args) => cmd_view(args),
        Command::Merge(args) => cmd_merge(args),
    };
    if let Some(dir) = bench_cache {
        let _ = std::fs::remove_dir_all(dir);
    }
    if let Err(e) = result {
        eprintln!("error: {}", error_chain(&e));
        std::process::exit(2);
    }
}

/// Exit status after Ctrl-C (128 + SIGINT, as shells report it).
pub(crate) const EXIT_INTERRUPTED: i32 = 130;

/// Set by the first Ctrl-C during `kdray render`; renderers poll it between
/// passes.
pub(crate) static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Routes Ctrl-C to [`INTERRUPTED`]; a second Ctrl-C exits at once (a GPU
/// wait that never returns must not make the process unkillable).
pub(crate) fn install_interrupt_handler() -> Result<()> {
    ctrlc::set_handler(|| {
        if INTERRUPTED.swap(true, Ordering::SeqCst) {
            eprintln!("\ninterrupted again: exiting without writing anything");
            std::process::exit(EXIT_INTERRUPTED);
        }
        eprintln!("\ninterrupted: stopping at the next pass (Ctrl-C again to exit at once)");
    })
    .context("cannot install the Ctrl-C handler")
}
