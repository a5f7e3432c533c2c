//! Seeded random and quasi-random sampling.

use rand::SeedableRng;

/// The crate's random number generator: ChaCha8, portable and reproducible
/// across platforms for a given seed.
pub type Rng = rand_chacha::ChaCha8Rng;

/// A generator seeded from `seed` and a stream label, so independent uses of
/// one user seed (runs, partitions, samples) draw independent numbers.
pub fn rng_for(seed: u64, stream: u64) -> Rng {
    Rng::seed_from_u64(mix(seed, stream))
}

/// A standard normal draw (Box–Muller on two uniform draws).
pub fn gaussian(rng: &mut Rng) -> f64 {
    use rand::Rng as _;
    let u: f64 = 1.0 - rng.random::<f64>();
    let v: f64 = rng.random();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// Mix two 64-bit values into one (SplitMix64 finaliser over their combination).
pub fn mix(a: u64, b: u64) -> u64 {
    let mut z = a ^ b.wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(17);
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

const PRIMES: [u64; 24] = [
    2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 59, 61, 67, 71, 73, 79, 83, 89,
];

/// The `index`-th point (starting at 1) of the Halton sequence in `[0, 1)^dim`.
/// Dimensions beyond 24 reuse the primes with a scrambled index.
pub fn halton(index: u64, dim: usize) -> Vec<f64> {
    (0..dim)
        .map(|d| {
            let base = PRIMES[d % PRIMES.len()];
            let i = if d < PRIMES.len() {
                index
            } else {
                mix(index, d as u64) % (1 << 40)
            };
            radical_inverse(i, base)
        })
        .collect()
}

fn radical_inverse(mut i: u64, base: u64) -> f64 {
    let mut f = 1.0;
    let mut r = 0.0;
    let b = base as f64;
    while i > 0 {
        f /= b;
        r += f * (i % base) as f64;
        i /= base;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn halton_first_points() {
        assert_eq!(halton(1, 2), vec![0.5, 1.0 / 3.0]);
        assert_eq!(halton(2, 2), vec![0.25, 2.0 / 3.0]);
    }

    #[test]
    fn streams_differ() {
        use rand::Rng as _;
        let a: f64 = rng_for(1, 0).random();
        let b: f64 = rng_for(1, 1).random();
        let c: f64 = rng_for(1, 0).random();
        assert_ne!(a, b);
        assert_eq!(a, c);
    }
}
