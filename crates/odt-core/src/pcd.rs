//! Point Cloud Library (PCD) files: the x, y, z of every point, as the map is built from them.
//!
//! Reads PCD v0.7 headers (and v0.5/v0.6 ones without VIEWPOINT) and the three data encodings:
//! `ascii`, `binary` (packed little-endian records) and `binary_compressed` (LZF over the fields
//! laid out one after the other). Fields other than x, y and z are skipped whatever their type.

use std::path::{Path, PathBuf};

use nalgebra::Point3;
use thiserror::Error;

use crate::text_lines::TextLines;

/// The points of a PCD file, in file order (row-major over `width` × `height`).
///
/// Points the sensor had no return for are NaN in the file and stay NaN here, so that an
/// organized cloud keeps its grid; callers skip them.
#[derive(Debug, Clone, PartialEq)]
pub struct PointCloudFile {
    /// Points per row (the header's `WIDTH`); the point count for an unorganized cloud.
    pub width: usize,
    /// Rows (the header's `HEIGHT`); 1 for an unorganized cloud.
    pub height: usize,
    /// The x, y, z of every point, in the file's frame and units; `width × height` of them.
    pub points: Vec<Point3<f32>>,
}

/// A PCD file that cannot be read; the message names the line (header, ascii data) or the byte
/// offset (binary data) of the problem.
#[derive(Debug, Error)]
#[error("{path}: {message}")]
pub struct PcdError {
    /// The PCD file.
    pub path: PathBuf,
    /// What is wrong, and where.
    pub message: String,
}

/// Reads the PCD file at `path`.
pub fn read_pcd(path: &Path) -> Result<PointCloudFile, PcdError> {
    let bytes = std::fs::read(path).map_err(|e| PcdError {
        path: path.to_path_buf(),
        message: format!("cannot read: {e}"),
    })?;
    parse_pcd(&bytes, path)
}

/// Parses the contents of a PCD file; `path` only names the file in errors.
pub fn parse_pcd(bytes: &[u8], path: &Path) -> Result<PointCloudFile, PcdError> {
    parse(bytes).map_err(|message| PcdError {
        path: path.to_path_buf(),
        message,
    })
}

fn parse(bytes: &[u8]) -> Result<PointCloudFile, String> {
    let header = parse_header(bytes)?;
    let data = bytes.get(header.data_start..).unwrap_or_default();
    let points = match header.encoding {
        Encoding::Ascii => read_ascii(&header, data)?,
        Encoding::Binary => read_binary(&header, data)?,
        Encoding::BinaryCompressed => read_binary_compressed(&header, data)?,
    };
    Ok(PointCloudFile {
        width: header.width,
        height: header.height,
        points,
    })
}

/// The header keys in the order the format requires them.
const HEADER_KEYS: [&str; 10] = [
    "VERSION",
    "FIELDS",
    "SIZE",
    "TYPE",
    "COUNT",
    "WIDTH",
    "HEIGHT",
    "VIEWPOINT",
    "POINTS",
    "DATA",
];

/// Versions whose header this reader understands; older files spell them without the leading 0.
const SUPPORTED_VERSIONS: [&str; 6] = ["0.7", ".7", "0.6", ".6", "0.5", ".5"];

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Encoding {
    Ascii,
    Binary,
    BinaryCompressed,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FieldType {
    Signed,
    Unsigned,
    Float,
}

#[derive(Debug, Clone)]
struct Field {
    name: String,
    size: usize,
    field_type: FieldType,
    count: usize,
}

impl Field {
    /// Bytes one point's values of this field take.
    fn bytes_per_point(&self) -> Result<usize, String> {
        self.size
            .checked_mul(self.count)
            .ok_or_else(|| format!("field '{}' is too large", self.name))
    }
}

/// How a coordinate field is stored: the only two layouts x, y and z may have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FloatWidth {
    F32,
    F64,
}

impl FloatWidth {
    fn bytes(self) -> usize {
        match self {
            FloatWidth::F32 => 4,
            FloatWidth::F64 => 8,
        }
    }

    /// The little-endian value at the start of `bytes`, or None if `bytes` is too short.
    fn decode(self, bytes: &[u8]) -> Option<f32> {
        match self {
            FloatWidth::F32 => bytes.first_chunk::<4>().map(|b| f32::from_le_bytes(*b)),
            FloatWidth::F64 => bytes
                .first_chunk::<8>()
                .map(|b| f64::from_le_bytes(*b) as f32),
        }
    }

    fn parse(self, token: &str) -> Option<f32> {
        // PCL writes holes as "nan"; printf on some platforms adds a sign.
        let unsigned = token.strip_prefix(['-', '+']).unwrap_or(token);
        if unsigned.eq_ignore_ascii_case("nan") {
            return Some(f32::NAN);
        }
        match self {
            // Parsed at the field's own precision so an f32 value is not rounded twice.
            FloatWidth::F32 => token.parse::<f32>().ok(),
            FloatWidth::F64 => token.parse::<f64>().ok().map(|v| v as f32),
        }
    }
}

