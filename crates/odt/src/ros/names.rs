//! ROS 2 command-line arguments (`--ros-args ...`) and name resolution, as rcl does them: the
//! node's namespace and name, relative and private (`~`) names, and remapping rules.

use std::path::PathBuf;

use thiserror::Error;

/// A `--ros-args` section that cannot be used; names the argument.
#[derive(Debug, Error, PartialEq)]
pub enum RosArgsError {
    /// A flag that takes a value is the last argument; holds the flag.
    #[error("--ros-args: '{0}' needs a value")]
    MissingValue(String),
    /// An argument that is not a ROS 2 argument; holds it.
    #[error("--ros-args: '{0}' is not a ROS argument (known: -r/--remap, -p/--param, --params-file, --log-level, --enable-/--disable-rosout-logs, --enable-/--disable-stdout-logs, --enable-/--disable-external-lib-logs, -e/--enclave)")]
    Unknown(String),
    /// A `-r` rule without `:=`, or with an empty side; holds the rule.
    #[error("--ros-args: remapping rule '{0}' is not FROM:=TO")]
    BadRemap(String),
    /// A `-p` value without `:=`; holds it.
    #[error("--ros-args: parameter '{0}' is not NAME:=VALUE")]
    BadParam(String),
    /// A `--log-level` that names no severity; holds it.
    #[error("--ros-args: log level '{0}' is not one of debug, info, warn, error, fatal")]
    BadLogLevel(String),
}

/// A name that is not a valid ROS 2 name.
#[derive(Debug, Error, PartialEq)]
pub enum NameError {
    /// The name breaks a rule of ROS 2 names (empty, a bad character, too long, ...).
    #[error("'{name}' is not a valid ROS 2 {kind}: {reason}")]
    Invalid {
        /// The name as given.
        name: String,
        /// What it names: `node name`, `namespace`, or `topic or service name`.
        kind: &'static str,
        /// The rule it breaks.
        reason: &'static str,
    },
}

/// Severity of a log line, as ROS 2 orders them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum LogLevel {
    /// Detail for finding a fault.
    Debug,
    /// What the node does, in the normal course.
    Info,
    /// Something is off, but the node goes on.
    Warn,
    /// Something failed; the node goes on without it.
    Error,
    /// The node cannot go on.
    Fatal,
}

impl LogLevel {
    fn parse(text: &str) -> Option<Self> {
        match text.to_ascii_lowercase().as_str() {
            "debug" => Some(LogLevel::Debug),
            "info" => Some(LogLevel::Info),
            "warn" | "warning" => Some(LogLevel::Warn),
            "error" => Some(LogLevel::Error),
            "fatal" => Some(LogLevel::Fatal),
            _ => None,
        }
    }

    /// The level as log lines write it: `DEBUG`, `INFO`, `WARN`, `ERROR`, `FATAL`.
    pub fn name(self) -> &'static str {
        match self {
            LogLevel::Debug => "DEBUG",
            LogLevel::Info => "INFO",
            LogLevel::Warn => "WARN",
            LogLevel::Error => "ERROR",
            LogLevel::Fatal => "FATAL",
        }
    }
}

/// One remapping rule as written, `[NODE:]FROM:=TO`.
#[derive(Clone, Debug, PartialEq)]
pub struct RemapRule {
    /// The rule applies only to the node of this name, when given.
    pub node: Option<String>,
    /// The name to replace, as written (without a `rostopic://` or `rosservice://` scheme), or
    /// `__node`, `__name`, `__ns`.
    pub from: String,
    /// What replaces it, as written.
    pub to: String,
}

/// What `--ros-args` sections said, in order.
#[derive(Clone, Debug, PartialEq)]
pub struct RosArgs {
    /// `-r` rules in order, `__node`/`__name` and `__ns` among them.
    pub remaps: Vec<RemapRule>,
    /// `--params-file FILE`, in order.
    pub params_files: Vec<PathBuf>,
    /// `-p [NODE:]NAME:=VALUE`, in order: (node, `NAME:=VALUE`).
    pub params: Vec<(Option<String>, String)>,
    /// `--log-level`: lines below it are not logged (default INFO).
    pub log_level: LogLevel,
    /// Log lines go to /rosout (default; `--disable-rosout-logs` turns it off).
    pub rosout_logs: bool,
    /// Log lines go to the console (default; `--disable-stdout-logs` turns it off).
    pub stdout_logs: bool,
    /// `-e`/`--enclave NAME`: the security enclave (the last one given).
    pub enclave: Option<String>,
}

