//! Rendering the runway scene with `tiny-skia`: every ground quad is clipped
//! at the camera's near plane, projected and filled; its colour comes from a
//! physically motivated lighting model evaluated at its centre.
//!
//! Lighting under the environment ⟨ambient, sun⟩:
//!
//! - the ambient level a is the scene's overall light (dusk at 0.2, bright
//!   day at 1.2): it scales the sky light and the direct sun alike, so a dark
//!   environment is dark everywhere while the camera's exposure and noise
//!   stay fixed;
//! - irradiance = a · (0.55 + 0.55 · max(0, sin α)) for the sun at
//!   elevation α = 0.6 − s straight ahead along the runway (high at the
//!   nominal s = 0, at the horizon for s = 0.6);
//! - diffuse colour = albedo · irradiance; a Blinn–Phong specular glint
//!   (weight and exponent per material) from the sun on the asphalt and the
//!   paint, which saturates the runway when the sun is low ahead;
//! - aerial perspective: colours blend towards the sky's horizon colour with
//!   distance (1 − exp(−d / 9 km));
//! - a bloom (a radial glow around the sun's image position, and a veil over
//!   the whole image) when the sun is near the view;
//! - sensor noise: per pixel, uniform ±4/255, seeded from the bits of the
//!   pose and the environment, so an image is a function of (x, e).

use nalgebra::{Point3, Vector3};
use tiny_skia::{
    Color, FillRule, GradientStop, LinearGradient, Paint, PathBuilder, Pixmap, Point,
    RadialGradient, Rect, Shader, SpreadMode, Transform,
};

use super::pinhole::{CameraPose, PinholeCamera};
use super::scene::{Material, Quad, Scene};
use crate::geom::mix;

/// The AutoLand environment: ambient light and the sun's elevation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    /// Ambient (sky) light intensity, nominally 1.0 (the paper's range [0.2, 1.2]).
    pub ambient: f64,
    /// The sun's angle (rad, the paper's range [−0.1, 0.6]): the sun stands
    /// ahead of the aircraft, in the runway's vertical plane, at elevation
    /// [`SUN_TOP`] − `sun` — high at the nominal 0, sinking to the horizon at 0.6.
    pub sun: f64,
}

impl Default for Lighting {
    /// The nominal environment e_d = ⟨1.0, 0.0⟩.
    fn default() -> Lighting {
        Lighting {
            ambient: 1.0,
            sun: 0.0,
        }
    }
}

/// The sun's elevation (rad) at the nominal environment.
pub const SUN_TOP: f64 = 0.6;
const SUN: f64 = 0.55;
const NEAR: f64 = 0.5;
const HAZE_M: f64 = 9000.0;

impl Lighting {
    /// The sun's elevation above the runway plane (rad).
    pub fn sun_elevation(&self) -> f64 {
        SUN_TOP - self.sun
    }

    /// The direct sun's intensity: it dims with the ambient level.
    pub fn sun_intensity(&self) -> f64 {
        SUN * self.ambient
    }

    /// Unit vector towards the sun (scene frame: ahead along the runway, up).
    pub fn sun_direction(&self) -> Vector3<f64> {
        let a = self.sun_elevation();
        Vector3::new(a.cos(), 0.0, a.sin())
    }

    fn sky(&self) -> ([f64; 3], [f64; 3]) {
        let k = self.ambient;
        (
            [0.32 * k, 0.50 * k, 0.80 * k],
            [0.72 * k, 0.78 * k, 0.86 * k],
        )
    }

    /// Linear RGB of a ground point of `material` at `p` seen from `eye`.
    fn shade(&self, m: &Material, p: &Point3<f64>, eye: &Point3<f64>) -> [f64; 3] {
        let l = self.sun_direction();
        let n = Vector3::z();
        let irr = self.ambient * (0.55 + SUN * l.dot(&n).max(0.0));
        let v = (eye - p).normalize();
        let h = (l + v).normalize();
        // The glint fades in as the sun rises above the horizon.
        let up = ((self.sun_elevation() + 0.02) / 0.07).clamp(0.0, 1.0);
        let spec = m.specular * self.sun_intensity() * up * h.dot(&n).max(0.0).powf(m.shininess);
        let d = (eye - p).norm();
        let fog = 1.0 - (-d / HAZE_M).exp();
        let (_, horizon) = self.sky();
        let mut c = [0.0; 3];
        for i in 0..3 {
            let lit = m.albedo[i] * irr + spec;
            c[i] = lit * (1.0 - fog) + horizon[i] * fog;
        }
        c
    }
}

/// Linear [0, ∞) to an 8-bit sRGB-ish value (gamma 2.2, clipped: bright glare saturates).
fn encode(v: f64) -> u8 {
    (v.clamp(0.0, 1.0).powf(1.0 / 2.2) * 255.0).round() as u8
}

fn colour(c: [f64; 3], alpha: f64) -> Color {
    Color::from_rgba8(
        encode(c[0]),
        encode(c[1]),
        encode(c[2]),
        (alpha.clamp(0.0, 1.0) * 255.0).round() as u8,
    )
}

