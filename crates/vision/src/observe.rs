//! Detections (pixels) → parcels (world metres) → the task's observation.
//!
//! The pixel-to-world map is the renderer's: a frame of a scene shows the scene's bounds,
//! scaled uniformly and centred ([`Layout`]). The observation is then the env's own encoding
//! of those parcels ([`actuate_tasks::ParcelWorld::observe_parcels`]), so a policy sees a camera frame
//! exactly as it sees the simulator. What one frame cannot tell is set to rest: velocities
//! are 0 (the singulation state's v_x needs two frames), masses and grip are unknown.

use actuate_tasks::Env;
use actuate_tasks::conveyor::{Parcel, ParcelKind};
use actuate_tasks::render::{Renderer, Scene};

use crate::Detection;

/// How the frames of one scene map to the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    /// The scene's world rectangle (x0, y0, x1, y1), metres.
    pub bounds: (f32, f32, f32, f32),
    /// Frame width, pixels.
    pub width: u32,
    /// Frame height, pixels.
    pub height: u32,
}

impl Layout {
    /// The layout of `width × height` frames of `env`'s scene.
    pub fn of(env: &mut dyn Env, width: u32, height: u32) -> Self {
        Self {
            bounds: env.scene().bounds,
            width,
            height,
        }
    }

    /// The renderer's pixel → world map for frames of this layout, and metres per pixel
    /// (the map scales uniformly).
    fn pixel_map(self) -> (impl Fn(f32, f32) -> (f32, f32), f32) {
        let renderer = Renderer::new(self.width, self.height);
        let bounds = self.bounds;
        let to_world = move |px, py| {
            let scene = Scene {
                bounds,
                surfaces: &[],
                parcels: &[],
                goal_lines: &[],
                polygons: &[],
                speed_scale_mps: 1.0,
            };
            renderer.pixel_to_world(&scene, px, py)
        };
        let m_per_px = (to_world(1.0, 0.0).0 - to_world(0.0, 0.0).0).abs();
        (to_world, m_per_px)
    }
}

/// The parcels `detections` show in frames of `layout`, at rest, ids in detection order.
pub fn detections_to_parcels(detections: &[Detection], layout: Layout) -> Vec<Parcel> {
    let (to_world, m_per_px) = layout.pixel_map();
    detections
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let (x_m, y_m) = to_world(d.cx, d.cy);
            Parcel {
                id: i as u64,
                kind: if d.label == "envelope" {
                    ParcelKind::Envelope
                } else {
                    ParcelKind::Box
                },
                size_x_m: d.width * m_per_px,
                size_y_m: d.height * m_per_px,
                mass_kg: 0.0,
                friction: 0.0,
                x_m,
                y_m,
                // The world-to-pixel map flips y, so counter-clockwise on screen is
                // counter-clockwise in the world.
                angle_rad: d.angle,
                vx_mps: 0.0,
                vy_mps: 0.0,
                omega_radps: 0.0,
            }
        })
        .collect()
}
