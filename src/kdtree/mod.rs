//! SAH k-d tree over triangles and spheres: built on the CPU, flattened into
//! the exact arrays the GPU reads (`nodes`, `prim_indices`), traversed on the
//! CPU by the reference renderer.
//!
//! No wgpu and no scene types here: the builder sees only [`BuildPrim`]s.

pub mod bench;
mod binned;
mod build;
pub mod clip;
mod events;
pub mod packet;
mod traverse;
mod validate;

pub use build::{BuildStats, prim_bounds};
pub use packet::{LANES, LaneMask, Packet};
pub use traverse::TraversalStats;

use crate::math::{Aabb, Vec3};
use bytemuck::{Pod, Zeroable};

/// Hard bound on tree depth (root = depth 0). It is a safety net, not the
/// termination rule (the SAH decides where leaves go): a node at this depth
/// becomes a leaf whatever its cost. Traversal stacks are sized from the
/// tree's actual [`KdTree::max_depth`], which never exceeds this.
pub const MAX_DEPTH: u32 = 64;

/// How the builder chooses split planes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BuildMethod {
    /// The exact SAH event sweep of Wald & Havran at every node (`build.rs`):
    /// the default.
    #[default]
    Exact,
    /// Binned SAH at every node (`binned.rs`): about half the build time of
    /// the exact sweep on large scenes (`docs/bench/report.md`, Build table).
    /// Its trees are not reliably as good: their SAH cost is lower than the
    /// exact sweep's on some of the report's scenes and higher on others,
    /// by up to 12 % (refined_elephant). Hence opt-in
    /// (`kdray render --kd-build binned`). The earlier measurements behind
    /// this decision (render times, bin counts) are logged in
    /// `docs/bench/measurements.md`.
    Binned,
}

impl BuildMethod {
    /// Every method, with [`BuildMethod::name`] the command line's spelling.
    pub const ALL: [BuildMethod; 2] = [BuildMethod::Exact, BuildMethod::Binned];

    pub fn name(self) -> &'static str {
        match self {
            BuildMethod::Exact => "exact",
            BuildMethod::Binned => "binned",
        }
    }
}

/// Default [`BuildOptions::min_gain`].
///
/// Why a minimum gain: around a mesh vertex shared by k triangles the
/// geometry is self-similar, so the plain SAH finds a profitable split
/// through the vertex at *every* scale and subdivides down to ulp-sized
/// cells (and `MAX_DEPTH`) at each of the mesh's vertices. Each such split
/// saves about `P(node)`, which shrinks geometrically with depth. Without
/// the rule bunny00's fans drive every branch to depth 40–63 and 0.8 M nodes.
///
/// Why 1: larger gains give fewer nodes and faster builds, at no render
/// cost measurable on bunny_direct, but made the small dragknob scene render
/// slower on the CPU (figures: `docs/bench/measurements.md`).
pub const DEFAULT_MIN_GAIN: f32 = 1.0;

/// A primitive as the builder sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BuildPrim {
    Triangle([Vec3; 3]),
    Sphere { center: Vec3, radius: f32 },
}

/// SAH cost model and limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BuildOptions {
    /// Cost of one traversal step, relative to `intersect_cost`.
    pub traversal_cost: f32,
    /// Cost of one primitive intersection test.
    pub intersect_cost: f32,
    /// Fractional discount for splits with an empty child (pbrt: 0.5). The
    /// builder grants it only when the empty child spans at least 10 % of
    /// the node along the split axis (thin empty slivers get no bonus).
    pub empty_bonus: f32,
    /// Depth limit, clamped to [`MAX_DEPTH`].
    pub max_depth: u32,
    /// Exact sweep or binned SAH (see [`BuildMethod`]).
    pub method: BuildMethod,
    /// SAH termination margin: a node splits only if the split lowers the
    /// whole tree's expected cost by at least this many primitive tests in
    /// a leaf of typical size (`C_split < C_leaf − min_gain·K_I·P_typical /
    /// P(node)`, `P_typical` = 1/N or the median primitive box's
    /// probability if smaller). See [`DEFAULT_MIN_GAIN`].
    pub min_gain: f32,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            traversal_cost: 1.0,
            intersect_cost: 1.5,
            empty_bonus: 0.2,
            max_depth: MAX_DEPTH,
            method: BuildMethod::Exact,
            min_gain: DEFAULT_MIN_GAIN,
        }
    }
}

