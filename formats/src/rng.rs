//! A small seeded generator (SplitMix64) for everything the project draws
//! at random (the data order, the metrics' surface samples, benchmark
//! workloads, fuzzing): stable across platforms, crate versions and thread
//! counts, so a seed names one sequence.

/// SplitMix64 (Steele, Lea, Flood 2014).
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// A generator whose state is `seed` mixed once (the example data's zoo,
    /// whose objects' seeds are small, close integers): the same numbers as
    /// the zoo's former generator, so `data/example` keeps its bytes.
    pub fn mixed(seed: u64) -> Self {
        let mut g = Self(seed);
        Self(g.next_u64().wrapping_add(0x9e37_79b9_7f4a_7c15))
    }

    /// A generator for one purpose of one epoch: the streams of different
    /// `(seed, epoch, purpose)` do not overlap in practice.
    pub fn for_epoch(seed: u64, epoch: u64, purpose: u64) -> Self {
        let mut g = Self(seed ^ 0x9e37_79b9_7f4a_7c15);
        let a = g.next_u64();
        Self(a ^ epoch.wrapping_mul(0xbf58_476d_1ce4_e5b9) ^ purpose.wrapping_mul(0x94d0_49bb_1331_11eb))
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1) (the top 53 bits).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [a, b).
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next_f64()
    }

    /// Uniform in `0..n` (`n > 0`), by rejection so that it is unbiased.
    pub fn below(&mut self, n: usize) -> usize {
        let n = n as u64;
        let zone = u64::MAX - u64::MAX % n;
        loop {
            let v = self.next_u64();
            if v < zone {
                return (v % n) as usize;
            }
        }
    }

    /// Fisher-Yates shuffle.
    pub fn shuffle<T>(&mut self, items: &mut [T]) {
        for i in (1..items.len()).rev() {
            let j = self.below(i + 1);
            items.swap(i, j);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_values_and_the_mixed_start() {
        // The first outputs of the reference splitmix64 seeded with 0.
        let mut g = SplitMix64::new(0);
        assert_eq!((g.next_u64(), g.next_u64()), (0xE220_A839_7B1D_CDAF, 0x6E78_9E6A_A1B9_65F4));
        // mixed(seed) starts where splitmix64(seed) + gamma is, as the zoo did.
        let m = SplitMix64::mixed(7);
        assert_eq!(m.0, SplitMix64::new(7).next_u64().wrapping_add(0x9e37_79b9_7f4a_7c15));
    }

    #[test]
    fn reproducible_and_a_permutation() {
        let mut a: Vec<usize> = (0..50).collect();
        let mut b = a.clone();
        SplitMix64::for_epoch(7, 3, 0).shuffle(&mut a);
        SplitMix64::for_epoch(7, 3, 0).shuffle(&mut b);
        assert_eq!(a, b);
        let mut c = (0..50).collect::<Vec<_>>();
        SplitMix64::for_epoch(7, 4, 0).shuffle(&mut c);
        assert_ne!(a, c);
        a.sort();
        assert_eq!(a, (0..50).collect::<Vec<_>>());
        // Known first value of SplitMix64(0).
        assert_eq!(SplitMix64::new(0).next_u64(), 0xe220_a839_7b1d_cdaf);
    }
}
