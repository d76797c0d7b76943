//! The command line: clap argument types and value parsers (they live in
//! the binary; the library has its own enums with `ALL` and `name`).

use super::render::*;
use anyhow::{Result, bail};
use clap::{Args, Parser, Subcommand};
use kdray::render::{AccelKind, Backend};
use kdray::scene;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "kdray",
    version,
    about = "k-d-tree-accelerated raytracer: WGSL compute on the GPU, Rust reference on the CPU"
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(Subcommand)]
pub(crate) enum Command {
    /// Render a scene file (.toml) or a model (.obj, .ply, .stl, .off, .gltf, .glb) to PNG or EXR.
    // A repeated option takes its last value: `render --resume FILE`
    // without a scene runs the checkpoint's command line with this one's
    // options after it.
    #[command(args_override_self = true)]
    Render(Box<RenderArgs>),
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
    /// Add up the parts of a render (`render --shard K/N`) into one image,
    /// bit-identical to the single render.
    Merge(MergeArgs),
}

#[derive(Args)]
pub(crate) struct MergeArgs {
    /// The part files (`render --shard K/N -o part.exr`), in any order.
    #[arg(required = true)]
    pub(crate) parts: Vec<PathBuf>,
    /// Output image (.png: 8-bit sRGB through --exposure and --tonemap,
    /// .exr: linear f32).
    #[arg(short = 'o', long = "output")]
    pub(crate) output: PathBuf,
    /// Merge even when shards are missing: says which, and divides each
    /// pixel by the samples present (rows no part covers are black).
    #[arg(long)]
    pub(crate) allow_partial: bool,
    /// Print nothing but warnings and errors (on stderr).
    #[arg(short, long)]
    pub(crate) quiet: bool,
    #[command(flatten)]
    pub(crate) tone: super::look::ToneArgs,
}

#[derive(Args)]
pub(crate) struct BenchArgs {
    /// Small sizes, one run (a smoke test: about 10 s on a 2-core machine).
    #[arg(long)]
    pub(crate) quick: bool,
    /// Output folder for report.md, CSV files and SVG plots.
    #[arg(long, default_value = "target/bench")]
    pub(crate) out: PathBuf,
    /// Timed repetitions per figure, 1 to 1000 (default 3, 1 with --quick;
    /// with --viewer: rounds of render then viewer, default 1).
    #[arg(long, allow_negative_numbers = true, value_parser = runs_1_to_1000)]
    pub(crate) runs: Option<u32>,
    /// Compare with peer libraries (obvhs).
    #[arg(long)]
    pub(crate) peers: bool,
    /// Instead of the suite: the viewer's progressive passes against
    /// `render` on this scene (its size), printing both rays/s.
    #[arg(long, value_name = "SCENE")]
    pub(crate) viewer: Option<PathBuf>,
    /// With --viewer: the backend both run on (gpu or cpu).
    #[arg(long, requires = "viewer", default_value = "cpu", value_parser = choice(&Backend::ALL, Backend::name))]
    pub(crate) viewer_backend: Backend,
    /// With --viewer: samples per pixel of both.
    #[arg(long, requires = "viewer", default_value_t = 64, value_parser = at_least::<2>)]
    pub(crate) viewer_spp: u32,
}

