//! LTP timing over the paper's scenario instances (release build):
//! `cargo bench -p planner`. Criterion times whole instances (all
//! hypotheses) and single SQP solves; a closing table gives the median and
//! maximum of each over repeated runs, with the Riccati QP solver and with
//! Clarabel alone, and their ratio.

use std::path::PathBuf;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use planner::config::PlannerConfig;
use planner::instance::{Instance, Loaded};
use planner::ltp::qp::{QpModel, QpSolver};
use planner::ltp::{hypotheses, sqp, Ltp};

/// Timed runs per instance in the closing table.
const SAMPLES: usize = 41;

const INSTANCES: [&str; 6] = [
    "paper_free_road.json",
    "paper_lead_only.json",
    "paper_lead_and_oncoming.json",
    // The same with an oncoming phantom filling the lane beyond O1.
    "paper_phantom.json",
    "paper_mid_overtake.json",
    // No hypothesis is feasible (the lead alongside, an oncoming car 50 m
    // ahead): every fallback candidate is built and checked.
    "paper_fallback.json",
];

/// Instances of a shipped scenario's closed loop, exported by `tvapf run
/// scenarios/slow_lead.toml --instances` and replayed cold: behind the
/// 3 m/s lead with the oncoming phantom 400 m out, its slowest (at 20 and
/// 30 s both overtakes end infeasible, at 40 s they are found).
const EXPORTED: [&str; 3] = [
    "slow_lead_t20.json",
    "slow_lead_t30.json",
    "slow_lead_t40.json",
];

fn load(name: &str) -> Loaded {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/instances")
        .join(name);
    Instance::load(&path).unwrap()
}

