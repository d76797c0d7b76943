//! The TOML scene format: values, defaults, transforms, shipped scenes and
//! error messages (file, line, column, what is wrong).

use kdray::math::Vec3;
use kdray::scene::{
    AreaLight, Bsdf, Camera, Light, LoadedScene, Material, RenderSettings, Sphere, load_scene, load_scene_or_model,
    parse_scene_str,
};
use std::path::{Path, PathBuf};

fn data_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

/// Parses `text` as if it were `tests/data/test.toml` (so meshes resolve in
/// `tests/data`).
fn parse(text: &str) -> Result<LoadedScene, String> {
    parse_scene_str(text, &data_file("test.toml")).map_err(|e| e.to_string())
}

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).abs().max_element() < 1e-5
}

const CAMERA: &str = "[camera]\neye = [0, 1, 3]\nlook_at = [0, 0.5, 0]\n";

#[test]
fn full_example_parses_to_expected_values() {
    let text = r#"
# comment
[camera]
eye = [0.0, 1.0, 3.0]
look_at = [0.0, 0.5, 0.0]
up = [0.0, 0.0, 1.0]
fov = 35

[image]
width = 64
height = 48
spp = 4
max_depth = 3
seed = 7

[render]
light_samples = 3
shadows_through_glass = true
background = [0.1, 0.2, 0.3]

[materials.red]
type = "diffuse"
albedo = [0.8, 0.1, 0.1]

[materials.shiny]
type = "glossy"
albedo = 0.4
specular = [0.2, 0.3, 0.4]
exponent = 50

[materials.gold]
type = "metal"
reflectance = [1.0, 0.78, 0.34]

[materials.m]
type = "mirror"
reflectance = 0.95

[materials.glass]
type = "glass"
ior = 1.5
tint = [1, 0.9, 0.8]

[materials.clear]
type = "glass"
ior = 1.33

[[lights]]
type = "point"
position = [1, 2, 3]
intensity = 5

[[lights]]
type = "area"
corner = [-0.5, 2, -0.5]
edge_u = [1, 0, 0]
edge_v = [0, 0, 1]
radiance = [4, 5, 6]

[[objects]]
type = "sphere"
center = [0, 0.5, 0]
radius = 0.5
material = "red"

[[objects]]
type = "quad"
corner = [-1, 0, -1]
edge_u = [0, 0, 2]
edge_v = [2, 0, 0]
material = "shiny"

[[objects]]
type = "triangle"
vertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]

