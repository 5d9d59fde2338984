//! ROS 2 parameters: read from a params file (`NODE: ros__parameters: ...`) and from overrides,
//! flattened to dotted names as ROS 2 names them, typed as ROS 2 types them.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use yaml_rust2::parser::{Event, MarkedEventReceiver, Parser};
use yaml_rust2::scanner::Marker;
use yaml_rust2::{Yaml, YamlLoader};

use super::schema::{expanded, Kind, Param, Refusal};
use super::ConfigError;

/// A parameter value with the types ROS 2 parameters have.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamValue {
    /// `PARAMETER_BOOL`.
    Bool(bool),
    /// `PARAMETER_INTEGER`.
    Integer(i64),
    /// `PARAMETER_DOUBLE`; YAML's `.inf`, `-.inf` and `.nan` included.
    Double(f64),
    /// `PARAMETER_STRING`.
    String(String),
    /// `PARAMETER_BOOL_ARRAY`.
    BoolArray(Vec<bool>),
    /// `PARAMETER_INTEGER_ARRAY`.
    IntegerArray(Vec<i64>),
    /// `PARAMETER_DOUBLE_ARRAY`; an array of numbers with any double in it is one.
    DoubleArray(Vec<f64>),
    /// `PARAMETER_STRING_ARRAY`.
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

/// Where a parameter's value came from: errors name it, and paths in it are relative to it.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamOrigin {
    /// A params file, at a line (1-based) when known; relative paths are relative to its directory.
    File {
        /// The file.
        path: PathBuf,
        /// The line of the parameter's key.
        line: Option<usize>,
    },
    /// `-p NAME:=VALUE` of ODT's own command line; relative paths are relative to the working
    /// directory.
    Assignment,
    /// `--ros-args -p NAME:=VALUE`; relative paths are relative to the working directory.
    RosArgs,
    /// A flag of the command line (`--urdf`, ...); relative paths as for [`Self::Assignment`].
    Flag(&'static str),
    /// Not set anywhere: the schema's default.
    Default,
}

impl fmt::Display for ParamOrigin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamOrigin::File {
                path,
                line: Some(line),
            } => write!(f, "{}:{line}", path.display()),
            ParamOrigin::File { path, line: None } => write!(f, "{}", path.display()),
            ParamOrigin::Assignment => write!(f, "-p"),
            ParamOrigin::RosArgs => write!(f, "--ros-args -p"),
            ParamOrigin::Flag(flag) => write!(f, "{flag}"),
            ParamOrigin::Default => write!(f, "the default"),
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
        let lines = KeyLines::of(text);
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
                        let file = SectionOf {
                            path,
                            lines: &lines,
                            keys: vec![node.clone(), k.clone()],
                        };
                        self.flatten(file, params)?;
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
        section: SectionOf<'_>,
        params: &yaml_rust2::yaml::Hash,
    ) -> Result<(), ConfigError> {
        for (key, value) in params {
            let key = match key {
                Yaml::String(s) => s.clone(),
                Yaml::Integer(i) => i.to_string(),
                other => {
                    return Err(ConfigError::File {
                        path: section.path.to_path_buf(),
                        message: format!(
                            "parameter name {other:?} under '{}' is not a string",
                            section.name()
                        ),
                    })
                }
            };
            let inner = section.child(key);
            match value {
                Yaml::Hash(params) => self.flatten(inner, params)?,
                value => {
                    let name = inner.name();
                    let origin = inner.origin();
                    let value = to_param(value).map_err(|message| ConfigError::Type {
                        name: name.clone(),
                        origin: origin.clone(),
                        message,
                    })?;
                    self.values.insert(name, (value, origin));
                }
            }
        }
        Ok(())
    }

    /// Sets one parameter from `NAME:=VALUE`, the value read as YAML as ROS 2 does (`-p`,
    /// `--ros-args -p`: `origin` says which).
    pub fn set_from_assignment(
        &mut self,
        assignment: &str,
        origin: ParamOrigin,
    ) -> Result<(), ConfigError> {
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
        self.set(name.trim(), value, origin);
        Ok(())
    }

    /// Sets one parameter.
    pub fn set(&mut self, name: &str, value: ParamValue, origin: ParamOrigin) {
        self.values.insert(name.to_string(), (value, origin));
    }

    /// The current value of a parameter, if set.
    pub fn get(&self, name: &str) -> Option<&ParamValue> {
        self.values.get(name).map(|(value, _)| value)
    }

    /// Every parameter set, by name, with its value and origin.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &ParamValue, &ParamOrigin)> {
        self.values
            .iter()
            .map(|(name, (value, origin))| (name.as_str(), value, origin))
    }

    /// Takes parameters out by name and type; what is left at the end is unknown.
    pub fn reader(self) -> ParamReader {
        ParamReader {
            values: self.values,
            entries: Vec::new(),
            taken: BTreeMap::new(),
        }
    }
}

