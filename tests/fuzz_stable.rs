//! A mutation fuzzer on stable Rust for the `kdray::fuzz` entry points (the
//! `cargo fuzz` targets in `fuzz/` need nightly). It is not
//! coverage-guided: it mutates seed inputs (the scene library, `tests/data`,
//! `tests/bad_input`) with bit flips, byte insertions and deletions, splices
//! and dictionary tokens, keeps a mutant in the corpus when it makes the
//! loader fail with an error message not seen before (digits ignored: a
//! poor man's feedback signal), catches panics with `catch_unwind` and
//! stops at the first input that runs longer than the per-input limit.
//! Crashing and hanging inputs are written to the output folder.
//!
//! Ignored by default; run one target at a time, for example
//!
//! ```text
//! KDRAY_FUZZ_TARGET=scene_toml KDRAY_FUZZ_SECS=600 \
//!     cargo test --test fuzz_stable -- --ignored --nocapture
//! ```
//!
//! Environment: `KDRAY_FUZZ_TARGET` (`scene_toml`, `obj_mtl`, `gltf`,
//! `ply`, `stl`, `off`, `texture`, `kdtree_build`), `KDRAY_FUZZ_SECS` (default 10), `KDRAY_FUZZ_OUT`
//! (default `target/fuzz-stable`), `KDRAY_FUZZ_TIMEOUT_MS` (default 2000),
//! `KDRAY_FUZZ_SEED` (PRNG seed, default from the clock).

use std::collections::HashSet;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const MAX_LEN: usize = 64 * 1024;

/// Tokens inserted by the dictionary mutation.
const DICT: &[&str] = &[
    "[camera]\n",
    "[image]\n",
    "[render]\n",
    "[[objects]]\n",
    "[[lights]]\n",
    "[materials.m]\n",
    "type = \"sphere\"\n",
    "type = \"mesh\"\n",
    "type = \"glass\"\n",
    "type = \"area\"\n",
    "type = \"quad\"\n",
    "type = \"triangle\"\n",
    "material = \"m\"\n",
    "texture = \"t.png\"\n",
    "roughness_texture = \"/dev/zero\"\n",
    "emission_texture = \".\"\n",
    "eye = [0, 0, 0]\n",
    "look_at = [0, 0, 0]\n",
    "up = [0, 0, 1]\n",
    "radius = -1\n",
    "ior = 0\n",
    "width = 0\n",
    "spp = 4294967295\n",
    "light_samples = 256\n",
    "max_depth = 100000\n",
    "scale = 1e38\n",
    "fov = 179.9999\n",
    "path = \"/dev/zero\"\n",
    "path = \".\"\n",
    "v ",
    "vn ",
    "vt ",
    "f ",
    "f 1 2 3\n",
    "f -1 -2 -3\n",
    "f 1/1/1 2//2 3/3\n",
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    "mtllib ",
    "usemtl ",
    "newmtl m\n",
    "Kd ",
    "Ks 1 1 1\n",
    "Ns 1000\n",
    "Ni 0\n",
    "d 0.5\n",
    "illum 5\n",
    "Pr 0.5\n",
    "Pm 1\n",
    "map_Pr -imfchan b r.png\n",
    "map_Pm m.png\n",
    "map_Ke e.png\n",
    "#MTL\n",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "1e39",
    "-1e39",
    "3.4028235e38",
    "1e-45",
    "-1",
    "0",
    "-0",
    "4294967296",
    "18446744073709551616",
    "1000000000",
    "-2147483648",
    "[",
    "]",
    "{",
    "}",
    "=",
    "\"",
    "'''",
    ",",
    "/",
    "\\",
    "#",
    "\n",
    "\r\n",
    "\0",
    "\u{feff}",
    "é",
];

