//! The viewer's side panel: scene facts, progress, render settings, the
//! camera, light strengths, the selected material, and the heatmap legend.

use super::app::ViewerApp;
use super::camera::{OrbitCamera, camera_toml, write_camera};
use super::session::{ViewMode, heat_color};
use crate::error_chain;
use crate::math::Vec3;
use crate::render::Backend;
use crate::scene::{Bsdf, Integrator, Light};
use eframe::egui;
use std::time::Instant;

impl ViewerApp {
    pub(super) fn side_panel(&mut self, ui: &mut egui::Ui) {
        egui::ScrollArea::vertical().show(ui, |ui| {
            if !self.messages.is_empty() {
                for m in &self.messages {
                    ui.colored_label(egui::Color32::from_rgb(255, 120, 100), m);
                }
                if ui.small_button("clear messages").clicked() {
                    self.messages.clear();
                }
                ui.separator();
            }
            if let Some(frame) = &self.shown
                && let Some(e) = &frame.error
            {
                ui.colored_label(egui::Color32::from_rgb(255, 120, 100), format!("render failed: {e}"));
            }
            self.scene_facts(ui);
            self.live_stats(ui);
            self.render_settings(ui);
            self.tone_ui(ui);
            self.camera_ui(ui);
            self.lights_ui(ui);
            self.material_ui(ui);
            ui.separator();
            ui.label(
                "Left drag: orbit · right/middle drag: pan · wheel: zoom · click: pick\n\
                 F: frame all · G: fly mode (WASD, Q/E down/up) · S or Ctrl+S: screenshot\n\
                 P: hide/show this panel · drop a .toml/.obj/.ply/.stl/.off file to open it",
            );
        });
    }

    pub(super) fn scene_facts(&self, ui: &mut egui::Ui) {
        ui.heading("Scene");
        let Some(l) = &self.scene else {
            ui.label("no scene: drop a .toml scene or an .obj/.ply/.stl/.off model here");
            return;
        };
        let s = &l.prepared.scene;
        egui::Grid::new("facts").num_columns(2).show(ui, |ui| {
            ui.label("file");
            ui.add(egui::Label::new(l.path.display().to_string()).wrap());
            ui.end_row();
            ui.label("primitives");
            ui.label(format!("{} triangles, {} spheres", s.triangles.len(), s.spheres.len()));
            ui.end_row();
            if let Some(t) = &l.prepared.tree {
                ui.label("k-d tree");
                ui.label(format!(
                    "{} nodes, {} leaves, depth {}",
                    t.stats.nodes, t.stats.leaves, t.max_depth
                ));
                ui.end_row();
            }
            ui.label("build");
            ui.label(format!("{:.1} ms", l.prepared.build_ms));
            ui.end_row();
            let info = l.worker.info();
            ui.label("adapter");
            ui.add(
                egui::Label::new(match (&info.adapter, &info.gpu_error, info.ready) {
                    (_, _, false) => "starting…".to_string(),
                    (Some(a), None, _) => a.clone(),
                    (_, Some(e), _) => format!("none ({e})"),
                    (None, None, _) => "none".into(),
                })
                .wrap(),
            );
            ui.end_row();
            if info.ready {
                ui.label("rendering on");
                let auto = self.settings.backend == Backend::Auto;
                ui.add(
                    egui::Label::new(if auto {
                        format!("{} (auto: {})", info.backend.name(), info.auto_reason)
                    } else {
                        info.backend.name().to_string()
                    })
                    .wrap(),
                );
                ui.end_row();
            }
        });
        if let Some(n) = &self.gpu_note {
            ui.small(n);
        }
        for w in &l.warnings {
            ui.small(format!("warning: {w}"));
        }
    }

