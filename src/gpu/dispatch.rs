//! The render loop of [`GpuRenderer`]: the loop-budget checks, the bands
//! and passes of one render ([`super::passes`]), their dispatches, and the
//! read-back.

use super::arrays::{base_uniforms, workgroup_row_stride};
use super::layout::Uniforms;
use super::passes::{STATUS_BUDGET, STATUS_OVERFLOW, accumulation_bytes, band_rows, plan_passes, row_too_wide};
use super::renderer::{GpuRenderer, LOOP_LIMIT_MESSAGE, MAX_DISPATCHES_PER_SUBMISSION};
use super::shader::{WORKGROUP_X, WORKGROUP_Y};
use crate::accum::{ACCUM_WORDS, PixelSum};
use crate::image::Image;
use crate::render::{Progress, Region, RenderOutput};
use crate::scene::RenderSettings;
use anyhow::{Context, Result, anyhow, bail};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

impl GpuRenderer {
    /// Renders `settings.spp` samples per pixel progressively and reads the
    /// image back once at the end. `progress(done, total)` is called after
    /// every completed submission, in pixel-samples (`total = w·h·spp`).
    ///
    /// On llvmpipe a render whose invocations would exceed the driver's loop
    /// limit is redone with one sample per invocation (progress then starts
    /// again from 0), and fails if it still would (see [`super::renderer::LavapipeLimits`]).
    pub fn render(&mut self, settings: &RenderSettings, progress: Progress) -> Result<RenderOutput> {
        self.render_cancellable(settings, progress, None)
    }

    /// [`GpuRenderer::render`], stoppable between submissions: once `cancel`
    /// is set no further submission is made (the first always is), and the
    /// image holds what accumulated, each row normalized by the samples it
    /// got ([`RenderOutput::spp_done`] is the fewest of any row).
    pub fn render_cancellable(
        &mut self,
        settings: &RenderSettings,
        progress: Progress,
        cancel: Option<&AtomicBool>,
    ) -> Result<RenderOutput> {
        self.render_uploaded(settings, &Region::full(settings), progress, cancel)
    }

    /// [`GpuRenderer::render_cancellable`] of the samples and rows of
    /// `region` only ([`Region`]; the rest of the image is black), of the
    /// scene as uploaded (the [`crate::render::Renderer`] implementation
    /// uploads a job's changed camera, materials and lights first).
    pub fn render_uploaded(
        &mut self,
        settings: &RenderSettings,
        region: &Region,
        progress: Progress,
        cancel: Option<&AtomicBool>,
    ) -> Result<RenderOutput> {
        region.check(settings)?;
        let start = Instant::now();
        // Settings may ask for more than the scene's own (a deeper
        // max_depth, shadows through glass, another integrator): the kernel
        // follows them.
        let need = self.features.for_settings(settings, self.emits);
        if need != self.features {
            self.set_kernel(need)?;
        }
        self.check_loop_floor(settings)?;
        let spi = self.samples_per_invocation;
        let (out, over_budget) = self.render_attempt(settings, region, progress, spi, cancel)?;
        if !over_budget {
            return Ok(out);
        }
        if spi > 1 && !out.cancelled {
            let (mut out, over_budget) = self.render_attempt(settings, region, progress, 1, cancel)?;
            if !over_budget {
                // The time of both attempts: what the caller waited.
                out.render_ms = start.elapsed().as_secs_f64() * 1e3;
                return Ok(out);
            }
        }
        bail!(
            "{}: {LOOP_LIMIT_MESSAGE}: an invocation passed its budget even at one sample per \
             invocation, so the image could be wrong and is not returned; render with --backend cpu, or use \
             the k-d tree instead of brute force, or fewer lights or light samples",
            self.adapter
        )
    }

    /// The loop budget each invocation may charge (`u32::MAX` where the
    /// adapter has no loop limit; [`super::loops::lane_budget`]).
    pub(super) fn loop_budget(&self) -> u32 {
        if self.lanes == 0 {
            u32::MAX
        } else {
            super::loops::lane_budget(self.lanes)
        }
    }

    /// Refuses, before any rendering, a render whose every lit surface point
    /// must exceed the loop budget ([`super::loops::min_iterations_per_shading`]):
    /// on llvmpipe its image would be wrong at any split of the work.
    pub(super) fn check_loop_floor(&self, settings: &RenderSettings) -> Result<()> {
        if self.lanes == 0 {
            return Ok(());
        }
        // `lights` is the emitter table: its first `num_lights` rows are the
        // scene's lights.
        let lights = &self.arrays_meta.lights[..self.arrays_meta.num_lights as usize];
        let area = lights.iter().filter(|l| l.kind == super::layout::LIGHT_AREA).count() as u64;
        let point = lights.len() as u64 - area;
        let need = super::loops::min_iterations_per_shading(point, area, settings.light_samples, &self.features);
        if need > self.loop_budget() as u64 {
            bail!(
                "{}: {LOOP_LIMIT_MESSAGE}: the render is refused: lighting one surface point of this scene ({point} point and {area} area \
                 light(s), {k}×{k} samples per area light) takes at least {need} loop iterations, and this adapter \
                 allows {} per invocation (its share of the limit), so the image could be wrong; render with --backend cpu, or use fewer \
                 lights or light samples",
                self.adapter,
                self.loop_budget(),
                k = settings.light_samples,
            );
        }
        Ok(())
    }

