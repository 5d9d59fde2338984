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
    /// A walk that stands still (for an unused lane).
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

/// Cells a scalar walk takes between two rounds of marking: its loop makes no calls, so that its
/// state stays in registers (a call would spill it on every step).
const BURST: usize = 64;

/// Walks every ray of `walks` to its end and gives each cell it passes to `mark`. Where the
/// processor has AVX2, four walks go side by side in the lanes of its registers: the steps of one
/// walk depend on each other, those of four walks do not. Each lane computes exactly what
/// `RayWalk::step` computes.
pub(crate) fn walk_all(walks: impl Iterator<Item = RayWalk>, mark: &mut impl FnMut(u64)) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2, checked just above.
        unsafe { lanes::walk_four(walks, mark) };
        return;
    }
    for walk in walks {
        walk_one(walk, mark);
    }
}

fn walk_one(mut walk: RayWalk, mark: &mut impl FnMut(u64)) {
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
        for &cell in &burst[..len] {
            mark(cell);
        }
        if len < BURST {
            return;
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod lanes {
    use std::arch::x86_64::*;

    use super::RayWalk;

    /// Four walks in the lanes of AVX2 registers; a lane whose walk ends takes the next one.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn walk_four(
        mut walks: impl Iterator<Item = RayWalk>,
        mark: &mut impl FnMut(u64),
    ) {
        // The lanes' state as arrays, loaded into registers between refills.
        let mut state: [Option<RayWalk>; 4] = [None; 4];
        for lane in &mut state {
            *lane = walks.next();
        }
        let all = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
        while state.iter().any(Option::is_some) {
            // Inactive lanes get a walk that is never stepped into the bursts (their results are
            // ignored); any finite values do.
            let lane = |i: usize| state[i].unwrap_or(RayWalk::idle());
            let get = |f: fn(&RayWalk) -> f64| {
                _mm256_set_pd(f(&lane(3)), f(&lane(2)), f(&lane(1)), f(&lane(0)))
            };
            let get_int = |f: fn(&RayWalk) -> u64| {
                _mm256_set_epi64x(
                    f(&lane(3)) as i64,
                    f(&lane(2)) as i64,
                    f(&lane(1)) as i64,
                    f(&lane(0)) as i64,
                )
            };
            let mut t0 = get(|w| w.t0);
            let mut t1 = get(|w| w.t1);
            let mut t2 = get(|w| w.t2);
            let d0 = get(|w| w.d0);
            let d1 = get(|w| w.d1);
            let d2 = get(|w| w.d2);
            let length = get(|w| w.length);
            let mut current = get_int(|w| w.current);
            let end = get_int(|w| w.end);
            let s0 = get_int(|w| w.s0);
            let s1 = get_int(|w| w.s1);
            let s2 = get_int(|w| w.s2);
            let mut left = get_int(|w| w.left);
            let one = _mm256_set1_epi64x(1);
            let none_left = _mm256_setzero_si256();
            let active = (0..4).fold(0i32, |m, i| m | (i32::from(state[i].is_some()) << i));
            let mut cells = [0u64; 4];
            let ended = loop {
                left = _mm256_sub_epi64(left, one);
                let x_before_y = _mm256_cmp_pd::<_CMP_LT_OQ>(t0, t1);
                let pick0 = _mm256_and_pd(x_before_y, _mm256_cmp_pd::<_CMP_LT_OQ>(t0, t2));
                let pick1 = _mm256_andnot_pd(x_before_y, _mm256_cmp_pd::<_CMP_LT_OQ>(t1, t2));
                let pick2 = _mm256_andnot_pd(_mm256_or_pd(pick0, pick1), all);
                let step = _mm256_or_si256(
                    _mm256_or_si256(
                        _mm256_and_si256(s0, _mm256_castpd_si256(pick0)),
                        _mm256_and_si256(s1, _mm256_castpd_si256(pick1)),
                    ),
                    _mm256_and_si256(s2, _mm256_castpd_si256(pick2)),
                );
                current = _mm256_add_epi64(current, step);
                t0 = _mm256_add_pd(t0, _mm256_and_pd(d0, pick0));
                t1 = _mm256_add_pd(t1, _mm256_and_pd(d1, pick1));
                t2 = _mm256_add_pd(t2, _mm256_and_pd(d2, pick2));
                let reached = _mm256_castsi256_pd(_mm256_cmpeq_epi64(current, end));
                let nearest = _mm256_min_pd(t2, _mm256_min_pd(t1, t0));
                let beyond = _mm256_cmp_pd::<_CMP_NLE_UQ>(nearest, length);
                let done = _mm256_movemask_pd(_mm256_or_pd(reached, beyond)) & active;
                // A lane that took its last step keeps its cell and ends, as `RayWalk::step`
                // does on its next call.
                let spent =
                    _mm256_movemask_pd(_mm256_castsi256_pd(_mm256_cmpeq_epi64(left, none_left)))
                        & active;
                _mm256_storeu_si256(cells.as_mut_ptr().cast(), current);
                for (i, cell) in cells.iter().enumerate() {
                    if (active & !done) >> i & 1 == 1 {
                        mark(*cell);
                    }
                }
                if done | spent != 0 {
                    break done | spent;
                }
            };
            // Back into the arrays: the lanes still walking keep their state; the ended ones take
            // the next walks.
            let store = |v: __m256d| {
                let mut out = [0f64; 4];
                _mm256_storeu_pd(out.as_mut_ptr(), v);
                out
            };
            let (t0, t1, t2) = (store(t0), store(t1), store(t2));
            let mut steps_left = [0u64; 4];
            _mm256_storeu_si256(steps_left.as_mut_ptr().cast(), left);
            _mm256_storeu_si256(cells.as_mut_ptr().cast(), current);
            for i in 0..4 {
                let Some(walk) = &mut state[i] else { continue };
                if ended >> i & 1 == 1 {
                    state[i] = walks.next();
                } else {
                    walk.t0 = t0[i];
                    walk.t1 = t1[i];
                    walk.t2 = t2[i];
                    walk.current = cells[i];
                    walk.left = steps_left[i];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn four_lanes_walk_exactly_as_one_walk_at_a_time() {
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
            walk_one(*walk, &mut |cell| one_by_one.push(cell));
        }
        let mut together = Vec::new();
        walk_all(walks.iter().copied(), &mut |cell| together.push(cell));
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
