//! Structural validation of a built tree.

use super::clip::{prim_box_overlap, prim_is_degenerate, prim_is_finite};
use super::{BuildPrim, KdTree, MAX_DEPTH, build::prim_bounds};
use crate::math::{Aabb, Vec3};

/// Per-axis tolerance for "touching the boundary": the builder's clipped
/// bounds carry a few ulps of rounding, so a primitive that enters a leaf by
/// less than this is not required there. Relative to the scene's coordinate
/// magnitude (ulps grow with it) and its size.
fn tolerance(root: &Aabb) -> f32 {
    let mag = root.min.abs().max(root.max.abs()).max_element();
    4e-6 * mag + 1e-6 * root.extent().max_element()
}

/// The box shrunk by `eps` on each side, or `None` when it is thinner than
/// `2·eps` on some axis (everything in it is within tolerance of a face).
/// An axis of zero extent stays as it is: the flat leaves of a flat scene
/// must still list the primitives lying in their plane.
fn shrink(b: &Aabb, eps: f32) -> Option<Aabb> {
    let mut s = *b;
    for a in 0..3 {
        let e = b.max[a] - b.min[a];
        if e > 2.0 * eps {
            s.min[a] += eps;
            s.max[a] -= eps;
        } else if e > 0.0 {
            return None;
        }
    }
    Some(s)
}

fn aabb_overlap(a: &Aabb, b: &Aabb) -> bool {
    a.min.cmple(b.max).all() && b.min.cmple(a.max).all()
}

