//! The schema of ODT's parameters: for each one its name, type, default, valid range, unit and
//! description. The reader takes values by these entries, so the defaults and the checks are the
//! schema's; the unknown-parameter check, `docs/configuration.md`'s table, the comments of
//! `config/params.yaml` (see [`super::docs`]) and the ROS 2 parameter descriptors all come from it.

use std::ops::Bound;
use std::path::PathBuf;

use super::params::{resolve_path, ParamOrigin, ParamValue, Parameters};

/// The unit of a parameter's value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Unit {
    /// A count, a name, a switch.
    None,
    /// Metres.
    Metre,
    /// Radians.
    Radian,
    /// Seconds.
    Second,
    /// Per second.
    Hertz,
    /// Metres per second.
    MetrePerSecond,
    /// Points per square metre.
    PerSquareMetre,
}

impl Unit {
    /// The unit's symbol; empty for [`Unit::None`].
    pub fn symbol(self) -> &'static str {
        match self {
            Unit::None => "",
            Unit::Metre => "m",
            Unit::Radian => "rad",
            Unit::Second => "s",
            Unit::Hertz => "Hz",
            Unit::MetrePerSecond => "m/s",
            Unit::PerSquareMetre => "1/m²",
        }
    }
}

/// One parameter. `name` is its dotted ROS 2 name; in a template, a parameter of each entry of a
/// list (e.g. `map.cad.*.file`), `*` stands for the entry's name.
#[derive(Clone, Copy, Debug)]
pub struct Param<K> {
    /// The dotted name, or the template with `*`.
    pub name: &'static str,
    /// Its type, default and valid range.
    pub kind: K,
    /// The unit of its value (of each element of an array).
    pub unit: Unit,
    /// What it does, as the documentation says it.
    pub description: &'static str,
    /// The parameter whose value is its default, if not the kind's default (a cylinder's own
    /// threshold defaults to the one for all).
    pub inherits: Option<&'static str>,
}

impl<K> Param<K> {
    /// The name of the parameter for the list entry `entry` (the name itself when not a template).
    pub fn name_for(&self, entry: &str) -> String {
        self.name.replacen('*', entry, 1)
    }
}

/// Why a value was refused: the wrong type (what was expected), or a value out of its range.
#[derive(Clone, Debug, PartialEq)]
pub enum Refusal {
    /// The value has another type; says which was expected.
    Type(String),
    /// The value has the type but not a valid value; says why.
    Value(String),
}

/// The ROS 2 parameter types ODT's parameters have (`rcl_interfaces/msg/ParameterType`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum RosType {
    /// `PARAMETER_BOOL`.
    Bool = 1,
    /// `PARAMETER_INTEGER`.
    Integer = 2,
    /// `PARAMETER_DOUBLE`.
    Double = 3,
    /// `PARAMETER_STRING`.
    String = 4,
    /// `PARAMETER_DOUBLE_ARRAY`.
    DoubleArray = 8,
    /// `PARAMETER_STRING_ARRAY`.
    StringArray = 9,
}

impl RosType {
    /// The type's name as the documentation writes it.
    pub fn name(self) -> &'static str {
        match self {
            RosType::Bool => "bool",
            RosType::Integer => "integer",
            RosType::Double => "double",
            RosType::String => "string",
            RosType::DoubleArray => "double array",
            RosType::StringArray => "string array",
        }
    }
}

/// The range of a numeric parameter as a ROS 2 parameter descriptor carries it: inclusive bounds
/// (the largest finite values where unbounded), step 0. An open bound is carried as its value and
/// stated in the descriptor's `additional_constraints`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DescriptorRange {
    /// `floating_point_range`.
    Double {
        /// `from_value`.
        from: f64,
        /// `to_value`.
        to: f64,
    },
    /// `integer_range`.
    Integer {
        /// `from_value`.
        from: i64,
        /// `to_value`.
        to: i64,
    },
}

/// What `ros2 param describe` shows of a parameter (`rcl_interfaces/msg/ParameterDescriptor`).
#[derive(Clone, Debug, PartialEq)]
pub struct Descriptor {
    /// The parameter's name (a template's entry filled in).
    pub name: String,
    /// Its type.
    pub ros_type: RosType,
    /// The description, with the unit.
    pub description: String,
    /// The valid values in words (open bounds, choices, lengths); empty when there is nothing to say.
    pub additional_constraints: String,
    /// Always true: the configuration is read and checked once, at start-up.
    pub read_only: bool,
    /// The numeric range, if any.
    pub range: Option<DescriptorRange>,
}

/// A parameter type: how a value is checked and converted, and how the type is documented.
pub trait Kind {
    /// What the reader returns.
    type Value;
    /// The value when the parameter is not set.
    fn default_value(&self) -> Self::Value;
    /// The value of a set parameter; paths resolve against `origin`.
    fn convert(&self, value: &ParamValue, origin: &ParamOrigin) -> Result<Self::Value, Refusal>;
    /// The ROS 2 type.
    fn ros_type(&self) -> RosType;
    /// The default as a parameter value (what an unset parameter reads as).
    fn default_param(&self) -> ParamValue;
    /// The valid values in words (`> 0`, `one of a, b`, `6 values or []`), if restricted.
    fn constraint(&self) -> Option<String> {
        None
    }
    /// The numeric range for the ROS 2 descriptor, if any.
    fn descriptor_range(&self) -> Option<DescriptorRange> {
        None
    }
    /// For a list of named entries, the prefix of their template parameters.
    fn entries(&self) -> Option<&'static str> {
        None
    }
}

/// A boolean.
#[derive(Clone, Copy, Debug)]
pub struct Bool {
    /// Its value when not set.
    pub default: bool,
}

/// An integer of at least `min`.
#[derive(Clone, Copy, Debug)]
pub struct Integer {
    /// Its value when not set.
    pub default: i64,
    /// The smallest valid value.
    pub min: i64,
}

/// A finite double within `low` and `high` (integers are taken as doubles).
#[derive(Clone, Copy, Debug)]
pub struct Double {
    /// Its value when not set.
    pub default: f64,
    /// The lower bound.
    pub low: Bound<f64>,
    /// The upper bound.
    pub high: Bound<f64>,
}

/// What a string parameter may hold.
#[derive(Clone, Copy, Debug)]
pub enum TextRule {
    /// Anything.
    Any,
    /// Anything but "".
    NonEmpty,
    /// One of these words.
    OneOf(&'static [&'static str]),
}

