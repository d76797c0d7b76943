//! Scenes built in code for the GPU tests (shared by `tests/gpu*.rs`).
#![allow(dead_code)]

use kdray::gpu::{GpuContext, GpuRenderer};
use kdray::math::Vec3;
use kdray::render::{AccelKind, PreparedScene, RenderOutput};
use kdray::scene::{Camera, Light, Material, RenderSettings, Scene, Sphere, Triangle};

/// The GPU context for a test: FAILS (never skips) without an adapter, and
/// prints the adapter so CI logs show what ran.
pub fn context() -> GpuContext {
    let ctx = GpuContext::new().unwrap_or_else(|e| panic!("GPU tests need an adapter: {e:#}"));
    eprintln!("adapter: {}", ctx.adapter_name());
    ctx
}

pub fn settings(width: u32, height: u32, spp: u32) -> RenderSettings {
    RenderSettings {
        width,
        height,
        spp,
        max_depth: 8,
        seed: 7,
        light_samples: 1,
        shadows_through_glass: false,
        background: Vec3::new(0.1, 0.12, 0.15),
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
        material_names: Vec::new(),
        lights: Vec::new(),
        triangles: Vec::new(),
        spheres: Vec::new(),
    }
}

pub fn add_material(s: &mut Scene, name: &str, m: Material) -> u32 {
    s.materials.push(m);
    s.material_names.push(name.to_string());
    (s.materials.len() - 1) as u32
}

/// Two triangles `corner, corner+u, corner+u+v, corner+v` (normal u × v).
pub fn add_quad(s: &mut Scene, corner: Vec3, u: Vec3, v: Vec3, material: u32) {
    let q = [corner, corner + u, corner + u + v, corner + v];
    for t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
        s.triangles.push(Triangle {
            v: t,
            normals: None,
            material,
        });
    }
}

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
        Material::Diffuse {
            albedo: Vec3::splat(0.75),
        },
    );
    let red = add_material(
        s,
        "red",
        Material::Diffuse {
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
    s.lights.push(Light::Area {
        corner: Vec3::new(-0.75, 3.0, -0.5),
        // edge_u × edge_v points down (-y), towards the room.
        edge_u: Vec3::new(1.5, 0.0, 0.0),
        edge_v: Vec3::new(0.0, 0.0, 1.5),
        radiance: Vec3::splat(6.0),
    });
}

/// Spheres of every material over the room, lit by an area and a point light.
pub fn materials_scene(settings: RenderSettings) -> Scene {
    let mut s = base_scene(settings);
    room(&mut s);
    let mats = [
        Material::Diffuse {
            albedo: Vec3::new(0.2, 0.6, 0.3),
        },
        Material::Glossy {
            albedo: Vec3::new(0.3, 0.3, 0.7),
            specular: Vec3::splat(0.5),
            exponent: 40.0,
        },
        Material::Metal {
            reflectance: Vec3::new(0.95, 0.7, 0.3),
            fresnel: true,
        },
        Material::Metal {
            reflectance: Vec3::splat(0.9),
            fresnel: false,
        },
        Material::Glass {
            ior: 1.5,
            tint: Vec3::new(0.95, 0.98, 0.9),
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
            material,
        });
    }
}

/// A spatial-median k-d tree (longest axis, leaves of ≤ 8 primitives, depth
/// ≤ 24): a stand-in with realistic shape for measuring the kernel while the
/// SAH builder is a single leaf. Primitives go to every child their bounding
/// box touches, so the tree is exact.
pub fn median_tree(scene: &Scene) -> kdray::kdtree::KdTree {
    use kdray::kdtree::{KdNode, KdTree};
    use kdray::math::Aabb;
    let prims = scene.build_prims();
    let boxes: Vec<Aabb> = prims
        .iter()
        .map(|p| match *p {
            kdray::kdtree::BuildPrim::Triangle(v) => Aabb::from_points(&v),
            kdray::kdtree::BuildPrim::Sphere { center, radius } => {
                Aabb::new(center - Vec3::splat(radius), center + Vec3::splat(radius))
            }
        })
        .collect();
    let bounds = boxes.iter().fold(Aabb::EMPTY, |b, x| b.union(x));
    let mut tree = KdTree::single_leaf(&prims);
    tree.nodes.clear();
    tree.prim_indices.clear();
    tree.max_depth = 0;
    fn build(t: &mut KdTree, boxes: &[Aabb], ids: Vec<u32>, b: Aabb, depth: u32) {
        t.max_depth = t.max_depth.max(depth);
        let me = t.nodes.len();
        if ids.len() > 8 && depth < 24 {
            let axis = b.longest_axis();
            let split = b.center()[axis];
            let below: Vec<u32> = ids
                .iter()
                .copied()
                .filter(|&i| boxes[i as usize].min[axis] <= split)
                .collect();
            let above: Vec<u32> = ids
                .iter()
                .copied()
                .filter(|&i| boxes[i as usize].max[axis] >= split)
                .collect();
            if below.len() < ids.len() || above.len() < ids.len() {
                t.nodes.push(KdNode::interior(axis as u32, split, 0));
                let (mut bb, mut ba) = (b, b);
                bb.max[axis] = split;
                ba.min[axis] = split;
                build(t, boxes, below, bb, depth + 1);
                let above_index = t.nodes.len() as u32;
                t.nodes[me] = KdNode::interior(axis as u32, split, above_index);
                build(t, boxes, above, ba, depth + 1);
                return;
            }
        }
        t.nodes
            .push(KdNode::leaf(t.prim_indices.len() as u32, ids.len() as u32));
        t.prim_indices.extend(ids);
    }
    build(&mut tree, &boxes, (0..prims.len() as u32).collect(), bounds, 0);
    tree.bounds = bounds;
    tree
}

/// The scene's own k-d tree when the builder produces a real one, else
/// [`median_tree`] (the builder is still the single-leaf skeleton).
pub fn prepare_with_tree(scene: Scene) -> PreparedScene {
    let mut p = PreparedScene::new(scene, AccelKind::Kd);
    let single_leaf = p.tree.as_ref().is_some_and(|t| t.nodes.len() == 1);
    if single_leaf && p.scene.primitive_count() > 64 {
        eprintln!("k-d builder returned one leaf: using the median-split stand-in tree");
        p.tree = Some(median_tree(&p.scene));
    }
    p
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
