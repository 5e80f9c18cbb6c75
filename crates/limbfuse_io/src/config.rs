//! Reading a [`LimbFuseConfig`] from RON.
//!
//! A field left out takes its default; an unknown field, a value of the wrong type and a value out
//! of range are all errors that name the file, the line and the field:
//!
//! ```text
//! assets/limbfuse.ron:7:15: field `temperature.beta`: must be at least 0 and below 0.01 per °C
//! ```
//!
//! `Option` fields may be written bare (`motion_tau_s: 60.0`) or as `Some(60.0)`.

use std::fmt;
use std::path::Path;

use limbfuse::LimbFuseConfig;
use ron::extensions::Extensions;

/// A config file that could not be read, parsed or validated.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigFileError {
    /// The file (or the origin given to [`parse_config`]).
    pub file: String,
    /// 1-based line of the problem, where it could be placed.
    pub line: Option<usize>,
    /// 1-based column of the problem, where it could be placed.
    pub column: Option<usize>,
    /// Dotted path of the field concerned (`"facing.max_angle_deg"`), where known.
    pub field: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for ConfigFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
            if let Some(column) = self.column {
                write!(f, ":{column}")?;
            }
        }
        write!(f, ": ")?;
        if let Some(field) = &self.field {
            write!(f, "field `{field}`: ")?;
        }
        write!(f, "{}", self.message)
    }
}

impl std::error::Error for ConfigFileError {}

/// Parses and validates a config from RON text; `origin` names it in errors (usually the path).
///
/// # Errors
///
/// A [`ConfigFileError`] for RON that does not parse, an unknown field, a wrong type, or a value
/// out of range.
///
/// ```
/// use limbfuse_io::config::parse_config;
///
/// let config = parse_config("(facing: (max_angle_deg: 45.0))", "inline")?;
/// assert_eq!(config.facing.max_angle_deg, 45.0);
///
/// let err = parse_config("(\n  facing: (max_angle: 45.0),\n)", "my.ron").unwrap_err();
/// assert_eq!(err.line, Some(2));
/// assert_eq!(err.field.as_deref(), Some("facing.max_angle"));
/// # Ok::<(), limbfuse_io::config::ConfigFileError>(())
/// ```
pub fn parse_config(text: &str, origin: &str) -> Result<LimbFuseConfig, ConfigFileError> {
    parse_validated(text, origin, LimbFuseConfig::validate)
}

/// Parses RON into `T` and validates it, with errors that place the problem by line and field.
pub(crate) fn parse_validated<T: serde::de::DeserializeOwned>(
    text: &str,
    origin: &str,
    validate: impl FnOnce(&T) -> Result<(), limbfuse::ConfigError>,
) -> Result<T, ConfigFileError> {
    let options = ron::Options::default().with_default_extension(Extensions::IMPLICIT_SOME);
    let value: T = options.from_str(text).map_err(|err| {
        let start = &err.span.start;
        let offset = offset_of(text, start.line, start.col);
        let mut field = field_path_at(text, offset);
        if let ron::Error::NoSuchStructField { found, .. } = &err.code {
            // The scanner stops before the unknown key itself; name it.
            if field.last() != Some(found) {
                field.push(found.clone());
            }
        }
        ConfigFileError {
            file: origin.to_string(),
            line: Some(start.line),
            column: Some(start.col),
            field: (!field.is_empty()).then(|| field.join(".")),
            message: err.code.to_string(),
        }
    })?;
    validate(&value).map_err(|err| {
        let place = find_field(text, &err.field).map(|offset| line_col(text, offset));
        ConfigFileError {
            file: origin.to_string(),
            line: place.map(|p| p.0),
            column: place.map(|p| p.1),
            field: Some(err.field.clone()),
            message: err.reason.to_string(),
        }
    })?;
    Ok(value)
}

/// Reads a file for [`parse_validated`], or an error naming it.
pub(crate) fn read_text(path: &Path) -> Result<String, ConfigFileError> {
    std::fs::read_to_string(path).map_err(|err| ConfigFileError {
        file: path.display().to_string(),
        line: None,
        column: None,
        field: None,
        message: format!("cannot read the file: {err}"),
    })
}

/// Reads, parses and validates the config file at `path`.
///
/// # Errors
///
/// A [`ConfigFileError`] naming the file when it cannot be read, or as [`parse_config`].
pub fn load_config(path: impl AsRef<Path>) -> Result<LimbFuseConfig, ConfigFileError> {
    let path = path.as_ref();
    parse_config(&read_text(path)?, &path.display().to_string())
}