    pub(super) fn live_stats(&self, ui: &mut egui::Ui) {
        ui.separator();
        ui.heading("Progress");
        match &self.shown {
            Some(f) => {
                let (w, h) = (f.image.width, f.image.height);
                ui.label(format!(
                    "{} spp accumulated at {w}×{h} in {:.1} s",
                    f.samples, f.elapsed_s
                ));
                ui.label(format!(
                    "{:.1} ms per pass, {:.2} M rays/s",
                    f.stats.ms,
                    f.stats.rays_per_s / 1e6
                ));
            }
            None => {
                ui.label("waiting for the first pass…");
            }
        }
    }

    pub(super) fn render_settings(&mut self, ui: &mut egui::Ui) {
        ui.separator();
        ui.heading("Render");
        let st = &mut self.settings;
        egui::ComboBox::from_label("view")
            .selected_text(st.mode.label())
            .show_ui(ui, |ui| {
                for m in ViewMode::ALL {
                    ui.selectable_value(&mut st.mode, m, m.label());
                }
            });
        ui.horizontal(|ui| {
            ui.label("backend");
            ui.selectable_value(&mut st.backend, Backend::Auto, "auto")
                .on_hover_text("a hardware GPU, else the CPU (faster than a software GPU such as llvmpipe)");
            ui.selectable_value(&mut st.backend, Backend::Gpu, "GPU");
            ui.selectable_value(&mut st.backend, Backend::Cpu, "CPU");
        });
        let scene_integrator = self.scene.as_ref().map(|l| l.prepared.scene.settings.integrator);
        let mut integrator = st.integrator.or(scene_integrator).unwrap_or_default();
        ui.horizontal(|ui| {
            ui.label("integrator");
            let mut changed = ui
                .selectable_value(&mut integrator, Integrator::Path, "path")
                .on_hover_text("path tracing: indirect light, emission, the environment as a light (both backends)")
                .changed();
            changed |= ui
                .selectable_value(&mut integrator, Integrator::Whitted, "whitted")
                .on_hover_text("the original report's model: direct light, mirror and glass chains")
                .changed();
            if changed {
                st.integrator = Some(integrator);
            }
        });
        ui.add(egui::Slider::new(&mut st.spp_per_pass, 1..=16).text("spp per pass"));
        let scene_depth = self.scene.as_ref().map_or(8, |l| l.prepared.scene.settings.max_depth);
        let mut depth = st.max_depth.unwrap_or(scene_depth);
        if ui
            .add(egui::Slider::new(&mut depth, 1..=16).text("max depth"))
            .changed()
        {
            st.max_depth = Some(depth);
        }
        ui.add(egui::Slider::new(&mut st.resolution_scale, 0.1..=1.0).text("resolution scale"));
        ui.add(egui::Slider::new(&mut st.moving_scale, 0.1..=1.0).text("scale while moving"));
        ui.add(
            egui::Slider::new(&mut st.max_samples, 1..=16384)
                .logarithmic(true)
                .text("max spp"),
        );
        if ui.button("Save screenshot (S)").clicked() {
            self.screenshot(None);
        }
        if self.settings.mode.is_heatmap()
            && let Some(f) = &self.shown
        {
            heat_legend(ui, f.heat_max, self.settings.mode);
        }
    }

