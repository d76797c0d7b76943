//! Times the k-d tree build of an OBJ mesh, single-threaded:
//! `cargo run --release --example kd_build -- MESH.obj [REPS] [exact|binned] [MIN_GAIN]`.
//! Prints the fastest and the median of REPS builds with the tree's figures.

use kdray::kdtree::{BuildMethod, BuildOptions, KdTree, bench::read_obj_triangles};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(path) = args.get(1) else {
        eprintln!("usage: kd_build MESH.obj [REPS] [exact|binned] [MIN_GAIN]");
        std::process::exit(2);
    };
    let reps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(9);
    let mut opts = BuildOptions::default();
    match args.get(3).map(String::as_str) {
        Some("exact") => opts.method = BuildMethod::Exact,
        Some("binned") => opts.method = BuildMethod::Binned,
        None => {}
        Some(other) => {
            eprintln!("unknown method {other:?}: exact or binned");
            std::process::exit(2);
        }
    }
    if let Some(g) = args.get(4).and_then(|s| s.parse().ok()) {
        opts.min_gain = g;
    }
    let prims = match read_obj_triangles(std::path::Path::new(path)) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    };
    let mut times = Vec::new();
    let mut tree = None;
    for _ in 0..reps.max(1) {
        let t0 = Instant::now();
        let t = KdTree::build(&prims, &opts);
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        tree = Some(t);
    }
    times.sort_by(f64::total_cmp);
    let t = tree.unwrap();
    if std::env::var("PROFILE").is_ok() {
        profile(&t);
    }
    let s = t.stats;
    // FNV-1a over the node and index arrays: equal fingerprints mean
    // identical trees (for refactors that must not change the build).
    let fingerprint = bytemuck::cast_slice::<_, u8>(&t.nodes)
        .iter()
        .chain(bytemuck::cast_slice::<_, u8>(&t.prim_indices))
        .fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
            (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
        });
    println!("tree fingerprint {fingerprint:016x}");
    println!(
        "{path}: {} triangles, {:?}, min_gain {}: build min {:.1} ms, median {:.1} ms ({} runs); \
         {} nodes, {} leaves, depth {}, SAH cost {:.3}, {:.2} prims/leaf",
        prims.len(),
        opts.method,
        opts.min_gain,
        times[0],
        times[times.len() / 2],
        times.len(),
        s.nodes,
        s.leaves,
        s.max_depth,
        s.sah_cost,
        s.mean_prims_per_leaf
    );
}

fn profile(t: &KdTree) {
    // (refs in subtree, depth) per node, iteratively.
    let nodes = &t.nodes;
    let mut refs = vec![0u64; nodes.len()];
    for i in (0..nodes.len()).rev() {
        let n = nodes[i];
        refs[i] = if n.is_leaf() {
            n.prim_count() as u64
        } else {
            refs[i + 1] + refs[n.above_child() as usize]
        };
    }
    let mut hist = [(0u64, 0u64); 65];
    for i in 0..nodes.len() {
        if !nodes[i].is_leaf() {
            let b = (64 - refs[i].max(1).leading_zeros()) as usize;
            hist[b].0 += 1;
            hist[b].1 += refs[i];
        }
    }
    for (b, (c, r)) in hist.iter().enumerate() {
        if *c > 0 {
            println!(
                "interior n in [{}, {}): {c} nodes, {r} ref-visits",
                1u64 << (b - 1),
                1u64 << b
            );
        }
    }
}
