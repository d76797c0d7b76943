//! The eframe application: UI code only. Rendering happens on the
//! [`Worker`] thread; this module turns input into [`RenderParams`] and
//! shows the latest accumulated frame.

use super::ViewOptions;
use super::camera::OrbitCamera;
use super::session::{self, RenderParams, ViewMode, Worker, WorkerFrame};
use super::state::ViewerSettings;
use crate::error_chain;
use crate::gpu::GpuContext;
use crate::render::Backend;
use crate::render::PreparedScene;
use crate::scene::{AreaLight, Light, Material};
use eframe::egui;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// How long after the last camera input the view counts as moving
/// (rendered at the reduced resolution).
const MOVING_GRACE: Duration = Duration::from_millis(250);

/// The scene currently shown and everything derived from it at runtime.
pub(super) struct Loaded {
    pub(super) path: PathBuf,
    /// The UI's copy (facts, picking); the worker has its own.
    pub(super) prepared: Arc<PreparedScene>,
    pub(super) warnings: Vec<String>,
    pub(super) orbit: OrbitCamera,
    pub(super) materials: Vec<Material>,
    /// Lights as loaded, scaled by `light_scale` for rendering.
    pub(super) lights: Vec<Light>,
    pub(super) light_scale: Vec<f32>,
    pub(super) selected: Option<u32>,
    pub(super) worker: Worker,
    /// The integrator the whitted-emission warning was last checked for
    /// (it is said once each time the switch turns to whitted).
    pub(super) warned_integrator: Option<crate::scene::Integrator>,
}

/// The viewer application.
pub struct ViewerApp {
    pub(super) settings: ViewerSettings,
    pub(super) options: ViewOptions,
    pub(super) gpu: Option<Arc<GpuContext>>,
    pub(super) gpu_note: Option<String>,
    pub(super) scene: Option<Loaded>,
    pub(super) texture: Option<egui::TextureHandle>,
    pub(super) shown: Option<WorkerFrame>,
    pub(super) messages: Vec<String>,
    pub(super) last_move: Option<Instant>,
    pub(super) fly: bool,
    pub(super) started: Instant,
    /// Set when `--frames` mode ends; read by [`super::run`].
    pub(super) outcome: Arc<Mutex<Option<Result<(), String>>>>,
    /// Render threads of scenes replaced, still finishing their pass.
    pub(super) retired: Vec<std::thread::JoinHandle<()>>,
    /// The tone map the shown texture was made with (a change re-uploads
    /// it without a new pass).
    pub(super) shown_tone: Option<(crate::tonemap::ToneMap, bool)>,
    /// The denoise setting last sent to the worker.
    pub(super) sent_denoise: Option<bool>,
    /// The image area's size in screen pixels (the render's size when it
    /// follows the window).
    pub(super) view_px: Option<(u32, u32)>,
}

impl ViewerApp {
    /// Builds the app: shares eframe's wgpu device for the tracer when it
    /// can, else opens its own, else renders on the CPU.
    pub fn new(
        cc: &eframe::CreationContext<'_>,
        options: ViewOptions,
        outcome: Arc<Mutex<Option<Result<(), String>>>>,
    ) -> Self {
        let mut settings: ViewerSettings = if options.frames.is_none() {
            cc.storage
                .and_then(|s| eframe::get_value(s, eframe::APP_KEY))
                .unwrap_or_default()
        } else {
            ViewerSettings::default()
        };
        if let Some(b) = options.backend {
            settings.backend = b;
        }
        if let Some(m) = options.mode {
            settings.mode = m;
        }
        if let Some(e) = options.exposure {
            settings.tone.exposure = e;
        }
        if let Some(c) = options.tonemap {
            settings.tone.curve = c;
        }
        let mut gpu_note = None;
        let gpu = match &cc.wgpu_render_state {
            Some(rs) => GpuContext::from_device(
                rs.instance.clone(),
                rs.adapter.clone(),
                rs.device.clone(),
                rs.queue.clone(),
            )
            .inspect(|_| {
                gpu_note = Some("tracer shares the UI's wgpu device".into());
            }),
            None => Err(anyhow::anyhow!("eframe has no wgpu device")),
        }
        .or_else(|e| {
            gpu_note = Some(format!("{}; tracer uses its own device", error_chain(&e)));
            GpuContext::new()
        });
        let gpu = match gpu {
            Ok(c) => Some(Arc::new(c)),
            Err(e) => {
                gpu_note = Some(format!("no GPU for the tracer ({}); CPU only", error_chain(&e)));
                settings.backend = Backend::Cpu;
                None
            }
        };
        let mut app = ViewerApp {
            settings,
            options,
            gpu,
            gpu_note,
            scene: None,
            texture: None,
            shown: None,
            messages: Vec::new(),
            last_move: None,
            fly: false,
            started: Instant::now(),
            outcome,
            retired: Vec::new(),
            shown_tone: None,
            sent_denoise: None,
            view_px: None,
        };
        let path = app.options.input.clone().or_else(|| app.settings.last_scene.clone());
        if let Some(p) = path {
            app.open(&p, &cc.egui_ctx);
        }
        app
    }

