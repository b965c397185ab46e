//! # apf-arm
//!
//! A headless, physics-simulated evaluation environment for real-time obstacle avoidance of
//! industrial robot arms. Its core is the improved artificial potential field (APF) in joint
//! space of Chen, Chen, Ding and Liu (Appl. Sci. 2023, 13, 6973), planning for a 6-DOF ROCR6
//! over sphere envelopes of the obstacles.
//!
//! Units inside the crate: metres, radians, seconds. Millimetres appear only at the edges
//! (scenario files with `units = "mm"`).
//!
//! # Map
//!
//! ```text
//! scenario.toml --[scenario]--> Scenario (robot, start/goal after IK, true obstacles)
//!     |                    \--[scenario::sample]--> a study's trial (jittered pick, obstacles)
//!     v
//! [planning_model] what a planner sees: arm points, envelope spheres ([envelope])
//!     v
//! [planner] Planner::plan(Problem) -> PlanOutcome {status, path, stats}   (one planner per file)
//!     v
//! [trajectory] time parameterization -> [sim::execute] physics (rapier) or kinematic
//!     v
//! [sim::check] exact, certified continuous check of the real geometry -> Verdict
//!     v
//! [run] plan -> execute -> check: a Run, judged by a Judge (execution settings, collision model)
//!     |--> [record] one run to MCAP with Foxglove's schemas
//!     |--> [study] trials on a thread pool (observer, cancellation, journal, resume, shards)
//!     |        -> summary, trials.jsonl / .csv, study.log ([study::export])
//!     \--> [reproduce] the paper's sphere and beam experiments, tables and figures
//! ```
//!
//! | concept | module |
//! | --- | --- |
//! | the robot: URDF model, forward kinematics, Jacobians, closed-form IK | [`robot`] |
//! | scenario files: the raw TOML form, checks, resolution into SI | [`scenario`] |
//! | true obstacles (ball, cuboid, cylinder, mesh) and mesh files | [`scene`], [`mesh`] |
//! | sphere envelopes of obstacles | [`envelope`] |
//! | the planning model | [`planning_model`] |
//! | planners, the potential field, validity, the registry of names | [`planner`] |
//! | parameter tables (`[planner.<name>]`, `[execution]`) and their checks | [`params`] |
//! | path metrics in the planning model | [`metrics`] |
//! | trajectories, physics world, execution, exact distances, the exact check | [`trajectory`], [`sim`] |
//! | one run: plan, execute, check; its report | [`run`] |
//! | MCAP recording | [`record`] |
//! | studies: trials, runner, journal, summary, exports, merge | [`study`] |
//! | the paper's experiments | [`reproduce`] |
//! | importers of other tools' problem sets into scenario files (MotionBenchMaker) | [`import`] |
//! | statistics, aliases, atomic output files, the error type | [`stats`], [`math`], [`output`], [`error`] |
//!
//! The `apf-arm` command line lives in the binary (`src/cli/`): it parses arguments, calls
//! these functions, shows progress and prints; it is not part of the library.

pub mod convex_hull;
pub mod covering;
pub mod envelope;
pub mod error;
pub mod import;
pub mod input;
pub mod math;
pub mod mesh;
pub mod metrics;
pub mod output;
pub mod params;
pub mod planner;
pub mod planning_model;
pub mod record;
pub mod reproduce;
pub mod robot;
pub mod run;
pub mod scenario;
pub mod scene;
pub mod sim;
pub mod sphere_tree;
pub mod stats;
pub mod study;
pub mod trajectory;

pub use error::{Error, Result};
