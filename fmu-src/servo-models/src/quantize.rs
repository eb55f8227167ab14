//! Sensor and actuator quantization: the DAC that turns the controller's voltage into what the
//! amplifier sees, and the incremental encoder that turns the shaft angle into counts.
//!
//! Both are deterministic functions of their input so that the identifier can reproduce the
//! plant's DAC exactly (docs/design.md section 2: the model side must saturate like the plant, otherwise
//! the estimates are biased by 6-8 %).

/// Saturate `u` to `[-u_max, u_max]` and, unless `bits == 0`, quantize it like a `bits`-bit
/// two's-complement DAC over that range.
///
/// The step is `2 u_max / 2^bits`; codes run from `-2^(bits-1)` to `2^(bits-1) - 1`, so the most
/// positive output is one step below `u_max` (as on real converters). The result is an exact
/// multiple of the step, and `dac(dac(u)) == dac(u)` bit for bit: the step is `u_max` scaled by a
/// power of two, so `code * step / step` rounds back to `code`.
///
/// A NaN input stays NaN (the caller decides what a NaN command means).
pub fn dac(u: f64, u_max: f64, bits: i32) -> f64 {
    let clamped = u.clamp(-u_max, u_max);
    if bits <= 0 {
        return clamped;
    }
    // 2^bits, exactly (what `exp2` returns for an integer), built from its exponent field:
    // neither a library call nor an unsigned conversion, which x86-64 lacks. `bits` is at most
    // 31 by the parameter checks; beyond the exponent range 2^bits is infinite, as from `exp2`.
    let levels = if bits <= 1023 { f64::from_bits(((1023 + bits) as u64) << 52) } else { f64::INFINITY };
    let step = 2.0 * u_max / levels;
    let half = 0.5 * levels;
    let code = round_half_away(clamped / step).clamp(-half, half - 1.0);
    code * step
}

/// `v.round()`, half away from zero, bit for bit (signed zeros, NaN and infinities included),
/// without a call: x86-64's baseline has no rounding instruction, so `f64::round` is a library
/// call of about 25 instructions, made by both converters at every step. Below 2^52 in
/// magnitude the truncation through `i64` is exact and so is `v - trunc(v)` (Sterbenz: both
/// have the same sign and `|v| / 2 <= |trunc(v)|` once `|v| >= 1`); from 2^52 on every `f64`
/// is an integer already. The adjustment is branch-free: a DAC's fractions are data.
#[inline(always)]
pub fn round_half_away(v: f64) -> f64 {
    const INTEGERS_FROM: f64 = 4_503_599_627_370_496.0; // 2^52
    if v.abs() < INTEGERS_FROM {
        let truncated = v as i64;
        let fraction = v - truncated as f64;
        let rounded = truncated + (fraction >= 0.5) as i64 - (fraction <= -0.5) as i64;
        // The sign of a zero result is the input's, as from `round` (-0.3 gives -0.0).
        (rounded as f64).copysign(v)
    } else {
        v
    }
}

/// Quantize an angle to the encoder's resolution of `counts_per_rev` counts per revolution
/// (`0` = ideal sensing, the angle is returned unchanged). Rounds to the nearest count.
pub fn encoder(x: f64, counts_per_rev: i32) -> f64 {
    if counts_per_rev <= 0 {
        return x;
    }
    let step = std::f64::consts::TAU / counts_per_rev as f64;
    round_half_away(x / step) * step
}

