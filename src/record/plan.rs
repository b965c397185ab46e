//! The plan segment: the planned path ([`Recorder::log_plan`]), the planner's per-iteration
//! diagnostics (iteration records, force arrows, virtual obstacle events) and how the plan
//! ended ([`Recorder::log_plan_outcome`]).

use super::recorder::to_ns;
use super::{EventLevel, Recorder, WORLD_FRAME, scene, topics};
use crate::error::{Error, Result};
use crate::math::{DOF, Joints, Vec3};
use crate::planner::{IterationDiag, PlanStatus};
use crate::planning_model::PlanningModel;
use crate::robot::kinematics::{KinematicsData, forward_kinematics};
use foxglove::PartialMetadata;
use foxglove::messages::SceneUpdate;

impl Recorder {
    /// The plan: the planned path (waypoint `k` at `k * planner_dt_s`) on `/tf`,
    /// `/joint_states/planned` and `/scene/path/planned`, and, with diagnostics, the
    /// iteration records, the force arrows and the virtual obstacle on/off events.
    pub fn log_plan(
        &mut self,
        model: &PlanningModel,
        path: &[Joints],
        diagnostics: Option<&[IterationDiag]>,
        planner_dt_s: f64,
    ) -> Result<()> {
        if self.planner_dt_ns.is_some() {
            return Err(Error::Recorder("recorder: log_plan called twice".into()));
        }
        if self.exec_started {
            return Err(Error::Recorder(
                "recorder: log_plan must come before anything on the execution clock".into(),
            ));
        }
        if !(planner_dt_s.is_finite() && planner_dt_s > 0.0) {
            return Err(Error::Recorder(format!(
                "recorder: planner_dt_s must be > 0, got {planner_dt_s}"
            )));
        }
        let robot = model.robot.clone();
        let dt_ns = to_ns(planner_dt_s, "planner_dt_s")?.max(1);
        let at = |k: usize| -> u64 { k as u64 * dt_ns };
        let mut data = KinematicsData::new(&robot);
        let mut tool = Vec::with_capacity(path.len());
        for (k, q) in path.iter().enumerate() {
            forward_kinematics(&robot, &mut data, q);
            tool.push(data.x_wl[robot.tool_link].translation.vector);
            self.log_tf(&robot, &data, at(k))?;
            let qd = match path.get(k + 1) {
                Some(next) => (next - q) / planner_dt_s,
                None => Joints::zeros(),
            };
            let t = self.stamp(topics::JOINT_STATES_PLANNED, at(k))?;
            self.ch
                .joint_states_planned
                .log_with_time(&Self::joint_states(&robot, q, &qd, t), t);
        }
        let t = self.stamp(topics::SCENE_PATH_PLANNED, 0)?;
        let mut e = scene::entity(t, WORLD_FRAME, "planned".into(), false);
        e.lines.push(scene::line_strip(
            &tool,
            self.opts.path_line_width_m,
            scene::PLANNED_PATH_COLOR,
        ));
        self.ch.path_planned.log_with_time(
            &SceneUpdate {
                deletions: Vec::new(),
                entities: vec![e],
            },
            t,
        );

        let last_k = path.len().saturating_sub(1);
        let mut end_k = last_k;
        if let Some(diags) = diagnostics {
            self.log_diagnostics(model, diags, dt_ns)?;
            end_k = end_k.max(diags.last().map_or(0, |d| d.iteration));
        }
        self.planner_dt_ns = Some(dt_ns);
        self.exec_offset_ns = at(end_k + 1);
        Ok(())
    }