    /// Loads `path`, replacing the current scene; errors go to the message
    /// list (the current scene stays).
    fn open(&mut self, path: &Path, ctx: &egui::Context) {
        // The command line's --up and camera flags apply to its own input.
        let (up, camera) = match self.options.input.as_deref() == Some(path) {
            true => (self.options.up, self.options.camera),
            false => (None, Default::default()),
        };
        match session::load_with(path, up, &camera) {
            Ok((mut prepared, warnings)) => {
                if let Some(w) = self.options.width {
                    prepared.scene.settings.width = w.max(8);
                }
                if let Some(h) = self.options.height {
                    prepared.scene.settings.height = h.max(8);
                }
                let worker_copy = PreparedScene {
                    scene: prepared.scene.clone(),
                    tree: prepared.tree.clone(),
                    build_ms: prepared.build_ms,
                };
                let orbit = OrbitCamera::from_camera(&prepared.scene.camera);
                let materials = prepared.scene.materials.clone();
                let lights = prepared.scene.lights.clone();
                let light_scale = vec![1.0; lights.len()];
                let prepared = Arc::new(prepared);
                // Stop the old worker first (joined as the window closes).
                if let Some(old) = self.scene.take() {
                    self.retired.extend(old.worker.retire());
                }
                let c = ctx.clone();
                let params = RenderParams::of_scene(&prepared);
                let worker = Worker::spawn(
                    worker_copy,
                    self.gpu.clone(),
                    params,
                    Arc::new(move || c.request_repaint()),
                );
                self.scene = Some(Loaded {
                    path: path.to_path_buf(),
                    prepared,
                    warnings,
                    orbit,
                    materials,
                    lights,
                    light_scale,
                    selected: None,
                    worker,
                    warned_integrator: None,
                });
                self.shown = None;
                self.sent_denoise = None;
                self.settings.last_scene = std::fs::canonicalize(path).ok().or(Some(path.to_path_buf()));
            }
            Err(e) => {
                // Also on stderr, where a terminal user looks (a --frames
                // run prints its messages once as it ends).
                if self.options.frames.is_none() {
                    eprintln!("error: {}", error_chain(&e));
                }
                self.messages.push(error_chain(&e));
            }
        }
    }

