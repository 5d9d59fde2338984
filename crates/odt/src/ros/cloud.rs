//! `sensor_msgs/PointCloud2` to points: any layout whose `x`, `y` and `z` are float32 or float64
//! at any offsets, any `point_step` and `row_step`, either endianness, organized or not. Every
//! size is checked against the data before a byte is read: a malformed cloud is an error that
//! says what is wrong, never a panic.

use nalgebra::Point3;
use thiserror::Error;

use crate::tracking::DepthCloud;

use super::msg::{PointCloud2, PointField};

impl DepthCloud for PointCloud2 {
    fn frame(&self) -> &str {
        &self.header.frame_id
    }

    fn stamp_ns(&self) -> i64 {
        self.header.stamp.nanos()
    }

    fn points(&self, max_points: u64) -> Result<Vec<Point3<f64>>, String> {
        points(self, max_points).map_err(|e| e.to_string())
    }
}

/// Why a cloud cannot be read.
#[derive(Debug, Error, PartialEq)]
pub enum CloudError {
    /// Width or height is 0.
    #[error("it has no points (width {width} x height {height})")]
    Empty {
        /// The cloud's width, points.
        width: u32,
        /// The cloud's height, rows.
        height: u32,
    },
    /// More points than `clouds.max_points`.
    #[error("it has {points} points, more than the {limit} allowed (clouds.max_points)")]
    TooLarge {
        /// Width times height.
        points: u64,
        /// `clouds.max_points`.
        limit: u64,
    },
    /// No field of this name (`x`, `y` or `z`).
    #[error("it has no field '{0}'")]
    MissingField(&'static str),
    /// A coordinate field is neither float32 nor float64.
    #[error(
        "field '{name}' has datatype {datatype}: x, y and z must be float32 (7) or float64 (8)"
    )]
    UnsupportedType {
        /// The field.
        name: String,
        /// Its `PointField` datatype.
        datatype: u8,
    },
    /// A coordinate field reaches beyond the end of a point.
    #[error("field '{name}' (bytes {offset}..{end}) does not fit in point_step {point_step}")]
    FieldOutsidePoint {
        /// The field.
        name: String,
        /// Where it starts in a point, bytes.
        offset: u32,
        /// Where it ends, bytes.
        end: u64,
        /// The length of a point, bytes.
        point_step: u32,
    },
    /// A row is shorter than its points.
    #[error("row_step {row_step} is less than width {width} x point_step {point_step}")]
    RowTooShort {
        /// The length of a row, bytes.
        row_step: u32,
        /// Points per row.
        width: u32,
        /// The length of a point, bytes.
        point_step: u32,
    },
    /// The data is shorter than its rows.
    #[error("data has {bytes} bytes, less than row_step {row_step} x height {height}")]
    DataTooShort {
        /// The length of the data, bytes.
        bytes: usize,
        /// The length of a row, bytes.
        row_step: u32,
        /// Rows.
        height: u32,
    },
}

/// Where one coordinate lies in a point.
#[derive(Clone, Copy)]
struct Coordinate {
    offset: usize,
    double: bool,
}

fn coordinate(cloud: &PointCloud2, name: &'static str) -> Result<Coordinate, CloudError> {
    let field = cloud
        .fields
        .iter()
        .find(|f| f.name == name)
        .ok_or(CloudError::MissingField(name))?;
    let size = match field.datatype {
        PointField::FLOAT32 => 4,
        PointField::FLOAT64 => 8,
        datatype => {
            return Err(CloudError::UnsupportedType {
                name: name.into(),
                datatype,
            })
        }
    };
    let end = u64::from(field.offset) + size;
    if end > u64::from(cloud.point_step) {
        return Err(CloudError::FieldOutsidePoint {
            name: name.into(),
            offset: field.offset,
            end,
            point_step: cloud.point_step,
        });
    }
    Ok(Coordinate {
        offset: field.offset as usize,
        double: size == 8,
    })
}

