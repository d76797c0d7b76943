//! k-d tree: validation on awkward inputs and ray queries against brute force.

use kdray::geometry::{WatertightRay, intersect_sphere, intersect_triangle};
use kdray::kdtree::bench::{read_obj_triangles, time_build};
use kdray::kdtree::{BuildMethod, BuildOptions, BuildPrim, KdTree, MAX_DEPTH, TraversalStats};
use kdray::math::{Ray, Vec3};
use std::path::Path;

struct Rng(u64);

impl Rng {
    fn next_u32(&mut self) -> u32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 32) as u32
    }
    fn f(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 / (1u32 << 24) as f32
    }
    fn v(&mut self) -> Vec3 {
        Vec3::new(self.f(), self.f(), self.f())
    }
    fn dir(&mut self) -> Vec3 {
        loop {
            let d = 2.0 * self.v() - Vec3::ONE;
            if d.length_squared() > 1e-4 && d.length_squared() <= 1.0 {
                return d.normalize();
            }
        }
    }
}

fn cow() -> Vec<BuildPrim> {
    read_obj_triangles(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/cow.obj")).unwrap()
}

fn soup(rng: &mut Rng, n: usize, size: f32) -> Vec<BuildPrim> {
    (0..n)
        .map(|_| {
            let c = rng.v();
            BuildPrim::Triangle([c, c + size * (rng.v() - 0.5), c + size * (rng.v() - 0.5)])
        })
        .collect()
}

fn transform(prims: &[BuildPrim], scale: f32, offset: Vec3) -> Vec<BuildPrim> {
    prims
        .iter()
        .map(|p| match *p {
            BuildPrim::Triangle(v) => BuildPrim::Triangle(v.map(|x| x * scale + offset)),
            BuildPrim::Sphere { center, radius } => BuildPrim::Sphere {
                center: center * scale + offset,
                radius: radius * scale,
            },
        })
        .collect()
}

/// Builds with the default options (the exact sweep) and returns that tree,
/// after also building with binned SAH: both must validate, and the binned
/// tree answer 200 random queries as brute force does (where anything can
/// be hit).
fn build_ok(prims: &[BuildPrim]) -> KdTree {
    let build = |method: BuildMethod| {
        let opts = BuildOptions {
            method,
            ..Default::default()
        };
        let tree = KdTree::build(prims, &opts);
        if let Err(e) = tree.validate(prims) {
            panic!("validate failed ({method:?}): {e}\nstats: {:?}", tree.stats);
        }
        assert!(tree.max_depth <= MAX_DEPTH);
        tree
    };
    let hittable = prims.iter().any(|p| !kdray::kdtree::clip::prim_is_degenerate(p));
    let binned = build(BuildMethod::Binned);
    if hittable {
        check_queries(prims, &binned, 200, 99);
    }
    build(BuildMethod::default())
}

fn hit(p: &BuildPrim, ray: &Ray, wr: &WatertightRay, t_max: f32) -> Option<f32> {
    match *p {
        BuildPrim::Triangle(v) => intersect_triangle(wr, &v, 0.0, t_max).map(|h| h.t),
        BuildPrim::Sphere { center, radius } => intersect_sphere(ray, center, radius, 0.0, t_max),
    }
}

fn brute(prims: &[BuildPrim], ray: &Ray, t_max: f32) -> Option<f32> {
    let wr = WatertightRay::new(ray);
    let mut best = t_max;
    let mut any = None;
    for p in prims {
        // NaN primitives report NaN distances; they are not in the tree.
        if let Some(t) = hit(p, ray, &wr, best).filter(|t| !t.is_nan()) {
            best = t;
            any = Some(t);
        }
    }
    any
}

/// Rays of four kinds: random through the scene, axis-parallel, starting
/// exactly on a split plane of the tree, and lying in a split plane.
fn rays(tree: &KdTree, rng: &mut Rng, n: usize) -> Vec<Ray> {
    let b = tree.bounds;
    let ext = b.extent().max(Vec3::splat(1e-6));
    let lo = b.min - 0.1 * ext;
    let span = 1.2 * ext;
    let splits: Vec<(usize, f32)> = tree
        .nodes
        .iter()
        .filter(|n| !n.is_leaf())
        .map(|n| (n.axis(), n.split()))
        .collect();
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let o = lo + span * rng.v();
        let ray = match i % 4 {
            0 => Ray::new(o, rng.dir()),
            1 => {
                let a = (rng.next_u32() % 3) as usize;
                let mut d = Vec3::ZERO;
                d[a] = if rng.next_u32() & 1 == 0 { 1.0 } else { -1.0 };
                Ray::new(o, d)
            }
            _ if splits.is_empty() => Ray::new(o, rng.dir()),
            2 => {
                let (a, s) = splits[rng.next_u32() as usize % splits.len()];
                let mut o = o;
                o[a] = s;
                Ray::new(o, rng.dir())
            }
            _ => {
                let (a, s) = splits[rng.next_u32() as usize % splits.len()];
                let mut o = o;
                o[a] = s;
                let mut d = rng.dir();
                d[a] = 0.0;
                Ray::new(o, d.normalize_or(Vec3::X))
            }
        };
        out.push(ray);
    }
    out
}

