//! A parcel: a rectangle with a mass, a pose and a velocity, in SI units.

use serde::Serialize;

use super::generator::ParcelDraw;

/// What a parcel is made of; envelopes are thin, light and grip the surface less.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ParcelKind {
    /// A box.
    Box,
    /// An envelope or polybag (seed 001 §5.2's out-of-distribution items).
    Envelope,
}

/// A parcel on the conveyor. Sizes are the rectangle's extents along world x and y at
/// `angle_rad = 0`; `(x_m, y_m)` is its barycentre.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Parcel {
    /// Unique within an episode, in order of generation.
    pub id: u64,
    /// Box or envelope.
    pub kind: ParcelKind,
    /// Extent along world x at angle 0, metres.
    pub size_x_m: f32,
    /// Extent along world y at angle 0, metres.
    pub size_y_m: f32,
    /// Mass, kilograms.
    pub mass_kg: f32,
    /// Coulomb friction coefficient against the conveyor surface (dynamic fidelities).
    pub friction: f32,
    /// Barycentre x, metres.
    pub x_m: f32,
    /// Barycentre y, metres.
    pub y_m: f32,
    /// Rotation about z, radians (counter-clockwise).
    pub angle_rad: f32,
    /// Velocity along x, m/s.
    pub vx_mps: f32,
    /// Velocity along y, m/s.
    pub vy_mps: f32,
    /// Angular velocity, rad/s.
    pub omega_radps: f32,
}

impl Parcel {
    /// A parcel of `draw`'s mass and grip with extents (x, y) at barycentre (x, y), at rest.
    pub fn at_rest(
        id: u64,
        draw: &ParcelDraw,
        (size_x_m, size_y_m): (f32, f32),
        (x_m, y_m): (f32, f32),
    ) -> Self {
        Self {
            id,
            kind: draw.kind,
            size_x_m,
            size_y_m,
            mass_kg: draw.mass_kg,
            friction: draw.friction,
            x_m,
            y_m,
            angle_rad: 0.0,
            vx_mps: 0.0,
            vy_mps: 0.0,
            omega_radps: 0.0,
        }
    }

    /// Half extents of the axis-aligned bounding box (rotation taken into account).
    #[inline]
    pub fn half_extents(&self) -> (f32, f32) {
        let (hx, hy) = (0.5 * self.size_x_m, 0.5 * self.size_y_m);
        if self.angle_rad == 0.0 {
            return (hx, hy);
        }
        let (s, c) = self.angle_rad.sin_cos();
        (c.abs() * hx + s.abs() * hy, s.abs() * hx + c.abs() * hy)
    }

    /// Smallest x of the bounding box.
    #[inline]
    pub fn x_min(&self) -> f32 {
        self.x_m - self.half_extents().0
    }
    /// Largest x of the bounding box.
    #[inline]
    pub fn x_max(&self) -> f32 {
        self.x_m + self.half_extents().0
    }
    /// Smallest y of the bounding box.
    #[inline]
    pub fn y_min(&self) -> f32 {
        self.y_m - self.half_extents().1
    }
    /// Largest y of the bounding box.
    #[inline]
    pub fn y_max(&self) -> f32 {
        self.y_m + self.half_extents().1
    }

    /// Footprint area, m².
    pub fn area_m2(&self) -> f32 {
        self.size_x_m * self.size_y_m
    }

    /// The rectangle's four corners, counter-clockwise, world frame.
    pub fn corners(&self) -> [(f32, f32); 4] {
        let (s, c) = self.angle_rad.sin_cos();
        let (hx, hy) = (0.5 * self.size_x_m, 0.5 * self.size_y_m);
        [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
            .map(|(u, v)| (self.x_m + c * u - s * v, self.y_m + s * u + c * v))
    }
}
