//! ROS 2 parameters: read from a params file (`NODE: ros__parameters: ...`) and from overrides,
//! flattened to dotted names as ROS 2 names them, typed as ROS 2 types them.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use yaml_rust2::{Yaml, YamlLoader};

use super::ConfigError;

/// A parameter value with the types ROS 2 parameters have.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamValue {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    BoolArray(Vec<bool>),
    IntegerArray(Vec<i64>),
    DoubleArray(Vec<f64>),
    StringArray(Vec<String>),
    /// `[]`: an array of any element type.
    EmptyArray,
}

impl ParamValue {
    fn type_name(&self) -> &'static str {
        match self {
            ParamValue::Bool(_) => "bool",
            ParamValue::Integer(_) => "integer",
            ParamValue::Double(_) => "double",
            ParamValue::String(_) => "string",
            ParamValue::BoolArray(_) => "bool array",
            ParamValue::IntegerArray(_) => "integer array",
            ParamValue::DoubleArray(_) => "double array",
            ParamValue::StringArray(_) => "string array",
            ParamValue::EmptyArray => "empty array",
        }
    }
}

/// Where a parameter's value came from: paths in it are relative to that place.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamOrigin {
    /// A params file; relative paths are relative to its directory.
    File(PathBuf),
    /// The command line; relative paths are relative to the working directory.
    CommandLine,
}

impl fmt::Display for ParamOrigin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamOrigin::File(path) => write!(f, "{}", path.display()),
            ParamOrigin::CommandLine => write!(f, "the command line"),
        }
    }
}

/// A set of parameters by dotted name; later sets override earlier ones.
#[derive(Clone, Debug, Default)]
pub struct Parameters {
    values: BTreeMap<String, (ParamValue, ParamOrigin)>,
}

impl Parameters {
    /// Reads the parameters of node `node_name` (fully qualified, `/NAMESPACE/NODE`; a bare name is
    /// in the root namespace) from a ROS 2 params file. The file may hold other nodes' sections;
    /// the ones that name this node apply, as rcl matches them (`/**`, `/**/NODE`, `/*/NODE`, ...).
    pub fn read_file(&mut self, path: &Path, node_name: &str) -> Result<(), ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::File {
            path: path.to_path_buf(),
            message: format!("cannot read: {e}"),
        })?;
        self.read_str(&text, path, node_name)
    }

    /// [`Self::read_file`] on text; `path` names it.
    pub fn read_str(
        &mut self,
        text: &str,
        path: &Path,
        node_name: &str,
    ) -> Result<(), ConfigError> {
        let file_error = |message: String| ConfigError::File {
            path: path.to_path_buf(),
            message,
        };
        let documents = YamlLoader::load_from_str(text)
            .map_err(|e| file_error(format!("not valid YAML: {e}")))?;
        let Some(Yaml::Hash(nodes)) = documents.first() else {
            return Err(file_error(
                "expected a mapping of node names to `ros__parameters`".into(),
            ));
        };
        let origin = ParamOrigin::File(path.to_path_buf());
        let mut matched = false;
        for (node, section) in nodes {
            let Yaml::String(node) = node else {
                return Err(file_error(format!("node name {node:?} is not a string")));
            };
            if !section_applies(node, node_name) {
                continue;
            }
            matched = true;
            let Yaml::Hash(section) = section else {
                return Err(file_error(format!(
                    "'{node}' must be a mapping with `ros__parameters`"
                )));
            };
            for (key, value) in section {
                match (key, value) {
                    (Yaml::String(k), Yaml::Hash(params)) if k == "ros__parameters" => {
                        self.flatten("", params, &origin)?;
                    }
                    (Yaml::String(k), Yaml::Null) if k == "ros__parameters" => {}
                    _ => {
                        return Err(file_error(format!(
                            "'{node}' holds {key:?}; only `ros__parameters` belongs there"
                        )))
                    }
                }
            }
        }
        if matched {
            Ok(())
        } else {
            Err(file_error(format!(
                "no section for node '{node_name}' (expected `{node_name}:` or `/**:` with `ros__parameters:`)"
            )))
        }
    }

    fn flatten(
        &mut self,
        prefix: &str,
        params: &yaml_rust2::yaml::Hash,
        origin: &ParamOrigin,
    ) -> Result<(), ConfigError> {
        for (key, value) in params {
            let key = match key {
                Yaml::String(s) => s.clone(),
                Yaml::Integer(i) => i.to_string(),
                other => {
                    return Err(ConfigError::File {
                        path: origin_path(origin),
                        message: format!(
                            "parameter name {other:?} under '{prefix}' is not a string"
                        ),
                    })
                }
            };
            let name = if prefix.is_empty() {
                key
            } else {
                format!("{prefix}.{key}")
            };
            match value {
                Yaml::Hash(inner) => self.flatten(&name, inner, origin)?,
                value => {
                    let value = to_param(value).map_err(|message| ConfigError::Type {
                        name: name.clone(),
                        origin: origin.clone(),
                        message,
                    })?;
                    self.values.insert(name, (value, origin.clone()));
                }
            }
        }
        Ok(())
    }

    /// Sets one parameter from `NAME:=VALUE`, the value read as YAML as ROS 2 does (`-p`).
    pub fn set_from_assignment(&mut self, assignment: &str) -> Result<(), ConfigError> {
        let (name, text) = assignment
            .split_once(":=")
            .ok_or_else(|| ConfigError::Assignment {
                assignment: assignment.to_string(),
                message: "expected NAME:=VALUE".into(),
            })?;
        let yaml = YamlLoader::load_from_str(text)
            .ok()
            .and_then(|docs| docs.into_iter().next())
            .unwrap_or(Yaml::String(text.to_string()));
        let value = to_param(&yaml).map_err(|message| ConfigError::Assignment {
            assignment: assignment.to_string(),
            message,
        })?;
        self.set(name.trim(), value);
        Ok(())
    }

    /// Sets one parameter from the command line.
    pub fn set(&mut self, name: &str, value: ParamValue) {
        self.values
            .insert(name.to_string(), (value, ParamOrigin::CommandLine));
    }

    /// The current value of a parameter, if set.
    pub fn get(&self, name: &str) -> Option<&ParamValue> {
        self.values.get(name).map(|(value, _)| value)
    }

    /// Takes parameters out by name and type; what is left at the end is unknown.
    pub fn reader(self) -> ParamReader {
        ParamReader {
            values: self.values,
        }
    }
}