[[objects]]
type = "mesh"
path = "tri.obj"
material = "gold"
"#;
    let LoadedScene { scene: s, warnings, .. } = parse(text).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(
        s.camera,
        Camera {
            eye: Vec3::new(0.0, 1.0, 3.0),
            look_at: Vec3::new(0.0, 0.5, 0.0),
            up: Vec3::Z,
            vfov_deg: 35.0
        }
    );
    assert_eq!(
        s.settings,
        RenderSettings {
            integrator: kdray::scene::Integrator::Whitted,
            width: 64,
            height: 48,
            spp: 4,
            max_depth: 3,
            seed: 7,
            light_samples: 3,
            shadows_through_glass: true,
            background: Vec3::new(0.1, 0.2, 0.3),
            sample_clamp: None,
        }
    );
    let mat = |name: &str| {
        let i = s
            .materials
            .iter()
            .position(|m| m.name == name)
            .unwrap_or_else(|| panic!("{name}"));
        (i as u32, s.materials[i].bsdf)
    };
    assert_eq!(
        mat("red").1,
        Bsdf::Diffuse {
            albedo: Vec3::new(0.8, 0.1, 0.1)
        }
    );
    assert_eq!(
        mat("shiny").1,
        Bsdf::Glossy {
            albedo: Vec3::splat(0.4),
            specular: Vec3::new(0.2, 0.3, 0.4),
            exponent: 50.0
        }
    );
    assert_eq!(
        mat("gold").1,
        Bsdf::Metal {
            reflectance: Vec3::new(1.0, 0.78, 0.34),
            fresnel: true,
            roughness: 0.0
        }
    );
    assert_eq!(
        mat("m").1,
        Bsdf::Metal {
            reflectance: Vec3::splat(0.95),
            fresnel: false,
            roughness: 0.0
        }
    );
    assert_eq!(
        mat("glass").1,
        Bsdf::Glass {
            ior: 1.5,
            tint: Vec3::new(1.0, 0.9, 0.8),
            roughness: 0.0
        }
    );
    assert_eq!(
        mat("clear").1,
        Bsdf::Glass {
            ior: 1.33,
            tint: Vec3::ONE,
            roughness: 0.0
        }
    );
    // The triangle names no material: the default one is added.
    assert_eq!(mat("default").1, Bsdf::DEFAULT);
    assert_eq!(s.materials.len(), 7);

    assert_eq!(
        s.lights,
        vec![
            Light::Point {
                position: Vec3::new(1.0, 2.0, 3.0),
                intensity: Vec3::splat(5.0)
            },
            Light::Area(AreaLight {
                corner: Vec3::new(-0.5, 2.0, -0.5),
                edge_u: Vec3::X,
                edge_v: Vec3::Z,
                radiance: Vec3::new(4.0, 5.0, 6.0)
            }),
        ]
    );
    assert_eq!(
        s.spheres,
        vec![Sphere {
            center: Vec3::new(0.0, 0.5, 0.0),
            radius: 0.5,
            material: mat("red").0
        }]
    );
    // quad (2) + triangle (1) + mesh (1)
    assert_eq!(s.triangles.len(), 4);
    let quad = &s.triangles[..2];
    assert!(quad.iter().all(|t| t.material == mat("shiny").0 && t.normals.is_none()));
    for t in quad {
        assert!(
            close(t.geometric_normal().normalize(), Vec3::Y),
            "quad faces edge_u × edge_v"
        );
    }
    let quad_area: f32 = quad.iter().map(|t| 0.5 * t.geometric_normal().length()).sum();
    assert!((quad_area - 4.0).abs() < 1e-5);
    assert_eq!(s.triangles[2].v, [Vec3::ZERO, Vec3::X, Vec3::Y]);
    assert_eq!(s.triangles[2].material, mat("default").0);
    assert_eq!(s.triangles[3].material, mat("gold").0);
    assert_eq!(s.primitive_count(), 5);
}

#[test]
fn defaults() {
    let s = parse(CAMERA).unwrap();
    assert_eq!(s.scene.settings, RenderSettings::default());
    assert_eq!(s.scene.camera.up, Vec3::Y);
    assert_eq!(s.scene.camera.vfov_deg, 40.0);
    assert!(s.scene.materials.is_empty() && s.scene.lights.is_empty());
    // No lights and a black background: warned about.
    assert!(s.warnings[0].contains("no lights"), "{:?}", s.warnings);
    // A user material named "default" is what unassigned objects get.
    let text = format!(
        "{CAMERA}[materials.default]\ntype = \"diffuse\"\nalbedo = 0.2\n[[objects]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\n"
    );
    let s = parse(&text).unwrap().scene;
    assert_eq!(
        s.materials,
        vec![Material::new(
            "default",
            Bsdf::Diffuse {
                albedo: Vec3::splat(0.2)
            }
        )]
    );
    assert_eq!(s.spheres[0].material, 0);
}

fn mesh_scene(extra: &str) -> kdray::scene::Scene {
    parse(&format!(
        "{CAMERA}[[objects]]\ntype = \"mesh\"\npath = \"tri.obj\"\n{extra}\n"
    ))
    .unwrap()
    .scene
}

