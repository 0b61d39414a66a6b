//! A fast `sin`/`cos` pair for the models' hot path.
//!
//! `f64::sin_cos` calls the C library twice (about 20 ns for the pair); the right-hand
//! sides need two or three pairs per call, which alone would exceed the case-1 budget of
//! 100 ns per RK4 step. This is fdlibm's kernel (the polynomials of `__kernel_sin` and
//! `__kernel_cos`, accurate to < 1 ulp on [-π/4, π/4]) behind a Cody–Waite reduction by
//! π/2 with a three-part constant, exact for |x| below about 1e6 rad — far beyond any
//! angle of a run (yaw grows by 2π per circle). Accuracy is checked against `std` in the
//! tests below (≤ 2 ulp-scale absolute error). [`sin_cos_n`] evaluates several angles
//! at once, branch-free, so that a right-hand side's pair shares SSE2's two lanes.

// fdlibm's constants are kept digit for digit, as published.
#![allow(clippy::excessive_precision)]

// π/2 split so that k * PIO2_1 and k * PIO2_2 are exact for |k| < 2^20 (fdlibm's values).
const PIO2_1: f64 = 1.570_796_326_734_125_614_17e+00;
const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
const PIO2_2T: f64 = 2.022_266_248_795_950_631_54e-21;

const S1: f64 = -1.666_666_666_666_663_243_48e-01;
const S2: f64 = 8.333_333_333_322_489_461_24e-03;
const S3: f64 = -1.984_126_982_985_794_931_34e-04;
const S4: f64 = 2.755_731_370_707_006_767_89e-06;
const S5: f64 = -2.505_076_025_340_686_341_95e-08;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;

const C1: f64 = 4.166_666_666_666_660_190_37e-02;
const C2: f64 = -1.388_888_888_887_410_957_49e-03;
const C3: f64 = 2.480_158_728_947_672_941_78e-05;
const C4: f64 = -2.755_731_435_139_066_330_35e-07;
const C5: f64 = 2.087_572_321_298_174_827_90e-09;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

/// `(sin x, cos x)`, to within a few ulp for |x| < 1e6 (see the module docs).
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    let ([s], [c]) = sin_cos_n([x]);
    (s, c)
}

/// `(sin, cos)` of each of `N` angles: [`sin_cos`] lane by lane, bit for bit. Written
/// over arrays without branches, so that a pair (a right-hand side's two angles) compiles
/// to one evaluation on SSE2's two `f64` lanes.
#[inline(always)]
pub fn sin_cos_n<const N: usize>(x: [f64; N]) -> ([f64; N], [f64; N]) {
    // Round to nearest by the 1.5·2^52 trick: `f64::round` is a libm call on baseline x86-64.
    const SHIFTER: f64 = 6_755_399_441_055_744.0;
    const SIGN: u64 = 1 << 63;
    let (mut sin, mut cos) = ([0.0; N], [0.0; N]);
    for i in 0..N {
        let y = x[i] * std::f64::consts::FRAC_2_PI + SHIFTER;
        let k = y - SHIFTER;
        let r = ((x[i] - k * PIO2_1) - k * PIO2_2) - k * PIO2_2T;
        let z = r * r;
        let s = r + r * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))));
        let hz = 0.5 * z;
        let w = 1.0 - hz;
        let c = w
            + (((1.0 - w) - hz)
                + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6))))));
        // The quadrant k mod 4 is in the low bits of `y` (an integer of ulp 1). Odd: swap
        // sin and cos; then sin is negated in quadrants 2 and 3, cos in 1 and 2.
        let q = y.to_bits();
        let swap = 0u64.wrapping_sub(q & 1);
        let (sb, cb) = (s.to_bits(), c.to_bits());
        sin[i] = f64::from_bits(((sb & !swap) | (cb & swap)) ^ ((q << 62) & SIGN));
        cos[i] = f64::from_bits(((cb & !swap) | (sb & swap)) ^ (((q + 1) << 62) & SIGN));
    }
    (sin, cos)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_c_library() {
        // Reference: the platform's libm (correctly rounded to within 1 ulp).
        let mut worst = 0.0f64;
        let mut x = -200.0;
        while x < 200.0 {
            let (s, c) = sin_cos(x);
            worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
            x += 0.000_731;
        }
        assert!(worst < 4.0e-16, "worst error {worst:e}");
        for &x in &[0.0, 1e-300, -0.0, 1e5 + 0.3, std::f64::consts::FRAC_PI_4] {
            let (s, c) = sin_cos(x);
            assert!(
                (s - x.sin()).abs() < 4e-16 && (c - x.cos()).abs() < 4e-16,
                "{x}"
            );
        }
    }

    #[test]
    fn a_pair_is_two_singles_bit_for_bit() {
        // Every quadrant and both signs, in each lane.
        let mut x = -20.0;
        while x < 20.0 {
            let y = 0.37 - 0.61 * x;
            let ([sx, sy], [cx, cy]) = sin_cos_n([x, y]);
            for ((s, c), (s1, c1)) in [((sx, cx), sin_cos(x)), ((sy, cy), sin_cos(y))] {
                assert_eq!(
                    (s.to_bits(), c.to_bits()),
                    (s1.to_bits(), c1.to_bits()),
                    "{x}"
                );
            }
            x += 0.013;
        }
    }
}