fn check_queries(prims: &[BuildPrim], tree: &KdTree, n_rays: usize, seed: u64) {
    let mut rng = Rng(seed);
    let mut hits = 0;
    for (i, ray) in rays(tree, &mut rng, n_rays).iter().enumerate() {
        let t_max = if i % 5 == 0 {
            0.3 * tree.bounds.extent().max_element()
        } else {
            f32::MAX
        };
        let wr = WatertightRay::new(ray);
        let mut st = TraversalStats::default();
        let got = tree.intersect(ray, t_max, &mut st, |p, tb| hit(&prims[p as usize], ray, &wr, tb));
        let want = brute(prims, ray, t_max);
        assert_eq!(got.map(|g| g.1), want, "ray {i} {ray:?} t_max {t_max}");
        if let Some((p, t)) = got {
            assert_eq!(hit(&prims[p as usize], ray, &wr, f32::MAX), Some(t));
            hits += 1;
        }
        let occ = tree.occluded(ray, t_max, &mut st, |p, tb| {
            hit(&prims[p as usize], ray, &wr, tb).is_some()
        });
        assert_eq!(occ, want.is_some(), "occlusion of ray {i} {ray:?}");
    }
    if !prims.is_empty() {
        assert!(hits > 0, "no ray hit anything: the test is vacuous");
    }
}

#[test]
fn empty_and_single_primitives() {
    let t = build_ok(&[]);
    assert_eq!(t.nodes.len(), 1);
    let r = Ray::new(Vec3::ZERO, Vec3::X);
    assert!(
        t.intersect(&r, f32::MAX, &mut TraversalStats::default(), |_, _| Some(1.0))
            .is_none()
    );
    let tri = [BuildPrim::Triangle([Vec3::ZERO, Vec3::X, Vec3::Y])];
    let t = build_ok(&tri);
    check_queries(&tri, &t, 400, 1);
    let sph = [BuildPrim::Sphere {
        center: Vec3::ONE,
        radius: 0.5,
    }];
    let t = build_ok(&sph);
    check_queries(&sph, &t, 400, 2);
}