#[test]
fn mesh_transforms() {
    let base = mesh_scene("");
    let t = base.triangles[0];
    assert_eq!(t.v, [Vec3::ZERO, Vec3::X, Vec3::Y]);
    assert_eq!(t.normals, Some([Vec3::Z; 3]));

    // Scale, then rotate X, Y, Z, then translate.
    let s = mesh_scene("translate = [1, 2, 3]\nrotate = [0, 0, 90]\nscale = 2");
    let t = s.triangles[0];
    assert!(close(t.v[0], Vec3::new(1.0, 2.0, 3.0)));
    assert!(close(t.v[1], Vec3::new(1.0, 4.0, 3.0)), "x axis → +y under 90° about z");
    assert!(close(t.v[2], Vec3::new(-1.0, 2.0, 3.0)));
    assert!(close(t.normals.unwrap()[0], Vec3::Z));

    // Rotation order: X first, then Y. (1,0,0) →X90→ (1,0,0) →Y90→ (0,0,-1);
    // the normal +z →X90→ -y →Y90→ -y.
    let s = mesh_scene("rotate = [90, 90, 0]");
    let t = s.triangles[0];
    assert!(close(t.v[1], Vec3::new(0.0, 0.0, -1.0)), "{}", t.v[1]);
    assert!(close(t.normals.unwrap()[0], -Vec3::Y));

    // Non-uniform scale: normals go through the inverse transpose and stay unit.
    let text = format!(
        "{CAMERA}[[objects]]\ntype = \"mesh\"\npath = \"normals.obj\"\nscale = [1, 4, 1]\nrotate = [30, 10, 0]\n"
    );
    let s = parse(&text).unwrap().scene;
    let lin = glam::Mat3::from_rotation_y(10f32.to_radians())
        * glam::Mat3::from_rotation_x(30f32.to_radians())
        * glam::Mat3::from_diagonal(Vec3::new(1.0, 4.0, 1.0));
    let expect = (lin.inverse().transpose() * Vec3::new(0.0, 0.6, 0.8)).normalize();
    let t = s.triangles[0];
    let ns = t.normals.unwrap();
    assert!(ns.iter().all(|n| (n.length() - 1.0).abs() < 1e-5));
    assert!(close(ns[2], expect), "{} vs {expect}", ns[2]);
    // Normals stay perpendicular to the transformed surface.
    let g = t.geometric_normal().normalize();
    assert!(close(ns[0], g), "{} vs {g}", ns[0]);

    // Negative scale mirrors: winding flips so the geometric normal still
    // agrees with the (mirrored) shading normal.
    for scale in ["[-1, 1, 1]", "[1, 1, -1]", "-1"] {
        let s = mesh_scene(&format!("scale = {scale}"));
        let t = s.triangles[0];
        let g = t.geometric_normal().normalize();
        let n = t.normals.unwrap();
        assert!(g.dot(n[0]) > 0.999, "scale {scale}: n_g {g} vs n {}", n[0]);
        let zs: f32 = if scale == "[-1, 1, 1]" { 1.0 } else { -1.0 };
        assert!(close(n[0], Vec3::new(0.0, 0.0, zs)), "scale {scale}: {}", n[0]);
    }

    // smooth = false: flat, even though the file has normals.
    assert!(mesh_scene("smooth = false").triangles[0].normals.is_none());
}

#[test]
fn mesh_materials_come_from_mtl_unless_overridden() {
    let text = format!("{CAMERA}[[objects]]\ntype = \"mesh\"\npath = \"normals.obj\"\n");
    let l = parse(&text).unwrap();
    let names: Vec<&str> = l.scene.materials.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["normals/red_plastic", "normals/chrome", "normals/default"]);
    assert!(
        l.warnings.iter().any(|w| w.contains("no_such_material")),
        "OBJ warnings pass through: {:?}",
        l.warnings
    );
    // The same file twice shares its materials.
    let text = format!("{text}[[objects]]\ntype = \"mesh\"\npath = \"normals.obj\"\ntranslate = [2, 0, 0]\n");
    let s = parse(&text).unwrap().scene;
    assert_eq!(s.materials.len(), 3);
    assert_eq!(s.triangles.len(), 6);
    assert_eq!(s.triangles[1].material, s.triangles[4].material);

    let text = format!(
        "{CAMERA}[materials.x]\ntype = \"mirror\"\nreflectance = 1\n[[objects]]\ntype = \"mesh\"\npath = \"missing_mtl.obj\"\nmaterial = \"x\"\n"
    );
    let l = parse(&text).unwrap();
    assert_eq!(l.scene.materials.len(), 1);
    assert!(l.scene.triangles.iter().all(|t| t.material == 0));
    assert!(
        l.warnings.iter().all(|w| !w.contains("does_not_exist")),
        "{:?}",
        l.warnings
    );
}

#[test]
fn missing_mtl_warning_reaches_the_scene() {
    let text = format!("{CAMERA}[[objects]]\ntype = \"mesh\"\npath = \"missing_mtl.obj\"\n");
    let l = parse(&text).unwrap();
    assert!(
        l.warnings
            .iter()
            .any(|w| w.contains("does_not_exist.mtl") && w.contains("default material")),
        "{:?}",
        l.warnings
    );
}

