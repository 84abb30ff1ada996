//! Top-down RGB frames of any conveyor state: surfaces (belts, AMS cells) shaded by speed with
//! an arrow for their direction, parcels as filled rotated rectangles, goal lines in red.
//! Appearance can be randomised (parcel colours and tape texture, lighting gain and gradient,
//! sensor noise, blur) so the vision detector sees varied frames. World y points up in the
//! image.

use image::{Rgb, RgbImage};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::conveyor::{Parcel, ParcelKind};

/// A conveyor surface: an axis-aligned rectangle moving with a velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surface {
    /// (x0, y0, x1, y1), metres.
    pub rect: (f32, f32, f32, f32),
    /// Surface velocity (vx, vy), m/s.
    pub velocity: (f32, f32),
    /// Whether a policy drives it.
    pub controlled: bool,
}

impl Surface {
    /// A surface moving with (vx, vy).
    pub fn belt(rect: (f32, f32, f32, f32), vx: f32, vy: f32, controlled: bool) -> Self {
        Self {
            rect,
            velocity: (vx, vy),
            controlled,
        }
    }
}

/// A line segment drawn over the scene (goal line, module exit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalLine {
    /// One end, metres.
    pub from: (f32, f32),
    /// The other end, metres.
    pub to: (f32, f32),
}

/// Everything a frame shows.
#[derive(Debug, Clone, Copy)]
pub struct Scene<'a> {
    /// World rectangle in view (x0, y0, x1, y1), metres.
    pub bounds: (f32, f32, f32, f32),
    /// Surfaces.
    pub surfaces: &'a [Surface],
    /// Parcels.
    pub parcels: &'a [Parcel],
    /// Goal lines.
    pub goal_lines: &'a [GoalLine],
    /// Filled convex polygons (projections of 3D parts), drawn over the surfaces in order.
    pub polygons: &'a [Polygon],
    /// Speed drawn at full brightness, m/s.
    pub speed_scale_mps: f32,
}

/// A filled convex polygon in world coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Polygon {
    /// Corners in order (either winding), metres.
    pub points: Vec<(f32, f32)>,
    /// Fill colour.
    pub colour: [u8; 3],
}