/// Where one of x, y, z is: the index of its field and how it is stored.
#[derive(Debug, Clone, Copy)]
struct Coordinate {
    field_index: usize,
    width: FloatWidth,
}

#[derive(Debug)]
struct Header {
    fields: Vec<Field>,
    /// x, y and z, in that order.
    coordinates: [Coordinate; 3],
    width: usize,
    height: usize,
    points: usize,
    encoding: Encoding,
    /// Byte offset of the first byte after the DATA line.
    data_start: usize,
    /// Line number (1-based) of the first line after the DATA line, for ascii data errors.
    data_first_line: usize,
}

impl Header {
    /// Bytes of one point in the binary encoding.
    fn record_size(&self) -> Result<usize, String> {
        self.fields.iter().try_fold(0usize, |total, field| {
            total
                .checked_add(field.bytes_per_point()?)
                .ok_or_else(|| "the fields of one point are too large".to_string())
        })
    }

    /// Bytes of all points' data, which the binary encodings must hold.
    fn data_size(&self) -> Result<usize, String> {
        let record_size = self.record_size()?;
        record_size.checked_mul(self.points).ok_or_else(|| {
            format!(
                "{} points of {record_size} bytes do not fit in memory",
                self.points
            )
        })
    }
}

/// The values of the header lines seen so far.
#[derive(Default)]
struct HeaderLines {
    fields: Option<Vec<String>>,
    sizes: Option<Vec<usize>>,
    types: Option<Vec<FieldType>>,
    counts: Option<Vec<usize>>,
    width: Option<usize>,
    height: Option<usize>,
    /// The number of points and the line it is on, for the WIDTH × HEIGHT check.
    points: Option<(usize, usize)>,
    encoding: Option<Encoding>,
}

fn parse_header(bytes: &[u8]) -> Result<Header, String> {
    let mut lines = HeaderLines::default();
    // The line each key was first seen on, by its place in HEADER_KEYS.
    let mut key_lines: [Option<usize>; HEADER_KEYS.len()] = [None; HEADER_KEYS.len()];
    let mut last_rank: Option<usize> = None;
    let mut text = TextLines::new(bytes);
    while lines.encoding.is_none() {
        let (line_number, raw_line) = text.header_line("a DATA line")?;
        let text = std::str::from_utf8(raw_line)
            .map_err(|_| format!("line {line_number}: the header is not text"))?
            .trim();
        if text.is_empty() || text.starts_with('#') {
            continue;
        }
        let mut tokens = text.split_ascii_whitespace();
        let Some(key) = tokens.next() else {
            continue;
        };
        let values: Vec<&str> = tokens.collect();
        let rank = HEADER_KEYS
            .iter()
            .position(|known| *known == key)
            .ok_or_else(|| {
                format!(
                    "line {line_number}: unknown header key '{key}' (expected one of {})",
                    HEADER_KEYS.join(", ")
                )
            })?;
        if let Some(first_line) = key_lines[rank] {
            return Err(format!(
                "line {line_number}: duplicate {key} (first on line {first_line})"
            ));
        }
        if let Some(last) = last_rank.filter(|&last| last > rank) {
            return Err(format!(
                "line {line_number}: {key} must come before {} (line {})",
                HEADER_KEYS[last],
                key_lines[last].unwrap_or_default()
            ));
        }
        key_lines[rank] = Some(line_number);
        last_rank = Some(rank);
        parse_header_line(&mut lines, key, &values, line_number)?;
    }
    finish_header(lines, text.offset(), text.number() + 1)
}

