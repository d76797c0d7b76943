//! Renders split over machines: `kdray render --shard K/N` renders one part
//! of a render and writes it as a *part file*; `kdray merge` checks that
//! parts belong together and cover the render once, and adds them up.
//!
//! The split is exact: a sample's random numbers depend only on (pixel,
//! sample index, seed) and both backends sum samples as integers
//! ([`crate::accum`]), so the merged image has the bits of the single
//! render of the same settings on the same backend. Scheduling is left to
//! existing tools (GNU parallel, Slurm arrays, render-farm managers);
//! `docs/distributed.md` shows the commands.
//!
//! A part file is an OpenEXR image: its display window is the whole image,
//! its data window the rows the part rendered. Channels `R`, `G`, `B` hold
//! the part's own mean (any EXR viewer shows it); `sum.R.0` … `sum.B.3`
//! (u32) hold the exact fixed-point sums, four little-endian limbs per
//! colour ([`PixelSum::limbs`]). Header attributes `kdray.*` carry the
//! render's identity and the shard.

use crate::accum::PixelSum;
use crate::image::Image;
use crate::render::{Backend, PreparedScene, Region};
use crate::scene::RenderSettings;
use anyhow::{Context, Result, anyhow, bail};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// How a render is split.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ShardBy {
    /// Every pixel, a contiguous range of `spp / N` samples each: each part
    /// is a noisier image of the whole frame.
    #[default]
    Samples,
    /// Every sample of a band of `height / N` whole rows: for images too
    /// large for one machine's time or memory.
    Tiles,
}

impl ShardBy {
    /// Every choice, with [`ShardBy::name`] the command line's spelling.
    pub const ALL: [ShardBy; 2] = [ShardBy::Samples, ShardBy::Tiles];

    pub fn name(self) -> &'static str {
        match self {
            ShardBy::Samples => "samples",
            ShardBy::Tiles => "tiles",
        }
    }

    fn parse(s: &str) -> Option<ShardBy> {
        Self::ALL.into_iter().find(|b| b.name() == s)
    }
}

/// Shard `k` (1-based) of `n`, split `by`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ShardSpec {
    pub k: u32,
    pub n: u32,
    pub by: ShardBy,
}

impl ShardSpec {
    /// Parses `K/N` (1 ≤ K ≤ N, as Slurm's `--array=1-N` and GNU parallel's
    /// `::: 1 2 … N` count).
    pub fn parse(s: &str, by: ShardBy) -> Result<ShardSpec, String> {
        let err = || format!("`{s}` is not a shard K/N (e.g. 2/4: the second of four parts, K from 1 to N)");
        let (k, n) = s.split_once('/').ok_or_else(err)?;
        let (k, n): (u32, u32) = (
            k.trim().parse().map_err(|_| err())?,
            n.trim().parse().map_err(|_| err())?,
        );
        if n == 0 || k == 0 || k > n {
            return Err(format!("shard {s}: K must be 1 to N, and N at least 1"));
        }
        Ok(ShardSpec { k, n, by })
    }

    /// [`ShardSpec::region`], or for adaptive sampling (`tiles_whole`) by
    /// whole rows of [`crate::progressive::TILE`]-pixel tiles: its
    /// decisions are per tile, so a tile may not straddle two parts.
    pub fn region_for(&self, s: &RenderSettings, tiles_whole: bool) -> Result<Region> {
        if !tiles_whole || self.by == ShardBy::Samples {
            return self.region(s);
        }
        let unit = crate::progressive::TILE;
        let tile_rows = s.height.div_ceil(unit);
        if tile_rows < self.n {
            bail!(
                "{} rows make {tile_rows} row(s) of {unit}-pixel tiles, which adaptive sampling cannot split into {} \
                 tile shards (each needs a tile row): use fewer shards",
                s.height,
                self.n
            );
        }
        let range = |m: u32| {
            ((self.k - 1) as u64 * m as u64 / self.n as u64) as u32..(self.k as u64 * m as u64 / self.n as u64) as u32
        };
        let r = range(tile_rows);
        Ok(Region {
            rows: r.start * unit..(r.end * unit).min(s.height),
            keep_sums: true,
            ..Region::full(s)
        })
    }

