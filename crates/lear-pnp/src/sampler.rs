//! PoseLib's deterministic sampler: splitmix64 on a 64-bit state, three distinct indices per
//! sample (pnp.md §2.3). Reproducing it bit for bit lets us compare with PoseLib problem by problem.

/// Splitmix64 random number generator seeded explicitly (PoseLib `RansacOptions::seed`, default 0).
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator whose state starts at `seed`.
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The next 64-bit output.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// A uniform-ish index in `0..n`, exactly as PoseLib computes it: the output is returned
    /// through a C++ `int` (low 32 bits, signed) and then reduced modulo the `size_t` count,
    /// so negative values are sign-extended first (pnp.md §2.3). `n` must be > 0.
    pub fn index(&mut self, n: usize) -> usize {
        let as_c_int = self.next_u64() as u32 as i32;
        ((as_c_int as i64 as u64) % n as u64) as usize
    }

    /// Fills `sample` with distinct indices in `0..n`, each redrawn until it differs from the
    /// earlier ones (PoseLib `draw_sample`). Needs `n >= sample.len()`, else it never ends;
    /// callers check this.
    pub fn draw_distinct(&mut self, n: usize, sample: &mut [usize]) {
        debug_assert!(n >= sample.len());
        for i in 0..sample.len() {
            loop {
                let candidate = self.index(n);
                if !sample[..i].contains(&candidate) {
                    sample[i] = candidate;
                    break;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_reference_values() {
        // Reference outputs of splitmix64 seeded with 0 (Vigna's reference implementation).
        let mut rng = SplitMix64::new(0);
        assert_eq!(rng.next_u64(), 0xe220_a839_7b1d_cdaf);
        assert_eq!(rng.next_u64(), 0x6e78_9e6a_a1b9_65f4);
        assert_eq!(rng.next_u64(), 0x06c4_5d18_8009_454f);
    }

    #[test]
    fn index_sign_extends_like_cpp_int() {
        // First output 0xe220a8397b1dcdaf: low 32 bits 0x7b1dcdaf are positive as i32.
        let mut rng = SplitMix64::new(0);
        assert_eq!(rng.index(1000), (0x7b1d_cdafu64 % 1000) as usize);
        // Second output's low word 0xa1b965f4 is negative as i32: sign-extended to u64 first.
        let expected = (0xa1b9_65f4u32 as i32 as i64 as u64) % 1000;
        assert_eq!(rng.index(1000), expected as usize);
    }

    #[test]
    fn draws_are_distinct_and_deterministic() {
        let mut a = SplitMix64::new(7);
        let mut b = SplitMix64::new(7);
        for _ in 0..1000 {
            let mut sa = [0usize; 3];
            let mut sb = [0usize; 3];
            a.draw_distinct(4, &mut sa);
            b.draw_distinct(4, &mut sb);
            assert_eq!(sa, sb);
            assert!(sa[0] != sa[1] && sa[0] != sa[2] && sa[1] != sa[2]);
            assert!(sa.iter().all(|&i| i < 4));
        }
    }
}
