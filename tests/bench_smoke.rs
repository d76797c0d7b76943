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
    for (file, cols) in [("build.csv", 10), ("render.csv", 12)] {
        let text = std::fs::read_to_string(out.join(file)).expect(file);
        let mut lines = text.lines();
        assert_eq!(lines.next().unwrap().split(',').count(), cols, "{file} header");
        let rows: Vec<&str> = lines.collect();
        assert!(!rows.is_empty(), "{file} has no rows");
        for r in rows {
            let f: Vec<&str> = r.split(',').collect();
            assert_eq!(f.len(), cols, "{file}: {r}");
            assert!(f[1].parse::<usize>().unwrap() > 0, "{file}: {r}");
            assert!(f[2].parse::<f64>().is_ok(), "{file}: {r}");
        }
    }
    for svg in ["build_time.svg", "render_time.svg", "speedup.svg"] {
        let text = std::fs::read_to_string(out.join(svg)).expect(svg);
        assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"), "{svg}");
    }
    let _ = std::fs::remove_dir_all(&out);
}
