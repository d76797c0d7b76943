//! Primitive–box overlap and clipping ("perfect splits").
