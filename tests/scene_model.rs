//! `scene_for_model`: the automatic scene around a lone OBJ frames the model
//! at any scale and offset.

use kdray::math::Vec3;
use kdray::scene::{AreaLight, Bsdf, Light, RenderSettings, load_scene_or_model, scene_for_model};
use std::path::{Path, PathBuf};

fn cow() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/meshes/cow.obj")
}

/// Writes the cow scaled by `s` and offset by `o` to a temporary file.
fn transformed_cow(tag: &str, s: f32, o: Vec3) -> PathBuf {
    let text = std::fs::read_to_string(cow()).unwrap();
    let out: String = text
        .lines()
        .map(|l| match l.strip_prefix("v ") {
            Some(rest) => {
                let c: Vec<f32> = rest.split_whitespace().map(|w| w.parse().unwrap()).collect();
                let p = Vec3::new(c[0], c[1], c[2]) * s + o;
                format!("v {} {} {}\n", p.x, p.y, p.z)
            }
            None => format!("{l}\n"),
        })
        .collect();
    let dir = std::env::temp_dir().join(format!("kdray-scene-model-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("cow_{tag}.obj"));
    std::fs::write(&path, out).unwrap();
    path
}

/// Checks the framing of the scene for `path`, whose model is the cow scaled
/// by `s` and offset by `o`.
fn check_framing(path: &Path, s: f32, o: Vec3) {
    let l = scene_for_model(path).unwrap();
    // A unit-sized cow 1e5 from the origin loses detail to f32 rounding
    // (spacing ~0.008 there): some triangles collapse and are dropped, with a
    // warning. Nothing else may be warned about.
    assert!(l.warnings.iter().all(|w| w.contains("degenerate")), "{:?}", l.warnings);
    let sc = &l.scene;
    let n_model = sc.triangles.len() - 2;
    assert!(n_model > 5000);
    assert_eq!(
        sc.settings,
        RenderSettings {
            background: sc.settings.background,
            integrator: kdray::scene::Integrator::Path,
            ..RenderSettings::default()
        }
    );
    assert!(sc.settings.background.min_element() > 0.05, "a sky, not black");
    let model = &sc.triangles[..n_model];
    assert!(
        model
            .iter()
            .all(|t| sc.materials[t.material as usize].bsdf == Bsdf::DEFAULT)
    );

    // Bounding sphere of the model.
    let pts: Vec<Vec3> = model.iter().flat_map(|t| t.v).collect();
    let (lo, hi) = pts
        .iter()
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(a, b), &p| (a.min(p), b.max(p)));
    let c = 0.5 * (lo + hi);
    let r = pts.iter().map(|p| p.distance(c)).fold(0.0, f32::max);
    let expect_c = Vec3::ZERO * s + o; // the cow's bounds are centred on the origin
    assert!(c.distance(expect_c) < 1e-3 * s + 1e-6 * o.length(), "{c} vs {expect_c}");

    let (w, h) = (sc.settings.width, sc.settings.height);
    let f = sc.camera.frame(w, h);
    assert_eq!(sc.camera.vfov_deg, 40.0);
    // The centre projects to the image centre.
    let d = (c - f.eye).normalize();
    assert!(d.dot(f.forward) > 1.0 - 1e-5, "centre on the axis");
    // The eye is in front (+z) and above.
    assert!(f.eye.z > c.z + r && f.eye.y > c.y);
    // The whole bounding sphere is inside all four frustum planes.
    let v = c - f.eye;
    for (t, axis) in [
        (f.tan_half_h, f.up),
        (f.tan_half_h, -f.up),
        (f.tan_half_w, f.right),
        (f.tan_half_w, -f.right),
    ] {
        let inward = (t * f.forward - axis) / (1.0 + t * t).sqrt();
        let dist = v.dot(inward);
        assert!(dist >= r, "sphere crosses a frustum plane: {dist} < {r}");
        // ...and fills a good part of the view (not a speck).
        assert!(dist < 3.0 * r, "model too small in view: {dist} vs {r}");
    }

    // Ground quad at the model's lowest point, facing up, several radii wide.
    let ground = &sc.triangles[n_model..];
    assert_eq!(ground.len(), 2);
    for t in ground {
        assert!(t.v.iter().all(|p| (p.y - lo.y).abs() <= 1e-6 * lo.y.abs().max(1.0)));
        assert!(t.geometric_normal().y > 0.0);
        assert!(t.bounds().extent().x > 8.0 * r);
    }

    // A key light about the model's size, facing it, above it; a fill light
    // twice as wide, lower, on the other side (-x), a third as strong.
    let [key, fill] = sc.lights[..] else {
        panic!("a key and a fill light expected: {:?}", sc.lights);
    };
    let mut irradiance = Vec::new();
    for (light, size) in [(key, 1.0), (fill, 2.0)] {
        let Light::Area(AreaLight {
            corner,
            edge_u,
            edge_v,
            radiance,
        }) = light
        else {
            panic!("area lights expected: {light:?}");
        };
        let lc = corner + 0.5 * (edge_u + edge_v);
        assert!(lc.y > c.y);
        let n = edge_u.cross(edge_v);
        let area = n.length();
        assert!(n.dot(c - lc) > 0.0, "the light faces the model");
        let a = size * size * r * r;
        assert!((0.5 * a..2.0 * a).contains(&area));
        // Irradiance at the centre ≈ L·A·cos/d².
        irradiance.push((radiance.x * area / lc.distance_squared(c), lc));
    }
    let ((e_key, key_c), (e_fill, fill_c)) = (irradiance[0], irradiance[1]);
    assert!(key_c.y > hi.y && key_c.x > c.x && fill_c.x < c.x);
    // Mid-tones with the default material (0.7/π · E between ~0.2 and
    // ~0.5), the fill a third of that.
    assert!((1.0..2.2).contains(&e_key), "key irradiance {e_key}");
    assert!((0.25..0.45).contains(&(e_fill / e_key)), "fill/key {}", e_fill / e_key);
}

#[test]
fn frames_the_cow() {
    check_framing(&cow(), 1.0, Vec3::ZERO);
    let l = load_scene_or_model(&cow()).unwrap();
    assert_eq!(l.scene.triangles.len(), 5806);
}

#[test]
fn frames_a_tiny_cow() {
    check_framing(&transformed_cow("tiny", 1e-3, Vec3::ZERO), 1e-3, Vec3::ZERO);
}

#[test]
fn frames_a_far_away_huge_cow() {
    let o = Vec3::new(1e5, -2e5, 1e5);
    check_framing(&transformed_cow("far", 1e5, o), 1e5, o);
    let o = Vec3::splat(1e5);
    check_framing(&transformed_cow("offset", 1.0, o), 1.0, o);
}
