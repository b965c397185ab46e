//! A writer for OMPL's benchmark log format, so that a study's runs can be loaded by
//! `ompl_benchmark_statistics.py` into an SQLite database and browsed in Planner Arena
//! (<https://plannerarena.org>).
//!
//! # Where the grammar comes from
//!
//! OMPL writes the format in `ompl::tools::Benchmark::saveResultsToStream`
//! (`src/ompl/tools/benchmark/src/Benchmark.cpp`) and reads it in `readBenchmarkLog`
//! (`scripts/ompl_benchmark_statistics.py`, with its helpers `readLogValue`,
//! `readOptionalLogValue`, `readRequiredLogValue`, `readRequiredMultilineValue` and
//! `readOptionalMultilineValue`). This writer emits the lines in the order
//! `saveResultsToStream` does:
//!
//! ```text
//! <library> version <version>           the script keeps tokens 0 and -1; token 1 must be "version"
//! Experiment <name>                      token -1: the name is one word
//! <k> experiment properties              then k lines "<name> <TYPE> = <value>"
//! Running on <host>                      token -1: one word
//! Starting at <date>                     tokens 2.. joined by single spaces
//! <<<|                                   setup text, verbatim, up to a line starting "|>>>"
//! ...
//! |>>>
//! <<<|                                   CPU information, the same way (optional for the script)
//! ...
//! |>>>
//! <seed> is the random seed              token 0, for each number line below
//! <t> seconds per run                    the time limit (s)
//! <m> MB per run                         the memory limit (MB)
//! <n> runs per planner
//! <t> seconds spent to collect the data
//! <e> enum type[s]                       then e lines "<name>|<value 0>|<value 1>|..."
//! <p> planners                           then for each planner:
//! <planner name>                         the whole line
//! <c> common properties                  then c lines "<name> = <value>" (stored as text)
//! <k> properties for each run            then k lines "<name> <TYPE>"
//! <r> runs                               then r lines "<v1>; <v2>; ...; <vk>; "
//! .
//! ```
//!
//! In a run line every value is followed by `"; "` and an empty value is a missing one (the
//! script splits on `"; "`, drops the last piece, and stores an empty field, `nan` or `inf`
//! as NULL). A run property's name may hold spaces, which the script turns into `_`; the
//! resulting word becomes a column of the `runs` table, typed `BOOLEAN`, `INTEGER`, `REAL`
//! or `ENUM`. An `ENUM` value is an index into the enum type of the same name declared in
//! the header (OMPL declares `status`). The optional per-run progress data OMPL may write
//! before the `.` is not produced.
//!
//! After reading the logs the script always builds its views (`computeViews`), which select
//! the run columns `solved` and `time` and fail ("no such column") without them; Planner
//! Arena ranks planners by them too. OMPL writes `time REAL` (s) and `solved BOOLEAN` for
//! every run, and so must every planner here ([`REQUIRED_RUN_PROPERTIES`]).
//!
//! [`OmplLog::validate`] refuses what the script would misread or reject (a name with spaces
//! where it reads one token, a column name SQLite would not take, a line starting `|>>>`
//! inside a text block, a run with the wrong number of values, a missing `time` or `solved`,
//! ...); [`OmplLog::write`] validates first and writes nothing when validation fails.

use std::fmt;
use std::io::{self, Write};

/// The type of a property, as the log names it (and the SQLite column type the script
/// creates).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum PropType {
    /// `BOOLEAN`: written `1` or `0`.
    Boolean,
    /// `INTEGER`: a decimal integer.
    Integer,
    /// `REAL`: a decimal number.
    Real,
    /// `ENUM`: an index into the header's enum type of the same name.
    Enum,
}

impl PropType {
    /// The name in the log: `BOOLEAN`, `INTEGER`, `REAL`, `ENUM`.
    pub fn as_str(self) -> &'static str {
        match self {
            PropType::Boolean => "BOOLEAN",
            PropType::Integer => "INTEGER",
            PropType::Real => "REAL",
            PropType::Enum => "ENUM",
        }
    }
}

impl fmt::Display for PropType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A property value.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum PropValue {
    /// For a [`PropType::Boolean`] property.
    Bool(bool),
    /// For a [`PropType::Integer`] property.
    Int(i64),
    /// For a [`PropType::Real`] property. NaN and infinities are written as an empty field
    /// (the script stores `nan` and `inf` as NULL too).
    Real(f64),
    /// For a [`PropType::Enum`] property: the index of the value in its enum type.
    Enum(u32),
}

impl PropValue {
    /// The type of property this value belongs to.
    pub fn prop_type(&self) -> PropType {
        match self {
            PropValue::Bool(_) => PropType::Boolean,
            PropValue::Int(_) => PropType::Integer,
            PropValue::Real(_) => PropType::Real,
            PropValue::Enum(_) => PropType::Enum,
        }
    }
}

/// Writes the value as the log does; non-finite reals as nothing.
impl fmt::Display for PropValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            PropValue::Bool(b) => f.write_str(if b { "1" } else { "0" }),
            PropValue::Int(i) => write!(f, "{i}"),
            PropValue::Real(x) if x.is_finite() => write!(f, "{x}"),
            PropValue::Real(_) => Ok(()),
            PropValue::Enum(e) => write!(f, "{e}"),
        }
    }
}

/// An enum type declared in the header: the names of its values, in index order.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct OmplEnum {
    /// The name, equal to the (underscored) name of the `ENUM` properties that use it.
    pub name: String,
    /// The value names; a property value `i` means `values[i]`.
    pub values: Vec<String>,
}

/// One planner (configuration) of an experiment and its runs.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OmplPlanner {
    /// The planner's name (OMPL writes e.g. `geometric_RRTConnect`; Planner Arena strips the
    /// `geometric_` prefix).
    pub name: String,
    /// Settings shared by every run (`name = value` lines; the script keeps them as text).
    pub common: Vec<(String, String)>,
    /// The run properties: name and type, in column order.
    pub properties: Vec<(String, PropType)>,
    /// One row per run, one entry per property; `None` is a missing value.
    pub runs: Vec<Vec<Option<PropValue>>>,
}

