//! One NMPC solve (release build): `cargo bench -p planner --bench nmpc`.
//! Tracks an LTP overtaking plan on the kinematic model and times every
//! control step; criterion times a step, a closing line gives the median
//! and maximum over a whole 30 s run.

use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Vector2, Vector5};
use planner::ltp::{EgoInput, Ltp};
use planner::nmpc::{Nmpc, NmpcConfig};
use planner::reachable::Direction;
use planner::resample::ReferenceTrack;
use planner::tvapf::Actor;
use planner::PlannerConfig;
use roads::Road;
use vehicles::models::{ContinuousModel, KinematicSingleTrack};
use vehicles::KinematicLimits;

const L: f64 = 2.7;

fn setup() -> (Road, ReferenceTrack) {
    let road = Road::paper();
    let lead = Actor::new("L1", 160.0, -2.0, 3.0, Direction::Same);
    let mut ltp = Ltp::new(PlannerConfig::default()).unwrap();
    let ego = EgoInput::new([100.0, -2.0, 0.0, 12.0]);
    let plan = ltp.plan(&road, &ego, &[lead], 0.0).unwrap();
    let mut track = ReferenceTrack::new(-4.0);
    track.push(plan);
    (road, track)
}

/// A closed-loop run; returns the time of every NMPC step [s], its
/// interior-point iterations, and how many QPs went to Clarabel.
fn run(road: &Road, track: &ReferenceTrack, clarabel_only: bool) -> (Vec<f64>, Vec<u32>, u64) {
    let config = NmpcConfig::default();
    let mut nmpc = Nmpc::new(config.clone(), L, KinematicLimits::paper());
    if clarabel_only {
        nmpc = nmpc.clarabel_only();
    }
    let model = KinematicSingleTrack { wheelbase_m: L };
    let mut chi = track.sample(road, L, 0.0).unwrap().chi;
    let mut u_prev = [0.0, 0.0];
    let mut times = Vec::new();
    let mut iterations = Vec::new();
    for k in 0..150 {
        let t = k as f64 * config.dt_s;
        let refs = track
            .horizon(road, L, t, config.dt_s, config.steps + 1)
            .unwrap();
        let start = Instant::now();
        let out = nmpc.step(chi, &refs, u_prev);
        times.push(start.elapsed().as_secs_f64());
        iterations.push(out.qp_iterations);
        let nx = model.step(&Vector5::from(chi), &Vector2::from(out.input), config.dt_s);
        chi = [nx[0], nx[1], nx[2], nx[3], nx[4]];
        u_prev = out.input;
    }
    (times, iterations, nmpc.qps_handed_to_clarabel())
}

fn bench(c: &mut Criterion) {
    let (road, track) = setup();
    c.bench_function("nmpc closed-loop run of 150 steps", |b| {
        b.iter(|| run(&road, &track, false))
    });
    // The dense method and Clarabel alone, alternating run by run so that
    // the machine's drift falls on both.
    let mut stats = [Stats::default(), Stats::default()];
    for _ in 0..20 {
        for (k, clarabel_only) in [false, true].into_iter().enumerate() {
            let (t, i, h) = run(&road, &track, clarabel_only);
            stats[k].ms.extend(t.iter().map(|t| t * 1e3));
            stats[k].iterations.extend(i);
            stats[k].handed_over += h;
        }
    }
    let medians: Vec<f64> = stats
        .iter_mut()
        .zip(["dense (shipped)", "Clarabel alone"])
        .map(|(s, name)| s.print(name))
        .collect();
    println!(
        "nmpc step median, dense / Clarabel: {:.2}",
        medians[0] / medians[1]
    );
}

#[derive(Default)]
struct Stats {
    ms: Vec<f64>,
    iterations: Vec<u32>,
    handed_over: u64,
}

impl Stats {
    /// Prints the figures; returns the median [ms].
    fn print(&mut self, name: &str) -> f64 {
        self.ms.sort_by(f64::total_cmp);
        self.iterations.sort();
        let (n, ms, its) = (self.ms.len(), &self.ms, &self.iterations);
        println!(
            "nmpc step, {name}, {n} steps: median {:.3} ms, p99 {:.3} ms, max {:.3} ms; interior-point iterations median {}, max {}; QPs handed to Clarabel {}",
            ms[n / 2],
            ms[n * 99 / 100],
            ms[n - 1],
            its[n / 2],
            its[n - 1],
            self.handed_over,
        );
        ms[n / 2]
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
