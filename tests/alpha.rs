//! Alpha-tested surfaces (issue 31): glTF's `MASK` with `alphaCutoff` and
//! `BLEND` as stochastic transparency (`kdray::scene::Alpha`), on both
//! backends. Closed forms:
//! - camera rays: an alpha checker on a plane in front of a constant
//!   background leaves exactly its open fraction of the background visible;
//! - shadow rays: the same plane between a large area light and a floor
//!   lets exactly that fraction of the floor's irradiance through;
//! - `BLEND` with a constant alpha `a`: background weight and shadow
//!   transmittance `1 − a`;
//!
//! and GPU == CPU on the masked and blended scenes, and the feature flag.
//!
//! The open fraction of a 0/1 checker under bilinear filtering: on the cell
//! between four texel centres (two opaque on a diagonal) the alpha is
//! `½ + 2XY` (X, Y ∈ [−½, ½] from the cell's centre), so at cutoff `c` the
//! opaque part is `XY ≥ k`, `k = (c − ½)/2`, of area `½ − 2k − 2k·ln(1/(4k))`
//! for k > 0 (and one minus that area at −k for k < 0): at c = ½ exactly
//! half; at c = ¾ 0.0767 is opaque, at c = ¼ 0.9233. A view or floor
//! region spanning whole periods of the texture, parallel to the image
//! plane (so image area is texture area), averages to exactly that.

mod support;

use kdray::gpu::FeatureSet;
use kdray::image::Image;
use kdray::math::{Vec2, Vec3};
use kdray::render::{AccelKind, PreparedScene};
use kdray::scene::{Alpha, AreaLight, Bsdf, Integrator, Light, Scene, Texture, Triangle, Wrap};
use support::common::{add_quad, camera, scene, settings};
use support::gpu_scenes::{agree, cpu_image as cpu, gpu_image as gpu};
use support::path_scenes::path_settings;

/// The checker's opaque fraction at cutoff `c` (module notes).
fn checker_opaque(c: f64) -> f64 {
    let area = |k: f64| 0.5 - 2.0 * k - 2.0 * k * (1.0 / (4.0 * k)).ln();
    let k = (c - 0.5) / 2.0;
    if k == 0.0 {
        0.5
    } else if k > 0.0 {
        area(k)
    } else {
        1.0 - area(-k)
    }
}

/// A 2 × 2 alpha checker (opaque top-left and bottom-right), white.
fn checker() -> Texture {
    Texture {
        name: "alpha checker".into(),
        width: 2,
        height: 2,
        wrap: [Wrap::Repeat; 2],
        texels: vec![[65535; 3]; 4],
        alpha: vec![65535, 0, 0, 65535],
    }
}

/// Adds the square `|x|, |y| ≤ half` in the plane `origin + x·ex + y·ey`,
/// textured with coordinates `(x, y) · scale` (0 at `origin`), on material
/// `m`, facing `ex × ey`.
fn add_textured_square(s: &mut Scene, origin: Vec3, ex: Vec3, ey: Vec3, half: f32, scale: f32, m: u32) {
    let p = |x: f32, y: f32| (origin + ex * x + ey * y, Vec2::new(x, y) * scale);
    let c = [p(-half, -half), p(half, -half), p(half, half), p(-half, half)];
    for [a, b, d] in [[0, 1, 2], [0, 2, 3]] {
        s.triangles.push(Triangle {
            v: [c[a].0, c[b].0, c[d].0],
            normals: None,
            uv: Some([c[a].1, c[b].1, c[d].1]),
            tangents: None,
            material: m,
        });
    }
}

/// tan(30°): the half-size of the view of a 60° camera at distance 1.
const TAN30: f32 = 0.577_350_3;

/// The camera case: a black plane at z = 0 filling a 60° view from z = 1
/// (visible |x|, |y| ≤ tan 30°, the plane ±2), in front of a white
/// background (Whitted, no lights: the plane is exactly 0, the background
/// exactly 1). Its texture coordinates put 4 checker periods across the
/// view.
fn camera_scene(alpha: Alpha, textured: bool, w: u32, spp: u32) -> Scene {
    let mut st = settings(w, w, spp);
    st.background = Vec3::ONE;
    st.max_depth = 1;
    let mut s = scene(
        camera(Vec3::new(0.0, 0.0, 1.0), Vec3::ZERO, Vec3::Y, 60.0),
        st,
        vec![Bsdf::Diffuse { albedo: Vec3::ZERO }],
    );
    add_textured_square(&mut s, Vec3::ZERO, Vec3::X, Vec3::Y, 2.0, 2.0 / TAN30, 0);
    if textured {
        s.textures.push(checker());
        s.materials[0].texture = Some(0);
    }
    s.materials[0].maps.alpha = alpha;
    s
}

