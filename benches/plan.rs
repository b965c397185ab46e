//! The improved APF on the paper's sphere and beam scenarios (whole plans), in the paper's
//! planning model and in the spheres model side by side (issue: spheres within 3x of paper),
//! and one field evaluation of each.

use apf_arm::planner::field::{FieldParams, FieldScratch, evaluate};
use apf_arm::planner::improved_apf::ImprovedApf;
use apf_arm::planner::{Planner, Problem};
use apf_arm::planning_model::{ModelKind, PlanningModel};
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
        // the same obstacles repelled from their true shapes (`envelope = "exact"`)
        let mut exact_list = s.obstacles.clone();
        for o in &mut exact_list {
            o.exact = true;
        }
        for (kind, exact) in [
            (ModelKind::Paper, false),
            (ModelKind::Spheres, false),
            (ModelKind::Spheres, true),
        ] {
            let list = if exact {
                &exact_list[..]
            } else {
                &s.obstacles[..]
            };
            let model = PlanningModel::of_kind(&s, list, kind);
            let planner = ImprovedApf::default();
            let problem = Problem {
                model: &model,
                start: s.start.q,
                goal: s.goal.q,
                seed: 0,
                diagnostics: false,
            };
            let label = match (kind, exact) {
                (ModelKind::Paper, _) => name.to_string(),
                (ModelKind::Spheres, false) => format!("{name}_spheres"),
                (ModelKind::Spheres, true) => format!("{name}_spheres_exact"),
            };
            let o = planner.plan(&problem);
            eprintln!(
                "{label}: {} in {} iterations, {} arm points, {} envelope spheres",
                o.status,
                o.stats.iterations,
                model.points.len(),
                model.spheres.len()
            );
            c.bench_function(&format!("improved_apf_{label}"), |b| {
                b.iter(|| planner.plan(black_box(&problem)))
            });
            // one field evaluation at the start
            let params = FieldParams::default();
            let mut scratch = FieldScratch::new(&model);
            c.bench_function(&format!("field_evaluation_{label}"), |b| {
                b.iter(|| {
                    evaluate(
                        &model,
                        &params,
                        black_box(&s.start.q),
                        &s.goal.q,
                        &mut scratch,
                        true,
                        0.1,
                    )
                })
            });
        }
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
