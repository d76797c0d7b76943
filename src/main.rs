//! The `kdray` command line: a thin shell over the library.

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use kdray::error_chain;
use kdray::image::Image;
use kdray::metrics;
use kdray::render::{AccelKind, Backend, PreparedScene, RenderOutput, RenderStats};
use kdray::scene;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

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

#[derive(Parser)]
#[command(
    name = "kdray",
    version,
    about = "k-d-tree-accelerated raytracer: WGSL compute on the GPU, Rust reference on the CPU"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene file (.toml) or a model (.obj) to PNG or EXR.
    Render(RenderArgs),
    /// Compare two images (PNG or EXR): RMSE, relative MSE, PSNR, FLIP.
    Diff(DiffArgs),
    /// List the GPU adapters wgpu sees (the first is the one `render` uses).
    Adapters,
    /// Run the benchmark suite: build/render tables, ray throughput, targets.
    Bench(BenchArgs),
    /// Render progressively and record error against a reference vs time.
    Converge(ConvergeArgs),
    /// Interactive viewer: progressive GPU render, camera control, debug views.
    View(ViewArgs),
}

#[derive(Args)]
struct BenchArgs {
    /// Small sizes, one run (a smoke test: about 10 s on a 2-core machine).
    #[arg(long)]
    quick: bool,
    /// Output folder for report.md, CSV files and SVG plots.
    #[arg(long, default_value = "target/bench")]
    out: PathBuf,
    /// Timed repetitions per figure, 1 to 1000 (default 3, 1 with --quick).
    #[arg(long, allow_negative_numbers = true, value_parser = runs_1_to_1000)]
    runs: Option<u32>,
    /// Compare with peer libraries (obvhs).
    #[arg(long)]
    peers: bool,
}

#[derive(Args)]
struct ConvergeArgs {
    /// Scene file (.toml) or model (.obj).
    scene: PathBuf,
    /// Reference image (EXR/PNG); without it one is rendered on the CPU.
    #[arg(long)]
    reference: Option<PathBuf>,
    /// Backends to measure: auto (a hardware GPU, else the CPU), gpu, cpu,
    /// or both (one curve each).
    #[arg(long, value_parser = ["auto", "gpu", "cpu", "both"], default_value = "auto")]
    backend: String,
    /// Render time per backend, in seconds: each backend's checkpoints stop
    /// before their summed render time would pass it (`inf`: --max-spp
    /// only). Not counted: the reference render, GPU setup and the error
    /// computation (all printed at the end, with the whole run's time).
    #[arg(long, allow_negative_numbers = true, default_value_t = 10.0, value_parser = positive_seconds)]
    time_budget: f64,
    /// Most samples per pixel per backend.
    #[arg(long, allow_negative_numbers = true, default_value_t = 4096, value_parser = at_least::<1>)]
    max_spp: u32,
    /// Samples per pixel of a self-rendered reference, at least 8
    /// (checkpoints stop at a quarter of it, and a slope needs two; its own
    /// noise is estimated and subtracted).
    #[arg(long, allow_negative_numbers = true, default_value_t = 1024, value_parser = at_least::<8>)]
    reference_spp: u32,
    /// Image width (default: the scene's).
    #[arg(long, allow_negative_numbers = true, value_parser = at_least::<1>)]
    width: Option<u32>,
    /// Image height (default: the scene's).
    #[arg(long, allow_negative_numbers = true, value_parser = at_least::<1>)]
    height: Option<u32>,
    /// Output folder for converge.csv and converge.svg.
    #[arg(long, default_value = "target/converge")]
    out: PathBuf,
}

#[derive(Args)]
struct ViewArgs {
    /// Scene file (.toml) or OBJ model; without one, the last scene viewed.
    input: Option<PathBuf>,
    /// Image width at 100 % resolution, 8 to 16384 (default: the scene's).
    #[arg(long, allow_negative_numbers = true, value_parser = view_side)]
    width: Option<u32>,
    /// Image height at 100 % resolution, 8 to 16384 (default: the scene's).
    #[arg(long, allow_negative_numbers = true, value_parser = view_side)]
    height: Option<u32>,
    /// Renderer: auto (a hardware GPU, else the CPU), gpu or cpu (default:
    /// the last one used, auto at first).
    #[arg(long, value_parser = choice(&Backend::ALL, Backend::name))]
    backend: Option<Backend>,
    /// Start in a debug view.
    #[arg(long, value_parser = choice(&kdray::viewer::ViewMode::ALL, kdray::viewer::ViewMode::name))]
    mode: Option<kdray::viewer::ViewMode>,
    /// Automated runs: quit after this many samples per pixel (state is not persisted).
    #[arg(long, allow_negative_numbers = true, value_parser = at_least::<1>)]
    frames: Option<u32>,
    /// With --frames: save the accumulated image here before quitting
    /// (.png: sRGB 8-bit, .exr: linear f32).
    #[arg(long, requires = "frames")]
    screenshot: Option<PathBuf>,
    /// With --frames: fail after this many seconds.
    #[arg(long, requires = "frames", allow_negative_numbers = true, default_value_t = 120, value_parser = timeout_seconds)]
    timeout: u64,
    /// For an OBJ model: the axis of the file that points up (as `render --up`).
    #[arg(long, allow_hyphen_values = true, value_parser = parse_up_axis)]
    up: Option<scene::UpAxis>,
    #[command(flatten)]
    camera: CameraArgs,
}