fn origin_path(origin: &ParamOrigin) -> PathBuf {
    match origin {
        ParamOrigin::File(path) => path.clone(),
        ParamOrigin::CommandLine => PathBuf::from("<command line>"),
    }
}

/// Whether a section names the node as rcl matches them: the node's fully qualified name (a bare
/// name is in the root namespace) against the section's, where `*` stands for one token and `**`
/// for any number of them.
fn section_applies(section: &str, node_name: &str) -> bool {
    fn tokens(name: &str) -> Vec<&str> {
        name.split('/').filter(|t| !t.is_empty()).collect()
    }
    fn matches(pattern: &[&str], name: &[&str]) -> bool {
        match pattern.split_first() {
            None => name.is_empty(),
            Some((&"**", rest)) => (0..=name.len()).any(|skip| matches(rest, &name[skip..])),
            Some((token, rest)) => name.split_first().is_some_and(|(first, others)| {
                (*token == "*" || token == first) && matches(rest, others)
            }),
        }
    }
    matches(&tokens(section), &tokens(node_name))
}

fn to_param(value: &Yaml) -> Result<ParamValue, String> {
    let scalar = |v: &Yaml| -> Result<ParamValue, String> {
        match v {
            Yaml::Boolean(b) => Ok(ParamValue::Bool(*b)),
            Yaml::Integer(i) => Ok(ParamValue::Integer(*i)),
            Yaml::Real(r) => r
                .parse::<f64>()
                .or_else(|_| match r.to_ascii_lowercase().trim_start_matches('+') {
                    ".inf" => Ok(f64::INFINITY),
                    "-.inf" => Ok(f64::NEG_INFINITY),
                    ".nan" => Ok(f64::NAN),
                    _ => Err(()),
                })
                .map(ParamValue::Double)
                .map_err(|_| format!("'{r}' is not a number")),
            Yaml::String(s) => Ok(ParamValue::String(s.clone())),
            Yaml::Null => Err("has no value (null)".into()),
            _ => Err("is not a boolean, number or string".into()),
        }
    };
    let Yaml::Array(items) = value else {
        return scalar(value);
    };
    let items = items.iter().map(scalar).collect::<Result<Vec<_>, _>>()?;
    let Some(first) = items.first() else {
        return Ok(ParamValue::EmptyArray);
    };
    macro_rules! homogeneous {
        ($variant:ident, $array:ident) => {
            items
                .iter()
                .map(|item| match item {
                    ParamValue::$variant(v) => Ok(v.clone()),
                    other => Err(format!(
                        "array mixes {} and {} elements; ROS 2 arrays have one element type",
                        first.type_name(),
                        other.type_name()
                    )),
                })
                .collect::<Result<Vec<_>, _>>()
                .map(ParamValue::$array)
        };
    }
    match first {
        ParamValue::Bool(_) => homogeneous!(Bool, BoolArray),
        // An array of numbers with any double in it is a double array.
        ParamValue::Integer(_) | ParamValue::Double(_)
            if items
                .iter()
                .all(|i| matches!(i, ParamValue::Integer(_) | ParamValue::Double(_))) =>
        {
            if items.iter().all(|i| matches!(i, ParamValue::Integer(_))) {
                homogeneous!(Integer, IntegerArray)
            } else {
                Ok(ParamValue::DoubleArray(
                    items
                        .iter()
                        .map(|i| match i {
                            ParamValue::Integer(v) => *v as f64,
                            ParamValue::Double(v) => *v,
                            _ => f64::NAN,
                        })
                        .collect(),
                ))
            }
        }
        ParamValue::Integer(_) => homogeneous!(Integer, IntegerArray),
        ParamValue::Double(_) => homogeneous!(Double, DoubleArray),
        ParamValue::String(_) => homogeneous!(String, StringArray),
        _ => Err("nested arrays are not ROS 2 parameters".into()),
    }
}