/// Floor irradiance case: a diffuse floor (albedo ½) at y = 0, a black
/// alpha-tested plane at y = 0.1 and an area light of radiance 1, 4 × 4,
/// at y = 0.2 facing down; the camera at y = 0.05 between them looking
/// down with a 60° view (so its rays meet only the floor: |x|, |z| ≤
/// 0.05 tan 30°), 4 checker periods across the view. Every ray from the
/// view's floor to the light crosses the plane within 1.03 of the centre
/// (the plane is ±2): the plane is, for each direction, a translate of one
/// infinite pattern over the floor region, so averaged over whole periods
/// of the region the light through it is the open fraction exactly.
/// Path integrator, `max_depth` 2: next events towards the light (shadow
/// rays) and BSDF rays that find it, MIS-weighted.
fn shadow_scene(alpha: Alpha, textured: bool, w: u32, spp: u32) -> Scene {
    let st = path_settings(w, w, spp, 2, Vec3::ZERO);
    let mut s = scene(
        camera(Vec3::new(0.0, 0.05, 0.0), Vec3::ZERO, Vec3::Z, 60.0),
        st,
        vec![
            Bsdf::Diffuse {
                albedo: Vec3::splat(0.5),
            },
            Bsdf::Diffuse { albedo: Vec3::ZERO },
        ],
    );
    add_quad(
        &mut s,
        Vec3::new(-3.0, 0.0, 3.0),
        Vec3::new(6.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -6.0),
        0,
    );
    let half_view = 0.05 * TAN30;
    add_textured_square(
        &mut s,
        Vec3::new(0.0, 0.1, 0.0),
        Vec3::X,
        Vec3::Z,
        2.0,
        2.0 / half_view,
        1,
    );
    if textured {
        s.textures.push(checker());
        s.materials[1].texture = Some(0);
    }
    s.materials[1].maps.alpha = alpha;
    s.lights.push(Light::Area(AreaLight {
        corner: Vec3::new(-2.0, 0.2, -2.0),
        edge_u: Vec3::new(4.0, 0.0, 0.0),
        edge_v: Vec3::new(0.0, 0.0, 4.0),
        radiance: Vec3::ONE,
    }));
    s
}

/// The floor radiance under a uniform square emitter of radiance 1,
/// `2·half` wide, `height` above the floor's view: albedo/π · E with E = π
/// L F, F the form factor (four corner rectangles `half × half` of the
/// parallel-rectangle formula, X = Y = half/height): ½ · F. It varies
/// across the view's floor by < 1e-4 relative (the view is ±0.029 across
/// an emitter ±2 wide).
fn floor_under(half: f64, height: f64) -> f64 {
    let (x, y) = (half / height, half / height);
    let corner = (x / (1.0 + x * x).sqrt() * (y / (1.0 + x * x).sqrt()).atan()
        + y / (1.0 + y * y).sqrt() * (x / (1.0 + y * y).sqrt()).atan())
        / (2.0 * std::f64::consts::PI);
    0.5 * 4.0 * corner
}

/// [`shadow_scene`]'s floor without the plane: the 4 × 4 light 0.2 above.
fn unmasked_floor() -> f64 {
    floor_under(2.0, 0.2)
}

/// [`shadow_scene`] without the area light, the alpha-tested plane itself
/// emitting radiance 1 downwards: the floor sees the emitter's kept part.
fn emitter_scene(alpha: Alpha, textured: bool, w: u32, spp: u32) -> Scene {
    let mut s = shadow_scene(alpha, textured, w, spp);
    s.lights.clear();
    s.materials[1].emission = Vec3::ONE;
    s
}