    /// The parameters the UI wants rendered now.
    fn params(&self, moving: bool) -> Option<RenderParams> {
        let l = self.scene.as_ref()?;
        let s = &l.prepared.scene;
        let lights = l
            .lights
            .iter()
            .zip(&l.light_scale)
            .map(|(light, &k)| match *light {
                Light::Point { position, intensity } => Light::Point {
                    position,
                    intensity: intensity * k,
                },
                Light::Area(a) => Light::Area(AreaLight {
                    radiance: a.radiance * k,
                    ..a
                }),
            })
            .collect();
        let scale = self.settings.resolution_scale * if moving { self.settings.moving_scale } else { 1.0 };
        let (width, height) = match self.view_px {
            Some(px) if self.follows_window() => px,
            _ => (s.settings.width, s.settings.height),
        };
        Some(RenderParams {
            camera: l.orbit.camera(),
            materials: l.materials.clone(),
            lights,
            width,
            height,
            scale,
            spp_per_pass: self.settings.spp_per_pass.max(1),
            max_depth: self.settings.max_depth.unwrap_or(s.settings.max_depth),
            integrator: self.settings.integrator.unwrap_or(s.settings.integrator),
            backend: self.settings.backend,
            mode: self.settings.mode,
            max_samples: self.settings.max_samples.max(1),
            grow_passes: true,
        })
    }

    /// True when the render's size follows the window (no --width or
    /// --height on the command line).
    fn follows_window(&self) -> bool {
        self.options.width.is_none() && self.options.height.is_none()
    }

    /// Saves the accumulated image (not the UI) as PNG, or EXR when `path`
    /// ends in `.exr`; false (with a message) when nothing could be saved.
    pub(super) fn screenshot(&mut self, path: Option<PathBuf>) -> bool {
        let Some(frame) = &self.shown else {
            self.messages.push("nothing rendered yet".into());
            return false;
        };
        let path = path.unwrap_or_else(|| {
            let stem = self
                .scene
                .as_ref()
                .and_then(|l| l.path.file_stem())
                .map_or("kdray".into(), |s| s.to_string_lossy().into_owned());
            PathBuf::from(format!("{stem}-{}spp.png", frame.samples))
        });
        match self.settings.tone.save(&frame.image, &path) {
            Ok(()) => {
                self.messages.push(format!("saved {}", path.display()));
                true
            }
            Err(e) => {
                self.messages.push(format!("screenshot failed: {}", error_chain(&e)));
                false
            }
        }
    }

    fn handle_input(&mut self, ctx: &egui::Context) {
        let dropped: Vec<PathBuf> = ctx.input(|i| i.raw.dropped_files.iter().map(|f| f.path().to_path_buf()).collect());
        if let Some(p) = dropped.last() {
            self.open(p, ctx);
        }
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        let (ctrl_s, s, f, g, p, dt) = ctx.input(|i| {
            (
                i.modifiers.command && i.key_pressed(egui::Key::S),
                !i.modifiers.command && i.key_pressed(egui::Key::S),
                i.key_pressed(egui::Key::F),
                i.key_pressed(egui::Key::G),
                i.key_pressed(egui::Key::P),
                i.stable_dt.min(0.1),
            )
        });
        if ctrl_s || (s && !self.fly) {
            self.screenshot(None);
        }
        if p {
            self.settings.panel_open = !self.settings.panel_open;
        }
        if g {
            self.fly = !self.fly;
        }
        let Some(l) = self.scene.as_mut() else { return };
        if f {
            l.orbit.frame_all(&l.prepared.scene.bounds());
            self.last_move = Some(Instant::now());
        }
        if self.fly {
            let key = |k| ctx.input(|i| i.key_down(k) && !i.modifiers.command) as i32 as f32;
            let fwd = key(egui::Key::W) - key(egui::Key::S);
            let right = key(egui::Key::D) - key(egui::Key::A);
            let up = key(egui::Key::E) - key(egui::Key::Q);
            if fwd != 0.0 || right != 0.0 || up != 0.0 {
                let step = self.settings.fly_speed * l.orbit.distance * dt;
                l.orbit.fly(fwd * step, right * step, up * step);
                self.last_move = Some(Instant::now());
                ctx.request_repaint();
            }
        }
    }