    /// The samples and rows this shard renders: the `k`-th of `n` near-equal
    /// contiguous ranges (`⌊(k−1)·m/n⌋ .. ⌊k·m/n⌋` of `m` samples or rows).
    /// Fails when there are fewer samples (rows) than shards.
    pub fn region(&self, s: &RenderSettings) -> Result<Region> {
        let range = |m: u32| {
            ((self.k - 1) as u64 * m as u64 / self.n as u64) as u32..(self.k as u64 * m as u64 / self.n as u64) as u32
        };
        let full = Region {
            keep_sums: true,
            ..Region::full(s)
        };
        let region = match self.by {
            ShardBy::Samples => {
                if s.spp < self.n {
                    bail!(
                        "{} samples per pixel cannot be split into {} sample shards (each needs one): use fewer \
                         shards, more --spp, or --shard-by tiles",
                        s.spp,
                        self.n
                    );
                }
                Region {
                    samples: range(s.spp),
                    ..full
                }
            }
            ShardBy::Tiles => {
                if s.height < self.n {
                    bail!(
                        "{} rows cannot be split into {} tile shards (each needs one): use fewer shards or \
                         --shard-by samples",
                        s.height,
                        self.n
                    );
                }
                Region {
                    rows: range(s.height),
                    ..full
                }
            }
        };
        Ok(region)
    }
}

impl std::fmt::Display for ShardSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

/// The identity of a render: a BLAKE3 hash (hex) of everything its pixels
/// depend on, so that parts of different renders cannot be merged.
///
/// Decision: the hash is of the *loaded* scene (camera, settings, every
/// triangle's bits, spheres, materials (emission and texture index included), lights) and of the
/// acceleration structure, not of the input files' bytes: it covers every
/// input file (meshes, MTL) and every command-line override (`--spp`,
/// `--eye`, ...) at once, and a comment edited in a scene file does not
/// make its parts foreign. Also hashed: kdray's version and build (a
/// fingerprint of the compiler, the dependencies and the sources, from
/// `build.rs`: two builds of one version may render different bits) and
/// the backend (the two backends' samples differ in their last bits). The adapter and
/// host are recorded in the part, not hashed (see [`merge`]).
pub fn identity(prepared: &PreparedScene, backend: Backend) -> String {
    let scene = &prepared.scene;
    let mut h = blake3::Hasher::new();
    let mut text = format!(
        "kdray render identity 1\nversion {} build {}\nbackend {}\ncamera {:?}\nsettings {:?}\nmaterials {:?}\nlights {:?}\nspheres {:?}\n",
        env!("CARGO_PKG_VERSION"),
        env!("KDRAY_BUILD_ID"),
        backend.name(),
        scene.camera,
        scene.settings,
        scene.materials,
        scene.lights,
        scene.spheres,
    );
    let _ = writeln!(text, "triangles {}", scene.triangles.len());
    h.update(text.as_bytes());
    let mut buf = Vec::with_capacity(1 << 16);
    for t in &scene.triangles {
        for v in t.v.iter().chain(t.normals.iter().flatten()) {
            for c in v.to_array() {
                buf.extend(c.to_bits().to_le_bytes());
            }
        }
        buf.push(t.normals.is_some() as u8);
        for uv in t.uv.iter().flatten() {
            buf.extend(uv.x.to_bits().to_le_bytes());
            buf.extend(uv.y.to_bits().to_le_bytes());
        }
        buf.push(t.uv.is_some() as u8);
        // Tangent frames (normal maps): xyz and handedness, then presence.
        for tv in t.tangents.iter().flatten() {
            for c in tv.to_array() {
                buf.extend(c.to_bits().to_le_bytes());
            }
        }
        buf.push(t.tangents.is_some() as u8);
        buf.extend(t.material.to_le_bytes());
        if buf.len() > 60_000 {
            h.update(&buf);
            buf.clear();
        }
    }
    h.update(&buf);
    // Textures by content (a part rendered with another image of the same
    // name is foreign); the materials above name theirs by index.
    h.update(format!("textures {}\n", scene.textures.len()).as_bytes());
    for t in &scene.textures {
        h.update(format!("{}x{} {:?}\n", t.width, t.height, t.wrap).as_bytes());
        // Native byte order: the identity also names the build, and every
        // supported host is little-endian.
        h.update(bytemuck::cast_slice(&t.texels));
        // Alpha (nothing for an opaque texture: its identity is unchanged).
        h.update(bytemuck::cast_slice(&t.alpha));
    }
    // The environment map by content (radiance × strength) and rotation.
    if let Some(m) = &scene.environment {
        h.update(format!("environment {}x{} {:?}\n", m.width, m.height, m.rotation).as_bytes());
        for t in &m.texels {
            h.update(bytemuck::cast_slice(&t.to_array()));
        }
    }
    match &prepared.tree {
        Some(t) => {
            h.update(b"kd\n");
            h.update(bytemuck::cast_slice(&t.nodes));
            h.update(bytemuck::cast_slice(&t.prim_indices));
        }
        None => {
            h.update(b"brute force\n");
        }
    }
    h.finalize().to_hex().to_string()
}

