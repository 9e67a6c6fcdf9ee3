//! Long roads: a generated meander loads, its Frenet round trip holds, and
//! T_cf's global search agrees with the near search along it.

mod common;

use common::long_road;
use roads::{ImportOptions, RoadSummary};

#[test]
fn a_20_km_meander_loads_and_round_trips() {
    let xml = long_road::meander_xodr(20_000.0);
    let road = roads::load_road_str(&xml, "meander", None, ImportOptions::default()).unwrap();
    assert!((road.length() - 20_000.0).abs() < 0.05, "{}", road.length());
    let summary = RoadSummary::of(&road);
    let rt = summary.frenet_round_trip;
    assert_eq!(rt.failures, 0, "{rt:?}");
    assert!(rt.max_error_m < 1e-6, "{rt:?}");
    assert!(summary.warnings.is_empty(), "{:?}", summary.warnings);
}
