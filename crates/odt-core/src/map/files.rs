//! OctoMap's files: `.bt` (binary: each node's children as 2-bit codes, occupied/free only, the
//! tree made maximum-likelihood and pruned first) and `.ot` (full: each node's float log-odds and
//! a child mask), both after a short text header.

use std::path::Path;

use super::key::TREE_DEPTH;
use super::octree::{Child, Octree};
use super::{MapError, OccupancyMap, OccupancyParams};
use crate::text_lines::TextLines;

const BT_FIRST_LINE: &str = "# Octomap OcTree binary file";
const OT_FIRST_LINE: &str = "# Octomap OcTree file";
const TREE_TYPE: &str = "OcTree";

/// The two formats, chosen by file extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MapFormat {
    /// OctoMap's `.bt`: occupied or free per node, no log-odds.
    Binary,
    /// OctoMap's `.ot`: every node's log-odds.
    Full,
}

impl MapFormat {
    /// The format of a file by its extension, `.bt` or `.ot` in any case; another is an error.
    pub fn from_path(path: &Path) -> Result<Self, MapError> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("bt") => Ok(Self::Binary),
            Some("ot") => Ok(Self::Full),
            _ => Err(MapError::File {
                path: path.to_path_buf(),
                message: "unknown map format: the extension must be .bt (OctoMap binary) or .ot \
                          (OctoMap full, with log-odds)"
                    .into(),
            }),
        }
    }
}

impl OccupancyMap {
    /// Reads a `.bt` or `.ot` file; the occupancy parameters are not in the files and come from
    /// `params` (a `.bt` file's leaves take its clamping values, as in OctoMap).
    pub fn read_file(path: &Path, params: OccupancyParams) -> Result<Self, MapError> {
        let format = MapFormat::from_path(path)?;
        let bytes = std::fs::read(path).map_err(|e| MapError::File {
            path: path.to_path_buf(),
            message: format!("cannot read: {e}"),
        })?;
        Self::from_bytes(&bytes, format, params).map_err(|message| MapError::File {
            path: path.to_path_buf(),
            message,
        })
    }

    /// Writes the map as `.bt` or `.ot` by the file's extension.
    /// The file appears whole or not at all (`whole_file`): a reader never sees half a map.
    pub fn write_file(&self, path: &Path) -> Result<(), MapError> {
        let bytes = self.to_bytes(MapFormat::from_path(path)?);
        let error = |e: std::io::Error| MapError::File {
            path: path.to_path_buf(),
            message: format!("cannot write: {e}"),
        };
        crate::whole_file::write(path, &bytes).map_err(error)
    }

    /// The map as the contents of a file of `format`, header included.
    pub fn to_bytes(&self, format: MapFormat) -> Vec<u8> {
        let mut data = Vec::new();
        let size = match format {
            MapFormat::Binary => self.write_binary_data(&mut data),
            MapFormat::Full => write_full_data(&self.tree, &mut data),
        };
        let first = match format {
            MapFormat::Binary => BT_FIRST_LINE,
            MapFormat::Full => OT_FIRST_LINE,
        };
        let mut out = format!(
            "{first}\n# (feel free to add / change comments, but leave the first line as it is!)\n\
             #\nid {TREE_TYPE}\nsize {size}\nres {}\ndata\n",
            ostream_double(self.resolution())
        )
        .into_bytes();
        out.extend_from_slice(&data);
        out
    }

