//! Ray queries against a prepared scene on the CPU: k-d tree or brute force,
//! triangles and spheres by primitive id, and area lights.

use crate::geometry::{WatertightPacket, WatertightRay, intersect_sphere, intersect_triangle};
use crate::kdtree::{KdTree, LANES, LaneMask, Packet, TraversalStats};
use crate::math::{Ray, Vec2, Vec3, hit_point_error};
use crate::render::PreparedScene;
use crate::scene::{AreaFrame, AreaLight, Bsdf, Light, Scene};

/// An area light hit ([`SceneQuery::light_hit`]): the light's index in
/// `scene.lights`, the distance, and whether the ray met its front (the
/// side it emits to; from behind it is black).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightHit {
    pub index: usize,
    pub t: f32,
    pub front: bool,
}

/// A surface hit with everything shading needs.
#[derive(Clone, Copy, Debug)]
pub struct SceneHit {
    pub t: f32,
    pub prim: u32,
    pub material: u32,
    /// Unit geometric normal, facing the incoming ray.
    pub n_geom: Vec3,
    /// Unit shading normal, on the same side as `n_geom`.
    pub n_shading: Vec3,
    /// True when the ray hit the outside (triangles: the side their winding
    /// normal points to).
    pub front_face: bool,
    /// Bound on the distance of `ray.at(t)` from the surface
    /// ([`hit_point_error`]): new rays start this far off it.
    pub p_err: f32,
    /// Texture coordinates at the hit: triangles with `uv` in a scene that
    /// has textures ([`Scene::uses_textures`]), else `None`.
    pub uv: Option<Vec2>,
}

impl SceneQuery<'_> {
    /// The material at `hit`, texture applied ([`Scene::material_at`]).
    #[inline]
    pub fn material(&self, hit: &SceneHit) -> Bsdf {
        self.scene.material_at(hit.material, hit.uv)
    }
}

/// Closest-hit and any-hit queries over one prepared scene.
pub struct SceneQuery<'a> {
    pub scene: &'a Scene,
    tree: Option<&'a KdTree>,
    /// Each light's hit-test frame (`None` for point lights), computed once
    /// rather than per ray.
    area_frames: Vec<Option<AreaFrame>>,
    /// [`Scene::uses_textures`]: whether hits need texture coordinates.
    textured: bool,
    /// [`Scene::uses_alpha`]: whether candidate hits are alpha-tested.
    alpha: bool,
    /// [`Scene::uses_normal_maps`]: whether hits perturb shading normals.
    normal_maps: bool,
    /// Each triangle's vertices alone (36 bytes against a [`Triangle`]'s
    /// 176 with its normals, texture coordinates and material): what the
    /// traversal's triangle tests read. On bunny00 a test's first load of
    /// `Triangle::v` was a sixth of a packet walk's time (a cache miss);
    /// the compact copy keeps the tested vertices in fewer cache lines.
    ///
    /// [`Triangle`]: crate::scene::Triangle
    verts: Vec<[Vec3; 3]>,
}

impl<'a> SceneQuery<'a> {
    pub fn new(prepared: &'a PreparedScene) -> Self {
        let area_frames = AreaFrame::of_lights(&prepared.scene.lights);
        SceneQuery {
            textured: prepared.scene.uses_textures(),
            alpha: prepared.scene.uses_alpha(),
            normal_maps: prepared.scene.uses_normal_maps(),
            verts: prepared.scene.triangles.iter().map(|t| t.v).collect(),
            scene: &prepared.scene,
            tree: prepared.tree.as_ref(),
            area_frames,
        }
    }

    /// [`Scene::uses_textures`]: whether hits carry texture coordinates.
    pub fn textured(&self) -> bool {
        self.textured
    }

    /// [`Scene::uses_alpha`]: whether candidate hits are alpha-tested.
    pub fn alpha(&self) -> bool {
        self.alpha
    }

    /// Each light's hit-test frame (`None` for point lights), by light index.
    pub fn area_frames(&self) -> &[Option<AreaFrame>] {
        &self.area_frames
    }

    /// Hit distance of primitive `prim` in `(0, t_max)`.
    #[inline]
    fn prim_t(&self, prim: u32, ray: &Ray, wr: &WatertightRay, t_max: f32) -> Option<f32> {
        let nt = self.scene.triangles.len() as u32;
        if prim < nt {
            let h = intersect_triangle(wr, &self.verts[prim as usize], 0.0, t_max)?;
            // A cut-out is no hit (`crate::scene::alpha`): the traversal
            // goes on with its best distance unchanged. The coordinates
            // are `hit_record`'s interpolation at the same barycentrics.
            if self.alpha {
                let tri = &self.scene.triangles[prim as usize];
                let uv = if self.textured { tri.uv } else { None };
                let w = 1.0 - h.u - h.v;
                let uv = uv.map(|c| w * c[0] + h.u * c[1] + h.v * c[2]);
                if !self.scene.alpha_keeps(tri.material, uv, ray.origin, ray.dir, prim) {
                    return None;
                }
            }
            Some(h.t)
        } else {
            let s = &self.scene.spheres[(prim - nt) as usize];
            intersect_sphere(ray, s.center, s.radius, 0.0, t_max)
        }
    }

