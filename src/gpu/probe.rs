//! The BSDF probe kernel (`shaders/bsdf_probe.wgsl`): `bsdf_eval`,
//! `bsdf_pdf` and `bsdf_sample` of the WGSL seam for arbitrary inputs, so
//! tests compare them with `cpu::bsdf` value by value (tests/bsdf_probe.rs),
//! not only through whole images. The probe file is appended to the
//! all-features module (path kernel, microfacets: every BSDF branch
//! present) and built with its own pipeline; no render kernel contains it.

use super::context::GpuContext;
use super::layout::{GpuMaterial, Uniforms};
use super::shader::{ComposedShader, FeatureSet, ShaderConfig};
use anyhow::{Result, anyhow};
use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

/// The probe file, as the composer names it.
pub const PROBE_FILE: (&str, &str) = ("shaders/bsdf_probe.wgsl", include_str!("../../shaders/bsdf_probe.wgsl"));

/// The probe's entry point.
pub const PROBE_ENTRY_POINT: &str = "bsdf_probe";

crate::wgsl_mirror! {
    /// One probe: a material's BSDF fields ([`GpuMaterial`]'s, emission
    /// left out), the surface (`n_s`, `n_g` facing the incoming ray,
    /// `front` = 1 when it came from outside), the pair `(wo, wi)` for
    /// eval and pdf, and the random stream `(pixel, sample)` of the sample
    /// (seed 0).
    #[derive(Clone, Copy, Debug, Pod, Zeroable)]
    pub struct GpuBsdfProbe {
        pub color: [f32; 3],
        pub kind: u32,
        pub specular: [f32; 3],
        pub param: f32,
        pub n_s: [f32; 3],
        pub alpha: f32,
        pub n_g: [f32; 3],
        pub front: u32,
        pub wo: [f32; 3],
        pub pixel: u32,
        pub wi: [f32; 3],
        pub sample: u32,
    }
}

crate::wgsl_mirror! {
    /// What one probe found: `f` and `pdf` of the pair, then the sample
    /// (`ok` = 1 when there is one; `flags` as `BsdfSample::flags` in
    /// bsdf.wgsl: 1 delta, 2 transmission) and `dims`, the random numbers
    /// it drew.
    #[derive(Clone, Copy, Debug, Pod, Zeroable)]
    pub struct GpuBsdfResult {
        pub f: [f32; 3],
        pub pdf: f32,
        pub wi: [f32; 3],
        pub sample_pdf: f32,
        pub weight: [f32; 3],
        pub eta: f32,
        pub flags: u32,
        pub ok: u32,
        pub dims: u32,
        pub pad0: u32,
    }
}

const _: () = assert!(std::mem::size_of::<GpuBsdfProbe>() == 96);
const _: () = assert!(std::mem::size_of::<GpuBsdfResult>() == 64);

impl GpuBsdfProbe {
    /// The probe of material row `m` (its BSDF fields).
    pub fn new(m: &GpuMaterial) -> Self {
        GpuBsdfProbe {
            color: m.color,
            kind: m.kind,
            specular: m.specular,
            param: m.param,
            alpha: m.alpha,
            ..Zeroable::zeroed()
        }
    }
}

/// The composed probe module: the all-features kernel's source with the
/// probe file appended.
pub fn probe_shader() -> ComposedShader {
    let cfg = ShaderConfig {
        features: FeatureSet::ALL,
        ..ShaderConfig::for_tree_depth(1)
    };
    ComposedShader::compose_with(&cfg, &[PROBE_FILE])
}

/// Runs `probes` through the WGSL seam on `ctx`'s device.
pub fn probe_bsdf(ctx: &GpuContext, probes: &[GpuBsdfProbe]) -> Result<Vec<GpuBsdfResult>> {
    if probes.is_empty() {
        return Ok(Vec::new());
    }
    let shader = probe_shader();
    shader
        .validate()
        .map_err(|e| anyhow!("the BSDF probe does not validate: {e}"))?;
    let device = &ctx.device;
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("kdray bsdf probe"),
        source: wgpu::ShaderSource::Wgsl(shader.source.clone().into()),
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("kdray bsdf probe"),
        layout: None,
        module: &module,
        entry_point: Some(PROBE_ENTRY_POINT),
        compilation_options: Default::default(),
        cache: None,
    });
    // The seed the CPU side uses (`SampleStream::new(pixel, sample, 0)`).
    let uniforms = Uniforms::zeroed();
    let ubuf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("kdray bsdf probe uniforms"),
        contents: bytemuck::bytes_of(&uniforms),
        usage: wgpu::BufferUsages::UNIFORM,
    });
    let input = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("kdray bsdf probes"),
        contents: bytemuck::cast_slice(probes),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let size = (probes.len() * std::mem::size_of::<GpuBsdfResult>()) as u64;
    let output = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("kdray bsdf probe results"),
        size,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let readback = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("kdray bsdf probe read-back"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("kdray bsdf probe"),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: ubuf.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 15,
                resource: input.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 16,
                resource: output.as_entire_binding(),
            },
        ],
    });
    let mut enc = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
        label: Some("kdray bsdf probe"),
    });
    {
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("kdray bsdf probe"),
            timestamp_writes: None,
        });
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups((probes.len() as u32).div_ceil(64), 1, 1);
    }
    enc.copy_buffer_to_buffer(&output, 0, &readback, 0, size);
    ctx.queue.submit([enc.finish()]);
    let slice = readback.slice(..);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    device
        .poll(wgpu::PollType::wait_indefinitely())
        .map_err(|e| anyhow!("the BSDF probe's device wait failed: {e}"))?;
    rx.recv()
        .map_err(|e| anyhow!("the BSDF probe's read-back was dropped: {e}"))?
        .map_err(|e| anyhow!("the BSDF probe's read-back failed: {e}"))?;
    let data = slice
        .get_mapped_range()
        .map_err(|e| anyhow!("cannot read the BSDF probe's read-back: {e}"))?;
    let results = bytemuck::cast_slice(&data).to_vec();
    drop(data);
    readback.unmap();
    Ok(results)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wgsl_mirror::MirrorLayout;

    /// The probe module validates, and its two structs match their Rust
    /// twins member by member (as `layout::tests` checks the kernel's).
    #[test]
    fn probe_validates_and_its_layouts_match_rust() {
        let module = probe_shader().validate().unwrap();
        for m in [MirrorLayout::of::<GpuBsdfProbe>(), MirrorLayout::of::<GpuBsdfResult>()] {
            let (_, ty) = module
                .types
                .iter()
                .find(|(_, t)| t.name.as_deref() == Some(m.name))
                .unwrap_or_else(|| panic!("struct {} not in WGSL", m.name));
            let naga::TypeInner::Struct { members, span } = &ty.inner else {
                panic!("{} is not a struct", m.name);
            };
            assert_eq!(*span as usize, m.size, "{}", m.name);
            let wgsl: Vec<(&str, usize)> = members
                .iter()
                .map(|w| (w.name.as_deref().unwrap_or("?"), w.offset as usize))
                .collect();
            assert_eq!(wgsl, m.members, "{}", m.name);
        }
        assert!(module.entry_points.iter().any(|e| e.name == PROBE_ENTRY_POINT));
    }
}
