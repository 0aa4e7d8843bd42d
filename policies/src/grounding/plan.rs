//! An instruction read into an ordered plan: its landmarks (objects and rooms, in order, with
//! their sentence and any count, "the second door"), the turns it asks for, the first direction, going up or down the stairs,
//! the floor it names (REVERIE's "level 2"), where to stop (R2R) or what to find (REVERIE),
//! and the counts a length prior reads.

use super::lexicon::{Label, Lexicon};

/// One landmark of the instruction.
#[derive(Debug, Clone, PartialEq)]
pub struct Landmark {
    /// Its first token.
    pub start: usize,
    /// What it names.
    pub label: Label,
    /// The sentence it is in (0-based).
    pub sentence: usize,
    /// Which one of its kind it is, when the instruction counts ("the second door": 2).
    pub count: Option<usize>,
}

/// Which way the stairs go.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stairs {
    /// Up.
    Up,
    /// Down.
    Down,
    /// Stairs are named, with no direction.
    Any,
    /// No stairs.
    None,
}

/// The plan of one instruction.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Words (punctuation excluded).
    pub words: usize,
    /// Sentences with a word.
    pub sentences: usize,
    /// Sentences plus commas, `then`, and `and` before a verb of motion.
    pub clauses: usize,
    /// The landmarks, in order.
    pub landmarks: Vec<Landmark>,
    /// The first direction of the first sentence (`L`, `R`, `A` around, `S` straight, `N` none).
    pub first_direction: char,
    /// The turns, in order (`L`, `R`, `A`).
    pub turns: Vec<char>,
    /// Left turns asked for.
    pub lefts: usize,
    /// Right turns asked for.
    pub rights: usize,
    /// The stairs.
    pub stairs: Stairs,
    /// The level named (1 = lowest; −1 = the highest), if any.
    pub level: Option<i32>,
    /// Where to stop (R2R): an index into `landmarks`.
    pub target: Option<usize>,
    /// The room of the last sentence (R2R's goal room).
    pub goal_room: Option<String>,
    /// The object to find (REVERIE): an index into `landmarks`.
    pub object: Option<usize>,
    /// The first room named (REVERIE's room).
    pub object_room: Option<String>,
}

/// Verbs after which `and` starts a new clause.
const CLAUSE_VERBS: [&str; 12] = [
    "turn", "walk", "go", "take", "stop", "wait", "continue", "head", "enter", "exit", "make",
    "proceed",
];

/// Verbs before which a bare `back` means turning around.
const BACK_VERBS: [&str; 5] = ["turn", "go", "walk", "head", "come"];

/// A first direction must come within this many tokens of the start.
const FIRST_DIRECTION_TOKENS: usize = 14;

fn is_punct(t: &str) -> bool {
    matches!(t, "." | "," | ";" | ":" | "!" | "?")
}

fn ends_sentence(t: &str) -> bool {
    matches!(t, "." | "!" | "?" | ";")
}

