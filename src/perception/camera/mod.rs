//! The AutoLand camera: a pinhole on the aircraft, the runway scene, and a
//! renderer whose images change with ambient light and the sun.
//!
//! Frames: the aircraft's dynamics use the world frame of the glide path
//! (start (−3000, 0, 120), 3°); the scene's origin is the touchdown (aiming)
//! point, which the glide path reaches at world x = [`touchdown_x`]; scene
//! coordinates are world coordinates shifted by that much along x.

pub mod dataset;
pub mod keypoint;
mod net;
pub mod network;
mod observer;
#[cfg(feature = "opencv")]
pub mod opencv_pnp;
#[cfg(feature = "onnxruntime")]
mod ort_net;
pub mod pnp;
mod render;
mod scene;

pub use crate::perception::render::{
    montage, noise_seed, CameraPose, Material, PinholeCamera, Polygon,
};
pub use observer::{Detection, RunwayCamera, RunwayCameraOptions, ESTIMATED};
pub use render::{Lighting, Renderer, SUN_TOP};
pub use scene::{keypoints, Keypoint, Runway, Scene, HALF_WIDTH, RUNWAY_END, THRESHOLD};

use nalgebra::Point3;

use crate::agents::GlidePath;

/// World x of the touchdown point: where the default glide path meets the ground.
pub fn touchdown_x() -> f64 {
    let g = GlidePath::default();
    g.start[0] + g.start[2] / g.slope.tan()
}

/// The camera pose of an aircraft state ⟨x, y, z, ψ, θ, …⟩ (world frame), in scene coordinates.
pub fn camera_pose(state: &[f64]) -> CameraPose {
    let c = Point3::new(state[0] - touchdown_x(), state[1], state[2]);
    CameraPose::from_attitude(c, state[3], state[4])
}

#[cfg(test)]
mod tests;

/// The intrinsics of a camera, for [`pnp`].
pub fn intrinsics(c: &PinholeCamera) -> pnp::Intrinsics {
    let (cx, cy) = c.principal();
    pnp::Intrinsics {
        fx: c.focal,
        fy: c.focal,
        cx,
        cy,
    }
}

/// The aircraft state ⟨x, y, z, ψ, θ⟩ (world frame) of a camera pose found by PnP (roll is dropped).
pub fn pose_to_state(p: &pnp::Pose) -> [f64; 5] {
    let c = p.camera_centre();
    let r = p.rotation.matrix();
    let f = r.row(2);
    let psi = f[1].atan2(f[0]);
    let theta = f[2].clamp(-1.0, 1.0).asin();
    [c.x + touchdown_x(), c.y, c.z, psi, theta]
}