impl Polygon {
    /// The convex hull of `points` (Andrew's monotone chain), filled with `colour`.
    pub fn hull(mut points: Vec<(f32, f32)>, colour: [u8; 3]) -> Self {
        points.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        points.dedup();
        if points.len() < 3 {
            return Self { points, colour };
        }
        let cross = |o: (f32, f32), a: (f32, f32), b: (f32, f32)| {
            (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
        };
        let mut hull: Vec<(f32, f32)> = Vec::with_capacity(2 * points.len());
        for pass in 0..2 {
            let start = hull.len();
            let iter: Box<dyn Iterator<Item = &(f32, f32)>> = if pass == 0 {
                Box::new(points.iter())
            } else {
                Box::new(points.iter().rev())
            };
            for &p in iter {
                while hull.len() >= start + 2
                    && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
                {
                    hull.pop();
                }
                hull.push(p);
            }
            hull.pop();
        }
        Self {
            points: hull,
            colour,
        }
    }

    /// Whether (x, y) lies inside (counter-clockwise hull; edges included).
    fn contains(&self, x: f32, y: f32) -> bool {
        let n = self.points.len();
        n >= 3
            && (0..n).all(|i| {
                let (a, b) = (self.points[i], self.points[(i + 1) % n]);
                (b.0 - a.0) * (y - a.1) - (b.1 - a.1) * (x - a.0) >= 0.0
            })
    }
}

/// How a frame looks.
#[derive(Debug, Clone, PartialEq)]
pub struct Appearance {
    /// Floor colour.
    pub background: [u8; 3],
    /// Colour of a still surface; moving ones are brighter.
    pub surface: [u8; 3],
    /// Parcel colours, picked by parcel id.
    pub parcel_colours: Vec<[u8; 3]>,
    /// Envelope colour.
    pub envelope: [u8; 3],
    /// Draw a tape stripe along each box.
    pub tape: bool,
    /// Overall brightness gain.
    pub light_gain: f32,
    /// Brightness change from the left edge to the right edge (−0.3 … 0.3 typical).
    pub light_gradient: f32,
    /// Standard deviation of additive Gaussian noise, in 0–255 levels.
    pub noise_sigma: f32,
    /// Box-blur radius in pixels (0: none).
    pub blur_radius: u32,
    /// Seed of the noise.
    pub noise_seed: u64,
}

impl Default for Appearance {
    fn default() -> Self {
        Self {
            background: [40, 40, 44],
            surface: [90, 92, 98],
            parcel_colours: vec![
                [196, 154, 108],
                [181, 137, 92],
                [210, 175, 130],
                [160, 120, 80],
            ],
            envelope: [235, 235, 225],
            tape: true,
            light_gain: 1.0,
            light_gradient: 0.0,
            noise_sigma: 0.0,
            blur_radius: 0,
            noise_seed: 0,
        }
    }
}

impl Appearance {
    /// A random appearance: cardboard hues, white or brown tape, lighting, noise and blur
    /// (for synthetic detector data, cf. seed 001 §4.2.1's photometric jitter and noise).
    pub fn randomized(seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut jitter = |c: [u8; 3], amount: i32| {
            c.map(|v| (v as i32 + rng.random_range(-amount..=amount)).clamp(0, 255) as u8)
        };
        let base = jitter([190, 150, 105], 35);
        let colours = (0..6).map(|_| jitter(base, 30)).collect();
        let background = jitter([40, 40, 44], 15);
        let surface = jitter([90, 92, 98], 20);
        let envelope = jitter([230, 230, 220], 20);
        Self {
            background,
            surface,
            parcel_colours: colours,
            envelope,
            tape: rng.random::<f32>() < 0.7,
            light_gain: rng.random_range(0.75..1.25),
            light_gradient: rng.random_range(-0.3..0.3),
            noise_sigma: rng.random_range(0.0..8.0),
            blur_radius: rng.random_range(0..=1),
            noise_seed: rng.random(),
        }
    }
}

/// Renders scenes into frames of a fixed size.
#[derive(Debug, Clone)]
pub struct Renderer {
    /// Frame width, pixels.
    pub width: u32,
    /// Frame height, pixels.
    pub height: u32,
    /// Look of the frames.
    pub appearance: Appearance,
}

/// Maps world metres to pixels, keeping the aspect ratio and centring the scene.
#[derive(Debug, Clone, Copy)]
struct View {
    scale: f32,
    ox: f32,
    oy: f32,
    height: f32,
}

impl View {
    fn new(bounds: (f32, f32, f32, f32), width: u32, height: u32) -> Self {
        let (w, h) = (bounds.2 - bounds.0, bounds.3 - bounds.1);
        let scale = (width as f32 / w).min(height as f32 / h);
        let ox = 0.5 * (width as f32 - scale * w) - scale * bounds.0;
        let oy = 0.5 * (height as f32 - scale * h) - scale * bounds.1;
        Self {
            scale,
            ox,
            oy,
            height: height as f32,
        }
    }
    #[inline]
    fn to_px(self, x: f32, y: f32) -> (f32, f32) {
        (
            self.ox + self.scale * x,
            self.height - (self.oy + self.scale * y),
        )
    }
    #[inline]
    fn to_world(self, px: f32, py: f32) -> (f32, f32) {
        (
            (px - self.ox) / self.scale,
            (self.height - py - self.oy) / self.scale,
        )
    }
}

impl Renderer {
    /// A renderer with the default look.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            appearance: Appearance::default(),
        }
    }

    /// Pixel position of a world point in this renderer's frames of `scene`.
    pub fn world_to_pixel(&self, scene: &Scene<'_>, x: f32, y: f32) -> (f32, f32) {
        View::new(scene.bounds, self.width, self.height).to_px(x, y)
    }

    /// World position of a pixel centre in frames of `scene`.
    pub fn pixel_to_world(&self, scene: &Scene<'_>, px: f32, py: f32) -> (f32, f32) {
        View::new(scene.bounds, self.width, self.height).to_world(px, py)
    }

    /// A new frame of `scene`.
    pub fn render(&self, scene: &Scene<'_>) -> RgbImage {
        let mut img = RgbImage::new(self.width, self.height);
        self.render_into(scene, &mut img);
        img
    }

    /// Draws `scene` into `img` (resized if needed).
    pub fn render_into(&self, scene: &Scene<'_>, img: &mut RgbImage) {
        if img.dimensions() != (self.width, self.height) {
            *img = RgbImage::new(self.width, self.height);
        }
        let ap = &self.appearance;
        let view = View::new(scene.bounds, self.width, self.height);
        for p in img.pixels_mut() {
            *p = Rgb(ap.background);
        }
        for s in scene.surfaces {
            let speed = (s.velocity.0.hypot(s.velocity.1) / scene.speed_scale_mps).clamp(0.0, 1.0);
            let shade = 0.75 + 0.5 * speed;
            let colour = ap.surface.map(|c| (c as f32 * shade).min(255.0) as u8);
            let (x0, y1) = view.to_px(s.rect.0, s.rect.1);
            let (x1, y0) = view.to_px(s.rect.2, s.rect.3);
            fill_rect(img, x0, y0, x1, y1, colour);
            if speed > 0.0 {
                let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
                let half = 0.4 * (x1 - x0).min(y1 - y0) * speed.max(0.25);
                let norm = s.velocity.0.hypot(s.velocity.1);
                let (dx, dy) = (s.velocity.0 / norm, -s.velocity.1 / norm);
                let arrow = ap.surface.map(|c| (c as f32 * 1.6).min(255.0) as u8);
                draw_line(
                    img,
                    (cx - dx * half, cy - dy * half),
                    (cx + dx * half, cy + dy * half),
                    arrow,
                );
            }
        }
        for poly in scene.polygons {
            fill_polygon(img, &view, poly);
        }
        for g in scene.goal_lines {
            let (a, b) = (view.to_px(g.from.0, g.from.1), view.to_px(g.to.0, g.to.1));
            draw_line(img, a, b, [220, 40, 40]);
        }
        for p in scene.parcels {
            self.draw_parcel(img, &view, p);
        }
        self.post_process(img);
    }

    fn draw_parcel(&self, img: &mut RgbImage, view: &View, p: &Parcel) {
        let ap = &self.appearance;
        let colour = match p.kind {
            ParcelKind::Envelope => ap.envelope,
            ParcelKind::Box => ap.parcel_colours[(p.id as usize) % ap.parcel_colours.len()],
        };
        let corners = p.corners().map(|(x, y)| view.to_px(x, y));
        let (mut px0, mut py0, mut px1, mut py1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
        for (x, y) in corners {
            px0 = px0.min(x);
            py0 = py0.min(y);
            px1 = px1.max(x);
            py1 = py1.max(y);
        }
        let (w, h) = (self.width as i64, self.height as i64);
        let (ix0, iy0) = ((px0.floor() as i64).max(0), (py0.floor() as i64).max(0));
        let (ix1, iy1) = (
            (px1.ceil() as i64).min(w - 1),
            (py1.ceil() as i64).min(h - 1),
        );
        let (s, c) = p.angle_rad.sin_cos();
        let (hx, hy) = (0.5 * p.size_x_m, 0.5 * p.size_y_m);
        let edge = 1.5 / view.scale;
        let tape_half = 0.12 * hy.min(hx);
        let tape_along_x = hx >= hy;
        for iy in iy0..=iy1 {
            for ix in ix0..=ix1 {
                let (wx, wy) = view.to_world(ix as f32 + 0.5, iy as f32 + 0.5);
                let (dx, dy) = (wx - p.x_m, wy - p.y_m);
                let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
                if u.abs() > hx || v.abs() > hy {
                    continue;
                }
                let mut col = colour;
                if hx - u.abs() < edge || hy - v.abs() < edge {
                    col = col.map(|x| (x as f32 * 0.6) as u8);
                } else if ap.tape && p.kind == ParcelKind::Box {
                    let across = if tape_along_x { v } else { u };
                    if across.abs() < tape_half {
                        col = col.map(|x| (x as f32 * 0.8 + 40.0).min(255.0) as u8);
                    }
                }
                img.put_pixel(ix as u32, iy as u32, Rgb(col));
            }
        }
    }

    fn post_process(&self, img: &mut RgbImage) {
        let ap = &self.appearance;
        if ap.light_gain != 1.0 || ap.light_gradient != 0.0 {
            let w = self.width as f32;
            for (x, _, p) in img.enumerate_pixels_mut() {
                let g = ap.light_gain * (1.0 + ap.light_gradient * (x as f32 / w - 0.5));
                p.0 = p.0.map(|c| (c as f32 * g).clamp(0.0, 255.0) as u8);
            }
        }
        if ap.blur_radius > 0 {
            box_blur(img, ap.blur_radius);
        }
        if ap.noise_sigma > 0.0 {
            // Gaussian sensor noise from a table of 4,096 seeded draws, indexed by a cheap
            // hash of the pixel: the same frame for the same seed, ~20× faster than a draw
            // per channel.
            let mut rng = ChaCha8Rng::seed_from_u64(ap.noise_seed);
            let normal = Normal::new(0.0f32, ap.noise_sigma).expect("sigma is positive");
            let table: Vec<f32> = (0..4096).map(|_| normal.sample(&mut rng)).collect();
            let mut state: u32 = (ap.noise_seed as u32) | 1;
            for v in img.iter_mut() {
                state ^= state << 13;
                state ^= state >> 17;
                state ^= state << 5;
                *v = (*v as f32 + table[(state & 4095) as usize]).clamp(0.0, 255.0) as u8;
            }
        }
    }
}

