//! OctoMap's addressing: 16 levels, keys of 16 bits per axis centered on 32768, and the Morton order
//! in which the octree's children follow each other.

use nalgebra::Point3;

/// Levels below the root; a leaf at this depth is one cell of the map's resolution.
pub const TREE_DEPTH: u8 = 16;
/// The key of the cell whose lower corner is at coordinate 0.
const KEY_OFFSET: i64 = 32768;
/// Keys per axis.
const KEY_COUNT: i64 = 65536;

/// A cell at full depth, one 16-bit index per axis (x, y, z), as OctoMap's `OcTreeKey`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Key(pub [u16; 3]);

impl Key {
    /// The cell's position in the octree's child order (x is the lowest bit of each level).
    pub fn morton(self) -> u64 {
        spread_bits(self.0[0]) | spread_bits(self.0[1]) << 1 | spread_bits(self.0[2]) << 2
    }

    /// The three keys in one word, x in the low 16 bits: a step along an axis is one addition.
    /// The keys of the aligned cube of `side` cells per axis from `min`, every `step` cells
    /// (row by row, x fastest).
    pub(crate) fn cube(min: Key, side: u32, step: u32) -> impl Iterator<Item = Key> {
        let count = side.div_ceil(step);
        let at = move |axis: usize, k: u32| (u32::from(min.0[axis]) + k * step) as u16;
        (0..count).flat_map(move |z| {
            (0..count)
                .flat_map(move |y| (0..count).map(move |x| Key([at(0, x), at(1, y), at(2, z)])))
        })
    }

    pub(crate) fn packed(self) -> u64 {
        u64::from(self.0[0]) | u64::from(self.0[1]) << 16 | u64::from(self.0[2]) << 32
    }

    /// The key whose [`Self::morton`] code is `code`; bits from the 48th up are ignored.
    pub fn from_morton(code: u64) -> Self {
        Key([
            compact_bits(code),
            compact_bits(code >> 1),
            compact_bits(code >> 2),
        ])
    }
}

/// Moves bit i of `value` to bit 3i (magic-number interleave).
pub(crate) fn spread_bits(value: u16) -> u64 {
    let mut x = u64::from(value);
    x = (x | x << 32) & 0x001f_0000_0000_ffff;
    x = (x | x << 16) & 0x001f_0000_ff00_00ff;
    x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
    x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
    x = (x | x << 2) & 0x1249_2492_4924_9249;
    x
}

/// The inverse of `spread_bits`: bit 3i of `code` to bit i.
pub(crate) fn compact_bits(code: u64) -> u16 {
    let mut x = code & 0x1249_2492_4924_9249;
    x = (x | x >> 2) & 0x10c3_0c30_c30c_30c3;
    x = (x | x >> 4) & 0x100f_00f0_0f00_f00f;
    x = (x | x >> 8) & 0x001f_0000_ff00_00ff;
    x = (x | x >> 16) & 0x001f_0000_0000_ffff;
    x = (x | x >> 32) & 0x1f_ffff;
    x as u16
}

/// The map's grid: resolution and the coordinate/key conversions, with OctoMap's arithmetic
/// (points are float32; the scale factor 1/resolution is applied in double).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    resolution: f64,
    resolution_factor: f64,
}

impl Grid {
    /// `resolution` must be finite and positive (checked by the map's constructor).
    pub(crate) fn new(resolution: f64) -> Self {
        Self {
            resolution,
            resolution_factor: 1.0 / resolution,
        }
    }

    /// Edge of a full-depth cell, m.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// The key of one coordinate, or `None` outside the tree (OctoMap's `coordToKeyChecked`).
    /// Non-finite coordinates have no key.
    #[inline]
    pub fn axis_key(&self, coordinate: f64) -> Option<u16> {
        let scaled = self.resolution_factor * coordinate;
        // Out of the tree (or NaN) long before integer conversion could be inexact.
        if !(scaled > -1e15 && scaled < 1e15) {
            return None;
        }
        // floor() without a call into libm (x86-64's baseline has no rounding instruction):
        // truncation, one lower for negative non-integers. Exact for |scaled| < 2^52.
        let truncated = scaled as i64;
        let floor = truncated - i64::from((truncated as f64) > scaled);
        let key = floor + KEY_OFFSET;
        (0..KEY_COUNT).contains(&key).then_some(key as u16)
    }