    /// One render with `spi` samples per invocation per dispatch; also
    /// returns whether any invocation exceeded the loop budget.
    pub(super) fn render_attempt(
        &mut self,
        settings: &RenderSettings,
        region: &Region,
        progress: Progress,
        spi: u32,
        cancel: Option<&AtomicBool>,
    ) -> Result<(RenderOutput, bool)> {
        region.check(settings)?;
        // The kernel must be the one the settings ask for (`render_uploaded`
        // sets it): a Whitted kernel in place of a path one would be a
        // wrong image.
        if self.features.path != (settings.integrator == crate::scene::Integrator::Path) {
            bail!("internal error: the GPU kernel's integrator differs from the settings'");
        }
        let w = settings.width;
        let (ry0, ry1) = (region.rows.start, region.rows.end);
        let h = ry1 - ry0;
        let spp = region.samples.len() as u32;
        let band = band_rows(w, h, self.max_binding).ok_or_else(|| row_too_wide(w, self.max_binding, &self.adapter))?;
        let accum_size = accumulation_bytes(w, band);
        let start = Instant::now();
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let (accum, readback) = self.output_buffers("kdray accumulation", accum_size);
        let layout = self.pipeline.get_bind_group_layout(0);
        let mut entries = vec![self.uniform_entry()];
        // Bindings 1–8, then 11–13 and 14 where the layout has the
        // texture and environment buffers.
        let buffer = |binding: u32| match binding {
            1 => &self.nodes,
            2 => &self.prim_indices,
            3 => &self.triangles,
            4 => &self.normals,
            5 => &self.spheres,
            6 => &self.materials,
            7 => &self.lights,
            8 => &accum,
            11..=13 => &self.texture_buffers[binding as usize - 11],
            14 => &self.environment,
            _ => unreachable!("render binding {binding}"),
        };
        entries.extend(self.render_bindings.iter().map(|&(binding, _)| wgpu::BindGroupEntry {
            binding,
            resource: buffer(binding).as_entire_binding(),
        }));
        let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("kdray bind group"),
            layout: &layout,
            entries: &entries,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            bail!("cannot create render buffers: {e}");
        }

