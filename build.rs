//! Build script: `KDRAY_BUILD_ID`, a fingerprint of what decides a render's
//! bits: the compiler (`rustc -vV`), `Cargo.lock` (every dependency's
//! version) and every file under `src/` and `shaders/`. Shard identities
//! (`src/shard/`) include it, so parts rendered by two different builds of
//! the same version number never merge. Standard library only: two FNV-1a
//! 64-bit hashes with different offsets (a fingerprint, not a security
//! boundary).

use std::path::{Path, PathBuf};

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            files(&p, out);
        } else {
            out.push(p);
        }
    }
}

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    for p in ["src", "shaders", "Cargo.lock", "build.rs"] {
        println!("cargo:rerun-if-changed={p}");
    }
    let mut h = [0xcbf2_9ce4_8422_2325u64, 0x6c62_272e_07bb_0142u64];
    let mut feed = |bytes: &[u8]| {
        for &b in bytes {
            for x in &mut h {
                *x = (*x ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
            }
        }
    };
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    if let Ok(out) = std::process::Command::new(rustc).arg("-vV").output() {
        feed(&out.stdout);
    }
    let mut list = vec![root.join("Cargo.lock")];
    files(&root.join("src"), &mut list);
    files(&root.join("shaders"), &mut list);
    list.sort();
    for p in &list {
        feed(p.strip_prefix(&root).unwrap_or(p).to_string_lossy().as_bytes());
        feed(&[0]);
        feed(&std::fs::read(p).unwrap_or_default());
        feed(&[0]);
    }
    println!("cargo:rustc-env=KDRAY_BUILD_ID={:016x}{:016x}", h[0], h[1]);
    denoise_rpath();
}

/// With the feature `denoise`: the `oidn` crate links Open Image Denoise
/// from `$OIDN_DIR/lib`; that folder becomes an rpath of every binary of
/// the package (the CLI, tests, examples), so they find the library
/// without `LD_LIBRARY_PATH`. Without `OIDN_DIR` the crate asks pkg-config,
/// whose library folder the loader searches already.
fn denoise_rpath() {
    println!("cargo:rerun-if-env-changed=OIDN_DIR");
    if std::env::var_os("CARGO_FEATURE_DENOISE").is_none() {
        return;
    }
    let Some(dir) = std::env::var_os("OIDN_DIR").filter(|d| !d.is_empty()) else {
        return;
    };
    let lib = PathBuf::from(dir).join("lib");
    if !lib.is_dir() {
        panic!(
            "OIDN_DIR={}: there is no lib/ folder with libOpenImageDenoise.so in it (README, \"Denoising\")",
            lib.parent().unwrap_or(&lib).display()
        );
    }
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib.display());
}
