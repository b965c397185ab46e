//! The MCAP recorder: a sphere-scenario run written to memory and read back with the `mcap`
//! crate; protobuf messages decoded against the schemas embedded in the file (prost-reflect),
//! JSON messages validated against theirs (jsonschema); file handling; size and speed.

use apf_arm::math::{DOF, Joints, Vec3};
use apf_arm::planner::improved_apf::{ImprovedApf, ImprovedApfParams};
use apf_arm::planner::{PlanOutcome, PlanStatus, Planner, Problem};
use apf_arm::planning_model::PlanningModel;
use apf_arm::record::{
    Contact, EventLevel, EventTime, METADATA_NAME, Recorder, RecorderOptions, WORLD_FRAME, topics,
};
use apf_arm::scenario::Scenario;
use prost_reflect::{DescriptorPool, DynamicMessage, MessageDescriptor, ReflectMessage, Value};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

struct Run {
    scenario: Scenario,
    model: PlanningModel,
    outcome: PlanOutcome,
    params: serde_json::Value,
}

fn sphere_run() -> Run {
    let scenario =
        Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/sphere.toml"))
            .unwrap();
    let model = PlanningModel::from_scenario(&scenario);
    let params: ImprovedApfParams = apf_arm::planner::params::parse_params(
        &scenario.file,
        "improved-apf",
        scenario.planners.get("improved-apf"),
    )
    .unwrap();
    let planner = ImprovedApf { params };
    let outcome = planner.plan(&Problem {
        seed: 7,
        diagnostics: true,
        ..Problem::new(&model, scenario.start.q, scenario.goal.q)
    });
    assert_eq!(outcome.status, PlanStatus::Reached);
    Run {
        params: planner.params_json(),
        scenario,
        model,
        outcome,
    }
}

/// Fake executed states: the planned path sampled at `rate_hz` over `duration_s`, linear
/// between waypoints, with the matching velocities.
fn fake_execution(path: &[Joints], duration_s: f64, rate_hz: f64) -> Vec<(f64, Joints, Joints)> {
    let n = (duration_s * rate_hz).round() as usize;
    let segs = (path.len() - 1) as f64;
    (0..n)
        .map(|i| {
            let t = i as f64 / rate_hz;
            let s = (t / duration_s * segs).min(segs);
            let k = (s.floor() as usize).min(path.len() - 2);
            let f = s - k as f64;
            let q = path[k] + (path[k + 1] - path[k]) * f;
            let qd = (path[k + 1] - path[k]) * (segs / duration_s);
            (t, q, qd)
        })
        .collect()
}

const TRIAL: u64 = 3;
const SEED: u64 = 7;
const PLANNER_DT: f64 = 0.01;

fn contacts() -> Vec<Contact> {
    let c = |t: f64| Contact {
        t,
        point: Vec3::new(0.25, -0.3, 0.19),
        normal: Vec3::new(0.0, 0.0, 1.0),
        depth: 0.001,
        link: "link6".into(),
        obstacle: "sphere".into(),
    };
    // Two contacts 1 ms apart (one collision), and a later one (a second collision).
    vec![c(1.0), c(1.001), c(2.0)]
}

/// Record a run; returns the time spent in the recorder.
fn record(rec: &mut Recorder, run: &Run, states: &[(f64, Joints, Joints)], decimation: usize) {
    rec.log_setup(
        &run.scenario,
        &run.model,
        "improved-apf",
        &run.params,
        SEED,
        Some(TRIAL),
    )
    .unwrap();
    rec.log_plan(
        &run.model,
        &run.outcome.path,
        run.outcome.diagnostics.as_deref(),
        PLANNER_DT,
    )
    .unwrap();
    rec.log_plan_outcome(run.outcome.status, run.outcome.message.as_deref())
        .unwrap();
    // Two batches, as a simulator streaming its states would send them.
    let half = states.len() / 2;
    rec.log_executed_states(&run.model, &states[..half], decimation)
        .unwrap();
    rec.log_executed_states(&run.model, &states[half..], decimation)
        .unwrap();
    rec.log_contacts(&contacts()).unwrap();
    let t_end = states.last().map_or(0.0, |s| s.0);
    rec.log_event(
        EventTime::Execution(t_end),
        EventLevel::Info,
        "execution reached the goal",
    )
    .unwrap();
}

