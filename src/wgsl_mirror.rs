//! Rust structs mirrored by WGSL structs of the same name and members.
//!
//! A mirrored struct is declared through [`crate::wgsl_mirror!`], which adds
//! `#[repr(C)]` and implements [`WgslMirror`] from the declaration itself:
//! the member names and their `offset_of!` are read from the fields as
//! written, so the layout test (`gpu::layout::tests`) compares the WGSL
//! module against the Rust definitions, not against a copied list.

/// A `#[repr(C)]` struct with a WGSL twin (same name, same members in the
/// same order, same offsets). Implemented by [`crate::wgsl_mirror!`] only.
pub trait WgslMirror: bytemuck::Pod {
    /// The struct's name, in Rust and in WGSL.
    const NAME: &'static str;
    /// Each member's name and byte offset, in declaration order.
    const MEMBERS: &'static [(&'static str, usize)];
}

/// The layout of one mirrored struct: its name, size and members.
#[derive(Clone, Copy, Debug)]
pub struct MirrorLayout {
    pub name: &'static str,
    pub size: usize,
    pub members: &'static [(&'static str, usize)],
}

impl MirrorLayout {
    pub fn of<T: WgslMirror>() -> Self {
        MirrorLayout {
            name: T::NAME,
            size: std::mem::size_of::<T>(),
            members: T::MEMBERS,
        }
    }
}

/// Declares a `#[repr(C)]` struct (all fields `pub`) and its [`WgslMirror`]
/// implementation. Attributes (docs, derives) pass through.
#[macro_export]
macro_rules! wgsl_mirror {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $($(#[$fmeta:meta])* pub $field:ident : $ty:ty),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[repr(C)]
        pub struct $name {
            $($(#[$fmeta])* pub $field: $ty),*
        }

        impl $crate::wgsl_mirror::WgslMirror for $name {
            const NAME: &'static str = stringify!($name);
            const MEMBERS: &'static [(&'static str, usize)] =
                &[$((stringify!($field), ::std::mem::offset_of!($name, $field))),*];
        }
    };
}
