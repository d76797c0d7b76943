//! Scenes of the path integrator's closed-form and stiff cases, shared by
//! the CPU tests (`tests/path_closed_form.rs`) and the same cases on the
//! GPU (`tests/extreme_path.rs`).

use super::common::{add_quad, add_sphere, camera, scene, set_emission, settings};
use kdray::math::Vec3;
use kdray::scene::{Bsdf, Integrator, RenderSettings, Scene};

pub fn path_settings(w: u32, h: u32, spp: u32, max_depth: u32, background: Vec3) -> RenderSettings {
    RenderSettings {
        max_depth,
        background,
        integrator: Integrator::Path,
        ..settings(w, h, spp)
    }
}

/// A diffuse sphere of albedo 1 under the constant environment `c`.
pub fn white_furnace_sphere(c: Vec3, w: u32, spp: u32) -> Scene {
    let mut s = scene(
        camera(Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, Vec3::Y, 50.0),
        path_settings(w, w, spp, 50, c),
        vec![Bsdf::Diffuse { albedo: Vec3::ONE }],
    );
    add_sphere(&mut s, Vec3::ZERO, 1.0, 0);
    s
}

/// The camera inside a closed cube from -1 to 1 whose walls (normals
/// inward) all have albedo `a` and emission `le`: it sees `le / (1 − a)`.
pub fn emissive_box(a: f32, le: f32, settings: RenderSettings) -> Scene {
    let mut s = scene(
        camera(Vec3::new(0.1, -0.2, 0.3), Vec3::new(1.0, 0.3, -0.6), Vec3::Y, 70.0),
        settings,
        vec![Bsdf::Diffuse { albedo: Vec3::splat(a) }],
    );
    set_emission(&mut s, &[Vec3::splat(le)]);
    let (x, y, z) = (Vec3::X * 2.0, Vec3::Y * 2.0, Vec3::Z * 2.0);
    let (lo, hi) = (Vec3::splat(-1.0), Vec3::splat(1.0));
    for (corner, u, v) in [
        (lo, x, y),
        (lo, y, z),
        (lo, z, x),
        (hi, -x, -y),
        (hi, -y, -z),
        (hi, -z, -x),
    ] {
        add_quad(&mut s, corner, u, v, 0);
    }
    for t in &mut s.triangles {
        let centre = (t.v[0] + t.v[1] + t.v[2]) / 3.0;
        if t.geometric_normal().dot(-centre) < 0.0 {
            t.v.swap(1, 2);
        }
        assert!(t.geometric_normal().dot(-centre) > 0.0);
    }
    s
}

/// The camera inside a closed glass sphere of `ior` under the constant
/// environment `c`: it sees `ior² · c`.
pub fn camera_inside_glass(c: Vec3, ior: f32, settings: RenderSettings) -> Scene {
    let mut s = scene(
        camera(Vec3::new(0.3, -0.2, 0.1), Vec3::new(-1.0, 0.1, -0.4), Vec3::Y, 80.0),
        RenderSettings {
            background: c,
            ..settings
        },
        vec![Bsdf::Glass {
            ior,
            tint: Vec3::ONE,
            roughness: 0.0,
        }],
    );
    add_sphere(&mut s, Vec3::ZERO, 1.0, 0);
    s
}

/// A tiny (1e-4), very bright (1e8) emissive sphere over a sharp glossy
/// floor (exponent 5000) seen at a grazing angle, under a dim sky.
pub fn tiny_emitter_over_grazing_glossy(w: u32, h: u32, spp: u32) -> Scene {
    let mut s = scene(
        camera(Vec3::new(0.0, 0.01, 4.0), Vec3::new(0.0, 0.0, 0.0), Vec3::Y, 30.0),
        path_settings(w, h, spp, 8, Vec3::splat(0.05)),
        vec![
            Bsdf::Glossy {
                albedo: Vec3::splat(0.3),
                specular: Vec3::splat(0.7),
                exponent: 5000.0,
            },
            Bsdf::Diffuse { albedo: Vec3::ZERO },
        ],
    );
    set_emission(&mut s, &[Vec3::ZERO, Vec3::splat(1e8)]);
    add_quad(
        &mut s,
        Vec3::new(-50.0, 0.0, -50.0),
        Vec3::new(0.0, 0.0, 100.0),
        Vec3::new(100.0, 0.0, 0.0),
        0,
    );
    add_sphere(&mut s, Vec3::new(0.0, 0.5, -2.0), 1e-4, 1);
    s
}

