//! Scenes built in code for the GPU tests (shared by `tests/gpu*.rs`).
#![allow(dead_code)]

use kdray::gpu::{GpuContext, GpuRenderer};
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene, RenderOutput};
use kdray::scene::{AreaLight, Bsdf, Camera, Light, Material, RenderSettings, Scene, Sphere, Triangle};

/// The one GPU context helper (`support::context`).
#[allow(unused_imports)] // used by some of the test binaries
pub use super::context;

pub fn settings(width: u32, height: u32, spp: u32) -> RenderSettings {
    RenderSettings {
        integrator: kdray::scene::Integrator::Whitted,
        width,
        height,
        spp,
        max_depth: 8,
        seed: 7,
        light_samples: 1,
        shadows_through_glass: false,
        background: Vec3::new(0.1, 0.12, 0.15),
        sample_clamp: None,
    }
}

pub fn base_scene(settings: RenderSettings) -> Scene {
    Scene {
        camera: Camera {
            eye: Vec3::new(0.0, 1.0, 4.0),
            look_at: Vec3::new(0.0, 0.7, 0.0),
            up: Vec3::Y,
            vfov_deg: 50.0,
        },
        settings,
        materials: Vec::new(),
        lights: Vec::new(),
        triangles: Vec::new(),
        spheres: Vec::new(),
        textures: Vec::new(),
        environment: None,
    }
}

pub fn add_material(s: &mut Scene, name: &str, bsdf: Bsdf) -> u32 {
    s.materials.push(Material::new(name, bsdf));
    (s.materials.len() - 1) as u32
}

/// Two triangles `corner, corner+u, corner+u+v, corner+v` (normal u × v).
/// The quad helper of `support::common` (two triangles, normal `u × v`).
pub use super::common::add_quad;

/// A UV sphere of `2·rings·segments` smooth-shaded triangles.
pub fn add_mesh_sphere(s: &mut Scene, c: Vec3, r: f32, rings: u32, segments: u32, material: u32) {
    let p = |i: u32, j: u32| {
        let th = std::f32::consts::PI * i as f32 / rings as f32;
        let ph = 2.0 * std::f32::consts::PI * j as f32 / segments as f32;
        Vec3::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin())
    };
    for i in 0..rings {
        for j in 0..segments {
            let (a, b, cc, d) = (p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1));
            for t in [[a, cc, b], [a, d, cc]] {
                if (t[1] - t[0]).cross(t[2] - t[0]).length() < 1e-9 {
                    continue;
                }
                s.triangles.push(Triangle {
                    v: t.map(|n| c + r * n),
                    normals: Some(t),
                    uv: None,
                    tangents: None,
                    material,
                });
            }
        }
    }
}

/// A floor, a back wall, one area light above.
pub fn room(s: &mut Scene) {
    let white = add_material(
        s,
        "white",
        Bsdf::Diffuse {
            albedo: Vec3::splat(0.75),
        },
    );
    let red = add_material(
        s,
        "red",
        Bsdf::Diffuse {
            albedo: Vec3::new(0.7, 0.15, 0.1),
        },
    );
    add_quad(
        s,
        Vec3::new(-3.0, 0.0, 3.0),
        Vec3::new(6.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -6.0),
        white,
    );
    add_quad(
        s,
        Vec3::new(-3.0, 0.0, -2.0),
        Vec3::new(6.0, 0.0, 0.0),
        Vec3::new(0.0, 4.0, 0.0),
        red,
    );
    s.lights.push(Light::Area(AreaLight {
        corner: Vec3::new(-0.75, 3.0, -0.5),
        // edge_u × edge_v points down (-y), towards the room.
        edge_u: Vec3::new(1.5, 0.0, 0.0),
        edge_v: Vec3::new(0.0, 0.0, 1.5),
        radiance: Vec3::splat(6.0),
    }));
}