/// Asserts that `text` fails to parse with a message starting
/// `…test.toml:LINE:` and containing `phrase`.
#[track_caller]
fn assert_err(text: &str, line: usize, phrase: &str) {
    let e = parse(text).expect_err("should fail");
    let at = format!("test.toml:{line}:");
    assert!(
        e.contains(&at) && e.contains(phrase),
        "expected `{at}` and `{phrase}` in:\n{e}"
    );
    assert!(e.lines().count() <= 2, "one or two lines: {e}");
}

#[test]
fn error_bad_toml_syntax() {
    // The unclosed array is noticed where the next element should start.
    assert_err("[camera]\neye = [0, 1, 2\nlook_at = [0, 0, 0]\n", 3, "missing comma");
    assert_err("[camera]\neye = [0, 1, 2]\nlook_at = = [0, 0, 0]\n", 3, "");
    assert_err("[camera\n", 1, "");
}

#[test]
fn error_unknown_fields() {
    assert_err(&format!("{CAMERA}fv = 3\n"), 4, "`camera.fv`: unknown field `fv`");
    assert_err(&format!("{CAMERA}[imag]\nwidth = 3\n"), 4, "unknown field `imag`");
    assert_err(
        &format!("{CAMERA}[[objects]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradus = 1\n"),
        7,
        "sphere: `radus`: unknown field `radus`",
    );
    assert_err(
        &format!("{CAMERA}[materials.a]\ntype = \"diffuse\"\nalbedo = 1\ncolour = 2\n"),
        7,
        "unknown field `colour`",
    );
    assert_err(
        &format!("{CAMERA}[[objects]]\ntype = \"sphre\"\n"),
        5,
        "unknown object type `sphre`",
    );
    assert_err(
        &format!("{CAMERA}[[lights]]\nposition = [0, 0, 0]\n"),
        4,
        "light has no `type`",
    );
}

#[test]
fn error_wrong_types() {
    // Messages name the key path: a type's own message does not know it.
    assert_err(&format!("{CAMERA}fov = \"wide\"\n"), 4, "`camera.fov`: invalid type");
    assert_err("[camera]\neye = [0, 1]\nlook_at = [0, 0, 0]\n", 2, "expected 3 numbers");
    assert_err(
        &format!("{CAMERA}[image]\nwidth = -5\n"),
        5,
        "`image.width`: -5 is negative",
    );
    assert_err(
        &format!("{CAMERA}[image]\nseed = 4294967296\n"),
        5,
        "`image.seed`: 4294967296 is above the maximum, 4294967295",
    );
    assert_err(
        "[camera]\neye = [0, \"a\", 0]\nlook_at = [0, 0, 0]\n",
        2,
        "`camera.eye`: invalid type",
    );
    assert_err(
        &format!("{CAMERA}[[objects]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\nmaterial = 3\n"),
        8,
        "sphere: `material`: invalid type",
    );
    assert_err("[image]\nwidth = 5\n", 1, "missing field `camera`");
    // A missing top-level table names no key path (the key at the start of
    // the file is not what is wrong).
    let e = parse("lights = []\n[image]\nwidth = 5\n").unwrap_err();
    assert!(e.contains("missing field `camera`") && !e.contains("`lights`:"), "{e}");
    // toml's bare "duplicate key" gets the key's name.
    assert_err(
        &format!("{CAMERA}[camera]\nfov = 40\n"),
        4,
        "duplicate key `camera`: each key and table may appear once",
    );
    assert_err(&format!("{CAMERA}eye = [1, 1, 1]\n"), 4, "duplicate key `eye`");
}

#[test]
fn error_unknown_material() {
    let text = format!(
        "{CAMERA}[materials.red]\ntype = \"diffuse\"\nalbedo = 1\n[[objects]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\nmaterial = \"bleu\"\n"
    );
    assert_err(&text, 11, "unknown material `bleu` (defined: red)");
    let e = parse(&text).unwrap_err();
    assert!(e.contains("test.toml:11:12:"), "column of the value: {e}");
}