/// Records one header line's values in `lines`, checking them against the earlier lines.
fn parse_header_line(
    lines: &mut HeaderLines,
    key: &str,
    values: &[&str],
    line_number: usize,
) -> Result<(), String> {
    let at = |message: String| format!("line {line_number}: {key}: {message}");
    let field_count = || {
        lines
            .fields
            .as_ref()
            .map(Vec::len)
            .ok_or_else(|| at("needs a FIELDS line before it".into()))
    };
    let per_field = |expected: usize| {
        if values.len() == expected {
            Ok(())
        } else {
            Err(at(format!(
                "has {} values for {expected} fields",
                values.len()
            )))
        }
    };
    let single = || match values {
        [value] => Ok(*value),
        _ => Err(at(format!("expects one value, found {}", values.len()))),
    };
    let integer = |value: &str| {
        value
            .parse::<usize>()
            .map_err(|_| at(format!("'{value}' is not a non-negative integer")))
    };
    let positive = |value: &str| match integer(value)? {
        0 => Err(at("values must be positive, found 0".into())),
        number => Ok(number),
    };
    match key {
        "VERSION" => {
            let version = single()?;
            if !SUPPORTED_VERSIONS.contains(&version) {
                return Err(at(format!(
                    "unsupported version '{version}' (supported: 0.5, 0.6, 0.7)"
                )));
            }
        }
        "FIELDS" => {
            if values.is_empty() {
                return Err(at("names no fields".into()));
            }
            lines.fields = Some(values.iter().map(|v| v.to_string()).collect());
        }
        "SIZE" => {
            per_field(field_count()?)?;
            lines.sizes = Some(
                values
                    .iter()
                    .map(|v| positive(v))
                    .collect::<Result<_, _>>()?,
            );
        }
        "TYPE" => {
            per_field(field_count()?)?;
            let types = values
                .iter()
                .map(|value| match *value {
                    "F" => Ok(FieldType::Float),
                    "I" => Ok(FieldType::Signed),
                    "U" => Ok(FieldType::Unsigned),
                    other => Err(at(format!("unknown type '{other}' (expected F, I or U)"))),
                })
                .collect::<Result<_, _>>()?;
            lines.types = Some(types);
        }
        "COUNT" => {
            per_field(field_count()?)?;
            lines.counts = Some(
                values
                    .iter()
                    .map(|v| positive(v))
                    .collect::<Result<_, _>>()?,
            );
        }
        "WIDTH" => lines.width = Some(integer(single()?)?),
        "HEIGHT" => lines.height = Some(integer(single()?)?),
        "VIEWPOINT" => {
            // The sensor pose is not used, but a malformed one means a malformed file.
            if values.len() != 7 {
                return Err(at(format!(
                    "expects 7 values (translation and quaternion), found {}",
                    values.len()
                )));
            }
            if let Some(bad) = values.iter().find(|v| v.parse::<f64>().is_err()) {
                return Err(at(format!("'{bad}' is not a number")));
            }
        }
        "POINTS" => lines.points = Some((integer(single()?)?, line_number)),
        "DATA" => {
            lines.encoding = Some(match single()? {
                "ascii" => Encoding::Ascii,
                "binary" => Encoding::Binary,
                "binary_compressed" => Encoding::BinaryCompressed,
                other => {
                    return Err(at(format!(
                    "unsupported data kind '{other}' (supported: ascii, binary, binary_compressed)"
                )))
                }
            })
        }
        _ => {}
    }
    Ok(())
}

/// Checks that the header has every required key and usable x, y, z fields.
fn finish_header(
    lines: HeaderLines,
    data_start: usize,
    data_first_line: usize,
) -> Result<Header, String> {
    let missing = |key: &str| format!("the header has no {key} line");
    let names = lines.fields.ok_or_else(|| missing("FIELDS"))?;
    let sizes = lines.sizes.ok_or_else(|| missing("SIZE"))?;
    let types = lines.types.ok_or_else(|| missing("TYPE"))?;
    let counts = lines.counts.unwrap_or_else(|| vec![1; names.len()]);
    let width = lines.width.ok_or_else(|| missing("WIDTH"))?;
    let height = lines.height.ok_or_else(|| missing("HEIGHT"))?;
    let (points, points_line) = lines.points.ok_or_else(|| missing("POINTS"))?;
    let encoding = lines.encoding.ok_or_else(|| missing("DATA"))?;
    if width.checked_mul(height) != Some(points) {
        return Err(format!(
            "line {points_line}: POINTS is {points}, but WIDTH × HEIGHT is {width} × {height}"
        ));
    }
    let fields: Vec<Field> = names
        .into_iter()
        .zip(sizes)
        .zip(types)
        .zip(counts)
        .map(|(((name, size), field_type), count)| Field {
            name,
            size,
            field_type,
            count,
        })
        .collect();
    let coordinates = [
        coordinate(&fields, "x")?,
        coordinate(&fields, "y")?,
        coordinate(&fields, "z")?,
    ];
    Ok(Header {
        fields,
        coordinates,
        width,
        height,
        points,
        encoding,
        data_start,
        data_first_line,
    })
}

fn coordinate(fields: &[Field], name: &str) -> Result<Coordinate, String> {
    let mut matching = fields
        .iter()
        .enumerate()
        .filter(|(_, field)| field.name == name);
    let (field_index, field) = matching
        .next()
        .ok_or_else(|| format!("FIELDS has no '{name}' field (x, y and z are required)"))?;
    if matching.next().is_some() {
        return Err(format!("FIELDS names '{name}' more than once"));
    }
    let width = match (field.field_type, field.size) {
        (FieldType::Float, 4) => FloatWidth::F32,
        (FieldType::Float, 8) => FloatWidth::F64,
        (field_type, size) => {
            return Err(format!(
                "field '{name}' is TYPE {} SIZE {size}, but coordinates must be floats (TYPE F, SIZE 4 or 8)",
                match field_type {
                    FieldType::Float => "F",
                    FieldType::Signed => "I",
                    FieldType::Unsigned => "U",
                }
            ))
        }
    };
    if field.count != 1 {
        return Err(format!(
            "field '{name}' has COUNT {}, but a coordinate is a single value",
            field.count
        ));
    }
    Ok(Coordinate { field_index, width })
}