/// A string.
#[derive(Clone, Copy, Debug)]
pub struct Text {
    /// Its value when not set.
    pub default: &'static str,
    /// What it may hold.
    pub rule: TextRule,
}

/// An array of exactly `N` finite doubles.
#[derive(Clone, Copy, Debug)]
pub struct Doubles<const N: usize> {
    /// Its value when not set.
    pub default: [f64; N],
}

/// An array of exactly `N` finite doubles, or `[]` (the default) for none.
#[derive(Clone, Copy, Debug)]
pub struct OptionalDoubles<const N: usize>;

/// Any number of finite doubles, each at least 0; `[]` (the default) for none.
#[derive(Clone, Copy, Debug)]
pub struct DoubleList;

/// An array of strings, `[]` by default. A list of named entries (`entries` is `Some`) gives each
/// entry NAME the template parameters `ENTRIES.NAME.*`, e.g. `map.cad.models` and `map.cad.*.file`.
#[derive(Clone, Copy, Debug)]
pub struct Strings {
    /// The prefix of the entries' template parameters (`map.cad` for `map.cad.*.file`).
    pub entries: Option<&'static str>,
}

/// A path: relative to the params file it came from, or to the working directory when given on
/// the command line; "" (the default) is no path.
#[derive(Clone, Copy, Debug)]
pub struct File;

fn type_refusal(expected: &str) -> Refusal {
    Refusal::Type(expected.to_string())
}

fn finite(value: &ParamValue) -> Result<f64, Refusal> {
    let v = match value {
        ParamValue::Double(v) => *v,
        ParamValue::Integer(v) => *v as f64,
        _ => return Err(type_refusal("a double")),
    };
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Refusal::Value(format!("{v} is not a finite number")))
    }
}

fn doubles<const N: usize>(value: &ParamValue) -> Result<[f64; N], Refusal> {
    let values: Vec<f64> = match value {
        ParamValue::DoubleArray(v) => v.clone(),
        ParamValue::IntegerArray(v) => v.iter().map(|&i| i as f64).collect(),
        ParamValue::EmptyArray => Vec::new(),
        _ => return Err(type_refusal(&format!("an array of {N} doubles"))),
    };
    match <[f64; N]>::try_from(values.as_slice()) {
        Ok(array) if array.iter().all(|v| v.is_finite()) => Ok(array),
        _ => Err(Refusal::Value(format!(
            "expected {N} finite numbers, got {values:?}"
        ))),
    }
}

/// A double as the params file writes it: always with a decimal point or an exponent.
pub fn double_yaml(value: f64) -> String {
    format!("{value:?}")
}

/// A parameter value as the params file writes it.
pub fn value_yaml(value: &ParamValue) -> String {
    let list = |items: Vec<String>| format!("[{}]", items.join(", "));
    match value {
        ParamValue::Bool(b) => b.to_string(),
        ParamValue::Integer(i) => i.to_string(),
        ParamValue::Double(d) => double_yaml(*d),
        ParamValue::String(s) => yaml_string(s),
        ParamValue::BoolArray(v) => list(v.iter().map(|b| b.to_string()).collect()),
        ParamValue::IntegerArray(v) => list(v.iter().map(|i| i.to_string()).collect()),
        ParamValue::DoubleArray(v) => list(v.iter().map(|&d| double_yaml(d)).collect()),
        ParamValue::StringArray(v) => list(v.iter().map(|s| yaml_string(s)).collect()),
        ParamValue::EmptyArray => "[]".into(),
    }
}

impl Kind for Bool {
    type Value = bool;
    fn default_value(&self) -> bool {
        self.default
    }
    fn convert(&self, value: &ParamValue, _: &ParamOrigin) -> Result<bool, Refusal> {
        match value {
            ParamValue::Bool(b) => Ok(*b),
            _ => Err(type_refusal("a boolean")),
        }
    }
    fn ros_type(&self) -> RosType {
        RosType::Bool
    }
    fn default_param(&self) -> ParamValue {
        ParamValue::Bool(self.default)
    }
}

impl Kind for Integer {
    type Value = i64;
    fn default_value(&self) -> i64 {
        self.default
    }
    fn convert(&self, value: &ParamValue, _: &ParamOrigin) -> Result<i64, Refusal> {
        match value {
            ParamValue::Integer(v) if *v < self.min => {
                Err(Refusal::Value(format!("must be >= {}, got {v}", self.min)))
            }
            ParamValue::Integer(v) => Ok(*v),
            _ => Err(type_refusal("an integer")),
        }
    }
    fn ros_type(&self) -> RosType {
        RosType::Integer
    }
    fn default_param(&self) -> ParamValue {
        ParamValue::Integer(self.default)
    }
    fn constraint(&self) -> Option<String> {
        Some(format!(">= {}", self.min))
    }
    fn descriptor_range(&self) -> Option<DescriptorRange> {
        Some(DescriptorRange::Integer {
            from: self.min,
            to: i64::MAX,
        })
    }
}

impl Double {
    fn contains(&self, v: f64) -> bool {
        let above = match self.low {
            Bound::Included(low) => v >= low,
            Bound::Excluded(low) => v > low,
            Bound::Unbounded => true,
        };
        let below = match self.high {
            Bound::Included(high) => v <= high,
            Bound::Excluded(high) => v < high,
            Bound::Unbounded => true,
        };
        above && below
    }

    /// The bounds as words: `> 0`, `>= 0`, `(0, 1)`, `[0.5, 1)`; none when unbounded.
    fn range_words(&self) -> Option<String> {
        let number = |v: f64| format!("{v}");
        match (self.low, self.high) {
            (Bound::Unbounded, Bound::Unbounded) => None,
            (Bound::Included(low), Bound::Unbounded) => Some(format!(">= {}", number(low))),
            (Bound::Excluded(low), Bound::Unbounded) => Some(format!("> {}", number(low))),
            (Bound::Unbounded, Bound::Included(high)) => Some(format!("<= {}", number(high))),
            (Bound::Unbounded, Bound::Excluded(high)) => Some(format!("< {}", number(high))),
            (low, high) => {
                let (open, low) = match low {
                    Bound::Included(v) => ('[', v),
                    Bound::Excluded(v) => ('(', v),
                    Bound::Unbounded => ('(', f64::NEG_INFINITY),
                };
                let (close, high) = match high {
                    Bound::Included(v) => (']', v),
                    Bound::Excluded(v) => (')', v),
                    Bound::Unbounded => (')', f64::INFINITY),
                };
                Some(format!("in {open}{}, {}{close}", number(low), number(high)))
            }
        }
    }
}

