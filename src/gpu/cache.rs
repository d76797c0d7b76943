//! The pipeline cache on disk: the driver's compiled kernel kept between
//! runs, so that the second run of a scene compiles nothing where the
//! driver takes wgpu's cache data (`wgpu::PipelineCache`; Vulkan only in
//! wgpu 30, and only on devices opened with `Features::PIPELINE_CACHE`).
//!
//! One file per kernel and adapter: the name and the header hold a hash of
//! the adapter (vendor, device, driver and its version, wgpu's cache key)
//! and of the kernel (its composed WGSL, entry point and runtime-checks
//! mode, so the feature set, stack and tree depth are all in it). The
//! files live in `$XDG_CACHE_HOME/kdray` or `~/.cache/kdray`
//! (`KDRAY_PIPELINE_CACHE=off` turns the cache off). A file that is
//! truncated, corrupted (its data's hash differs) or written for another
//! adapter or kernel is ignored with a note on stderr and replaced; a file
//! is written to a temporary name and renamed over the old one, so a
//! reader never sees half of it (two processes writing at once: the last
//! rename wins, both files whole).

use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// `KDRAY_PIPELINE_CACHE=off` turns the disk cache off.
pub const PIPELINE_CACHE_ENV: &str = "KDRAY_PIPELINE_CACHE";

const MAGIC: &[u8; 8] = b"KDRAYPC\0";
const VERSION: u32 = 1;
/// Magic, version, key hash, data length, data hash.
const HEADER_BYTES: usize = 8 + 4 + 32 + 8 + 32;

/// What a pipeline build did with the disk cache.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CacheUse {
    /// No disk cache (off, unsupported by the device, or not asked for).
    #[default]
    Off,
    /// No file for this kernel yet: compiled, and the file written.
    Miss,
    /// A valid file was handed to the driver.
    Loaded,
    /// A file was there but ignored (the note says why); compiled, and the
    /// file replaced.
    Ignored,
}

/// The disk cache of one adapter.
pub struct PipelineDiskCache {
    dir: PathBuf,
    /// What identifies the adapter and driver (hashed into every key).
    adapter_key: String,
    notes: Mutex<Vec<String>>,
}

impl PipelineDiskCache {
    /// The cache for the adapter of `info` in the user's cache directory,
    /// or `None` when it is off, the backend has no application-managed
    /// cache (`wgpu::util::pipeline_cache_key`), `features` (the device's)
    /// lack `PIPELINE_CACHE`, or no cache directory is known.
    pub fn for_adapter(info: &wgpu::AdapterInfo, features: wgpu::Features) -> Option<Self> {
        if std::env::var(PIPELINE_CACHE_ENV).is_ok_and(|v| v == "off" || v == "0") {
            return None;
        }
        if !features.contains(wgpu::Features::PIPELINE_CACHE) {
            return None;
        }
        Self::at(user_cache_dir()?, info)
    }

    /// The cache for the adapter of `info` in `dir` (tests use their own).
    pub fn at(dir: PathBuf, info: &wgpu::AdapterInfo) -> Option<Self> {
        let key = wgpu::util::pipeline_cache_key(info)?;
        Some(PipelineDiskCache {
            dir,
            adapter_key: format!(
                "{key}\n{}\n{}\n{}\n{:?}\nwgpu 30",
                info.name, info.driver, info.driver_info, info.backend
            ),
            notes: Mutex::new(Vec::new()),
        })
    }

    /// The directory of the cache files.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The notes written so far (ignored files, failed writes).
    pub fn notes(&self) -> Vec<String> {
        self.notes.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    fn note(&self, msg: String) {
        eprintln!("note: {msg}");
        self.notes.lock().unwrap_or_else(|p| p.into_inner()).push(msg);
    }

    /// The key hash of a kernel: this adapter, and `kernel` (what
    /// identifies the kernel: its source, entry point, checks).
    fn key(&self, kernel: &[u8]) -> [u8; 32] {
        let mut h = blake3::Hasher::new();
        h.update(self.adapter_key.as_bytes());
        h.update(&[0]);
        h.update(kernel);
        *h.finalize().as_bytes()
    }

    /// The file of key `key`.
    pub fn file(&self, kernel: &[u8]) -> PathBuf {
        let key = self.key(kernel);
        let hex: String = key[..16].iter().map(|b| format!("{b:02x}")).collect();
        self.dir.join(format!("{hex}.pipeline"))
    }

    /// The wgpu cache for `kernel`, seeded from its file when the file is
    /// whole and this adapter's and kernel's.
    pub(super) fn load(&self, device: &wgpu::Device, kernel: &[u8]) -> (wgpu::PipelineCache, CacheUse) {
        let path = self.file(kernel);
        let (data, used) = match std::fs::read(&path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => (None, CacheUse::Miss),
            Err(e) => {
                self.note(format!("pipeline cache {} ignored: {e}", path.display()));
                (None, CacheUse::Ignored)
            }
            Ok(bytes) => match parse(&bytes, &self.key(kernel)) {
                Ok(range) => (Some(bytes[range].to_vec()), CacheUse::Loaded),
                Err(why) => {
                    self.note(format!(
                        "pipeline cache {} ignored ({why}); the kernel is compiled and the file replaced",
                        path.display()
                    ));
                    (None, CacheUse::Ignored)
                }
            },
        };
        (create(device, data.as_deref()), used)
    }

    /// Writes `cache`'s data for `kernel` (atomically: a temporary file
    /// renamed over the old one). A failure is a note, not an error: the
    /// next run compiles again.
    pub(super) fn store(&self, cache: &wgpu::PipelineCache, kernel: &[u8]) {
        let Some(data) = cache.get_data() else {
            return;
        };
        let path = self.file(kernel);
        let mut bytes = Vec::with_capacity(HEADER_BYTES + data.len());
        bytes.extend_from_slice(MAGIC);
        bytes.extend_from_slice(&VERSION.to_le_bytes());
        bytes.extend_from_slice(&self.key(kernel));
        bytes.extend_from_slice(&(data.len() as u64).to_le_bytes());
        bytes.extend_from_slice(blake3::hash(&data).as_bytes());
        bytes.extend_from_slice(&data);
        let tmp = path.with_extension(format!(
            "tmp-{}-{}",
            std::process::id(),
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos())
        ));
        let written = std::fs::create_dir_all(&self.dir)
            .and_then(|_| std::fs::write(&tmp, &bytes))
            .and_then(|_| std::fs::rename(&tmp, &path));
        if let Err(e) = written {
            let _ = std::fs::remove_file(&tmp);
            self.note(format!("pipeline cache {} not written: {e}", path.display()));
        }
    }
}

