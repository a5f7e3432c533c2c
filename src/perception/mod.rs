//! Perception pipelines: the scene renderer, the AutoLand runway camera
//! (keypoint networks and perspective-n-point) and the DroneRace lab camera
//! with its particle filter. Each is a [`contracts::Observer`](crate::contracts::Observer):
//! a black box ĥ(x, e) with point semantics only, which a learned contract
//! turns into a set-valued sensor for the reach engine.

pub mod camera;
pub mod lab;
pub mod nn;
pub mod render;
