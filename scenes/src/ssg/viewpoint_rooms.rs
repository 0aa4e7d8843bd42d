//! Room types at the viewpoints of a scan that has no geometry, only the objects each
//! viewpoint sees ([`Sightings`](crate::sources::reverie_bbox::Sightings)): the room-type
//! stage of the real Matterport3D scans.
//!
//! A viewpoint's evidence is the bag of categories of the objects it sees in at least one
//! view (structural ones dropped: walls, floors, doors say nothing of a room's use), given
//! to the same [`NaiveBayesRooms`] model the procedural scene graphs use, without the shape
//! terms (a viewpoint has no outline). A viewpoint that sees nothing gets no type.

use std::collections::BTreeMap;

use crate::category::{Category, RoomType};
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

/// The room type at every viewpoint that sees a non-structural object, by viewpoint id.
pub fn viewpoint_room_types(
    objects: &BTreeMap<String, SightedObject>,
    model: &NaiveBayesRooms,
) -> BTreeMap<String, ViewpointRoom> {
    let mut seen: BTreeMap<&str, Vec<Category>> = BTreeMap::new();
    for o in objects.values() {
        let category = Category::from_raw_name(&o.name);
        if category.is_structural() {
            continue;
        }
        for s in o.sightings.iter().filter(|s| !s.views.is_empty()) {
            seen.entry(s.viewpoint.as_str()).or_default().push(category);
        }
    }
    seen.into_iter()
        .map(|(vp, categories)| {
            let (room_type, confidence, _) = model.best(&categories, None);
            (
                vp.to_string(),
                ViewpointRoom {
                    room_type,
                    confidence,
                    objects: categories.len(),
                },
            )
        })
        .collect()
}