    /// The cell a float32 point falls in, as OctoMap computes it.
    pub fn key_of(&self, point: &Point3<f32>) -> Option<Key> {
        Some(Key([
            self.axis_key(f64::from(point.x))?,
            self.axis_key(f64::from(point.y))?,
            self.axis_key(f64::from(point.z))?,
        ]))
    }

    /// The cell a double point falls in (no float32 rounding: for geometry computed in double).
    pub fn key_of_f64(&self, point: &Point3<f64>) -> Option<Key> {
        Some(Key([
            self.axis_key(point.x)?,
            self.axis_key(point.y)?,
            self.axis_key(point.z)?,
        ]))
    }

    /// Center coordinate of a full-depth cell along one axis (OctoMap's `keyToCoord`).
    pub fn axis_center(&self, key: u16) -> f64 {
        ((i64::from(key) - KEY_OFFSET) as f64 + 0.5) * self.resolution
    }

    /// Lower bound of a full-depth cell along one axis.
    pub fn axis_lower(&self, key: u16) -> f64 {
        self.axis_border(u32::from(key))
    }

    /// The border below cell `index` along one axis (65536: the tree's far side), m.
    pub(crate) fn axis_border(&self, index: u32) -> f64 {
        (i64::from(index) - KEY_OFFSET) as f64 * self.resolution
    }

    /// Edge of a node at `depth` (0 = root), m.
    pub fn node_size(&self, depth: u8) -> f64 {
        self.resolution * f64::from(1u32 << (TREE_DEPTH - depth))
    }

    /// Center of the node at `depth` that contains the cell `key` (OctoMap's `keyToCoord(key,
    /// depth)`).
    pub fn node_center(&self, key: Key, depth: u8) -> Point3<f64> {
        let axis = |k: u16| {
            if depth == TREE_DEPTH {
                self.axis_center(k)
            } else if depth == 0 {
                0.0
            } else {
                // floor((k - 32768) / 2^(16 - depth)) as an arithmetic shift: the same value.
                let index = (i32::from(k) - KEY_OFFSET as i32) >> (TREE_DEPTH - depth);
                (f64::from(index) + 0.5) * self.node_size(depth)
            }
        };
        Point3::new(axis(key.0[0]), axis(key.0[1]), axis(key.0[2]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn morton_round_trips_and_orders_children_as_octomap() {
        for key in [
            [0, 0, 0],
            [1, 0, 0],
            [0, 1, 0],
            [0, 0, 1],
            [65535, 12345, 32768],
            [7, 9, 65535],
        ] {
            let k = Key(key);
            assert_eq!(Key::from_morton(k.morton()), k);
        }
        // OctoMap's child index at the deepest level: x -> 1, y -> 2, z -> 4.
        assert_eq!(Key([1, 0, 0]).morton(), 1);
        assert_eq!(Key([0, 1, 0]).morton(), 2);
        assert_eq!(Key([0, 0, 1]).morton(), 4);
        assert_eq!(Key([2, 0, 0]).morton(), 8);
        assert_eq!(Key([0x8000, 0, 0]).morton(), 1 << 45);
    }

    #[test]
    fn keys_follow_octomap_arithmetic() {
        let grid = Grid::new(0.05);
        assert_eq!(grid.axis_key(0.0), Some(32768));
        assert_eq!(grid.axis_key(-1e-9), Some(32767));
        assert_eq!(grid.axis_key(0.049999), Some(32768));
        assert_eq!(grid.axis_key(f64::NAN), None);
        assert_eq!(grid.axis_key(f64::INFINITY), None);
        assert_eq!(grid.axis_key(1e6), None);
        assert_eq!(grid.axis_key(-32768.0 * 0.05), Some(0));
        assert_eq!(grid.axis_key(-0.05), Some(32767));
        assert_eq!(grid.axis_key(-0.05000001), Some(32766));
        assert_eq!(grid.axis_key(-1e300), None);
        // As floor() gives it, on a spread of values.
        for i in -2000..2000 {
            let c = f64::from(i) * 0.013_7;
            let expected = ((1.0 / 0.05) * c).floor() as i64 + 32768;
            assert_eq!(grid.axis_key(c), Some(expected as u16), "{c}");
        }
        assert_eq!(grid.axis_key(32768.0 * 0.05), None);
        assert!((grid.axis_center(32768) - 0.025).abs() < 1e-15);
        let c = grid.node_center(Key([32768, 32769, 32767]), 15);
        assert!((c - Point3::new(0.05, 0.05, -0.05)).norm() < 1e-12);
        assert_eq!(grid.node_size(16), 0.05);
        assert_eq!(grid.node_size(15), 0.1);
    }
}