/// Clip a polygon (camera frame) to z ≥ NEAR (Sutherland–Hodgman).
fn clip_near(poly: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    let mut out = Vec::with_capacity(poly.len() + 2);
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        let (ia, ib) = (a.z >= NEAR, b.z >= NEAR);
        if ia {
            out.push(a);
        }
        if ia != ib {
            let t = (NEAR - a.z) / (b.z - a.z);
            out.push(a + (b - a) * t);
        }
    }
    out
}

/// A renderer of the scene through a camera.
pub struct Renderer<'a> {
    /// The scene.
    pub scene: &'a Scene,
    /// The camera.
    pub camera: PinholeCamera,
}

impl Renderer<'_> {
    /// Clip, project and fill a ground quad in a flat colour (skipped when out of view).
    fn fill(&self, pix: &mut Pixmap, pose: &CameraPose, q: &Quad, c: [f64; 3], anti_alias: bool) {
        let cam: Vec<Vector3<f64>> = q
            .corners
            .iter()
            .map(|c| pose.to_camera(&Point3::new(c[0], c[1], 0.0)))
            .collect();
        let pts: Vec<_> = clip_near(&cam)
            .iter()
            .filter_map(|c| self.camera.project_camera(c))
            .collect();
        if pts.len() < 3 {
            return;
        }
        let (w, h) = (self.camera.width as f64, self.camera.height as f64);
        let (x0, x1) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.x), b.max(p.x))
            });
        let (y0, y1) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.y), b.max(p.y))
            });
        if x1 < 0.0 || y1 < 0.0 || x0 > w || y0 > h {
            return;
        }
        let mut pb = PathBuilder::new();
        pb.move_to(pts[0].x as f32, pts[0].y as f32);
        for p in &pts[1..] {
            pb.line_to(p.x as f32, p.y as f32);
        }
        pb.close();
        let Some(path) = pb.finish() else { return };
        let mut paint = Paint::default();
        paint.set_color(colour(c, 1.0));
        paint.anti_alias = anti_alias;
        pix.fill_path(
            &path,
            &paint,
            FillRule::Winding,
            Transform::identity(),
            None,
        );
    }

    /// A ground quad shaded at its centre.
    fn fill_quad(&self, pix: &mut Pixmap, pose: &CameraPose, q: &Quad, light: &Lighting) {
        let c = light.shade(&q.material, &q.centre(), &pose.centre);
        self.fill(pix, pose, q, c, true);
    }

    /// Render the view from `pose` under `light`; `noise_seed` seeds the sensor noise.
    pub fn render(&self, pose: &CameraPose, light: &Lighting, noise_seed: u64) -> Pixmap {
        let (w, h) = (self.camera.width, self.camera.height);
        let mut pix = Pixmap::new(w, h).expect("a non-empty image");
        // Sky: zenith to horizon colour, top to bottom.
        let (zenith, horizon) = light.sky();
        let paint = Paint {
            shader: LinearGradient::new(
                Point::from_xy(0.0, 0.0),
                Point::from_xy(0.0, h as f32),
                vec![
                    GradientStop::new(0.0, colour(zenith, 1.0)),
                    GradientStop::new(1.0, colour(horizon, 1.0)),
                ],
                SpreadMode::Pad,
                Transform::identity(),
            )
            .unwrap_or(Shader::SolidColor(colour(horizon, 1.0))),
            ..Paint::default()
        };
        // Only the rows above the horizon (y = c_y + f tan θ with no roll),
        // down to past the far ground's edge (at most z / 60 km below the
        // horizon): the ground covers the rest.
        let f = pose.forward();
        let theta = f.z.clamp(-1.0, 1.0).asin();
        let edge = pose.centre.z.abs() / FAR_GROUND_M / theta.cos().powi(2);
        let horizon_row =
            self.camera.principal().1 + self.camera.focal * (theta.tan() + edge) + 8.0;
        let rows = horizon_row.clamp(0.0, h as f64).ceil() as f32;
        if let Some(sky) = Rect::from_xywh(0.0, 0.0, w as f32, rows) {
            pix.fill_rect(sky, &paint, Transform::identity(), None);
        }
        // Far ground to 60 km around the camera, then fields, runway, markings.
        let (cx, cy) = (pose.centre.x, pose.centre.y);
        let r = FAR_GROUND_M;
        let far = Quad::rect(cx - r, cx + r, cy - r, cy + r, self.scene.far_ground);
        self.fill_far(&mut pix, pose, &far, light);
        for q in self
            .scene
            .ground
            .iter()
            .chain(&self.scene.runway.surface)
            .chain(&self.scene.runway.markings)
        {
            self.fill_quad(&mut pix, pose, q, light);
        }
        self.bloom(&mut pix, pose, light);
        add_noise(&mut pix, noise_seed);
        pix
    }

    /// The far ground, shaded as seen 6 km ahead (the fields cover the near ground).
    fn fill_far(&self, pix: &mut Pixmap, pose: &CameraPose, q: &Quad, light: &Lighting) {
        let mut p = pose.centre;
        p.z = 0.0;
        p.x += 6000.0;
        let c = light.shade(&q.material, &p, &pose.centre);
        self.fill(pix, pose, q, c, false);
    }

    /// Glow around the sun's image position and a veil, when the sun is near the view.
    fn bloom(&self, pix: &mut Pixmap, pose: &CameraPose, light: &Lighting) {
        let l = light.sun_direction();
        let off_axis = l.dot(&pose.forward()).clamp(-1.0, 1.0).acos();
        let strength = light.sun_intensity()
            * (-(off_axis / 0.3).powi(2)).exp()
            * ((light.sun_elevation() + 0.05) / 0.05).clamp(0.0, 1.0);
        if strength < 1e-3 {
            return;
        }
        let d = pose.rotation * l;
        let (cx, cy) = self.camera.principal();
        let (w, h) = (self.camera.width as f32, self.camera.height as f32);
        let full = Rect::from_xywh(0.0, 0.0, w, h).expect("a valid rectangle");
        let mut paint = Paint::default();
        if d.z > 0.05 {
            let (sx, sy) = (
                cx + self.camera.focal * d.x / d.z,
                cy + self.camera.focal * d.y / d.z,
            );
            let white = [1.0, 0.97, 0.9];
            if let Some(shader) = RadialGradient::new(
                Point::from_xy(sx as f32, sy as f32),
                Point::from_xy(sx as f32, sy as f32),
                0.45 * w,
                vec![
                    GradientStop::new(0.0, colour(white, strength)),
                    GradientStop::new(0.25, colour(white, 0.5 * strength)),
                    GradientStop::new(1.0, colour(white, 0.0)),
                ],
                SpreadMode::Pad,
                Transform::identity(),
            ) {
                paint.shader = shader;
                // The glow is transparent beyond its radius: fill only its square.
                let r = 0.45 * w;
                let (x0, y0) = ((sx as f32 - r).max(0.0), (sy as f32 - r).max(0.0));
                let (x1, y1) = ((sx as f32 + r).min(w), (sy as f32 + r).min(h));
                if let Some(glow) = Rect::from_ltrb(x0, y0, x1, y1) {
                    pix.fill_rect(glow, &paint, Transform::identity(), None);
                }
            }
        }
        paint.shader = Shader::SolidColor(colour([1.0, 0.97, 0.9], 0.3 * strength));
        pix.fill_rect(full, &paint, Transform::identity(), None);
    }
}