    /// Parses a file's bytes; the error says what is wrong and where.
    pub fn from_bytes(
        bytes: &[u8],
        format: MapFormat,
        params: OccupancyParams,
    ) -> Result<Self, String> {
        let (first, other) = match format {
            MapFormat::Binary => (BT_FIRST_LINE, OT_FIRST_LINE),
            MapFormat::Full => (OT_FIRST_LINE, BT_FIRST_LINE),
        };
        if !bytes.starts_with(first.as_bytes()) {
            let hint = if bytes.starts_with(other.as_bytes()) {
                format!(" (it starts with \"{other}\": the extension does not match the content)")
            } else {
                String::new()
            };
            return Err(format!(
                "not an OctoMap file: the first line must start with \"{first}\"{hint}"
            ));
        }
        let header = read_header(bytes)?;
        if header.id != TREE_TYPE {
            return Err(format!(
                "tree type '{}' is not supported: ODT reads OctoMap's occupancy tree '{TREE_TYPE}'",
                header.id
            ));
        }
        let mut map = OccupancyMap::new(header.resolution, params).map_err(|e| e.to_string())?;
        let mut reader = Reader {
            bytes,
            at: header.data_offset,
            nodes: 0,
        };
        if header.size > 0 {
            map.tree = match format {
                MapFormat::Binary => read_binary_tree(&mut reader, &map)?,
                MapFormat::Full => read_full_tree(&mut reader)?,
            };
        }
        if reader.nodes != header.size {
            return Err(format!(
                "the header says {} nodes but the data holds {}",
                header.size, reader.nodes
            ));
        }
        if reader.at != bytes.len() {
            return Err(format!(
                "{} unexpected bytes after the tree's data (at byte {})",
                bytes.len() - reader.at,
                reader.at
            ));
        }
        Ok(map)
    }

    /// The tree as OctoMap's `writeBinary` writes it: converted to maximum likelihood, then
    /// pruned level by level from the deepest up, stopping at the first level where nothing
    /// prunes, the root never pruned (this map itself is not changed). Returns the nodes written.
    fn write_binary_data(&self, out: &mut Vec<u8>) -> usize {
        let class_of_leaf = |v: f32| {
            if self.model.is_occupied(v) {
                BinaryClass::Occupied
            } else {
                BinaryClass::Free
            }
        };
        let root = match self.tree.root() {
            Child::Absent => return 0,
            Child::Leaf(_) => {
                out.extend_from_slice(&[0, 0]);
                return 1;
            }
            Child::Inner(slot) => slot,
        };
        // Inner nodes by depth, and what pruning made of them.
        let mut by_depth: Vec<Vec<u32>> = vec![Vec::new(); usize::from(TREE_DEPTH)];
        let mut stack = vec![(root, 0usize)];
        while let Some((slot, depth)) = stack.pop() {
            by_depth[depth].push(slot);
            for child in self.tree.children(slot).1 {
                if let Child::Inner(c) = child {
                    stack.push((c, depth + 1));
                }
            }
        }
        let mut collapsed: std::collections::HashMap<u32, BinaryClass> = Default::default();
        for depth in (1..usize::from(TREE_DEPTH)).rev() {
            let mut pruned = 0;
            for &slot in &by_depth[depth] {
                let children = self.tree.children(slot).1;
                let classes: Vec<Option<BinaryClass>> = children
                    .iter()
                    .map(|c| match *c {
                        Child::Absent => None,
                        Child::Leaf(v) => Some(class_of_leaf(v)),
                        Child::Inner(s) => collapsed.get(&s).copied(),
                    })
                    .collect();
                if let Some(first) = classes[0] {
                    if classes.iter().all(|c| *c == Some(first)) {
                        collapsed.insert(slot, first);
                        pruned += 1;
                    }
                }
            }
            if pruned == 0 {
                break;
            }
        }
        let kind = |child: &Child| match *child {
            Child::Absent => BinaryClass::Absent,
            Child::Leaf(v) => class_of_leaf(v),
            Child::Inner(s) => collapsed.get(&s).copied().unwrap_or(BinaryClass::Inner(s)),
        };
        let mut written = 1;
        let mut pending = vec![root];
        // Depth first, children in order: a stack of the inner children still to write.
        while let Some(slot) = pending.pop() {
            let kinds: Vec<BinaryClass> = self.tree.children(slot).1.iter().map(kind).collect();
            let mut codes = [0u8; 2];
            for (i, k) in kinds.iter().enumerate() {
                let code: u8 = match k {
                    BinaryClass::Absent => 0b00,
                    BinaryClass::Free => 0b01,
                    BinaryClass::Occupied => 0b10,
                    BinaryClass::Inner(_) => 0b11,
                };
                codes[i / 4] |= code << (2 * (i % 4));
            }
            out.extend_from_slice(&codes);
            written += kinds.iter().filter(|k| **k != BinaryClass::Absent).count();
            for k in kinds.iter().rev() {
                if let BinaryClass::Inner(child) = k {
                    pending.push(*child);
                }
            }
        }
        written
    }
}