/// The camera inside a closed glass sphere (radius 1, `ior`) under the
/// constant environment `c`, its eye 0.8 from the centre (> 1/ior for
/// ior > 1.25), looking across the sphere so that the image holds rays of
/// every impact parameter `b = |eye × d|` from about 0.2 to 0.8. A ray's
/// `b` never changes inside the sphere (every reflection keeps its angle
/// to the normal), so a ray with `b > 1/ior` is totally reflected at every
/// hit, forever: it never leaves, and the path integrator returns 0 for it
/// at `max_depth`; one with `b < 1/ior` leaves with β = ior², so its pixel
/// is `ior² · c` exactly. [`tir_pixel_classes`] says which pixels are which.
pub fn camera_inside_glass_tir(c: Vec3, ior: f32, settings: RenderSettings) -> Scene {
    let mut s = scene(
        camera(Vec3::new(0.8, 0.0, 0.0), Vec3::new(0.2, 0.1, -0.8), Vec3::Y, 70.0),
        RenderSettings {
            background: c,
            ..settings
        },
        vec![Bsdf::Glass {
            ior,
            tint: Vec3::ONE,
            roughness: 0.0,
        }],
    );
    add_sphere(&mut s, Vec3::ZERO, 1.0, 0);
    s
}

/// Per pixel of [`camera_inside_glass_tir`]'s image: `Some(true)` when every
/// ray through the pixel has `b < 0.9 / ior` (it leaves: `ior² · c`; near
/// `1/ior` the Fresnel reflectance approaches 1 and a path could need more
/// vertices than `max_depth`, hence the margin), `Some(false)` when every
/// ray has `b > 1.02 / ior` (trapped: 0), `None` between (not checked). The
/// extremes of `b` over a pixel are taken at its corners and edges,
/// sampled 5 × 5 (b varies smoothly and by little across one pixel).
pub fn tir_pixel_classes(s: &Scene) -> Vec<Option<bool>> {
    let Bsdf::Glass { ior, .. } = s.materials[0].bsdf else {
        panic!("not the TIR scene")
    };
    let (w, h) = (s.settings.width, s.settings.height);
    let frame = s.camera.frame(w, h);
    let r = s.spheres[0].radius;
    (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| {
            let bs: Vec<f32> = (0..25)
                .map(|k| {
                    let d = frame.direction(x as f32 + (k % 5) as f32 / 4.0, y as f32 + (k / 5) as f32 / 4.0, w, h);
                    frame.eye.cross(d).length()
                })
                .collect();
            let (lo, hi) = bs.iter().fold((f32::MAX, 0.0f32), |(a, b), &v| (a.min(v), b.max(v)));
            if hi < 0.9 * r / ior {
                Some(true)
            } else if lo > 1.02 * r / ior {
                Some(false)
            } else {
                None
            }
        })
        .collect()
}

/// Checks `img` of [`camera_inside_glass_tir`] against its closed form:
/// leaving pixels `ior² · c` to 1e-5, trapped ones exactly 0; both kinds
/// must be numerous (at least a quarter of the image each).
pub fn check_tir_image(what: &str, s: &Scene, img: &kdray::image::Image) {
    let Bsdf::Glass { ior, .. } = s.materials[0].bsdf else {
        panic!("not the TIR scene")
    };
    let expect = ior * ior * s.settings.background;
    let classes = tir_pixel_classes(s);
    let (mut out, mut trapped) = (0, 0);
    for (p, class) in img.pixels.iter().zip(&classes) {
        match class {
            Some(true) => {
                out += 1;
                let e = ((*p - expect) / expect).abs().max_element();
                assert!(e < 1e-5, "{what}: a leaving pixel is {p}, not n²c = {expect}");
            }
            Some(false) => {
                trapped += 1;
                assert!(
                    *p == Vec3::ZERO,
                    "{what}: a trapped pixel is {p}, not 0 (light leaked through TIR)"
                );
            }
            None => {}
        }
    }
    let n = classes.len();
    eprintln!("{what}: {out} leaving pixels n²c, {trapped} trapped pixels 0, of {n}");
    assert!(
        out >= n / 4 && trapped >= n / 4,
        "{what}: {out} leaving, {trapped} trapped of {n}"
    );
}
