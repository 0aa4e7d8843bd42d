//! The semantic vocabularies every stage shares: Matterport3D region labels for rooms and the
//! mpcat40 categories for surfaces and objects.
//!
//! The names are Matterport3D's own, so a room typed here, a room annotated in a `.house` file
//! and a room named in an instruction are the same string.

use serde::{Deserialize, Serialize};

/// A room type: one of Matterport3D's region labels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(into = "String", try_from = "String")]
pub enum RoomType {
    /// `a`: bathroom (with a bath or shower).
    Bathroom,
    /// `b`: bedroom.
    Bedroom,
    /// `c`: closet.
    Closet,
    /// `d`: dining room.
    DiningRoom,
    /// `e`: entryway/foyer/lobby.
    Entryway,
    /// `f`: family room.
    FamilyRoom,
    /// `g`: garage.
    Garage,
    /// `h`: hallway.
    Hallway,
    /// `i`: library.
    Library,
    /// `j`: laundry room/mudroom.
    LaundryRoom,
    /// `k`: kitchen.
    Kitchen,
    /// `l`: living room.
    LivingRoom,
    /// `m`: meeting room/conference room.
    MeetingRoom,
    /// `n`: lounge.
    Lounge,
    /// `o`: office.
    Office,
    /// `p`: porch/terrace/deck/driveway.
    Porch,
    /// `r`: rec room/game room.
    RecRoom,
    /// `s`: stairs.
    Stairs,
    /// `t`: toilet.
    Toilet,
    /// `u`: utility room/tool room.
    UtilityRoom,
    /// `v`: tv room.
    TvRoom,
    /// `w`: workout room/exercise room/gym.
    Gym,
    /// `x`: outdoor areas containing grass, plants, bushes, trees, etc.
    Outdoor,
    /// `y`: balcony.
    Balcony,
    /// `z`: other room.
    OtherRoom,
    /// `B`: bar.
    Bar,
    /// `C`: classroom.
    Classroom,
    /// `D`: dining booth.
    DiningBooth,
    /// `S`: spa/sauna.
    Spa,
    /// `Z`: junk (reflections of mirrors, random points floating in space, …).
    Junk,
    /// `-`: no label.
    Unlabeled,
}

impl RoomType {
    /// Every room type, in Matterport3D's label order.
    pub const ALL: [RoomType; 31] = [
        Self::Bathroom,
        Self::Bedroom,
        Self::Closet,
        Self::DiningRoom,
        Self::Entryway,
        Self::FamilyRoom,
        Self::Garage,
        Self::Hallway,
        Self::Library,
        Self::LaundryRoom,
        Self::Kitchen,
        Self::LivingRoom,
        Self::MeetingRoom,
        Self::Lounge,
        Self::Office,
        Self::Porch,
        Self::RecRoom,
        Self::Stairs,
        Self::Toilet,
        Self::UtilityRoom,
        Self::TvRoom,
        Self::Gym,
        Self::Outdoor,
        Self::Balcony,
        Self::OtherRoom,
        Self::Bar,
        Self::Classroom,
        Self::DiningBooth,
        Self::Spa,
        Self::Junk,
        Self::Unlabeled,
    ];

    /// The one-letter label of Matterport3D `.house` files.
    pub fn label(self) -> char {
        match self {
            Self::Bathroom => 'a',
            Self::Bedroom => 'b',
            Self::Closet => 'c',
            Self::DiningRoom => 'd',
            Self::Entryway => 'e',
            Self::FamilyRoom => 'f',
            Self::Garage => 'g',
            Self::Hallway => 'h',
            Self::Library => 'i',
            Self::LaundryRoom => 'j',
            Self::Kitchen => 'k',
            Self::LivingRoom => 'l',
            Self::MeetingRoom => 'm',
            Self::Lounge => 'n',
            Self::Office => 'o',
            Self::Porch => 'p',
            Self::RecRoom => 'r',
            Self::Stairs => 's',
            Self::Toilet => 't',
            Self::UtilityRoom => 'u',
            Self::TvRoom => 'v',
            Self::Gym => 'w',
            Self::Outdoor => 'x',
            Self::Balcony => 'y',
            Self::OtherRoom => 'z',
            Self::Bar => 'B',
            Self::Classroom => 'C',
            Self::DiningBooth => 'D',
            Self::Spa => 'S',
            Self::Junk => 'Z',
            Self::Unlabeled => '-',
        }
    }

