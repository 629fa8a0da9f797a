//! The MuJoCo digital twin: a UR3e with a Robotiq 2F-85 (or the 2F-85 alone) executing grasps on
//! the ground-truth scene, through mujoco-rs 7 (MuJoCo 3.17.0).
//!
//! - [`model`]: MJCF generation (desk, objects as free bodies with glass mass and convex
//!   collision pieces), the robot's static MJCF files (`twin/models/`) it includes, and
//!   [`model::compile`];
//! - [`collision`]: the objects' convex decompositions and mass properties;
//! - [`ur3e`]: the arm's published kinematics and limits, FK and closed-form IK;
//! - [`gripper`]: the 2F-85's figures and how its linkage is modelled;
//! - grasps are [`pipeline::grasp::Grasp`] (graspnetAPI's row), read with
//!   [`pipeline::grasp::io::read_grasps`];
//! - [`sim`]: the trial sequence, outcomes, and parallel trials ([`sim::Twin::run_all`]);
//! - [`plan`]: IK, approach and lift paths and the collision-checked transit of the arm;
//! - [`trial`]: the trial's parameters ([`TrialConfig`]: timing, distances, thresholds);
//! - [`trajectory`]: the recorded states of a trial, for replaying it.
//!
//! World frame: right-handed, z up, desk top at z = 0 (as everywhere in glassgrasp); SI units.
//!
//! ```no_run
//! let scene = scenes::SceneSpec::load("tiny")?.resolve()?;
//! let twin = twin::Twin::new(&scene, &twin::ModelOptions::default())?;
//! let grasps = pipeline::grasp::io::read_grasps(std::path::Path::new("grasps.npy"))?;
//! for (result, _) in twin.run_all(&grasps, 0)? {
//!     println!("grasp {}: {:?}", result.grasp_index, result.outcome);
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]
pub mod collision;
pub mod error;
pub mod gripper;
mod index;
pub mod model;
pub mod plan;
pub mod sim;
pub mod trajectory;
pub mod trial;
pub mod ur3e;

pub use error::{Result, TwinError};
pub use model::{ArmPlacement, Mode, ModelOptions};
pub use pipeline::grasp::Grasp;
pub use plan::ArmKinematics;
pub use sim::{Outcome, TrialResult, Twin};
pub use trial::TrialConfig;