#[derive(Args)]
pub(crate) struct ConvergeArgs {
    /// Scene file (.toml) or model (.obj, .ply, .stl, .off, .gltf, .glb).
    pub(crate) scene: PathBuf,
    /// Reference image (EXR/PNG); without it one is rendered on the CPU.
    #[arg(long)]
    pub(crate) reference: Option<PathBuf>,
    /// Backends to measure: auto (a hardware GPU, else the CPU), gpu, cpu,
    /// or both (one curve each).
    #[arg(long, value_parser = ["auto", "gpu", "cpu", "both"], default_value = "auto")]
    pub(crate) backend: String,
    /// Render time per curve, in seconds: each backend's checkpoints (and,
    /// with --adaptive, its adaptive curve's) stop before their summed
    /// render time would pass it (`inf`: --max-spp only). Not counted: the
    /// reference (its cost is said before it is rendered; a kept one is
    /// reused), GPU setup and the error computation (all printed at the
    /// end, with the whole run's time).
    #[arg(long, allow_negative_numbers = true, default_value_t = 10.0, value_parser = positive_seconds)]
    pub(crate) time_budget: f64,
    /// Most samples per pixel per backend.
    #[arg(long, allow_negative_numbers = true, default_value_t = 4096, value_parser = at_least::<1>)]
    pub(crate) max_spp: u32,
    /// Samples per pixel of a self-rendered reference, at least 8
    /// (checkpoints stop at a quarter of it, and a slope needs two; its own
    /// noise is estimated and subtracted).
    #[arg(long, allow_negative_numbers = true, default_value_t = 1024, value_parser = at_least::<8>)]
    pub(crate) reference_spp: u32,
    /// Image width (default: the scene's).
    #[arg(long, allow_negative_numbers = true, value_parser = at_least::<1>)]
    pub(crate) width: Option<u32>,
    /// Image height (default: the scene's).
    #[arg(long, allow_negative_numbers = true, value_parser = at_least::<1>)]
    pub(crate) height: Option<u32>,
    /// Output folder for converge.csv, converge.svg (and with --adaptive
    /// adaptive.csv, summary.md) and a self-rendered reference (kept there
    /// for later runs). Default: `<scene name>-converge` in the current
    /// folder.
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Also measure adaptive sampling (`render --noise-threshold`): a
    /// second curve per backend, its threshold divided by √2 at each checkpoint,
    /// within a budget of its own, and the two compared at equal time.
    #[arg(long)]
    pub(crate) adaptive: bool,
    /// With --adaptive: samples every pixel gets before its tile is first
    /// judged (as `render --min-spp`).
    #[arg(long, requires = "adaptive", default_value_t = kdray::progressive::DEFAULT_MIN_SPP, value_parser = at_least::<2>)]
    pub(crate) min_spp: u32,
    /// Also denoise every checkpoint (Open Image Denoise; a kdray built
    /// with --features denoise): a denoised curve per backend beside the
    /// noisy one, its time including the AOV pass and the denoising.
    #[arg(long)]
    pub(crate) denoise: bool,
}

#[derive(Args)]
pub(crate) struct ViewArgs {
    /// Scene file (.toml) or model (.obj, .ply, .stl, .off, .gltf, .glb); without one, the last scene viewed.
    pub(crate) input: Option<PathBuf>,
    /// Image width at 100 % resolution, 8 to 16384 (default: the scene's).
    #[arg(long, allow_negative_numbers = true, value_parser = view_side)]
    pub(crate) width: Option<u32>,
    /// Image height at 100 % resolution, 8 to 16384 (default: the scene's).
    #[arg(long, allow_negative_numbers = true, value_parser = view_side)]
    pub(crate) height: Option<u32>,
    /// Renderer: auto (a hardware GPU, else the CPU), gpu or cpu (default:
    /// the last one used, auto at first).
    #[arg(long, value_parser = choice(&Backend::ALL, Backend::name))]
    pub(crate) backend: Option<Backend>,
    /// Start in a debug view.
    #[arg(long, value_parser = choice(&kdray::viewer::ViewMode::ALL, kdray::viewer::ViewMode::name))]
    pub(crate) mode: Option<kdray::viewer::ViewMode>,
    /// Automated runs: quit after this many samples per pixel (state is not persisted).
    #[arg(long, allow_negative_numbers = true, value_parser = at_least::<1>)]
    pub(crate) frames: Option<u32>,
    /// With --frames: save the accumulated image here before quitting
    /// (.png: sRGB 8-bit, .exr: linear f32).
    #[arg(long, requires = "frames")]
    pub(crate) screenshot: Option<PathBuf>,
    /// With --frames: fail after this many seconds.
    #[arg(long, requires = "frames", allow_negative_numbers = true, default_value_t = 120, value_parser = timeout_seconds)]
    pub(crate) timeout: u64,
    /// For a model: the axis of the file that points up (as `render --up`).
    #[arg(long, allow_hyphen_values = true, value_parser = parse_up_axis)]
    pub(crate) up: Option<scene::UpAxis>,
    #[command(flatten)]
    pub(crate) camera: CameraArgs,
    #[command(flatten)]
    pub(crate) tone: super::look::ToneArgs,
}

