//! The AutoLand perception ĥ(x, e): render the camera's view of state x under
//! environment e, find the runway (locator network), find its keypoints in a
//! full-resolution crop (detector network), and solve for the pose (PnP with
//! RANSAC). Returns ⟨x̂, ŷ, ẑ, ψ̂, θ̂⟩.

use nalgebra::{Point2, Point3};
use tiny_skia::Pixmap;

use super::keypoint::{
    crop, crop_origin, detector_to_image, detector_window, locator_input, locator_to_image,
    locator_view, peak, Peak, Planar, KEYPOINTS,
};
use super::network::{KeypointNets, NetError, DETECTOR_MAP, LOCATOR_MAP};
use super::pnp::{solve_pnp_ransac, PnpOptions};
use super::{
    camera_pose, intrinsics, keypoints, noise_seed, pose_to_state, Lighting, PinholeCamera,
    Renderer, Scene,
};
use crate::contracts::Observer;
use crate::sensors::SensorError;

/// Names of the five estimated variables, in output order.
pub const ESTIMATED: [&str; 5] = ["x", "y", "z", "psi", "theta"];

/// Settings of the runway-camera observer.
#[derive(Clone, Debug, PartialEq)]
pub struct RunwayCameraOptions {
    /// A keypoint is used when its heatmap confidence is at least this.
    pub min_confidence: f64,
    /// Fewest confident keypoints for PnP.
    pub min_keypoints: usize,
    /// Fewest RANSAC inliers for a pose (at least `min_keypoints`): with the
    /// runway out of view the detector can still put 6 or 7 keypoints into a
    /// consistent but false pose; real views give 8–14.
    pub min_inliers: usize,
    /// PnP settings.
    pub pnp: PnpOptions,
    /// What ĥ returns when no pose is found (too few keypoints, no RANSAC
    /// consensus of `min_inliers`, or a pose below the ground): ⟨x, y, z, ψ, θ⟩.
    pub fallback: [f64; 5],
}

impl Default for RunwayCameraOptions {
    /// Confidence 0.3, 6 keypoints, 8 inliers, RANSAC with 4 px threshold; fallback the
    /// glide path's start ⟨−3000, 0, 120, 0, −0.0524⟩.
    fn default() -> RunwayCameraOptions {
        RunwayCameraOptions {
            min_confidence: 0.3,
            min_keypoints: 6,
            min_inliers: 8,
            pnp: PnpOptions::default(),
            fallback: [-3000.0, 0.0, 120.0, 0.0, -(3f64.to_radians())],
        }
    }
}

/// What the pipeline saw in one image.
#[derive(Clone, Debug, PartialEq)]
pub struct Detection {
    /// The runway centre the locator found (full-image px) and its confidence.
    pub centre: (Point2<f64>, f64),
    /// The crop's top-left pixel.
    pub origin: (i64, i64),
    /// Per keypoint: its image position (full-image px) and confidence.
    pub keypoints: [(Point2<f64>, f64); KEYPOINTS],
    /// Indices of the keypoints confident enough to use.
    pub used: Vec<usize>,
    /// Indices (into all keypoints) of the RANSAC inliers, when a pose was found.
    pub inliers: Vec<usize>,
    /// The estimate ⟨x̂, ŷ, ẑ, ψ̂, θ̂⟩.
    pub estimate: [f64; 5],
    /// Why the fallback was returned, if it was.
    pub fallback: Option<String>,
}

/// The runway-camera observer (see the module docs).
#[derive(Clone)]
pub struct RunwayCamera {
    nets: KeypointNets,
    scene: std::sync::Arc<Scene>,
    camera: PinholeCamera,
    observed: Vec<usize>,
    picks: Vec<usize>,
    /// Settings.
    pub options: RunwayCameraOptions,
}

impl RunwayCamera {
    /// The observer with `nets`, estimating the agent states at `observed`;
    /// `picks[i]` is the position in [`ESTIMATED`] of the i-th observed state.
    pub fn new(
        nets: KeypointNets,
        observed: Vec<usize>,
        picks: Vec<usize>,
        options: RunwayCameraOptions,
    ) -> RunwayCamera {
        RunwayCamera {
            nets,
            scene: std::sync::Arc::new(Scene::default()),
            camera: PinholeCamera::default(),
            observed,
            picks,
            options,
        }
    }

    /// The observer estimating all of ⟨x, y, z, ψ, θ⟩ (agent states 0–4) with the default settings.
    pub fn with_defaults(nets: KeypointNets) -> RunwayCamera {
        RunwayCamera::new(
            nets,
            (0..5).collect(),
            (0..5).collect(),
            RunwayCameraOptions::default(),
        )
    }

    /// The rendered view of state `x` under environment ⟨ambient, sun⟩ `e`.
    pub fn view(&self, x: &[f64], e: &[f64]) -> Pixmap {
        self.renderer()
            .render(&camera_pose(x), &Lighting::from_env(e), noise_seed(x, e))
    }

