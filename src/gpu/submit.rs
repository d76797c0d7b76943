//! Submissions to the GPU: sized by the time the previous ones took, the
//! next one queued before the last is waited for, each proven to have run
//! (its status word) and waited for with a bound.
//!
//! - [`Sizer`]: how much work the next submission gets. A target time per
//!   submission ([`TARGET_SUBMISSION_MS`]), the rate of the last timed
//!   submission (GPU timestamps where the device has them, wall time
//!   otherwise), growth capped at [`MAX_GROWTH`]×, the first two small.
//! - [`Submitter`]: at most [`IN_FLIGHT`] submissions queued; after each,
//!   its timestamps and status word are copied to a small mappable slot.
//!   When a submission is done its status word must hold the token of its
//!   last dispatch (the host clears it to the sentinel 0 first:
//!   `shaders/status.wgsl`), the wait must end within its bound, and the
//!   device must not be lost; otherwise the render fails with a GPU fault
//!   ([`super::fault`]), never an image.

use super::fault::gpu_fault;
use super::renderer::GpuErrors;
use anyhow::Result;
use std::collections::VecDeque;
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The GPU time one submission is sized to take.
///
/// Why 100 ms: Windows resets a GPU whose work runs past 2 s (TDR, the
/// `TdrDelay` default), macOS's GPU watchdog acts on the same order, and
/// on both a submission is what the watchdog times. 100 ms leaves a factor
/// of 20 for a submission that costs more than its predecessors predicted
/// (sizes grow at most [`MAX_GROWTH`]× from one to the next, and a sample
/// split into subsets is split into interleaved ones of about equal cost),
/// keeps progress and Ctrl-C responsive (ten submissions a second), and
/// costs little: the next submission is queued before the last is waited
/// for, so the GPU does not idle between them, and a submission's fixed
/// cost (tens of microseconds on a hardware GPU, about a millisecond on
/// lavapipe) is about 1 % of it.
pub const TARGET_SUBMISSION_MS: f64 = 100.0;

/// The target on a CPU adapter (llvmpipe): no watchdog stops its work, and
/// a submission's fixed cost there is 1–25 ms (the larger on a loaded
/// machine, measured with one-block submissions in
/// `tests/gpu.rs::submissions_sized_by_time_give_the_same_bits`), so
/// 100 ms submissions would pay up to a quarter of their time for it and,
/// on a loaded machine, split one sample of a 320×240 image into subsets
/// of one sample per invocation (`LavapipeLimits` wants several: 1.45×
/// the time at one). Half a second keeps progress and Ctrl-C responsive,
/// and is about what the old fixed size of 2 M rays took on lavapipe.
pub const CPU_ADAPTER_TARGET_MS: f64 = 500.0;

/// Estimated rays of a render's first two submissions, which are sized
/// before any submission has been timed: about 0.3 ms on a hardware GPU at
/// a billion rays a second, 30–100 ms on lavapipe's two cores.
pub const FIRST_SUBMISSION_RAYS: u64 = 1 << 18;

/// The most a submission may grow over the one before it: a rate measured
/// on a small submission (where fixed costs weigh more) or on cheap pixels
/// cannot size the next one more than 4× as large.
pub const MAX_GROWTH: u64 = 4;

/// Submissions queued at once: the next is submitted before the last is
/// waited for, so the GPU has work while the host reads one result and
/// records the next submission.
pub const IN_FLIGHT: usize = 2;

/// The least time a render or ray submission is waited for before it is a
/// fault ([`Submitter`]): past it, and past [`WAIT_FACTOR`] times the
/// submission's predicted time, the GPU is taken to be hung (no watchdog
/// resets a compute kernel on Linux or on a headless GPU: without a bound
/// the wait could last forever).
pub const WAIT_FLOOR: Duration = Duration::from_secs(10);

/// The least wait on a CPU adapter (llvmpipe), where no watchdog stops
/// work and the time a submission takes is at the mercy of the CPU's
/// other load: with `cargo test` running several GPU tests at once on 2
/// cores under a load of 10, a 24 × 18 one-sample submission that takes
/// 0.1 s alone waited past 10 s once (`tests/gpu_specialize.rs`). The
/// bound is there so that a wedged driver cannot hang kdray forever.
pub const CPU_ADAPTER_WAIT_FLOOR: Duration = Duration::from_secs(300);

/// How many times its predicted time a submission may take before the
/// wait is a fault (when that is more than [`WAIT_FLOOR`]).
pub const WAIT_FACTOR: f64 = 20.0;

