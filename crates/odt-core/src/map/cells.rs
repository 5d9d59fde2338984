//! Sets of cells hashed by bricks of 8 x 8 x 8 cells with one bit per cell and layer: the
//! per-cloud key sets of ray casting (OctoMap's `KeySet`s, at a fraction of their cost) and the
//! map's static cells.

use rustc_hash::FxHashMap;

use super::key::{spread_bits, Key};

/// 512 bits, one per cell of a brick, x fastest (`x + 8 y + 64 z`): a step along an axis moves
/// a fixed distance in it.
pub(crate) type BrickMask = [u64; 8];

/// The brick bits of a packed key (`Key::packed`), 13 per axis at 16-bit spacing.
const BRICK_BITS: u64 = 0x1fff | 0x1fff << 16 | 0x1fff << 32;

#[inline(always)]
fn brick_id(packed: u64) -> u64 {
    (packed >> 3) & BRICK_BITS
}

#[inline(always)]
fn local_index(packed: u64) -> usize {
    (packed & 7 | (packed >> 13) & 0o70 | (packed >> 26) & 0o700) as usize
}

/// In-brick Morton index of each linear index.
const MORTON_OF_LOCAL: [u16; 512] = {
    let mut table = [0u16; 512];
    let mut i = 0;
    while i < 512 {
        let (x, y, z) = (i & 7, (i >> 3) & 7, (i >> 6) & 7);
        let mut m = 0;
        let mut bit = 0;
        while bit < 3 {
            m |= ((x >> bit) & 1) << (3 * bit)
                | ((y >> bit) & 1) << (3 * bit + 1)
                | ((z >> bit) & 1) << (3 * bit + 2);
            bit += 1;
        }
        table[i] = m as u16;
        i += 1;
    }
    table
};

/// The Morton code of a brick's first cell, from its id.
fn brick_morton(id: u64) -> u64 {
    let axis = |shift: u32| spread_bits(((id >> shift) & 0x1fff) as u16);
    (axis(0) | axis(16) << 1 | axis(32) << 2) << 9
}

/// The bits of a nibble (cells x = 0..4 of a row, or x = 4..8) at their places in a Morton
/// word: x's bits 0 and 1 go to bits 0 and 3 of the cell's place.
const MORTON_OF_NIBBLE: [u64; 16] = {
    let mut table = [0u64; 16];
    let mut n = 0;
    while n < 16 {
        let mut x = 0;
        while x < 4 {
            if n >> x & 1 == 1 {
                table[n] |= 1 << ((x & 1) | (x >> 1) << 3);
            }
            x += 1;
        }
        n += 1;
    }
    table
};

/// A mask's cells re-laid in Morton order, a row of 8 cells along x at a time: a row's cells go
/// to two words (by x's bit 2), at places its y and z fix.
fn to_morton_order(mask: &BrickMask) -> BrickMask {
    let mut out = [0u64; 8];
    for (z, &plane) in mask.iter().enumerate() {
        if plane == 0 {
            continue;
        }
        for y in 0..8 {
            let row = (plane >> (8 * y)) as usize & 0xff;
            if row == 0 {
                continue;
            }
            // Bits 1, 4 (y's bits 0, 1) and 2, 5 (z's) of the place; y's and z's bit 2 pick the
            // word, with x's bit 2.
            let place = (y & 1) << 1 | (y & 2) << 3 | (z & 1) << 2 | (z & 2) << 4;
            let word = (y & 4) >> 1 | (z & 4);
            out[word] |= MORTON_OF_NIBBLE[row & 15] << place;
            out[word | 1] |= MORTON_OF_NIBBLE[row >> 4] << place;
        }
    }
    out
}

/// `N` layers of cell bits over the same bricks, hashed by brick.
#[derive(Clone, Debug, Default)]
pub(crate) struct BrickMap<const N: usize> {
    index: FxHashMap<u64, u32>,
    bricks: Vec<(u64, [BrickMask; N])>,
    /// The brick of the last insertion: consecutive cells of a ray mostly share one.
    last: Option<(u64, u32)>,
}