/// A parser for one of the library's named choices (`all`, spelled by
/// `name`): the command line's argument types stay in the binary, the
/// choices in the library.
fn choice<T: Copy + Send + Sync + 'static>(
    all: &'static [T],
    name: fn(T) -> &'static str,
) -> impl clap::builder::TypedValueParser<Value = T> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(all.iter().map(|&t| name(t)))
        .map(move |s| *all.iter().find(|&&t| name(t) == s).expect("a possible value"))
}

/// The camera flags of `render` and `view` ([`scene::CameraChange`]).
#[derive(Args, Clone, Copy, Debug, Default)]
struct CameraArgs {
    /// Camera position, `X,Y,Z` (excludes the orbit flags).
    #[arg(long, allow_hyphen_values = true, value_parser = parse_vec3, conflicts_with_all = ["azimuth", "elevation", "distance"])]
    eye: Option<kdray::math::Vec3>,
    /// The point the camera looks at (and orbits about), `X,Y,Z`.
    #[arg(long, allow_hyphen_values = true, value_parser = parse_vec3)]
    look_at: Option<kdray::math::Vec3>,
    /// Vertical field of view in degrees (0 to 180, exclusive).
    #[arg(long, allow_negative_numbers = true, value_parser = parse_f32)]
    fov: Option<f32>,
    /// Orbit: degrees about the up axis from the scene's camera,
    /// counter-clockwise seen from above (a bare model is seen from the
    /// front, +z: 90 views it from +x, 180 from behind).
    #[arg(long, allow_negative_numbers = true, value_parser = parse_f32)]
    azimuth: Option<f32>,
    /// Orbit: degrees above the horizontal plane through the look-at point,
    /// -89 to 89 (a bare model is seen from 19.3°).
    #[arg(long, allow_negative_numbers = true, value_parser = parse_f32)]
    elevation: Option<f32>,
    /// Orbit: distance from the look-at point in radii of the objects'
    /// bounding sphere, ground left out (a bare model is framed from 3.44).
    #[arg(long, allow_negative_numbers = true, value_parser = parse_f32)]
    distance: Option<f32>,
}

impl CameraArgs {
    fn change(&self) -> scene::CameraChange {
        scene::CameraChange {
            eye: self.eye,
            look_at: self.look_at,
            fov_deg: self.fov,
            azimuth_deg: self.azimuth,
            elevation_deg: self.elevation,
            distance: self.distance,
        }
    }
}

/// A finite number (`--fov` and the orbit flags; their ranges are checked
/// with the camera).
fn parse_f32(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("`{s}` is not a finite number")),
    }
}

/// `--eye`, `--look-at`: three finite numbers, `X,Y,Z`.
fn parse_vec3(s: &str) -> Result<kdray::math::Vec3, String> {
    let parts: Vec<&str> = s.split(',').collect();
    let [x, y, z] = parts[..] else {
        return Err(format!("`{s}` is not three numbers X,Y,Z"));
    };
    Ok(kdray::math::Vec3::new(parse_f32(x)?, parse_f32(y)?, parse_f32(z)?))
}