/// One point per line, the values of all fields separated by whitespace.
fn read_ascii(header: &Header, data: &[u8]) -> Result<Vec<Point3<f32>>, String> {
    // Column of each field's first value on a line.
    let mut columns = Vec::with_capacity(header.fields.len());
    let mut values_per_line = 0usize;
    for field in &header.fields {
        columns.push(values_per_line);
        values_per_line = values_per_line
            .checked_add(field.count)
            .ok_or_else(|| "the fields of one point have too many values".to_string())?;
    }
    let text = std::str::from_utf8(data).map_err(|e| {
        let line = header.data_first_line + count_newlines(&data[..e.valid_up_to()]);
        format!("line {line}: ascii data is not text")
    })?;
    let mut points = Vec::with_capacity(header.points.min(data.len()));
    for (line_offset, line) in text.lines().enumerate() {
        let line_number = header.data_first_line + line_offset;
        let values: Vec<&str> = line.split_ascii_whitespace().collect();
        if values.is_empty() {
            continue;
        }
        if points.len() == header.points {
            return Err(format!(
                "line {line_number}: more data than the {} points the header declares",
                header.points
            ));
        }
        if values.len() != values_per_line {
            return Err(format!(
                "line {line_number}: {} values, but the fields ({}) need {values_per_line}",
                values.len(),
                header
                    .fields
                    .iter()
                    .map(|f| f.name.as_str())
                    .collect::<Vec<_>>()
                    .join(" ")
            ));
        }
        let mut xyz = [0.0f32; 3];
        for (value, coordinate) in xyz.iter_mut().zip(&header.coordinates) {
            let field = &header.fields[coordinate.field_index];
            let token = values[columns[coordinate.field_index]];
            *value = coordinate.width.parse(token).ok_or_else(|| {
                format!(
                    "line {line_number}: {} value '{token}' is not a number",
                    field.name
                )
            })?;
        }
        points.push(Point3::from(xyz));
    }
    if points.len() != header.points {
        return Err(format!(
            "the data has {} points, but the header declares {}",
            points.len(),
            header.points
        ));
    }
    Ok(points)
}

fn count_newlines(bytes: &[u8]) -> usize {
    bytes.iter().filter(|&&b| b == b'\n').count()
}

/// Checks that `data` has at least `expected` bytes.
fn require_data(header: &Header, data: &[u8], expected: usize, what: &str) -> Result<(), String> {
    if data.len() < expected {
        return Err(format!(
            "byte {}: expected {expected} bytes ({what}) after the header, found {}",
            header.data_start,
            data.len()
        ));
    }
    Ok(())
}

/// Packed little-endian records, one per point, the fields in header order.
fn read_binary(header: &Header, data: &[u8]) -> Result<Vec<Point3<f32>>, String> {
    let record_size = header.record_size()?;
    let data_size = header.data_size()?;
    require_data(
        header,
        data,
        data_size,
        &format!("{} points of {record_size} bytes", header.points),
    )?;
    let mut field_offsets = Vec::with_capacity(header.fields.len());
    let mut offset = 0;
    for field in &header.fields {
        field_offsets.push(offset);
        offset += field.bytes_per_point()?;
    }
    let mut points = Vec::with_capacity(header.points);
    // The records are only as many as the header declares; what follows them is not ours.
    for (index, record) in data[..data_size].chunks_exact(record_size).enumerate() {
        let mut xyz = [0.0f32; 3];
        for (value, coordinate) in xyz.iter_mut().zip(&header.coordinates) {
            let field_offset = field_offsets[coordinate.field_index];
            *value = record
                .get(field_offset..)
                .and_then(|bytes| coordinate.width.decode(bytes))
                .ok_or_else(|| {
                    format!(
                        "byte {}: point {index} ends before its {} value",
                        header.data_start + index * record_size + field_offset,
                        header.fields[coordinate.field_index].name
                    )
                })?;
        }
        points.push(Point3::from(xyz));
    }
    Ok(points)
}