impl<const N: usize> BrickMap<N> {
    pub fn new() -> Self {
        Self {
            index: FxHashMap::default(),
            bricks: Vec::new(),
            last: None,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.bricks.is_empty()
    }

    #[inline(always)]
    fn masks_mut(&mut self, id: u64) -> &mut [BrickMask; N] {
        let slot = match self.last {
            Some((last_id, slot)) if last_id == id => slot as usize,
            _ => self.find_or_add(id),
        };
        &mut self.bricks[slot].1
    }

    #[inline(never)]
    fn find_or_add(&mut self, id: u64) -> usize {
        let next = self.bricks.len() as u32;
        let slot = *self.index.entry(id).or_insert(next);
        if slot == next {
            self.bricks.push((id, [[0; 8]; N]));
        }
        self.last = Some((id, slot));
        slot as usize
    }

    fn masks(&self, id: u64) -> Option<&[BrickMask; N]> {
        self.index
            .get(&id)
            .map(|&slot| &self.bricks[slot as usize].1)
    }

    /// Sets the cells of whole masks (linear layout) in the brick `id` (`Key::packed` >> 3).
    pub fn or_masks(&mut self, id: u64, masks: &[BrickMask; N]) {
        for (mine, theirs) in self.masks_mut(id).iter_mut().zip(masks) {
            for (a, b) in mine.iter_mut().zip(theirs) {
                *a |= b;
            }
        }
    }

    pub fn insert(&mut self, layer: usize, key: Key) {
        self.insert_packed(layer, key.packed());
    }

    #[inline(always)]
    pub fn insert_packed(&mut self, layer: usize, packed: u64) {
        let bit = local_index(packed);
        self.masks_mut(brick_id(packed))[layer][bit >> 6] |= 1 << (bit & 63);
    }

    pub fn contains(&self, layer: usize, key: Key) -> bool {
        let packed = key.packed();
        let bit = local_index(packed);
        self.masks(brick_id(packed))
            .is_some_and(|m| m[layer][bit >> 6] >> (bit & 63) & 1 == 1)
    }

    /// How many cells of the aligned cube of `side` cells (a power of two) from `min` are set in
    /// `layer`, and how many cells the cube has.
    pub fn count_in_cube(&self, layer: usize, min: Key, side: u32) -> (u64, u64) {
        let cells = u64::from(side).pow(3);
        if self.is_empty() {
            return (0, cells);
        }
        let set = if side >= 8 {
            // Whole bricks: one lookup each.
            Key::cube(min, side, 8)
                .filter_map(|first| self.masks(brick_id(first.packed())))
                .map(|masks| {
                    masks[layer]
                        .iter()
                        .map(|w| u64::from(w.count_ones()))
                        .sum::<u64>()
                })
                .sum()
        } else {
            Key::cube(min, side, 1)
                .filter(|&key| self.contains(layer, key))
                .count() as u64
        };
        (set, cells)
    }

    /// Every brick: (id, masks).
    fn bricks(&self) -> impl Iterator<Item = (u64, &[BrickMask; N])> + '_ {
        self.bricks.iter().map(|(id, m)| (*id, m))
    }

    /// Cells set in `layer`.
    pub fn count(&self, layer: usize) -> usize {
        self.bricks()
            .map(|(_, m)| {
                m[layer]
                    .iter()
                    .map(|w| w.count_ones() as usize)
                    .sum::<usize>()
            })
            .sum()
    }

    /// Adds every cell of `other`.
    pub fn union_with(&mut self, other: &Self) {
        for (id, masks) in other.bricks() {
            let mine = self.masks_mut(id);
            for (mine, theirs) in mine.iter_mut().zip(masks) {
                for (a, b) in mine.iter_mut().zip(theirs) {
                    *a |= b;
                }
            }
        }
    }