/// The bound of a pipeline build's warm-up dispatch, which on llvmpipe
/// includes the kernel's JIT compile: seconds for the all-features kernel on
/// a loaded machine (`docs/bench/measurements.md`), far more than any
/// render submission's.
pub const BUILD_WAIT: Duration = Duration::from_secs(300);

/// How much work the next submission gets, in the caller's units
/// (pixel-samples for renders, rays for the ray kernel).
#[derive(Clone, Debug)]
pub struct Sizer {
    target_ms: f64,
    first: u64,
    cap: u64,
    /// Units per millisecond of the last timed submission.
    rate: Option<f64>,
    /// Units of the last submission planned.
    last: u64,
}

impl Sizer {
    /// A sizer aiming at `target_ms` a submission, `first` units for the
    /// submissions made before any was timed, never more than `cap`.
    pub fn new(target_ms: f64, first: u64, cap: u64) -> Self {
        let cap = cap.max(1);
        Sizer {
            target_ms: target_ms.max(1e-3),
            first: first.clamp(1, cap),
            cap,
            rate: None,
            last: 0,
        }
    }

    /// The budget of the next submission.
    pub fn budget(&self) -> u64 {
        match self.rate {
            None => self.first,
            Some(r) => {
                let want = (r * self.target_ms).min(u64::MAX as f64 / 2.0) as u64;
                want.min(self.last.max(1).saturating_mul(MAX_GROWTH)).clamp(1, self.cap)
            }
        }
    }

    /// Records the size of the submission made (it may differ from the
    /// budget: whole blocks, the samples left).
    pub fn planned(&mut self, units: u64) {
        self.last = units;
    }

    /// Records that a submission of `units` took `ms` of GPU time.
    pub fn timed(&mut self, units: u64, ms: f64) {
        if ms > 0.0 && units > 0 {
            self.rate = Some(units as f64 / ms);
        }
    }

    /// The most units a submission may have (the caller's cap).
    pub fn cap(&self) -> u64 {
        self.cap
    }

    /// The predicted time of `units` (none before the first timing).
    pub fn predict_ms(&self, units: u64) -> Option<f64> {
        self.rate.map(|r| units as f64 / r)
    }
}

/// The bound a submission predicted to take `predicted_ms` is waited for.
pub fn wait_bound(floor: Duration, predicted_ms: Option<f64>) -> Duration {
    match predicted_ms {
        Some(ms) if ms.is_finite() => floor.max(Duration::from_secs_f64(ms * WAIT_FACTOR / 1e3)),
        _ => floor,
    }
}

/// Bytes of one read-back slot: the pass's two timestamps, then the three
/// status words.
const SLOT_BYTES: u64 = 32;
/// Offset of the status words in a slot.
const SLOT_STATUS: u64 = 16;

/// The long-lived objects of [`Submitter`]: one read-back slot per
/// submission in flight and, where the device has timestamp queries, their
/// query set and resolve buffer.
pub(super) struct SubmitResources {
    slots: Vec<wgpu::Buffer>,
    timestamps: Option<(wgpu::QuerySet, wgpu::Buffer)>,
    /// Nanoseconds per timestamp tick.
    period: f64,
}

impl SubmitResources {
    pub(super) fn new(device: &wgpu::Device, queue: &wgpu::Queue) -> Self {
        let slots = (0..IN_FLIGHT)
            .map(|_| {
                device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("kdray submission status"),
                    size: SLOT_BYTES,
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                })
            })
            .collect();
        let timestamps = device.features().contains(wgpu::Features::TIMESTAMP_QUERY).then(|| {
            let set = device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("kdray submission timestamps"),
                ty: wgpu::QueryType::Timestamp,
                count: 2 * IN_FLIGHT as u32,
            });
            let resolve = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("kdray timestamp resolve"),
                size: wgpu::QUERY_RESOLVE_BUFFER_ALIGNMENT * IN_FLIGHT as u64,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            });
            (set, resolve)
        });
        SubmitResources {
            slots,
            timestamps,
            period: queue.get_timestamp_period() as f64,
        }
    }

    /// The device times submissions with timestamp queries.
    pub(super) fn has_timestamps(&self) -> bool {
        self.timestamps.is_some()
    }
}

/// A submission that finished and checked out.
pub(super) struct Done<T> {
    pub payload: T,
    pub units: u64,
    /// GPU time (timestamps), or the wall time it held the queue.
    pub gpu_ms: f64,
    /// The three status words after it ([`StatusWords`]; the token's
    /// among them).
    pub status: [u32; 3],
}

struct Pending<T> {
    index: wgpu::SubmissionIndex,
    slot: usize,
    token: u32,
    token_index: usize,
    submitted: Instant,
    bound: Duration,
    predicted_ms: Option<f64>,
    units: u64,
    mapped: mpsc::Receiver<Result<(), wgpu::BufferAsyncError>>,
    payload: T,
}

