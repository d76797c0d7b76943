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

/// Without `--reference`: the reference's cost is said before it is
/// rendered, it is kept in the output folder and reused by the next run of
/// the same scene and settings; the output goes where asked (by default
/// `<scene>-converge` in the current folder, not `target/converge`); the
/// time parts printed add up to the whole command; and `--adaptive` adds an
/// adaptive curve within the same budget, compared at equal time.
#[test]
fn the_reference_is_announced_and_kept_and_the_parts_add_up() {
    let cwd = dir().join("cwd");
    let _ = std::fs::remove_dir_all(&cwd);
    std::fs::create_dir_all(&cwd).unwrap();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell.toml");
    let budget = 0.5;
    let run = || {
        let o = Command::new(env!("CARGO_BIN_EXE_kdray"))
            .current_dir(&cwd)
            .arg("converge")
            .arg(&scene)
            .args([
                "--backend",
                "cpu",
                "--width",
                "32",
                "--height",
                "24",
                "--reference-spp",
                "64",
            ])
            .args(["--adaptive", "--time-budget", &budget.to_string()])
            .output()
            .expect("runs kdray");
        let (out, err) = (
            String::from_utf8_lossy(&o.stdout).into_owned(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        );
        assert!(o.status.success(), "{err}");
        (out, err)
    };
    let (out, err) = run();
    let folder = cwd.join("cornell-converge");
    assert!(
        folder.join("converge.csv").exists() && !cwd.join("target").exists(),
        "{out}"
    );
    // Said up front: the plan, then the reference's estimated cost, before
    // any checkpoint.
    let said = err
        .find("reference: no --reference, so one is rendered on the CPU at 64 spp")
        .expect(&err);
    assert!(
        err[said..].contains("about ") && err.contains("writing to cornell-converge"),
        "{err}"
    );
    let first_checkpoint = err.find("cpu     1 spp").expect(&err);
    assert!(said < first_checkpoint, "{err}");
    for f in [
        "reference.exr",
        "reference.json",
        "adaptive.csv",
        "summary.md",
        "converge.svg",
    ] {
        assert!(folder.join(f).exists(), "{f} missing: {out}");
    }
    let adaptive = std::fs::read_to_string(folder.join("adaptive.csv")).unwrap();
    let last: Vec<&str> = adaptive.lines().last().unwrap().split(',').collect();
    assert_eq!(last[0], "cpu", "{adaptive}");
    assert!(last[2].parse::<f64>().unwrap() <= budget, "{adaptive}");
    assert!(out.contains("cpu adaptive: "), "{out}");

    // The parts of the whole command's time add up to it.
    let parts_sum = |out: &str| {
        let line = out.lines().find(|l| l.starts_with("time ")).expect(out).to_string();
        let secs = |after: &str| -> Vec<f64> {
            line.match_indices(after)
                .map(|(i, _)| {
                    let rest = &line[i + after.len()..];
                    rest[..rest.find(' ').unwrap()].parse::<f64>().unwrap()
                })
                .collect()
        };
        let parts: f64 = ["render ", "error computation ", "reference ", "loading ", "other "]
            .iter()
            .flat_map(|p| secs(p))
            .sum();
        (parts, secs("whole command ")[0], line)
    };
    let (parts, whole, line) = parts_sum(&out);
    assert!(
        (parts - whole).abs() <= 0.05 + 0.01 * whole,
        "{parts} s of parts for {whole} s: {line}"
    );

    // The second run reuses the kept reference.
    let (out2, err2) = run();
    assert!(err2.contains("reference: reusing"), "{err2}");
    let (_, whole2, line2) = parts_sum(&out2);
    let reference2: f64 = line2
        .split("reference ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(reference2 < 0.1 && whole2 < whole, "{line2} after {line}");
}