/// A parser for one of the library's named choices (`all`, spelled by
/// `name`): the command line's argument types stay in the binary, the
/// choices in the library.
pub(crate) fn choice<T: Copy + Send + Sync + 'static>(
    all: &'static [T],
    name: fn(T) -> &'static str,
) -> impl clap::builder::TypedValueParser<Value = T> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(all.iter().map(|&t| name(t)))
        .map(move |s| *all.iter().find(|&&t| name(t) == s).expect("a possible value"))
}

/// The camera flags of `render` and `view` ([`scene::CameraChange`]).
#[derive(Args, Clone, Copy, Debug, Default)]
pub(crate) struct CameraArgs {
    /// Camera position, `X,Y,Z` (excludes the orbit flags).
    #[arg(long, allow_hyphen_values = true, value_parser = parse_vec3, conflicts_with_all = ["azimuth", "elevation", "distance"])]
    pub(crate) eye: Option<kdray::math::Vec3>,
    /// The point the camera looks at (and orbits about), `X,Y,Z`.
    #[arg(long, allow_hyphen_values = true, value_parser = parse_vec3)]
    pub(crate) look_at: Option<kdray::math::Vec3>,
    /// Vertical field of view in degrees (0 to 180, exclusive).
    #[arg(long, allow_negative_numbers = true, value_parser = parse_f32)]
    pub(crate) fov: Option<f32>,
    /// Orbit: degrees about the up axis from the scene's camera,
    /// counter-clockwise seen from above (a bare model is seen from the
    /// front, +z: 90 views it from +x, 180 from behind).
    #[arg(long, allow_negative_numbers = true, value_parser = parse_f32)]
    pub(crate) azimuth: Option<f32>,
    /// Orbit: degrees above the horizontal plane through the look-at point,
    /// -89 to 89 (a bare model is seen from 19.3°).
    #[arg(long, allow_negative_numbers = true, value_parser = parse_f32)]
    pub(crate) elevation: Option<f32>,
    /// Orbit: distance from the look-at point in radii of the objects'
    /// bounding sphere, ground left out (a bare model is framed from 3.44).
    #[arg(long, allow_negative_numbers = true, value_parser = parse_f32)]
    pub(crate) distance: Option<f32>,
}

impl CameraArgs {
    pub(crate) fn change(&self) -> scene::CameraChange {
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
pub(crate) fn parse_f32(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("`{s}` is not a finite number")),
    }
}

/// `--eye`, `--look-at`: three finite numbers, `X,Y,Z`.
pub(crate) fn parse_vec3(s: &str) -> Result<kdray::math::Vec3, String> {
    let parts: Vec<&str> = s.split(',').collect();
    let [x, y, z] = parts[..] else {
        return Err(format!("`{s}` is not three numbers X,Y,Z"));
    };
    Ok(kdray::math::Vec3::new(parse_f32(x)?, parse_f32(y)?, parse_f32(z)?))
}