crate::wgsl_mirror! {
    /// One flattened node, 8 bytes, as in pbrt (`shaders/kdtree.wgsl` reads the
    /// same two words with the same accessor names).
    ///
    /// Bit layout of `flags`:
    /// - bits 0–1: split axis (0 = x, 1 = y, 2 = z) for interior nodes, 3 for leaves;
    /// - bits 2–31: interior: index of the *above* child (the below child is the
    ///   next node, `self + 1`); leaf: number of primitives.
    ///
    /// `data`: interior: split position (`f32` bits); leaf: offset of the leaf's
    /// first entry in [`KdTree::prim_indices`].
    #[derive(Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
    pub struct KdNode {
        pub data: u32,
        pub flags: u32,
    }
}

const _: () = assert!(std::mem::size_of::<KdNode>() == 8);

impl KdNode {
    /// `flags & AXIS_MASK`: the split axis (0, 1, 2), or [`KdNode::LEAF`].
    pub const AXIS_MASK: u32 = 3;
    pub const LEAF: u32 = 3;
    /// `flags >> CHILD_SHIFT`: the above child (interior) or the primitive
    /// count (leaf). Both constants are generated into the WGSL prelude
    /// (`KD_AXIS_MASK`, `KD_LEAF`, `KD_CHILD_SHIFT`).
    pub const CHILD_SHIFT: u32 = 2;

    pub fn interior(axis: u32, split: f32, above_child: u32) -> Self {
        debug_assert!(axis < 3 && above_child < (1 << 30));
        KdNode {
            data: split.to_bits(),
            flags: axis | (above_child << Self::CHILD_SHIFT),
        }
    }

    pub fn leaf(first_prim: u32, count: u32) -> Self {
        debug_assert!(count < (1 << 30));
        KdNode {
            data: first_prim,
            flags: Self::LEAF | (count << Self::CHILD_SHIFT),
        }
    }

    pub fn is_leaf(&self) -> bool {
        self.flags & Self::AXIS_MASK == Self::LEAF
    }

    pub fn axis(&self) -> usize {
        (self.flags & Self::AXIS_MASK) as usize
    }

    pub fn split(&self) -> f32 {
        f32::from_bits(self.data)
    }

    pub fn above_child(&self) -> u32 {
        self.flags >> Self::CHILD_SHIFT
    }

    pub fn prim_count(&self) -> u32 {
        self.flags >> Self::CHILD_SHIFT
    }

    pub fn prim_offset(&self) -> u32 {
        self.data
    }
}

impl std::fmt::Debug for KdNode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.is_leaf() {
            write!(
                f,
                "Leaf {{ offset: {}, count: {} }}",
                self.prim_offset(),
                self.prim_count()
            )
        } else {
            write!(
                f,
                "Interior {{ axis: {}, split: {}, above: {} }}",
                self.axis(),
                self.split(),
                self.above_child()
            )
        }
    }
}

/// A built, flattened k-d tree.
#[derive(Clone, Debug)]
pub struct KdTree {
    /// Nodes in depth-first order; `nodes[0]` is the root. Never empty (an
    /// empty scene has one empty leaf).
    pub nodes: Vec<KdNode>,
    /// Primitive ids referenced by leaves (a primitive appears once per leaf
    /// it overlaps).
    pub prim_indices: Vec<u32>,
    /// Bounds of the root node (all primitives). Empty for an empty tree.
    pub bounds: Aabb,
    /// Deepest leaf (root = 0). `≤ MAX_DEPTH`; a traversal stack of
    /// `max_depth` entries can never overflow.
    pub max_depth: u32,
    pub stats: BuildStats,
}
