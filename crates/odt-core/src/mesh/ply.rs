//! Stanford PLY meshes, ascii or binary in either byte order: the x, y, z of the `vertex`
//! element and the index lists of the `face` element; other elements and properties are skipped.

use nalgebra::Point3;

use super::TriangleMesh;
use crate::text_lines::TextLines;

/// Parses a whole PLY file. Errors name the header line, the data line (ascii) or the byte
/// offset (binary), and the element instance being read.
pub(super) fn parse_ply(bytes: &[u8]) -> Result<TriangleMesh, String> {
    let header = parse_header(bytes)?;
    let data = bytes.get(header.data_start..).unwrap_or_default();
    let mut values = match header.format {
        Format::Ascii => Values::ascii(data, header.data_first_line)?,
        Format::BinaryLittleEndian => Values::binary(data, header.data_start, ByteOrder::Little),
        Format::BinaryBigEndian => Values::binary(data, header.data_start, ByteOrder::Big),
    };
    read_elements(&header, &mut values)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Ascii,
    BinaryLittleEndian,
    BinaryBigEndian,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ScalarType {
    Int8,
    Uint8,
    Int16,
    Uint16,
    Int32,
    Uint32,
    Float32,
    Float64,
}

impl ScalarType {
    /// The type a header names, in the original spelling or the sized one.
    fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "char" | "int8" => Self::Int8,
            "uchar" | "uint8" => Self::Uint8,
            "short" | "int16" => Self::Int16,
            "ushort" | "uint16" => Self::Uint16,
            "int" | "int32" => Self::Int32,
            "uint" | "uint32" => Self::Uint32,
            "float" | "float32" => Self::Float32,
            "double" | "float64" => Self::Float64,
            _ => return None,
        })
    }

    fn name(self) -> &'static str {
        match self {
            Self::Int8 => "char",
            Self::Uint8 => "uchar",
            Self::Int16 => "short",
            Self::Uint16 => "ushort",
            Self::Int32 => "int",
            Self::Uint32 => "uint",
            Self::Float32 => "float",
            Self::Float64 => "double",
        }
    }

    fn size(self) -> usize {
        match self {
            Self::Int8 | Self::Uint8 => 1,
            Self::Int16 | Self::Uint16 => 2,
            Self::Int32 | Self::Uint32 | Self::Float32 => 4,
            Self::Float64 => 8,
        }
    }

    /// The values an integer type holds, or None for a float type.
    fn integer_range(self) -> Option<(i64, i64)> {
        match self {
            Self::Int8 => Some((i8::MIN.into(), i8::MAX.into())),
            Self::Uint8 => Some((0, u8::MAX.into())),
            Self::Int16 => Some((i16::MIN.into(), i16::MAX.into())),
            Self::Uint16 => Some((0, u16::MAX.into())),
            Self::Int32 => Some((i32::MIN.into(), i32::MAX.into())),
            Self::Uint32 => Some((0, u32::MAX.into())),
            Self::Float32 | Self::Float64 => None,
        }
    }
}

#[derive(Debug, Clone, Copy)]
enum PropertyKind {
    Scalar(ScalarType),
    List { count: ScalarType, item: ScalarType },
}

#[derive(Debug)]
struct Property {
    name: String,
    kind: PropertyKind,
}

#[derive(Debug)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
    /// The header line that declares it, for errors about its properties.
    line: usize,
}

#[derive(Debug)]
struct Header {
    format: Format,
    elements: Vec<Element>,
    /// Byte offset of the first byte after the end_header line.
    data_start: usize,
    /// Line number (1-based) of the first line after end_header, for ascii data errors.
    data_first_line: usize,
}

const FORMAT_USAGE: &str = "expected 'format <ascii|binary_little_endian|binary_big_endian> 1.0'";

