//! Checkpoints of long renders (`render --checkpoint FILE`, `--resume
//! FILE`): a [`State`] of [`crate::progressive`] (exact sums and each
//! tile's sample count) with the identity of the render it belongs to, so
//! that a resumed render ends with the very bits of the uninterrupted one,
//! and a checkpoint of another render is refused with the difference named.
//!
//! The ideas are the part files' ([`crate::shard`]): the render's identity
//! is [`crate::shard::identity`] (the loaded scene, settings, k-d tree,
//! kdray build and backend; with adaptive sampling also its parameters,
//! [`crate::progressive::identity`]), the settings are kept as `key=value`
//! text to name what differs, a BLAKE3 checksum covers everything, and the
//! file is replaced atomically: written to a temporary sibling, flushed to
//! the disk (`fsync`), renamed over the old one and the folder flushed, so
//! that a process killed at any moment leaves the previous checkpoint or
//! the new one, never half of one.
//!
//! Layout (all integers little-endian):
//!
//! ```text
//! KDRAY CHECKPOINT 1\n
//! key value\n …          text header: version, build, backend, identity,
//! \n                     scene, settings, adaptive, image, spp, rows,
//!                        samples, tile, tiles, rays, render_ms, payload
//! tiles                  per tile: n u32, n_half u32, done u8,
//!                        has_error u8, error f32 (14 bytes)
//! sums                   per pixel of the rows: 12 u32 (PixelSum::limbs)
//! half sums              the same again, adaptive sampling only
//! BLAKE3                 32 bytes, of everything above
//! ```

use crate::accum::PixelSum;
use crate::progressive::{Adaptive, State, TILE, TileState};
use crate::render::{Backend, Region};
use crate::scene::RenderSettings;
use anyhow::{Context, Result, anyhow, bail};
use std::io::{BufReader, BufWriter, Read, Write};
use std::ops::Range;
use std::path::Path;

const MAGIC: &str = "KDRAY CHECKPOINT 1\n";
/// The text header's largest size (a scene path and the settings).
const MAX_HEADER: usize = 1 << 16;
const TILE_BYTES: u64 = 14;
const SUM_BYTES: u64 = 48;

/// What render a checkpoint belongs to (its text header).
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    /// kdray's version and build (`KDRAY_BUILD_ID`).
    pub version: String,
    pub build: String,
    pub backend: Backend,
    /// [`crate::progressive::identity`] of the render.
    pub identity: String,
    /// The scene as the user named it, and its settings as `key=value`
    /// entries ([`crate::progressive::summary`]): for messages.
    pub scene: String,
    pub settings: String,
    /// Samples per pixel the render asks for (the state holds a range of
    /// them, the whole unless it is a shard's).
    pub spp: u32,
    /// The command line that made it and the folder it ran in, so that
    /// `kdray render --resume FILE` alone can run it again (not part of
    /// the identity).
    pub command: Vec<String>,
    pub cwd: String,
}

/// A checkpoint: what render it belongs to, and its state.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    pub header: Header,
    pub state: State,
}

impl Header {
    /// The header of this kdray build.
    pub fn new(backend: Backend, identity: String, scene: String, settings: String, spp: u32) -> Self {
        Header {
            version: env!("CARGO_PKG_VERSION").into(),
            build: env!("KDRAY_BUILD_ID").into(),
            backend,
            identity,
            scene,
            settings,
            spp,
            command: Vec::new(),
            cwd: String::new(),
        }
    }

    fn text(&self, s: &State) -> String {
        let one_line = |v: &str| v.replace('\\', "\\\\").replace('\n', "\\n");
        let mut h = String::from(MAGIC);
        let mut kv = |k: &str, v: String| {
            h.push_str(k);
            h.push(' ');
            h.push_str(&one_line(&v));
            h.push('\n');
        };
        kv("version", self.version.clone());
        kv("build", self.build.clone());
        kv("backend", self.backend.name().into());
        kv("identity", self.identity.clone());
        kv("scene", self.scene.clone());
        kv("settings", self.settings.clone());
        kv(
            "adaptive",
            s.adaptive
                .map_or("none".into(), |a| format!("{} {}", a.threshold, a.min_spp)),
        );
        kv("image", format!("{}x{}", s.width, s.height));
        kv("spp", self.spp.to_string());
        kv("rows", format!("{}..{}", s.rows.start, s.rows.end));
        kv("samples", format!("{}..{}", s.samples.start, s.samples.end));
        kv("tile", TILE.to_string());
        kv("tiles", format!("{}x{}", s.tiles_x, s.tiles_y));
        kv("rays", s.rays.to_string());
        // `{:?}` of an f64 reads back to the same bits.
        kv("render_ms", format!("{:?}", s.render_ms));
        kv("payload", payload_bytes(s).to_string());
        kv(
            "command",
            serde_json::to_string(&self.command).expect("strings serialize"),
        );
        kv("cwd", self.cwd.clone());
        h.push('\n');
        h
    }

