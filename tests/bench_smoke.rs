//! `kdray bench --quick` end to end: the report, CSV files and plots exist
//! and parse. No timing assertions (timings depend on the machine's load).

use std::process::Command;

#[test]
fn bench_quick_writes_report_csv_and_svg() {
    let out = std::env::temp_dir().join(format!("kdray-bench-smoke-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let status = Command::new(env!("CARGO_BIN_EXE_kdray"))
        .args(["bench", "--quick", "--out"])
        .arg(&out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .status()
        .expect("runs kdray");
    assert!(status.success(), "kdray bench --quick failed: {status}");
    let report = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(report.contains("## Build") && report.contains("## Targets"), "{report}");
    assert!(report.contains("load average"), "{report}");
    // The report is generated whole, its preface included: how it was
    // made and what each figure is, with no paragraph left to write by hand.
    for phrase in [
        "Written by `kdray bench` on ",
        "no line of this file is edited by hand",
        "cargo run --release --features peers -- bench --peers --out docs/bench",
        "Each timing is the median (min–max) of runs timed one by one, every run kept, none picked: 1 (`--runs`)",
        "within the noise of these runs",
    ] {
        assert!(report.contains(phrase), "`{phrase}` missing in:\n{report}");
    }
    assert!(report.contains("\n- build: kdray "), "{report}");
    // Every Linux kernel since 2.6.11 has the steal column in /proc/stat.
    if cfg!(target_os = "linux") {
        assert!(report.contains("- CPU steal ("), "{report}");
    }
    for (file, cols) in [("build.csv", 13), ("render.csv", 12)] {
        let text = std::fs::read_to_string(out.join(file)).expect(file);
        let mut lines = text.lines();
        assert_eq!(lines.next().unwrap().split(',').count(), cols, "{file} header");
        let rows: Vec<&str> = lines.collect();
        assert!(!rows.is_empty(), "{file} has no rows");
        for r in rows {
            let f: Vec<&str> = r.split(',').collect();
            assert_eq!(f.len(), cols, "{file}: {r}");
            assert!(f[1].parse::<usize>().unwrap() > 0, "{file}: {r}");
            // Every numeric column is finite (a NaN median parses as f64).
            for x in &f[1..] {
                if let Ok(v) = x.parse::<f64>() {
                    assert!(v.is_finite(), "{file}: non-finite figure in {r}");
                }
            }
        }
    }
    // The GPU figures exist (CI has lavapipe), the ray kernel's included.
    let tp = std::fs::read_to_string(out.join("throughput.csv")).expect("throughput.csv");
    for kind in [
        "cpu,random,",
        "gpu,primary_render,",
        "gpu,primary_kernel,",
        "gpu,random_kernel,",
    ] {
        let row = tp.lines().find(|l| l.starts_with(kind));
        let rate = row.and_then(|r| r.split(',').nth(2)?.parse::<f64>().ok());
        assert!(rate.is_some_and(|v| v > 0.0), "{kind}: {tp}");
    }
    assert!(report.contains("| GPU | random (ray kernel) |"), "{report}");
    // The speed targets: every one listed, in the report and in
    // targets.json; without `--peers` the Mitsuba and obvhs ones say so,
    // the kdray-only ones (GPU/CPU ratio) carry a measured figure.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("targets.json")).expect("targets.json")).unwrap();
    let targets = json.as_array().expect("a list of targets");
    let names: Vec<&str> = targets.iter().map(|t| t["name"].as_str().unwrap()).collect();
    for name in [
        "cpu_render_vs_mitsuba_llvm",
        "cpu_error_vs_mitsuba_llvm",
        "cpu_path_render_vs_mitsuba_llvm",
        "cpu_path_error_vs_mitsuba_llvm",
        "cpu_path_efficiency_vs_mitsuba_llvm",
        "time_to_first_image_vs_mitsuba",
        "random_rays_vs_obvhs",
        "primary_rays_vs_obvhs",
        "build_all_cores_vs_obvhs",
        "build_single_thread_vs_obvhs",
        "build_time_exponent",
        "gpu_vs_cpu_render",
        "scale_render_vs_mitsuba_llvm",
        "scale_peak_memory_vs_mitsuba",
        "scale_time_to_first_image_vs_mitsuba",
        "scale_load_build_vs_mitsuba",
    ] {
        assert!(names.contains(&name), "{name} missing from {names:?}");
        assert!(
            report.contains(&format!("| {name} | ")),
            "{name} missing from the report"
        );
    }
    let by = |n: &str| targets.iter().find(|t| t["name"] == n).unwrap();
    assert!(
        by("cpu_render_vs_mitsuba_llvm")["note"]
            .as_str()
            .unwrap()
            .contains("no `--peers`")
    );
    assert!(by("cpu_render_vs_mitsuba_llvm")["met"].is_null());
    assert!(by("gpu_vs_cpu_render")["measured"].as_f64().is_some_and(|r| r > 0.0));
    // Issue 29's limit.
    assert_eq!(by("build_single_thread_vs_obvhs")["target"].as_f64(), Some(3.0));
    // The scale scene runs only in full `--peers` runs, and says so.
    assert!(
        by("scale_render_vs_mitsuba_llvm")["note"]
            .as_str()
            .unwrap()
            .contains("--quick")
    );
    for svg in ["build_time.svg", "render_time.svg", "speedup.svg"] {
        let text = std::fs::read_to_string(out.join(svg)).expect(svg);
        assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"), "{svg}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// `kdray converge` without a reference on both backends: the CSV has one
/// row per checkpoint (1, 2, 4, … spp), the error falls from the first to
/// the last checkpoint, the plot exists, and the fitted slope is printed.
#[test]
fn converge_writes_falling_error_curves() {
    converge_falls("scenes/cornell.toml", "whitted");
}

/// The same for the path integrator, on both backends.
#[test]
fn converge_writes_falling_error_curves_for_path() {
    converge_falls("scenes/cornell_path.toml", "path");
}

fn converge_falls(scene: &str, tag: &str) {
    let out = std::env::temp_dir().join(format!("kdray-converge-smoke-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let run = Command::new(env!("CARGO_BIN_EXE_kdray"))
        .args([
            "converge",
            scene,
            "--backend",
            "both",
            "--width",
            "32",
            "--height",
            "24",
        ])
        // No time budget (`inf`): the checkpoints stop at 1/4 of the
        // reference's spp, whatever the machine's load. A budget let a
        // busy CI machine's lavapipe end the GPU curve after its first
        // checkpoint and fail the count below: 3.8 s for the first sample
        // of 32×24 at load average 10, against 13-18 ms on a quiet machine
        // (pipeline cache on or off: not a compile at the first dispatch).
        .args(["--reference-spp", "128", "--time-budget", "inf", "--out"])
        .arg(&out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("runs kdray");
    let stderr = String::from_utf8_lossy(&run.stderr);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "kdray converge failed: {stderr}");
    assert!(stdout.contains("slope vs time: RMSE -"), "{stdout}");
    let csv = std::fs::read_to_string(out.join("converge.csv")).expect("converge.csv");
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "backend,spp,elapsed_s,rmse,rel_mse,rmse_raw,flip_mean,rays"
    );
    for backend in ["gpu", "cpu"] {
        let rows: Vec<Vec<f64>> = csv
            .lines()
            .filter(|l| l.starts_with(backend))
            .map(|l| l.split(',').skip(1).map(|x| x.parse().unwrap()).collect())
            .collect();
        assert!(rows.len() >= 5, "{backend}: {csv}");
        let spp: Vec<f64> = rows.iter().map(|r| r[0]).collect();
        assert_eq!(&spp[..3], &[1.0, 2.0, 4.0], "{backend}: checkpoints double");
        assert_eq!(
            spp.last(),
            Some(&32.0),
            "{backend}: checkpoints stop at 1/4 of the reference's spp"
        );
        let (first, last) = (rows[0][2], rows.last().unwrap()[2]);
        assert!(last < 0.5 * first, "{backend}: RMSE {first} -> {last} does not fall");
        // The corrected RMSE never exceeds the raw one.
        assert!(rows.iter().all(|r| r[2] <= r[4] + 1e-12), "{backend}: {csv}");
    }
    let svg = std::fs::read_to_string(out.join("converge.svg")).expect("converge.svg");
    assert!(svg.starts_with("<svg") && svg.contains("slope"), "converge.svg");
    let _ = std::fs::remove_dir_all(&out);
}

/// A target's verdict weighs the min–max ranges, not the medians alone:
/// ranges that overlap are "within noise", never a yes or no that the
/// next run could flip (the "≥ obvhs" target did).
#[test]
fn verdicts_say_when_ranges_overlap() {
    use kdray::bench::stats::{Order, Summary};
    use kdray::bench::suite::verdict;
    let s = |xs: &[f64]| Summary::of(xs).unwrap();
    // Medians 7.45 against 7.30: the medians say "faster", the ranges do not.
    let (ours, peer) = (s(&[7.1, 7.45, 7.6]), s(&[6.9, 7.3, 7.5]));
    assert_eq!(ours.order(&peer), Order::Overlap);
    assert_eq!(
        verdict(ours.order(&peer), Order::Above),
        "within noise (the min–max ranges overlap)"
    );
    assert_eq!(verdict(s(&[8.0, 8.2]).order(&peer), Order::Above), "yes");
    assert_eq!(verdict(s(&[5.0, 5.2]).order(&peer), Order::Above), "**no**");
    // Against a limit (≤ 120 ms): a range that straddles it is no verdict.
    assert_eq!(
        verdict(s(&[110.0, 125.0]).order_to(120.0), Order::Below),
        "within noise (the min–max ranges overlap)"
    );
    assert_eq!(verdict(s(&[110.0, 115.0]).order_to(120.0), Order::Below), "yes");
}

/// `--peers` (cargo feature `peers`) runs: the obvhs comparison on the
/// 320-triangle dragknob at 64×48 primary rays, 3 runs (CI runs this test
/// with `--features peers`; the full comparison is `kdray bench --peers`).
/// It produces finite figures for both structures, agreeing hits, and the
/// report's Peers section and target line.
#[cfg(feature = "peers")]
#[test]
fn peers_comparison_runs_on_a_small_mesh() {
    let bs = kdray::bench::scenes::mesh_scene("dragknob.obj").expect("scenes/meshes/dragknob.obj");
    let (f, md) = kdray::bench::suite::peer_report(&bs, 64, 48, 3).expect("peer comparison");
    assert_eq!(f.triangles, bs.model_triangles);
    assert_eq!(f.rows.len(), 2);
    // Every other pixel of 64×48, and as many random rays.
    assert_eq!(f.total, 2 * 32 * 24);
    assert!(
        f.agree as f64 >= 0.99 * f.total as f64,
        "{} of {} agree",
        f.agree,
        f.total
    );
    for r in &f.rows {
        for (what, x) in [
            ("build ms", r.build_ms),
            ("all-cores build ms", r.build_all_cores_ms),
            ("primary Mrays/s", r.primary_mrays),
            ("random Mrays/s", r.random_mrays),
        ] {
            assert_eq!(x.n, 3, "{}: {what}", r.name);
            assert!(
                x.min > 0.0 && x.max.is_finite() && x.min <= x.median && x.median <= x.max,
                "{}: {what} {x:?}",
                r.name
            );
        }
    }
    assert!(
        md.contains(&format!("## Peers ({} triangles, single-threaded)", f.triangles)),
        "{md}"
    );
    assert!(md.contains("median (min–max) of 3 runs"), "{md}");
    assert!(
        md.contains("| kdray k-d tree") && md.contains("| obvhs 0.4 CWBVH"),
        "{md}"
    );
    let target = md
        .lines()
        .find(|l| l.starts_with("| CPU primary-ray throughput ≥ obvhs BVH"))
        .unwrap_or_else(|| panic!("no target line in {md}"));
    assert!(
        ["| yes |", "| **no** |", "| within noise (the min–max ranges overlap) |"]
            .iter()
            .any(|v| target.ends_with(v)),
        "{target}"
    );
}
