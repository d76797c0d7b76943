//! Behaviours that had no test against an independent truth (issue 35),
//! each against a closed form computed here from its definition (not from
//! the code's formula), on the CPU and, where the GPU has a twin, on the
//! GPU:
//!
//! - next events of an emissive sphere: a floor lit by a sphere emitter,
//!   pixel by pixel against `E = π L (R/d)² cos θ`;
//! - point lights under the path integrator: a point light at the centre
//!   of a closed diffuse sphere, every pixel `a I / (π R² (1 − a))`;
//! - strategy agreement on a smooth-shaded (coarse) mesh;
//! - an area light seen from behind (what the code does today, through
//!   [`area_light_back`], the one place to update if that changes);
//! - the environment map's density per texel against the map's luminance.
//!
//! Error bars from replicas (`support::stats`); each statistical test's doc
//! states its power, which the test computes, prints and asserts.

mod support;
use support::common::{add_quad, add_sphere, camera, scene, set_emission};
use support::path_scenes::path_settings;
use support::stats::{PixelStats, Run, cpu_replicas, detectable, gpu_replicas, pilot_weights, strategies_agree};

use glam::DVec3;
use kdray::cpu::Strategy;
use kdray::image::Image;
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene};
use kdray::scene::{AreaLight, Bsdf, EnvironmentMap, Integrator, Light, Scene, Triangle};

const K: u32 = 8;
const Z: f64 = 4.0;

/// A closed form per pixel (`f`; `None`: not tested) against a render's
/// statistics (`x` and its variance `u` from replicas): the bias statistic
/// `T = Σ (x − f)/f / √(Σ (u + v)/f²)` (every pixel's relative error
/// weighted alike; `v` the variance of `f` where it is itself an estimate,
/// else 0), ≈ N(0, 1) when the render's expectation is `f`, must stay below
/// 4, and the test must detect a uniform relative bias of `max_detectable`
/// with 99 % probability: `(4 + 2.326) · √(Σ (u + v)/f²) / n`. (Weights
/// from the known `f` alone: no pilot render whose noise could weigh a
/// pixel by luck.) Returns `(T, detectable)`.
fn against_closed_form(
    what: &str,
    s: &PixelStats,
    truth: &[Option<DVec3>],
    truth_var: Option<&[DVec3]>,
    max_detectable: f64,
) -> (f64, f64) {
    let (mut num, mut den, mut n) = (0.0, 0.0, 0usize);
    for i in 0..truth.len() {
        let Some(f) = truth[i] else { continue };
        for c in 0..3 {
            if f[c] <= 0.0 {
                continue;
            }
            let v = truth_var.map_or(0.0, |tv| tv[i][c]);
            num += (s.mean[i][c] - f[c]) / f[c];
            den += (s.var[i][c] + v) / (f[c] * f[c]);
            n += 1;
        }
    }
    let t = num / den.sqrt();
    let det = detectable(Z, den.sqrt()) / n as f64;
    eprintln!(
        "{what}: T = {t:.2} (|T| < {Z}); detects a uniform bias of {:.2} % with 99 % probability",
        100.0 * det
    );
    assert!(t.abs() < Z, "{what}: biased against the closed form: T = {t:.2}");
    assert!(
        det <= max_detectable,
        "{what}: too few samples: detects {:.2} %",
        100.0 * det
    );
    (t, det)
}

/// `scene` on the CPU with `strategy`, as [`K`] replicas.
fn cpu(scene: &Scene, strategy: Strategy) -> PixelStats {
    cpu_replicas(&PreparedScene::new(scene.clone(), AccelKind::Kd), K, strategy)
}

/// `scene` on the GPU, as [`K`] replicas.
fn gpu(scene: &Scene) -> PixelStats {
    gpu_replicas(
        &support::context(),
        &PreparedScene::new(scene.clone(), AccelKind::Kd),
        K,
    )
}

// ---------------------------------------------------------------------------
// Next events of an emissive sphere

