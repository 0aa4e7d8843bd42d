//! Prediction files in the leaderboard format, and their matching against a split's episodes.
//!
//! The format is the one the R2R and REVERIE leaderboards (and their official evaluators) read:
//!
//! ```json
//! [{"instr_id": "4332_0", "trajectory": [["<viewpoint>", 0.0, 0.0], ...], "predObjId": 215}]
//! ```
//!
//! `trajectory` lists every viewpoint the agent was at, start first, each as
//! `[viewpoint, heading, elevation]` (the evaluators read only the viewpoint; turning in place
//! repeats it). `predObjId` (REVERIE only, an integer or a string; `pred_objid` as VLN-DUET
//! writes it is accepted too) is the object the agent grounds.
//!
//! Matching follows the official evaluators: predictions whose `instr_id` is not an episode of
//! the split are ignored, and of several predictions for one `instr_id` only the first is
//! scored. Both are reported as warnings here, where the official scripts stay silent. Every
//! episode of the split must have a prediction unless a subset is asked for explicitly.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::error::{read_json, EnvError, Result};
use crate::task::episode::{Episode, EpisodeSet};
use crate::task::record::{kind, top_array, Record};

/// How many ids a warning or an error lists before it says "and N more".
const LISTED_IDS: usize = 10;

/// One agent's answer for one instruction.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// The instruction id (`<path_id>_<k>` for R2R, `<id>_<k>` for REVERIE).
    pub instr_id: String,
    /// The poses visited, start first: `(viewpoint, heading, elevation)`, angles in radians.
    pub trajectory: Vec<(String, f64, f64)>,
    /// The predicted object id (REVERIE), as text.
    pub pred_obj_id: Option<String>,
}

impl Prediction {
    /// A prediction from the visited viewpoints alone (heading and elevation 0).
    pub fn from_viewpoints<S: Into<String>>(
        instr_id: impl Into<String>,
        viewpoints: impl IntoIterator<Item = S>,
    ) -> Self {
        Self {
            instr_id: instr_id.into(),
            trajectory: viewpoints
                .into_iter()
                .map(|v| (v.into(), 0.0, 0.0))
                .collect(),
            pred_obj_id: None,
        }
    }

    /// The same prediction with a predicted object id.
    pub fn with_object(mut self, obj_id: impl Into<String>) -> Self {
        self.pred_obj_id = Some(obj_id.into());
        self
    }

    /// The visited viewpoints, in order, repeats included.
    pub fn viewpoints(&self) -> Vec<&str> {
        self.trajectory.iter().map(|(v, _, _)| v.as_str()).collect()
    }
}

/// The predictions of one file (or built in memory), in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictionSet {
    source: PathBuf,
    predictions: Vec<Prediction>,
}

impl PredictionSet {
    /// Predictions built in memory; `source` names them in messages (for example the run that
    /// produced them).
    pub fn new(source: impl Into<PathBuf>, predictions: Vec<Prediction>) -> Self {
        Self {
            source: source.into(),
            predictions,
        }
    }

    /// Reads a leaderboard prediction file.
    pub fn read(path: &Path) -> Result<Self> {
        let value = read_json(path)?;
        Self::from_value(path, &value)
    }

