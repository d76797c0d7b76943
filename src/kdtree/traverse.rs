//! CPU traversal (front-to-back, explicit stack; the WGSL twin is
//! `shaders/kdtree.wgsl`).

use super::{KdTree, MAX_DEPTH};
use crate::math::{Ray, safe_inverse};

/// Per-ray traversal counters (for the heatmap debug view and benchmarks).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TraversalStats {
    pub nodes_visited: u32,
    pub prims_tested: u32,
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
    /// closest distance; traversal stops once it is before the current
    /// cell's entry (nothing behind can be closer) or negative (any-hit).
    fn walk<V>(&self, ray: &Ray, t_max: f32, stats: &mut TraversalStats, mut visit: V)
    where
        V: FnMut(u32, f32) -> f32,
    {
        let inv = safe_inverse(ray.dir);
        let Some((mut t_min, mut t_cell_max)) = self.bounds.clip_ray(ray.origin, inv, 0.0, t_max) else {
            return;
        };
        let mut t_best = t_max;
        let mut stack = [StackEntry {
            node: 0,
            t_min: 0.0,
            t_max: 0.0,
        }; MAX_DEPTH as usize + 1];
        let mut sp = 0usize;
        let mut node = 0u32;
        loop {
            // Bail out if we found a hit closer than the current node.
            if t_best < t_min {
                return;
            }
            stats.nodes_visited += 1;
            let n = self.nodes[node as usize];
            if !n.is_leaf() {
                let axis = n.axis();
                let split = n.split();
                let o = ray.origin[axis];
                let t_plane = (split - o) * inv[axis];
                // The child holding the origin side comes first; a ray
                // starting exactly on the plane goes by its direction.
                let below_first = o < split || (o == split && ray.dir[axis] <= 0.0);
                let (first, second) = if below_first {
                    (node + 1, n.above_child())
                } else {
                    (n.above_child(), node + 1)
                };
                if t_plane > t_cell_max || t_plane <= 0.0 {
                    node = first;
                } else if t_plane < t_min {
                    node = second;
                } else {
                    stack[sp] = StackEntry {
                        node: second,
                        t_min: t_plane,
                        t_max: t_cell_max,
                    };
                    sp += 1;
                    node = first;
                    t_cell_max = t_plane;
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
            if sp == 0 {
                return;
            }
            sp -= 1;
            let e = stack[sp];
            node = e.node;
            t_min = e.t_min;
            t_cell_max = e.t_max;
        }
    }
}
