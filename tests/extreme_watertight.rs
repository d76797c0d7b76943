//! Watertightness: rays aimed exactly at the shared edges and vertices of
//! closed meshes, and at the spokes and hub of a dense random fan, never
//! pass between triangles, through the k-d tree, on the CPU (ray queries)
//! and on both backends (renders in which a crack shows as a white
//! background pixel). See docs/robustness.md.

mod support;
use support::extreme as extreme_support;
use support::gpu_scenes;

use extreme_support::*;
use kdray::cpu::SceneQuery;
use kdray::math::{Ray, Vec3};
use kdray::render::{AccelKind, PreparedScene};
use kdray::rng::SampleStream;
use kdray::scene::{Bsdf, Camera, Material, RenderSettings, Scene, Triangle};
use std::collections::HashSet;

struct Rng(u64);
impl Rng {
    fn f(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 40) as f32) / (1u64 << 24) as f32
    }
    fn unit(&mut self) -> Vec3 {
        loop {
            let d = Vec3::new(self.f(), self.f(), self.f()) * 2.0 - Vec3::ONE;
            let l = d.length_squared();
            if l > 1e-4 && l <= 1.0 {
                return d / l.sqrt();
            }
        }
    }
}

fn empty_scene(camera: Camera, settings: RenderSettings) -> Scene {
    Scene {
        camera,
        settings,
        materials: vec![Material::new(
            "black",
            Bsdf::Diffuse {
                albedo: Vec3::splat(0.5),
            },
        )],
        lights: vec![],
        triangles: vec![],
        spheres: vec![],
        textures: Vec::new(),
        environment: None,
    }
}

fn push(s: &mut Scene, v: [Vec3; 3]) {
    s.triangles.push(Triangle {
        v,
        normals: None,
        uv: None,
        tangents: None,
        material: 0,
    });
}

/// The cube `c ± h` with every face an n×n grid of quads (2 triangles
/// each); grid vertices are computed once per lattice point, so faces and
/// quads share edges bit for bit.
fn add_grid_cube(s: &mut Scene, c: Vec3, h: f32, n: usize) {
    let coord = |i: usize| -h + 2.0 * h * i as f32 / n as f32;
    for axis in 0..3 {
        for side in [-1.0f32, 1.0] {
            let p = |i: usize, j: usize| {
                let mut v = Vec3::ZERO;
                v[axis] = side * h;
                v[(axis + 1) % 3] = coord(i);
                v[(axis + 2) % 3] = coord(j);
                c + v
            };
            for i in 0..n {
                for j in 0..n {
                    let (a, b, cc, d) = (p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1));
                    // Alternate the diagonal so both orientations occur.
                    if (i + j) % 2 == 0 {
                        push(s, [a, b, cc]);
                        push(s, [a, cc, d]);
                    } else {
                        push(s, [a, b, d]);
                        push(s, [b, cc, d]);
                    }
                }
            }
        }
    }
}

/// A fan of `n` triangles around `hub` in the plane spanned by `u`, `v`,
/// at random angles (thin slivers where neighbours nearly coincide), closed.
fn add_fan(s: &mut Scene, hub: Vec3, u: Vec3, v: Vec3, n: usize, rng: &mut Rng) -> Vec<Vec3> {
    // Stratified (one angle per 1/n of the circle) so no gap reaches π and
    // the fan covers its hub all round; within the strata they are random.
    let angles: Vec<f32> = (0..n)
        .map(|k| (k as f32 + rng.f()) / n as f32 * std::f32::consts::TAU)
        .collect();
    let rim: Vec<Vec3> = angles.iter().map(|a| hub + a.cos() * u + a.sin() * v).collect();
    for k in 0..n {
        push(s, [hub, rim[k], rim[(k + 1) % n]]);
    }
    rim
}

fn key(v: Vec3) -> [u32; 3] {
    [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]
}

