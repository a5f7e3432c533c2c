//! The AutoLand camera: a pinhole on the aircraft, the runway scene, and a
//! renderer whose images change with ambient light and the sun.
//!
//! Frames: the aircraft's dynamics use the world frame of the glide path
//! (start (−3000, 0, 120), 3°); the scene's origin is the touchdown (aiming)
//! point, which the glide path reaches at world x = [`touchdown_x`]; scene
//! coordinates are world coordinates shifted by that much along x.

mod pinhole;
mod render;
mod scene;

pub use pinhole::{CameraPose, PinholeCamera};
pub use render::{noise_seed, Lighting, Renderer, SUN_TOP};
pub use scene::{
    keypoints, Keypoint, Material, Quad, Runway, Scene, HALF_WIDTH, RUNWAY_END, THRESHOLD,
};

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
