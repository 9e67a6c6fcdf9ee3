//! The run's recording: every topic of DESIGN.md §5 through the Foxglove
//! SDK, into an MCAP file (`DIR/run.mcap`) and, with `--live`, onto a
//! Foxglove WebSocket server on loopback, paced at real time. Log times are
//! nanoseconds of simulation time.
//!
//! The file is written as `run.mcap.part` and renamed when closed, so a
//! `run.mcap` is always complete; a failed or interrupted run is closed
//! properly too, with an `outcome` metadata record saying why it ended.

mod held;
pub mod integrity;
mod latched;
pub mod messages;
mod queue;
pub mod read;
pub mod scene;
pub mod ws_compat;

use std::collections::{BTreeMap, HashMap};
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use foxglove::schemas::{
    log::Level, packed_element_field::NumericType, FrameTransform, Grid, Log, PackedElementField,
    SceneEntityDeletion, SceneUpdate, Vector2,
};
use foxglove::{Channel, Context, McapAttachment, McapWriterHandle, WebSocketServerHandle};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use roads::Road;

use crate::audit::AuditEvent;
use crate::error::Error;
use crate::observer::{Frame, InstanceFrame, Observer, VehicleFrame};
use crate::scenario::Scenario;
use crate::summary::RunSummary;
use messages::{
    ActorState, EgoState, HypothesisSolve, Instance, PlanStep, VisibleRegion, ZoneStep,
};
use queue::{Channels, LogQueue, Queued};

/// Topic names, shared with the reader, the report and the layout.
pub mod topics {
    pub const TF: &str = "/tf";
    pub const SCENE: &str = "/scene";
    pub const FIELD: &str = "/planner/potential_field";
    pub const INSTANCE: &str = "/planner/instance";
    pub const EGO: &str = "/ego/state";
    pub const EVENTS: &str = "/audit/events";
    /// `/actors/<id>/state`.
    pub fn actor(id: &str) -> String {
        format!("/actors/{id}/state")
    }
}

/// The file name a run records into, inside its output directory.
pub const MCAP_FILE: &str = "run.mcap";

/// How often the road entity is sent again, so a viewer that seeks or
/// joins late still draws it [s].
const ROAD_EVERY_S: f64 = 5.0;
/// Grid of the potential field around the ego: from this far behind to
/// this far ahead, with cells of this size [m].
pub const FIELD_BEHIND_M: f64 = 20.0;
pub const FIELD_AHEAD_M: f64 = 200.0;
/// Beyond the paved extent on either side [m].
pub const FIELD_SIDE_MARGIN_M: f64 = 1.0;
const FIELD_CELL_M: (f64, f64) = (1.0, 0.25);

pub use crate::outputs::LiveOptions;

/// Records a run; an [`Observer`] of the closed loop.
pub struct Recorder {
    ctx: Arc<Context>,
    mcap: Option<McapWriterHandle<BufWriter<std::fs::File>>>,
    part: PathBuf,
    target: PathBuf,
    ch: Arc<Channels>,
    actors: HashMap<String, Arc<Channel<ActorState>>>,
    /// The writer thread, until the run's outcome (after it, and without
    /// one, messages are logged in place).
    queue: Option<LogQueue>,
    /// The road entity, built once, sent every [`ROAD_EVERY_S`] (and to a
    /// live viewer that subscribes in between).
    latched: latched::LatchedRoad,
    last_road_s: f64,
    zone_ids: Vec<String>,
    horizon_s: f64,
    live: Option<Live>,
    /// The end of the run for `--live-hold` (kept only then).
    held: Option<held::Held>,
    wall0: Instant,
    stop: Arc<AtomicBool>,
    /// The last simulated time logged [s].
    last_t_s: f64,
    error: Option<String>,
    /// Whether the loop gave its outcome (else closing writes `error`).
    finished: bool,
}

fn ns(t_s: f64) -> u64 {
    (t_s.max(0.0) * 1e9).round() as u64
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::recording(path, e)
}

/// The `--live` server: the SDK's on a loopback port, behind the front
/// that serves both names of the protocol on the user's address.
struct Live {
    server: WebSocketServerHandle,
    front: ws_compat::Front,
    /// Simulated seconds per wall second.
    speed: f64,
}

impl Live {
    fn stop(self) {
        self.front.stop();
        self.server.stop().wait_blocking();
    }
}

/// The `--live` server, bound and started.
fn start_live(
    ctx: &Arc<Context>,
    o: &LiveOptions,
    latched: &latched::LatchedRoad,
) -> Result<Live, Error> {
    let bind_err = |e: &dyn std::fmt::Display| {
        Error::recording(
            format!("{}:{}", o.host, o.port),
            format!("live server: {e}"),
        )
    };
    let server = ctx
        .websocket_server()
        .name("tvapf")
        .listener(Arc::new(latched.clone()))
        // The clients' clock follows simulation time.
        .capabilities([foxglove::websocket::Capability::Time])
        .bind("127.0.0.1", 0)
        .start_blocking()
        .map_err(|e| bind_err(&e))?;
    let front = match ws_compat::Front::start(&o.host, o.port, server.port()) {
        Ok(f) => f,
        Err(e) => {
            server.stop().wait_blocking();
            return Err(bind_err(&e));
        }
    };
    eprintln!(
        "tvapf run: live view on ws://{}:{} (Foxglove, Lichtblick: Open connection → Foxglove WebSocket), {}x real time",
        o.host,
        front.port(),
        o.speed
    );
    Ok(Live {
        server,
        front,
        speed: o.speed.max(1e-3),
    })
}

