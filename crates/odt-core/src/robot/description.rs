//! The XML robot description of the seed paper: brand, model, root frame and the cylinders.
//!
//! ```xml
//! <robot brand="KUKA" model="KR 210 L150" root_frame="base_link">
//!   <cylinder id="2" name="upper_arm" half_height="0.62" radius="0.21">
//!     <frame id="2" name="link_2"/>
//!     <translation x="0.0" y="0.0" z="0.55"/>
//!     <rotation roll="0" pitch="1.5708" yaw="0"/>  <!-- or <quaternion x= y= z= w=/> -->
//!   </cylinder>
//! </robot>
//! ```

use std::collections::HashSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Quaternion, Rotation3, Translation3, UnitQuaternion};
use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

use super::{Cylinder, RobotError};

/// How far from unit length a quaternion may be before it is an error rather than rounding.
const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// A robot as the XML description gives it.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotDescription {
    /// The robot's maker (the `brand` attribute; empty if absent).
    pub brand: String,
    /// The robot's model (the `model` attribute; empty if absent).
    pub model: String,
    /// The robot's root link, the frame `world_from_root` places.
    pub root_frame: String,
    /// In file order, which is the order of every output.
    pub cylinders: Vec<Cylinder>,
}

impl RobotDescription {
    /// Reads and checks a description file.
    pub fn read(path: &Path) -> Result<Self, RobotError> {
        Self::parse(&super::read_text(path)?, path)
    }

    /// Parses a description; `path` names the source in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, RobotError> {
        DescriptionParser {
            text,
            path,
            reader: Reader::from_str(text),
        }
        .parse()
    }

    /// The description as XML; every number in its shortest form that parses back to the same f64.
    pub fn to_xml(&self) -> String {
        let mut xml = String::from("<?xml version=\"1.0\"?>\n");
        let _ = writeln!(
            xml,
            "<robot brand=\"{}\" model=\"{}\" root_frame=\"{}\">",
            escape(&self.brand),
            escape(&self.model),
            escape(&self.root_frame)
        );
        for cylinder in &self.cylinders {
            let t = cylinder.link_from_cylinder.translation.vector;
            let q = cylinder.link_from_cylinder.rotation.quaternion();
            let _ = writeln!(
                xml,
                "  <cylinder id=\"{}\" name=\"{}\" half_height=\"{:?}\" radius=\"{:?}\">",
                cylinder.id,
                escape(&cylinder.name),
                cylinder.half_height,
                cylinder.radius
            );
            let _ = writeln!(xml, "    <frame name=\"{}\"/>", escape(&cylinder.link));
            let _ = writeln!(
                xml,
                "    <translation x=\"{:?}\" y=\"{:?}\" z=\"{:?}\"/>",
                t.x, t.y, t.z
            );
            let _ = writeln!(
                xml,
                "    <quaternion x=\"{:?}\" y=\"{:?}\" z=\"{:?}\" w=\"{:?}\"/>",
                q.i, q.j, q.k, q.w
            );
            xml.push_str("  </cylinder>\n");
        }
        xml.push_str("</robot>\n");
        xml
    }

    /// Writes [`Self::to_xml`] to a file.
    pub fn write(&self, path: &Path) -> Result<(), RobotError> {
        std::fs::write(path, self.to_xml()).map_err(|error| RobotError::Write {
            path: path.to_path_buf(),
            error,
        })
    }
}

fn escape(text: &str) -> String {
    quick_xml::escape::escape(text).into_owned()
}

struct DescriptionParser<'a> {
    text: &'a str,
    path: &'a Path,
    reader: Reader<&'a [u8]>,
}

/// One element's attributes, read once, with the line it starts on for errors.
struct Element {
    name: String,
    line: usize,
    attributes: Vec<(String, String)>,
    used: HashSet<String>,
}

