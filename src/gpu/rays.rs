//! The ray kernel (`shaders/rays.wgsl`): closest hits of arbitrary rays by
//! the kernel's traversal alone, for the GPU's ray-throughput figures and
//! for tests of the traversal against the CPU's.

use super::arrays::base_uniforms;
use super::dispatch::next_token;
use super::layout::{GpuRay, GpuRayHit, NO_HIT, Uniforms};
use super::passes::check_size;
use super::pipeline::{RAY_BINDINGS, bind_group_layout, build_kernel};
use super::renderer::LOOP_LIMIT_MESSAGE;
use super::renderer::{GpuRenderer, SubmissionStats};
use super::shader::{FeatureSet, RAY_ENTRY_POINT, ShaderConfig, WORKGROUP_X, WORKGROUP_Y};
use super::submit::{FIRST_SUBMISSION_RAYS, IN_FLIGHT, Sizer, StatusWords, Submitter};
use crate::scene::RenderSettings;
use anyhow::{Result, anyhow, bail};
use std::time::Instant;
use wgpu::util::DeviceExt;

/// A closest hit found by [`GpuRenderer::trace_rays`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayHit {
    pub t: f32,
    /// Primitive index: triangles first, then spheres (as the k-d tree's).
    pub prim: u32,
    /// Barycentrics of the triangle's second and third vertex.
    pub u: f32,
    pub v: f32,
}

/// What [`GpuRenderer::trace_rays`] returns.
#[derive(Clone, Debug)]
pub struct TracedRays {
    /// One entry per ray, `None` for a miss.
    pub hits: Vec<Option<RayHit>>,
    /// From the first submission to the mapped read-back, every attempt
    /// (the ray upload before it is not included).
    pub ms: f64,
    /// Rays each invocation traced: a render's samples per invocation, or 1
    /// after a retry past llvmpipe's loop budget (in this call or before).
    pub per_invocation: u32,
}

impl GpuRenderer {
    /// Closest hits of `rays` (origin, unit direction, `t_max`) by the
    /// kernel's traversal alone, without camera or shading
    /// (`shaders/rays.wgsl`): the GPU's ray-throughput figures, and tests of
    /// the traversal with arbitrary rays against `SceneQuery::intersect`.
    /// Submissions of at most `rays_per_submission` rays, several rays per
    /// invocation (as many as a render's samples); on llvmpipe a set that
    /// exceeds the loop limit is traced again with one ray per invocation,
    /// and fails if it still does, rather than return hits the limit may
    /// have cut short.
    ///
    /// `ms` covers every attempt; after a retry the renderer keeps one ray
    /// per invocation.
    pub fn trace_rays(&mut self, rays: &[(crate::math::Ray, f32)]) -> Result<TracedRays> {
        self.check_usable()?;
        let r = self.trace_rays_unchecked(rays);
        self.note_fault(r)
    }

    fn trace_rays_unchecked(&mut self, rays: &[(crate::math::Ray, f32)]) -> Result<TracedRays> {
        let k = self.rays_per_invocation;
        let (hits, ms) = self.trace_rays_attempt(rays, k)?;
        if let Some(hits) = hits {
            return Ok(TracedRays {
                hits,
                ms,
                per_invocation: k,
            });
        }
        if k > 1 {
            self.rays_per_invocation = 1;
            let (hits, more) = self.trace_rays_attempt(rays, 1)?;
            if let Some(hits) = hits {
                return Ok(TracedRays {
                    hits,
                    ms: ms + more,
                    per_invocation: 1,
                });
            }
        }
        Err(self.ray_budget_error())
    }

    pub(super) fn ray_budget_error(&self) -> anyhow::Error {
        anyhow!(
            "{}: {LOOP_LIMIT_MESSAGE} (one ray: a budget of {} loop iterations), so its hit could be wrong",
            self.adapter,
            self.loop_budget()
        )
    }