/// Creates `part` (never over an existing file: in a locked run folder a
/// leftover was already removed, see [`crate::run_dir`]) with the `tvapf`
/// metadata and the scenario attached; removes it again on a failure.
fn open_mcap(
    ctx: &Arc<Context>,
    part: &Path,
    scenario: &Scenario,
    scenario_file: Option<&Path>,
) -> Result<McapWriterHandle<BufWriter<std::fs::File>>, Error> {
    let file = std::fs::File::create_new(part).map_err(|e| match e.kind() {
        std::io::ErrorKind::AlreadyExists => io_err(
            part,
            "exists: another run is writing here, or one that did not finish left it",
        ),
        _ => Error::io(part, e),
    })?;
    // The header's `library` is the SDK's own ("foxglove-sdk-rust/… mcap-rs-…"):
    // the SDK overwrites whatever it is given. tvapf's name and version
    // are in the `tvapf` metadata record.
    let mcap = ctx
        .mcap_writer_with_options(foxglove::McapWriteOptions::default())
        .create(BufWriter::new(file));
    let header = mcap.map_err(|e| e.to_string()).and_then(|m| {
        match write_header(&m, scenario, scenario_file) {
            Ok(()) => Ok(m),
            Err(e) => {
                let _ = m.close();
                Err(e)
            }
        }
    });
    header.map_err(|e| {
        let _ = std::fs::remove_file(part);
        io_err(part, e)
    })
}

/// The `tvapf` metadata record and the scenario file's attachment.
fn write_header(
    mcap: &McapWriterHandle<BufWriter<std::fs::File>>,
    scenario: &Scenario,
    scenario_file: Option<&Path>,
) -> Result<(), String> {
    let mut meta = BTreeMap::new();
    meta.insert("tool".into(), "tvapf".into());
    meta.insert("version".into(), env!("CARGO_PKG_VERSION").into());
    meta.insert("scenario".into(), scenario.name.clone());
    meta.insert(
        "scenario_file".into(),
        scenario_file.map_or("(built in)".into(), |p| p.display().to_string()),
    );
    meta.insert(
        "planner_config".into(),
        serde_json::to_string(&scenario.planner).expect("config serialises"),
    );
    meta.insert("duration_s".into(), scenario.duration_s.to_string());
    mcap.write_metadata("tvapf", meta)
        .map_err(|e| e.to_string())?;
    let Some(path) = scenario_file else {
        return Ok(());
    };
    let Ok(text) = std::fs::read(path) else {
        return Ok(());
    };
    mcap.attach(&McapAttachment {
        log_time: 0,
        create_time: 0,
        name: path
            .file_name()
            .map_or("scenario.toml".into(), |n| n.to_string_lossy().into()),
        media_type: "application/toml".into(),
        data: std::borrow::Cow::Owned(text),
    })
    .map_err(|e| e.to_string())
}

impl Recorder {
    /// Opens `dir/run.mcap` (as `.part`) and, with `live`, the WebSocket
    /// server. `scenario_file` is attached to the recording; `stop` is the
    /// flag a signal handler sets. On an error nothing is left behind: the
    /// server is bound before the file exists, and a file whose header
    /// could not be written is removed.
    pub fn create(
        dir: &Path,
        scenario: &Scenario,
        scenario_file: Option<&Path>,
        live: Option<LiveOptions>,
        stop: Arc<AtomicBool>,
    ) -> Result<Self, Error> {
        let target = dir.join(MCAP_FILE);
        let part = dir.join(format!("{MCAP_FILE}.part"));
        let ctx = Context::new();
        let ch = Arc::new(Channels {
            tf: ctx.channel_builder(topics::TF).build(),
            scene: Arc::new(ctx.channel_builder(topics::SCENE).build()),
            field: ctx.channel_builder(topics::FIELD).build(),
            instance: ctx.channel_builder(topics::INSTANCE).build(),
            ego: ctx.channel_builder(topics::EGO).build(),
            events: ctx.channel_builder(topics::EVENTS).build(),
        });
        let latched = latched::LatchedRoad::new(ch.scene.clone());
        let hold = live.as_ref().is_some_and(|o| o.hold);
        let live = live.map(|o| start_live(&ctx, &o, &latched)).transpose()?;
        let opened = open_mcap(&ctx, &part, scenario, scenario_file).and_then(|m| {
            match LogQueue::start(ch.clone()) {
                Ok(q) => Ok((m, q)),
                Err(e) => {
                    let _ = m.close();
                    let _ = std::fs::remove_file(&part);
                    Err(Error::io(&part, e))
                }
            }
        });
        let (mcap, queue) = match opened {
            Ok(m) => m,
            Err(e) => {
                if let Some(live) = live {
                    live.stop();
                }
                return Err(e);
            }
        };
        Ok(Self {
            ctx,
            mcap: Some(mcap),
            part,
            target,
            ch,
            actors: HashMap::new(),
            queue: Some(queue),
            latched,
            last_road_s: f64::NEG_INFINITY,
            zone_ids: Vec::new(),
            horizon_s: scenario.planner.dt_s * scenario.planner.steps as f64,
            held: hold.then(held::Held::default),
            live,
            wall0: Instant::now(),
            stop,
            last_t_s: 0.0,
            error: None,
            finished: false,
        })
    }