fn parse_header(bytes: &[u8]) -> Result<Header, String> {
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut lines = TextLines::new(bytes);
    loop {
        let (line_number, raw_line) = lines.header_line("an end_header line")?;
        let at = |message: String| format!("line {line_number}: {message}");
        let text = std::str::from_utf8(raw_line)
            .map_err(|_| at("the header is not text".into()))?
            .trim();
        if line_number == 1 {
            if text != "ply" {
                return Err(at(format!("a PLY file starts with 'ply', not '{text}'")));
            }
            continue;
        }
        let tokens: Vec<&str> = text.split_ascii_whitespace().collect();
        let Some((&keyword, arguments)) = tokens.split_first() else {
            continue;
        };
        match keyword {
            "comment" | "obj_info" => {}
            "format" => {
                let &[kind, version] = arguments else {
                    return Err(at(FORMAT_USAGE.into()));
                };
                if format.is_some() {
                    return Err(at("a second format line".into()));
                }
                if version != "1.0" {
                    return Err(at(format!(
                        "unsupported PLY version '{version}' (expected 1.0)"
                    )));
                }
                format = Some(match kind {
                    "ascii" => Format::Ascii,
                    "binary_little_endian" => Format::BinaryLittleEndian,
                    "binary_big_endian" => Format::BinaryBigEndian,
                    _ => return Err(at(format!("unknown format '{kind}'; {FORMAT_USAGE}"))),
                });
            }
            "element" => {
                let &[name, count] = arguments else {
                    return Err(at("expected 'element <name> <count>'".into()));
                };
                let count = count
                    .parse::<usize>()
                    .map_err(|_| at(format!("element '{name}': '{count}' is not a count")))?;
                if let Some(earlier) = elements.iter().find(|e| e.name == name) {
                    return Err(at(format!(
                        "element '{name}' is already declared on line {}",
                        earlier.line
                    )));
                }
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    properties: Vec::new(),
                    line: line_number,
                });
            }
            "property" => {
                let scalar = |name: &str| {
                    ScalarType::from_name(name)
                        .ok_or_else(|| at(format!("unknown property type '{name}'")))
                };
                let (name, kind) = match *arguments {
                    ["list", count, item, name] => {
                        let count = scalar(count)?;
                        if count.integer_range().is_none() {
                            return Err(at(format!(
                                "list '{name}' has a count of type {}, which is not an integer type",
                                count.name()
                            )));
                        }
                        let item = scalar(item)?;
                        (name, PropertyKind::List { count, item })
                    }
                    [scalar_type, name] => (name, PropertyKind::Scalar(scalar(scalar_type)?)),
                    _ => {
                        return Err(at(
                            "expected 'property <type> <name>' or 'property list <count type> <item type> <name>'"
                                .into(),
                        ))
                    }
                };
                let element = elements
                    .last_mut()
                    .ok_or_else(|| at(format!("property '{name}' before any element")))?;
                element.properties.push(Property {
                    name: name.to_string(),
                    kind,
                });
            }
            "end_header" => break,
            other => return Err(at(format!("unknown header keyword '{other}'"))),
        }
    }
    Ok(Header {
        format: format.ok_or("the header has no format line")?,
        elements,
        data_start: lines.offset(),
        data_first_line: lines.number() + 1,
    })
}

/// Where in the `vertex` element the coordinates are.
struct VertexLayout {
    element_index: usize,
    count: usize,
    /// Property indices of x, y and z.
    axes: [usize; 3],
}

/// Where in the `face` element the vertex index lists are.
struct FaceLayout {
    element_index: usize,
    indices_property: usize,
}

fn vertex_layout(elements: &[Element]) -> Result<VertexLayout, String> {
    let (element_index, element) = elements
        .iter()
        .enumerate()
        .find(|(_, e)| e.name == "vertex")
        .ok_or("the header declares no 'vertex' element")?;
    let mut axes = [0; 3];
    for (axis, name) in axes.iter_mut().zip(["x", "y", "z"]) {
        let property_index = element
            .properties
            .iter()
            .position(|p| p.name == name)
            .ok_or_else(|| {
                format!(
                    "line {}: the vertex element has no '{name}' property",
                    element.line
                )
            })?;
        if let PropertyKind::List { .. } = element.properties[property_index].kind {
            return Err(format!(
                "line {}: vertex property '{name}' is a list, not a number",
                element.line
            ));
        }
        *axis = property_index;
    }
    Ok(VertexLayout {
        element_index,
        count: element.count,
        axes,
    })
}

