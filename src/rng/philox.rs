//! Philox4x64-10 (Salmon, Moraes, Dror & Shaw, "Parallel random numbers: as easy as
//! 1, 2, 3", SC11): a counter-based generator. Four 64-bit words come out of a pure
//! function of a 256-bit counter and a 128-bit key, so a draw is addressed by what it
//! is for (sweep key, vertex, draw) instead of by its place in a stream, and the
//! colour order's moves get the same numbers whichever thread makes them, in whatever
//! order. Checked against the Random123 known-answer vectors.

const M0: u64 = 0xD2E7_470E_E14C_6C93;
const M1: u64 = 0xCA5A_8263_9512_1157;
const W0: u64 = 0x9E37_79B9_7F4A_7C15;
const W1: u64 = 0xBB67_AE85_84CA_A73B;

#[inline(always)]
fn mulhilo(a: u64, b: u64) -> (u64, u64) {
    let p = a as u128 * b as u128;
    ((p >> 64) as u64, p as u64)
}

/// The ten-round Philox4x64 bijection of `ctr` under `key`.
#[inline(always)]
pub fn philox4x64(mut ctr: [u64; 4], mut key: [u64; 2]) -> [u64; 4] {
    for r in 0..10 {
        if r > 0 {
            key[0] = key[0].wrapping_add(W0);
            key[1] = key[1].wrapping_add(W1);
        }
        let (hi0, lo0) = mulhilo(M0, ctr[0]);
        let (hi1, lo1) = mulhilo(M1, ctr[2]);
        ctr = [hi1 ^ ctr[1] ^ key[0], lo1, hi0 ^ ctr[3] ^ key[1], lo0];
    }
    ctr
}

/// A uniform f64 in [0, 1) from the top 53 bits of a word.
#[inline(always)]
pub fn unit(u: u64) -> f64 {
    (u >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// An integer in 0..n from a word by widening multiplication (Lemire, without the
/// rejection step: the bias is below n / 2^64, under 2.2e-14 for the largest mesh).
#[inline(always)]
pub fn below(u: u64, n: u64) -> u64 {
    ((u as u128 * n as u128) >> 64) as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn philox4x64_10_matches_the_random123_known_answers() {
        assert_eq!(
            philox4x64([0; 4], [0; 2]),
            [
                0x16554d9eca36314c,
                0xdb20fe9d672d0fdc,
                0xd7e772cee186176b,
                0x7e68b68aec7ba23b
            ]
        );
        assert_eq!(
            philox4x64([u64::MAX; 4], [u64::MAX; 2]),
            [
                0x87b092c3013fe90b,
                0x438c3c67be8d0224,
                0x9cc7d7c69cd777b6,
                0xa09caebf594f0ba0
            ]
        );
        assert_eq!(
            philox4x64(
                [
                    0x243f6a8885a308d3,
                    0x13198a2e03707344,
                    0xa4093822299f31d0,
                    0x082efa98ec4e6c89
                ],
                [0x452821e638d01377, 0xbe5466cf34e90c6c]
            ),
            [
                0xa528f45403e61d95,
                0x38c72dbd566e9788,
                0xa5a1610e72fd18b5,
                0x57bd43b5e52b7fe6
            ]
        );
    }

    #[test]
    fn units_and_bounded_integers_are_uniform() {
        // 20 bins of unit() and of below(., 7) over consecutive counters: chi-square.
        let (mut u_bins, mut b_bins) = ([0u32; 20], [0u32; 7]);
        let n = 70_000u64;
        for c in 0..n {
            let w = philox4x64([c, 0, 0, 0], [3, 4]);
            let x = unit(w[0]);
            assert!((0.0..1.0).contains(&x));
            u_bins[(x * 20.0) as usize] += 1;
            b_bins[below(w[1], 7) as usize] += 1;
        }
        let chi2 = |bins: &[u32]| {
            let e = n as f64 / bins.len() as f64;
            bins.iter()
                .map(|&o| (o as f64 - e).powi(2) / e)
                .sum::<f64>()
        };
        // P(chi2 > 43.8 | 19 dof) = 0.001, P(chi2 > 22.5 | 6 dof) = 0.001.
        assert!(chi2(&u_bins) < 43.8, "{u_bins:?}");
        assert!(chi2(&b_bins) < 22.5, "{b_bins:?}");
    }
}