const SPHERE_C: Vec3 = Vec3::new(0.0, 0.8, 0.0);
const SPHERE_R: f32 = 0.3;
const SPHERE_LE: Vec3 = Vec3::new(2.0, 3.0, 4.0);
const FLOOR_A: Vec3 = Vec3::new(0.7, 0.6, 0.5);

/// A diffuse floor (albedo [`FLOOR_A`]) under an emissive sphere (black,
/// radiance [`SPHERE_LE`]), direct light only (`max_depth = 1`), seen from
/// above at an angle.
fn sphere_over_floor(spp: u32) -> Scene {
    let mut s = scene(
        camera(Vec3::new(0.0, 2.2, 2.4), Vec3::new(0.0, 0.0, 0.0), Vec3::Y, 50.0),
        path_settings(32, 24, spp, 1, Vec3::ZERO),
        vec![Bsdf::Diffuse { albedo: FLOOR_A }, Bsdf::Diffuse { albedo: Vec3::ZERO }],
    );
    set_emission(&mut s, &[Vec3::ZERO, SPHERE_LE]);
    add_quad(
        &mut s,
        Vec3::new(-3.0, 0.0, 3.0),
        Vec3::new(6.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -6.0),
        0,
    );
    add_sphere(&mut s, SPHERE_C, SPHERE_R, 1);
    s
}

/// The closed form of [`sphere_over_floor`] per pixel: a uniform spherical
/// emitter wholly above a point's horizon irradiates it as a point source
/// of intensity `π R² L` at its centre, `E = π L (R/d)² cos θ` (`d` the
/// distance to the centre, `θ` from the normal), so a diffuse floor point
/// reflects `a/π · E = a L R² cos θ / d²`. Averaged over the pixel (the box
/// filter) by 8 × 8 sub-samples through the camera; `None` for pixels any
/// of whose sub-samples miss the floor or come within 10 % of the
/// sphere's radius (a pixel that sees a sliver of the emitter between
/// sub-samples would be a rare bright sample, not the closed form).
fn sphere_floor_truth(s: &Scene) -> Vec<Option<DVec3>> {
    let (w, h) = (s.settings.width, s.settings.height);
    let frame = s.camera.frame(w, h);
    let eye = frame.eye.as_dvec3();
    let c = SPHERE_C.as_dvec3();
    let r = SPHERE_R as f64;
    (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| {
            let mut sum = DVec3::ZERO;
            for k in 0..64 {
                let d = frame
                    .direction(
                        x as f32 + ((k % 8) as f32 + 0.5) / 8.0,
                        y as f32 + ((k / 8) as f32 + 0.5) / 8.0,
                        w,
                        h,
                    )
                    .as_dvec3();
                // The sphere in front of the floor along this ray?
                let oc = eye - c;
                let b = oc.dot(d);
                let margin = 1.1 * r;
                if b * b - (oc.length_squared() - margin * margin) > 0.0 && -b > 0.0 {
                    return None;
                }
                if d.y >= 0.0 {
                    return None;
                }
                let p = eye + d * (-eye.y / d.y);
                if p.x.abs() > 2.9 || p.z.abs() > 2.9 {
                    return None;
                }
                let to = c - p;
                let dist2 = to.length_squared();
                let cos = to.y / dist2.sqrt();
                sum += FLOOR_A.as_dvec3() * SPHERE_LE.as_dvec3() * (r * r * cos / dist2);
            }
            Some(sum / 64.0)
        })
        .collect()
}