        let frame = self.camera.frame(w, settings.height);
        let base = base_uniforms(&frame, settings, &self.arrays_meta, &self.tree);
        let max_pass_samples = spi * MAX_DISPATCHES_PER_SUBMISSION;
        let total = w as u64 * h as u64 * spp as u64;
        let mut done = 0u64;
        // Samples accumulated per row of the region (a cancelled render
        // stops between passes, which may cover only some rows).
        let mut row_samples = vec![0u32; h as usize];
        let mut image = Image::new(w, h);
        let mut sums = if region.keep_sums {
            vec![PixelSum::default(); region.pixels(w)]
        } else {
            Vec::new()
        };
        let mut rays = 0u64;
        let mut budget_exceeded = false;
        let mut overflow = false;
        let mut cancelled = false;
        // Bands of the region's rows (`y0` counts from its first row), each
        // accumulated whole in the one buffer and read back before the next
        // (one band unless the image is larger than a storage binding).
        let mut y0 = 0;
        while y0 < h && !cancelled {
            let rows = band.min(h - y0);
            if y0 > 0 {
                let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("kdray band clear"),
                });
                enc.clear_buffer(&accum, 0, None);
                self.queue.submit([enc.finish()]);
            }
            let plan = plan_passes(
                w,
                rows,
                spp,
                1 + self.shadow_rays_per_hit,
                self.rays_per_submission,
                max_pass_samples,
            );
            for pass in &plan {
                if done > 0 && cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                    cancelled = true;
                    break;
                }
                // One dispatch per `spi` samples, each with its own uniform
                // block.
                let mut blocks = Vec::new();
                let row_stride = workgroup_row_stride(pass.rows.div_ceil(WORKGROUP_Y));
                let mut s = 0;
                while s < pass.samples {
                    let n = spi.min(pass.samples - s);
                    let u = Uniforms {
                        sample_offset: region.samples.start + pass.sample_offset + s,
                        samples_in_pass: n,
                        tile_x: 0,
                        tile_y: ry0 + y0 + pass.y0,
                        tile_w: w,
                        tile_h: pass.rows,
                        row_stride,
                        loop_budget: self.loop_budget(),
                        accum_y0: ry0 + y0,
                        accum_rows: rows,
                        ..base
                    };
                    let mut block = bytemuck::bytes_of(&u).to_vec();
                    block.resize(self.uniform_stride as usize, 0);
                    blocks.extend(block);
                    s += n;
                }
                let dispatches = blocks.len() as u64 / self.uniform_stride;
                self.queue.write_buffer(&self.uniforms, 0, &blocks);
                let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("kdray render pass encoder"),
                });
                {
                    let mut cpass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                        label: Some("kdray render pass"),
                        timestamp_writes: None,
                    });
                    cpass.set_pipeline(&self.pipeline);
                    for k in 0..dispatches {
                        cpass.set_bind_group(0, &bind_group, &[(k * self.uniform_stride) as u32]);
                        cpass.dispatch_workgroups(w.div_ceil(WORKGROUP_X), pass.rows.div_ceil(WORKGROUP_Y), 1);
                    }
                }
                self.queue.submit([enc.finish()]);
                self.wait()?;
                done += pass.samples as u64 * pass.rows as u64 * w as u64;
                let band_rows = &mut row_samples[(y0 + pass.y0) as usize..(y0 + pass.y0 + pass.rows) as usize];
                for r in band_rows {
                    *r += pass.samples;
                }
                progress(done, total);
            }
            let band_pixels = rows as usize * w as usize;
            let first = y0 as usize * w as usize;
            let out = &mut image.pixels[first..first + band_pixels];
            let keep_sums = region.keep_sums;
            let band_sums = if keep_sums {
                &mut sums[first..first + band_pixels]
            } else {
                &mut [][..]
            };
            let samples = &row_samples[y0 as usize..(y0 + rows) as usize];
            let (band_rays, status) = self.read_back(&accum, &readback, accumulation_bytes(w, rows), |data| {
                let words: &[u32] = bytemuck::cast_slice(data);
                let (pixels, status) = words.split_at(band_pixels * ACCUM_WORDS as usize);
                let mut rays = 0u64;
                for (i, (p, a)) in out
                    .iter_mut()
                    .zip(pixels.chunks_exact(ACCUM_WORDS as usize))
                    .enumerate()
                {
                    let sum = PixelSum::from_limbs(&a[..12]);
                    *p = sum.mean(samples[i / w as usize]);
                    if keep_sums {
                        band_sums[i] = sum;
                    }
                    rays += a[12] as u64;
                }
                (rays, [status[STATUS_BUDGET as usize], status[STATUS_OVERFLOW as usize]])
            })?;
            rays += band_rays;
            budget_exceeded |= status[0] != 0;
            overflow |= status[1] != 0;
            y0 += rows;
        }
        let spp_done = row_samples.iter().copied().min().unwrap_or(0);
        self.ctx_errors.check()?;
        if overflow && !budget_exceeded {
            // (Past the loop budget the retry or its error comes first.)
            bail!("{}: {}", self.adapter, crate::accum::OVERFLOW_MESSAGE);
        }
        Ok((
            RenderOutput::finished(image, rays, start, (spp_done, spp), sums, region),
            budget_exceeded,
        ))
    }

    /// A kernel's output buffer of `size` bytes and its mappable twin for
    /// [`Self::read_back`].
    pub(super) fn output_buffers(&self, label: &str, size: u64) -> (wgpu::Buffer, wgpu::Buffer) {
        let buffer = |label: &str, usage| {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage,
                mapped_at_creation: false,
            })
        };
        (
            buffer(
                label,
                wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
            ),
            buffer(
                &format!("{label} read-back"),
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
        )
    }

    /// Binding 0: one uniform block, chosen per dispatch by a dynamic offset.
    pub(super) fn uniform_entry(&self) -> wgpu::BindGroupEntry<'_> {
        wgpu::BindGroupEntry {
            binding: 0,
            resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                buffer: &self.uniforms,
                offset: 0,
                size: wgpu::BufferSize::new(std::mem::size_of::<Uniforms>() as u64),
            }),
        }
    }

    /// Copies the first `size` bytes of `src` into the mappable `readback`,
    /// waits for the device and hands the mapped bytes to `read`.
    pub(super) fn read_back<T>(
        &self,
        src: &wgpu::Buffer,
        readback: &wgpu::Buffer,
        size: u64,
        read: impl FnOnce(&[u8]) -> T,
    ) -> Result<T> {
        let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("kdray read-back encoder"),
        });
        enc.copy_buffer_to_buffer(src, 0, readback, 0, size);
        self.queue.submit([enc.finish()]);
        let slice = readback.slice(..size);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.wait()?;
        rx.recv()
            .context("read-back callback dropped")?
            .map_err(|e| anyhow!("cannot map the read-back buffer: {e}"))?;
        let data = slice
            .get_mapped_range()
            .map_err(|e| anyhow!("cannot read the mapped read-back buffer: {e}"))?;
        let out = read(&data);
        drop(data);
        readback.unmap();
        Ok(out)
    }

    pub(super) fn wait(&self) -> Result<()> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| anyhow!("GPU wait failed: {e}"))?;
        self.ctx_errors.check()
    }
}
