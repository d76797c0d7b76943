//! CPU traversal (front-to-back, explicit stack; the WGSL twin is
//! `shaders/kdtree.wgsl`).

use super::{KdTree, MAX_DEPTH};
use crate::math::{Aabb, MIN_DIR_COMPONENT, Ray, SLAB_SHRINK, SLAB_WIDEN, Vec3, safe_inverse};
use arrayvec::ArrayVec;

/// Per-ray traversal counters (for the heatmap debug view and benchmarks).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TraversalStats {
    pub nodes_visited: u32,
    pub prims_tested: u32,
}

/// The ray's interval inside the root box: `Aabb::clip_ray`, except that an
/// axis the ray is parallel to (`|d| < MIN_DIR_COMPONENT`) only checks that
/// the origin is inside that slab. (`clip_ray` multiplies `0 ·
/// 1/MIN_DIR_COMPONENT` there, which gives `t_far = 0` for a ray lying
/// exactly in a face plane of the box and loses the whole ray.)
#[inline]
pub(super) fn clip_root(b: &Aabb, ray: &Ray, inv: Vec3, t_max: f32) -> Option<(f32, f32)> {
    let (mut t0, mut t1) = (0.0f32, t_max);
    for a in 0..3 {
        if ray.dir[a].abs() < MIN_DIR_COMPONENT {
            if ray.origin[a] < b.min[a] || ray.origin[a] > b.max[a] {
                return None;
            }
            continue;
        }
        let ta = (b.min[a] - ray.origin[a]) * inv[a];
        let tb = (b.max[a] - ray.origin[a]) * inv[a];
        t0 = t0.max(ta.min(tb) * SLAB_SHRINK);
        t1 = t1.min(ta.max(tb) * SLAB_WIDEN);
    }
    (t0 <= t1).then_some((t0, t1))
}

#[derive(Clone, Copy)]
struct StackEntry {
    node: u32,
    t_min: f32,
    t_max: f32,
}

impl KdTree {
    /// Closest hit along `ray` in `(0, t_max)`. `test(prim, t_best)` is called
    /// for candidate primitives and returns the primitive's hit distance if it
    /// is closer than `t_best`. Returns `(prim, t)` of the closest hit.
    #[inline]
    pub fn intersect<F>(&self, ray: &Ray, t_max: f32, stats: &mut TraversalStats, mut test: F) -> Option<(u32, f32)>
    where
        F: FnMut(u32, f32) -> Option<f32>,
    {
        let mut best: Option<(u32, f32)> = None;
        let mut t_best = t_max;
        self.walk(ray, t_max, stats, |prim, _| {
            if let Some(t) = test(prim, t_best)
                && t < t_best
            {
                t_best = t;
                best = Some((prim, t));
            }
            t_best
        });
        best
    }

    /// True if any primitive is hit in `(0, t_max)`; stops at the first.
    #[inline]
    pub fn occluded<F>(&self, ray: &Ray, t_max: f32, stats: &mut TraversalStats, mut test: F) -> bool
    where
        F: FnMut(u32, f32) -> bool,
    {
        let mut hit = false;
        self.walk(ray, t_max, stats, |prim, t| {
            if test(prim, t) {
                hit = true;
                return -1.0;
            }
            t
        });
        hit
    }

    /// Visits leaves front to back. `visit(prim, t_best)` returns the new
    /// closest distance, or a negative value to stop (any-hit).
    ///
    /// Each stack entry is a subtree with the ray's parametric interval
    /// `[t_min, t_max]` inside it. An entry is skipped (not the whole walk
    /// ended) when its `t_min` is beyond the best hit: a hit found in one
    /// leaf may lie beyond that leaf's interval (primitives straddle
    /// leaves), so traversal only ever discards cells that start after it.
    /// Skipping rather than returning matters because entries pushed for a
    /// ray starting on a split plane share the same interval and are not in
    /// front-to-back order with the cells below them.
    ///
    /// Interior node, split `s` on axis `a`, ray origin `o = origin[a]`:
    /// - `o == s`: the ray starts on the plane. Visit the side its direction
    ///   points to first, then the other over the same interval: a ray
    ///   (nearly) parallel to the plane runs inside it and may hit
    ///   primitives that only touch the plane from the other side.
    /// - otherwise with `t = (s - o)/d[a]` (finite: `safe_inverse`): the
    ///   origin side first; only it if the plane is behind (`t ≤ 0`) or past
    ///   the interval, only the far side if `t < t_min`, else both, split
    ///   at `t`; every comparison and split widened by `t`'s rounding error
    ///   (`SLAB_WIDEN`, `SLAB_SHRINK`), so the cell intervals contain the
    ///   exact ones.
    fn walk<V>(&self, ray: &Ray, t_max: f32, stats: &mut TraversalStats, mut visit: V)
    where
        V: FnMut(u32, f32) -> f32,
    {
        let inv = safe_inverse(ray.dir);
        let Some((mut t_min, mut t_cell_max)) = clip_root(&self.bounds, ray, inv, t_max) else {
            return;
        };
        let mut t_best = t_max;
        // Depth never exceeds MAX_DEPTH and each level pushes at most once,
        // so the pushes cannot fail. An `ArrayVec` leaves the slots it has
        // not pushed uninitialized: a zeroed `[StackEntry; 65]` was a
        // 780-byte memset per ray, 3 % of a CPU render (issue 29).
        let mut stack = ArrayVec::<StackEntry, { MAX_DEPTH as usize + 1 }>::new();
        let mut node = 0u32;
        loop {
            stats.nodes_visited += 1;
            let n = self.nodes[node as usize];
            if !n.is_leaf() {
                let axis = n.axis();
                let split = n.split();
                let o = ray.origin[axis];
                let t_plane = (split - o) * inv[axis];
                let below_first = o < split || (o == split && ray.dir[axis] <= 0.0);
                let (first, second) = if below_first {
                    (node + 1, n.above_child())
                } else {
                    (n.above_child(), node + 1)
                };
                if o == split {
                    stack.push(StackEntry {
                        node: second,
                        t_min,
                        t_max: t_cell_max,
                    });
                    node = first;
                } else if t_plane <= 0.0 || t_plane * SLAB_SHRINK > t_cell_max {
                    node = first;
                } else if t_plane * SLAB_WIDEN < t_min {
                    node = second;
                } else {
                    // Both children, over intervals that overlap by the
                    // rounding error of `t_plane` (see SLAB_SHRINK).
                    stack.push(StackEntry {
                        node: second,
                        t_min: t_min.max(t_plane * SLAB_SHRINK),
                        t_max: t_cell_max,
                    });
                    node = first;
                    t_cell_max = t_cell_max.min(t_plane * SLAB_WIDEN);
                }
                continue;
            }
            let first = n.prim_offset() as usize;
            for &prim in &self.prim_indices[first..first + n.prim_count() as usize] {
                stats.prims_tested += 1;
                t_best = visit(prim, t_best);
                if t_best < 0.0 {
                    return;
                }
            }
            // Next entry that can still hold a closer hit.
            loop {
                let Some(e) = stack.pop() else {
                    return;
                };
                if e.t_min <= t_best {
                    node = e.node;
                    t_min = e.t_min;
                    t_cell_max = e.t_max;
                    break;
                }
            }
        }
    }
}