    pub(super) fn camera_ui(&mut self, ui: &mut egui::Ui) {
        let Some(l) = self.scene.as_mut() else { return };
        ui.separator();
        ui.heading("Camera");
        if ui
            .add(egui::Slider::new(&mut l.orbit.vfov_deg, 5.0..=120.0).text("field of view"))
            .changed()
        {
            self.last_move = Some(Instant::now());
        }
        ui.checkbox(&mut self.fly, "fly mode (G)");
        ui.add(
            egui::Slider::new(&mut self.settings.fly_speed, 0.05..=4.0)
                .logarithmic(true)
                .text("fly speed"),
        );
        ui.horizontal(|ui| {
            if ui.button("Frame all (F)").clicked() {
                l.orbit.frame_all(&l.prepared.scene.bounds());
                self.last_move = Some(Instant::now());
            }
            if ui.button("Reset").clicked() {
                l.orbit = OrbitCamera::from_camera(&l.prepared.scene.camera);
            }
        });
        let cam = l.orbit.camera();
        ui.horizontal(|ui| {
            if ui.button("Copy as TOML").clicked() {
                ui.ctx().copy_text(camera_toml(&cam));
                self.messages.push("camera copied to the clipboard".into());
            }
            let is_toml = l.path.extension().is_some_and(|e| e.eq_ignore_ascii_case("toml"));
            if ui
                .add_enabled(is_toml, egui::Button::new("Write to scene file"))
                .clicked()
            {
                match write_camera(&l.path, &cam) {
                    Ok(()) => self.messages.push(format!("camera written to {}", l.path.display())),
                    Err(e) => self.messages.push(error_chain(&e)),
                }
            }
        });
        ui.small(camera_toml(&cam));
    }

    pub(super) fn lights_ui(&mut self, ui: &mut egui::Ui) {
        let Some(l) = self.scene.as_mut() else { return };
        if l.lights.is_empty() {
            return;
        }
        ui.separator();
        ui.heading("Lights");
        for (i, (light, k)) in l.lights.iter().zip(l.light_scale.iter_mut()).enumerate() {
            let kind = match light {
                Light::Point { .. } => "point",
                Light::Area(_) => "area",
            };
            ui.add(egui::Slider::new(k, 0.0..=10.0).text(format!("light {i} ({kind}) ×")));
        }
    }

    pub(super) fn material_ui(&mut self, ui: &mut egui::Ui) {
        let Some(l) = self.scene.as_mut() else { return };
        ui.separator();
        ui.heading("Material");
        let names: Vec<String> = l.materials.iter().map(|m| m.name.clone()).collect();
        let name = |i: u32| names.get(i as usize).cloned().unwrap_or_else(|| format!("#{i}"));
        egui::ComboBox::from_label("selected")
            .selected_text(l.selected.map_or("(click the image)".into(), name))
            .show_ui(ui, |ui| {
                for i in 0..l.materials.len() as u32 {
                    ui.selectable_value(&mut l.selected, Some(i), name(i));
                }
            });
        let Some(sel) = l.selected else { return };
        let Some(m) = l.materials.get_mut(sel as usize) else {
            return;
        };
        let color = |ui: &mut egui::Ui, label: &str, v: &mut Vec3| {
            ui.horizontal(|ui| {
                let mut c = v.to_array();
                ui.color_edit_button_rgb(&mut c);
                ui.label(label);
                *v = Vec3::from(c);
            });
        };
        match &mut m.bsdf {
            Bsdf::Diffuse { albedo } => {
                ui.label("diffuse");
                color(ui, "albedo", albedo);
            }
            Bsdf::Glossy {
                albedo,
                specular,
                exponent,
            } => {
                ui.label("glossy");
                color(ui, "albedo", albedo);
                color(ui, "specular", specular);
                ui.add(
                    egui::Slider::new(exponent, 1.0..=2000.0)
                        .logarithmic(true)
                        .text("exponent"),
                );
            }
            Bsdf::Metal {
                reflectance,
                fresnel,
                roughness,
            } => {
                ui.label(if *fresnel { "metal" } else { "mirror" });
                color(ui, "reflectance", reflectance);
                // 0: the smooth (delta) BSDF; GGX α = roughness².
                ui.add(egui::Slider::new(roughness, 0.0..=1.0).text("roughness"));
            }
            Bsdf::Glass { ior, tint, roughness } => {
                ui.label("glass");
                ui.add(egui::Slider::new(ior, 1.0..=3.0).text("IOR"));
                color(ui, "tint", tint);
                ui.add(egui::Slider::new(roughness, 0.0..=1.0).text("roughness"));
            }
            Bsdf::Pbr {
                base_color,
                metallic,
                roughness,
                ior,
                transmission,
                thin_walled,
            } => {
                ui.label("pbr");
                color(ui, "base colour", base_color);
                ui.add(egui::Slider::new(metallic, 0.0..=1.0).text("metallic"));
                ui.add(egui::Slider::new(roughness, 0.0..=1.0).text("roughness"));
                ui.add(egui::Slider::new(ior, 1.0..=3.0).text("IOR"));
                ui.add(egui::Slider::new(transmission, 0.0..=1.0).text("transmission"));
                ui.checkbox(thin_walled, "thin-walled");
            }
        }
    }
}