impl Default for RosArgs {
    fn default() -> Self {
        Self {
            remaps: Vec::new(),
            params_files: Vec::new(),
            params: Vec::new(),
            log_level: LogLevel::Info,
            rosout_logs: true,
            stdout_logs: true,
            enclave: None,
        }
    }
}

impl RosArgs {
    /// Parses the arguments after `--ros-args`; a `--` ends a section and another `--ros-args`
    /// starts the next one, as rcl reads them.
    pub fn parse(args: &[String]) -> Result<Self, RosArgsError> {
        let mut parsed = RosArgs::default();
        let mut args = args.iter();
        while let Some(arg) = args.next() {
            let mut value = |flag: &str| {
                args.next()
                    .cloned()
                    .ok_or_else(|| RosArgsError::MissingValue(flag.into()))
            };
            match arg.as_str() {
                "--ros-args" | "--" => {}
                "-r" | "--remap" => parsed.add_remap(&value(arg)?)?,
                "-p" | "--param" => {
                    let assignment = value(arg)?;
                    let (name, _) = assignment
                        .split_once(":=")
                        .ok_or_else(|| RosArgsError::BadParam(assignment.clone()))?;
                    let node = name.rsplit_once(':').map(|(node, _)| node.to_string());
                    let assignment = match &node {
                        Some(node) => assignment[node.len() + 1..].to_string(),
                        None => assignment.clone(),
                    };
                    parsed.params.push((node, assignment));
                }
                "--params-file" => parsed.params_files.push(PathBuf::from(value(arg)?)),
                "--log-level" => {
                    let level = value(arg)?;
                    // `NAME:=LEVEL` sets one logger's level: ODT has one logger.
                    let text = level.rsplit_once(":=").map_or(level.as_str(), |(_, l)| l);
                    parsed.log_level = LogLevel::parse(text)
                        .ok_or_else(|| RosArgsError::BadLogLevel(level.clone()))?;
                }
                "--enable-rosout-logs" => parsed.rosout_logs = true,
                "--disable-rosout-logs" => parsed.rosout_logs = false,
                "--enable-stdout-logs" => parsed.stdout_logs = true,
                "--disable-stdout-logs" => parsed.stdout_logs = false,
                // ODT uses no external logging library: nothing to switch.
                "--enable-external-lib-logs" | "--disable-external-lib-logs" => {}
                "-e" | "--enclave" => parsed.enclave = Some(value(arg)?),
                other => return Err(RosArgsError::Unknown(other.into())),
            }
        }
        Ok(parsed)
    }

    fn add_remap(&mut self, rule: &str) -> Result<(), RosArgsError> {
        let (from, to) = rule
            .split_once(":=")
            .ok_or_else(|| RosArgsError::BadRemap(rule.into()))?;
        // `rostopic://` and `rosservice://` say what kind of name a rule is for; ODT's names
        // are distinct across kinds, so the rule applies to the name either way.
        // `NODE:NAME`; the colon of a `rostopic://` scheme is followed by `//`, a node's by a name.
        let (node, from) = match from.split_once(':') {
            Some((node, name)) if !name.starts_with("//") => (Some(node.to_string()), name),
            _ => (None, from),
        };
        let from = ["rostopic://", "rosservice://"]
            .iter()
            .find_map(|scheme| from.strip_prefix(scheme))
            .unwrap_or(from);
        if from.is_empty() || to.is_empty() {
            return Err(RosArgsError::BadRemap(rule.into()));
        }
        self.remaps.push(RemapRule {
            node,
            from: from.to_string(),
            to: to.to_string(),
        });
        Ok(())
    }
}

