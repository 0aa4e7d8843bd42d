//! The faithfulness check: every fact an instruction's mentions state is true of its path in
//! the scene, and the text says it.

use super::instructions::{GeneratedInstruction, Mention};
use super::relations::relation_holds;
use super::route::{
    floor_name, floor_phrases, passage_between, relative_turn, room_name, side_of, turn_at, Passage,
};
use super::visibility::{perceivable, viewpoint_floor, viewpoint_room};
use spatialnav_scenes::Scene;

/// Whether `phrase` occurs in `text` (both lower case) between word boundaries.
fn contains_phrase(text: &str, phrase: &str) -> bool {
    if phrase.is_empty() {
        return false;
    }
    let bytes = text.as_bytes();
    let mut from = 0;
    while let Some(k) = text[from..].find(phrase) {
        let start = from + k;
        let end = start + phrase.len();
        let before = start == 0 || !bytes[start - 1].is_ascii_alphanumeric();
        let after = end == bytes.len() || !bytes[end].is_ascii_alphanumeric();
        if before && after {
            return true;
        }
        from = start + 1;
        while !text.is_char_boundary(from) {
            from += 1;
        }
    }
    false
}

/// Checks that an instruction states only what is true of the path, in the scene:
///
/// - a room mentioned at a step is the room of the path's viewpoint at that step, and its
///   name is in the text;
/// - an object mentioned at a step exists, stands in the room the text places it in, is seen
///   from the viewpoint at that step ([`MIN_HITS`](super::visibility::MIN_HITS)) or is within
///   [`NEAR_DISTANCE`](super::visibility::NEAR_DISTANCE) of it, lies on the side stated, and
///   its name is in the text;
/// - a relation holds between the two boxes and its word is in the text;
/// - a floor mentioned at a step is the floor of the viewpoint there, named in the text;
/// - a turn at a step is the turn the path makes there (from the start heading at step 0),
///   with its word in the text;
/// - a passage at a step is how the rooms of steps `step − 1` and `step` are joined, and the
///   text speaks of a door only when it mentions a passage through a door;
/// - exactly one stop, at the last step, described by a room or an object mention there.
pub fn check_faithful(
    scene: &Scene,
    path: &[usize],
    instruction: &GeneratedInstruction,
    visible: &[Vec<(u32, usize)>],
) -> Result<(), String> {
    let n = path.len();
    if n == 0 {
        return Err("the path is empty".into());
    }
    if let Some(&v) = path.iter().find(|&&v| v >= scene.graph.len()) {
        return Err(format!(
            "path viewpoint {v} is not a viewpoint of the graph ({} viewpoints)",
            scene.graph.len()
        ));
    }
    let text = instruction.text.to_lowercase();
    if text.trim().is_empty() {
        return Err("the instruction is empty".into());
    }
    let heading = instruction.heading;
    let vp_id = |step: usize| scene.graph.viewpoint(path[step]).id.clone();
    let mut stops = 0;
    let mut stop_described = false;
    let mut door_passage = false;
    for m in &instruction.mentions {
        let step = match *m {
            Mention::Room { step, .. }
            | Mention::Object { step, .. }
            | Mention::Floor { step, .. }
            | Mention::Turn { step, .. }
            | Mention::Passage { step, .. }
            | Mention::Stop { step } => Some(step),
            Mention::Relation { .. } => None,
        };
        if let Some(step) = step {
            if step >= n {
                return Err(format!(
                    "{m:?}: step {step} is past the path's end ({n} viewpoints)"
                ));
            }
            if step == n - 1 && matches!(m, Mention::Room { .. } | Mention::Object { .. }) {
                stop_described = true;
            }
        }
        match *m {
            Mention::Room { room, step } => {
                let here = viewpoint_room(scene, path[step]);
                if here != room {
                    return Err(format!(
                        "{m:?}: viewpoint {} at step {step} is in room {here} ({:?}), not room {room} ({:?})",
                        vp_id(step),
                        room_name(scene, here),
                        room_name(scene, room)
                    ));
                }
                let name = room_name(scene, room)
                    .ok_or_else(|| format!("{m:?}: room {room} has no name to mention"))?;
                if !contains_phrase(&text, name) {
                    return Err(format!(
                        "{m:?}: the text does not name the {name}: {:?}",
                        instruction.text
                    ));
                }
            }
            Mention::Object {
                object,
                step,
                room,
                side,
            } => {
                let o = scene
                    .ground_truth
                    .object(object)
                    .ok_or_else(|| format!("{m:?}: no object {object} in the scene"))?;
                if let Some(r) = room {
                    if o.room != r {
                        return Err(format!(
                            "{m:?}: the {} (object {object}) stands in room {}, not room {r}",
                            o.name, o.room
                        ));
                    }
                }
                if !perceivable(scene, visible, path[step], o) {
                    return Err(format!(
                        "{m:?}: the {} (object {object}) is neither seen from nor near viewpoint {} at step {step}",
                        o.name,
                        vp_id(step)
                    ));
                }
                if !contains_phrase(&text, &o.name.to_lowercase()) {
                    return Err(format!(
                        "{m:?}: the text does not name the {}: {:?}",
                        o.name, instruction.text
                    ));
                }
                if let Some(s) = side {
                    let actual = side_of(scene, path, heading, step, o);
                    if actual != s {
                        return Err(format!("{m:?}: the {} is {actual:?} of the direction of travel at step {step}, not {s:?}", o.name));
                    }
                }
            }
            Mention::Relation {
                object,
                anchor,
                relation,
            } => {
                let o = scene
                    .ground_truth
                    .object(object)
                    .ok_or_else(|| format!("{m:?}: no object {object}"))?;
                let a = scene
                    .ground_truth
                    .object(anchor)
                    .ok_or_else(|| format!("{m:?}: no object {anchor}"))?;
                if !relation_holds(o, a, relation) {
                    return Err(format!(
                        "{m:?}: the {} is not {relation:?} the {}",
                        o.name, a.name
                    ));
                }
                if !relation
                    .keywords()
                    .iter()
                    .any(|k| contains_phrase(&text, k))
                {
                    return Err(format!(
                        "{m:?}: the text states no {relation:?} relation: {:?}",
                        instruction.text
                    ));
                }
            }
            Mention::Floor { floor, step } => {
                let here = viewpoint_floor(scene, path[step]);
                if here != Some(floor) {
                    return Err(format!(
                        "{m:?}: viewpoint {} at step {step} is on floor {here:?}",
                        vp_id(step)
                    ));
                }
                if !floor_phrases(floor)
                    .iter()
                    .any(|p| contains_phrase(&text, p))
                {
                    return Err(format!(
                        "{m:?}: the text does not name the {}: {:?}",
                        floor_name(floor),
                        instruction.text
                    ));
                }
            }
            Mention::Turn { step, direction } => {
                if step + 1 >= n {
                    return Err(format!("{m:?}: no edge leaves the last step"));
                }
                let actual = turn_at(scene, path, heading, step);
                if actual != direction {
                    return Err(format!(
                        "{m:?}: the path turns {actual:?} at step {step} ({:.0}°)",
                        relative_turn(scene, path, heading, step).to_degrees()
                    ));
                }
                if !direction
                    .keywords()
                    .iter()
                    .any(|k| contains_phrase(&text, k))
                {
                    return Err(format!(
                        "{m:?}: the text has no word for {direction:?}: {:?}",
                        instruction.text
                    ));
                }
            }
            Mention::Passage { step, passage } => {
                if step == 0 {
                    return Err(format!("{m:?}: a passage needs a step before it"));
                }
                let (a, b) = (
                    viewpoint_room(scene, path[step - 1]),
                    viewpoint_room(scene, path[step]),
                );
                if a == b {
                    return Err(format!(
                        "{m:?}: steps {} and {step} are both in room {a}",
                        step - 1
                    ));
                }
                let actual = passage_between(scene, a, b);
                if actual != passage {
                    return Err(format!("{m:?}: rooms {a} and {b} are joined by {actual:?}"));
                }
                door_passage |= passage == Passage::Door;
            }
            Mention::Stop { step } => {
                stops += 1;
                if step != n - 1 {
                    return Err(format!("{m:?}: the path ends at step {}", n - 1));
                }
            }
        }
    }
    if stops != 1 {
        return Err(format!("expected one stop mention, found {stops}"));
    }
    if !stop_described {
        return Err(
            "the stop is described by neither a room nor an object at the last step".into(),
        );
    }
    let says_door = text
        .split(|c: char| !c.is_alphanumeric())
        .any(|w| matches!(w, "door" | "doors" | "doorway" | "doorways"));
    if says_door && !door_passage {
        return Err(format!(
            "the text speaks of a door but the path passes through none: {:?}",
            instruction.text
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::fixture;
    use super::super::instructions::{normalise, rxr_instruction};
    use super::super::route::TurnDirection;
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn path_of(scene: &Scene, steps: &[usize]) -> Vec<usize> {
        assert!(super::super::paths::follows_edges(&scene.graph, steps));
        steps.to_vec()
    }

    #[test]
    fn phrases_match_on_word_boundaries() {
        assert!(contains_phrase("go to the tv room.", "tv room"));
        assert!(!contains_phrase("go outdoors", "door"));
        assert!(contains_phrase("the bed, then", "bed"));
        assert!(!contains_phrase("the bedroom", "bed"));
        assert_eq!(normalise("Turn left,  then STOP."), "turn left then stop");
    }

    #[test]
    fn unfaithful_mentions_are_caught() {
        let scene = fixture::house();
        let visible = fixture::visible(&scene);
        let p = path_of(&scene, &[1, 2, 3, 13, 14, 15, 17]);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let good = rxr_instruction(&scene, &visible, &p, 0.0, &mut rng);
        check_faithful(&scene, &p, &good, &visible).unwrap();
        let with = |m: Mention, text: &str| GeneratedInstruction {
            text: format!("{} {text}", good.text),
            heading: 0.0,
            mentions: good.mentions.iter().copied().chain([m]).collect(),
        };
        // The kitchen is not on the path.
        let e = check_faithful(
            &scene,
            &p,
            &with(Mention::Room { room: 1, step: 2 }, "kitchen"),
            &visible,
        )
        .unwrap_err();
        assert!(e.contains("room"), "{e}");
        // The refrigerator is not seen from the stairs.
        let e = check_faithful(
            &scene,
            &p,
            &with(
                Mention::Object {
                    object: 1,
                    step: 3,
                    room: None,
                    side: None,
                },
                "refrigerator",
            ),
            &visible,
        )
        .unwrap_err();
        assert!(e.contains("neither seen"), "{e}");
        // The bathroom is on the second floor.
        let e = check_faithful(
            &scene,
            &p,
            &with(Mention::Floor { floor: 0, step: 6 }, "first floor"),
            &visible,
        )
        .unwrap_err();
        assert!(e.contains("floor"), "{e}");
        // A wrong turn.
        let wrong = match turn_at(&scene, &p, 0.0, 2) {
            TurnDirection::Left => TurnDirection::Right,
            _ => TurnDirection::Left,
        };
        let e = check_faithful(
            &scene,
            &p,
            &with(
                Mention::Turn {
                    step: 2,
                    direction: wrong,
                },
                "left right",
            ),
            &visible,
        )
        .unwrap_err();
        assert!(e.contains("turns"), "{e}");
        // A door where there is none: kitchen to dining room is open plan.
        let open = path_of(&scene, &[5, 6, 23, 8, 9]);
        let mut plain = rxr_instruction(&scene, &visible, &open, 0.0, &mut rng);
        check_faithful(&scene, &open, &plain, &visible).unwrap();
        plain.text.push_str(" Go through the door.");
        let e = check_faithful(&scene, &open, &plain, &visible).unwrap_err();
        assert!(e.contains("door"), "{e}");
        // Stop not at the end.
        let e =
            check_faithful(&scene, &p, &with(Mention::Stop { step: 2 }, ""), &visible).unwrap_err();
        assert!(e.contains("Stop"), "{e}");
        // A name that is not in the text.
        let mut renamed = good.clone();
        renamed.text = "Walk.".into();
        assert!(check_faithful(&scene, &p, &renamed, &visible).is_err());
    }
}