#[derive(Args)]
pub(crate) struct RenderArgs {
    /// Scene file (.toml), or a model (.obj, .ply, .stl, .off, .gltf, .glb) to render with a default camera,
    /// ground plane and area light. Without one, `--resume FILE` runs the
    /// command line that wrote the checkpoint (in the folder it ran in),
    /// with this one's options after it.
    #[arg(required_unless_present = "resume")]
    pub(crate) input: Option<PathBuf>,
    /// Output image; the extension picks the format (.png: 8-bit sRGB
    /// through --exposure and --tonemap, .exr: linear f32). Default: the
    /// input's name with .png, in the current
    /// directory (bunny.obj → bunny.png), or bunny-2.png etc. when that
    /// file exists: a file you did not name is never overwritten.
    #[arg(short = 'o', long = "output")]
    pub(crate) output_arg: Option<PathBuf>,
    /// `output_arg`, or the default name (resolved by `cmd_render`).
    #[arg(skip)]
    pub(crate) output: PathBuf,
    /// Renderer: auto (the default) renders on a hardware GPU and otherwise
    /// on the CPU (no adapter, or only a software one such as llvmpipe,
    /// which is slower than the CPU renderer), saying which and why; gpu
    /// forces the GPU, software or not, and never falls back.
    #[arg(long, default_value = "auto", value_parser = choice(&Backend::ALL, Backend::name))]
    pub(crate) backend: Backend,
    /// Image width (default: the scene's).
    #[arg(long, allow_negative_numbers = true, value_parser = at_least::<1>)]
    pub(crate) width: Option<u32>,
    /// Image height (default: the scene's).
    #[arg(long, allow_negative_numbers = true, value_parser = at_least::<1>)]
    pub(crate) height: Option<u32>,
    /// Samples per pixel.
    #[arg(long, allow_negative_numbers = true, value_parser = at_least::<1>)]
    pub(crate) spp: Option<u32>,
    /// For a model: the axis of the file that points up (x, y, z, -x,
    /// -y, -z; default y). Z-up exports otherwise render lying on their back.
    #[arg(long, allow_hyphen_values = true, value_parser = parse_up_axis)]
    pub(crate) up: Option<scene::UpAxis>,
    #[command(flatten)]
    pub(crate) camera: CameraArgs,
    /// For a model: also write the scene kdray generates around it
    /// (camera, ground, lights, settings and the mesh path, with the changes
    /// of the flags) as a TOML scene file, to edit and render again; the
    /// render of that file is the same image.
    #[arg(long)]
    pub(crate) write_scene: Option<PathBuf>,
    /// Seed of the sample sequence (same scene and seed: same image).
    #[arg(long, allow_negative_numbers = true, value_parser = at_least::<0>)]
    pub(crate) seed: Option<u32>,
    /// Maximum ray segments per camera sample (whitted: 1 = no
    /// reflection/refraction; path: scattering vertices, 1 = direct light).
    #[arg(long, allow_negative_numbers = true, value_parser = at_least::<1>)]
    pub(crate) max_depth: Option<u32>,
    /// Light transport: path (path tracing: indirect light, emission, the
    /// background as a sky; both backends) or whitted (the original
    /// report's model). Default: the scene's `[render] integrator`
    /// (whitted when absent; path for a bare model).
    #[arg(long, value_parser = choice(&scene::Integrator::ALL, scene::Integrator::name))]
    pub(crate) integrator: Option<scene::Integrator>,
    /// Acceleration structure (`none` = brute force, for comparisons).
    #[arg(long, default_value = "kd", value_parser = choice(&AccelKind::ALL, AccelKind::name))]
    pub(crate) accel: AccelKind,
    /// How the k-d tree chooses its planes: the exact SAH sweep or binned
    /// SAH (about half the build time on large scenes; its trees' SAH cost
    /// is lower on some scenes and higher on others, see docs/bench).
    #[arg(long, default_value = "exact", value_parser = choice(&kdray::kdtree::BuildMethod::ALL, kdray::kdtree::BuildMethod::name))]
    pub(crate) kd_build: kdray::kdtree::BuildMethod,
    /// Write the render's figures as JSON to this file.
    #[arg(long)]
    pub(crate) stats_json: Option<PathBuf>,
    /// Reference image (PNG/EXR): print the error of this render against it.
    #[arg(long)]
    pub(crate) reference: Option<PathBuf>,
    /// Print nothing but warnings and errors (on stderr).
    #[arg(short, long)]
    pub(crate) quiet: bool,
    /// On Ctrl-C, stop at the next pass and write the samples accumulated
    /// so far (each pixel normalized by its own sample count). Without it,
    /// Ctrl-C leaves the output file untouched. Either way the exit status
    /// is 130; a second Ctrl-C exits at once.
    #[arg(long, conflicts_with = "shard")]
    pub(crate) save_partial: bool,
    /// Render only the K-th of N parts of the image (K from 1 to N) and
    /// write it as a part file (.exr: the exact sums and the render's
    /// identity) for `kdray merge`; default output `<input>-K-of-N.exr`,
    /// replaced if it exists (a rerun of a shard's job rewrites its part).
    /// Run the N parts anywhere (GNU parallel, a Slurm array:
    /// docs/distributed.md); the merge is bit-identical to the single
    /// render on the same backend.
    #[arg(long, value_name = "K/N", conflicts_with_all = ["reference"])]
    pub(crate) shard: Option<String>,
    /// How --shard splits: samples (every pixel, spp/N samples each) or
    /// tiles (bands of height/N whole rows, all samples: for images too
    /// large for one machine).
    #[arg(long, requires = "shard", default_value = "samples", value_parser = choice(&kdray::shard::ShardBy::ALL, kdray::shard::ShardBy::name))]
    pub(crate) shard_by: kdray::shard::ShardBy,
    #[command(flatten)]
    pub(crate) look: super::look::RenderLookArgs,
    #[command(flatten)]
    pub(crate) outputs: super::look::OutputArgs,
    /// Render whole passes (one sample of every pixel each) until this much
    /// render time is up: a pass that would end past it is not started.
    /// `90`, `90s`, `1.5m`, `2h`, `1h30m`. The output and --stats-json say
    /// how many samples it got; with --checkpoint the render can be resumed
    /// for more.
    #[arg(long, value_name = "DURATION", value_parser = parse_duration, conflicts_with = "shard")]
    pub(crate) time_limit: Option<f64>,
    /// Adaptive sampling: each 32-pixel tile stops once its estimated noise
    /// (Cycles' estimate from two halves of its samples: the RMS over its
    /// pixels of |A − B|-based standard error / √brightness) is below X
    /// (e.g. 0.01), or at --spp. Deterministic for a seed; tile shards
    /// (`--shard-by tiles`) merge to the same bits.
    #[arg(long, value_name = "X", allow_negative_numbers = true, value_parser = parse_threshold)]
    pub(crate) noise_threshold: Option<f32>,
    /// With --noise-threshold: samples every pixel gets before its tile is
    /// first judged (even, at least 2; default 16).
    #[arg(long, requires = "noise_threshold", allow_negative_numbers = true, value_parser = at_least::<2>)]
    pub(crate) min_spp: Option<u32>,
    /// Write the render's exact sums to FILE as it goes (atomically: a
    /// killed process leaves the last complete checkpoint), and when it is
    /// interrupted or its time limit ends it; `--resume FILE` continues it
    /// to the same bits as an uninterrupted render.
    #[arg(long, value_name = "FILE")]
    pub(crate) checkpoint: Option<PathBuf>,
    /// How often to write the checkpoint (render time; default 60s): a
    /// `kill -9` loses at most this much.
    #[arg(long, value_name = "DURATION", value_parser = parse_duration)]
    pub(crate) checkpoint_every: Option<f64>,
    /// Continue the render of this checkpoint (the same scene, settings,
    /// kdray build and backend, else it is refused, naming the
    /// difference); new checkpoints go to --checkpoint, by default this
    /// file.
    #[arg(long, value_name = "FILE")]
    pub(crate) resume: Option<PathBuf>,
    /// The command line as run (for the checkpoint).
    #[arg(skip)]
    pub(crate) argv: Vec<String>,
}