    /// Closes the file and renames it to `run.mcap`; returns its path.
    pub fn finish(&mut self) -> Result<PathBuf, Error> {
        // With `--live-hold` the server outlives the file.
        self.close(self.held.is_some())
    }

    /// A file that could not be closed, or whose outcome could not be
    /// written, is removed rather than renamed: `run.mcap` is only ever a
    /// complete recording, and no `.part` is left to block the folder.
    fn close(&mut self, keep_live: bool) -> Result<PathBuf, Error> {
        if !keep_live {
            if let Some(live) = self.live.take() {
                live.stop();
            }
        }
        self.drain_queue();
        self.write_missing_outcome();
        let Some(mcap) = self.mcap.take() else {
            return Ok(self.target.clone());
        };
        let closed = mcap.close().map(drop).map_err(|e| e.to_string());
        if let Err(e) = closed.and_then(|()| self.error.take().map_or(Ok(()), Err)) {
            let _ = std::fs::remove_file(&self.part);
            return Err(io_err(&self.part, e));
        }
        if let Err(e) = std::fs::rename(&self.part, &self.target) {
            let _ = std::fs::remove_file(&self.part);
            return Err(Error::io(&self.target, e));
        }
        Ok(self.target.clone())
    }

    /// The scene of an instance: the plan coloured by time, each actor's
    /// zones, and deletions for actors no longer known.
    fn instance_scene(&mut self, i: &InstanceFrame<'_>, msg: &Instance) -> SceneUpdate {
        let t = i.t_s;
        let road = i.problem.road;
        let dt = i.problem.config.dt_s;
        let mut update = SceneUpdate::default();
        let z0 = road.height(i.ego[0], i.ego[1]) + 0.1;
        let pts: Vec<_> = msg
            .plan
            .iter()
            .filter(|p| p.x_m.is_finite())
            .map(|p| (p.t_s - t, p.x_m, p.y_m, z0))
            .collect();
        update.entities.push(scene::path_entity(
            scene::PLAN_ENTITY,
            t,
            &pts,
            Some(self.horizon_s),
            (1.0, 1.0, 1.0),
        ));
        let every = (scene::ZONE_EVERY_S / dt).round().max(1.0) as usize;
        let mut ids = Vec::new();
        for a in &i.problem.tvapf.actors {
            let zones = a.zones.iter().enumerate().step_by(every).map(|(j, z)| {
                (
                    j as f64 * dt,
                    (z.s_c - z.half_s, z.s_c + z.half_s),
                    (z.d_o - z.half_d, z.d_o + z.half_d),
                )
            });
            let e = scene::zone_entity(road, (&a.id, a.phantom), t, self.horizon_s, zones);
            ids.push(e.id.clone());
            update.entities.push(e);
        }
        for old in self.zone_ids.drain(..) {
            if !ids.contains(&old) {
                update.deletions.push(SceneEntityDeletion {
                    timestamp: Some(scene::timestamp(t)),
                    r#type: foxglove::schemas::scene_entity_deletion::Type::MatchingId as i32,
                    id: old,
                });
            }
        }
        self.zone_ids = ids;
        let lanes: Vec<_> = i
            .visible
            .iter()
            .map(|l| (l.d_m, l.width_m, l.s_from_m, l.s_to_m))
            .collect();
        update.entities.push(scene::view_entity(road, t, &lanes));
        update
    }

    fn scene(&mut self, t_s: f64, update: SceneUpdate) {
        if let Some(h) = &mut self.held {
            h.on_scene(&update);
        }
        self.log(Queued::Scene(update), t_s);
    }

    /// Logs `m` at `t_s` [s], through the writer thread while it runs.
    fn log(&mut self, m: Queued, t_s: f64) {
        match &mut self.queue {
            Some(q) => q.send(m, ns(t_s), &self.ch),
            None => m.log(&self.ch, ns(t_s)),
        }
    }

    /// Waits until the writer thread has logged everything handed to it,
    /// and logs in place from then on.
    fn drain_queue(&mut self) {
        if let Some(q) = self.queue.take() {
            if let Err(e) = q.finish(&self.ch) {
                self.error.get_or_insert(e);
            }
        }
    }

