//! How the text observations name objects: one setting ([`ObjectNames`]) and one function
//! ([`ObjectNamer::label`]) that every text goes through.
//!
//! Design note: an agent that reads the text panorama and the remote objects at the same step
//! must meet one vocabulary, or it cannot tell that "dresser" and "chests of drawers" are the
//! same thing. A scene graph built from a point cloud only knows mpcat40 categories, so the
//! category is the default vocabulary; a scene's own names ("dresser", "pillow") are the
//! other, used only for objects whose source has one. Names are shown with underscores as
//! spaces and made plural by one rule set ([`plural_name`]), for every vocabulary.

use std::collections::HashMap;

use spatialnav_scenes::{Category, GroundTruth};

use crate::error::{EnvError, Result};

/// Which words the text observations use for objects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ObjectNames {
    /// The mpcat40 category (`chest of drawers`, `cushion`): the scene graph's vocabulary,
    /// the only one a predicted graph has.
    #[default]
    Category,
    /// The scene's own name of the object (`dresser`, `pillow`) where its ground truth has
    /// one; the category for objects without a name and for every object of a predicted
    /// graph, whose objects are not the annotated ones.
    Name,
}

impl ObjectNames {
    /// `"category"` or `"name"`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "category" => Ok(Self::Category),
            "name" => Ok(Self::Name),
            other => Err(EnvError::Config(format!(
                "object_names {other:?}: expected category or name"
            ))),
        }
    }

    /// The setting as [`ObjectNames::parse`] reads it.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Category => "category",
            Self::Name => "name",
        }
    }
}

/// The display names of one scene's objects under one [`ObjectNames`] setting.
///
/// Objects are known by their id, which for ground truth is the instance id of the mesh and
/// of the ground-truth graph; an object it holds no name for is named by its category. A
/// category that says nothing of the object (`misc`, `unlabeled`: what a raw name outside
/// mpcat40 becomes, as many of a real scan's annotated objects do) gives way to the object's
/// own name under either setting: `picture`, not `misc`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ObjectNamer {
    /// The scene's names by object id.
    names: HashMap<u32, String>,
    /// Whether the scene's names replace every category, not only the uninformative ones.
    by_name: bool,
}

impl ObjectNamer {
    /// Every object named by its category (the namer of a predicted graph, whose objects are
    /// detections without names).
    pub fn categories() -> Self {
        Self::default()
    }

    /// The namer of `setting` over `(id, name)` pairs (blank names dropped, so those objects
    /// fall back to their category): under [`ObjectNames::Name`] the names replace the
    /// categories, under [`ObjectNames::Category`] only `misc` and `unlabeled`.
    pub fn new(setting: ObjectNames, names: impl IntoIterator<Item = (u32, String)>) -> Self {
        Self {
            names: names
                .into_iter()
                .filter(|(_, n)| !n.trim().is_empty())
                .map(|(id, n)| (id, n.trim().to_string()))
                .collect(),
            by_name: setting == ObjectNames::Name,
        }
    }

    /// The namer of `setting` for the objects of a scene's ground truth.
    pub fn of_ground_truth(setting: ObjectNames, truth: &GroundTruth) -> Self {
        Self::new(
            setting,
            truth.objects.iter().map(|o| (o.id, o.name.clone())),
        )
    }

    /// The display name of `count` objects like object `id` of `category`: the scene's name
    /// of `id` when this namer uses it (see [`ObjectNamer`]), else the category's mpcat40
    /// name, by
    /// [`plural_name`] (`chest_of_drawers`, 2 → `chests of drawers`).
    pub fn label(&self, id: u32, category: Category, count: usize) -> String {
        let uninformative = category == Category::MISC || category == Category::UNLABELED;
        let name = match self.names.get(&id) {
            Some(n) if self.by_name || uninformative => n.as_str(),
            _ => category.name(),
        };
        plural_name(name, count)
    }
}

/// Mass nouns: words whose form does not change in the plural (words already plural, such as
/// `stairs` and `clothes`, are caught by a rule of `plural_word`).
const INVARIANT: [&str; 7] = [
    "equipment",
    "furniture",
    "misc",
    "lighting",
    "shelving",
    "seating",
    "clothing",
];

