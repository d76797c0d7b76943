//! Renders split into shards (`render --shard K/N`) and merged (`kdray
//! merge`): bit-identical to the single render for N = 1, 3 and 4, by
//! samples and by tiles, on both backends (the GPU on lavapipe in CI; it
//! fails without an adapter); the documented GNU parallel command; and the
//! merge's refusals (foreign, duplicated, missing, damaged parts).

mod support;
use support::gpu_scenes;

use kdray::image::Image;
use kdray::render::{AccelKind, Backend, PreparedScene, RenderJob, Renderer};
use kdray::scene::{Integrator, load_scene_or_model};
use kdray::shard::{self, Part, ShardBy, ShardSpec};
use std::path::{Path, PathBuf};
use std::process::Command;

fn dir(tag: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("shards").join(tag);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn scene_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name)
}

/// `name` at 40×29 (an odd row count: uneven tiles) and 7 spp (uneven
/// sample ranges: 2+2+3, 1+2+2+2).
fn prepared(name: &str, integrator: Integrator) -> PreparedScene {
    let mut scene = load_scene_or_model(&scene_path(name)).unwrap().scene;
    let s = &mut scene.settings;
    (s.width, s.height, s.spp, s.integrator) = (40, 29, 7, integrator);
    PreparedScene::new(scene, AccelKind::Kd)
}

fn same_bits(a: &Image, b: &Image) -> bool {
    a.width == b.width
        && a.height == b.height
        && a.pixels
            .iter()
            .zip(&b.pixels)
            .all(|(p, q)| p.to_array().map(f32::to_bits) == q.to_array().map(f32::to_bits))
}

/// Every split of the render, through part files and `shard::merge`, has
/// the single render's bits; the parts themselves differ from it (a merge
/// that copied one part would fail).
fn check_splits(tag: &str, prepared: &PreparedScene, renderer: &mut dyn Renderer) {
    let s = prepared.scene.settings.clone();
    let none = |_: u64, _: u64| {};
    let full = renderer.render(prepared, &s, &none, None).unwrap();
    assert_eq!(full.image.non_finite_count(), 0);
    let identity = shard::identity(prepared, renderer.backend());
    let d = dir(tag);
    for n in [1, 3, 4] {
        for by in ShardBy::ALL {
            let mut parts = Vec::new();
            for k in 1..=n {
                let spec = ShardSpec { k, n, by };
                let region = spec.region(&s).unwrap();
                let job = RenderJob {
                    prepared,
                    settings: &s,
                    region: &region,
                    progress: &none,
                    cancel: None,
                };
                let mut out = renderer.render_region(job).unwrap();
                if n > 1 {
                    assert!(
                        !same_bits(&out.image, &full.image),
                        "{tag}: shard {spec} by {by:?} is the whole image"
                    );
                }
                let path = d.join(format!("{}-{k}-of-{n}.exr", by.name()));
                assert_eq!(out.region, region);
                let on = shard::rendered_on(renderer.backend(), renderer.adapter().as_deref());
                let part = Part::of_render(
                    identity.clone(),
                    spec,
                    &s,
                    &mut out,
                    on,
                    tag.into(),
                    shard::summary(prepared),
                );
                shard::write_part(&path, &part).unwrap();
                let read = shard::read_part(&path).unwrap();
                assert_eq!(read, part, "{tag}: the part file round-trips");
                parts.push(path);
            }
            // Any order.
            parts.reverse();
            let merged = shard::merge(&parts, false).unwrap();
            assert!(merged.warnings.is_empty(), "{:?}", merged.warnings);
            assert!(
                same_bits(&merged.image, &full.image),
                "{tag}: {n} shards by {by:?} differ from the single render"
            );
        }
    }
}

#[test]
fn merged_shards_are_the_single_render_on_the_cpu() {
    // Whitted with glass, TIR and a 2×2-sampled area light; and the path
    // integrator (Russian roulette, next events, MIS) on the Cornell box.
    let p = prepared("glass.toml", Integrator::Whitted);
    check_splits("cpu-glass", &p, &mut kdray::cpu::CpuRenderer::default());
    let p = prepared("cornell_path.toml", Integrator::Path);
    check_splits("cpu-cornell-path", &p, &mut kdray::cpu::CpuRenderer::default());
}