/// Two little-endian u32 sizes (compressed, uncompressed), then LZF data that decompresses to
/// each field's values for all points, field after field.
fn read_binary_compressed(header: &Header, data: &[u8]) -> Result<Vec<Point3<f32>>, String> {
    const SIZES_BYTES: usize = 8;
    require_data(
        header,
        data,
        SIZES_BYTES,
        "the compressed and uncompressed sizes",
    )?;
    let read_u32 = |at: usize| {
        data.get(at..)
            .and_then(|bytes| bytes.first_chunk::<4>())
            .map(|b| u32::from_le_bytes(*b) as usize)
            .unwrap_or_default()
    };
    let compressed_size = read_u32(0);
    let uncompressed_size = read_u32(4);
    let data_size = header.data_size()?;
    if uncompressed_size != data_size {
        return Err(format!(
            "byte {}: the uncompressed size is {uncompressed_size} bytes, but {} points of {} bytes need {data_size}",
            header.data_start + 4,
            header.points,
            header.record_size()?
        ));
    }
    let stream_start = header.data_start + SIZES_BYTES;
    let stream = data[SIZES_BYTES..].get(..compressed_size).ok_or_else(|| {
        format!(
            "byte {stream_start}: expected {compressed_size} bytes of compressed data, found {}",
            data.len() - SIZES_BYTES
        )
    })?;
    let decompressed = lzf_decompress(stream, uncompressed_size).map_err(|e| {
        format!(
            "byte {}: corrupt compressed data: {}",
            stream_start + e.stream_offset,
            e.problem
        )
    })?;
    let column = |coordinate: Coordinate| {
        let block_start = header.fields[..coordinate.field_index]
            .iter()
            .try_fold(0usize, |total, field| {
                Ok::<_, String>(total + field.bytes_per_point()? * header.points)
            })?;
        let block_size = coordinate.width.bytes() * header.points;
        let block = decompressed
            .get(block_start..block_start + block_size)
            .ok_or_else(|| {
                format!(
                    "the decompressed data has {} bytes and ends inside the {} values",
                    decompressed.len(),
                    header.fields[coordinate.field_index].name
                )
            })?;
        // Every chunk has the width's size, so decoding cannot fall back to NaN.
        Ok::<_, String>(
            block
                .chunks_exact(coordinate.width.bytes())
                .map(move |bytes| coordinate.width.decode(bytes).unwrap_or(f32::NAN)),
        )
    };
    let [x, y, z] = header.coordinates;
    let points = column(x)?
        .zip(column(y)?)
        .zip(column(z)?)
        .map(|((x, y), z)| Point3::new(x, y, z))
        .collect();
    Ok(points)
}

/// Where and why an LZF stream cannot be decompressed.
#[derive(Debug)]
struct LzfError {
    /// Offset of the offending byte within the compressed stream.
    stream_offset: usize,
    problem: String,
}

/// The most bytes one LZF back-reference (3 input bytes) can expand to, for bounding allocations
/// by what the input can produce rather than by what a header claims.
const LZF_MAX_EXPANSION: usize = 264 / 3 + 1;