#[derive(Args)]
struct RenderArgs {
    /// Scene file (.toml), or an OBJ model to render with a default camera,
    /// ground plane and area light.
    input: PathBuf,
    /// Output image; the extension picks the format (.png: sRGB 8-bit, .exr:
    /// linear f32). Default: the input's name with .png, in the current
    /// directory (bunny.obj → bunny.png), or bunny-2.png etc. when that
    /// file exists: a file you did not name is never overwritten.
    #[arg(short = 'o', long = "output")]
    output_arg: Option<PathBuf>,
    /// `output_arg`, or the default name (resolved by `cmd_render`).
    #[arg(skip)]
    output: PathBuf,
    /// Renderer: auto (the default) renders on a hardware GPU and otherwise
    /// on the CPU (no adapter, or only a software one such as llvmpipe,
    /// which is slower than the CPU renderer), saying which and why; gpu
    /// forces the GPU, software or not, and never falls back.
    #[arg(long, default_value = "auto", value_parser = choice(&Backend::ALL, Backend::name))]
    backend: Backend,
    /// Image width (default: the scene's).
    #[arg(long, allow_negative_numbers = true, value_parser = at_least::<1>)]
    width: Option<u32>,
    /// Image height (default: the scene's).
    #[arg(long, allow_negative_numbers = true, value_parser = at_least::<1>)]
    height: Option<u32>,
    /// Samples per pixel.
    #[arg(long, allow_negative_numbers = true, value_parser = at_least::<1>)]
    spp: Option<u32>,
    /// For an OBJ model: the axis of the file that points up (x, y, z, -x,
    /// -y, -z; default y). Z-up exports otherwise render lying on their back.
    #[arg(long, allow_hyphen_values = true, value_parser = parse_up_axis)]
    up: Option<scene::UpAxis>,
    #[command(flatten)]
    camera: CameraArgs,
    /// For an OBJ model: also write the scene kdray generates around it
    /// (camera, ground, lights, settings and the mesh path, with the changes
    /// of the flags) as a TOML scene file, to edit and render again; the
    /// render of that file is the same image.
    #[arg(long)]
    write_scene: Option<PathBuf>,
    /// Seed of the sample sequence (same scene and seed: same image).
    #[arg(long, allow_negative_numbers = true, value_parser = at_least::<0>)]
    seed: Option<u32>,
    /// Maximum ray segments per camera sample (whitted: 1 = no
    /// reflection/refraction; path: scattering vertices, 1 = direct light).
    #[arg(long, allow_negative_numbers = true, value_parser = at_least::<1>)]
    max_depth: Option<u32>,
    /// Light transport: path (path tracing: indirect light, emission, the
    /// background as a sky; CPU only, for now) or whitted (the original
    /// report's model). Default: the scene's `[render] integrator`
    /// (whitted when absent; path for a bare model).
    #[arg(long, value_parser = choice(&scene::Integrator::ALL, scene::Integrator::name))]
    integrator: Option<scene::Integrator>,
    /// Acceleration structure (`none` = brute force, for comparisons).
    #[arg(long, default_value = "kd", value_parser = choice(&AccelKind::ALL, AccelKind::name))]
    accel: AccelKind,
    /// How the k-d tree chooses its planes: the exact SAH sweep or binned
    /// SAH (about half the build time on large scenes; its trees' SAH cost
    /// is lower on some scenes and higher on others, see docs/bench).
    #[arg(long, default_value = "exact", value_parser = choice(&kdray::kdtree::BuildMethod::ALL, kdray::kdtree::BuildMethod::name))]
    kd_build: kdray::kdtree::BuildMethod,
    /// Write the render's figures as JSON to this file.
    #[arg(long)]
    stats_json: Option<PathBuf>,
    /// Reference image (PNG/EXR): print the error of this render against it.
    #[arg(long)]
    reference: Option<PathBuf>,
    /// Print nothing but warnings and errors (on stderr).
    #[arg(short, long)]
    quiet: bool,
    /// On Ctrl-C, stop at the next pass and write the samples accumulated
    /// so far (each pixel normalized by its own sample count). Without it,
    /// Ctrl-C leaves the output file untouched. Either way the exit status
    /// is 130; a second Ctrl-C exits at once.
    #[arg(long)]
    save_partial: bool,
}

#[derive(Args)]
struct DiffArgs {
    /// Test image.
    a: PathBuf,
    /// Reference image.
    b: PathBuf,
    /// Write the FLIP error map (magma false colour) here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the metrics as JSON.
    #[arg(long)]
    json: bool,
    /// Exit with status 1 when the mean FLIP error exceeds this (0 to 1).
    #[arg(long, allow_negative_numbers = true, value_parser = unit_interval)]
    max_flip: Option<f64>,
}

/// Loads a scene file, or an OBJ model turned by `up` and framed.
fn load_input(input: &std::path::Path, up: Option<scene::UpAxis>) -> Result<scene::LoadedScene> {
    Ok(match up {
        Some(up) if is_obj(input) => scene::scene_for_model_up(input, up)?,
        Some(_) => bail!(
            "--up applies to OBJ models; a scene file turns its meshes with `rotate` or a mesh's `up` ({})",
            input.display()
        ),
        None => scene::load_scene_or_model(input)?,
    })
}

/// `render --up`: an axis name (see [`scene::UpAxis`]'s `FromStr`).
fn parse_up_axis(s: &str) -> Result<scene::UpAxis, String> {
    s.parse()
}

/// True for a path with an `.obj` extension (any case), as the loader decides.
fn is_obj(path: &std::path::Path) -> bool {
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("obj"))
}

/// `bench --runs`: 1 to 1000.
fn runs_1_to_1000(s: &str) -> Result<u32, String> {
    let v = at_least::<1>(s)?;
    if v <= 1000 {
        Ok(v)
    } else {
        Err(format!("{v} is above the maximum, 1000"))
    }
}

/// `--max-flip`: a number in [0, 1] (FLIP's range; NaN would never fail).
fn unit_interval(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{s} is outside 0 to 1 (FLIP errors lie in that range)"))
    }
}

/// `--time-budget`: seconds above 0 (`inf`: stop at `--max-spp` only).
fn positive_seconds(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{s}: expected a number of seconds above 0 (or inf)"))
    }
}

/// `--width`/`--height` of the viewer: 8 (its smallest view) to 16384 (as
/// `render` allows).
fn view_side(s: &str) -> Result<u32, String> {
    let v = at_least::<8>(s)?;
    if v <= MAX_SIDE {
        Ok(v)
    } else {
        Err(format!("{v} is above the maximum, {MAX_SIDE}"))
    }
}

/// `view --timeout`: whole seconds, at least 1.
fn timeout_seconds(s: &str) -> Result<u64, String> {
    at_least::<1>(s).map(u64::from)
}