/// The parts of a `<cylinder>` collected from its children.
#[derive(Default)]
struct CylinderParts {
    link: Option<String>,
    translation: Option<Translation3<f64>>,
    rotation: Option<(UnitQuaternion<f64>, &'static str, usize)>,
}

impl<'a> DescriptionParser<'a> {
    fn line_at(&self, byte: u64) -> usize {
        crate::text_lines::line_at(self.text, byte)
    }

    /// An error of the XML reader itself, at the place it reports.
    fn malformed(&self, message: impl ToString) -> RobotError {
        self.malformed_at(self.reader.error_position(), message)
    }

    /// A structural error at the event that starts at `byte`.
    fn malformed_at(&self, byte: u64, message: impl ToString) -> RobotError {
        RobotError::MalformedXml {
            path: self.path.to_path_buf(),
            line: self.line_at(byte),
            message: message.to_string(),
        }
    }

    fn element_error(&self, element: &Element, message: impl ToString) -> RobotError {
        RobotError::Description {
            path: self.path.to_path_buf(),
            line: element.line,
            element: element.name.clone(),
            message: message.to_string(),
        }
    }

    fn element(&self, start: &BytesStart, start_byte: u64) -> Result<Element, RobotError> {
        let name = String::from_utf8_lossy(start.name().as_ref()).into_owned();
        let line = self.line_at(start_byte);
        let mut attributes = Vec::new();
        for attribute in start.attributes() {
            let attribute = attribute.map_err(|e| self.malformed_at(start_byte, e))?;
            let key = String::from_utf8_lossy(attribute.key.as_ref()).into_owned();
            let value = attribute
                .unescape_value()
                .map_err(|e| self.malformed_at(start_byte, e))?
                .into_owned();
            attributes.push((key, value));
        }
        Ok(Element {
            name,
            line,
            attributes,
            used: HashSet::new(),
        })
    }

    fn optional(&self, element: &mut Element, key: &str) -> Option<String> {
        element.used.insert(key.to_string());
        element
            .attributes
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.clone())
    }

    fn required(&self, element: &mut Element, key: &str) -> Result<String, RobotError> {
        self.optional(element, key)
            .ok_or_else(|| self.element_error(element, format!("missing attribute '{key}'")))
    }

