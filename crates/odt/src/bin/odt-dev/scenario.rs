//! The peer's scenario files (`odt_scenario 1`): a CAD model as oriented boxes and surface samples,
//! robot configurations as cylinders in world poses, and a depth cloud with its sensor origin.
//! The same file feeds ODT's benchmarks and the OctoMap + FCL peer, so both measure one input.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use thiserror::Error;

use odt::distance::PlacedCylinder;

/// A scenario file that cannot be used; names the file and the line.
#[derive(Debug, Error)]
#[error("{path}: line {line}: {message}")]
pub struct ScenarioError {
    pub path: PathBuf,
    pub line: usize,
    pub message: String,
}

/// An oriented box of the CAD model: center, half extents along its axes, orientation.
#[derive(Clone, Debug, PartialEq)]
pub struct Beam {
    pub world_from_box: Isometry3<f64>,
    pub half_extents: Vector3<f64>,
}

/// A robot configuration: its cylinders in world poses.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioConfig {
    pub name: String,
    pub cylinders: Vec<PlacedCylinder>,
}

/// The depth sensor: its origin, max range (m) and the cloud in the world frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Sensor {
    pub origin: Point3<f64>,
    pub max_range: f64,
    pub points: Vec<Point3<f64>>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub resolutions: Vec<f64>,
    pub margin: f64,
    pub spacing: f64,
    pub beams: Vec<Beam>,
    pub configs: Vec<ScenarioConfig>,
    /// Surface samples of the CAD model, from which the peer builds its map.
    pub cad_points: Vec<Point3<f64>>,
    pub sensor: Option<Sensor>,
}

struct Lines<'a> {
    path: &'a Path,
    lines: std::iter::Enumerate<std::str::Lines<'a>>,
    number: usize,
}

impl<'a> Lines<'a> {
    fn error(&self, message: impl Into<String>) -> ScenarioError {
        ScenarioError {
            path: self.path.to_path_buf(),
            line: self.number,
            message: message.into(),
        }
    }

    /// The next line that is not a comment or blank, as tokens.
    fn next(&mut self, expected: &str) -> Result<Vec<&'a str>, ScenarioError> {
        for (index, line) in self.lines.by_ref() {
            self.number = index + 1;
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            return Ok(line.split_ascii_whitespace().collect());
        }
        Err(self.error(format!("the file ends where {expected} was expected")))
    }

    /// A line `KEYWORD values...`, returning the values.
    fn keyword(&mut self, keyword: &str) -> Result<Vec<&'a str>, ScenarioError> {
        let tokens = self.next(&format!("'{keyword}'"))?;
        if tokens.first() != Some(&keyword) {
            return Err(self.error(format!(
                "expected '{keyword} ...', found '{}'",
                tokens.join(" ")
            )));
        }
        Ok(tokens[1..].to_vec())
    }

    fn numbers(&self, tokens: &[&str], count: usize) -> Result<Vec<f64>, ScenarioError> {
        if tokens.len() != count {
            return Err(self.error(format!("expected {count} numbers, found {}", tokens.len())));
        }
        tokens
            .iter()
            .map(|t| {
                t.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| self.error(format!("'{t}' is not a finite number")))
            })
            .collect()
    }

    fn count(&self, tokens: &[&str], what: &str) -> Result<usize, ScenarioError> {
        match tokens {
            [n] => n
                .parse::<usize>()
                .map_err(|_| self.error(format!("'{n}' is not a count of {what}"))),
            _ => Err(self.error(format!("expected one count of {what}"))),
        }
    }

    fn points(&mut self, count: usize, what: &str) -> Result<Vec<Point3<f64>>, ScenarioError> {
        let mut points = Vec::with_capacity(count.min(1 << 24));
        for _ in 0..count {
            let tokens = self.next(what)?;
            let v = self.numbers(&tokens, 3)?;
            points.push(Point3::new(v[0], v[1], v[2]));
        }
        Ok(points)
    }
}

