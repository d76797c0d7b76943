//! The bytes behind a glTF document: its buffers (GLB chunk, data URIs,
//! files next to it, each checked to hold its declared length) and the
//! accessor checks that run before the `gltf` crate's reader touches them.

use super::*;
/// The buffers' bytes: the GLB blob, data URIs, or files next to `file`
/// (regular files only: a URI naming a device or FIFO would hang), each
/// checked to hold its declared length.
pub(super) fn load_buffers(
    document: &gltf::Document,
    mut blob: Option<Vec<u8>>,
    file: &Path,
    base: Option<&Path>,
) -> Result<Vec<Vec<u8>>, SceneError> {
    let err = |m: String| SceneError::in_file(file, m);
    let mut out = Vec::new();
    for buffer in document.buffers() {
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => blob.take().ok_or_else(|| {
                err(format!(
                    "buffer {} refers to a GLB binary chunk the file lacks",
                    buffer.index()
                ))
            })?,
            gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => {
                gltf::buffer::Data::from_source_and_blob(buffer.source(), None, &mut None)
                    .map_err(|e| err(format!("buffer {}: cannot decode its data URI: {e}", buffer.index())))?
                    .0
            }
            gltf::buffer::Source::Uri(uri) => {
                let Some(base) = base else {
                    return Err(err(format!(
                        "buffer {}: external buffer `{uri}` not available here",
                        buffer.index()
                    )));
                };
                if uri.contains("://") {
                    return Err(err(format!(
                        "buffer {}: `{uri}` is not a relative file name (kdray reads no URLs)",
                        buffer.index()
                    )));
                }
                let name = percent_decode(uri);
                if Path::new(&name).is_absolute() {
                    return Err(err(format!(
                        "buffer {}: `{uri}` is an absolute path (glTF buffers are relative to the file)",
                        buffer.index()
                    )));
                }
                read_prefix(
                    &base.join(&name),
                    buffer.length(),
                    &format!("buffer {} of {}", buffer.index(), file.display()),
                )?
            }
        };
        if data.len() < buffer.length() {
            return Err(err(format!(
                "buffer {} holds {} bytes, less than the {} it declares (truncated?)",
                buffer.index(),
                data.len(),
                buffer.length()
            )));
        }
        out.push(data);
    }
    Ok(out)
}

/// The first `len` bytes of the regular file `path` (`what` names it in
/// errors): a buffer file larger than its declared length is not read
/// whole; a shorter one is an error.
pub(super) fn read_prefix(path: &Path, len: usize, what: &str) -> Result<Vec<u8>, SceneError> {
    use std::io::Read;
    let e = |m: String| SceneError::in_file(path, format!("cannot read {what}: {m}"));
    let meta = std::fs::metadata(path).map_err(|x| e(x.to_string()))?;
    if !meta.is_file() {
        return Err(e("it is not a regular file".into()));
    }
    if meta.len() < len as u64 {
        return Err(e(format!(
            "it holds {} bytes, less than the {len} declared (truncated?)",
            meta.len()
        )));
    }
    let mut out = Vec::with_capacity(len);
    std::fs::File::open(path)
        .and_then(|f| f.take(len as u64).read_to_end(&mut out))
        .map_err(|x| e(x.to_string()))?;
    Ok(out)
}

/// `%XX` escapes of a URI path (glTF URIs are percent-encoded).
pub(super) fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        if b[i] == b'%'
            && i + 2 < b.len()
            && let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2]))
        {
            out.push((h * 16 + l) as u8);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Fails unless `a` can be read as `count` elements of `size` bytes inside
/// its buffer view (the `gltf` reader would otherwise overflow on a zero or
/// huge count), with the expected dimensions and component type.
pub(super) fn check_accessor(
    a: &gltf::Accessor,
    buffers: &[Vec<u8>],
    dims: &[gltf::accessor::Dimensions],
    types: &[gltf::accessor::DataType],
    what: &str,
    file: &Path,
) -> Result<(), SceneError> {
    let err = |m: String| SceneError::in_file(file, format!("accessor {} ({what}): {m}", a.index()));
    if !dims.contains(&a.dimensions()) || !types.contains(&a.data_type()) {
        return Err(err(format!(
            "is {:?} of {:?}, expected {dims:?} of {types:?}",
            a.dimensions(),
            a.data_type()
        )));
    }
    if a.sparse().is_some() {
        return Err(err("sparse accessors are not read".into()));
    }
    // Normalized integers are read only where glTF allows them and kdray
    // converts them (texture coordinates).
    if a.normalized() && (what != "TEXCOORD" || a.data_type() == gltf::accessor::DataType::F32) {
        return Err(err("normalized integer accessors are not read".into()));
    }
    let view = a.view().ok_or_else(|| err("has no buffer view".into()))?;
    if a.count() == 0 {
        return Err(err("has no elements".into()));
    }
    let size = a.size();
    let stride = view.stride().unwrap_or(size);
    if stride < size {
        return Err(err(format!(
            "its view's stride {stride} is less than its element size {size}"
        )));
    }
    let end = (a.count() - 1)
        .checked_mul(stride)
        .and_then(|x| x.checked_add(a.offset()))
        .and_then(|x| x.checked_add(size));
    let view_end = view.offset().checked_add(view.length());
    let buffer_len = buffers.get(view.buffer().index()).map_or(0, |b| b.len());
    match (end, view_end) {
        (Some(e), Some(ve)) if e <= view.length() && ve <= buffer_len => Ok(()),
        _ => Err(err(format!(
            "{} elements of {size} bytes (stride {stride}, offset {}) do not fit its buffer view of {} bytes \
             (at {} in a buffer of {buffer_len})",
            a.count(),
            a.offset(),
            view.length(),
            view.offset()
        ))),
    }
}