/// xorshift64*: fast, good enough to drive mutations.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn mutate(rng: &mut Rng, input: &[u8], corpus: &[Vec<u8>]) -> Vec<u8> {
    let mut d = input.to_vec();
    let rounds = 1 + rng.below(4);
    for _ in 0..rounds {
        let len = d.len();
        match rng.below(10) {
            0 if len > 0 => {
                let i = rng.below(len);
                d[i] ^= 1 << rng.below(8);
            }
            1 if len > 0 => {
                let i = rng.below(len);
                d[i] = [0u8, 0xff, 0x7f, 0x80, b'0', b'9', b'-', b'.', b'e', b' '][rng.below(10)];
            }
            2 => {
                let i = rng.below(len + 1);
                let n = 1 + rng.below(8);
                let bytes: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
                d.splice(i..i, bytes);
            }
            3 if len > 0 => {
                let i = rng.below(len);
                let n = 1 + rng.below((len - i).min(64));
                d.drain(i..i + n);
            }
            4 if len > 0 => {
                // Duplicate a range (repeated lines, deep nesting).
                let i = rng.below(len);
                let n = 1 + rng.below((len - i).min(256));
                let chunk = d[i..i + n].to_vec();
                let times = 1 + rng.below(8);
                let at = rng.below(len + 1);
                for _ in 0..times {
                    d.splice(at..at, chunk.iter().copied());
                }
            }
            5 => {
                let other = &corpus[rng.below(corpus.len())];
                if !other.is_empty() {
                    let a = rng.below(other.len());
                    let b = a + rng.below(other.len() - a + 1);
                    let at = rng.below(len + 1);
                    d.splice(at..at, other[a..b].iter().copied());
                }
            }
            6 if len > 0 => d.truncate(rng.below(len)),
            7 => {
                // Replace a number with an extreme one.
                let starts: Vec<usize> = (0..len)
                    .filter(|&i| d[i].is_ascii_digit() && (i == 0 || !d[i - 1].is_ascii_digit()))
                    .collect();
                if !starts.is_empty() {
                    let s = starts[rng.below(starts.len())];
                    let mut e = s;
                    while e < len && (d[e].is_ascii_digit() || d[e] == b'.') {
                        e += 1;
                    }
                    let tok = [
                        "nan",
                        "inf",
                        "1e39",
                        "-1",
                        "0",
                        "4294967296",
                        "1000000000",
                        "-0.0",
                        "1e-40",
                    ][rng.below(9)];
                    d.splice(s..e, tok.bytes());
                }
            }
            _ => {
                let tok = DICT[rng.below(DICT.len())];
                // Prefer line starts for line-oriented tokens.
                let at = if rng.below(2) == 0 {
                    let starts: Vec<usize> = std::iter::once(0)
                        .chain((0..len).filter(|&i| d[i] == b'\n').map(|i| i + 1))
                        .collect();
                    starts[rng.below(starts.len())]
                } else {
                    rng.below(len + 1)
                };
                d.splice(at..at, tok.bytes());
            }
        }
    }
    d.truncate(MAX_LEN);
    d
}