    /// Whether a cell is set both in `layer` and in layer `other_layer` of `other`.
    pub fn shares_cells<const M: usize>(
        &self,
        layer: usize,
        other: &BrickMap<M>,
        other_layer: usize,
    ) -> bool {
        self.bricks().any(|(id, masks)| {
            other.masks(id).is_some_and(|theirs| {
                masks[layer]
                    .iter()
                    .zip(&theirs[other_layer])
                    .any(|(a, b)| a & b != 0)
            })
        })
    }

    /// Clears in `layer` every cell set in layer `other_layer` of `other` (of `self` when
    /// `other` is `None`), returning how many were cleared.
    pub fn subtract<const M: usize>(
        &mut self,
        layer: usize,
        other: Option<(&BrickMap<M>, usize)>,
        own_layer: usize,
    ) -> usize {
        let mut cleared = 0;
        let mut clear = |masks: &mut [BrickMask; N], remove: &BrickMask| {
            for (word, r) in masks[layer].iter_mut().zip(remove) {
                cleared += (*word & r).count_ones() as usize;
                *word &= !r;
            }
        };
        let removal = |id: u64, masks: &[BrickMask; N]| -> Option<BrickMask> {
            match other {
                Some((map, other_layer)) => map.masks(id).map(|m| m[other_layer]),
                None => Some(masks[own_layer]),
            }
        };
        for (id, masks) in &mut self.bricks {
            if let Some(remove) = removal(*id, masks) {
                clear(masks, &remove);
            }
        }
        cleared
    }

    /// The bricks with any cell set, in Morton order: (the brick's code, i.e. its cells' Morton
    /// codes without the lowest 9 bits; its layers with the cells in Morton order).
    pub fn sorted_bricks(&self) -> Vec<(u64, [BrickMask; N])> {
        // Sorted by code and place, then copied once: the masks are too large to move around.
        let mut order: Vec<(u64, usize)> = self
            .bricks()
            .enumerate()
            .map(|(place, (id, _))| (brick_morton(id) >> 9, place))
            .collect();
        order.sort_unstable();
        order
            .into_iter()
            .map(|(code, place)| {
                let masks = &self.bricks[place].1;
                (code, std::array::from_fn(|l| to_morton_order(&masks[l])))
            })
            .collect()
    }

    pub fn bytes_used(&self) -> usize {
        self.bricks.len() * std::mem::size_of::<(u64, [BrickMask; N])>()
            + self.index.len() * (std::mem::size_of::<(u64, u32)>() + 1)
    }

    pub fn bytes_allocated(&self) -> usize {
        self.bricks.capacity() * std::mem::size_of::<(u64, [BrickMask; N])>()
            + self.index.capacity() * (std::mem::size_of::<(u64, u32)>() + 1)
    }

    /// Keeps only the cells for which `keep` is true (a box being cleared, say).
    pub fn retain_cells(&mut self, mut keep: impl FnMut(Key) -> bool) {
        let mut kept = Self::new();
        for (code, masks) in self.sorted_bricks() {
            for (layer, mask) in masks.iter().enumerate() {
                for (word, &bits) in mask.iter().enumerate() {
                    let mut bits = bits;
                    while bits != 0 {
                        let cell = (word * 64) as u64 + u64::from(bits.trailing_zeros());
                        bits &= bits - 1;
                        let key = Key::from_morton(code << 9 | cell);
                        if keep(key) {
                            kept.insert(layer, key);
                        }
                    }
                }
            }
        }
        *self = kept;
    }
}

/// Hits per cell, counted brick by brick (samples of a CAD model come surface patch by surface
/// patch, so consecutive ones mostly share a brick): no sort of the samples is needed.
#[derive(Clone, Debug, Default)]
pub(crate) struct HitCounts {
    index: FxHashMap<u64, u32>,
    /// Per brick: its id and each cell's hits in Morton order (saturating).
    bricks: Vec<(u64, Box<[u32; 512]>)>,
    last: Option<(u64, u32)>,
}