    /// With `--live-hold`: after the run, sends its final state to the
    /// live viewers every second until `stop` is set (Ctrl-C), then stops
    /// the server. Call after [`Recorder::finish`]; without the flag it
    /// returns at once.
    pub fn hold_until_stopped(mut self) {
        let (Some(live), Some(h)) = (self.live.take(), self.held.take()) else {
            return;
        };
        eprintln!(
            "tvapf run: the run is over; serving its end on port {} until Ctrl-C",
            live.front.port()
        );
        let t = ns(self.last_t_s);
        while !self.stop.load(Ordering::Relaxed) {
            live.server.broadcast_time(t);
            self.ch.scene.log_with_time(&h.scene_update(), t);
            for tf in h.tf.values() {
                self.ch.tf.log_with_time(tf, t);
            }
            if let Some(e) = &h.ego {
                self.ch.ego.log_with_time(e, t);
            }
            for (id, a) in &h.actors {
                self.actor_channel(id).log_with_time(a, t);
            }
            if let Some(i) = &h.instance {
                self.ch.instance.log_with_time(i, t);
            }
            if let Some(g) = &h.field {
                self.ch.field.log_with_time(g, t);
            }
            for _ in 0..10 {
                if self.stop.load(Ordering::Relaxed) {
                    break;
                }
                std::thread::sleep(Duration::from_millis(100));
            }
        }
        live.stop();
    }

    fn actor_channel(&mut self, id: &str) -> Arc<Channel<ActorState>> {
        let ctx = self.ctx.clone();
        self.actors
            .entry(id.to_string())
            .or_insert_with(|| Arc::new(ctx.channel_builder(topics::actor(id)).build()))
            .clone()
    }

    /// Sleeps until the wall clock catches up with simulated time, then
    /// tells the live clients the time.
    fn pace(&self, t_s: f64) {
        if let Some(live) = &self.live {
            let due = Duration::from_secs_f64(t_s / live.speed);
            if let Some(wait) = due.checked_sub(self.wall0.elapsed()) {
                std::thread::sleep(wait);
            }
            live.server.broadcast_time(ns(t_s));
        }
    }

    fn transform(&mut self, t_s: f64, v: &VehicleFrame) {
        let pose = scene::pose(&v.footprint);
        let msg = FrameTransform {
            timestamp: Some(scene::timestamp(t_s)),
            parent_frame_id: scene::WORLD.into(),
            child_frame_id: v.id.clone(),
            translation: pose.position,
            rotation: pose.orientation,
        };
        if let Some(h) = &mut self.held {
            h.tf.insert(v.id.clone(), msg.clone());
        }
        self.log(Queued::Tf(msg), t_s);
    }

    /// The potential the planner sees (`Problem::potential`)
    /// on a grid aligned with Π's heading at the ego, from behind to ahead.
    fn potential_grid(&self, i: &InstanceFrame<'_>) -> Option<Grid> {
        let road = i.problem.road;
        let s0 = i.ego[0];
        let base = road.path.to_cartesian(s0, 0.0).ok()?;
        let (lo, hi) = road.paved_extent(s0);
        let (y_lo, y_hi) = (lo - FIELD_SIDE_MARGIN_M, hi + FIELD_SIDE_MARGIN_M);
        let (cx, cy) = FIELD_CELL_M;
        let cols = ((FIELD_BEHIND_M + FIELD_AHEAD_M) / cx).round() as usize;
        let rows = ((y_hi - y_lo) / cy).ceil().max(1.0) as usize;
        let frame = Isometry3::from_parts(
            Translation3::new(base.x, base.y, road.height(s0, 0.0) + 0.01),
            UnitQuaternion::from_euler_angles(0.0, 0.0, base.heading),
        );
        let corner = frame * Translation3::new(-FIELD_BEHIND_M, y_lo, 0.0);
        let cell = |r: usize, c: usize| {
            let (lx, ly) = (
                -FIELD_BEHIND_M + (c as f64 + 0.5) * cx,
                y_lo + (r as f64 + 0.5) * cy,
            );
            let w = frame * nalgebra::Point3::new(lx, ly, 0.0);
            (w.x, w.y)
        };
        let guess_at = |c: usize| (s0 - FIELD_BEHIND_M + c as f64 * cx).max(0.0);
        let values = grid_values(i.problem, (rows, cols), cell, guess_at);
        let mut data = Vec::with_capacity(rows * cols * 8);
        for value in values {
            data.extend_from_slice(&(value as f32).to_le_bytes());
            data.extend_from_slice(&((1.0 + value.max(0.0)).log10() as f32).to_le_bytes());
        }
        Some(Grid {
            timestamp: Some(scene::timestamp(i.t_s)),
            frame_id: scene::WORLD.into(),
            pose: Some(scene::pose(&corner)),
            column_count: cols as u32,
            cell_size: Some(Vector2 { x: cx, y: cy }),
            row_stride: (cols * 8) as u32,
            cell_stride: 8,
            fields: vec![
                PackedElementField {
                    name: "potential".into(),
                    offset: 0,
                    r#type: NumericType::Float32 as i32,
                },
                PackedElementField {
                    name: "log10_1p_potential".into(),
                    offset: 4,
                    r#type: NumericType::Float32 as i32,
                },
            ],
            data: data.into(),
        })
    }
}

/// Every lane border's d at arc length `s`, right to left, without repeats.
fn lane_borders(road: &Road, s: f64) -> Vec<f64> {
    let mut d: Vec<f64> = road
        .cross_section(s)
        .lanes
        .iter()
        .flat_map(|l| [l.d_right, l.d_left])
        .collect();
    d.sort_by(f64::total_cmp);
    d.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
    d
}