#[derive(Args)]
pub(crate) struct DiffArgs {
    /// Test image.
    pub(crate) a: PathBuf,
    /// Reference image.
    pub(crate) b: PathBuf,
    /// Write the FLIP error map (magma false colour) here.
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Print the metrics as JSON.
    #[arg(long)]
    pub(crate) json: bool,
    /// Exit with status 1 when the mean FLIP error exceeds this (0 to 1).
    #[arg(long, allow_negative_numbers = true, value_parser = unit_interval)]
    pub(crate) max_flip: Option<f64>,
}

/// Loads a scene file, or a model turned by `up` and framed.
pub(crate) fn load_input(input: &std::path::Path, up: Option<scene::UpAxis>) -> Result<scene::LoadedScene> {
    Ok(match up {
        Some(up) if scene::is_model_file(input) => scene::scene_for_model_up(input, up)?,
        Some(_) => bail!(
            "--up applies to models (.obj, .ply, .stl, .off, .gltf, .glb); a scene file turns its meshes with `rotate` or a mesh's `up` ({})",
            input.display()
        ),
        None => scene::load_scene_or_model(input)?,
    })
}

/// `render --up`: an axis name (see [`scene::UpAxis`]'s `FromStr`).
pub(crate) fn parse_up_axis(s: &str) -> Result<scene::UpAxis, String> {
    s.parse()
}