/// A node's fate in a `.bt` file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum BinaryClass {
    Absent,
    Free,
    Occupied,
    Inner(u32),
}

fn write_full_data(tree: &Octree, out: &mut Vec<u8>) -> usize {
    fn node(tree: &Octree, value: f32, children: Option<[Child; 8]>, out: &mut Vec<u8>) -> usize {
        out.extend_from_slice(&value.to_le_bytes());
        let Some(children) = children else {
            out.push(0);
            return 1;
        };
        let mask =
            children.iter().enumerate().fold(
                0u8,
                |m, (i, c)| if *c == Child::Absent { m } else { m | 1 << i },
            );
        out.push(mask);
        let mut written = 1;
        for child in children {
            written += match child {
                Child::Absent => 0,
                Child::Leaf(v) => node(tree, v, None, out),
                Child::Inner(slot) => {
                    let (v, grandchildren) = tree.children(slot);
                    node(tree, v, Some(grandchildren), out)
                }
            };
        }
        written
    }
    match tree.root() {
        Child::Absent => 0,
        Child::Leaf(v) => node(tree, v, None, out),
        Child::Inner(slot) => {
            let (v, children) = tree.children(slot);
            node(tree, v, Some(children), out)
        }
    }
}

/// A double as a C++ ostream prints it by default (`%g`, 6 significant digits), as OctoMap
/// writes the resolution into its headers.
fn ostream_double(value: f64) -> String {
    if value == 0.0 || !value.is_finite() {
        return format!("{value}");
    }
    let scientific = format!("{value:.5e}");
    let (mantissa, exponent) = scientific.split_once('e').unwrap_or((&scientific, "0"));
    let exponent: i32 = exponent.parse().unwrap_or(0);
    let trim = |s: &str| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s.to_string()
        }
    };
    if !(-4..6).contains(&exponent) {
        let sign = if exponent < 0 { '-' } else { '+' };
        format!("{}e{sign}{:02}", trim(mantissa), exponent.abs())
    } else {
        trim(&format!("{value:.*}", (5 - exponent) as usize))
    }
}

struct Header {
    id: String,
    size: usize,
    resolution: f64,
    data_offset: usize,
}

/// OctoMap's `readHeader`: keyword lines until `data`; `#` lines are comments.
fn read_header(bytes: &[u8]) -> Result<Header, String> {
    let mut id = None;
    let mut size = None;
    let mut resolution = None;
    let mut lines = TextLines::new(bytes);
    loop {
        let Some((line_number, raw)) = lines.next_line() else {
            return Err("the header ends before its 'data' line".into());
        };
        if line_number == 1 {
            continue;
        }
        let line = String::from_utf8_lossy(raw);
        let mut tokens = line.split_whitespace();
        let keyword = tokens.next().unwrap_or("");
        let value = tokens.next();
        let number_error = |what: &str| format!("header line {line_number}: {what}: '{line}'");
        match keyword {
            "" => {}
            k if k.starts_with('#') => {}
            "data" => break,
            "id" => {
                id = Some(
                    value
                        .ok_or_else(|| number_error("id without a value"))?
                        .to_string(),
                )
            }
            "size" => {
                size = Some(
                    value
                        .and_then(|v| v.parse::<usize>().ok())
                        .ok_or_else(|| number_error("size is not a node count"))?,
                )
            }
            "res" => {
                let res = value
                    .and_then(|v| v.parse::<f64>().ok())
                    .filter(|r| r.is_finite() && *r > 0.0)
                    .ok_or_else(|| number_error("res is not a positive resolution"))?;
                resolution = Some(res)
            }
            _ => {} // OctoMap skips unknown keywords too.
        }
    }
    Ok(Header {
        id: id.ok_or("the header has no 'id' line")?,
        size: size.ok_or("the header has no 'size' line")?,
        resolution: resolution.ok_or("the header has no 'res' line")?,
        data_offset: lines.offset(),
    })
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
    nodes: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let slice = self.bytes.get(self.at..self.at + N).ok_or_else(|| {
            format!(
                "truncated: the tree's data ends at byte {}",
                self.bytes.len()
            )
        })?;
        self.at += N;
        let mut out = [0u8; N];
        out.copy_from_slice(slice);
        Ok(out)
    }
}