impl Kind for Double {
    type Value = f64;
    fn default_value(&self) -> f64 {
        self.default
    }
    fn convert(&self, value: &ParamValue, _: &ParamOrigin) -> Result<f64, Refusal> {
        let v = finite(value)?;
        match self.range_words() {
            Some(words) if !self.contains(v) => {
                Err(Refusal::Value(format!("must be {words}, got {v}")))
            }
            _ => Ok(v),
        }
    }
    fn ros_type(&self) -> RosType {
        RosType::Double
    }
    fn default_param(&self) -> ParamValue {
        ParamValue::Double(self.default)
    }
    fn constraint(&self) -> Option<String> {
        self.range_words()
    }
    fn descriptor_range(&self) -> Option<DescriptorRange> {
        let value = |bound: Bound<f64>, unbounded: f64| match bound {
            Bound::Included(v) | Bound::Excluded(v) => v,
            Bound::Unbounded => unbounded,
        };
        self.range_words().map(|_| DescriptorRange::Double {
            from: value(self.low, f64::MIN),
            to: value(self.high, f64::MAX),
        })
    }
}

impl Kind for Text {
    type Value = String;
    fn default_value(&self) -> String {
        self.default.to_string()
    }
    fn convert(&self, value: &ParamValue, _: &ParamOrigin) -> Result<String, Refusal> {
        let ParamValue::String(s) = value else {
            return Err(type_refusal("a string"));
        };
        match self.rule {
            TextRule::NonEmpty if s.is_empty() => Err(Refusal::Value("must not be empty".into())),
            TextRule::OneOf(choices) if !choices.contains(&s.as_str()) => Err(Refusal::Value(
                format!("'{s}' is not one of {}", choices.join(", ")),
            )),
            _ => Ok(s.clone()),
        }
    }
    fn ros_type(&self) -> RosType {
        RosType::String
    }
    fn default_param(&self) -> ParamValue {
        ParamValue::String(self.default.to_string())
    }
    fn constraint(&self) -> Option<String> {
        match self.rule {
            TextRule::Any => None,
            TextRule::NonEmpty => Some("not empty".into()),
            TextRule::OneOf(choices) => Some(format!("one of {}", choices.join(", "))),
        }
    }
}

impl<const N: usize> Kind for Doubles<N> {
    type Value = [f64; N];
    fn default_value(&self) -> [f64; N] {
        self.default
    }
    fn convert(&self, value: &ParamValue, _: &ParamOrigin) -> Result<[f64; N], Refusal> {
        doubles(value)
    }
    fn ros_type(&self) -> RosType {
        RosType::DoubleArray
    }
    fn default_param(&self) -> ParamValue {
        ParamValue::DoubleArray(self.default.to_vec())
    }
    fn constraint(&self) -> Option<String> {
        Some(format!("{N} values"))
    }
}

impl<const N: usize> Kind for OptionalDoubles<N> {
    type Value = Option<[f64; N]>;
    fn default_value(&self) -> Self::Value {
        None
    }
    fn convert(&self, value: &ParamValue, _: &ParamOrigin) -> Result<Self::Value, Refusal> {
        match value {
            ParamValue::EmptyArray => Ok(None),
            value => doubles(value).map(Some),
        }
    }
    fn ros_type(&self) -> RosType {
        RosType::DoubleArray
    }
    fn default_param(&self) -> ParamValue {
        ParamValue::EmptyArray
    }
    fn constraint(&self) -> Option<String> {
        Some(format!("{N} values, or [] for none"))
    }
}

impl Kind for DoubleList {
    type Value = Vec<f64>;
    fn default_value(&self) -> Vec<f64> {
        Vec::new()
    }
    fn convert(&self, value: &ParamValue, _: &ParamOrigin) -> Result<Vec<f64>, Refusal> {
        let values: Vec<f64> = match value {
            ParamValue::DoubleArray(v) => v.clone(),
            ParamValue::IntegerArray(v) => v.iter().map(|&i| i as f64).collect(),
            ParamValue::EmptyArray => Vec::new(),
            _ => return Err(type_refusal("an array of doubles")),
        };
        match values.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
            Some(bad) => Err(Refusal::Value(format!(
                "every value must be a finite number >= 0, got {bad}"
            ))),
            None => Ok(values),
        }
    }
    fn ros_type(&self) -> RosType {
        RosType::DoubleArray
    }
    fn default_param(&self) -> ParamValue {
        ParamValue::EmptyArray
    }
    fn constraint(&self) -> Option<String> {
        Some("values >= 0, or [] for none".into())
    }
}

impl Kind for Strings {
    type Value = Vec<String>;
    fn default_value(&self) -> Vec<String> {
        Vec::new()
    }
    fn convert(&self, value: &ParamValue, _: &ParamOrigin) -> Result<Vec<String>, Refusal> {
        match value {
            ParamValue::StringArray(v) => Ok(v.clone()),
            ParamValue::EmptyArray => Ok(Vec::new()),
            _ => Err(type_refusal("a string array")),
        }
    }
    fn ros_type(&self) -> RosType {
        RosType::StringArray
    }
    fn default_param(&self) -> ParamValue {
        ParamValue::EmptyArray
    }
    fn entries(&self) -> Option<&'static str> {
        self.entries
    }
}

impl Kind for File {
    type Value = Option<PathBuf>;
    fn default_value(&self) -> Option<PathBuf> {
        None
    }
    fn convert(&self, value: &ParamValue, origin: &ParamOrigin) -> Result<Self::Value, Refusal> {
        match value {
            ParamValue::String(s) if s.is_empty() => Ok(None),
            ParamValue::String(s) => Ok(Some(resolve_path(s, origin))),
            _ => Err(type_refusal("a path string")),
        }
    }
    fn ros_type(&self) -> RosType {
        RosType::String
    }
    fn default_param(&self) -> ParamValue {
        ParamValue::String(String::new())
    }
}

/// A string as the params file writes it: quoted when YAML would read it as something else.
pub fn yaml_string(text: &str) -> String {
    let plain = !text.is_empty()
        && text
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-./=".contains(c))
        && text.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
        && !["true", "false", "yes", "no", "on", "off", "null"]
            .contains(&text.to_ascii_lowercase().as_str());
    if plain {
        text.to_string()
    } else {
        format!("{text:?}")
    }
}

