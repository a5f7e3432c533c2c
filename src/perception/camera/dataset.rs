//! Training data for the keypoint networks: rendered views at sampled states
//! and environments, with the true keypoint positions as labels.

use nalgebra::Point2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::keypoint::{
    crop_origin, detector_window, locator_view, runway_centre, Planar, CROP, KEYPOINTS,
};
use super::{camera_pose, keypoints, noise_seed, Lighting, PinholeCamera, Renderer, Scene};

/// Where training views are taken: a box of aircraft states ⟨x, y, z, ψ, θ⟩
/// (world frame) and of environments ⟨ambient, sun⟩, and how far the
/// detector's crop is shifted off the true runway centre (the locator's error
/// it must tolerate).
#[derive(Clone, Debug, PartialEq)]
pub struct Distribution {
    /// Per state variable `[lo, hi]`.
    pub state: [[f64; 2]; 5],
    /// Per environment variable `[lo, hi]`.
    pub env: [[f64; 2]; 2],
    /// Crop shift, uniform in ±`jitter` px per axis.
    pub jitter: f64,
}

impl Default for Distribution {
    /// The AutoLand approach, 1.0 to 2.4 km before the touchdown point, with the
    /// typical part of the environment: ambient [0.5, 1.2], sun [−0.1, 0.3].
    fn default() -> Distribution {
        Distribution {
            state: [
                [-3100.0, -1700.0],
                [-15.0, 15.0],
                [45.0, 150.0],
                [-0.2, 0.2],
                [-0.11, 0.01],
            ],
            env: [[0.5, 1.2], [-0.1, 0.3]],
            jitter: 16.0,
        }
    }
}

/// One labelled view.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// The state ⟨x, y, z, ψ, θ⟩.
    pub state: [f64; 5],
    /// The environment ⟨ambient, sun⟩.
    pub env: [f64; 2],
    /// The locator's input.
    pub locator: Planar,
    /// The locator's target, the runway centre (full-image px).
    pub centre: Point2<f64>,
    /// The detector's input.
    pub crop: Planar,
    /// The crop's top-left pixel in the full image.
    pub origin: (i64, i64),
    /// The keypoints in crop px, and whether each lies inside the crop (and in front of the camera).
    pub keypoints: [(Point2<f64>, bool); KEYPOINTS],
}

/// Render and label the view from `state` under `env`, with the crop shifted
/// by `shift` px: the two images the observer renders
/// ([`super::RunwayCamera::observe`]), the locator's view and the detector's
/// window.
pub fn sample_at(state: [f64; 5], env: [f64; 2], shift: (f64, f64)) -> Option<Sample> {
    let camera = PinholeCamera::default();
    let scene = Scene::default();
    let pose = camera_pose(&state);
    let light = Lighting::from_env(&env);
    let projected: Vec<Option<Point2<f64>>> = keypoints()
        .iter()
        .map(|k| camera.project(&pose, &k.position))
        .collect();
    let front: Vec<Point2<f64>> = projected.iter().flatten().copied().collect();
    let centre = runway_centre(&front, camera.width as f64, camera.height as f64)?;
    let origin = crop_origin(Point2::new(centre.x + shift.0, centre.y + shift.1));
    let mut labels = [(Point2::origin(), false); KEYPOINTS];
    for (label, p) in labels.iter_mut().zip(&projected) {
        if let Some(p) = p {
            let q = Point2::new(p.x - origin.0 as f64, p.y - origin.1 as f64);
            let size = CROP as f64;
            let inside =
                camera.in_image(p) && (0.0..size).contains(&q.x) && (0.0..size).contains(&q.y);
            *label = (q, inside);
        }
    }
    let r = Renderer {
        scene: &scene,
        camera,
    };
    let seed = noise_seed(&state, &env);
    Some(Sample {
        state,
        env,
        locator: locator_view(&r, &pose, &light, seed),
        centre,
        crop: detector_window(&r, &pose, &light, seed, origin),
        origin,
        keypoints: labels,
    })
}

/// `n` labelled views drawn from `dist` with `seed` (in parallel; the same
/// seed gives the same samples). Draws whose view holds no keypoint are
/// skipped and redrawn.
pub fn generate(dist: &Distribution, n: usize, seed: u64) -> Vec<Sample> {
    (0..n)
        .into_par_iter()
        .map(|i| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(i as u64);
            loop {
                let mut state = [0.0; 5];
                for (s, [lo, hi]) in state.iter_mut().zip(dist.state) {
                    *s = rng.random_range(lo..=hi);
                }
                let env = [
                    rng.random_range(dist.env[0][0]..=dist.env[0][1]),
                    rng.random_range(dist.env[1][0]..=dist.env[1][1]),
                ];
                let j = dist.jitter;
                let shift = (rng.random_range(-j..=j), rng.random_range(-j..=j));
                if let Some(s) = sample_at(state, env, shift) {
                    if s.keypoints.iter().any(|k| k.1) {
                        return s;
                    }
                }
            }
        })
        .collect()
}