/// Unique vertices and edges of a triangle list.
fn edges_and_vertices(tris: &[Triangle]) -> (Vec<Vec3>, Vec<(Vec3, Vec3)>) {
    let mut vs = HashSet::new();
    let mut es = HashSet::new();
    let (mut verts, mut edges) = (Vec::new(), Vec::new());
    for t in tris {
        for k in 0..3 {
            let (a, b) = (t.v[k], t.v[(k + 1) % 3]);
            if vs.insert(key(a)) {
                verts.push(a);
            }
            let (ka, kb) = (key(a), key(b));
            let e = if ka < kb { (ka, kb) } else { (kb, ka) };
            if es.insert(e) {
                edges.push((a, b));
            }
        }
    }
    (verts, edges)
}

/// Shoots rays at `targets` on a closed convex surface around `centre`,
/// each along the line from a random interior point `q` (within
/// `inner_radius` of the centre) through the target, starting outside: the
/// ray enters the solid at the target (a line from an interior point leaves
/// a convex solid exactly once). A ray that misses, or hits farther than
/// the target (it slipped through and hit the far side), is a leak.
/// Returns (leaks, rays).
fn shoot(
    q: &SceneQuery,
    targets: &[Vec3],
    centre: Vec3,
    inner_radius: f32,
    rng: &mut Rng,
    per_target: usize,
) -> (usize, usize) {
    let mut leaks = 0;
    let mut n = 0;
    for &p in targets {
        for _ in 0..per_target {
            let inner = centre + inner_radius * rng.f() * rng.unit();
            let dir_out = (p - inner).normalize();
            let dist = (0.5 + 3.0 * rng.f()) * inner_radius;
            let origin = p + dist * dir_out;
            let d = (p - origin).normalize();
            let want = (p - origin).length();
            n += 1;
            match q.intersect(&Ray::new(origin, d), f32::MAX) {
                Some(h) if h.t <= want * (1.0 + 1e-4) => {}
                _ => leaks += 1,
            }
        }
    }
    (leaks, n)
}