    fn number(&self, element: &mut Element, key: &str) -> Result<Option<f64>, RobotError> {
        let Some(text) = self.optional(element, key) else {
            return Ok(None);
        };
        match text.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(Some(v)),
            _ => Err(self.element_error(
                element,
                format!("attribute '{key}' = '{text}' is not a finite number"),
            )),
        }
    }

    fn number_or_zero(&self, element: &mut Element, key: &str) -> Result<f64, RobotError> {
        Ok(self.number(element, key)?.unwrap_or(0.0))
    }

    fn positive(&self, element: &mut Element, key: &str) -> Result<f64, RobotError> {
        match self.number(element, key)? {
            Some(v) if v > 0.0 => Ok(v),
            Some(v) => Err(self.element_error(
                element,
                format!("attribute '{key}' = {v} must be greater than 0 (m)"),
            )),
            None => Err(self.element_error(element, format!("missing attribute '{key}'"))),
        }
    }

    /// Unknown attributes are errors: a misspelt `radius` must not silently become a default.
    fn finish(&self, element: &Element) -> Result<(), RobotError> {
        match element
            .attributes
            .iter()
            .find(|(k, _)| !element.used.contains(k))
        {
            Some((key, _)) => {
                Err(self.element_error(element, format!("unknown attribute '{key}'")))
            }
            None => Ok(()),
        }
    }

    fn next(&mut self) -> Result<(Event<'a>, u64), RobotError> {
        loop {
            let start_byte = self.reader.buffer_position();
            let event = self.reader.read_event().map_err(|e| self.malformed(e))?;
            match event {
                Event::Comment(_) | Event::Decl(_) | Event::PI(_) | Event::DocType(_) => {}
                Event::Text(ref t) if t.iter().all(u8::is_ascii_whitespace) => {}
                Event::Text(ref t) => {
                    // Report text where it starts, not where the whitespace before it does.
                    let leading = t.iter().take_while(|b| b.is_ascii_whitespace()).count();
                    return Ok((event, start_byte + leading as u64));
                }
                event => return Ok((event, start_byte)),
            }
        }
    }

    fn parse(mut self) -> Result<RobotDescription, RobotError> {
        let (event, start_byte) = self.next()?;
        let (start, empty) = match event {
            Event::Start(start) => (start, false),
            Event::Empty(start) => (start, true),
            Event::Eof => {
                return Err(self.malformed_at(start_byte, "the file has no <robot> element"))
            }
            _ => return Err(self.malformed_at(start_byte, "expected the <robot> element")),
        };
        let mut robot = self.element(&start, start_byte)?;
        if robot.name != "robot" {
            return Err(self.element_error(&robot, "the top element must be <robot>"));
        }
        let brand = self.optional(&mut robot, "brand").unwrap_or_default();
        let model = self.optional(&mut robot, "model").unwrap_or_default();
        let root_frame = self.required(&mut robot, "root_frame")?;
        self.finish(&robot)?;

        let mut cylinders = Vec::new();
        let mut names = HashSet::new();
        if !empty {
            loop {
                let (event, start_byte) = self.next()?;
                match event {
                    Event::Start(start) | Event::Empty(start)
                        if start.name().as_ref() != b"cylinder" =>
                    {
                        let element = self.element(&start, start_byte)?;
                        return Err(self.element_error(
                            &element,
                            "unexpected element inside <robot>: only <cylinder> belongs there",
                        ));
                    }
                    Event::Start(start) => {
                        let element = self.element(&start, start_byte)?;
                        let cylinder = self.cylinder(element, false)?;
                        self.check_unique(&cylinder, start_byte, &mut names)?;
                        cylinders.push(cylinder);
                    }
                    Event::Empty(start) => {
                        let element = self.element(&start, start_byte)?;
                        self.cylinder(element, true)?;
                    }
                    Event::End(_) => break,
                    Event::Eof => {
                        return Err(
                            self.malformed_at(start_byte, "unexpected end of file in <robot>")
                        )
                    }
                    _ => {
                        return Err(self.malformed_at(start_byte, "unexpected text inside <robot>"))
                    }
                }
            }
        }
        let (event, start_byte) = self.next()?;
        if !matches!(event, Event::Eof) {
            return Err(self.malformed_at(start_byte, "content after </robot>"));
        }
        if cylinders.is_empty() {
            return Err(self.element_error(&robot, "the robot has no <cylinder>"));
        }
        Ok(RobotDescription {
            brand,
            model,
            root_frame,
            cylinders,
        })
    }

    fn check_unique(
        &self,
        cylinder: &Cylinder,
        start_byte: u64,
        names: &mut HashSet<String>,
    ) -> Result<(), RobotError> {
        if names.insert(cylinder.name.clone()) {
            return Ok(());
        }
        Err(RobotError::Description {
            path: self.path.to_path_buf(),
            line: self.line_at(start_byte),
            element: "cylinder".into(),
            message: format!("a second cylinder is named '{}'", cylinder.name),
        })
    }

    fn cylinder(&mut self, mut element: Element, empty: bool) -> Result<Cylinder, RobotError> {
        let id_text = self.required(&mut element, "id")?;
        let id = id_text.trim().parse::<u32>().map_err(|_| {
            self.element_error(
                &element,
                format!("attribute 'id' = '{id_text}' is not a non-negative integer"),
            )
        })?;
        let name = self.required(&mut element, "name")?;
        let half_height = self.positive(&mut element, "half_height")?;
        let radius = self.positive(&mut element, "radius")?;
        self.finish(&element)?;
        if empty {
            return Err(self.element_error(&element, format!("cylinder '{name}' has no <frame>")));
        }

        let mut parts = CylinderParts::default();
        loop {
            let (event, start_byte) = self.next()?;
            let start = match event {
                Event::Empty(start) => start,
                Event::Start(start) => {
                    let element = self.element(&start, start_byte)?;
                    return Err(
                        self.element_error(&element, "must be empty (its values are attributes)")
                    );
                }
                Event::End(_) => break,
                Event::Eof => {
                    return Err(
                        self.malformed_at(start_byte, "unexpected end of file in <cylinder>")
                    )
                }
                _ => return Err(self.malformed_at(start_byte, "unexpected text inside <cylinder>")),
            };
            let child = self.element(&start, start_byte)?;
            self.cylinder_part(child, &mut parts)?;
        }
        let link = parts.link.ok_or_else(|| {
            self.element_error(&element, format!("cylinder '{name}' has no <frame>"))
        })?;
        let rotation = parts
            .rotation
            .map(|(rotation, _, _)| rotation)
            .unwrap_or_else(UnitQuaternion::identity);
        Ok(Cylinder {
            id,
            name,
            link,
            radius,
            half_height,
            link_from_cylinder: Isometry3::from_parts(
                parts.translation.unwrap_or_else(Translation3::identity),
                rotation,
            ),
        })
    }

    fn cylinder_part(
        &self,
        mut child: Element,
        parts: &mut CylinderParts,
    ) -> Result<(), RobotError> {
        let duplicate = |parser: &Self, child: &Element| {
            parser.element_error(child, "given twice in one <cylinder>")
        };
        match child.name.as_str() {
            "frame" => {
                if parts.link.is_some() {
                    return Err(duplicate(self, &child));
                }
                // The id is informative; the link name binds.
                self.optional(&mut child, "id");
                parts.link = Some(self.required(&mut child, "name")?);
            }
            "translation" => {
                if parts.translation.is_some() {
                    return Err(duplicate(self, &child));
                }
                parts.translation = Some(Translation3::new(
                    self.number_or_zero(&mut child, "x")?,
                    self.number_or_zero(&mut child, "y")?,
                    self.number_or_zero(&mut child, "z")?,
                ));
            }
            "rotation" | "quaternion" => {
                if let Some((_, first, line)) = parts.rotation {
                    return Err(self.element_error(
                        &child,
                        format!("the cylinder already has a <{first}> (line {line}); give either <rotation> or <quaternion>, not both"),
                    ));
                }
                let rotation = if child.name == "rotation" {
                    // URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll).
                    UnitQuaternion::from_rotation_matrix(&Rotation3::from_euler_angles(
                        self.number_or_zero(&mut child, "roll")?,
                        self.number_or_zero(&mut child, "pitch")?,
                        self.number_or_zero(&mut child, "yaw")?,
                    ))
                } else {
                    let mut component = |key: &str| {
                        self.number(&mut child, key)?.ok_or_else(|| {
                            self.element_error(&child, format!("missing attribute '{key}'"))
                        })
                    };
                    let q = Quaternion::new(
                        component("w")?,
                        component("x")?,
                        component("y")?,
                        component("z")?,
                    );
                    let norm = q.norm();
                    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
                        return Err(self.element_error(
                            &child,
                            format!("quaternion has length {norm}, not 1 (allowed error {QUATERNION_NORM_TOLERANCE})"),
                        ));
                    }
                    UnitQuaternion::from_quaternion(q)
                };
                let kind = if child.name == "rotation" {
                    "rotation"
                } else {
                    "quaternion"
                };
                parts.rotation = Some((rotation, kind, child.line));
            }
            _ => {
                return Err(self.element_error(
                    &child,
                    "unexpected element inside <cylinder>: expected <frame>, <translation>, <rotation> or <quaternion>",
                ))
            }
        }
        self.finish(&child)
    }
}

/// Where a description was read from, for messages that bind it to a URDF.
pub(crate) fn description_path(path: Option<&Path>) -> PathBuf {
    path.map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("<cylinders derived from the URDF>"))
}