    /// Closest primitive hit in `(0, t_max)`, or `None`.
    pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<SceneHit> {
        self.intersect_counted(ray, t_max, &mut TraversalStats::default())
    }

    /// [`Self::intersect`], also counting traversal work (heatmap view).
    pub fn intersect_counted(&self, ray: &Ray, t_max: f32, stats: &mut TraversalStats) -> Option<SceneHit> {
        let wr = WatertightRay::new(ray);
        let found = match self.tree {
            Some(tree) => tree.intersect(ray, t_max, stats, |prim, t| self.prim_t(prim, ray, &wr, t)),
            None => {
                let mut best = None;
                let mut t_best = t_max;
                for prim in 0..self.scene.primitive_count() as u32 {
                    stats.prims_tested += 1;
                    if let Some(t) = self.prim_t(prim, ray, &wr, t_best) {
                        t_best = t;
                        best = Some((prim, t));
                    }
                }
                best
            }
        };
        found.map(|(prim, t)| self.hit_record(ray, &wr, prim, t))
    }

    /// True if anything blocks `ray` in `(0, t_max)`.
    pub fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        let wr = WatertightRay::new(ray);
        match self.tree {
            Some(tree) => tree.occluded(ray, t_max, &mut TraversalStats::default(), |prim, t| {
                self.prim_t(prim, ray, &wr, t).is_some()
            }),
            None => (0..self.scene.primitive_count() as u32).any(|prim| self.prim_t(prim, ray, &wr, t_max).is_some()),
        }
    }

    /// [`Self::intersect`] of each active lane of `rays` (bit `i` of
    /// `active`: ray `i`, each in `(0, t_max[i])`), as one packet through the
    /// k-d tree where the rays allow it ([`Packet::coherent`]), else one by
    /// one. Either way the hits are the single rays' bit for bit
    /// (`kdtree::packet`'s exactness rules; `tests/packets.rs`).
    pub fn intersect_packet(
        &self,
        rays: &[Ray; LANES],
        t_max: [f32; LANES],
        active: LaneMask,
    ) -> [Option<SceneHit>; LANES] {
        let packet = Packet {
            rays: *rays,
            t_max,
            active,
        };
        let single = |i: usize| {
            (active & (1 << i) != 0)
                .then(|| self.intersect(&rays[i], t_max[i]))
                .flatten()
        };
        let Some(tree) = self.tree.filter(|_| packet.coherent()) else {
            return std::array::from_fn(single);
        };
        let wr: [WatertightRay; LANES] = std::array::from_fn(|i| WatertightRay::new(&rays[i]));
        let wp = WatertightPacket::new(&wr);
        let nt = self.scene.triangles.len() as u32;
        let mut best = [u32::MAX; LANES];
        let mut t_best = t_max;
        let walk = tree.intersect_packet(&packet, &mut t_best, |prim, lanes, t_best| {
            let mut todo = if prim < nt {
                lanes & !wp.rejects(&self.verts[prim as usize])
            } else {
                lanes
            };
            while todo != 0 {
                let i = todo.trailing_zeros() as usize;
                todo &= todo - 1;
                if let Some(t) = self.prim_t(prim, &rays[i], &wr[i], t_best[i])
                    && t < t_best[i]
                {
                    t_best[i] = t;
                    best[i] = prim;
                }
            }
            0
        });
        std::array::from_fn(|i| {
            if walk.retrace & (1 << i) != 0 {
                single(i)
            } else {
                (best[i] != u32::MAX).then(|| self.hit_record(&rays[i], &wr[i], best[i], t_best[i]))
            }
        })
    }

    /// [`Self::occluded`] of each active lane of `rays` as one packet (any
    /// directions: occlusion does not depend on the order cells are
    /// visited in): bit `i` set when ray `i` is blocked in `(0, t_max[i])`.
    pub fn occluded_packet(&self, rays: &[Ray; LANES], t_max: [f32; LANES], active: LaneMask) -> LaneMask {
        let Some(tree) = self.tree else {
            return (0..LANES)
                .filter(|&i| active & (1 << i) != 0 && self.occluded(&rays[i], t_max[i]))
                .fold(0, |m, i| m | 1 << i);
        };
        let wr: [WatertightRay; LANES] = std::array::from_fn(|i| WatertightRay::new(&rays[i]));
        let wp = WatertightPacket::new(&wr);
        let nt = self.scene.triangles.len() as u32;
        let packet = Packet {
            rays: *rays,
            t_max,
            active,
        };
        tree.occluded_packet(&packet, |prim, lanes, t_max| {
            let mut todo = if prim < nt {
                lanes & !wp.rejects(&self.verts[prim as usize])
            } else {
                lanes
            };
            let mut hit = 0;
            while todo != 0 {
                let i = todo.trailing_zeros() as usize;
                todo &= todo - 1;
                if self.prim_t(prim, &rays[i], &wr[i], t_max[i]).is_some() {
                    hit |= 1 << i;
                }
            }
            hit
        })
    }

    fn hit_record(&self, ray: &Ray, wr: &WatertightRay, prim: u32, t: f32) -> SceneHit {
        let nt = self.scene.triangles.len() as u32;
        let mut uv = None;
        let (outward, shading, material, magnitude) = if prim < nt {
            let tri = &self.scene.triangles[prim as usize];
            let magnitude = tri.v[0].abs().max(tri.v[1].abs()).max(tri.v[2].abs()).max_element();
            let n_g = tri.geometric_normal().normalize();
            let tex = if self.textured { tri.uv } else { None };
            // Barycentrics, recomputed only for the closest hit and only
            // when something is interpolated.
            let (u, v) = if tri.normals.is_some() || tex.is_some() {
                intersect_triangle(wr, &tri.v, 0.0, f32::MAX).map_or((0.0, 0.0), |h| (h.u, h.v))
            } else {
                (0.0, 0.0)
            };
            let w = 1.0 - u - v;
            let mut n_s = match tri.normals {
                Some(n) => (w * n[0] + u * n[1] + v * n[2]).normalize_or(n_g),
                None => n_g,
            };
            uv = tex.map(|t| w * t[0] + u * t[1] + v * t[2]);
            // The normal map, in the outward frame (flipped to the ray's
            // side below with the rest: `scene::normal_map`, back faces).
            if let (true, Some(uv)) = (self.normal_maps, uv) {
                n_s = self.scene.normal_mapped(tri, n_s, n_g, -ray.dir, (u, v), uv);
            }
            (n_g, n_s, tri.material, magnitude)
        } else {
            let s = &self.scene.spheres[(prim - nt) as usize];
            let n = ((ray.at(t) - s.center) / s.radius).normalize_or(Vec3::Z);
            (n, n, s.material, s.center.abs().max_element() + s.radius)
        };
        let front_face = ray.dir.dot(outward) < 0.0;
        let n_geom = if front_face { outward } else { -outward };
        let n_shading = if shading.dot(n_geom) < 0.0 { -shading } else { shading };
        SceneHit {
            t,
            prim,
            material,
            n_geom,
            n_shading,
            front_face,
            p_err: hit_point_error(ray.origin, ray.dir, t, magnitude),
            uv,
        }
    }

    /// Radiance of the closest area light hit from its front in
    /// `(0, t_max)`, if any (lights are not in the k-d tree).
    pub fn area_light_hit(&self, ray: &Ray, t_max: f32) -> Option<Vec3> {
        self.light_hit(ray, t_max, None)
            .map(|h| match self.scene.lights[h.index] {
                Light::Area(AreaLight { radiance, .. }) if h.front => radiance,
                _ => Vec3::ZERO,
            })
    }

    /// The closest area light hit in `(0, t_max)`, from either side (an area
    /// light is an opaque panel that emits from its front only), leaving
    /// out light `except` (the one a shadow ray is aimed at).
    pub fn light_hit(&self, ray: &Ray, t_max: f32, except: Option<usize>) -> Option<LightHit> {
        let mut best = None;
        let mut t_best = t_max;
        for (i, (light, frame)) in self.scene.lights.iter().zip(&self.area_frames).enumerate() {
            if let (Light::Area(AreaLight { corner, .. }), Some(frame)) = (*light, frame) {
                if except == Some(i) {
                    continue;
                }
                let denom = ray.dir.dot(frame.normal);
                // Parallel, or a degenerate light (zero normal).
                if denom.is_nan() || denom == 0.0 {
                    continue;
                }
                let t = (corner - ray.origin).dot(frame.normal) / denom;
                if !(t > 0.0 && t < t_best) {
                    continue;
                }
                let (s, r) = frame.coords(ray.at(t) - corner);
                if (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&r) {
                    t_best = t;
                    best = Some(LightHit {
                        index: i,
                        t,
                        front: denom < 0.0,
                    });
                }
            }
        }
        best
    }
}
