//! The render loop of [`GpuRenderer`]: the loop-budget checks, the bands
//! and passes of one render ([`super::passes`]), their dispatches, and the
//! read-back.

use super::arrays::{base_uniforms, workgroup_row_stride};
use super::fault::gpu_fault;
use super::layout::Uniforms;
use super::passes::{
    BandPlan, STATUS_BUDGET, STATUS_DONE, STATUS_OVERFLOW, accumulation_bytes_copies, band_rows, row_too_wide,
};
use super::renderer::{
    GpuRenderer, LOOP_LIMIT_MESSAGE, MAX_DISPATCHES_PER_SUBMISSION, SubmissionStats, TARGET_WORKGROUPS,
};
use super::shader::{WORKGROUP_X, WORKGROUP_Y};
use super::submit::{Done, FIRST_SUBMISSION_RAYS, IN_FLIGHT, Sizer, StatusWords, Submitter};
use crate::accum::{ACCUM_WORDS, PixelSum};
use crate::image::Image;
use crate::render::{Progress, Region, RenderOutput};
use crate::scene::RenderSettings;
use anyhow::{Context, Result, anyhow, bail};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// How many times its time target a submission on llvmpipe may take to
/// give every invocation a dispatch's full samples ([`GpuRenderer::pass_budget`]):
/// llvmpipe has no watchdog, so only progress and Ctrl-C wait longer.
const LLVMPIPE_STRETCH: f64 = 10.0;

impl GpuRenderer {
    /// The bind group entries of a kernel with the render layout: the
    /// uniforms, bindings 1–7 (the scene), 8 (`out`: the accumulation or
    /// the AOV sums), then 11–13 and 14 where the layout has the texture
    /// and environment buffers.
    pub(super) fn render_entries<'a>(&'a self, out: &'a wgpu::Buffer) -> Vec<wgpu::BindGroupEntry<'a>> {
        let buffer = |binding: u32| match binding {
            1 => &self.nodes,
            2 => &self.prim_indices,
            3 => &self.triangles,
            4 => &self.normals,
            5 => &self.spheres,
            6 => &self.materials,
            7 => &self.lights,
            8 => out,
            11..=13 => &self.texture_buffers[binding as usize - 11],
            14 => &self.environment,
            _ => unreachable!("render binding {binding}"),
        };
        let mut entries = vec![self.uniform_entry()];
        entries.extend(self.render_bindings.iter().map(|&(binding, _)| wgpu::BindGroupEntry {
            binding,
            resource: buffer(binding).as_entire_binding(),
        }));
        entries
    }

    /// Renders `settings.spp` samples per pixel progressively and reads the
    /// image back once at the end. `progress(done, total)` is called after
    /// every completed submission, in pixel-samples (`total = w·h·spp`).
    ///
    /// On llvmpipe a render whose invocations would exceed the driver's loop
    /// limit stops at the first submission that does and is redone with
    /// half the samples per invocation, down to one (progress then starts
    /// again from 0), and fails if it still would (see [`super::renderer::LavapipeLimits`]).
    pub fn render(&mut self, settings: &RenderSettings, progress: Progress) -> Result<RenderOutput> {
        self.render_cancellable(settings, progress, None)
    }

