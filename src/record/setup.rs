//! The run's setup at t = 0 ([`Recorder::log_setup`]): metadata, attachments, the robot
//! description and the scene (link collision shapes, obstacles, envelopes and arm points).

use super::{METADATA_NAME, Recorder, WORLD_FRAME, scene, topics};
use crate::error::{Error, Result};
use crate::planning_model::PlanningModel;
use crate::robot::RobotModel;
use crate::scenario::Scenario;
use foxglove::messages::SceneUpdate;
use foxglove::{McapAttachment, PartialMetadata};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;

impl Recorder {
    /// The run's setup at t = 0: metadata, attachments (URDF, scenario file), the robot
    /// description, the link collision shapes, the obstacles and the envelopes.
    ///
    /// `params` are the planner's parameters (written as a JSON string); `trial` is the trial
    /// index of a batch run (named in events and iteration records).
    pub fn log_setup(
        &mut self,
        scenario: &Scenario,
        model: &PlanningModel,
        planner: &str,
        params: &serde_json::Value,
        seed: u64,
        trial: Option<u64>,
    ) -> Result<()> {
        if self.setup_done {
            return Err(Error::Recorder("recorder: log_setup called twice".into()));
        }
        self.setup_done = true;
        self.trial = trial;
        let robot: &RobotModel = &model.robot;
        let handle = self.handle()?;
        let fail = |e: foxglove::FoxgloveError| Error::Recorder(format!("recorder: {e}"));

        let mut meta = BTreeMap::new();
        meta.insert("seed".into(), seed.to_string());
        meta.insert(
            "trial".into(),
            trial.map_or_else(|| "none".into(), |t| t.to_string()),
        );
        meta.insert("scenario".into(), scenario.name.clone());
        meta.insert("scenario_hash".into(), scenario.hash.clone());
        meta.insert("scenario_file".into(), scenario.file.display().to_string());
        meta.insert("planner".into(), planner.into());
        meta.insert("planner_params".into(), params.to_string());
        meta.insert("robot".into(), robot.name.clone());
        meta.insert("crate_version".into(), env!("CARGO_PKG_VERSION").into());
        meta.insert("fixed_frame".into(), WORLD_FRAME.into());
        handle.write_metadata(METADATA_NAME, meta).map_err(fail)?;

        let file_name = |p: &Path, default: &str| {
            p.file_name()
                .map_or_else(|| default.into(), |n| n.to_string_lossy().into_owned())
        };
        handle
            .attach(&McapAttachment {
                log_time: 0,
                create_time: 0,
                name: file_name(&robot.urdf_path, "robot.urdf"),
                media_type: "application/xml".into(),
                data: Cow::Borrowed(robot.urdf_xml.as_bytes()),
            })
            .map_err(fail)?;
        handle
            .attach(&McapAttachment {
                log_time: 0,
                create_time: 0,
                name: file_name(&scenario.file, "scenario.toml"),
                media_type: "application/toml".into(),
                data: Cow::Borrowed(scenario.text.as_bytes()),
            })
            .map_err(fail)?;

        let t = self.stamp(topics::ROBOT_DESCRIPTION, 0)?;
        let desc = serde_json::to_vec(&serde_json::json!({ "data": robot.urdf_xml }))
            .map_err(|e| Error::Recorder(format!("recorder: JSON: {e}")))?;
        self.ch
            .robot_description
            .log_with_meta(&desc, PartialMetadata::with_log_time(t));

        // Link collision shapes, frame-locked to the links.
        let t = self.stamp(topics::SCENE_ROBOT, 0)?;
        let mut update = SceneUpdate::default();
        for link in &robot.links {
            if link.collision.is_empty() {
                continue;
            }
            let mut e = scene::entity(t, &link.name, format!("robot/{}", link.name), true);
            for shape in &link.collision {
                scene::add_collision_shape(&mut e, shape, scene::ROBOT_COLOR);
                e.metadata.push(scene::kv("shape", shape.name.clone()));
            }
            update.entities.push(e);
        }
        self.ch.scene_robot.log_with_time(&update, t);

        // True obstacles.
        let t = self.stamp(topics::SCENE_OBSTACLES, 0)?;
        let mut update = SceneUpdate::default();
        for o in &scenario.obstacles {
            let mut e = scene::entity(t, WORLD_FRAME, format!("obstacle/{}", o.name), false);
            scene::add_obstacle(&mut e, o, scene::OBSTACLE_COLOR);
            update.entities.push(e);
        }
        self.ch.scene_obstacles.log_with_time(&update, t);

        // What the planner sees: envelope spheres (world) and the arm points (on their links).
        let t = self.stamp(topics::SCENE_ENVELOPE, 0)?;
        let mut update = SceneUpdate::default();
        for o in &model.obstacles {
            let mut e = scene::entity(t, WORLD_FRAME, format!("envelope/{}", o.name), false);
            e.metadata.push(scene::kv("obstacle", o.name.clone()));
            scene::add_spheres(
                &mut e,
                &model.spheres[o.spheres.clone()],
                scene::ENVELOPE_COLOR,
            );
            update.entities.push(e);
        }
        let mut by_link: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
        for (i, p) in model.points.iter().enumerate() {
            by_link.entry(p.link).or_default().push(i);
        }
        for (link, idx) in by_link {
            let name = &robot.links[link].name;
            let mut e = scene::entity(t, name, format!("arm_points/{name}"), true);
            for i in idx {
                let p = &model.points[i];
                e.spheres
                    .push(scene::sphere(&p.p_l, p.radius, scene::ARM_POINT_COLOR));
                e.metadata
                    .push(scene::kv(&format!("point{i}"), p.name.clone()));
            }
            update.entities.push(e);
        }
        self.ch.scene_envelope.log_with_time(&update, t);
        Ok(())
    }
}