/// Decompresses an LZF stream that must expand to exactly `expected_len` bytes.
///
/// Each control byte starts either a literal run (control < 32: the next control + 1 bytes) or a
/// back-reference: length (control >> 5) + 2, where top bits of 7 add a following length byte,
/// then a distance ((control & 0x1f) << 8 | next byte) + 1 back from the end of the output.
fn lzf_decompress(input: &[u8], expected_len: usize) -> Result<Vec<u8>, LzfError> {
    let mut output =
        Vec::with_capacity(expected_len.min(input.len().saturating_mul(LZF_MAX_EXPANSION)));
    let mut position = 0;
    while position < input.len() {
        let control_offset = position;
        let fail = |problem: String| LzfError {
            stream_offset: control_offset,
            problem,
        };
        let control = usize::from(input[position]);
        position += 1;
        let length = if control < 32 {
            let run = control + 1;
            let literal = input.get(position..position + run).ok_or_else(|| {
                fail(format!(
                    "a literal run of {run} bytes, but the stream has only {} left",
                    input.len() - position
                ))
            })?;
            if output.len() + run > expected_len {
                return Err(fail(format!(
                    "the data decompresses to more than the {expected_len} bytes declared"
                )));
            }
            output.extend_from_slice(literal);
            position += run;
            continue;
        } else if control >> 5 == 7 {
            let extra = *input
                .get(position)
                .ok_or_else(|| fail("the stream ends inside a back-reference".into()))?;
            position += 1;
            7 + usize::from(extra) + 2
        } else {
            (control >> 5) + 2
        };
        let low = *input
            .get(position)
            .ok_or_else(|| fail("the stream ends inside a back-reference".into()))?;
        position += 1;
        let distance = ((control & 0x1f) << 8 | usize::from(low)) + 1;
        let start = output.len().checked_sub(distance).ok_or_else(|| {
            fail(format!(
                "a back-reference {distance} bytes back, but only {} bytes are decompressed",
                output.len()
            ))
        })?;
        if output.len() + length > expected_len {
            return Err(fail(format!(
                "the data decompresses to more than the {expected_len} bytes declared"
            )));
        }
        if distance >= length {
            output.extend_from_within(start..start + length);
        } else {
            // The reference overlaps what it writes (a repeated pattern): copy byte by byte.
            for index in start..start + length {
                let byte = output[index];
                output.push(byte);
            }
        }
    }
    if output.len() != expected_len {
        return Err(LzfError {
            stream_offset: input.len(),
            problem: format!(
                "the data decompresses to {} bytes, but {expected_len} are declared",
                output.len()
            ),
        });
    }
    Ok(output)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_ok(bytes: &[u8]) -> PointCloudFile {
        match parse_pcd(bytes, Path::new("test.pcd")) {
            Ok(cloud) => cloud,
            Err(e) => panic!("{e}"),
        }
    }

    /// The error message, after checking it names the file.
    fn parse_err(bytes: &[u8]) -> String {
        match parse_pcd(bytes, Path::new("test.pcd")) {
            Ok(cloud) => panic!("expected an error, got {cloud:?}"),
            Err(e) => {
                let text = e.to_string();
                assert!(text.starts_with("test.pcd: "), "{text}");
                text
            }
        }
    }

    fn assert_contains(text: &str, parts: &[&str]) {
        for part in parts {
            assert!(text.contains(part), "'{text}' does not contain '{part}'");
        }
    }

    /// A v0.7 header; `columns` is FIELDS, SIZE, TYPE and COUNT lines' values.
    fn header(columns: [&str; 4], width: usize, height: usize, data: &str) -> Vec<u8> {
        header_text(columns, width, height, data).into_bytes()
    }

    fn header_text(columns: [&str; 4], width: usize, height: usize, data: &str) -> String {
        let [fields, size, field_type, count] = columns;
        format!(
            "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS {fields}\nSIZE {size}\n\
             TYPE {field_type}\nCOUNT {count}\nWIDTH {width}\nHEIGHT {height}\n\
             VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {}\nDATA {data}\n",
            width * height
        )
    }

    const XYZ: [&str; 4] = ["x y z", "4 4 4", "F F F", "1 1 1"];

    fn with_data(mut head: Vec<u8>, data: &[u8]) -> Vec<u8> {
        head.extend_from_slice(data);
        head
    }

    fn f32_bytes(values: &[f32]) -> Vec<u8> {
        values.iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    /// LZF with literal runs only: valid input for any decompressor, no compression.
    fn lzf_literal_only(data: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        for run in data.chunks(32) {
            out.push((run.len() - 1) as u8);
            out.extend_from_slice(run);
        }
        out
    }

    fn compressed_section(stream: &[u8], uncompressed_size: usize) -> Vec<u8> {
        let mut out = Vec::new();
        out.extend_from_slice(&(stream.len() as u32).to_le_bytes());
        out.extend_from_slice(&(uncompressed_size as u32).to_le_bytes());
        out.extend_from_slice(stream);
        out
    }

    fn is_same_point(actual: &Point3<f32>, expected: [f32; 3]) -> bool {
        actual
            .iter()
            .zip(expected)
            .all(|(a, e)| (a.is_nan() && e.is_nan()) || *a == e)
    }

    fn assert_points(cloud: &PointCloudFile, expected: &[[f32; 3]]) {
        assert_eq!(cloud.points.len(), expected.len(), "{cloud:?}");
        for (actual, wanted) in cloud.points.iter().zip(expected) {
            assert!(is_same_point(actual, *wanted), "{actual:?} != {wanted:?}");
        }
    }

    #[test]
    fn ascii_points_in_file_order_with_nan_kept() {
        let bytes = with_data(
            header(XYZ, 3, 1, "ascii"),
            b"1 2 3\nnan NaN -nan\n\n-0.5 1e-3 7\n",
        );
        let cloud = parse_ok(&bytes);
        assert_eq!((cloud.width, cloud.height), (3, 1));
        assert_points(&cloud, &[[1.0, 2.0, 3.0], [f32::NAN; 3], [-0.5, 1e-3, 7.0]]);
    }

    #[test]
    fn ascii_skips_other_fields_by_their_count() {
        let columns = [
            "normal x _ y rgb z",
            "4 8 4 4 4 8",
            "F F U F U F",
            "3 1 2 1 1 1",
        ];
        let bytes = with_data(
            header(columns, 2, 1, "ascii"),
            b"0.1 0.2 0.3 1.5 9 9 2.5 4278190080 3.5\r\n0 0 0 -1 0 0 -2 0 -3\n",
        );
        let cloud = parse_ok(&bytes);
        assert_points(&cloud, &[[1.5, 2.5, 3.5], [-1.0, -2.0, -3.0]]);
    }

    #[test]
    fn old_versions_without_viewpoint_and_count_are_read() {
        let bytes = b"VERSION .5\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nHEIGHT 1\n\
                      POINTS 1\nDATA ascii\n1 2 3";
        assert_points(&parse_ok(bytes), &[[1.0, 2.0, 3.0]]);
    }

    #[test]
    fn binary_with_rgb_between_y_and_z() {
        let columns = ["x y rgb z", "4 4 4 4", "F F U F", "1 1 1 1"];
        let points = [
            [1.0, 2.0, 3.0],
            [f32::NAN, f32::NAN, f32::NAN],
            [4.0, 5.0, 6.0],
            [-1.0, 0.0, 1e6],
        ];
        let mut data = Vec::new();
        for (index, [x, y, z]) in points.iter().enumerate() {
            data.extend_from_slice(&f32_bytes(&[*x, *y]));
            data.extend_from_slice(&(0xff00_0000u32 + index as u32).to_le_bytes());
            data.extend_from_slice(&f32_bytes(&[*z]));
        }
        // Trailing bytes after the records are not part of the cloud.
        data.extend_from_slice(b"\n\0garbage");
        let cloud = parse_ok(&with_data(header(columns, 2, 2, "binary"), &data));
        assert_eq!((cloud.width, cloud.height), (2, 2));
        assert_points(&cloud, &points);
    }

    #[test]
    fn binary_double_coordinates_become_f32() {
        let columns = ["x y z", "8 8 8", "F F F", "1 1 1"];
        let data: Vec<u8> = [0.25f64, -1.5, 1e10]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let cloud = parse_ok(&with_data(header(columns, 1, 1, "binary"), &data));
        assert_points(&cloud, &[[0.25, -1.5, 1e10]]);
    }

    #[test]
    fn binary_compressed_fields_one_after_the_other() {
        let columns = ["x y z rgb", "4 4 4 4", "F F F F", "1 1 1 1"];
        let xs = [1.0, f32::NAN, 3.0];
        let ys = [4.0, f32::NAN, 6.0];
        let zs = [7.0, f32::NAN, 9.0];
        let rgb = [0.5f32; 3];
        let uncompressed = [xs, ys, zs, rgb].concat();
        let section = compressed_section(
            &lzf_literal_only(&f32_bytes(&uncompressed)),
            uncompressed.len() * 4,
        );
        let cloud = parse_ok(&with_data(
            header(columns, 3, 1, "binary_compressed"),
            &section,
        ));
        assert_points(&cloud, &[[1.0, 4.0, 7.0], [f32::NAN; 3], [3.0, 6.0, 9.0]]);
    }

    #[test]
    fn binary_compressed_with_back_references() {
        // Four points all at (2, 2, 2): one literal float, then one long back-reference that
        // repeats it for the remaining 11 floats (44 bytes, distance 4).
        let mut stream = vec![3];
        stream.extend_from_slice(&2.0f32.to_le_bytes());
        let length = 44;
        let distance: usize = 4;
        stream.push(0xe0 | ((distance - 1) >> 8) as u8);
        stream.push((length - 9) as u8);
        stream.push(((distance - 1) & 0xff) as u8);
        let section = compressed_section(&stream, 48);
        let cloud = parse_ok(&with_data(header(XYZ, 2, 2, "binary_compressed"), &section));
        assert_points(&cloud, &[[2.0; 3]; 4]);
    }

    #[test]
    fn lzf_short_and_long_back_references() {
        // "ab", then 6 bytes from 2 back (overlapping), then 19 bytes from 1 back.
        let stream = [1, b'a', b'b', 0x80, 0x01, 0xe0, 10, 0x00];
        let decompressed = lzf_decompress(&stream, 27).map_err(|e| e.problem);
        let mut expected = b"abababab".to_vec();
        expected.extend_from_slice(&[b'b'; 19]);
        assert_eq!(decompressed, Ok(expected));
    }

    #[test]
    fn lzf_errors_name_the_offset() {
        let cases: [(&[u8], usize, &str, usize); 5] = [
            (&[4, b'a', b'b'], 5, "literal run of 5 bytes", 0),
            (&[0, b'a', 0x20, 0x01], 3, "2 bytes back", 2),
            (&[0, b'a', 0xe0], 20, "ends inside a back-reference", 2),
            (&[0, b'a', 0x20, 0x00], 2, "more than the 2 bytes", 2),
            (&[1, b'a', b'b'], 3, "decompresses to 2 bytes", 3),
        ];
        for (stream, expected_len, problem, offset) in cases {
            match lzf_decompress(stream, expected_len) {
                Ok(data) => panic!("{stream:?} decompressed to {data:?}"),
                Err(e) => {
                    assert_contains(&e.problem, &[problem]);
                    assert_eq!(e.stream_offset, offset, "{}", e.problem);
                }
            }
        }
    }

    #[test]
    fn truncated_compressed_data_is_an_error() {
        let uncompressed = f32_bytes(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let stream = lzf_literal_only(&uncompressed);
        let head = header(XYZ, 2, 1, "binary_compressed");
        // The stream cut short, with the compressed size either left as is or shrunk to match.
        for cut in 0..stream.len() {
            let claimed = compressed_section(&stream, uncompressed.len());
            let bytes = with_data(head.clone(), &claimed[..8 + cut]);
            assert_contains(
                &parse_err(&bytes),
                &[&format!(
                    "expected {} bytes of compressed data, found {cut}",
                    stream.len()
                )],
            );
            let shrunk = compressed_section(&stream[..cut], uncompressed.len());
            let bytes = with_data(head.clone(), &shrunk);
            assert_contains(&parse_err(&bytes), &["corrupt compressed data"]);
        }
        assert_contains(
            &parse_err(&with_data(head.clone(), &[1, 0, 0])),
            &["expected 8 bytes", "found 3"],
        );
        let wrong_size = compressed_section(&stream, uncompressed.len() + 4);
        assert_contains(
            &parse_err(&with_data(head, &wrong_size)),
            &["uncompressed size is 28 bytes", "need 24"],
        );
    }

    #[test]
    fn header_errors_name_the_problem_and_line() {
        let valid = header_text(XYZ, 1, 1, "ascii") + "1 2 3\n";
        let cases: [(&str, &str, &[&str]); 17] = [
            ("WIDTH 1\n", "", &["no WIDTH line"]),
            (
                "HEIGHT 1\n",
                "HEIGHT 1\nHEIGHT 1\n",
                &["line 9", "duplicate HEIGHT", "line 8"],
            ),
            (
                "VIEWPOINT",
                "ORIGIN 0\nVIEWPOINT",
                &["line 9", "unknown header key 'ORIGIN'"],
            ),
            (
                "WIDTH 1\nHEIGHT 1\n",
                "HEIGHT 1\nWIDTH 1\n",
                &["line 8", "WIDTH must come before HEIGHT"],
            ),
            (
                "WIDTH 1\n",
                "WIDTH one\n",
                &["line 7", "WIDTH", "'one' is not a non-negative integer"],
            ),
            ("SIZE 4 4 4", "SIZE 4 4 x", &["line 4", "'x'"]),
            (
                "SIZE 4 4 4",
                "SIZE 4 4",
                &["line 4", "2 values for 3 fields"],
            ),
            ("COUNT 1 1 1", "COUNT 1 0 1", &["line 6", "positive"]),
            (
                "VIEWPOINT 0 0 0 1 0 0 0",
                "VIEWPOINT 0 0 0 1 0 0",
                &["line 9", "7 values"],
            ),
            ("VERSION 0.7", "VERSION 0.8", &["unsupported version '0.8'"]),
            ("FIELDS x y z", "FIELDS x y w", &["no 'z' field"]),
            ("FIELDS x y z", "FIELDS x y x", &["'x' more than once"]),
            (
                "TYPE F F F",
                "TYPE F I F",
                &["field 'y' is TYPE I SIZE 4", "floats"],
            ),
            ("SIZE 4 4 4", "SIZE 4 4 2", &["field 'z' is TYPE F SIZE 2"]),
            ("COUNT 1 1 1", "COUNT 1 1 2", &["field 'z' has COUNT 2"]),
            ("POINTS 1", "POINTS 2", &["line 10", "POINTS is 2", "1 × 1"]),
            (
                "DATA ascii",
                "DATA binary_lz4",
                &["line 11", "unsupported data kind 'binary_lz4'"],
            ),
        ];
        for (original, replacement, message) in cases {
            assert!(valid.contains(original), "{original}");
            let bytes = valid.replacen(original, replacement, 1);
            assert_contains(&parse_err(bytes.as_bytes()), message);
        }
        assert_contains(&parse_err(b""), &["empty"]);
        let no_data = valid.replacen("DATA ascii\n1 2 3\n", "", 1);
        assert_contains(&parse_err(no_data.as_bytes()), &["without a DATA line"]);
    }

    #[test]
    fn ascii_data_errors_name_the_line() {
        let head = header(XYZ, 2, 1, "ascii");
        let cases: [(&[u8], &[&str]); 5] = [
            (b"1 2 3\n4 5\n", &["line 13", "2 values", "x y z", "need 3"]),
            (b"1 2 3\n4 5 6 7\n", &["line 13", "4 values"]),
            (
                b"1 2 3\n4 five 6\n",
                &["line 13", "y value 'five' is not a number"],
            ),
            (b"1 2 3\n", &["1 points", "declares 2"]),
            (
                b"1 2 3\n4 5 6\n7 8 9\n",
                &["line 14", "more data than the 2 points"],
            ),
        ];
        for (data, message) in cases {
            assert_contains(&parse_err(&with_data(head.clone(), data)), message);
        }
    }

    #[test]
    fn short_binary_data_says_expected_and_found() {
        let head = header(XYZ, 2, 1, "binary");
        let data = f32_bytes(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        let message = parse_err(&with_data(head.clone(), &data));
        assert_contains(
            &message,
            &[
                &format!("byte {}", head.len()),
                "expected 24 bytes",
                "found 20",
            ],
        );
    }

    #[test]
    fn random_data_after_a_valid_header_never_panics() {
        let mut random = crate::random::SplitMix64(0x9e37_79b9_7f4a_7c15);
        let columns = ["x y rgb z", "4 4 4 8", "F F U F", "1 1 1 1"];
        for encoding in ["ascii", "binary", "binary_compressed"] {
            let head = header(columns, 4, 3, encoding);
            for _ in 0..2000 {
                let len = (random.next() % 300) as usize;
                let mut data = random.bytes(len);
                if encoding == "binary_compressed" && len >= 8 && random.next().is_multiple_of(2) {
                    // Sizes that pass the header checks, so the decompressor sees the noise.
                    data[..4].copy_from_slice(&((len - 8) as u32).to_le_bytes());
                    data[4..8].copy_from_slice(&(12u32 * 20).to_le_bytes());
                }
                if encoding == "ascii" {
                    for byte in &mut data {
                        *byte = b"0123456789 .-e\nnaN"[usize::from(*byte) % 18];
                    }
                }
                // Either outcome is fine; only a panic fails the test.
                let _ = parse_pcd(&with_data(head.clone(), &data), Path::new("random.pcd"));
            }
        }
    }
}
