//! The DroneRace perception: the lab rendered through the drone's forward
//! camera under fog and ambient light, and the vision-based particle filter
//! that estimates ⟨x, y, z, ψ⟩ from it. The renderer is the one the AutoLand
//! camera uses ([`crate::perception::render`]); only the scene and its lights
//! are the lab's.

mod filter;
mod observer;
mod scene;
mod view;

pub use filter::{
    default_model, image_seed, FilterOptions, LabModel, Motion, ParticleFilter, Pose,
};
pub use observer::{LabCamera, MOTION_STATES, POSE_STATES};
pub use scene::{box_faces, LabScene, CEILING, FLOOR, GATE_BAR, GATE_INNER, ROOM_X, ROOM_Y};
pub use view::{drone_camera, drone_pose, shrink, LabLighting, LabRenderer};

#[cfg(test)]
mod tests;