#[test]
fn coincident_and_degenerate_inputs() {
    // Thousands of triangles collapsed to one point.
    let p = Vec3::new(0.3, -2.0, 7.0);
    let point: Vec<BuildPrim> = (0..5000).map(|_| BuildPrim::Triangle([p; 3])).collect();
    build_ok(&point);
    // Thousands of copies of one real triangle: splitting cannot help.
    let same: Vec<BuildPrim> = (0..3000)
        .map(|_| BuildPrim::Triangle([Vec3::ZERO, Vec3::X, Vec3::new(0.0, 1.0, 0.5)]))
        .collect();
    let t = build_ok(&same);
    check_queries(&same, &t, 200, 3);
    // Degenerate, zero-radius and non-finite primitives mixed into a soup.
    let mut rng = Rng(4);
    let mut mixed = soup(&mut rng, 2000, 0.05);
    for i in 0..300 {
        let c = rng.v();
        mixed.push(match i % 5 {
            0 => BuildPrim::Triangle([c, c + Vec3::X * 0.1, c + Vec3::X * 0.2]),
            1 => BuildPrim::Triangle([c, c, c + Vec3::Y * 0.1]),
            2 => BuildPrim::Sphere { center: c, radius: 0.0 },
            3 => BuildPrim::Triangle([c, Vec3::splat(f32::NAN), c + Vec3::Y]),
            _ => BuildPrim::Sphere {
                center: c,
                radius: f32::INFINITY,
            },
        });
    }
    let t = build_ok(&mixed);
    check_queries(&mixed, &t, 1000, 5);
}

#[test]
fn huge_and_tiny_coordinates() {
    let mut rng = Rng(6);
    let base = soup(&mut rng, 3000, 0.05);
    for (scale, offset) in [
        (1.0, Vec3::splat(1e6)),
        (1e6, Vec3::new(1e6, -3e6, 2e6)),
        (1e-4, Vec3::ZERO),
        (1e-4, Vec3::splat(1e-3)),
    ] {
        let prims = transform(&base, scale, offset);
        let t = build_ok(&prims);
        check_queries(&prims, &t, 800, 7);
    }
}

#[test]
fn flat_scenes_and_prims_in_split_planes() {
    let mut rng = Rng(8);
    // Everything in z = 0.
    let flat: Vec<BuildPrim> = soup(&mut rng, 3000, 0.05)
        .into_iter()
        .map(|p| match p {
            BuildPrim::Triangle(v) => BuildPrim::Triangle(v.map(|x| Vec3::new(x.x, x.y, 0.0))),
            s => s,
        })
        .collect();
    let t = build_ok(&flat);
    assert!(t.nodes.len() > 1, "a flat scene still splits in x and y");
    check_queries(&flat, &t, 2000, 9);
    // Axis-aligned quads on a lattice of planes (x, y and z = k/8) amid
    // a soup: their planes are exactly where the SAH likes to split.
    let mut grid = soup(&mut rng, 1000, 0.05);
    for k in 0..=8 {
        let c = k as f32 / 8.0;
        for j in 0..8 {
            let (u0, u1) = (j as f32 / 8.0, (j as f32 + 0.7) / 8.0);
            for a in 0..3 {
                let pt = |u: f32, w: f32| {
                    let mut p = Vec3::ZERO;
                    p[a] = c;
                    p[(a + 1) % 3] = u;
                    p[(a + 2) % 3] = w;
                    p
                };
                grid.push(BuildPrim::Triangle([pt(u0, 0.1), pt(u1, 0.1), pt(u1, 0.9)]));
                grid.push(BuildPrim::Triangle([pt(u0, 0.1), pt(u1, 0.9), pt(u0, 0.9)]));
            }
        }
    }
    let t = build_ok(&grid);
    check_queries(&grid, &t, 3000, 10);
}

#[test]
fn mixed_spheres_and_triangles_and_soup() {
    let mut rng = Rng(11);
    let mut prims = soup(&mut rng, 4000, 0.08);
    for _ in 0..500 {
        prims.push(BuildPrim::Sphere {
            center: rng.v(),
            radius: 0.002 + 0.05 * rng.f(),
        });
    }
    prims.push(BuildPrim::Sphere {
        center: Vec3::splat(0.5),
        radius: 0.3,
    });
    let t = build_ok(&prims);
    assert!(t.stats.prim_refs >= t.stats.leaves - t.stats.empty_leaves);
    check_queries(&prims, &t, 4000, 12);
}