/// Typed access to parameters by name; each parameter is taken once, and what is never taken is
/// an unknown parameter.
pub struct ParamReader {
    values: BTreeMap<String, (ParamValue, ParamOrigin)>,
}

impl ParamReader {
    fn take(&mut self, name: &str) -> Option<(ParamValue, ParamOrigin)> {
        self.values.remove(name)
    }

    fn type_error(
        name: &str,
        origin: ParamOrigin,
        expected: &str,
        got: &ParamValue,
    ) -> ConfigError {
        ConfigError::Type {
            name: name.to_string(),
            origin,
            message: format!("expected {expected}, got {} {got:?}", got.type_name()),
        }
    }

    /// Where a parameter not yet taken was set (the command line when it was not set at all).
    pub fn origin(&self, name: &str) -> ParamOrigin {
        self.values
            .get(name)
            .map_or(ParamOrigin::CommandLine, |(_, o)| o.clone())
    }

    pub fn string(&mut self, name: &str, default: &str) -> Result<String, ConfigError> {
        match self.take(name) {
            None => Ok(default.to_string()),
            Some((ParamValue::String(s), _)) => Ok(s),
            Some((other, origin)) => Err(Self::type_error(name, origin, "a string", &other)),
        }
    }

    /// A finite double; integers are taken as doubles.
    pub fn double(&mut self, name: &str, default: f64) -> Result<f64, ConfigError> {
        let (value, origin) = match self.take(name) {
            None => return Ok(default),
            Some((ParamValue::Double(v), origin)) => (v, origin),
            Some((ParamValue::Integer(v), origin)) => (v as f64, origin),
            Some((other, origin)) => {
                return Err(Self::type_error(name, origin, "a double", &other))
            }
        };
        if value.is_finite() {
            Ok(value)
        } else {
            Err(ConfigError::Value {
                name: name.to_string(),
                origin,
                message: format!("{value} is not a finite number"),
            })
        }
    }

    /// A finite double of at least `min`.
    pub fn double_at_least(
        &mut self,
        name: &str,
        default: f64,
        min: f64,
    ) -> Result<f64, ConfigError> {
        let origin = self.values.get(name).map(|(_, o)| o.clone());
        let value = self.double(name, default)?;
        match origin {
            Some(origin) if value < min => Err(ConfigError::Value {
                name: name.to_string(),
                origin,
                message: format!("{value} is below the minimum {min}"),
            }),
            _ => Ok(value),
        }
    }

    /// A boolean.
    pub fn boolean(&mut self, name: &str, default: bool) -> Result<bool, ConfigError> {
        match self.take(name) {
            None => Ok(default),
            Some((ParamValue::Bool(b), _)) => Ok(b),
            Some((other, origin)) => Err(Self::type_error(name, origin, "a boolean", &other)),
        }
    }

    /// An integer of at least `min`.
    pub fn integer_at_least(
        &mut self,
        name: &str,
        default: i64,
        min: i64,
    ) -> Result<i64, ConfigError> {
        match self.take(name) {
            None => Ok(default),
            Some((ParamValue::Integer(v), origin)) if v < min => Err(ConfigError::Value {
                name: name.to_string(),
                origin,
                message: format!("{v} is below the minimum {min}"),
            }),
            Some((ParamValue::Integer(v), _)) => Ok(v),
            Some((other, origin)) => Err(Self::type_error(name, origin, "an integer", &other)),
        }
    }

    /// A double strictly between `low` and `high`.
    pub fn double_between(
        &mut self,
        name: &str,
        default: f64,
        low: f64,
        high: f64,
    ) -> Result<f64, ConfigError> {
        let origin = self.values.get(name).map(|(_, o)| o.clone());
        let value = self.double(name, default)?;
        match origin {
            Some(origin) if !(value > low && value < high) => Err(ConfigError::Value {
                name: name.to_string(),
                origin,
                message: format!("{value} is not strictly between {low} and {high}"),
            }),
            _ => Ok(value),
        }
    }

