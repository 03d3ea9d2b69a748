//! Deterministic pseudo-random numbers from splitmix64 (Steele, Lea, Flood
//! 2014), written here so the zoo never depends on an RNG crate's version.

/// One splitmix64 step: a bijective 64-bit mix of `x + golden gamma`.
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A stream of uniform numbers seeded per object.
#[derive(Debug, Clone)]
pub struct Stream(u64);

impl Stream {
    /// A stream whose values depend only on `seed`.
    pub fn new(seed: u64) -> Self {
        Self(splitmix64(seed))
    }

    /// Next value, uniform in [0, 1) with 53 bits.
    pub fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        (splitmix64(self.0) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Next value, uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix_reference_values() {
        // First outputs of the reference splitmix64 generator seeded with 0.
        let mut s = 0u64;
        let mut next = || {
            let v = splitmix64(s);
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            v
        };
        assert_eq!(next(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(next(), 0x6E78_9E6A_A1B9_65F4);
    }

    #[test]
    fn stream_is_deterministic_and_in_range() {
        let a: Vec<f64> = {
            let mut s = Stream::new(7);
            (0..100).map(|_| s.unit()).collect()
        };
        let b: Vec<f64> = {
            let mut s = Stream::new(7);
            (0..100).map(|_| s.unit()).collect()
        };
        assert_eq!(a, b);
        assert!(a.iter().all(|&x| (0.0..1.0).contains(&x)));
    }
}