/// An OMPL benchmark log: one experiment, its planners and their runs. Nothing in it is
/// measured here: the caller gives the date, host and times.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OmplLog {
    /// The producing library, one word (OMPL writes `OMPL`).
    pub library: String,
    /// Its version, one word.
    pub version: String,
    /// The experiment's name, one word (empty is written `NO_NAME`, as OMPL does).
    pub experiment: String,
    /// Experiment properties: name (letters, digits, `_`, `-`), type, value. Each becomes a
    /// column of the script's `experiments` table.
    pub experiment_properties: Vec<(String, PropType, PropValue)>,
    /// The host name, one word (empty is written `UNKNOWN`, as OMPL does).
    pub host: String,
    /// The start date, as the caller formats it (OMPL writes e.g. `2024-05-01 12:00:00`).
    pub date: String,
    /// Free text describing the setup (OMPL writes the problem and planner settings).
    pub setup: String,
    /// Free text describing the CPU.
    pub cpu: String,
    /// The random seed.
    pub seed: u64,
    /// Time limit per run (s).
    pub time_limit_s: f64,
    /// Memory limit per run (MB).
    pub memory_limit_mb: f64,
    /// Runs per planner requested.
    pub run_count: u64,
    /// Wall time spent collecting the data (s).
    pub total_time_s: f64,
    /// Enum types for `ENUM` properties.
    pub enums: Vec<OmplEnum>,
    /// The planners.
    pub planners: Vec<OmplPlanner>,
}

/// What makes a log unreadable by `ompl_benchmark_statistics.py`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OmplLogError {
    /// A field the script reads as one word is empty or holds whitespace.
    #[error("{field} must be one word (no whitespace), got {value:?}")]
    NotOneWord {
        /// Which field.
        field: String,
        /// Its value.
        value: String,
    },
    /// A name is not usable as the SQLite column the script makes of it.
    #[error("{field} {value:?} is not a usable column name: {why}")]
    BadName {
        /// Which field.
        field: String,
        /// Its value.
        value: String,
        /// What is wrong.
        why: &'static str,
    },
    /// A text breaks the line structure (a newline, a separator, a block terminator).
    #[error("{field} must not contain {what}, got {value:?}")]
    BadText {
        /// Which field.
        field: String,
        /// Its value.
        value: String,
        /// What it must not contain.
        what: &'static str,
    },
    /// A header number is negative or not finite.
    #[error("{field} must be finite and >= 0, got {value}")]
    BadNumber {
        /// Which field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A planner lacks one of the [`REQUIRED_RUN_PROPERTIES`] (or has it with another type).
    #[error("planner {planner:?} needs the run property \"{name} {ty}\"")]
    MissingProperty {
        /// The planner's name.
        planner: String,
        /// The property's name.
        name: &'static str,
        /// Its type.
        ty: PropType,
    },
    /// A run has a different number of values than its planner has properties.
    #[error("planner {planner:?} run {run} has {got} values for {expected} properties")]
    RunLength {
        /// The planner's name.
        planner: String,
        /// The run's index.
        run: usize,
        /// Number of values in the run.
        got: usize,
        /// Number of properties.
        expected: usize,
    },
    /// A value does not match its property's type, or an enum index is out of range.
    #[error("{field}: {why}")]
    BadValue {
        /// Which value.
        field: String,
        /// What is wrong.
        why: String,
    },
}

impl From<OmplLogError> for io::Error {
    fn from(e: OmplLogError) -> io::Error {
        io::Error::new(io::ErrorKind::InvalidInput, e)
    }
}

/// The run properties every planner must have: the script's views select them.
pub const REQUIRED_RUN_PROPERTIES: [(&str, PropType); 2] =
    [("time", PropType::Real), ("solved", PropType::Boolean)];

/// Columns the script's `experiments` table already has.
const EXPERIMENT_COLUMNS: [&str; 12] = [
    "id",
    "name",
    "totaltime",
    "timelimit",
    "memorylimit",
    "runcount",
    "version",
    "hostname",
    "cpuinfo",
    "date",
    "seed",
    "setup",
];

/// Columns the script's `runs` table already has.
const RUN_COLUMNS: [&str; 3] = ["id", "experimentid", "plannerid"];

/// The column name the script makes of a run property name: words joined by `_`.
pub fn run_column_name(name: &str) -> String {
    name.split_whitespace().collect::<Vec<_>>().join("_")
}

fn one_word(field: impl Fn() -> String, value: &str) -> Result<(), OmplLogError> {
    if value.is_empty() || value.chars().any(char::is_whitespace) {
        return Err(OmplLogError::NotOneWord {
            field: field(),
            value: value.to_string(),
        });
    }
    Ok(())
}