/// Where the status of a submission lives: a buffer with `COPY_DST` and
/// `COPY_SRC` usage, the byte offset of three consecutive status words,
/// and which of them holds the token (cleared to the sentinel before the
/// submission; the others are the kernel's sticky flags, read back with
/// it).
#[derive(Clone, Copy)]
pub(super) struct StatusWords<'a> {
    pub buffer: &'a wgpu::Buffer,
    pub offset: u64,
    pub token: usize,
}

/// The submissions of one render (or one batch of rays): see the module
/// doc. Dropping it with submissions pending is fine (wgpu keeps the
/// buffers alive until the GPU is done), but their results are not checked:
/// call [`Submitter::finish`].
pub(super) struct Submitter<'a, T> {
    pub device: &'a wgpu::Device,
    pub queue: &'a wgpu::Queue,
    pub adapter: &'a str,
    pub errors: &'a GpuErrors,
    pub res: &'a SubmitResources,
    /// The least wait bound ([`WAIT_FLOOR`] unless a test lowers it).
    pub wait_floor: Duration,
    pending: VecDeque<Pending<T>>,
    serial: u64,
    last_done: Option<Instant>,
}

impl<'a, T> Submitter<'a, T> {
    pub(super) fn new(
        device: &'a wgpu::Device,
        queue: &'a wgpu::Queue,
        adapter: &'a str,
        errors: &'a GpuErrors,
        res: &'a SubmitResources,
        wait_floor: Duration,
    ) -> Self {
        Submitter {
            device,
            queue,
            adapter,
            errors,
            res,
            wait_floor,
            pending: VecDeque::new(),
            serial: 0,
            last_done: None,
        }
    }

