//! The cost of logging a run to MCAP beside the cost of the run itself (issue: writing must
//! stay under 10% of a trial's time). Sphere scenario, physics execution at the default rate.

use apf_arm::planner::{self, Problem};
use apf_arm::planning_model::PlanningModel;
use apf_arm::record::run::{RunScene, log_run, write_run};
use apf_arm::run::{Judge, JudgedWorld, plan_execute_check};
use apf_arm::scenario::Scenario;
use criterion::{Criterion, criterion_group, criterion_main};
use std::path::Path;
use std::time::Duration;

fn bench(c: &mut Criterion) {
    let s = Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/sphere.toml"))
        .unwrap();
    let model = PlanningModel::from_scenario(&s);
    let planner = planner::from_scenario("improved-apf", &s).unwrap();
    let problem = |diagnostics| Problem {
        diagnostics,
        ..Problem::new(&model, s.start.q, s.goal.q)
    };
    let judge = Judge::new(&s, None).unwrap();
    let checker = judge.checker(&s.obstacles).unwrap();
    let world = JudgedWorld {
        judge: &judge,
        checker: &checker,
        obstacles: &s.obstacles,
    };
    let run = plan_execute_check(planner.as_ref(), &problem(true), Some(world));
    let executed = &run.executed().unwrap().execution;
    let file = std::env::temp_dir().join(format!("apf-arm-bench-{}.mcap", std::process::id()));
    let scene = RunScene {
        scenario: &s,
        model: &model,
        trial: None,
    };
    write_run(&file, scene, &run).unwrap();
    eprintln!(
        "sphere run: {} executed states over {:.2} s simulated, MCAP {} bytes",
        executed.states.len(),
        executed.duration_s,
        std::fs::metadata(&file).unwrap().len()
    );
    let mut g = c.benchmark_group("record");
    g.sample_size(20).measurement_time(Duration::from_secs(8));
    g.bench_function("trial_sphere_physics", |b| {
        b.iter(|| plan_execute_check(planner.as_ref(), &problem(false), Some(world)))
    });
    g.bench_function("mcap_sphere_run", |b| {
        b.iter(|| write_run(&file, scene, &run).unwrap())
    });
    for (name, compression) in [
        ("memory_zstd", apf_arm::record::Compression::Zstd),
        ("memory_lz4", apf_arm::record::Compression::Lz4),
        ("memory_none", apf_arm::record::Compression::None),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| {
                let opts = apf_arm::record::RecorderOptions {
                    compression,
                    ..Default::default()
                };
                let mut rec = apf_arm::record::Recorder::in_memory(opts);
                log_run(&mut rec, scene, &run).unwrap();
                rec.finish_to_bytes().unwrap().len()
            })
        });
    }
    g.finish();
    let _ = std::fs::remove_file(&file);
}

criterion_group!(benches, bench);
criterion_main!(benches);