#[test]
fn cow_queries_and_sah_quality() {
    let prims = cow();
    assert_eq!(prims.len(), 5804);
    let t = build_ok(&prims);
    let leaf = KdTree::single_leaf(&prims);
    leaf.validate(&prims).unwrap();
    let s = t.stats;
    assert!(
        s.sah_cost < 0.02 * leaf.stats.sah_cost,
        "SAH cost {} vs single leaf {}",
        s.sah_cost,
        leaf.stats.sah_cost
    );
    assert!(s.mean_prims_per_leaf < 6.0, "{s:?}");
    assert!(s.empty_leaves > 0 && s.leaves > 500, "{s:?}");
    assert!(s.prim_refs < 4 * prims.len(), "{s:?}");
    assert!(t.max_depth > 10 && t.max_depth < 40, "{s:?}");
    check_queries(&prims, &t, 6000, 13);
    // Binning trades tree quality for build time, most on a model on a
    // floor ten times its size (as the shipped scenes): measured +9 % here.
    // A broken binned search (wrong counts or costs) does far worse.
    let mut on_floor = prims.clone();
    let b = on_floor.iter().fold(kdray::math::Aabb::EMPTY, |b, p| match p {
        BuildPrim::Triangle(v) => b.union(&kdray::math::Aabb::from_points(v)),
        _ => b,
    });
    let (c, r) = ((b.min + b.max) * 0.5, 5.0 * b.extent().max_element());
    let corner = |x: f32, z: f32| Vec3::new(c.x + x * r, b.min.y, c.z + z * r);
    on_floor.push(BuildPrim::Triangle([
        corner(-1.0, -1.0),
        corner(1.0, -1.0),
        corner(1.0, 1.0),
    ]));
    on_floor.push(BuildPrim::Triangle([
        corner(-1.0, -1.0),
        corner(1.0, 1.0),
        corner(-1.0, 1.0),
    ]));
    let sah = |method| {
        let opts = BuildOptions {
            method,
            ..Default::default()
        };
        KdTree::build(&on_floor, &opts).stats.sah_cost
    };
    let (exact, binned) = (sah(BuildMethod::Exact), sah(BuildMethod::Binned));
    eprintln!("cow on a floor: SAH cost exact {exact:.3}, binned {binned:.3}");
    assert!(binned <= 1.15 * exact, "binned SAH cost {binned} vs exact {exact}");
    // Traversal really prunes: far fewer tests than brute force.
    let mut rng = Rng(14);
    let mut st = TraversalStats::default();
    let rs = rays(&t, &mut rng, 1000);
    for r in &rs {
        let wr = WatertightRay::new(r);
        t.intersect(r, f32::MAX, &mut st, |p, tb| hit(&prims[p as usize], r, &wr, tb));
    }
    assert!((st.prims_tested as usize) < rs.len() * prims.len() / 50, "{st:?}");
}

#[test]
fn deep_trees_and_the_depth_bound() {
    // Nested clusters: levels of tiny triangles in cubes shrinking by half
    // towards the origin. (Stopped at 13 levels: below that the triangles
    // are smaller than the ulps of the rays' coordinates and the watertight
    // test itself reports garbage hits for the brute-force reference.)
    let mut rng = Rng(15);
    let mut nested = Vec::new();
    for level in 0..13 {
        let s = 0.5f32.powi(level);
        for _ in 0..6000 {
            let c = rng.v() * s;
            let e = 0.01 * s;
            nested.push(BuildPrim::Triangle([
                c,
                c + Vec3::new(e, 0.0, 0.0),
                c + Vec3::new(0.0, e, e),
            ]));
        }
    }
    let t = build_ok(&nested);
    eprintln!("nested: {:?}", t.stats);
    assert!(t.max_depth >= 20 && t.max_depth <= MAX_DEPTH, "{:?}", t.stats);
    check_queries(&nested, &t, 1000, 18);
    // The bound is a safety net: nodes at the limit become leaves, the
    // tree stays valid, and max_depth reports the limit.
    for limit in [0, 1, 7, 20] {
        let opts = BuildOptions {
            max_depth: limit,
            ..Default::default()
        };
        let t = KdTree::build(&nested, &opts);
        t.validate(&nested).unwrap();
        assert_eq!(t.max_depth, limit);
    }
    // Many thin slivers in a small box.
    let slivers: Vec<BuildPrim> = (0..200_000)
        .map(|_| {
            let c = rng.v() * 1e-3;
            BuildPrim::Triangle([c, c + Vec3::new(1e-3, 0.0, 0.0), c + Vec3::new(1e-3, 1e-9, 1e-8)])
        })
        .collect();
    let t = build_ok(&slivers);
    eprintln!("slivers: {:?}", t.stats);
    check_queries(&slivers, &t, 300, 19);
}