#[test]
fn rays_at_shared_edges_and_vertices_never_leak_cpu() {
    let mut rng = Rng(0x9e3779b97f4a7c15);
    let settings = RenderSettings::default();
    let cam = Camera {
        eye: Vec3::new(0.0, 0.0, 10.0),
        look_at: Vec3::ZERO,
        up: Vec3::Y,
        vfov_deg: 40.0,
    };
    let mut total = (0, 0);
    // Closed meshes: grid cubes (at the origin and far from it) and UV
    // spheres (poles: 64-valent vertices).
    let mut cases: Vec<(&str, Scene, Vec3, f32)> = Vec::new();
    for (name, c, h) in [("cube", Vec3::ZERO, 1.0), ("far_cube", Vec3::new(1e4, -2e4, 3e4), 10.0)] {
        let mut s = empty_scene(cam, settings.clone());
        add_grid_cube(&mut s, c, h, 12);
        cases.push((name, s, c, 0.9 * h));
    }
    let mut s = empty_scene(cam, settings.clone());
    gpu_scenes::add_mesh_sphere(&mut s, Vec3::new(0.3, -0.2, 0.1), 1.3, 48, 64, 0);
    for t in &mut s.triangles {
        t.normals = None;
    }
    cases.push(("uv_sphere", s, Vec3::new(0.3, -0.2, 0.1), 1.1));
    for (name, scene, centre, inner) in cases {
        let (verts, edges) = edges_and_vertices(&scene.triangles);
        let prepared = PreparedScene::new(scene, AccelKind::Kd);
        let q = SceneQuery::new(&prepared);
        let mut targets = verts.clone();
        for (a, b) in &edges {
            for k in 1..8 {
                targets.push(a.lerp(*b, k as f32 / 8.0));
            }
        }
        let (leaks, n) = shoot(&q, &targets, centre, inner, &mut rng, 4);
        eprintln!(
            "{name}: {} vertices, {} edges, {n} rays, {leaks} leaks",
            verts.len(),
            edges.len()
        );
        total.0 += leaks;
        total.1 += n;
    }
    // Dense random fan (open disk): rays at the hub and along every spoke,
    // from both sides, within 60° of the normal: all must hit the disk.
    let mut s = empty_scene(cam, settings);
    let (u, v) = (Vec3::new(0.8, 0.6, 0.0), Vec3::new(-0.36, 0.48, 0.8));
    let hub = Vec3::new(0.1, 0.2, -0.3);
    let rim = add_fan(&mut s, hub, u, v, 5000, &mut rng);
    let n_fan = u.cross(v).normalize();
    let prepared = PreparedScene::new(s, AccelKind::Kd);
    let q = SceneQuery::new(&prepared);
    let mut targets = vec![hub; 2000];
    for r in &rim {
        for k in 1..4 {
            targets.push(hub.lerp(*r, k as f32 / 4.0));
        }
    }
    let (mut leaks, mut n) = (0, 0);
    for p in targets {
        let side = if rng.f() < 0.5 { n_fan } else { -n_fan };
        let dir_out = loop {
            let d = rng.unit();
            if d.dot(side) > 0.5 {
                break d;
            }
        };
        let origin = p + (0.5 + 2.0 * rng.f()) * dir_out;
        let want = (p - origin).length();
        n += 1;
        let ray = Ray::new(origin, (p - origin).normalize());
        match q.intersect(&ray, f32::MAX) {
            Some(h) if (h.t - want).abs() <= 1e-4 * want => {}
            _ => leaks += 1,
        }
    }
    eprintln!("fan: 5000 triangles, {n} rays, {leaks} leaks");
    total.0 += leaks;
    total.1 += n;
    eprintln!(
        "watertight CPU: {} leaks in {} rays ({:.1} per million)",
        total.0,
        total.1,
        total.0 as f64 * 1e6 / total.1 as f64
    );
    // Woop's test is exact for shared edges: any leak is a bug.
    assert_eq!(total.0, 0, "rays slipped between triangles");
}

/// Every camera ray of an spp = 1 render, exactly as both renderers
/// generate it.
fn camera_rays(scene: &Scene) -> Vec<Ray> {
    let s = &scene.settings;
    let frame = scene.camera.frame(s.width, s.height);
    let mut rays = Vec::new();
    for y in 0..s.height {
        for x in 0..s.width {
            let mut rng = SampleStream::new(y * s.width + x, 0, s.seed);
            let (jx, jy) = rng.next_2d();
            rays.push(Ray::new(
                frame.eye,
                frame.direction(x as f32 + jx, y as f32 + jy, s.width, s.height),
            ));
        }
    }
    rays
}

/// White background, black geometry, no lights: a pixel that is not black
/// is a camera ray that found no triangle.
fn crack_settings(w: u32, h: u32, spp: u32) -> RenderSettings {
    RenderSettings {
        integrator: kdray::scene::Integrator::Whitted,
        width: w,
        height: h,
        spp,
        max_depth: 1,
        seed: 5,
        light_samples: 1,
        shadows_through_glass: false,
        background: Vec3::ONE,
        sample_clamp: None,
    }
}

fn cracks(img: &kdray::image::Image) -> usize {
    img.pixels.iter().filter(|p| lum(**p) > 0.0).count()
}

