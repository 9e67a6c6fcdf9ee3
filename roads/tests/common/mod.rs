//! Shared fixtures: the roads every property must hold on.
#![allow(dead_code)]

pub mod long_road;

use std::path::PathBuf;
use std::sync::OnceLock;

use roads::{ImportOptions, Road};

/// `../shared/data` beside the repository (override: TVAPF_SHARED_DATA).
pub fn shared_data() -> PathBuf {
    let dir = std::env::var_os("TVAPF_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"));
    assert!(
        dir.is_dir(),
        "shared test data not found at {}; set TVAPF_SHARED_DATA",
        dir.display()
    );
    dir
}

pub const ESMINI_FILES: [&str; 4] = [
    "curve_r100.xodr",
    "e6mini.xodr",
    "straight_500m.xodr",
    "two_plus_one.xodr",
];

pub fn esmini(name: &str) -> PathBuf {
    shared_data().join("opendrive/esmini").join(name)
}

pub fn shipped(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("data")
        .join(name)
}

/// Every road the Frenet guarantees are checked on: the built-ins, the
/// shipped OpenDRIVE files and every esmini file.
pub fn all_roads() -> &'static [Road] {
    static ROADS: OnceLock<Vec<Road>> = OnceLock::new();
    ROADS.get_or_init(|| {
        let mut roads = vec![Road::paper(), Road::paper_curved()];
        for f in ["paper_suburban.xodr", "paper_suburban_curved.xodr"] {
            roads.push(roads::load_road(&shipped(f), None, ImportOptions::default()).unwrap());
        }
        for f in ESMINI_FILES {
            roads.push(roads::load_road(&esmini(f), None, ImportOptions::default()).unwrap());
        }
        roads
    })
}