/// The one test on the large mesh (the repo's `scenes/meshes/bunny00.obj`);
/// it fails, never skips, if the mesh is missing.
#[test]
fn bunny_builds_fast_and_validates() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/meshes/bunny00.obj");
    let prims = read_obj_triangles(&path).unwrap_or_else(|e| panic!("bunny00 is required: {e}"));
    assert_eq!(prims.len(), 75_408);
    let (t, dt) = time_build(&prims, &BuildOptions::default(), 3);
    eprintln!(
        "bunny00: {} tris, build {:.1} ms, {:?}",
        prims.len(),
        dt.as_secs_f64() * 1e3,
        t.stats
    );
    t.validate(&prims).unwrap();
    check_queries(&prims, &t, 3000, 17);
}

/// Hand-built tree: the root splits x at 0.5, the triangle lies in the above
/// child with one edge in the plane. A ray lying in the plane x = 0.5 (which
/// is also a face of the root box) must still reach it.
#[test]
fn ray_lying_in_split_plane_reaches_prims_touching_it() {
    use kdray::kdtree::{BuildStats, KdNode};
    let prims = [BuildPrim::Triangle([
        Vec3::new(0.5, 0.5, -1.0),
        Vec3::new(0.5, 0.5, 1.0),
        Vec3::new(1.0, 0.5, 0.0),
    ])];
    let mut tree = KdTree::build(&prims, &BuildOptions::default());
    tree.bounds.min.x = 0.0;
    tree.nodes = vec![KdNode::interior(0, 0.5, 2), KdNode::leaf(0, 0), KdNode::leaf(0, 1)];
    tree.prim_indices = vec![0];
    tree.max_depth = 1;
    tree.stats = BuildStats {
        nodes: 3,
        leaves: 2,
        empty_leaves: 1,
        prim_refs: 1,
        max_depth: 1,
        ..tree.stats
    };
    tree.validate(&prims).unwrap();
    let on_face = KdTree::build(&prims, &BuildOptions::default());
    for t in [&tree, &on_face] {
        for d in [
            Vec3::Y,
            Vec3::new(0.0, 1.0, 0.3).normalize(),
            Vec3::new(0.0, 1.0, -0.2).normalize(),
        ] {
            let ray = Ray::new(Vec3::new(0.5, 0.0, 0.0), d);
            let want = brute(&prims, &ray, f32::MAX);
            assert!(want.is_some(), "the edge hit is inclusive");
            let wr = WatertightRay::new(&ray);
            let got = t.intersect(&ray, f32::MAX, &mut TraversalStats::default(), |p, tb| {
                hit(&prims[p as usize], &ray, &wr, tb)
            });
            assert_eq!(got.map(|g| g.1), want, "{ray:?}");
        }
    }
    // Mirrored: the edge is on the root box's *max* x face.
    let mirrored = [BuildPrim::Triangle([
        Vec3::new(0.5, 0.5, -1.0),
        Vec3::new(0.5, 0.5, 1.0),
        Vec3::new(0.0, 0.5, 0.0),
    ])];
    let t = build_ok(&mirrored);
    let ray = Ray::new(Vec3::new(0.5, 0.0, 0.0), Vec3::Y);
    let wr = WatertightRay::new(&ray);
    let got = t.intersect(&ray, f32::MAX, &mut TraversalStats::default(), |p, tb| {
        hit(&mirrored[p as usize], &ray, &wr, tb)
    });
    assert_eq!(got.map(|g| g.1), brute(&mirrored, &ray, f32::MAX));
    assert!(got.is_some());
}