#[test]
fn camera_rays_through_shared_vertices_and_edges_both_backends() {
    let ctx = context();
    let (w, h) = (48, 36);
    let cam = Camera {
        eye: Vec3::new(0.2, 0.1, 6.0),
        look_at: Vec3::ZERO,
        up: Vec3::Y,
        vfov_deg: 40.0,
    };
    // The plane the targets lie in (tilted), and the fans' size: well under
    // the spacing of neighbouring pixels' hit points (~0.1).
    let n = Vec3::new(0.2, 0.3, 1.0).normalize();
    let u = n.cross(Vec3::Y).normalize();
    let v = n.cross(u);
    let r = 0.02;
    let mut failures = Vec::new();
    let mut rng = Rng(77);
    for kind in ["vertex_fan", "edge"] {
        let mut s = empty_scene(cam, crack_settings(w, h, 1));
        for ray in camera_rays(&s) {
            let t = -ray.origin.dot(n) / ray.dir.dot(n);
            let p = ray.at(t);
            if kind == "vertex_fan" {
                // A random 16-triangle fan whose hub is the point p the ray
                // is aimed at.
                add_fan(&mut s, p, r * u, r * v, 16, &mut rng);
            } else {
                // Two triangles sharing the edge a–b through p.
                let (a, b) = (p - r * (u + 0.3 * v), p + r * (u + 0.3 * v));
                let (c, d) = (p + r * v, p - r * v);
                push(&mut s, [a, b, c]);
                push(&mut s, [b, a, d]);
            }
        }
        let name = format!("watertight_{kind}");
        let imgs = both(&ctx, &name, s);
        for (backend, img) in [("cpu", &imgs[0]), ("gpu", &imgs[1])] {
            let c = cracks(img);
            eprintln!("{name} {backend}: {} rays, {c} cracks", w * h);
            if c > 0 {
                failures.push(format!("{name} {backend}: {c} cracks"));
            }
        }
    }
    // The dense random fan on the GPU too: 5,000 triangles around a hub,
    // viewed through a 1e-4° field of view centred on the hub, so every
    // camera ray lands within ~3e-6 of it, where all 5,000 slivers meet.
    {
        let n_fan = Vec3::new(0.3, 0.5, 0.8).normalize();
        let u = n_fan.cross(Vec3::X).normalize();
        let v = n_fan.cross(u);
        let hub = Vec3::new(0.1, 0.2, -0.3);
        let mut s = empty_scene(
            Camera {
                eye: hub + 3.0 * (n_fan + 0.3 * u).normalize(),
                look_at: hub,
                up: v,
                vfov_deg: 1e-4,
            },
            crack_settings(48, 36, 2),
        );
        add_fan(&mut s, hub, u, v, 5000, &mut rng);
        let imgs = both(&ctx, "watertight_dense_fan", s);
        for (backend, img) in [("cpu", &imgs[0]), ("gpu", &imgs[1])] {
            let c = cracks(img);
            eprintln!("watertight_dense_fan {backend}: {} rays, {c} cracks", 48 * 36 * 2);
            if c > 0 {
                failures.push(format!("watertight_dense_fan {backend}: {c} cracks"));
            }
        }
    }
    // Camera inside closed meshes: every ray must hit.
    for (name, scene) in [
        ("inside_cube", {
            let mut s = empty_scene(
                Camera {
                    eye: Vec3::new(0.1, -0.2, 0.15),
                    look_at: Vec3::new(1.0, 1.0, 1.0),
                    up: Vec3::Y,
                    vfov_deg: 80.0,
                },
                crack_settings(64, 48, 4),
            );
            add_grid_cube(&mut s, Vec3::ZERO, 1.0, 40);
            s
        }),
        ("inside_sphere", {
            let mut s = empty_scene(
                Camera {
                    eye: Vec3::new(0.0, 0.3, 0.0),
                    look_at: Vec3::new(0.0, 1.0, 0.2),
                    up: Vec3::X,
                    vfov_deg: 100.0,
                },
                crack_settings(64, 48, 4),
            );
            gpu_scenes::add_mesh_sphere(&mut s, Vec3::ZERO, 1.0, 96, 192, 0);
            s
        }),
    ] {
        let name = format!("watertight_{name}");
        let imgs = both(&ctx, &name, scene);
        for (backend, img) in [("cpu", &imgs[0]), ("gpu", &imgs[1])] {
            let c = cracks(img);
            eprintln!("{name} {backend}: {} rays, {c} cracks", 64 * 48 * 4);
            if c > 0 {
                failures.push(format!("{name} {backend}: {c} cracks"));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