/// One shard's result, as a part file holds it.
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    /// [`identity`] of the render.
    pub identity: String,
    pub spec: ShardSpec,
    pub width: u32,
    pub height: u32,
    /// Samples per pixel of the whole render.
    pub spp: u32,
    pub region: Region,
    /// Exact sums of `region`'s pixels (row-major, full width).
    pub sums: Vec<PixelSum>,
    /// Each pixel's sample count where they differ (adaptive sampling,
    /// `--noise-threshold`; same layout); empty when every pixel has
    /// `region.samples`.
    pub samples: Vec<u32>,
    /// What rendered it: backend, adapter, host architecture, kdray version
    /// (recorded, not part of the identity beyond the backend).
    pub rendered_on: String,
    /// The scene the user named (for messages).
    pub scene: String,
    /// The settings a merge names when identities differ ([`summary`]).
    pub settings: String,
}

/// The render's settings as `key=value` entries separated by `; `: what a
/// refused merge names when two parts' identities differ (the identity
/// itself is a hash and says nothing).
pub fn summary(prepared: &PreparedScene) -> String {
    let sc = &prepared.scene;
    let s = &sc.settings;
    let c = &sc.camera;
    let accel = match &prepared.tree {
        Some(t) => format!("kd ({} nodes)", t.nodes.len()),
        None => "none".into(),
    };
    format!(
        "seed={}; max_depth={}; integrator={}; light_samples={}; shadows_through_glass={}; background={}; \
         camera eye={}; look_at={}; up={}; fov={}; accel={accel}; triangles={}; spheres={}; lights={}; materials={}",
        s.seed,
        s.max_depth,
        s.integrator.name(),
        s.light_samples,
        s.shadows_through_glass,
        s.background,
        c.eye,
        c.look_at,
        c.up,
        c.vfov_deg,
        sc.triangles.len(),
        sc.spheres.len(),
        sc.lights.len(),
        sc.materials.len()
    )
}

/// The entries of two [`summary`] strings that differ, as `key a against b`.
pub fn summary_diff(a: &str, b: &str) -> Vec<String> {
    let map = |s: &str| -> BTreeMap<String, String> {
        s.split("; ")
            .filter_map(|kv| kv.split_once('='))
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    };
    let (ma, mb) = (map(a), map(b));
    ma.iter()
        .filter(|(k, v)| mb.get(*k) != Some(v))
        .map(|(k, v)| format!("{k} {v} against {}", mb.get(k).map_or("(none)", String::as_str)))
        .collect()
}