#[test]
fn error_semantic_values() {
    let sphere = |r: &str| format!("{CAMERA}[[objects]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = {r}\n");
    assert_err(&sphere("-0.5"), 7, "radius` must be positive");
    assert_err(&sphere("0"), 7, "radius` must be positive");
    assert_err(&sphere("nan"), 7, "finite number");
    assert_err(&sphere("inf"), 7, "finite number");
    // Finite, only too large for f32: not "not a finite number".
    assert_err(
        &sphere("1e40"),
        7,
        "number 1e40 is too large: it exceeds the limit of 1e15 in magnitude",
    );
    assert_err(
        &format!("{CAMERA}[[objects]]\ntype = \"sphere\"\ncenter = [0, nan, 0]\nradius = 1\n"),
        6,
        "finite number",
    );
    assert_err(
        "[camera]\neye = [1, 1, 1]\nlook_at = [1, 1, 1]\n",
        3,
        "`look_at` equals `eye`",
    );
    assert_err(
        "[camera]\neye = [0, 0, 0]\nlook_at = [0, 0, -1]\nup = [0, 0, 2]\n",
        4,
        "`up` is zero or parallel",
    );
    assert_err(
        "[camera]\neye = [0, 0, 0]\nlook_at = [0, -3, 0]\n",
        3,
        "default camera `up` (+y)",
    );
    for fov in ["0", "180", "-10", "200"] {
        assert_err(&format!("{CAMERA}fov = {fov}\n"), 4, "`fov` must be between 0 and 180");
    }
    let image = |kv: &str| format!("{CAMERA}[image]\n{kv}\n");
    assert_err(&image("spp = 0"), 5, "`spp` must be at least 1");
    assert_err(&image("max_depth = 0"), 5, "`max_depth` must be at least 1");
    assert_err(&image("width = 0"), 5, "`width` must be between 1 and 16384");
    assert_err(&image("height = 20000"), 5, "`height` must be between 1 and 16384");
    assert_err(
        &format!("{CAMERA}[render]\nlight_samples = 0\n"),
        5,
        "`light_samples` must be between 1 and 256",
    );
    assert_err(
        &format!("{CAMERA}[render]\nbackground = -1\n"),
        5,
        "`background` must not be negative",
    );
    let material = |body: &str| format!("{CAMERA}[materials.m]\n{body}\n");
    assert_err(&material("type = \"glass\"\nior = 0"), 6, "`ior` must be positive");
    assert_err(&material("type = \"glass\"\nior = -1.5"), 6, "`ior` must be positive");
    assert_err(
        &material("type = \"diffuse\"\nalbedo = [0.5, 1.5, 0.5]"),
        6,
        "between 0 and 1",
    );
    assert_err(
        &material("type = \"glossy\"\nalbedo = 0.5\nspecular = 0.2\nexponent = -1"),
        8,
        "`exponent` must not be negative",
    );
    assert_err(&material("type = \"metal\"\n"), 4, "missing field `reflectance`");
    assert_err(
        &format!("{CAMERA}[[lights]]\ntype = \"point\"\nposition = [0, 0, 0]\nintensity = -1\n"),
        7,
        "`intensity` must not be negative",
    );
    assert_err(
        &format!(
            "{CAMERA}[[lights]]\ntype = \"area\"\ncorner = [0, 0, 0]\nedge_u = [1, 0, 0]\nedge_v = [2, 0, 0]\nradiance = 1\n"
        ),
        8,
        "no area",
    );
    assert_err(
        &format!("{CAMERA}[[objects]]\ntype = \"triangle\"\nvertices = [[0, 0, 0], [1, 1, 1], [2, 2, 2]]\n"),
        6,
        "collinear",
    );
    assert_err(
        &format!("{CAMERA}[[objects]]\ntype = \"mesh\"\npath = \"tri.obj\"\nscale = [1, 0, 1]\n"),
        7,
        "`scale` components must be nonzero",
    );
    assert_err(&format!("objects = 3\n{CAMERA}"), 1, "array of tables");
}

#[test]
fn error_mesh_files() {
    assert_err(
        &format!("{CAMERA}[[objects]]\ntype = \"mesh\"\npath = \"meshes/nope.obj\"\n"),
        6,
        "mesh file `meshes/nope.obj` not found",
    );
    // Errors inside the OBJ name the OBJ file and its line.
    let e = parse(&format!(
        "{CAMERA}[[objects]]\ntype = \"mesh\"\npath = \"bad_index.obj\"\n"
    ))
    .unwrap_err();
    assert!(e.contains("bad_index.obj:6:") && e.contains("out of range"), "{e}");
}

