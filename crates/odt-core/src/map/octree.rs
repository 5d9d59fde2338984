//! The octree: OctoMap's tree shape (16 levels, inner nodes hold the maximum of their children,
//! eight identical leaf children pruned into their parent) in a flat arena of 8-byte nodes whose
//! children are allocated eight at a time.

use super::cow::SharedVec;
use super::key::{Key, TREE_DEPTH};
use super::occupancy::OccupancyModel;

/// `children` of a node that has none: a leaf.
const LEAF: u32 = 0;
/// `children` of a slot that holds no node: unknown space.
const ABSENT: u32 = u32::MAX;
/// The root's slot; blocks of eight children follow it.
const ROOT: usize = 0;

#[derive(Clone, Copy, Debug, PartialEq)]
struct Node {
    log_odds: f32,
    /// Index of the first of the eight child slots, or `LEAF` or `ABSENT`.
    children: u32,
}

/// Bytes a node takes.
pub const NODE_BYTES: usize = std::mem::size_of::<Node>();

const ABSENT_NODE: Node = Node {
    log_odds: 0.0,
    children: ABSENT,
};

/// The updates of one brick (the 8 x 8 x 8 cells of a node at depth 13) within a batch: one
/// miss or one hit per cell, as bits in Morton order within the brick (bit i of word w is cell
/// 64 w + i).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BrickUpdate<'a> {
    /// The brick's Morton code: the cells' Morton codes without their lowest 9 bits.
    pub code: u64,
    pub miss: [u64; 8],
    pub hit: [u64; 8],
    /// Hits per cell where a cell has more than one (in Morton order); one hit when `None`.
    pub hit_counts: Option<&'a [u32; 512]>,
}

/// Depth of the nodes a brick update addresses.
const BRICK_DEPTH: u8 = TREE_DEPTH - 3;

/// A leaf of the tree: a cube of `2^(16 - depth)` cells whose lowest cell is `min_key`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Leaf {
    pub min_key: Key,
    pub depth: u8,
    pub log_odds: f32,
}

/// A node as the file formats see it: its value and which children exist, and whether they are
/// inner nodes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Child {
    Absent,
    Leaf(f32),
    Inner(u32),
}

/// Key range [lo, hi] per axis, inclusive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KeyBox {
    pub lo: Key,
    pub hi: Key,
}

impl KeyBox {
    pub(crate) fn overlaps(&self, min: Key, cells: u32) -> bool {
        (0..3).all(|a| {
            let lo = u32::from(min.0[a]);
            let hi = lo + cells - 1;
            hi >= u32::from(self.lo.0[a]) && lo <= u32::from(self.hi.0[a])
        })
    }

    fn contains_node(&self, min: Key, cells: u32) -> bool {
        (0..3).all(|a| {
            let lo = u32::from(min.0[a]);
            let hi = lo + cells - 1;
            lo >= u32::from(self.lo.0[a]) && hi <= u32::from(self.hi.0[a])
        })
    }
}

/// Whether any of the `len` bits from `start` is set (`len` is 1, 8, 64 or 512, aligned).
#[inline]
fn any_bit(mask: &[u64; 8], start: usize, len: usize) -> bool {
    match len {
        512.. => mask.iter().any(|w| *w != 0),
        64 => mask[start >> 6] != 0,
        _ => (mask[start >> 6] >> (start & 63)) & ((1u64 << len) - 1) != 0,
    }
}

/// Whether all the `len` bits from `start` are set (`len` is 8, 64 or 512, aligned).
#[inline]
fn all_bits(mask: &[u64; 8], start: usize, len: usize) -> bool {
    match len {
        512.. => mask.iter().all(|w| *w == u64::MAX),
        64 => mask[start >> 6] == u64::MAX,
        _ => {
            let bits = (1u64 << len) - 1;
            (mask[start >> 6] >> (start & 63)) & bits == bits
        }
    }
}

fn child_min_key(min: Key, child: usize, half: u32) -> Key {
    let offset = |bit: usize| (((child >> bit) & 1) as u32 * half) as u16;
    Key([
        min.0[0] + offset(0),
        min.0[1] + offset(1),
        min.0[2] + offset(2),
    ])
}

/// Bit i of `CHILDREN_AT_LOW[a]`: child i lies in the lower half of its parent along axis a.
const CHILDREN_AT_LOW: [u8; 3] = [0b0101_0101, 0b0011_0011, 0b0000_1111];