/// Next events of an emissive sphere against the closed form, per pixel
/// ([`sphere_floor_truth`]), on the CPU by next events alone and by MIS,
/// and on the GPU. Power: a uniform bias of 0.8 % fails with 99 % probability
/// on the CPU (1,024 samples a pixel; next events alone and MIS alike;
/// asserted ≤ 1 %), 1.5 % on the GPU (256 samples; asserted ≤ 2 %). Kdray
/// samples the sphere uniformly by area (half of its points face away:
/// one sample's relative variance is about 2 near the sphere) and Mitsuba
/// by solid angle: this closed form is the truth for both.
#[test]
fn emissive_sphere_next_events_match_the_closed_form() {
    let s = sphere_over_floor(1024);
    let truth = sphere_floor_truth(&s);
    let tested = truth.iter().filter(|t| t.is_some()).count();
    assert!(tested > truth.len() / 2, "only {tested} floor pixels");
    for strategy in [Strategy::LightOnly, Strategy::Mis] {
        against_closed_form(
            &format!("sphere NEE, CPU {strategy:?}"),
            &cpu(&s, strategy),
            &truth,
            None,
            0.01,
        );
    }
    against_closed_form("sphere NEE, GPU", &gpu(&sphere_over_floor(256)), &truth, None, 0.02);
}

// ---------------------------------------------------------------------------
// A point light inside a diffuse sphere

/// The camera inside a closed diffuse sphere (radius `R`, albedo `a`) with a
/// point light of intensity `I` at its centre, path traced to 200 vertices.
fn point_light_in_sphere(a: f32, spp: u32) -> Scene {
    let mut s = scene(
        camera(Vec3::new(0.2, -0.3, 0.4), Vec3::new(-1.0, 0.2, -0.5), Vec3::Y, 70.0),
        path_settings(24, 18, spp, 200, Vec3::ZERO),
        vec![Bsdf::Diffuse { albedo: Vec3::splat(a) }],
    );
    add_sphere(&mut s, Vec3::ZERO, 1.5, 0);
    s.lights = vec![Light::Point {
        position: Vec3::ZERO,
        intensity: Vec3::new(2.0, 3.0, 4.0),
    }];
    s
}

/// A point light at the centre of a closed diffuse sphere: every wall point
/// receives `E₀ = I / R²` directly, and since every point of a sphere's
/// inside sees all of it (form factor 1, whatever the distance), the
/// radiosity is uniform, `B = a (E₀ + B)`: the camera sees
/// `L = a I / (π R² (1 − a))` in every direction (the light itself, a
/// point, is never seen). Tests next events of a point light (its delta
/// density: its selection probability alone) at every vertex of long
/// paths. Per channel, against the image mean: power, a bias of 0.75 %
/// fails with 99 % probability on the CPU, 1.1 % on the GPU (computed and
/// asserted ≤ 1 % and ≤ 2 %).
#[test]
fn point_light_in_a_diffuse_sphere_matches_the_closed_form() {
    let a = 0.5f32;
    let expect = |c: f32| (a * c / (std::f32::consts::PI * 1.5 * 1.5 * (1.0 - a))) as f64;
    for (backend, spp, max_det) in [("cpu", 64u32, 0.01), ("gpu", 32, 0.02)] {
        let s = point_light_in_sphere(a, spp);
        let st = if backend == "cpu" {
            cpu(&s, Strategy::Mis)
        } else {
            gpu(&s)
        };
        let (m, e) = st.image_mean();
        for (c, i) in [2.0f32, 3.0, 4.0].into_iter().enumerate() {
            let want = expect(i);
            let det = detectable(Z, e[c]) / want;
            eprintln!(
                "{backend}: channel {c}: {:.5} ± {:.5}, expected {want:.5} (z = {:.2}); detects {:.2} %",
                m[c],
                e[c],
                (m[c] - want) / e[c],
                100.0 * det
            );
            assert!(
                (m[c] - want).abs() < Z * e[c],
                "{backend} channel {c}: {} ± {}, expected {want}",
                m[c],
                e[c]
            );
            assert!(det <= max_det, "{backend}: too noisy: detects {:.2} %", 100.0 * det);
        }
    }
}

// ---------------------------------------------------------------------------
// Strategies on a smooth-shaded mesh

