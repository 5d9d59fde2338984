//! A joint trajectory from a CSV file: a `time` column (s) and one column per joint (rad or m),
//! as the demo plays it and the replay verifies it.

use std::path::{Path, PathBuf};

use thiserror::Error;

use super::RobotModel;

/// A trajectory file that cannot be used; names the file, and the line and column where it can.
#[derive(Debug, Error)]
pub enum TrajectoryError {
    /// The file cannot be read.
    #[error("{path}: cannot read: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why it cannot be read.
        error: std::io::Error,
    },
    /// A line is wrong: a header without `time`, with a column twice or with one that is not an
    /// independent joint of the robot; a sample with the wrong count of values, a value that is
    /// not a finite number, or a time before the previous sample's.
    #[error("{path}: line {line}: {message}")]
    Line {
        /// The file.
        path: PathBuf,
        /// The line, counted from 1.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The header lacks a column for some independent joints of the robot.
    #[error("{path}: no column for joint(s) {joints} of the robot (the header is: {header})")]
    MissingJoints {
        /// The file.
        path: PathBuf,
        /// The joints without a column, comma-separated.
        joints: String,
        /// The header line as read.
        header: String,
    },
    /// The file holds no sample: nothing but blank and comment lines, or a header alone.
    #[error("{path}: no samples after the header")]
    Empty {
        /// The file.
        path: PathBuf,
    },
}

/// Joint positions over time: samples in non-decreasing time order, every independent joint of
/// the robot in each.
#[derive(Clone, Debug, PartialEq)]
pub struct JointTrajectory {
    /// The joint of each value column, in the file's order.
    pub joints: Vec<String>,
    /// Time (s) and one value per joint.
    pub samples: Vec<(f64, Vec<f64>)>,
}

impl JointTrajectory {
    /// Reads `path` for `robot`: a header naming `time` and the joints (any order), then one
    /// sample per line; `#` starts a comment line. Every independent joint of the robot needs a
    /// column, and every other column must be one of its joints (a typo would otherwise leave a
    /// joint unverified).
    pub fn read_csv(path: &Path, robot: &RobotModel) -> Result<Self, TrajectoryError> {
        let text = std::fs::read_to_string(path).map_err(|error| TrajectoryError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        Self::parse(&text, path, robot)
    }

    /// The trajectory in `text`, as [`JointTrajectory::read_csv`] reads it; `path` names the file
    /// in errors.
    pub fn parse(text: &str, path: &Path, robot: &RobotModel) -> Result<Self, TrajectoryError> {
        let line_error = |line: usize, message: String| TrajectoryError::Line {
            path: path.to_path_buf(),
            line,
            message,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let Some((header_line, header)) = lines.next() else {
            return Err(TrajectoryError::Empty {
                path: path.to_path_buf(),
            });
        };
        let columns: Vec<&str> = header.split(',').map(str::trim).collect();
        let time_column = columns.iter().position(|&c| c == "time").ok_or_else(|| {
            line_error(
                header_line,
                format!("the header has no 'time' column: {header}"),
            )
        })?;
        let tree = robot.tree();
        let mut joints = Vec::new();
        for (i, &column) in columns.iter().enumerate() {
            if i == time_column {
                continue;
            }
            if columns[..i].contains(&column) {
                return Err(line_error(
                    header_line,
                    format!("column '{column}' is given twice"),
                ));
            }
            if !tree.independent_joints().any(|j| j.name == column) {
                let known: Vec<&str> = tree.independent_joints().map(|j| j.name.as_str()).collect();
                return Err(line_error(
                    header_line,
                    format!(
                        "column '{column}' is not a joint of the robot that takes a position (its joints: {})",
                        known.join(", ")
                    ),
                ));
            }
            joints.push(column.to_string());
        }
        let missing: Vec<&str> = tree
            .independent_joints()
            .map(|j| j.name.as_str())
            .filter(|name| !joints.iter().any(|j| j == name))
            .collect();
        if !missing.is_empty() {
            return Err(TrajectoryError::MissingJoints {
                path: path.to_path_buf(),
                joints: missing.join(", "),
                header: header.to_string(),
            });
        }
        let mut samples = Vec::new();
        let mut last_time = f64::NEG_INFINITY;
        for (number, line) in lines {
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            if cells.len() != columns.len() {
                return Err(line_error(
                    number,
                    format!("{} values for {} columns", cells.len(), columns.len()),
                ));
            }
            let mut time = 0.0;
            let mut values = Vec::with_capacity(joints.len());
            for (column, cell) in columns.iter().zip(&cells) {
                let value: f64 = cell.parse().map_err(|_| {
                    line_error(
                        number,
                        format!("column '{column}': '{cell}' is not a number"),
                    )
                })?;
                if !value.is_finite() {
                    return Err(line_error(
                        number,
                        format!("column '{column}': {value} is not finite"),
                    ));
                }
                if *column == "time" {
                    time = value;
                } else {
                    values.push(value);
                }
            }
            if time < last_time {
                return Err(line_error(
                    number,
                    format!("time {time} s is before the previous sample's {last_time} s"),
                ));
            }
            last_time = time;
            samples.push((time, values));
        }
        if samples.is_empty() {
            return Err(TrajectoryError::Empty {
                path: path.to_path_buf(),
            });
        }
        Ok(Self { joints, samples })
    }

    /// The time of the first and of the last sample, s.
    pub fn span(&self) -> (f64, f64) {
        let first = self.samples.first().map_or(0.0, |s| s.0);
        let last = self.samples.last().map_or(0.0, |s| s.0);
        (first, last)
    }

    /// The positions at `time`: linear between the samples around it, the first or last sample
    /// outside the span.
    pub fn at(&self, time: f64) -> Vec<f64> {
        let after = self.samples.partition_point(|(t, _)| *t <= time);
        match (
            after.checked_sub(1).map(|i| &self.samples[i]),
            self.samples.get(after),
        ) {
            (Some((t0, a)), Some((t1, b))) if t1 > t0 => {
                let fraction = (time - t0) / (t1 - t0);
                a.iter()
                    .zip(b)
                    .map(|(a, b)| a + (b - a) * fraction)
                    .collect()
            }
            (Some((_, a)), _) => a.clone(),
            (None, Some((_, b))) => b.clone(),
            (None, None) => Vec::new(),
        }
    }
}
