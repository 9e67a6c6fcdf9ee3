//! Every LTP instance of a closed-loop run as a `tvapf plan` file
//! (`tvapf run --instances`): the road, the ego's state and last input,
//! the actors as the planner posed them (committed bands and phantoms
//! included) and the whole planner configuration. Replayed, an instance is
//! solved cold: the closed loop's previous plan, the one hypothesis that
//! is not rebuilt from the instance, is not part of it. That is the
//! instance a planner meets after a restart, and the one the time budget
//! of issue 17 has to hold for.
//!
//! The files are kept in memory during the run and written when it ends,
//! into `DIR/instances.part/` renamed to `DIR/instances/`, so a folder of
//! instances is always one whole run's.

use std::path::{Path, PathBuf};

use planner::instance::{EgoSpec, Instance, RoadRef};

use crate::error::{Error, Result};
use crate::observer::{InstanceFrame, Observer};
use crate::run_dir::remove_dir_if_present;
use crate::scenario::Scenario;

/// The folder name in a run's directory.
pub const INSTANCES_DIR: &str = "instances";

/// Collects the instances of one run.
#[derive(Debug, Default)]
pub struct InstanceExport {
    road: Option<RoadRef>,
    ego_urdf: Option<PathBuf>,
    /// (file name, JSON text) in time order.
    files: Vec<(String, String)>,
}

impl InstanceExport {
    pub fn new() -> Self {
        Self::default()
    }

    /// The instance a frame shows, as a `tvapf plan` file.
    pub fn instance(&self, frame: &InstanceFrame<'_>) -> Option<Instance> {
        let pb = frame.problem;
        let [s, d, psi, v] = frame.ego;
        let config = match serde_json::to_value(pb.config) {
            Ok(serde_json::Value::Object(map)) => map,
            _ => return None,
        };
        Some(Instance {
            road: self.road.clone()?,
            time_s: frame.t_s,
            ego: EgoSpec {
                s,
                d,
                psi,
                v,
                last_input: pb.u_prev,
                urdf: self.ego_urdf.clone(),
            },
            actors: pb.actors.clone(),
            config,
        })
    }

    /// Writes the collected instances into `dir/instances/`, replacing
    /// the folder of a previous run; returns the folder.
    pub fn write(&self, dir: &Path) -> Result<PathBuf> {
        let target = dir.join(INSTANCES_DIR);
        let part = crate::run_dir::part_path(&target);
        let io = |p: &Path| {
            let p = p.to_path_buf();
            move |e| Error::io(&p, e)
        };
        remove_dir_if_present(&part)?;
        std::fs::create_dir_all(&part).map_err(io(&part))?;
        for (name, text) in &self.files {
            let path = part.join(name);
            std::fs::write(&path, text).map_err(io(&path))?;
        }
        remove_dir_if_present(&target)?;
        std::fs::rename(&part, &target).map_err(io(&target))?;
        Ok(target)
    }
}

/// The file name of the instance at `t_s`: sortable by time.
fn file_name(t_s: f64, index: usize) -> String {
    format!("t{:07.2}_{index:03}.json", t_s)
}

impl Observer for InstanceExport {
    fn on_start(&mut self, _road: &roads::Road, scenario: &Scenario) {
        self.road = Some(absolute(&scenario.road));
        self.ego_urdf = Some(absolute_path(&scenario.ego.urdf));
    }

    fn on_instance(&mut self, frame: &InstanceFrame<'_>) {
        let Some(instance) = self.instance(frame) else {
            return;
        };
        if let Ok(text) = serde_json::to_string_pretty(&instance) {
            let name = file_name(frame.t_s, self.files.len());
            self.files.push((name, text));
        }
    }
}

/// File names made absolute, so the instance files replay from anywhere.
fn absolute(road: &RoadRef) -> RoadRef {
    match road {
        RoadRef::Builtin(_) => road.clone(),
        RoadRef::OpenDrive { opendrive, road_id } => RoadRef::OpenDrive {
            opendrive: absolute_path(opendrive),
            road_id: road_id.clone(),
        },
        RoadRef::CommonRoad { commonroad } => RoadRef::CommonRoad {
            commonroad: absolute_path(commonroad),
        },
    }
}

fn absolute_path(p: &Path) -> PathBuf {
    std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf())
}

/// Two observers as one: each sees every call, and either can stop the
/// run.
pub struct Both<'a, A: Observer, B: Observer>(pub &'a mut A, pub &'a mut B);

impl<A: Observer, B: Observer> Observer for Both<'_, A, B> {
    fn on_start(&mut self, road: &roads::Road, scenario: &Scenario) {
        self.0.on_start(road, scenario);
        self.1.on_start(road, scenario);
    }
    fn on_frame(&mut self, frame: &crate::observer::Frame<'_>) {
        self.0.on_frame(frame);
        self.1.on_frame(frame);
    }
    fn on_instance(&mut self, instance: &InstanceFrame<'_>) {
        self.0.on_instance(instance);
        self.1.on_instance(instance);
    }
    fn on_event(&mut self, event: &crate::audit::AuditEvent) {
        self.0.on_event(event);
        self.1.on_event(event);
    }
    fn on_actor_left(&mut self, t_s: f64, id: &str) {
        self.0.on_actor_left(t_s, id);
        self.1.on_actor_left(t_s, id);
    }
    fn on_finish(&mut self, outcome: std::result::Result<&crate::summary::RunSummary, &Error>) {
        self.0.on_finish(outcome);
        self.1.on_finish(outcome);
    }
    fn stop_requested(&self) -> bool {
        self.0.stop_requested() || self.1.stop_requested()
    }
}
