//! The grounding policy's vocabulary, as data (`policies/data/grounding/lexicon.json`):
//! object concepts (each with a parent, `coffee_table` → `table`, and its phrases), room
//! phrases, which objects say which room (`toilet` → bathroom), the phrases of directions,
//! of going up or down, stop words, the verbs of REVERIE's tasks, ordinals and plurals.
//!
//! The same tokenizer and phrase matcher read instructions and object names (a Matterport3D
//! raw name such as `kitchen#cabinet`, a procedural house's `coffee table`), so both land on
//! the same concepts.

use std::collections::{BTreeMap, HashMap};

use serde::Deserialize;
use spatialnav_scenes::Category;

use crate::error::{PolicyError, Result};

/// The embedded lexicon.
const LEXICON_JSON: &str = include_str!("../../data/grounding/lexicon.json");

/// What a phrase names.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Label {
    /// An object concept (`coffee_table`).
    Object(String),
    /// A room (`living_room`).
    Room(String),
}

/// A phrase found in a token list.
#[derive(Debug, Clone, PartialEq)]
pub struct Hit {
    /// The first token.
    pub start: usize,
    /// One past the last token.
    pub end: usize,
    /// What it names.
    pub label: Label,
}

#[derive(Debug, Deserialize)]
struct ObjectEntry {
    parent: Option<String>,
    phrases: Vec<String>,
}

#[derive(Debug, Deserialize)]
struct MatchScores {
    exact: f64,
    instr_parent: f64,
    obj_parent: f64,
    siblings: f64,
}

#[derive(Debug, Deserialize)]
struct LexiconFile {
    objects: BTreeMap<String, ObjectEntry>,
    rooms: BTreeMap<String, Vec<String>>,
    room_evidence: BTreeMap<String, BTreeMap<String, f64>>,
    mp3d_alias: BTreeMap<String, String>,
    mp3d_stop: Vec<String>,
    dirs: BTreeMap<String, Vec<String>>,
    up: Vec<String>,
    down: Vec<String>,
    stop_words: Vec<String>,
    action_verbs: Vec<String>,
    ordinals: BTreeMap<String, i32>,
    level_nouns: Vec<String>,
    irregular_plurals: BTreeMap<String, String>,
    match_scores: MatchScores,
}

/// The vocabulary, ready to match.
#[derive(Debug)]
pub struct Lexicon {
    phrases: HashMap<Vec<String>, Label>,
    longest: usize,
    parent: HashMap<String, String>,
    /// The rooms, in a fixed order (indices of room evidence).
    pub rooms: Vec<String>,
    room_evidence: HashMap<String, Vec<(usize, f64)>>,
    alias: HashMap<String, String>,
    name_stop: Vec<String>,
    /// Direction phrases (stemmed tokens) by code, in the order they are matched: `X` a
    /// landmark's bearing ("on your left": no turn), `A` around, `L`, `R`, `S` straight.
    pub dirs: Vec<(char, Vec<Vec<String>>)>,
    /// Phrases of going up (stemmed).
    pub up: Vec<Vec<String>>,
    /// Phrases of going down (stemmed).
    pub down: Vec<Vec<String>>,
    /// Words that mark the stopping place.
    pub stop_words: Vec<String>,
    /// REVERIE's task verbs (`clean`, `bring`, …).
    pub action_verbs: Vec<String>,
    /// Ordinals and level words → level number (−1: the highest).
    pub ordinals: HashMap<String, i32>,
    /// `level`, `floor`, `story`, `storey`.
    pub level_nouns: Vec<String>,
    irregular: HashMap<String, String>,
    scores: MatchScores,
    /// Per concept, the mpcat40 categories its name and phrases fall under (by the scenes'
    /// raw-name table, structural, `objects` and `misc` left out): what a detection known only
    /// by its category may be.
    categories: HashMap<String, Vec<Category>>,
}

