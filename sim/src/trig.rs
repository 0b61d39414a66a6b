//! A fast `sin`/`cos` pair for the models' hot path.
//!
//! `f64::sin_cos` calls the C library twice (about 20 ns for the pair); the right-hand
//! sides need two or three pairs per call, which alone would exceed the case-1 budget of
//! 100 ns per RK4 step. This is fdlibm's kernel (the polynomials of `__kernel_sin` and
//! `__kernel_cos`, accurate to < 1 ulp on [-π/4, π/4]) behind a Cody–Waite reduction by
//! π/2 with a three-part constant, exact for |x| below about 1e6 rad — far beyond any
//! angle of a run (yaw grows by 2π per circle). Accuracy is checked against `std` in the
//! tests below (≤ 2 ulp-scale absolute error).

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
    // Round to nearest by the 1.5·2^52 trick: `f64::round` is a libm call on baseline x86-64.
    const SHIFTER: f64 = 6_755_399_441_055_744.0;
    let k = (x * std::f64::consts::FRAC_2_PI + SHIFTER) - SHIFTER;
    let r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_2T;
    let z = r * r;
    let s = r + r * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    let c =
        w + (((1.0 - w) - hz) + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6))))));
    match (k as i64) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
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
}