/// A whole number of at least `MIN` (clap's own range message prints the
/// type's upper bound: "0 is not in 1..=4294967295").
fn at_least<const MIN: u32>(s: &str) -> Result<u32, String> {
    match s.parse::<i128>() {
        Ok(v) if v < MIN as i128 => Err(format!("{v} is below the minimum, {MIN}")),
        Ok(v) => u32::try_from(v).map_err(|_| format!("{v} is above the maximum, {}", u32::MAX)),
        Err(_) => Err(format!("`{s}` is not a whole number")),
    }
}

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
        Command::Render(args) => cmd_render(args),
        Command::Diff(args) => cmd_diff(args),
        Command::Adapters => cmd_adapters(),
        Command::Bench(args) => cmd_bench(args),
        Command::Converge(args) => cmd_converge(args),
        Command::View(args) => cmd_view(args),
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
const EXIT_INTERRUPTED: i32 = 130;

/// Set by the first Ctrl-C during `kdray render`; renderers poll it between
/// passes.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Routes Ctrl-C to [`INTERRUPTED`]; a second Ctrl-C exits at once (a GPU
/// wait that never returns must not make the process unkillable).
fn install_interrupt_handler() -> Result<()> {
    ctrlc::set_handler(|| {
        if INTERRUPTED.swap(true, Ordering::SeqCst) {
            eprintln!("\ninterrupted again: exiting without writing anything");
            std::process::exit(EXIT_INTERRUPTED);
        }
        eprintln!("\ninterrupted: stopping at the next pass (Ctrl-C again to exit at once)");
    })
    .context("cannot install the Ctrl-C handler")
}

/// Fails unless `path` can receive an image: a `.png` or `.exr` name in an
/// existing directory, and not itself a directory. Checked before loading
/// and rendering, so a typo does not cost a whole render.
fn check_output_path(path: &std::path::Path) -> Result<()> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("png" | "exr")) {
        bail!("{}: unsupported output format (use .png or .exr)", path.display());
    }
    check_file_path(path, "output")
}

/// Fails unless an output file (the image, `--stats-json`) can be created
/// at `path`: its directory exists and the path is not a directory.
fn check_file_path(path: &std::path::Path, what: &str) -> Result<()> {
    if path.is_dir() {
        bail!("{}: the {what} path is a directory", path.display());
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => std::path::Path::new("."),
    };
    if !dir.is_dir() {
        bail!(
            "{}: cannot write the {what}: directory {} does not exist",
            path.display(),
            dir.display()
        );
    }
    Ok(())
}

/// The file `p` names: the whole path made canonical when it exists
/// (symbolic links followed, as a write would), else its directory (the
/// file may not exist yet).
fn resolved(p: &std::path::Path) -> PathBuf {
    if let Ok(c) = p.canonicalize() {
        return c;
    }
    let dir = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => std::path::Path::new("."),
    };
    match (dir.canonicalize(), p.file_name()) {
        (Ok(d), Some(name)) => d.join(name),
        _ => p.to_path_buf(),
    }
}

/// True when `a` and `b` are one file: the same resolved path, or (Unix)
/// the same device and inode (hard links).
fn same_file(a: &std::path::Path, b: &std::path::Path) -> bool {
    if resolved(a) == resolved(b) {
        return true;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return (x.dev(), x.ino()) == (y.dev(), y.ino());
        }
    }
    false
}

/// Fails when output `out` (`what`) is the same file as one of `others`
/// (name, path): writing it would destroy an input or another output.
fn check_distinct(out: &std::path::Path, what: &str, others: &[(&str, &std::path::Path)]) -> Result<()> {
    for (name, other) in others {
        if same_file(out, other) {
            bail!("{}: the {what} would overwrite the {name}", out.display());
        }
    }
    Ok(())
}

/// Host memory a render needs beyond the scene: per pixel, the running
/// sums, the final image and the encoded output (or the GPU read-back).
fn host_image_bytes(width: u32, height: u32) -> u64 {
    width as u64 * height as u64 * (12 + 12 + 16)
}

/// Available memory from `/proc/meminfo` (Linux), if it can be read.
fn available_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Environment variable capping the memory `kdray render` may plan to use,
/// in MiB (below what the system has available, e.g. on shared machines).
const MEMORY_LIMIT_ENV: &str = "KDRAY_MEMORY_LIMIT_MIB";

/// Refuses, stating the estimate, a render whose image buffers (and the
/// reference image, if any) would not fit
/// in the available memory (or under `KDRAY_MEMORY_LIMIT_MIB`).
fn check_memory(s: &kdray::scene::RenderSettings, with_reference: bool) -> Result<()> {
    // A reference image is held through the render: one more f32 RGB image.
    let reference = if with_reference {
        s.width as u64 * s.height as u64 * 12
    } else {
        0
    };
    let need = host_image_bytes(s.width, s.height) + reference;
    let cap = match std::env::var(MEMORY_LIMIT_ENV) {
        Ok(v) => Some(
            v.trim()
                .parse::<u64>()
                .with_context(|| format!("{MEMORY_LIMIT_ENV}={v}: expected a whole number of MiB"))?
                .saturating_mul(1 << 20),
        ),
        Err(_) => None,
    };
    let (limit, what) = match (available_memory(), cap) {
        (Some(a), Some(c)) if c < a => (c, format!("the {MEMORY_LIMIT_ENV} limit")),
        (None, Some(c)) => (c, format!("the {MEMORY_LIMIT_ENV} limit")),
        (Some(a), _) => (a, "the memory available".to_owned()),
        (None, None) => return Ok(()),
    };
    if need > limit {
        bail!(
            "a {}×{} render needs about {:.1} MiB of memory for its image buffers, more than {what} ({:.1} MiB): \
             render a smaller image",
            s.width,
            s.height,
            need as f64 / 1048576.0,
            limit as f64 / 1048576.0
        );
    }
    Ok(())
}

