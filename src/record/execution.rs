//! The execution segment: executed states ([`Recorder::log_executed_states`]), contacts
//! ([`Recorder::log_contacts`]), caller events ([`Recorder::log_event`], on any of the three
//! clocks), and the buffered contacts and events, written in time order when the recording
//! finishes.

use super::recorder::to_ns;
use super::{Contact, EventLevel, EventTime, Recorder, WORLD_FRAME, scene, topics};
use crate::error::{Error, Result};
use crate::math::{Joints, Vec3};
use crate::planning_model::PlanningModel;
use crate::robot::kinematics::{KinematicsData, forward_kinematics};
use foxglove::messages::{
    Duration as FgDuration, SceneEntityDeletion, SceneUpdate, scene_entity_deletion,
};
use std::collections::{BTreeMap, HashMap};

impl Recorder {
    /// Executed states `(t, q, qd)`, `t` on the execution clock (s), increasing: every state
    /// on `/joint_states`; every `decimation`-th state (counted over all calls) and the last
    /// one of each call on `/tf` and in the executed tool path. May be called repeatedly with
    /// consecutive batches.
    pub fn log_executed_states(
        &mut self,
        model: &PlanningModel,
        states: &[(f64, Joints, Joints)],
        decimation: usize,
    ) -> Result<()> {
        if decimation == 0 {
            return Err(Error::Recorder("recorder: decimation must be >= 1".into()));
        }
        if states.is_empty() {
            return Ok(());
        }
        self.exec_started = true;
        let robot = model.robot.clone();
        let mut data = KinematicsData::new(&robot);
        let mut tool: Vec<Vec3> = self.exec_last_tool.into_iter().collect();
        let first_t = self.exec_offset_ns + to_ns(states[0].0, "state time")?;
        for (i, (t, q, qd)) in states.iter().enumerate() {
            let t_ns = self.exec_offset_ns + to_ns(*t, "state time")?;
            let t_js = self.stamp(topics::JOINT_STATES, t_ns)?;
            self.ch
                .joint_states
                .log_with_time(&Self::joint_states(&robot, q, qd, t_js), t_js);
            if self.exec_count.is_multiple_of(decimation) || i + 1 == states.len() {
                forward_kinematics(&robot, &mut data, q);
                self.log_tf(&robot, &data, t_ns)?;
                tool.push(data.x_wl[robot.tool_link].translation.vector);
            }
            self.exec_count += 1;
        }
        if self.exec_batches == 0 {
            // The arrows of the last planner iteration do not belong to the execution.
            let t = self.stamp(topics::SCENE_FORCES, first_t)?;
            self.ch.forces.log_with_time(
                &SceneUpdate {
                    deletions: vec![SceneEntityDeletion {
                        timestamp: Some(scene::timestamp(t)),
                        r#type: scene_entity_deletion::Type::All as i32,
                        id: String::new(),
                    }],
                    entities: Vec::new(),
                },
                t,
            );
        }
        self.exec_last_tool = tool.last().copied();
        let t = self.stamp(topics::SCENE_PATH_EXECUTED, first_t)?;
        let mut e = scene::entity(
            t,
            WORLD_FRAME,
            format!("executed/{}", self.exec_batches),
            false,
        );
        e.lines.push(scene::line_strip(
            &tool,
            self.opts.path_line_width_m,
            scene::EXECUTED_PATH_COLOR,
        ));
        self.ch.path_executed.log_with_time(
            &SceneUpdate {
                deletions: Vec::new(),
                entities: vec![e],
            },
            t,
        );
        self.exec_batches += 1;
        Ok(())
    }

    /// Contacts reported by the simulator (times on the execution clock). Drawn on
    /// `/scene/contacts` for [`RecorderOptions::contact_lifetime_s`] each; the first contact
    /// of a link-obstacle pair (or one after a gap longer than that) is a collision event.
    ///
    /// [`RecorderOptions::contact_lifetime_s`]: super::RecorderOptions::contact_lifetime_s
    pub fn log_contacts(&mut self, contacts: &[Contact]) -> Result<()> {
        let stamped = contacts
            .iter()
            .map(|c| Ok((self.exec_offset_ns + to_ns(c.t, "contact time")?, c.clone())))
            .collect::<Result<Vec<_>>>()?;
        self.exec_started |= !stamped.is_empty();
        self.contacts.extend(stamped);
        Ok(())
    }