    /// Fails, naming every difference, unless this checkpoint's header and
    /// `state` belong to the render that `now` and `now_state` (a fresh
    /// state of the render asked for) describe; sums are not compared.
    pub fn check_same_render(&self, state: &State, now: &Header, now_state: &State, path: &Path) -> Result<()> {
        let mut diffs = Vec::new();
        if self.build != now.build || self.version != now.version {
            diffs.push(format!(
                "written by kdray {} (build {}), this is kdray {} (build {}): a checkpoint resumes only with \
                 the build that wrote it (another build's samples may differ in their last bits)",
                self.version,
                short(&self.build),
                now.version,
                short(&now.build)
            ));
        }
        if self.backend != now.backend {
            diffs.push(format!(
                "rendered on the {}, this render is on the {} (`--backend {}` resumes it; the backends' samples \
                 differ in their last bits)",
                self.backend.name(),
                now.backend.name(),
                self.backend.name()
            ));
        }
        let (a, b) = (state, now_state);
        if (a.width, a.height) != (b.width, b.height) {
            diffs.push(format!(
                "image {}×{} against {}×{}",
                a.width, a.height, b.width, b.height
            ));
        }
        if self.spp != now.spp {
            diffs.push(format!("spp {} against {}", self.spp, now.spp));
        }
        if (&a.rows, &a.samples) != (&b.rows, &b.samples) {
            diffs.push(format!(
                "rows {:?} and samples {:?} against {:?} and {:?} (another shard)",
                a.rows, a.samples, b.rows, b.samples
            ));
        }
        if a.adaptive != b.adaptive {
            let d = |x: &Option<Adaptive>| x.map_or("uniform sampling".into(), |x| x.describe());
            diffs.push(format!("{} against {}", d(&a.adaptive), d(&b.adaptive)));
        }
        diffs.extend(crate::shard::summary_diff(&self.settings, &now.settings));
        if self.identity != now.identity {
            if self.scene != now.scene {
                diffs.push(format!("scene {} against {}", self.scene, now.scene));
            }
            if diffs.is_empty() {
                diffs.push(format!(
                    "the scene's content differs (geometry, materials, lights, textures or the k-d tree; render \
                     identity {} against {})",
                    short(&self.identity),
                    short(&now.identity)
                ));
            }
        }
        if !diffs.is_empty() {
            bail!(
                "{}: a checkpoint of another render ({}): {}",
                path.display(),
                self.scene,
                diffs.join("; ")
            );
        }
        Ok(())
    }
}

fn short(s: &str) -> &str {
    &s[..s.len().min(12)]
}

fn payload_bytes(s: &State) -> u64 {
    s.tiles.len() as u64 * TILE_BYTES + (s.sums.len() + s.half.len()) as u64 * SUM_BYTES
}

/// The size of the checkpoint of a render of `region` with `settings`, in
/// bytes (to check that the disk has room before rendering).
pub fn file_bytes(settings: &RenderSettings, region: &Region, adaptive: bool) -> u64 {
    let tiles =
        settings.width.div_ceil(TILE) as u64 * (region.rows.end.div_ceil(TILE) - region.rows.start / TILE) as u64;
    let pixels = region.pixels(settings.width) as u64;
    MAGIC.len() as u64 + 2048 + tiles * TILE_BYTES + pixels * SUM_BYTES * if adaptive { 2 } else { 1 } + 32
}

/// A writer that hashes what it writes.
struct Hashing<W> {
    inner: W,
    hash: blake3::Hasher,
}