    fn log_diagnostics(
        &mut self,
        model: &PlanningModel,
        diags: &[IterationDiag],
        dt_ns: u64,
    ) -> Result<()> {
        let robot = model.robot.clone();
        let mut data = KinematicsData::new(&robot);
        let max_force = diags
            .iter()
            .flat_map(|d| d.point_forces.iter())
            .map(|f| Vec3::from(*f).norm())
            .filter(|n| n.is_finite())
            .fold(0.0, f64::max);
        let scale = if max_force > 0.0 {
            self.opts.force_arrow_length_m / max_force
        } else {
            0.0
        };
        let mut virtual_on = false;
        let mut last_t = 0;
        for d in diags {
            let t_ns = d.iteration as u64 * dt_ns;
            last_t = t_ns;
            // The iteration record. JSON has no NaN or infinity: a non-finite value is left
            // out (the Plot panel shows a gap).
            let mut rec = serde_json::Map::new();
            rec.insert("iteration".into(), d.iteration.into());
            if let Some(t) = self.trial {
                rec.insert("trial".into(), t.into());
            }
            for (key, v) in [
                ("u_att", Some(d.u_att)),
                ("u_rep", Some(d.u_rep)),
                ("f_att", Some(d.f_att)),
                ("f_rep", Some(d.f_rep)),
                ("f_vir", Some(d.f_vir)),
                ("f_total", Some(d.f_total)),
                ("lambda", Some(d.lambda)),
                ("goal_distance", Some(d.goal_distance)),
                ("nearest_distance", d.nearest_distance),
            ] {
                if let Some(v) = v.filter(|v| v.is_finite()) {
                    rec.insert(key.into(), v.into());
                }
            }
            if let Some(v) = d.nearest_point {
                rec.insert("nearest_point".into(), v.into());
            }
            if let Some(v) = d.nearest_sphere {
                rec.insert("nearest_sphere".into(), v.into());
            }
            if let Some(o) = d.nearest_obstacle.and_then(|i| model.obstacles.get(i)) {
                rec.insert("nearest_obstacle".into(), o.name.clone().into());
            }
            rec.insert("virtual_on".into(), d.virtual_on.into());
            let bytes = serde_json::to_vec(&rec)
                .map_err(|e| Error::Recorder(format!("recorder: JSON: {e}")))?;
            let t = self.stamp(topics::PLANNER_ITERATIONS, t_ns)?;
            self.ch
                .iterations
                .log_with_meta(&bytes, PartialMetadata::with_log_time(t));

            // Force arrows on the arm points at this iteration's configuration.
            if d.q.len() == DOF {
                let q = Joints::from_column_slice(&d.q);
                forward_kinematics(&robot, &mut data, &q);
                let t = self.stamp(topics::SCENE_FORCES, t_ns)?;
                let mut e = scene::entity(t, WORLD_FRAME, "forces".into(), false);
                for (p, f) in model.points.iter().zip(&d.point_forces) {
                    let f = Vec3::from(*f);
                    let n = f.norm();
                    if !(n.is_finite() && n > 0.0) {
                        continue;
                    }
                    let p_w = data.x_wl[p.link] * nalgebra::Point3::from(p.p_l);
                    e.arrows.push(scene::arrow(
                        &p_w.coords,
                        &f,
                        (n * scale).max(1e-4),
                        0.006,
                        scene::FORCE_COLOR,
                    ));
                }
                e.metadata
                    .push(scene::kv("iteration", d.iteration.to_string()));
                self.ch.forces.log_with_time(
                    &SceneUpdate {
                        deletions: Vec::new(),
                        entities: vec![e],
                    },
                    t,
                );
            }

            if d.virtual_on != virtual_on {
                virtual_on = d.virtual_on;
                let text = if virtual_on {
                    format!(
                        "local minimum at iteration {}: virtual obstacle on",
                        d.iteration
                    )
                } else {
                    format!("virtual obstacle off at iteration {}", d.iteration)
                };
                let level = if virtual_on {
                    EventLevel::Warning
                } else {
                    EventLevel::Info
                };
                self.push_event(t_ns, level, &text);
            }
        }
        if virtual_on {
            self.push_event(
                last_t,
                EventLevel::Info,
                "virtual obstacle off (plan ended)",
            );
        }
        Ok(())
    }

    /// How the plan ended, as an event at the end of the plan segment: reached (info), local
    /// minimum and other failures (warning), numerical errors (error).
    pub fn log_plan_outcome(&mut self, status: PlanStatus, message: Option<&str>) -> Result<()> {
        let t_ns = self.exec_offset_ns;
        let level = match status {
            PlanStatus::Reached => EventLevel::Info,
            PlanStatus::NumericalError => EventLevel::Error,
            _ => EventLevel::Warning,
        };
        let text = match (status, message) {
            (PlanStatus::Reached, _) => "plan reached the goal".to_string(),
            (PlanStatus::LocalMinimum, Some(m)) => format!("plan ended in a local minimum: {m}"),
            (PlanStatus::LocalMinimum, None) => "plan ended in a local minimum".to_string(),
            (s, Some(m)) => format!("plan ended: {s}: {m}"),
            (s, None) => format!("plan ended: {s}"),
        };
        self.push_event(t_ns, level, &text);
        Ok(())
    }
}