    /// An event on `/events` (the trial index is added to the text).
    pub fn log_event(&mut self, time: EventTime, level: EventLevel, text: &str) -> Result<()> {
        let t_ns = match time {
            EventTime::Iteration(k) => {
                let dt_ns = self.planner_dt_ns.ok_or_else(|| {
                    Error::Recorder("recorder: EventTime::Iteration needs log_plan first".into())
                })?;
                (k as u64).saturating_mul(dt_ns)
            }
            EventTime::Execution(t) => {
                let t_ns = self.exec_offset_ns + to_ns(t, "event time")?;
                self.exec_started = true;
                t_ns
            }
            EventTime::Recording(t) => to_ns(t, "event time")?,
        };
        self.push_event(t_ns, level, text);
        Ok(())
    }

    /// Write the buffered contacts and events in time order.
    pub(super) fn flush_buffered(&mut self) -> Result<()> {
        let mut contacts = std::mem::take(&mut self.contacts);
        contacts.sort_by_key(|(t, _)| *t);
        let lifetime_s = self.opts.contact_lifetime_s.max(0.0);
        let lifetime_ns = to_ns(lifetime_s, "contact lifetime")?;
        let lifetime = FgDuration::saturating_from_secs_f64(lifetime_s);
        let mut last_seen: HashMap<(String, String), u64> = HashMap::new();
        let mut i = 0;
        while i < contacts.len() {
            let t_ns = contacts[i].0;
            let mut j = i;
            let mut entities: BTreeMap<String, foxglove::messages::SceneEntity> = BTreeMap::new();
            while j < contacts.len() && contacts[j].0 == t_ns {
                let c = &contacts[j].1;
                let key = (c.link.clone(), c.obstacle.clone());
                let new = last_seen
                    .get(&key)
                    .is_none_or(|&prev| t_ns - prev > lifetime_ns);
                if new {
                    let p = c.point * 1e3;
                    let text = format!(
                        "collision: {} with {} at [{:.1}, {:.1}, {:.1}] mm, depth {:.2} mm",
                        c.link,
                        c.obstacle,
                        p.x,
                        p.y,
                        p.z,
                        c.depth * 1e3
                    );
                    self.push_event(t_ns, EventLevel::Error, &text);
                }
                last_seen.insert(key, t_ns);
                let id = format!("contact/{}/{}", c.link, c.obstacle);
                let e = entities.entry(id.clone()).or_insert_with(|| {
                    let mut e = scene::entity(t_ns, WORLD_FRAME, id, false);
                    e.lifetime = Some(lifetime);
                    e.metadata.push(scene::kv("link", c.link.clone()));
                    e.metadata.push(scene::kv("obstacle", c.obstacle.clone()));
                    e
                });
                e.spheres
                    .push(scene::sphere(&c.point, 0.006, scene::CONTACT_COLOR));
                if c.normal.norm() > 0.0 {
                    e.arrows.push(scene::arrow(
                        &c.point,
                        &c.normal,
                        0.05,
                        0.003,
                        scene::CONTACT_COLOR,
                    ));
                }
                e.metadata
                    .push(scene::kv("depth_m", format!("{:.6}", c.depth)));
                j += 1;
            }
            let t = self.stamp(topics::SCENE_CONTACTS, t_ns)?;
            self.ch.contacts.log_with_time(
                &SceneUpdate {
                    deletions: Vec::new(),
                    entities: entities.into_values().collect(),
                },
                t,
            );
            i = j;
        }
        let mut events = std::mem::take(&mut self.events);
        events.sort_by_key(|(t, _)| *t);
        for (t_ns, msg) in events {
            let t = self.stamp(topics::EVENTS, t_ns)?;
            self.ch.events.log_with_time(&msg, t);
        }
        Ok(())
    }
}