/// A coarse UV sphere (`seg` × `seg/2` quads) with interpolated vertex
/// normals: at the terminator the shading normal and the geometric one
/// differ by up to half a facet (22.5° for 8 segments), where next events
/// and BSDF sampling must still agree (both accept only directions above
/// the geometric surface too).
fn smooth_sphere(s: &mut Scene, center: Vec3, r: f32, seg: u32, material: u32) {
    let at = |i: u32, j: u32| {
        let (th, ph) = (
            std::f32::consts::PI * j as f32 / (seg / 2) as f32,
            2.0 * std::f32::consts::PI * i as f32 / seg as f32,
        );
        Vec3::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin())
    };
    for j in 0..seg / 2 {
        for i in 0..seg {
            let q = [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)];
            for tri in [[q[0], q[2], q[1]], [q[0], q[3], q[2]]] {
                let v = tri.map(|n| center + n * r);
                if (v[1] - v[0]).cross(v[2] - v[0]).length() < 1e-7 {
                    continue; // a pole's degenerate half
                }
                s.triangles.push(Triangle {
                    v,
                    normals: Some(tri),
                    uv: None,
                    tangents: None,
                    material,
                });
            }
        }
    }
}

fn smooth_scene(spp: u32, seed: u32) -> Scene {
    let mut s = scene(
        camera(Vec3::new(0.0, 1.0, 3.0), Vec3::new(0.0, 0.5, 0.0), Vec3::Y, 40.0),
        path_settings(32, 24, spp, 1, Vec3::new(0.2, 0.25, 0.3)),
        vec![
            Bsdf::Diffuse {
                albedo: Vec3::splat(0.6),
            },
            Bsdf::Glossy {
                albedo: Vec3::new(0.5, 0.3, 0.2),
                specular: Vec3::splat(0.3),
                exponent: 10.0,
            },
        ],
    );
    s.settings.seed = seed;
    add_quad(
        &mut s,
        Vec3::new(-3.0, 0.0, 3.0),
        Vec3::new(6.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -6.0),
        0,
    );
    smooth_sphere(&mut s, Vec3::new(0.0, 0.6, 0.0), 0.6, 8, 1);
    // A large light to the side: the sphere's terminator runs across the view.
    s.lights = vec![Light::Area(AreaLight {
        corner: Vec3::new(2.0, 0.2, -1.0),
        edge_u: Vec3::new(0.0, 0.0, 2.0),
        edge_v: Vec3::new(0.0, 2.0, 0.0),
        radiance: Vec3::splat(3.0),
    })];
    s
}

/// Next events, BSDF sampling and MIS agree pixel by pixel on a
/// smooth-shaded coarse sphere (8 segments) lit from the side and by a
/// dim sky, direct light (`support::stats::strategies_agree`, green
/// channel). Power: a uniform difference of 1.1 % between two strategies
/// fails with 99 % probability (the worst pair, next events against BSDF
/// sampling; asserted ≤ 3 %, the figure moving with the pilot renders'
/// weights: 3.3 % was seen at half the samples).
#[test]
fn strategies_agree_on_a_smooth_shaded_mesh() {
    let sphere = smooth_scene(1, 0);
    assert!(
        sphere
            .triangles
            .iter()
            .filter(|t| t.material == 1)
            .all(|t| t.normals.is_some())
    );
    let strategies = [Strategy::Mis, Strategy::LightOnly, Strategy::BsdfOnly];
    let spp = |s: Strategy| if s == Strategy::BsdfOnly { 1024 } else { 512 };
    let run = |s: Strategy, n: u32, seed: u32| Run {
        stats: cpu(&smooth_scene(n, seed), s),
        spp: n,
    };
    let mains: Vec<Run> = strategies.iter().map(|&s| run(s, spp(s), 0)).collect();
    let pilots: Vec<Run> = strategies.iter().map(|&s| run(s, spp(s) / 4, 1)).collect();
    strategies_agree(&strategies, &mains, &pilot_weights(&pilots, &mains, 1), 1, 0.03);
}

// ---------------------------------------------------------------------------
// An area light seen from behind

/// What Whitted does with an area light's back (the path integrator's is
/// `tests/near_emitters.rs`'s: black, and opaque to every ray): a camera or
/// reflected ray that meets it sees black (`opaque`: it shows neither its
/// radiance nor what lies behind it), and Whitted's shadow rays pass it
/// (`blocks` false: its lights block no light, only geometry does;
/// the Whitted `shadow` in `src/cpu/mod.rs`). The one place to update if that changes.
fn area_light_back() -> (bool, bool) {
    let (opaque, blocks) = (true, false);
    (opaque, blocks)
}

