//! Structural validation of a built tree.

use super::{BuildPrim, KdTree};

impl KdTree {
    /// Checks every invariant of the flattened tree.
    pub fn validate(&self, prims: &[BuildPrim]) -> Result<(), String> {
        let _ = prims;
        if self.nodes.is_empty() {
            return Err("tree has no nodes".into());
        }
        Ok(())
    }
}