    fn image_view(&mut self, ui: &mut egui::Ui) {
        // The render follows the window, one image pixel per screen pixel,
        // unless --width/--height fixed its size.
        let ppp = ui.ctx().pixels_per_point();
        let avail = ui.available_size();
        let side = |points: f32| ((points * ppp).floor() as u32).clamp(8, crate::scene::MAX_IMAGE_SIDE);
        self.view_px = Some((side(avail.x), side(avail.y)));
        let follows = self.follows_window();
        let Some(frame) = &self.shown else {
            ui.centered_and_justified(|ui| {
                ui.label(if self.scene.is_some() {
                    "rendering…"
                } else {
                    "drop a .toml scene or an .obj/.ply/.stl/.off model here"
                })
            });
            return;
        };
        let img = &frame.image;
        let tex = match &mut self.texture {
            Some(t) => t,
            None => return,
        };
        let (fw, fh) = (frame.params.width as f32, frame.params.height as f32);
        let k = if follows {
            1.0 / ppp
        } else {
            (avail.x / fw).min(avail.y / fh).max(0.01)
        };
        let size = egui::vec2(fw * k, fh * k);
        let _ = img;
        let resp = ui
            .centered_and_justified(|ui| {
                ui.add(egui::Image::new((tex.id(), size)).sense(egui::Sense::click_and_drag()))
            })
            .inner;
        let Some(l) = self.scene.as_mut() else { return };
        let mut moved = false;
        if resp.dragged_by(egui::PointerButton::Primary) && !ui.input(|i| i.modifiers.shift) {
            let d = resp.drag_delta();
            l.orbit.orbit(d.x * 0.01, d.y * 0.01);
            moved = d != egui::Vec2::ZERO;
        }
        if resp.dragged_by(egui::PointerButton::Secondary)
            || resp.dragged_by(egui::PointerButton::Middle)
            || (resp.dragged_by(egui::PointerButton::Primary) && ui.input(|i| i.modifiers.shift))
        {
            let d = resp.drag_delta();
            l.orbit.pan(d.x / size.y, d.y / size.y);
            moved = d != egui::Vec2::ZERO;
        }
        if resp.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                l.orbit.zoom((-scroll * 0.002).exp());
                moved = true;
            }
        }
        if resp.clicked()
            && let Some(p) = resp.interact_pointer_pos()
        {
            let u = (p.x - resp.rect.min.x) / resp.rect.width();
            let v = (p.y - resp.rect.min.y) / resp.rect.height();
            match session::pick(&l.prepared, &l.orbit.camera(), u, v, fw as u32, fh as u32) {
                Some((_, mat)) => l.selected = Some(mat),
                None => l.selected = None,
            }
        }
        if moved {
            self.last_move = Some(Instant::now());
        }
    }

    /// `--frames N`: saves the screenshot and closes once N samples per
    /// pixel of the still view are accumulated (or fails after a timeout).
    fn frames_mode(&mut self, ctx: &egui::Context) {
        let Some(n) = self.options.frames else { return };
        if self.outcome.lock().unwrap_or_else(|e| e.into_inner()).is_some() {
            return;
        }
        let want = self.params(false);
        // A debug view is complete after one pass: it never accumulates.
        let finished = match (&self.shown, &want) {
            (Some(f), Some(p)) => {
                f.params == *p
                    && match p.mode {
                        ViewMode::Render => f.samples >= n.min(p.max_samples),
                        _ => f.samples > 0,
                    }
            }
            _ => false,
        };
        let result = if finished {
            if let Some(e) = self.shown.as_ref().and_then(|f| f.error.clone()) {
                Some(Err(e))
            } else {
                let saved = match self.options.screenshot.clone() {
                    Some(path) => self.screenshot(Some(path)),
                    None => true,
                };
                // A failed screenshot's message says why; the run fails.
                Some(if saved {
                    Ok(())
                } else {
                    Err(self.messages.pop().unwrap_or_default())
                })
            }
        } else if let Some(e) = self.shown.as_ref().and_then(|f| f.error.clone()) {
            Some(Err(e))
        } else if self.scene.is_none() && !self.messages.is_empty() {
            // The load error is the run's error: printed once, below.
            Some(Err(std::mem::take(&mut self.messages).join("; ")))
        } else if self.started.elapsed() > Duration::from_secs(self.options.timeout_s) {
            Some(Err(format!(
                "--frames {n}: timed out after {} s",
                self.options.timeout_s
            )))
        } else {
            None
        };
        if let Some(r) = result {
            for m in &self.messages {
                eprintln!("{m}");
            }
            *self.outcome.lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
        ctx.request_repaint_after(Duration::from_millis(50));
    }
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        self.handle_input(&ctx);
        // Pick up the newest frame and upload it.
        if let Some(l) = &self.scene
            && self.sent_denoise != Some(self.settings.denoise)
        {
            l.worker.set_denoise(self.settings.denoise);
            self.sent_denoise = Some(self.settings.denoise);
        }
        if let Some(l) = &self.scene
            && let Some(f) = l.worker.latest()
            && (self.shown.as_ref().is_none_or(|s| s.serial != f.serial)
                || self.shown_tone != Some((self.settings.tone, self.settings.denoise)))
        {
            self.shown_tone = Some((self.settings.tone, self.settings.denoise));
            // The denoised image when asked for and made for this view.
            let img = match &f.denoised {
                Some((d, _, _)) if self.settings.denoise => d.as_ref(),
                _ => f.image.as_ref(),
            };
            let rgb = self.settings.tone.to_srgb8(img);
            let ci = egui::ColorImage::from_rgb([img.width as usize, img.height as usize], &rgb);
            match &mut self.texture {
                Some(t) => t.set(ci, egui::TextureOptions::LINEAR),
                None => self.texture = Some(ctx.load_texture("kdray-render", ci, egui::TextureOptions::LINEAR)),
            }
            self.shown = Some(f);
        }
        // The render is the larger part of the window: the panel starts at
        // 280 px and may be dragged to at most 45 % of the width (its long
        // lines wrap rather than widen it); P or the button hides it.
        let width = ctx.content_rect().width();
        let mut open = self.settings.panel_open;
        egui::Panel::right("kdray-panel")
            .default_size(280.0)
            .size_range(200.0..=(0.45 * width).max(220.0))
            .resizable(true)
            .show_collapsible(ui, &mut open, |ui| self.side_panel(ui));
        self.settings.panel_open = open;
        egui::CentralPanel::default().show(ui, |ui| {
            let label = if self.settings.panel_open {
                "hide panel (P)"
            } else {
                "show panel (P)"
            };
            ui.with_layout(egui::Layout::right_to_left(egui::Align::Min), |ui| {
                if ui.small_button(label).clicked() {
                    self.settings.panel_open = !self.settings.panel_open;
                }
            });
            self.image_view(ui)
        });
        // Send the current parameters (the worker ignores repeats).
        let moving = self.last_move.is_some_and(|t| t.elapsed() < MOVING_GRACE);
        let params = self.params(moving);
        if let (Some(l), Some(p)) = (&mut self.scene, &params)
            && l.warned_integrator != Some(p.integrator)
        {
            // The integrator switch made a scene that emits whitted: say
            // what it does not render (the loader said it for a whitted
            // scene file).
            l.warned_integrator = Some(p.integrator);
            let s = &l.prepared.scene;
            let change = crate::render::integrator_change_warning(s, s.settings.integrator, p.integrator);
            let transmission = crate::render::whitted_transmission_warning(s, p.integrator);
            for w in change.into_iter().chain(transmission) {
                eprintln!("warning: {}: {w}", l.path.display());
                self.messages.push(format!("warning: {w}"));
            }
        }
        if let (Some(l), Some(p)) = (&self.scene, params) {
            l.worker.set_params(p);
        }
        if moving {
            ctx.request_repaint_after(MOVING_GRACE);
        }
        self.frames_mode(&ctx);
    }

    /// Ends the render thread before eframe tears down its wgpu device.
    fn on_exit(&mut self) {
        if let Some(l) = self.scene.take() {
            l.worker.stop();
        }
        for h in self.retired.drain(..) {
            let _ = h.join();
        }
        self.gpu = None;
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        if self.options.frames.is_none() {
            eframe::set_value(storage, eframe::APP_KEY, &self.settings);
        }
    }
}