/// A diffuse wall (z = 2, facing the camera at z = −3) and a 1 × 1 area
/// light of radiance 5 at z = 0 between them, its back towards the camera
/// (`with_light: false` leaves it out). `front_to_wall: true`: the light faces
/// the wall (+z) and a point light beside the wall (z = 1.2) lights it too,
/// so the camera looks through the light's back at a wall the light's
/// front lights. `false`: the light faces the camera (−z), its back
/// towards the wall, and the point light stands far to the side on the
/// camera's side (x = 2.5, z = −2.5), so its shadow rays from the wall
/// cross the light's back and the "shadow" the back would cast falls
/// beside the light's silhouette.
fn light_from_behind(front_to_wall: bool, with_light: bool, integrator: Integrator, spp: u32) -> Scene {
    let mut st = path_settings(24, 16, spp, 1, Vec3::ZERO);
    st.integrator = integrator;
    let mut s = scene(
        camera(Vec3::new(0.0, 0.0, -3.0), Vec3::new(0.0, 0.0, 0.0), Vec3::Y, 45.0),
        st,
        vec![Bsdf::Diffuse {
            albedo: Vec3::splat(0.7),
        }],
    );
    add_quad(
        &mut s,
        Vec3::new(-3.0, -2.0, 2.0),
        Vec3::new(0.0, 4.0, 0.0),
        Vec3::new(6.0, 0.0, 0.0),
        0,
    );
    s.lights.push(Light::Point {
        position: if front_to_wall {
            Vec3::new(0.5, 0.8, 1.2)
        } else {
            Vec3::new(2.5, 0.0, -2.5)
        },
        intensity: Vec3::splat(4.0),
    });
    if with_light {
        // edge_u × edge_v is the light's normal: +z (towards the wall) or −z.
        let (edge_u, edge_v) = if front_to_wall {
            (Vec3::X, Vec3::Y)
        } else {
            (Vec3::Y, Vec3::X)
        };
        s.lights.push(Light::Area(AreaLight {
            corner: Vec3::new(-0.5, -0.5, 0.0),
            edge_u,
            edge_v,
            radiance: Vec3::splat(5.0),
        }));
    }
    s
}

/// An area light seen from behind by the Whitted integrator, as
/// [`area_light_back`] says, in the two scenes of [`light_from_behind`], on
/// both backends (the path integrator's back is `tests/near_emitters.rs`'s,
/// against a closed form):
/// - looking at its back (`front_to_wall`): the centre pixels, inside its
///   silhouette, are exactly black (`opaque`), not the light's radiance 5
///   nor the wall behind it (which the light's front and the point light
///   light: nonzero without the light);
/// - its back between the wall and a point light (`!front_to_wall`): every
///   wall pixel outside its silhouette is bit for bit the image without the
///   light (its back shadows nothing: `blocks` false).
#[test]
fn an_area_light_from_behind() {
    let (opaque, blocks) = area_light_back();
    let ctx = support::context();
    let whitted = |front_to_wall: bool, with_light: bool, backend: &str| {
        let p = PreparedScene::new(
            light_from_behind(front_to_wall, with_light, Integrator::Whitted, 1),
            AccelKind::Kd,
        );
        let st = p.scene.settings.clone();
        if backend == "cpu" {
            kdray::cpu::render(&p, &st, None).unwrap().image
        } else {
            let mut g = kdray::gpu::GpuRenderer::new(&ctx, &p).unwrap_or_else(|e| panic!("{e:#}"));
            g.render(&st, &|_, _| {}).unwrap_or_else(|e| panic!("{e:#}")).image
        }
    };
    let (w, h) = (24usize, 16usize);
    // The light spans pixels 8..16 × 4..12 (1 wide at distance 3, 45° fov):
    // the centre 4 × 4 are surely inside, and a margin of 2 outside.
    let inside = |i: usize| (10..14).contains(&(i % w)) && (6..10).contains(&(i / w));
    let outside = |i: usize| !(6..18).contains(&(i % w)) || !(2..14).contains(&(i / w));
    for backend in ["cpu", "gpu"] {
        let (with, without) = (whitted(true, true, backend), whitted(true, false, backend));
        for i in (0..w * h).filter(|&i| inside(i)) {
            let (a, b) = (with.pixels[i], without.pixels[i]);
            assert!(b.x > 0.0, "{backend}: the wall behind the light is lit ({b})");
            if opaque {
                assert_eq!(a, Vec3::ZERO, "{backend}: the light's back should be black");
            } else {
                assert!(
                    a.x >= b.x && a.x < 5.0,
                    "{backend}: {a} through the light's back vs {b} without it"
                );
            }
        }
        let (with, without) = (whitted(false, true, backend), whitted(false, false, backend));
        let mut differ = 0;
        for i in (0..w * h).filter(|&i| outside(i)) {
            differ += (with.pixels[i] != without.pixels[i]) as usize;
        }
        if blocks {
            assert!(differ > 0, "{backend}: the light's back should shadow the wall");
        } else {
            assert_eq!(differ, 0, "{backend}: the light's back shadowed {differ} wall pixels");
        }
    }
}