/// Spheres of every material over the room, lit by an area and a point light.
pub fn materials_scene(settings: RenderSettings) -> Scene {
    let mut s = base_scene(settings);
    room(&mut s);
    let mats = [
        Bsdf::Diffuse {
            albedo: Vec3::new(0.2, 0.6, 0.3),
        },
        Bsdf::Glossy {
            albedo: Vec3::new(0.3, 0.3, 0.7),
            specular: Vec3::splat(0.5),
            exponent: 40.0,
        },
        Bsdf::Metal {
            reflectance: Vec3::new(0.95, 0.7, 0.3),
            fresnel: true,
            roughness: 0.0,
        },
        Bsdf::Metal {
            reflectance: Vec3::splat(0.9),
            fresnel: false,
            roughness: 0.0,
        },
        Bsdf::Glass {
            ior: 1.5,
            tint: Vec3::new(0.95, 0.98, 0.9),
            roughness: 0.0,
        },
    ];
    for (i, m) in mats.iter().enumerate() {
        let id = add_material(&mut s, &format!("m{i}"), *m);
        s.spheres.push(Sphere {
            center: Vec3::new(-2.0 + i as f32, 0.45, 0.3 * (i % 2) as f32),
            radius: 0.45,
            material: id,
        });
    }
    s.lights.push(Light::Point {
        position: Vec3::new(2.0, 2.5, 2.0),
        intensity: Vec3::splat(3.0),
    });
    s
}

pub fn render_gpu(ctx: &GpuContext, scene: Scene, accel: AccelKind) -> RenderOutput {
    let settings = scene.settings.clone();
    let prepared = PreparedScene::new(scene, accel);
    let mut r = GpuRenderer::new(ctx, &prepared).unwrap_or_else(|e| panic!("{e:#}"));
    r.render(&settings, &|_, _| {}).unwrap_or_else(|e| panic!("{e:#}"))
}

/// `scene`'s image from the CPU renderer over a k-d tree, at its own
/// settings.
pub fn cpu_image(scene: &Scene) -> kdray::image::Image {
    let p = PreparedScene::new(scene.clone(), AccelKind::Kd);
    kdray::cpu::render(&p, &p.scene.settings, None).unwrap().image
}

/// `scene`'s image from the GPU renderer (the shared context) over a k-d
/// tree, at its own settings.
pub fn gpu_image(scene: &Scene) -> kdray::image::Image {
    render_gpu(&context(), scene.clone(), AccelKind::Kd).image
}

/// Reads the `v`/`f` lines of an OBJ file (faces fanned into triangles) and
/// adds it with area-weighted vertex normals, translated by `offset`.
pub fn add_obj(s: &mut Scene, path: &std::path::Path, offset: Vec3, material: u32) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut verts = Vec::new();
    let mut faces = Vec::new();
    for line in text.lines() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let c: Vec<f32> = it.take(3).map(|x| x.parse().unwrap()).collect();
                verts.push(Vec3::new(c[0], c[1], c[2]) + offset);
            }
            Some("f") => {
                let idx: Vec<usize> = it
                    .map(|x| x.split('/').next().unwrap().parse::<usize>().unwrap() - 1)
                    .collect();
                for k in 1..idx.len() - 1 {
                    faces.push([idx[0], idx[k], idx[k + 1]]);
                }
            }
            _ => {}
        }
    }
    let mut normals = vec![Vec3::ZERO; verts.len()];
    for f in &faces {
        let n = (verts[f[1]] - verts[f[0]]).cross(verts[f[2]] - verts[f[0]]);
        for &i in f {
            normals[i] += n;
        }
    }
    for f in faces {
        s.triangles.push(Triangle {
            v: f.map(|i| verts[i]),
            normals: Some(f.map(|i| normals[i].normalize_or_zero())),
            uv: None,
            tangents: None,
            material,
        });
    }
}

/// The scene with its SAH k-d tree. A scene of more than 64 primitives must
/// get a real tree (more than one node): a builder that returns one leaf
/// fails here, by name, instead of being papered over (brute force over
/// thousands of triangles exceeds llvmpipe's loop budget, so the renders
/// would fail anyway, less clearly).
pub fn prepare_with_tree(scene: Scene) -> PreparedScene {
    let p = PreparedScene::new(scene, AccelKind::Kd);
    let tree = p.tree.as_ref().expect("AccelKind::Kd builds a tree");
    assert!(
        tree.nodes.len() > 1 || p.scene.primitive_count() <= 64,
        "the k-d builder returned a single leaf for {} primitives",
        p.scene.primitive_count()
    );
    p
}