impl Lexicon {
    /// The embedded lexicon (parsed once).
    pub fn embedded() -> &'static Lexicon {
        static LEXICON: std::sync::OnceLock<Lexicon> = std::sync::OnceLock::new();
        LEXICON.get_or_init(|| {
            Lexicon::parse(LEXICON_JSON).expect("the embedded grounding lexicon is valid")
        })
    }

    /// A lexicon from its JSON form.
    pub fn parse(text: &str) -> Result<Self> {
        let file: LexiconFile = serde_json::from_str(text)
            .map_err(|e| PolicyError::Setting(format!("grounding lexicon: not valid: {e}")))?;
        let irregular: HashMap<String, String> = file.irregular_plurals.into_iter().collect();
        let stem_phrase = |p: &str| -> Vec<String> {
            p.to_lowercase()
                .replace('-', " ")
                .split_whitespace()
                .map(|t| stem_with(&irregular, t))
                .collect()
        };
        let mut phrases = HashMap::new();
        let mut parent = HashMap::new();
        let vague = [
            Category::MISC,
            Category::from_name("objects").unwrap_or(Category::MISC),
        ];
        let categories = file
            .objects
            .iter()
            .map(|(concept, entry)| {
                let mut cats: Vec<Category> = std::iter::once(concept.replace('_', " "))
                    .chain(entry.phrases.iter().cloned())
                    .map(|p| Category::from_raw_name(&p))
                    .filter(|c| !c.is_structural() && !vague.contains(c))
                    .collect();
                cats.sort_unstable();
                cats.dedup();
                (concept.clone(), cats)
            })
            .collect();
        for (concept, entry) in &file.objects {
            if let Some(p) = &entry.parent {
                parent.insert(concept.clone(), p.clone());
            }
            let label = Label::Object(concept.clone());
            phrases.insert(stem_phrase(&concept.replace('_', " ")), label.clone());
            for p in &entry.phrases {
                phrases.insert(stem_phrase(p), label.clone());
            }
        }
        // Rooms last: a phrase that names both (`closet`, `bath`) is the room.
        for (room, list) in &file.rooms {
            for p in list {
                phrases.insert(stem_phrase(p), Label::Room(room.clone()));
            }
        }
        let rooms: Vec<String> = file.rooms.keys().cloned().collect();
        let room_index = |r: &str| rooms.iter().position(|x| x == r);
        let room_evidence = file
            .room_evidence
            .iter()
            .map(|(c, by_room)| {
                let list = by_room
                    .iter()
                    .filter_map(|(r, w)| Some((room_index(r)?, *w)))
                    .collect();
                (c.clone(), list)
            })
            .collect();
        let dirs = ['X', 'A', 'L', 'R', 'S']
            .into_iter()
            .map(|code| {
                let list = file
                    .dirs
                    .get(&code.to_string())
                    .map(|l| l.iter().map(|p| stem_phrase(p)).collect())
                    .unwrap_or_default();
                (code, list)
            })
            .collect();
        Ok(Self {
            longest: phrases.keys().map(Vec::len).max().unwrap_or(1),
            phrases,
            parent,
            room_evidence,
            rooms,
            alias: file.mp3d_alias.into_iter().collect(),
            name_stop: file.mp3d_stop,
            dirs,
            up: file.up.iter().map(|p| stem_phrase(p)).collect(),
            down: file.down.iter().map(|p| stem_phrase(p)).collect(),
            stop_words: file.stop_words,
            action_verbs: file.action_verbs,
            ordinals: file.ordinals.into_iter().collect(),
            level_nouns: file.level_nouns,
            irregular,
            scores: file.match_scores,
            categories,
        })
    }

    /// One token's singular form.
    pub fn stem(&self, word: &str) -> String {
        stem_with(&self.irregular, word)
    }

    /// An instruction as stemmed tokens: lower case, hyphens as blanks, punctuation
    /// (`.,;:!?`) as tokens of their own, every other character outside `[a-z0-9/']` a blank.
    pub fn tokenize(&self, text: &str) -> Vec<String> {
        let mut cleaned = String::with_capacity(text.len() + 16);
        for c in text.to_lowercase().chars() {
            match c {
                '.' | ',' | ';' | ':' | '!' | '?' => {
                    cleaned.push(' ');
                    cleaned.push(c);
                    cleaned.push(' ');
                }
                '/' => cleaned.push_str(" / "),
                'a'..='z' | '0'..='9' | '\'' => cleaned.push(c),
                _ => cleaned.push(' '),
            }
        }
        cleaned
            .split_whitespace()
            .filter(|t| *t != "'")
            .map(|t| self.stem(t))
            .collect()
    }

    /// Every phrase of the table in `tokens`, left to right, the longest match first.
    pub fn find_phrases(&self, tokens: &[String]) -> Vec<Hit> {
        let mut out = Vec::new();
        let mut i = 0;
        while i < tokens.len() {
            let hit = (1..=self.longest.min(tokens.len() - i))
                .rev()
                .find_map(|len| {
                    self.phrases.get(&tokens[i..i + len]).map(|label| Hit {
                        start: i,
                        end: i + len,
                        label: label.clone(),
                    })
                });
            match hit {
                Some(h) => {
                    i = h.end;
                    out.push(h);
                }
                None => i += 1,
            }
        }
        out
    }

    /// Where any of `phrases` occurs in `tokens`: (start, length), in order of start.
    pub fn occurrences(tokens: &[String], phrases: &[Vec<String>]) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for i in 0..tokens.len() {
            for p in phrases {
                if !p.is_empty() && tokens[i..].starts_with(p) {
                    out.push((i, p.len()));
                }
            }
        }
        out
    }

    /// The concepts an object's name names, head first, and the rooms it names
    /// (`kitchen#cabinet` → cabinet, kitchen). Names split on `#`, `_`, `/` and blanks;
    /// filler words (`small`, `part`, …) are dropped; a name the phrases miss is looked up
    /// whole, then by its last word, in the aliases.
    pub fn name_concepts(&self, name: &str) -> (Vec<String>, Vec<String>) {
        let tokens: Vec<String> = name
            .to_lowercase()
            .split(['#', '_', '/', ' '])
            .filter(|t| !t.is_empty())
            .map(|t| self.stem(t))
            .filter(|t| !self.name_stop.contains(t))
            .collect();
        let hits = self.find_phrases(&tokens);
        let mut objects: Vec<String> = hits
            .iter()
            .filter_map(|h| match &h.label {
                Label::Object(c) => Some(c.clone()),
                Label::Room(_) => None,
            })
            .collect();
        if objects.is_empty() {
            let whole = tokens.join(" ");
            if let Some(c) = self
                .alias
                .get(&whole)
                .or_else(|| tokens.last().and_then(|t| self.alias.get(t)))
            {
                objects.push(c.clone());
            }
        }
        let rooms = hits
            .into_iter()
            .filter_map(|h| match h.label {
                Label::Room(r) => Some(r),
                Label::Object(_) => None,
            })
            .collect();
        (objects, rooms)
    }

    /// How well an object of `concepts` matches the instruction's `concept`: exact, the
    /// instruction names its parent (`table` for a coffee table), the object is the
    /// instruction's parent, or siblings under one parent; 0 otherwise.
    pub fn concept_match(&self, concept: &str, concepts: &[String]) -> f64 {
        let s = &self.scores;
        let parent = |c: &str| self.parent.get(c).map(String::as_str);
        let mut best: f64 = 0.0;
        for oc in concepts {
            if oc == concept {
                return s.exact;
            }
            if parent(oc) == Some(concept) {
                best = best.max(s.instr_parent);
            } else if parent(concept) == Some(oc.as_str()) {
                best = best.max(s.obj_parent);
            } else if parent(concept).is_some() && parent(concept) == parent(oc) {
                best = best.max(s.siblings);
            }
        }
        best
    }

    /// How well an object known only by its mpcat40 `category` (a detection of a graph built
    /// from geometry) matches the instruction's `concept`: as an object that is the
    /// instruction's parent (a detected `cabinet` for "the tv stand") when the concept falls
    /// under that category; 0 otherwise.
    pub fn category_match(&self, concept: &str, category: Category) -> f64 {
        let under = self
            .categories
            .get(concept)
            .is_some_and(|c| c.contains(&category));
        if under {
            self.scores.obj_parent
        } else {
            0.0
        }
    }

    /// The rooms an object concept suggests, with weights in `[0, 1]`.
    pub fn room_evidence(&self, concept: &str) -> &[(usize, f64)] {
        self.room_evidence.get(concept).map_or(&[], Vec::as_slice)
    }

    /// The index of a room.
    pub fn room_index(&self, room: &str) -> Option<usize> {
        self.rooms.iter().position(|r| r == room)
    }

    /// The room a phrase names (a scene graph's room type name, `living room`), if any.
    pub fn room_named(&self, name: &str) -> Option<usize> {
        let tokens = self.tokenize(name);
        self.find_phrases(&tokens)
            .into_iter()
            .find_map(|h| match h.label {
                Label::Room(r) => self.room_index(&r),
                Label::Object(_) => None,
            })
    }
}