/// The heatmap's colour ramp with its scale.
fn heat_legend(ui: &mut egui::Ui, max: u32, mode: ViewMode) {
    let what = if mode == ViewMode::HeatNodes {
        "nodes visited"
    } else {
        "primitives tested"
    };
    ui.label(format!("{what} per primary ray"));
    let (rect, _) = ui.allocate_exact_size(egui::vec2(ui.available_width().min(260.0), 16.0), egui::Sense::hover());
    let n = 64;
    for i in 0..n {
        let t = i as f32 / (n - 1) as f32;
        let c = heat_color(t);
        let srgb = |x: f32| (crate::image::linear_to_srgb(x) * 255.0).round() as u8;
        let x0 = rect.min.x + rect.width() * i as f32 / n as f32;
        let x1 = rect.min.x + rect.width() * (i + 1) as f32 / n as f32;
        ui.painter().rect_filled(
            egui::Rect::from_min_max(egui::pos2(x0, rect.min.y), egui::pos2(x1 + 0.5, rect.max.y)),
            0.0,
            egui::Color32::from_rgb(srgb(c.x), srgb(c.y), srgb(c.z)),
        );
    }
    ui.horizontal(|ui| {
        ui.label("0");
        ui.add_space((rect.width() - 60.0).max(0.0));
        ui.label(format!("{max}"));
    });
}

impl ViewerApp {
    /// Exposure and tone curve of the window and of PNG screenshots (the
    /// accumulation is linear: changing them starts no new pass).
    pub(super) fn tone_ui(&mut self, ui: &mut egui::Ui) {
        use crate::tonemap::ToneCurve;
        ui.separator();
        ui.heading("Look");
        let tone = &mut self.settings.tone;
        ui.add(egui::Slider::new(&mut tone.exposure, -10.0..=10.0).text("exposure (EV)"));
        egui::ComboBox::from_label("tone curve")
            .selected_text(tone.curve.name())
            .show_ui(ui, |ui| {
                for c in ToneCurve::ALL {
                    ui.selectable_value(&mut tone.curve, c, c.name());
                }
            });
        self.denoise_ui(ui);
    }

    /// The denoiser's toggle (denoise when the view rests: at 4, 16, 64, …
    /// samples and when done), "denoise now", and what it last did.
    pub(super) fn denoise_ui(&mut self, ui: &mut egui::Ui) {
        let built = cfg!(feature = "denoise");
        ui.horizontal(|ui| {
            ui.add_enabled(
                built,
                egui::Checkbox::new(&mut self.settings.denoise, "denoise (when resting)"),
            )
            .on_disabled_hover_text(crate::denoise::NOT_BUILT);
            if ui.add_enabled(built, egui::Button::new("denoise now")).clicked()
                && let Some(l) = &self.scene
            {
                l.worker.denoise_now();
                self.settings.denoise = true;
            }
        });
        if let Some(f) = &self.shown {
            if let Some((_, spp, ms)) = &f.denoised {
                ui.small(format!("denoised at {spp} spp in {ms:.0} ms (Open Image Denoise)"));
            }
            if let Some(e) = &f.denoise_error {
                ui.colored_label(egui::Color32::from_rgb(255, 120, 100), format!("denoise failed: {e}"));
            }
        }
    }
}