/// Renders `scene` on both backends and checks FLIP, RMSE and NaNs.
pub fn agree(name: &str, scene: Scene, accel: AccelKind) {
    agree_prepared(name, PreparedScene::new(scene, accel));
}

pub fn agree_prepared(name: &str, prepared: PreparedScene) {
    let ctx = context();
    let settings = prepared.scene.settings.clone();
    let mut gpu = kdray::gpu::GpuRenderer::new(&ctx, &prepared).unwrap_or_else(|e| panic!("{e:#}"));
    let g = gpu.render(&settings, &|_, _| {}).unwrap_or_else(|e| panic!("{e:#}"));
    let c = kdray::cpu::render(&prepared, &settings, None).unwrap();
    let (m, _) = kdray::metrics::compare(&g.image, &c.image).unwrap();
    let mean = c.image.mean();
    let rel_rmse = m.rmse / ((mean.x + mean.y + mean.z) as f64 / 3.0).max(1e-6);
    eprintln!(
        "{name}: {}×{} {} spp: FLIP mean {:.5} (p99 {:.4}), RMSE {:.2e}, relative RMSE {:.2e}, \
         rays gpu {} cpu {}, gpu {:.1} ms, cpu {:.1} ms",
        settings.width,
        settings.height,
        settings.spp,
        m.flip_mean,
        m.flip_p99,
        m.rmse,
        rel_rmse,
        g.rays,
        c.rays,
        g.render_ms,
        c.render_ms
    );
    if let Some(dir) = std::env::var_os("KDRAY_TEST_OUT") {
        let dir = std::path::Path::new(&dir);
        g.image.save(&dir.join(format!("{name}_gpu.png"))).unwrap();
        c.image.save(&dir.join(format!("{name}_cpu.png"))).unwrap();
    }
    assert_eq!(g.image.non_finite_count(), 0, "{name}: NaN/Inf pixels on the GPU");
    assert_eq!(c.image.non_finite_count(), 0, "{name}: NaN/Inf pixels on the CPU");
    // Observed on lavapipe: FLIP mean ≤ 3e-5, relative RMSE ≤ 1.7e-6, no
    // pixel beyond rounding. FLIP ≤ 5e-3 admits the few outlier pixels
    // `Agreement::max_outliers` allows (one pixel off by 0.25 adds ≈ 5e-4 at
    // these sizes, measured for tests/golden.rs), not more; the per-pixel
    // limits and their margins are at `Agreement`.
    assert!(m.flip_mean <= 5e-3, "{name}: FLIP mean {} > 5e-3", m.flip_mean);
    agreement(&g.image, &c.image).check(name);
    // Ray counts differ only where rounding changed a path.
    let dr = (g.rays as f64 - c.rays as f64).abs() / c.rays as f64;
    assert!(dr < 0.01, "{name}: ray counts gpu {} cpu {}", g.rays, c.rays);
}

/// A shipped scene file of `scenes/`, at a small size and few samples.
pub fn shipped(name: &str, width: u32, height: u32, spp: u32) -> Scene {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name);
    let mut s = kdray::scene::load_scene(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .scene;
    s.settings.width = width;
    s.settings.height = height;
    s.settings.spp = spp;
    s
}

/// How closely a GPU image agrees with the CPU reference rendered at the
/// same seed and spp (the limits and their margins: [`Agreement::check`]).
#[derive(Clone, Copy, Debug)]
pub struct Agreement {
    pub pixels: usize,
    /// Pixels where some channel differs by more than rounding:
    /// `|gpu − cpu| > PIXEL_REL · |cpu| + PIXEL_ABS` (or is not finite).
    pub outliers: usize,
    /// Largest `|gpu − cpu| / max(|cpu|, PIXEL_ABS / PIXEL_REL)` over the
    /// other pixels' channels.
    pub max_rel: f64,
    /// RMSE over the other pixels, relative to the CPU image's mean.
    pub rel_rmse: f64,
}

