//! What can go wrong while reading a robot or placing it: every variant names the file, element and field.

use std::path::PathBuf;

use thiserror::Error;

/// An error of the robot model: a bad file, a bad element in it, or a bad joint value.
#[derive(Debug, Error)]
pub enum RobotError {
    /// No URDF is configured, and loading the robot needs one.
    #[error(
        "parameter 'robot.urdf' is not set: give a URDF (--urdf or robot.urdf in the params file)"
    )]
    NoUrdf,
    /// A robot file (the URDF or the description) cannot be read.
    // The I/O error is part of the message, not a `source`: a chain printer would say it twice.
    #[error("{path}: cannot read: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why it cannot be read.
        error: std::io::Error,
    },
    /// An SRDF's `<disable_collisions>` or the `pairs.disabled` parameter names a link the URDF
    /// does not have.
    #[error("{place}: link '{link}' is not a link of the robot's URDF")]
    UnknownPairLink {
        /// Where the link is named: the SRDF and line, or the parameter.
        place: String,
        /// The link.
        link: String,
    },
    /// The description is not well-formed XML, or its structure is broken: no `<robot>`
    /// element, stray text, content after `</robot>`, an early end of file.
    #[error("{path}: line {line}: malformed XML: {message}")]
    MalformedXml {
        /// The description file.
        path: PathBuf,
        /// Where the defect is, counted from 1.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// An element of the description (or the SRDF) is wrong: a missing, unknown or invalid attribute, a child
    /// missing, repeated or out of place, no `<cylinder>` at all, two cylinders of one name.
    #[error("{path}: line {line}: <{element}>: {message}")]
    Description {
        /// The description file.
        path: PathBuf,
        /// The line the element starts on, counted from 1.
        line: usize,
        /// The element's name, such as `cylinder`.
        element: String,
        /// What is wrong.
        message: String,
    },
    /// The URDF cannot be parsed, has no `<link>`, or has no `<collision>` element to derive
    /// cylinders from.
    #[error("{path}: not a valid URDF: {message}")]
    Urdf {
        /// The URDF file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A joint or collision element of the URDF is wrong: an unsupported joint type, a
    /// non-finite origin, a zero axis, a bad limit range or mimic, a non-positive shape size, a
    /// zero mesh scale.
    #[error("{path}: {element}: {message}")]
    UrdfElement {
        /// The URDF file.
        path: PathBuf,
        /// Which element, such as `joint 'elbow'` or `link 'base' collision 0`.
        element: String,
        /// What is wrong.
        message: String,
    },
    /// The URDF's links and joints do not form one tree ODT can move (a
    /// [`TreeError`](crate::robot::TreeError), as text).
    #[error("{path}: {message}")]
    Tree {
        /// The URDF file.
        path: PathBuf,
        /// The defect of the tree.
        message: String,
    },
    /// The robots of a cell do not make one model (a robot named as the world frame's link).
    #[error("the cell of robots {robots}: {message}")]
    Cell {
        /// The robots' names.
        robots: String,
        /// What does not fit.
        message: String,
    },
    /// A cylinder larger than any robot's part: beyond it the narrow phase's floats lose the
    /// voxels (parry's GJK fails on a radius of 1e15 m).
    #[error("{path}: cylinder '{cylinder}': radius {radius} m and half height {half_height} m must each be at most {max} m")]
    CylinderSize {
        /// The description (or the URDF the cylinders were derived from).
        path: PathBuf,
        /// The cylinder's name.
        cylinder: String,
        /// Its radius, m.
        radius: f64,
        /// Its half height, m.
        half_height: f64,
        /// The largest allowed, m.
        max: f64,
    },
    /// A cylinder of the description is fixed to a link the URDF does not have.
    #[error("{path}: cylinder '{cylinder}' is fixed to link '{link}', which the URDF {urdf} does not have")]
    UnknownCylinderLink {
        /// The description file (a placeholder when the description came from no file).
        path: PathBuf,
        /// The cylinder's name.
        cylinder: String,
        /// The link it names.
        link: String,
        /// The URDF file.
        urdf: PathBuf,
    },
    /// The description's `root_frame` is not the root link of the URDF's tree.
    #[error(
        "{path}: root_frame '{root_frame}' is not the URDF's root link '{urdf_root}' ({urdf})"
    )]
    RootFrameMismatch {
        /// The description file (a placeholder when the description came from no file).
        path: PathBuf,
        /// The description's root frame.
        root_frame: String,
        /// The URDF's root link.
        urdf_root: String,
        /// The URDF file.
        urdf: PathBuf,
    },
    /// A collision mesh of the URDF, while deriving cylinders: its URI does not resolve to a file
    /// (unknown package, unsupported scheme, no such file), or the mesh has no vertices.
    #[error("{urdf}: link '{link}': mesh '{uri}': {message}")]
    MeshUri {
        /// The URDF file.
        urdf: PathBuf,
        /// The link whose collision element names the mesh.
        link: String,
        /// The mesh URI as the URDF gives it.
        uri: String,
        /// What is wrong.
        message: String,
    },
    /// A collision mesh file of the URDF, while deriving cylinders, cannot be read as a mesh.
    #[error("{urdf}: link '{link}': mesh {path}: {message}")]
    Mesh {
        /// The URDF file.
        urdf: PathBuf,
        /// The link whose collision element names the mesh.
        link: String,
        /// The mesh file the URI resolved to.
        path: PathBuf,
        /// Why it cannot be read.
        message: String,
    },
    /// A description file cannot be written.
    #[error("{path}: cannot write: {error}")]
    Write {
        /// The file.
        path: PathBuf,
        /// Why it cannot be written.
        error: std::io::Error,
    },
}
