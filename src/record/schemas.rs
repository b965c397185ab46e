//! The JSON schemas of the recorder's JSON channels (the foxglove crate has no type for them).
//!
//! Foxglove reads `jsonschema`-encoded schemas to know the fields of JSON messages (message
//! path completion in the Plot panel). Every property has a single `type`: optional values (and
//! non-finite numbers, which JSON cannot hold) are left out of a message rather than written
//! as `null`.

/// Schema name of `/robot_description` (what Foxglove's URDF support looks for).
pub const ROBOT_DESCRIPTION_NAME: &str = "std_msgs/String";

/// `{"data": "<urdf xml>"}`.
pub const ROBOT_DESCRIPTION: &str = r#"{
  "title": "std_msgs/String",
  "description": "The robot's URDF, as ROS's std_msgs/String carries /robot_description.",
  "type": "object",
  "properties": {
    "data": { "type": "string", "description": "URDF XML text" }
  },
  "required": ["data"]
}"#;

/// Schema name of `/planner/iterations`.
pub const PLANNER_ITERATION_NAME: &str = "apf_arm.PlannerIteration";

/// One planner iteration's diagnostics (see `apf_arm::planner::IterationDiag`).
pub const PLANNER_ITERATION: &str = r#"{
  "title": "apf_arm.PlannerIteration",
  "description": "Diagnostics of one planner iteration (apf-arm). Units: rad for joint-space quantities, m for distances.",
  "type": "object",
  "properties": {
    "iteration": { "type": "integer", "minimum": 0, "description": "Iteration number (0-based)" },
    "trial": { "type": "integer", "minimum": 0, "description": "Trial index (absent for a single run)" },
    "u_att": { "type": "number", "description": "Attractive potential" },
    "u_rep": { "type": "number", "description": "Repulsive potential" },
    "f_att": { "type": "number", "minimum": 0, "description": "|F_att| after its clamp (rad)" },
    "f_rep": { "type": "number", "minimum": 0, "description": "|F_rep| after its clamp (rad)" },
    "f_vir": { "type": "number", "minimum": 0, "description": "|F_rep_vir| of the virtual obstacle, 0 when it is off (rad)" },
    "f_total": { "type": "number", "minimum": 0, "description": "|F_total| (rad)" },
    "lambda": { "type": "number", "description": "Step size lambda (Eq. 12)" },
    "goal_distance": { "type": "number", "minimum": 0, "description": "Joint-space distance to the goal (rad)" },
    "nearest_distance": { "type": "number", "description": "Nearest arm point to envelope sphere distance (m); absent without obstacles" },
    "nearest_point": { "type": "integer", "minimum": 0, "description": "Index of the nearest arm point" },
    "nearest_sphere": { "type": "integer", "minimum": 0, "description": "Index of the nearest envelope sphere" },
    "nearest_obstacle": { "type": "string", "description": "Name of the obstacle of the nearest sphere" },
    "virtual_on": { "type": "boolean", "description": "The virtual obstacle is on this iteration" }
  },
  "required": ["iteration", "virtual_on"],
  "additionalProperties": false
}"#;

#[cfg(test)]
mod tests {
    #[test]
    fn schemas_are_json() {
        for s in [super::ROBOT_DESCRIPTION, super::PLANNER_ITERATION] {
            let v: serde_json::Value = serde_json::from_str(s).unwrap();
            assert_eq!(v["type"], "object");
        }
    }
}
