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
    // Every Linux kernel since 2.6.11 has the steal column in /proc/stat.
    if cfg!(target_os = "linux") {
        assert!(report.contains("- CPU steal ("), "{report}");
    }
    for (file, cols) in [("build.csv", 12), ("render.csv", 12)] {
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
    let out = std::env::temp_dir().join(format!("kdray-converge-smoke-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let run = Command::new(env!("CARGO_BIN_EXE_kdray"))
        .args(["converge", "scenes/cornell.toml", "--width", "32", "--height", "24"])
        .args(["--reference-spp", "128", "--time-budget", "5", "--out"])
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
        "backend,spp,elapsed_s,rmse,rel_mse,rmse_raw,flip_mean"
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