/// Half-side of the far-ground square around the camera (m).
const FAR_GROUND_M: f64 = 60_000.0;

/// Multiplier and increment of the noise's linear congruential generator.
const LCG: (u64, u64) = (6364136223846793005, 1442695040888963407);
/// Colour channels drawn per block of the noise loop (8 pixels × RGB).
const LANES: usize = 24;

/// Uniform ±4/255 noise per pixel and channel, from a hash of `seed`: the
/// k-th colour channel (alpha skipped) gets the k-th output of an LCG. The
/// stream is run as 24 interleaved lanes (each jumping 24 steps at a time),
/// which gives the same numbers without one long dependency chain.
fn add_noise(pix: &mut Pixmap, seed: u64) {
    let (a, c) = LCG;
    let mut lanes = [0u64; LANES];
    let mut h = mix(seed, 0x006e_6f69_7365);
    for l in lanes.iter_mut() {
        h = h.wrapping_mul(a).wrapping_add(c);
        *l = h;
    }
    // h ↦ a^24 h + c (a^23 + … + 1): 24 steps at once.
    let (mut ja, mut jc) = (1u64, 0u64);
    for _ in 0..LANES {
        ja = ja.wrapping_mul(a);
        jc = jc.wrapping_mul(a).wrapping_add(c);
    }
    let noise = |h: u64| ((h >> 33) % 9) as i16 - 4;
    let data = pix.data_mut();
    let mut blocks = data.chunks_exact_mut(4 * LANES / 3);
    for block in &mut blocks {
        for (k, l) in lanes.iter_mut().enumerate() {
            let b = &mut block[4 * (k / 3) + k % 3];
            *b = (*b as i16 + noise(*l)).clamp(0, 255) as u8;
            *l = l.wrapping_mul(ja).wrapping_add(jc);
        }
    }
    for (k, b) in blocks
        .into_remainder()
        .chunks_exact_mut(4)
        .flat_map(|px| px.iter_mut().take(3))
        .enumerate()
    {
        *b = (*b as i16 + noise(lanes[k])).clamp(0, 255) as u8;
    }
}

/// The seed of the sensor noise for a state and environment: a hash of their bits.
pub fn noise_seed(x: &[f64], e: &[f64]) -> u64 {
    x.iter()
        .chain(e)
        .fold(0x9e37_79b9_7f4a_7c15, |h, v| mix(h, v.to_bits()))
}