/// `bench --runs`: 1 to 1000.
pub(crate) fn runs_1_to_1000(s: &str) -> Result<u32, String> {
    let v = at_least::<1>(s)?;
    if v <= 1000 {
        Ok(v)
    } else {
        Err(format!("{v} is above the maximum, 1000"))
    }
}

/// `--max-flip`: a number in [0, 1] (FLIP's range; NaN would never fail).
pub(crate) fn unit_interval(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{s} is outside 0 to 1 (FLIP errors lie in that range)"))
    }
}

/// `--time-budget`: seconds above 0 (`inf`: stop at `--max-spp` only).
pub(crate) fn positive_seconds(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{s}: expected a number of seconds above 0 (or inf)"))
    }
}

/// A duration: a number of seconds, or numbers with units `ms`, `s`,
/// `m`, `h` (`90`, `90s`, `1.5m`, `1h30m`); above 0 and finite.
pub(crate) fn parse_duration(s: &str) -> Result<f64, String> {
    let err = || format!("`{s}` is not a duration (e.g. 90, 90s, 1.5m, 2h, 1h30m)");
    let t = s.trim();
    if let Ok(v) = t.parse::<f64>() {
        return if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(format!("{s}: expected a duration above 0"))
        };
    }
    let mut total = 0.0;
    let mut rest = t;
    while !rest.is_empty() {
        let num_end = rest.find(|c: char| !(c.is_ascii_digit() || c == '.')).ok_or_else(err)?;
        let v: f64 = rest[..num_end].parse().map_err(|_| err())?;
        rest = &rest[num_end..];
        let unit_end = rest
            .find(|c: char| c.is_ascii_digit() || c == '.')
            .unwrap_or(rest.len());
        total += v * match &rest[..unit_end] {
            "ms" => 1e-3,
            "s" => 1.0,
            "m" | "min" => 60.0,
            "h" => 3600.0,
            _ => return Err(err()),
        };
        rest = &rest[unit_end..];
    }
    if total.is_finite() && total > 0.0 {
        Ok(total)
    } else {
        Err(format!("{s}: expected a duration above 0"))
    }
}

/// `--noise-threshold`: a finite number above 0.
pub(crate) fn parse_threshold(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{s}` is not a noise threshold (a number above 0, e.g. 0.01)")),
    }
}

/// `--width`/`--height` of the viewer: 8 (its smallest view) to 16384 (as
/// `render` allows).
pub(crate) fn view_side(s: &str) -> Result<u32, String> {
    let v = at_least::<8>(s)?;
    if v <= MAX_SIDE {
        Ok(v)
    } else {
        Err(format!("{v} is above the maximum, {MAX_SIDE}"))
    }
}

/// `view --timeout`: whole seconds, at least 1.
pub(crate) fn timeout_seconds(s: &str) -> Result<u64, String> {
    at_least::<1>(s).map(u64::from)
}

/// A whole number of at least `MIN` (clap's own range message prints the
/// type's upper bound: "0 is not in 1..=4294967295").
pub(crate) fn at_least<const MIN: u32>(s: &str) -> Result<u32, String> {
    match s.parse::<i128>() {
        Ok(v) if v < MIN as i128 => Err(format!("{v} is below the minimum, {MIN}")),
        Ok(v) => u32::try_from(v).map_err(|_| format!("{v} is above the maximum, {}", u32::MAX)),
        Err(_) => Err(format!("`{s}` is not a whole number")),
    }
}