fn record_to_bytes(
    run: &Run,
    states: &[(f64, Joints, Joints)],
    decimation: usize,
) -> (Vec<u8>, Duration) {
    let t0 = Instant::now();
    let mut rec = Recorder::in_memory(RecorderOptions::default());
    record(&mut rec, run, states, decimation);
    let bytes = rec.finish_to_bytes().unwrap();
    (bytes, t0.elapsed())
}

/// (schema name, schema encoding, message encoding) of every topic.
fn expected_channels() -> BTreeMap<&'static str, (&'static str, &'static str, &'static str)> {
    let pb = |name| (name, "protobuf", "protobuf");
    BTreeMap::from([
        (
            topics::ROBOT_DESCRIPTION,
            ("std_msgs/String", "jsonschema", "json"),
        ),
        (topics::TF, pb("foxglove.FrameTransforms")),
        (topics::JOINT_STATES, pb("foxglove.JointStates")),
        (topics::JOINT_STATES_PLANNED, pb("foxglove.JointStates")),
        (topics::SCENE_ROBOT, pb("foxglove.SceneUpdate")),
        (topics::SCENE_OBSTACLES, pb("foxglove.SceneUpdate")),
        (topics::SCENE_ENVELOPE, pb("foxglove.SceneUpdate")),
        (topics::SCENE_PATH_PLANNED, pb("foxglove.SceneUpdate")),
        (topics::SCENE_PATH_EXECUTED, pb("foxglove.SceneUpdate")),
        (topics::SCENE_FORCES, pb("foxglove.SceneUpdate")),
        (topics::SCENE_CONTACTS, pb("foxglove.SceneUpdate")),
        (
            topics::PLANNER_ITERATIONS,
            ("apf_arm.PlannerIteration", "jsonschema", "json"),
        ),
        (topics::EVENTS, pb("foxglove.Log")),
    ])
}

fn field(m: &DynamicMessage, name: &str) -> Value {
    m.get_field_by_name(name)
        .unwrap_or_else(|| panic!("no field {name} in {}", m.descriptor().full_name()))
        .into_owned()
}

fn list(v: Value) -> Vec<Value> {
    match v {
        Value::List(l) => l,
        other => panic!("not a list: {other:?}"),
    }
}

fn msg(v: &Value) -> &DynamicMessage {
    v.as_message().expect("a message")
}

fn string(v: &Value) -> String {
    v.as_str().expect("a string").to_owned()
}

/// Everything read back from a file.
#[derive(Default)]
struct Decoded {
    counts: BTreeMap<String, usize>,
    protobuf: HashMap<String, Vec<(u64, DynamicMessage)>>,
    json: HashMap<String, Vec<(u64, serde_json::Value)>>,
}

/// Read every message; check schemas, encodings, decoding, validation and time order (and,
/// with `all_channels`, that every channel of the recorder is there).
fn decode_all(bytes: &[u8], all_channels: bool) -> Decoded {
    let summary = mcap::Summary::read(bytes)
        .unwrap()
        .expect("a summary section");
    let by_topic: BTreeMap<&str, _> = summary
        .channels
        .values()
        .map(|c| (c.topic.as_str(), c.clone()))
        .collect();
    let expected = expected_channels();
    for (topic, c) in &by_topic {
        let (schema, schema_enc, msg_enc) = expected
            .get(topic)
            .unwrap_or_else(|| panic!("unexpected channel {topic}"));
        let s = c.schema.as_ref().expect("a schema");
        assert_eq!(s.name, *schema, "{topic}");
        assert_eq!(s.encoding, *schema_enc, "{topic}");
        assert_eq!(c.message_encoding, *msg_enc, "{topic}");
    }
    if all_channels {
        for topic in expected.keys() {
            assert!(by_topic.contains_key(topic), "no channel {topic}");
        }
    }

    let mut descriptors: HashMap<String, MessageDescriptor> = HashMap::new();
    let mut validators: HashMap<String, jsonschema::Validator> = HashMap::new();
    let mut last: HashMap<String, u64> = HashMap::new();
    let mut out = Decoded::default();
    for m in mcap::MessageStream::new(bytes).unwrap() {
        let m = m.unwrap();
        let topic = m.channel.topic.clone();
        let schema = m.channel.schema.as_ref().unwrap();
        let prev = last.insert(topic.clone(), m.log_time).unwrap_or(0);
        assert!(m.log_time >= prev, "{topic}: time goes back");
        assert_eq!(m.publish_time, m.log_time);
        *out.counts.entry(topic.clone()).or_default() += 1;
        match schema.encoding.as_str() {
            "protobuf" => {
                let desc = descriptors.entry(topic.clone()).or_insert_with(|| {
                    let pool =
                        DescriptorPool::decode(schema.data.as_ref()).expect("a FileDescriptorSet");
                    pool.get_message_by_name(&schema.name)
                        .unwrap_or_else(|| panic!("{} not in its descriptor set", schema.name))
                });
                let dm = DynamicMessage::decode(desc.clone(), m.data.as_ref())
                    .unwrap_or_else(|e| panic!("{topic}: {e}"));
                out.protobuf
                    .entry(topic)
                    .or_default()
                    .push((m.log_time, dm));
            }
            "jsonschema" => {
                let v = validators.entry(topic.clone()).or_insert_with(|| {
                    let s: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
                    jsonschema::validator_for(&s).expect("a valid JSON schema")
                });
                let j: serde_json::Value = serde_json::from_slice(&m.data)
                    .unwrap_or_else(|e| panic!("{topic}: not JSON: {e}"));
                let errors: Vec<String> = v.iter_errors(&j).map(|e| e.to_string()).collect();
                assert!(errors.is_empty(), "{topic}: {errors:?} in {j}");
                out.json.entry(topic).or_default().push((m.log_time, j));
            }
            other => panic!("{topic}: unexpected schema encoding {other}"),
        }
    }
    out
}

