//! Files the CLI reads and writes: output paths checked before any work,
//! paths compared by identity (no render overwrites its own input), the
//! host-memory estimate, the default output name.

use anyhow::{Context, Result, bail};
use std::path::PathBuf;

/// Fails unless `path` can receive an image: a `.png` or `.exr` name in an
/// existing directory, and not itself a directory. Checked before loading
/// and rendering, so a typo does not cost a whole render.
pub(crate) fn check_output_path(path: &std::path::Path) -> Result<()> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("png" | "exr")) {
        bail!("{}: unsupported output format (use .png or .exr)", path.display());
    }
    check_file_path(path, "output")
}

/// Fails unless an output file (the image, `--stats-json`) can be created
/// at `path`: its directory exists and the path is not a directory.
pub(crate) fn check_file_path(path: &std::path::Path, what: &str) -> Result<()> {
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

/// Bytes the writability probe writes ([`check_writable`]): enough to
/// find a full disk (a file system with no free block refuses them), not
/// so much that the check costs time.
const PROBE_BYTES: usize = 64 * 1024;

/// Fails, naming `path` and the reason, unless a file can be written next
/// to it: a temporary file in its folder is created, written
/// ([`PROBE_BYTES`]) and removed, which finds a read-only folder or file
/// system, a folder without write permission, a pseudo-file system such as
/// `/proc`, and a full disk. (Every output is written to a temporary
/// sibling and renamed into place, so the folder is what must be
/// writable.) `what` names the output's role.
pub(crate) fn check_writable(path: &std::path::Path, what: &str) -> Result<()> {
    use std::io::Write;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => std::path::Path::new("."),
    };
    let probe = dir.join(format!(".kdray-write-check.{}.tmp", std::process::id()));
    let result = (|| -> std::io::Result<()> {
        let mut f = std::fs::OpenOptions::new().write(true).create_new(true).open(&probe)?;
        f.write_all(&[0u8; PROBE_BYTES])?;
        f.sync_all()
    })();
    let _ = std::fs::remove_file(&probe);
    if let Err(e) = result {
        let why = match e.raw_os_error() {
            Some(28) => "the disk is full".to_string(),
            Some(30) => format!("{} is on a read-only file system", dir.display()),
            Some(13) | Some(1) => format!("no permission to create files in {}", dir.display()),
            _ => format!("cannot create a file in {} ({e})", dir.display()),
        };
        bail!("{}: cannot write the {what}: {why}", path.display());
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically: a temporary sibling, flushed and
/// renamed into place (a failed write leaves the old file, if any).
pub(crate) fn write_atomic(path: &std::path::Path, bytes: &[u8], what: &str) -> Result<()> {
    use std::io::Write;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp.{}", std::process::id()));
    let result = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(anyhow::Error::new(e).context(format!("{}: cannot write the {what}", path.display())));
    }
    Ok(())
}

/// The file `p` names: the whole path made canonical when it exists
/// (symbolic links followed, as a write would), else its directory (the
/// file may not exist yet).
pub(crate) fn resolved(p: &std::path::Path) -> PathBuf {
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
pub(crate) fn same_file(a: &std::path::Path, b: &std::path::Path) -> bool {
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
pub(crate) fn check_distinct(out: &std::path::Path, what: &str, others: &[(&str, &std::path::Path)]) -> Result<()> {
    for (name, other) in others {
        if same_file(out, other) {
            bail!("{}: the {what} would overwrite the {name}", out.display());
        }
    }
    Ok(())
}

/// Host memory a render needs beyond the scene: per pixel, the running
/// exact sums (48 bytes, [`kdray::accum`]; or the GPU read-back of a band),
/// the final image and the encoded output; a part (`sums`) also keeps the
/// sums (48) and writes them as 15 channels (60).
pub(crate) fn host_image_bytes(width: u32, height: u32, sums: bool) -> u64 {
    width as u64 * height as u64 * (48 + 12 + 16 + if sums { 48 + 60 } else { 0 })
}

/// Host memory of a long render ([`kdray::progressive`]): its state's
/// exact sums (48 bytes a pixel; 96 with adaptive sampling's half
/// buffer), one step's output at most the whole image (the renderer's own
/// sums, its returned sums and image: 108), the final image and the
/// encoded output (28).
pub(crate) fn long_render_bytes(width: u32, height: u32, adaptive: bool) -> u64 {
    width as u64 * height as u64 * (48 + if adaptive { 48 } else { 0 } + 108 + 28)
}

/// Available memory from `/proc/meminfo` (Linux), if it can be read.
pub(crate) fn available_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Environment variable capping the memory `kdray render` may plan to use,
/// in MiB (below what the system has available, e.g. on shared machines).
pub(crate) const MEMORY_LIMIT_ENV: &str = "KDRAY_MEMORY_LIMIT_MIB";

/// Refuses, stating the estimate, a render whose image buffers (and the
/// reference image, if any) would not fit
/// in the available memory (or under `KDRAY_MEMORY_LIMIT_MIB`).
pub(crate) fn check_memory(
    s: &kdray::scene::RenderSettings,
    with_reference: bool,
    sums: bool,
    advice: &str,
) -> Result<()> {
    // A reference image is held through the render: one more f32 RGB image.
    let reference = if with_reference {
        s.width as u64 * s.height as u64 * 12
    } else {
        0
    };
    check_memory_bytes(
        host_image_bytes(s.width, s.height, sums) + reference,
        &format!("a {}×{} render", s.width, s.height),
        advice,
    )
}

/// Refuses, stating the estimate and `advice` (the way out), `what`
/// needing `need` bytes of host memory when that is more than available
/// (or `KDRAY_MEMORY_LIMIT_MIB`).
pub(crate) fn check_memory_bytes(need: u64, what: &str, advice: &str) -> Result<()> {
    let cap = match std::env::var(MEMORY_LIMIT_ENV) {
        Ok(v) => Some(
            v.trim()
                .parse::<u64>()
                .with_context(|| format!("{MEMORY_LIMIT_ENV}={v}: expected a whole number of MiB"))?
                .saturating_mul(1 << 20),
        ),
        Err(_) => None,
    };
    let (limit, limit_what) = match (available_memory(), cap) {
        (Some(a), Some(c)) if c < a => (c, format!("the {MEMORY_LIMIT_ENV} limit")),
        (None, Some(c)) => (c, format!("the {MEMORY_LIMIT_ENV} limit")),
        (Some(a), _) => (a, "the memory available".to_owned()),
        (None, None) => return Ok(()),
    };
    if need > limit {
        bail!(
            "{what} needs about {:.1} MiB of memory for its image buffers, more than {limit_what} ({:.1} MiB): \
             {advice}",
            need as f64 / 1048576.0,
            limit as f64 / 1048576.0
        );
    }
    Ok(())
}

/// The output name when `-o` is not given: the input's file stem with
/// `.png` in the current directory, numbered (`-2`, `-3`, ...) past any
/// file that already exists.
pub(crate) fn default_output(input: &std::path::Path) -> PathBuf {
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

/// The default name of a part (`render --shard K/N` without `-o`):
/// `<stem>-K-of-N.exr` in the current directory. Parts are meant to be
/// rewritten by a rerun of their job, so an existing file is replaced.
pub(crate) fn default_part_output(input: &std::path::Path, shard: kdray::shard::ShardSpec) -> PathBuf {
    let stem = input
        .file_stem()
        .map_or_else(|| "out".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from(format!("{stem}-{}-of-{}.exr", shard.k, shard.n))
}
