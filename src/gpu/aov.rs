//! The AOV kernel (`shaders/aov.wgsl`): albedo, normal and depth of the
//! render's camera samples on the GPU, the twin of
//! [`crate::aov::render_cpu`]. One sample of the whole image per dispatch,
//! each adding to the f32 sums of the previous (in sample order, so the
//! sums are the CPU's operations in the CPU's order), up to
//! [`MAX_DISPATCHES_PER_SUBMISSION`] dispatches a submission.

use super::arrays::base_uniforms;
use super::fault::gpu_fault;
use super::layout::Uniforms;
use super::passes::{STATUS_BUDGET, STATUS_DONE, check_size};
use super::pipeline::build_kernel;
use super::renderer::{GpuRenderer, LOOP_LIMIT_MESSAGE, MAX_DISPATCHES_PER_SUBMISSION};
use super::shader::{AOV_ENTRY_POINT, ShaderConfig, WORKGROUP_X, WORKGROUP_Y};
use crate::aov::Aovs;
use crate::image::Image;
use crate::math::Vec3;
use crate::scene::RenderSettings;
use anyhow::{Result, bail};

/// f32 words a pixel of the AOV output: albedo RGB, normal XYZ, depth
/// (`AOV_WORDS` in `shaders/aov.wgsl`).
pub const AOV_WORDS: u32 = 7;

/// The status words after the sums (budget, overflow, done: `passes`).
const STATUS_WORDS: u64 = STATUS_DONE as u64 + 1;

/// The status token of every AOV dispatch (never 0, the cleared word):
/// after the last submission the done word must hold it.
const AOV_TOKEN: u32 = 0x414f_5653;

impl GpuRenderer {
    /// The AOVs of the uploaded scene at `settings` (its size, samples,
    /// seed, `max_depth`; the camera of the last render or
    /// [`GpuRenderer::set_camera`]). Fails, rather than return sums the
    /// driver cut short, when an invocation passes llvmpipe's loop budget
    /// with one sample (there is no smaller split), and when the image's
    /// sums do not fit one storage binding.
    pub fn render_aovs(&mut self, settings: &RenderSettings) -> Result<Aovs> {
        let (w, h) = (settings.width, settings.height);
        let spp = settings.spp.max(1);
        let need = self.features.for_settings(settings, self.emits);
        if need != self.features {
            self.set_kernel(need)?;
        }
        let cfg = ShaderConfig {
            kd_stack_size: self.kd_stack_size,
            stack: self.stack,
            push: self.push,
            features: self.features,
            fault: None,
        };
        let (pipeline, _) = build_kernel(
            self.kernel_target(&self.pipeline_layout),
            &cfg,
            AOV_ENTRY_POINT,
            &self.render_bindings,
        )?;
        self.ctx_errors.check()?;
        let pixels = w as u64 * h as u64;
        // The sums, then the render's status words (`passes::STATUS_*`).
        let status_at = pixels * AOV_WORDS as u64;
        let size = (status_at + STATUS_WORDS) * 4;
        check_size("AOV sums (28 bytes a pixel)", size, self.max_binding, &self.adapter)?;
        let (out, readback) = self.output_buffers("kdray aov sums", size);
        let entries = self.render_entries(&out);
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("kdray aov bind group"),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            bail!("cannot create the AOV buffers: {e}");
        }
        let frame = self.camera.frame(w, h);
        let base = base_uniforms(&frame, settings, &self.arrays_meta, &self.tree);
        let mut first = 0;
        while first < spp {
            let n = MAX_DISPATCHES_PER_SUBMISSION.min(spp - first);
            let mut blocks = Vec::new();
            for s in first..first + n {
                let u = Uniforms {
                    sample_offset: s,
                    samples_in_pass: 1,
                    tile_w: w,
                    tile_h: h,
                    loop_budget: self.loop_budget(),
                    accum_status: status_at as u32,
                    status_token: AOV_TOKEN,
                    ..base
                };
                let mut block = bytemuck::bytes_of(&u).to_vec();
                block.resize(self.uniform_stride as usize, 0);
                blocks.extend(block);
            }
            self.queue.write_buffer(&self.uniforms, 0, &blocks);
            let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("kdray aov encoder"),
            });
            {
                let mut cpass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("kdray aov pass"),
                    timestamp_writes: None,
                });
                cpass.set_pipeline(&pipeline);
                for k in 0..n as u64 {
                    cpass.set_bind_group(0, &bind_group, &[(k * self.uniform_stride) as u32]);
                    cpass.dispatch_workgroups(w.div_ceil(WORKGROUP_X), h.div_ceil(WORKGROUP_Y), 1);
                }
            }
            self.queue.submit([enc.finish()]);
            self.wait()?;
            first += n;
        }
        let (sums, over) = self.read_back(&out, &readback, size, |data| {
            let words: &[u32] = bytemuck::cast_slice(data);
            let (sums, status) = words.split_at(pixels as usize * AOV_WORDS as usize);
            (
                sums.iter().map(|&b| f32::from_bits(b)).collect::<Vec<f32>>(),
                (status[STATUS_BUDGET as usize] != 0, status[STATUS_DONE as usize]),
            )
        })?;
        let (over, done) = over;
        self.ctx_errors.check()?;
        if done != AOV_TOKEN {
            return Err(gpu_fault(
                &self.adapter,
                format!("the AOV kernel's status word holds {done:#x}, not its token {AOV_TOKEN:#x}: it did not run"),
            ));
        }
        if over {
            bail!(
                "{}: {LOOP_LIMIT_MESSAGE}: an AOV invocation passed its budget at one sample, so the AOVs could be \
                 wrong and are not returned; compute them on the CPU (--backend cpu)",
                self.adapter
            );
        }
        let image = |k: usize| {
            Image {
            width: w,
            height: h,
            pixels: sums
                .chunks_exact(AOV_WORDS as usize)
                .map(|p| match k {
                    0 => Vec3::new(p[0], p[1], p[2]),
                    1 => Vec3::new(p[3], p[4], p[5]),
                    _ => Vec3::splat(p[6]),
                } / spp as f32)
                .collect(),
        }
        };
        Ok(Aovs {
            albedo: image(0),
            normal: image(1),
            depth: image(2),
        })
    }
}
