//! The `lab-camera` observer: the drone's camera and its particle filter.

use std::sync::Arc;

use super::filter::{image_seed, LabModel, Motion, ParticleFilter, Pose};
use super::view::LabLighting;
use crate::contracts::{Observer, ObserverRun};
use crate::sensors::SensorError;
use crate::setting::SettingError;

/// The quadrotor states the filter estimates, in its pose order.
pub const POSE_STATES: [&str; 4] = ["x", "y", "z", "psi"];
/// The states its prediction reads (the IMU): body velocities, vertical velocity, yaw rate.
pub const MOTION_STATES: [&str; 4] = ["vx", "vy", "vz", "beta"];

/// The drone's vision-based particle filter as an observer of ⟨x, y, z, ψ⟩
/// (any of them, in `observed` order) under the environment ⟨fog, ambient⟩.
///
/// In a closed loop it is stateful ([`Observer::start`]): one filter per
/// run, started around the initial state, seeded by the run (the first draw
/// of the run's random stream for the agent, so a run's seed fixes it). As a
/// function of `(x, e)` ([`Observer::estimate`]) it is one correction of a
/// fresh filter started around `x`, seeded by the bits of `(x, e)`.
pub struct LabCamera {
    model: Arc<LabModel>,
    /// Indices into the pose ⟨x, y, z, ψ⟩ of the outputs.
    picks: Vec<usize>,
    /// Indices into the state of the observed variables (for [`Observer::observed`]).
    observed: Vec<usize>,
    /// State indices of x, y, z, ψ.
    pose: [usize; 4],
    /// State indices of vx, vy, vz, β.
    motion: [usize; 4],
}

impl LabCamera {
    /// The observer over a model; `state_names` are the agent's states, `observed` the estimated ones.
    pub fn new(
        model: Arc<LabModel>,
        state_names: &[String],
        observed: &[usize],
    ) -> Result<LabCamera, SettingError> {
        let find = |n: &str| {
            state_names.iter().position(|s| s == n).ok_or_else(|| {
                SettingError::new(
                    "observes",
                    format!("the lab camera needs the state '{n}' (a quadrotor agent)"),
                )
            })
        };
        let mut pose = [0; 4];
        let mut motion = [0; 4];
        for k in 0..4 {
            pose[k] = find(POSE_STATES[k])?;
            motion[k] = find(MOTION_STATES[k])?;
        }
        let picks = observed
            .iter()
            .map(|&i| {
                pose.iter().position(|&p| p == i).ok_or_else(|| {
                    SettingError::new(
                        "observes",
                        format!(
                            "the lab camera estimates x, y, z, psi, not '{}'",
                            state_names[i]
                        ),
                    )
                })
            })
            .collect::<Result<_, _>>()?;
        Ok(LabCamera {
            model,
            picks,
            observed: observed.to_vec(),
            pose,
            motion,
        })
    }

    /// The model (lab, camera, filter settings).
    pub fn model(&self) -> &Arc<LabModel> {
        &self.model
    }

    fn pose_of(&self, x: &[f64]) -> Pose {
        self.pose.map(|i| x[i])
    }

    fn write(&self, est: &Pose, out: &mut [f64]) {
        for (o, &k) in out.iter_mut().zip(&self.picks) {
            *o = est[k];
        }
    }
}

fn lighting(e: &[f64]) -> LabLighting {
    LabLighting {
        fog: e[0],
        ambient: e[1],
    }
}

fn check(x: &[f64]) -> Result<(), SensorError> {
    if x.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(SensorError::Failed {
            sensor: "lab-camera".into(),
            message: "the state is not finite".into(),
        })
    }
}

impl Observer for LabCamera {
    fn kind(&self) -> &str {
        "lab-camera"
    }

    fn observed(&self) -> &[usize] {
        &self.observed
    }

    fn estimate(&self, x: &[f64], e: &[f64], out: &mut [f64]) -> Result<(), SensorError> {
        check(x)?;
        let pose = self.pose_of(x);
        let light = lighting(e);
        let seed = image_seed(&pose, &light);
        let mut f = ParticleFilter::new(self.model.clone(), pose, seed);
        let est = f.correct(&self.model.observe(&pose, &light, seed));
        self.write(&est, out);
        Ok(())
    }

    fn is_stateful(&self) -> bool {
        true
    }

    fn start(&self, x0: &[f64], e: &[f64], seed: u64) -> Option<Box<dyn ObserverRun>> {
        Some(Box::new(LabCameraRun {
            camera: LabCamera {
                model: self.model.clone(),
                picks: self.picks.clone(),
                observed: self.observed.clone(),
                pose: self.pose,
                motion: self.motion,
            },
            filter: ParticleFilter::new(self.model.clone(), self.pose_of(x0), seed),
            light: lighting(e),
            last: None,
        }))
    }
}

/// One closed-loop run of the filter.
struct LabCameraRun {
    camera: LabCamera,
    filter: ParticleFilter,
    light: LabLighting,
    /// Time of the previous step.
    last: Option<f64>,
}

impl ObserverRun for LabCameraRun {
    fn estimate(&mut self, t: f64, x: &[f64], out: &mut [f64]) -> Result<(), SensorError> {
        check(x)?;
        let c = &self.camera;
        if let Some(t0) = self.last {
            let m = c.motion.map(|i| x[i]);
            let motion = Motion {
                forward: m[0],
                left: m[1],
                up: m[2],
                yaw_rate: m[3],
            };
            self.filter.predict(&motion, t - t0);
        }
        self.last = Some(t);
        let pose = c.pose_of(x);
        let image = c
            .model
            .observe(&pose, &self.light, image_seed(&pose, &self.light));
        let est = self.filter.correct(&image);
        c.write(&est, out);
        Ok(())
    }
}