#[test]
fn merged_shards_are_the_single_render_on_the_gpu() {
    let ctx = gpu_scenes::context();
    let p = prepared("glass.toml", Integrator::Whitted);
    let mut r = kdray::backend::open(Backend::Gpu, &p, Some(&ctx)).unwrap().renderer;
    check_splits("gpu-glass", &p, r.as_mut());
    // The same with every region in bands of 7 rows (an image larger than
    // one binding): tile shards start mid-band, and bands mid-shard.
    let mut r = kdray::gpu::GpuRenderer::new(&ctx, &p).unwrap();
    r.limit_binding(kdray::gpu::accumulation_bytes(p.scene.settings.width, 7));
    check_splits("gpu-glass-bands", &p, &mut r);
}

/// A part whose sums were changed after writing (a flipped bit that the
/// EXR's own compression did not catch) is refused by its checksum.
#[test]
fn a_part_with_changed_sums_fails_its_checksum() {
    use exr::prelude::*;
    let p = prepared("default.toml", Integrator::Whitted);
    let s = p.scene.settings.clone();
    let spec = ShardSpec {
        k: 1,
        n: 2,
        by: ShardBy::Tiles,
    };
    let region = spec.region(&s).unwrap();
    let job = RenderJob {
        prepared: &p,
        settings: &s,
        region: &region,
        progress: &|_, _| {},
        cancel: None,
    };
    let mut out = kdray::cpu::CpuRenderer::default().render_region(job).unwrap();
    let d = dir("checksum");
    let path = d.join("part.exr");
    let part = Part::of_render(
        shard::identity(&p, Backend::Cpu),
        spec,
        &s,
        &mut out,
        "test".into(),
        "default.toml".into(),
        shard::summary(&p),
    );
    shard::write_part(&path, &part).unwrap();
    shard::read_part(&path).unwrap();
    let mut image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .from_file(&path)
        .unwrap();
    let layer = &mut image.layer_data[0];
    let ch = layer
        .channel_data
        .list
        .iter_mut()
        .find(|c| c.name.to_string() == "sum.G.2")
        .unwrap();
    let FlatSamples::U32(words) = &mut ch.sample_data else {
        panic!("u32")
    };
    words[17] ^= 1;
    let bad = d.join("changed.exr");
    image.write().to_file(&bad).unwrap();
    let e = format!("{:#}", shard::read_part(&bad).unwrap_err());
    assert!(
        e.contains("changed.exr") && e.contains("do not match their checksum"),
        "{e}"
    );
}

/// A sample past the exact accumulator's range (a 1e15 W/sr point light a
/// millimetre above a floor, seen from close by with a 1° field of view:
/// radiance ≈ 2e20 in every pixel) fails the render with the reason on
/// both backends, and writes no image.
#[test]
fn a_sample_past_the_exact_range_fails_the_render() {
    let d = dir("overflow");
    let scene = d.join("hot.toml");
    std::fs::write(
        &scene,
        "[camera]\neye = [0, 0.002, 0.002]\nlook_at = [0, 0, 0]\nfov = 1\n[image]\nwidth = 16\nheight = 12\nspp = 1\n\
         [[lights]]\ntype = \"point\"\nposition = [0, 0.001, 0]\nintensity = 1e15\n\
         [[objects]]\ntype = \"quad\"\ncorner = [-1, 0, -1]\nedge_u = [0, 0, 2]\nedge_v = [2, 0, 0]\n",
    )
    .unwrap();
    for backend in ["cpu", "gpu"] {
        let out = d.join(format!("{backend}.png"));
        let (ok, msg) = kdray(
            &d,
            &[
                "render",
                "hot.toml",
                "--backend",
                backend,
                "-q",
                "-o",
                out.to_str().unwrap(),
            ],
        );
        assert!(!ok && msg.contains("past what kdray sums exactly"), "{backend}: {msg}");
        assert!(!out.exists(), "{backend}: an image was written");
    }
}

