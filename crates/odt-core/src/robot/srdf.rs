//! The part of a MoveIt SRDF that ODT reads: the `<disable_collisions link1=".." link2=".."
//! reason=".."/>` elements, which name link pairs that cannot or need not collide. Every other
//! element (groups, states, end effectors, virtual joints) is MoveIt's and passed over.

use std::path::{Path, PathBuf};

use quick_xml::events::Event;
use quick_xml::Reader;

use super::{read_text, RobotError};

/// A link pair an SRDF disables, and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DisabledPair {
    /// The first link.
    pub link1: String,
    /// The second link.
    pub link2: String,
    /// The SRDF's reason (`Adjacent`, `Never`, `Default`...), empty if it gives none.
    pub reason: String,
    /// The line of the element in the SRDF, counted from 1.
    pub line: usize,
}

/// An SRDF's disabled collision pairs.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Srdf {
    /// The file, for errors.
    pub path: PathBuf,
    /// In file order.
    pub disabled: Vec<DisabledPair>,
}

impl Srdf {
    /// Reads the `<disable_collisions>` elements of the SRDF at `path`.
    pub fn read(path: &Path) -> Result<Self, RobotError> {
        Self::parse(&read_text(path)?, path)
    }

    /// Parses SRDF text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, RobotError> {
        let line_at = |byte: u64| crate::text_lines::line_at(text, byte);
        let mut reader = Reader::from_str(text);
        let mut disabled = Vec::new();
        let mut saw_robot = false;
        loop {
            let start_byte = reader.buffer_position();
            let event = reader.read_event().map_err(|e| RobotError::MalformedXml {
                path: path.to_path_buf(),
                line: line_at(reader.error_position()),
                message: e.to_string(),
            })?;
            let element = match event {
                Event::Start(e) | Event::Empty(e) => e,
                Event::Eof => break,
                _ => continue,
            };
            saw_robot |= element.name().as_ref() == b"robot";
            if element.name().as_ref() != b"disable_collisions" {
                continue;
            }
            let line = line_at(start_byte);
            let problem = |message: String| RobotError::Description {
                path: path.to_path_buf(),
                line,
                element: "disable_collisions".into(),
                message,
            };
            let mut link1 = None;
            let mut link2 = None;
            let mut reason = String::new();
            for attribute in element.attributes() {
                let attribute = attribute.map_err(|e| problem(e.to_string()))?;
                let value = attribute
                    .unescape_value()
                    .map_err(|e| problem(e.to_string()))?
                    .into_owned();
                match attribute.key.as_ref() {
                    b"link1" => link1 = Some(value),
                    b"link2" => link2 = Some(value),
                    b"reason" => reason = value,
                    other => {
                        return Err(problem(format!(
                            "unknown attribute '{}'",
                            String::from_utf8_lossy(other)
                        )))
                    }
                }
            }
            let (Some(link1), Some(link2)) = (link1, link2) else {
                return Err(problem("needs both 'link1' and 'link2'".into()));
            };
            disabled.push(DisabledPair {
                link1,
                link2,
                reason,
                line,
            });
        }
        if !saw_robot {
            return Err(RobotError::MalformedXml {
                path: path.to_path_buf(),
                line: 1,
                message: "the file has no <robot> element".into(),
            });
        }
        Ok(Self {
            path: path.to_path_buf(),
            disabled,
        })
    }
}