/// A parameter of the schema, whatever its type: what its documentation and its descriptor need.
pub trait Described: Sync {
    /// The dotted name, or the template with `*`.
    fn name(&self) -> &'static str;
    /// The unit.
    fn unit(&self) -> Unit;
    /// What it does.
    fn description(&self) -> &'static str;
    /// The ROS 2 type.
    fn ros_type(&self) -> RosType;
    /// The default, as YAML.
    fn default_yaml(&self) -> String;
    /// The default as a parameter value.
    fn default_param(&self) -> ParamValue;
    /// The valid values in words, if restricted.
    fn constraint(&self) -> Option<String>;
    /// For a list of named entries, the prefix of their template parameters.
    fn entries(&self) -> Option<&'static str> {
        None
    }
    /// The parameter whose value is its default, if any.
    fn inherits(&self) -> Option<&'static str>;
    /// The ROS 2 parameter descriptor of the parameter called `name` (this one, or an entry's).
    fn descriptor(&self, name: &str) -> Descriptor;
}

impl<K: Kind + Sync> Described for Param<K> {
    fn name(&self) -> &'static str {
        self.name
    }
    fn unit(&self) -> Unit {
        self.unit
    }
    fn description(&self) -> &'static str {
        self.description
    }
    fn ros_type(&self) -> RosType {
        self.kind.ros_type()
    }
    fn default_yaml(&self) -> String {
        value_yaml(&self.kind.default_param())
    }
    fn default_param(&self) -> ParamValue {
        self.kind.default_param()
    }
    fn constraint(&self) -> Option<String> {
        self.kind.constraint()
    }
    fn entries(&self) -> Option<&'static str> {
        self.kind.entries()
    }
    fn inherits(&self) -> Option<&'static str> {
        self.inherits
    }
    fn descriptor(&self, name: &str) -> Descriptor {
        let unit = match self.unit {
            Unit::None => String::new(),
            unit => format!(" Unit: {}.", unit.symbol()),
        };
        Descriptor {
            name: name.to_string(),
            ros_type: self.kind.ros_type(),
            description: format!("{}{unit}", self.description),
            additional_constraints: self.kind.constraint().unwrap_or_default(),
            read_only: true,
            range: self.kind.descriptor_range(),
        }
    }
}

const AT_LEAST_0: Double = Double {
    default: 0.0,
    low: Bound::Included(0.0),
    high: Bound::Unbounded,
};

const PROBABILITY: Double = Double {
    default: 0.5,
    low: Bound::Excluded(0.0),
    high: Bound::Excluded(1.0),
};

/// The `inherits` of a parameter declared with or without one.
macro_rules! inherited {
    () => {
        None
    };
    ($from:literal) => {
        Some($from)
    };
}

/// Declares each parameter as a constant and lists them all, in order, as [`SCHEMA`].
macro_rules! schema {
    ($(
        $id:ident: $kind:ty = $name:literal, $unit:ident, $value:expr,
        $(inherits $inherits:literal,)? $description:literal;
    )*) => {
        $(
            #[doc = concat!("`", $name, "`: ", $description)]
            pub const $id: Param<$kind> = Param {
                name: $name,
                kind: $value,
                unit: Unit::$unit,
                description: $description,
                inherits: inherited!($($inherits)?),
            };
        )*
        /// Every parameter, in the order the params file and the documentation list them.
        pub const SCHEMA: &[&dyn Described] = &[$(&$id),*];
    };
}

