//! Rendering the runway scene with the shared renderer ([`crate::perception::render`]):
//! every ground polygon is clipped at the camera's near plane, projected and
//! filled (or, when it is at most a pixel across, splatted:
//! [`crate::perception::render::Raster`]); its colour comes from a physically
//! motivated lighting model evaluated at its centre. The whole image, a
//! window of it ([`Renderer::render_window`]) or the view at a fraction of
//! the resolution ([`Renderer::render_scaled`]) are rendered the same way.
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
//! - sensor noise: per pixel and channel, uniform ±4/255 (±1/255 in the
//!   quarter-resolution view), a hash of the bits of the pose and the
//!   environment and of the pixel's index, so an image is a function of
//!   (x, e) and a window has the whole image's noise.

use nalgebra::{Point3, Vector3};
use tiny_skia::{
    GradientStop, Paint, Pixmap, Point, RadialGradient, Rect, Shader, SpreadMode, Transform,
};

use super::scene::Scene;
use crate::geom::mix;
use crate::perception::render::{
    self, add_noise_at, colour, CameraPose, Fog, Lights, Material, PinholeCamera, Polygon,
};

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
    /// The lighting of an environment vector ⟨ambient, sun⟩ (at least two values).
    pub fn from_env(e: &[f64]) -> Lighting {
        Lighting {
            ambient: e[0],
            sun: e[1],
        }
    }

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

    /// Aerial perspective: colours blend towards the horizon's with distance.
    fn haze(&self) -> Fog {
        Fog {
            colour: self.sky().1,
            distance: HAZE_M,
        }
    }
}

impl Lights for Lighting {
    /// Sky light and sun on the ground: diffuse plus a Blinn–Phong glint.
    fn shade(
        &self,
        m: &Material,
        p: &Point3<f64>,
        n: &Vector3<f64>,
        eye: &Point3<f64>,
    ) -> [f64; 3] {
        let l = self.sun_direction();
        let irr = self.ambient * (0.55 + SUN * l.dot(n).max(0.0));
        let v = (eye - p).normalize();
        let h = (l + v).normalize();
        // The glint fades in as the sun rises above the horizon.
        let up = ((self.sun_elevation() + 0.02) / 0.07).clamp(0.0, 1.0);
        let spec = m.specular * self.sun_intensity() * up * h.dot(n).max(0.0).powf(m.shininess);
        m.albedo.map(|a| a * irr + spec)
    }
}

/// A renderer of the runway scene through a camera.
pub struct Renderer<'a> {
    /// The scene.
    pub scene: &'a Scene,
    /// The camera.
    pub camera: PinholeCamera,
}

/// Sensor noise of a whole image: ±4/255 per channel.
pub const NOISE: u8 = 4;

