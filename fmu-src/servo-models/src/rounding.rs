//! `round`, `floor` and `ceil` of an `f64`, bit for bit what `f64::round`, `f64::floor` and
//! `f64::ceil` return, without a library call.
//!
//! On x86-64 without SSE4.1 (the baseline the FMUs are built for) the standard functions are
//! software routines of about 30 instructions each, and the DAC, the encoder, the reference's
//! hold index and the substep rule call them at every step. Here the hardware's truncating
//! conversion to an integer does the work: below 2^52 in magnitude it is exact, and every
//! larger `f64` (and an infinity) is already an integer, so it is returned as it is, like a NaN.

/// From this magnitude on, every `f64` is an integer.
const ALL_INTEGERS_FROM: f64 = 4_503_599_627_370_496.0; // 2^52

/// Whether `x` can be other than an integer: false for a NaN, an infinity and every `f64`
/// from 2^52 on, which the three functions return as they are.
#[inline(always)]
fn may_have_fraction(x: f64) -> bool {
    x.abs() < ALL_INTEGERS_FROM
}

/// `x` truncated toward zero, for `|x| < 2^52` (exact there: the integer part fits in 52 bits).
#[inline(always)]
fn truncated(x: f64) -> f64 {
    (x as i64) as f64
}

/// `x.round()`: to the nearest integer, halves away from zero.
#[inline]
pub fn round(x: f64) -> f64 {
    if !may_have_fraction(x) {
        return x;
    }
    let t = truncated(x);
    // Exact: `t` and `x` share sign and integer part. The fraction of a quantized signal is
    // as good as random, so the step away from zero is computed, not branched on (a
    // mispredicted branch costs more than the whole function).
    let fraction = x - t;
    let away = ((fraction.abs() >= 0.5) as u8 as f64).copysign(x);
    // A zero result keeps the sign of `x` (`(-0.3f64).round()` is -0.0); any other result has it.
    (t + away).copysign(x)
}

/// `x.floor()`: the largest integer not above `x`.
#[inline]
pub fn floor(x: f64) -> f64 {
    if !may_have_fraction(x) {
        return x;
    }
    let t = truncated(x);
    let r = t - (t > x) as u8 as f64;
    // Only -0.0 floors to a zero of the other sign than the truncation gives.
    r.copysign(x)
}

/// `x.ceil()`: the smallest integer not below `x`.
#[inline]
pub fn ceil(x: f64) -> f64 {
    if !may_have_fraction(x) {
        return x;
    }
    let t = truncated(x);
    let r = t + (t < x) as u8 as f64;
    // (-0.3f64).ceil() is -0.0, as is (-0.0f64).ceil().
    r.copysign(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn same(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    fn check(x: f64) {
        assert!(same(round(x), x.round()), "round({x:e}) = {:e}, std {:e}", round(x), x.round());
        assert!(same(floor(x), x.floor()), "floor({x:e}) = {:e}, std {:e}", floor(x), x.floor());
        assert!(same(ceil(x), x.ceil()), "ceil({x:e}) = {:e}, std {:e}", ceil(x), x.ceil());
    }

    #[test]
    fn edge_cases_match_the_standard_library() {
        let two52 = ALL_INTEGERS_FROM;
        let specials = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            -2.5,
            0.49999999999999994,
            -0.49999999999999994,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            5e-324,
            -5e-324,
            two52,
            -two52,
            two52 - 0.5,
            -(two52 - 0.5),
            two52 - 1.0,
            two52 + 1.0,
            2.0 * two52,
            f64::MAX,
            f64::MIN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
        ];
        for x in specials {
            check(x);
        }
    }

    /// Every 1/8 step around zero (halves and their neighbours) and random values of every
    /// magnitude, both signs.
    #[test]
    fn random_and_grid_values_match_the_standard_library() {
        for i in -4096..=4096 {
            let x = i as f64 / 8.0;
            for y in [x, x.next_up(), x.next_down()] {
                check(y);
            }
        }
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..1_000_000 {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            // Any bit pattern: every exponent, sign and payload.
            check(f64::from_bits(seed));
            // Magnitudes around the integers that matter here (codes, counts, indices).
            let scale = 2f64.powi((seed >> 58) as i32 - 8);
            check(((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * scale * 1e3);
        }
    }
}