impl HitCounts {
    pub fn add(&mut self, key: Key) {
        let packed = key.packed();
        let id = brick_id(packed);
        let slot = match self.last {
            Some((last, slot)) if last == id => slot as usize,
            _ => {
                let next = self.bricks.len() as u32;
                let slot = *self.index.entry(id).or_insert(next);
                if slot == next {
                    self.bricks.push((id, Box::new([0; 512])));
                }
                self.last = Some((id, slot));
                slot as usize
            }
        };
        let cell = usize::from(MORTON_OF_LOCAL[local_index(packed)]);
        let count = &mut self.bricks[slot].1[cell];
        *count = count.saturating_add(1);
    }

    /// Adds the hits of `other`.
    pub fn merge(&mut self, other: HitCounts) {
        for (id, counts) in other.bricks {
            let next = self.bricks.len() as u32;
            let slot = *self.index.entry(id).or_insert(next);
            if slot == next {
                self.bricks.push((id, counts));
            } else {
                for (mine, theirs) in self.bricks[slot as usize].1.iter_mut().zip(counts.iter()) {
                    *mine = mine.saturating_add(*theirs);
                }
            }
        }
        self.last = None;
    }

    /// The bricks in Morton order: (the brick's code, its cells' hits).
    pub fn sorted(self) -> Vec<(u64, Box<[u32; 512]>)> {
        let mut sorted: Vec<(u64, Box<[u32; 512]>)> = self
            .bricks
            .into_iter()
            .map(|(id, counts)| (brick_morton(id) >> 9, counts))
            .collect();
        sorted.sort_unstable_by_key(|(code, _)| *code);
        sorted
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_morton_layout_moves_every_cell_to_its_morton_index() {
        let mut random = crate::random::SplitMix64(0x6d6f);
        for fill in [0.0, 0.02, 0.5, 0.97, 1.0] {
            let mut mask = [0u64; 8];
            for local in 0..512 {
                if random.unit() < fill {
                    mask[local / 64] |= 1 << (local % 64);
                }
            }
            let mut expected = [0u64; 8];
            for local in 0..512 {
                if mask[local / 64] >> (local % 64) & 1 == 1 {
                    let m = usize::from(MORTON_OF_LOCAL[local]);
                    expected[m / 64] |= 1 << (m % 64);
                }
            }
            assert_eq!(to_morton_order(&mask), expected, "fill {fill}");
        }
    }

    #[test]
    fn bricks_come_back_in_morton_order_with_their_layers() {
        {
            let mut set = BrickMap::<2>::new();
            let keys = [
                Key([32768, 32768, 32768]),
                Key([32769, 32768, 32768]),
                Key([40000, 100, 65535]),
                Key([0, 0, 0]),
                Key([32776, 32768, 32768]),
            ];
            for (i, k) in keys.iter().enumerate() {
                set.insert(i % 2, *k);
            }
            set.insert(1, keys[0]);
            let mut got: Vec<(u64, usize)> = Vec::new();
            for (code, masks) in set.sorted_bricks() {
                for (layer, mask) in masks.iter().enumerate() {
                    for cell in 0..512u64 {
                        if mask[(cell / 64) as usize] >> (cell % 64) & 1 == 1 {
                            got.push((code << 9 | cell, layer));
                        }
                    }
                }
            }
            got.sort();
            let mut expected: Vec<(u64, usize)> = keys
                .iter()
                .enumerate()
                .map(|(i, k)| (k.morton(), i % 2))
                .collect();
            expected.push((keys[0].morton(), 1));
            expected.sort();
            assert_eq!(got, expected);
            assert!(set.contains(0, keys[0]) && set.contains(1, keys[0]));
            assert!(!set.contains(0, keys[1]) && set.contains(1, keys[1]));
            assert_eq!(set.count(0), 3);
            assert_eq!(set.subtract::<2>(0, None, 1), 1);
            assert!(!set.contains(0, keys[0]));
        }
    }
}
