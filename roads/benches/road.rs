//! `tvapf road`'s work (import, fit, summary with the Frenet round-trip
//! check), one global T_cf projection, and the local queries of every
//! physics step and planner instance, on generated roads of 1, 10 and
//! 100 km: they must scale with the length, not its square.
//!
//! `cargo bench -p roads --bench road`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use roads::{ImportOptions, RoadSummary};

#[path = "../tests/common/long_road.rs"]
mod long_road;

const LENGTHS_KM: [f64; 3] = [1.0, 10.0, 100.0];

fn road_command(c: &mut Criterion) {
    let mut g = c.benchmark_group("road_summary");
    g.sample_size(10);
    for km in LENGTHS_KM {
        let xml = long_road::meander_xodr(km * 1000.0);
        g.bench_with_input(
            BenchmarkId::from_parameter(format!("{km}km")),
            &xml,
            |b, xml| {
                b.iter(|| {
                    let road = roads::load_road_str(xml, "meander", None, ImportOptions::default())
                        .expect("the meander loads");
                    let summary = RoadSummary::of(&road);
                    assert_eq!(summary.frenet_round_trip.failures, 0);
                    summary
                })
            },
        );
    }
    g.finish();
}

/// A meander of `km` with 64 points spread along it, 2 m left of Π, and
/// the arc lengths they were placed at.
struct Meander {
    km: f64,
    road: roads::Road,
    points: Vec<(f64, [f64; 2])>,
}

fn meanders() -> Vec<Meander> {
    LENGTHS_KM
        .iter()
        .map(|&km| {
            let xml = long_road::meander_xodr(km * 1000.0);
            let road = roads::load_road_str(&xml, "meander", None, ImportOptions::default())
                .expect("the meander loads");
            let points = (0..64)
                .map(|k| {
                    let s = road.length() * (k as f64 + 0.5) / 64.0;
                    let p = road.path.to_cartesian(s, 2.0).expect("on the road");
                    (s, [p.x, p.y])
                })
                .collect();
            Meander { km, road, points }
        })
        .collect()
}

/// One query per meander, cycling through its points.
fn bench_points<R>(
    c: &mut Criterion,
    group: &str,
    meanders: &[Meander],
    query: impl Fn(&roads::Road, f64, [f64; 2]) -> R,
) {
    let mut g = c.benchmark_group(group);
    for Meander { km, road, points } in meanders {
        g.bench_with_input(
            BenchmarkId::from_parameter(format!("{km}km")),
            points,
            |b, pts| {
                let mut k = 0;
                b.iter(|| {
                    k = (k + 1) % pts.len();
                    query(road, pts[k].0, pts[k].1)
                })
            },
        );
    }
    g.finish();
}

/// The global T_cf, and the queries of a vehicle's every physics step:
/// T_cf from last step's arc length, and Π's geometry at an arc length
/// (T_fc, the planner's road data).
fn projection(c: &mut Criterion) {
    let meanders = meanders();
    bench_points(c, "to_frenet", &meanders, |road, _, [x, y]| {
        road.path.to_frenet(x, y).expect("projects")
    });
    bench_points(c, "to_frenet_near", &meanders, |road, s, [x, y]| {
        road.path.to_frenet_near(x, y, s - 0.3).expect("projects")
    });
    bench_points(c, "sample", &meanders, |road, s, _| road.path.sample(s));
}

criterion_group!(benches, road_command, projection);
criterion_main!(benches);