fn snake<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// The `/planner/instance` message of an instance.
fn instance_message(i: &InstanceFrame<'_>) -> Instance {
    let t = i.t_s;
    let plan = i.plan;
    let road = i.problem.road;
    let tr = &plan.trajectory;
    let steps: Vec<PlanStep> = tr
        .xi
        .iter()
        .enumerate()
        .map(|(j, x)| {
            let (cx, cy) = road
                .path
                .to_cartesian(x[0].clamp(0.0, road.length()), x[1])
                .map_or((f64::NAN, f64::NAN), |c| (c.x, c.y));
            let u = tr.lam.get(j).copied().unwrap_or([0.0, 0.0]);
            PlanStep {
                t_s: plan.t0_s + j as f64 * plan.dt_s,
                s_m: x[0],
                d_m: x[1],
                psi_rad: x[2],
                speed_mps: x[3],
                x_m: cx,
                y_m: cy,
                accel_mps2: u[0],
                yaw_rate_rps: u[1],
            }
        })
        .collect();
    let dt = i.problem.config.dt_s;
    let zones: Vec<ZoneStep> = i
        .problem
        .tvapf
        .actors
        .iter()
        .flat_map(|a| {
            a.zones.iter().enumerate().map(move |(j, z)| ZoneStep {
                actor: a.id.clone(),
                t_s: t + j as f64 * dt,
                s_min_m: a.reach.s_min[j],
                s_max_m: a.reach.s_max[j],
                s_lo_m: z.s_c - z.half_s,
                s_hi_m: z.s_c + z.half_s,
                d_lo_m: z.d_o - z.half_d,
                d_hi_m: z.d_o + z.half_d,
            })
        })
        .collect();
    Instance {
        t_s: t,
        maneuver: snake(&plan.maneuver),
        winner: plan.winner.as_ref().map(snake).unwrap_or_default(),
        status: snake(&plan.status),
        cost: plan.cost,
        max_violation: plan.max_violation,
        iterations: plan.iterations as u32,
        solve_time_s: plan.time_s,
        known: i.known.iter().map(|a| a.id.clone()).collect(),
        phantoms: plan
            .actors
            .iter()
            .filter(|a| a.phantom)
            .map(|a| a.id.clone())
            .collect(),
        visible: i
            .visible
            .iter()
            .map(|l| VisibleRegion {
                lane_id: l.lane_id,
                s_from_m: l.s_from_m,
                s_to_m: l.s_to_m,
                limit_ahead: snake(&l.limit_ahead),
                limit_behind: snake(&l.limit_behind),
            })
            .collect(),
        ego_s_m: i.ego[0],
        ego_d_m: i.ego[1],
        ego_speed_mps: i.ego[3],
        lane_borders_d_m: lane_borders(road, i.ego[0]),
        paved_right_d_m: road.paved_extent(i.ego[0]).0,
        paved_left_d_m: road.paved_extent(i.ego[0]).1,
        lane_change_in_s: i.lane_change_in_s.unwrap_or(-1.0),
        hypotheses: plan
            .hypotheses
            .iter()
            .map(|h| HypothesisSolve {
                hypothesis: snake(&h.hypothesis),
                status: snake(&h.stats.status),
                cost: h.stats.cost,
                max_violation: h.stats.max_violation,
                iterations: h.stats.iterations as u32,
                qp_iterations: h.stats.qp_iterations,
                qp_fallbacks: h.stats.qp_fallbacks,
                time_s: h.stats.time_s,
            })
            .collect(),
        pass_closed: plan.pass_closed,
        plan: steps,
        zones,
    }
}

/// The potential at the cells of a `rows` × `cols` grid, row-major, NaN
/// off Π; `cell(r, c)` is a cell centre's world position, `guess_at(c)`
/// an arc length near column c. The columns' halves run on two cores:
/// the grid was a tenth of the loop's own time on the paper's run, and
/// the loop has the second core to itself between instances. Each half
/// warms its Frenet guesses from its own start, so the grid does not
/// depend on the threads' timing.
fn grid_values(
    problem: &planner::ltp::problem::Problem<'_>,
    (rows, cols): (usize, usize),
    cell: impl Fn(usize, usize) -> (f64, f64) + Sync,
    guess_at: impl Fn(usize) -> f64 + Sync,
) -> Vec<f64> {
    let columns = |range: std::ops::Range<usize>| {
        let mut guess = guess_at(range.start);
        range
            .map(|c| {
                let cells = column_frenet(problem.road, rows, |r| cell(r, c), &mut guess);
                field_column(problem, cells)
            })
            .collect::<Vec<_>>()
    };
    let half = cols / 2;
    let (near, far) = std::thread::scope(|scope| {
        let far = std::thread::Builder::new().spawn_scoped(scope, || columns(half..cols));
        let near = columns(0..half);
        let far = match far {
            Ok(h) => h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)),
            // No thread to be had: the far half here too.
            Err(_) => columns(half..cols),
        };
        (near, far)
    });
    let mut values = vec![f64::NAN; rows * cols];
    for (c, cells) in near.into_iter().chain(far).enumerate() {
        for (r, value) in cells {
            values[r * cols + c] = value;
        }
    }
    values
}

