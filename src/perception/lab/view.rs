//! Rendering the lab through the drone's forward camera under fog and
//! ambient light, and the small images the particle filter compares.

use nalgebra::{Point3, Vector3};
use tiny_skia::Pixmap;

use super::scene::LabScene;
use crate::perception::render::{
    self, add_noise, CameraPose, Fog, Lights, Material, PinholeCamera,
};

/// The DroneRace environment: fog and ambient light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LabLighting {
    /// Fog density in [0, 1] (0 clear, 1 heavy).
    pub fog: f64,
    /// Ambient light in [−1, 0] (−1 dark, 0 bright).
    pub ambient: f64,
}

impl Default for LabLighting {
    /// The nominal environment e_d = ⟨0, 0⟩: clear and bright.
    fn default() -> LabLighting {
        LabLighting {
            fog: 0.0,
            ambient: 0.0,
        }
    }
}

/// Distance (m) over which heavy fog (density 1) leaves 1/e of a colour.
const FOG_M: f64 = 2.5;
/// Light level at ambient −1 (dark), as a fraction of the bright level.
const DARK: f64 = 0.15;
/// Near clipping plane (m).
const NEAR: f64 = 0.05;

impl LabLighting {
    /// The overall light level: 1 when bright, 0.15 when dark, linear between.
    pub fn level(&self) -> f64 {
        1.0 + (1.0 - DARK) * self.ambient
    }

    /// The fog: exponential in depth, lit by the room's light.
    pub fn fog(&self) -> Fog {
        let l = self.level();
        Fog {
            colour: [0.70 * l, 0.71 * l, 0.74 * l],
            distance: if self.fog > 0.0 {
                FOG_M / self.fog
            } else {
                f64::INFINITY
            },
        }
    }
}

/// The lab's lights: a sky-like ambient term and the ceiling lamps, all scaled by the light level.
struct LabLights<'a> {
    level: f64,
    lamps: &'a [Point3<f64>],
}

impl Lights for LabLights<'_> {
    fn shade(
        &self,
        m: &Material,
        p: &Point3<f64>,
        n: &Vector3<f64>,
        eye: &Point3<f64>,
    ) -> [f64; 3] {
        let mut irr = 0.45;
        let mut spec = 0.0;
        let v = (eye - p).normalize();
        for l in self.lamps {
            let d = l - p;
            let r2 = d.norm_squared();
            let dir = d / r2.sqrt();
            irr += 0.5 * n.dot(&dir).max(0.0) / (1.0 + r2 / 6.0);
            if m.specular > 0.0 {
                let h = (dir + v).normalize();
                let c = h.dot(n).max(0.0);
                // A highlight facing away adds +0 (0^shininess is 0 for a
                // positive shininess): its `powf` is skipped.
                if c > 0.0 || m.shininess <= 0.0 || m.shininess.is_nan() {
                    spec += m.specular * c.powf(m.shininess) / (1.0 + r2 / 6.0);
                }
            }
        }
        m.albedo
            .map(|a| self.level * (a * (irr + m.emission) + spec))
    }

    /// The eye enters only through the specular term (taken when `specular > 0`).
    fn eye_independent(&self, m: &Material) -> bool {
        m.specular <= 0.0 || m.specular.is_nan()
    }
}

/// The drone's forward camera looking at the lab.
pub struct LabRenderer<'a> {
    /// The lab.
    pub scene: &'a LabScene,
    /// The camera.
    pub camera: PinholeCamera,
}

/// The default drone camera: 160 × 120 px, f = 125 px (65° across).
pub fn drone_camera() -> PinholeCamera {
    PinholeCamera::new(160, 120, 125.0)
}

/// The camera pose of a drone at `p` with heading `psi`: level, looking along the heading.
pub fn drone_pose(p: [f64; 3], psi: f64) -> CameraPose {
    CameraPose::from_attitude(Point3::from(p), psi, 0.0)
}