    /// [`GpuRenderer::render`], stoppable between submissions: once `cancel`
    /// is set and a submission has finished, no further one is made but
    /// for the rest of a sample split into subsets (the first submissions
    /// always are), and the image holds what accumulated, each row
    /// normalized by the samples it got ([`RenderOutput::spp_done`] is the
    /// fewest of any row).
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
        // An attempt stops at its first submission past the loop budget;
        // the next has half the samples per invocation, down to one.
        let mut spi = self.samples_per_invocation;
        let mut attempts = 0;
        loop {
            let (mut out, over_budget) = self.render_attempt(settings, region, progress, spi, cancel)?;
            attempts += 1;
            self.stats.attempts = attempts;
            if !over_budget {
                // The time of every attempt: what the caller waited.
                out.render_ms = start.elapsed().as_secs_f64() * 1e3;
                return Ok(out);
            }
            if spi == 1 || out.cancelled && out.spp_done > 0 {
                break;
            }
            spi /= 2;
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
    /// returns whether any invocation exceeded the loop budget. A GPU fault
    /// is remembered: the renderer refuses later renders.
    pub(super) fn render_attempt(
        &mut self,
        settings: &RenderSettings,
        region: &Region,
        progress: Progress,
        spi: u32,
        cancel: Option<&AtomicBool>,
    ) -> Result<(RenderOutput, bool)> {
        self.check_usable()?;
        let r = self.render_bands(settings, region, progress, spi, cancel);
        self.note_fault(r)
    }

    /// An upper-end estimate of the rays one camera sample traces, only for
    /// sizing a render's first submissions small (later ones are sized by
    /// measured time): every segment or vertex up to `max_depth` (the
    /// glass chains of a Whitted or path kernel), each with its shadow rays
    /// (Whitted: one per point light and k² per area light; path: at most
    /// two, one to a chosen emitter, emissive surfaces included, and one to
    /// the environment, `docs/transport.md`), and a brute-force scene's
    /// rays counted as many k-d traversals as it tests primitives in groups
    /// of 64.
    fn first_submission_rays_per_sample(&self, settings: &RenderSettings) -> u64 {
        let segments = if self.features.path || self.features.secondary_rays {
            settings.max_depth.max(1) as u64
        } else {
            1
        };
        let shadow_rays = if self.features.path {
            2
        } else {
            self.shadow_rays_per_hit
        };
        let per_trace = if self.tree.nodes.len() <= 1 {
            (self.arrays_meta.triangles.len() + self.arrays_meta.spheres.len())
                .div_ceil(64)
                .max(1) as u64
        } else {
            1
        };
        segments.saturating_mul(1 + shadow_rays).saturating_mul(per_trace)
    }

    /// Accumulation copies (dispatch slices) for a `w × rows` band of
    /// `spp` samples at `spi` samples per slice: enough for
    /// [`TARGET_WORKGROUPS`] per dispatch, no more than the samples fill,
    /// [`GpuRenderer::max_accumulation_copies`] or one binding holds.
    fn accumulation_copies(&self, w: u32, rows: u32, spp: u32, spi: u32) -> u32 {
        let blocks = w.div_ceil(WORKGROUP_X) as u64 * rows.div_ceil(WORKGROUP_Y) as u64;
        let want = TARGET_WORKGROUPS.div_ceil(blocks.max(1));
        let fill = spp.div_ceil(spi.max(1)) as u64;
        let fit = self.max_binding.saturating_sub(accumulation_bytes_copies(w, rows, 0))
            / (accumulation_bytes_copies(w, rows, 1) - accumulation_bytes_copies(w, rows, 0)).max(1);
        want.min(fill).min(self.max_accumulation_copies as u64).min(fit).max(1) as u32
    }

    /// The budget of the next pass: the sizer's, except on llvmpipe at a
    /// sample boundary: there a pass gets whole samples of the band, as
    /// many as fit [`LLVMPIPE_STRETCH`] times the time target (at most
    /// `spi`, at least one; within the caller's cap,
    /// `rays_per_submission`). llvmpipe has no watchdog to split a sample
    /// for, and an invocation that traces one sample per dispatch instead
    /// of several takes 1.45× as long there (its fixed cost, above all the
    /// 52-byte read-modify-write of its pixel, is paid per dispatch:
    /// `docs/bench/measurements.md`, "Retry at one sample per invocation").
    fn pass_budget(&self, sizer: &Sizer, plan: &BandPlan, spi: u32) -> u64 {
        let budget = sizer.budget();
        if self.lanes == 0 || !plan.at_sample_boundary() {
            return budget;
        }
        let frame = plan.frame_pixels();
        let Some(frame_ms) = sizer.predict_ms(frame) else {
            return budget;
        };
        let fit = (LLVMPIPE_STRETCH * self.target_submission_ms / frame_ms.max(1e-9)).floor();
        if fit < 1.0 {
            return budget;
        }
        let want = frame * (fit as u64).min(spi as u64);
        if want <= sizer.cap() { budget.max(want) } else { budget }
    }

    fn render_bands(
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
        // The columns rendered (all of them but for adaptive sampling's
        // tiles); the accumulation buffer and the output stay full width.
        let (cx0, cw) = (region.cols.start, region.cols.len() as u32);
        let (ry0, ry1) = (region.rows.start, region.rows.end);
        let h = ry1 - ry0;
        let spp = region.samples.len() as u32;
        let band = band_rows(w, h, self.max_binding).ok_or_else(|| row_too_wide(w, self.max_binding, &self.adapter))?;
        let copies = self.accumulation_copies(w, band, spp, spi);
        let accum_size = accumulation_bytes_copies(w, band, copies);
        let start = Instant::now();
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let (accum, readback) = self.output_buffers("kdray accumulation", accum_size);
        let layout = self.pipeline.get_bind_group_layout(0);
        let entries = self.render_entries(&accum);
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
        // Submissions: the first two of about FIRST_SUBMISSION_RAYS
        // (estimated high), then sized by time; never over the caller's
        // cap on estimated rays (`rays_per_submission`, in the old
        // estimate of a camera ray and its shadow rays per sample).
        let first = (FIRST_SUBMISSION_RAYS / self.first_submission_rays_per_sample(settings)).max(1);
        let cap = self.rays_per_submission / (1 + self.shadow_rays_per_hit);
        let mut sizer = Sizer::new(self.target_submission_ms, first, cap);
        let max_pass_samples = spi * copies * MAX_DISPATCHES_PER_SUBMISSION;
        let total = cw as u64 * h as u64 * spp as u64;
        let mut done = 0u64;
        // Samples accumulated per row of the region (a cancelled render
        // stops between samples, and a band's rows all get the same).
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
        let mut stats = SubmissionStats {
            timestamps: self.submit_res.has_timestamps(),
            copies,
            samples_per_invocation: spi,
            attempts: 1,
            ..SubmissionStats::default()
        };
        let stride = self.uniform_stride;
        let region_bytes = stride * MAX_DISPATCHES_PER_SUBMISSION as u64;
        let mut submissions = 0u64;
        let mut tokens = self.token;
        // A finished submission's sticky loop-budget flag was set.
        let mut budget_flagged = false;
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
            let band_copy_words = w * rows * ACCUM_WORDS;
            let status_at = copies * band_copy_words;
            let status_words = StatusWords {
                buffer: &accum,
                offset: status_at as u64 * 4,
                token: STATUS_DONE as usize,
            };
            let mut plan = BandPlan::new(cw, rows, spp);
            let mut sub = Submitter::new(
                &self.device,
                &self.queue,
                &self.adapter,
                &self.ctx_errors,
                &self.submit_res,
                self.wait_floor,
            );
            // What a finished pass adds: its time, its pixel-samples, and
            // whether every row of the band then has `samples.end` samples.
            let band_rows_samples = y0 as usize..(y0 + rows) as usize;
            let mut finished = |d: Done<(u64, Option<u32>)>, sizer: &mut Sizer, done: &mut u64, flagged: &mut bool| {
                *flagged |= d.status[STATUS_BUDGET as usize] != 0;
                sizer.timed(d.units, d.gpu_ms);
                stats.max_ms = stats.max_ms.max(d.gpu_ms);
                stats.total_ms += d.gpu_ms;
                *done += d.payload.0;
                if let Some(n) = d.payload.1 {
                    row_samples[band_rows_samples.clone()].fill(n);
                }
                progress(*done, total);
            };
            while !plan.done() {
                if done > 0 && plan.at_sample_boundary() && cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                    cancelled = true;
                    break;
                }
                if budget_flagged {
                    // Past llvmpipe's loop budget: this attempt's image
                    // could be wrong whatever follows; stop here and let
                    // `render_uploaded` retry at fewer samples.
                    break;
                }
                let pass = plan.next(self.pass_budget(&sizer, &plan, spi), max_pass_samples);
                let units = pass.pixels * pass.samples.len() as u64;
                sizer.planned(units);
                if submissions == 0 {
                    stats.first_units = units;
                }
                // The pass's dispatches: `copies` slices of `spi` samples
                // each (fewer in the last), each dispatch its own block.
                let row_stride = workgroup_row_stride(pass.rows);
                let uniform_region = (submissions % IN_FLIGHT as u64) * region_bytes;
                submissions += 1;
                let mut blocks = Vec::new();
                let mut dispatches = Vec::new();
                let mut s = pass.samples.start;
                let mut token = 0;
                while s < pass.samples.end {
                    let n = (spi * copies).min(pass.samples.end - s);
                    token = next_token(&mut tokens);
                    let u = Uniforms {
                        sample_offset: region.samples.start + s,
                        samples_in_pass: spi,
                        sample_end: region.samples.start + s + n,
                        tile_x: cx0,
                        tile_y: ry0 + y0,
                        tile_w: cw,
                        tile_h: rows,
                        block_x0: pass.x0,
                        block_y0: pass.y0,
                        block_step_x: pass.step_x,
                        block_step_y: pass.step_y,
                        pass_rows: pass.rows,
                        row_stride,
                        loop_budget: self.loop_budget(),
                        accum_y0: ry0 + y0,
                        accum_rows: rows,
                        accum_copy_words: band_copy_words,
                        accum_status: status_at,
                        status_token: token,
                        ..base
                    };
                    let mut block = bytemuck::bytes_of(&u).to_vec();
                    block.resize(stride as usize, 0);
                    blocks.extend(block);
                    dispatches.push(n.div_ceil(spi));
                    s += n;
                }
                stats.max_workgroups = stats
                    .max_workgroups
                    .max(pass.cols as u64 * pass.rows as u64 * dispatches.iter().copied().max().unwrap_or(1) as u64);
                self.queue.write_buffer(&self.uniforms, uniform_region, &blocks);
                let predicted = sizer.predict_ms(units);
                let payload = (units, pass.completes.then_some(pass.samples.end));
                let (pipeline, bind_group) = (&self.pipeline, &bind_group);
                let finished_pass = sub.submit(status_words, token, units, predicted, payload, |enc, ts| {
                    let mut cpass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                        label: Some("kdray render pass"),
                        timestamp_writes: ts,
                    });
                    cpass.set_pipeline(pipeline);
                    for (k, &slices) in dispatches.iter().enumerate() {
                        cpass.set_bind_group(0, bind_group, &[(uniform_region + k as u64 * stride) as u32]);
                        cpass.dispatch_workgroups(pass.cols, pass.rows, slices);
                    }
                })?;
                if let Some(d) = finished_pass {
                    finished(d, &mut sizer, &mut done, &mut budget_flagged);
                }
            }
            for d in sub.finish()? {
                finished(d, &mut sizer, &mut done, &mut budget_flagged);
            }
            drop(sub);
            if budget_flagged {
                stats.submissions = submissions as u32;
                self.stats = stats;
                self.token = tokens;
                let empty = RenderOutput::finished(Image::new(w, h), 0, start, (0, spp), Vec::new(), region);
                return Ok((empty, true));
            }
            let band_pixels = rows as usize * w as usize;
            let first_px = y0 as usize * w as usize;
            let out = &mut image.pixels[first_px..first_px + band_pixels];
            let keep_sums = region.keep_sums;
            let band_sums = if keep_sums {
                &mut sums[first_px..first_px + band_pixels]
            } else {
                &mut [][..]
            };
            let samples = &row_samples[y0 as usize..(y0 + rows) as usize];
            let copy_words = band_copy_words as usize;
            let (band_rays, status, merged) =
                self.read_back(&accum, &readback, accumulation_bytes_copies(w, rows, copies), |data| {
                    let words: &[u32] = bytemuck::cast_slice(data);
                    let status = &words[copies as usize * copy_words..];
                    let mut rays = 0u64;
                    let mut merged = true;
                    for (i, p) in out.iter_mut().enumerate() {
                        let at = i * ACCUM_WORDS as usize;
                        // The copies' exact sums and rays (integers: their
                        // order changes no bit).
                        let mut sum = PixelSum::default();
                        for c in 0..copies as usize {
                            let a = &words[c * copy_words + at..c * copy_words + at + ACCUM_WORDS as usize];
                            merged &= sum.merge(&PixelSum::from_limbs(&a[..12]));
                            rays += a[12] as u64;
                        }
                        *p = sum.mean(samples[i / w as usize]);
                        if keep_sums {
                            band_sums[i] = sum;
                        }
                    }
                    (
                        rays,
                        [status[STATUS_BUDGET as usize], status[STATUS_OVERFLOW as usize]],
                        merged,
                    )
                })?;
            rays += band_rays;
            budget_exceeded |= status[0] != 0;
            overflow |= status[1] != 0 || !merged;
            y0 += rows;
        }
        stats.submissions = submissions as u32;
        self.stats = stats;
        self.token = tokens;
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

    /// Waits for everything submitted, at most [`GpuRenderer::wait_floor`]
    /// (the read-back is a copy; any render submission before it was
    /// already waited for with its own bound): past it, or on a lost
    /// device, a GPU fault.
    pub(super) fn wait(&self) -> Result<()> {
        let waited = self.device.poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: Some(self.wait_floor),
        });
        self.ctx_errors.check().map_err(|e| {
            let msg = format!("{e:#}");
            if msg.contains("device lost") {
                gpu_fault(&self.adapter, msg)
            } else {
                e
            }
        })?;
        match waited {
            Ok(_) => Ok(()),
            Err(wgpu::PollError::Timeout) => Err(gpu_fault(
                &self.adapter,
                format!(
                    "the GPU did not finish within {:.1} s (a read-back or upload): it hung",
                    self.wait_floor.as_secs_f64()
                ),
            )),
            Err(e) => Err(gpu_fault(&self.adapter, format!("waiting for the GPU failed: {e}"))),
        }
    }
}

/// The status token after `*t` (never 0, the sentinel), stored in `*t`.
pub(super) fn next_token(t: &mut u32) -> u32 {
    *t = t.wrapping_add(1).max(1);
    *t
}
