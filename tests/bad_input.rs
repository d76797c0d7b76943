//! The malformed and hostile input corpus (`tests/bad_input/`): every file
//! must fail to load with an error naming the file, the line (and column
//! where known) and the problem, and `kdray render` must exit with status 2
//! and that one-line message within a second. Also: inputs that can only be
//! made at test time (FIFOs, unreadable files), bad command-line values,
//! inputs that load with a warning, and the fuzzers' crash inputs.

use kdray::scene::load_scene_or_model;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Corpus file, expected location after the file name (`":4"`, `":2:13"`,
/// or `""` for the file as a whole), and a piece of the message.
const CASES: &[(&str, &str, &str)] = &[
    // TOML: syntax, truncation, encoding.
    ("empty.toml", ":1:1", "missing field `camera`"),
    ("whitespace_only.toml", ":1:1", "missing field `camera`"),
    ("missing_camera.toml", ":1:1", "missing field `camera`"),
    ("truncated_array.toml", ":2:13", "unclosed array"),
    ("truncated_table_header.toml", ":4:7", "unclosed array table"),
    ("truncated_string.toml", ":9:12", "invalid basic string"),
    ("binary_garbage.toml", ":1:1", "invalid UTF-8"),
    ("invalid_utf8.toml", ":4:6", "invalid UTF-8"),
    ("nul_bytes.toml", ":4", "binary data (a NUL byte)"),
    ("duplicate_key.toml", ":3:1", "duplicate key"),
    ("deeply_nested_arrays.toml", ":4:", "max recursion depth"),
    ("deeply_nested_tables.toml", ":4:", "max recursion depth"),
    (
        "many_objects_last_bad.toml",
        ":3211:10",
        "sphere `radius` must be positive (got -0.4)",
    ),
    ("scene.txt", "", "unknown file type"),
    ("directory.toml", "", "cannot read scene file: it is a directory"),
    ("bad_value.mtl", "", "unknown file type"),
    ("before_newmtl.mtl", "", "unknown file type"),
    ("nan.mtl", "", "unknown file type"),
    ("pr_word.mtl", "", "unknown file type"),
    // TOML: structure and types.
    ("unknown_key.toml", ":11:1", "unknown field `radious`"),
    ("object_without_type.toml", ":8:1", "object has no `type`"),
    ("unknown_object_type.toml", ":9:8", "unknown object type `cube`"),
    ("unknown_material_type.toml", ":9:8", "unknown material type `velvet`"),
    (
        "unknown_material.toml",
        ":16:12",
        "unknown material `rde` (defined: red)",
    ),
    (
        "objects_not_an_array.toml",
        ":1:11",
        "`objects` must be an array of tables",
    ),
    ("materials_not_a_table.toml", ":1:13", "`materials` must be a table"),
    ("camera_two_components.toml", ":2:7", "expected 3 numbers, found 2"),
    // The environment table.
    (
        "environment_missing_map.toml",
        ":7:7",
        "no_such_sky.hdr: cannot read it: No such file",
    ),
    (
        "environment_strength_negative.toml",
        ":8:12",
        "`strength` must be finite and not negative (got -2)",
    ),
    (
        "environment_not_an_image.toml",
        ":7:7",
        "camera_fov_zero.toml: not an image kdray can read",
    ),
    (
        "environment_map_and_background.toml",
        ":8:7",
        "`map` replaces `[render] background`",
    ),
    (
        "environment_radiance_and_background.toml",
        ":8:12",
        "`radiance` repeats `[render] background`",
    ),
    ("camera_eye_string.toml", ":2:7", "expected an array of 3 numbers"),
    // TOML: invalid values.
    (
        "camera_eye_equals_look_at.toml",
        ":3:11",
        "camera `look_at` equals `eye`",
    ),
    ("camera_up_parallel.toml", ":4:6", "parallel to the view direction"),
    ("camera_up_zero.toml", ":4:6", "camera `up` is zero"),
    ("camera_fov_zero.toml", ":4:7", "`fov` must be between 0 and 180"),
    ("camera_fov_180.toml", ":4:7", "`fov` must be between 0 and 180"),
    ("nan_coordinate.toml", ":2:8", "expected a finite number, found NaN"),
    ("inf_radius.toml", ":11:10", "expected a finite number, found inf"),
    (
        "huge_coordinate.toml",
        ":10:11",
        "number 1e30 is too large: it exceeds the limit of 1e15 in magnitude",
    ),
    // Finite, though beyond f32: too large, not "not a finite number".
    (
        "coordinate_1e39.toml",
        ":10:11",
        "number 1e39 is too large: it exceeds the limit of 1e15 in magnitude",
    ),
    (
        "negative_radius.toml",
        ":11:10",
        "sphere `radius` must be positive (got -1)",
    ),
    ("zero_radius.toml", ":11:10", "sphere `radius` must be positive (got 0)"),
    ("ior_zero.toml", ":10:7", "glass `ior` must be positive (got 0)"),
    ("ior_negative.toml", ":10:7", "glass `ior` must be positive (got -1.5)"),
    (
        "albedo_out_of_range.toml",
        ":10:10",
        "`albedo` components must be between 0 and 1",
    ),
    ("negative_intensity.toml", ":7:13", "`intensity` must not be negative"),
    ("area_light_no_area.toml", ":8:10", "the light has no area"),
    ("triangle_collinear.toml", ":10:12", "collinear"),
    ("width_zero.toml", ":5:9", "`width` must be between 1 and 16384 (got 0)"),
    // Material textures: the scene's author wrote the path.
    ("texture_missing.toml", ":7:11", "`texture` image `no_such_wood.png`"),
    (
        "texture_roughness_on_metal.toml",
        ":7:1",
        "unknown field `roughness_texture`",
    ),
    (
        "giant_image.toml",
        ":5:9",
        "`width` must be between 1 and 16384 (got 1000000)",
    ),
    (
        "width_overflows_u32.toml",
        ":5:9",
        "`image.width`: 4294967296 is above the maximum, 4294967295",
    ),
    ("spp_zero.toml", ":5:7", "`spp` must be at least 1 (got 0)"),
    ("spp_negative.toml", ":5:7", "`image.spp`: -1 is negative"),
    ("max_depth_zero.toml", ":5:13", "`max_depth` must be at least 1"),
    (
        "light_samples_huge.toml",
        ":5:17",
        "`light_samples` must be between 1 and 256",
    ),
    // TOML: meshes.
    ("mesh_missing.toml", ":10:8", "mesh file `no_such_mesh.obj` not found"),
    ("mesh_is_directory.toml", ":10:8", "mesh file `.` is a directory"),
    (
        "mesh_is_device.toml",
        ":10:8",
        "mesh file `/dev/zero` is not a regular file",
    ),
    (
        "mesh_scale_zero.toml",
        ":11:9",
        "mesh `scale` components must be nonzero",
    ),
    ("mesh_scale_overflow.toml", ":11:9", "coordinates beyond 1e15"),
    (
        "mesh_up_not_an_axis.toml",
        ":11:6",
        "mesh `up`: `w` is not an axis: expected x, y, z, -x, -y or -z",
    ),
    // OBJ.
    ("empty.obj", "", "OBJ file contains no faces"),
    ("comments_only.obj", "", "OBJ file contains no faces"),
    ("no_faces.obj", "", "OBJ file contains no faces"),
    ("binary_garbage.obj", "", "OBJ file contains no faces"),
    // glTF (scripts/make_gltf_test_files.py writes these).
    ("gltf_not_json.gltf", "", "not a valid glTF 2.0 file: EOF while parsing"),
    (
        "gltf_accessor_reference.gltf",
        "",
        "meshes[0].primitives[0].indices: Index out of bounds",
    ),
    (
        "gltf_buffer_url.gltf",
        "",
        "buffer 0: `https://example.com/cube.bin` is not a relative file name",
    ),
    (
        "gltf_huge_count.gltf",
        "",
        "accessor 0 (POSITION): 4000000000 elements of 12 bytes (stride 12, offset 0) do not fit its buffer view",
    ),
    ("gltf_huge_transform.gltf", "", "node 3: its transform is not finite"),
    (
        "gltf_normal_scale_huge.gltf",
        "",
        "material `grey`: normalTexture.scale inf is not finite or exceeds 1e15",
    ),
    (
        "gltf_alpha_cutoff_negative.gltf",
        "",
        "material `grey`: alphaCutoff -0.5 is negative or not a number (it must be at least 0)",
    ),
    (
        "gltf_alpha_mode_unknown.gltf",
        "",
        "not a valid glTF 2.0 file: invalid glTF: materials[0].alphaMode: Invalid value",
    ),
    (
        "gltf_index_out_of_range.gltf",
        "",
        "node 0, mesh primitive 0: triangle 2 uses vertex 99, but there are 24",
    ),
    ("gltf_node_cycle.gltf", "", "node 1 is reached twice in the hierarchy"),
    ("gltf_only_lines.gltf", "", "the glTF scene has no triangles"),
    (
        "gltf_positions_vec2.gltf",
        "",
        "accessor 0 (POSITION): is Vec2 of F32, expected [Vec3] of [F32]",
    ),
    // PLY, STL, OFF.
    (
        "ply_index_out_of_range.ply",
        "",
        "PLY face 0: vertex index 7 is out of range (the file has 3 vertices)",
    ),
    (
        "ply_truncated_binary.ply",
        "",
        "not a valid PLY file: Unexpected end of file while reading binary element 'vertex' (expected 3, got 1)",
    ),
    (
        "ply_huge_count.ply",
        "",
        "Unexpected end of file while reading binary element 'vertex' (expected 4000000000, got 2)",
    ),
    (
        "ply_nan_vertex.ply",
        ":11",
        "not a valid PLY file: Couldn't read element line",
    ),
    (
        "stl_huge_count.stl",
        "",
        "not a valid STL file: failed to fill whole buffer",
    ),
    (
        "stl_truncated_ascii.stl",
        "",
        "not a valid STL file: vertex f32 f32 f32, got [\"vertex\", \"1\", \"0\"]",
    ),
    (
        "stl_inf_vertex.stl",
        "",
        "STL vertex 2 (counting distinct vertices in file order): position [0, inf, 0] is not finite",
    ),
    (
        "off_huge_count.off",
        ":2",
        "2000000000 vertices cannot fit in a 25-byte file",
    ),
    (
        "off_index_out_of_range.off",
        ":6",
        "face 0: vertex index 5 is out of range (the file has 3 vertices)",
    ),
    ("off_truncated.off", "", "OFF file ends inside vertex 2"),
    (
        "off_colored_header.off",
        ":1",
        "`COFF` files (colours, normals or texture coordinates per vertex) are not read",
    ),
    // Textured glTF (scripts/make_texture_test_files.py writes these).
    (
        "gltf_texcoord_vec3.gltf",
        "",
        "accessor 2 (TEXCOORD): is Vec3 of F32, expected [Vec2] of [F32, U8, U16]",
    ),
    (
        "gltf_texcoord_nan.gltf",
        "",
        "node 2, mesh primitive 0: texture coordinate 1 is [1, NaN]: not finite or beyond ±1e6",
    ),
    (
        "gltf_truncated_buffer.gltf",
        "",
        "buffer 0 holds 372 bytes, less than the 744 it declares",
    ),
    (
        "png_renamed.obj",
        ":3",
        "binary data (a NUL byte): this is not a text OBJ file",
    ),
    ("directory.obj", "", "cannot read OBJ file: it is a directory"),
    ("truncated_vertex.obj", ":4", "vertex has 2 coordinates, expected 3"),
    ("truncated_face.obj", ":4", "face has 2 vertices, at least 3 needed"),
    (
        "index_out_of_range.obj",
        ":4",
        "face vertex index 4 out of range (3 vertices defined so far)",
    ),
    ("index_zero.obj", ":4", "face vertex index 0 is invalid"),
    (
        "index_negative_out_of_range.obj",
        ":4",
        "face vertex index -4 out of range",
    ),
    (
        "index_enormous.obj",
        ":4",
        "face vertex index 99999999999999999999999999 out of range",
    ),
    (
        "billion_vertices.obj",
        ":5",
        "face vertex index 1000000000 out of range",
    ),
    (
        "index_not_a_number.obj",
        ":4",
        "face vertex index `three` is not an integer",
    ),
    (
        "texcoord_nan.obj",
        ":4",
        "texture coordinate `nan` is not a finite number",
    ),
    (
        "texcoord_huge.obj",
        ":5",
        "texture coordinate 12345678 is beyond ±1e6, where f32 keeps no position within the image",
    ),
    (
        "texcoord_index_out_of_range.obj",
        ":5",
        "face texture coordinate index 2 out of range",
    ),
    (
        "normal_index_out_of_range.obj",
        ":5",
        "face normal index 7 out of range",
    ),
    (
        "face_element_four_parts.obj",
        ":6",
        "face element `1/1/1/1` has more than 3 parts",
    ),
    ("crlf_bad_index.obj", ":4", "face vertex index 9 out of range"),
    ("nan_vertex.obj", ":1", "vertex coordinate `nan` is not a finite number"),
    ("inf_vertex.obj", ":2", "vertex coordinate `inf` is not a finite number"),
    (
        "huge_vertex.obj",
        ":3",
        "vertex coordinate `3.4e38` is too large: it exceeds the limit of 1e15 in magnitude",
    ),
    (
        "vertex_1e39.obj",
        ":2",
        "vertex coordinate `1e39` is too large: it exceeds the limit of 1e15 in magnitude",
    ),
    (
        "vertex_not_a_number.obj",
        ":2",
        "vertex coordinate `zero` is not a number",
    ),
    (
        "only_degenerate_faces.obj",
        "",
        "OBJ file contains only degenerate faces",
    ),
    ("usemtl_without_name.obj", ":4", "`usemtl` needs a material name"),
    ("mtllib_without_name.obj", ":1", "`mtllib` needs a file name"),
];

/// Corpus files whose error is reported in another file (a mesh or MTL
/// file they name): `(file, the file the error names, location, message)`.
const INDIRECT: &[(&str, &str, &str, &str)] = &[
    (
        "mesh_with_bad_index.toml",
        "index_out_of_range.obj",
        ":4",
        "face vertex index 4 out of range",
    ),
    ("bad_mtl_value.obj", "bad_value.mtl", ":2", "`Kd` needs 1 or 3 numbers"),
    (
        "mtl_property_before_newmtl.obj",
        "before_newmtl.mtl",
        ":2",
        "`Kd` before any `newmtl`",
    ),
    (
        "mtl_nan.obj",
        "nan.mtl",
        ":2",
        "`Ns` value `nan` is not a finite number",
    ),
    ("gltf_missing_bin.gltf", "missing.bin", "", "cannot read buffer 0 of"),
    ("mtl_pr_word.obj", "pr_word.mtl", ":2", "`Pr` value `rough` is not"),
];

fn corpus() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_input")
}

