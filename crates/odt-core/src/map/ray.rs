//! OctoMap's `computeRayKeys` (Amanatides & Woo's 3D DDA) with its exact float/double arithmetic,
//! so that the cells a ray clears are the cells OctoMap clears.

use nalgebra::Point3;

use super::key::{Grid, Key};

/// OctoMap's `Vector3::norm`: the squared length summed in float, the root taken in double.
pub(crate) fn norm(v: [f32; 3]) -> f64 {
    f64::from(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

pub(crate) fn sub(a: &Point3<f32>, b: &Point3<f32>) -> [f32; 3] {
    [a.x - b.x, a.y - b.y, a.z - b.z]
}

/// The end of a ray cut at `max_range` (OctoMap: `origin + direction.normalized() * (float)
/// maxrange`, all in float).
pub(crate) fn truncate(origin: &Point3<f32>, end: &Point3<f32>, max_range: f64) -> Point3<f32> {
    let mut direction = sub(end, origin);
    let length = norm(direction);
    if length > 0.0 {
        let length = length as f32;
        for d in &mut direction {
            *d /= length;
        }
    }
    let range = max_range as f32;
    Point3::new(
        origin.x + direction[0] * range,
        origin.y + direction[1] * range,
        origin.z + direction[2] * range,
    )
}

/// How a walk names its cells: a label per cell, and the change of label of a unit step along
/// each axis (added with wrapping), so that a step is one addition whatever the naming.
pub(crate) trait CellLabels {
    fn label(&self, key: Key) -> Option<u64>;
    fn stride(&self, axis: usize) -> u64;
}

/// Cells named by their packed keys (`Key::packed`).
pub(crate) struct PackedKeys;

impl CellLabels for PackedKeys {
    fn label(&self, key: Key) -> Option<u64> {
        Some(key.packed())
    }

    fn stride(&self, axis: usize) -> u64 {
        1 << (16 * axis)
    }
}

/// How a ray begins.
pub(crate) enum RayStart {
    /// An end is outside the tree: OctoMap casts nothing.
    Outside,
    /// An end has no label in the naming asked for.
    Unlabelled,
    /// Both ends in one cell: no free cell.
    SameCell,
    /// The ends are in different cells but the ray has no direction in single precision (its
    /// squared length underflows to zero): OctoMap's walk never reaches the end and never stops
    /// (it exhausts memory and crashes). Skipped, and counted by the caller.
    Degenerate,
    /// The origin's label, then the walk through the others.
    Walk(u64, RayWalk),
}

/// The state of OctoMap's DDA between two steps. Kept in scalars (no indexing) so that a loop
/// over several walks stays in registers and its steps overlap in the processor.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RayWalk {
    t0: f64,
    t1: f64,
    t2: f64,
    d0: f64,
    d1: f64,
    d2: f64,
    /// Each axis's step as an addition to the label.
    s0: u64,
    s1: u64,
    s2: u64,
    current: u64,
    end: u64,
    length: f64,
    /// Steps the walk may still take: no more than the cells between its ends' cells along each
    /// axis, plus one per axis for rounding. A walk of OctoMap's arithmetic never needs them all
    /// (it enters a cell only across a border that lies within the ray's length); the bound makes
    /// every walk end whatever the floats do.
    left: u64,
}

impl RayWalk {
    /// A walk that stands still in its end's cell (for an unused lane).
    #[cfg(target_arch = "x86_64")]
    fn idle() -> Self {
        RayWalk {
            t0: 0.0,
            t1: 0.0,
            t2: 0.0,
            d0: 0.0,
            d1: 0.0,
            d2: 0.0,
            s0: 0,
            s1: 0,
            s2: 0,
            current: 0,
            end: 0,
            length: 0.0,
            left: 0,
        }
    }

    /// OctoMap's initialisation, with its float and double roundings.
    #[inline]
    pub(crate) fn start(
        grid: &Grid,
        origin: &Point3<f32>,
        end: &Point3<f32>,
        labels: &impl CellLabels,
    ) -> RayStart {
        let (Some(key_origin), Some(key_end)) = (grid.key_of(origin), grid.key_of(end)) else {
            return RayStart::Outside;
        };
        if key_origin == key_end {
            return RayStart::SameCell;
        }
        let (Some(label_origin), Some(label_end)) =
            (labels.label(key_origin), labels.label(key_end))
        else {
            return RayStart::Unlabelled;
        };
        let mut direction = sub(end, origin);
        let length = norm(direction) as f32;
        if !(length > 0.0 && length.is_finite()) {
            return RayStart::Degenerate;
        }
        let left = (0..3)
            .map(|axis| u64::from(key_origin.0[axis].abs_diff(key_end.0[axis])) + 1)
            .sum();
        for d in &mut direction {
            *d /= length;
        }
        let origin = [origin.x, origin.y, origin.z];
        let resolution = grid.resolution();
        let mut step = [0u64; 3];
        let mut t_max = [f64::MAX; 3];
        let mut t_delta = [f64::MAX; 3];
        for axis in 0..3 {
            let sign: i32 = if direction[axis] > 0.0 {
                1
            } else if direction[axis] < 0.0 {
                -1
            } else {
                0
            };
            if sign != 0 {
                let stride = labels.stride(axis);
                step[axis] = if sign > 0 {
                    stride
                } else {
                    stride.wrapping_neg()
                };
                let mut border = grid.axis_center(key_origin.0[axis]);
                border += f64::from((f64::from(sign) * resolution * 0.5) as f32);
                t_max[axis] = (border - f64::from(origin[axis])) / f64::from(direction[axis]);
                t_delta[axis] = resolution / f64::from(direction[axis].abs());
            }
        }
        RayStart::Walk(
            label_origin,
            RayWalk {
                t0: t_max[0],
                t1: t_max[1],
                t2: t_max[2],
                d0: t_delta[0],
                d1: t_delta[1],
                d2: t_delta[2],
                s0: step[0],
                s1: step[1],
                s2: step[2],
                current: label_origin,
                end: label_end,
                length: f64::from(length),
                left,
            },
        )
    }

    /// The next free cell, or `None` when the walk has reached the end's cell, passed the ray's
    /// length or taken all the steps it may.
    #[inline(always)]
    pub(crate) fn step(&mut self) -> Option<u64> {
        if self.left == 0 {
            return None;
        }
        self.left -= 1;
        // OctoMap's choice: the smallest tMax, ties to the later axis; adding 0 to the axes not
        // chosen changes nothing, and avoids unpredictable branches.
        let x_before_y = self.t0 < self.t1;
        let pick0 = x_before_y & (self.t0 < self.t2);
        let pick1 = !x_before_y & (self.t1 < self.t2);
        let pick2 = !(pick0 | pick1);
        let mask = |pick: bool| 0u64.wrapping_sub(u64::from(pick));
        let (m0, m1, m2) = (mask(pick0), mask(pick1), mask(pick2));
        // Labels are sums over the axes; a walk stays within a cell of its ends' box, which the
        // labelling covers.
        self.current = self
            .current
            .wrapping_add(self.s0 & m0 | self.s1 & m1 | self.s2 & m2);
        // Masking the bits of tDelta (to +0.0 when not chosen) keeps the compiler from branching.
        self.t0 += f64::from_bits(self.d0.to_bits() & m0);
        self.t1 += f64::from_bits(self.d1.to_bits() & m1);
        self.t2 += f64::from_bits(self.d2.to_bits() & m2);
        if self.current == self.end {
            return None;
        }
        // Accumulated rounding can step past the end's cell: stop once beyond the ray's length.
        let nearest = if self.t1 < self.t0 { self.t1 } else { self.t0 };
        let nearest = if self.t2 < nearest { self.t2 } else { nearest };
        (nearest <= self.length).then_some(self.current)
    }
}

/// Cells a scalar walk takes between two rounds of marking: the stepping loop makes no calls, so
/// that its state stays in registers (a call would spill it on every step).
const BURST: usize = 64;

/// Where the cells of walks go: a burst at a time, so that marking runs in a loop of its own
/// with its state in registers.
pub(crate) trait CellMarks {
    /// A label no walk reaches, which a burst holds for a lane that took no step: marking it
    /// changes no cell (a spare cell of a grid, say), so that marking needs no test for it.
    fn no_cell(&self) -> u64;

    /// Marks every cell of `cells`.
    fn mark(&mut self, cells: &[u64]);
}

/// Walks every ray of `walks` to its end and gives each cell it passes to `marks`. Where the
/// processor has AVX2, eight walks go side by side in the lanes of two groups of registers: the
/// steps of one walk depend on each other, those of eight walks do not. Each lane computes
/// exactly what `RayWalk::step` computes.
pub(crate) fn walk_all(walks: impl Iterator<Item = RayWalk>, marks: &mut impl CellMarks) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2, checked just above.
        unsafe { lanes::walk_eight(walks, marks) };
        return;
    }
    for walk in walks {
        walk_one(walk, marks);
    }
}

