//! Seeded random numbers: CAD sampling draws from them, and the tests' random inputs too.

/// A small, well-mixed seeded generator (Steele et al.'s SplitMix64): the same seed gives the
/// same samples on every machine and version.
pub(crate) struct SplitMix64(pub(crate) u64);

impl SplitMix64 {
    pub(crate) fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// `len` random bytes.
    #[cfg(test)]
    pub(crate) fn bytes(&mut self, len: usize) -> Vec<u8> {
        (0..len).map(|_| self.next() as u8).collect()
    }

    /// Uniform in [0, 1).
    pub(crate) fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::SplitMix64;

    #[test]
    fn seeded_samples_repeat() {
        let mut a = SplitMix64(7);
        let mut b = SplitMix64(7);
        assert!((0..100).all(|_| a.next() == b.next()));
        let u = SplitMix64(1).unit();
        assert!((0.0..1.0).contains(&u));
    }
}