/// Every case: (input path, the path its error names, location, message).
fn all_cases() -> Vec<(PathBuf, PathBuf, &'static str, &'static str)> {
    let dir = corpus();
    CASES
        .iter()
        .map(|&(f, loc, msg)| (dir.join(f), dir.join(f), loc, msg))
        .chain(
            INDIRECT
                .iter()
                .map(|&(f, named, loc, msg)| (dir.join(f), dir.join(named), loc, msg)),
        )
        .collect()
}

/// Asserts `err` is `named{loc}: …msg…` on one line.
fn assert_error(err: &str, named: &Path, loc: &str, msg: &str) {
    let prefix = format!("{}{loc}", named.display());
    assert!(err.starts_with(&prefix), "expected `{prefix}…`, got: {err}");
    let rest = &err[prefix.len()..];
    assert!(
        rest.starts_with(": ") || (loc.ends_with(':') && rest.split_once(": ").is_some()),
        "no `: ` after the location in: {err}"
    );
    assert!(err.contains(msg), "expected `{msg}` in: {err}");
    assert!(!err.trim_end().contains('\n'), "more than one line: {err}");
}

#[test]
fn every_corpus_file_has_a_case() {
    let listed: BTreeSet<String> = CASES
        .iter()
        .map(|c| c.0)
        .chain(INDIRECT.iter().map(|c| c.0))
        .map(str::to_owned)
        .collect();
    let on_disk: BTreeSet<String> = std::fs::read_dir(corpus())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !matches!(n.as_str(), ".gitattributes" | "README.md" | "warn" | "fuzz"))
        .collect();
    assert_eq!(listed, on_disk, "tests/bad_input and CASES/INDIRECT differ");
    assert!(listed.len() >= 40, "only {} corpus inputs", listed.len());
}

