//! A vision-based particle filter over the drone's pose ⟨x, y, z, ψ⟩, after
//! Loc-NeRF (the paper's observer): particles are moved by the measured
//! motion plus noise (prediction), weighed by how well a view rendered at
//! each particle's pose under the *nominal* environment matches the camera
//! image (correction: the filter does not know the fog or the light), and
//! resampled by the low-variance method. The estimate is the weighted mean.

use std::sync::Arc;

use rand::Rng as _;
use rand::SeedableRng;
use rayon::prelude::*;

use super::scene::LabScene;
use super::view::{drone_camera, drone_pose, shrink, values, LabLighting, LabRenderer};
use crate::geom::{gaussian, Rng};
use crate::perception::render::{noise_seed, PinholeCamera};

/// A particle: ⟨x, y, z, ψ⟩.
pub type Pose = [f64; 4];

/// The filter's settings.
#[derive(Clone, Debug, PartialEq)]
pub struct FilterOptions {
    /// Number of particles.
    pub particles: usize,
    /// The particle views are the camera image shrunk by this factor (4: 40 × 30 px).
    pub shrink: u32,
    /// Likelihood temperature: a particle's weight is exp(−(mse − min mse) / temperature),
    /// with mse the mean squared difference of the images (values in [0, 1]).
    pub temperature: f64,
    /// Motion noise per second of prediction, standard deviations of x, y, z (m) and ψ (rad).
    pub motion_noise: Pose,
    /// Spread of the initial particles around the start, standard deviations as above.
    pub prior: Pose,
}

impl Default for FilterOptions {
    fn default() -> FilterOptions {
        FilterOptions {
            particles: 64,
            shrink: 4,
            temperature: 4e-4,
            motion_noise: [0.25, 0.25, 0.15, 0.15],
            prior: [0.03, 0.03, 0.03, 0.02],
        }
    }
}

/// What the filter needs that does not change between runs: the lab, the camera, the settings.
pub struct LabModel {
    /// The lab (private: the colours below are made from it).
    scene: LabScene,
    /// The drone's camera.
    pub camera: PinholeCamera,
    /// The filter's settings.
    pub options: FilterOptions,
    /// The room's colours that do not depend on the pose, under the nominal
    /// environment the particle views are rendered in.
    nominal_room: Vec<Option<[u8; 3]>>,
}

impl LabModel {
    /// The model of `scene` seen through `camera`, with the filter's `options`.
    pub fn new(scene: LabScene, camera: PinholeCamera, options: FilterOptions) -> LabModel {
        let nominal_room = LabRenderer {
            scene: &scene,
            camera,
        }
        .room_colours(&LabLighting::default());
        LabModel {
            scene,
            camera,
            options,
            nominal_room,
        }
    }

    /// The lab.
    pub fn scene(&self) -> &LabScene {
        &self.scene
    }

    /// The camera of the particle views.
    fn small_camera(&self) -> PinholeCamera {
        self.camera.scaled(self.options.shrink)
    }

    /// What the drone's camera sees at `pose` under `light` (noise seeded by
    /// the state and environment), shrunk to the particle views' size.
    pub fn observe(&self, pose: &Pose, light: &LabLighting, seed: u64) -> Vec<f32> {
        let r = LabRenderer {
            scene: &self.scene,
            camera: self.camera,
        };
        let pix = r.render(
            &drone_pose([pose[0], pose[1], pose[2]], pose[3]),
            light,
            Some(seed),
        );
        shrink(&pix, self.options.shrink)
    }

    /// The view a particle predicts: rendered small, nominal environment, no noise.
    pub fn predict_view(&self, pose: &Pose) -> Vec<f32> {
        shrink(&self.predicted_pixels(pose), 1)
    }

    /// The mean squared difference of the view at `pose` and the camera
    /// image `observed`: `mse(&predict_view(pose), observed)`, the same
    /// number, without the view's vector.
    pub fn view_error(&self, pose: &Pose, observed: &[f32]) -> f64 {
        let pix = self.predicted_pixels(pose);
        let s: f32 = (values(&pix).zip(observed))
            .map(|(x, y)| (x - y) * (x - y))
            .sum();
        s as f64 / (3 * pix.width() * pix.height()) as f64
    }

    /// The pixels of the view at `pose`.
    fn predicted_pixels(&self, pose: &Pose) -> tiny_skia::Pixmap {
        let r = LabRenderer {
            scene: &self.scene,
            camera: self.small_camera(),
        };
        r.render_with(
            &drone_pose([pose[0], pose[1], pose[2]], pose[3]),
            &LabLighting::default(),
            None,
            Some(&self.nominal_room),
        )
    }
}