/// The output name when `-o` is not given: the input's file stem with
/// `.png` in the current directory, numbered (`-2`, `-3`, ...) past any
/// file that already exists.
fn default_output(input: &std::path::Path) -> PathBuf {
    let stem = input
        .file_stem()
        .map_or_else(|| "out".into(), |s| s.to_string_lossy().into_owned());
    (1..)
        .map(|n| match n {
            1 => PathBuf::from(format!("{stem}.png")),
            n => PathBuf::from(format!("{stem}-{n}.png")),
        })
        .find(|p| std::fs::symlink_metadata(p).is_err())
        .expect("a free name")
}

fn cmd_render(mut args: RenderArgs) -> Result<()> {
    args.output = match &args.output_arg {
        Some(p) => p.clone(),
        None => default_output(&args.input),
    };
    let args = args;
    let say = |s: String| {
        if !args.quiet {
            out!("{s}");
        }
    };
    check_output_path(&args.output)?;
    let mut inputs: Vec<(&str, &std::path::Path)> = vec![("input", &args.input)];
    if let Some(r) = &args.reference {
        inputs.push(("reference image", r));
    }
    check_distinct(&args.output, "output image", &inputs)?;
    if let Some(path) = &args.stats_json {
        check_file_path(path, "stats JSON")?;
        inputs.push(("output image", &args.output));
        check_distinct(path, "stats JSON", &inputs)?;
    }
    if let Some(path) = &args.write_scene {
        if !is_obj(&args.input) {
            bail!(
                "--write-scene writes the scene kdray generates around an OBJ model; {} is already a scene file \
                 (copy it and edit the copy)",
                args.input.display()
            );
        }
        if path.extension().is_none_or(|e| !e.eq_ignore_ascii_case("toml")) {
            bail!("{}: a scene file must end in .toml", path.display());
        }
        check_file_path(path, "scene file")?;
        inputs.push(("output image", &args.output));
        check_distinct(path, "scene file", &inputs)?;
    }
    install_interrupt_handler()?;
    let t0 = Instant::now();
    let mut loaded = load_input(&args.input, args.up)?;
    for w in &loaded.warnings {
        eprintln!("warning: {w}");
    }
    {
        let s = &mut loaded.scene.settings;
        s.width = args.width.unwrap_or(s.width);
        s.height = args.height.unwrap_or(s.height);
        s.spp = args.spp.unwrap_or(s.spp);
        s.seed = args.seed.unwrap_or(s.seed);
        s.max_depth = args.max_depth.unwrap_or(s.max_depth);
        s.integrator = args.integrator.unwrap_or(s.integrator);
        check_settings(s)?;
        check_memory(s, args.reference.is_some())?;
    }
    args.camera
        .change()
        .apply(&mut loaded)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.input.display()))?;
    if let Some(path) = &args.write_scene {
        let up = args.up.unwrap_or_default();
        let text = scene::model_scene_toml(&loaded, &args.input, up, path).map_err(anyhow::Error::msg)?;
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
        say(format!(
            "wrote     {} (the scene; `kdray render {}` renders it)",
            path.display(),
            path.display()
        ));
    }
    let loaded_ground = loaded.ground_triangles;
    let scene = loaded.scene;
    let load_ms = t0.elapsed().as_secs_f64() * 1e3;
    // The reference is read now, so that a wrong one fails before the render.
    let reference = match &args.reference {
        Some(path) => {
            let r = Image::load(path)?;
            let s = &scene.settings;
            if (r.width, r.height) != (s.width, s.height) {
                bail!(
                    "{}: the reference is {}×{}, the render {}×{} (set --width/--height to match)",
                    path.display(),
                    r.width,
                    r.height,
                    s.width,
                    s.height
                );
            }
            Some((path, r))
        }
        None => None,
    };
    let triangles = match loaded_ground {
        0 => plural(scene.triangles.len(), "triangle", "triangles"),
        g => format!(
            "{} + {g} ground",
            plural(scene.triangles.len() - g, "triangle", "triangles")
        ),
    };
    say(format!(
        "scene     {}: {triangles}, {}, {} (load {load_ms:.1} ms)",
        args.input.display(),
        plural(scene.spheres.len(), "sphere", "spheres"),
        plural(scene.lights.len(), "light", "lights")
    ));
    let build_opts = kdray::kdtree::BuildOptions {
        method: args.kd_build,
        ..Default::default()
    };
    let prepared = PreparedScene::with_options(scene, args.accel, &build_opts);
    if let Some(tree) = &prepared.tree {
        let st = &tree.stats;
        say(format!(
            "k-d tree  {}, {}, depth {}, SAH cost {:.1}, {:.2} prims/leaf (build {:.1} ms)",
            plural(st.nodes, "node", "nodes"),
            plural(st.leaves, "leaf", "leaves"),
            tree.max_depth,
            st.sah_cost,
            st.mean_prims_per_leaf,
            prepared.build_ms
        ));
    } else {
        say("k-d tree  none (brute force)".into());
    }

    let settings = prepared.scene.settings.clone();
    let total = settings.width as u64 * settings.height as u64 * settings.spp as u64;
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::hidden());
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {percent}% eta {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    let shown = AtomicBool::new(false);
    let render_start = Instant::now();
    // Only renders that last more than a second get a progress bar.
    let progress = |done: u64, _total: u64| {
        if !args.quiet && render_start.elapsed() > Duration::from_secs(1) && !shown.swap(true, Ordering::Relaxed) {
            bar.set_draw_target(ProgressDrawTarget::stderr());
        }
        bar.set_position(done);
    };
    let RenderRun {
        backend,
        note: backend_note,
        adapter,
        features,
        setup_ms,
        out,
    } = render_with(&prepared, &settings, args.backend, &progress, &say)?;
    bar.finish_and_clear();
    if out.cancelled {
        if !args.save_partial {
            eprintln!(
                "interrupted after {} of {} samples per pixel; {} was not written (--save-partial keeps the samples so far)",
                out.spp_done,
                settings.spp,
                args.output.display()
            );
            std::process::exit(EXIT_INTERRUPTED);
        }
        out.image.save(&args.output)?;
        eprintln!(
            "interrupted after {} of {} samples per pixel ({:.1} ms): wrote the partial image to {}",
            out.spp_done,
            settings.spp,
            out.render_ms,
            args.output.display()
        );
        std::process::exit(EXIT_INTERRUPTED);
    }

    let nan_pixels = out.image.non_finite_count();
    if backend == Backend::Gpu {
        say(format!("gpu setup {setup_ms:.1} ms (device, uploads, kernel compile)"));
    }
    let rays_per_s = out.rays as f64 / (out.render_ms / 1e3).max(1e-9);
    say(format!(
        "render    {}{}, {}×{}, {} spp: {:.1} ms, {:.2} M rays ({:.2} M rays/s)",
        backend.name(),
        adapter.as_deref().map(|a| format!(" ({a})")).unwrap_or_default(),
        settings.width,
        settings.height,
        settings.spp,
        out.render_ms,
        out.rays as f64 / 1e6,
        rays_per_s / 1e6
    ));
    if nan_pixels > 0 {
        eprintln!("warning: {nan_pixels} pixels are NaN or infinite");
    }
    out.image.save(&args.output)?;
    let wrote = format!("wrote     {}", args.output.display());
    if args.output_arg.is_none() {
        // A name kdray chose: said even with --quiet.
        out!("{wrote}");
    } else {
        say(wrote);
    }
    let mut error = None;
    if let Some((path, r)) = &reference {
        let (m, _) = metrics::compare(&out.image, r).with_context(|| format!("comparing with {}", path.display()))?;
        // The result the user asked for: printed even with --quiet.
        out!("vs ref    {}: {m} at {:.1} ms", path.display(), out.render_ms);
        error = Some(m);
        if is_png(path) {
            say(format!("note      {} is 8-bit sRGB: {PNG_NOTE}", path.display()));
        }
    }

    if let Some(path) = &args.stats_json {
        let tree = prepared.tree.as_ref();
        let stats = RenderStats {
            scene: args.input.display().to_string(),
            backend,
            backend_requested: args.backend,
            backend_note,
            adapter,
            accel: args.accel,
            triangles: prepared.scene.triangles.len(),
            spheres: prepared.scene.spheres.len(),
            lights: prepared.scene.lights.len(),
            nodes: tree.map_or(0, |t| t.stats.nodes),
            leaves: tree.map_or(0, |t| t.stats.leaves),
            max_depth: tree.map_or(0, |t| t.max_depth),
            sah_cost: tree.map_or(0.0, |t| t.stats.sah_cost),
            kd_build: tree.map(|_| args.kd_build),
            load_ms,
            build_ms: prepared.build_ms,
            setup_ms,
            render_ms: out.render_ms,
            rays: out.rays,
            rays_per_s,
            integrator: settings.integrator,
            spp: settings.spp,
            width: settings.width,
            height: settings.height,
            nan_pixels,
            features,
            reference: reference.as_ref().map(|(p, _)| p.display().to_string()),
            error,
        };
        let json = serde_json::to_string_pretty(&stats)?;
        std::fs::write(path, json + "\n").with_context(|| format!("{}: cannot write stats", path.display()))?;
    }
    Ok(())
}

