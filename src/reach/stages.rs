//! The inner loops of a Runge–Kutta step, compiled once per state dimension
//! up to [`UNROLLED`] (so that a 2-state plant's stage is a few register
//! operations, not a loop with calls), and once for any dimension.

/// Dimensions up to this one get a kernel of their own.
pub const UNROLLED: usize = 16;

/// `out = x + Σ_j (h·a_j)·k_j`, summed in `j`'s order.
pub type Combine = fn(x: &[f64], ks: &[Vec<f64>], a: &[f64], h: f64, out: &mut [f64]);

/// `out = Σ_j e_j·k_j`, summed in `j`'s order.
pub type Weigh = fn(ks: &[Vec<f64>], e: &[f64], out: &mut [f64]);

/// The two kernels for one dimension.
#[derive(Clone, Copy)]
pub struct Kernels {
    /// A stage's argument.
    pub combine: Combine,
    /// A weighted sum of the stages (the error estimate).
    pub weigh: Weigh,
}

fn combine_n<const N: usize>(x: &[f64], ks: &[Vec<f64>], a: &[f64], h: f64, out: &mut [f64]) {
    let mut acc: [f64; N] = x[..N].try_into().expect("state of the kernel's dimension");
    for (kj, aj) in ks.iter().zip(a) {
        let kj: &[f64; N] = kj[..N].try_into().expect("stage of the kernel's dimension");
        let c = h * aj;
        for i in 0..N {
            acc[i] += c * kj[i];
        }
    }
    out[..N].copy_from_slice(&acc);
}

fn weigh_n<const N: usize>(ks: &[Vec<f64>], e: &[f64], out: &mut [f64]) {
    let mut acc = [0.0; N];
    for (kj, ej) in ks.iter().zip(e) {
        let kj: &[f64; N] = kj[..N].try_into().expect("stage of the kernel's dimension");
        for i in 0..N {
            acc[i] += ej * kj[i];
        }
    }
    out[..N].copy_from_slice(&acc);
}

fn combine_any(x: &[f64], ks: &[Vec<f64>], a: &[f64], h: f64, out: &mut [f64]) {
    out.copy_from_slice(x);
    for (kj, aj) in ks.iter().zip(a) {
        let c = h * aj;
        for (o, v) in out.iter_mut().zip(kj) {
            *o += c * v;
        }
    }
}

fn weigh_any(ks: &[Vec<f64>], e: &[f64], out: &mut [f64]) {
    out.fill(0.0);
    for (kj, ej) in ks.iter().zip(e) {
        for (o, v) in out.iter_mut().zip(kj) {
            *o += ej * v;
        }
    }
}

macro_rules! table {
    ($($n:literal)*) => {
        [$(Kernels { combine: combine_n::<$n>, weigh: weigh_n::<$n> }),*]
    };
}

/// The kernels for states of dimension `n`.
pub fn kernels(n: usize) -> Kernels {
    const TABLE: [Kernels; UNROLLED] = table!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16);
    match n {
        1..=UNROLLED => TABLE[n - 1],
        _ => Kernels {
            combine: combine_any,
            weigh: weigh_any,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kernel_sums_like_the_general_one() {
        for n in 1..=UNROLLED + 2 {
            let x: Vec<f64> = (0..n).map(|i| 0.3 * i as f64 - 1.0).collect();
            let ks: Vec<Vec<f64>> = (0..4)
                .map(|j| (0..n).map(|i| ((i * 7 + j * 3) % 5) as f64 - 2.1).collect())
                .collect();
            let a = [0.1, -0.7, 2.5, 1.0 / 3.0];
            let (mut want, mut got) = (vec![0.0; n], vec![0.0; n]);
            combine_any(&x, &ks, &a, 0.01, &mut want);
            (kernels(n).combine)(&x, &ks, &a, 0.01, &mut got);
            assert_eq!(want, got, "combine, n = {n}");
            assert_ne!(got, x, "the stages count");
            weigh_any(&ks, &a, &mut want);
            (kernels(n).weigh)(&ks, &a, &mut got);
            assert_eq!(want, got, "weigh, n = {n}");
        }
    }
}