/// The potential (row, value) at a grid column's cells (row, s, d), each
/// column's road data taken once, at its middle.
fn field_column(
    problem: &planner::ltp::problem::Problem<'_>,
    cells: Vec<(usize, f64, f64)>,
) -> Vec<(usize, f64)> {
    let Some(&(_, s_mid, _)) = cells.get(cells.len() / 2) else {
        return Vec::new();
    };
    let step_road = problem.step_road(0, s_mid);
    cells
        .into_iter()
        .map(|(r, s, d)| (r, problem.potential(&step_road, 0, s, d)))
        .collect()
}

/// Rows of the potential grid projected onto Π; the rows between are
/// interpolated. Along a 1 m stretch of a column the Frenet map bends by
/// at most h²/(8R), 2.5 mm on a 50 m radius, far below the field's scale
/// (σ_d, half a lane), and projecting a quarter of the cells takes the
/// recording's share of a run down by three quarters.
const FIELD_PROJECTED_EVERY: usize = 4;

/// The Frenet coordinates (row, s, d) of a grid column's cells, `at(r)`
/// the world position of row r: every [`FIELD_PROJECTED_EVERY`]-th row and
/// the last projected, those between interpolated where both ends were
/// projected and projected themselves where not; cells off Π are left out.
fn column_frenet(
    road: &Road,
    rows: usize,
    at: impl Fn(usize) -> (f64, f64),
    guess: &mut f64,
) -> Vec<(usize, f64, f64)> {
    let mut project = |r: usize| {
        let (x, y) = at(r);
        let f = road.to_frenet_near(x, y, *guess).ok()?;
        *guess = f.s;
        Some((f.s, f.d))
    };
    let mut cells = Vec::with_capacity(rows);
    let knots: Vec<usize> = (0..rows)
        .step_by(FIELD_PROJECTED_EVERY)
        .chain((rows > 1 && !(rows - 1).is_multiple_of(FIELD_PROJECTED_EVERY)).then_some(rows - 1))
        .collect();
    let mut previous: Option<(usize, Option<(f64, f64)>)> = None;
    for &k in &knots {
        let here = project(k);
        if let Some((k0, there)) = previous {
            match (there, here) {
                (Some((s0, d0)), Some((s1, d1))) => {
                    for r in k0 + 1..k {
                        let w = (r - k0) as f64 / (k - k0) as f64;
                        cells.push((r, s0 + w * (s1 - s0), d0 + w * (d1 - d0)));
                    }
                }
                _ => cells.extend((k0 + 1..k).filter_map(|r| project(r).map(|(s, d)| (r, s, d)))),
            }
        }
        if let Some((s, d)) = here {
            cells.push((k, s, d));
        }
        previous = Some((k, here));
    }
    cells
}

impl Observer for Recorder {
    fn on_start(&mut self, road: &Road, scenario: &Scenario) {
        let mut statics = vec![scene::road_entity(road, 2.0)];
        statics.extend(
            scenario
                .commonroad
                .as_ref()
                .map(|t| scene::goal_entity(road, t)),
        );
        self.latched.set_road(statics);
        self.wall0 = Instant::now();
    }

    fn on_frame(&mut self, f: &Frame<'_>) {
        let t = f.t_s;
        self.last_t_s = t;
        self.latched.set_time(ns(t));
        self.pace(t);
        for v in std::iter::once(&f.ego).chain(&f.actors) {
            self.transform(t, v);
        }
        let mut update = SceneUpdate::default();
        if t - self.last_road_s >= ROAD_EVERY_S - 1e-9 {
            if let Some(road) = self.latched.road_at(t) {
                update.entities.extend(road);
                self.last_road_s = t;
            }
        }
        update.entities.push(scene::vehicle_entity(&f.ego, true, t));
        for a in &f.actors {
            update.entities.push(scene::vehicle_entity(a, false, t));
        }
        if !f.nmpc_prediction.is_empty() {
            let z = f.ego.footprint.translation.vector.z;
            let pts: Vec<_> = f
                .nmpc_prediction
                .iter()
                .map(|c| (0.0, c[0], c[1], z + 0.15))
                .collect();
            update.entities.push(scene::path_entity(
                scene::NMPC_ENTITY,
                t,
                &pts,
                None,
                (0.2, 1.0, 0.3),
            ));
        }
        self.scene(t, update);

        let e = &f.ego;
        let st = &e.state;
        let ego = EgoState {
            t_s: t,
            s_m: e.s_m,
            d_m: e.d_m,
            psi_rad: e.psi_rad,
            x_m: st.x,
            y_m: st.y,
            yaw_rad: st.yaw_rad,
            speed_mps: st.speed_mps,
            accel_long_mps2: st.accel_long_mps2,
            accel_lat_mps2: st.accel_lat_mps2,
            yaw_rate_rps: st.yaw_rate_rps,
            steer_rad: st.steer_rad,
            accel_cmd_mps2: f.accel_cmd_mps2,
            jerk_cmd_mps3: f.jerk_cmd_mps3,
            ref_speed_mps: f.ref_speed_mps,
            speed_limit_mps: f.speed_limit_mps,
            lateral_error_m: f.lateral_error_m,
            centre_s_m: e.centre_s_m,
            centre_d_m: e.centre_d_m,
            centre_x_m: e.footprint.translation.x,
            centre_y_m: e.footprint.translation.y,
            length_m: e.length_m(),
            width_m: 2.0 * e.half_extents_m[1],
        };
        if let Some(h) = &mut self.held {
            h.ego = Some(ego.clone());
        }
        self.log(Queued::Ego(ego), t);
        for a in &f.actors {
            let msg = ActorState {
                t_s: t,
                id: a.id.clone(),
                direction: snake(&a.direction),
                s_m: a.s_m,
                d_m: a.d_m,
                x_m: a.state.x,
                y_m: a.state.y,
                yaw_rad: a.state.yaw_rad,
                speed_mps: a.state.speed_mps,
                accel_long_mps2: a.state.accel_long_mps2,
                gap_m: e.gap_to(a),
                accel_lat_mps2: a.state.accel_lat_mps2,
                yaw_rate_rps: a.state.yaw_rate_rps,
                steer_rad: a.state.steer_rad,
                psi_rad: a.psi_rad,
                centre_s_m: a.centre_s_m,
                centre_d_m: a.centre_d_m,
                centre_x_m: a.footprint.translation.x,
                centre_y_m: a.footprint.translation.y,
                length_m: a.length_m(),
                width_m: 2.0 * a.half_extents_m[1],
            };
            if let Some(h) = &mut self.held {
                h.actors.insert(a.id.clone(), msg.clone());
            }
            let channel = self.actor_channel(&a.id);
            self.log(Queued::Actor(channel, msg), t);
        }
        // A live viewer gets every frame whole, when it is paced.
        if let Some(q) = &mut self.queue {
            q.flush(&self.ch);
        }
    }