#[test]
fn sphere_run_reads_back_with_schemas_metadata_and_attachments() {
    let run = sphere_run();
    let states = fake_execution(&run.outcome.path, 1.0, 200.0);
    let decimation = 4;
    let (bytes, _) = record_to_bytes(&run, &states, decimation);
    let d = decode_all(&bytes, true);
    let robot = &run.model.robot;
    let diags = run.outcome.diagnostics.as_ref().unwrap();

    // Message counts.
    let n_path = run.outcome.path.len();
    let half = states.len() / 2;
    let mut tf_exec = 0;
    let mut count = 0;
    for batch in [half, states.len() - half] {
        for i in 0..batch {
            if count % decimation == 0 || i + 1 == batch {
                tf_exec += 1;
            }
            count += 1;
        }
    }
    assert_eq!(d.counts[topics::ROBOT_DESCRIPTION], 1);
    assert_eq!(d.counts[topics::JOINT_STATES], states.len());
    assert_eq!(d.counts[topics::JOINT_STATES_PLANNED], n_path);
    assert_eq!(d.counts[topics::TF], n_path + tf_exec);
    assert_eq!(d.counts[topics::PLANNER_ITERATIONS], diags.len());
    assert_eq!(
        d.counts[topics::SCENE_FORCES],
        diags.len() + 1,
        "+ the clearing"
    );
    assert_eq!(d.counts[topics::SCENE_PATH_EXECUTED], 2, "one per batch");
    assert_eq!(d.counts[topics::SCENE_CONTACTS], 3);

    // /tf: world -> root, then every URDF joint's parent -> child.
    let expected: BTreeSet<(String, String)> =
        std::iter::once((WORLD_FRAME.to_string(), robot.links[0].name.clone()))
            .chain(
                robot
                    .links
                    .iter()
                    .skip(1)
                    .map(|l| (robot.links[l.parent.unwrap()].name.clone(), l.name.clone())),
            )
            .collect();
    let urdf = urdf_rs::read_from_string(&robot.urdf_xml).unwrap();
    let urdf_pairs: BTreeSet<(String, String)> = urdf
        .joints
        .iter()
        .map(|j| (j.parent.link.clone(), j.child.link.clone()))
        .collect();
    let urdf_links: BTreeSet<String> = urdf.links.iter().map(|l| l.name.clone()).collect();
    for (t, m) in &d.protobuf[topics::TF] {
        let pairs: BTreeSet<(String, String)> = list(field(m, "transforms"))
            .iter()
            .map(|tr| {
                let tr = msg(tr);
                let ts = msg(&field(tr, "timestamp")).clone();
                // google.protobuf.Timestamp on the wire.
                let ns = field(&ts, "seconds").as_i64().unwrap() as u64 * 1_000_000_000
                    + field(&ts, "nanos").as_i32().unwrap() as u64;
                assert_eq!(ns, *t, "transform stamped with the log time");
                (
                    string(&field(tr, "parent_frame_id")),
                    string(&field(tr, "child_frame_id")),
                )
            })
            .collect();
        assert_eq!(pairs, expected);
        let children: BTreeSet<String> = pairs.iter().map(|p| p.1.clone()).collect();
        assert_eq!(children, urdf_links, "child frames are the URDF links");
        assert!(urdf_pairs.is_subset(&pairs));
    }
    // The last executed /tf places tool0 where forward kinematics puts it.
    let (_, last_tf) = d.protobuf[topics::TF].last().unwrap();
    let tool = list(field(last_tf, "transforms"))
        .iter()
        .map(|t| msg(t).clone())
        .find(|t| string(&field(t, "child_frame_id")) == "tool0")
        .unwrap();
    assert_eq!(string(&field(&tool, "parent_frame_id")), "link6");

    // Joint states: names and values.
    let (t0, js) = &d.protobuf[topics::JOINT_STATES][0];
    let exec_offset = *t0;
    let joints = list(field(js, "joints"));
    assert_eq!(joints.len(), DOF);
    for (j, v) in joints.iter().enumerate() {
        let v = msg(v);
        assert_eq!(string(&field(v, "name")), robot.joints[j].name);
        let q = field(v, "position").as_f64().unwrap();
        assert!((q - states[0].1[j]).abs() < 1e-12);
    }
    let plan_end = d.protobuf[topics::JOINT_STATES_PLANNED].last().unwrap().0;
    assert!(exec_offset > plan_end, "execution after the plan");
    assert_eq!(
        plan_end,
        ((n_path - 1) as f64 * PLANNER_DT * 1e9).round() as u64
    );

    // Scene: robot shapes frame-locked to their links; obstacles and envelopes in world.
    let (_, robot_scene) = &d.protobuf[topics::SCENE_ROBOT][0];
    let ents = list(field(robot_scene, "entities"));
    assert_eq!(
        ents.len(),
        robot
            .links
            .iter()
            .filter(|l| !l.collision.is_empty())
            .count()
    );
    for e in &ents {
        let e = msg(e);
        let frame = string(&field(e, "frame_id"));
        assert!(urdf_links.contains(&frame));
        assert_eq!(field(e, "frame_locked").as_bool(), Some(true));
        let link = robot.links.iter().find(|l| l.name == frame).unwrap();
        assert_eq!(list(field(e, "cylinders")).len(), link.collision.len());
    }
    let (_, obstacles) = &d.protobuf[topics::SCENE_OBSTACLES][0];
    let ents = list(field(obstacles, "entities"));
    assert_eq!(ents.len(), 1);
    let sphere = msg(&list(field(msg(&ents[0]), "spheres"))[0]).clone();
    let size = msg(&field(&sphere, "size")).clone();
    assert!((field(&size, "x").as_f64().unwrap() - 0.150).abs() < 1e-9);
    let color = msg(&field(&sphere, "color")).clone();
    assert!(field(&color, "a").as_f64().unwrap() < 1.0, "translucent");
    let (_, env) = &d.protobuf[topics::SCENE_ENVELOPE][0];
    assert!(
        list(field(env, "entities")).len() >= 2,
        "envelope and arm points"
    );
    let (_, planned) = &d.protobuf[topics::SCENE_PATH_PLANNED][0];
    let line = msg(&list(field(msg(&list(field(planned, "entities"))[0]), "lines"))[0]).clone();
    assert_eq!(list(field(&line, "points")).len(), n_path);

    // Forces: one arrow per point with a non-zero force.
    let with_force = diags
        .iter()
        .position(|dg| dg.point_forces.iter().any(|f| f.iter().any(|x| *x != 0.0)))
        .expect("some repulsion on the sphere scenario");
    let (_, forces) = &d.protobuf[topics::SCENE_FORCES][with_force];
    let arrows = list(field(msg(&list(field(forces, "entities"))[0]), "arrows"));
    let nonzero = diags[with_force]
        .point_forces
        .iter()
        .filter(|f| f.iter().any(|x| *x != 0.0))
        .count();
    assert_eq!(arrows.len(), nonzero);

    // JSON: the URDF, and the iteration records.
    let (_, desc) = &d.json[topics::ROBOT_DESCRIPTION][0];
    assert_eq!(desc["data"].as_str().unwrap(), robot.urdf_xml);
    let iters = &d.json[topics::PLANNER_ITERATIONS];
    for ((t, j), dg) in iters.iter().zip(diags) {
        assert_eq!(j["iteration"], dg.iteration);
        assert_eq!(j["trial"], TRIAL);
        assert_eq!(j["u_att"].as_f64().unwrap(), dg.u_att);
        assert_eq!(j["lambda"].as_f64().unwrap(), dg.lambda);
        assert_eq!(*t, (dg.iteration as f64 * PLANNER_DT * 1e9).round() as u64);
        for key in [
            "u_rep",
            "f_att",
            "f_rep",
            "f_vir",
            "f_total",
            "goal_distance",
            "nearest_distance",
            "virtual_on",
        ] {
            assert!(!j[key].is_null(), "{key}");
        }
    }

    // Events: trial index, plan outcome, collisions (one per contact episode), caller's event.
    let events: Vec<(i32, String)> = d.protobuf[topics::EVENTS]
        .iter()
        .map(|(_, m)| {
            (
                field(m, "level").as_enum_number().unwrap(),
                string(&field(m, "message")),
            )
        })
        .collect();
    assert!(events.iter().all(|(_, m)| m.starts_with("[trial 3] ")));
    assert!(
        events
            .iter()
            .any(|(_, m)| m.contains("plan reached the goal"))
    );
    assert_eq!(
        events
            .iter()
            .filter(|(_, m)| m.contains("collision"))
            .count(),
        2
    );
    assert!(events.iter().any(|(_, m)| m.contains("execution reached")));
    let virtual_on = diags
        .windows(2)
        .filter(|w| !w[0].virtual_on && w[1].virtual_on)
        .count()
        + usize::from(diags[0].virtual_on);
    assert_eq!(
        events
            .iter()
            .filter(|(_, m)| m.contains("virtual obstacle on"))
            .count(),
        virtual_on
    );

    // Metadata and attachments.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let metas: Vec<_> = summary
        .metadata_indexes
        .iter()
        .map(|i| mcap::read::metadata(&bytes, i).unwrap())
        .collect();
    let meta = metas.iter().find(|m| m.name == METADATA_NAME).unwrap();
    assert_eq!(meta.metadata["seed"], SEED.to_string());
    assert_eq!(meta.metadata["trial"], TRIAL.to_string());
    assert_eq!(meta.metadata["scenario"], "sphere");
    assert_eq!(meta.metadata["scenario_hash"], run.scenario.hash);
    assert_eq!(meta.metadata["planner"], "improved-apf");
    assert_eq!(meta.metadata["crate_version"], env!("CARGO_PKG_VERSION"));
    let params: serde_json::Value = serde_json::from_str(&meta.metadata["planner_params"]).unwrap();
    assert_eq!(params, run.params);
    // where the execution (t = 0 of the records' times) starts on the recording's time axis
    let time = metas
        .iter()
        .find(|m| m.name == apf_arm::record::TIME_METADATA_NAME)
        .expect("the time-axes metadata");
    let exec_start_s: f64 = time.metadata["exec_start_s"].parse().unwrap();
    let first_exec_js = d.protobuf[topics::JOINT_STATES][0].0 as f64 * 1e-9;
    assert!(
        (exec_start_s - first_exec_js).abs() < 1e-6,
        "{exec_start_s} vs {first_exec_js}"
    );
    assert!(
        events
            .iter()
            .any(|(_, m)| m.contains("execution starts: t = 0"))
    );
    let atts: BTreeMap<String, (String, Vec<u8>)> = summary
        .attachment_indexes
        .iter()
        .map(|i| {
            let a = mcap::read::attachment(&bytes, i).unwrap();
            (a.name.clone(), (a.media_type.clone(), a.data.to_vec()))
        })
        .collect();
    assert_eq!(atts["rocr6.urdf"].1, robot.urdf_xml.as_bytes());
    assert_eq!(atts["sphere.toml"].1, run.scenario.text.as_bytes());

    // zstd chunks.
    assert!(!summary.chunk_indexes.is_empty());
    assert!(
        summary
            .chunk_indexes
            .iter()
            .all(|c| c.compression == "zstd")
    );
    let stats = summary.stats.unwrap();
    assert_eq!(
        stats.message_count as usize,
        d.counts.values().sum::<usize>()
    );
}

