//! What can go wrong while reading a robot or placing it: every variant names the file, element and field.

use std::path::PathBuf;

use thiserror::Error;

/// An error of the robot model: a bad file, a bad element in it, or a bad joint value.
#[derive(Debug, Error)]
pub enum RobotError {
    #[error(
        "parameter 'robot.urdf' is not set: give a URDF (--urdf or robot.urdf in the params file)"
    )]
    NoUrdf,
    // The I/O error is part of the message, not a `source`: a chain printer would say it twice.
    #[error("{path}: cannot read: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{path}: line {line}: malformed XML: {message}")]
    MalformedXml {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{path}: line {line}: <{element}>: {message}")]
    Description {
        path: PathBuf,
        line: usize,
        element: String,
        message: String,
    },
    #[error("{path}: not a valid URDF: {message}")]
    Urdf { path: PathBuf, message: String },
    #[error("{path}: {element}: {message}")]
    UrdfElement {
        path: PathBuf,
        element: String,
        message: String,
    },
    #[error("{path}: {message}")]
    Tree { path: PathBuf, message: String },
    #[error("{path}: cylinder '{cylinder}' is fixed to link '{link}', which the URDF {urdf} does not have")]
    UnknownCylinderLink {
        path: PathBuf,
        cylinder: String,
        link: String,
        urdf: PathBuf,
    },
    #[error(
        "{path}: root_frame '{root_frame}' is not the URDF's root link '{urdf_root}' ({urdf})"
    )]
    RootFrameMismatch {
        path: PathBuf,
        root_frame: String,
        urdf_root: String,
        urdf: PathBuf,
    },
    #[error("{urdf}: link '{link}': mesh '{uri}': {message}")]
    MeshUri {
        urdf: PathBuf,
        link: String,
        uri: String,
        message: String,
    },
    #[error("{urdf}: link '{link}': mesh {path}: {message}")]
    Mesh {
        urdf: PathBuf,
        link: String,
        path: PathBuf,
        message: String,
    },
    #[error("{path}: cannot write: {error}")]
    Write {
        path: PathBuf,
        error: std::io::Error,
    },
}