/// Largest image side, in pixels (the scene loader's limit).
const MAX_SIDE: u32 = scene::MAX_IMAGE_SIDE;

/// Command-line overrides bypass the scene loader's checks: repeat the
/// image-size bound (the option parsers only refuse zero and non-numbers).
fn check_settings(s: &kdray::scene::RenderSettings) -> Result<()> {
    if s.width == 0 || s.height == 0 || s.width > MAX_SIDE || s.height > MAX_SIDE {
        bail!(
            "image size {}×{} is out of range (1 to {MAX_SIDE} per side)",
            s.width,
            s.height
        );
    }
    Ok(())
}

/// Opens the renderer for `backend` ([`kdray::render::open`], which owns
/// the choice and its fallback rules) and renders.
fn render_with(
    prepared: &PreparedScene,
    settings: &kdray::scene::RenderSettings,
    backend: Backend,
    progress: &(dyn Fn(u64, u64) + Sync),
    say: &dyn Fn(String),
) -> Result<RenderRun> {
    let opened = kdray::render::open(backend, prepared, None)?;
    if let Some(note) = &opened.note {
        say(format!("backend   {note}"));
    }
    let mut renderer = opened.renderer;
    let out = renderer.render(prepared, settings, progress, Some(&INTERRUPTED))?;
    Ok(RenderRun {
        backend: renderer.backend(),
        note: opened.note,
        adapter: renderer.adapter(),
        features: renderer.features().map(serde_json::to_value).transpose()?,
        setup_ms: opened.setup_ms,
        out,
    })
}