/// A path `name` in a fresh temporary directory, removed when the returned guard drops.
fn temp_path(name: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::Builder::new()
        .prefix("apf-arm-record-")
        .tempdir()
        .unwrap();
    let path = dir.path().join(name);
    (dir, path)
}

fn tmp_of(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".tmp");
    PathBuf::from(s)
}

#[test]
fn dropped_recorder_leaves_no_file_and_finish_renames() {
    let run = sphere_run();
    let (_dir, path) = temp_path("dropped.mcap");
    {
        let mut rec = Recorder::create(&path, RecorderOptions::default()).unwrap();
        rec.log_setup(
            &run.scenario,
            &run.model,
            "improved-apf",
            &run.params,
            0,
            None,
        )
        .unwrap();
        assert!(tmp_of(&path).exists(), "writes to <path>.tmp");
        assert!(!path.exists());
    }
    assert!(!path.exists(), "nothing under the final name");
    assert!(!tmp_of(&path).exists(), "temporary file removed");

    // A failed step (time going back), then drop: still nothing.
    {
        let mut rec = Recorder::create(&path, RecorderOptions::default()).unwrap();
        let q = run.scenario.start.q;
        let z = Joints::zeros();
        let err = rec
            .log_executed_states(&run.model, &[(0.2, q, z), (0.1, q, z)], 1)
            .unwrap_err();
        assert!(err.to_string().contains("back in time"), "{err}");
    }
    assert!(!path.exists() && !tmp_of(&path).exists());

    let (_dir, path) = temp_path("finished.mcap");
    let mut rec = Recorder::create(&path, RecorderOptions::default()).unwrap();
    let states = fake_execution(&run.outcome.path, 0.2, 100.0);
    record(&mut rec, &run, &states, 1);
    rec.finish().unwrap();
    assert!(path.exists() && !tmp_of(&path).exists());
    let bytes = std::fs::read(&path).unwrap();
    let d = decode_all(&bytes, true);
    assert_eq!(d.counts[topics::JOINT_STATES], states.len());
    std::fs::remove_file(&path).unwrap();

    // An unwritable destination is an output error naming the file.
    let bad = Path::new("/nonexistent-dir-apf-arm/run.mcap");
    let err = Recorder::create(bad, RecorderOptions::default()).unwrap_err();
    assert!(matches!(err, apf_arm::Error::Output { .. }), "{err:?}");
    assert!(
        err.to_string()
            .contains("/nonexistent-dir-apf-arm/run.mcap")
            && !err.to_string().contains(".tmp"),
        "{err}"
    );
}

