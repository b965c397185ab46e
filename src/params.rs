//! Parameter tables of a scenario file (`[planner.<name>]`, `[execution]`,
//! `[execution.physics]`): parsed into a typed struct (defaults for missing keys, unknown keys
//! refused), then range-checked by the struct itself ([`CheckParams`]). Every error names the
//! file and the key path, e.g. `planner.improved-apf.d0` or `execution.physics.dt`.
//!
//! Shared by the planners and by execution, so neither borrows the other's checks.
//!
//! A parameter set may be composed of a shared set and keys of its own while its table stays
//! flat (`[planner.numerical-apf]` holds the descent's `mu`, `d0`, ... beside its own
//! `fd_step`): [`parse_layered`] sends each key to the part that has it, so every error still
//! names its key.

use crate::error::{Error, Result};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::collections::BTreeSet;
use std::path::Path;

/// A value out of range: the key (relative to its table) and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{key}: {msg}")]
pub struct ParamError {
    /// The key, relative to the table being checked (`d0`, `physics.dt`).
    pub key: String,
    /// What is wrong with its value.
    pub msg: String,
}

impl ParamError {
    /// A value of `key` out of range.
    pub fn new(key: impl Into<String>, msg: impl Into<String>) -> Self {
        ParamError {
            key: key.into(),
            msg: msg.into(),
        }
    }

    /// The same error with its key inside the sub-table `table` (`physics` -> `physics.dt`).
    pub fn within(self, table: &str) -> Self {
        ParamError {
            key: format!("{table}.{}", self.key),
            msg: self.msg,
        }
    }
}

/// The result of a range check.
pub type CheckResult = std::result::Result<(), ParamError>;

/// A parameter set that can say which of its values is out of range.
pub trait CheckParams {
    /// `Err` for the first value out of range.
    fn check(&self) -> CheckResult;
}

/// A parameter set read from a table of a scenario file.
pub trait FromTable: Sized {
    /// Read it from `table` (`None`: no table in the file, the defaults), the table at key
    /// path `prefix` of `file`; errors name `file` and `<prefix>.<key>`.
    fn from_table(file: &Path, prefix: &str, table: Option<&toml::Table>) -> Result<Self>;
}

/// A parameter set that is one struct: its keys are its fields, unknown keys refused by its
/// own `#[serde(deny_unknown_fields)]`.
pub trait Flat: DeserializeOwned + Default + CheckParams {}

impl<T: Flat> FromTable for T {
    fn from_table(file: &Path, prefix: &str, table: Option<&toml::Table>) -> Result<Self> {
        parse_table(file, prefix, table)
    }
}

/// Deserialize `table` into `T` (defaults for missing keys), errors at `<prefix>.<key>`.
fn deserialize<T: DeserializeOwned>(file: &Path, prefix: &str, table: &toml::Table) -> Result<T> {
    serde_path_to_error::deserialize(toml::Value::Table(table.clone())).map_err(|e| {
        let path = e.path().to_string();
        let key = if path == "." {
            prefix.to_string()
        } else {
            format!("{prefix}.{path}")
        };
        Error::input(file, key, e.inner().message().trim().replace('\n', " "))
    })
}

/// Check `params`, the error at `<prefix>.<key>`.
fn checked<T: CheckParams>(file: &Path, prefix: &str, params: T) -> Result<T> {
    params
        .check()
        .map_err(|e| Error::input(file, format!("{prefix}.{}", e.key), e.msg))?;
    Ok(params)
}

/// Parse the table at key path `prefix` of `file` into `T` (defaults for missing keys,
/// unknown keys refused), then check it. `None` (no table in the file) gives the defaults.
/// Errors name `file` and the key path `<prefix>.<key>`.
pub fn parse_table<T: DeserializeOwned + Default + CheckParams>(
    file: &Path,
    prefix: &str,
    table: Option<&toml::Table>,
) -> Result<T> {
    let params = match table {
        None => T::default(),
        Some(t) => deserialize(file, prefix, t)?,
    };
    checked(file, prefix, params)
}

/// The keys of a parameter set: the fields `value` serializes (flattened parts included,
/// `Option` fields at `None` too).
pub fn keys_of<T: Serialize>(value: &T) -> BTreeSet<String> {
    match serde_json::to_value(value) {
        Ok(serde_json::Value::Object(m)) => m.keys().cloned().collect(),
        _ => BTreeSet::new(),
    }
}

/// Parse the flat table at `prefix` of `file` into `T`, a parameter set composed of a shared
/// part `S` (a `#[serde(flatten)]` field of `T`, put in place by `set`) and keys of its own:
/// the keys of `S` are read by `S` (itself flat or composed), the others by `T`; a key of
/// neither is refused, naming every key `T` has. Then `T` is checked whole.
pub fn parse_layered<T, S>(
    file: &Path,
    prefix: &str,
    table: Option<&toml::Table>,
    set: fn(&mut T, S),
) -> Result<T>
where
    T: DeserializeOwned + Default + Serialize + CheckParams,
    S: FromTable + Default + Serialize,
{
    let all = keys_of(&T::default());
    let shared_keys = keys_of(&S::default());
    let (mut own, mut shared) = (toml::Table::new(), toml::Table::new());
    for (k, v) in table.into_iter().flatten() {
        if !all.contains(k) {
            let expected: Vec<String> = all.iter().map(|k| format!("`{k}`")).collect();
            return Err(Error::input(
                file,
                format!("{prefix}.{k}"),
                format!(
                    "unknown field `{k}`, expected one of {}",
                    expected.join(", ")
                ),
            ));
        }
        let part = if shared_keys.contains(k) {
            &mut shared
        } else {
            &mut own
        };
        part.insert(k.clone(), v.clone());
    }
    let s = S::from_table(file, prefix, Some(&shared))?;
    let mut params: T = deserialize(file, prefix, &own)?;
    set(&mut params, s);
    checked(file, prefix, params)
}