/// Runs the kdray binary in `cwd`; returns (success, stdout + stderr).
fn kdray(cwd: &Path, args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_kdray"))
        .current_dir(cwd)
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr),
    )
}

/// A small scene file for the command-line tests: the default scene's
/// meshes and materials at 40×30, 8 spp.
fn write_small_scene(d: &Path, name: &str, spp: u32) -> PathBuf {
    let text = std::fs::read_to_string(scene_path("default.toml")).unwrap();
    let meshes = scene_path("meshes");
    let mut text = text.replace("\"meshes/", &format!("\"{}/", meshes.display()));
    // The size and samples (the file's own [image] table is replaced).
    let start = text.find("\n[image]").expect("default.toml has [image]") + 1;
    let end = text[start + 1..].find("\n[").map_or(text.len(), |e| start + 1 + e);
    text.replace_range(
        start..end,
        &format!("[image]\nwidth = 40\nheight = 30\nspp = {spp}\nseed = 3\n"),
    );
    let path = d.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// The GNU parallel lines of docs/distributed.md, run as written (with
/// `kdray` on the PATH, in a folder holding scene.toml), merge to the
/// single render's bits. Needs GNU parallel (`.ci/run` installs it): it
/// fails, never skips, without it.
#[test]
fn documented_gnu_parallel_command_merges_to_the_single_render() {
    let doc = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/distributed.md")).unwrap();
    let marker = doc.find("<!-- tests/shards.rs runs").expect("the marked block");
    let block = &doc[marker..];
    let start = block.find("```sh\n").unwrap() + 6;
    let lines = &block[start..start + block[start..].find("```").unwrap()];
    assert!(lines.starts_with("parallel "), "{lines}");
    let d = dir("gnu-parallel");
    write_small_scene(&d, "scene.toml", 8);
    let bin = Path::new(env!("CARGO_BIN_EXE_kdray")).parent().unwrap();
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default());
    let status = Command::new("bash")
        .current_dir(&d)
        .env("PATH", path)
        .args(["-euo", "pipefail", "-c", lines])
        .status()
        .expect("bash runs");
    assert!(
        status.success(),
        "the documented commands failed ({status}); is GNU parallel installed (apt-get install parallel)?\n{lines}"
    );
    let (ok, msg) = kdray(
        &d,
        &["render", "scene.toml", "--backend", "auto", "-q", "-o", "single.exr"],
    );
    assert!(ok, "{msg}");
    let merged = Image::load(&d.join("scene.exr")).unwrap();
    assert!(same_bits(&merged, &Image::load(&d.join("single.exr")).unwrap()));
    // The Slurm script of the docs is the one in scripts/.
    let script =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/slurm_shards.sh")).unwrap();
    let render_line = script.lines().find(|l| l.starts_with("kdray render")).unwrap();
    assert!(
        doc.contains(render_line),
        "docs/distributed.md shows another Slurm command than scripts/slurm_shards.sh"
    );
}