    /// [`Self::trace_rays`] with `per_invocation` rays per invocation: the
    /// hits (`None` when an invocation exceeded the loop budget) and the
    /// milliseconds it took.
    pub(super) fn trace_rays_attempt(
        &mut self,
        rays: &[(crate::math::Ray, f32)],
        per_invocation: u32,
    ) -> Result<(Option<Vec<Option<RayHit>>>, f64)> {
        if rays.is_empty() {
            return Ok((Some(Vec::new()), 0.0));
        }
        let pipeline = match &self.ray_pipeline {
            Some(p) => p.clone(),
            None => {
                let layout = self.device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                    label: Some("kdray ray pipeline layout"),
                    bind_group_layouts: &[Some(&bind_group_layout(&self.device, &RAY_BINDINGS))],
                    immediate_size: 0,
                });
                let cfg = ShaderConfig {
                    kd_stack_size: self.kd_stack_size,
                    stack: self.stack,
                    push: self.push,
                    // The ray kernel traces geometry only: its layout has
                    // no materials or textures, so no alpha test (an
                    // alpha-tested triangle is a hit here, unlike in the
                    // render and AOV kernels).
                    features: FeatureSet {
                        alpha_cutout: false,
                        ..self.features
                    },
                    fault: self.fault_hook,
                };
                let (p, _) = build_kernel(self.kernel_target(&layout), &cfg, RAY_ENTRY_POINT, &RAY_BINDINGS)?;
                self.ctx_errors.check()?;
                self.ray_pipeline = Some(p.clone());
                p
            }
        };
        let n = rays.len() as u64;
        let rows: Vec<GpuRay> = rays
            .iter()
            .map(|(r, t_max)| {
                let (o, d) = (r.origin, r.dir);
                GpuRay {
                    origin_t_max: [o.x, o.y, o.z, *t_max],
                    dir: [d.x, d.y, d.z, 0.0],
                }
            })
            .collect();
        // One hit per ray and the status element.
        let hits_size = (n + 1) * std::mem::size_of::<GpuRayHit>() as u64;
        check_size(
            "rays",
            n * std::mem::size_of::<GpuRay>() as u64,
            self.max_binding,
            &self.adapter,
        )?;
        check_size("ray hits", hits_size, self.max_binding, &self.adapter)?;
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let ray_buf = self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("kdray rays"),
            contents: bytemuck::cast_slice(&rows),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let (hits, readback) = self.output_buffers("kdray ray hits", hits_size);
        let mut entries = vec![self.uniform_entry()];
        let scene_buffers = [
            &self.nodes,
            &self.prim_indices,
            &self.triangles,
            &self.spheres,
            &ray_buf,
            &hits,
        ];
        entries.extend(
            RAY_BINDINGS
                .iter()
                .zip(scene_buffers)
                .map(|(&(binding, _), b)| wgpu::BindGroupEntry {
                    binding,
                    resource: b.as_entire_binding(),
                }),
        );
        let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("kdray ray bind group"),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            bail!("cannot create ray buffers: {e}");
        }
        let frame = self.camera.frame(1, 1);
        let base = base_uniforms(&frame, &RenderSettings::default(), &self.arrays_meta, &self.tree);
        let group = (WORKGROUP_X * WORKGROUP_Y) as u64;
        // One dispatch per submission, at most 65,535 workgroups; sized by
        // time as renders are (the first two small), never over the
        // caller's `rays_per_submission`.
        let k = per_invocation.max(1) as u64;
        let mut sizer = Sizer::new(
            self.target_submission_ms,
            FIRST_SUBMISSION_RAYS,
            self.rays_per_submission.clamp(group, 65_535 * group * k),
        );
        // The ray upload (a staging copy on a discrete GPU) is not timed.
        self.queue.submit([]);
        self.wait()?;
        let start = Instant::now();
        // The status element after the last hit: x the loop-budget flag,
        // y the token.
        let status = StatusWords {
            buffer: &hits,
            offset: n * std::mem::size_of::<GpuRayHit>() as u64,
            token: 1,
        };
        let stride = self.uniform_stride;
        let mut tokens = self.token;
        let mut stats = SubmissionStats {
            timestamps: self.submit_res.has_timestamps(),
            copies: 1,
            samples_per_invocation: per_invocation,
            attempts: 1,
            ..SubmissionStats::default()
        };
        let mut sub = Submitter::new(
            &self.device,
            &self.queue,
            &self.adapter,
            &self.ctx_errors,
            &self.submit_res,
            self.wait_floor,
        );
        let mut first = 0u64;
        let mut serial = 0u64;
        let mut finished = Vec::new();
        while first < n {
            let count = sizer.budget().min(n - first);
            sizer.planned(count);
            if serial == 0 {
                stats.first_units = count;
            }
            let token = next_token(&mut tokens);
            let u = Uniforms {
                ray_first: first as u32,
                ray_count: count as u32,
                rays_per_invocation: k as u32,
                loop_budget: self.loop_budget(),
                status_token: token,
                ..base
            };
            // Alternate uniform blocks: the submission queued before this
            // one may still read the other.
            let offset = (serial % IN_FLIGHT as u64) * stride;
            serial += 1;
            self.queue.write_buffer(&self.uniforms, offset, bytemuck::bytes_of(&u));
            let groups = count.div_ceil(k).div_ceil(group) as u32;
            stats.max_workgroups = stats.max_workgroups.max(groups as u64);
            let predicted = sizer.predict_ms(count);
            let d = sub.submit(status, token, count, predicted, (), |enc, ts| {
                let mut cpass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("kdray ray pass"),
                    timestamp_writes: ts,
                });
                cpass.set_pipeline(&pipeline);
                cpass.set_bind_group(0, &bind_group, &[offset as u32]);
                cpass.dispatch_workgroups(groups, 1, 1);
            })?;
            finished.extend(d);
            for d in finished.drain(..) {
                sizer.timed(d.units, d.gpu_ms);
                stats.max_ms = stats.max_ms.max(d.gpu_ms);
                stats.total_ms += d.gpu_ms;
            }
            first += count;
        }
        for d in sub.finish()? {
            stats.max_ms = stats.max_ms.max(d.gpu_ms);
            stats.total_ms += d.gpu_ms;
        }
        drop(sub);
        stats.submissions = serial as u32;
        self.stats = stats;
        self.token = tokens;
        let (hits, ms) = self.read_back(&hits, &readback, hits_size, |data| {
            let ms = start.elapsed().as_secs_f64() * 1e3;
            let rows: &[GpuRayHit] = bytemuck::cast_slice(data);
            if rows[n as usize].t_prim_u_v[0] != 0 {
                return (None, ms);
            }
            let hits = rows[..n as usize]
                .iter()
                .map(|h| {
                    let r = h.t_prim_u_v;
                    (r[1] != NO_HIT).then_some(RayHit {
                        t: f32::from_bits(r[0]),
                        prim: r[1],
                        u: f32::from_bits(r[2]),
                        v: f32::from_bits(r[3]),
                    })
                })
                .collect();
            (Some(hits), ms)
        })?;
        self.ctx_errors.check()?;
        Ok((hits, ms))
    }
}