fn invalid(name: &str, kind: &'static str, reason: &'static str) -> NameError {
    NameError::Invalid {
        name: name.to_string(),
        kind,
        reason,
    }
}

/// A token of a name: letters, digits and underscores, not starting with a digit.
fn validate_token(token: &str, kind: &'static str) -> Result<(), NameError> {
    let mut chars = token.chars();
    match chars.next() {
        None => Err(invalid(token, kind, "it is empty")),
        Some(c) if c.is_ascii_digit() => Err(invalid(token, kind, "it starts with a digit")),
        _ if !token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') => Err(invalid(
            token,
            kind,
            "only letters, digits and '_' are allowed",
        )),
        _ => Ok(()),
    }
}

fn validate_namespace(namespace: &str) -> Result<(), NameError> {
    if namespace == "/" {
        return Ok(());
    }
    if namespace.ends_with('/') {
        return Err(invalid(namespace, "namespace", "it ends with '/'"));
    }
    namespace[1..]
        .split('/')
        .try_for_each(|t| validate_token(t, "namespace"))
}

/// The longest name rmw takes.
const MAX_NAME_LENGTH: usize = 255;

/// The node's place in the ROS graph: names are expanded and remapped against it.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeNames {
    /// Absolute: `/` or `/a/b`.
    pub namespace: String,
    /// The node's name, a single token.
    pub node: String,
    /// Expanded rules that apply to this node, in order: (from, to), both fully qualified.
    remaps: Vec<(String, String)>,
}

impl NodeNames {
    /// The names of a node called `default_node` in the root namespace, with `args` applied. A
    /// rule for a named node applies when it names this one: `__node` and `__ns` rules by the
    /// node's default name (as rcl matches them), the others by its final name.
    pub fn new(default_node: &str, args: &RosArgs) -> Result<Self, NameError> {
        let mut names = NodeNames {
            namespace: "/".into(),
            node: default_node.into(),
            remaps: Vec::new(),
        };
        let for_node = |rule: &RemapRule, name: &str| rule.node.as_ref().is_none_or(|n| n == name);
        for rule in args.remaps.iter().filter(|r| for_node(r, default_node)) {
            match rule.from.as_str() {
                "__node" | "__name" => names.node = rule.to.clone(),
                "__ns" if !rule.to.starts_with('/') => {
                    return Err(invalid(
                        &rule.to,
                        "namespace",
                        "__ns must be fully qualified (start with '/')",
                    ))
                }
                "__ns" => names.namespace = rule.to.clone(),
                _ => {}
            }
        }
        validate_token(&names.node, "node name")?;
        validate_namespace(&names.namespace)?;
        for rule in &args.remaps {
            if rule.from.starts_with("__") || !for_node(rule, &names.node) {
                continue;
            }
            let from = names.expand(&rule.from)?;
            let to = names.expand(&rule.to)?;
            names.remaps.push((from, to));
        }
        Ok(names)
    }

    /// The node's fully qualified name, `/namespace/node`.
    pub fn fully_qualified(&self) -> String {
        join(&self.namespace, &self.node)
    }

    /// Expands a topic or service name: `/x` stays, `~/x` is under the node, `x` under the
    /// namespace.
    pub fn expand(&self, name: &str) -> Result<String, NameError> {
        let expanded = if name == "~" {
            self.fully_qualified()
        } else if let Some(rest) = name.strip_prefix("~/") {
            join(&self.fully_qualified(), rest)
        } else if name.starts_with('/') {
            name.to_string()
        } else {
            join(&self.namespace, name)
        };
        if expanded.len() < 2 || expanded.ends_with('/') {
            return Err(invalid(
                name,
                "topic or service name",
                "it has no base name",
            ));
        }
        if expanded.len() > MAX_NAME_LENGTH {
            return Err(invalid(
                name,
                "topic or service name",
                "it is longer than 255 characters",
            ));
        }
        expanded[1..]
            .split('/')
            .try_for_each(|t| validate_token(t, "topic or service name"))
            .map_err(|_| {
                invalid(
                    name,
                    "topic or service name",
                    "tokens are letters, digits and '_', not starting with a digit",
                )
            })?;
        Ok(expanded)
    }

