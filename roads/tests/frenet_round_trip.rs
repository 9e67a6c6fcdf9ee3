//! Remark 1 as a property: T_cf ∘ T_fc is the identity to 1e-6 m for every
//! s on Π and every |d| up to the road's paved half width, on every road.

mod common;

use proptest::prelude::*;

const TOL_M: f64 = 1e-6;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn global_round_trip(road_ix in 0usize..8, s_frac in 0.0f64..=1.0, d_frac in 0.0f64..=1.0) {
        let road = &common::all_roads()[road_ix];
        let s = road.length() * s_frac;
        let (lo, hi) = road.paved_extent(s);
        let d = lo + (hi - lo) * d_frac;
        let c = road.path.to_cartesian(s, d).unwrap();
        let f = road.path.to_frenet(c.x, c.y).unwrap();
        prop_assert!((f.s - s).abs() < TOL_M && (f.d - d).abs() < TOL_M,
            "{}: ({s}, {d}) came back as ({}, {})", road.source, f.s, f.d);
    }

    #[test]
    fn round_trip_from_a_guess(road_ix in 0usize..8, s_frac in 0.0f64..=1.0, d_frac in 0.0f64..=1.0,
                               guess_offset in -60.0f64..60.0) {
        let road = &common::all_roads()[road_ix];
        let s = road.length() * s_frac;
        let (lo, hi) = road.paved_extent(s);
        let d = lo + (hi - lo) * d_frac;
        let c = road.path.to_cartesian(s, d).unwrap();
        let f = road.path.to_frenet_near(c.x, c.y, s + guess_offset).unwrap();
        prop_assert!((f.s - s).abs() < TOL_M && (f.d - d).abs() < TOL_M,
            "{}: ({s}, {d}) from guess {} came back as ({}, {})", road.source, s + guess_offset, f.s, f.d);
    }

    #[test]
    fn heading_is_the_derivative_of_position(road_ix in 0usize..8, s_frac in 0.01f64..0.99) {
        let road = &common::all_roads()[road_ix];
        let s = road.length() * s_frac;
        let h = 1e-3;
        let (a, b) = (road.path.sample(s - h), road.path.sample(s + h));
        let q = road.path.sample(s);
        let (dx, dy) = ((b.x - a.x) / (2.0 * h), (b.y - a.y) / (2.0 * h));
        prop_assert!((dx.hypot(dy) - 1.0).abs() < 1e-6, "not unit speed at {s}");
        prop_assert!(roads::wrap_angle(dy.atan2(dx) - q.heading).abs() < 1e-6);
    }
}

#[test]
fn grid_round_trip_on_every_road() {
    for road in common::all_roads() {
        let r = road.frenet_round_trip(2.0, 9);
        assert_eq!(r.failures, 0, "{}: {r:?}", road.source);
        assert!(r.max_error_m < TOL_M, "{}: {r:?}", road.source);
    }
}
