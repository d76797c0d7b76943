//! `kdray render` for renders a user leaves alone (issue 33), run as a user
//! would (the built binary): `--time-limit` (whole passes, the same bits as
//! `--spp N`), `--checkpoint` under SIGINT and `kill -9` at arbitrary
//! moments and `--resume` to the uninterrupted render's bits (CPU Whitted
//! and path; GPU path), the checkpoint interval kept, foreign and truncated
//! checkpoints refused naming the difference, `--noise-threshold`
//! deterministic and split by tiles to the same bits, every output checked
//! for writability before loading (`/proc`, a read-only folder as a
//! non-root user, a full disk), stats on interrupt, and the one warning
//! whenever whitted meets emission.

use kdray::image::Image;
use serde_json::Value;
use std::ffi::OsString;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant, SystemTime};

fn dir(tag: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli_long").join(tag);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn scene(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name)
}

fn kdray() -> Command {
    Command::new(env!("CARGO_BIN_EXE_kdray"))
}

/// Owned command-line arguments (paths and words mixed).
type Args = Vec<OsString>;

fn run(args: &[OsString]) -> Output {
    kdray().arg("render").args(args).output().expect("runs kdray")
}

fn os(args: &[&str]) -> Args {
    args.iter().map(OsString::from).collect()
}