/// [`add_textured_square`] as an `n × n` grid of squares (`2n²`
/// triangles, the same texture coordinates, which are linear in the
/// position): enough primitives that the k-d builder separates the planes
/// of [`behind_camera_scene`] and [`behind_shadow_scene`] into different
/// leaves.
#[allow(clippy::too_many_arguments)]
fn add_textured_grid(s: &mut Scene, origin: Vec3, ex: Vec3, ey: Vec3, half: f32, scale: f32, m: u32, n: u32) {
    let cell = 2.0 * half / n as f32;
    for j in 0..n {
        for i in 0..n {
            let x = -half + (i as f32 + 0.5) * cell;
            let y = -half + (j as f32 + 0.5) * cell;
            let before = s.triangles.len();
            add_textured_square(s, origin + ex * x + ey * y, ex, ey, 0.5 * cell, scale, m);
            // Coordinates from `origin`, not from the cell's centre.
            for t in &mut s.triangles[before..] {
                if let Some(uv) = &mut t.uv {
                    for c in uv.iter_mut() {
                        *c += Vec2::new(x, y) * scale;
                    }
                }
            }
        }
    }
}

/// The radiance of [`behind_camera_scene`]'s backdrop.
const BACKDROP: f32 = 0.6;

/// Something behind a cut-out, camera rays: [`camera_scene`]'s checker
/// (a 16 × 16 grid, 512 triangles) in front of an opaque emissive
/// backdrop of radiance [`BACKDROP`] (albedo 0, 16 × 16 grid, ±3 at z =
/// −1, facing the camera; the view there is ±1.15) under a black
/// background, path integrator with `max_depth` 1 (the backdrop's
/// emission at the camera hit; everything has albedo 0, so nothing else
/// adds). A pixel is exactly [`BACKDROP`] where its ray passes a hole and
/// 0 on the checker: the image mean is the open fraction × [`BACKDROP`].
/// A cut-out that ended the walk as a miss would show the black background
/// instead (mean 0), where [`camera_scene`] cannot tell (its background is
/// what lies behind).
fn behind_camera_scene(alpha: Alpha, w: u32, spp: u32) -> Scene {
    let st = path_settings(w, w, spp, 1, Vec3::ZERO);
    let mut s = scene(
        camera(Vec3::new(0.0, 0.0, 1.0), Vec3::ZERO, Vec3::Y, 60.0),
        st,
        vec![
            Bsdf::Diffuse { albedo: Vec3::ZERO },
            Bsdf::Diffuse { albedo: Vec3::ZERO },
        ],
    );
    add_textured_grid(&mut s, Vec3::ZERO, Vec3::X, Vec3::Y, 2.0, 2.0 / TAN30, 0, 16);
    // The checker for MASK; BLEND's coverage is its factor alone.
    if matches!(alpha, Alpha::Mask { .. }) {
        s.textures.push(checker());
        s.materials[0].texture = Some(0);
    }
    s.materials[0].maps.alpha = alpha;
    add_textured_grid(&mut s, Vec3::new(0.0, 0.0, -1.0), Vec3::X, Vec3::Y, 3.0, 1.0, 1, 16);
    s.materials[1].emission = Vec3::splat(BACKDROP);
    s
}

