//! Reading named numeric columns from a CSV file.
//!
//! The format people write by hand or export from a spreadsheet: a header line naming the columns,
//! then one row per line, fields separated by commas. Blank lines and lines starting with `#` are
//! skipped; surrounding spaces and Windows line endings are fine; extra columns are ignored. Every
//! problem names the file, the line and the column.

use std::fmt;
use std::path::Path;

/// The requested columns of a CSV file, in the order they were asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct Columns {
    /// One vector per requested column, all of the same length.
    pub values: Vec<Vec<f64>>,
    /// The 1-based line each row came from.
    pub lines: Vec<usize>,
}

impl Columns {
    /// Number of data rows.
    pub fn rows(&self) -> usize {
        self.lines.len()
    }
}

/// A CSV file that could not be read as the requested columns.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TableError {
    /// The file (or the origin given to [`parse_columns`]).
    pub file: String,
    /// 1-based line of the problem, where there is one.
    pub line: Option<usize>,
    /// The column concerned, where there is one.
    pub column: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for TableError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        write!(f, ": ")?;
        if let Some(column) = &self.column {
            write!(f, "column `{column}`: ")?;
        }
        write!(f, "{}", self.message)
    }
}

impl std::error::Error for TableError {}

/// Reads the columns `names` from the CSV file at `path`.
///
/// # Errors
///
/// As [`parse_columns`], or when the file cannot be read.
pub fn read_columns(path: impl AsRef<Path>, names: &[&str]) -> Result<Columns, TableError> {
    let path = path.as_ref();
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|err| TableError {
        file: origin.clone(),
        line: None,
        column: None,
        message: format!("cannot read the file: {err}"),
    })?;
    parse_columns(&text, &origin, names)
}

/// Parses the columns `names` from CSV text; `origin` names the text in errors.
///
/// # Errors
///
/// A [`TableError`] when there is no header, a requested column is missing from it, a row has a
/// different number of fields than the header, or a requested field is not a finite number.
///
/// ```
/// use limbfuse_io::table::parse_columns;
///
/// let text = "reference_m,measured_m\n1.0,1.07\n2.0,1.99\n";
/// let columns = parse_columns(text, "depth.csv", &["reference_m", "measured_m"])?;
/// assert_eq!(columns.values[1], vec![1.07, 1.99]);
///
/// let err = parse_columns("reference_m,measured_m\n1.0,abc\n", "depth.csv", &["measured_m"]);
/// assert_eq!(err.unwrap_err().to_string(), "depth.csv:2: column `measured_m`: `abc` is not a number");
/// # Ok::<(), limbfuse_io::table::TableError>(())
/// ```
pub fn parse_columns(text: &str, origin: &str, names: &[&str]) -> Result<Columns, TableError> {
    let error = |line: Option<usize>, column: Option<&str>, message: String| TableError {
        file: origin.to_string(),
        line,
        column: column.map(str::to_string),
        message,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));

    let (header_line, header) = lines.next().ok_or_else(|| {
        error(
            None,
            None,
            "the file is empty: expected a header line".into(),
        )
    })?;
    let header: Vec<&str> = header.split(',').map(str::trim).collect();
    let indices = names
        .iter()
        .map(|name| {
            header.iter().position(|h| h == name).ok_or_else(|| {
                error(
                    Some(header_line),
                    Some(name),
                    format!("missing from the header (found: {})", header.join(", ")),
                )
            })
        })
        .collect::<Result<Vec<_>, _>>()?;

    let mut columns = Columns {
        values: vec![Vec::new(); names.len()],
        lines: Vec::new(),
    };
    for (number, line) in lines {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != header.len() {
            return Err(error(
                Some(number),
                None,
                format!(
                    "{} fields, but the header has {}",
                    fields.len(),
                    header.len()
                ),
            ));
        }
        for (k, &index) in indices.iter().enumerate() {
            let field = fields[index];
            let value = field
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    error(
                        Some(number),
                        Some(names[k]),
                        format!("`{field}` is not a number"),
                    )
                })?;
            columns.values[k].push(value);
        }
        columns.lines.push(number);
    }
    Ok(columns)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_are_found_by_name_in_any_order() {
        let text = "# sweep\nmeasured_m, note_id, reference_m\r\n1.07, 3, 1.0\r\n\n1.99,4,2.0\n";
        let c = parse_columns(text, "x", &["reference_m", "measured_m"]).unwrap();
        assert_eq!(c.values, vec![vec![1.0, 2.0], vec![1.07, 1.99]]);
        assert_eq!(c.lines, vec![3, 5]);
        assert_eq!(c.rows(), 2);
    }

    #[test]
    fn a_missing_column_names_the_header_line() {
        let err =
            parse_columns("\n# c\nreference_m,z\n1,2\n", "f.csv", &["measured_m"]).unwrap_err();
        assert_eq!(err.line, Some(3));
        assert_eq!(err.column.as_deref(), Some("measured_m"));
        assert!(err.message.contains("reference_m, z"));
    }

    #[test]
    fn ragged_rows_and_bad_numbers_name_their_line() {
        let err = parse_columns("a,b\n1,2\n3\n", "f.csv", &["a"]).unwrap_err();
        assert_eq!((err.line, err.column.as_deref()), (Some(3), None));
        for bad in ["nan", "inf", "", "1.2.3", "-"] {
            let err = parse_columns(&format!("a,b\n1,2\n{bad},2\n"), "f.csv", &["a"]).unwrap_err();
            assert_eq!(
                (err.line, err.column.as_deref()),
                (Some(3), Some("a")),
                "{bad}"
            );
        }
    }

    #[test]
    fn an_empty_file_is_an_error() {
        assert!(
            parse_columns("", "f.csv", &["a"])
                .unwrap_err()
                .message
                .contains("empty")
        );
        assert!(parse_columns("# only\n\n", "f.csv", &["a"]).is_err());
    }

    #[test]
    fn a_header_only_file_has_no_rows() {
        assert_eq!(parse_columns("a\n", "f", &["a"]).unwrap().rows(), 0);
    }
}
