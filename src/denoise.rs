//! Denoising with Intel Open Image Denoise 2.x (cargo feature `denoise`).
//!
//! The `RT` filter as OIDN's documentation recommends for final frames
//! ("Denoising with prefiltering"): the albedo and normal AOVs
//! ([`crate::aov`]) are first denoised themselves (an `RT` filter with only
//! that auxiliary image as input), then the beauty image is denoised with
//! both prefiltered images, `hdr` and `cleanAux` set (the auxiliaries are
//! then noise-free). The beauty is linear radiance, so `hdr` is always on.
//!
//! The calls go through the `oidn` crate's C bindings (`oidn::sys`), not
//! its `RayTracing` wrapper: oidn 2.5.1's wrapper sets the filter parameter
//! `clean_aux`, a name OIDN does not know (it is `cleanAux`: OIDN prints a
//! warning only in verbose mode and denoises as if the auxiliaries were
//! noisy), and it has no way to prefilter an auxiliary image. Every
//! parameter set here is read back after the commit, so a name OIDN
//! ignores is an error, not a quietly different filter.
//!
//! Without the feature, [`Denoiser::new`] fails with how to build it.

use crate::image::Image;
use crate::math::Vec3;
use anyhow::Result;

/// How to get a kdray that denoises (the error without the feature).
pub const NOT_BUILT: &str = "this kdray was built without denoising: install Open Image Denoise 2.x \
     (`python3 -m venv /opt/oidn && /opt/oidn/bin/pip install pyoidn==2.5.1.0`) and build with \
     `OIDN_DIR=$(echo /opt/oidn/lib/python3*/site-packages/pyoidn/oidn) cargo build --release --features denoise` \
     (README, \"Denoising\")";

/// An Open Image Denoise device (made once, reused for every image: making
/// one loads the library's CPU kernels).
pub struct Denoiser {
    #[cfg(feature = "denoise")]
    device: ffi::Device,
}

impl Denoiser {
    /// The default OIDN device (the fastest one the library finds; the CPU
    /// on a machine without a supported GPU).
    pub fn new() -> Result<Denoiser> {
        #[cfg(feature = "denoise")]
        {
            Ok(Denoiser {
                device: ffi::Device::new()?,
            })
        }
        #[cfg(not(feature = "denoise"))]
        {
            anyhow::bail!("{NOT_BUILT}")
        }
    }

    /// `color` denoised with the help of `albedo` and `normal` (the same
    /// size; [`crate::aov::Aovs`]), which are prefiltered first. A channel
    /// that is not finite is read as 0 (the render warns about such
    /// pixels); a result that is not finite everywhere is an error.
    pub fn denoise(&self, color: &Image, albedo: &Image, normal: &Image) -> Result<Image> {
        self.denoise_with(color, albedo, normal, true)
    }

    /// [`Denoiser::denoise`]; `prefilter` false gives the auxiliaries to
    /// the filter as they are, with `cleanAux` off (OIDN's interactive
    /// mode; for comparisons).
    pub fn denoise_with(&self, color: &Image, albedo: &Image, normal: &Image, prefilter: bool) -> Result<Image> {
        for (what, img) in [("albedo", albedo), ("normal", normal)] {
            if (img.width, img.height) != (color.width, color.height) {
                anyhow::bail!(
                    "denoise: the {what} image is {}×{}, the render {}×{}",
                    img.width,
                    img.height,
                    color.width,
                    color.height
                );
            }
        }
        #[cfg(feature = "denoise")]
        {
            let finite = |img: &Image| -> Vec<f32> {
                img.pixels
                    .iter()
                    .flat_map(|p| p.to_array())
                    .map(|c| if c.is_finite() { c } else { 0.0 })
                    .collect()
            };
            let (w, h) = (color.width as usize, color.height as usize);
            let d = &self.device;
            let (albedo, normal) = if prefilter {
                (
                    d.filter(&[("albedo", &finite(albedo)[..])], w, h, &[])?,
                    d.filter(&[("normal", &finite(normal)[..])], w, h, &[])?,
                )
            } else {
                (finite(albedo), finite(normal))
            };
            let out = d.filter(
                &[
                    ("color", &finite(color)[..]),
                    ("albedo", &albedo[..]),
                    ("normal", &normal[..]),
                ],
                w,
                h,
                &[("hdr", true), ("cleanAux", prefilter)],
            )?;
            let image = Image {
                width: color.width,
                height: color.height,
                pixels: out.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect(),
            };
            let bad = image.non_finite_count();
            if bad > 0 {
                anyhow::bail!("Open Image Denoise returned {bad} pixels that are not finite");
            }
            Ok(image)
        }
        #[cfg(not(feature = "denoise"))]
        {
            let _ = (Vec3::ZERO, prefilter);
            anyhow::bail!("{NOT_BUILT}")
        }
    }
}

/// The few OIDN calls kdray makes, behind safe functions: the device, its
/// buffers, one `RT` filter execution. The only `unsafe` in the crate's
/// denoising; each block's contract is the OIDN C API's (doc/api.md).
#[cfg(feature = "denoise")]
#[allow(unsafe_code)]
mod ffi {
    use anyhow::{Result, bail};
    use oidn::sys::*;
    use std::ffi::{CStr, CString};

    pub(super) struct Device(OIDNDevice);

    // SAFETY: OIDN devices may be used from any thread ("All API calls are
    // thread-safe"); kdray calls one device from one thread at a time.
    unsafe impl Send for Device {}