impl Plan {
    /// Reads an instruction.
    pub fn read(lx: &Lexicon, instruction: &str) -> Self {
        let toks = lx.tokenize(instruction);
        let mut sentence_of = Vec::with_capacity(toks.len());
        let mut s = 0;
        for t in &toks {
            sentence_of.push(s);
            if ends_sentence(t) {
                s += 1;
            }
        }
        let words = toks.iter().filter(|t| !is_punct(t)).count();
        let mut with_words: Vec<usize> = toks
            .iter()
            .zip(&sentence_of)
            .filter(|(t, _)| !ends_sentence(t))
            .map(|(_, &s)| s)
            .collect();
        with_words.dedup();
        let sentences = with_words.len().max(1);
        let clauses = sentences
            + toks.iter().filter(|t| *t == "," || *t == "then").count()
            + toks
                .windows(2)
                .filter(|w| w[0] == "and" && CLAUSE_VERBS.contains(&w[1].as_str()))
                .count();
        let landmarks: Vec<Landmark> = lx
            .find_phrases(&toks)
            .into_iter()
            .map(|h| Landmark {
                start: h.start,
                sentence: sentence_of[h.start],
                count: h
                    .start
                    .checked_sub(1)
                    .and_then(|p| lx.ordinals.get(&toks[p]))
                    .and_then(|&n| usize::try_from(n).ok())
                    .filter(|&n| n >= 2),
                label: h.label,
            })
            .collect();

        // Directions: each phrase once, bearings first, then around, left, right, straight.
        let mut taken = vec![false; toks.len()];
        let mut events: Vec<(usize, char)> = Vec::new();
        for (code, phrases) in &lx.dirs {
            for (i, len) in Lexicon::occurrences(&toks, phrases) {
                if taken[i..i + len].iter().any(|&t| t) {
                    continue;
                }
                if *code == 'A'
                    && toks[i] == "back"
                    && !(i > 0 && BACK_VERBS.contains(&toks[i - 1].as_str()))
                {
                    continue;
                }
                taken[i..i + len].iter_mut().for_each(|t| *t = true);
                // A bearing ("the lamp on your left") takes its words from the turns but is
                // no turn.
                if *code != 'X' {
                    events.push((i, *code));
                }
            }
        }
        events.sort();
        let first_direction = events
            .iter()
            .find(|(i, _)| sentence_of[*i] == 0 && *i < FIRST_DIRECTION_TOKENS)
            .map_or('N', |e| e.1);
        let turns: Vec<char> = events
            .iter()
            .map(|e| e.1)
            .filter(|c| matches!(c, 'L' | 'R' | 'A'))
            .collect();
        let count = |c: char| events.iter().filter(|e| e.1 == c).count();

        let up = Lexicon::occurrences(&toks, &lx.up);
        let down = Lexicon::occurrences(&toks, &lx.down);
        let stairs = match (up.last(), down.last()) {
            (Some(_), None) => Stairs::Up,
            (None, Some(_)) => Stairs::Down,
            (Some(u), Some(d)) => {
                if u.0 > d.0 {
                    Stairs::Up
                } else {
                    Stairs::Down
                }
            }
            (None, None)
                if landmarks
                    .iter()
                    .any(|m| m.label == Label::Object("stairs".into())) =>
            {
                Stairs::Any
            }
            (None, None) => Stairs::None,
        };

        let mut level = None;
        for (i, t) in toks.iter().enumerate() {
            if !lx.level_nouns.contains(t) {
                continue;
            }
            let next = toks
                .get(i + 1)
                .filter(|n| !matches!(n.as_str(), "top" | "bottom" | "ground"));
            if let Some(v) = next.and_then(|n| lx.ordinals.get(n)) {
                level = Some(*v);
            } else if let Some(v) = i.checked_sub(1).and_then(|p| lx.ordinals.get(&toks[p])) {
                level = Some(*v);
            }
        }

        let is_object = |m: &Landmark| matches!(m.label, Label::Object(_));
        // R2R: the first object after the last stop word in its sentence (else its first
        // landmark); else the last object of the last sentence with a landmark.
        let mut target = None;
        if let Some(sp) = toks.iter().rposition(|t| lx.stop_words.contains(t)) {
            let after: Vec<usize> = (0..landmarks.len())
                .filter(|&k| landmarks[k].start > sp && landmarks[k].sentence == sentence_of[sp])
                .collect();
            target = after
                .iter()
                .copied()
                .find(|&k| is_object(&landmarks[k]))
                .or(after.first().copied());
        }
        if target.is_none() {
            if let Some(last) = landmarks.last() {
                let in_last: Vec<usize> = (0..landmarks.len())
                    .filter(|&k| landmarks[k].sentence == last.sentence)
                    .collect();
                target = in_last
                    .iter()
                    .rev()
                    .copied()
                    .find(|&k| is_object(&landmarks[k]))
                    .or(in_last.last().copied());
            }
        }
        // REVERIE: the first object after the first task verb that has one.
        let objects: Vec<usize> = (0..landmarks.len())
            .filter(|&k| is_object(&landmarks[k]))
            .collect();
        let object = toks
            .iter()
            .enumerate()
            .filter(|(_, t)| lx.action_verbs.contains(t))
            .find_map(|(a, _)| objects.iter().copied().find(|&k| landmarks[k].start > a))
            .or(objects.first().copied());
        let room_of = |m: &Landmark| match &m.label {
            Label::Room(r) => Some(r.clone()),
            Label::Object(_) => None,
        };
        let last_sentence = sentence_of.iter().copied().max().unwrap_or(0);
        let goal_room = landmarks
            .iter()
            .rev()
            .filter(|m| m.sentence == last_sentence)
            .find_map(room_of);
        let object_room = landmarks.iter().find_map(room_of);
        Self {
            words,
            sentences,
            clauses,
            landmarks,
            first_direction,
            lefts: count('L'),
            rights: count('R'),
            turns,
            stairs,
            level,
            target,
            goal_room,
            object,
            object_room,
        }
    }

    /// The label of the R2R target, if any.
    pub fn target_label(&self) -> Option<&Label> {
        self.target.map(|k| &self.landmarks[k].label)
    }

    /// The REVERIE object's concept, if any.
    pub fn object_concept(&self) -> Option<&str> {
        match self.object.map(|k| &self.landmarks[k].label) {
            Some(Label::Object(c)) => Some(c),
            _ => None,
        }
    }

    /// The length features: 1, ln(words + 1), sentences, clauses, objects, rooms, turns, and
    /// whether the stairs go somewhere.
    pub fn length_features(&self) -> [f64; 8] {
        let objects = self
            .landmarks
            .iter()
            .filter(|m| matches!(m.label, Label::Object(_)))
            .count();
        [
            1.0,
            (self.words as f64 + 1.0).ln(),
            self.sentences as f64,
            self.clauses as f64,
            objects as f64,
            (self.landmarks.len() - objects) as f64,
            self.turns.len() as f64,
            f64::from(u8::from(matches!(self.stairs, Stairs::Up | Stairs::Down))),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_r2r_instruction_becomes_a_plan() {
        let lx = Lexicon::embedded();
        let p = Plan::read(
            lx,
            "Turn left and walk up the stairs. Go past the couch into the kitchen. Stop by the fridge.",
        );
        assert_eq!(p.first_direction, 'L');
        assert_eq!(p.turns, ['L']);
        assert_eq!(p.stairs, Stairs::Up);
        assert_eq!(p.sentences, 3);
        assert_eq!(
            p.target_label(),
            Some(&Label::Object("refrigerator".into())),
            "{p:?}"
        );
        assert_eq!(p.goal_room, None);
        let c = Plan::read(
            lx,
            "Walk past the second door and stop at the top of the stairs.",
        );
        assert_eq!(c.landmarks[0].count, Some(2), "{c:?}");
        assert!(c.landmarks[1..].iter().all(|m| m.count.is_none()));
        let r = Plan::read(lx, "Go to the bathroom on level 2 and clean the sink");
        assert_eq!(r.level, Some(2));
        assert_eq!(r.object_concept(), Some("sink"));
        assert_eq!(r.object_room.as_deref(), Some("bathroom"));
    }
}
