//! The improved APF on the paper's sphere and beam scenarios (whole plans), in the paper's
//! planning model and in the spheres model side by side (issue: spheres within 3x of paper),
//! and one field evaluation of each (as the diagnostics and as a step evaluate it).

use apf_arm::planner::field::{FieldParams, FieldScratch, evaluate, evaluate_for_step};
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
            let problem = Problem::new(&model, s.start.q, s.goal.q);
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
            // the same as a descent's step evaluates it (the paper model's pointwise path)
            c.bench_function(&format!("field_step_evaluation_{label}"), |b| {
                b.iter(|| {
                    evaluate_for_step(
                        &model,
                        &params,
                        black_box(&s.start.q),
                        &s.goal.q,
                        &mut scratch,
                        0.1,
                    )
                })
            });
        }
    }
}

/// RRT-Connect's nearest-neighbour search on a 10,000-node tree: one query by the linear
/// scan (the search before the k-d tree) and by the index, and growing a tree to 10,000
/// nodes with a query before each insertion (an RRT run's pattern) both ways.
fn nearest(c: &mut Criterion) {
    use apf_arm::math::Joints;
    use apf_arm::planner::nearest::NearestIndex;
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut random = move || Joints::from_fn(|_, _| rng.random_range(-3.1..3.1));
    let states: Vec<Joints> = (0..10_000).map(|_| random()).collect();
    let queries: Vec<Joints> = (0..256).map(|_| random()).collect();
    let mut idx = NearestIndex::new();
    for q in &states {
        idx.push(q);
    }
    let mut g = c.benchmark_group("nearest");
    let mut k = 0;
    g.bench_function("query 10k, linear scan", |b| {
        b.iter(|| {
            k = (k + 1) % queries.len();
            black_box(idx.scan(&queries[k].into()))
        })
    });
    g.bench_function("query 10k, k-d tree", |b| {
        b.iter(|| {
            k = (k + 1) % queries.len();
            black_box(idx.nearest(&queries[k]))
        })
    });
    g.sample_size(10);
    g.bench_function("grow to 10k with a query each, linear scan", |b| {
        b.iter(|| {
            let mut pts: Vec<Joints> = Vec::with_capacity(states.len());
            let mut acc = 0usize;
            for q in &states {
                let mut best = (0, f64::INFINITY);
                for (i, p) in pts.iter().enumerate() {
                    let d = (p - q).norm_squared();
                    if d < best.1 {
                        best = (i, d);
                    }
                }
                acc ^= best.0;
                pts.push(*q);
            }
            black_box(acc)
        })
    });
    g.bench_function("grow to 10k with a query each, index", |b| {
        b.iter(|| {
            let mut idx = NearestIndex::new();
            let mut acc = 0usize;
            for q in &states {
                acc ^= idx.nearest(q);
                idx.push(q);
            }
            black_box(acc)
        })
    });
    g.finish();
}

criterion_group!(benches, bench, nearest);
criterion_main!(benches);