/// One encoder count in rad (`0` for ideal sensing).
pub fn encoder_step(counts_per_rev: i32) -> f64 {
    if counts_per_rev <= 0 { 0.0 } else { std::f64::consts::TAU / counts_per_rev as f64 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dac_ideal_only_saturates() {
        assert_eq!(dac(1.234567, 5.0, 0), 1.234567);
        assert_eq!(dac(7.0, 5.0, 0), 5.0);
        assert_eq!(dac(-7.0, 5.0, 0), -5.0);
    }

    #[test]
    fn dac_12_bit_codes_and_saturation() {
        let step = 10.0 / 4096.0;
        // Saturation: the most negative code is -2048 (= -5 V), the most positive 2047.
        assert_eq!(dac(100.0, 5.0, 12), 2047.0 * step);
        assert_eq!(dac(5.0, 5.0, 12), 2047.0 * step);
        assert_eq!(dac(-100.0, 5.0, 12), -5.0);
        assert_eq!(dac(-5.0, 5.0, 12), -2048.0 * step);
        // Rounding to the nearest code.
        assert_eq!(dac(0.4 * step, 5.0, 12), 0.0);
        assert_eq!(dac(0.6 * step, 5.0, 12), step);
        assert_eq!(dac(-2.6 * step, 5.0, 12), -3.0 * step);
        assert_eq!(dac(1.0, 5.0, 12), (1.0f64 / step).round() * step);
        // 1-bit converter: codes -1 and 0.
        assert_eq!(dac(3.0, 5.0, 1), 0.0);
        assert_eq!(dac(-3.0, 5.0, 1), -5.0);
    }

    #[test]
    fn dac_is_idempotent_bit_for_bit() {
        for &bits in &[0, 1, 2, 8, 12, 16, 24, 31] {
            for &u_max in &[5.0, 0.3, 12.7, 1e-3] {
                let mut u = -2.0 * u_max;
                while u <= 2.0 * u_max {
                    let once = dac(u, u_max, bits);
                    assert_eq!(dac(once, u_max, bits).to_bits(), once.to_bits(), "bits {bits} u {u}");
                    assert!(once.abs() <= u_max);
                    u += u_max * 0.000913;
                }
            }
        }
    }

    /// The levels built from the exponent are `2^bits` for every `bits`, including those
    /// the parameter checks refuse.
    #[test]
    fn dac_levels_are_powers_of_two() {
        for bits in [1, 2, 12, 31, 52, 63, 64, 100, 1023, 1024, 5000] {
            let u_max = 5.0;
            let levels = (bits as f64).exp2();
            let (step, half) = (2.0 * u_max / levels, 0.5 * levels);
            let expected = (0.3 / step).round().clamp(-half, half - 1.0) * step;
            let got = dac(0.3, u_max, bits);
            assert!(got.to_bits() == expected.to_bits() || (got.is_nan() && expected.is_nan()), "bits {bits}: {got} vs {expected}");
        }
    }

    /// Every class of input rounds as `f64::round` does, to the bit: ties both ways, the
    /// neighbours of ties, signed zeros, the edges of the exact range, non-finite values and a
    /// million values spread over all magnitudes.
    #[test]
    fn round_half_away_is_f64_round_bit_for_bit() {
        let two52 = 4_503_599_627_370_496.0f64;
        let mut cases = vec![0.0, -0.0, 0.5, -0.5, 1.5, -1.5, 2.5, -2.5, 0.49999999999999994, -0.49999999999999994];
        cases.extend([f64::MIN_POSITIVE, -f64::MIN_POSITIVE, 5e-324, -5e-324, f64::MAX, f64::MIN, f64::INFINITY, f64::NEG_INFINITY]);
        for base in [two52, 0.5 * two52, 2.0 * two52, 1.0, 1e6 + 0.5, 2047.5, 2048.5] {
            let mut x = base;
            for _ in 0..4 {
                x = x.next_up();
                cases.extend([x, -x, x.next_down().next_down(), -(x.next_down().next_down())]);
            }
        }
        // Quarters (ties among them) and their neighbours, as a DAC's quotients come.
        for i in -100_000..100_000 {
            let x = i as f64 * 0.25;
            cases.extend([x, x.next_up(), x.next_down()]);
        }
        // A small xorshift over the bit patterns: every exponent and sign.
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..1_000_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            cases.push(f64::from_bits(state));
        }
        for x in cases {
            let (got, want) = (round_half_away(x), x.round());
            assert!(got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()), "{x:e} ({:#x}): {got:e} vs {want:e}", x.to_bits());
        }
    }

    #[test]
    fn dac_propagates_nan() {
        assert!(dac(f64::NAN, 5.0, 12).is_nan());
    }

    #[test]
    fn encoder_rounds_to_counts() {
        let step = std::f64::consts::TAU / 10000.0;
        assert_eq!(encoder(0.3, 0), 0.3);
        assert_eq!(encoder(0.4 * step, 10000), 0.0);
        assert_eq!(encoder(0.6 * step, 10000), step);
        assert_eq!(encoder(-1234.4 * step, 10000), -1234.0 * step);
        let x = 0.123456;
        assert!((encoder(x, 10000) - x).abs() <= 0.5 * step);
        assert_eq!(encoder(encoder(x, 10000), 10000), encoder(x, 10000));
        assert_eq!(encoder_step(10000), step);
        assert_eq!(encoder_step(0), 0.0);
    }
}