impl KdTree {
    /// Checks every invariant of the flattened tree:
    /// - nodes are in depth-first order (below child = `self + 1`, above
    ///   child `> self`; a preorder walk visits indices `0, 1, 2, …`, so
    ///   every node is reachable exactly once);
    /// - interior splits are finite and inside (or on) their node box;
    /// - leaf ranges lie in `prim_indices`, every id is `< prims.len()`;
    /// - leaf depths `≤ max_depth ≤ MAX_DEPTH`, and `max_depth` is the
    ///   deepest leaf; node, leaf, empty-leaf and reference counts match
    ///   `stats`;
    /// - coverage: every primitive overlapping a leaf's box (shrunk by a
    ///   small tolerance, see [`tolerance`]) is listed in that leaf, tested
    ///   with Akenine-Möller's SAT (triangles) or Arvo (spheres); and every
    ///   non-degenerate finite primitive is listed in at least one leaf
    ///   (this catches primitives lying exactly in a split plane that were
    ///   dropped from both sides).
    ///
    /// Coverage is checked by one recursion-free walk that passes candidate
    /// lists down: only primitives overlapping a node (grown by the
    /// tolerance) are candidates for its children.
    pub fn validate(&self, prims: &[BuildPrim]) -> Result<(), String> {
        let nn = self.nodes.len();
        if nn == 0 {
            return Err("tree has no nodes".into());
        }
        if self.max_depth > MAX_DEPTH {
            return Err(format!("max_depth {} > MAX_DEPTH {MAX_DEPTH}", self.max_depth));
        }
        if self.stats.nodes != nn {
            return Err(format!("stats.nodes {} != {nn} nodes", self.stats.nodes));
        }
        if self.stats.max_depth != self.max_depth {
            return Err(format!(
                "stats.max_depth {} != max_depth {}",
                self.stats.max_depth, self.max_depth
            ));
        }
        if self.stats.prim_refs != self.prim_indices.len() {
            return Err(format!(
                "stats.prim_refs {} != {} prim_indices",
                self.stats.prim_refs,
                self.prim_indices.len()
            ));
        }
        let check_coverage = !self.bounds.is_empty();
        let eps = if check_coverage { tolerance(&self.bounds) } else { 0.0 };
        let grow = Vec3::splat(eps);
        let pb: Vec<Aabb> = prims.iter().map(prim_bounds).collect();
        let required: Vec<bool> = prims
            .iter()
            .map(|p| prim_is_finite(p) && !prim_is_degenerate(p))
            .collect();
        let mut seen = vec![false; prims.len()];
        // Stamp of the last leaf that listed each primitive.
        let mut stamp = vec![u32::MAX; prims.len()];

        let root_cands: Vec<u32> = if check_coverage {
            let g = Aabb::new(self.bounds.min - grow, self.bounds.max + grow);
            (0..prims.len() as u32)
                .filter(|&i| required[i as usize] && aabb_overlap(&pb[i as usize], &g))
                .collect()
        } else {
            Vec::new()
        };
        if check_coverage {
            let outside = required.iter().filter(|&&r| r).count() - root_cands.len();
            if outside > 0 {
                return Err(format!("{outside} primitives lie outside the root bounds"));
            }
        }
        struct Item {
            node: u32,
            bounds: Aabb,
            depth: u32,
            cands: Vec<u32>,
        }
        let mut stack = vec![Item {
            node: 0,
            bounds: self.bounds,
            depth: 0,
            cands: root_cands,
        }];
        let mut pool: Vec<Vec<u32>> = Vec::new();
        let mut expected = 0u32;
        let (mut leaves, mut empty, mut refs, mut deepest) = (0usize, 0usize, 0usize, 0u32);
        while let Some(it) = stack.pop() {
            let i = it.node;
            if i != expected {
                return Err(format!("node {i} visited where preorder expects {expected}"));
            }
            expected += 1;
            let n = self.nodes[i as usize];
            if n.is_leaf() {
                leaves += 1;
                deepest = deepest.max(it.depth);
                if it.depth > self.max_depth {
                    return Err(format!("leaf {i} at depth {} > max_depth {}", it.depth, self.max_depth));
                }
                let (off, cnt) = (n.prim_offset() as usize, n.prim_count() as usize);
                if off + cnt > self.prim_indices.len() {
                    return Err(format!(
                        "leaf {i} range {off}..{} beyond {} prim_indices",
                        off + cnt,
                        self.prim_indices.len()
                    ));
                }
                empty += (cnt == 0) as usize;
                refs += cnt;
                for &p in &self.prim_indices[off..off + cnt] {
                    if p as usize >= prims.len() {
                        return Err(format!("leaf {i} lists prim {p} ≥ {}", prims.len()));
                    }
                    stamp[p as usize] = i;
                    seen[p as usize] = true;
                }
                if let Some(s) = shrink(&it.bounds, eps).filter(|_| check_coverage) {
                    for &p in &it.cands {
                        let pu = p as usize;
                        if stamp[pu] != i && aabb_overlap(&pb[pu], &s) && prim_box_overlap(&prims[pu], &s) {
                            return Err(format!(
                                "prim {p} overlaps leaf {i} (box {:?}, depth {}) but is not listed there",
                                it.bounds, it.depth
                            ));
                        }
                    }
                }
                let mut c = it.cands;
                c.clear();
                pool.push(c);
                continue;
            }
            let axis = n.axis();
            let split = n.split();
            let below = i + 1;
            let above = n.above_child();
            if below as usize >= nn || above as usize >= nn || above <= below {
                return Err(format!(
                    "interior {i}: children {below}/{above} out of range or order ({nn} nodes)"
                ));
            }
            if it.depth + 1 > MAX_DEPTH {
                return Err(format!(
                    "interior {i} at depth {} has children beyond MAX_DEPTH",
                    it.depth
                ));
            }
            if !split.is_finite() || split < it.bounds.min[axis] || split > it.bounds.max[axis] {
                return Err(format!(
                    "interior {i}: split {split} on axis {axis} outside node box {:?}",
                    it.bounds
                ));
            }
            let mut lb = it.bounds;
            lb.max[axis] = split;
            let mut rb = it.bounds;
            rb.min[axis] = split;
            let mut lc = pool.pop().unwrap_or_default();
            let mut rc = pool.pop().unwrap_or_default();
            if check_coverage {
                let lg = Aabb::new(lb.min - grow, lb.max + grow);
                let rg = Aabb::new(rb.min - grow, rb.max + grow);
                for &p in &it.cands {
                    let pu = p as usize;
                    if aabb_overlap(&pb[pu], &lg) && prim_box_overlap(&prims[pu], &lg) {
                        lc.push(p);
                    }
                    if aabb_overlap(&pb[pu], &rg) && prim_box_overlap(&prims[pu], &rg) {
                        rc.push(p);
                    }
                }
            }
            let mut c = it.cands;
            c.clear();
            pool.push(c);
            // Push above first so below (node i + 1) is visited next.
            stack.push(Item {
                node: above,
                bounds: rb,
                depth: it.depth + 1,
                cands: rc,
            });
            stack.push(Item {
                node: below,
                bounds: lb,
                depth: it.depth + 1,
                cands: lc,
            });
        }
        if expected as usize != nn {
            return Err(format!(
                "{} of {nn} nodes unreachable from the root",
                nn - expected as usize
            ));
        }
        if deepest != self.max_depth {
            return Err(format!(
                "deepest leaf is at {deepest}, max_depth says {}",
                self.max_depth
            ));
        }
        if leaves != self.stats.leaves || empty != self.stats.empty_leaves {
            return Err(format!(
                "{leaves} leaves ({empty} empty), stats say {} ({})",
                self.stats.leaves, self.stats.empty_leaves
            ));
        }
        if refs != self.prim_indices.len() {
            return Err(format!(
                "leaves reference {refs} entries, prim_indices holds {}",
                self.prim_indices.len()
            ));
        }
        if check_coverage && let Some(p) = (0..prims.len()).find(|&p| required[p] && !seen[p]) {
            return Err(format!("prim {p} ({:?}) is in no leaf", prims[p]));
        }
        Ok(())
    }
}