schema! {
    ROBOT_URDF: File = "robot.urdf", None, File,
        "URDF of the robot: kinematics (joints, origins, axes, limits, mimics) and, when no description is given, \
         the collision geometry the cylinders are derived from. Needed by everything that uses the robot.";
    ROBOT_DESCRIPTION: File = "robot.description", None, File,
        "XML robot description with the cylinders (brand, model, root_frame, one `<cylinder>` per part); \
         empty: derive one conservative cylinder per URDF collision element instead.";
    ROBOT_PACKAGES: Strings = "robot.packages", None, Strings { entries: None },
        "Package map for package://NAME/... mesh URIs, entries \"NAME=DIR\": package://NAME/x is DIR/x \
         (the command line adds entries with --package NAME=DIR).";
    ROBOT_MESH_PADDING: Double = "robot.mesh_padding", Metre, AT_LEAST_0,
        "Added to the radius and both ends of cylinders derived from meshes.";
    ROBOT_SRDF: File = "robot.srdf", None, File,
        "MoveIt SRDF of the robot: the link pairs of its <disable_collisions> elements are no self pairs \
         (every link it names must be the URDF's); empty: none.";
    ROBOTS_NAMES: Strings = "robots.names", None, Strings { entries: Some("robots") },
        "Names of the robots of a cell, each with the parameters robots.NAME.* in place of robot.* and \
         world_from_root.*; every link, joint and cylinder is then named NAME/... (names: letters, digits and \
         _); []: the one robot of robot.*.";
    ROBOTS_URDF: File = "robots.*.urdf", None, File,
        "URDF of the robot, as robot.urdf. Required.";
    ROBOTS_DESCRIPTION: File = "robots.*.description", None, File,
        "XML robot description with the robot's cylinders, as robot.description; empty: derived from the URDF.";
    ROBOTS_PACKAGES: Strings = "robots.*.packages", None, Strings { entries: None },
        "Package map of the robot's mesh URIs, as robot.packages.";
    ROBOTS_MESH_PADDING: Double = "robots.*.mesh_padding", Metre, AT_LEAST_0,
        "Added to the radius and both ends of the robot's cylinders derived from meshes.";
    ROBOTS_SRDF: File = "robots.*.srdf", None, File,
        "MoveIt SRDF of the robot, as robot.srdf (it names the robot's links without NAME/).";
    ROBOTS_TRANSLATION: Doubles<3> = "robots.*.world_from_root.translation", Metre,
        Doubles { default: [0.0; 3] },
        "Position x, y, z of the robot's root link in the world frame.";
    ROBOTS_ROTATION: Doubles<3> = "robots.*.world_from_root.rotation_rpy", Radian,
        Doubles { default: [0.0; 3] },
        "Orientation roll, pitch, yaw of the robot's root link in the world frame.";
    ROBOTS_JOINT_STATES: Text = "robots.*.joint_states", None, Text { default: "", rule: TextRule::Any },
        "The robot's sensor_msgs/JointState topic, its joints named as its URDF names them (relative names \
         resolve against the namespace; robots may share one); empty: NAME/joint_states.";
    ROBOTS_MAX_STAMP_SKEW: Double = "robots.max_stamp_skew", Second,
        Double { default: 0.1, ..AT_LEAST_0 },
        "With several robots: a robot whose joint states are stamped more than this before the newest \
         robot's, or arrived more than node.joint_state_timeout before it, has no pose (NO_POSE) until it \
         catches up.";
    WORLD_FRAME: Text = "world_frame", None, Text { default: "world", rule: TextRule::NonEmpty },
        "Name of the fixed frame of the cell: the frame of every output.";
    WORLD_FROM_ROOT_TRANSLATION: Doubles<3> = "world_from_root.translation", Metre,
        Doubles { default: [0.0; 3] },
        "Position x, y, z of the robot's root link (the description's root_frame) in the world frame.";
    WORLD_FROM_ROOT_ROTATION: Doubles<3> = "world_from_root.rotation_rpy", Radian,
        Doubles { default: [0.0; 3] },
        "Orientation roll, pitch, yaw of the robot's root link in the world frame (URDF convention: \
         R = Rz(yaw) Ry(pitch) Rx(roll)).";
    MAP_RESOLUTION: Double = "map.resolution", Metre,
        Double { default: 0.05, low: Bound::Excluded(0.0), high: Bound::Unbounded },
        "Edge of a cell.";
    MAP_PROB_HIT: Double = "map.prob_hit", None,
        Double { default: 0.7, low: Bound::Included(0.5), ..PROBABILITY },
        "Probability of a cell that a ray ends in (a hit), as OctoMap's.";
    MAP_PROB_MISS: Double = "map.prob_miss", None,
        Double { default: 0.4, high: Bound::Included(0.5), ..PROBABILITY },
        "Probability of a cell that a ray passes through (a miss), as OctoMap's.";
    MAP_CLAMPING_MIN: Double = "map.clamping_min", None, Double { default: 0.1192, ..PROBABILITY },
        "A cell's probability is clamped to at least this (at most map.clamping_max).";
    MAP_CLAMPING_MAX: Double = "map.clamping_max", None, Double { default: 0.971, ..PROBABILITY },
        "A cell's probability is clamped to at most this.";
    MAP_OCCUPANCY_THRESHOLD: Double = "map.occupancy_threshold", None, PROBABILITY,
        "A cell at or above this probability is occupied.";
    MAP_STATIC_CAD: Bool = "map.static_cad", None, Bool { default: true },
        "Cells from CAD models are static: sensor rays never clear them (the fixed structure of the cell \
         cannot be erased by sensor noise or occlusion).";
    MAP_SELF_FILTER_PADDING: Double = "map.self_filter_padding", Metre,
        Double { default: 0.05, ..AT_LEAST_0 },
        "Depth points within this distance of the robot's cylinders (radius and both ends) are the robot \
         itself and are dropped before insertion.";
    MAP_FILE: File = "map.file", None, File,
        "An OctoMap file (.bt or .ot) to start from, at map.resolution; empty: an empty map.";
    CAD_MODELS: Strings = "map.cad.models", None, Strings { entries: Some("map.cad") },
        "Names of the CAD models of the cell; each NAME has the parameters map.cad.NAME.*.";
    CAD_FILE: File = "map.cad.*.file", None, File,
        "Mesh file of the model: STL (binary or ASCII), OBJ, PLY or COLLADA (.dae). Required.";
    CAD_TRANSLATION: Doubles<3> = "map.cad.*.translation", Metre, Doubles { default: [0.0; 3] },
        "Position of the mesh's frame in the world frame.";
    CAD_ROTATION: Doubles<3> = "map.cad.*.rotation_rpy", Radian, Doubles { default: [0.0; 3] },
        "Orientation roll, pitch, yaw of the mesh's frame in the world frame.";
    CAD_SCALE: Doubles<3> = "map.cad.*.scale", None, Doubles { default: [1.0; 3] },
        "Scale per axis from file units to metres (0.001 for a file in mm); no zero.";
    CAD_MODE: Text = "map.cad.*.mode", None,
        Text { default: "voxelize", rule: TextRule::OneOf(&["voxelize", "sample"]) },
        "\"voxelize\": every cell the surface touches, conservative; or \"sample\": random surface samples as \
         CloudCompare draws them, each a hit (the seed paper's method), by sample_points or sample_density \
         (exactly one of them above 0), seeded by seed.";
    CAD_SAMPLE_POINTS: Integer = "map.cad.*.sample_points", None, Integer { default: 0, min: 0 },
        "Mode sample: about this many points in all.";
    CAD_SAMPLE_DENSITY: Double = "map.cad.*.sample_density", PerSquareMetre, AT_LEAST_0,
        "Mode sample: this many points per square metre of surface.";
    CAD_SEED: Integer = "map.cad.*.seed", None, Integer { default: 0, min: 0 },
        "Mode sample: the seed of the random samples.";
    CAD_FILL: Bool = "map.cad.*.fill", None, Bool { default: false },
        "Also occupy the inside of a closed mesh (so a cylinder inside a solid sees it).";
    DISTANCE_MAX_DISTANCE: Double = "distance.max_distance", Metre,
        Double { default: 0.5, ..AT_LEAST_0 },
        "The margin: a cylinder with no occupied voxel within it is OUT_OF_RANGE (distance +inf).";
    DISTANCE_METHOD: Text = "distance.method", None,
        Text { default: "search", rule: TextRule::OneOf(&["search", "bounding_box"]) },
        "\"search\": nearest first over the octree, exact over the whole map; or \"bounding_box\": the seed \
         paper's method, only the voxels whose centers lie in the cylinders' bounding box grown by \
         max_distance, a baseline for comparison and not for safety use (it misses a nearest voxel whose \
         center lies outside that box, even a large pruned leaf the cylinder is inside).";
    PAIRS_SELF: Bool = "pairs.self", None, Bool { default: true },
        "Self distances: for every cylinder, the nearest cylinder of the robot that may collide with it (not \
         of its own body, nor of an adjacent one unless pairs.adjacent, nor a pair the SRDF or pairs.disabled \
         names), within distance.max_distance, on the topic pair_distances.";
    PAIRS_ADJACENT: Bool = "pairs.adjacent", None, Bool { default: false },
        "Count the pairs of adjacent bodies too (links joined by one moving joint; MoveIt leaves them out).";
    PAIRS_DISABLED: Strings = "pairs.disabled", None, Strings { entries: None },
        "Link pairs that do not count, besides the SRDF's: entries \"LINK_A LINK_B\" (in a cell the links' names \
         NAME/LINK, and pairs of two robots too).";
    NODE_SERVICE_MAPPING: Text = "node.service_mapping", None,
        Text { default: "fastrtps", rule: TextRule::OneOf(&["fastrtps", "cyclonedds"]) },
        "How the services are carried over DDS, as the caller's ROS middleware does it: \"fastrtps\" \
         (rmw_fastrtps_cpp, ROS 2's default) or \"cyclonedds\" (rmw_cyclonedds_cpp).";
    NODE_JOINT_STATE_TIMEOUT: Double = "node.joint_state_timeout", Second,
        Double { default: 0.5, low: Bound::Excluded(0.0), high: Bound::Unbounded },
        "No joint state for longer than this is a WARN on /diagnostics and makes the safety verdict UNKNOWN.";
    NODE_MARKER_RATE: Double = "node.marker_rate", Hertz, Double { default: 10.0, ..AT_LEAST_0 },
        "distance_markers (RViz) are published at most this often; 0: never.";
    CLOUDS_TOPICS: Strings = "clouds.topics", None, Strings { entries: None },
        "sensor_msgs/PointCloud2 topics (relative names resolve against the namespace); []: no clouds.";
    CLOUDS_RELIABLE: Bool = "clouds.reliable", None, Bool { default: false },
        "Reliable subscriptions (matched by reliable publishers only, lost fragments sent again) instead of \
         best effort (sensor-data QoS, matched by every publisher).";
    CLOUDS_MAX_RANGE: Double = "clouds.max_range", Metre,
        Double { default: -1.0, low: Bound::Unbounded, high: Bound::Unbounded },
        "Rays longer than this are cleared up to it and give no hit; negative: unlimited.";
    CLOUDS_CROP_BOX: OptionalDoubles<6> = "clouds.crop_box", Metre, OptionalDoubles,
        "Only points in this box of the world frame count: [min_x, min_y, min_z, max_x, max_y, max_z], \
         min <= max; []: no box.";
    CLOUDS_DOWNSAMPLE: Double = "clouds.downsample", Metre, AT_LEAST_0,
        "Downsampling leaf (one point per leaf: the centroid of its points); 0: none.";
    CLOUDS_TF_TOLERANCE: Double = "clouds.tf_tolerance", Second,
        Double { default: 0.05, ..AT_LEAST_0 },
        "A transform or joint state within this of a cloud's stamp stands for it when none brackets it.";
    CLOUDS_WAIT: Double = "clouds.wait", Second, Double { default: 0.2, ..AT_LEAST_0 },
        "How long a cloud waits for its transform and joint state to arrive.";
    CLOUDS_MAX_POINTS: Integer = "clouds.max_points", None, Integer { default: 5_000_000, min: 1 },
        "Clouds with more points are dropped.";
    CLOUDS_MAX_STAMP_OFFSET: Double = "clouds.max_stamp_offset", Second,
        Double { default: 10.0, low: Bound::Excluded(0.0), high: Bound::Unbounded },
        "Clouds stamped further than this from the node's clock (past or future) are dropped.";
    CLOUDS_OCCUPIED_VOXELS_RATE: Double = "clouds.occupied_voxels_rate", Hertz,
        Double { default: 1.0, ..AT_LEAST_0 },
        "occupied_voxels (the occupied cells' centers, for RViz) at most this often; 0: never.";
    CLOUDS_THREADS: Integer = "clouds.threads", None, Integer { default: 1, min: 1 },
        "Threads that integrate a cloud (the other cores stay with the distances).";
    CLOUDS_MAX_TRANSFORM_JUMP: Double = "clouds.max_transform_jump", Metre,
        Double { default: 1.0, ..AT_LEAST_0 },
        "A sensor that moved further than this between two clouds of a topic (by the transforms at their \
         stamps) is warned about; the cloud is still inserted where its transform puts it.";
    CLOUDS_MAX_MAP_AGE: Double = "clouds.max_map_age", Second,
        Double { default: 2.0, low: Bound::Excluded(0.0), high: Bound::Unbounded },
        "No cloud integrated for longer than this (the map is that old: the clouds stopped, or none can be \
         placed) is a WARN on /diagnostics and in the log.";
    SAFETY_RATE: Double = "safety.rate", Hertz,
        Double { default: 50.0, low: Bound::Excluded(0.0), high: Bound::Included(1000.0) },
        "The verdict on the safety topic is also published this often on a timer of its own, so that it never \
         goes quiet; the topic offers a Deadline QoS of twice the period.";
    SAFETY_MAX_MAP_AGE: Double = "safety.max_map_age", Second,
        Double { default: 1.0, low: Bound::Excluded(0.0), high: Bound::Unbounded },
        "With clouds: a map that has not changed for longer than this (no cloud integrated) makes the verdict \
         UNKNOWN.";
    SAFETY_WATCHDOG: Double = "safety.watchdog", Second,
        Double { default: 0.25, low: Bound::Excluded(0.0), high: Bound::Unbounded },
        "A distance computation that has not finished after this long makes the timer's verdict UNKNOWN.";
    SAFETY_HYSTERESIS: Double = "safety.hysteresis", Metre, Double { default: 0.02, ..AT_LEAST_0 },
        "Leaving PROTECTIVE_STOP or WARNING needs the distance above the threshold plus this, for \
         safety.hold_time; entering is immediate.";
    SAFETY_HOLD_TIME: Double = "safety.hold_time", Second, Double { default: 0.5, ..AT_LEAST_0 },
        "How long the distance must stay above the threshold plus safety.hysteresis to leave a state.";
    SAFETY_WARNING_DISTANCE: Double = "safety.warning_distance", Metre, AT_LEAST_0,
        "Without SSM: a cylinder's distance at or below this is a WARNING; for every cylinder without its own; \
         at most distance.max_distance minus safety.hysteresis.";
    SAFETY_STOP_DISTANCE: Double = "safety.stop_distance", Metre, AT_LEAST_0,
        "Without SSM: a cylinder's distance at or below this is a PROTECTIVE_STOP; at most \
         safety.warning_distance.";
    SAFETY_CYLINDERS: Strings = "safety.cylinders.names", None,
        Strings { entries: Some("safety.cylinders") },
        "Cylinders with thresholds of their own; each NAME has safety.cylinders.NAME.warning_distance and \
         .stop_distance.";
    CYLINDER_WARNING_DISTANCE: Double = "safety.cylinders.*.warning_distance", Metre, AT_LEAST_0,
        inherits "safety.warning_distance", "The cylinder's warning distance.";
    CYLINDER_STOP_DISTANCE: Double = "safety.cylinders.*.stop_distance", Metre, AT_LEAST_0,
        inherits "safety.stop_distance", "The cylinder's stop distance.";
    SSM_ENABLED: Bool = "safety.ssm.enabled", None, Bool { default: false },
        "Speed and separation monitoring (ISO/TS 15066, 5.5.4): each cylinder's thresholds are the protective \
         separation distance S_p = S_h + S_r + S_s + C + Z_d + Z_r to static and to sensed obstacles, from its \
         speed towards them, instead of the constant distances.";
    SSM_REACTION_TIME: Double = "safety.ssm.reaction_time", Second, Double { default: 0.1, ..AT_LEAST_0 },
        "T_r (ISO/TS 15066, 5.5.4): the robot system's reaction time; ODT adds its own delay, the joint \
         state's age at publication and, for sensed obstacles, the map's age.";
    SSM_STOPPING_TIME: Double = "safety.ssm.stopping_time", Second, Double { default: 0.3, ..AT_LEAST_0 },
        "T_s (ISO/TS 15066, 5.5.4; ISO 10218-1, Annex B): the robot's stopping time; S_s = v_r T_s without a \
         stopping table.";
    SSM_STOPPING_SPEEDS: DoubleList = "safety.ssm.stopping_speeds", MetrePerSecond, DoubleList,
        "Speeds of the stopping table, increasing from 0 (ISO 10218-1, Annex B); with \
         safety.ssm.stopping_distances, S_s is linearly interpolated in it (beyond the last speed, the last \
         segment goes on). []: no table.";
    SSM_STOPPING_DISTANCES: DoubleList = "safety.ssm.stopping_distances", Metre, DoubleList,
        "Stopping distances of the table, one per speed, not decreasing.";
    SSM_HUMAN_SPEED: Double = "safety.ssm.human_speed", MetrePerSecond,
        Double { default: 1.6, ..AT_LEAST_0 },
        "v_h (ISO/TS 15066, 5.5.4; ISO 13855): the assumed human speed; S_h = v_h (T_r + T_s).";
    SSM_ISO13855_SPEED: Bool = "safety.ssm.iso13855_speed", None, Bool { default: false },
        "ISO 13855's rule: v_h = 2.0 m/s where S_p with it is at most 0.5 m, else safety.ssm.human_speed.";
    SSM_INTRUSION_DISTANCE: Double = "safety.ssm.intrusion_distance", Metre,
        Double { default: 0.1, ..AT_LEAST_0 },
        "C (ISO/TS 15066, 5.5.4; ISO 13855): how far a body part can reach past the sensing before it is \
         detected; sensed obstacles only.";
    SSM_SENSOR_UNCERTAINTY: Double = "safety.ssm.sensor_uncertainty", Metre,
        Double { default: 0.05, ..AT_LEAST_0 },
        "Z_d (ISO/TS 15066, 5.5.4): position uncertainty of the sensing; sensed obstacles only.";
    SSM_ROBOT_UNCERTAINTY: Double = "safety.ssm.robot_uncertainty", Metre,
        Double { default: 0.02, ..AT_LEAST_0 },
        "Z_r (ISO/TS 15066, 5.5.4): position uncertainty of the robot; every obstacle.";
    SSM_WARNING_MARGIN: Double = "safety.ssm.warning_margin", Metre, Double { default: 0.2, ..AT_LEAST_0 },
        "With SSM: a WARNING at or below S_p plus this.";
}