/// Seeds for the mesh readers, made here (the test meshes of
/// `tests/mesh_formats.rs` are written at test time): a tetrahedron in
/// each variant of the format.
fn mesh_seeds(target: &str) -> Vec<Vec<u8>> {
    let v: [[f32; 3]; 4] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let f: [[u32; 3]; 4] = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
    match target {
        "ply" => {
            let header = |fmt: &str| {
                format!(
                    "ply\nformat {fmt} 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n\
                     element face 4\nproperty list uchar int vertex_indices\nend_header\n"
                )
            };
            let mut ascii = header("ascii");
            for p in v {
                ascii += &format!("{} {} {}\n", p[0], p[1], p[2]);
            }
            for t in f {
                ascii += &format!("3 {} {} {}\n", t[0], t[1], t[2]);
            }
            let binary = |big: bool| {
                let mut b = header(if big {
                    "binary_big_endian"
                } else {
                    "binary_little_endian"
                })
                .into_bytes();
                for c in v.iter().flatten() {
                    b.extend(if big { c.to_be_bytes() } else { c.to_le_bytes() });
                }
                for t in f {
                    b.push(3);
                    for i in t {
                        b.extend(if big { i.to_be_bytes() } else { i.to_le_bytes() });
                    }
                }
                b
            };
            vec![ascii.into_bytes(), binary(false), binary(true)]
        }
        "stl" => {
            let mut ascii = String::from("solid t\n");
            let mut bin = vec![0u8; 80];
            bin.extend(4u32.to_le_bytes());
            for t in f {
                ascii += " facet normal 0 0 0\n  outer loop\n";
                bin.extend([0u8; 12]);
                for i in t {
                    let p = v[i as usize];
                    ascii += &format!("   vertex {} {} {}\n", p[0], p[1], p[2]);
                    bin.extend(p.iter().flat_map(|c| c.to_le_bytes()));
                }
                ascii += "  endloop\n endfacet\n";
                bin.extend([0u8; 2]);
            }
            ascii += "endsolid t\n";
            vec![ascii.into_bytes(), bin]
        }
        _ => {
            let mut off = String::from("OFF\n4 4 6\n");
            for p in v {
                off += &format!("{} {} {}\n", p[0], p[1], p[2]);
            }
            for t in f {
                off += &format!("3 {} {} {}\n", t[0], t[1], t[2]);
            }
            vec![off.into_bytes()]
        }
    }
}

fn read_seeds(dirs: &[&str], exts: &[&str]) -> Vec<Vec<u8>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut out = Vec::new();
    for dir in dirs {
        let Ok(entries) = std::fs::read_dir(root.join(dir)) else {
            continue;
        };
        let mut paths: Vec<PathBuf> = entries.filter_map(|e| e.ok()).map(|e| e.path()).collect();
        paths.sort();
        for p in paths {
            let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
            if p.is_file()
                && exts.contains(&ext)
                && let Ok(bytes) = std::fs::read(&p)
            {
                // Big meshes: their first 4 KiB (cut at a line end).
                let mut b = bytes;
                if b.len() > 4096 {
                    b.truncate(4096);
                    if let Some(nl) = b.iter().rposition(|&c| c == b'\n') {
                        b.truncate(nl + 1);
                    }
                }
                out.push(b);
            }
        }
    }
    out
}

/// Lowercase words of the scene loaders' source: the vocabulary of their
/// error messages.
fn vocabulary() -> HashSet<String> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/scene");
    let mut words = HashSet::new();
    for f in [
        "file/mod.rs",
        "file/fields.rs",
        "obj.rs",
        "mtl.rs",
        "meshes.rs",
        "gltf/mod.rs",
        "gltf/data.rs",
        "texture.rs",
        "error.rs",
        "mod.rs",
    ] {
        let text = std::fs::read_to_string(dir.join(f)).unwrap_or_default();
        words.extend(
            text.split(|c: char| !c.is_ascii_lowercase())
                .filter(|w| w.len() > 1)
                .map(str::to_owned),
        );
    }
    words
}

/// A loader outcome class: the words of the error message that belong to
/// the loaders' vocabulary (so echoed input and numbers do not count), or
/// "ok".
fn outcome(target: &str, data: &[u8], vocab: &HashSet<String>) -> String {
    let text = String::from_utf8_lossy(data);
    let dir = Path::new("/nonexistent-kdray-fuzz");
    let msg = match target {
        "scene_toml" => kdray::scene::parse_scene_str(&text, &dir.join("f.toml"))
            .err()
            .map(|e| e.message),
        "obj_mtl" => kdray::scene::parse_obj_str(&text, &dir.join("f.obj"), &Default::default())
            .err()
            .map(|e| e.message),
        "gltf" => kdray::scene::parse_gltf_bytes(data, &dir.join("f.gltf"), None, &Default::default())
            .err()
            .map(|e| e.message),
        "ply" => kdray::scene::parse_ply_bytes(data, &dir.join("f.ply"), &Default::default())
            .err()
            .map(|e| e.message),
        "stl" => kdray::scene::parse_stl_bytes(data, &dir.join("f.stl"), &Default::default())
            .err()
            .map(|e| e.message),
        "off" => kdray::scene::parse_off_str(&text, &dir.join("f.off"), &Default::default())
            .err()
            .map(|e| e.message),
        "texture" => kdray::scene::Texture::from_bytes("f", data, Default::default()).err(),
        _ => None,
    };
    msg.map_or_else(
        || "ok".into(),
        |m| {
            m.split_whitespace()
                .filter(|w| vocab.contains(*w))
                .collect::<Vec<_>>()
                .join(" ")
        },
    )
}

