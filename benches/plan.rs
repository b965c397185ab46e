//! The improved APF on the paper's sphere and beam scenarios (whole plans).

use apf_arm::planner::improved_apf::ImprovedApf;
use apf_arm::planner::{Planner, Problem};
use apf_arm::planning_model::PlanningModel;
use apf_arm::scenario::Scenario;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;

fn bench(c: &mut Criterion) {
    for name in ["sphere", "beam"] {
        let s = Scenario::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenarios/{name}.toml")),
        )
        .unwrap();
        let model = PlanningModel::from_scenario(&s);
        let planner = ImprovedApf::default();
        let problem = Problem {
            model: &model,
            start: s.start.q,
            goal: s.goal.q,
            seed: 0,
            diagnostics: false,
        };
        c.bench_function(&format!("improved_apf_{name}"), |b| {
            b.iter(|| planner.plan(black_box(&problem)))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