/// A pose from `qw qx qy qz` (renormalised, as the file rounds them) and `tx ty tz`.
fn pose(q: &[f64], t: &[f64]) -> Option<Isometry3<f64>> {
    let quaternion = Quaternion::new(q[0], q[1], q[2], q[3]);
    if quaternion.norm() < 1e-6 {
        return None;
    }
    Some(Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_quaternion(quaternion),
    ))
}

impl Scenario {
    /// The CAD samples in single precision, as OctoMap (and the peer) insert them.
    pub fn cad_points_f32(&self) -> Vec<Point3<f32>> {
        self.cad_points
            .iter()
            .map(|p| Point3::new(p.x as f32, p.y as f32, p.z as f32))
            .collect()
    }

    /// The resolutions asked for, or the scenario's own when none are.
    pub fn resolutions_or(&self, requested: &[f64]) -> Vec<f64> {
        if requested.is_empty() {
            self.resolutions.clone()
        } else {
            requested.to_vec()
        }
    }

    pub fn read(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
            path: path.to_path_buf(),
            line: 0,
            message: format!("cannot read: {e}"),
        })?;
        Self::parse(&text, path)
    }

    pub fn parse(text: &str, path: &Path) -> Result<Self, ScenarioError> {
        let mut lines = Lines {
            path,
            lines: text.lines().enumerate(),
            number: 0,
        };
        let version = lines.keyword("odt_scenario")?;
        if version != ["1"] {
            return Err(lines.error(format!(
                "scenario format version {} is not supported (this reader knows version 1)",
                version.join(" ")
            )));
        }
        let name = lines.keyword("name")?.join(" ");
        let tokens = lines.keyword("resolutions")?;
        let resolutions = lines.numbers(&tokens, tokens.len())?;
        if resolutions.is_empty() || resolutions.iter().any(|r| *r <= 0.0) {
            return Err(lines.error("resolutions must be one or more positive numbers"));
        }
        let tokens = lines.keyword("margin")?;
        let margin = lines.numbers(&tokens, 1)?[0];
        let tokens = lines.keyword("spacing")?;
        let spacing = lines.numbers(&tokens, 1)?[0];

        let tokens = lines.keyword("beams")?;
        let count = lines.count(&tokens, "beams")?;
        let mut beams = Vec::with_capacity(count.min(1 << 20));
        for _ in 0..count {
            let tokens = lines.keyword("b")?;
            let v = lines.numbers(&tokens, 10)?;
            let world_from_box = pose(&v[6..10], &v[0..3])
                .ok_or_else(|| lines.error("the beam's quaternion is zero"))?;
            beams.push(Beam {
                world_from_box,
                half_extents: Vector3::new(v[3], v[4], v[5]),
            });
        }

        let tokens = lines.keyword("configs")?;
        let count = lines.count(&tokens, "configs")?;
        let mut configs = Vec::with_capacity(count.min(1 << 16));
        for _ in 0..count {
            let tokens = lines.keyword("config")?;
            let [config_name, cylinders] = tokens[..] else {
                return Err(lines.error("expected 'config NAME COUNT'"));
            };
            let n = lines.count(&[cylinders], "cylinders")?;
            let mut list = Vec::with_capacity(n.min(1 << 16));
            for _ in 0..n {
                let tokens = lines.keyword("c")?;
                let v = lines.numbers(&tokens, 9)?;
                if v[0] <= 0.0 || v[1] < 0.0 || v[1].is_sign_negative() {
                    return Err(
                        lines.error("a cylinder needs a positive radius and a half height >= 0")
                    );
                }
                let world_from_cylinder = pose(&v[2..6], &v[6..9])
                    .ok_or_else(|| lines.error("the cylinder's quaternion is zero"))?;
                list.push(PlacedCylinder {
                    radius: v[0],
                    half_height: v[1],
                    world_from_cylinder,
                });
            }
            configs.push(ScenarioConfig {
                name: config_name.to_string(),
                cylinders: list,
            });
        }

        let tokens = lines.keyword("cad_points")?;
        let count = lines.count(&tokens, "CAD points")?;
        let cad_points = lines.points(count, "a CAD point")?;

        let tokens = lines.next("'sensor' or 'end'")?;
        let sensor = match tokens.first() {
            Some(&"end") => None,
            Some(&"sensor") => {
                let v = lines.numbers(&tokens[1..], 4)?;
                let tokens = lines.keyword("sensor_points")?;
                let count = lines.count(&tokens, "sensor points")?;
                let points = lines.points(count, "a sensor point")?;
                lines.keyword("end")?;
                Some(Sensor {
                    origin: Point3::new(v[0], v[1], v[2]),
                    max_range: v[3],
                    points,
                })
            }
            _ => {
                return Err(lines.error(format!(
                    "expected 'sensor ...' or 'end', found '{}'",
                    tokens.join(" ")
                )))
            }
        };
        Ok(Scenario {
            name,
            resolutions,
            margin,
            spacing,
            beams,
            configs,
            cad_points,
            sensor,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str =
        "# a comment\nodt_scenario 1\nname tiny\nresolutions 0.05 0.02\nmargin 0.5\nspacing 0.01\n\
beams 1\nb 1 2 3 0.1 0.2 0.3 1 0 0 0\nconfigs 1\nconfig a 1\nc 0.1 0.5 0 0 0 2 0 0 1\n\
cad_points 2\n0 0 0\n1.5 -2 3\nsensor 0 0 1 8\nsensor_points 1\n1 1 1\nend\n";

    #[test]
    fn reads_every_section() {
        let s = Scenario::parse(SMALL, Path::new("t.scn")).unwrap();
        assert_eq!(s.name, "tiny");
        assert_eq!(s.resolutions, vec![0.05, 0.02]);
        assert_eq!(s.beams.len(), 1);
        assert_eq!(s.configs[0].cylinders[0].radius, 0.1);
        // The quaternion (0, 0, 0, 2) is renormalised to a half turn about z.
        let r = s.configs[0].cylinders[0].world_from_cylinder.rotation;
        assert!((r * Vector3::x() + Vector3::x()).norm() < 1e-12);
        assert_eq!(s.cad_points[1], Point3::new(1.5, -2.0, 3.0));
        let sensor = s.sensor.unwrap();
        assert_eq!(sensor.max_range, 8.0);
        assert_eq!(sensor.points.len(), 1);
    }

    #[test]
    fn errors_name_the_line() {
        let broken = SMALL.replace("1.5 -2 3", "1.5 x 3");
        let e = Scenario::parse(&broken, Path::new("t.scn")).unwrap_err();
        assert_eq!(e.line, 14, "{e}");
        assert!(e.to_string().contains("'x' is not a finite number"), "{e}");
        let truncated = &SMALL[..SMALL.find("sensor_points").unwrap()];
        let e = Scenario::parse(truncated, Path::new("t.scn")).unwrap_err();
        assert!(e.to_string().contains("the file ends"), "{e}");
        let e = Scenario::parse("odt_scenario 2\n", Path::new("t.scn")).unwrap_err();
        assert!(e.to_string().contains("version 2"), "{e}");
        for cylinder in [
            "c 0.1 -0.5 0 0 0 2 0 0 1",
            "c 0.1 -0 0 0 0 2 0 0 1",
            "c 0 0.5 1 0 0 0 0 0 1",
        ] {
            let bad = SMALL.replace("c 0.1 0.5 0 0 0 2 0 0 1", cylinder);
            let e = Scenario::parse(&bad, Path::new("t.scn")).unwrap_err();
            assert_eq!(e.line, 11, "{cylinder}: {e}");
            assert!(e.to_string().contains("positive radius"), "{e}");
        }
    }
}