impl Renderer<'_> {
    /// Render the view from `pose` under `light`; `noise_seed` seeds the sensor noise.
    pub fn render(&self, pose: &CameraPose, light: &Lighting, noise_seed: u64) -> Pixmap {
        let mut pix = self.paint(&self.camera, (0, 0), pose, light);
        add_noise_at(&mut pix, noise_seed, NOISE, (0, 0), self.size());
        pix
    }

    /// The camera's image size (px).
    fn size(&self) -> (u32, u32) {
        (self.camera.width, self.camera.height)
    }

    /// The window `width` × `height` of [`Renderer::render`]'s image whose
    /// top-left pixel is `origin`, rendered on its own: the same scene, light
    /// and noise (up to the rasteriser's rounding), black outside the image.
    /// `width` and `height` are at least 1.
    pub fn render_window(
        &self,
        pose: &CameraPose,
        light: &Lighting,
        noise_seed: u64,
        origin: (i64, i64),
        (width, height): (u32, u32),
    ) -> Pixmap {
        let view = self.camera.window(origin, width, height);
        let mut pix = self.paint(&view, origin, pose, light);
        add_noise_at(&mut pix, noise_seed, NOISE, origin, self.size());
        let (w, h) = (self.camera.width as i64, self.camera.height as i64);
        for (v, row) in pix
            .data_mut()
            .chunks_exact_mut(4 * width as usize)
            .enumerate()
        {
            let y = origin.1 + v as i64;
            for (u, px) in row.chunks_exact_mut(4).enumerate() {
                let x = origin.0 + u as i64;
                if !(0..w).contains(&x) || !(0..h).contains(&y) {
                    px.copy_from_slice(&[0, 0, 0, 255]);
                }
            }
        }
        pix
    }

    /// The view at 1/`k` of the resolution, rendered on its own (close to
    /// averaging k × k blocks of [`Renderer::render`]'s image): noise of
    /// ±(4/k)/255, at least ±1/255, as the average of k² pixels has. `k` is
    /// taken between 1 and the image's shorter side.
    pub fn render_scaled(
        &self,
        pose: &CameraPose,
        light: &Lighting,
        noise_seed: u64,
        k: u32,
    ) -> Pixmap {
        let k = k.clamp(1, self.camera.width.min(self.camera.height).max(1));
        let view = self.camera.scaled(k);
        let mut pix = self.paint(&view, (0, 0), pose, light);
        let amplitude = (NOISE as u32 / k).max(1) as u8;
        let size = (view.width, view.height);
        add_noise_at(&mut pix, mix(noise_seed, k as u64), amplitude, (0, 0), size);
        pix
    }

    /// The noise-free image of `view`, a window at `origin` of an image
    /// through a camera like [`Renderer::camera`] at `view`'s resolution.
    fn paint(
        &self,
        view: &PinholeCamera,
        origin: (i64, i64),
        pose: &CameraPose,
        light: &Lighting,
    ) -> Pixmap {
        let mut pix = Pixmap::new(view.width, view.height).expect("a non-empty image");
        // The whole image this view is a window of.
        let scale = view.focal / self.camera.focal;
        let full_h = self.camera.height as f64 * scale;
        // Sky: zenith to horizon colour, top to bottom. Only the rows above
        // the horizon (y = c_y + f tan θ with no roll), down to past the far
        // ground's edge (at most z / 60 km below the horizon): the ground
        // covers the rest.
        let (zenith, horizon) = light.sky();
        let f = pose.forward();
        let theta = f.z.clamp(-1.0, 1.0).asin();
        let edge = pose.centre.z.abs() / FAR_GROUND_M / theta.cos().powi(2);
        let horizon_row = view.principal().1 + view.focal * (theta.tan() + edge) + 8.0 * scale;
        let rows = horizon_row.clamp(0.0, view.height as f64).ceil() as f32;
        let top = -origin.1 as f32;
        render::fill_rows(&mut pix, rows, zenith, horizon, (top, top + full_h as f32));
        // Far ground to 60 km around the camera, then fields, runway, markings.
        self.fill_far(&mut pix, view, pose, light);
        let fog = light.haze();
        render::draw(
            &mut pix,
            view,
            pose,
            self.scene
                .ground
                .iter()
                .chain(&self.scene.runway.surface)
                .chain(&self.scene.runway.markings),
            light,
            &fog,
            render::Raster {
                near: NEAR,
                splat_within: 1.0,
                exact_area: false,
            },
        );
        let glow = GLOW * self.camera.width as f64 * scale;
        bloom(&mut pix, view, glow, pose, light);
        pix
    }

    /// The far ground, shaded as seen 6 km ahead (the fields cover the near ground).
    fn fill_far(
        &self,
        pix: &mut Pixmap,
        view: &PinholeCamera,
        pose: &CameraPose,
        light: &Lighting,
    ) {
        let (cx, cy) = (pose.centre.x, pose.centre.y);
        let r = FAR_GROUND_M;
        let far = Polygon::ground_rect(cx - r, cx + r, cy - r, cy + r, self.scene.far_ground);
        let mut p = pose.centre;
        p.z = 0.0;
        p.x += 6000.0;
        let lit = light.shade(far.material(), &p, &Vector3::z(), &pose.centre);
        let c = light.haze().apply(lit, (pose.centre - p).norm());
        render::fill_polygon(pix, view, pose, far.vertices(), c, false, NEAR);
    }
}

/// Glow around the sun's image position and a veil, when the sun is near the view.
fn bloom(
    pix: &mut Pixmap,
    camera: &PinholeCamera,
    radius: f64,
    pose: &CameraPose,
    light: &Lighting,
) {
    let l = light.sun_direction();
    let off_axis = l.dot(&pose.forward()).clamp(-1.0, 1.0).acos();
    let strength = light.sun_intensity()
        * (-(off_axis / 0.3).powi(2)).exp()
        * ((light.sun_elevation() + 0.05) / 0.05).clamp(0.0, 1.0);
    if strength < 1e-3 {
        return;
    }
    let d = pose.rotation * l;
    let (cx, cy) = camera.principal();
    let (w, h) = (camera.width as f32, camera.height as f32);
    let full = Rect::from_xywh(0.0, 0.0, w, h).expect("a valid rectangle");
    let mut paint = Paint::default();
    if d.z > 0.05 {
        let (sx, sy) = (cx + camera.focal * d.x / d.z, cy + camera.focal * d.y / d.z);
        let white = [1.0, 0.97, 0.9];
        if let Some(shader) = RadialGradient::new(
            Point::from_xy(sx as f32, sy as f32),
            Point::from_xy(sx as f32, sy as f32),
            radius as f32,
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
            let r = radius as f32;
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

/// The glow's radius as a fraction of the image's width.
const GLOW: f64 = 0.45;

/// Half-side of the far-ground square around the camera (m).
const FAR_GROUND_M: f64 = 60_000.0;