/// The plural of one English word, by a small rule set:
///
/// - mass nouns ([`INVARIANT`]: `furniture`, `lighting`, `shelving`, …; other `-ing` words
///   count: `railings`, `paintings`) and words ending in an `s` that is not `-ss`, `-us` or
///   `-is` (`stairs`, `clothes`, `shelves`: already plural) stay as they are;
/// - words ending in `s`, `x`, `z`, `ch` or `sh` take `-es` (`bench` → `benches`,
///   `glass` → `glasses`);
/// - words ending in `-lf` take `-lves` (`shelf` → `shelves`);
/// - a consonant followed by `y` becomes `-ies` (`library` → `libraries`);
/// - every other word takes `-s` (`lamp` → `lamps`, `sofa` → `sofas`).
fn plural_word(word: &str) -> String {
    let already_plural =
        word.ends_with('s') && !["ss", "us", "is"].iter().any(|e| word.ends_with(e));
    if INVARIANT.contains(&word) || already_plural {
        return word.to_string();
    }
    if ["s", "x", "z", "ch", "sh"]
        .iter()
        .any(|e| word.ends_with(e))
    {
        return format!("{word}es");
    }
    if let Some(stem) = word.strip_suffix("lf") {
        return format!("{stem}lves");
    }
    let mut chars = word.chars().rev();
    if let (Some('y'), Some(before)) = (chars.next(), chars.next()) {
        if !"aeiou".contains(before) {
            return format!("{}ies", &word[..word.len() - 1]);
        }
    }
    format!("{word}s")
}

/// The display form of an object name (an mpcat40 category or a scene's name): underscores
/// become spaces (`tv_monitor` → `tv monitor`), and, when `count` is more than one, the name
/// is made plural — the head noun before ` of ` in a compound (`chest_of_drawers` →
/// `chests of drawers`), else the last word (`tv_monitor` → `tv monitors`, `gym_equipment`
/// stays), by the rules of `plural_word`.
pub fn plural_name(name: &str, count: usize) -> String {
    let spaced = name.replace('_', " ");
    if count <= 1 {
        return spaced;
    }
    if let Some((head, tail)) = spaced.split_once(" of ") {
        return format!("{} of {tail}", plural_name(head, count));
    }
    match spaced.rsplit_once(' ') {
        Some((first, last)) => format!("{first} {}", plural_word(last)),
        None => plural_word(&spaced),
    }
}

/// The display name of `count` objects of a category: [`ObjectNamer::label`] under
/// [`ObjectNames::Category`].
pub fn category_label(category: Category, count: usize) -> String {
    ObjectNamer::categories().label(0, category, count)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_setting_parses_and_names_its_values() {
        for s in [ObjectNames::Category, ObjectNames::Name] {
            assert_eq!(ObjectNames::parse(s.as_str()).unwrap(), s);
        }
        assert_eq!(ObjectNames::default(), ObjectNames::Category);
        let e = ObjectNames::parse("names").unwrap_err().to_string();
        assert!(
            e.contains("object_names") && e.contains("category or name"),
            "{e}"
        );
    }

    #[test]
    fn names_fall_back_to_the_category() {
        let drawers = Category::from_name("chest_of_drawers").unwrap();
        let names = [(7, "dresser".to_string()), (8, " ".to_string())];
        let by_name = ObjectNamer::new(ObjectNames::Name, names.clone());
        assert_eq!(by_name.label(7, drawers, 1), "dresser");
        assert_eq!(by_name.label(7, drawers, 2), "dressers");
        // A blank name and an unknown id are named by the category.
        assert_eq!(by_name.label(8, drawers, 1), "chest of drawers");
        assert_eq!(by_name.label(9, drawers, 2), "chests of drawers");
        let by_category = ObjectNamer::new(ObjectNames::Category, names);
        assert_eq!(by_category.label(7, drawers, 1), "chest of drawers");
    }

    #[test]
    fn a_category_that_says_nothing_gives_way_to_the_name() {
        let names = [(3, "picture".to_string()), (4, "stool".to_string())];
        for setting in [ObjectNames::Category, ObjectNames::Name] {
            let namer = ObjectNamer::new(setting, names.clone());
            assert_eq!(namer.label(3, Category::MISC, 1), "picture");
            assert_eq!(namer.label(4, Category::UNLABELED, 2), "stools");
            // Without a name, the category is all there is.
            assert_eq!(namer.label(5, Category::MISC, 1), "misc");
        }
        assert_eq!(
            ObjectNamer::categories().label(3, Category::MISC, 1),
            "misc"
        );
    }

    #[test]
    fn scene_names_pluralise() {
        for (one, many) in [
            ("bookshelf", "bookshelves"),
            ("storage shelf", "storage shelves"),
            ("shelves", "shelves"),
            ("window blinds", "window blinds"),
            ("glass", "glasses"),
            ("bus", "buses"),
            ("tv stand", "tv stands"),
            ("clothes rack", "clothes racks"),
        ] {
            assert_eq!(plural_name(one, 2), many);
        }
    }
}
