//! The road for a live viewer that joins late. The road entity is logged
//! at the start and then every few seconds only (it is the largest
//! message); a viewer that subscribes to `/scene` in between gets it at
//! once, sent to that viewer alone and stamped with the current simulated
//! time, so the recording holds no extra copies.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use foxglove::schemas::{SceneEntity, SceneUpdate};
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{Channel, PartialMetadata};

use super::{scene, topics};

/// Shared by the recorder (which sets the road and the time) and the live
/// server (which calls [`ServerListener::on_subscribe`]).
#[derive(Clone)]
pub(super) struct LatchedRoad {
    scene: Arc<Channel<SceneUpdate>>,
    /// The road's entity, and a CommonRoad run's goal region's.
    road: Arc<Mutex<Vec<SceneEntity>>>,
    /// The last simulated time logged [ns].
    t_ns: Arc<AtomicU64>,
}

impl LatchedRoad {
    pub(super) fn new(scene: Arc<Channel<SceneUpdate>>) -> Self {
        Self {
            scene,
            road: Arc::default(),
            t_ns: Arc::default(),
        }
    }

    pub(super) fn set_road(&self, road: Vec<SceneEntity>) {
        if let Ok(mut r) = self.road.lock() {
            *r = road;
        }
    }

    /// The road (and goal) stamped with `t_s`, once the run has started.
    pub(super) fn road_at(&self, t_s: f64) -> Option<Vec<SceneEntity>> {
        let mut road = self.road.lock().ok()?.clone();
        if road.is_empty() {
            return None;
        }
        for e in &mut road {
            e.timestamp = Some(scene::timestamp(t_s));
        }
        Some(road)
    }

    pub(super) fn set_time(&self, t_ns: u64) {
        self.t_ns.store(t_ns, Ordering::Relaxed);
    }

    /// The road stamped with the current time, if the run has started.
    fn update(&self) -> Option<(SceneUpdate, u64)> {
        let t_ns = self.t_ns.load(Ordering::Relaxed);
        let update = SceneUpdate {
            entities: self.road_at(t_ns as f64 * 1e-9)?,
            ..SceneUpdate::default()
        };
        Some((update, t_ns))
    }
}

impl ServerListener for LatchedRoad {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        if channel.topic() != topics::SCENE {
            return;
        }
        if let Some((update, t_ns)) = self.update() {
            let meta = PartialMetadata {
                log_time: Some(t_ns),
            };
            self.scene
                .log_with_meta_to_sink(&update, meta, client.sink_id());
        }
    }
}