/// Writes `config` as pretty RON, the form `assets/limbfuse.ron` takes.
pub fn to_ron_string(config: &LimbFuseConfig) -> String {
    let pretty = ron::ser::PrettyConfig::new().struct_names(false);
    // Serialising plain numbers, strings and enums into a String cannot fail.
    ron::ser::to_string_pretty(config, pretty).unwrap_or_default()
}

/// Byte offset of a 1-based (line, column in characters) position.
fn offset_of(text: &str, line: usize, col: usize) -> usize {
    let line_start: usize = text
        .split_inclusive('\n')
        .take(line.saturating_sub(1))
        .map(str::len)
        .sum();
    let rest = &text[line_start.min(text.len())..];
    line_start
        + rest
            .char_indices()
            .nth(col.saturating_sub(1))
            .map_or(rest.len(), |(i, _)| i)
}

/// 1-based (line, column) of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = 1 + before.matches('\n').count();
    let column = 1 + before.rsplit('\n').next().map_or(0, |l| l.chars().count());
    (line, column)
}

/// The field path open at `offset`: the keys of the enclosing sections and the current key.
fn field_path_at(text: &str, offset: usize) -> Vec<String> {
    let mut path = Vec::new();
    scan_keys(text, |event| match event {
        KeyEvent::Key { .. } | KeyEvent::Open | KeyEvent::Close | KeyEvent::Separator => true,
        KeyEvent::Reached(at, current) => {
            if at >= offset {
                path = current;
                false
            } else {
                true
            }
        }
    });
    path
}

/// Byte offset of the key with this dotted path, e.g. `"facing.max_angle_deg"`.
///
/// Enum variants are not part of a path, so `joint_filter.smoothing` finds the key inside
/// `joint_filter: Holt((smoothing: …))`.
fn find_field(text: &str, dotted: &str) -> Option<usize> {
    find_nth_field(text, dotted, 0)
}

/// Byte offset of the `n`-th (from 0) key with this dotted path: in a list of structs, the key of
/// its `n`-th element that has one.
fn find_nth_field(text: &str, dotted: &str, n: usize) -> Option<usize> {
    let target: Vec<&str> = dotted.split('.').collect();
    let mut found = None;
    let mut seen = 0;
    scan_keys(text, |event| {
        if let KeyEvent::Key { path, offset } = event
            && path.iter().map(String::as_str).eq(target.iter().copied())
        {
            if seen == n {
                found = Some(offset);
                return false;
            }
            seen += 1;
        }
        true
    });
    found
}

/// The IMU placements of a map's entries (a trackers file's, a VMC map's), in order: each with
/// its own device id, or its index in the list where it gives none.
pub(crate) fn placements_in_order(
    entries: impl IntoIterator<Item = (Option<u32>, limbfuse::Side, limbfuse::Segment)>,
) -> Vec<limbfuse::ImuPlacement> {
    entries
        .into_iter()
        .enumerate()
        .map(|(i, (device_id, side, segment))| limbfuse::ImuPlacement {
            device_id: device_id.unwrap_or(i as u32),
            side,
            segment,
        })
        .collect()
}

/// What is wrong with one entry of a config file's list (a trackers file's tracker, a VMC map's
/// source): which entry (from 0), the field's dotted path, why, and anything more the file's
/// message can say.
pub(crate) struct EntryProblem {
    pub entry: usize,
    pub field: &'static str,
    pub reason: &'static str,
    pub detail: String,
}

impl EntryProblem {
    /// Entry `entry`'s `field`, and why.
    pub fn new(entry: usize, field: &'static str, reason: &'static str) -> EntryProblem {
        EntryProblem {
            entry,
            field,
            reason,
            detail: String::new(),
        }
    }

    /// The problem as a `validate` method reports it: the field and the reason.
    pub fn into_config_error(self) -> limbfuse::ConfigError {
        limbfuse::ConfigError {
            field: self.field.to_string(),
            reason: self.reason,
        }
    }
}