    /// Records and submits one submission: the token's status word cleared
    /// to the sentinel, `record`'s compute pass (given the timestamp writes
    /// to put on it), the copies to the read-back slot. `token` is the status
    /// token of its last dispatch. Then, if [`IN_FLIGHT`] submissions are
    /// queued, waits for the oldest and returns it.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn submit(
        &mut self,
        status: StatusWords,
        token: u32,
        units: u64,
        predicted_ms: Option<f64>,
        payload: T,
        record: impl FnOnce(&mut wgpu::CommandEncoder, Option<wgpu::ComputePassTimestampWrites<'_>>),
    ) -> Result<Option<Done<T>>> {
        debug_assert!(token != 0, "0 is the sentinel");
        debug_assert!(self.pending.len() < IN_FLIGHT);
        let slot = (self.serial % IN_FLIGHT as u64) as usize;
        self.serial += 1;
        let slot_buf = &self.res.slots[slot];
        let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("kdray submission"),
        });
        let token_at = status.offset + 4 * status.token as u64;
        enc.clear_buffer(status.buffer, token_at, Some(4));
        let writes = self
            .res
            .timestamps
            .as_ref()
            .map(|(set, _)| wgpu::ComputePassTimestampWrites {
                query_set: set,
                beginning_of_pass_write_index: Some(2 * slot as u32),
                end_of_pass_write_index: Some(2 * slot as u32 + 1),
            });
        record(&mut enc, writes);
        if let Some((set, resolve)) = &self.res.timestamps {
            let at = wgpu::QUERY_RESOLVE_BUFFER_ALIGNMENT * slot as u64;
            enc.resolve_query_set(set, 2 * slot as u32..2 * slot as u32 + 2, resolve, at);
            enc.copy_buffer_to_buffer(resolve, at, slot_buf, 0, 16);
        }
        enc.copy_buffer_to_buffer(status.buffer, status.offset, slot_buf, SLOT_STATUS, 12);
        let index = self.queue.submit([enc.finish()]);
        let submitted = Instant::now();
        let (tx, rx) = mpsc::channel();
        slot_buf.slice(..).map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.pending.push_back(Pending {
            index,
            slot,
            token,
            token_index: status.token,
            submitted,
            bound: wait_bound(self.wait_floor, predicted_ms),
            predicted_ms,
            units,
            mapped: rx,
            payload,
        });
        if self.pending.len() >= IN_FLIGHT {
            return self.wait_oldest().map(Some);
        }
        Ok(None)
    }

    /// Waits for every queued submission, oldest first.
    pub(super) fn finish(&mut self) -> Result<Vec<Done<T>>> {
        let mut out = Vec::new();
        while !self.pending.is_empty() {
            out.push(self.wait_oldest()?);
        }
        Ok(out)
    }

    fn wait_oldest(&mut self) -> Result<Done<T>> {
        let p = self.pending.pop_front().expect("a pending submission");
        let waited = self.device.poll(wgpu::PollType::Wait {
            submission_index: Some(p.index.clone()),
            timeout: Some(p.bound),
        });
        // A lost device first: it is the cause of whatever follows.
        self.check_device()?;
        match waited {
            Ok(_) => {}
            Err(wgpu::PollError::Timeout) => {
                let predicted = match p.predicted_ms {
                    Some(ms) => format!("predicted {ms:.0} ms"),
                    None => "the first submissions of a render".to_string(),
                };
                return Err(gpu_fault(
                    self.adapter,
                    format!(
                        "a submission did not finish within {:.3} s ({predicted}): the kernel hung, or a driver \
                         watchdog (Windows TDR, macOS) stopped it",
                        p.bound.as_secs_f64()
                    ),
                ));
            }
            Err(e) => return Err(gpu_fault(self.adapter, format!("waiting for a submission failed: {e}"))),
        }
        let done_at = Instant::now();
        match p.mapped.try_recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                return Err(gpu_fault(
                    self.adapter,
                    format!("cannot read a submission's status: {e}"),
                ));
            }
            Err(_) => {
                return Err(gpu_fault(
                    self.adapter,
                    "a finished submission's status was never delivered",
                ));
            }
        }
        let slot_buf = &self.res.slots[p.slot];
        let (t0, t1, status) = {
            let data = slot_buf
                .slice(..)
                .get_mapped_range()
                .map_err(|e| gpu_fault(self.adapter, format!("cannot read a submission's status: {e}")))?;
            let w: &[u32] = bytemuck::cast_slice(&data);
            let ts = |i: usize| w[i] as u64 | (w[i + 1] as u64) << 32;
            let at = SLOT_STATUS as usize / 4;
            (ts(0), ts(2), [w[at], w[at + 1], w[at + 2]])
        };
        slot_buf.unmap();
        let word = status[p.token_index];
        if word != p.token {
            return Err(gpu_fault(
                self.adapter,
                if word == 0 {
                    "a submission came back with its status word at the sentinel: its kernel did not run, or \
                     was cut short (a driver that stops a command buffer and reports success leaves this)"
                        .to_string()
                } else {
                    format!(
                        "a submission's status word holds {word}, not its last dispatch's token {}: not every \
                         dispatch ran",
                        p.token
                    )
                },
            ));
        }
        let wall = (done_at - self.last_done.map_or(p.submitted, |d| d.max(p.submitted))).as_secs_f64() * 1e3;
        self.last_done = Some(done_at);
        let gpu_ms = if self.res.has_timestamps() && t1 > t0 {
            (t1 - t0) as f64 * self.res.period / 1e6
        } else {
            wall
        };
        Ok(Done {
            payload: p.payload,
            units: p.units,
            gpu_ms,
            status,
        })
    }

    /// A lost device (or another asynchronous error) since the last check.
    fn check_device(&self) -> Result<()> {
        self.errors.check().map_err(|e| {
            let msg = format!("{e:#}");
            if msg.contains("device lost") {
                gpu_fault(self.adapter, msg)
            } else {
                e
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_submissions_are_small_and_growth_is_capped() {
        let mut s = Sizer::new(100.0, 1000, u64::MAX);
        assert_eq!(s.budget(), 1000);
        s.planned(1000);
        assert_eq!(s.budget(), 1000, "no timing yet");
        // 1000 units in 0.01 ms: 10^7 a second would ask for 10^7 at once.
        s.timed(1000, 0.01);
        assert_eq!(s.budget(), 4000);
        s.planned(4000);
        s.timed(4000, 0.04);
        assert_eq!(s.budget(), 16_000);
        // Slower work shrinks the next at once.
        s.planned(16_000);
        s.timed(16_000, 800.0);
        assert_eq!(s.budget(), 2000);
        assert_eq!(s.predict_ms(2000), Some(100.0));
        // The cap holds.
        let mut c = Sizer::new(100.0, 50, 10);
        assert_eq!(c.budget(), 10);
        c.planned(10);
        c.timed(10, 1e-6);
        assert_eq!(c.budget(), 10);
    }

    #[test]
    fn waits_are_bounded_by_the_floor_or_the_prediction() {
        assert_eq!(wait_bound(WAIT_FLOOR, None), WAIT_FLOOR);
        assert_eq!(wait_bound(WAIT_FLOOR, Some(100.0)), WAIT_FLOOR);
        assert_eq!(wait_bound(WAIT_FLOOR, Some(1000.0)), Duration::from_secs(20));
        assert_eq!(wait_bound(Duration::ZERO, Some(f64::NAN)), Duration::ZERO);
    }
}