#[test]
fn misuse_is_an_error() {
    let run = sphere_run();
    let mut rec = Recorder::in_memory(RecorderOptions::default());
    assert!(
        rec.log_event(EventTime::Iteration(3), EventLevel::Info, "x")
            .is_err(),
        "iteration times need a plan"
    );
    assert!(
        rec.log_event(EventTime::Execution(-1.0), EventLevel::Info, "x")
            .is_err()
    );
    assert!(
        rec.log_plan(&run.model, &run.outcome.path, None, 0.0)
            .is_err()
    );
    rec.log_plan(&run.model, &run.outcome.path, None, 0.01)
        .unwrap();
    assert!(
        rec.log_plan(&run.model, &run.outcome.path, None, 0.01)
            .is_err()
    );
    assert!(rec.log_executed_states(&run.model, &[], 0).is_err());
    let bytes = rec.finish_to_bytes().unwrap();
    assert!(mcap::Summary::read(&bytes).unwrap().is_some());
    let (_dir, path) = temp_path("not-memory.mcap");
    let rec = Recorder::create(&path, RecorderOptions::default()).unwrap();
    assert!(rec.finish_to_bytes().is_err());
    assert!(!path.exists() && !tmp_of(&path).exists());
}

/// A 3 s trial at a 1 kHz state rate: size (target < 5 MB) and writing time.
#[test]
fn three_second_trial_at_1khz_size_and_time() {
    let run = sphere_run();
    let states = fake_execution(&run.outcome.path, 3.0, 1000.0);
    assert_eq!(states.len(), 3000);
    for decimation in [1, 10] {
        let (bytes, elapsed) = record_to_bytes(&run, &states, decimation);
        let d = decode_all(&bytes, true);
        println!(
            "3 s at 1 kHz, /tf decimation {decimation}: {} bytes ({:.2} MB), {} messages, written in {:.1} ms",
            bytes.len(),
            bytes.len() as f64 / 1e6,
            d.counts.values().sum::<usize>(),
            elapsed.as_secs_f64() * 1e3
        );
        assert!(bytes.len() < 5_000_000, "{} bytes", bytes.len());
        // For manual checks with other readers: APF_ARM_MCAP_OUT=dir keeps the files.
        if let Some(dir) = std::env::var_os("APF_ARM_MCAP_OUT") {
            let p = Path::new(&dir).join(format!("sphere-3s-1khz-dec{decimation}.mcap"));
            std::fs::write(&p, &bytes).unwrap();
        }
    }
}