/// Parses RON into `T`, then places the first problem `problem` finds at its entry, as "entry N:
/// reason": at the `n`-th key `anchor` of the text, where `place` says (`(anchor, p.entry)` for a
/// key every entry has).
pub(crate) fn parse_entries<T: serde::de::DeserializeOwned>(
    text: &str,
    origin: &str,
    problem: impl FnOnce(&T) -> Option<EntryProblem>,
    place: impl FnOnce(&T, &EntryProblem) -> (&'static str, usize),
) -> Result<T, ConfigFileError> {
    let value: T = parse_validated(text, origin, |_| Ok(()))?;
    match problem(&value) {
        Some(p) => {
            let (anchor, n) = place(&value, &p);
            Err(error_at_nth(
                text,
                origin,
                anchor,
                n,
                p.field,
                format!("entry {}: {}{}", p.entry + 1, p.reason, p.detail),
            ))
        }
        None => Ok(value),
    }
}

/// An error about `field` placed at the `n`-th key `anchor` of `text` (the element of a list the
/// error is about), for problems a `&'static str` reason cannot name.
pub(crate) fn error_at_nth(
    text: &str,
    origin: &str,
    anchor: &str,
    n: usize,
    field: &str,
    message: String,
) -> ConfigFileError {
    let place = find_nth_field(text, anchor, n).map(|offset| line_col(text, offset));
    ConfigFileError {
        file: origin.to_string(),
        line: place.map(|p| p.0),
        column: place.map(|p| p.1),
        field: Some(field.to_string()),
        message,
    }
}

enum KeyEvent {
    /// A `key:` with its full path, at `offset`.
    Key {
        path: Vec<String>,
        offset: usize,
    },
    Open,
    Close,
    Separator,
    /// The scanner is at this offset, with this path open.
    Reached(usize, Vec<String>),
}

/// Walks RON text, skipping strings and comments, reporting keys and nesting. The visitor returns
/// `false` to stop.
fn scan_keys(text: &str, mut visit: impl FnMut(KeyEvent) -> bool) {
    let bytes = text.as_bytes();
    let mut open: Vec<Option<String>> = Vec::new();
    let mut pending: Option<String> = None;
    let current = |open: &Vec<Option<String>>, pending: &Option<String>| -> Vec<String> {
        open.iter()
            .flatten()
            .chain(pending.iter())
            .cloned()
            .collect()
    };
    let mut i = 0;
    while i < bytes.len() {
        if !visit(KeyEvent::Reached(i, current(&open, &pending))) {
            return;
        }
        let c = bytes[i];
        match c {
            b'/' if bytes.get(i + 1) == Some(&b'/') => {
                while i < bytes.len() && bytes[i] != b'\n' {
                    i += 1;
                }
            }
            b'/' if bytes.get(i + 1) == Some(&b'*') => {
                i += 2;
                while i + 1 < bytes.len() && !(bytes[i] == b'*' && bytes[i + 1] == b'/') {
                    i += 1;
                }
                i += 2;
            }
            b'"' => {
                i += 1;
                while i < bytes.len() && bytes[i] != b'"' {
                    i += if bytes[i] == b'\\' { 2 } else { 1 };
                }
                i += 1;
            }
            b'(' | b'[' | b'{' => {
                open.push(pending.take());
                if !visit(KeyEvent::Open) {
                    return;
                }
                i += 1;
            }
            b')' | b']' | b'}' => {
                open.pop();
                pending = None;
                if !visit(KeyEvent::Close) {
                    return;
                }
                i += 1;
            }
            b',' => {
                pending = None;
                if !visit(KeyEvent::Separator) {
                    return;
                }
                i += 1;
            }
            c if c.is_ascii_alphabetic() || c == b'_' => {
                let start = i;
                while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                    i += 1;
                }
                let mut j = i;
                while j < bytes.len() && bytes[j].is_ascii_whitespace() {
                    j += 1;
                }
                if bytes.get(j) == Some(&b':') {
                    let name = text[start..i].to_string();
                    let mut path = current(&open, &None);
                    path.push(name.clone());
                    pending = Some(name);
                    if !visit(KeyEvent::Key {
                        path,
                        offset: start,
                    }) {
                        return;
                    }
                    i = j + 1;
                }
            }
            _ => i += 1,
        }
    }
    visit(KeyEvent::Reached(text.len(), current(&open, &pending)));
}

#[cfg(test)]
mod tests {
    use super::*;
    use limbfuse::joint_filter::{HoltConfig, JointFilterConfig};

    #[test]
    fn an_empty_config_is_the_default() {
        assert_eq!(parse_config("()", "x").unwrap(), LimbFuseConfig::default());
    }