#[test]
fn load_scene_reports_unreadable_files() {
    let e = load_scene(&data_file("no_such_scene.toml")).unwrap_err().to_string();
    assert!(
        e.contains("no_such_scene.toml") && e.contains("cannot read scene file"),
        "{e}"
    );
    let e = load_scene_or_model(&data_file("materials.mtl"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("materials.mtl") && e.contains("unknown file type"), "{e}");
}

#[test]
fn never_panics_on_garbage() {
    // Truncations of a real scene and a few odd documents must all return
    // errors (or scenes), never panic.
    let full = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/default.toml")).unwrap();
    let mut cut = 0;
    while cut < full.len() {
        if full.is_char_boundary(cut) {
            let _ = parse(&full[..cut]);
        }
        cut += 97;
    }
    for text in [
        "",
        "\u{feff}",
        "camera = 3",
        "[camera]\neye = \"x\"",
        "[[camera]]",
        "materials = [1]",
        "lights = [[1]]",
    ] {
        assert!(parse(text).is_err(), "{text:?}");
    }
}

#[test]
fn every_shipped_scene_parses() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read_to_string(&path).unwrap();
            assert!(text.starts_with('#'), "{} starts with a comment header", path.display());
            let l = load_scene_or_model(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!(l.warnings.is_empty(), "{}: {:?}", path.display(), l.warnings);
            // Lit: by lights, or (scenes/outdoor.toml) by an environment map.
            let lit = !l.scene.lights.is_empty() || l.scene.environment.is_some();
            assert!(lit && l.scene.primitive_count() > 0, "{}", path.display());
            count += 1;
        }
    }
    assert!(count >= 3);

    // The default scene: cow + floor + one sphere per material kind.
    let s = load_scene(&dir.join("default.toml")).unwrap().scene;
    assert_eq!((s.settings.width, s.settings.height, s.settings.spp), (320, 240, 16));
    assert_eq!(s.triangles.len(), 5804 + 2);
    assert_eq!(s.spheres.len(), 5);
    let kinds: Vec<&str> = s
        .spheres
        .iter()
        .map(|sp| match s.materials[sp.material as usize].bsdf {
            Bsdf::Diffuse { .. } => "diffuse",
            Bsdf::Glossy { .. } => "glossy",
            Bsdf::Metal { fresnel: true, .. } => "metal",
            Bsdf::Metal { fresnel: false, .. } => "mirror",
            Bsdf::Glass { .. } => "glass",
            Bsdf::Pbr { .. } => "pbr",
        })
        .collect();
    assert_eq!(kinds, ["diffuse", "glossy", "metal", "mirror", "glass"]);
    assert!(matches!(
        s.lights[..],
        [Light::Area(AreaLight { .. }), Light::Point { .. }]
    ));
    // The cow stands on the floor (y = 0).
    let min_y = s.triangles[2..]
        .iter()
        .flat_map(|t| t.v)
        .map(|p| p.y)
        .fold(f32::INFINITY, f32::min);
    assert!(min_y.abs() < 1e-3, "{min_y}");
    // The area light faces down onto the scene.
    if let Light::Area(AreaLight { edge_u, edge_v, .. }) = s.lights[0] {
        assert!(edge_u.cross(edge_v).y < 0.0);
    }
}

