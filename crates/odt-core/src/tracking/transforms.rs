//! A transform buffer as tf2 keeps one: the tree of frames (from `/tf` and `/tf_static` live), each edge
//! a parent-from-child transform, dynamic ones as time-stamped samples. A lookup at a time
//! interpolates between the samples around it (translation linearly, rotation by slerp) and
//! takes the nearest sample only within a tolerance: beyond it the transform is not known, never
//! extrapolated or guessed.

use std::collections::HashMap;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use thiserror::Error;

use super::timed::TimedSamples;

/// One parent-from-child transform at a time, as a transform message carries it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StampedTransform<'a> {
    /// The parent frame (a leading slash is ignored, as tf2 ignores it).
    pub parent: &'a str,
    /// The child frame.
    pub child: &'a str,
    /// When it holds, ns (ignored for a static transform).
    pub stamp_ns: i64,
    /// m, in the parent frame.
    pub translation: [f64; 3],
    /// The rotation as a quaternion `[x, y, z, w]`; it must be of unit norm (within 1e-3).
    pub rotation: [f64; 4],
}

/// Dynamic samples older than this behind an edge's newest are forgotten, ns (tf2's default
/// cache of 10 s).
const CACHE_NS: i64 = 10_000_000_000;
/// Frames kept at most: a stream of new frame names cannot grow the buffer without bound.
const MAX_FRAMES: usize = 10_000;
/// Samples per dynamic edge at most (10 s at 1 kHz).
const MAX_SAMPLES: usize = 10_000;
/// Longest chain walked from a frame to the root; longer means a cycle.
const MAX_DEPTH: usize = 1_000;

/// Why a transform is refused or not known.
#[derive(Debug, Error, PartialEq)]
#[allow(missing_docs)] // the fields are named by the messages
pub enum TransformError {
    /// A transform that cannot be one (frames, non-finite values, not a rotation).
    #[error("transform {parent} -> {child}: {message}")]
    Bad {
        parent: String,
        child: String,
        message: String,
    },
    #[error(
        "no transform from '{source_frame}' to '{target}' is known (the frames are not connected)"
    )]
    /// No chain of transforms joins the frames (yet).
    Unconnected {
        source_frame: String,
        target: String,
    },
    #[error("transform {parent} -> {child} at {time_ns} ns: known only from {first_ns} to {last_ns} ns (tolerance {tolerance_ns} ns)")]
    /// Some edge of the chain is not known at that time (within the tolerance).
    OutOfTime {
        parent: String,
        child: String,
        time_ns: i64,
        first_ns: i64,
        last_ns: i64,
        tolerance_ns: i64,
    },
    #[error("the frames above '{0}' form a cycle")]
    /// The frames form a loop.
    Cycle(String),
    #[error("more than {MAX_FRAMES} frames: '{0}' is not kept")]
    /// The buffer holds as many frames as it keeps.
    TooManyFrames(String),
}

impl TransformError {
    /// The lookup may succeed later: the transform at that time has not arrived yet.
    pub fn is_future(&self) -> bool {
        matches!(self, TransformError::OutOfTime { time_ns, last_ns, .. } if time_ns > last_ns)
            || matches!(self, TransformError::Unconnected { .. })
    }
}

#[derive(Clone, Debug)]
struct Edge {
    parent: String,
    fixed: Option<Isometry3<f64>>,
    samples: TimedSamples<Isometry3<f64>>,
}

/// The frames and their transforms.
#[derive(Clone, Debug, Default)]
pub struct TransformBuffer {
    /// By child frame: each frame has one parent.
    edges: HashMap<String, Edge>,
}

/// tf2 frame ids carry no leading slash.
fn frame(name: &str) -> &str {
    name.strip_prefix('/').unwrap_or(name)
}