impl Part {
    /// The part of shard `spec` of a render with settings `s`, from the
    /// output of its region ([`ShardSpec::region`]; its sums are taken
    /// out) and the render's [`identity`].
    pub fn of_render(
        identity: String,
        spec: ShardSpec,
        s: &RenderSettings,
        out: &mut crate::render::RenderOutput,
        rendered_on: String,
        scene: String,
        settings: String,
    ) -> Part {
        Part {
            settings,
            identity,
            spec,
            width: s.width,
            height: s.height,
            spp: s.spp,
            region: out.region.clone(),
            sums: std::mem::take(&mut out.sums),
            samples: Vec::new(),
            rendered_on,
            scene,
        }
    }
}

mod part_file;

pub use part_file::{read_part, read_part_header, write_part};

/// The merged image, and what the merge has to say.
pub struct Merged {
    pub image: Image,
    /// Partial coverage (`allow_partial`), mixed adapters or hosts.
    pub warnings: Vec<String>,
    pub spec_n: u32,
    pub by: ShardBy,
    pub spp: u32,
}

/// Host memory [`merge`] needs for a `width × height` image: the sums,
/// counts and the image (64 bytes a pixel), the encoded output (16), and
/// one part in flight (at most the whole image: its 15 or 16 channels,
/// their limbs, sums and counts, 164).
pub fn merge_bytes(width: u32, height: u32) -> u64 {
    width as u64 * height as u64 * (64 + 16 + 164)
}

/// Adds up the part files `paths`, one at a time after every header has
/// been read and checked.
///
/// Checked, each failure naming the file(s): every part has the first
/// one's identity (same scene, settings, kdray build and backend), image
/// size, samples per pixel, shard count and split; no shard appears twice;
/// and, unless `allow_partial`, every shard is present. With
/// `allow_partial` the missing shards are named in a warning and each
/// pixel is divided by the samples it got (pixels no part covers are
/// black). Parts rendered on different adapters or hosts merge, with a
/// warning: the image is a valid render, but its last bits may differ from
/// a single render on either.
pub fn merge(paths: &[PathBuf], allow_partial: bool) -> Result<Merged> {
    let headers = paths
        .iter()
        .map(|p| Ok((p.clone(), read_part_header(p)?)))
        .collect::<Result<Vec<_>>>()?;
    let warnings = check_parts(&headers, allow_partial)?;
    let first = &headers[0].1;
    let w = first.width as usize;
    let mut sums = vec![PixelSum::default(); w * first.height as usize];
    // Samples per pixel (per-pixel counts: adaptive parts differ by tile).
    let mut counts = vec![0u32; w * first.height as usize];
    for (path, header) in &headers {
        let p = read_part(path)?;
        if p.identity != header.identity || p.spec != header.spec || p.region != header.region {
            bail!("{}: the file changed while it was merged", path.display());
        }
        let rows = p.region.rows.clone();
        let n = p.region.samples.len() as u32;
        let span = rows.start as usize * w..rows.end as usize * w;
        for (d, s) in sums[span.clone()].iter_mut().zip(&p.sums) {
            if !d.merge(s) {
                bail!("{}: {}", path.display(), crate::accum::OVERFLOW_MESSAGE);
            }
        }
        for (i, c) in counts[span].iter_mut().enumerate() {
            // Shards are distinct and within spp (checked): no overflow.
            *c += p.samples.get(i).copied().unwrap_or(n);
        }
    }
    let mut image = Image::new(first.width, first.height);
    for ((p, s), &n) in image.pixels.iter_mut().zip(&sums).zip(&counts) {
        *p = s.mean(n);
    }
    Ok(Merged {
        image,
        warnings,
        spec_n: first.spec.n,
        by: first.spec.by,
        spp: first.spp,
    })
}

