//! The channel set of a recorder: one foxglove channel per topic of [`super::topics`], created
//! in the recorder's own context; the JSON channels carry their schema from [`super::schemas`].

use super::{schemas, topics};
use crate::error::{Error, Result};
use foxglove::messages::{FrameTransforms, JointStates, Log, SceneUpdate};
use foxglove::{Channel, Context, RawChannel, Schema};
use std::sync::Arc;

pub(super) struct Channels {
    pub(super) robot_description: Arc<RawChannel>,
    pub(super) tf: Channel<FrameTransforms>,
    pub(super) joint_states: Channel<JointStates>,
    pub(super) joint_states_planned: Channel<JointStates>,
    pub(super) scene_robot: Channel<SceneUpdate>,
    pub(super) scene_obstacles: Channel<SceneUpdate>,
    pub(super) scene_envelope: Channel<SceneUpdate>,
    pub(super) path_planned: Channel<SceneUpdate>,
    pub(super) path_executed: Channel<SceneUpdate>,
    pub(super) forces: Channel<SceneUpdate>,
    pub(super) contacts: Channel<SceneUpdate>,
    pub(super) iterations: Arc<RawChannel>,
    pub(super) events: Channel<Log>,
}

impl Channels {
    pub(super) fn new(ctx: &Arc<Context>) -> Result<Self> {
        let json = |topic: &str, name: &str, schema: &'static str| {
            ctx.channel_builder(topic)
                .message_encoding("json")
                .schema(Schema::new(name, "jsonschema", schema.as_bytes()))
                .build_raw()
                .map_err(|e| Error::Recorder(format!("cannot create channel {topic}: {e}")))
        };
        Ok(Channels {
            robot_description: json(
                topics::ROBOT_DESCRIPTION,
                schemas::ROBOT_DESCRIPTION_NAME,
                schemas::ROBOT_DESCRIPTION,
            )?,
            tf: ctx.channel_builder(topics::TF).build(),
            joint_states: ctx.channel_builder(topics::JOINT_STATES).build(),
            joint_states_planned: ctx.channel_builder(topics::JOINT_STATES_PLANNED).build(),
            scene_robot: ctx.channel_builder(topics::SCENE_ROBOT).build(),
            scene_obstacles: ctx.channel_builder(topics::SCENE_OBSTACLES).build(),
            scene_envelope: ctx.channel_builder(topics::SCENE_ENVELOPE).build(),
            path_planned: ctx.channel_builder(topics::SCENE_PATH_PLANNED).build(),
            path_executed: ctx.channel_builder(topics::SCENE_PATH_EXECUTED).build(),
            forces: ctx.channel_builder(topics::SCENE_FORCES).build(),
            contacts: ctx.channel_builder(topics::SCENE_CONTACTS).build(),
            iterations: json(
                topics::PLANNER_ITERATIONS,
                schemas::PLANNER_ITERATION_NAME,
                schemas::PLANNER_ITERATION,
            )?,
            events: ctx.channel_builder(topics::EVENTS).build(),
        })
    }
}
