//! LTP timing over the paper's scenario instances (release build):
//! `cargo bench -p planner`. Criterion times whole instances (all
//! hypotheses) and single SQP solves; a closing table gives the median and
//! maximum of each over repeated runs.

use std::path::PathBuf;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use planner::instance::{Instance, Loaded};
use planner::ltp::{hypotheses, qp::QpModel, sqp, Ltp};

/// Timed runs per instance in the closing table.
const SAMPLES: usize = 41;

const INSTANCES: [&str; 4] = [
    "paper_free_road.json",
    "paper_lead_only.json",
    "paper_lead_and_oncoming.json",
    "paper_mid_overtake.json",
];

fn load(name: &str) -> Loaded {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/instances")
        .join(name);
    Instance::load(&path).unwrap()
}

/// One whole instance, with a fresh planner (no previous plan).
fn instance(l: &Loaded) -> f64 {
    let mut ltp = Ltp::new(l.config.clone()).unwrap();
    let t = Instant::now();
    let plan = ltp.plan(&l.road, &l.ego, &l.actors, l.time_s).unwrap();
    std::hint::black_box(&plan);
    t.elapsed().as_secs_f64()
}

/// One SQP solve: the keep-lane hypothesis, QP model already built.
fn single_solve(l: &Loaded, ltp: &Ltp, qp: &mut QpModel) -> f64 {
    let pb = ltp.problem(&l.road, &l.ego, &l.actors).unwrap();
    let (_, guess) = hypotheses::initial_guesses(&pb, None).swap_remove(0);
    let t = Instant::now();
    let r = sqp::solve(&pb, guess, qp);
    std::hint::black_box(&r);
    t.elapsed().as_secs_f64()
}

fn bench(c: &mut Criterion) {
    let loaded: Vec<(&str, Loaded)> = INSTANCES.iter().map(|n| (*n, load(n))).collect();
    let mut group = c.benchmark_group("ltp");
    group.sample_size(20);
    for (name, l) in &loaded {
        group.bench_function(format!("instance {name}"), |b| b.iter(|| instance(l)));
        let ltp = Ltp::new(l.config.clone()).unwrap();
        let mut qp = QpModel::for_problem(&ltp.problem(&l.road, &l.ego, &l.actors).unwrap());
        group.bench_function(format!("single solve {name}"), |b| {
            b.iter(|| single_solve(l, &ltp, &mut qp))
        });
    }
    group.finish();

    println!(
        "\n{:<32} {:>12} {:>10} {:>14} {:>12}",
        "instance", "inst median", "inst max", "solve median", "solve max"
    );
    let (mut all_inst, mut all_solve) = (Vec::new(), Vec::new());
    for (name, l) in &loaded {
        let ltp = Ltp::new(l.config.clone()).unwrap();
        let mut qp = QpModel::for_problem(&ltp.problem(&l.road, &l.ego, &l.actors).unwrap());
        // A few untimed runs first, so the table does not time the caches
        // criterion's previous benchmark left cold.
        for _ in 0..5 {
            instance(l);
            single_solve(l, &ltp, &mut qp);
        }
        let mut inst: Vec<f64> = (0..SAMPLES).map(|_| instance(l) * 1e3).collect();
        let mut solve: Vec<f64> = (0..SAMPLES)
            .map(|_| single_solve(l, &ltp, &mut qp) * 1e3)
            .collect();
        all_inst.extend(&inst);
        all_solve.extend(&solve);
        inst.sort_by(f64::total_cmp);
        solve.sort_by(f64::total_cmp);
        println!(
            "{name:<32} {:>9.2} ms {:>7.2} ms {:>11.2} ms {:>9.2} ms",
            inst[SAMPLES / 2],
            inst[SAMPLES - 1],
            solve[SAMPLES / 2],
            solve[SAMPLES - 1]
        );
    }
    all_inst.sort_by(f64::total_cmp);
    all_solve.sort_by(f64::total_cmp);
    let med = |v: &[f64]| v[v.len() / 2];
    println!(
        "{:<32} {:>9.2} ms {:>7.2} ms {:>11.2} ms {:>9.2} ms",
        "all",
        med(&all_inst),
        all_inst[all_inst.len() - 1],
        med(&all_solve),
        all_solve[all_solve.len() - 1]
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