/// Fills `poly` (a counter-clockwise convex hull) pixel by pixel over its bounding box.
fn fill_polygon(img: &mut RgbImage, view: &View, poly: &Polygon) {
    if poly.points.len() < 3 {
        return;
    }
    let px: Vec<(f32, f32)> = poly.points.iter().map(|&(x, y)| view.to_px(x, y)).collect();
    let (w, h) = (img.width() as i64, img.height() as i64);
    let fold = |f: fn(f32, f32) -> f32, i: usize, init: f32| {
        px.iter()
            .map(|p| if i == 0 { p.0 } else { p.1 })
            .fold(init, f)
    };
    let (x0, x1) = (fold(f32::min, 0, f32::MAX), fold(f32::max, 0, f32::MIN));
    let (y0, y1) = (fold(f32::min, 1, f32::MAX), fold(f32::max, 1, f32::MIN));
    for iy in (y0.floor() as i64).max(0)..=(y1.ceil() as i64).min(h - 1) {
        for ix in (x0.floor() as i64).max(0)..=(x1.ceil() as i64).min(w - 1) {
            let (wx, wy) = view.to_world(ix as f32 + 0.5, iy as f32 + 0.5);
            if poly.contains(wx, wy) {
                img.put_pixel(ix as u32, iy as u32, Rgb(poly.colour));
            }
        }
    }
}

