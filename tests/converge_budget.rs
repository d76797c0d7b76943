//! `kdray converge --time-budget S`: S bounds each backend's render time
//! (the checkpoints' summed render time never passes it, where a run of
//! doubling batches used to overshoot by up to the whole budget), and the
//! output says what the budget does not count and what the whole command
//! took.

use std::path::{Path, PathBuf};
use std::process::Command;

fn dir() -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("converge_budget");
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn kdray() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_kdray"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

#[test]
fn the_budget_bounds_each_backends_render_time_and_the_rest_is_said() {
    // An explicit reference, so that --max-spp (not a quarter of the
    // reference's samples) is the only other stop: the budget must end it.
    let reference = dir().join("ref.exr");
    let o = kdray()
        .args(["render", "scenes/cornell.toml", "--backend", "cpu", "--width", "32"])
        .args(["--height", "24", "--spp", "16", "-q", "-o"])
        .arg(&reference)
        .output()
        .expect("runs kdray");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir().join("run");
    let budget = 0.4;
    let o = kdray()
        .args([
            "converge",
            "scenes/cornell.toml",
            "--backend",
            "both",
            "--width",
            "32",
            "--height",
            "24",
        ])
        .args([
            "--max-spp",
            "1000000",
            "--time-budget",
            &budget.to_string(),
            "--reference",
        ])
        .arg(&reference)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("runs kdray");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("converge.csv")).unwrap();
    for backend in ["gpu", "cpu"] {
        let rows: Vec<(u32, f64)> = csv
            .lines()
            .filter(|l| l.starts_with(backend))
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                (f[1].parse().unwrap(), f[2].parse().unwrap())
            })
            .collect();
        assert!(rows.len() >= 3, "{backend}: {csv}");
        let (spp, elapsed) = *rows.last().unwrap();
        assert!(
            spp < 1_000_000,
            "{backend}: the budget, not --max-spp, ended the run: {csv}"
        );
        assert!(
            elapsed <= budget,
            "{backend}: checkpoints' render time {elapsed} s passed the {budget} s budget: {csv}"
        );
    }
    // What the budget counts, what it does not, and where the time went.
    assert!(
        stdout.contains(
            "budget    --time-budget 0.4 s of render time per backend; counted: the checkpoints' render time; \
             not counted: the reference, GPU setup, error computation"
        ),
        "{stdout}"
    );
    let time = stdout.lines().find(|l| l.starts_with("time ")).expect("a time line");
    for part in [
        " gpu render ",
        ", setup ",
        " cpu render ",
        "error computation",
        " reference ",
        "whole command ",
    ] {
        assert!(time.contains(part), "`{part}` missing in: {time}");
    }
}
