//! Typed access to the fields of one JSON record, with errors that name the file, the record
//! and the field.

use std::path::Path;

use serde_json::{Map, Value};

use crate::error::{EnvError, Result};

/// One object of a JSON array, seen together with where it came from.
pub(crate) struct Record<'a> {
    path: &'a Path,
    name: String,
    obj: &'a Map<String, Value>,
}

impl<'a> Record<'a> {
    /// Wraps `value` (record number `index` of `path`), which must be a JSON object.
    pub fn new(path: &'a Path, index: usize, value: &'a Value) -> Result<Self> {
        let name = format!("record {index}");
        match value.as_object() {
            Some(obj) => Ok(Self { path, name, obj }),
            None => Err(EnvError::Format {
                path: path.to_path_buf(),
                record: name,
                message: format!("expected a JSON object, found {}", kind(value)),
            }),
        }
    }

    /// Adds an identifying field to the record's name, e.g. `record 3 (path_id 4332)`.
    pub fn named(mut self, label: &str, id: &str) -> Self {
        self.name = format!("{} ({label} {id})", self.name);
        self
    }

    /// An error about this record.
    pub fn error(&self, message: impl Into<String>) -> EnvError {
        EnvError::Format {
            path: self.path.to_path_buf(),
            record: self.name.clone(),
            message: message.into(),
        }
    }

    /// The raw value of a field.
    pub fn get(&self, field: &str) -> Option<&'a Value> {
        self.obj.get(field)
    }

    fn required(&self, field: &str) -> Result<&'a Value> {
        self.obj
            .get(field)
            .ok_or_else(|| self.error(format!("missing field {field:?}")))
    }

    /// A string field.
    pub fn str(&self, field: &str) -> Result<&'a str> {
        let v = self.required(field)?;
        v.as_str().ok_or_else(|| {
            self.error(format!(
                "field {field:?}: expected a string, found {}",
                kind(v)
            ))
        })
    }

    /// A finite number field.
    pub fn f64(&self, field: &str) -> Result<f64> {
        let v = self.required(field)?;
        v.as_f64().filter(|x| x.is_finite()).ok_or_else(|| {
            self.error(format!(
                "field {field:?}: expected a finite number, found {}",
                kind(v)
            ))
        })
    }

    /// A field holding a string or an integer, as text (ids are written either way).
    pub fn id(&self, field: &str) -> Result<String> {
        let v = self.required(field)?;
        match v {
            Value::String(s) => Ok(s.clone()),
            Value::Number(n) if n.is_i64() || n.is_u64() => Ok(n.to_string()),
            _ => Err(self.error(format!(
                "field {field:?}: expected a string or an integer id, found {}",
                kind(v)
            ))),
        }
    }

    /// A non-empty array of strings.
    pub fn str_array(&self, field: &str) -> Result<Vec<String>> {
        let v = self.required(field)?;
        let items = v.as_array().ok_or_else(|| {
            self.error(format!(
                "field {field:?}: expected an array of strings, found {}",
                kind(v)
            ))
        })?;
        if items.is_empty() {
            return Err(self.error(format!("field {field:?}: expected a non-empty array")));
        }
        items
            .iter()
            .enumerate()
            .map(|(k, s)| {
                s.as_str().map(str::to_string).ok_or_else(|| {
                    self.error(format!(
                        "field {field:?}[{k}]: expected a string, found {}",
                        kind(s)
                    ))
                })
            })
            .collect()
    }
}

/// A short name of a JSON value's kind, for error messages.
pub(crate) use spatialnav_scenes::error::json_kind as kind;

/// The elements of a top-level JSON array, or an error naming the file.
pub(crate) fn top_array<'a>(path: &Path, value: &'a Value, what: &str) -> Result<&'a Vec<Value>> {
    value.as_array().ok_or_else(|| EnvError::Format {
        path: path.to_path_buf(),
        record: "top level".into(),
        message: format!("expected a JSON array of {what}, found {}", kind(value)),
    })
}