fn walk_one(mut walk: RayWalk, marks: &mut impl CellMarks) {
    let mut burst = [0u64; BURST];
    loop {
        let mut len = 0;
        while len < BURST {
            match walk.step() {
                Some(cell) => {
                    burst[len] = cell;
                    len += 1;
                }
                None => break,
            }
        }
        marks.mark(&burst[..len]);
        if len < BURST {
            return;
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod lanes {
    use std::arch::x86_64::*;

    use super::{CellMarks, RayWalk};

    /// Groups of four lanes, one AVX2 register per field and group.
    const GROUPS: usize = 2;
    const LANES: usize = 4 * GROUPS;
    /// Rounds of a step in every lane between two rounds of marking.
    const ROUNDS: usize = 16;

    /// The lanes' walks, field by field, while they are out of the registers.
    #[repr(C, align(32))]
    #[derive(Default)]
    struct Lanes {
        t0: [f64; LANES],
        t1: [f64; LANES],
        t2: [f64; LANES],
        d0: [f64; LANES],
        d1: [f64; LANES],
        d2: [f64; LANES],
        length: [f64; LANES],
        s0: [u64; LANES],
        s1: [u64; LANES],
        s2: [u64; LANES],
        current: [u64; LANES],
        end: [u64; LANES],
        /// Steps left; 0 once the walk has ended.
        left: [u64; LANES],
    }

    impl Lanes {
        /// Puts `walk` into `lane`. A lane without a walk stands still in its end's cell, so
        /// that it marks nothing.
        fn set(&mut self, lane: usize, walk: Option<RayWalk>) {
            let w = walk.unwrap_or(RayWalk::idle());
            self.t0[lane] = w.t0;
            self.t1[lane] = w.t1;
            self.t2[lane] = w.t2;
            self.d0[lane] = w.d0;
            self.d1[lane] = w.d1;
            self.d2[lane] = w.d2;
            self.length[lane] = w.length;
            self.s0[lane] = w.s0;
            self.s1[lane] = w.s1;
            self.s2[lane] = w.s2;
            self.current[lane] = w.current;
            self.end[lane] = w.end;
            self.left[lane] = w.left;
        }
    }

    /// One group's registers.
    struct Group {
        t0: __m256d,
        t1: __m256d,
        t2: __m256d,
        /// The smallest of `t0`, `t1`, `t2`.
        nearest: __m256d,
        d0: __m256d,
        d1: __m256d,
        d2: __m256d,
        length: __m256d,
        s0: __m256i,
        s1: __m256i,
        s2: __m256i,
        current: __m256i,
        end: __m256i,
        left: __m256i,
    }

    /// Group `g`'s lanes into registers.
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn load(lanes: &Lanes, g: usize) -> Group {
        // SAFETY (both): `g < GROUPS`, so four lanes from `4 g` lie in the arrays, which the
        // struct's alignment and their 32-byte sizes align to 32 bytes.
        let f = |a: &[f64; LANES]| unsafe { _mm256_load_pd(a.as_ptr().add(4 * g)) };
        let i = |a: &[u64; LANES]| unsafe { _mm256_load_si256(a.as_ptr().add(4 * g).cast()) };
        let (t0, t1, t2) = (f(&lanes.t0), f(&lanes.t1), f(&lanes.t2));
        Group {
            t0,
            t1,
            t2,
            nearest: _mm256_min_pd(t2, _mm256_min_pd(t1, t0)),
            d0: f(&lanes.d0),
            d1: f(&lanes.d1),
            d2: f(&lanes.d2),
            length: f(&lanes.length),
            s0: i(&lanes.s0),
            s1: i(&lanes.s1),
            s2: i(&lanes.s2),
            current: i(&lanes.current),
            end: i(&lanes.end),
            left: i(&lanes.left),
        }
    }

    /// The state a group's steps change, back into the lanes.
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn store(lanes: &mut Lanes, g: usize, group: &Group) {
        // SAFETY: as in `load`.
        unsafe {
            _mm256_store_pd(lanes.t0.as_mut_ptr().add(4 * g), group.t0);
            _mm256_store_pd(lanes.t1.as_mut_ptr().add(4 * g), group.t1);
            _mm256_store_pd(lanes.t2.as_mut_ptr().add(4 * g), group.t2);
            _mm256_store_si256(lanes.current.as_mut_ptr().add(4 * g).cast(), group.current);
            _mm256_store_si256(lanes.left.as_mut_ptr().add(4 * g).cast(), group.left);
        }
    }

    /// One step of a group's four walks, as `RayWalk::step` takes it: the cells to mark,
    /// `no_cell_label` where a walk reached its end's cell or passed the ray's length, or had ended
    /// before (no steps left). A walk that ends there is left with no steps.
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn step(group: &mut Group, no_cell_label: __m256i) -> __m256i {
        let ended = _mm256_cmpeq_epi64(group.left, _mm256_setzero_si256());
        // `RayWalk::step`'s choice, the smallest tMax with ties to the later axis, by equality
        // with the smallest: the values are finite (a ray's tDelta is at most the resolution
        // over the smallest float, and a walk takes at most 3 x 2^16 steps), so no NaN makes
        // the two differ.
        let pick2 = _mm256_cmp_pd::<_CMP_EQ_OQ>(group.t2, group.nearest);
        let pick1 = _mm256_andnot_pd(pick2, _mm256_cmp_pd::<_CMP_EQ_OQ>(group.t1, group.nearest));
        let pick0 = _mm256_andnot_pd(
            _mm256_or_pd(pick1, pick2),
            _mm256_castsi256_pd(_mm256_set1_epi64x(-1)),
        );
        let advance = _mm256_blendv_epi8(
            _mm256_blendv_epi8(group.s0, group.s1, _mm256_castpd_si256(pick1)),
            group.s2,
            _mm256_castpd_si256(pick2),
        );
        group.current = _mm256_add_epi64(group.current, advance);
        group.t0 = _mm256_add_pd(group.t0, _mm256_and_pd(group.d0, pick0));
        group.t1 = _mm256_add_pd(group.t1, _mm256_and_pd(group.d1, pick1));
        group.t2 = _mm256_add_pd(group.t2, _mm256_and_pd(group.d2, pick2));
        group.nearest = _mm256_min_pd(group.t2, _mm256_min_pd(group.t1, group.t0));
        let reached = _mm256_cmpeq_epi64(group.current, group.end);
        let beyond = _mm256_castpd_si256(_mm256_cmp_pd::<_CMP_NLE_UQ>(group.nearest, group.length));
        let no_cell = _mm256_or_si256(_mm256_or_si256(reached, beyond), ended);
        group.left =
            _mm256_andnot_si256(no_cell, _mm256_sub_epi64(group.left, _mm256_set1_epi64x(1)));
        _mm256_blendv_epi8(group.current, no_cell_label, no_cell)
    }

    /// Eight walks in the lanes of two groups of AVX2 registers; a lane whose walk ends takes
    /// the next one.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn walk_eight(
        mut walks: impl Iterator<Item = RayWalk>,
        marks: &mut impl CellMarks,
    ) {
        let mut lanes = Lanes::default();
        // Bit i: lane i has a walk.
        let mut active = 0i32;
        for lane in 0..LANES {
            let walk = walks.next();
            active |= i32::from(walk.is_some()) << lane;
            lanes.set(lane, walk);
        }
        let mut burst = [[0u64; LANES]; ROUNDS];
        let no_cell = _mm256_set1_epi64x(marks.no_cell() as i64);
        while active != 0 {
            // SAFETY (all below): AVX2 is enabled here; group g's store writes lanes 4 g to
            // 4 g + 3 of a row of `LANES`.
            // A lane whose walk ends idles to the end of the burst: refilling it at once would
            // cost a branch the processor cannot predict, and the lanes' reload, every few steps.
            let mut groups: [Group; GROUPS] = std::array::from_fn(|g| unsafe { load(&lanes, g) });
            for row in &mut burst {
                for (g, group) in groups.iter_mut().enumerate() {
                    let cells = unsafe { step(group, no_cell) };
                    unsafe { _mm256_storeu_si256(row.as_mut_ptr().add(4 * g).cast(), cells) };
                }
            }
            marks.mark(burst.as_flattened());
            for (g, group) in groups.iter().enumerate() {
                unsafe { store(&mut lanes, g, group) };
            }
            for lane in 0..LANES {
                if active >> lane & 1 == 1 && lanes.left[lane] == 0 {
                    let walk = walks.next();
                    if walk.is_none() {
                        active &= !(1 << lane);
                    }
                    lanes.set(lane, walk);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Labels of packed keys stay far below it.
    const NO_CELL: u64 = u64::MAX;

    impl CellMarks for Vec<u64> {
        fn no_cell(&self) -> u64 {
            NO_CELL
        }

        fn mark(&mut self, cells: &[u64]) {
            self.extend(cells.iter().filter(|c| **c != NO_CELL));
        }
    }

    fn unpack(packed: u64) -> Key {
        Key([packed as u16, (packed >> 16) as u16, (packed >> 32) as u16])
    }

    /// Calls `free` with the packed key (`Key::packed`) of every cell the ray from `origin` to `end`
    /// passes through, the origin's cell included and the end's cell excluded, in order. Returns
    /// false (and calls nothing) when either point is outside the tree.
    fn for_each_ray_cell(
        grid: &Grid,
        origin: &Point3<f32>,
        end: &Point3<f32>,
        mut free: impl FnMut(u64),
    ) -> bool {
        match RayWalk::start(grid, origin, end, &PackedKeys) {
            RayStart::Outside | RayStart::Unlabelled | RayStart::Degenerate => false,
            RayStart::SameCell => true,
            RayStart::Walk(first, mut walk) => {
                free(first);
                while let Some(cell) = walk.step() {
                    free(cell);
                }
                true
            }
        }
    }

    #[test]
    fn eight_lanes_walk_exactly_as_one_walk_at_a_time() {
        let grid = Grid::new(0.05);
        let origin = Point3::new(0.013f32, -0.021, 0.007);
        let mut random = crate::random::SplitMix64(0x9e37_79b9);
        let mut coordinate = || (random.unit() as f32 - 0.5) * 6.0;
        let walks: Vec<RayWalk> = (0..3000)
            .filter_map(|i| {
                // Axis-aligned and diagonal rays among random ones.
                let end = match i % 10 {
                    0 => Point3::new(coordinate(), origin.y, origin.z),
                    1 => {
                        let c = coordinate();
                        Point3::new(c, c, c)
                    }
                    _ => Point3::new(coordinate(), coordinate(), coordinate()),
                };
                match RayWalk::start(&grid, &origin, &end, &PackedKeys) {
                    RayStart::Walk(_, walk) => Some(walk),
                    _ => None,
                }
            })
            .collect();
        let mut one_by_one = Vec::new();
        for walk in &walks {
            walk_one(*walk, &mut one_by_one);
        }
        let mut together = Vec::new();
        walk_all(walks.iter().copied(), &mut together);
        assert!(one_by_one.len() > 100_000);
        one_by_one.sort_unstable();
        together.sort_unstable();
        assert_eq!(one_by_one, together);
    }

    #[test]
    fn a_ray_without_direction_is_degenerate_not_walked() {
        // Across the corner of four cells, 1e-30 m from the origin: the squared length
        // underflows in float. OctoMap's walk never ends on it.
        let grid = Grid::new(0.1);
        let origin = Point3::new(0.0f32, 0.0, 0.0);
        let end = Point3::new(-1e-30f32, -1e-30, 0.0);
        assert!(matches!(
            RayWalk::start(&grid, &origin, &end, &PackedKeys),
            RayStart::Degenerate
        ));
    }

    #[test]
    fn walks_end_before_their_step_bound() {
        // The bound (the cells between the ends' cells, plus one per axis) cuts no walk of
        // OctoMap's arithmetic: every walk ends in the end's cell or past the ray's length with
        // steps left, rays ending on or near cell borders included.
        let mut random = crate::random::SplitMix64(0x5eed);
        for resolution in [0.01, 0.05, 0.1] {
            let grid = Grid::new(resolution);
            for i in 0..20_000 {
                let mut coordinate = |scale: f64| {
                    let c = (random.unit() - 0.5) * scale;
                    // Every third coordinate on a cell border, give or take a rounding.
                    if i % 3 == 0 {
                        ((c / resolution).round() * resolution) as f32
                    } else {
                        c as f32
                    }
                };
                let origin = Point3::new(coordinate(2.0), coordinate(2.0), coordinate(2.0));
                let end = Point3::new(coordinate(8.0), coordinate(8.0), coordinate(8.0));
                let RayStart::Walk(_, mut walk) = RayWalk::start(&grid, &origin, &end, &PackedKeys)
                else {
                    continue;
                };
                let mut steps = 0u64;
                while walk.step().is_some() {
                    steps += 1;
                }
                assert!(
                    walk.left > 0 || walk.current == walk.end,
                    "the walk from {origin:?} to {end:?} at {resolution} m was cut after {steps} steps"
                );
            }
        }
    }

    #[test]
    fn axis_ray_clears_the_cells_between() {
        let grid = Grid::new(0.1);
        let mut cells = Vec::new();
        let ok = for_each_ray_cell(
            &grid,
            &Point3::new(0.05, 0.05, 0.05),
            &Point3::new(0.55, 0.05, 0.05),
            |k| cells.push(unpack(k).0[0]),
        );
        assert!(ok);
        assert_eq!(cells, vec![32768, 32769, 32770, 32771, 32772]);
    }

    #[test]
    fn same_cell_and_outside_rays() {
        let grid = Grid::new(0.1);
        let mut n = 0;
        let p = Point3::new(0.01, 0.02, 0.03);
        assert!(for_each_ray_cell(
            &grid,
            &p,
            &Point3::new(0.02, 0.03, 0.04),
            |_| n += 1
        ));
        assert_eq!(n, 0);
        assert!(!for_each_ray_cell(
            &grid,
            &p,
            &Point3::new(1e6, 0.0, 0.0),
            |_| n += 1
        ));
        assert!(!for_each_ray_cell(
            &grid,
            &p,
            &Point3::new(f32::NAN, 0.0, 0.0),
            |_| n += 1
        ));
        assert_eq!(n, 0);
    }

    #[test]
    fn diagonal_ray_cells_are_face_neighbours() {
        let grid = Grid::new(0.05);
        let mut cells: Vec<Key> = Vec::new();
        let origin = Point3::new(0.013, -0.2, 0.31);
        let end = Point3::new(1.7, 0.9, -0.45);
        assert!(for_each_ray_cell(&grid, &origin, &end, |k| cells.push(unpack(k))));
        assert_eq!(cells[0], grid.key_of(&origin).unwrap());
        for pair in cells.windows(2) {
            let d: i32 = (0..3)
                .map(|a| (i32::from(pair[0].0[a]) - i32::from(pair[1].0[a])).abs())
                .sum();
            assert_eq!(d, 1);
        }
        // The walk ends at the end's cell or just before it (OctoMap stops a walk that rounding
        // carried past the ray's length).
        let last = cells[cells.len() - 1];
        let key_end = grid.key_of(&end).unwrap();
        let d: i32 = (0..3)
            .map(|a| (i32::from(last.0[a]) - i32::from(key_end.0[a])).abs())
            .sum();
        assert!((1..=2).contains(&d), "{d}");
    }
}
