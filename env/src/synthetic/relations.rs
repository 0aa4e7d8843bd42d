//! Spatial relations between two objects, read from their boxes: on, above, below, next to.

use serde::Serialize;
use spatialnav_scenes::SceneObject;

/// A spatial relation between two objects, read from their boxes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Relation {
    /// Resting on top of the other (bottom within 15 cm of its top, centre over it).
    On,
    /// Higher than the other's top by more than 10 cm, centre within 30 cm of its footprint.
    Above,
    /// The reverse of [`Relation::Above`].
    Below,
    /// Beside the other: their heights overlap and less than 50 cm of floor between them.
    NextTo,
}

impl Relation {
    /// The phrases of which the text must contain one when it states this relation.
    pub fn keywords(self) -> &'static [&'static str] {
        match self {
            Self::On => &["on"],
            Self::Above => &["above", "over"],
            Self::Below => &["below", "under", "beneath"],
            Self::NextTo => &["next to", "beside", "by"],
        }
    }
}

/// Whether a relation holds between two objects' boxes (see [`Relation`] for the rules).
pub fn relation_holds(object: &SceneObject, anchor: &SceneObject, relation: Relation) -> bool {
    let (lo, hi) = object.obb.aabb();
    let (alo, ahi) = anchor.obb.aabb();
    let c = object.obb.center;
    let over = |margin: f64| {
        c[0] >= alo[0] - margin
            && c[0] <= ahi[0] + margin
            && c[1] >= alo[1] - margin
            && c[1] <= ahi[1] + margin
    };
    match relation {
        Relation::On => over(0.05) && lo[2] >= ahi[2] - 0.15 && lo[2] <= ahi[2] + 0.1,
        Relation::Above => over(0.3) && lo[2] > ahi[2] + 0.1,
        Relation::Below => relation_holds(anchor, object, Relation::Above),
        Relation::NextTo => {
            let gx = (alo[0] - hi[0]).max(lo[0] - ahi[0]).max(0.0);
            let gy = (alo[1] - hi[1]).max(lo[1] - ahi[1]).max(0.0);
            gx.hypot(gy) <= 0.5 && lo[2] < ahi[2] && alo[2] < hi[2]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixture;
    use super::*;

    #[test]
    fn relations_from_boxes() {
        let scene = fixture::house();
        let by = |room: usize, name: &str| {
            scene
                .ground_truth
                .objects
                .iter()
                .find(|o| o.room == room && o.name == name)
                .unwrap()
        };
        assert!(relation_holds(
            by(6, "mirror"),
            by(6, "sink"),
            Relation::Above
        ));
        assert!(relation_holds(
            by(6, "sink"),
            by(6, "mirror"),
            Relation::Below
        ));
        assert!(relation_holds(
            by(3, "lamp"),
            by(3, "nightstand"),
            Relation::On
        ));
        assert!(relation_holds(
            by(1, "sink"),
            by(1, "counter"),
            Relation::On
        ));
        assert!(!relation_holds(
            by(3, "bed"),
            by(3, "wardrobe"),
            Relation::NextTo
        ));
        assert!(!relation_holds(
            by(6, "toilet"),
            by(6, "bathtub"),
            Relation::On
        ));
    }
}