/// The data's byte range in a cache file, or why the file is not used.
fn parse(bytes: &[u8], key: &[u8; 32]) -> Result<std::ops::Range<usize>, String> {
    if bytes.len() < HEADER_BYTES {
        return Err(format!("truncated: {} bytes, shorter than its header", bytes.len()));
    }
    if &bytes[..8] != MAGIC {
        return Err("not a kdray pipeline cache file".into());
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
    if version != VERSION {
        return Err(format!("format version {version}, this kdray writes {VERSION}"));
    }
    if &bytes[12..44] != key {
        return Err("written for another adapter, driver or kernel".into());
    }
    let len = u64::from_le_bytes(bytes[44..52].try_into().unwrap());
    if len != (bytes.len() - HEADER_BYTES) as u64 {
        return Err(format!(
            "truncated or extended: {} data bytes, its header says {len}",
            bytes.len() - HEADER_BYTES
        ));
    }
    if &bytes[52..84] != blake3::hash(&bytes[HEADER_BYTES..]).as_bytes() {
        return Err("corrupted: its data's hash differs".into());
    }
    Ok(HEADER_BYTES..bytes.len())
}

#[allow(unsafe_code)]
fn create(device: &wgpu::Device, data: Option<&[u8]>) -> wgpu::PipelineCache {
    // SAFETY: `create_pipeline_cache` requires `data` to come from
    // `PipelineCache::get_data`. It does: it is read back from a file only
    // `store` writes, whole (the length and blake3 hash of the data match
    // its header, so a truncated, bit-flipped or half-written file is
    // refused) and for this adapter, driver and kernel (the key hash
    // matches). wgpu validates its own header in the data again (device,
    // driver version, its format), and the Vulkan driver its own; with
    // `fallback: true` data they refuse gives an empty cache, not an error.
    unsafe {
        device.create_pipeline_cache(&wgpu::PipelineCacheDescriptor {
            label: Some("kdray pipeline cache"),
            data,
            fallback: true,
        })
    }
}

/// `$XDG_CACHE_HOME/kdray` (an absolute path, as the XDG spec requires),
/// else `$HOME/.cache/kdray`.
fn user_cache_dir() -> Option<PathBuf> {
    if let Some(x) = std::env::var_os("XDG_CACHE_HOME").map(PathBuf::from)
        && x.is_absolute()
    {
        return Some(x.join("kdray"));
    }
    let home = PathBuf::from(std::env::var_os("HOME")?);
    home.is_absolute().then(|| home.join(".cache").join("kdray"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file_of(data: &[u8], key: &[u8; 32]) -> Vec<u8> {
        let mut b = MAGIC.to_vec();
        b.extend_from_slice(&VERSION.to_le_bytes());
        b.extend_from_slice(key);
        b.extend_from_slice(&(data.len() as u64).to_le_bytes());
        b.extend_from_slice(blake3::hash(data).as_bytes());
        b.extend_from_slice(data);
        b
    }

    /// A whole file of the right key is read; every kind of damage, and
    /// another key, are refused with the reason.
    #[test]
    fn only_whole_files_of_this_key_are_used() {
        let key = [7u8; 32];
        let good = file_of(b"driver data", &key);
        assert_eq!(&good[parse(&good, &key).unwrap()], b"driver data");
        let refused = |b: &[u8], why: &str| {
            let e = parse(b, &key).unwrap_err();
            assert!(e.contains(why), "{e}");
        };
        refused(&good[..20], "truncated");
        refused(&good[..good.len() - 1], "truncated or extended");
        refused(&file_of(b"driver data", &[8u8; 32]), "another adapter");
        let mut flipped = good.clone();
        *flipped.last_mut().unwrap() ^= 1;
        refused(&flipped, "corrupted");
        let mut magic = good.clone();
        magic[0] = b'X';
        refused(&magic, "not a kdray");
        let mut version = good;
        version[8] = 9;
        refused(&version, "format version 9");
    }
}