/// One whole instance, with a fresh planner (no previous plan).
fn instance(l: &Loaded, config: &PlannerConfig) -> f64 {
    let mut ltp = Ltp::new(config.clone()).unwrap();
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
    let loaded: Vec<(&'static str, Loaded)> = INSTANCES.iter().map(|n| (*n, load(n))).collect();
    let mut group = c.benchmark_group("ltp");
    group.sample_size(20);
    for (name, l) in &loaded {
        group.bench_function(format!("instance {name}"), |b| {
            b.iter(|| instance(l, &l.config))
        });
        let ltp = Ltp::new(l.config.clone()).unwrap();
        let mut qp = QpModel::for_problem(&ltp.problem(&l.road, &l.ego, &l.actors).unwrap());
        group.bench_function(format!("single solve {name}"), |b| {
            b.iter(|| single_solve(l, &ltp, &mut qp))
        });
    }
    group.finish();

    // The closing table, with the Riccati QP solver and, in the same run
    // (so the ratio holds on a noisy machine), Clarabel alone.
    let riccati = Timings::of(&loaded, QpSolver::Riccati);
    let clarabel = Timings::of(&loaded, QpSolver::Clarabel);
    println!("\nqp_solver = riccati (the default)");
    riccati.print();
    println!("\nqp_solver = clarabel");
    clarabel.print();
    let ratio = |a: f64, b: f64| a / b;
    let (r, c) = (riccati.all(), clarabel.all());
    println!(
        "\nriccati / clarabel (all): instance median {:.2}, max {:.2}; solve median {:.2}, max {:.2}",
        ratio(r[0], c[0]),
        ratio(r[1], c[1]),
        ratio(r[2], c[2]),
        ratio(r[3], c[3])
    );
    let exported: Vec<(&'static str, Loaded)> = EXPORTED.iter().map(|n| (*n, load(n))).collect();
    println!("\ncold instances of a shipped scenario's run (riccati)");
    Timings::of(&exported, QpSolver::Riccati).print();
    let cases = planner::oracle_cases::generate(COLD_SEED, COLD_CASES);
    let config = PlannerConfig::default();
    cold_instances("the first 60 cases of the oracle test", &cases, &config);
    // Behind a lead with a phantom where a 100–300 m view ends: the
    // adversarial sweep's situation, with the closed-gate skip (the
    // default) and, in the same run, without it.
    let phantom: Vec<_> = cases
        .iter()
        .enumerate()
        .filter_map(|(k, c)| planner::oracle_cases::with_phantom(c, 100.0 + 25.0 * (k % 9) as f64))
        .collect();
    cold_instances(
        "the same with a phantom (those with a lead)",
        &phantom,
        &config,
    );
    let solve_all = PlannerConfig {
        skip_closed_passes: false,
        ..config
    };
    cold_instances("the same, skip_closed_passes = false", &phantom, &solve_all);
}

/// Cases of the oracle test (`planner::oracle_cases`, its seed) timed cold.
const COLD_CASES: usize = 60;
const COLD_SEED: u64 = 17;

/// The fast planner on `cases`, each from a fresh planner (no previous
/// plan to warm it): the median of 5 runs per case, then the median and
/// max over the cases, per family and overall.
fn cold_instances(
    title: &str,
    cases: &[planner::oracle_cases::OracleCase],
    config: &PlannerConfig,
) {
    let road = roads::Road::paper();
    let mut rows: Vec<(String, f64)> = cases
        .iter()
        .map(|case| {
            let ego = case.ego_input();
            let mut runs: Vec<f64> = (0..5)
                .map(|_| {
                    let mut ltp = Ltp::new(config.clone()).unwrap();
                    let t = Instant::now();
                    std::hint::black_box(ltp.plan(&road, &ego, &case.actors, 0.0).unwrap());
                    t.elapsed().as_secs_f64() * 1e3
                })
                .collect();
            runs.sort_by(f64::total_cmp);
            (case.name.clone(), runs[2])
        })
        .collect();
    rows.sort_by(|a, b| a.1.total_cmp(&b.1));
    println!("\ncold instances: {title} (seed {COLD_SEED})");
    println!("{:<32} {:>12} {:>10}", "family", "inst median", "inst max");
    let mut families: Vec<&str> = rows
        .iter()
        .map(|(n, _)| n.split('/').next().unwrap_or(n))
        .collect();
    families.sort();
    families.dedup();
    let line = |name: &str, t: Vec<f64>| {
        println!(
            "{name:<32} {:>9.2} ms {:>7.2} ms",
            t[t.len() / 2],
            t[t.len() - 1]
        )
    };
    for f in families {
        let t = rows
            .iter()
            .filter(|(n, _)| n.starts_with(&format!("{f}/")))
            .map(|r| r.1)
            .collect();
        line(f, t);
    }
    line("all", rows.iter().map(|r| r.1).collect());
    let slowest: Vec<String> = rows
        .iter()
        .rev()
        .take(3)
        .map(|(n, t)| format!("{n} {t:.1} ms"))
        .collect();
    println!("slowest: {}", slowest.join(", "));
}

/// Per instance: the instance and single-solve times [ms].
struct Timings {
    rows: Vec<(&'static str, Vec<f64>, Vec<f64>)>,
}

impl Timings {
    fn of(loaded: &[(&'static str, Loaded)], solver: QpSolver) -> Self {
        let rows = loaded
            .iter()
            .map(|(name, l)| {
                let mut config = l.config.clone();
                config.qp_solver = solver;
                let ltp = Ltp::new(config.clone()).unwrap();
                let pb = ltp.problem(&l.road, &l.ego, &l.actors).unwrap();
                let mut qp = QpModel::for_problem(&pb);
                // A few untimed runs first, so the table does not time the
                // caches criterion's previous benchmark left cold.
                for _ in 0..5 {
                    instance(l, &config);
                    single_solve(l, &ltp, &mut qp);
                }
                let inst = (0..SAMPLES).map(|_| instance(l, &config) * 1e3).collect();
                let solve = (0..SAMPLES)
                    .map(|_| single_solve(l, &ltp, &mut qp) * 1e3)
                    .collect();
                (*name, inst, solve)
            })
            .collect();
        Self { rows }
    }

    /// Median and max of the instance times, then of the solve times.
    fn stats(inst: &[f64], solve: &[f64]) -> [f64; 4] {
        let mut inst = inst.to_vec();
        let mut solve = solve.to_vec();
        inst.sort_by(f64::total_cmp);
        solve.sort_by(f64::total_cmp);
        let med = |v: &[f64]| v[v.len() / 2];
        [
            med(&inst),
            inst[inst.len() - 1],
            med(&solve),
            solve[solve.len() - 1],
        ]
    }

    /// Over every instance.
    fn all(&self) -> [f64; 4] {
        let inst: Vec<f64> = self.rows.iter().flat_map(|r| r.1.iter().copied()).collect();
        let solve: Vec<f64> = self.rows.iter().flat_map(|r| r.2.iter().copied()).collect();
        Self::stats(&inst, &solve)
    }

    fn print(&self) {
        println!(
            "{:<32} {:>12} {:>10} {:>14} {:>12}",
            "instance", "inst median", "inst max", "solve median", "solve max"
        );
        let line = |name: &str, v: [f64; 4]| {
            println!(
                "{name:<32} {:>9.2} ms {:>7.2} ms {:>11.2} ms {:>9.2} ms",
                v[0], v[1], v[2], v[3]
            )
        };
        for (name, inst, solve) in &self.rows {
            line(name, Self::stats(inst, solve));
        }
        line("all", self.all());
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