/// `Err` unless `v` is finite and > 0.
pub fn positive(key: &str, v: f64) -> CheckResult {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(
            key,
            format!(
                "must be a finite number > 0, got {}",
                crate::error::number(v)
            ),
        ))
    }
}

/// `Err` unless `v` is finite and >= 0.
pub fn non_negative(key: &str, v: f64) -> CheckResult {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(
            key,
            format!(
                "must be a finite number >= 0, got {}",
                crate::error::number(v)
            ),
        ))
    }
}

/// `Err` unless `v` lies in `[lo, hi]` (`unit` is named in the message, e.g. "s").
pub fn in_range(key: &str, v: f64, lo: f64, hi: f64, unit: &str) -> CheckResult {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(ParamError::new(
            key,
            format!(
                "must lie in [{}, {}]{}{unit}, got {}",
                crate::error::number(lo),
                crate::error::number(hi),
                if unit.is_empty() { "" } else { " " },
                crate::error::number(v)
            ),
        ))
    }
}

/// `Err` unless `v` is > 0 or +infinity (a clamp that may be off).
pub fn positive_or_inf(key: &str, v: f64) -> CheckResult {
    if v > 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(key, format!("must be > 0, got {v}")))
    }
}

/// The largest iteration cap a planner accepts: its path or tree grows with the iterations
/// (1e7 states of six joints are about 0.5 GB).
pub const MAX_ITERATIONS: usize = 10_000_000;

/// `Err` unless the iteration cap `v` lies in `[1, MAX_ITERATIONS]`.
pub fn iteration_cap(key: &str, v: usize) -> CheckResult {
    if (1..=MAX_ITERATIONS).contains(&v) {
        Ok(())
    } else {
        Err(ParamError::new(
            key,
            format!("must lie in [1, {MAX_ITERATIONS}], got {v}"),
        ))
    }
}

/// `Err` unless the count `v` is at least 1.
pub fn at_least_one(key: &str, v: usize) -> CheckResult {
    if v >= 1 {
        Ok(())
    } else {
        Err(ParamError::new(key, "must be >= 1"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Default, serde::Deserialize)]
    #[serde(default, deny_unknown_fields)]
    struct P {
        a: f64,
    }

    impl CheckParams for P {
        fn check(&self) -> CheckResult {
            non_negative("a", self.a)
        }
    }

    fn parse(text: &str) -> Result<P> {
        let t: toml::Table = toml::from_str(text).unwrap();
        parse_table(Path::new("s.toml"), "planner.x", Some(&t))
    }

    /// `Q`: `P` shared, flattened, plus a key of its own.
    #[derive(Debug, Default, serde::Deserialize, Serialize)]
    #[serde(default)]
    struct Q {
        b: usize,
        #[serde(flatten)]
        p: P,
    }

    impl Flat for P {}

    impl Serialize for P {
        fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
            use serde::ser::SerializeStruct;
            let mut st = s.serialize_struct("P", 1)?;
            st.serialize_field("a", &self.a)?;
            st.end()
        }
    }

    impl CheckParams for Q {
        fn check(&self) -> CheckResult {
            self.p.check()?;
            at_least_one("b", self.b)
        }
    }

    fn parse_q(text: &str) -> Result<Q> {
        let t: toml::Table = toml::from_str(text).unwrap();
        parse_layered(
            Path::new("s.toml"),
            "planner.q",
            Some(&t),
            |q: &mut Q, p| q.p = p,
        )
    }

    #[test]
    fn a_composed_table_stays_flat_and_its_errors_name_their_keys() {
        let q = parse_q("a = 2.0\nb = 3").unwrap();
        assert_eq!((q.p.a, q.b), (2.0, 3));
        let e = |text| parse_q(text).unwrap_err().to_string();
        assert_eq!(
            e("c = 1"),
            "s.toml: planner.q.c: unknown field `c`, expected one of `a`, `b`"
        );
        assert!(e("a = \"x\"").starts_with("s.toml: planner.q.a: invalid type"));
        assert!(e("b = \"x\"").starts_with("s.toml: planner.q.b: invalid type"));
        assert!(e("a = -1.0").starts_with("s.toml: planner.q.a: must be a finite number >= 0"));
        assert_eq!(e("b = 0"), "s.toml: planner.q.b: must be >= 1");
    }

    #[test]
    fn errors_name_the_key_path() {
        assert_eq!(parse("a = 2.0").unwrap().a, 2.0);
        let e = parse("a = -1.0").unwrap_err().to_string();
        assert!(
            e.starts_with("s.toml: planner.x.a: must be a finite number >= 0"),
            "{e}"
        );
        let e = parse("b = 1.0").unwrap_err().to_string();
        assert!(
            e.starts_with("s.toml: planner.x.b: unknown field `b`"),
            "{e}"
        );
        let e = parse("a = \"x\"").unwrap_err().to_string();
        assert!(e.starts_with("s.toml: planner.x.a: "), "{e}");
        assert_eq!(
            ParamError::new("dt", "m").within("physics").key,
            "physics.dt"
        );
    }
}