/// The shipped Foxglove layout names only topics the recorder writes, the world frame, the
/// URDF topic, fields of the iteration schema and the events topic.
#[test]
fn foxglove_layout_matches_the_recorder() {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/foxglove-layout.json"),
    )
    .unwrap();
    let layout: serde_json::Value = serde_json::from_str(&text).unwrap();
    let configs = layout["configById"].as_object().unwrap();
    let three_d = configs
        .iter()
        .find(|(k, _)| k.starts_with("3D!"))
        .map(|(_, v)| v)
        .expect("a 3D panel");
    assert_eq!(three_d["followTf"], WORLD_FRAME);
    for topic in three_d["topics"].as_object().unwrap().keys() {
        assert!(topics::ALL.contains(&topic.as_str()), "{topic}");
    }
    for t in topics::ALL.iter().filter(|t| t.starts_with("/scene/")) {
        assert_eq!(three_d["topics"][t]["visible"], true, "{t}");
    }
    let urdf = three_d["layers"]
        .as_object()
        .unwrap()
        .values()
        .find(|l| l["layerId"] == "foxglove.Urdf")
        .expect("a URDF layer");
    assert_eq!(urdf["sourceType"], "topic");
    assert_eq!(urdf["topic"], topics::ROBOT_DESCRIPTION);

    let schema: serde_json::Value =
        serde_json::from_str(apf_arm::record::schemas::PLANNER_ITERATION).unwrap();
    let plot = configs
        .iter()
        .find(|(k, _)| k.starts_with("Plot!"))
        .map(|(_, v)| v)
        .expect("a Plot panel");
    let fields: Vec<&str> = plot["paths"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let v = p["value"].as_str().unwrap();
            let f = v
                .strip_prefix(&format!("{}.", topics::PLANNER_ITERATIONS))
                .unwrap_or_else(|| panic!("{v}"));
            assert!(schema["properties"][f].is_object(), "{f} not in the schema");
            f
        })
        .collect();
    assert_eq!(fields, ["u_att", "u_rep", "nearest_distance", "lambda"]);
    let log = configs
        .iter()
        .find(|(k, _)| k.starts_with("RosOut!"))
        .map(|(_, v)| v)
        .expect("a Log panel");
    assert_eq!(log["topicToRender"], topics::EVENTS);
    // Every panel of the tree has a config.
    fn leaves(v: &serde_json::Value, out: &mut Vec<String>) {
        match v {
            serde_json::Value::String(s) => out.push(s.clone()),
            serde_json::Value::Object(o) => {
                leaves(&o["first"], out);
                leaves(&o["second"], out);
            }
            _ => panic!("bad layout node {v}"),
        }
    }
    let mut ids = Vec::new();
    leaves(&layout["layout"], &mut ids);
    assert_eq!(ids.len(), configs.len());
    assert!(ids.iter().all(|id| configs.contains_key(id)));
}