    /// Parses the text of a prediction file; `path` is only used in messages.
    pub fn from_json_str(path: &Path, text: &str) -> Result<Self> {
        let value: Value = serde_json::from_str(text).map_err(|source| EnvError::Json {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_value(path, &value)
    }

    /// Reads predictions from parsed JSON; `path` is only used in messages.
    pub fn from_value(path: &Path, value: &Value) -> Result<Self> {
        let items = top_array(path, value, "predictions")?;
        let predictions = items
            .iter()
            .enumerate()
            .map(|(i, item)| parse_prediction(path, i, item))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self::new(path, predictions))
    }

    /// Where the predictions came from.
    pub fn source(&self) -> &Path {
        &self.source
    }

    /// The predictions, in file order.
    pub fn predictions(&self) -> &[Prediction] {
        &self.predictions
    }

    /// The number of predictions.
    pub fn len(&self) -> usize {
        self.predictions.len()
    }

    /// Whether there is no prediction.
    pub fn is_empty(&self) -> bool {
        self.predictions.is_empty()
    }

    /// Pairs the predictions with the episodes of a split, in episode order.
    ///
    /// Unknown ids and repeated ids give warnings (the first prediction of an id is kept, as the
    /// official evaluators keep it). Episodes without a prediction are an error unless `subset`
    /// is set, in which case only the predicted episodes are paired. Pairing nothing at all is
    /// an error either way.
    pub fn match_episodes<'a>(
        &'a self,
        episodes: &'a EpisodeSet,
        subset: bool,
    ) -> Result<MatchedPredictions<'a>> {
        let mut first: HashMap<&str, usize> = HashMap::with_capacity(self.predictions.len());
        let mut unknown = Vec::new();
        let mut repeated = Vec::new();
        for (i, p) in self.predictions.iter().enumerate() {
            if episodes.get(&p.instr_id).is_none() {
                unknown.push(p.instr_id.as_str());
            } else if first.contains_key(p.instr_id.as_str()) {
                repeated.push(p.instr_id.as_str());
            } else {
                first.insert(p.instr_id.as_str(), i);
            }
        }
        let split = format!("{} {}", episodes.task.name(), episodes.split);
        let mut warnings = Vec::new();
        if !unknown.is_empty() {
            warnings.push(format!(
                "{}: {} prediction(s) have an instr_id that is not an episode of {split}; they are ignored: {}",
                self.source.display(),
                unknown.len(),
                list_ids(&unknown)
            ));
        }
        if !repeated.is_empty() {
            repeated.sort_unstable();
            repeated.dedup();
            warnings.push(format!(
                "{}: {} instr_id(s) are predicted more than once; the first prediction of each is scored and the later ones are ignored: {}",
                self.source.display(),
                repeated.len(),
                list_ids(&repeated)
            ));
        }
        let mut pairs = Vec::with_capacity(first.len());
        let mut missing = Vec::new();
        for e in &episodes.episodes {
            match first.get(e.instr_id.as_str()) {
                Some(&i) => pairs.push((e, &self.predictions[i])),
                None => missing.push(e.instr_id.as_str()),
            }
        }
        if !missing.is_empty() && !subset {
            return Err(EnvError::Predictions(format!(
                "{}: {} of {} episodes of {split} have no prediction: {} (score only the predicted episodes with the subset option)",
                self.source.display(),
                missing.len(),
                episodes.len(),
                list_ids(&missing)
            )));
        }
        if pairs.is_empty() {
            return Err(EnvError::Predictions(format!(
                "{}: none of its {} predictions is an episode of {split}",
                self.source.display(),
                self.predictions.len()
            )));
        }
        Ok(MatchedPredictions { pairs, warnings })
    }
}

/// Predictions paired with their episodes.
#[derive(Debug, Clone)]
pub struct MatchedPredictions<'a> {
    /// `(episode, its prediction)`, in the split's episode order.
    pub pairs: Vec<(&'a Episode, &'a Prediction)>,
    /// What was ignored, naming the ids.
    pub warnings: Vec<String>,
}

/// `a, b, c` or `a, b, … and 7 more`.
fn list_ids(ids: &[&str]) -> String {
    let shown = ids[..ids.len().min(LISTED_IDS)].join(", ");
    if ids.len() > LISTED_IDS {
        format!("{shown} and {} more", ids.len() - LISTED_IDS)
    } else {
        shown
    }
}

fn parse_prediction(path: &Path, index: usize, item: &Value) -> Result<Prediction> {
    let r = Record::new(path, index, item)?;
    let instr_id = r.str("instr_id")?.to_string();
    let r = r.named("instr_id", &instr_id);
    let steps = match r.get("trajectory") {
        None => return Err(r.error("missing field \"trajectory\"")),
        Some(Value::Array(steps)) => steps,
        Some(v) => {
            return Err(r.error(format!(
            "field \"trajectory\": expected an array of [viewpoint, heading, elevation], found {}",
            kind(v)
        )))
        }
    };
    if steps.is_empty() {
        // The official evaluators index trajectory[0]: an empty one is never valid.
        return Err(r.error(
            "field \"trajectory\": expected a non-empty array (the start viewpoint comes first)",
        ));
    }
    let trajectory = steps
        .iter()
        .enumerate()
        .map(|(k, step)| parse_step(&r, k, step))
        .collect::<Result<Vec<_>>>()?;
    let obj = match r.get("predObjId") {
        None => r.get("pred_objid"),
        some => some,
    };
    let pred_obj_id = match obj {
        None | Some(Value::Null) => None,
        Some(Value::String(s)) => Some(s.clone()),
        // Python's str() of an int: the official REVERIE evaluator compares str(predObjId).
        Some(Value::Number(n)) if n.is_i64() || n.is_u64() => Some(n.to_string()),
        Some(v) => {
            return Err(r.error(format!(
                "field \"predObjId\": expected an integer or a string object id, found {}",
                if v.is_number() {
                    "a non-integer number"
                } else {
                    kind(v)
                }
            )))
        }
    };
    Ok(Prediction {
        instr_id,
        trajectory,
        pred_obj_id,
    })
}