#[test]
#[ignore = "long-running fuzzer; see the module docs"]
fn fuzz_stable() {
    let target = std::env::var("KDRAY_FUZZ_TARGET").unwrap_or_else(|_| "scene_toml".into());
    let secs: u64 = std::env::var("KDRAY_FUZZ_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let timeout_ms: u64 = std::env::var("KDRAY_FUZZ_TIMEOUT_MS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000);
    let out_dir = PathBuf::from(
        std::env::var("KDRAY_FUZZ_OUT")
            .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/target/fuzz-stable").into()),
    )
    .join(&target);
    std::fs::create_dir_all(&out_dir).unwrap();
    let seed: u64 = std::env::var("KDRAY_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_nanos() as u64
        })
        | 1;

    let entry: fn(&[u8]) = match target.as_str() {
        "scene_toml" => kdray::fuzz::fuzz_scene_toml,
        "obj_mtl" => kdray::fuzz::fuzz_obj_mtl,
        "gltf" => kdray::fuzz::fuzz_gltf,
        "ply" => kdray::fuzz::fuzz_ply,
        "stl" => kdray::fuzz::fuzz_stl,
        "off" => kdray::fuzz::fuzz_off,
        "texture" => kdray::fuzz::fuzz_texture,
        "kdtree_build" => kdray::fuzz::fuzz_kdtree_build,
        t => panic!("unknown KDRAY_FUZZ_TARGET `{t}`"),
    };
    // Reproduce one saved input, with the default panic message.
    if let Ok(path) = std::env::var("KDRAY_FUZZ_REPRO") {
        entry(&std::fs::read(&path).unwrap());
        println!("{path}: no panic");
        return;
    }
    let mut corpus: Vec<Vec<u8>> = match target.as_str() {
        "scene_toml" => read_seeds(
            &["scenes", "tests/bad_input", "tests/bad_input/fuzz/scene_toml"],
            &["toml", ""],
        ),
        "gltf" => read_seeds(
            &["tests/data/gltf", "tests/data/textured", "tests/bad_input"],
            &["gltf", "glb"],
        ),
        "texture" => read_seeds(
            &["tests/data/textured", "tests/bad_input/fuzz/texture"],
            &["png", "jpg", ""],
        ),
        "ply" | "stl" | "off" => {
            let mut seeds = mesh_seeds(&target);
            let crashes = format!("tests/bad_input/fuzz/{target}");
            seeds.extend(read_seeds(&[&crashes], &[&target, ""]));
            seeds
        }
        "obj_mtl" => read_seeds(
            &[
                "tests/data",
                "tests/bad_input",
                "tests/bad_input/warn",
                "tests/bad_input/fuzz/obj_mtl",
                "scenes/meshes",
            ],
            &["obj", "mtl", ""],
        ),
        _ => {
            let mut rng = Rng(seed);
            (0..16)
                .map(|k| {
                    (0..(k + 1) * 40)
                        .map(|_| rng.next() as u8 & if k % 2 == 0 { 0x3d } else { 0xff })
                        .collect()
                })
                .collect()
        }
    };
    assert!(!corpus.is_empty(), "no seeds for {target}");
    println!("fuzz_stable {target}: {} seeds, {secs} s, seed {seed}", corpus.len());

    // Panics are expected to be caught: keep their messages, not the noise.
    let last_panic = Arc::new(Mutex::new(String::new()));
    let lp = last_panic.clone();
    std::panic::set_hook(Box::new(move |info| {
        *lp.lock().unwrap_or_else(|p| p.into_inner()) = info.to_string();
    }));

    // The watchdog: the worker stamps each input's start time; an input
    // that runs past the limit is saved and the run stops.
    let current = Arc::new(Mutex::new(Vec::<u8>::new()));
    let started_ms = Arc::new(AtomicU64::new(u64::MAX));
    let finished = Arc::new(AtomicBool::new(false));
    let epoch = Instant::now();
    let watchdog = {
        let (current, started_ms, finished, out_dir) =
            (current.clone(), started_ms.clone(), finished.clone(), out_dir.clone());
        std::thread::spawn(move || {
            while !finished.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(50));
                let s = started_ms.load(Ordering::Relaxed);
                let now = epoch.elapsed().as_millis() as u64;
                if s != u64::MAX && now > s + timeout_ms {
                    let input = current.lock().unwrap_or_else(|p| p.into_inner()).clone();
                    let path = out_dir.join(format!("timeout-{:016x}", fxhash(&input)));
                    std::fs::write(&path, &input).unwrap();
                    eprintln!("input ran over {timeout_ms} ms; saved to {}", path.display());
                    std::process::exit(3);
                }
            }
        })
    };

    let mut rng = Rng(seed);
    let vocab = vocabulary();
    let mut seen: HashSet<String> = corpus.iter().map(|c| outcome(&target, c, &vocab)).collect();
    let mut crashes: HashSet<u64> = HashSet::new();
    let mut execs = 0u64;
    let mut slowest = Duration::ZERO;
    let deadline = Instant::now() + Duration::from_secs(secs);
    // The seeds first, unmutated.
    let mut queue: Vec<Vec<u8>> = corpus.clone();
    while Instant::now() < deadline {
        let input = queue.pop().unwrap_or_else(|| {
            let parent = corpus[rng.below(corpus.len())].clone();
            mutate(&mut rng, &parent, &corpus)
        });
        *current.lock().unwrap() = input.clone();
        let t0 = Instant::now();
        started_ms.store(epoch.elapsed().as_millis() as u64, Ordering::Relaxed);
        let result = catch_unwind(AssertUnwindSafe(|| entry(&input)));
        started_ms.store(u64::MAX, Ordering::Relaxed);
        slowest = slowest.max(t0.elapsed());
        execs += 1;
        if result.is_err() {
            let h = fxhash(&input);
            if crashes.insert(h) {
                let path = out_dir.join(format!("crash-{h:016x}"));
                std::fs::write(&path, &input).unwrap();
                let msg = last_panic.lock().unwrap().clone();
                println!("CRASH {} ({} bytes): {msg}", path.display(), input.len());
            }
            continue;
        }
        if target != "kdtree_build" && corpus.len() < 4096 {
            let o = outcome(&target, &input, &vocab);
            if seen.insert(o) {
                corpus.push(input);
            }
        } else if corpus.len() < 256 && rng.below(64) == 0 {
            corpus.push(input);
        }
    }
    finished.store(true, Ordering::Relaxed);
    watchdog.join().unwrap();
    let _ = std::panic::take_hook();
    let summary = format!(
        "fuzz_stable {target}: {execs} executions in {secs} s, {} distinct outcomes, corpus {}, slowest input {:.1} ms, {} crashes",
        seen.len(),
        corpus.len(),
        slowest.as_secs_f64() * 1e3,
        crashes.len()
    );
    println!("{summary}");
    if std::env::var_os("KDRAY_FUZZ_SHOW_OUTCOMES").is_some() {
        let mut v: Vec<_> = seen.iter().collect();
        v.sort();
        for o in v.iter().take(40) {
            println!("  outcome: {o}");
        }
    }
    std::fs::write(out_dir.join("summary.txt"), summary + "\n").unwrap();
    assert!(
        crashes.is_empty(),
        "{} crashing inputs in {}",
        crashes.len(),
        out_dir.display()
    );
}

/// FNV-1a, to name saved inputs.
fn fxhash(d: &[u8]) -> u64 {
    d.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}