fn one_line(
    field: impl Fn() -> String,
    value: &str,
    forbidden: &[(&str, &'static str)],
) -> Result<(), OmplLogError> {
    let bad = [("\n", "a newline"), ("\r", "a carriage return")]
        .iter()
        .chain(forbidden)
        .find(|(s, _)| value.contains(s));
    match bad {
        Some(&(_, what)) => Err(OmplLogError::BadText {
            field: field(),
            value: value.to_string(),
            what,
        }),
        None => Ok(()),
    }
}

/// A column name: an ASCII letter or `_`, then letters, digits, `_`; not one of `reserved`.
fn column_name(
    field: impl Fn() -> String,
    column: &str,
    original: &str,
    reserved: &[&str],
) -> Result<(), OmplLogError> {
    let bad = |why| OmplLogError::BadName {
        field: field(),
        value: original.to_string(),
        why,
    };
    let mut chars = column.chars();
    match chars.next() {
        None => return Err(bad("it is empty")),
        Some(c) if !(c.is_ascii_alphabetic() || c == '_') => {
            return Err(bad("it must start with an ASCII letter or '_'"));
        }
        _ => {}
    }
    if !chars.all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(bad("only ASCII letters, digits and '_' are allowed"));
    }
    if reserved.iter().any(|r| r.eq_ignore_ascii_case(column)) {
        return Err(bad("the script's table already has this column"));
    }
    Ok(())
}

/// "a BOOLEAN", "an INTEGER", ...
fn article(ty: PropType) -> String {
    match ty {
        PropType::Integer | PropType::Enum => format!("an {ty}"),
        PropType::Boolean | PropType::Real => format!("a {ty}"),
    }
}

fn text_block(field: &'static str, value: &str) -> Result<(), OmplLogError> {
    if value.lines().any(|l| l.starts_with("|>>>")) {
        return Err(OmplLogError::BadText {
            field: field.to_string(),
            value: value.to_string(),
            what: "a line starting with \"|>>>\"",
        });
    }
    Ok(())
}

impl OmplLog {
    /// An empty log of experiment `experiment` started at `date`, from this crate
    /// (`library` `apf-arm`, its version), with no host, texts, limits or planners.
    pub fn new(experiment: impl Into<String>, date: impl Into<String>) -> OmplLog {
        OmplLog {
            library: env!("CARGO_PKG_NAME").to_string(),
            version: env!("CARGO_PKG_VERSION").to_string(),
            experiment: experiment.into(),
            experiment_properties: Vec::new(),
            host: String::new(),
            date: date.into(),
            setup: String::new(),
            cpu: String::new(),
            seed: 0,
            time_limit_s: 0.0,
            memory_limit_mb: 0.0,
            run_count: 0,
            total_time_s: 0.0,
            enums: Vec::new(),
            planners: Vec::new(),
        }
    }

    /// Check that the script would read back what [`OmplLog::write`] writes: see the
    /// [module documentation](self).
    pub fn validate(&self) -> Result<(), OmplLogError> {
        let f = |s: &str| {
            let s = s.to_string();
            move || s.clone()
        };
        one_word(f("library"), &self.library)?;
        one_word(f("version"), &self.version)?;
        if !self.experiment.is_empty() {
            one_word(f("experiment name"), &self.experiment)?;
        }
        if !self.host.is_empty() {
            one_word(f("host name"), &self.host)?;
        }
        one_line(f("date"), &self.date, &[])?;
        text_block("setup", &self.setup)?;
        text_block("cpu", &self.cpu)?;
        for (field, value) in [
            ("time limit", self.time_limit_s),
            ("memory limit", self.memory_limit_mb),
            ("total time", self.total_time_s),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(OmplLogError::BadNumber { field, value });
            }
        }
        for (k, (name, ty, value)) in self.experiment_properties.iter().enumerate() {
            let field = || format!("experiment property {k}");
            let column = name.replace('-', "_");
            column_name(field, &column, name, &EXPERIMENT_COLUMNS)?;
            if self.experiment_properties[..k]
                .iter()
                .any(|(n, _, _)| n.replace('-', "_") == column)
            {
                return Err(OmplLogError::BadName {
                    field: field(),
                    value: name.clone(),
                    why: "another experiment property has this column name",
                });
            }
            self.check_value(
                &format!("experiment property {name:?}"),
                &column,
                *ty,
                value,
            )?;
            if let PropValue::Real(x) = value
                && !x.is_finite()
            {
                // "name REAL = " has no value for the script to split off
                return Err(OmplLogError::BadValue {
                    field: format!("experiment property {name:?}"),
                    why: format!("an experiment property must be finite, got {x}"),
                });
            }
        }
        for (k, e) in self.enums.iter().enumerate() {
            let field = || format!("enum {k} name");
            one_word(field, &e.name)?;
            one_line(field, &e.name, &[("|", "'|'")])?;
            for (i, v) in e.values.iter().enumerate() {
                one_line(
                    || format!("enum {:?} value {i}", e.name),
                    v,
                    &[("|", "'|'")],
                )?;
            }
        }
        for (p, planner) in self.planners.iter().enumerate() {
            let pname = &planner.name;
            if pname.trim().is_empty() {
                return Err(OmplLogError::BadText {
                    field: format!("planner {p} name"),
                    value: pname.clone(),
                    what: "only whitespace",
                });
            }
            one_line(|| format!("planner {p} name"), pname, &[])?;
            for (name, value) in &planner.common {
                let field = || format!("planner {pname:?} common property {name:?}");
                one_line(field, name, &[(" = ", "\" = \"")])?;
                one_line(field, value, &[])?;
            }
            let mut columns: Vec<String> = Vec::with_capacity(planner.properties.len());
            for (name, ty) in &planner.properties {
                let field = || format!("planner {pname:?} run property");
                one_line(field, name, &[])?;
                let column = run_column_name(name);
                column_name(field, &column, name, &RUN_COLUMNS)?;
                if columns.contains(&column) {
                    return Err(OmplLogError::BadName {
                        field: field(),
                        value: name.clone(),
                        why: "another run property has this column name",
                    });
                }
                if *ty == PropType::Enum && !self.enums.iter().any(|e| e.name == column) {
                    return Err(OmplLogError::BadName {
                        field: field(),
                        value: name.clone(),
                        why: "an ENUM property needs an enum type of the same name",
                    });
                }
                columns.push(column);
            }
            for (name, ty) in REQUIRED_RUN_PROPERTIES {
                if !planner
                    .properties
                    .iter()
                    .any(|(n, t)| run_column_name(n) == name && *t == ty)
                {
                    return Err(OmplLogError::MissingProperty {
                        planner: pname.clone(),
                        name,
                        ty,
                    });
                }
            }
            for (r, run) in planner.runs.iter().enumerate() {
                if run.len() != planner.properties.len() {
                    return Err(OmplLogError::RunLength {
                        planner: pname.clone(),
                        run: r,
                        got: run.len(),
                        expected: planner.properties.len(),
                    });
                }
                for ((name, ty), value) in planner.properties.iter().zip(run) {
                    if let Some(value) = value {
                        let field = format!("planner {pname:?} run {r} property {name:?}");
                        self.check_value(&field, &run_column_name(name), *ty, value)?;
                    }
                }
            }
        }
        Ok(())
    }

    fn check_value(
        &self,
        field: &str,
        column: &str,
        ty: PropType,
        value: &PropValue,
    ) -> Result<(), OmplLogError> {
        if value.prop_type() != ty {
            return Err(OmplLogError::BadValue {
                field: field.to_string(),
                why: format!(
                    "{} value for {} property",
                    article(value.prop_type()),
                    article(ty)
                ),
            });
        }
        if let PropValue::Enum(i) = *value {
            let len = self
                .enums
                .iter()
                .find(|e| e.name == column)
                .map_or(0, |e| e.values.len());
            if i as usize >= len {
                return Err(OmplLogError::BadValue {
                    field: field.to_string(),
                    why: format!("enum index {i} out of range (enum {column:?} has {len} values)"),
                });
            }
        }
        Ok(())
    }

    /// Write the log (validated first: on a validation error nothing is written and the
    /// error has kind [`io::ErrorKind::InvalidInput`]). Lines end with `\n`.
    pub fn write(&self, w: &mut impl Write) -> io::Result<()> {
        self.validate()?;
        let name = if self.experiment.is_empty() {
            "NO_NAME"
        } else {
            &self.experiment
        };
        let host = if self.host.is_empty() {
            "UNKNOWN"
        } else {
            &self.host
        };
        writeln!(w, "{} version {}", self.library, self.version)?;
        writeln!(w, "Experiment {name}")?;
        writeln!(
            w,
            "{} experiment properties",
            self.experiment_properties.len()
        )?;
        for (name, ty, value) in &self.experiment_properties {
            writeln!(w, "{name} {ty} = {value}")?;
        }
        writeln!(w, "Running on {host}")?;
        writeln!(w, "Starting at {}", self.date)?;
        for block in [&self.setup, &self.cpu] {
            writeln!(w, "<<<|")?;
            w.write_all(block.as_bytes())?;
            if !block.is_empty() && !block.ends_with('\n') {
                writeln!(w)?;
            }
            writeln!(w, "|>>>")?;
        }
        writeln!(w, "{} is the random seed", self.seed)?;
        writeln!(w, "{} seconds per run", self.time_limit_s)?;
        writeln!(w, "{} MB per run", self.memory_limit_mb)?;
        writeln!(w, "{} runs per planner", self.run_count)?;
        writeln!(w, "{} seconds spent to collect the data", self.total_time_s)?;
        let plural = if self.enums.len() == 1 { "" } else { "s" };
        writeln!(w, "{} enum type{plural}", self.enums.len())?;
        for e in &self.enums {
            write!(w, "{}", e.name)?;
            for v in &e.values {
                write!(w, "|{v}")?;
            }
            writeln!(w)?;
        }
        writeln!(w, "{} planners", self.planners.len())?;
        for planner in &self.planners {
            writeln!(w, "{}", planner.name)?;
            writeln!(w, "{} common properties", planner.common.len())?;
            for (name, value) in &planner.common {
                writeln!(w, "{name} = {value}")?;
            }
            writeln!(w, "{} properties for each run", planner.properties.len())?;
            for (name, ty) in &planner.properties {
                writeln!(w, "{name} {ty}")?;
            }
            writeln!(w, "{} runs", planner.runs.len())?;
            for run in &planner.runs {
                for value in run {
                    if let Some(v) = value {
                        write!(w, "{v}")?;
                    }
                    write!(w, "; ")?;
                }
                writeln!(w)?;
            }
            writeln!(w, ".")?;
        }
        Ok(())
    }

    /// The log as a string (see [`OmplLog::write`]; the error is a validation error).
    pub fn to_log_string(&self) -> io::Result<String> {
        let mut buf = Vec::new();
        self.write(&mut buf)?;
        // every piece written is a `str`
        String::from_utf8(buf).map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    // -----------------------------------------------------------------------------------
    // A reader following `readBenchmarkLog` of OMPL's scripts/ompl_benchmark_statistics.py
    // line by line (non-MoveIt format, no progress data): what the script would store.
    // -----------------------------------------------------------------------------------

    #[derive(Debug, Clone, PartialEq)]
    struct Read {
        version: String,
        expname: String,
        /// column name -> (value text, type)
        expprops: Vec<(String, String, String)>,
        hostname: String,
        date: String,
        setup: String,
        cpuinfo: Option<String>,
        seed: String,
        timelimit: f64,
        memorylimit: f64,
        nrruns: i64,
        totaltime: f64,
        /// (name, value, description) rows of the `enums` table
        enums: Vec<(String, usize, String)>,
        planners: Vec<ReadPlanner>,
    }

    #[derive(Debug, Clone, PartialEq)]
    struct ReadPlanner {
        name: String,
        settings: String,
        /// (column, type)
        properties: Vec<(String, String)>,
        /// the values as the script hands them to SQLite (None = NULL)
        runs: Vec<Vec<Option<String>>>,
    }

    /// Python's `file.readline()` / `seek()` over a string.
    struct Lines<'a> {
        text: &'a str,
        pos: usize,
    }

    impl<'a> Lines<'a> {
        fn readline(&mut self) -> &'a str {
            let rest = &self.text[self.pos..];
            let end = rest.find('\n').map_or(rest.len(), |i| i + 1);
            self.pos += end;
            &rest[..end]
        }
    }

    /// Python's `tokens[i]` with negative indices.
    fn at<'b>(tokens: &[&'b str], i: isize) -> &'b str {
        let k = if i < 0 { tokens.len() as isize + i } else { i };
        tokens[usize::try_from(k).expect("index out of range (Python IndexError)")]
    }

    /// `readLogValue(filevar, desired_token_index, expected_tokens)`.
    fn read_log_value(
        f: &mut Lines<'_>,
        desired: isize,
        expected: &[(isize, &str)],
    ) -> Option<String> {
        let start = f.pos;
        let line = f.readline();
        let tokens: Vec<&str> = line.split_whitespace().collect();
        for &(i, t) in expected {
            if at(&tokens, i) != t {
                f.pos = start;
                return None;
            }
        }
        Some(at(&tokens, desired).to_string())
    }

    fn read_required(f: &mut Lines<'_>, desired: isize, expected: &[(isize, &str)]) -> String {
        read_log_value(f, desired, expected).expect("required value missing")
    }

    /// `readRequiredMultilineValue` / `readOptionalMultilineValue` (the script loops forever
    /// at end of file without the terminator: here that is a failed test).
    fn read_multiline(f: &mut Lines<'_>, required: bool) -> Option<String> {
        let start = f.pos;
        if !f.readline().starts_with("<<<|") {
            assert!(!required, "expected prefix <<<|");
            f.pos = start;
            return None;
        }
        let mut value = String::new();
        loop {
            let line = f.readline();
            assert!(!line.is_empty(), "end of file inside a <<<| block");
            if line.starts_with("|>>>") {
                return Some(value);
            }
            value.push_str(line);
        }
    }

    fn read_benchmark_log(text: &str) -> Read {
        let mut f = Lines { text, pos: 0 };
        let libname = read_log_value(&mut f, 0, &[(1, "version")]).unwrap_or("OMPL".into());
        f.pos = 0;
        let version = read_log_value(&mut f, -1, &[(1, "version")]).unwrap_or("0.0.0".into());
        let version = format!("{libname} {version}");
        let expname = read_required(&mut f, -1, &[(0, "Experiment")]);
        let nrexpprops: usize =
            read_log_value(&mut f, 0, &[(-2, "experiment"), (-1, "properties")])
                .map_or(0, |s| s.parse().unwrap());
        let mut expprops = Vec::new();
        for _ in 0..nrexpprops {
            let line = f.readline().trim();
            let entry: Vec<&str> = line.split(" = ").collect();
            let name_and_type: Vec<&str> = entry[0].split(' ').collect();
            let name = name_and_type[..name_and_type.len() - 1]
                .concat()
                .replace('-', "_");
            expprops.push((
                name,
                entry[1].to_string(),
                at(&name_and_type, -1).to_string(),
            ));
        }
        let hostname = read_required(&mut f, -1, &[(0, "Running")]);
        let line = f.readline();
        assert!(line.starts_with("Starting"), "expected prefix Starting");
        let date = line
            .split_whitespace()
            .skip(2)
            .collect::<Vec<_>>()
            .join(" ");
        let setup = read_multiline(&mut f, true).unwrap();
        let cpuinfo = read_multiline(&mut f, false);
        let seed = read_required(&mut f, 0, &[(-2, "random"), (-1, "seed")]);
        let timelimit = read_required(&mut f, 0, &[(-3, "seconds"), (-2, "per"), (-1, "run")]);
        let memorylimit = read_required(&mut f, 0, &[(-3, "MB"), (-2, "per"), (-1, "run")]);
        let nrruns = read_log_value(&mut f, 0, &[(-3, "runs"), (-2, "per"), (-1, "planner")])
            .map_or(-1, |s| s.parse().unwrap());
        let totaltime = read_required(&mut f, 0, &[(-3, "collect"), (-2, "the"), (-1, "data")]);
        let num_enums: usize =
            read_log_value(&mut f, 0, &[(-2, "enum")]).map_or(0, |s| s.parse().unwrap());
        let mut enums = Vec::new();
        for _ in 0..num_enums {
            let line = f.readline();
            let e: Vec<&str> = line[..line.len() - 1].split('|').collect();
            if !enums
                .iter()
                .any(|(n, _, _): &(String, usize, String)| n == e[0])
            {
                for j in 0..e.len() - 1 {
                    enums.push((e[0].to_string(), j, e[j + 1].to_string()));
                }
            }
        }
        let num_planners: usize = read_required(&mut f, 0, &[(-1, "planners")])
            .parse()
            .unwrap();
        let mut planners = Vec::new();
        for _ in 0..num_planners {
            let line = f.readline();
            let name = line[..line.len() - 1].to_string();
            let num_common: usize = f
                .readline()
                .split_whitespace()
                .next()
                .unwrap()
                .parse()
                .unwrap();
            let mut settings = String::new();
            for _ in 0..num_common {
                settings.push_str(f.readline());
                settings.push(';');
            }
            let num_properties: usize = f
                .readline()
                .split_whitespace()
                .next()
                .unwrap()
                .parse()
                .unwrap();
            let mut properties = Vec::new();
            for _ in 0..num_properties {
                let field: Vec<&str> = f.readline().split_whitespace().collect();
                let ty = at(&field, -1).to_string();
                properties.push((field[..field.len() - 1].join("_"), ty));
            }
            let num_runs: usize = f
                .readline()
                .split_whitespace()
                .next()
                .unwrap()
                .parse()
                .unwrap();
            let mut runs = Vec::new();
            for _ in 0..num_runs {
                let line = f.readline();
                let parts: Vec<&str> = line.split("; ").collect();
                let values: Vec<Option<String>> = parts[..parts.len() - 1]
                    .iter()
                    .map(|x| (!(x.is_empty() || *x == "nan" || *x == "inf")).then(|| x.to_string()))
                    .collect();
                // the INSERT has one placeholder per property
                assert_eq!(values.len(), num_properties, "run line {line:?}");
                runs.push(values);
            }
            let next = f.readline().trim().to_string();
            assert_eq!(next, ".", "progress data is not produced");
            planners.push(ReadPlanner {
                name,
                settings,
                properties,
                runs,
            });
        }
        assert_eq!(f.pos, text.len(), "nothing after the last planner");
        Read {
            version,
            expname,
            expprops,
            hostname,
            date,
            setup,
            cpuinfo,
            seed,
            timelimit: timelimit.parse().unwrap(),
            memorylimit: memorylimit.parse().unwrap(),
            nrruns,
            totaltime: totaltime.parse().unwrap(),
            enums,
            planners,
        }
    }

    /// A value text as SQLite would store it in a column of `ty`, back as a [`PropValue`].
    fn value_back(text: &str, ty: &str) -> PropValue {
        match ty {
            "BOOLEAN" => PropValue::Bool(match text {
                "1" => true,
                "0" => false,
                other => panic!("boolean {other:?}"),
            }),
            "INTEGER" => PropValue::Int(text.parse().unwrap()),
            "REAL" => PropValue::Real(text.parse().unwrap()),
            "ENUM" => PropValue::Enum(text.parse().unwrap()),
            other => panic!("type {other}"),
        }
    }

    fn sample_log() -> OmplLog {
        let status = OmplEnum {
            name: "status".into(),
            values: [
                "Unknown status",
                "Exact solution",
                "Timeout",
                "Local minimum",
            ]
            .map(String::from)
            .to_vec(),
        };
        let properties = vec![
            ("time".to_string(), PropType::Real),
            ("solved".to_string(), PropType::Boolean),
            ("graph states".to_string(), PropType::Integer),
            ("status".to_string(), PropType::Enum),
            ("solution length".to_string(), PropType::Real),
        ];
        let run = |t: f64, ok: bool, n: i64, s: u32, len: Option<f64>| {
            vec![
                Some(PropValue::Real(t)),
                Some(PropValue::Bool(ok)),
                Some(PropValue::Int(n)),
                Some(PropValue::Enum(s)),
                len.map(PropValue::Real),
            ]
        };
        OmplLog {
            library: "apf-arm".into(),
            version: "0.1.0".into(),
            experiment: "sphere".into(),
            experiment_properties: vec![
                (
                    "envelope-margin".into(),
                    PropType::Real,
                    PropValue::Real(0.005),
                ),
                (
                    "scenario_count".into(),
                    PropType::Integer,
                    PropValue::Int(3),
                ),
            ],
            host: "ci-runner-1".into(),
            date: "2025-01-31 12:00:00".into(),
            setup: "scenario = scenarios/sphere.toml\nrobot = assets/rocr6.urdf\n".into(),
            cpu: "2 cores, no newline at the end".into(),
            seed: 18_446_744_073_709_551_615,
            time_limit_s: 2.5,
            memory_limit_mb: 4096.0,
            run_count: 3,
            total_time_s: 12.345678901234567,
            enums: vec![status],
            planners: vec![
                OmplPlanner {
                    name: "geometric_improved-apf".into(),
                    common: vec![("d0".into(), "0.1".into()), ("mu".into(), "1".into())],
                    properties: properties.clone(),
                    runs: vec![
                        run(0.0123, true, 150, 1, Some(1.5)),
                        run(1e-7, false, -2, 3, None),
                        run(2.5, false, 0, 2, Some(f64::NAN)),
                    ],
                },
                OmplPlanner {
                    name: "geometric_RRTConnect".into(),
                    common: vec![],
                    properties: vec![
                        ("time".into(), PropType::Real),
                        ("solved".into(), PropType::Boolean),
                    ],
                    runs: vec![],
                },
            ],
        }
    }

    #[test]
    fn written_log_reads_back_as_the_script_reads_it() {
        let log = sample_log();
        let text = log.to_log_string().unwrap();
        let read = read_benchmark_log(&text);
        assert_eq!(read.version, "apf-arm 0.1.0");
        assert_eq!(read.expname, "sphere");
        assert_eq!(
            read.expprops,
            vec![
                ("envelope_margin".into(), "0.005".into(), "REAL".into()),
                ("scenario_count".into(), "3".into(), "INTEGER".into()),
            ]
        );
        assert_eq!(read.hostname, "ci-runner-1");
        assert_eq!(read.date, "2025-01-31 12:00:00");
        assert_eq!(read.setup, log.setup);
        assert_eq!(
            read.cpuinfo.as_deref(),
            Some("2 cores, no newline at the end\n")
        );
        assert_eq!(read.seed, "18446744073709551615");
        assert_eq!((read.timelimit, read.memorylimit), (2.5, 4096.0));
        assert_eq!(read.nrruns, 3);
        assert_eq!(
            read.totaltime, 12.345678901234567,
            "reals round-trip exactly"
        );
        assert_eq!(read.enums.len(), 4);
        assert_eq!(read.enums[3], ("status".into(), 3, "Local minimum".into()));
        assert_eq!(read.planners.len(), 2);
        for (p, planner) in log.planners.iter().zip(&read.planners) {
            assert_eq!(p.name, planner.name);
            let settings: String = p
                .common
                .iter()
                .map(|(n, v)| format!("{n} = {v}\n;"))
                .collect();
            assert_eq!(planner.settings, settings);
            let cols: Vec<(String, String)> = p
                .properties
                .iter()
                .map(|(n, t)| (run_column_name(n), t.to_string()))
                .collect();
            assert_eq!(planner.properties, cols);
            assert_eq!(planner.runs.len(), p.runs.len());
            for (run, read_run) in p.runs.iter().zip(&planner.runs) {
                for ((value, text), (_, ty)) in run.iter().zip(read_run).zip(&planner.properties) {
                    let back = text.as_deref().map(|t| value_back(t, ty));
                    let expect = match value {
                        Some(PropValue::Real(x)) if !x.is_finite() => None,
                        v => *v,
                    };
                    assert_eq!(back, expect);
                }
            }
        }
        assert_eq!(read.planners[0].properties[2].0, "graph_states");
        assert_eq!(read.planners[0].runs[1][4], None, "missing value is NULL");
        assert_eq!(read.planners[0].runs[2][4], None, "NaN is NULL");
    }

    #[test]
    fn written_log_line_by_line() {
        let text = sample_log().to_log_string().unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let expect_start = [
            "apf-arm version 0.1.0",
            "Experiment sphere",
            "2 experiment properties",
            "envelope-margin REAL = 0.005",
            "scenario_count INTEGER = 3",
            "Running on ci-runner-1",
            "Starting at 2025-01-31 12:00:00",
            "<<<|",
            "scenario = scenarios/sphere.toml",
            "robot = assets/rocr6.urdf",
            "|>>>",
            "<<<|",
            "2 cores, no newline at the end",
            "|>>>",
            "18446744073709551615 is the random seed",
            "2.5 seconds per run",
            "4096 MB per run",
            "3 runs per planner",
            "12.345678901234567 seconds spent to collect the data",
            "1 enum type",
            "status|Unknown status|Exact solution|Timeout|Local minimum",
            "2 planners",
            "geometric_improved-apf",
            "2 common properties",
            "d0 = 0.1",
            "mu = 1",
            "5 properties for each run",
            "time REAL",
            "solved BOOLEAN",
            "graph states INTEGER",
            "status ENUM",
            "solution length REAL",
            "3 runs",
            "0.0123; 1; 150; 1; 1.5; ",
            "0.0000001; 0; -2; 3; ; ",
            "2.5; 0; 0; 2; ; ",
            ".",
            "geometric_RRTConnect",
            "0 common properties",
            "2 properties for each run",
            "time REAL",
            "solved BOOLEAN",
            "0 runs",
            ".",
        ];
        assert_eq!(lines, expect_start);
        assert!(text.ends_with(".\n"));
    }

    #[test]
    fn empty_names_get_ompl_placeholders() {
        let mut log = OmplLog::new("", "2025-01-31 12:00:00");
        assert_eq!(log.library, "apf-arm");
        log.version = "1.2.3".into();
        let text = log.to_log_string().unwrap();
        let read = read_benchmark_log(&text);
        assert_eq!(
            (read.expname.as_str(), read.hostname.as_str()),
            ("NO_NAME", "UNKNOWN")
        );
        assert_eq!(
            (read.setup.as_str(), read.cpuinfo.as_deref()),
            ("", Some(""))
        );
        assert_eq!(read.enums, vec![]);
        assert_eq!(read.planners, vec![]);
        assert!(text.contains("\n0 enum types\n0 planners\n"));
    }

    #[test]
    fn unreadable_logs_are_refused_before_writing() {
        // `what` describes the change; the error message must contain `why`
        let check = |f: &dyn Fn(&mut OmplLog), what: &str| {
            let (what, why) = what.split_once(" => ").unwrap();
            let mut log = sample_log();
            f(&mut log);
            let mut out = Vec::new();
            let err = log.write(&mut out).unwrap_err();
            assert_eq!(err.kind(), io::ErrorKind::InvalidInput, "{what}");
            assert!(out.is_empty(), "{what}: nothing written");
            let msg = log.validate().unwrap_err().to_string();
            assert!(msg.contains(why), "{what}: {msg}");
        };
        check(
            &|l| l.experiment = "two words".into(),
            "experiment name with a space => experiment name must be one word",
        );
        check(
            &|l| l.host = "a\tb".into(),
            "host with a tab => host name must be one word",
        );
        check(
            &|l| l.library = String::new(),
            "empty library => library must be one word",
        );
        check(
            &|l| l.version = "1.0 beta".into(),
            "version with a space => version must be one word",
        );
        check(
            &|l| l.date = "2025\n01".into(),
            "date with a newline => date must not contain a newline",
        );
        check(
            &|l| l.setup = "a\n|>>> b\n".into(),
            "terminator in the setup => setup must not contain a line starting with",
        );
        check(
            &|l| l.cpu = "|>>>".into(),
            "terminator in the cpu text => cpu must not contain a line starting with",
        );
        check(
            &|l| l.time_limit_s = f64::NAN,
            "NaN time limit => time limit must be finite",
        );
        check(
            &|l| l.total_time_s = -1.0,
            "negative total time => total time must be finite",
        );
        check(
            &|l| l.memory_limit_mb = f64::INFINITY,
            "infinite memory limit => memory limit must be finite",
        );
        check(
            &|l| l.experiment_properties[0].0 = "seed".into(),
            "experiment property clashing with a column => table already has this column",
        );
        check(
            &|l| {
                l.experiment_properties.push((
                    "envelope_margin".into(),
                    PropType::Real,
                    PropValue::Real(1.0),
                ))
            },
            "experiment property clashing with another after - becomes _ => another experiment property has this column name",
        );
        check(
            &|l| l.experiment_properties[0].2 = PropValue::Real(f64::NAN),
            "NaN experiment property => must be finite, got NaN",
        );
        check(
            &|l| l.experiment_properties[1].2 = PropValue::Real(3.0),
            "type mismatch => REAL value for an INTEGER property",
        );
        check(
            &|l| l.enums[0].values[1] = "a|b".into(),
            "'|' in an enum value => must not contain '|'",
        );
        check(
            &|l| l.enums[0].name = "my status".into(),
            "enum name with a space => enum 0 name must be one word",
        );
        check(
            &|l| l.planners[0].name = "a\nb".into(),
            "planner name with a newline => planner 0 name must not contain a newline",
        );
        check(
            &|l| l.planners[0].name = " ".into(),
            "blank planner name => only whitespace",
        );
        check(
            &|l| l.planners[0].common[0].1 = "x\ny".into(),
            "newline in a setting => common property \"d0\" must not contain a newline",
        );
        check(
            &|l| l.planners[0].properties[0].0 = "2fast".into(),
            "column starting with a digit => must start with an ASCII letter",
        );
        check(
            &|l| l.planners[0].properties[0].0 = "time;".into(),
            "';' in a column => only ASCII letters, digits and '_'",
        );
        check(
            &|l| l.planners[0].properties[0].0 = "plannerid".into(),
            "reserved run column => table already has this column",
        );
        check(
            &|l| l.planners[0].properties[0].0 = "graph_states".into(),
            "duplicate column => another run property has this column name",
        );
        check(
            &|l| l.planners[0].properties[0].0 = "time\nREAL".into(),
            "newline in a name => run property must not contain a newline",
        );
        check(
            &|l| l.planners[0].properties[2].1 = PropType::Enum,
            "ENUM without an enum type => needs an enum type of the same name",
        );
        check(
            &|l| l.planners[1].properties[1].0 = "success".into(),
            "no solved property => needs the run property \"solved BOOLEAN\"",
        );
        check(
            &|l| l.planners[1].properties[0].1 = PropType::Integer,
            "time not REAL => needs the run property \"time REAL\"",
        );
        check(
            &|l| l.planners[0].runs[0].truncate(4),
            "short run => has 4 values for 5 properties",
        );
        check(
            &|l| l.planners[0].runs[0][1] = Some(PropValue::Int(1)),
            "type mismatch in a run => INTEGER value for a BOOLEAN property",
        );
        check(
            &|l| l.planners[0].runs[0][3] = Some(PropValue::Enum(4)),
            "enum out of range => enum index 4 out of range",
        );
        // what is fine: missing values, spaces in run property names, an empty date
        let mut log = sample_log();
        log.planners[0].runs[0] = vec![None; 5];
        log.date = String::new();
        assert!(log.validate().is_ok());
    }

    #[test]
    fn write_errors_are_passed_on() {
        struct Full;
        impl Write for Full {
            fn write(&mut self, _: &[u8]) -> io::Result<usize> {
                Err(io::Error::new(io::ErrorKind::StorageFull, "full"))
            }
            fn flush(&mut self) -> io::Result<()> {
                Ok(())
            }
        }
        let err = sample_log().write(&mut Full).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::StorageFull);
    }

    fn arb_value(ty: PropType) -> BoxedStrategy<Option<PropValue>> {
        let v: BoxedStrategy<PropValue> = match ty {
            PropType::Boolean => any::<bool>().prop_map(PropValue::Bool).boxed(),
            PropType::Integer => any::<i64>().prop_map(PropValue::Int).boxed(),
            PropType::Real => any::<f64>().prop_map(PropValue::Real).boxed(),
            PropType::Enum => (0u32..4).prop_map(PropValue::Enum).boxed(),
        };
        prop::option::weighted(0.9, v).boxed()
    }

    /// A planner with the required properties, up to 5 more (an ENUM one only as `status`),
    /// and up to 5 runs of random values (some missing, reals of every kind).
    fn arb_planner() -> impl Strategy<Value = OmplPlanner> {
        let extra = prop::collection::vec(
            (
                "[a-z][a-z0-9_]{0,6}( [a-z0-9]{1,3})?",
                prop::sample::select(vec![
                    PropType::Boolean,
                    PropType::Integer,
                    PropType::Real,
                    PropType::Enum,
                ]),
            ),
            0..5,
        );
        (
            "[A-Za-z_][A-Za-z0-9_ -]{0,12}",
            prop::collection::vec(("[a-z_]{1,6}", "[ -~]{0,10}"), 0..3),
            extra,
            0usize..6,
        )
            .prop_flat_map(|(name, common, extra, nruns)| {
                let mut properties: Vec<(String, PropType)> = REQUIRED_RUN_PROPERTIES
                    .iter()
                    .map(|(n, t)| (n.to_string(), *t))
                    .collect();
                for (n, t) in extra {
                    let col = run_column_name(&n);
                    let t = if t == PropType::Enum {
                        PropType::Enum
                    } else {
                        t
                    };
                    if !properties.iter().any(|(m, _)| run_column_name(m) == col)
                        && !RUN_COLUMNS.contains(&col.as_str())
                        && (t != PropType::Enum || col == "status")
                    {
                        properties.push((n, t));
                    }
                }
                let row: Vec<BoxedStrategy<Option<PropValue>>> =
                    properties.iter().map(|(_, t)| arb_value(*t)).collect();
                (
                    Just(name),
                    Just(common),
                    Just(properties),
                    prop::collection::vec(row, nruns),
                )
            })
            .prop_map(|(name, common, properties, runs)| OmplPlanner {
                name,
                common,
                properties,
                runs,
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn random_logs_read_back(
            planners in prop::collection::vec(arb_planner(), 0..4),
            seed in any::<u64>(),
            limits in (0.0f64..1e6, 0.0f64..1e6, 0.0f64..1e9),
            setup in "([ -~]{0,20}\n){0,3}",
        ) {
            let mut log = sample_log();
            log.planners = planners;
            log.seed = seed;
            (log.time_limit_s, log.memory_limit_mb, log.total_time_s) = limits;
            log.setup = setup;
            let text = log.to_log_string().unwrap();
            let read = read_benchmark_log(&text);
            prop_assert_eq!(read.seed, seed.to_string());
            prop_assert_eq!(
                (read.timelimit, read.memorylimit, read.totaltime),
                limits
            );
            prop_assert_eq!(&read.setup, &log.setup);
            prop_assert_eq!(read.planners.len(), log.planners.len());
            for (p, r) in log.planners.iter().zip(&read.planners) {
                prop_assert_eq!(&p.name, &r.name);
                prop_assert_eq!(r.runs.len(), p.runs.len());
                for (run, read_run) in p.runs.iter().zip(&r.runs) {
                    for ((value, text), (_, ty)) in run.iter().zip(read_run).zip(&r.properties) {
                        let back = text.as_deref().map(|t| value_back(t, ty));
                        let expect = match value {
                            Some(PropValue::Real(x)) if !x.is_finite() => None,
                            v => *v,
                        };
                        prop_assert_eq!(back, expect);
                    }
                }
            }
        }
    }
}