/// Virtual obstacle on/off transitions in the diagnostics become events (the sphere plan
/// never needs the virtual obstacle, so its diagnostics are edited), and so does a local
/// minimum outcome.
#[test]
fn virtual_obstacle_transitions_and_local_minimum_are_events() {
    let run = sphere_run();
    let mut diags = run.outcome.diagnostics.clone().unwrap();
    assert!(diags.len() > 12);
    for d in &mut diags[5..10] {
        d.virtual_on = true;
    }
    let last = diags.len() - 1;
    diags[last].virtual_on = true; // on until the plan ends
    let mut rec = Recorder::in_memory(RecorderOptions::default());
    rec.log_plan(&run.model, &run.outcome.path, Some(&diags), PLANNER_DT)
        .unwrap();
    rec.log_plan_outcome(PlanStatus::LocalMinimum, Some("stalled near the ball"))
        .unwrap();
    rec.log_event(EventTime::Iteration(7), EventLevel::Debug, "caller note")
        .unwrap();
    let bytes = rec.finish_to_bytes().unwrap();
    let d = decode_all(&bytes, false);
    let events: Vec<(u64, i32, String)> = d.protobuf[topics::EVENTS]
        .iter()
        .map(|(t, m)| {
            (
                *t,
                field(m, "level").as_enum_number().unwrap(),
                string(&field(m, "message")),
            )
        })
        .collect();
    let ns = |k: usize| (k as f64 * PLANNER_DT * 1e9).round() as u64;
    let texts: Vec<&str> = events.iter().map(|e| e.2.as_str()).collect();
    assert_eq!(
        texts,
        [
            "local minimum at iteration 5: virtual obstacle on",
            "caller note",
            "virtual obstacle off at iteration 10",
            &format!("local minimum at iteration {last}: virtual obstacle on"),
            "virtual obstacle off (plan ended)",
            "plan ended in a local minimum: stalled near the ball",
        ],
        "no trial prefix without a trial"
    );
    assert_eq!(events[0].0, ns(5));
    assert_eq!(events[1].0, ns(7));
    assert_eq!(events[2].0, ns(10));
    assert_eq!(events[0].1, 3, "warning");
    assert_eq!(events[5].1, 3, "warning");
    assert_eq!(events[1].1, 1, "debug");
    let iters = &d.json[topics::PLANNER_ITERATIONS];
    assert_eq!(iters[5].1["virtual_on"], true);
    assert_eq!(iters[4].1["virtual_on"], false);
    assert!(iters[0].1.get("trial").is_none());
}