fn parse_step(r: &Record, k: usize, step: &Value) -> Result<(String, f64, f64)> {
    let field = format!("field \"trajectory\"[{k}]");
    let parts = step.as_array().ok_or_else(|| {
        r.error(format!(
            "{field}: expected [viewpoint, heading, elevation], found {}",
            kind(step)
        ))
    })?;
    if parts.is_empty() || parts.len() > 3 {
        return Err(r.error(format!(
            "{field}: expected [viewpoint, heading, elevation], found an array of {} element(s)",
            parts.len()
        )));
    }
    let viewpoint = parts[0].as_str().ok_or_else(|| {
        r.error(format!(
            "{field}[0]: expected a viewpoint id (a string), found {}",
            kind(&parts[0])
        ))
    })?;
    // The evaluators read only the viewpoint; angles, when given, must still be numbers.
    let angle = |i: usize, name: &str| -> Result<f64> {
        match parts.get(i) {
            None => Ok(0.0),
            Some(v) => v.as_f64().filter(|x| x.is_finite()).ok_or_else(|| {
                r.error(format!(
                    "{field}[{i}] ({name}): expected a finite number, found {}",
                    kind(v)
                ))
            }),
        }
    };
    Ok((
        viewpoint.to_string(),
        angle(1, "heading")?,
        angle(2, "elevation")?,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<PredictionSet> {
        PredictionSet::from_json_str(Path::new("preds.json"), text)
    }

    #[test]
    fn reads_the_leaderboard_format() {
        let set = parse(
            r#"[{"instr_id":"1_0","trajectory":[["a",0.5,0.0],["b",1.0,-0.5]],"predObjId":12},
                {"instr_id":"1_1","trajectory":[["a"]],"pred_objid":"7"},
                {"instr_id":"1_2","trajectory":[["a",0,0]],"predObjId":null}]"#,
        )
        .unwrap();
        assert_eq!(set.len(), 3);
        let p = &set.predictions()[0];
        assert_eq!(p.viewpoints(), vec!["a", "b"]);
        assert_eq!(p.trajectory[1], ("b".to_string(), 1.0, -0.5));
        assert_eq!(p.pred_obj_id.as_deref(), Some("12"));
        assert_eq!(set.predictions()[1].pred_obj_id.as_deref(), Some("7"));
        assert_eq!(set.predictions()[2].pred_obj_id, None);
    }

    #[test]
    fn malformed_records_name_file_record_and_field() {
        let cases = [
            ("{", "not valid JSON"),
            (r#"{"instr_id":"1_0"}"#, "top level"),
            (r#"[3]"#, "record 0: expected a JSON object"),
            (
                r#"[{"trajectory":[["a",0,0]]}]"#,
                "missing field \"instr_id\"",
            ),
            (
                r#"[{"instr_id":5,"trajectory":[["a",0,0]]}]"#,
                "field \"instr_id\": expected a string",
            ),
            (
                r#"[{"instr_id":"1_0"}]"#,
                "record 0 (instr_id 1_0): missing field \"trajectory\"",
            ),
            (
                r#"[{"instr_id":"1_0","trajectory":"a"}]"#,
                "field \"trajectory\": expected an array",
            ),
            (r#"[{"instr_id":"1_0","trajectory":[]}]"#, "non-empty"),
            (
                r#"[{"instr_id":"1_0","trajectory":["a"]}]"#,
                "field \"trajectory\"[0]: expected [viewpoint",
            ),
            (
                r#"[{"instr_id":"1_0","trajectory":[[3,0,0]]}]"#,
                "field \"trajectory\"[0][0]: expected a viewpoint id",
            ),
            (
                r#"[{"instr_id":"1_0","trajectory":[["a","x",0]]}]"#,
                "field \"trajectory\"[0][1] (heading)",
            ),
            (
                r#"[{"instr_id":"1_0","trajectory":[["a",0,0,0]]}]"#,
                "array of 4",
            ),
            (
                r#"[{"instr_id":"1_0","trajectory":[["a",0,0]],"predObjId":1.5}]"#,
                "field \"predObjId\"",
            ),
            (
                r#"[{"instr_id":"1_0","trajectory":[["a",0,0]],"predObjId":[1]}]"#,
                "found an array",
            ),
        ];
        for (text, expected) in cases {
            let e = parse(text).unwrap_err().to_string();
            assert!(
                e.contains("preds.json") && e.contains(expected),
                "{text}: {e}"
            );
        }
    }

    #[test]
    fn lists_are_shortened() {
        let ids: Vec<String> = (0..13).map(|i| i.to_string()).collect();
        let refs: Vec<&str> = ids.iter().map(String::as_str).collect();
        assert_eq!(list_ids(&refs[..2]), "0, 1");
        assert!(list_ids(&refs).ends_with("9 and 3 more"));
    }
}