/// What [`render_with`] ran, and its result.
struct RenderRun {
    backend: Backend,
    /// Why `auto` chose `backend`.
    note: Option<String>,
    adapter: Option<String>,
    features: Option<serde_json::Value>,
    /// GPU device, uploads and pipeline (the driver's compile included):
    /// the time before the first sample, not part of `out.render_ms`.
    setup_ms: f64,
    out: RenderOutput,
}

fn cmd_view(a: ViewArgs) -> Result<()> {
    if cfg!(not(feature = "viewer")) {
        bail!("this kdray was built without the viewer (cargo feature `viewer`, on by default)");
    }
    use kdray::viewer::ViewOptions;
    if let Some(n) = a.frames {
        // An automated run reads no saved state, so it has no last scene.
        if a.input.is_none() {
            bail!("--frames {n} needs a scene file or model to view");
        }
    }
    if let Some(path) = &a.screenshot {
        check_output_path(path)?;
    }
    // On Linux and the BSDs a window needs X11 or Wayland (macOS and
    // Windows have no such variables).
    #[cfg(all(unix, not(target_os = "macos")))]
    if ["DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"]
        .iter()
        .all(|v| std::env::var_os(v).is_none())
    {
        bail!("kdray view needs a display (X11 or Wayland; none is set); for an automated run use xvfb-run");
    }
    let options = ViewOptions {
        input: a.input,
        width: a.width,
        height: a.height,
        backend: a.backend,
        mode: a.mode,
        frames: a.frames,
        screenshot: a.screenshot,
        timeout_s: a.timeout,
        up: a.up,
        camera: a.camera.change(),
    };
    #[cfg(feature = "viewer")]
    return kdray::viewer::run(options);
    #[cfg(not(feature = "viewer"))]
    {
        let _ = options;
        unreachable!("refused at the top")
    }
}

fn cmd_adapters() -> Result<()> {
    let adapters = kdray::gpu::list_adapters();
    if adapters.is_empty() {
        bail!(kdray::gpu::NO_ADAPTER);
    }
    for a in adapters {
        out!("{a}");
    }
    // The rule `--backend auto` follows (kdray::render::open).
    let best = kdray::gpu::context::best_adapter_info().ok();
    out!(
        "auto      {} ({})",
        kdray::render::auto_choice(best.as_ref()).name(),
        match &best {
            Some(i) if i.device_type == wgpu::DeviceType::Cpu => format!(
                "the best adapter, {}, is a software rasterizer: the CPU renderer is faster",
                i.name
            ),
            Some(i) => format!("the best adapter, {}, is a hardware GPU", i.name),
            None => "no adapter".into(),
        }
    );
    Ok(())
}

/// `1 light`, `3 lights`.
fn plural(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

/// True for a `.png` path (8-bit, clamped), by extension.
/// Why RMSE against a PNG is not the radiance error (`render --reference`,
/// `diff`).
const PNG_NOTE: &str = "a PNG holds radiance clamped to [0, 1], so RMSE and relMSE include the radiance above 1 \
                        it cannot hold (PSNR and FLIP compare clamped values); EXR images give the radiance error";

/// True for a `.png` path (any case).
fn is_png(path: &std::path::Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("png"))
}

fn cmd_diff(args: DiffArgs) -> Result<()> {
    if let Some(out) = &args.out {
        check_output_path(out)?;
        check_distinct(
            out,
            "difference image",
            &[("test image", &args.a), ("reference image", &args.b)],
        )?;
    }
    let a = Image::load(&args.a)?;
    let b = Image::load(&args.b)?;
    let (m, map) = metrics::compare(&a, &b)
        .with_context(|| format!("comparing {} with {}", args.a.display(), args.b.display()))?;
    if args.json {
        out!("{}", serde_json::to_string_pretty(&m)?);
    } else {
        out!("{m}");
        if is_png(&args.a) || is_png(&args.b) {
            out!("note: {PNG_NOTE}");
        }
    }
    if let Some(out) = &args.out {
        let mut img = Image::new(a.width, a.height);
        for (p, c) in img.pixels.iter_mut().zip(map.chunks_exact(3)) {
            *p = kdray::math::Vec3::new(
                kdray::image::srgb8_to_linear(c[0]),
                kdray::image::srgb8_to_linear(c[1]),
                kdray::image::srgb8_to_linear(c[2]),
            );
        }
        img.save(out)?;
    }
    // Identical images have a FLIP error of exactly 0, which exceeds no
    // threshold; a mean too small for 4 decimals is printed in full, with
    // the number of pixels that differ (not as "0.0000 exceeds 0").
    if let Some(max) = args.max_flip
        && !m.identical()
        && m.flip_mean > max
    {
        eprintln!(
            "FLIP mean {} exceeds --max-flip {max} ({} of {} differ)",
            metrics::fmt_small(m.flip_mean, 4),
            plural(m.differing_pixels as usize, "pixel", "pixels"),
            m.pixels
        );
        std::process::exit(1);
    }
    Ok(())
}