/// The face element's index lists, or None for a file without faces (a point cloud).
fn face_layout(elements: &[Element]) -> Result<Option<FaceLayout>, String> {
    let Some((element_index, element)) =
        elements.iter().enumerate().find(|(_, e)| e.name == "face")
    else {
        return Ok(None);
    };
    let indices_property = element
        .properties
        .iter()
        .position(|p| p.name == "vertex_indices" || p.name == "vertex_index")
        .ok_or_else(|| {
            format!(
                "line {}: the face element has no 'vertex_indices' (or 'vertex_index') list",
                element.line
            )
        })?;
    match element.properties[indices_property].kind {
        PropertyKind::List { item, .. } if item.integer_range().is_some() => {}
        PropertyKind::List { item, .. } => {
            return Err(format!(
                "line {}: face indices are of type {}, not an integer type",
                element.line,
                item.name()
            ))
        }
        PropertyKind::Scalar(_) => {
            return Err(format!(
                "line {}: face '{}' is a single number, not a list",
                element.line, element.properties[indices_property].name
            ))
        }
    }
    Ok(Some(FaceLayout {
        element_index,
        indices_property,
    }))
}

fn read_elements(header: &Header, values: &mut Values) -> Result<TriangleMesh, String> {
    let vertex = vertex_layout(&header.elements)?;
    let face = face_layout(&header.elements)?;
    // Counts come from the file: never reserve more than its data could hold.
    let mut vertices = Vec::with_capacity(vertex.count.min(values.capacity_hint()));
    let mut triangles = Vec::new();
    let mut polygon: Vec<u32> = Vec::new();
    for (element_index, element) in header.elements.iter().enumerate() {
        let is_vertex = element_index == vertex.element_index;
        let indices_property = face
            .as_ref()
            .filter(|f| f.element_index == element_index)
            .map(|f| f.indices_property);
        if element.properties.is_empty() {
            // Instances without properties hold no data: nothing to read, whatever the count.
            continue;
        }
        for instance in 0..element.count {
            let context = |message: String| format!("{} {instance}: {message}", element.name);
            let mut xyz = [0.0f64; 3];
            polygon.clear();
            for (property_index, property) in element.properties.iter().enumerate() {
                match property.kind {
                    PropertyKind::Scalar(scalar) => {
                        let value = values.read(scalar).map_err(context)?;
                        if is_vertex {
                            if let Some(axis) =
                                vertex.axes.iter().position(|&p| p == property_index)
                            {
                                xyz[axis] = value;
                            }
                        }
                    }
                    PropertyKind::List { count, item } => {
                        let length = values.read(count).map_err(context)?;
                        if length < 0.0 {
                            return Err(context(format!(
                                "list '{}' has a negative length {length}",
                                property.name
                            )));
                        }
                        let is_indices = indices_property == Some(property_index);
                        // The length is an integer of at most 32 bits, so the cast is exact.
                        for _ in 0..length as u64 {
                            let value = values.read(item).map_err(context)?;
                            if is_indices {
                                polygon.push(vertex_index(value, vertex.count).map_err(context)?);
                            }
                        }
                    }
                }
            }
            if is_vertex {
                vertices.push(Point3::from(xyz));
            }
            // A polygon becomes a fan around its first corner; fewer than 3 corners make none.
            if let [first, rest @ ..] = polygon.as_slice() {
                for pair in rest.windows(2) {
                    triangles.push([*first, pair[0], pair[1]]);
                }
            }
        }
    }
    Ok(TriangleMesh {
        vertices,
        triangles,
    })
}