fn too_deep(at: usize) -> String {
    format!("corrupt tree data at byte {at}: nodes nested deeper than {TREE_DEPTH} levels")
}

fn read_binary_tree(reader: &mut Reader, map: &OccupancyMap) -> Result<Octree, String> {
    /// Reads the children of the inner node at `slot`; as OctoMap's `readBinaryNode`, the node
    /// keeps the value it was given.
    fn node(
        tree: &mut Octree,
        slot: u32,
        depth: u8,
        reader: &mut Reader,
        free: f32,
        occupied: f32,
    ) -> Result<(), String> {
        let at = reader.at;
        let codes = reader.take::<2>()?;
        let value = tree.value(slot);
        let first = tree.set_inner(slot, value);
        let mut inner = Vec::new();
        for i in 0..8u32 {
            let code = (codes[(i / 4) as usize] >> (2 * (i % 4))) & 0b11;
            match code {
                0b00 => {}
                0b01 => tree.set_leaf(first + i, free),
                0b10 => tree.set_leaf(first + i, occupied),
                _ => {
                    if depth + 1 >= TREE_DEPTH {
                        return Err(too_deep(at));
                    }
                    // Preset to occupied, as OctoMap does, then the maximum of its children.
                    tree.set_leaf(first + i, occupied);
                    inner.push(first + i)
                }
            }
            if code != 0 {
                reader.nodes += 1;
            }
        }
        if codes == [0, 0] {
            // A node without children is a leaf of the value it has.
            tree.set_leaf(slot, value);
        }
        for child in inner {
            node(tree, child, depth + 1, reader, free, occupied)?;
            // OctoMap's getMaxChildLogOdds: -FLT_MAX for a node that turned out childless.
            tree.set_to_max_of_children(child);
            if tree.is_leaf(child) {
                tree.set_leaf(child, -f32::MAX);
            }
        }
        Ok(())
    }
    let mut tree = Octree::new();
    let root = tree.root_slot();
    reader.nodes = 1;
    let model = map.model();
    // OctoMap's root keeps the preset occupied value (readBinaryData never recomputes it).
    tree.set_leaf(root, model.clamp_max);
    node(&mut tree, root, 0, reader, model.clamp_min, model.clamp_max)?;
    Ok(tree)
}

fn read_full_tree(reader: &mut Reader) -> Result<Octree, String> {
    fn node(tree: &mut Octree, slot: u32, depth: u8, reader: &mut Reader) -> Result<(), String> {
        let at = reader.at;
        let value = f32::from_le_bytes(reader.take::<4>()?);
        if !value.is_finite() {
            return Err(format!(
                "corrupt tree data at byte {at}: a node's log-odds is {value}"
            ));
        }
        let [mask] = reader.take::<1>()?;
        reader.nodes += 1;
        if mask == 0 {
            tree.set_leaf(slot, value);
            return Ok(());
        }
        if depth >= TREE_DEPTH {
            return Err(too_deep(at));
        }
        let first = tree.set_inner(slot, value);
        for i in 0..8u32 {
            if mask >> i & 1 == 1 {
                node(tree, first + i, depth + 1, reader)?;
            }
        }
        Ok(())
    }
    let mut tree = Octree::new();
    let root = tree.root_slot();
    node(&mut tree, root, 0, reader)?;
    // The file's inner values stand unless one is below a child's: searches rely on a node's
    // value bounding the leaves below it.
    tree.raise_inner_values();
    Ok(tree)
}

#[cfg(test)]
mod tests {
    use super::ostream_double;

    #[test]
    fn resolutions_print_as_a_cpp_stream_prints_them() {
        for (value, text) in [
            (0.05, "0.05"),
            (0.1, "0.1"),
            (1.0, "1"),
            (0.0123456789, "0.0123457"),
            (1e-5, "1e-05"),
            (0.0001, "0.0001"),
            (123456.0, "123456"),
            (1234567.0, "1.23457e+06"),
            (0.25, "0.25"),
        ] {
            assert_eq!(ostream_double(value), text, "{value}");
        }
    }
}