/// The checks of [`merge`] on the parts' headers; returns its warnings.
fn check_parts(parts: &[(PathBuf, Part)], allow_partial: bool) -> Result<Vec<String>> {
    let Some((first_path, first)) = parts.first() else {
        bail!("no parts to merge");
    };
    let mut seen: BTreeMap<u32, &Path> = BTreeMap::new();
    let mut warnings = Vec::new();
    for (path, p) in parts {
        let foreign = |what: String| {
            anyhow!(
                "{}: a part of another render than {} ({what}); parts merge only with the scene, settings, kdray \
                 build and backend they were rendered with",
                path.display(),
                first_path.display()
            )
        };
        let mut diffs = Vec::new();
        if (p.width, p.height) != (first.width, first.height) {
            diffs.push(format!(
                "{}×{} against {}×{}",
                p.width, p.height, first.width, first.height
            ));
        }
        if p.spp != first.spp {
            diffs.push(format!("{} spp against {}", p.spp, first.spp));
        }
        if p.identity != first.identity || !diffs.is_empty() {
            if p.scene != first.scene {
                diffs.push(format!("scene {} against {}", p.scene, first.scene));
            }
            if p.rendered_on != first.rendered_on {
                diffs.push(format!("rendered with {} against {}", p.rendered_on, first.rendered_on));
            }
            diffs.extend(summary_diff(&p.settings, &first.settings));
            if diffs.is_empty() {
                diffs.push("the scene's content or settings differ".into());
            }
            return Err(foreign(format!(
                "identity {} against {}: {}",
                &p.identity[..12],
                &first.identity[..12],
                diffs.join(", ")
            )));
        }
        if (p.spec.n, p.spec.by) != (first.spec.n, first.spec.by) {
            return Err(foreign(format!(
                "split into {} by {}, against {} by {}",
                p.spec.n,
                p.spec.by.name(),
                first.spec.n,
                first.spec.by.name()
            )));
        }
        if let Some(other) = seen.insert(p.spec.k, path) {
            bail!(
                "{} and {} are both shard {} (a part may be merged once)",
                other.display(),
                path.display(),
                p.spec
            );
        }
        if p.rendered_on != first.rendered_on {
            warnings.push(format!(
                "{} was rendered with {}, {} with {}: the merge is a valid image, but its last bits may differ from \
                 a single render",
                path.display(),
                p.rendered_on,
                first_path.display(),
                first.rendered_on
            ));
        }
    }
    let n = first.spec.n;
    let missing = n as usize - seen.len();
    if missing > 0 {
        // The first few by name (N may be large), then the count.
        let names: Vec<String> = (1..=n)
            .filter(|k| !seen.contains_key(k))
            .take(8)
            .map(|k| format!("{k}/{n}"))
            .collect();
        let list = if missing > names.len() {
            format!("{} and {} more", names.join(", "), missing - names.len())
        } else {
            names.join(", ")
        };
        let s = if missing == 1 { "" } else { "s" };
        if !allow_partial {
            bail!(
                "shard{s} {list} of {} missing (merging {} of {n} parts; --allow-partial merges what is there)",
                first.scene,
                parts.len(),
            );
        }
        warnings.push(format!(
            "incomplete merge: shard{s} {list} missing; {}",
            match first.spec.by {
                ShardBy::Samples => "each pixel is the mean of the samples present",
                ShardBy::Tiles => "the rows of the missing shards are black",
            }
        ));
    }
    Ok(warnings)
}

/// This build's fingerprint (`KDRAY_BUILD_ID`, see `build.rs`).
pub fn build_id() -> &'static str {
    env!("KDRAY_BUILD_ID")
}