    /// The fully qualified name the node uses for `name`: expanded, then the first rule whose
    /// `from` equals it replaces it.
    pub fn resolve(&self, name: &str) -> Result<String, NameError> {
        let expanded = self.expand(name)?;
        Ok(self
            .remaps
            .iter()
            .find(|(from, _)| *from == expanded)
            .map_or(expanded, |(_, to)| to.clone()))
    }
}

fn join(namespace: &str, name: &str) -> String {
    if namespace.ends_with('/') {
        format!("{namespace}{name}")
    } else {
        format!("{namespace}/{name}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(list: &[&str]) -> RosArgs {
        RosArgs::parse(&list.iter().map(|s| s.to_string()).collect::<Vec<_>>()).unwrap()
    }

    #[test]
    fn names_expand_and_remap_as_rcl_does() {
        let a = args(&[
            "-r",
            "__ns:=/robot1",
            "-r",
            "__node:=tracker",
            "-r",
            "joint_states:=/arm/joint_states",
            "-r",
            "other_node:distances:=/nope",
            "-r",
            "tracker:~/save_map:=/maps/save",
        ]);
        let names = NodeNames::new("odt", &a).unwrap();
        assert_eq!(names.fully_qualified(), "/robot1/tracker");
        assert_eq!(names.resolve("joint_states").unwrap(), "/arm/joint_states");
        assert_eq!(names.resolve("distances").unwrap(), "/robot1/distances");
        assert_eq!(names.resolve("/diagnostics").unwrap(), "/diagnostics");
        assert_eq!(names.resolve("~/save_map").unwrap(), "/maps/save");
        assert_eq!(
            names.resolve("~/clear_map").unwrap(),
            "/robot1/tracker/clear_map"
        );
        // A rule written with the full name of a relative one matches it too.
        let a = args(&["-r", "/distances:=d2"]);
        let names = NodeNames::new("odt", &a).unwrap();
        assert_eq!(names.resolve("distances").unwrap(), "/d2");
    }

    #[test]
    fn bad_arguments_are_named() {
        let parse =
            |list: &[&str]| RosArgs::parse(&list.iter().map(|s| s.to_string()).collect::<Vec<_>>());
        assert_eq!(parse(&["-r"]), Err(RosArgsError::MissingValue("-r".into())));
        assert_eq!(
            parse(&["--bogus"]),
            Err(RosArgsError::Unknown("--bogus".into()))
        );
        assert_eq!(
            parse(&["-r", "a=b"]),
            Err(RosArgsError::BadRemap("a=b".into()))
        );
        let names = |list: &[&str]| NodeNames::new("odt", &args(list));
        assert!(names(&["-r", "__node:=1x"]).is_err());
        assert!(names(&["-r", "__ns:=robot1"]).is_err());
        // Rules for another node leave this one alone; rules for it by its default name apply.
        let n = names(&[
            "-r",
            "other:__ns:=/x",
            "-r",
            "odt:__node:=tracker",
            "-r",
            "rostopic://a:=b",
            "-r",
            "tracker:rosservice://c:=d",
        ])
        .unwrap();
        assert_eq!(n.fully_qualified(), "/tracker");
        assert_eq!(n.resolve("a").unwrap(), "/b");
        assert_eq!(n.resolve("c").unwrap(), "/d");
        assert_eq!(n.resolve("a__b").unwrap(), "/a__b");
        assert!(n.resolve(&"x".repeat(300)).is_err());
        assert!(matches!(
            parse(&["--log-level", "loud"]),
            Err(RosArgsError::BadLogLevel(_))
        ));
        let a = args(&[
            "-p",
            "odt:distance.max_distance:=0.3",
            "-p",
            "map.resolution:=0.1",
        ]);
        assert_eq!(
            a.params,
            vec![
                (Some("odt".into()), "distance.max_distance:=0.3".into()),
                (None, "map.resolution:=0.1".into())
            ]
        );
        let names = NodeNames::new("odt", &RosArgs::default()).unwrap();
        assert!(names.resolve("bad name").is_err());
        assert!(names.resolve("a//b").is_err());
    }
}