    /// The room type of a one-letter Matterport3D label.
    pub fn from_label(label: char) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.label() == label)
    }

    /// The name used everywhere in text (ground truth, scene graphs, instructions).
    pub fn name(self) -> &'static str {
        match self {
            Self::Bathroom => "bathroom",
            Self::Bedroom => "bedroom",
            Self::Closet => "closet",
            Self::DiningRoom => "dining room",
            Self::Entryway => "entryway",
            Self::FamilyRoom => "family room",
            Self::Garage => "garage",
            Self::Hallway => "hallway",
            Self::Library => "library",
            Self::LaundryRoom => "laundry room",
            Self::Kitchen => "kitchen",
            Self::LivingRoom => "living room",
            Self::MeetingRoom => "meeting room",
            Self::Lounge => "lounge",
            Self::Office => "office",
            Self::Porch => "porch",
            Self::RecRoom => "rec room",
            Self::Stairs => "stairs",
            Self::Toilet => "toilet",
            Self::UtilityRoom => "utility room",
            Self::TvRoom => "tv room",
            Self::Gym => "gym",
            Self::Outdoor => "outdoor area",
            Self::Balcony => "balcony",
            Self::OtherRoom => "other room",
            Self::Bar => "bar",
            Self::Classroom => "classroom",
            Self::DiningBooth => "dining booth",
            Self::Spa => "spa",
            Self::Junk => "junk",
            Self::Unlabeled => "unlabeled",
        }
    }

    /// The room type of a name as [`RoomType::name`] writes it (or a one-letter label).
    pub fn from_name(name: &str) -> Option<Self> {
        let mut chars = name.chars();
        if let (Some(c), None) = (chars.next(), chars.next()) {
            return Self::from_label(c);
        }
        Self::ALL.into_iter().find(|t| t.name() == name)
    }
}

impl From<RoomType> for String {
    fn from(t: RoomType) -> Self {
        t.name().to_string()
    }
}

impl TryFrom<String> for RoomType {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        Self::from_name(&s)
            .ok_or_else(|| format!("unknown room type {s:?} (expected a Matterport3D region name such as \"bedroom\" or a one-letter label)"))
    }
}

impl std::fmt::Display for RoomType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The 42 mpcat40 category names, indexed by their mpcat40 index (0 = void, 41 = unlabeled).
pub const MPCAT40: [&str; 42] = [
    "void",
    "wall",
    "floor",
    "chair",
    "door",
    "table",
    "picture",
    "cabinet",
    "cushion",
    "window",
    "sofa",
    "bed",
    "curtain",
    "chest_of_drawers",
    "plant",
    "sink",
    "stairs",
    "ceiling",
    "toilet",
    "stool",
    "towel",
    "mirror",
    "tv_monitor",
    "shower",
    "column",
    "bathtub",
    "counter",
    "fireplace",
    "lighting",
    "beam",
    "railing",
    "shelving",
    "blinds",
    "gym_equipment",
    "seating",
    "board_panel",
    "furniture",
    "appliances",
    "clothes",
    "objects",
    "misc",
    "unlabeled",
];

/// One colour (RGB) per mpcat40 category, distinct enough to tell categories apart in a
/// labelled point cloud or a top-down map.
const MPCAT40_COLOURS: [[u8; 3]; 42] = [
    [255, 255, 255],
    [174, 199, 232],
    [112, 128, 144],
    [152, 223, 138],
    [197, 176, 213],
    [255, 127, 14],
    [214, 39, 40],
    [31, 119, 180],
    [188, 189, 34],
    [255, 152, 150],
    [44, 160, 44],
    [227, 119, 194],
    [222, 158, 214],
    [148, 103, 189],
    [140, 162, 82],
    [132, 60, 57],
    [158, 218, 229],
    [156, 158, 222],
    [231, 150, 156],
    [99, 121, 57],
    [140, 86, 75],
    [219, 219, 141],
    [214, 97, 107],
    [206, 219, 156],
    [231, 186, 82],
    [57, 59, 121],
    [165, 81, 148],
    [173, 73, 74],
    [181, 207, 107],
    [82, 84, 163],
    [189, 158, 57],
    [196, 156, 148],
    [247, 182, 210],
    [107, 110, 207],
    [140, 109, 49],
    [123, 65, 115],
    [82, 84, 163],
    [23, 190, 207],
    [214, 39, 40],
    [158, 218, 229],
    [96, 108, 118],
    [0, 0, 0],
];

/// An mpcat40 category, stored as its index.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(into = "String", try_from = "String")]
pub struct Category(u8);

impl Category {
    /// `void`: no surface (a ray that hit nothing).
    pub const VOID: Category = Category(0);
    /// `wall`.
    pub const WALL: Category = Category(1);
    /// `floor`.
    pub const FLOOR: Category = Category(2);
    /// `door` (frames and leaves).
    pub const DOOR: Category = Category(4);
    /// `stairs`.
    pub const STAIRS: Category = Category(16);
    /// `ceiling`.
    pub const CEILING: Category = Category(17);
    /// `railing`.
    pub const RAILING: Category = Category(30);
    /// `unlabeled`.
    pub const UNLABELED: Category = Category(41);
    /// `misc`: what an unknown raw name becomes.
    pub const MISC: Category = Category(40);

    /// The category of an mpcat40 index (`None` above 41).
    pub fn from_index(index: u8) -> Option<Self> {
        ((index as usize) < MPCAT40.len()).then_some(Self(index))
    }