/// Something behind a cut-out, shadow rays: [`shadow_scene`]'s floor,
/// camera and checker plane (MASK, a 16 × 16 grid, ±2 at y = 0.1) under
/// an opaque occluder, a black square ±10 at y = 1 (16 × 16 grid)
/// emitting radiance 1 downwards, and behind that an area light of
/// radiance 25, ±1 at y = 1.5, facing down. Every next event towards the
/// area light crosses the plane and then the occluder (a ray from the
/// view's floor to the light's corner meets y = 1 at 0.67 from the
/// centre), so the area light adds nothing; the floor sees the occluder's
/// emission through the holes (the plane, as in [`shadow_scene`], a
/// translate of one pattern for each direction: rays to the occluder's
/// edge cross it at 1.0 of its ±2): the open fraction ×
/// [`floor_under`]`(10, 1)`. A cut-out that ended the occlusion test as
/// "not occluded" adds the area light through the holes (measured: the
/// floor 1.43 instead of 0.458). The gap of 0.9 between plane and occluder
/// is where the k-d builder splits them apart (asserted by [`separated`]).
fn behind_shadow_scene(alpha: Alpha, w: u32, spp: u32) -> Scene {
    let st = path_settings(w, w, spp, 2, Vec3::ZERO);
    let mut s = scene(
        camera(Vec3::new(0.0, 0.05, 0.0), Vec3::ZERO, Vec3::Z, 60.0),
        st,
        vec![
            Bsdf::Diffuse {
                albedo: Vec3::splat(0.5),
            },
            Bsdf::Diffuse { albedo: Vec3::ZERO },
            Bsdf::Diffuse { albedo: Vec3::ZERO },
        ],
    );
    add_quad(
        &mut s,
        Vec3::new(-3.0, 0.0, 3.0),
        Vec3::new(6.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -6.0),
        0,
    );
    let half_view = 0.05 * TAN30;
    add_textured_grid(
        &mut s,
        Vec3::new(0.0, 0.1, 0.0),
        Vec3::X,
        Vec3::Z,
        2.0,
        2.0 / half_view,
        1,
        16,
    );
    s.textures.push(checker());
    s.materials[1].texture = Some(0);
    s.materials[1].maps.alpha = alpha;
    add_textured_grid(&mut s, Vec3::new(0.0, 1.0, 0.0), Vec3::X, Vec3::Z, 10.0, 1.0, 2, 16);
    s.materials[2].emission = Vec3::ONE;
    s.lights.push(Light::Area(AreaLight {
        corner: Vec3::new(-1.0, 1.5, -1.0),
        edge_u: Vec3::new(2.0, 0.0, 0.0),
        edge_v: Vec3::new(0.0, 0.0, 2.0),
        radiance: Vec3::splat(25.0),
    }));
    s
}

/// The k-d tree of `p` puts no primitive of material `a` in a leaf with one
/// of material `b` (so a walk from one to the other crosses leaves), and
/// has more than one leaf.
fn separated(p: &PreparedScene, a: u32, b: u32) {
    let tree = p.tree.as_ref().expect("a k-d tree");
    assert!(tree.stats.leaves > 1, "one leaf");
    let mut shared = 0;
    for n in tree.nodes.iter().filter(|n| n.is_leaf()) {
        let prims = &tree.prim_indices[n.prim_offset() as usize..][..n.prim_count() as usize];
        let has = |m: u32| prims.iter().any(|&i| p.scene.triangles[i as usize].material == m);
        shared += (has(a) && has(b)) as u32;
    }
    eprintln!(
        "k-d tree: {} leaves, {shared} holding materials {a} and {b}",
        tree.stats.leaves
    );
    assert_eq!(shared, 0, "materials {a} and {b} share {shared} leaves");
}