/// Where in a params file a mapping lies: the file, the line of every key, the keys that lead
/// to it (the node's section, `ros__parameters`, then the parameter's dotted name).
struct SectionOf<'a> {
    path: &'a Path,
    lines: &'a KeyLines,
    keys: Vec<String>,
}

impl SectionOf<'_> {
    fn child(&self, key: String) -> Self {
        let mut keys = self.keys.clone();
        keys.push(key);
        SectionOf {
            path: self.path,
            lines: self.lines,
            keys,
        }
    }

    /// The dotted parameter name (the keys after the section and `ros__parameters`).
    fn name(&self) -> String {
        self.keys.get(2..).unwrap_or_default().join(".")
    }

    fn origin(&self) -> ParamOrigin {
        ParamOrigin::File {
            path: self.path.to_path_buf(),
            line: self.lines.line(&self.keys),
        }
    }
}

/// The line of every mapping key of a YAML text, by the keys that lead to it (yaml-rust2's tree
/// has no positions; its parser's events do).
#[derive(Default)]
struct KeyLines {
    lines: BTreeMap<Vec<String>, usize>,
    /// Open containers; for a mapping, its current key once read.
    open: Vec<Option<Option<String>>>,
}

impl KeyLines {
    fn of(text: &str) -> Self {
        let mut lines = KeyLines::default();
        // The text parsed already; a failure here can only leave lines unknown.
        let _ = Parser::new_from_str(text).load(&mut lines, false);
        lines
    }

    fn line(&self, keys: &[String]) -> Option<usize> {
        self.lines.get(keys).copied()
    }

    /// A value (scalar or container) ended: the enclosing mapping waits for its next key.
    fn value_done(&mut self) {
        if let Some(Some(key)) = self.open.last_mut() {
            *key = None;
        }
    }
}

