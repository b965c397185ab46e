//! The improved APF's iteration loop allocates nothing: the number of heap allocations of a
//! plan does not grow with its iteration count (a counting global allocator, counting only on
//! the test's own thread).

use apf_arm::planner::improved_apf::ImprovedApf;
use apf_arm::planner::{Planner, Problem};
use apf_arm::planning_model::PlanningModel;
use apf_arm::scenario::Scenario;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;

struct Counting;

thread_local! {
    static ON: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if ON.with(Cell::get) {
            COUNT.with(|c| c.set(c.get() + 1));
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if ON.with(Cell::get) {
            COUNT.with(|c| c.set(c.get() + 1));
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static A: Counting = Counting;

fn allocations_of_plan(file: &str) -> (usize, usize) {
    let s = Scenario::load(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(file),
    )
    .unwrap();
    let model = PlanningModel::from_scenario(&s);
    let planner = ImprovedApf::default();
    let problem = Problem::new(&model, s.start.q, s.goal.q);
    COUNT.with(|c| c.set(0));
    ON.with(|o| o.set(true));
    let o = planner.plan(&problem);
    ON.with(|o| o.set(false));
    (COUNT.with(Cell::get), o.stats.iterations)
}

#[test]
fn allocations_do_not_grow_with_iterations() {
    let (a_sphere, it_sphere) = allocations_of_plan("sphere.toml");
    let (a_beam, it_beam) = allocations_of_plan("beam.toml");
    assert!(
        it_beam > 2 * it_sphere,
        "need two plans of different length: {it_sphere} vs {it_beam}"
    );
    // Set-up only: scratch buffers and the path's one reservation.
    assert_eq!(
        a_sphere, a_beam,
        "allocations: {a_sphere} for {it_sphere} iterations, {a_beam} for {it_beam}"
    );
    assert!(a_sphere <= 8, "{a_sphere} allocations in set-up");
}

/// Allocations of one plan of `planner` on sphere.toml (counted on this thread only).
fn allocations_of(planner: &dyn Planner) -> (usize, usize) {
    let s = Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/sphere.toml"))
        .unwrap();
    let model = PlanningModel::from_scenario(&s);
    let problem = Problem::new(&model, s.start.q, s.goal.q);
    COUNT.with(|c| c.set(0));
    ON.with(|o| o.set(true));
    let o = planner.plan(&problem);
    ON.with(|o| o.set(false));
    (COUNT.with(Cell::get), o.stats.iterations)
}

/// The APF baselines' cycles allocate nothing either: capping a plan at 5 or at 20 cycles
/// costs the same allocations.
#[test]
fn apf_baselines_allocate_nothing_per_cycle() {
    use apf_arm::planner::cartesian_apf::{CartesianApf, CartesianApfParams};
    use apf_arm::planner::improved_apf::DescentParams;
    use apf_arm::planner::numerical_apf::{NumericalApf, NumericalApfParams};
    use apf_arm::planner::sampling_apf::{SamplingApf, SamplingApfParams};
    let build = |cap: usize| -> Vec<Box<dyn Planner>> {
        vec![
            Box::new(SamplingApf {
                params: SamplingApfParams {
                    max_iterations: cap,
                    ..Default::default()
                },
            }),
            Box::new(NumericalApf {
                params: NumericalApfParams {
                    descent: DescentParams {
                        max_iterations: cap,
                        ..Default::default()
                    },
                    ..Default::default()
                },
            }),
            Box::new(CartesianApf {
                params: CartesianApfParams {
                    max_iterations: cap,
                    ..Default::default()
                },
            }),
        ]
    };
    for (short, long) in build(5).iter().zip(build(20).iter()) {
        let (a_short, it_short) = allocations_of(short.as_ref());
        let (a_long, it_long) = allocations_of(long.as_ref());
        assert_eq!((it_short, it_long), (5, 20), "{}", short.name());
        assert_eq!(
            a_short,
            a_long,
            "{}: {a_short} allocations for 5 cycles, {a_long} for 20",
            short.name()
        );
    }
}