/// Every parameter's name in the schema's order, a list of named entries followed by its
/// templates filled in for each of its entries (`entries` gives them, by the list's name).
pub fn expanded(entries: impl Fn(&str) -> Vec<String>) -> Vec<(String, &'static dyn Described)> {
    let mut out = Vec::new();
    for &param in SCHEMA.iter().filter(|p| !p.name().contains('*')) {
        out.push((param.name().to_string(), param));
        let Some(prefix) = param.entries() else {
            continue;
        };
        let template = format!("{prefix}.*.");
        let templates: Vec<&'static dyn Described> = SCHEMA
            .iter()
            .copied()
            .filter(|t| t.name().starts_with(&template))
            .collect();
        for entry in entries(param.name()) {
            for &t in &templates {
                out.push((t.name().replacen('*', &entry, 1), t));
            }
        }
    }
    out
}

/// A parameter as the node declares it to ROS 2 tools.
#[derive(Clone, Debug, PartialEq)]
pub struct Declared {
    /// Its value as set, or its default, of its declared type.
    pub value: ParamValue,
    /// Its descriptor (with its name).
    pub descriptor: Descriptor,
}

/// Every parameter of the schema for a node configured with `parameters` (which the configuration
/// accepted), in the schema's order: the values as set or by default, the templates filled in with
/// the entries of the lists set.
pub fn declared(parameters: &Parameters) -> Vec<Declared> {
    let list = |name: &str| match parameters.get(name) {
        Some(ParamValue::StringArray(entries)) => entries.clone(),
        _ => Vec::new(),
    };
    let value_of = |name: &str, param: &dyn Described| {
        let inherited = param.inherits().and_then(|from| {
            let from_param = SCHEMA.iter().find(|p| p.name() == from)?;
            Some(
                parameters
                    .get(from)
                    .cloned()
                    .unwrap_or(from_param.default_param()),
            )
        });
        let value = parameters.get(name).cloned().or(inherited);
        of_type(
            value.unwrap_or_else(|| param.default_param()),
            param.ros_type(),
        )
    };
    expanded(list)
        .into_iter()
        .map(|(name, param)| Declared {
            value: value_of(&name, param),
            descriptor: param.descriptor(&name),
        })
        .collect()
}