fn p(path: &Path) -> OsString {
    path.as_os_str().to_owned()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn same_bits(a: &Image, b: &Image) -> bool {
    a.width == b.width
        && a.height == b.height
        && a.pixels
            .iter()
            .zip(&b.pixels)
            .all(|(p, q)| p.to_array().map(f32::to_bits) == q.to_array().map(f32::to_bits))
}

fn stats(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Starts `kdray render` with `args`, waits until it renders (the k-d tree
/// line comes just before) and `wait` more, and returns the child.
fn start(args: &[OsString], wait: Duration) -> Child {
    let mut cmd = kdray();
    cmd.arg("render").args(args);
    start_command(cmd, wait)
}

/// [`start`] of a command line made otherwise (`kdray render` under `sh`).
fn start_command(mut cmd: Command, wait: Duration) -> Child {
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    loop {
        line.clear();
        assert!(out.read_line(&mut line).unwrap() > 0, "kdray exited before rendering");
        if line.starts_with("k-d tree") {
            break;
        }
    }
    // Keep reading stdout so that a full pipe never blocks kdray.
    std::thread::spawn(move || std::io::copy(&mut out, &mut std::io::sink()));
    std::thread::sleep(wait);
    assert!(child.try_wait().unwrap().is_none(), "the render finished too soon");
    child
}

/// Sends SIGINT (the shell's `kill`) and waits for the exit.
fn interrupt(mut child: Child) -> (Option<i32>, String) {
    let ok = Command::new("sh")
        .args(["-c", &format!("kill -INT {}", child.id())])
        .status()
        .unwrap();
    assert!(ok.success());
    let t = Instant::now();
    while child.try_wait().unwrap().is_none() {
        assert!(t.elapsed() < Duration::from_secs(30), "no exit within 30 s of SIGINT");
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = child.wait_with_output().unwrap();
    (out.status.code(), text(&out.stderr))
}

/// The render options of the interrupted-and-resumed renders: small, long
/// enough to be interrupted twice.
fn long_args(scene: &Path, backend: &str, spp: &str, out: &Path) -> Args {
    let mut v = vec![p(scene)];
    v.extend(os(&[
        "--backend",
        backend,
        "--width",
        "32",
        "--height",
        "24",
        "--spp",
        spp,
        "-o",
    ]));
    v.push(p(out));
    v
}

/// A render interrupted by SIGINT (its checkpoint written as it stops),
/// then killed with `kill -9` at an arbitrary moment (mid-step: the
/// checkpoint is the last one written on the interval), then resumed to
/// the end, has the bits of the uninterrupted render; the checkpoints come
/// at most one interval (+ one step's slack) apart, so a kill loses at
/// most that; and `--resume FILE` alone runs the checkpoint's command.
fn check_kill_and_resume(tag: &str, scene_name: &str, backend: &str, spp: &str) {
    let d = dir(tag);
    let s = scene(scene_name);
    let plain = d.join("plain.exr");
    let o = run(&long_args(&s, backend, spp, &plain));
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = d.join("out.exr");
    let ck = d.join("render.kdck");
    let json = d.join("stats.json");
    let mut args = long_args(&s, backend, spp, &out);
    args.extend(["--checkpoint".into(), p(&ck), "--stats-json".into(), p(&json)]);

    // 1. SIGINT: stops at the next step, writes the checkpoint (the only
    // one: the interval is an hour) and the stats, not the image.
    let mut first_run = args.clone();
    first_run.extend(os(&["--checkpoint-every", "1h"]));
    let (code, err) = interrupt(start(&first_run, Duration::from_millis(500)));
    assert_eq!(code, Some(130), "{err}");
    assert!(
        err.contains("was not written (--save-partial keeps the samples so far); the checkpoint")
            && err.contains("--resume"),
        "{err}"
    );
    assert!(!out.exists());
    let st = stats(&json);
    assert_eq!(st["stopped"], "interrupted", "{st}");
    assert_eq!(st["image_written"], false, "{st}");
    let first = st["spp_done"].as_u64().unwrap();
    assert!(first > 0, "{st}");
    assert_eq!(st["outputs"]["checkpoint"], ck.display().to_string(), "{st}");
    // A stop by SIGINT loses nothing: the checkpoint holds every sample the
    // stats count.
    let held = kdray::checkpoint::read(&ck).unwrap().state.report();
    assert_eq!((held.spp_min, held.spp_max), (first as u32, first as u32), "{tag}");

    // 2. Resumed, then killed: the checkpoint's writes are watched.
    let mut resume = args.clone();
    resume.extend(os(&["--checkpoint-every", "0.4s", "--resume"]));
    resume.push(p(&ck));
    let mut child = start(&resume, Duration::ZERO);
    let mtime = || std::fs::metadata(&ck).and_then(|m| m.modified()).ok();
    let mut writes: Vec<SystemTime> = Vec::new();
    let mut last = mtime();
    // From the first write of this run (after the GPU's setup, which
    // takes seconds on a loaded machine).
    let t = Instant::now();
    while mtime() == last {
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "{tag}: no checkpoint within 60 s"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "{tag}: the render finished too soon"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    writes.push(SystemTime::now());
    last = mtime();
    let watch = Instant::now();
    // Until three more writes (about 1.2 s) or 2 s: an idle machine renders
    // these scenes several times faster than a loaded one, and the render
    // must still be running when it is killed.
    while watch.elapsed() < Duration::from_millis(2000) && writes.len() < 4 {
        let now = mtime();
        if now != last {
            writes.push(SystemTime::now());
            last = now;
        }
        std::thread::sleep(Duration::from_millis(5));
        assert!(
            child.try_wait().unwrap().is_none(),
            "{tag}: the render finished too soon"
        );
    }
    child.kill().unwrap(); // SIGKILL
    let killed = SystemTime::now();
    child.wait().unwrap();
    assert!(
        writes.len() >= 3,
        "{tag}: {} checkpoint writes in 2 s at a 0.4 s interval",
        writes.len()
    );
    // Written when the next step (a quarter interval, 0.1 s) is predicted
    // to end past the interval: a gap is the interval plus what a step runs
    // over its prediction, the fsyncs and the test's polling. The 0.5 s
    // allow a step three times slower than the one it was predicted from
    // (0.3 s: four renders sharing two cores come and go) and 0.2 s of
    // fsync and scheduling. No writes on the interval (only at the stop),
    // or steps not shortened to a quarter interval (a second each), still
    // fail.
    let mut gaps: Vec<f64> = writes
        .windows(2)
        .map(|w| w[1].duration_since(w[0]).unwrap().as_secs_f64())
        .collect();
    gaps.push(killed.duration_since(*writes.last().unwrap()).unwrap().as_secs_f64());
    assert!(
        gaps.iter().all(|&g| g <= 0.9),
        "{tag}: checkpoints {gaps:?} s apart at a 0.4 s interval"
    );

    // 3. `--resume FILE` alone: the checkpoint's command line, to the end.
    let o = kdray()
        .current_dir("/")
        .args(["render", "--resume"])
        .arg(&ck)
        .output()
        .unwrap();
    assert!(o.status.success(), "{tag}: {}", text(&o.stderr));
    assert!(text(&o.stdout).starts_with("resume    render "), "{}", text(&o.stdout));
    let st = stats(&json);
    assert_eq!(st["stopped"], "complete", "{st}");
    assert_eq!(st["resumed_from"], ck.display().to_string(), "{st}");
    assert!(st["resumed_spp"].as_u64().unwrap() >= first, "{st}");
    let (a, b) = (Image::load(&plain).unwrap(), Image::load(&out).unwrap());
    assert!(
        same_bits(&a, &b),
        "{tag}: the resumed render differs from the uninterrupted one"
    );
}

#[test]
fn interrupted_renders_resume_to_the_same_bits_on_the_cpu() {
    // At 1500 / 3000 spp, 4.5 to 9 s each uninterrupted on a loaded 2-core
    // machine, but short enough on an idle one (CI) that the whitted render
    // finished inside the kill phase, which needs about 1.5 s of it left
    // after the interrupted first run: 2500 / 5000 spp (whitted samples its
    // area light 3×3 times a point).
    check_kill_and_resume("cpu-whitted", "cornell.toml", "cpu", "2500");
    check_kill_and_resume("cpu-path", "cornell_path.toml", "cpu", "5000");
}

#[test]
fn interrupted_renders_resume_to_the_same_bits_on_the_gpu() {
    // 5 to 8 s uninterrupted on lavapipe.
    check_kill_and_resume("gpu-path", "cornell_path.toml", "gpu", "600");
}

/// `--time-limit`: whole passes until the time is up, said on stdout and
/// in the stats, and the image is the `--spp N` render of the samples it
/// got, bit for bit.
#[test]
fn a_time_limit_renders_whole_passes_within_it() {
    let d = dir("time_limit");
    let (out, json) = (d.join("t.exr"), d.join("t.json"));
    let mut args = long_args(&scene("cornell.toml"), "cpu", "1000000", &out);
    args.extend(os(&["--time-limit", "1.5s", "--stats-json"]));
    args.push(p(&json));
    let o = run(&args);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    let st = stats(&json);
    let n = st["spp_done"].as_u64().unwrap();
    assert!(
        stdout.contains(&format!(
            "--time-limit 1.5 s: stopped after {n} of 1000000 samples per pixel (whole passes)"
        )),
        "{stdout}"
    );
    assert_eq!(
        (st["stopped"].as_str(), st["time_limit_s"].as_f64()),
        (Some("time_limit"), Some(1.5))
    );
    let ms = st["render_ms"].as_f64().unwrap();
    // A pass that would end past the limit is not started; the last step
    // is predicted from the one before and kept to a quarter of what is
    // left, so it passes the limit only by what it runs slower than that
    // (a pass here is ~5 ms). The 0.5 s allow a step stalled on a machine
    // shared five ways; a limit ignored (a million spp) fails, and so does
    // one a second late. A stop on a misprediction from a slow step comes
    // early, never before a third of the limit.
    assert!(n > 1 && ms <= 2000.0 && ms > 500.0, "{n} spp in {ms} ms: {st}");
    let plain = d.join("plain.exr");
    let n = n.to_string();
    let o = run(&long_args(&scene("cornell.toml"), "cpu", &n, &plain));
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        same_bits(&Image::load(&out).unwrap(), &Image::load(&plain).unwrap()),
        "the time-limited render is not the --spp {n} render"
    );
}

/// A checkpoint of another render is refused, naming the difference: a
/// setting, the sample count, the scene, the backend, adaptive sampling,
/// kdray's build; a truncated one is refused as truncated.
#[test]
fn foreign_and_truncated_checkpoints_are_refused() {
    let d = dir("foreign");
    let ck = d.join("c.kdck");
    let out = d.join("o.exr");
    let s = scene("cornell.toml");
    let base = |extra: &[&str]| {
        let mut a = long_args(&s, "cpu", "4", &out);
        a.extend(os(extra));
        a
    };
    let mut make = base(&[]);
    make.extend(["--checkpoint".into(), p(&ck)]);
    let o = run(&make);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let other_scene = scene("glass.toml");
    let cases: Vec<(Args, &str)> = vec![
        (base(&["--seed", "7"]), "seed 0 against 7"),
        (base(&["--max-depth", "3"]), "max_depth 8 against 3"),
        (long_args(&s, "cpu", "9", &out), "spp 4 against 9"),
        (
            base(&["--noise-threshold", "0.1"]),
            "uniform sampling against noise_threshold=0.1",
        ),
        (
            base(&["--backend", "gpu"]),
            "rendered on the cpu, this render is on the gpu",
        ),
        (long_args(&other_scene, "cpu", "4", &out), "glass.toml"),
    ];
    for (mut args, want) in cases {
        args.extend(["--resume".into(), p(&ck)]);
        let o = run(&args);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{want}: {err}");
        assert!(
            err.contains("a checkpoint of another render") && err.contains(want),
            "`{want}` in: {err}"
        );
    }
    // Another build: the checkpoint rewritten with another build's id.
    let mut c = kdray::checkpoint::read(&ck).unwrap();
    c.header.build = "00112233445566778899aabbccddeeff".into();
    let other = d.join("other_build.kdck");
    kdray::checkpoint::write(&other, &c.header, &c.state).unwrap();
    let mut args = base(&[]);
    args.extend(["--resume".into(), p(&other)]);
    let err = text(&run(&args).stderr);
    assert!(err.contains("(build 001122334455), this is kdray"), "{err}");
    // Truncated (a copy cut short, a full disk): refused as such.
    let bytes = std::fs::read(&ck).unwrap();
    let cut = d.join("cut.kdck");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let mut args = base(&[]);
    args.extend(["--resume".into(), p(&cut)]);
    let o = run(&args);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("cut.kdck: cannot resume from it: the file is truncated"),
        "{err}"
    );
}

/// Adaptive sampling from the command line: the same bits twice, its
/// figures in the stats and on stdout, and tile shards (`--shard-by
/// tiles`, bands of whole tile rows) merging to the single render's bits;
/// a sample split is refused. On both backends (the GPU's tiles are
/// column and row ranges of its render loop).
#[test]
fn adaptive_renders_are_deterministic_and_split_by_tiles_exactly_on_the_cpu() {
    check_adaptive_cli("cpu");
}

#[test]
fn adaptive_renders_are_deterministic_and_split_by_tiles_exactly_on_the_gpu() {
    check_adaptive_cli("gpu");
}

fn check_adaptive_cli(backend: &str) {
    let d = dir(&format!("adaptive-{backend}"));
    let s = scene("cornell_path.toml");
    let common = [
        "--backend",
        backend,
        "--width",
        "48",
        "--height",
        "70",
        "--spp",
        "256",
        "--noise-threshold",
        "0.15",
    ];
    let render = |out: &Path, extra: &[&str]| {
        let mut a = vec![p(&s)];
        a.extend(os(&common));
        a.extend(os(extra));
        a.extend(["-o".into(), p(out)]);
        run(&a)
    };
    let (a, b, json) = (d.join("a.exr"), d.join("b.exr"), d.join("a.json"));
    let o = render(&a, &["--stats-json", json.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains("adaptive  noise threshold 0.15: "),
        "{}",
        text(&o.stdout)
    );
    let st = stats(&json);
    let ad = &st["adaptive"];
    assert_eq!(
        (ad["noise_threshold"].as_f64(), ad["min_spp"].as_u64()),
        (Some(0.15), Some(16)),
        "{st}"
    );
    assert_eq!(ad["tiles"], 6, "{st}");
    assert!(
        ad["spp_min"].as_u64().unwrap() >= 16 && ad["spp_max"].as_u64().unwrap() <= 256,
        "{st}"
    );
    assert!(ad["spp_min"] != ad["spp_max"], "every tile took the same samples: {st}");
    assert_eq!(st["stopped"], "noise_threshold", "{st}");
    let o = render(&b, &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let single = Image::load(&a).unwrap();
    assert!(
        same_bits(&single, &Image::load(&b).unwrap()),
        "two adaptive renders differ"
    );
    // 70 rows are three tile rows: shard 1/2 is rows 0..32, 2/2 32..70.
    let parts: Vec<PathBuf> = (1..=2).map(|k| d.join(format!("p{k}.exr"))).collect();
    for (k, p) in parts.iter().enumerate() {
        let o = render(p, &["--shard", &format!("{}/2", k + 1), "--shard-by", "tiles"]);
        assert!(o.status.success(), "{}", text(&o.stderr));
    }
    let merged = d.join("m.exr");
    let o = kdray()
        .arg("merge")
        .args(&parts)
        .arg("-o")
        .arg(&merged)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains("merged    2 of 2 parts"),
        "{}",
        text(&o.stdout)
    );
    assert!(
        same_bits(&single, &Image::load(&merged).unwrap()),
        "merged adaptive tile shards differ from the single render"
    );
    let o = render(&d.join("x.exr"), &["--shard", "1/2"]);
    assert!(text(&o.stderr).contains("splits by tiles only"), "{}", text(&o.stderr));
}

/// Every output is checked before the scene is loaded: nothing on stdout,
/// exit 2, the path named.
fn refused_up_front(o: &Output, want: &str) {
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{want}: {err}");
    assert!(err.starts_with("error: ") && err.contains(want), "`{want}` in: {err}");
    assert!(o.stdout.is_empty(), "{want}: rendered first: {}", text(&o.stdout));
}

/// Outputs that cannot be written are refused before loading: in `/proc`
/// (which refuses root too), a directory, a read-only folder (as `nobody`
/// where the tests run as root, who would bypass the permission), and a
/// full disk (a 256 KiB tmpfs, where the tests may mount one).
#[test]
fn unwritable_outputs_are_refused_before_loading() {
    let d = dir("writable");
    let s = scene("cornell.toml");
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tri.obj");
    let ok_png = d.join("ok.png");
    let small = ["--backend", "cpu", "--width", "8", "--height", "8", "--spp", "1"];
    let with = |input: &Path, out: &Path, extra: &[&str]| {
        let mut a = vec![p(input)];
        a.extend(os(&small));
        a.extend(["-o".into(), p(out)]);
        a.extend(os(extra));
        run(&a)
    };
    refused_up_front(
        &with(&s, Path::new("/proc/x.png"), &[]),
        "/proc/x.png: cannot write the output",
    );
    refused_up_front(
        &with(&s, &ok_png, &["--stats-json", "/proc/s.json"]),
        "/proc/s.json: cannot write the stats JSON",
    );
    refused_up_front(
        &with(&s, &ok_png, &["--checkpoint", "/proc/c.kdck"]),
        "/proc/c.kdck: cannot write the checkpoint",
    );
    refused_up_front(
        &with(&model, &ok_png, &["--write-scene", "/proc/s.toml"]),
        "/proc/s.toml: cannot write the scene file",
    );
    std::fs::create_dir_all(d.join("dir.kdck")).unwrap();
    refused_up_front(
        &with(&s, &ok_png, &["--checkpoint", d.join("dir.kdck").to_str().unwrap()]),
        "the checkpoint path is a directory",
    );
    assert!(!ok_png.exists());

    // A read-only folder, as a user the permissions apply to.
    use std::os::unix::fs::PermissionsExt;
    let root = Command::new("id")
        .arg("-u")
        .output()
        .map(|o| text(&o.stdout).trim() == "0")
        .unwrap_or(false);
    // `nobody` must reach the binary, the scene and both folders, and the
    // checkout may lie in a folder only root can enter (`mktemp -d` makes
    // it 0700; CI's clone did, and the read-only case then failed with
    // "does not exist"): as root, the user's binary and scene are copies
    // in a fresh 0755 folder in /tmp (world-enterable; not `TMPDIR`, which
    // may be private).
    let user_dir = if root {
        let u = Path::new("/tmp").join(format!("kdray-as-user-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&u);
        std::fs::create_dir_all(&u).unwrap();
        std::fs::set_permissions(&u, std::fs::Permissions::from_mode(0o755)).unwrap();
        std::fs::copy(env!("CARGO_BIN_EXE_kdray"), u.join("kdray")).unwrap();
        std::fs::copy(&s, u.join("cornell.toml")).unwrap();
        u
    } else {
        d.clone()
    };
    let user_scene = if root { user_dir.join("cornell.toml") } else { s.clone() };
    let ro = user_dir.join("read_only");
    let rw = user_dir.join("writable");
    std::fs::create_dir_all(&ro).unwrap();
    std::fs::create_dir_all(&rw).unwrap();
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    std::fs::set_permissions(&rw, std::fs::Permissions::from_mode(0o777)).unwrap();
    let as_user = |args: &[OsString]| -> Output {
        let mut c = if root {
            let mut c = Command::new("setpriv");
            c.args(["--reuid=nobody", "--regid=nogroup", "--clear-groups"]);
            c.arg(user_dir.join("kdray"));
            c
        } else {
            kdray()
        };
        c.arg("render")
            .args(args)
            .output()
            .expect("runs kdray (setpriv as root)")
    };
    let mut ran_as_user = true;
    if root && Command::new("setpriv").arg("--version").output().is_err() {
        eprintln!("WARNING: running as root without setpriv: the read-only folder case is NOT checked");
        ran_as_user = false;
    }
    if ran_as_user {
        let args = |out: &Path, extra: &[&str]| {
            let mut a = vec![p(&user_scene)];
            a.extend(os(&small));
            a.extend(["-o".into(), p(out)]);
            a.extend(os(extra));
            a
        };
        let call = |a: Args| as_user(&a);
        let ro_png = ro.join("x.png");
        refused_up_front(
            &call(args(&ro_png, &[])),
            &format!(
                "{}: cannot write the output image: no permission to create files in",
                ro_png.display()
            ),
        );
        let ro_ck = ro.join("c.kdck");
        refused_up_front(
            &call(args(&rw.join("x.png"), &["--checkpoint", ro_ck.to_str().unwrap()])),
            &format!("{}: cannot write the checkpoint", ro_ck.display()),
        );
        // The control: the same user writes to a writable folder.
        let o = call(args(
            &rw.join("y.png"),
            &["--stats-json", rw.join("y.json").to_str().unwrap()],
        ));
        assert!(
            o.status.success(),
            "as the user, into {}: {}",
            rw.display(),
            text(&o.stderr)
        );
        assert!(rw.join("y.png").exists() && rw.join("y.json").exists());
    }
    if root {
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o755)).unwrap();
        let _ = std::fs::remove_dir_all(&user_dir);
    }

    // A full disk: a tmpfs filled to the last byte.
    let full = d.join("full");
    std::fs::create_dir_all(&full).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=256k", "tmpfs"])
        .arg(&full)
        .output()
        .is_ok_and(|o| o.status.success());
    if !mounted {
        eprintln!("WARNING: cannot mount a tmpfs here (not root?): the full-disk case is NOT checked");
        return;
    }
    let filler = full.join("filler");
    let _ = std::fs::write(&filler, vec![0u8; 1 << 20]); // fails at 256 KiB, the disk full
    let o = with(&s, &full.join("x.png"), &[]);
    let _ = Command::new("umount").arg(&full).status();
    refused_up_front(&o, "x.png: cannot write the output image: the disk is full");
}

/// One warning whenever whitted meets emission, on every path in: a
/// whitted scene file (the loader's), `--integrator whitted` on a path
/// scene file, an OBJ with MTL `Ke` and a glTF with an emissive material
/// (bare models render path); none where `--integrator path` renders it.
/// The viewer's integrator switch calls the same
/// `render::integrator_change_warning`, checked here directly.
#[test]
fn whitted_meeting_emission_warns_once_on_every_path() {
    let d = dir("whitted");
    let toml = |integrator: &str| {
        let p = d.join(format!("{integrator}.toml"));
        std::fs::write(
            &p,
            format!(
                "[camera]\neye = [0, 0, 3]\nlook_at = [0, 0, 0]\n[image]\nwidth = 8\nheight = 8\nspp = 1\n\
                 [render]\nintegrator = \"{integrator}\"\n[[lights]]\ntype = \"point\"\nposition = [0, 2, 2]\n\
                 intensity = 5\n[materials.lamp]\ntype = \"diffuse\"\nalbedo = 0.5\nemission = [4, 3, 2]\n\
                 [[objects]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\nmaterial = \"lamp\"\n"
            ),
        )
        .unwrap();
        p
    };
    let obj = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_input/warn/emissive.obj");
    let gltf = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gltf/nodes_camera.gltf");
    let (w, pth) = (toml("whitted"), toml("path"));
    let out = d.join("o.png");
    let cases: Vec<(&Path, &[&str], usize)> = vec![
        (&w, &[], 1),
        (&w, &["--integrator", "whitted"], 1),
        (&w, &["--integrator", "path"], 0),
        (&pth, &[], 0),
        (&pth, &["--integrator", "whitted"], 1),
        (&obj, &["--integrator", "whitted"], 1),
        (&obj, &[], 0),
        (&gltf, &["--integrator", "whitted"], 1),
    ];
    for (input, extra, want) in cases {
        let mut a = vec![p(input)];
        a.extend(os(&[
            "--backend",
            "cpu",
            "--width",
            "8",
            "--height",
            "8",
            "--spp",
            "1",
            "-q",
            "-o",
        ]));
        a.push(p(&out));
        a.extend(os(extra));
        let o = run(&a);
        let err = text(&o.stderr);
        assert!(o.status.success(), "{input:?} {extra:?}: {err}");
        let n = err
            .lines()
            .filter(|l| l.starts_with("warning:") && l.contains("emission"))
            .count();
        assert_eq!(n, want, "{input:?} {extra:?}: {err}");
        if want == 1 && extra.contains(&"whitted") && input != w.as_path() {
            assert!(
                err.contains("the whitted integrator does not render emission")
                    && err.contains("will show only the light")
                    && err.contains("--integrator path"),
                "{err}"
            );
        }
    }
    // The viewer's switch: from the file's integrator to whitted warns,
    // staying on the file's (the loader warned) or turning to path does
    // not.
    use kdray::scene::Integrator::{Path as P, Whitted as W};
    let loaded = kdray::scene::load_scene_or_model(&gltf).unwrap();
    let sc = &loaded.scene;
    let warn = kdray::render::integrator_change_warning(sc, P, W).expect("path → whitted warns");
    assert!(warn.contains("1 emissive material (lamp)"), "{warn}");
    assert!(kdray::render::integrator_change_warning(sc, W, W).is_none());
    assert!(kdray::render::integrator_change_warning(sc, W, P).is_none());
    let plain = kdray::scene::load_scene(&scene("cornell.toml")).unwrap();
    assert!(kdray::render::integrator_change_warning(&plain.scene, P, W).is_none());
}

/// Options that do not go together are refused with the reason.
#[test]
fn long_render_options_are_checked() {
    let d = dir("options");
    let s = scene("cornell.toml");
    let out = d.join("o.exr");
    for (extra, want) in [
        (
            &["--checkpoint-every", "10s"][..],
            "--checkpoint-every needs --checkpoint FILE",
        ),
        (&["--min-spp", "8"][..], "--noise-threshold"),
        (&["--time-limit", "0"][..], "expected a duration above 0"),
        (&["--time-limit", "5 parsecs"][..], "is not a duration"),
        (&["--noise-threshold", "-1"][..], "is not a noise threshold"),
        (&["--time-limit", "1s", "--shard", "1/2"][..], "cannot be used with"),
        (
            &[
                "--noise-threshold",
                "0.1",
                "--shard",
                "1/2",
                "--shard-by",
                "tiles",
                "--height",
                "20",
            ][..],
            "which adaptive sampling cannot split into 2 tile shards",
        ),
    ] {
        let mut a = vec![p(&s)];
        a.extend(os(&["--backend", "cpu", "-o"]));
        a.push(p(&out));
        a.extend(os(extra));
        let o = run(&a);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(want), "{extra:?}: `{want}` in {err}");
    }
}

/// A plain render (no long-render option) interrupted with `--save-partial`
/// writes its stats too: why it stopped and the samples it got.
#[test]
fn stats_are_written_for_an_interrupted_render() {
    let d = dir("interrupted_stats");
    let (out, json) = (d.join("p.png"), d.join("p.json"));
    let mut args = long_args(&scene("cornell.toml"), "cpu", "1000000", &out);
    args.extend(os(&["--save-partial", "--stats-json"]));
    args.push(p(&json));
    let (code, err) = interrupt(start(&args, Duration::from_millis(500)));
    assert_eq!(code, Some(130), "{err}");
    assert!(err.contains("wrote the partial image to"), "{err}");
    let st = stats(&json);
    let n = st["spp_done"].as_u64().unwrap();
    assert!((1..1_000_000).contains(&n), "{st}");
    assert_eq!(
        (st["stopped"].as_str(), st["image_written"].as_bool()),
        (Some("interrupted"), Some(true)),
        "{st}"
    );
    assert!(
        err.contains(&format!("interrupted after {n} of 1000000 samples per pixel")),
        "{err}"
    );
    assert!(
        st["wall_ms"].as_f64().unwrap() >= st["render_ms"].as_f64().unwrap(),
        "{st}"
    );
    assert!(out.exists());
}

/// `kdray render` unable to write files over `kib` KiB (RLIMIT_FSIZE, with
/// SIGXFSZ ignored: such a write fails with EFBIG, as on a full disk or
/// quota), for every user, root included. `ulimit -f` counts 512-byte
/// blocks in POSIX shells (dash; bash as `sh`); a shell counting KiB would
/// allow twice as much, which the sizes the test uses leave room for.
fn kdray_limited_to(kib: u32) -> Command {
    let mut c = Command::new("sh");
    c.args([
        "-c",
        &format!("trap '' XFSZ; ulimit -f {}; exec \"$0\" render \"$@\"", kib * 2),
        env!("CARGO_BIN_EXE_kdray"),
    ]);
    c
}

/// A checkpoint that cannot be written after the checks passed (larger
/// than the files the process may write: the 64 KiB writability probe
/// passes, the image fits, the checkpoint does not) is never a silent
/// loss: a write on the interval warns once and the render goes on; when
/// the render finishes, the image (the plain render's bits) and the stats
/// are written and the command fails naming the checkpoint and what the
/// file holds; when it is interrupted, the message says the checkpoint was
/// NOT written. No timing: the limit holds from the start.
#[test]
fn a_checkpoint_that_cannot_be_written_fails_the_command_but_keeps_the_image() {
    let d = dir("checkpoint_fails");
    let s = scene("cornell_path.toml");
    let ck = d.join("c.kdck");
    let (out, json) = (d.join("out.exr"), d.join("s.json"));
    // 96×96: the EXR is 110 KB, the checkpoint 440 KB (48 bytes a pixel),
    // the limit 160 KiB (320 KiB in a shell counting KiB).
    let size = ["--backend", "cpu", "--width", "96", "--height", "96"];
    let limit = 160;
    let mut args = vec![p(&s)];
    args.extend(os(&size));
    // An interval of 1 ms: a write is tried after every step, the first
    // (one sample) included.
    args.extend(os(&["--spp", "6", "--checkpoint-every", "1ms", "--checkpoint"]));
    args.extend([p(&ck), "--stats-json".into(), p(&json), "-o".into(), p(&out)]);
    let o = kdray_limited_to(limit).args(&args).output().unwrap();
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let warning = format!("warning: {}: cannot write the checkpoint", ck.display());
    assert_eq!(err.matches(&warning).count(), 1, "{err}");
    assert_eq!(err.matches("(the render goes on)").count(), 1, "{err}");
    assert!(
        err.contains(&format!(
            "error: the checkpoint was not written: {}: cannot write the checkpoint",
            ck.display()
        )) && err.contains(&format!(
            "; {} holds nothing of this render (the image {} was written)",
            ck.display(),
            out.display()
        )),
        "{err}"
    );
    assert!(!ck.exists(), "a partial checkpoint was left");
    let st = stats(&json);
    assert_eq!(
        (
            st["stopped"].as_str(),
            st["image_written"].as_bool(),
            st["checkpoint_written"].as_bool()
        ),
        (Some("complete"), Some(true), Some(false)),
        "{st}"
    );
    let plain = d.join("plain.exr");
    let mut a = vec![p(&s)];
    a.extend(os(&size));
    a.extend(os(&["--spp", "6", "-o"]));
    a.push(p(&plain));
    let o = run(&a);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        same_bits(&Image::load(&out).unwrap(), &Image::load(&plain).unwrap()),
        "the image written beside the failed checkpoint is not the plain render"
    );

    // Interrupted: exit 130 as ever, and the checkpoint's loss said.
    let mut args = vec![p(&s)];
    args.extend(os(&size));
    args.extend(os(&["--spp", "1000000", "--checkpoint-every", "1h", "--checkpoint"]));
    args.extend([p(&ck), "--stats-json".into(), p(&json), "-o".into(), p(&out)]);
    let mut cmd = kdray_limited_to(limit);
    cmd.args(&args);
    let (code, err) = interrupt(start_command(cmd, Duration::ZERO));
    assert_eq!(code, Some(130), "{err}");
    assert!(
        err.contains(&format!(
            "; the checkpoint was NOT written: {}: cannot write the checkpoint",
            ck.display()
        )) && err.contains(&format!("{} holds nothing of this render", ck.display())),
        "{err}"
    );
    assert_eq!(stats(&json)["checkpoint_written"], false);
}