impl TransformBuffer {
    /// Adds a dynamic transform, or a static one (valid at all times, as from `/tf_static`).
    pub fn insert(&mut self, t: &StampedTransform, is_static: bool) -> Result<(), TransformError> {
        let parent = frame(t.parent).to_string();
        let child = frame(t.child).to_string();
        let bad = |message: &str| TransformError::Bad {
            parent: parent.clone(),
            child: child.clone(),
            message: message.into(),
        };
        if parent.is_empty() || child.is_empty() || parent == child {
            return Err(bad("needs two different, non-empty frame ids"));
        }
        let [x, y, z] = t.translation;
        let [qx, qy, qz, qw] = t.rotation;
        if !t
            .translation
            .iter()
            .chain(&t.rotation)
            .all(|v| v.is_finite())
        {
            return Err(bad("has a non-finite value"));
        }
        let quaternion = Quaternion::new(qw, qx, qy, qz);
        if (quaternion.norm() - 1.0).abs() > 1e-3 {
            return Err(bad(&format!(
                "rotation is not a unit quaternion (norm {})",
                quaternion.norm()
            )));
        }
        let transform = Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_quaternion(quaternion),
        );
        if !self.edges.contains_key(&child) && self.edges.len() >= MAX_FRAMES {
            return Err(TransformError::TooManyFrames(child));
        }
        let edge = self.edges.entry(child).or_insert_with(|| Edge {
            parent: parent.clone(),
            fixed: None,
            samples: TimedSamples::new(CACHE_NS, MAX_SAMPLES),
        });
        if edge.parent != parent {
            // A frame re-parented (as tf2 allows): the old samples belong to the old tree.
            edge.parent = parent;
            edge.fixed = None;
            edge.samples.clear();
        }
        if is_static {
            edge.fixed = Some(transform);
            edge.samples.clear();
            return Ok(());
        }
        edge.fixed = None;
        edge.samples.push(t.stamp_ns, transform);
        Ok(())
    }

    /// The parent-from-child transform of one edge at `time_ns`.
    fn edge_at(
        &self,
        child: &str,
        edge: &Edge,
        time_ns: i64,
        tolerance_ns: i64,
    ) -> Result<Isometry3<f64>, TransformError> {
        if let Some(fixed) = edge.fixed {
            return Ok(fixed);
        }
        let interpolate = |x0: &Isometry3<f64>, x1: &Isometry3<f64>, fraction: f64| {
            let translation = x0.translation.vector.lerp(&x1.translation.vector, fraction);
            // Opposite rotations have no shortest path: the nearer sample stands.
            let rotation = x0
                .rotation
                .try_slerp(&x1.rotation, fraction, 1e-12)
                .unwrap_or(if fraction < 0.5 {
                    x0.rotation
                } else {
                    x1.rotation
                });
            Isometry3::from_parts(Translation3::from(translation), rotation)
        };
        edge.samples
            .at(time_ns, tolerance_ns, interpolate)
            .map_err(|_| {
                let (first_ns, last_ns) = edge.samples.span().unwrap_or((0, 0));
                TransformError::OutOfTime {
                    parent: edge.parent.clone(),
                    child: child.to_string(),
                    time_ns,
                    first_ns,
                    last_ns,
                    tolerance_ns,
                }
            })
    }

    /// The chain from `frame` up to its root: (child, edge) pairs.
    fn chain<'a>(&'a self, start: &'a str) -> Result<Vec<(&'a str, &'a Edge)>, TransformError> {
        let mut chain = Vec::new();
        let mut current = start;
        while let Some(edge) = self.edges.get(current) {
            if chain.len() >= MAX_DEPTH {
                return Err(TransformError::Cycle(start.to_string()));
            }
            chain.push((current, edge));
            current = &edge.parent;
        }
        Ok(chain)
    }

    /// `target_from_source` at `time_ns`: each edge of the path through the frames' common
    /// ancestor interpolated at that time, or known within `tolerance_ns` of it.
    pub fn lookup<'a>(
        &'a self,
        target: &'a str,
        source: &'a str,
        time_ns: i64,
        tolerance_ns: i64,
    ) -> Result<Isometry3<f64>, TransformError> {
        let (target, source) = (frame(target), frame(source));
        if target == source {
            return Ok(Isometry3::identity());
        }
        let source_chain = self.chain(source)?;
        let target_chain = self.chain(target)?;
        // The frames from each start up to its root, the start included.
        let frames = |start: &'a str, chain: &[(&'a str, &'a Edge)]| -> Vec<&'a str> {
            std::iter::once(start)
                .chain(chain.iter().map(|(_, e)| e.parent.as_str()))
                .collect()
        };
        let target_frames = frames(target, &target_chain);
        let (source_steps, target_steps) = frames(source, &source_chain)
            .iter()
            .enumerate()
            .find_map(|(i, f)| target_frames.iter().position(|g| g == f).map(|j| (i, j)))
            .ok_or_else(|| TransformError::Unconnected {
                source_frame: source.to_string(),
                target: target.to_string(),
            })?;
        // The common ancestor from each start: the edges below it, composed top down.
        let ancestor_from = |chain: &[(&str, &Edge)]| -> Result<Isometry3<f64>, TransformError> {
            chain
                .iter()
                .rev()
                .try_fold(Isometry3::identity(), |above, (child, edge)| {
                    Ok(above * self.edge_at(child, edge, time_ns, tolerance_ns)?)
                })
        };
        let ancestor_from_source = ancestor_from(&source_chain[..source_steps])?;
        let ancestor_from_target = ancestor_from(&target_chain[..target_steps])?;
        Ok(ancestor_from_target.inverse() * ancestor_from_source)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Vector3};

    fn stamped<'a>(
        parent: &'a str,
        child: &'a str,
        stamp_ns: i64,
        translation: [f64; 3],
        q: UnitQuaternion<f64>,
    ) -> StampedTransform<'a> {
        StampedTransform {
            parent,
            child,
            stamp_ns,
            translation,
            rotation: [q.i, q.j, q.k, q.w],
        }
    }

    const S: i64 = 1_000_000_000;

    #[test]
    fn chains_compose_and_dynamic_edges_interpolate() {
        let quarter =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        let mut tf = TransformBuffer::default();
        tf.insert(&stamped("world", "base", 0, [1.0, 0.0, 0.0], quarter), true)
            .unwrap();
        tf.insert(
            &stamped(
                "/base",
                "camera",
                10 * S,
                [0.0, 0.0, 1.0],
                UnitQuaternion::identity(),
            ),
            false,
        )
        .unwrap();
        tf.insert(
            &stamped("base", "camera", 12 * S, [0.0, 2.0, 3.0], quarter),
            false,
        )
        .unwrap();
        tf.insert(
            &stamped(
                "world",
                "tool",
                11 * S,
                [0.0, 0.0, 5.0],
                UnitQuaternion::identity(),
            ),
            false,
        )
        .unwrap();
        // Halfway: translation (0, 1, 2) in base, rotation 45 degrees; base is rotated 90 degrees.
        let world_from_camera = tf.lookup("world", "camera", 11 * S, 0).unwrap();
        let p = world_from_camera * Point3::new(1.0, 0.0, 0.0);
        let half = std::f64::consts::FRAC_PI_4;
        let in_base = Point3::new(half.cos(), 1.0 + half.sin(), 2.0);
        let expected = Point3::new(1.0 - in_base.y, in_base.x, in_base.z);
        assert!((p - expected).norm() < 1e-12, "{p} {expected}");
        // Through the common ancestor: tool_from_camera = tool_from_world * world_from_camera.
        let tool_from_camera = tf.lookup("tool", "camera", 11 * S, 0).unwrap();
        let q = tool_from_camera * Point3::new(1.0, 0.0, 0.0);
        assert!((q - (expected - Vector3::new(0.0, 0.0, 5.0))).norm() < 1e-12);
        // Outside the samples: only within the tolerance.
        assert!(tf
            .lookup("world", "camera", 13 * S, S / 2)
            .unwrap_err()
            .is_future());
        assert!(tf.lookup("world", "camera", 12 * S + S / 4, S / 2).is_ok());
        assert!(matches!(
            tf.lookup("world", "camera", 9 * S, S / 2),
            Err(TransformError::OutOfTime { .. })
        ));
        assert!(matches!(
            tf.lookup("world", "elsewhere", 11 * S, 0),
            Err(TransformError::Unconnected { .. })
        ));
    }

    #[test]
    fn bad_transforms_and_cycles_are_errors() {
        let mut tf = TransformBuffer::default();
        let id = UnitQuaternion::identity();
        assert!(tf
            .insert(&stamped("a", "a", 0, [0.0; 3], id), false)
            .is_err());
        assert!(tf
            .insert(&stamped("a", "b", 0, [f64::NAN, 0.0, 0.0], id), false)
            .is_err());
        let mut skewed = stamped("a", "b", 0, [0.0; 3], id);
        skewed.rotation[3] = 2.0;
        assert!(tf.insert(&skewed, false).is_err());
        tf.insert(&stamped("a", "b", 0, [0.0; 3], id), true)
            .unwrap();
        tf.insert(&stamped("b", "a", 0, [0.0; 3], id), true)
            .unwrap();
        assert!(matches!(
            tf.lookup("c", "a", 0, 0),
            Err(TransformError::Cycle(_))
        ));
    }
}