#[test]
fn the_plan_comes_before_the_execution() {
    let run = sphere_run();
    let mut rec = Recorder::in_memory(RecorderOptions::default());
    rec.log_contacts(&contacts()).unwrap();
    let err = rec
        .log_plan(&run.model, &run.outcome.path, None, PLANNER_DT)
        .unwrap_err();
    assert!(err.to_string().contains("before"), "{err}");
    // Without a plan, execution time 0 is recording time 0.
    assert_eq!(rec.execution_offset_s(), 0.0);
    let bytes = rec.finish_to_bytes().unwrap();
    let d = decode_all(&bytes, false);
    assert_eq!(d.protobuf[topics::SCENE_CONTACTS][0].0, 1_000_000_000);
}

/// A mesh obstacle is drawn as an indexed triangle list in the world frame.
#[test]
fn mesh_obstacles_are_triangle_lists() {
    let scenario =
        Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/fixture.toml"))
            .unwrap();
    let model = PlanningModel::from_scenario(&scenario);
    let mut rec = Recorder::in_memory(RecorderOptions::default());
    rec.log_setup(
        &scenario,
        &model,
        "improved-apf",
        &serde_json::json!({}),
        0,
        None,
    )
    .unwrap();
    let bytes = rec.finish_to_bytes().unwrap();
    let d = decode_all(&bytes, false);
    let (_, update) = &d.protobuf[topics::SCENE_OBSTACLES][0];
    let mesh = scenario
        .obstacles
        .iter()
        .find_map(|o| match &o.shape {
            apf_arm::scene::ObstacleShape::Mesh { mesh, .. } => {
                Some((o.name.clone(), mesh.clone()))
            }
            _ => None,
        })
        .expect("fixture.toml has a mesh");
    let entity = list(field(update, "entities"))
        .iter()
        .map(|e| msg(e).clone())
        .find(|e| string(&field(e, "id")) == format!("obstacle/{}", mesh.0))
        .unwrap();
    assert_eq!(string(&field(&entity, "frame_id")), WORLD_FRAME);
    let tri = msg(&list(field(&entity, "triangles"))[0]).clone();
    assert_eq!(list(field(&tri, "points")).len(), mesh.1.vertices.len());
    assert_eq!(
        list(field(&tri, "indices")).len(),
        3 * mesh.1.triangles.len()
    );
}