/// Some children of one inner node, as bits: bit i for child i (x is bit 0 of i, y bit 1, z
/// bit 2). The parent's `NodeRef` places them.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Children {
    /// The children chosen.
    pub within: u8,
    /// Those of them that are leaves.
    pub leaves: u8,
    /// The slot of the parent's first child.
    block: u32,
}

impl Children {
    /// Child `i` (one of `within`'s bits) of `parent`.
    pub fn node(&self, parent: &NodeRef, i: u32) -> NodeRef {
        NodeRef {
            slot: self.block + i,
            min_key: child_min_key(parent.min_key, i as usize, half_cells(parent)),
            depth: parent.depth + 1,
        }
    }

    /// The lowest and the highest of the chosen children's lowest cells, per axis (each is the
    /// lowest cell of a child-sized cube).
    pub fn key_range(&self, parent: &NodeRef) -> (Key, Key) {
        let (mut lo, mut hi) = (parent.min_key, parent.min_key);
        let half = half_cells(parent) as u16;
        for (a, low_children) in CHILDREN_AT_LOW.into_iter().enumerate() {
            if self.within & low_children == 0 {
                lo.0[a] += half;
            }
            if self.within & !low_children != 0 {
                hi.0[a] += half;
            }
        }
        (lo, hi)
    }
}

/// The cells along an edge of a child of an inner node.
fn half_cells(parent: &NodeRef) -> u32 {
    1 << (TREE_DEPTH - parent.depth - 1)
}

/// A node reached by walking down from the root: its slot, lowest cell and depth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NodeRef {
    slot: u32,
    pub min_key: Key,
    pub depth: u8,
}

/// Eight sibling slots, one cache line: a node's children are read together.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
struct Block([Node; 8]);

/// Blocks per published chunk (4 KiB): a chunk written to since the last snapshot is published
/// anew. On the bus scenario's clouds, 16 blocks cost up to 1.3x the snapshot's time and 3x the
/// reclaim's, for 9-23% less memory.
const CHUNK_BLOCKS: usize = 64;

/// The node slots, eight to a block; slot `s` is entry `s % 8` of block `s / 8`. The root is
/// slot 0, alone in block 0, so that every block of children starts a cache line. Published,
/// the blocks are shared with the snapshots before and after.
#[derive(Clone, Debug)]
struct Arena(SharedVec<Block, CHUNK_BLOCKS>);

impl std::ops::Index<usize> for Arena {
    type Output = Node;

    fn index(&self, slot: usize) -> &Node {
        &self.0[slot / 8].0[slot % 8]
    }
}

impl std::ops::IndexMut<usize> for Arena {
    fn index_mut(&mut self, slot: usize) -> &mut Node {
        &mut self.0[slot / 8].0[slot % 8]
    }
}

impl Arena {
    fn new() -> Self {
        let mut blocks = SharedVec::new();
        blocks.push(Block([ABSENT_NODE; 8]));
        Self(blocks)
    }

    /// The eight nodes of the block whose first slot is `first`.
    fn block(&self, first: usize) -> &[Node; 8] {
        &self.0[first / 8].0
    }

    fn block_mut(&mut self, first: usize) -> &mut [Node; 8] {
        &mut self.0[first / 8].0
    }
}

/// The octree itself; the map wraps it with its grid and occupancy model.
#[derive(Clone, Debug)]
pub struct Octree {
    nodes: Arena,
    free_blocks: Vec<u32>,
}

impl Default for Octree {
    fn default() -> Self {
        Self::new()
    }
}

