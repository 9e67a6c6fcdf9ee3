//! The end of a run, kept for `--live-hold`: the last message of every
//! live topic (and the scene's entities as they stood at the end), sent
//! again every second after the run until Ctrl-C, so a viewer that
//! connects after the run still sees its final state.

use std::collections::BTreeMap;

use foxglove::schemas::{FrameTransform, Grid, SceneEntity, SceneUpdate};

use super::messages::{ActorState, EgoState, Instance};

#[derive(Default)]
pub(super) struct Held {
    /// Scene entities by id, as the updates left them.
    pub scene: BTreeMap<String, SceneEntity>,
    pub tf: BTreeMap<String, FrameTransform>,
    pub ego: Option<EgoState>,
    pub actors: BTreeMap<String, ActorState>,
    pub instance: Option<Instance>,
    pub field: Option<Grid>,
}

impl Held {
    /// Applies a scene update: entities replace theirs by id, deletions
    /// remove theirs.
    pub fn on_scene(&mut self, update: &SceneUpdate) {
        for d in &update.deletions {
            self.scene.remove(&d.id);
        }
        for e in &update.entities {
            self.scene.insert(e.id.clone(), e.clone());
        }
    }

    /// The scene as it stands: every entity in one update.
    pub fn scene_update(&self) -> SceneUpdate {
        SceneUpdate {
            entities: self.scene.values().cloned().collect(),
            ..SceneUpdate::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxglove::schemas::SceneEntityDeletion;

    fn entity(id: &str, frame: &str) -> SceneEntity {
        SceneEntity {
            id: id.into(),
            frame_id: frame.into(),
            ..SceneEntity::default()
        }
    }

    #[test]
    fn updates_replace_and_deletions_remove_entities() {
        let mut h = Held::default();
        h.on_scene(&SceneUpdate {
            entities: vec![entity("road", "world"), entity("plan", "a")],
            ..SceneUpdate::default()
        });
        h.on_scene(&SceneUpdate {
            entities: vec![entity("plan", "b")],
            deletions: vec![SceneEntityDeletion {
                id: "road".into(),
                ..SceneEntityDeletion::default()
            }],
        });
        let u = h.scene_update();
        assert_eq!(u.entities.len(), 1);
        assert_eq!(u.entities[0].frame_id, "b");
    }
}