// ---------------------------------------------------------------------------
// The environment map's density per texel

/// The environment map's next-event density against the map's luminance,
/// texel by texel: the probability of a texel is its channel mean times
/// the `sin θ` of its row centre over the sum of those (the density the
/// map is meant to have, written here from that definition), so the
/// integral of `pdf(d)` over the texel (4 × 4 quadrature in `cos θ` and
/// `φ`: the density is `∝ 1/sin θ` inside a texel, so `pdf · sin θ` is
/// constant and the quadrature exact) must be that probability to 1e-4
/// relative, for every texel of a rotated 12 × 6 map with a bright texel,
/// a black one and a black row; and 200,000 samples, histogrammed per
/// texel, pass a χ² test against the same probabilities (p > 1e-4).
#[test]
fn environment_pdf_per_texel_is_the_luminance() {
    let (w, h) = (12u32, 6u32);
    let texels: Vec<Vec3> = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            match (x, y) {
                (7, 2) => Vec3::new(30.0, 20.0, 10.0),
                (3, 4) => Vec3::ZERO,
                (_, 1) => Vec3::ZERO,
                _ => Vec3::new(0.2 + 0.05 * x as f32, 0.3, 0.1 + 0.1 * y as f32),
            }
        })
        .collect();
    let rotate = 40.0f32;
    let map = EnvironmentMap::from_texels("t".into(), w, h, texels.clone(), rotate).unwrap();
    // The intended probabilities, from the definition.
    let weight: Vec<f64> = (0..(w * h) as usize)
        .map(|i| {
            let y = i / w as usize;
            let t = texels[i];
            (t.x as f64 + t.y as f64 + t.z as f64) / 3.0 * ((y as f64 + 0.5) / h as f64 * std::f64::consts::PI).sin()
        })
        .collect();
    let total: f64 = weight.iter().sum();
    let prob: Vec<f64> = weight.iter().map(|x| x / total).collect();
    // The map's frame → world: turned by +rotate about +Y (the map's doc).
    let (c, s) = (rotate.to_radians().cos() as f64, rotate.to_radians().sin() as f64);
    let world = |u: f64, v: f64| {
        let (th, ph) = (v * std::f64::consts::PI, (u - 0.5) * 2.0 * std::f64::consts::PI);
        let m = DVec3::new(th.sin() * ph.sin(), th.cos(), -th.sin() * ph.cos());
        DVec3::new(m.x * c + m.z * s, m.y, -m.x * s + m.z * c)
    };
    for (i, &p) in prob.iter().enumerate() {
        let (x, y) = ((i as u32 % w) as f64, (i as u32 / w) as f64);
        // ∫ pdf dω over the texel: 4 × 4 points inside it, each weighted by
        // its cell's solid angle (dφ · d(cos θ)) and its pdf · sin θ / sin θ.
        let mut integral = 0.0;
        for k in 0..16 {
            let (fu, fv) = ((k % 4) as f64 + 0.5, (k / 4) as f64 + 0.5);
            let (u0, u1) = ((x + (fu - 0.5) / 4.0) / w as f64, (x + (fu + 0.5) / 4.0) / w as f64);
            let (v0, v1) = ((y + (fv - 0.5) / 4.0) / h as f64, (y + (fv + 0.5) / 4.0) / h as f64);
            let (um, vm) = (0.5 * (u0 + u1), 0.5 * (v0 + v1));
            let d = world(um, vm);
            let solid = (u1 - u0)
                * 2.0
                * std::f64::consts::PI
                * ((v0 * std::f64::consts::PI).cos() - (v1 * std::f64::consts::PI).cos());
            // pdf ∝ 1/sin θ inside the texel: exact with the cell's mean
            // 1/sin θ, which is (Δ cos θ / Δθ) / sin θ_mid · ... ; evaluate
            // pdf · sin θ at the centre and divide by the cell's mean sin θ.
            let sin_mid = (vm * std::f64::consts::PI).sin();
            let mean_sin = ((v0 * std::f64::consts::PI).cos() - (v1 * std::f64::consts::PI).cos())
                / ((v1 - v0) * std::f64::consts::PI);
            integral += map.pdf(d.as_vec3()) as f64 * sin_mid / mean_sin * solid;
        }
        assert!(
            (integral - p).abs() <= 1e-4 * p.max(1e-3),
            "texel ({x}, {y}): ∫ pdf dω = {integral}, luminance says {p}"
        );
    }
    // χ² of sampled texels against the same probabilities.
    let n = 200_000u32;
    let mut counts = vec![0u32; (w * h) as usize];
    let to_texel = |d: Vec3| {
        // World → map frame (−rotate), then the map's (u, v).
        let d = d.as_dvec3();
        let m = DVec3::new(d.x * c - d.z * s, d.y, d.x * s + d.z * c);
        let u = 0.5 + m.x.atan2(-m.z) / (2.0 * std::f64::consts::PI);
        let v = m.y.clamp(-1.0, 1.0).acos() / std::f64::consts::PI;
        let (x, y) = (((u * w as f64) as u32).min(w - 1), ((v * h as f64) as u32).min(h - 1));
        (y * w + x) as usize
    };
    for k in 0..n {
        let (u1, u2) = (
            kdray::rng::to_unit_float(kdray::rng::hash4(k, 0, 0, 7)),
            kdray::rng::to_unit_float(kdray::rng::hash4(k, 0, 1, 7)),
        );
        let (d, _, pdf) = map.sample(u1, u2).expect("a sample");
        assert!(pdf > 0.0);
        counts[to_texel(d)] += 1;
    }
    let (mut chi2, mut dof) = (0.0f64, 0usize);
    for (i, &p) in prob.iter().enumerate() {
        let e = p * n as f64;
        if p == 0.0 {
            assert_eq!(counts[i], 0, "texel {i} has probability 0 but was sampled");
            continue;
        }
        chi2 += (counts[i] as f64 - e).powi(2) / e;
        dof += 1;
    }
    let dof = dof - 1;
    // Wilson–Hilferty: χ²/dof is about normal with mean 1 − 2/(9 dof) and
    // variance 2/(9 dof); z > 3.72 has p < 1e-4.
    let z = ((chi2 / dof as f64).cbrt() - (1.0 - 2.0 / (9.0 * dof as f64))) / (2.0 / (9.0 * dof as f64)).sqrt();
    eprintln!("environment samples: χ² = {chi2:.1} on {dof} degrees of freedom (z = {z:.2})");
    assert!(
        z < 3.72,
        "sampled texels do not follow the luminance: χ² = {chi2:.1} on {dof}"
    );
}

#[allow(dead_code)]
fn unused(_: Image) {}