    fn on_instance(&mut self, i: &InstanceFrame<'_>) {
        let t = i.t_s;
        let msg = instance_message(i);
        let update = self.instance_scene(i, &msg);
        self.scene(t, update);
        let grid = self.potential_grid(i);
        if let Some(h) = &mut self.held {
            h.instance = Some(msg.clone());
            h.field.clone_from(&grid);
        }
        self.log(Queued::Instance(msg), t);
        if let Some(grid) = grid {
            self.log(Queued::Field(grid), t);
        }
    }

    fn on_actor_left(&mut self, t_s: f64, id: &str) {
        let update = SceneUpdate {
            deletions: vec![SceneEntityDeletion {
                timestamp: Some(scene::timestamp(t_s)),
                r#type: foxglove::schemas::scene_entity_deletion::Type::MatchingId as i32,
                id: format!("{}{id}", scene::VEHICLE_PREFIX),
            }],
            ..SceneUpdate::default()
        };
        self.scene(t_s, update);
    }

    fn on_event(&mut self, e: &AuditEvent) {
        let t = if e.t_s.is_finite() {
            e.t_s
        } else {
            self.last_t_s
        };
        let msg = Log {
            timestamp: Some(scene::timestamp(t)),
            level: match e.kind {
                crate::audit::EventKind::Fallback | crate::audit::EventKind::Limit => {
                    Level::Warning as i32
                }
                _ => Level::Error as i32,
            },
            message: e.message.clone(),
            name: e.kind.name().into(),
            file: e.actor.clone().unwrap_or_default(),
            line: 0,
        };
        self.log(Queued::Event(msg), t);
    }

    fn on_finish(&mut self, outcome: Result<&RunSummary, &Error>) {
        // The outcome's records follow every message of the run.
        self.drain_queue();
        self.finished = true;
        let Some(mcap) = &self.mcap else { return };
        let mut meta = BTreeMap::new();
        match outcome {
            Ok(summary) => {
                meta.insert(
                    "status".into(),
                    if summary.audit.pass { "pass" } else { "fail" }.into(),
                );
                meta.insert("failures".into(), summary.audit.failures.join("; "));
                let json = serde_json::to_vec_pretty(summary).expect("summary serialises");
                if let Err(e) = mcap.attach(&McapAttachment {
                    log_time: ns(self.last_t_s),
                    create_time: ns(self.last_t_s),
                    name: "audit.json".into(),
                    media_type: "application/json".into(),
                    data: std::borrow::Cow::Owned(json),
                }) {
                    self.error = Some(e.to_string());
                }
            }
            Err(e) => {
                let interrupted = matches!(e, Error::Interrupted { .. });
                meta.insert(
                    "status".into(),
                    if interrupted { "interrupted" } else { "error" }.into(),
                );
                meta.insert("failures".into(), e.to_string());
            }
        }
        self.write_outcome(meta);
    }