/// A face's vertex index, checked against the number of vertices the header declares.
fn vertex_index(value: f64, vertex_count: usize) -> Result<u32, String> {
    // `value` is from an integer type, so the comparisons and the cast are exact.
    if value < 0.0 || value >= vertex_count as f64 {
        return Err(format!(
            "vertex index {value} is out of range: the file has {vertex_count} vertices"
        ));
    }
    Ok(value as u32)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ByteOrder {
    Little,
    Big,
}

/// The data section as a sequence of typed values, whatever the encoding.
enum Values<'a> {
    Ascii {
        /// Each whitespace-separated token with its line number.
        tokens: Vec<(usize, &'a str)>,
        next: usize,
        last_line: usize,
    },
    Binary {
        data: &'a [u8],
        position: usize,
        /// Where `data` starts in the file, for byte offsets in errors.
        file_offset: usize,
        order: ByteOrder,
    },
}

impl<'a> Values<'a> {
    fn ascii(data: &'a [u8], first_line: usize) -> Result<Self, String> {
        let text = std::str::from_utf8(data).map_err(|e| {
            let line = first_line
                + data[..e.valid_up_to()]
                    .iter()
                    .filter(|&&b| b == b'\n')
                    .count();
            format!("line {line}: ascii data is not text")
        })?;
        let mut last_line = first_line;
        let mut tokens = Vec::new();
        for (offset, line) in text.lines().enumerate() {
            last_line = first_line + offset;
            tokens.extend(
                line.split_ascii_whitespace()
                    .map(|token| (last_line, token)),
            );
        }
        Ok(Values::Ascii {
            tokens,
            next: 0,
            last_line,
        })
    }

    fn binary(data: &'a [u8], file_offset: usize, order: ByteOrder) -> Self {
        Values::Binary {
            data,
            position: 0,
            file_offset,
            order,
        }
    }

    /// The most values the data can hold (tokens, or bytes), for bounding allocations.
    fn capacity_hint(&self) -> usize {
        match self {
            Values::Ascii { tokens, .. } => tokens.len(),
            Values::Binary { data, .. } => data.len(),
        }
    }

    /// The next value, as f64 (which holds every PLY type exactly, except float64 itself).
    fn read(&mut self, scalar: ScalarType) -> Result<f64, String> {
        match self {
            Values::Ascii {
                tokens,
                next,
                last_line,
            } => {
                let &(line, token) = tokens
                    .get(*next)
                    .ok_or_else(|| format!("truncated data: the file ends at line {last_line}"))?;
                *next += 1;
                parse_token(token, scalar).ok_or_else(|| {
                    format!("line {line}: '{token}' is not a valid {}", scalar.name())
                })
            }
            Values::Binary {
                data,
                position,
                file_offset,
                order,
            } => {
                let size = scalar.size();
                let raw = data.get(*position..*position + size).ok_or_else(|| {
                    format!(
                        "truncated data: {size} bytes needed at byte {}, but the file ends at byte {}",
                        *file_offset + *position,
                        *file_offset + data.len()
                    )
                })?;
                *position += size;
                Ok(decode(raw, scalar, *order))
            }
        }
    }
}

fn parse_token(token: &str, scalar: ScalarType) -> Option<f64> {
    match scalar.integer_range() {
        Some((min, max)) => {
            let value = token.parse::<i64>().ok()?;
            // Every PLY integer fits in f64 exactly.
            (min..=max).contains(&value).then_some(value as f64)
        }
        // Parsed at the declared precision, as a binary file would store it.
        None if scalar == ScalarType::Float32 => token.parse::<f32>().ok().map(f64::from),
        None => token.parse::<f64>().ok(),
    }
}

/// The value of `raw`, which holds exactly `scalar.size()` bytes.
fn decode(raw: &[u8], scalar: ScalarType, order: ByteOrder) -> f64 {
    let mut little = [0u8; 8];
    for (target, source) in little.iter_mut().zip(raw) {
        *target = *source;
    }
    if order == ByteOrder::Big {
        little[..raw.len()].reverse();
    }
    let [b0, b1, b2, b3, b4, b5, b6, b7] = little;
    match scalar {
        ScalarType::Int8 => f64::from(i8::from_le_bytes([b0])),
        ScalarType::Uint8 => f64::from(b0),
        ScalarType::Int16 => f64::from(i16::from_le_bytes([b0, b1])),
        ScalarType::Uint16 => f64::from(u16::from_le_bytes([b0, b1])),
        ScalarType::Int32 => f64::from(i32::from_le_bytes([b0, b1, b2, b3])),
        ScalarType::Uint32 => f64::from(u32::from_le_bytes([b0, b1, b2, b3])),
        ScalarType::Float32 => f64::from(f32::from_le_bytes([b0, b1, b2, b3])),
        ScalarType::Float64 => f64::from_le_bytes([b0, b1, b2, b3, b4, b5, b6, b7]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_ok(bytes: &[u8]) -> TriangleMesh {
        match parse_ply(bytes) {
            Ok(mesh) => mesh,
            Err(e) => panic!("{e}"),
        }
    }

    fn assert_error(bytes: &[u8], parts: &[&str]) {
        match parse_ply(bytes) {
            Ok(mesh) => panic!("expected an error, got {mesh:?}"),
            Err(message) => {
                for part in parts {
                    assert!(
                        message.contains(part),
                        "'{message}' does not contain '{part}'"
                    );
                }
            }
        }
    }

    fn points(coordinates: &[[f64; 3]]) -> Vec<Point3<f64>> {
        coordinates.iter().map(|&c| Point3::from(c)).collect()
    }

    const SQUARE: [[f64; 3]; 4] = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ];

    const XYZ_FLOAT: &str = "property float x\nproperty float y\nproperty float z\n";

    fn ascii_square(vertex_count: usize, faces: &str) -> Vec<u8> {
        let face_count = faces.lines().count();
        format!(
            "ply\nformat ascii 1.0\nelement vertex {vertex_count}\n{XYZ_FLOAT}\
             element face {face_count}\nproperty list uchar int vertex_indices\nend_header\n\
             0 0 0\n1 0 0\n1 1 0\n0 1 0\n{faces}"
        )
        .into_bytes()
    }

    #[test]
    fn ascii_quad_and_pentagon_are_fans() {
        let ply = b"ply\r\nformat ascii 1.0\r\ncomment made by hand\r\nobj_info none\r\n\
            element vertex 5\r\nproperty float x\r\nproperty float y\r\nproperty float z\r\n\
            element face 3\r\nproperty list uchar uint vertex_index\r\nend_header\r\n\
            0 0 0\r\n1 0 0\r\n1 1 0\r\n0 1 0\r\n0.5 2 0\r\n\
            4 0 1 2 3\r\n5 0 1 2 4 3\r\n3 2 2 2\r\n";
        let mesh = parse_ok(ply);
        assert_eq!(
            mesh.vertices,
            points(&[SQUARE[0], SQUARE[1], SQUARE[2], SQUARE[3], [0.5, 2.0, 0.0]])
        );
        assert_eq!(
            mesh.triangles,
            [
                [0, 1, 2],
                [0, 2, 3],
                [0, 1, 2],
                [0, 2, 4],
                [0, 4, 3],
                [2, 2, 2]
            ]
        );
    }

    #[test]
    fn ascii_extra_properties_and_elements_are_skipped() {
        let ply = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float nx\nproperty float x\n\
            property uchar red\nproperty list uchar float uv\nproperty double y\nproperty float ny\n\
            property int z\nproperty uchar green\nproperty uchar blue\n\
            element edge 1\nproperty int vertex1\nproperty int vertex2\n\
            element face 1\nproperty uchar flags\nproperty list uchar int vertex_indices\n\
            property list uchar float texcoord\nend_header\n\
            0.1 1 255 2 0.5 0.5 2 0.2 3 0 0\n0 4 0 0 5 0 6 0 0\n0 7 0 1 0.25 8 0 9 0 0\n\
            0 1\n\
            7 3 0 1 2 6 0 0 1 0 1 1\n";
        let mesh = parse_ok(ply);
        assert_eq!(
            mesh.vertices,
            points(&[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]])
        );
        assert_eq!(mesh.triangles, [[0, 1, 2]]);
    }

    /// A binary file: the header, then `write` appends the data in `order`.
    fn binary(order: ByteOrder, header_body: &str, write: impl FnOnce(&mut Writer)) -> Vec<u8> {
        let format = match order {
            ByteOrder::Little => "binary_little_endian",
            ByteOrder::Big => "binary_big_endian",
        };
        let mut writer = Writer {
            order,
            bytes: format!("ply\nformat {format} 1.0\n{header_body}end_header\n").into_bytes(),
        };
        write(&mut writer);
        writer.bytes
    }

    struct Writer {
        order: ByteOrder,
        bytes: Vec<u8>,
    }

    impl Writer {
        fn put<const N: usize>(&mut self, little: [u8; N], big: [u8; N]) {
            self.bytes.extend_from_slice(match self.order {
                ByteOrder::Little => &little,
                ByteOrder::Big => &big,
            });
        }
        fn f32(&mut self, value: f32) {
            self.put(value.to_le_bytes(), value.to_be_bytes());
        }
        fn f64(&mut self, value: f64) {
            self.put(value.to_le_bytes(), value.to_be_bytes());
        }
        fn i32(&mut self, value: i32) {
            self.put(value.to_le_bytes(), value.to_be_bytes());
        }
        fn u32(&mut self, value: u32) {
            self.put(value.to_le_bytes(), value.to_be_bytes());
        }
        fn u16(&mut self, value: u16) {
            self.put(value.to_le_bytes(), value.to_be_bytes());
        }
        fn u8(&mut self, value: u8) {
            self.bytes.push(value);
        }
    }

    #[test]
    fn binary_little_endian_with_normals_and_colours() {
        let header = "element vertex 4\nproperty float x\nproperty float y\nproperty float z\n\
            property float nx\nproperty float ny\nproperty float nz\n\
            property uchar red\nproperty uchar green\nproperty uchar blue\n\
            element face 1\nproperty list uchar int vertex_indices\nproperty int flags\n\
            element material 1\nproperty list ushort uchar name\n";
        let ply = binary(ByteOrder::Little, header, |w| {
            for [x, y, z] in SQUARE {
                w.f32(x as f32);
                w.f32(y as f32);
                w.f32(z as f32);
                for normal in [0.0, 0.0, 1.0] {
                    w.f32(normal);
                }
                for colour in [255, 128, 0] {
                    w.u8(colour);
                }
            }
            w.u8(4);
            for index in [0, 1, 2, 3] {
                w.i32(index);
            }
            w.i32(-7);
            w.u16(3);
            for letter in *b"red" {
                w.u8(letter);
            }
        });
        let mesh = parse_ok(&ply);
        assert_eq!(mesh.vertices, points(&SQUARE));
        assert_eq!(mesh.triangles, [[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn binary_big_endian_doubles_and_uint_indices() {
        let header = "element vertex 3\nproperty double x\nproperty double y\nproperty double z\n\
            property ushort quality\nelement face 2\nproperty list ushort uint vertex_indices\n";
        let coordinates = [[0.1, -2.5, 1e-9], [1e6, 0.0, -0.0], [3.0, 4.0, 5.0]];
        let ply = binary(ByteOrder::Big, header, |w| {
            for corner in coordinates {
                for coordinate in corner {
                    w.f64(coordinate);
                }
                w.u16(0xbeef);
            }
            for face in [[2, 1, 0], [0, 0, 1]] {
                w.u16(3);
                for index in face {
                    w.u32(index);
                }
            }
        });
        let mesh = parse_ok(&ply);
        assert_eq!(mesh.vertices, points(&coordinates));
        assert_eq!(mesh.triangles, [[2, 1, 0], [0, 0, 1]]);
    }

    #[test]
    fn a_file_without_faces_has_vertices_only() {
        let ply =
            format!("ply\nformat ascii 1.0\nelement vertex 1\n{XYZ_FLOAT}end_header\n1 2 3\n");
        let mesh = parse_ok(ply.as_bytes());
        assert_eq!(mesh.vertices, points(&[[1.0, 2.0, 3.0]]));
        assert!(mesh.triangles.is_empty());
    }

    #[test]
    fn header_errors_name_the_line() {
        let valid = String::from_utf8_lossy(&ascii_square(4, "4 0 1 2 3\n")).into_owned();
        let cases: [(&str, &str, &[&str]); 13] = [
            ("ply\n", "PLY\n", &["line 1", "starts with 'ply'"]),
            (
                "ascii 1.0",
                "utf8 1.0",
                &["line 2", "unknown format 'utf8'"],
            ),
            ("ascii 1.0", "ascii 2.0", &["line 2", "version '2.0'"]),
            ("ascii 1.0", "ascii", &["line 2", "expected 'format"]),
            (
                "element vertex 4\n",
                "property float w\nelement vertex 4\n",
                &["line 3", "before any element"],
            ),
            (
                "property float z",
                "property half z",
                &["line 6", "unknown property type 'half'"],
            ),
            (
                "property float z",
                "property list uchar float z",
                &["line 3", "'z' is a list"],
            ),
            (
                "property float z",
                "property float w",
                &["line 3", "no 'z' property"],
            ),
            (
                "element vertex 4",
                "element vertex four",
                &["line 3", "'four' is not a count"],
            ),
            (
                "element vertex 4",
                "element point 4",
                &["no 'vertex' element"],
            ),
            (
                "list uchar int vertex_indices",
                "list uchar float vertex_indices",
                &["line 7", "type float, not an integer"],
            ),
            (
                "list uchar int vertex_indices",
                "list float int vertex_indices",
                &["line 8", "count of type float"],
            ),
            (
                "list uchar int vertex_indices",
                "list uchar int corners",
                &["line 7", "no 'vertex_indices'"],
            ),
        ];
        for (original, replacement, message) in cases {
            assert!(valid.contains(original), "{original}");
            assert_error(valid.replacen(original, replacement, 1).as_bytes(), message);
        }
        assert_error(
            valid.replacen("end_header\n", "end header\n", 1).as_bytes(),
            &["line 9", "unknown header keyword 'end'"],
        );
        assert_error(b"", &["empty"]);
        assert_error(b"ply\nformat ascii 1.0\n", &["without an end_header"]);
        assert_error(
            format!("ply\nelement vertex 0\n{XYZ_FLOAT}end_header\n").as_bytes(),
            &["no format line"],
        );
        assert_error(
            b"ply\nformat ascii 1.0\nformat ascii 1.0\nend_header\n",
            &["line 3", "second format"],
        );
        assert_error(
            format!("ply\nformat ascii 1.0\nelement vertex 0\n{XYZ_FLOAT}element vertex 0\nend_header\n")
                .as_bytes(),
            &["line 7", "already declared on line 3"],
        );
    }

    #[test]
    fn ascii_data_errors_name_the_line() {
        // The header has 9 lines, so the four vertices are lines 10 to 13, faces from 14.
        assert_error(
            &ascii_square(4, "4 0 1 2\n"),
            &["face 0", "truncated", "line 14"],
        );
        assert_error(
            &ascii_square(4, "4 0 1 2 x\n"),
            &["face 0", "line 14", "'x' is not a valid int"],
        );
        assert_error(
            &ascii_square(4, "3 0 1 2\n300 0 1 2\n"),
            &["line 15", "'300' is not a valid uchar"],
        );
        assert_error(
            &ascii_square(4, "3 0 1 4\n"),
            &["face 0", "vertex index 4 is out of range", "4 vertices"],
        );
        assert_error(
            &ascii_square(4, "3 0 -1 2\n"),
            &["face 0", "vertex index -1 is out of range"],
        );
        // Ascii values are a stream: a missing vertex line is found where the data runs out.
        assert_error(
            &ascii_square(5, "3 0 1 2\n"),
            &["face 0", "truncated", "line 14"],
        );
        let negative_length = String::from_utf8_lossy(&ascii_square(4, "-1 0 1 2\n")).replacen(
            "list uchar",
            "list char",
            1,
        );
        assert_error(
            negative_length.as_bytes(),
            &["face 0", "negative length -1"],
        );
    }

    #[test]
    fn truncated_binary_data_is_an_error_at_every_cut() {
        let header = format!(
            "element vertex 3\n{XYZ_FLOAT}element face 1\nproperty list uchar int vertex_indices\n"
        );
        for order in [ByteOrder::Little, ByteOrder::Big] {
            let ply = binary(order, &header, |w| {
                for value in [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
                    w.f32(value);
                }
                w.u8(3);
                for index in [0, 1, 2] {
                    w.i32(index);
                }
            });
            assert_eq!(parse_ok(&ply).triangles, [[0, 1, 2]]);
            let data_start = ply.len() - 36 - 13;
            for cut in data_start..ply.len() {
                assert_error(
                    &ply[..cut],
                    &["truncated data", &format!("the file ends at byte {cut}")],
                );
            }
        }
    }

    #[test]
    fn random_data_after_a_valid_header_never_panics() {
        let mut random = crate::random::SplitMix64(0x2545_f491_4f6c_dd1d);
        let body = format!(
            "element vertex 4\n{XYZ_FLOAT}property uchar red\nelement face 3\n\
             property list char short vertex_indices\nelement extra 2\nproperty list uint uchar blob\n"
        );
        for format in ["ascii", "binary_little_endian", "binary_big_endian"] {
            let header = format!("ply\nformat {format} 1.0\n{body}end_header\n");
            for _ in 0..2000 {
                let len = (random.next() % 200) as usize;
                let mut bytes = header.clone().into_bytes();
                for _ in 0..len {
                    let byte = random.next() as u8;
                    bytes.push(if format == "ascii" {
                        b"0123456789 -.e\n"[usize::from(byte) % 15]
                    } else {
                        byte
                    });
                }
                // Either outcome is fine; only a panic fails the test.
                let _ = parse_ply(&bytes);
            }
        }
    }
}

#[cfg(test)]
mod empty_element_tests {
    #[test]
    fn an_element_without_properties_and_a_huge_count_is_not_read_forever() {
        let ply = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
property float z\nelement face 1\nproperty list uchar int vertex_indices\n\
element junk 18446744073709551615\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
        let mesh = super::parse_ply(ply).unwrap();
        assert_eq!(mesh.triangles.len(), 1);
    }
}
