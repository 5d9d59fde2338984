//! Nearest-first branch and bound over the octree. Each node has a cheap lower bound on its
//! distance to the cylinder, from a box of what it holds (its cube within its parent's box, then,
//! once read, what it holds two levels down: `OccupancyMap::read_children`); nodes are taken in
//! the order of that bound, and a node whose bound cannot beat the best distance so far (or the
//! margin, before one is found) is never opened, so the narrow phase runs only on voxels that
//! might win and the walk never leaves the region within the margin.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use nalgebra::Vector3;

use crate::map::{Aabb, MapNode, OccupancyMap, Voxel};

use super::narrow::{Bound, NarrowCylinder, Separation};
use super::Nearest;

/// How much farther than the margin the search looks, m.
const MARGIN_SLACK: f64 = 1e-9;
/// Once a pair is found, a node is opened only if its bound lies this far below the pair's
/// distance, m. Where many voxels lie at one distance (a cap parallel to a floor), rounding
/// scatters their bounds around it by some 1e-17 m, and without this each would be opened in
/// vain. The distance reported is the least bound so dropped where that is below the pair's,
/// so it stays never above the true distance, and at most this much farther below it.
const TIE: f64 = 1e-12;

/// A node waiting to be opened: its bound, and where it waits in `Frontier::nodes` (the heap
/// moves only these 16 bytes).
#[derive(Clone, Copy)]
struct Pending {
    lower: f64,
    index: u32,
    /// Among equal bounds the higher comes first: leaves, then the deeper nodes, so that a
    /// pair is found soon where many nodes tie (a cap over a floor).
    rank: u8,
}

impl PartialEq for Pending {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Pending {}

impl PartialOrd for Pending {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Pending {
    fn cmp(&self, other: &Self) -> Ordering {
        // BinaryHeap pops the largest: reversed, so the smallest bound comes first; among equal
        // bounds, the higher rank (`Pending::rank`: leaves, then deeper nodes).
        other
            .lower
            .total_cmp(&self.lower)
            .then(self.rank.cmp(&other.rank))
    }
}

/// A node met by the search.
#[derive(Clone, Copy)]
struct Waiting {
    node: MapNode,
    /// The node's children are read and its own bound computed on the box they give (its
    /// `Pending::lower` is not only a bound on its cube within its parent's box).
    refined: bool,
    /// The direction the node's own bound was found along: a cheap first bound for its
    /// children.
    separation: Option<Separation>,
}

/// The nodes met so far, and those waiting to be opened, nearest first.
pub(super) struct Frontier {
    heap: BinaryHeap<Pending>,
    nodes: Vec<Waiting>,
}

impl Frontier {
    fn with_capacity(nodes: usize) -> Self {
        Self {
            heap: BinaryHeap::with_capacity(nodes),
            nodes: Vec::with_capacity(nodes),
        }
    }

    fn clear(&mut self) {
        self.heap.clear();
        self.nodes.clear();
    }

    fn push(&mut self, lower: f64, waiting: Waiting) {
        self.heap.push(Pending {
            lower,
            index: self.nodes.len() as u32,
            rank: rank(&waiting.node),
        });
        self.nodes.push(waiting);
    }