    fn stop_requested(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

impl Recorder {
    /// A recording closed before the loop gave its outcome (a panic) says
    /// so, rather than looking like a run that found nothing.
    fn write_missing_outcome(&mut self) {
        if self.finished {
            return;
        }
        self.finished = true;
        let why = if std::thread::panicking() {
            "the run panicked"
        } else {
            "the recording was closed before the run finished"
        };
        let meta = BTreeMap::from([
            ("status".to_string(), "error".to_string()),
            (
                "failures".to_string(),
                format!("{why} at t = {:.2} s", self.last_t_s),
            ),
        ]);
        self.write_outcome(meta);
    }

    /// The `outcome` record, with the simulated time.
    fn write_outcome(&mut self, mut meta: BTreeMap<String, String>) {
        let Some(mcap) = &self.mcap else { return };
        meta.insert("simulated_s".into(), format!("{:.3}", self.last_t_s));
        if let Err(e) = mcap.write_metadata("outcome", meta) {
            self.error = Some(e.to_string());
        }
    }
}

impl Drop for Recorder {
    /// A recorder dropped on an error path still closes its file.
    fn drop(&mut self) {
        if let Err(e) = self.close(false) {
            eprintln!("tvapf: closing the recording: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The grid computed in two halves on two threads is the grid of one
    /// pass over every column with one running guess (as it was computed
    /// before), on the curved paper road around a lead and an oncoming
    /// car, to round-off of the projections' tolerance.
    #[test]
    fn the_grid_on_two_threads_is_the_grid_of_one_pass() {
        use planner::ltp::{EgoInput, Ltp};
        let road = Road::paper_curved();
        let ltp = Ltp::new(planner::PlannerConfig::default()).unwrap();
        let actors = [
            planner::tvapf::Actor::new("L1", 180.0, -2.0, 5.0, roads::Direction::Same),
            planner::tvapf::Actor::new("O1", 320.0, 2.0, 9.0, roads::Direction::Opposite),
        ];
        let ego = EgoInput::new([140.0, -2.0, 0.0, 10.0]);
        let problem = ltp.problem(&road, &ego, &actors).unwrap();
        let (rows, cols) = (56, 220);
        let s0 = 140.0;
        let cell = |r: usize, c: usize| {
            let p = road
                .path
                .to_cartesian(s0 - 20.0 + c as f64 + 0.5, -7.0 + 0.25 * r as f64)
                .unwrap();
            (p.x, p.y)
        };
        let guess_at = |c: usize| s0 - 20.0 + c as f64;
        let two = grid_values(&problem, (rows, cols), cell, guess_at);
        let mut guess = guess_at(0);
        let mut one = vec![f64::NAN; rows * cols];
        for c in 0..cols {
            let cells = column_frenet(&road, rows, |r| cell(r, c), &mut guess);
            for (r, v) in field_column(&problem, cells) {
                one[r * cols + c] = v;
            }
        }
        let mut peak: f64 = 0.0;
        for (a, b) in two.iter().zip(&one) {
            assert_eq!(a.is_nan(), b.is_nan());
            if !a.is_nan() {
                assert!((a - b).abs() <= 1e-6 * (1.0 + b.abs()), "{a} vs {b}");
                peak = peak.max(*b);
            }
        }
        // The grid holds the actors' fields, not only the road's.
        let bare = ltp.problem(&road, &ego, &[]).unwrap();
        let road_peak = grid_values(&bare, (rows, cols), cell, guess_at)
            .into_iter()
            .filter(|v| !v.is_nan())
            .fold(0.0, f64::max);
        assert!(
            peak > 1.5 * road_peak,
            "peak {peak}, the road's {road_peak}"
        );
    }

    /// A column of the potential grid across the curved paper road, from
    /// 3 m beyond one paved edge to 3 m beyond the other and past Π's end:
    /// every interpolated cell within 5 mm of its own projection, and
    /// exactly the cells a projection of each finds.
    #[test]
    fn a_grid_column_interpolates_within_millimetres_of_projecting_each_cell() {
        let road = Road::paper_curved();
        // The last column slants across Π's end: its cells on one side
        // are off Π.
        for (s0, ahead, slant) in [
            (150.0, 0.8, 0.0),
            (400.0, 0.8, 0.0),
            (road.length() - 0.5, 0.0, 0.15),
        ] {
            let p = road.path.to_cartesian(s0, 0.0).unwrap();
            let (tx, ty) = (p.heading.cos(), p.heading.sin());
            let rows = 47;
            let at = |r: usize| {
                let t = -7.0 + 0.3 * r as f64;
                let a = ahead + slant * t;
                (p.x - t * ty + a * tx, p.y + t * tx + a * ty)
            };
            let mut guess = s0;
            let cells = column_frenet(&road, rows, at, &mut guess);
            let each: Vec<(usize, f64, f64)> = (0..rows)
                .filter_map(|r| {
                    let (x, y) = at(r);
                    road.to_frenet_near(x, y, s0).ok().map(|f| (r, f.s, f.d))
                })
                .collect();
            assert!(
                !each.is_empty() && (slant == 0.0 || each.len() < rows),
                "{}",
                each.len()
            );
            assert_eq!(
                cells.iter().map(|c| c.0).collect::<Vec<_>>(),
                each.iter().map(|c| c.0).collect::<Vec<_>>(),
                "at s = {s0}"
            );
            for (a, b) in cells.iter().zip(&each) {
                assert!(
                    (a.1 - b.1).abs() < 5e-3 && (a.2 - b.2).abs() < 5e-3,
                    "{a:?} {b:?}"
                );
            }
        }
    }
}
