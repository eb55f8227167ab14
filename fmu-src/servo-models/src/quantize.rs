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
    let code = (clamped / step).round().clamp(-half, half - 1.0);
    code * step
}

/// Quantize an angle to the encoder's resolution of `counts_per_rev` counts per revolution
/// (`0` = ideal sensing, the angle is returned unchanged). Rounds to the nearest count.
pub fn encoder(x: f64, counts_per_rev: i32) -> f64 {
    if counts_per_rev <= 0 {
        return x;
    }
    let step = std::f64::consts::TAU / counts_per_rev as f64;
    (x / step).round() * step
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
