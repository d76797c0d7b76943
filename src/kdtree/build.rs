//! Tree construction. (Skeleton: a single leaf holding every primitive; the
//! SAH builder replaces it.)

use super::{BuildOptions, BuildPrim, KdNode, KdTree};
use crate::math::{Aabb, Vec3};

/// Figures of a built tree (also reported by `--stats-json` and `kdray bench`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BuildStats {
    pub nodes: usize,
    pub leaves: usize,
    pub empty_leaves: usize,
    /// Total primitive references in leaves (≥ primitive count: straddlers
    /// are referenced once per leaf).
    pub prim_refs: usize,
    pub max_depth: u32,
    /// SAH cost of the whole tree under the build's cost model.
    pub sah_cost: f64,
    pub mean_prims_per_leaf: f64,
}

/// Bounds of one build primitive.
pub fn prim_bounds(p: &BuildPrim) -> Aabb {
    match *p {
        BuildPrim::Triangle(v) => Aabb::from_points(&v),
        BuildPrim::Sphere { center, radius } => {
            let r = Vec3::splat(radius.max(0.0));
            Aabb::new(center - r, center + r)
        }
    }
}

impl KdTree {
    /// Builds the tree over `prims` (primitive id = index in the slice).
    pub fn build(prims: &[BuildPrim], opts: &BuildOptions) -> KdTree {
        let _ = opts;
        Self::single_leaf(prims)
    }

    /// A tree of one leaf holding every primitive: brute force through the
    /// same interface (used for `--accel none` on the GPU).
    pub fn single_leaf(prims: &[BuildPrim]) -> KdTree {
        let bounds = prims.iter().fold(Aabb::EMPTY, |b, p| b.union(&prim_bounds(p)));
        let n = prims.len();
        KdTree {
            nodes: vec![KdNode::leaf(0, n as u32)],
            prim_indices: (0..n as u32).collect(),
            bounds,
            max_depth: 0,
            stats: BuildStats {
                nodes: 1,
                leaves: 1,
                empty_leaves: (n == 0) as usize,
                prim_refs: n,
                max_depth: 0,
                sah_cost: n as f64,
                mean_prims_per_leaf: n as f64,
            },
        }
    }
}