fn fill_rect(img: &mut RgbImage, x0: f32, y0: f32, x1: f32, y1: f32, colour: [u8; 3]) {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let (ix0, iy0) = ((x0.round() as i64).max(0), (y0.round() as i64).max(0));
    let (ix1, iy1) = ((x1.round() as i64).min(w), (y1.round() as i64).min(h));
    for y in iy0..iy1 {
        for x in ix0..ix1 {
            img.put_pixel(x as u32, y as u32, Rgb(colour));
        }
    }
}

fn draw_line(img: &mut RgbImage, a: (f32, f32), b: (f32, f32), colour: [u8; 3]) {
    let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).max(1);
    for i in 0..=steps {
        let t = i as f32 / steps as f32;
        let (x, y) = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
        if x >= 0.0 && y >= 0.0 && (x as u32) < img.width() && (y as u32) < img.height() {
            img.put_pixel(x as u32, y as u32, Rgb(colour));
        }
    }
}

/// Separable box blur of radius `r`, on the raw RGB buffer.
fn box_blur(img: &mut RgbImage, r: u32) {
    let (w, h, r) = (img.width() as usize, img.height() as usize, r as usize);
    let src: Vec<u8> = img.as_raw().clone();
    let mut tmp = vec![0u8; src.len()];
    // Horizontal pass, then vertical; each output is the mean of the taps inside the frame.
    for y in 0..h {
        let row = &src[y * w * 3..(y + 1) * w * 3];
        let out = &mut tmp[y * w * 3..(y + 1) * w * 3];
        for x in 0..w {
            let (lo, hi) = (x.saturating_sub(r), (x + r).min(w - 1));
            for c in 0..3 {
                let sum: u32 = (lo..=hi).map(|k| row[k * 3 + c] as u32).sum();
                out[x * 3 + c] = (sum / (hi - lo + 1) as u32) as u8;
            }
        }
    }
    let dst: &mut [u8] = img;
    for y in 0..h {
        let (lo, hi) = (y.saturating_sub(r), (y + r).min(h - 1));
        let n = (hi - lo + 1) as u32;
        for i in 0..w * 3 {
            let sum: u32 = (lo..=hi).map(|k| tmp[k * w * 3 + i] as u32).sum();
            dst[y * w * 3 + i] = (sum / n) as u8;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_parcel_is_drawn_where_it_is() {
        let parcel = Parcel {
            id: 0,
            kind: ParcelKind::Box,
            size_x_m: 0.4,
            size_y_m: 0.2,
            mass_kg: 1.0,
            friction: 0.5,
            x_m: 1.0,
            y_m: 0.5,
            angle_rad: 0.0,
            vx_mps: 0.0,
            vy_mps: 0.0,
            omega_radps: 0.0,
        };
        let surfaces = [Surface::belt((0.0, 0.0, 2.0, 1.0), 0.3, 0.0, true)];
        let scene = Scene {
            bounds: (0.0, 0.0, 2.0, 1.0),
            surfaces: &surfaces,
            parcels: std::slice::from_ref(&parcel),
            goal_lines: &[],
            polygons: &[],
            speed_scale_mps: 0.3,
        };
        let r = Renderer::new(200, 100);
        let img = r.render(&scene);
        let (px, py) = r.world_to_pixel(&scene, 1.05, 0.55);
        let inside = img.get_pixel(px as u32, py as u32).0;
        let outside = img.get_pixel(20, 20).0;
        assert_ne!(inside, outside);
        assert_eq!(inside, r.appearance.parcel_colours[0]);
        // Randomised looks keep the frame size, change the pixels, and repeat for a seed.
        let mut r2 = r.clone();
        r2.appearance = Appearance::randomized(3);
        let a = r2.render(&scene);
        assert_eq!(a.dimensions(), (200, 100));
        assert_ne!(a, img);
        assert_eq!(a, r2.render(&scene));
        r2.appearance = Appearance::randomized(4);
        assert_ne!(a, r2.render(&scene));
        // Noise and blur alone: the plain look plus σ = 8 noise differs from it by about σ.
        let mut noisy = r.clone();
        noisy.appearance.noise_sigma = 8.0;
        let n = noisy.render(&scene);
        let mean_abs: f64 = n
            .as_raw()
            .iter()
            .zip(img.as_raw())
            .map(|(&x, &y)| (x as f64 - y as f64).abs())
            .sum::<f64>()
            / n.as_raw().len() as f64;
        assert!((4.0..9.0).contains(&mean_abs), "mean |noise| {mean_abs}");
        let mut blurred = r.clone();
        blurred.appearance.blur_radius = 1;
        let b = blurred.render(&scene);
        let (px, py) = r.world_to_pixel(&scene, 1.2, 0.5); // the parcel's right edge
        assert_ne!(
            b.get_pixel(px as u32, py as u32),
            img.get_pixel(px as u32, py as u32)
        );
    }
}