    /// The category of an mpcat40 name.
    pub fn from_name(name: &str) -> Option<Self> {
        MPCAT40
            .iter()
            .position(|n| *n == name)
            .map(|i| Self(i as u8))
    }

    /// The category of a raw Matterport3D object name (`coffee#table`, `kitchen cabinet`),
    /// by the table in `scenes/data/mpcat40_names.txt`: the whole name, else its last word,
    /// else its other words from the right; [`Category::MISC`] when nothing matches.
    pub fn from_raw_name(raw: &str) -> Self {
        let names = raw_names();
        let name = normalise_raw_name(raw);
        if let Some(&c) = names.get(name.as_str()) {
            return c;
        }
        name.split(' ')
            .rev()
            .find_map(|w| names.get(w).copied())
            .unwrap_or(Self::MISC)
    }

    /// The mpcat40 index.
    pub fn index(self) -> u8 {
        self.0
    }

    /// The mpcat40 name.
    pub fn name(self) -> &'static str {
        MPCAT40[self.0 as usize]
    }

    /// The category's palette colour.
    pub fn colour(self) -> [u8; 3] {
        MPCAT40_COLOURS[self.0 as usize]
    }

    /// Whether the category is part of the building rather than an object in it (walls,
    /// floors, ceilings, doors, windows, stairs, columns, beams, railings).
    pub fn is_structural(self) -> bool {
        matches!(self.0, 0 | 1 | 2 | 4 | 9 | 16 | 17 | 24 | 29 | 30 | 41)
    }
}

impl From<Category> for String {
    fn from(c: Category) -> Self {
        c.name().to_string()
    }
}

impl TryFrom<String> for Category {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        Self::from_name(&s).ok_or_else(|| {
            format!("unknown category {s:?} (expected an mpcat40 name such as \"chair\")")
        })
    }
}

impl std::fmt::Display for Category {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The raw-name table, parsed once; a malformed line or a name given twice is a bug in the
/// file, which the tests read.
fn raw_names() -> &'static std::collections::HashMap<String, Category> {
    static TABLE: std::sync::OnceLock<std::collections::HashMap<String, Category>> =
        std::sync::OnceLock::new();
    TABLE
        .get_or_init(|| parse_raw_names(RAW_NAMES).expect("scenes/data/mpcat40_names.txt is valid"))
}

/// The raw-name table's text.
const RAW_NAMES: &str = include_str!("../data/mpcat40_names.txt");

/// Lower case, `#` and `_` as blanks, single blanks.
fn normalise_raw_name(raw: &str) -> String {
    raw.to_lowercase()
        .replace(['#', '_'], " ")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

fn parse_raw_names(text: &str) -> Result<std::collections::HashMap<String, Category>, String> {
    let mut out = std::collections::HashMap::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let (category, names) = line
            .split_once(':')
            .ok_or_else(|| format!("line {}: expected `category: name, …`", n + 1))?;
        let c = Category::from_name(category.trim())
            .ok_or_else(|| format!("line {}: {category:?} is not an mpcat40 name", n + 1))?;
        for name in names.split(',') {
            let name = normalise_raw_name(name);
            if let Some(old) = out.insert(name.clone(), c) {
                return Err(format!(
                    "line {}: {name:?} is already {} (a name has one category)",
                    n + 1,
                    old.name()
                ));
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_names_map_by_phrase_then_head_word() {
        assert!(parse_raw_names(RAW_NAMES).is_ok());
        let c = |raw| Category::from_raw_name(raw).name();
        assert_eq!(c("coffee#table"), "table");
        assert_eq!(c("kitchen#cabinet"), "cabinet");
        assert_eq!(c("window#frame"), "window");
        assert_eq!(c("picture frame"), "picture");
        assert_eq!(c("Nightstand"), "chest_of_drawers");
        assert_eq!(c("sofa_chair"), "chair");
        assert_eq!(c("big#blue#thing"), "misc");
        assert!(parse_raw_names("chair: seat\nsofa: seat")
            .unwrap_err()
            .contains("already chair"));
        assert!(parse_raw_names("chairs: seat")
            .unwrap_err()
            .contains("not an mpcat40 name"));
    }

    #[test]
    fn room_labels_round_trip() {
        for t in RoomType::ALL {
            assert_eq!(RoomType::from_label(t.label()), Some(t));
            assert_eq!(RoomType::from_name(t.name()), Some(t));
        }
        assert_eq!(RoomType::from_name("k"), Some(RoomType::Kitchen));
        assert!(RoomType::from_name("ballroom").is_none());
    }

    #[test]
    fn categories_round_trip() {
        for (i, name) in MPCAT40.iter().enumerate() {
            let c = Category::from_name(name).unwrap();
            assert_eq!(c.index() as usize, i);
            assert_eq!(Category::from_index(i as u8), Some(c));
        }
        assert!(Category::from_index(42).is_none());
        assert!(Category::WALL.is_structural());
        assert!(!Category::from_name("sofa").unwrap().is_structural());
    }
}