/// What a part records as the machine that rendered it: backend (and
/// adapter), host architecture and OS, kdray's version.
pub fn rendered_on(backend: Backend, adapter: Option<&str>) -> String {
    format!(
        "{}{} on {}-{}, kdray {} (build {})",
        backend.name(),
        adapter.map(|a| format!(" ({a})")).unwrap_or_default(),
        std::env::consts::ARCH,
        std::env::consts::OS,
        env!("CARGO_PKG_VERSION"),
        &env!("KDRAY_BUILD_ID")[..12]
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shards of any split cover every sample (row) once, in
    /// near-equal contiguous ranges.
    #[test]
    fn shards_cover_the_render_once() {
        for (spp, h, n) in [(7, 37, 3), (7, 37, 4), (16, 240, 1), (5, 5, 5), (1000, 3, 3)] {
            let s = RenderSettings {
                spp,
                height: h,
                ..Default::default()
            };
            for by in ShardBy::ALL {
                let mut next = 0;
                for k in 1..=n {
                    let r = ShardSpec { k, n, by }.region(&s).unwrap();
                    let (range, m) = match by {
                        ShardBy::Samples => (r.samples.clone(), spp),
                        ShardBy::Tiles => (r.rows.clone(), h),
                    };
                    assert_eq!(range.start, next);
                    assert!(!range.is_empty() && range.len() as u32 <= m.div_ceil(n));
                    next = range.end;
                }
                assert_eq!(next, if by == ShardBy::Samples { spp } else { h });
            }
        }
        let s = RenderSettings {
            spp: 2,
            height: 2,
            ..Default::default()
        };
        for by in ShardBy::ALL {
            let e = ShardSpec { k: 1, n: 3, by }.region(&s).unwrap_err().to_string();
            assert!(e.contains("cannot be split into 3"), "{e}");
        }
    }

    /// The identity names the triangles' tangent frames (normal maps): a
    /// changed tangent, handedness, or their absence is another render.
    #[test]
    fn identity_names_the_tangents() {
        use crate::math::{Vec2, Vec3};
        use crate::render::AccelKind;
        use crate::scene::{Bsdf, Camera, Material, Scene, Triangle};
        use glam::Vec4;
        let scene = |tangents: Option<[Vec4; 3]>| Scene {
            camera: Camera {
                eye: Vec3::new(0.0, 0.0, 3.0),
                look_at: Vec3::ZERO,
                up: Vec3::Y,
                vfov_deg: 40.0,
            },
            settings: RenderSettings::default(),
            materials: vec![Material::new("m", Bsdf::Diffuse { albedo: Vec3::ONE })],
            lights: Vec::new(),
            triangles: vec![Triangle {
                v: [Vec3::ZERO, Vec3::X, Vec3::Y],
                normals: Some([Vec3::Z; 3]),
                uv: Some([Vec2::ZERO, Vec2::X, Vec2::Y]),
                tangents,
                material: 0,
            }],
            spheres: Vec::new(),
            textures: Vec::new(),
            environment: None,
        };
        let id = |t| identity(&PreparedScene::new(scene(t), AccelKind::Kd), Backend::Cpu);
        let t = [Vec4::new(1.0, 0.0, 0.0, 1.0); 3];
        let mut turned = t;
        turned[1] = Vec4::new(0.0, 1.0, 0.0, 1.0);
        let mut mirrored = t;
        mirrored[2].w = -1.0;
        let ids = [id(Some(t)), id(Some(turned)), id(Some(mirrored)), id(None)];
        assert_eq!(ids[0], id(Some(t)), "the identity is deterministic");
        for a in 0..ids.len() {
            for b in a + 1..ids.len() {
                assert_ne!(ids[a], ids[b], "tangent cases {a} and {b}");
            }
        }
    }

    #[test]
    fn shard_specs_parse_k_of_n() {
        assert_eq!(
            ShardSpec::parse("2/4", ShardBy::Tiles),
            Ok(ShardSpec {
                k: 2,
                n: 4,
                by: ShardBy::Tiles
            })
        );
        for bad in ["0/4", "5/4", "1/0", "2", "a/b", "1/2/3", "-1/2"] {
            assert!(ShardSpec::parse(bad, ShardBy::Samples).is_err(), "{bad}");
        }
    }
}