    /// One of `choices` (a string).
    pub fn choice(
        &mut self,
        name: &str,
        default: &str,
        choices: &[&str],
    ) -> Result<String, ConfigError> {
        let origin = self.values.get(name).map(|(_, o)| o.clone());
        let value = self.string(name, default)?;
        match origin {
            Some(origin) if !choices.contains(&value.as_str()) => Err(ConfigError::Value {
                name: name.to_string(),
                origin,
                message: format!("'{value}' is not one of {}", choices.join(", ")),
            }),
            _ => Ok(value),
        }
    }

    /// A string that is not empty.
    pub fn non_empty_string(&mut self, name: &str, default: &str) -> Result<String, ConfigError> {
        let origin = self.values.get(name).map(|(_, o)| o.clone());
        let value = self.string(name, default)?;
        match origin {
            Some(origin) if value.is_empty() => Err(ConfigError::Value {
                name: name.to_string(),
                origin,
                message: "must not be empty".into(),
            }),
            _ => Ok(value),
        }
    }

    /// A double array of exactly `len` finite values.
    /// `len` finite doubles, or `None` when the parameter is absent or `[]`.
    pub fn optional_doubles(
        &mut self,
        name: &str,
        len: usize,
    ) -> Result<Option<Vec<f64>>, ConfigError> {
        match self.values.get(name) {
            None | Some((ParamValue::EmptyArray, _)) => {
                self.take(name);
                Ok(None)
            }
            Some(_) => self.doubles(name, &[], len).map(Some),
        }
    }

    pub fn doubles(
        &mut self,
        name: &str,
        default: &[f64],
        len: usize,
    ) -> Result<Vec<f64>, ConfigError> {
        let (values, origin) = match self.take(name) {
            None => return Ok(default.to_vec()),
            Some((ParamValue::DoubleArray(v), origin)) => (v, origin),
            Some((ParamValue::IntegerArray(v), origin)) => {
                (v.into_iter().map(|i| i as f64).collect(), origin)
            }
            Some((other, origin)) => {
                return Err(Self::type_error(
                    name,
                    origin,
                    &format!("an array of {len} doubles"),
                    &other,
                ))
            }
        };
        if values.len() != len || !values.iter().all(|v| v.is_finite()) {
            return Err(ConfigError::Value {
                name: name.to_string(),
                origin,
                message: format!("expected {len} finite numbers, got {values:?}"),
            });
        }
        Ok(values)
    }

    /// A string array, each entry with the origin it came from.
    pub fn strings(
        &mut self,
        name: &str,
    ) -> Result<(Vec<String>, Option<ParamOrigin>), ConfigError> {
        match self.take(name) {
            None => Ok((Vec::new(), None)),
            Some((ParamValue::StringArray(v), origin)) => Ok((v, Some(origin))),
            Some((ParamValue::EmptyArray, origin)) => Ok((Vec::new(), Some(origin))),
            Some((other, origin)) => Err(Self::type_error(name, origin, "a string array", &other)),
        }
    }

    /// A path: relative to the params file it came from, or to the working directory from the
    /// command line. An empty string is no path.
    pub fn path(&mut self, name: &str) -> Result<Option<PathBuf>, ConfigError> {
        match self.take(name) {
            None => Ok(None),
            Some((ParamValue::String(s), _)) if s.is_empty() => Ok(None),
            Some((ParamValue::String(s), origin)) => Ok(Some(resolve_path(&s, &origin))),
            Some((other, origin)) => Err(Self::type_error(name, origin, "a path string", &other)),
        }
    }

    /// Fails on any parameter nobody took, naming it and the known ones.
    pub fn finish(self, known: &[&str]) -> Result<(), ConfigError> {
        match self.values.into_iter().next() {
            None => Ok(()),
            Some((name, (_, origin))) => Err(ConfigError::Unknown {
                suggestion: closest(&name, known),
                name,
                origin,
            }),
        }
    }
}

/// A path as written in a parameter, anchored where the parameter came from.
pub fn resolve_path(text: &str, origin: &ParamOrigin) -> PathBuf {
    let path = PathBuf::from(text);
    match origin {
        ParamOrigin::File(file) if path.is_relative() => {
            file.parent().map(|dir| dir.join(&path)).unwrap_or(path)
        }
        _ => path,
    }
}

/// The known name nearest to a mistyped one, if any is close.
fn closest(name: &str, known: &[&str]) -> Option<String> {
    known
        .iter()
        .map(|k| (edit_distance(name, k), *k))
        .filter(|(d, k)| *d <= 3.max(k.len() / 4))
        .min()
        .map(|(_, k)| k.to_string())
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut previous = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let substitution = previous + usize::from(ca != *cb);
            previous = row[j + 1];
            row[j + 1] = substitution.min(row[j] + 1).min(previous + 1);
        }
    }
    row[b.len()]
}