/// The image's mean green value and the standard error of that mean from
/// its pixels' spread (pixels are independent estimates).
fn mean_and_error(img: &Image) -> (f64, f64) {
    let v: Vec<f64> = img.pixels.iter().map(|p| p.y as f64).collect();
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// `got` equals `want` within 5 standard errors (a false failure 6e-7 per
/// check) plus `bias`.
fn check(name: &str, (got, se): (f64, f64), want: f64, bias: f64) {
    eprintln!("{name}: {got:.5} ± {se:.5} (expected {want:.5})");
    assert!(
        (got - want).abs() <= 5.0 * se + bias,
        "{name}: {got:.5} ± {se:.5}, expected {want:.5}"
    );
}

/// The image's mean green value over 4 replicas of the render (the
/// samples split in 4, `support::stats::cpu_replicas`) and its standard
/// error from the replicas' spread in each pixel: the sampling noise
/// alone. Where an image has a fixed pattern (a cut-out's edges crossing
/// pixels), the pixels' spread ([`mean_and_error`]) is mostly that
/// pattern, which is not an error of the mean: the pixels tile whole
/// periods of the texture, so each pixel's expectation is its own area's
/// average and the image's expectation is the closed form exactly.
fn replica_mean(s: &Scene, accel: AccelKind) -> (f64, f64) {
    let p = PreparedScene::new(s.clone(), accel);
    let (m, se) = support::stats::cpu_replicas(&p, 4, kdray::cpu::Strategy::Mis).image_mean();
    (m.y, se.y)
}

/// Camera rays through the checker: at cutoffs ½, ¾ and ¼ (and ¾ as a
/// factor 0.8 with cutoff 0.6), the background shows through exactly the
/// open fraction; 64 × 64 pixels at 16 samples. Tolerance: 5 standard
/// errors of the sampling noise ([`replica_mean`]) plus 2e-4 for where f32
/// puts the cut-out's edges (the coordinates are interpolated to ~1e-5 of
/// a texel). Measured: replica standard errors 2e-5 (½: the cells' edges
/// fall on pixel edges, nearly every pixel is exactly 0 or 1) and 4.8e-4
/// (¾, ¼), deviations from the closed form +2e-5, +5.3e-4, −7e-5; at 256
/// samples the deviations are ≤ 6e-5, the bound on any systematic part
/// that 2e-4 covers three times. The pixels' spread used before (0.0078 at
/// ½, 0.0037 at ¾ and ¼, all at 1, 16 or 256 samples alike, so fixed
/// pattern, not noise) would have let a 4 % error at ½ pass. The cutoff's
/// direction matters: the test inverted (`coverage < cutoff` kept) swaps
/// the ¾ and ¼ answers.
#[test]
fn a_masked_checker_shows_its_open_fraction_of_the_background() {
    for (factor, cutoff, c) in [(1.0, 0.5, 0.5), (1.0, 0.75, 0.75), (1.0, 0.25, 0.25), (0.8, 0.6, 0.75)] {
        let s = camera_scene(Alpha::Mask { factor, cutoff }, true, 64, 16);
        let want = 1.0 - checker_opaque(c);
        check(
            &format!("camera MASK factor {factor} cutoff {cutoff}"),
            replica_mean(&s, AccelKind::Kd),
            want,
            2e-4,
        );
    }
    // OPAQUE ignores alpha: the plane hides everything.
    let s = camera_scene(Alpha::Opaque, true, 16, 4);
    assert_eq!(mean_and_error(&cpu(&s)).0, 0.0);
}

/// BLEND with constant alpha a (no texture: the factor): the background's
/// weight is 1 − a (each camera sample passes with probability 1 − a;
/// tolerance 5 standard errors from the pixels' spread, no bias term: the
/// image has no fixed pattern, every pixel is an independent estimate of
/// 1 − a).
#[test]
fn a_blended_plane_weights_the_background_by_one_minus_alpha() {
    for a in [0.3f32, 0.8] {
        let s = camera_scene(Alpha::Blend { factor: a }, false, 64, 16);
        check(
            &format!("camera BLEND {a}"),
            mean_and_error(&cpu(&s)),
            1.0 - a as f64,
            0.0,
        );
    }
}

/// Both sides of a triangle are alpha-tested and shaded (`doubleSided` is
/// not read; `src/scene/alpha.rs`): a closed BLEND cube of alpha a (±2
/// about z = −2, outward-facing, no texture) in front of the white
/// background is crossed twice by every camera ray (the view enters its
/// front face, z = 0, at ±0.58, and leaves through a back or side face
/// seen from behind), so the background's weight is `(1 − a)²`, not a
/// back-face-culling viewer's `1 − a`: 0.49 at a = 0.3. Tolerance as in
/// the BLEND test above. Measured 0.49193 ± 0.00199; broken on purpose
/// once (`SceneQuery` skipping back-facing triangles when alpha is in
/// use) it gave 0.70102 and failed.
#[test]
fn a_closed_blended_mesh_is_crossed_twice() {
    let a = 0.3f32;
    let mut s = camera_scene(Alpha::Blend { factor: a }, false, 64, 16);
    s.triangles.clear();
    let c = Vec3::new(0.0, 0.0, -2.0);
    for (ex, ey) in [(Vec3::X, Vec3::Y), (Vec3::Y, Vec3::Z), (Vec3::Z, Vec3::X)] {
        let n = ex.cross(ey);
        add_textured_square(&mut s, c + n * 2.0, ex, ey, 2.0, 1.0, 0);
        add_textured_square(&mut s, c - n * 2.0, ey, ex, 2.0, 1.0, 0);
    }
    let want = (1.0 - a as f64).powi(2);
    check("closed BLEND cube", mean_and_error(&cpu(&s)), want, 0.0);
}

/// The floor under the masked checker gets the open fraction of the
/// light, through shadow rays and BSDF rays alike (cutoffs ½ and ¾); under
/// a blended plane of alpha 0.3, 0.7 of it. 48 × 48 pixels at 64 samples;
/// tolerance 5 standard errors (≤ 1.5 % of the value here) plus 1e-4 of
/// the unmasked value (its variation across the view) and, for the
/// checker, 1e-3 of it (edges, as above). Skipping the alpha test in shadow
/// rays only (`SceneQuery::occluded`) fails every case.
#[test]
fn shadows_through_cut_outs_let_the_open_fraction_through() {
    let e0 = unmasked_floor();
    let cases = [
        (
            "MASK ½",
            Alpha::Mask {
                factor: 1.0,
                cutoff: 0.5,
            },
            true,
            1.0 - checker_opaque(0.5),
            1e-3,
        ),
        (
            "MASK ¾",
            Alpha::Mask {
                factor: 1.0,
                cutoff: 0.75,
            },
            true,
            1.0 - checker_opaque(0.75),
            1e-3,
        ),
        ("BLEND 0.3", Alpha::Blend { factor: 0.3 }, false, 0.7, 0.0),
    ];
    // The unmasked floor first: the closed form itself.
    let open = shadow_scene(Alpha::Blend { factor: 0.0 }, false, 48, 64);
    check(
        "shadow, plane fully transparent",
        mean_and_error(&cpu(&open)),
        e0,
        1e-4 * e0,
    );
    for (name, alpha, textured, fraction, edge) in cases {
        let s = shadow_scene(alpha, textured, 48, 64);
        check(
            &format!("shadow {name}"),
            mean_and_error(&cpu(&s)),
            fraction * e0,
            (1e-4 + edge) * e0,
        );
    }
}

/// An alpha-tested emitter lights the floor with its kept part only, by
/// next events alone (they weight the sampled point's emission by the
/// alpha test: `Scene::alpha_visibility`), by BSDF rays alone (which
/// pass its cut-outs) and by MIS: MASK ¾ on the checker the opaque
/// fraction 0.0767, BLEND 0.3 the fraction 0.3, of the floor under the
/// whole emitter (form factor of the 4 × 4 plane 0.1 above). 48 × 48
/// pixels, 64 samples in 4 replicas; tolerance 5 standard errors plus
/// 2e-3 of the full value (variation across the view, edges). Dropping the
/// weight in next events fails the light-only cases.
#[test]
fn an_alpha_tested_emitter_sends_only_its_kept_part() {
    use kdray::cpu::Strategy;
    let e0 = floor_under(2.0, 0.1);
    for (name, alpha, textured, fraction) in [
        (
            "MASK ¾",
            Alpha::Mask {
                factor: 1.0,
                cutoff: 0.75,
            },
            true,
            checker_opaque(0.75),
        ),
        ("BLEND 0.3", Alpha::Blend { factor: 0.3 }, false, 0.3),
    ] {
        let p = PreparedScene::new(emitter_scene(alpha, textured, 48, 64), AccelKind::Kd);
        for strategy in [Strategy::LightOnly, Strategy::BsdfOnly, Strategy::Mis] {
            let (m, se) = support::stats::cpu_replicas(&p, 4, strategy).image_mean();
            check(
                &format!("emitter {name} {strategy:?}"),
                (m.y, se.y),
                fraction * e0,
                2e-3 * e0,
            );
        }
    }
}

/// A rejected candidate does not end the walk: through the checker's holes
/// (MASK ½ and ¾) and a BLEND 0.3 plane, camera rays find the opaque
/// backdrop behind ([`behind_camera_scene`]: mean = open fraction ×
/// [`BACKDROP`]), with the k-d tree (whose leaves separate plane and
/// backdrop, asserted) and without one. 48 × 48 pixels at 16 samples;
/// tolerance as in the camera test above (5 replica standard errors plus,
/// for the checker, 2e-4 of the backdrop for the edges; measured at ¾
/// 0.55381 ± 0.00043 for 0.55397, at ½ exactly 0.3, BLEND 0.42116 ±
/// 0.00142 for 0.42). Broken on purpose once:
/// `SceneQuery::intersect` returning a miss once a candidate is cut out
/// gave a mean of 0 (for 0.3 at MASK ½), with and without the tree.
#[test]
fn camera_rays_pass_cut_outs_to_what_lies_behind() {
    let p = PreparedScene::new(
        behind_camera_scene(
            Alpha::Mask {
                factor: 1.0,
                cutoff: 0.5,
            },
            8,
            1,
        ),
        AccelKind::Kd,
    );
    separated(&p, 0, 1);
    let b = BACKDROP as f64;
    for (name, alpha, open, edge) in [
        (
            "MASK ½",
            Alpha::Mask {
                factor: 1.0,
                cutoff: 0.5,
            },
            1.0 - checker_opaque(0.5),
            2e-4,
        ),
        (
            "MASK ¾",
            Alpha::Mask {
                factor: 1.0,
                cutoff: 0.75,
            },
            1.0 - checker_opaque(0.75),
            2e-4,
        ),
        ("BLEND 0.3", Alpha::Blend { factor: 0.3 }, 0.7, 0.0),
    ] {
        let s = behind_camera_scene(alpha, 48, 16);
        for accel in [AccelKind::Kd, AccelKind::None] {
            check(
                &format!("backdrop behind {name} ({accel:?})"),
                replica_mean(&s, accel),
                open * b,
                edge * b,
            );
        }
    }
}

/// A rejected candidate does not end the occlusion test: shadow rays
/// through the checker's holes (MASK ¾) meet the opaque occluder behind
/// them ([`behind_shadow_scene`]: the floor gets the open fraction of the
/// occluder's own emission, nothing of the area light), with the k-d tree
/// (plane and occluder in different leaves, asserted) and without one.
/// 48 × 48 pixels at 64 samples with the tree, 32 × 32 at 32 without (the
/// brute-force walk tests all 1026 triangles); tolerance as in the shadow
/// test above (5 standard errors plus 1e-4 + 1e-3 of the value; measured
/// 0.45824 ± 0.00047 with the tree, 0.45660 ± 0.00099 without, for
/// 0.45790). Broken on purpose once: `SceneQuery::occluded` answering "not
/// occluded" once a candidate is cut out gave 1.43 (tree) and 1.45 (none);
/// `SceneQuery::intersect` answering a miss once a candidate is cut out
/// gave 3.19 and 3.16 (BSDF rays through the holes then find the area
/// light).
#[test]
fn shadow_rays_pass_cut_outs_to_an_occluder_behind() {
    let p = PreparedScene::new(
        behind_shadow_scene(
            Alpha::Mask {
                factor: 1.0,
                cutoff: 0.75,
            },
            8,
            1,
        ),
        AccelKind::Kd,
    );
    separated(&p, 1, 2);
    let want = (1.0 - checker_opaque(0.75)) * floor_under(10.0, 1.0);
    for (accel, w, spp) in [(AccelKind::Kd, 48, 64), (AccelKind::None, 32, 32)] {
        let s = behind_shadow_scene(
            Alpha::Mask {
                factor: 1.0,
                cutoff: 0.75,
            },
            w,
            spp,
        );
        check(
            &format!("occluder behind MASK ¾ ({accel:?})"),
            replica_mean(&s, accel),
            want,
            1.1e-3 * want,
        );
    }
}

/// The GPU walks past cut-outs to what lies behind as the CPU does, pixel
/// for pixel: [`behind_camera_scene`] and [`behind_shadow_scene`] (MASK
/// ¾, k-d tree) agree (`support::gpu_scenes::agree`; measured FLIP 0, no
/// pixel beyond rounding). Broken on purpose once each in
/// `shaders/kdtree.wgsl`: `trace_any` returning false at the first cut-out
/// failed the shadow case (FLIP 0.57); `trace_closest` returning a miss
/// after a cut-out failed the camera case (FLIP 0.97).
#[test]
fn gpu_passes_cut_outs_to_what_lies_behind() {
    let mask = Alpha::Mask {
        factor: 1.0,
        cutoff: 0.75,
    };
    agree("alpha_behind_camera", behind_camera_scene(mask, 32, 4), AccelKind::Kd);
    agree("alpha_behind_shadow", behind_shadow_scene(mask, 24, 8), AccelKind::Kd);
}

/// The GPU renders the masked camera view (Whitted) and the masked shadow
/// scene and the masked emitter (path) as the CPU does, pixel for pixel (`support::gpu_scenes::
/// agree`): the same texel fetch and filter decide MASK. Inverting the
/// cutoff test in `shaders/alpha.wgsl` alone fails both.
#[test]
fn gpu_matches_cpu_on_masked_surfaces() {
    agree(
        "alpha_camera_mask",
        camera_scene(
            Alpha::Mask {
                factor: 0.8,
                cutoff: 0.6,
            },
            true,
            32,
            4,
        ),
        AccelKind::Kd,
    );
    agree(
        "alpha_shadow_mask",
        shadow_scene(
            Alpha::Mask {
                factor: 1.0,
                cutoff: 0.75,
            },
            true,
            24,
            8,
        ),
        AccelKind::Kd,
    );
    agree(
        "alpha_emitter_mask",
        emitter_scene(
            Alpha::Mask {
                factor: 1.0,
                cutoff: 0.75,
            },
            true,
            24,
            8,
        ),
        AccelKind::Kd,
    );
}

/// BLEND on the GPU: the same hash of the ray's bits, but a primary
/// direction's last bits differ between the backends (the GPU's
/// `normalize` and division round differently: a pixel-for-pixel
/// comparison measured FLIP 0.14), so each ray's decision is the same only
/// where the rays are; the backends agree statistically. Both images'
/// means equal the closed form (background weight 1 − a; shadow
/// transmittance 1 − a; a blended emitter's floor a × the full emitter's,
/// as in [`an_alpha_tested_emitter_sends_only_its_kept_part`], tolerance
/// as there: 5 standard errors plus 2e-3 of the full value) within 5
/// standard errors, and each other within 5 standard errors of the
/// difference. Inverting the BLEND test in `shaders/alpha.wgsl` alone (a
/// hit kept with probability 1 − a) fails the camera and shadow cases;
/// the emitter case checks the GPU's BLEND branch of `alpha_visibility`
/// (next events weight a sampled point's emission by its coverage):
/// measured GPU 0.15090 ± 0.00121, CPU 0.14863 ± 0.00121 for 0.14969;
/// that branch returning 1 instead of the coverage gave 0.16751 ± 0.00124
/// on the GPU and failed (MIS hides most of the error: BSDF rays, which
/// pass the plane by the hash, carry most of the weight here).
#[test]
fn gpu_matches_cpu_on_blended_surfaces() {
    let e0 = unmasked_floor();
    for (name, s, want, bias) in [
        (
            "camera BLEND 0.3",
            camera_scene(Alpha::Blend { factor: 0.3 }, false, 48, 16),
            0.7,
            0.0,
        ),
        (
            "shadow BLEND 0.3",
            shadow_scene(Alpha::Blend { factor: 0.3 }, false, 32, 32),
            0.7 * e0,
            1e-4 * e0,
        ),
        (
            "emitter BLEND 0.3",
            emitter_scene(Alpha::Blend { factor: 0.3 }, false, 32, 32),
            0.3 * floor_under(2.0, 0.1),
            2e-3 * floor_under(2.0, 0.1),
        ),
    ] {
        let g = mean_and_error(&gpu(&s));
        let c = mean_and_error(&cpu(&s));
        check(&format!("{name} (GPU)"), g, want, bias);
        check(&format!("{name} (CPU)"), c, want, bias);
        let se = (g.1 * g.1 + c.1 * c.1).sqrt();
        assert!((g.0 - c.0).abs() <= 5.0 * se, "{name}: GPU {g:?} vs CPU {c:?}");
    }
}

/// Only scenes with an alpha-tested triangle pay for the test; a constant
/// factor needs no texture code.
#[test]
fn the_alpha_flag_follows_the_scene() {
    let f = |s: &Scene| FeatureSet::of_scene(s);
    let masked = camera_scene(
        Alpha::Mask {
            factor: 1.0,
            cutoff: 0.5,
        },
        true,
        8,
        1,
    );
    assert!(f(&masked).alpha_cutout && f(&masked).textures);
    let blended = camera_scene(Alpha::Blend { factor: 0.5 }, false, 8, 1);
    assert!(f(&blended).alpha_cutout && !f(&blended).textures);
    let opaque = camera_scene(Alpha::Opaque, true, 8, 1);
    assert!(!f(&opaque).alpha_cutout);
    let mut path = shadow_scene(Alpha::Opaque, false, 8, 1);
    path.settings.integrator = Integrator::Path;
    assert!(!f(&path).alpha_cutout);
}
