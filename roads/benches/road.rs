//! `tvapf road`'s work (import, fit, summary with the Frenet round-trip
//! check) and one global T_cf projection, on generated roads of 1, 10 and
//! 100 km: both must scale with the length, not its square.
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

fn projection(c: &mut Criterion) {
    let mut g = c.benchmark_group("to_frenet");
    for km in LENGTHS_KM {
        let xml = long_road::meander_xodr(km * 1000.0);
        let road = roads::load_road_str(&xml, "meander", None, ImportOptions::default())
            .expect("the meander loads");
        // Points spread along the whole road, 2 m left of Π.
        let points: Vec<[f64; 2]> = (0..64)
            .map(|k| {
                let s = road.length() * (k as f64 + 0.5) / 64.0;
                let p = road.path.to_cartesian(s, 2.0).expect("on the road");
                [p.x, p.y]
            })
            .collect();
        g.bench_with_input(
            BenchmarkId::from_parameter(format!("{km}km")),
            &points,
            |b, pts| {
                let mut k = 0;
                b.iter(|| {
                    k = (k + 1) % pts.len();
                    road.path.to_frenet(pts[k][0], pts[k][1]).expect("projects")
                })
            },
        );
    }
    g.finish();
}

criterion_group!(benches, road_command, projection);
criterion_main!(benches);
