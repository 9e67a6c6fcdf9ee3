//! The recording's messages on their way into the SDK. Encoding a message
//! and writing it into the MCAP chunk (and to live clients) was a sixth of
//! the closed loop's own instructions on the paper's scenario; a thread of
//! its own does it while the loop goes on. The loop hands over the built
//! messages in the order it made them, through one bounded queue, so the
//! file holds the same messages in the same order as when they were logged
//! in place, and a slow writer holds the loop back instead of letting the
//! queue grow. Messages go over in batches (a frame's at least): one
//! hand-over a message, each waking the writer, cost the loop as much as
//! building the frames.

use std::sync::mpsc::{sync_channel, SyncSender};
use std::sync::Arc;
use std::thread::JoinHandle;

use foxglove::schemas::{FrameTransform, Grid, Log, SceneUpdate};
use foxglove::Channel;

use super::messages::{ActorState, EgoState, Instance};

/// Messages the queue holds at most before the loop waits for the writer.
const DEPTH: usize = 4096;
/// Messages a batch holds at most.
const BATCH: usize = 64;

/// The fixed topics' channels (an actor's is made when it is first seen).
pub(super) struct Channels {
    pub tf: Channel<FrameTransform>,
    /// Shared with the live server's [`super::latched::LatchedRoad`].
    pub scene: Arc<Channel<SceneUpdate>>,
    pub field: Channel<Grid>,
    pub instance: Channel<Instance>,
    pub ego: Channel<EgoState>,
    pub events: Channel<Log>,
}

/// One message with the channel it goes to.
pub(super) enum Queued {
    Tf(FrameTransform),
    Scene(SceneUpdate),
    Field(Grid),
    Instance(Instance),
    Ego(EgoState),
    Event(Log),
    Actor(Arc<Channel<ActorState>>, ActorState),
}

impl Queued {
    /// Logs the message at `t_ns` [ns of simulated time].
    pub(super) fn log(&self, ch: &Channels, t_ns: u64) {
        match self {
            Queued::Tf(m) => ch.tf.log_with_time(m, t_ns),
            Queued::Scene(m) => ch.scene.log_with_time(m, t_ns),
            Queued::Field(m) => ch.field.log_with_time(m, t_ns),
            Queued::Instance(m) => ch.instance.log_with_time(m, t_ns),
            Queued::Ego(m) => ch.ego.log_with_time(m, t_ns),
            Queued::Event(m) => ch.events.log_with_time(m, t_ns),
            Queued::Actor(c, m) => c.log_with_time(m, t_ns),
        }
    }
}

/// The writer thread and the loop's end of its queue.
pub(super) struct LogQueue {
    tx: SyncSender<Vec<(Queued, u64)>>,
    /// The batch being filled.
    pending: Vec<(Queued, u64)>,
    worker: JoinHandle<()>,
}

impl LogQueue {
    pub(super) fn start(ch: Arc<Channels>) -> std::io::Result<Self> {
        let (tx, rx) = sync_channel::<Vec<(Queued, u64)>>(DEPTH / BATCH);
        let worker = std::thread::Builder::new()
            .name("tvapf-record".into())
            .spawn(move || {
                for batch in rx {
                    for (m, t_ns) in batch {
                        m.log(&ch, t_ns);
                    }
                }
            })?;
        Ok(Self {
            tx,
            pending: Vec::with_capacity(BATCH),
            worker,
        })
    }

    /// Queues `m`; hands the batch over once it is full.
    pub(super) fn send(&mut self, m: Queued, t_ns: u64, ch: &Channels) {
        self.pending.push((m, t_ns));
        if self.pending.len() >= BATCH {
            self.flush(ch);
        }
    }

    /// Hands the queued messages to the writer; logs them in place if the
    /// writer is gone (it only ends when the queue is closed, or by a
    /// panic in the SDK).
    pub(super) fn flush(&mut self, ch: &Channels) {
        if self.pending.is_empty() {
            return;
        }
        let batch = std::mem::replace(&mut self.pending, Vec::with_capacity(BATCH));
        if let Err(e) = self.tx.send(batch) {
            for (m, t_ns) in e.0 {
                m.log(ch, t_ns);
            }
        }
    }

    /// Hands over what is queued, closes the queue and waits until the
    /// writer has logged everything in it; an error when the writer
    /// panicked.
    pub(super) fn finish(mut self, ch: &Channels) -> Result<(), String> {
        self.flush(ch);
        drop(self.tx);
        self.worker
            .join()
            .map_err(|_| "the recording's writer thread panicked".to_string())
    }
}
