//! # walk-sim
//!
//! The full-dynamics humanoid simulator of the rough-walk project (Ramos et al. 2014, Sec. 5:
//! "the full dynamic model of the HRP-2 robot" walking on rough ground with obstacles). The
//! controller only ever sees sensor data and only ever sends joint torques.
//!
//! * [`sim`]: [`Simulator`] — sot-dynamics rigid-body dynamics (mass matrix
//!   with armature, nonlinear effects), implicit joint damping and torque limits from the
//!   model, time stepping at dt = 1 ms with rigid Coulomb contact, RK4 on contact-free steps.
//! * [`contact`]: the velocity-level contact solve (projected Gauss-Seidel with the exact
//!   per-contact Coulomb law, warm-started across steps).
//! * [`collision`]: the URDF collision boxes against the terrain through parry, with manifold
//!   reduction.
//! * [`terrain`]: seeded generators (`flat`, `gravel`, `rough`, `obstacles`, `slope`,
//!   `stairs`), TOML specs, true height and normal, albedo texture, surface mesh.
//! * [`sensors`]: encoders, IMU, base pose, per-foot contact points and forces.
//! * [`camera`]: the stereo head (rayon ray casting, Lambertian shading, noise, true depth).
//! * [`standing`]: HRP-2's half-sitting posture and a joint PD controller.
//!
//! ```
//! use walk_sim::sim::SimSettings;
//! use walk_sim::standing::standing_hrp2;
//! use walk_sim::terrain::Terrain;
//!
//! let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/hrp2/hrp2.urdf");
//! let terrain = Terrain::by_name("gravel", 7)?;
//! let (mut sim, pd) = standing_hrp2(urdf, terrain, SimSettings::default())?;
//! let mut tau = vec![0.0; sim.n_actuated()];
//! for _ in 0..100 {
//!     pd.torques(&sim, &mut tau); // a controller sees sim.encoders(), sim.imu(), ...
//!     sim.step(&tau)?;
//! }
//! let right = &sim.foot_contacts()[0];
//! let fz: f64 = right.points.iter().map(|p| p.force_sole.z).sum();
//! assert!(fz > 0.0);
//! assert!(sim.terrain().height(0.0, 0.0) >= 0.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]
// Dense numeric kernels index several arrays in lockstep; index loops read clearer there.
#![allow(clippy::needless_range_loop)]

pub mod camera;
pub mod collision;
pub mod contact;
pub mod error;
mod robot;
pub mod sensors;
pub mod sim;
pub mod standing;
pub mod terrain;

pub use error::{SimError, TerrainError};
pub use sim::{SimSettings, Simulator, SoleCompliance};
pub use terrain::{Terrain, TerrainSpec};
