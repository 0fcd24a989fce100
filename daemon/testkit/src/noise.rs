//! Deterministic pseudo-random streams for test data: the same numbers on
//! every machine and run, so a failure can be reproduced.

/// Marsaglia's xorshift64 (13, 7, 17). A zero state stays zero: seed with
/// something else.
#[derive(Debug, Clone)]
pub struct Xorshift(pub u64);

impl Xorshift {
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

/// Numbers in [0, 1), 24 bits each.
pub fn unit_f32(seed: u64) -> impl FnMut() -> f32 {
    let mut x = Xorshift(seed);
    move || (x.next_u64() >> 40) as f32 / (1u64 << 24) as f32
}

/// Numbers in [−1, 1), 53 bits each.
pub fn signed_f64(seed: u64) -> impl FnMut() -> f64 {
    let mut x = Xorshift(seed);
    move || (x.next_u64() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// Standard normal numbers (Box–Muller on two uniforms in (0, 1)).
pub fn gaussian_f32(seed: u64) -> impl FnMut() -> f32 {
    let mut x = Xorshift(seed);
    move || {
        let mut u = || ((x.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
        let (a, b) = (u(), u());
        ((-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()) as f32
    }
}

/// Knuth's MMIX linear congruential generator.
#[derive(Debug, Clone)]
pub struct Lcg(pub u64);

impl Lcg {
    /// A number in [0, 1), 24 bits.
    pub fn next_f32(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }

    /// An index below `n ≥ 1`.
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_f32() * n as f32) as usize).min(n - 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_streams_stay_in_their_ranges_and_repeat_from_a_seed() {
        let (mut u, mut s, mut g) = (unit_f32(7), signed_f64(7), gaussian_f32(7));
        let (us, ss, gs): (Vec<f32>, Vec<f64>, Vec<f32>) = (0..10_000).map(|_| (u(), s(), g())).fold(
            (Vec::new(), Vec::new(), Vec::new()),
            |(mut a, mut b, mut c), (x, y, z)| {
                a.push(x);
                b.push(y);
                c.push(z);
                (a, b, c)
            },
        );
        assert!(us.iter().all(|x| (0.0..1.0).contains(x)) && ss.iter().all(|x| (-1.0..1.0).contains(x)));
        let mean = gs.iter().sum::<f32>() / gs.len() as f32;
        let var = gs.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / gs.len() as f32;
        assert!(mean.abs() < 0.05 && (var - 1.0).abs() < 0.05, "{mean} {var}");
        let mut again = unit_f32(7);
        assert!(us[..5].iter().all(|&x| x == again()));
        let mut l = Lcg(3);
        assert!((0..1000).all(|_| l.below(7) < 7));
    }
}
