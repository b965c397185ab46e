//! The topics a recording may hold.

/// The URDF (JSON `{"data": ...}`, schema `std_msgs/String`).
pub const ROBOT_DESCRIPTION: &str = "/robot_description";
/// Link transforms.
pub const TF: &str = "/tf";
/// Executed joint states.
pub const JOINT_STATES: &str = "/joint_states";
/// Planned joint states.
pub const JOINT_STATES_PLANNED: &str = "/joint_states/planned";
/// Link collision shapes.
pub const SCENE_ROBOT: &str = "/scene/robot";
/// True obstacle geometry.
pub const SCENE_OBSTACLES: &str = "/scene/obstacles";
/// Envelope spheres and arm points.
pub const SCENE_ENVELOPE: &str = "/scene/envelope";
/// Planned tool path.
pub const SCENE_PATH_PLANNED: &str = "/scene/path/planned";
/// Executed tool path.
pub const SCENE_PATH_EXECUTED: &str = "/scene/path/executed";
/// Repulsive force arrows.
pub const SCENE_FORCES: &str = "/scene/forces";
/// Contacts.
pub const SCENE_CONTACTS: &str = "/scene/contacts";
/// Planner iteration diagnostics (JSON).
pub const PLANNER_ITERATIONS: &str = "/planner/iterations";
/// Events (foxglove.Log).
pub const EVENTS: &str = "/events";
/// Every topic.
pub const ALL: [&str; 13] = [
    ROBOT_DESCRIPTION,
    TF,
    JOINT_STATES,
    JOINT_STATES_PLANNED,
    SCENE_ROBOT,
    SCENE_OBSTACLES,
    SCENE_ENVELOPE,
    SCENE_PATH_PLANNED,
    SCENE_PATH_EXECUTED,
    SCENE_FORCES,
    SCENE_CONTACTS,
    PLANNER_ITERATIONS,
    EVENTS,
];