/// A glossy material whose lobes together reflect more than 1 loads (the
/// original scenes' values stay as written) with a warning at its line;
/// emission is read on any material and warned about under whitted, where
/// it does not shine.
#[test]
fn energy_and_emission_warnings() {
    let text = r#"
[camera]
eye = [0, 1, 5]
look_at = [0, 0, 0]
[[lights]]
type = "point"
position = [0, 5, 5]
intensity = 10
[materials.shiny]
type = "glossy"
albedo = 0.7
specular = 0.5
exponent = 20
[materials.lamp]
type = "diffuse"
albedo = 0.5
emission = [4, 3, 2]
[[objects]]
type = "sphere"
center = [0, 0, 0]
radius = 1
material = "shiny"
"#;
    let l = kdray::scene::parse_scene_str(text, std::path::Path::new("e.toml")).unwrap();
    let w = l.warnings.join("\n");
    assert!(
        w.contains("e.toml:12:") && w.contains("albedo + specular exceeds 1"),
        "{w}"
    );
    assert!(w.contains("emit only with `integrator = \"path\"`"), "{w}");
    let id = |name: &str| l.scene.materials.iter().position(|m| m.name == name).unwrap() as u32;
    assert_eq!(l.scene.emission(id("lamp")), kdray::math::Vec3::new(4.0, 3.0, 2.0));
    assert_eq!(l.scene.emission(id("shiny")), kdray::math::Vec3::ZERO);
    let path = text.replace("[camera]", "[render]\nintegrator = \"path\"\n[camera]");
    let l = kdray::scene::parse_scene_str(&path, std::path::Path::new("e.toml")).unwrap();
    assert_eq!(l.scene.settings.integrator, kdray::scene::Integrator::Path);
    assert!(!l.warnings.join("\n").contains("emit only"));
    let bad = text.replace("[camera]", "[render]\nintegrator = \"photon\"\n[camera]");
    let err = kdray::scene::parse_scene_str(&bad, std::path::Path::new("e.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("e.toml:3:") && err.contains("unknown integrator `photon`"),
        "{err}"
    );
    let neg = text.replace("emission = [4, 3, 2]", "emission = -1");
    let err = kdray::scene::parse_scene_str(&neg, std::path::Path::new("e.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("`emission` must not be negative"), "{err}");
}

/// `type = "pbr"`: glTF's metallic-roughness BRDF with its defaults (ior
/// 1.5) and emission; out-of-range values are errors at their line.
#[test]
fn pbr_materials_parse_and_are_validated() {
    let s = parse(&format!(
        "{CAMERA}[materials.gold]\ntype = \"pbr\"\nbase_color = [1.0, 0.8, 0.3]\nmetallic = 1\nroughness = 0.25\n\
         [materials.lamp]\ntype = \"pbr\"\nbase_color = 0.5\nmetallic = 0.0\nroughness = 0.0\nior = 1.33\nemission = 2\n"
    ))
    .unwrap();
    let m = |n: &str| s.scene.materials.iter().find(|m| m.name == n).unwrap().clone();
    assert_eq!(
        m("gold").bsdf,
        Bsdf::Pbr {
            base_color: Vec3::new(1.0, 0.8, 0.3),
            metallic: 1.0,
            roughness: 0.25,
            ior: 1.5,
            transmission: 0.0,
            thin_walled: true,
        }
    );
    assert_eq!(
        m("lamp").bsdf,
        Bsdf::Pbr {
            base_color: Vec3::splat(0.5),
            metallic: 0.0,
            roughness: 0.0,
            ior: 1.33,
            transmission: 0.0,
            thin_walled: true,
        }
    );
    assert_eq!(m("lamp").emission, Vec3::splat(2.0));
    let pbr = |body: &str| format!("{CAMERA}[materials.m]\ntype = \"pbr\"\n{body}");
    let ok = "base_color = 0.5\nmetallic = 0.5\nroughness = 0.5\n";
    assert!(parse(&pbr(ok)).is_ok());
    assert_err(
        &pbr("base_color = 0.5\nmetallic = 1.5\nroughness = 0.5\n"),
        7,
        "`metallic` must be in [0, 1]",
    );
    assert_err(
        &pbr("base_color = 0.5\nmetallic = 0.5\nroughness = -0.1\n"),
        8,
        "`roughness` must be in [0, 1]",
    );
    assert_err(
        &pbr("base_color = 1.5\nmetallic = 0.5\nroughness = 0.5\n"),
        6,
        "`base_color` components",
    );
    assert_err(&pbr(&format!("{ok}ior = 0.9\n")), 9, "pbr `ior` must be at least 1");
    assert_err(&pbr("base_color = 0.5\nroughness = 0.5\n"), 4, "metallic");
    assert_err(&pbr(&format!("{ok}tint = 1\n")), 9, "tint");
    // KHR_materials_transmission's keys: `transmission` (default 0) and
    // `thin_walled` (default true).
    let t = parse(&pbr(&format!("{ok}transmission = 0.75\n"))).unwrap();
    assert!(matches!(
        t.scene.materials.iter().find(|m| m.name == "m").unwrap().bsdf,
        Bsdf::Pbr {
            transmission: 0.75,
            thin_walled: true,
            ..
        }
    ));
    let t = parse(&pbr(&format!("{ok}transmission = 1\nthin_walled = false\n"))).unwrap();
    assert!(matches!(
        t.scene.materials.iter().find(|m| m.name == "m").unwrap().bsdf,
        Bsdf::Pbr {
            transmission: 1.0,
            thin_walled: false,
            ..
        }
    ));
    assert_err(
        &pbr(&format!("{ok}transmission = 1.5\n")),
        9,
        "`transmission` must be in [0, 1]",
    );
}