impl LabRenderer<'_> {
    /// Render the view from `pose` under `light`, with sensor noise when `noise_seed` is given.
    pub fn render(
        &self,
        pose: &CameraPose,
        light: &LabLighting,
        noise_seed: Option<u64>,
    ) -> Pixmap {
        self.render_with(pose, light, noise_seed, None)
    }

    /// The room's colours that do not depend on the camera's pose under
    /// `light` ([`render::fixed_colours`]): given to [`render_with`](Self::render_with),
    /// they save shading those surfaces again in every view.
    pub fn room_colours(&self, light: &LabLighting) -> Vec<Option<[u8; 3]>> {
        let lights = LabLights {
            level: light.level(),
            lamps: &self.scene.lamps,
        };
        render::fixed_colours(&self.scene.room, &lights, &light.fog())
    }

    /// [`render`](Self::render), with the room's fixed colours under `light`
    /// when given (from [`room_colours`](Self::room_colours) for the same
    /// scene and light): the same image.
    pub fn render_with(
        &self,
        pose: &CameraPose,
        light: &LabLighting,
        noise_seed: Option<u64>,
        room_colours: Option<&[Option<[u8; 3]>]>,
    ) -> Pixmap {
        let mut pix =
            Pixmap::new(self.camera.width, self.camera.height).expect("a non-empty image");
        let fog = light.fog();
        pix.fill(render::colour(fog.colour, 1.0));
        let lights = LabLights {
            level: light.level(),
            lamps: &self.scene.lamps,
        };
        let known = |i: usize| room_colours.and_then(|c| c.get(i).copied().flatten());
        render::draw_with_colours(
            &mut pix,
            &self.camera,
            pose,
            (self.scene.room.iter().enumerate()).map(|(i, p)| (p, known(i))),
            &lights,
            &fog,
            render::Raster::exact(NEAR),
        );
        render::draw_sorted(
            &mut pix,
            &self.camera,
            pose,
            &self.scene.objects,
            &lights,
            &fog,
            render::Raster::exact(NEAR),
        );
        if let Some(seed) = noise_seed {
            add_noise(&mut pix, seed);
        }
        pix
    }
}

/// An image's RGB values in [0, 1], pixel by pixel: `shrink(pix, 1)`'s, in its order.
pub(crate) fn values(pix: &Pixmap) -> impl Iterator<Item = f32> + '_ {
    let scale = 1.0 / 255.0f32;
    (pix.data().chunks_exact(4)).flat_map(move |px| [px[0], px[1], px[2]].map(|v| v as f32 * scale))
}

/// An image as RGB values in [0, 1], averaged over `k` × `k` pixel blocks.
pub fn shrink(pix: &Pixmap, k: u32) -> Vec<f32> {
    let (w, h) = (pix.width() / k, pix.height() / k);
    let data = pix.data();
    if k == 1 {
        // The loop below with one pixel per block: (0 + v) · (1/255).
        return values(pix).collect();
    }
    let stride = pix.width() as usize * 4;
    let scale = 1.0 / (255.0 * (k * k) as f32);
    let (k, w) = (k as usize, w as usize);
    let mut out = vec![0.0f32; w * h as usize * 3];
    if out.is_empty() {
        return out;
    }
    // Each block's sums in integers, exact: below 2²⁴ (blocks of up to
    // 256 × 256 pixels) they are what summing in f32 gave, exact there too.
    let mut sums = vec![0u64; w * 3];
    for (y, out_row) in out.chunks_exact_mut(w * 3).enumerate() {
        sums.iter_mut().for_each(|s| *s = 0);
        for dy in 0..k {
            let row = &data[(y * k + dy) * stride..][..stride];
            for (px, s) in row.chunks_exact(4 * k).zip(sums.chunks_exact_mut(3)) {
                for p in px.chunks_exact(4) {
                    for c in 0..3 {
                        s[c] += p[c] as u64;
                    }
                }
            }
        }
        for (o, s) in out_row.iter_mut().zip(&sums) {
            *o = *s as f32 * scale;
        }
    }
    out
}