/// Each refusal of `kdray merge` (and of `render --shard`) names the file
/// and the problem, with a non-zero exit; `--allow-partial` says what is
/// missing.
#[test]
fn merge_refuses_parts_that_do_not_make_one_render() {
    let d = dir("bad");
    let a = write_small_scene(&d, "a.toml", 8);
    let b = write_small_scene(&d, "b.toml", 8);
    // b differs in one material's colour only.
    let text = std::fs::read_to_string(&b).unwrap();
    let changed = text.replacen("albedo = ", "albedo = 0.123 #", 1);
    assert_ne!(changed, text);
    std::fs::write(&b, changed).unwrap();
    let render = |scene: &Path, shard: &str, out: &str, extra: &[&str]| {
        let mut args = vec![
            "render",
            scene.to_str().unwrap(),
            "--backend",
            "cpu",
            "-q",
            "--shard",
            shard,
            "-o",
            out,
        ];
        args.extend(extra);
        let (ok, msg) = kdray(&d, &args);
        assert!(ok, "{msg}");
    };
    render(&a, "1/2", "a1.exr", &[]);
    render(&a, "2/2", "a2.exr", &[]);
    render(&b, "2/2", "b2.exr", &[]);
    render(&a, "2/2", "spp2.exr", &["--spp", "9"]);
    render(&a, "2/2", "seed2.exr", &["--seed", "4"]);
    render(&a, "2/2", "tiles2.exr", &["--shard-by", "tiles"]);
    let bytes = std::fs::read(d.join("a2.exr")).unwrap();
    std::fs::write(d.join("cut.exr"), &bytes[..bytes.len() * 2 / 3]).unwrap();
    let (ok, msg) = kdray(
        &d,
        &[
            "render",
            a.to_str().unwrap(),
            "--backend",
            "cpu",
            "-q",
            "-o",
            "plain.exr",
        ],
    );
    assert!(ok, "{msg}");

    for (parts, want) in [
        (
            &["a1.exr", "b2.exr"][..],
            &["b2.exr: a part of another render than a1.exr", "identity"][..],
        ),
        (
            &["a1.exr", "spp2.exr"],
            &["spp2.exr: a part of another render", "9 spp against 8"],
        ),
        (
            &["a1.exr", "tiles2.exr"],
            &[
                "tiles2.exr: a part of another render",
                "split into 2 by tiles, against 2 by samples",
            ],
        ),
        (
            &["a1.exr", "a2.exr", "a2.exr"],
            &["a2.exr and a2.exr are both shard 2/2"],
        ),
        (&["a1.exr"], &["shard 2/2 of", "missing", "--allow-partial"]),
        (
            &["a1.exr", "cut.exr"],
            &["cut.exr: cannot read it as an EXR part", "truncated"],
        ),
        (&["a1.exr", "plain.exr"], &["plain.exr: not a kdray part"]),
        (&["a1.exr", "nothing.exr"], &["nothing.exr"]),
    ] {
        let mut args = vec!["merge"];
        args.extend(parts);
        args.extend(["-o", "out.png"]);
        let (ok, msg) = kdray(&d, &args);
        assert!(!ok, "merge {parts:?} succeeded:\n{msg}");
        for w in want {
            assert!(msg.contains(w), "merge {parts:?}: `{w}` not in:\n{msg}");
        }
        assert!(!msg.contains("panicked"), "{msg}");
    }
    // A scene path that is not Latin-1 (EXR attributes are) still makes a
    // part, with the name escaped.
    std::fs::copy(&a, d.join("szene-€.toml")).unwrap();
    render(&d.join("szene-€.toml"), "1/1", "euro.exr", &[]);
    let (ok, msg) = kdray(&d, &["merge", "euro.exr", "-o", "euro.png"]);
    assert!(ok, "{msg}");
    let (ok, msg) = kdray(&d, &["merge", "a1.exr", "--allow-partial", "-o", "half.png"]);
    assert!(ok, "{msg}");
    assert!(msg.contains("warning: incomplete merge: shard 2/2 missing"), "{msg}");

    for (args, want) in [
        (&["--shard", "3/2"][..], "K must be 1 to N"),
        (
            &["--shard", "1/9", "--spp", "8"],
            "8 samples per pixel cannot be split into 9",
        ),
        (
            &["--shard", "1/31", "--shard-by", "tiles"],
            "30 rows cannot be split into 31",
        ),
        (
            &["--shard", "1/2", "-o", "part.png"],
            "part.png: a shard is written as a part file",
        ),
    ] {
        let mut all = vec!["render", a.to_str().unwrap(), "--backend", "cpu", "-q"];
        all.extend(args);
        let (ok, msg) = kdray(&d, &all);
        assert!(!ok && msg.contains(want), "{args:?}: `{want}` not in:\n{msg}");
    }
}