#[test]
fn loader_names_file_line_and_problem() {
    for (input, named, loc, msg) in all_cases() {
        let err = match load_scene_or_model(&input) {
            Ok(_) => panic!("{} loaded", input.display()),
            Err(e) => e.to_string(),
        };
        assert_error(&err, &named, loc, msg);
    }
}

/// Runs the binary with `args`, failing if it takes longer than `limit`.
fn run_kdray(args: &[&std::ffi::OsStr], envs: &[(&str, &str)], limit: Duration) -> (Output, Duration) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_kdray"));
    cmd.args(args).stdout(Stdio::piped()).stderr(Stdio::piped());
    for (k, v) in envs {
        cmd.env(k, v);
    }
    let start = Instant::now();
    let mut child = cmd.spawn().unwrap();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "kdray {args:?} still running after {limit:?}; stderr: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let took = start.elapsed();
    (child.wait_with_output().unwrap(), took)
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("kdray-bad-input-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `kdray render FILE` fails within a second with exit status 2 and one
/// line `error: FILE:LINE:COL: message`, writing nothing.
fn assert_render_fails(input: &Path, named: &Path, loc: &str, msg: &str, out_dir: &Path) {
    let out_png = out_dir.join("out.png");
    let (out, took) = run_kdray(
        &[
            "render".as_ref(),
            input.as_os_str(),
            "--backend".as_ref(),
            "cpu".as_ref(),
            "-o".as_ref(),
            out_png.as_os_str(),
        ],
        &[],
        Duration::from_secs(1),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{}: {stderr}", input.display());
    assert!(!stderr.contains("panicked"), "{stderr}");
    let line = stderr.trim_end();
    let err = line
        .strip_prefix("error: ")
        .unwrap_or_else(|| panic!("stderr is not `error: …`: {stderr}"));
    assert_error(err, named, loc, msg);
    assert!(!out_png.exists(), "{} wrote an image", input.display());
    assert!(took < Duration::from_secs(1), "{}: {took:?}", input.display());
}

#[test]
fn binary_fails_fast_and_clearly_on_every_corpus_file() {
    let dir = temp_dir("corpus");
    let cases = all_cases();
    for (input, named, loc, msg) in &cases {
        assert_render_fails(input, named, loc, msg, &dir);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Inputs git cannot hold: made here, each must fail fast with a clear error.
#[cfg(unix)]
#[test]
fn fifos_unreadable_and_missing_files_fail_fast() {
    let dir = temp_dir("special");
    // A FIFO named like a scene: reading it would block forever.
    let fifo = dir.join("pipe.toml");
    let status = Command::new("mkfifo").arg(&fifo).status().expect("mkfifo runs");
    assert!(status.success());
    assert_render_fails(&fifo, &fifo, "", "is not a regular file", &dir);
    let fifo_obj = dir.join("pipe.obj");
    assert!(Command::new("mkfifo").arg(&fifo_obj).status().unwrap().success());
    assert_render_fails(&fifo_obj, &fifo_obj, "", "is not a regular file", &dir);
    // A file that exists but cannot be read. Permission bits do not stop
    // root, so use a file whose reads fail for everyone: /proc/self/mem
    // at offset 0 (unmapped) gives EIO.
    #[cfg(target_os = "linux")]
    {
        let unreadable = dir.join("unreadable.obj");
        std::os::unix::fs::symlink("/proc/self/mem", &unreadable).unwrap();
        assert_render_fails(&unreadable, &unreadable, "", "cannot read OBJ file", &dir);
        let unreadable_toml = dir.join("unreadable.toml");
        std::os::unix::fs::symlink("/proc/self/mem", &unreadable_toml).unwrap();
        assert_render_fails(&unreadable_toml, &unreadable_toml, "", "cannot read scene file", &dir);
    }
    // A dangling symlink, a missing file, a path through a file.
    let dangling = dir.join("dangling.toml");
    std::os::unix::fs::symlink(dir.join("nowhere.toml"), &dangling).unwrap();
    assert_render_fails(&dangling, &dangling, "", "No such file", &dir);
    let missing = dir.join("missing.obj");
    assert_render_fails(&missing, &missing, "", "cannot read OBJ file: No such file", &dir);
    let through = corpus().join("empty.toml").join("scene.toml");
    assert_render_fails(&through, &through, "", "cannot read scene file: Not a directory", &dir);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Extra `kdray render` arguments, environment, expected message.
type OptionCase = (Vec<std::ffi::OsString>, Vec<(&'static str, &'static str)>, &'static str);

/// Bad command-line values are refused before anything is rendered.
#[test]
fn bad_render_options_are_refused_up_front() {
    let dir = temp_dir("options");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tri.obj");
    let out_png = dir.join("out.png");
    // A reference of the wrong size is refused before the render (and
    // before `--stats-json` or `-o` are written).
    let small_ref = dir.join("small_ref.png");
    kdray::image::Image::new(4, 3).save(&small_ref).unwrap();
    let cases: Vec<OptionCase> = vec![
        (
            vec!["--spp".into(), "0".into()],
            vec![],
            "invalid value '0' for '--spp <SPP>': 0 is below the minimum, 1",
        ),
        (
            vec!["--width".into(), "0".into()],
            vec![],
            "invalid value '0' for '--width <WIDTH>': 0 is below the minimum, 1",
        ),
        // A negative value reaches the value check instead of reading as
        // an unknown option ("unexpected argument '-5'").
        (
            vec!["--width".into(), "-5".into()],
            vec![],
            "invalid value '-5' for '--width <WIDTH>': -5 is below the minimum, 1",
        ),
        (
            vec!["--seed".into(), "-3".into()],
            vec![],
            "invalid value '-3' for '--seed <SEED>': -3 is below the minimum, 0",
        ),
        (
            vec!["--height".into(), "20000".into()],
            vec![],
            "image size 320×20000 is out of range (1 to 16384 per side)",
        ),
        (
            vec!["--max-depth".into(), "0".into()],
            vec![],
            "invalid value '0' for '--max-depth <MAX_DEPTH>': 0 is below the minimum, 1",
        ),
        (
            vec!["-o".into(), dir.join("out.bmp").into()],
            vec![],
            "unsupported output format (use .png or .exr)",
        ),
        (
            vec!["-o".into(), dir.join("no/such/dir/out.png").into()],
            vec![],
            "does not exist",
        ),
        (
            vec!["-o".into(), dir.join("is_a_dir.png").into()],
            vec![],
            "the output path is a directory",
        ),
        (
            vec!["--width".into(), "16384".into(), "--height".into(), "16384".into()],
            vec![("KDRAY_MEMORY_LIMIT_MIB", "1024")],
            "a 16384×16384 render needs about 19456.0 MiB of memory for its image buffers, \
             more than the KDRAY_MEMORY_LIMIT_MIB limit (1024.0 MiB)",
        ),
        // An output never replaces an input or the other output.
        (
            vec!["--stats-json".into(), out_png.clone().into()],
            vec![],
            "the stats JSON would overwrite the output image",
        ),
        (
            vec!["--reference".into(), out_png.clone().into()],
            vec![],
            "the output image would overwrite the reference image",
        ),
        (
            vec!["--stats-json".into(), dir.join("no/such/dir/s.json").into()],
            vec![],
            "cannot write the stats JSON: directory",
        ),
        (
            vec!["--reference".into(), dir.join("missing_ref.png").into()],
            vec![],
            "missing_ref.png",
        ),
        (
            vec!["--reference".into(), small_ref.clone().into()],
            vec![],
            "small_ref.png: the reference is 4×3, the render 320×240 (set --width/--height to match)",
        ),
    ];
    std::fs::create_dir_all(dir.join("is_a_dir.png")).unwrap();
    for (extra, envs, msg) in cases {
        let mut args: Vec<std::ffi::OsString> = vec!["render".into(), scene.clone().into()];
        args.extend(["--backend".into(), "cpu".into()]);
        if !extra.iter().any(|a| a == "-o") {
            args.extend(["-o".into(), out_png.clone().into()]);
        }
        args.extend(extra.iter().cloned());
        let argv: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
        let (out, _) = run_kdray(&argv, &envs, Duration::from_secs(5));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {stderr}");
        assert!(
            stderr.starts_with("error: ") && stderr.contains(msg),
            "{extra:?}: expected `{msg}` in {stderr}"
        );
        assert!(!out_png.exists());
        // Refused before the scene summary, let alone the render.
        assert!(
            out.stdout.is_empty(),
            "{extra:?}: {}",
            String::from_utf8_lossy(&out.stdout)
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--stats-json` naming the scene itself is refused, however the path
/// reaches it (another spelling of its directory, a symbolic link, a hard
/// link): the scene is kept.
#[test]
fn stats_json_never_overwrites_the_scene() {
    let dir = temp_dir("stats_json_input");
    let scene = dir.join("tri.obj");
    std::fs::copy(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tri.obj"), &scene).unwrap();
    let before = std::fs::read(&scene).unwrap();
    let out_png = dir.join("out.png");
    let mut aliases = vec![dir.join(".").join("tri.obj")];
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(&scene, dir.join("link.json")).unwrap();
        std::fs::hard_link(&scene, dir.join("hard.json")).unwrap();
        aliases.push(dir.join("link.json"));
        aliases.push(dir.join("hard.json"));
    }
    for alias in &aliases {
        let argv: Vec<&std::ffi::OsStr> = vec![
            "render".as_ref(),
            scene.as_os_str(),
            "--backend".as_ref(),
            "cpu".as_ref(),
            "-o".as_ref(),
            out_png.as_os_str(),
            "--stats-json".as_ref(),
            alias.as_os_str(),
        ];
        let (out, _) = run_kdray(&argv, &[], Duration::from_secs(5));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{alias:?}: {stderr}");
        assert!(
            stderr.contains("the stats JSON would overwrite the input"),
            "{alias:?}: {stderr}"
        );
        assert_eq!(std::fs::read(&scene).unwrap(), before);
        assert!(!out_png.exists());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Numeric options of `diff`, `converge` and `bench` outside their range
/// are refused by the argument parser (exit 2) instead of being clamped or
/// making a check that can never fail (`--max-flip nan`).
#[test]
fn bad_numeric_options_of_other_commands_are_refused() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tri.obj");
    let s = scene.to_str().unwrap();
    let cases: [(&[&str], &str); 14] = [
        (&["diff", s, s, "--max-flip", "nan"], "is outside 0 to 1"),
        (&["diff", s, s, "--max-flip=-1"], "is outside 0 to 1"),
        (&["diff", s, s, "--max-flip", "-0.5"], "-0.5 is outside 0 to 1"),
        (&["diff", s, s, "--max-flip", "x"], "`x` is not a number"),
        (
            &["converge", s, "--time-budget", "0"],
            "expected a number of seconds above 0",
        ),
        (&["converge", s, "--max-spp", "0"], "0 is below the minimum, 1"),
        (&["converge", s, "--width", "-8"], "-8 is below the minimum, 1"),
        (&["converge", s, "--width", "1.5"], "`1.5` is not a whole number"),
        (&["converge", s, "--out", s], "--out names a folder, and this is a file"),
        (&["converge", s, "--reference-spp", "4"], "4 is below the minimum, 8"),
        (&["bench", "--runs", "0"], "0 is below the minimum, 1"),
        (&["bench", "--runs", "1001"], "1001 is above the maximum, 1000"),
        (&["view", "--timeout", "0"], "0 is below the minimum, 1"),
        (&["view", "--timeout", "soon"], "`soon` is not a whole number"),
    ];
    for (args, msg) in cases {
        let argv: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_ref()).collect();
        let (out, _) = run_kdray(&argv, &[], Duration::from_secs(5));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(msg), "{args:?}: expected `{msg}` in {stderr}");
    }
}

/// Missing MTL files, unknown materials and missing texture images load
/// with a warning saying what was substituted, and render.
#[test]
fn missing_materials_and_textures_are_warnings() {
    let dir = corpus().join("warn");
    let cases: &[(&str, &[&str])] = &[
        (
            "missing_mtl.obj",
            &[
                "missing_mtl.obj:1: ",
                "missing.mtl: cannot read material library: ",
                "its materials are replaced by the default material",
                "missing_mtl.obj:5: material `red` is not defined in any MTL file; using the default material",
            ],
        ),
        (
            "mtllib_is_directory.obj",
            &[
                "mtllib_is_directory.obj:1: ",
                "cannot read material library: it is a directory",
            ],
        ),
        (
            "gltf_image_url.gltf",
            &[
                "gltf_image_url.gltf: the base-colour texture of material `photo` (image 0) cannot be used: \
                 `https://example.com/quadrants.png` is not a relative file name (kdray reads no URLs); its \
                 baseColorFactor is used instead",
                "gltf_image_url.gltf: the base-colour texture of material `tiles` (image 1) cannot be used: ",
                "checker.png: cannot read it: ",
            ],
        ),
        (
            "texture_and_unknown_material.obj",
            &[
                "wood_diffuse.png: texture of material `wood` (`map_Kd`, line 3 of its MTL file): cannot read \
                 it: ",
                "; the material's `Kd` is used instead",
                "texture_and_unknown_material.obj:7: material `marble` is not defined in any MTL file; \
                 using the default material",
            ],
        ),
    ];
    let out_dir = temp_dir("warn");
    for (file, expected) in cases {
        let path = dir.join(file);
        let loaded = load_scene_or_model(&path).unwrap_or_else(|e| panic!("{e}"));
        let all = loaded.warnings.join("\n");
        for w in *expected {
            assert!(all.contains(w), "{file}: expected `{w}` in:\n{all}");
        }
        let out_png = out_dir.join("w.png");
        let (out, _) = run_kdray(
            &[
                "render".as_ref(),
                path.as_os_str(),
                "--backend".as_ref(),
                "cpu".as_ref(),
                "--width".as_ref(),
                "8".as_ref(),
                "--height".as_ref(),
                "8".as_ref(),
                "--spp".as_ref(),
                "1".as_ref(),
                "-o".as_ref(),
                out_png.as_os_str(),
            ],
            &[],
            Duration::from_secs(10),
        );
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{file}: {stderr}");
        for w in *expected {
            assert!(stderr.contains(w), "{file}: expected `{w}` on stderr:\n{stderr}");
        }
        assert!(stderr.lines().all(|l| l.starts_with("warning: ")), "{stderr}");
        assert!(out_png.is_file());
    }
    std::fs::remove_dir_all(&out_dir).unwrap();
}

/// The fuzzers' crash inputs (`tests/bad_input/fuzz/TARGET/`) stay fixed.
#[test]
fn fuzz_crash_inputs_do_not_panic() {
    let mut n = 0;
    for (target, run) in [
        ("scene_toml", kdray::fuzz::fuzz_scene_toml as fn(&[u8])),
        ("obj_mtl", kdray::fuzz::fuzz_obj_mtl),
        ("gltf", kdray::fuzz::fuzz_gltf),
        ("ply", kdray::fuzz::fuzz_ply),
        ("stl", kdray::fuzz::fuzz_stl),
        ("off", kdray::fuzz::fuzz_off),
        ("texture", kdray::fuzz::fuzz_texture),
        ("kdtree_build", kdray::fuzz::fuzz_kdtree_build),
    ] {
        let Ok(entries) = std::fs::read_dir(corpus().join("fuzz").join(target)) else {
            continue;
        };
        for e in entries {
            let path = e.unwrap().path();
            run(&std::fs::read(&path).unwrap());
            n += 1;
        }
    }
    assert!(n >= 4, "only {n} fuzz regression inputs");
}

/// The regression inputs that once crashed fail (or load) the way they
/// should now: huge coordinates are refused with their line.
#[test]
fn huge_obj_coordinates_from_the_fuzzer_are_errors() {
    let dir = corpus().join("fuzz/obj_mtl");
    for (file, line) in [
        ("crash-209558aa1b6613ba", 4),
        ("crash-6f6604b768afd117", 3),
        ("crash-825c71e2f83dce2a", 4),
    ] {
        let text = std::fs::read_to_string(dir.join(file)).unwrap();
        let path = Path::new("/nowhere/m.obj");
        let err = kdray::scene::parse_obj_str(&text, path, &Default::default()).unwrap_err();
        assert_eq!(err.loc.line, Some(line), "{err}");
        assert!(err.message.contains("is too large"), "{err}");
    }
}

/// MTL `Ke` is the material's emission: a bare model (path traced) gets it,
/// without a warning; `Ke 0 0 0` emits nothing.
#[test]
fn mtl_emission_reaches_the_scene() {
    let loaded = load_scene_or_model(&corpus().join("warn").join("emissive.obj")).unwrap();
    assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
    let s = &loaded.scene;
    let id = |name: &str| s.materials.iter().position(|m| m.name == name).unwrap() as u32;
    assert_eq!(s.emission(id("lamp")), kdray::math::Vec3::new(4.0, 4.0, 3.5));
    assert_eq!(s.emission(id("plain")), kdray::math::Vec3::ZERO);
    assert_eq!(s.emission(id("ground")), kdray::math::Vec3::ZERO);
}