/// The seed of the camera noise for a pose and environment.
pub fn image_seed(pose: &Pose, light: &LabLighting) -> u64 {
    noise_seed(pose, &[light.fog, light.ambient])
}

/// Mean squared difference of two images (what [`LabModel::view_error`] computes).
#[cfg(test)]
pub(super) fn mse(a: &[f32], b: &[f32]) -> f64 {
    let s: f32 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    s as f64 / a.len() as f64
}

/// The particle filter's state: its particles and random stream.
pub struct ParticleFilter {
    model: Arc<LabModel>,
    particles: Vec<Pose>,
    rng: Rng,
}

/// The motion the drone measures over a prediction step (IMU and odometry):
/// body-frame forward and left velocity, vertical velocity, yaw rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    /// Body-frame velocity along the heading (m/s).
    pub forward: f64,
    /// Body-frame velocity to the left (m/s).
    pub left: f64,
    /// Vertical velocity (m/s).
    pub up: f64,
    /// Yaw rate (rad/s).
    pub yaw_rate: f64,
}

impl ParticleFilter {
    /// A filter whose particles start around `start`, seeded by `seed`.
    pub fn new(model: Arc<LabModel>, start: Pose, seed: u64) -> ParticleFilter {
        let mut rng = Rng::seed_from_u64(seed);
        let o = &model.options;
        let particles = (0..o.particles.max(1))
            .map(|_| std::array::from_fn(|i| start[i] + o.prior[i] * gaussian(&mut rng)))
            .collect();
        ParticleFilter {
            model,
            particles,
            rng,
        }
    }

    /// The particles.
    pub fn particles(&self) -> &[Pose] {
        &self.particles
    }

    /// Prediction: move every particle by `motion` over `dt` seconds, plus noise.
    pub fn predict(&mut self, motion: &Motion, dt: f64) {
        if dt <= 0.0 {
            return;
        }
        let sd = self.model.options.motion_noise.map(|s| s * dt);
        for p in &mut self.particles {
            let (s, c) = p[3].sin_cos();
            p[0] += (motion.forward * c - motion.left * s) * dt + sd[0] * gaussian(&mut self.rng);
            p[1] += (motion.forward * s + motion.left * c) * dt + sd[1] * gaussian(&mut self.rng);
            p[2] += motion.up * dt + sd[2] * gaussian(&mut self.rng);
            p[3] += motion.yaw_rate * dt + sd[3] * gaussian(&mut self.rng);
        }
    }

    /// Correction: weigh the particles against the camera image `observed`
    /// (from [`LabModel::observe`]), return the weighted mean and resample.
    pub fn correct(&mut self, observed: &[f32]) -> Pose {
        let model = &self.model;
        let errors: Vec<f64> = self
            .particles
            .par_iter()
            .map(|p| model.view_error(p, observed))
            .collect();
        let best = errors.iter().copied().fold(f64::INFINITY, f64::min);
        let t = model.options.temperature;
        let w: Vec<f64> = errors.iter().map(|e| (-(e - best) / t).exp()).collect();
        let total: f64 = w.iter().sum();
        // ψ: the circular mean, unwrapped next to the first particle's.
        let psi0 = self.particles[0][3];
        let mut est = [0.0; 4];
        let (mut sin, mut cos) = (0.0, 0.0);
        for (p, wi) in self.particles.iter().zip(&w) {
            let a = wi / total;
            for k in 0..3 {
                est[k] += a * p[k];
            }
            sin += a * (p[3] - psi0).sin();
            cos += a * (p[3] - psi0).cos();
        }
        est[3] = psi0 + sin.atan2(cos);
        self.resample(&w, total);
        est
    }

    /// Low-variance (systematic) resampling.
    fn resample(&mut self, w: &[f64], total: f64) {
        let n = self.particles.len();
        let step = total / n as f64;
        let mut u = self.rng.random::<f64>() * step;
        let mut out = Vec::with_capacity(n);
        let (mut i, mut c) = (0, w[0]);
        for _ in 0..n {
            while u > c && i + 1 < n {
                i += 1;
                c += w[i];
            }
            out.push(self.particles[i]);
            u += step;
        }
        self.particles = out;
    }
}

/// The nominal camera, for callers that build a model.
pub fn default_model(scene: LabScene, options: FilterOptions) -> LabModel {
    LabModel::new(scene, drone_camera(), options)
}