/// `shaders/accum.wgsl` computes the bits of `kdray::accum` (the GPU's
/// samples and sums are what the part files hold): the conversion of f32
/// edge cases and random values of every exponent and sign, their sums
/// with carries across limbs, and the overflow flags.
#[test]
fn wgsl_fixed_point_matches_the_rust_accumulator() {
    use kdray::accum::{FRACTION_BITS, to_fixed};
    use wgpu::util::DeviceExt;
    let ctx = gpu_scenes::context();
    let mut values: Vec<f32> = vec![
        0.0,
        -0.0,
        1.0,
        -1.5,
        2f32.powi(-64),
        2f32.powi(-65),
        -2f32.powi(-65),
        1.5 * 2f32.powi(-64),
        f32::from_bits(1),
        0.1,
        1.0 / 3.0,
        -12345.678,
        4294967296.0,
        4294967295.0,
        f32::from_bits(0x5EFF_FFFF),
        -f32::from_bits(0x5EFF_FFFF),
        2f32.powi(63),
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NAN,
    ];
    // Every exponent from 2^-70 to 2^66, both signs, random mantissas.
    for i in 0..800u32 {
        let h = kdray::rng::pcg_hash(i);
        let exp = 57 + (h >> 24) % 137; // biased exponents 57 ..= 193
        values.push(f32::from_bits((h & 0x8000_0000) | (exp << 23) | (h & 0x7f_ffff)));
    }
    let n = values.len() as u32;
    let source = format!(
        "const FIXED_FRACTION_BITS: u32 = {FRACTION_BITS}u;\n{}\n{}",
        include_str!("../shaders/accum.wgsl"),
        r#"
@group(0) @binding(0) var<storage, read> input: array<f32>;
@group(0) @binding(1) var<storage, read_write> output: array<vec4<u32>>;
@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let n = arrayLength(&input);
    let i = id.x;
    if (i >= n) {
        return;
    }
    var of_a = false;
    var of_b = false;
    let a = fixed_from_f32(input[i], &of_a);
    let b = fixed_from_f32(input[(i + 1u) % n], &of_b);
    var of_sum = false;
    let s = fixed_add(a, b, &of_sum);
    output[3u * i] = a;
    output[3u * i + 1u] = s;
    output[3u * i + 2u] = vec4<u32>(u32(of_a), u32(of_b), u32(of_sum), 0u);
}
"#
    );
    let device = &ctx.device;
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("accum test"),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("accum test"),
        layout: None,
        module: &module,
        entry_point: Some("main"),
        compilation_options: Default::default(),
        cache: None,
    });
    let input = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("accum test input"),
        contents: bytemuck::cast_slice(&values),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let size = n as u64 * 48;
    let output = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("accum test output"),
        size,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let readback = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("accum test read-back"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: input.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: output.as_entire_binding(),
            },
        ],
    });
    let mut enc = device.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups(n.div_ceil(64), 1, 1);
    }
    enc.copy_buffer_to_buffer(&output, 0, &readback, 0, size);
    ctx.queue.submit([enc.finish()]);
    readback.slice(..).map_async(wgpu::MapMode::Read, |r| r.unwrap());
    device.poll(wgpu::PollType::wait_indefinitely()).unwrap();
    let words: Vec<u32> = bytemuck::cast_slice(&readback.slice(..).get_mapped_range().unwrap()).to_vec();
    let as_i128 = |w: &[u32]| (0..4).fold(0u128, |a, l| a | (w[l] as u128) << (32 * l)) as i128;
    let mut sums_checked = 0;
    for (i, &v) in values.iter().enumerate() {
        let w = &words[i * 12..i * 12 + 12];
        let next = values[(i + 1) % values.len()];
        match to_fixed(v) {
            Some(f) => assert_eq!((as_i128(&w[0..4]), w[8]), (f, 0), "{v:e} ({:#x})", v.to_bits()),
            None => assert_eq!(w[8], 1, "{v:e}: no overflow flag"),
        }
        if let (Some(a), Some(b)) = (to_fixed(v), to_fixed(next)) {
            let rust = a.checked_add(b);
            assert_eq!(w[10] != 0, rust.is_none(), "{v:e} + {next:e}: overflow flag");
            if let Some(s) = rust {
                assert_eq!(as_i128(&w[4..8]), s, "{v:e} + {next:e}");
                sums_checked += 1;
            }
        }
    }
    assert!(sums_checked > 700, "{sums_checked}");
}