    fn renderer(&self) -> Renderer<'_> {
        Renderer {
            scene: &self.scene,
            camera: self.camera,
        }
    }

    /// What ĥ sees and finds at state `x` under environment `e`. Only what
    /// the networks look at is rendered: the view at the locator's
    /// resolution, then the detector's full-resolution window where the
    /// locator puts the runway ([`locator_view`], [`detector_window`]), as
    /// the networks' training data were. [`RunwayCamera::detect`] on the
    /// whole [`RunwayCamera::view`] finds nearly the same (its tensors are cut
    /// from the whole image: box-filtered noise and anti-aliasing).
    ///
    /// [`locator_view`]: super::keypoint::locator_view
    /// [`detector_window`]: super::keypoint::detector_window
    pub fn observe(&self, x: &[f64], e: &[f64]) -> Result<Detection, NetError> {
        let (r, pose, light, seed) = (
            self.renderer(),
            camera_pose(x),
            Lighting::from_env(e),
            noise_seed(x, e),
        );
        self.find(&locator_view(&r, &pose, &light, seed), |origin| {
            detector_window(&r, &pose, &light, seed, origin)
        })
    }

    /// Run the networks and PnP on a whole image (its tensors cut with
    /// `locator_input` and `crop`: close to, not the same as, what
    /// [`RunwayCamera::observe`] and the training data render).
    pub fn detect(&self, pix: &Pixmap) -> Result<Detection, NetError> {
        if (pix.width(), pix.height()) != (self.camera.width, self.camera.height) {
            return Err(NetError(format!(
                "the pipeline takes {} × {} images, got {} × {}",
                self.camera.width,
                self.camera.height,
                pix.width(),
                pix.height()
            )));
        }
        self.find(&locator_input(pix), |origin| crop(pix, origin))
    }

    /// The locator on `small`, the detector on `window(crop origin)`, then PnP.
    fn find(
        &self,
        small: &Planar,
        window: impl FnOnce((i64, i64)) -> Planar,
    ) -> Result<Detection, NetError> {
        let size = |what: &str, got: usize, want: usize| {
            if got == want {
                Ok(())
            } else {
                Err(NetError(format!(
                    "the {what} network gave {got} values, want {want}"
                )))
            }
        };
        let loc = self.nets.locator.run(&small.to_f32())?;
        size("locator", loc.len(), LOCATOR_MAP.0 * LOCATOR_MAP.1)?;
        let lp = peak(&loc, LOCATOR_MAP.1, LOCATOR_MAP.0);
        let finite = lp.x.is_finite() && lp.y.is_finite();
        let centre = if finite {
            locator_to_image(&lp)
        } else {
            Point2::new(
                self.camera.width as f64 / 2.0,
                self.camera.height as f64 / 2.0,
            )
        };
        let origin = crop_origin(centre);
        let maps = self.nets.detector.run(&window(origin).to_f32())?;
        let cells = DETECTOR_MAP * DETECTOR_MAP;
        size("keypoint", maps.len(), KEYPOINTS * cells)?;
        let mut found = [(Point2::origin(), 0.0); KEYPOINTS];
        for (k, f) in found.iter_mut().enumerate() {
            let p: Peak = peak(
                &maps[k * cells..(k + 1) * cells],
                DETECTOR_MAP,
                DETECTOR_MAP,
            );
            let q = detector_to_image(&p, origin);
            let ok = q.x.is_finite() && q.y.is_finite() && p.confidence.is_finite();
            *f = (q, if ok { p.confidence } else { 0.0 });
        }
        let used: Vec<usize> = (0..KEYPOINTS)
            .filter(|&k| found[k].1 >= self.options.min_confidence)
            .collect();
        let mut det = Detection {
            centre: (centre, lp.confidence),
            origin,
            keypoints: found,
            used,
            inliers: Vec::new(),
            estimate: self.options.fallback,
            fallback: None,
        };
        if finite {
            self.solve(&mut det);
        } else {
            det.fallback = Some("the locator's heatmap is not finite".into());
        }
        Ok(det)
    }

    /// PnP on the confident keypoints; the fallback when it finds no pose.
    fn solve(&self, det: &mut Detection) {
        let need = self.options.min_keypoints.max(4);
        if det.used.len() < need {
            det.fallback = Some(format!(
                "{} confident keypoints, need {need}",
                det.used.len()
            ));
            return;
        }
        let kps = keypoints();
        let world: Vec<Point3<f64>> = det.used.iter().map(|&k| kps[k].position).collect();
        let image: Vec<Point2<f64>> = det.used.iter().map(|&k| det.keypoints[k].0).collect();
        let mut opts = self.options.pnp.clone();
        opts.min_inliers = self.options.min_inliers.max(need);
        match solve_pnp_ransac(&world, &image, &intrinsics(&self.camera), &opts) {
            Ok(sol) => {
                let s = pose_to_state(&sol.pose);
                if s.iter().all(|v| v.is_finite()) && s[2] > 0.0 {
                    det.estimate = s;
                    det.inliers = sol.inliers.iter().map(|&i| det.used[i]).collect();
                } else {
                    det.fallback = Some("the pose found is below the ground".into());
                }
            }
            Err(e) => det.fallback = Some(format!("PnP: {e}")),
        }
    }
}

impl std::fmt::Debug for RunwayCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunwayCamera")
            .field("nets", &self.nets)
            .field("observed", &self.observed)
            .field("options", &self.options)
            .finish()
    }
}

impl Observer for RunwayCamera {
    fn kind(&self) -> &str {
        "runway-camera"
    }

    fn observed(&self) -> &[usize] {
        &self.observed
    }

    fn estimate(&self, x: &[f64], e: &[f64], out: &mut [f64]) -> Result<(), SensorError> {
        let fail = |message: String| SensorError::Failed {
            sensor: "runway-camera".into(),
            message,
        };
        if x.len() < 5 || e.len() != 2 {
            return Err(fail(format!(
                "needs a state ⟨x, y, z, psi, theta, …⟩ and an environment ⟨ambient, sun⟩, got {} and {} values",
                x.len(),
                e.len()
            )));
        }
        let det = self.observe(x, e).map_err(|e| fail(e.0))?;
        for (o, &p) in out.iter_mut().zip(&self.picks) {
            *o = det.estimate[p];
        }
        Ok(())
    }
}
