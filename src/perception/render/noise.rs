//! Sensor noise, seeded so that an image is a function of what it shows.

use tiny_skia::Pixmap;

use crate::geom::mix;

/// Multiplier and increment of the noise's linear congruential generator.
const LCG: (u64, u64) = (6364136223846793005, 1442695040888963407);
/// Colour channels drawn per block of the noise loop (8 pixels × RGB).
const LANES: usize = 24;

/// Uniform ±4/255 noise per pixel and channel, from a hash of `seed`: the
/// k-th colour channel (alpha skipped) gets the k-th output of an LCG. The
/// stream is run as 24 interleaved lanes (each jumping 24 steps at a time),
/// which gives the same numbers without one long dependency chain.
pub fn add_noise(pix: &mut Pixmap, seed: u64) {
    let (a, c) = LCG;
    let mut lanes = [0u64; LANES];
    let mut h = mix(seed, 0x006e_6f69_7365);
    for l in lanes.iter_mut() {
        h = h.wrapping_mul(a).wrapping_add(c);
        *l = h;
    }
    // h ↦ a^24 h + c (a^23 + … + 1): 24 steps at once.
    let (mut ja, mut jc) = (1u64, 0u64);
    for _ in 0..LANES {
        ja = ja.wrapping_mul(a);
        jc = jc.wrapping_mul(a).wrapping_add(c);
    }
    let noise = |h: u64| ((h >> 33) % 9) as i16 - 4;
    let data = pix.data_mut();
    let mut blocks = data.chunks_exact_mut(4 * LANES / 3);
    // A block's noise laid out as its bytes (alpha's 0), so the clamped sums
    // are one loop over the block the compiler vectorises.
    let mut laid = [0i16; 4 * LANES / 3];
    for block in &mut blocks {
        for (k, l) in lanes.iter_mut().enumerate() {
            laid[4 * (k / 3) + k % 3] = noise(*l);
            *l = l.wrapping_mul(ja).wrapping_add(jc);
        }
        for (b, n) in block.iter_mut().zip(laid) {
            *b = (*b as i16 + n).clamp(0, 255) as u8;
        }
    }
    for (k, b) in blocks
        .into_remainder()
        .chunks_exact_mut(4)
        .flat_map(|px| px.iter_mut().take(3))
        .enumerate()
    {
        *b = (*b as i16 + noise(lanes[k])).clamp(0, 255) as u8;
    }
}

/// The seed of the sensor noise for a state and environment: a hash of their bits.
pub fn noise_seed(x: &[f64], e: &[f64]) -> u64 {
    x.iter()
        .chain(e)
        .fold(0x9e37_79b9_7f4a_7c15, |h, v| mix(h, v.to_bits()))
}

/// Uniform noise of ±`amplitude`/255 per channel (alpha skipped) on a window
/// of a bigger image: the window's pixel (u, v) is the pixel (u + origin.0,
/// v + origin.1) of an image of `size` = (width, height) px, and its noise is
/// a hash of `seed` and that pixel's index, so a window gets the very noise
/// the whole image has there. Pixels outside the bigger image are left alone.
pub fn add_noise_at(
    pix: &mut Pixmap,
    seed: u64,
    amplitude: u8,
    origin: (i64, i64),
    (width, height): (u32, u32),
) {
    let w = pix.width() as usize;
    let span = 2 * amplitude as u32 + 1;
    let a = amplitude as i16;
    let key = mix(seed, 0x0070_6978_656c);
    for (v, row) in pix.data_mut().chunks_exact_mut(4 * w).enumerate() {
        let y = origin.1 + v as i64;
        if y < 0 || y >= height as i64 {
            continue;
        }
        for (u, px) in row.chunks_exact_mut(4).enumerate() {
            let x = origin.0 + u as i64;
            if x < 0 || x >= width as i64 {
                continue;
            }
            let h = mix(key, (y as u64) * width as u64 + x as u64);
            for (c, b) in px.iter_mut().take(3).enumerate() {
                // 16 bits scaled to 0..span (multiply-shift: no division).
                let n = (((h >> (16 * c)) as u32 & 0xffff) * span) >> 16;
                *b = (*b as i16 + n as i16 - a).clamp(0, 255) as u8;
            }
        }
    }
}