impl Octree {
    pub fn new() -> Self {
        Self {
            nodes: Arena::new(),
            free_blocks: Vec::new(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.nodes[ROOT].children == ABSENT
    }

    pub fn clear(&mut self) {
        *self = Self::new();
    }

    fn allocate_block(&mut self, fill: Node) -> u32 {
        match self.free_blocks.pop() {
            Some(block) => {
                self.nodes.block_mut(block as usize).fill(fill);
                block
            }
            None => {
                let block = (8 * self.nodes.0.len()) as u32;
                self.nodes.0.push(Block([fill; 8]));
                block
            }
        }
    }

    /// Releases the subtree below `slot`'s children (not `slot` itself).
    fn release_children(&mut self, slot: usize) {
        let block = self.nodes[slot].children;
        if block == LEAF || block == ABSENT {
            return;
        }
        for i in 0..8 {
            self.release_children(block as usize + i);
        }
        self.free_blocks.push(block);
        self.nodes[slot].children = LEAF;
    }

    /// Applies a batch of brick updates sorted by code, with the effect of OctoMap's
    /// `updateNode` on each updated cell in turn (lazy evaluation off): pruned nodes are expanded
    /// where a cell in them changes, and every touched node is pruned again or takes the maximum
    /// of its children. Each node is visited once per batch.
    pub fn apply_bricks(&mut self, model: &OccupancyModel, bricks: &[BrickUpdate<'_>]) {
        if bricks.is_empty() {
            return;
        }
        let just_created = self.nodes[ROOT].children == ABSENT;
        if just_created {
            self.nodes[ROOT] = Node {
                log_odds: 0.0,
                children: LEAF,
            };
        }
        self.update_bricks(ROOT, 0, just_created, model, bricks);
    }

    /// The slot of `child` of `slot` for an update below it: a new node grows the one child it
    /// needs; a pruned leaf is first expanded into eight copies of itself (OctoMap's
    /// `expandNode`). Returns the child's slot and whether the child is new.
    #[inline]
    fn child_for_update(&mut self, slot: usize, child: usize, just_created: bool) -> (usize, bool) {
        if self.nodes[slot].children == LEAF {
            let fill = if just_created {
                ABSENT_NODE
            } else {
                Node {
                    log_odds: self.nodes[slot].log_odds,
                    children: LEAF,
                }
            };
            let block = self.allocate_block(fill);
            self.nodes[slot].children = block;
        }
        let child_slot = self.nodes[slot].children as usize + child;
        let created = self.nodes[child_slot].children == ABSENT;
        if created {
            self.nodes[child_slot] = Node {
                log_odds: 0.0,
                children: LEAF,
            };
        }
        (child_slot, created)
    }

    /// Whether OctoMap would touch a pruned leaf of value `value` for these updates below it: it
    /// skips an update whose cell is already at the clamp the update pushes towards, and every
    /// cell of a pruned leaf holds the leaf's value.
    fn any_effect(model: &OccupancyModel, value: f32, hits: bool, misses: bool) -> bool {
        (hits && !model.aborts(value, model.hit)) || (misses && !model.aborts(value, model.miss))
    }

    /// `bricks` all lie below the node at `slot` (depth `depth`). Returns whether any node below
    /// was touched (OctoMap touches exactly the paths of the updates it does not skip).
    fn update_bricks(
        &mut self,
        slot: usize,
        depth: u8,
        just_created: bool,
        model: &OccupancyModel,
        bricks: &[BrickUpdate<'_>],
    ) -> bool {
        if self.nodes[slot].children == LEAF && !just_created {
            let hits = bricks.iter().any(|b| b.hit.iter().any(|w| *w != 0));
            let misses = bricks.iter().any(|b| b.miss.iter().any(|w| *w != 0));
            if !Self::any_effect(model, self.nodes[slot].log_odds, hits, misses) {
                return false;
            }
        }
        if self.nodes[slot].children == LEAF && depth < BRICK_DEPTH {
            // Every brick below present and each updated alike: a leaf still (see
            // `uniform_update`).
            let bricks_below = 1usize << (3 * (BRICK_DEPTH - depth));
            let uniform = |b: &BrickUpdate<'_>| Self::uniform_update(model, b, 0, 512);
            if let Some(delta) = bricks.first().and_then(uniform) {
                if bricks.len() == bricks_below && bricks.iter().all(|b| uniform(b) == Some(delta))
                {
                    let node = &mut self.nodes[slot];
                    node.log_odds = model.add(node.log_odds, delta);
                    return true;
                }
            }
        }
        if depth == BRICK_DEPTH {
            return match bricks.first() {
                Some(brick) => self.update_cells(slot, depth, just_created, model, brick, 0),
                None => false,
            };
        }
        let shift = 3 * u32::from(BRICK_DEPTH - 1 - depth);
        let mut rest = bricks;
        let mut just_created = just_created;
        let mut touched = false;
        while let Some(first) = rest.first() {
            let child = ((first.code >> shift) & 7) as usize;
            let run = rest
                .iter()
                .take_while(|b| ((b.code >> shift) & 7) as usize == child)
                .count();
            let (child_slot, created) = self.child_for_update(slot, child, just_created);
            just_created = false;
            touched |= self.update_bricks(child_slot, depth + 1, created, model, &rest[..run]);
            rest = &rest[run..];
        }
        if touched {
            self.settle(slot);
        }
        touched
    }

    /// The cells of `brick` below the node at `slot`, a node at `depth` (the brick's or deeper,
    /// above the cells) whose cells start at bit `first` of the brick's masks. Returns whether
    /// anything below was touched.
    fn update_cells(
        &mut self,
        slot: usize,
        depth: u8,
        just_created: bool,
        model: &OccupancyModel,
        brick: &BrickUpdate<'_>,
        first: usize,
    ) -> bool {
        let span = 1usize << (3 * (TREE_DEPTH - depth));
        if self.nodes[slot].children == LEAF && !just_created {
            let hits = any_bit(&brick.hit, first, span);
            let misses = any_bit(&brick.miss, first, span);
            if !Self::any_effect(model, self.nodes[slot].log_odds, hits, misses) {
                return false;
            }
        }
        if self.nodes[slot].children == LEAF {
            if let Some(delta) = Self::uniform_update(model, brick, first, span) {
                let node = &mut self.nodes[slot];
                node.log_odds = model.add(node.log_odds, delta);
                return true;
            }
        }
        if span == 8 {
            // The last level above the cells, from one byte of each mask: no call per cell.
            // (So this is never called for a cell itself.)
            let byte = |mask: &[u64; 8]| (mask[first >> 6] >> (first & 63)) as u8;
            let updated = byte(&brick.hit) | byte(&brick.miss);
            let mut just_created = just_created;
            let mut touched = false;
            for child in (0..8).filter(|c| updated >> c & 1 == 1) {
                let (child_slot, created) = self.child_for_update(slot, child, just_created);
                just_created = false;
                touched |= self.update_cell(child_slot, created, model, brick, first + child);
            }
            if touched {
                self.settle(slot);
            }
            return touched;
        }
        let cells = span / 8;
        let mut just_created = just_created;
        let mut touched = false;
        for child in 0..8 {
            let start = first + child * cells;
            if !any_bit(&brick.hit, start, cells) && !any_bit(&brick.miss, start, cells) {
                continue;
            }
            let (child_slot, created) = self.child_for_update(slot, child, just_created);
            just_created = false;
            touched |= self.update_cells(child_slot, depth + 1, created, model, brick, start);
        }
        if touched {
            self.settle(slot);
        }
        touched
    }

    /// The update every one of the `span` cells from bit `first` of `brick` takes, if they all
    /// take the same single one: a leaf there (pruned, or just created at 0) then stays one leaf,
    /// of the value each of its cells gets. OctoMap expands it, updates each cell alike and
    /// prunes it again; the skip at the clamp is decided before (`any_effect`).
    fn uniform_update(
        model: &OccupancyModel,
        brick: &BrickUpdate<'_>,
        first: usize,
        span: usize,
    ) -> Option<f32> {
        if brick.hit_counts.is_some() {
            return None;
        }
        if all_bits(&brick.hit, first, span) {
            Some(model.hit)
        } else if all_bits(&brick.miss, first, span) {
            Some(model.miss)
        } else {
            None
        }
    }

    /// The cell at `slot`, bit `bit` of `brick`'s masks: whether it was touched (OctoMap skips an
    /// update of a cell at the clamp it pushes towards).
    #[inline]
    fn update_cell(
        &mut self,
        slot: usize,
        just_created: bool,
        model: &OccupancyModel,
        brick: &BrickUpdate<'_>,
        bit: usize,
    ) -> bool {
        let set = |mask: &[u64; 8]| mask[bit >> 6] >> (bit & 63) & 1 == 1;
        let value = self.nodes[slot].log_odds;
        let (delta, count) = if set(&brick.hit) {
            (model.hit, brick.hit_counts.map_or(1, |c| c[bit]))
        } else if set(&brick.miss) {
            (model.miss, 1)
        } else {
            return false;
        };
        self.nodes[slot].log_odds = if just_created {
            // A new cell takes its first update whole (OctoMap finds no node to skip it for).
            model.repeat(model.add(value, delta), delta, count - 1)
        } else if model.aborts(value, delta) {
            return false;
        } else {
            model.repeat(value, delta, count)
        };
        true
    }

    /// Prunes `slot` if its eight children are equal leaves; otherwise sets it to their maximum.
    fn settle(&mut self, slot: usize) {
        let block = self.nodes[slot].children;
        if block == LEAF || block == ABSENT {
            return;
        }
        let children = self.nodes.block(block as usize);
        let first = children[0];
        if first.children == LEAF
            && children
                .iter()
                .all(|c| c.children == LEAF && c.log_odds == first.log_odds)
        {
            self.nodes[slot] = Node {
                log_odds: first.log_odds,
                children: LEAF,
            };
            self.free_blocks.push(block);
            return;
        }
        self.set_to_max_of_children(slot as u32);
    }

    /// Calls `visit` for every leaf that overlaps `region` (every leaf when `None`), in Morton
    /// order, without descending into subtrees outside it.
    pub fn for_each_leaf(&self, region: Option<&KeyBox>, mut visit: impl FnMut(Leaf)) {
        if self.is_empty() {
            return;
        }
        self.visit_leaves(ROOT, Key([0; 3]), 0, region, &mut visit);
    }

    fn visit_leaves(
        &self,
        slot: usize,
        min_key: Key,
        depth: u8,
        region: Option<&KeyBox>,
        visit: &mut impl FnMut(Leaf),
    ) {
        let node = self.nodes[slot];
        let cells = 1u32 << (TREE_DEPTH - depth);
        if region.is_some_and(|r| !r.overlaps(min_key, cells)) {
            return;
        }
        if node.children == LEAF {
            visit(Leaf {
                min_key,
                depth,
                log_odds: node.log_odds,
            });
            return;
        }
        for child in 0..8 {
            let child_slot = node.children as usize + child;
            if self.nodes[child_slot].children != ABSENT {
                let child_key = child_min_key(min_key, child, cells / 2);
                self.visit_leaves(child_slot, child_key, depth + 1, region, visit);
            }
        }
    }

    /// Makes every cell inside `region` unknown; leaves across its border are split.
    pub fn clear_region(&mut self, region: &KeyBox) {
        if self.is_empty() {
            return;
        }
        if self.clear_node(ROOT, Key([0; 3]), 0, region) {
            self.nodes[ROOT] = ABSENT_NODE;
        }
    }

    /// Returns true when the node at `slot` is entirely cleared (the caller removes it).
    fn clear_node(&mut self, slot: usize, min_key: Key, depth: u8, region: &KeyBox) -> bool {
        let cells = 1u32 << (TREE_DEPTH - depth);
        if !region.overlaps(min_key, cells) {
            return false;
        }
        if region.contains_node(min_key, cells) {
            self.release_children(slot);
            return true;
        }
        if self.nodes[slot].children == LEAF {
            let fill = Node {
                log_odds: self.nodes[slot].log_odds,
                children: LEAF,
            };
            let block = self.allocate_block(fill);
            self.nodes[slot].children = block;
        }
        let block = self.nodes[slot].children as usize;
        for child in 0..8 {
            if self.nodes[block + child].children != ABSENT {
                let child_key = child_min_key(min_key, child, cells / 2);
                if self.clear_node(block + child, child_key, depth + 1, region) {
                    self.nodes[block + child] = ABSENT_NODE;
                }
            }
        }
        if self.nodes.block(block).iter().all(|c| c.children == ABSENT) {
            self.free_blocks.push(block as u32);
            self.nodes[slot].children = LEAF;
            return true;
        }
        self.settle(slot);
        false
    }

    /// Nodes in the tree (OctoMap's `size()`).
    pub fn node_count(&self) -> usize {
        fn count(tree: &Octree, slot: usize) -> usize {
            let node = tree.nodes[slot];
            match node.children {
                ABSENT => 0,
                LEAF => 1,
                block => {
                    1 + (0..8)
                        .map(|i| count(tree, block as usize + i))
                        .sum::<usize>()
                }
            }
        }
        count(self, ROOT)
    }

    /// Bytes of node storage in use: the root and every live block of eight children.
    pub fn bytes_used(&self) -> usize {
        let blocks = self.nodes.0.len() - 1 - self.free_blocks.len();
        (1 + 8 * blocks) * NODE_BYTES
    }

    /// Bytes the tree has allocated (including freed blocks kept for reuse and spare capacity).
    pub fn bytes_allocated(&self) -> usize {
        self.nodes.0.bytes_allocated() + self.free_blocks.capacity() * std::mem::size_of::<u32>()
    }

    /// A snapshot: the tree as it is, its blocks shared with the snapshots before and after
    /// where they did not change in between.
    pub fn publish(&mut self) -> Octree {
        Octree {
            nodes: Arena(self.nodes.0.publish()),
            free_blocks: self.free_blocks.clone(),
        }
    }

    /// Keeps the blocks of `old` (a snapshot no longer read) that nothing else holds, for the
    /// next snapshots.
    pub fn reclaim(&mut self, old: Octree) {
        self.nodes.0.reclaim(old.nodes.0);
    }

    /// Bytes of node storage this snapshot does not share with `earlier`, a snapshot of the same
    /// tree: what the writes between them cost.
    pub fn bytes_not_shared_with(&self, earlier: &Octree) -> usize {
        self.nodes.0.bytes_not_shared_with(&earlier.nodes.0)
    }

    /// Node slots whose contents differ from `earlier`'s (as above), new ones included.
    pub fn nodes_changed_since(&self, earlier: &Octree) -> usize {
        let before = 8 * earlier.nodes.0.len();
        (0..8 * self.nodes.0.len())
            .filter(|&slot| slot >= before || self.nodes[slot] != earlier.nodes[slot])
            .count()
    }

    /// The root, when the tree has one.
    pub fn root_node(&self) -> Option<NodeRef> {
        (!self.is_empty()).then_some(NodeRef {
            slot: ROOT as u32,
            min_key: Key([0; 3]),
            depth: 0,
        })
    }

    /// The value of a node and whether it is a leaf.
    pub fn node(&self, node: &NodeRef) -> (f32, bool) {
        let n = self.nodes[node.slot as usize];
        (n.log_odds, n.children == LEAF)
    }

    /// The number of cells along an edge of a node.
    pub fn cells(node: &NodeRef) -> u32 {
        1 << (TREE_DEPTH - node.depth)
    }

    /// The children of an inner node whose value `is_chosen` and whose cells overlap `region`
    /// (none for a leaf): one pass over the children's block, the region deciding per axis
    /// which halves of the node it reaches.
    pub fn children_within(
        &self,
        node: &NodeRef,
        is_chosen: impl Fn(f32) -> bool,
        region: &KeyBox,
    ) -> Children {
        let block = self.nodes[node.slot as usize].children;
        if block == LEAF || block == ABSENT {
            return Children::default();
        }
        let half = half_cells(node);
        let mut reached = u8::MAX;
        for (a, low_children) in CHILDREN_AT_LOW.into_iter().enumerate() {
            let lo = u32::from(node.min_key.0[a]);
            let (region_lo, region_hi) = (u32::from(region.lo.0[a]), u32::from(region.hi.0[a]));
            let low = lo <= region_hi && lo + half > region_lo;
            let high = lo + half <= region_hi && lo + 2 * half > region_lo;
            let mut halves = 0;
            if low {
                halves |= low_children;
            }
            if high {
                halves |= !low_children;
            }
            reached &= halves;
        }
        let mut children = Children {
            block,
            ..Children::default()
        };
        for (i, n) in self.nodes.block(block as usize).iter().enumerate() {
            let chosen = n.children != ABSENT && is_chosen(n.log_odds);
            children.within |= u8::from(chosen) << i;
            children.leaves |= u8::from(chosen && n.children == LEAF) << i;
        }
        children.within &= reached;
        children.leaves &= reached;
        children
    }

    /// Raises every inner node whose value is below one of its children's to their maximum, so
    /// that a node's value bounds every leaf below it (the rule OctoMap's `updateInnerOccupancy`
    /// restores; a tree saved from lazy updates can break it). Returns how many nodes it raised.
    pub fn raise_inner_values(&mut self) -> usize {
        fn raise(tree: &mut Octree, slot: usize, raised: &mut usize) -> f32 {
            let node = tree.nodes[slot];
            if node.children == LEAF || node.children == ABSENT {
                return node.log_odds;
            }
            let mut max = -f32::MAX;
            let mut any = false;
            for child in 0..8 {
                let c = node.children as usize + child;
                if tree.nodes[c].children != ABSENT {
                    max = max.max(raise(tree, c, raised));
                    any = true;
                }
            }
            if any && (node.log_odds < max || node.log_odds.is_nan()) {
                tree.nodes[slot].log_odds = max;
                *raised += 1;
            }
            tree.nodes[slot].log_odds
        }
        let mut raised = 0;
        if !self.is_empty() {
            raise(self, ROOT, &mut raised);
        }
        raised
    }

    /// The root's node, for the file writers.
    pub(crate) fn root(&self) -> Child {
        self.child_at(ROOT)
    }

    fn child_at(&self, slot: usize) -> Child {
        let node = self.nodes[slot];
        match node.children {
            ABSENT => Child::Absent,
            LEAF => Child::Leaf(node.log_odds),
            _ => Child::Inner(slot as u32),
        }
    }

    /// The value and the eight children of an inner node returned by `root` or `children`.
    pub(crate) fn children(&self, inner: u32) -> (f32, [Child; 8]) {
        let node = self.nodes[inner as usize];
        let block = node.children as usize;
        (
            node.log_odds,
            std::array::from_fn(|i| self.child_at(block + i)),
        )
    }

    /// The value of the node at `slot`.
    pub(crate) fn value(&self, slot: u32) -> f32 {
        self.nodes[slot as usize].log_odds
    }

    /// Whether the node at `slot` has no children.
    pub(crate) fn is_leaf(&self, slot: u32) -> bool {
        self.nodes[slot as usize].children == LEAF
    }

    /// The root's slot, for the file readers (which build the tree top down).
    pub(crate) fn root_slot(&self) -> u32 {
        ROOT as u32
    }

    /// Makes `slot` a leaf of value `log_odds`.
    pub(crate) fn set_leaf(&mut self, slot: u32, log_odds: f32) {
        self.release_children(slot as usize);
        self.nodes[slot as usize] = Node {
            log_odds,
            children: LEAF,
        };
    }

    /// Makes `slot` an inner node of value `log_odds` with eight absent children; returns the
    /// slot of its first child (the others follow).
    pub(crate) fn set_inner(&mut self, slot: u32, log_odds: f32) -> u32 {
        self.set_leaf(slot, log_odds);
        let block = self.allocate_block(ABSENT_NODE);
        self.nodes[slot as usize].children = block;
        block
    }

    /// Sets an inner node to the maximum of its children (OctoMap's `updateOccupancyChildren`).
    pub(crate) fn set_to_max_of_children(&mut self, slot: u32) {
        let block = self.nodes[slot as usize].children;
        if block == LEAF || block == ABSENT {
            return;
        }
        let block = block as usize;
        let max = self
            .nodes
            .block(block)
            .iter()
            .filter(|c| c.children != ABSENT)
            .map(|c| c.log_odds)
            .fold(-f32::MAX, f32::max);
        // Written only if it changes: a write marks its chunk for the next snapshot to copy.
        if max.to_bits() != self.nodes[slot as usize].log_odds.to_bits() {
            self.nodes[slot as usize].log_odds = max;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::occupancy::OccupancyParams;

    /// Every leaf: its lowest cell, depth and value.
    fn leaves(tree: &Octree) -> Vec<(Key, u8, u32)> {
        let mut out = Vec::new();
        tree.for_each_leaf(None, |leaf| {
            out.push((leaf.min_key, leaf.depth, leaf.log_odds.to_bits()))
        });
        out
    }

    /// One batch of bricks, and the same cells one at a time: OctoMap's `updateNode` in turn.
    fn batch_and_cell_by_cell(tree: &Octree, model: &OccupancyModel, bricks: &[BrickUpdate]) {
        let mut batch = tree.clone();
        batch.apply_bricks(model, bricks);
        let mut one_by_one = tree.clone();
        for brick in bricks {
            for (mask, hit) in [(&brick.miss, false), (&brick.hit, true)] {
                for cell in (0..512).filter(|c| mask[c / 64] >> (c % 64) & 1 == 1) {
                    let mut single = [0u64; 8];
                    single[cell / 64] = 1 << (cell % 64);
                    let update = BrickUpdate {
                        code: brick.code,
                        miss: if hit { [0; 8] } else { single },
                        hit: if hit { single } else { [0; 8] },
                        hit_counts: None,
                    };
                    one_by_one.apply_bricks(model, &[update]);
                }
            }
        }
        assert_eq!(leaves(&batch), leaves(&one_by_one));
        assert_eq!(batch.node_count(), one_by_one.node_count());
    }

    #[test]
    fn whole_bricks_and_octants_updated_at_once_equal_cell_by_cell_updates() {
        let model = OccupancyModel::new(OccupancyParams::default()).expect("OctoMap's defaults");
        let mut random = crate::random::SplitMix64(0xb7c1);
        // The eight bricks of a node all free, seven of another's (so that whole nodes above a
        // brick fill up, or nearly), then bricks at consecutive codes and scattered ones: each
        // all free, all hit, an octant or 8 cells of each, or random cells.
        let mut bricks: Vec<BrickUpdate> = Vec::new();
        let codes = (0..15u64)
            .map(|i| (1 << 27) + i)
            .chain((0..64).map(|i| (1 << 30) + i))
            .chain((0..40).map(|i| (5 << 33) + 9 * i));
        for (i, code) in codes.enumerate() {
            let mut miss = [0u64; 8];
            let mut hit = [0u64; 8];
            match if i < 15 { 0 } else { i % 6 } {
                0 | 1 => miss = [u64::MAX; 8],
                2 => hit = [u64::MAX; 8],
                3 => {
                    miss[3] = u64::MAX;
                    hit[5] = 0xff << 16;
                }
                4 => miss[1] = 0xff00_0000_00ff_ff00,
                _ => {
                    for cell in 0..512 {
                        match (random.unit() * 3.0) as u32 {
                            0 => miss[cell / 64] |= 1 << (cell % 64),
                            1 => hit[cell / 64] |= 1 << (cell % 64),
                            _ => {}
                        }
                    }
                }
            }
            bricks.push(BrickUpdate {
                code,
                miss,
                hit,
                hit_counts: None,
            });
        }
        // Into an empty tree, then again and again into its results: pruned leaves are updated
        // (and expanded), down to the clamps where updates are skipped.
        let mut tree = Octree::new();
        for round in 0..8 {
            batch_and_cell_by_cell(&tree, &model, &bricks);
            tree.apply_bricks(&model, &bricks);
            if round == 3 {
                // Turn the updates around: hits where the misses were.
                for brick in &mut bricks {
                    std::mem::swap(&mut brick.hit, &mut brick.miss);
                }
            }
        }
    }

    #[test]
    fn children_within_a_region_are_those_whose_cells_overlap_it() {
        let model = OccupancyModel::new(OccupancyParams::default()).expect("OctoMap's defaults");
        let mut random = crate::random::SplitMix64(0x51ab);
        // Scattered hits in a few hundred bricks around the tree's center, some whole.
        let bricks: Vec<BrickUpdate> = (0..300)
            .map(|i| {
                let mut hit = [0u64; 8];
                for word in &mut hit {
                    *word = if i % 7 == 0 {
                        u64::MAX
                    } else {
                        random.next() & random.next()
                    };
                }
                BrickUpdate {
                    code: (7u64 << 36) + (random.next() % 4096) * 9,
                    miss: [0; 8],
                    hit,
                    hit_counts: None,
                }
            })
            .collect();
        let mut tree = Octree::new();
        tree.apply_bricks(&model, &bricks);
        let everything = KeyBox {
            lo: Key([0; 3]),
            hi: Key([u16::MAX; 3]),
        };
        let mut pending = vec![tree.root_node().expect("a tree with cells")];
        let mut checked = 0;
        while let Some(node) = pending.pop() {
            let all = tree.children_within(&node, |_| true, &everything);
            let cells = Octree::cells(&node);
            for _ in 0..4 {
                // A box around the node's, often cutting through it.
                let mut lo = [0u16; 3];
                let mut hi = [0u16; 3];
                for a in 0..3 {
                    let start = i64::from(node.min_key.0[a]) - i64::from(cells) / 2;
                    let pick =
                        |r: u64| (start + (r % (2 * u64::from(cells))) as i64).clamp(0, 65535);
                    let (x, y) = (pick(random.next()), pick(random.next()));
                    lo[a] = x.min(y) as u16;
                    hi[a] = x.max(y) as u16;
                }
                let region = KeyBox {
                    lo: Key(lo),
                    hi: Key(hi),
                };
                let got = tree.children_within(&node, |_| true, &region);
                let mut expected = 0u8;
                let (mut low, mut high) = ([u16::MAX; 3], [0u16; 3]);
                for i in 0..8 {
                    if all.within >> i & 1 == 1 {
                        let child = all.node(&node, i);
                        if region.overlaps(child.min_key, Octree::cells(&child)) {
                            expected |= 1 << i;
                            for a in 0..3 {
                                low[a] = low[a].min(child.min_key.0[a]);
                                high[a] = high[a].max(child.min_key.0[a]);
                            }
                        }
                    }
                }
                assert_eq!(got.within, expected, "{node:?} in {region:?}");
                assert_eq!(got.leaves, all.leaves & expected);
                if expected != 0 {
                    assert_eq!(got.key_range(&node), (Key(low), Key(high)));
                }
                checked += 1;
            }
            for i in 0..8 {
                if all.within >> i & 1 == 1 && all.leaves >> i & 1 == 0 && pending.len() < 64 {
                    pending.push(all.node(&node, i));
                }
            }
        }
        assert!(checked > 200, "{checked} regions");
    }
}