    #[test]
    fn the_default_round_trips_through_ron() {
        let mut config = LimbFuseConfig {
            joint_filter: JointFilterConfig::Holt(HoltConfig::smoothed()),
            ..LimbFuseConfig::default()
        };
        config.gyro_bias.motion_tau_s = Some(60.0);
        let text = to_ron_string(&config);
        assert_eq!(parse_config(&text, "x").unwrap(), config);
    }

    #[test]
    fn the_mounting_is_read_by_name_and_a_wrong_one_named_with_its_line() {
        let c = parse_config("(fusion: (mounting: Find))", "x").unwrap();
        assert_eq!(c.fusion.mounting, limbfuse::mounting::Mounting::Find);
        let err = parse_config(
            "(\n  fusion: (\n    mounting: Sideways,\n  ),\n)",
            "cfg.ron",
        )
        .unwrap_err()
        .to_string();
        assert!(err.starts_with("cfg.ron:3:"), "{err}");
        assert!(err.contains("Sideways"), "{err}");
    }

    #[test]
    fn options_may_be_written_bare() {
        let c = parse_config("(gyro_bias: (motion_tau_s: 30.0))", "x").unwrap();
        assert_eq!(c.gyro_bias.motion_tau_s, Some(30.0));
    }

    #[test]
    fn an_unknown_field_is_named_with_its_line() {
        let text =
            "(\n    facing: (\n        max_angle_deg: 45.0,\n        max_std: 2.0,\n    ),\n)";
        let err = parse_config(text, "cfg.ron").unwrap_err();
        assert_eq!(err.line, Some(4));
        assert_eq!(err.field.as_deref(), Some("facing.max_std"));
        assert!(err.to_string().starts_with("cfg.ron:4:"), "{err}");
        assert!(
            err.message.contains("max_std_dev_deg"),
            "lists the valid fields: {err}"
        );
    }

    #[test]
    fn a_wrong_type_is_named_with_its_line() {
        let text = "(\n  depth: (enabled: true),\n  temperature: (beta: \"big\"),\n)";
        let err = parse_config(text, "cfg.ron").unwrap_err();
        assert_eq!(err.line, Some(3));
        assert_eq!(err.field.as_deref(), Some("temperature.beta"));
    }

    #[test]
    fn an_out_of_range_value_is_named_with_its_line() {
        let text =
            "(\n  // warmer sensor\n  temperature: (\n    t0_c: 25.0,\n    beta: -0.001,\n  ),\n)";
        let err = parse_config(text, "cfg.ron").unwrap_err();
        assert_eq!(err.field.as_deref(), Some("temperature.beta"));
        assert_eq!((err.line, err.column), (Some(5), Some(5)));
        assert!(
            err.to_string()
                .contains("cfg.ron:5:5: field `temperature.beta`"),
            "{err}"
        );
    }

    #[test]
    fn a_threshold_of_zero_is_rejected() {
        let err = parse_config("(facing: (max_std_dev_deg: 0.0))", "x").unwrap_err();
        assert_eq!(err.field.as_deref(), Some("facing.max_std_dev_deg"));
        assert_eq!(err.line, Some(1));
    }

    #[test]
    fn a_joint_filter_parameter_is_found_inside_its_variant() {
        let text = "(\n  joint_filter: Holt((\n    smoothing: 1.5,\n  )),\n)";
        let err = parse_config(text, "x").unwrap_err();
        assert_eq!(err.field.as_deref(), Some("joint_filter.smoothing"));
        assert_eq!(err.line, Some(3));
    }

    #[test]
    fn syntax_errors_give_a_position() {
        let err = parse_config("(\n  facing: (max_angle_deg: 45.0\n", "x").unwrap_err();
        assert!(err.line.is_some(), "{err}");
        let err = parse_config("", "x").unwrap_err();
        assert!(err.line.is_some(), "{err}");
    }

    #[test]
    fn strings_and_comments_do_not_confuse_the_locator() {
        let text = "(\n /* beta: 1 */ // beta: 2\n temperature: (beta: 0.5),\n)";
        let err = parse_config(text, "x").unwrap_err();
        assert_eq!(err.line, Some(3));
    }

    #[test]
    fn a_missing_file_is_named() {
        let err = load_config("/nonexistent/limbfuse.ron").unwrap_err();
        assert_eq!(err.file, "/nonexistent/limbfuse.ron");
        assert!(err.message.contains("cannot read"));
    }

    #[test]
    fn the_shipped_config_is_the_default() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/limbfuse.ron");
        assert_eq!(load_config(path).unwrap(), LimbFuseConfig::default());
    }
}