impl<W: Write> Write for Hashing<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.hash.update(&buf[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// Writes `ck` to `path` atomically (module notes): a temporary sibling,
/// `fsync`, rename, `fsync` of the folder. On failure the previous file is
/// left as it was and the temporary one removed.
pub fn write(path: &Path, header: &Header, s: &State) -> Result<()> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp.{}", std::process::id()));
    let result = (|| -> std::io::Result<()> {
        let file = std::fs::File::create(&tmp)?;
        let mut w = Hashing {
            inner: BufWriter::with_capacity(1 << 20, file),
            hash: blake3::Hasher::new(),
        };
        w.write_all(header.text(s).as_bytes())?;
        let mut buf = Vec::with_capacity(1 << 16);
        for t in &s.tiles {
            buf.extend(t.n.to_le_bytes());
            buf.extend(t.n_half.to_le_bytes());
            buf.push(t.done as u8);
            buf.push(t.error.is_some() as u8);
            buf.extend(t.error.unwrap_or(0.0).to_bits().to_le_bytes());
            flush_if_full(&mut w, &mut buf)?;
        }
        for sum in s.sums.iter().chain(&s.half) {
            for l in sum.limbs() {
                buf.extend(l.to_le_bytes());
            }
            flush_if_full(&mut w, &mut buf)?;
        }
        w.write_all(&buf)?;
        let hash = w.hash.finalize();
        let mut inner = w.inner;
        inner.write_all(hash.as_bytes())?;
        let file = inner.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(anyhow!(e).context(format!("{}: cannot write the checkpoint", path.display())));
    }
    if let Err(e) = std::fs::rename(&tmp, path) {
        let _ = std::fs::remove_file(&tmp);
        return Err(anyhow!(e).context(format!("{}: cannot move the new checkpoint into place", path.display())));
    }
    // The rename itself reaches the disk with the folder.
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// The inverse of the header's escapes (`\\` for a backslash, `\n` for
/// a newline).
fn unescape(v: &str) -> String {
    let mut out = String::with_capacity(v.len());
    let mut chars = v.chars();
    while let Some(c) = chars.next() {
        if c != '\\' {
            out.push(c);
            continue;
        }
        match chars.next() {
            Some('n') => out.push('\n'),
            Some(o) => out.push(o),
            None => out.push('\\'),
        }
    }
    out
}

fn flush_if_full<W: Write>(w: &mut W, buf: &mut Vec<u8>) -> std::io::Result<()> {
    if buf.len() >= 1 << 16 {
        w.write_all(buf)?;
        buf.clear();
    }
    Ok(())
}

/// Reads a checkpoint written by [`write()`]. Every problem is an error
/// naming `path`: not a checkpoint, a header that does not add up, a file
/// shorter or longer than its header says (truncated by a full disk or a
/// copy cut short), a checksum that does not match.
pub fn read(path: &Path) -> Result<Checkpoint> {
    read_inner(path, true).with_context(|| format!("{}: cannot resume from it", path.display()))
}

/// The header of the checkpoint at `path` (checked as [`read`] checks it,
/// but for the sums and the checksum, which are not read).
pub fn read_header(path: &Path) -> Result<Header> {
    Ok(read_inner(path, false)
        .with_context(|| format!("{}: cannot resume from it", path.display()))?
        .header)
}

fn read_inner(path: &Path, with_sums: bool) -> Result<Checkpoint> {
    crate::image::check_input_file(path, "checkpoint")?;
    let len = std::fs::metadata(path)?.len();
    let mut r = BufReader::with_capacity(1 << 20, std::fs::File::open(path)?);
    // The header, up to its empty line.
    let mut head = Vec::new();
    let mut byte = [0u8; 1];
    while !head.ends_with(b"\n\n") {
        if head.len() >= MAX_HEADER {
            bail!("not a kdray checkpoint (no header end in its first {MAX_HEADER} bytes)");
        }
        if r.read(&mut byte)? == 0 {
            if head.starts_with(MAGIC.as_bytes()) {
                bail!(
                    "the file is truncated: it ends inside its header ({} bytes)",
                    head.len()
                );
            }
            bail!("not a kdray checkpoint (written by `kdray render --checkpoint`)");
        }
        head.push(byte[0]);
        if head.len() == MAGIC.len() && head != MAGIC.as_bytes() {
            bail!("not a kdray checkpoint (written by `kdray render --checkpoint`)");
        }
    }
    let text = std::str::from_utf8(&head).map_err(|_| anyhow!("its header is not UTF-8: a damaged file"))?;
    let mut fields = std::collections::BTreeMap::new();
    for line in text[MAGIC.len()..].lines().filter(|l| !l.is_empty()) {
        let (k, v) = line.split_once(' ').unwrap_or((line, ""));
        fields.insert(k.to_string(), unescape(v));
    }
    let get = |k: &str| -> Result<&String> { fields.get(k).ok_or_else(|| anyhow!("its header has no `{k}`")) };
    let num = |k: &str| -> Result<u64> {
        let v = get(k)?;
        v.parse()
            .map_err(|_| anyhow!("header `{k}` = `{v}` is not a whole number"))
    };
    let pair = |k: &str, sep: &str| -> Result<(u32, u32)> {
        let v = get(k)?;
        let bad = || anyhow!("header `{k}` = `{v}` is not two numbers a{sep}b");
        let (a, b) = v.split_once(sep).ok_or_else(bad)?;
        Ok((a.parse().map_err(|_| bad())?, b.parse().map_err(|_| bad())?))
    };
    let range = |k: &str| -> Result<Range<u32>> {
        let (a, b) = pair(k, "..")?;
        if a >= b {
            bail!("header `{k}` is an empty range {a}..{b}");
        }
        Ok(a..b)
    };
    let backend = match get("backend")?.as_str() {
        "gpu" => Backend::Gpu,
        "cpu" => Backend::Cpu,
        b => bail!("header `backend` = `{b}` is not gpu or cpu"),
    };
    let (width, height) = pair("image", "x")?;
    let max = crate::scene::MAX_IMAGE_SIDE;
    if width == 0 || height == 0 || width > max || height > max {
        bail!("its image {width}×{height} is not 1 to {max} pixels a side");
    }
    let spp = num("spp")? as u32;
    let (rows, samples) = (range("rows")?, range("samples")?);
    if rows.end > height || samples.end > spp {
        bail!("its rows {rows:?} or samples {samples:?} lie outside a {width}×{height}, {spp}-spp render");
    }
    if num("tile")? != TILE as u64 {
        bail!(
            "it was written with {}-pixel tiles, this kdray uses {TILE}",
            get("tile")?
        );
    }
    let adaptive = match get("adaptive")?.as_str() {
        "none" => None,
        v => {
            let bad = || anyhow!("header `adaptive` = `{v}` is not `none` or `THRESHOLD MIN_SPP`");
            let (t, m) = v.split_once(' ').ok_or_else(bad)?;
            Some(Adaptive::new(
                t.parse().map_err(|_| bad())?,
                m.parse().map_err(|_| bad())?,
            )?)
        }
    };
    let settings = RenderSettings {
        width,
        height,
        spp,
        ..Default::default()
    };
    let region = Region {
        samples,
        rows,
        cols: 0..width,
        keep_sums: true,
    };
    let mut state = State::new(&settings, &region, adaptive)?;
    if pair("tiles", "x")? != (state.tiles_x, state.tiles_y) {
        bail!("header `tiles` = `{}` does not match its image", get("tiles")?);
    }
    let payload = num("payload")?;
    if payload != payload_bytes(&state) {
        bail!(
            "header `payload` = {payload} bytes, its image needs {}",
            payload_bytes(&state)
        );
    }
    let want = head.len() as u64 + payload + 32;
    if len < want {
        bail!(
            "the file is truncated: {len} bytes of the {want} its header announces (a full disk, or a copy cut \
             short?); it cannot be resumed"
        );
    }
    if len > want {
        bail!(
            "the file has {} bytes more than its header announces: a damaged file",
            len - want
        );
    }
    state.rays = num("rays")?;
    let ms = get("render_ms")?;
    state.render_ms = ms
        .parse()
        .map_err(|_| anyhow!("header `render_ms` = `{ms}` is not a number"))?;
    let command = get("command")?;
    let header = Header {
        version: get("version")?.clone(),
        build: get("build")?.clone(),
        backend,
        identity: get("identity")?.clone(),
        scene: get("scene")?.clone(),
        settings: get("settings")?.clone(),
        spp,
        command: serde_json::from_str(command)
            .map_err(|_| anyhow!("header `command` = `{command}` is not a list of strings"))?,
        cwd: get("cwd")?.clone(),
    };
    if !with_sums {
        return Ok(Checkpoint { header, state });
    }
    let mut hash = blake3::Hasher::new();
    hash.update(&head);
    let mut read_exact = |buf: &mut [u8]| -> Result<()> {
        r.read_exact(buf).context("the file ended early")?;
        hash.update(buf);
        Ok(())
    };
    let mut tb = [0u8; TILE_BYTES as usize];
    let cap = state.cap();
    for t in &mut state.tiles {
        read_exact(&mut tb)?;
        let u = |i: usize| u32::from_le_bytes(tb[i..i + 4].try_into().expect("4 bytes"));
        *t = TileState {
            n: u(0),
            n_half: u(4),
            done: tb[8] != 0,
            error: (tb[9] != 0).then(|| f32::from_bits(u(10))),
        };
        if t.n > cap || t.n_half > t.n || tb[8] > 1 || tb[9] > 1 {
            bail!(
                "a tile's sample counts ({} of {cap}, {} in halves) do not add up: a damaged file",
                t.n,
                t.n_half
            );
        }
    }
    let mut sb = [0u8; SUM_BYTES as usize];
    let mut limbs = [0u32; 12];
    for sum in state.sums.iter_mut().chain(state.half.iter_mut()) {
        read_exact(&mut sb)?;
        for (l, c) in limbs.iter_mut().zip(sb.chunks_exact(4)) {
            *l = u32::from_le_bytes(c.try_into().expect("4 bytes"));
        }
        *sum = PixelSum::from_limbs(&limbs);
    }
    let mut stored = [0u8; 32];
    r.read_exact(&mut stored).context("the file ended early")?;
    if hash.finalize().as_bytes() != &stored {
        bail!("its contents do not match their checksum: a damaged file");
    }
    Ok(Checkpoint { header, state })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Checkpoint {
        let s = RenderSettings {
            width: 70,
            height: 40,
            spp: 64,
            ..Default::default()
        };
        let region = Region {
            keep_sums: true,
            ..Region::full(&s)
        };
        let mut state = State::new(&s, &region, Some(Adaptive::new(0.02, 8).unwrap())).unwrap();
        for (i, p) in state.sums.iter_mut().enumerate() {
            *p = PixelSum([i as i128 * 12345, -(i as i128), i128::MAX / 3]);
        }
        state.half[5] = PixelSum([1, 2, 3]);
        state.tiles[2] = TileState {
            n: 24,
            n_half: 12,
            done: true,
            error: Some(0.015),
        };
        state.rays = 123456789;
        state.render_ms = 1234.5678;
        let mut header = Header::new(
            Backend::Cpu,
            "ab".repeat(32),
            "scene\nwith newline.toml".into(),
            "seed=1; spp=64".into(),
            64,
        );
        header.command = vec!["kdray".into(), "render".into(), "a b\\c\n".into()];
        header.cwd = "/tmp".into();
        Checkpoint { header, state }
    }

    /// What is written reads back equal; a cut or changed byte anywhere is
    /// refused, saying which.
    #[test]
    fn checkpoints_round_trip_and_damage_is_refused() {
        let dir = std::env::temp_dir().join(format!("kdray-ckpt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.kdck");
        let ck = sample();
        write(&path, &ck.header, &ck.state).unwrap();
        assert_eq!(read(&path).unwrap(), ck);
        assert_eq!(read_header(&path).unwrap(), ck.header);
        let bytes = std::fs::read(&path).unwrap();
        for cut in [0, 10, 100, bytes.len() / 2, bytes.len() - 1] {
            std::fs::write(&path, &bytes[..cut]).unwrap();
            let e = format!("{:#}", read(&path).unwrap_err());
            assert!(
                e.contains("truncated") || (cut < 19 && e.contains("not a kdray checkpoint")),
                "cut at {cut}: {e}"
            );
        }
        let mut flipped = bytes.clone();
        let k = bytes.len() - 100;
        flipped[k] ^= 1;
        std::fs::write(&path, &flipped).unwrap();
        let e = format!("{:#}", read(&path).unwrap_err());
        assert!(e.contains("do not match their checksum"), "{e}");
        let mut longer = bytes.clone();
        longer.push(0);
        std::fs::write(&path, &longer).unwrap();
        assert!(format!("{:#}", read(&path).unwrap_err()).contains("1 bytes more"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Another build, backend, setting or scene is named.
    #[test]
    fn foreign_checkpoints_name_the_difference() {
        let ck = sample();
        let p = Path::new("x.kdck");
        let check = |other: &Checkpoint| {
            ck.header
                .check_same_render(&ck.state, &other.header, &other.state, p)
                .map_err(|e| e.to_string())
        };
        check(&ck).unwrap();
        let mut other = ck.clone();
        other.header.build = "0123456789abcdef".into();
        other.header.backend = Backend::Gpu;
        other.header.settings = "seed=2; spp=64".into();
        let e = check(&other).unwrap_err();
        for part in [
            "(build 0123456789ab)",
            "written by kdray",
            "rendered on the cpu",
            "seed 1 against 2",
        ] {
            assert!(e.contains(part), "`{part}` in {e}");
        }
        let mut other = ck.clone();
        other.header.identity = "cd".repeat(32);
        let e = check(&other).unwrap_err();
        assert!(e.contains("the scene's content differs"), "{e}");
        let mut other = ck.clone();
        other.state.adaptive = None;
        let e = check(&other).unwrap_err();
        assert!(
            e.contains("noise_threshold=0.02; min_spp=8 against uniform sampling"),
            "{e}"
        );
    }
}