    fn push_again(&mut self, lower: f64, index: u32) {
        self.heap.push(Pending {
            lower,
            index,
            rank: rank(&self.nodes[index as usize].node),
        });
    }
}

/// `Pending::rank`.
fn rank(node: &MapNode) -> u8 {
    if node.is_leaf {
        u8::MAX
    } else {
        node.depth()
    }
}

pub(super) fn nearest(
    map: &OccupancyMap,
    cylinders: &[Option<NarrowCylinder>],
    margin: f64,
    accept: impl Fn(&Voxel) -> bool,
) -> (Vec<Option<Nearest>>, usize, usize) {
    let mut work = Work::default();
    let mut frontier = Frontier::with_capacity(256);
    let nearest = cylinders
        .iter()
        .map(|cylinder| {
            let cylinder = cylinder.as_ref()?;
            frontier.clear();
            nearest_one(map, cylinder, margin, &accept, &mut frontier, &mut work)
        })
        .collect();
    (nearest, work.reached, work.opened)
}

/// What a search did: the voxels it handed to the narrow phase and the inner nodes it opened.
#[derive(Default)]
struct Work {
    reached: usize,
    opened: usize,
}

fn nearest_one(
    map: &OccupancyMap,
    cylinder: &NarrowCylinder,
    margin: f64,
    accept: &impl Fn(&Voxel) -> bool,
    frontier: &mut Frontier,
    work: &mut Work,
) -> Option<Nearest> {
    // Every voxel within the margin overlaps the cylinder's bounds grown by the margin. The
    // walk looks a little farther (MARGIN_SLACK) so that rounding in a bound, or a region edge
    // on a cell boundary, never drops a voxel at exactly the margin; the certified distance
    // decides what is within it.
    let reach = margin + MARGIN_SLACK;
    let (min, max) = cylinder.bounds();
    let grow = Vector3::repeat(reach);
    let region = map.search_region(&Aabb {
        min: min - grow,
        max: max + grow,
    })?;
    let root = map.occupied_start(&region)?;
    let mut cut = Cut {
        bound: Bound {
            limit: reach,
            inclusive: true,
        },
        tied: f64::INFINITY,
    };
    let (lower, separation) = cylinder.lower_bound(&root.occupied);
    if !cut.admits(lower) {
        return None;
    }
    frontier.push(
        lower,
        Waiting {
            node: root,
            refined: true,
            separation,
        },
    );
    let mut best: Option<Nearest> = None;
    // The direction of the best pair so far, which bounds every node at the cost of a dot product.
    let mut best_separation: Option<Separation> = None;
    while let Some(Pending { lower, index, .. }) = frontier.heap.pop() {
        if !cut.admits(lower) {
            break;
        }
        let Waiting {
            node,
            refined,
            separation,
        } = frontier.nodes[index as usize];
        // The best pair may have been found after the node was pushed: its direction bounds the
        // node for a dot product.
        let lower = raised(lower, [&best_separation], &node.occupied);
        if !cut.admits(lower) {
            continue;
        }
        // A node is bounded when pushed on its cube within its parent's box, by its parent's
        // direction; its children are read and its own (dearer) bound computed only when it
        // comes first, and it waits again if that bound puts it behind.
        let (node, separation) = if refined {
            (node, separation)
        } else {
            let Some(node) = map.read_children(&node, &region) else {
                continue;
            };
            let lower = raised(lower, [&best_separation], &node.occupied);
            let (own, separation) = cylinder.lower_bound(&node.occupied);
            let lower = lower.max(own);
            if !cut.admits(lower) {
                continue;
            }
            frontier.nodes[index as usize] = Waiting {
                node,
                refined: true,
                separation,
            };
            if frontier.heap.peek().is_some_and(|next| next.lower < lower) {
                frontier.push_again(lower, index);
                continue;
            }
            (node, separation)
        };
        if node.is_leaf {
            let voxel = map.voxel(&node);
            if !accept(&voxel) {
                continue;
            }
            work.reached += 1;
            if let Some(pair) = cylinder.pair(&voxel.center, voxel.size, cut.bound.limit, cut.bound)
            {
                cut.found(pair.distance);
                best = Some(Nearest { pair, voxel });
                if pair.in_collision {
                    break;
                }
                best_separation = cylinder.separation(&pair);
            }
            continue;
        }
        work.opened += 1;
        map.occupied_children(&node, |child| {
            // Without a direction to bound it by (near the start, where the node held the
            // cylinder), a child's own bound on its box gives one; it is read, as every child,
            // only when it comes first (reading each child near the start, where a large margin
            // keeps many, costs more than it saves).
            let lower = if separation.is_none() && best_separation.is_none() {
                cylinder.lower_bound(&child.occupied).0
            } else {
                raised(0.0, [&separation, &best_separation], &child.occupied)
            };
            if cut.admits(lower) {
                frontier.push(
                    lower,
                    Waiting {
                        node: child,
                        refined: false,
                        separation: None,
                    },
                );
            }
        });
    }
    // A node dropped as a tie may hold a voxel nearer than the best pair by less than TIE: the
    // distance reported is never above its bound.
    best.map(|mut nearest| {
        nearest.pair.distance = nearest.pair.distance.min(cut.tied);
        nearest
    })
}

/// `lower` raised to the bounds that `separations` (those known) give a box.
fn raised<const N: usize>(lower: f64, separations: [&Option<Separation>; N], bounds: &Aabb) -> f64 {
    separations
        .into_iter()
        .flatten()
        .map(|s| s.lower_bound(bounds))
        .fold(lower, f64::max)
}

/// What a node's bound must beat to be opened.
struct Cut {
    /// The margin (inclusive) until a pair is found (`found`), then the best pair's distance
    /// (exclusive): a bound must lie `TIE` below it.
    bound: Bound,
    /// The least bound of the nodes dropped within `TIE` of the best pair's distance.
    tied: f64,
}

impl Cut {
    /// A pair at `distance` is the best so far.
    fn found(&mut self, distance: f64) {
        self.bound = Bound {
            limit: distance,
            inclusive: false,
        };
    }

    /// Whether a node with this lower bound is opened; one dropped as a tie is remembered.
    fn admits(&mut self, lower: f64) -> bool {
        let tie = if self.bound.inclusive { 0.0 } else { TIE };
        if self.bound.admits(lower + tie) {
            return true;
        }
        if self.bound.admits(lower) {
            self.tied = self.tied.min(lower);
        }
        false
    }
}