/// Points Mesa's on-disk shader cache at a fresh, empty folder for this
/// process (unless the user set `MESA_SHADER_CACHE_DIR` themselves), so that
/// the bench's pipeline build times include the driver's compile: with a
/// warm cache a kernel compiled by an earlier run builds in ~60 ms instead
/// of ~0.5–1 s, and the specialization table compared cache states. Returns
/// the folder to remove afterwards.
///
/// Not `MESA_SHADER_CACHE_DISABLE`: with it llvmpipe recompiles kernels
/// while rendering (measured: `scenes/cornell.toml` 5.1 s instead of 1.4 s,
/// 56 % of the time in LLVM), which would falsify every render figure.
#[allow(unsafe_code)]
fn fresh_driver_shader_cache() -> Option<PathBuf> {
    if std::env::var_os("MESA_SHADER_CACHE_DIR").is_some() {
        return None;
    }
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let dir = std::env::temp_dir().join(format!("kdray-bench-mesa-cache-{}-{nanos}", std::process::id()));
    // A folder of that name can only be a leftover: it must not be reused.
    let _ = std::fs::remove_dir_all(&dir);
    // SAFETY: called at the start of `main`, before any other thread
    // exists (no GPU instance, no rayon pool yet), so nothing reads the
    // environment concurrently.
    unsafe { std::env::set_var("MESA_SHADER_CACHE_DIR", &dir) };
    Some(dir)
}

fn cmd_bench(args: BenchArgs) -> Result<()> {
    let mut opts = kdray::bench::BenchOptions::new(args.quick, args.out);
    opts.runs = args.runs.map_or(opts.runs, |r| r as usize);
    opts.peers = args.peers;
    let report = kdray::bench::run_bench(&opts)?;
    out!("wrote     {}", report.display());
    Ok(())
}

fn cmd_converge(args: ConvergeArgs) -> Result<()> {
    let backends = match args.backend.as_str() {
        "auto" => vec![Backend::Auto],
        "gpu" => vec![Backend::Gpu],
        "cpu" => vec![Backend::Cpu],
        _ => vec![Backend::Gpu, Backend::Cpu],
    };
    let opts = kdray::bench::ConvergeOptions {
        scene: args.scene,
        reference: args.reference,
        backends,
        time_budget_s: args.time_budget,
        max_spp: args.max_spp,
        reference_spp: args.reference_spp,
        width: args.width,
        height: args.height,
        out: args.out,
    };
    let run = kdray::bench::run_converge(&opts)?;
    let curves = &run.curves;
    out!("{}", run.note);
    for c in curves {
        let fmt = |s: Option<f64>| s.map_or("n/a".to_string(), |v| format!("{v:.3}"));
        out!(
            "{}: {}, log-log slope vs time: RMSE {} (ideal -0.5), relMSE {} (ideal -1)",
            c.backend.name(),
            plural(c.points.len(), "checkpoint", "checkpoints"),
            fmt(c.rmse_slope),
            fmt(c.rel_mse_slope)
        );
    }
    out!("{}", converge_time_summary(&run, opts.time_budget_s));
    out!("wrote     {}", opts.out.join("converge.csv").display());
    out!("wrote     {}", opts.out.join("converge.svg").display());
    Ok(())
}

/// What `--time-budget` counted and what it did not, then where the time
/// went: the budget bounds each backend's render time, not the command's.
fn converge_time_summary(run: &kdray::bench::converge::ConvergeRun, budget: f64) -> String {
    let mut s = if budget.is_finite() {
        format!(
            "budget    --time-budget {budget} s of render time per backend; counted: the checkpoints' render time; \
             not counted: the reference, GPU setup, error computation\n"
        )
    } else {
        "budget    none (--time-budget inf): checkpoints stop at --max-spp\n".to_owned()
    };
    s += "time     ";
    for c in &run.curves {
        let t = &c.times;
        s += " ";
        s += c.backend.name();
        s += &format!(" render {:.2} s", t.render_s);
        if t.render_s > budget {
            s += " (the first checkpoint alone passed the budget)";
        }
        if c.backend == Backend::Gpu {
            s += &format!(", setup {:.2} s", t.setup_s);
        }
        s += &format!(", error computation {:.2} s", t.metrics_s);
        if t.discarded_batches > 0 {
            s += &format!(
                ", {:.2} s in {} that ended past the budget (discarded)",
                t.discarded_s,
                plural(t.discarded_batches as usize, "batch", "batches")
            );
        }
        s += ";";
    }
    s += &format!(
        " reference {:.2} s; whole command {:.2} s",
        run.reference_s, run.total_s
    );
    s
}