/// Plural stripping of one token: the irregular table, then `-ies` → `-y`, `-ches`/`-shes`/
/// `-sses`/`-xes` → drop `es`, then a final `s` unless `-ss`, `-us`, `-is`.
fn stem_with(irregular: &HashMap<String, String>, w: &str) -> String {
    if let Some(s) = irregular.get(w) {
        return s.clone();
    }
    let n = w.len();
    if n > 4 && w.ends_with("ies") {
        return format!("{}y", &w[..n - 3]);
    }
    if n > 4
        && ["ches", "shes", "sses", "xes"]
            .iter()
            .any(|e| w.ends_with(e))
    {
        return w[..n - 2].to_string();
    }
    if n > 3 && w.ends_with('s') && !["ss", "us", "is"].iter().any(|e| w.ends_with(e)) {
        return w[..n - 1].to_string();
    }
    w.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instructions_and_names_meet_on_concepts() {
        let lx = Lexicon::embedded();
        let t = lx.tokenize("Walk past the couches, then stop by the Coffee-Table.");
        assert_eq!(
            t,
            [
                "walk", "past", "the", "couch", ",", "then", "stop", "by", "the", "coffee",
                "table", "."
            ]
        );
        let hits = lx.find_phrases(&t);
        assert!(
            hits.iter()
                .any(|h| h.label == Label::Object("coffee_table".into())),
            "{hits:?}"
        );
        assert_eq!(lx.name_concepts("kitchen#cabinet").0, ["cabinet"]);
        // A room's name as an object name (Matterport3D's `closet`) says the room, and the
        // alias gives it an object too.
        assert_eq!(
            lx.name_concepts("closet"),
            (vec!["wardrobe".to_string()], vec!["closet".to_string()])
        );
        assert_eq!(
            lx.name_concepts("hallway#wall"),
            (vec![], vec!["hallway".to_string()])
        );
        assert_eq!(lx.concept_match("table", &["coffee_table".into()]), 0.8);
        assert_eq!(lx.concept_match("coffee_table", &["table".into()]), 0.6);
        assert_eq!(lx.concept_match("sofa", &["bed".into()]), 0.0);
        // A detection known only by its category: an `appliances` may be the stove.
        let cat = |n| Category::from_name(n).expect("an mpcat40 name");
        assert_eq!(lx.category_match("stove", cat("appliances")), 0.6);
        assert_eq!(lx.category_match("lamp", cat("lighting")), 0.6);
        assert_eq!(lx.category_match("stove", cat("cabinet")), 0.0);
        // Structural categories are never what an object concept falls under.
        assert_eq!(lx.category_match("ceiling_light", cat("ceiling")), 0.0);
        assert_eq!(lx.room_named("living room"), lx.room_index("living_room"));
    }
}
