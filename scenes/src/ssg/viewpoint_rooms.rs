//! Room types at the viewpoints of a scan that has no geometry, only the objects each
//! viewpoint sees ([`Sightings`](crate::sources::reverie_bbox::Sightings)): the room-type
//! stage of the real Matterport3D scans.
//!
//! A viewpoint's evidence is the bag of categories of the objects it sees in at least one
//! view (structural ones dropped: walls, floors, doors say nothing of a room's use), given
//! to an [`ObjectRoomClassifier`]: the same [`NaiveBayesRooms`] model the procedural scene
//! graphs use, without the shape terms (a viewpoint has no outline), or an LLM shown the
//! names. A viewpoint that sees nothing gets no type.

use std::collections::BTreeMap;

use crate::category::{Category, RoomType};
use crate::error::Result;
use crate::sources::reverie_bbox::SightedObject;

use super::room_types::NaiveBayesRooms;

/// The room type guessed at one viewpoint.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewpointRoom {
    /// The most likely type.
    pub room_type: RoomType,
    /// Its posterior probability under the model.
    pub confidence: f64,
    /// How many non-structural objects the guess rests on.
    pub objects: usize,
}

/// Decides a room type from the objects seen in it alone: the stage a scan without geometry
/// can run (the offline [`NaiveBayesRooms`], or an LLM shown the object list).
pub trait ObjectRoomClassifier: Send + Sync {
    /// The type and a confidence in `[0, 1]` of a place where these (non-structural) objects
    /// are seen, by name (`coffee table`).
    fn classify_names(&self, names: &[String]) -> Result<(RoomType, f64)>;
}

impl ObjectRoomClassifier for NaiveBayesRooms {
    fn classify_names(&self, names: &[String]) -> Result<(RoomType, f64)> {
        let categories: Vec<Category> = names.iter().map(|n| Category::from_raw_name(n)).collect();
        let (room_type, confidence, _) = self.best(&categories, None);
        Ok((room_type, confidence))
    }
}

/// The room type at every viewpoint that sees a non-structural object, by viewpoint id.
pub fn viewpoint_room_types(
    objects: &BTreeMap<String, SightedObject>,
    model: &dyn ObjectRoomClassifier,
) -> Result<BTreeMap<String, ViewpointRoom>> {
    let mut seen: BTreeMap<&str, Vec<String>> = BTreeMap::new();
    for o in objects.values() {
        if Category::from_raw_name(&o.name).is_structural() {
            continue;
        }
        for s in o.sightings.iter().filter(|s| !s.views.is_empty()) {
            seen.entry(s.viewpoint.as_str())
                .or_default()
                .push(o.name.clone());
        }
    }
    seen.into_iter()
        .map(|(vp, names)| {
            let (room_type, confidence) = model.classify_names(&names)?;
            Ok((
                vp.to_string(),
                ViewpointRoom {
                    room_type,
                    confidence,
                    objects: names.len(),
                },
            ))
        })
        .collect()
}