/// A pixel agrees to rounding when every channel is within
/// `PIXEL_REL · |cpu| + PIXEL_ABS` of the CPU's. Both backends compute in
/// f32 and draw the same random numbers; what legitimately differs is FMA
/// contraction and the GPU's `pow`, `sqrt`, `inverseSqrt`, `normalize`
/// (a few ulp), compounded along a path and amplified where a cosine is
/// near 0. Observed on lavapipe (Mesa 22.3.6) over the scenes of
/// tests/gpu_vs_cpu.rs, the goldens' EXR and the workgroup-stack test of
/// tests/gpu.rs (≈ 45,000 pixels): at most 2.6e-4 relative, in one pixel
/// of the default scene at 48×36 (the next worst 6.2e-5; most scenes
/// ≤ 3e-5). 2e-3 is 8× the worst; a change of the shading (a reflectance
/// off by 1 %, a lobe's specular halved) moves the pixels it touches by
/// more.
pub const PIXEL_REL: f64 = 2e-3;
/// Absolute floor for near-black pixels (radiance ≈ 1e-3 and below).
pub const PIXEL_ABS: f64 = 1e-6;

/// Compares `gpu` with `cpu` pixel by pixel.
pub fn agreement(gpu: &kdray::image::Image, cpu: &kdray::image::Image) -> Agreement {
    assert_eq!((gpu.width, gpu.height), (cpu.width, cpu.height));
    let (mut outliers, mut max_rel, mut se, mut sum) = (0, 0.0f64, 0.0f64, 0.0f64);
    for (g, c) in gpu.pixels.iter().zip(&cpu.pixels) {
        let (g, c) = (g.as_dvec3(), c.as_dvec3());
        let d = (g - c).abs();
        sum += c.x + c.y + c.z;
        if !g.is_finite() || (0..3).any(|i| d[i] > PIXEL_REL * c[i].abs() + PIXEL_ABS) {
            outliers += 1;
            continue;
        }
        se += d.length_squared();
        let scale = c.abs().max(glam::DVec3::splat(PIXEL_ABS / PIXEL_REL));
        max_rel = max_rel.max((d / scale).max_element());
    }
    let n = gpu.pixels.len().max(1);
    let mean = (sum / (3 * n) as f64).max(1e-6);
    let inliers = (n - outliers).max(1);
    Agreement {
        pixels: n,
        outliers,
        max_rel,
        rel_rmse: (se / (3 * inliers) as f64).sqrt() / mean,
    }
}

impl Agreement {
    /// Most outlier pixels allowed: 0.1 % of the image, at least one. An
    /// outlier is a path that rounding sent another way: a glass Fresnel
    /// choice whose random number lies within an ulp of F, a shadow or
    /// camera ray grazing an edge. Each changes one sample of one pixel, so
    /// a few such pixels are legitimate on some adapter; lavapipe shows none
    /// (0 outliers and equal ray counts in every scene of
    /// tests/gpu_vs_cpu.rs and the goldens). A shading bug changes every
    /// pixel of the material it touches: tens to hundreds at these sizes.
    pub fn max_outliers(&self) -> usize {
        (self.pixels / 1000).max(1)
    }

    /// Largest RMSE of the agreeing pixels relative to the image mean:
    /// observed on lavapipe at most 3.2e-6 (the default scene at 48×36;
    /// tests/gpu_vs_cpu.rs ≤ 1.7e-6, most scenes ≤ 4e-7); 2e-5 is 6× that,
    /// and about what a 1e-4 relative error on every pixel would give.
    pub const MAX_REL_RMSE: f64 = 2e-5;

    /// Fails `name` unless the GPU image agrees with the CPU's to rounding
    /// on all but [`Agreement::max_outliers`] pixels.
    pub fn check(&self, name: &str) {
        eprintln!(
            "{name}: {} of {} pixels beyond rounding (max {}), the others within {:.2e} relative \
             (limit {PIXEL_REL:.0e}), their relative RMSE {:.2e} (limit {:.0e})",
            self.outliers,
            self.pixels,
            self.max_outliers(),
            self.max_rel,
            self.rel_rmse,
            Self::MAX_REL_RMSE
        );
        assert!(
            self.outliers <= self.max_outliers(),
            "{name}: {} of {} pixels differ by more than rounding (> {PIXEL_REL:.0e} relative); \
             at most {} may (paths rounding sends another way)",
            self.outliers,
            self.pixels,
            self.max_outliers()
        );
        assert!(
            self.rel_rmse <= Self::MAX_REL_RMSE,
            "{name}: relative RMSE {:.3e} of the agreeing pixels > {:.0e}",
            self.rel_rmse,
            Self::MAX_REL_RMSE
        );
    }
}