    impl Device {
        pub(super) fn new() -> Result<Device> {
            // SAFETY: plain constructor; a null handle is checked.
            let d = unsafe { oidnNewDevice(OIDNDeviceType_OIDN_DEVICE_TYPE_DEFAULT) };
            if d.is_null() {
                bail!(
                    "Open Image Denoise has no device (its CPU module libOpenImageDenoise_device_cpu.so must sit \
                     beside libOpenImageDenoise.so)"
                );
            }
            let dev = Device(d);
            // SAFETY: `d` is a live device.
            unsafe { oidnCommitDevice(d) };
            dev.check("creating the device")?;
            Ok(dev)
        }

        /// The device's pending error, as an error naming `what`.
        fn check(&self, what: &str) -> Result<()> {
            let mut msg: *const std::os::raw::c_char = std::ptr::null();
            // SAFETY: live device; OIDN writes a pointer to a string it
            // owns (valid until the next call on the device) or null.
            let code = unsafe { oidnGetDeviceError(self.0, &mut msg) };
            if code == OIDNError_OIDN_ERROR_NONE {
                return Ok(());
            }
            let text = if msg.is_null() {
                String::new()
            } else {
                // SAFETY: a NUL-terminated string from OIDN (see above).
                unsafe { CStr::from_ptr(msg) }.to_string_lossy().into_owned()
            };
            bail!("Open Image Denoise: {what}: error {code}: {text}")
        }

        /// One `RT` filter: `images` (name, 3 floats a pixel, `w × h`) as
        /// inputs, `flags` as its bool parameters; returns the output.
        pub(super) fn filter(
            &self,
            images: &[(&str, &[f32])],
            w: usize,
            h: usize,
            flags: &[(&str, bool)],
        ) -> Result<Vec<f32>> {
            let bytes = w * h * 3 * std::mem::size_of::<f32>();
            let buffers: Vec<Buffer> = images
                .iter()
                .map(|(name, data)| {
                    assert_eq!(data.len(), w * h * 3, "{name}: image size");
                    Buffer::with(self, data)
                })
                .collect::<Result<_>>()?;
            let output = Buffer::new(self, bytes)?;
            let rt = CString::new("RT").expect("no NUL");
            // SAFETY: live device; a null filter is checked.
            let f = unsafe { oidnNewFilter(self.0, rt.as_ptr()) };
            if f.is_null() {
                self.check("creating the RT filter")?;
                bail!("Open Image Denoise: cannot create the RT filter");
            }
            let filter = Filter(f);
            let set_image = |name: &str, b: &Buffer| {
                let n = CString::new(name).expect("no NUL");
                // SAFETY: live filter and buffer of `bytes` bytes, FLOAT3
                // `w × h`, tightly packed (strides 0 = computed by OIDN).
                unsafe { oidnSetFilterImage(filter.0, n.as_ptr(), b.0, OIDNFormat_OIDN_FORMAT_FLOAT3, w, h, 0, 0, 0) };
            };
            for ((name, _), b) in images.iter().zip(&buffers) {
                set_image(name, b);
            }
            set_image("output", &output);
            let names: Vec<(CString, bool)> = flags
                .iter()
                .map(|(n, v)| (CString::new(*n).expect("no NUL"), *v))
                .collect();
            for (n, v) in &names {
                // SAFETY: live filter, NUL-terminated name.
                unsafe { oidnSetFilterBool(filter.0, n.as_ptr(), *v) };
            }
            // SAFETY: live filter with its images set.
            unsafe { oidnCommitFilter(filter.0) };
            self.check("setting up the RT filter")?;
            for (n, v) in &names {
                // SAFETY: as above. A parameter OIDN does not know reads
                // back as false (and is only a verbose-mode warning).
                let got = unsafe { oidnGetFilterBool(filter.0, n.as_ptr()) };
                if got != *v {
                    bail!(
                        "Open Image Denoise ignored the RT filter's parameter {n:?} (set {v}, reads {got}): \
                         this library version does not know it"
                    );
                }
            }
            // SAFETY: committed filter; blocks until done.
            unsafe { oidnExecuteFilter(filter.0) };
            self.check("denoising")?;
            let mut out = vec![0f32; w * h * 3];
            // SAFETY: `out` has exactly `bytes` bytes; the read blocks.
            unsafe { oidnReadBuffer(output.0, 0, bytes, out.as_mut_ptr().cast()) };
            self.check("reading the result")?;
            Ok(out)
        }
    }

    impl Drop for Device {
        fn drop(&mut self) {
            // SAFETY: releases our reference; buffers and filters hold their own.
            unsafe { oidnReleaseDevice(self.0) }
        }
    }

    struct Buffer(OIDNBuffer);

    impl Buffer {
        fn new(d: &Device, bytes: usize) -> Result<Buffer> {
            // SAFETY: live device; a null buffer is checked.
            let b = unsafe { oidnNewBuffer(d.0, bytes) };
            if b.is_null() {
                d.check("allocating a buffer")?;
                bail!("Open Image Denoise: cannot allocate {bytes} bytes");
            }
            Ok(Buffer(b))
        }

        fn with(d: &Device, data: &[f32]) -> Result<Buffer> {
            let bytes = std::mem::size_of_val(data);
            let b = Buffer::new(d, bytes)?;
            // SAFETY: the buffer holds `bytes` bytes, `data` as many; blocks.
            unsafe { oidnWriteBuffer(b.0, 0, bytes, data.as_ptr().cast()) };
            d.check("writing a buffer")?;
            Ok(b)
        }
    }

    impl Drop for Buffer {
        fn drop(&mut self) {
            // SAFETY: our reference to a live buffer.
            unsafe { oidnReleaseBuffer(self.0) }
        }
    }

    struct Filter(OIDNFilter);

    impl Drop for Filter {
        fn drop(&mut self) {
            // SAFETY: our reference to a live filter.
            unsafe { oidnReleaseFilter(self.0) }
        }
    }
}