/// The cloud's points in its own frame, row by row; NaN holes stay NaN. At most `max_points`.
pub fn points(cloud: &PointCloud2, max_points: u64) -> Result<Vec<Point3<f64>>, CloudError> {
    let (width, height) = (cloud.width, cloud.height);
    let count = u64::from(width) * u64::from(height);
    if count == 0 {
        return Err(CloudError::Empty { width, height });
    }
    if count > max_points {
        return Err(CloudError::TooLarge {
            points: count,
            limit: max_points,
        });
    }
    let axes = [
        coordinate(cloud, "x")?,
        coordinate(cloud, "y")?,
        coordinate(cloud, "z")?,
    ];
    if u64::from(cloud.row_step) < u64::from(width) * u64::from(cloud.point_step) {
        return Err(CloudError::RowTooShort {
            row_step: cloud.row_step,
            width,
            point_step: cloud.point_step,
        });
    }
    let data = cloud.data.as_slice();
    if (data.len() as u64) < u64::from(cloud.row_step) * u64::from(height) {
        return Err(CloudError::DataTooShort {
            bytes: data.len(),
            row_step: cloud.row_step,
            height,
        });
    }
    // Every index below is within the checked sizes: rows of row_step bytes, points of
    // point_step bytes, fields inside a point.
    let read = |at: usize, c: Coordinate| -> f64 {
        let start = at + c.offset;
        if c.double {
            let mut bytes = [0; 8];
            bytes.copy_from_slice(&data[start..start + 8]);
            if cloud.is_bigendian {
                f64::from_be_bytes(bytes)
            } else {
                f64::from_le_bytes(bytes)
            }
        } else {
            let mut bytes = [0; 4];
            bytes.copy_from_slice(&data[start..start + 4]);
            f64::from(if cloud.is_bigendian {
                f32::from_be_bytes(bytes)
            } else {
                f32::from_le_bytes(bytes)
            })
        }
    };
    let (row_step, point_step) = (cloud.row_step as usize, cloud.point_step as usize);
    let mut out = Vec::with_capacity(count as usize);
    for row in 0..height as usize {
        for column in 0..width as usize {
            let at = row * row_step + column * point_step;
            out.push(Point3::new(
                read(at, axes[0]),
                read(at, axes[1]),
                read(at, axes[2]),
            ));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_bytes::ByteBuf;

    fn field(name: &str, offset: u32, datatype: u8) -> PointField {
        PointField {
            name: name.into(),
            offset,
            datatype,
            count: 1,
        }
    }

    /// Two rows of two points, float64 z before float32 x and y, big endian, padded rows.
    #[test]
    fn any_layout_reads_the_same_points() {
        let values = [
            [1.5, -2.0, 3.25],
            [f64::NAN, 0.0, 1.0],
            [4.0, 5.0, 6.0],
            [-1.0, -2.0, -3.0],
        ];
        let point_step = 24;
        let row_step = 2 * point_step + 5;
        let mut data = vec![0xAB; row_step * 2];
        for (i, v) in values.iter().enumerate() {
            let at = (i / 2) * row_step + (i % 2) * point_step;
            data[at..at + 8].copy_from_slice(&v[2].to_be_bytes());
            data[at + 12..at + 16].copy_from_slice(&(v[0] as f32).to_be_bytes());
            data[at + 16..at + 20].copy_from_slice(&(v[1] as f32).to_be_bytes());
        }
        let cloud = PointCloud2 {
            height: 2,
            width: 2,
            fields: vec![field("z", 0, 8), field("x", 12, 7), field("y", 16, 7)],
            is_bigendian: true,
            point_step: point_step as u32,
            row_step: row_step as u32,
            data: ByteBuf::from(data),
            ..PointCloud2::default()
        };
        let got = points(&cloud, 100).unwrap();
        for (p, v) in got.iter().zip(&values) {
            for a in 0..3 {
                assert!(
                    p[a] == v[a] || (p[a].is_nan() && v[a].is_nan()),
                    "{p} {v:?}"
                );
            }
        }
    }

    #[test]
    fn malformed_clouds_are_errors() {
        let good = PointCloud2 {
            height: 1,
            width: 2,
            fields: vec![field("x", 0, 7), field("y", 4, 7), field("z", 8, 7)],
            point_step: 12,
            row_step: 24,
            data: ByteBuf::from(vec![0; 24]),
            ..PointCloud2::default()
        };
        assert_eq!(points(&good, 2).map(|p| p.len()), Ok(2));
        let with = |change: &dyn Fn(&mut PointCloud2)| {
            let mut c = good.clone();
            change(&mut c);
            points(&c, 2).unwrap_err()
        };
        assert!(matches!(with(&|c| c.width = 0), CloudError::Empty { .. }));
        assert!(matches!(
            with(&|c| c.width = 3),
            CloudError::TooLarge { .. }
        ));
        assert_eq!(
            with(&|c| c.fields.remove(1).name.clear()),
            CloudError::MissingField("y")
        );
        assert!(matches!(
            with(&|c| c.fields[2].datatype = 2),
            CloudError::UnsupportedType { .. }
        ));
        assert!(matches!(
            with(&|c| c.point_step = 10),
            CloudError::FieldOutsidePoint { .. }
        ));
        assert!(matches!(
            with(&|c| c.row_step = 23),
            CloudError::RowTooShort { .. }
        ));
        assert!(matches!(
            with(&|c| c.data.truncate(20)),
            CloudError::DataTooShort { .. }
        ));
        // Huge declared sizes are refused before any allocation.
        assert!(matches!(
            with(&|c| {
                c.width = u32::MAX;
                c.height = u32::MAX
            }),
            CloudError::TooLarge { .. }
        ));
    }
}