impl MarkedEventReceiver for KeyLines {
    fn on_event(&mut self, event: Event, mark: Marker) {
        match event {
            Event::MappingStart(..) => self.open.push(Some(None)),
            Event::SequenceStart(..) => self.open.push(None),
            Event::MappingEnd | Event::SequenceEnd => {
                self.open.pop();
                self.value_done();
            }
            Event::Scalar(text, ..) => match self.open.last() {
                Some(Some(None)) => {
                    let mut keys: Vec<String> =
                        self.open.iter().flatten().flatten().cloned().collect();
                    keys.push(text.clone());
                    self.lines.entry(keys).or_insert(mark.line());
                    if let Some(Some(key)) = self.open.last_mut() {
                        *key = Some(text);
                    }
                }
                _ => self.value_done(),
            },
            Event::Alias(_) => self.value_done(),
            _ => {}
        }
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

/// Typed access to parameters by their schema entries; each parameter is taken once, and what is
/// never taken is an unknown parameter.
pub struct ParamReader {
    values: BTreeMap<String, (ParamValue, ParamOrigin)>,
    /// The entries of every list of named entries read: (the list's name, the entries).
    entries: Vec<(&'static str, Vec<String>)>,
    /// Where each parameter taken was set, for the checks between parameters made later.
    taken: BTreeMap<String, ParamOrigin>,
}

impl ParamReader {
    /// The value of `param`: as set, checked against the schema, or its default.
    pub fn read<K: Kind>(&mut self, param: &Param<K>) -> Result<K::Value, ConfigError> {
        if param.kind.entries().is_some() {
            // The entries' names, for the names of their template parameters.
            let names = match self.values.get(param.name) {
                Some((ParamValue::StringArray(names), _)) => names.clone(),
                _ => Vec::new(),
            };
            self.entries.push((param.name, names));
        }
        self.take(param, param.name.to_string(), None)
    }

    /// The value of the template `param` for the list entry `entry`.
    pub fn read_entry<K: Kind>(
        &mut self,
        param: &Param<K>,
        entry: &str,
    ) -> Result<K::Value, ConfigError> {
        self.take(param, param.name_for(entry), None)
    }

    /// [`Self::read_entry`], with `default` in place of the schema's (an entry that inherits
    /// another parameter's value).
    pub fn read_entry_or<K: Kind>(
        &mut self,
        param: &Param<K>,
        entry: &str,
        default: K::Value,
    ) -> Result<K::Value, ConfigError> {
        self.take(param, param.name_for(entry), Some(default))
    }

    fn take<K: Kind>(
        &mut self,
        param: &Param<K>,
        name: String,
        default: Option<K::Value>,
    ) -> Result<K::Value, ConfigError> {
        let Some((value, origin)) = self.values.remove(&name) else {
            return Ok(default.unwrap_or_else(|| param.kind.default_value()));
        };
        self.taken.insert(name.clone(), origin.clone());
        param
            .kind
            .convert(&value, &origin)
            .map_err(|refusal| match refusal {
                Refusal::Type(expected) => ConfigError::Type {
                    message: format!("expected {expected}, got {} {value:?}", value.type_name()),
                    name,
                    origin,
                },
                Refusal::Value(message) => ConfigError::Value {
                    name,
                    origin,
                    message,
                },
            })
    }

    /// Where a parameter was set, taken or not ([`ParamOrigin::Default`] when it was not).
    pub fn origin(&self, name: &str) -> ParamOrigin {
        let set = self.values.get(name).map(|(_, origin)| origin);
        set.or_else(|| self.taken.get(name))
            .cloned()
            .unwrap_or(ParamOrigin::Default)
    }

    /// The error for a value of `name` that the schema accepts but a check between parameters
    /// refuses, naming where it was set.
    pub fn refuse(&self, name: &str, message: String) -> ConfigError {
        ConfigError::Value {
            name: name.to_string(),
            origin: self.origin(name),
            message,
        }
    }

    /// Fails on any parameter nobody took, naming it and the nearest known name: the schema's
    /// names, its templates filled in with the entries of the lists read.
    pub fn finish(self) -> Result<(), ConfigError> {
        let Some((name, (_, origin))) = self.values.into_iter().next() else {
            return Ok(());
        };
        let entries = |list: &str| {
            let lists = self.entries.iter().filter(|(name, _)| *name == list);
            lists.flat_map(|(_, names)| names.clone()).collect()
        };
        let known: Vec<String> = expanded(entries).into_iter().map(|(n, _)| n).collect();
        Err(ConfigError::Unknown {
            suggestion: closest(&name, &known),
            name,
            origin,
        })
    }
}

/// A path as written in a parameter, anchored where the parameter came from.
pub fn resolve_path(text: &str, origin: &ParamOrigin) -> PathBuf {
    let path = PathBuf::from(text);
    match origin {
        ParamOrigin::File { path: file, .. } if path.is_relative() => {
            file.parent().map(|dir| dir.join(&path)).unwrap_or(path)
        }
        _ => path,
    }
}

/// The known name nearest to a mistyped one, if any is close.
fn closest(name: &str, known: &[String]) -> Option<String> {
    known
        .iter()
        .map(|k| (edit_distance(name, k), k))
        .filter(|(d, k)| *d <= 3.max(k.len() / 4))
        .min()
        .map(|(_, k)| k.clone())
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