/// `value` as a value of `ros_type`, where the schema accepts it for one: an integer for a double,
/// integers for doubles, `[]` for any array.
fn of_type(value: ParamValue, ros_type: RosType) -> ParamValue {
    match (value, ros_type) {
        (ParamValue::Integer(i), RosType::Double) => ParamValue::Double(i as f64),
        (ParamValue::IntegerArray(v), RosType::DoubleArray) => {
            ParamValue::DoubleArray(v.into_iter().map(|i| i as f64).collect())
        }
        (ParamValue::EmptyArray, RosType::DoubleArray) => ParamValue::DoubleArray(Vec::new()),
        (ParamValue::EmptyArray, RosType::StringArray) => ParamValue::StringArray(Vec::new()),
        (value, _) => value,
    }
}

/// The groups of parameters, by dotted prefix, with what they are; the params file and the
/// documentation open each group with it.
pub const GROUPS: &[(&str, &str)] = &[
    ("robot", "The robot: its kinematics and the cylinders that cover it."),
    (
        "world_from_root",
        "Pose of the robot's root link in the world frame; default identity.",
    ),
    (
        "map",
        "The occupancy map: an octree with OctoMap's semantics (max depth 16, log-odds in float32).",
    ),
    (
        "distance",
        "The distances: for every cylinder, the minimum distance to the occupied voxels of the map (each \
         voxel a cube of its own size), certified: never above the true distance, within 1e-9 m of it.",
    ),
    (
        "pairs",
        "The distances between the robot's own cylinders (self pairs), each certified as the map's.",
    ),
    (
        "node",
        "The ROS 2 node (`odt run`): topics joint_states (in), distances, pair_distances, safety, distance_markers, \
         /diagnostics (out), services ~/save_map and ~/clear_map; names are remapped with --ros-args as for any \
         ROS 2 node.",
    ),
    (
        "clouds",
        "Live depth clouds into the map (`odt run`): each cloud is brought into world_frame with /tf and \
         /tf_static at its stamp, the robot filtered out at that stamp (map.self_filter_padding), cropped and \
         downsampled, then inserted with ray clearing from the sensor origin, on a thread of its own: \
         distances never wait for a cloud.",
    ),
    (
        "safety",
        "The safety verdict (the node's safety topic, `odt replay`, the demo): OK, WARNING, PROTECTIVE_STOP or \
         UNKNOWN, from constant distances per cylinder (0 <= stop_distance <= warning_distance <= \
         distance.max_distance - hysteresis) or from speed and separation monitoring (safety.ssm). For \
         monitoring, verification and a safety controller's plausibility checks: ODT is not a safety-rated \
         function.",
    ),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_templates_belong_to_a_list() {
        let mut names: Vec<&str> = SCHEMA.iter().map(|p| p.name()).collect();
        names.sort_unstable();
        let count = names.len();
        names.dedup();
        assert_eq!(names.len(), count, "a parameter is declared twice");
        let lists: Vec<&str> = SCHEMA.iter().filter_map(|p| p.entries()).collect();
        for p in SCHEMA.iter().filter(|p| p.name().contains('*')) {
            let (prefix, _) = p.name().split_once(".*.").unwrap_or_default();
            assert!(lists.contains(&prefix), "{} has no list", p.name());
        }
    }

    #[test]
    fn every_default_set_explicitly_is_accepted() {
        let mut parameters = crate::config::Parameters::default();
        for p in SCHEMA.iter().filter(|p| !p.name().contains('*')) {
            let assignment = format!("{}:={}", p.name(), p.default_yaml());
            parameters
                .set_from_assignment(&assignment, ParamOrigin::Assignment)
                .unwrap();
        }
        let mut given = crate::config::Config::from_parameters(parameters).unwrap();
        // The one origin a configuration keeps (for the cylinders' check against the robot).
        given.safety.names_origin = ParamOrigin::Default;
        let defaults =
            crate::config::Config::from_parameters(crate::config::Parameters::default()).unwrap();
        assert_eq!(given, defaults);
    }

    #[test]
    fn an_inherited_default_is_a_parameter_of_the_schema() {
        for p in SCHEMA {
            if let Some(from) = p.inherits() {
                assert!(SCHEMA.iter().any(|q| q.name() == from), "{}", p.name());
            }
        }
    }

    #[test]
    fn ranges_read_as_they_check() {
        let origin = ParamOrigin::Default;
        let refused = |p: &Param<Double>, v: f64| p.kind.convert(&ParamValue::Double(v), &origin);
        assert_eq!(
            refused(&MAP_RESOLUTION, 0.0),
            Err(Refusal::Value("must be > 0, got 0".into()))
        );
        assert!(refused(&MAP_PROB_HIT, 0.5).is_ok());
        assert_eq!(
            refused(&MAP_PROB_HIT, 1.0),
            Err(Refusal::Value("must be in [0.5, 1), got 1".into()))
        );
        assert!(refused(&MAP_PROB_MISS, 0.5).is_ok());
        assert!(refused(&MAP_PROB_MISS, 0.0).is_err());
        assert_eq!(
            refused(&ROBOT_MESH_PADDING, -0.1),
            Err(Refusal::Value("must be >= 0, got -0.1".into()))
        );
        assert!(refused(&CLOUDS_MAX_RANGE, -5.0).is_ok());
        assert_eq!(
            refused(&CLOUDS_MAX_RANGE, f64::INFINITY),
            Err(Refusal::Value("inf is not a finite number".into()))
        );
    }

    #[test]
    fn descriptors_carry_type_range_and_constraints() {
        let d = MAP_PROB_HIT.descriptor(MAP_PROB_HIT.name);
        assert_eq!(d.ros_type as u8, 3);
        assert!(d.read_only);
        assert_eq!(
            d.range,
            Some(DescriptorRange::Double { from: 0.5, to: 1.0 })
        );
        assert_eq!(d.additional_constraints, "in [0.5, 1)");
        let d = CLOUDS_THREADS.descriptor(CLOUDS_THREADS.name);
        assert_eq!(
            d.range,
            Some(DescriptorRange::Integer {
                from: 1,
                to: i64::MAX
            })
        );
        let d = CAD_FILE.descriptor(&CAD_FILE.name_for("cell"));
        assert_eq!(
            (d.name.as_str(), d.ros_type),
            ("map.cad.cell.file", RosType::String)
        );
        assert_eq!(d.range, None);
        let d = MAP_RESOLUTION.descriptor(MAP_RESOLUTION.name);
        assert!(d.description.ends_with(". Unit: m."), "{}", d.description);
    }

    #[test]
    fn strings_are_quoted_only_when_yaml_needs_it() {
        assert_eq!(
            yaml_string("robots/kr210/kr210.urdf"),
            "robots/kr210/kr210.urdf"
        );
        assert_eq!(yaml_string(""), "\"\"");
        assert_eq!(yaml_string("true"), "\"true\"");
        assert_eq!(yaml_string("1.5"), "\"1.5\"");
        assert_eq!(yaml_string("a: b"), "\"a: b\"");
    }
}
