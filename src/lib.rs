//! kdray: a k-d-tree-accelerated raytracer with a WGSL compute backend
//! (wgpu) and a pure-Rust CPU reference renderer implementing the same light
//! transport (`docs/transport.md`).
//!
//! Dependency direction: `math`/`rng`/`geometry` → `scene` (types, loading)
//! and `kdtree` (build, flatten, CPU traversal; neither uses the other, nor
//! wgpu) → `render` (what both renderers share: the prepared scene, the
//! [`render::Renderer`] contract, outputs and statistics) and `lights` (the
//! emitter table both path integrators sample) → `cpu` and `gpu` renderers
//! → `backend` ([`backend::open`], which chooses between them) →
//! `viewer`, `bench` and the `kdray` binary (CLI) on top. The viewer's
//! window (eframe) is the cargo feature `viewer`, on by default.

pub mod accum;
pub mod aov;
pub mod backend;
pub mod bench;
pub mod checkpoint;
pub mod cpu;
pub mod denoise;
pub mod fuzz;
pub mod geometry;
pub mod gpu;
pub mod image;
pub mod kdtree;
pub mod lights;
pub mod math;
pub mod metrics;
pub mod progressive;
pub mod render;
pub mod rng;
pub mod scene;
pub mod shard;
pub mod tonemap;
pub mod viewer;
pub mod wgsl_mirror;

/// The error and its causes joined by ": " (how the CLI and the viewer
/// print errors), like anyhow's `{:#}`, except
/// that a cause is left out when the error it causes already ends with it
/// as a whole `": "`-separated part (the image crate's decoding errors
/// repeat their cause in their own text: "Format error decoding Png:
/// Invalid PNG signature.: Invalid PNG signature.").
pub fn error_chain(e: &anyhow::Error) -> String {
    let mut out = String::new();
    let mut prev = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        let repeated = prev == text || prev.ends_with(&format!(": {text}"));
        prev = text.clone();
        if repeated {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::error_chain;
    use anyhow::anyhow;

    #[test]
    fn error_chain_drops_only_repeated_causes() {
        let e = anyhow!("Invalid PNG signature.")
            .context("Format error decoding Png: Invalid PNG signature.")
            .context("ref.png");
        assert_eq!(
            error_chain(&e),
            "ref.png: Format error decoding Png: Invalid PNG signature."
        );
        // A cause that merely ends the same text, not as a whole part, stays.
        let e = anyhow!("signature").context("bad signature").context("a.png");
        assert_eq!(error_chain(&e), "a.png: bad signature: signature");
        let e = anyhow!("x").context("x");
        assert_eq!(error_chain(&e), "x");
    }
}
