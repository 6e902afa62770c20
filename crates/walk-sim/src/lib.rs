//! walk-sim
pub mod camera;
pub mod collision;
pub mod contact;
pub mod error;
mod robot;
pub mod sensors;
pub mod sim;
pub mod standing;
pub mod terrain;
