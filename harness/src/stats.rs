//! The statistics the commands report, one implementation each, so that `paper`, `sweep` and
//! `bench` compute a mean, a spread or a median the same way. Sums run in the order given
//! (the results are bit for bit those of a plain loop); an empty input gives NaN.

/// The arithmetic mean.
pub fn mean(xs: impl IntoIterator<Item = f64>) -> f64 {
    let (sum, n) = xs.into_iter().fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { sum / n as f64 }
}

/// The root mean square.
pub fn rms(xs: impl IntoIterator<Item = f64>) -> f64 {
    mean(xs.into_iter().map(|x| x * x)).sqrt()
}

/// The population standard deviation about `mean`.
pub fn std_about(xs: &[f64], mean_value: f64) -> f64 {
    mean(xs.iter().map(|x| (x - mean_value) * (x - mean_value))).sqrt()
}

/// The smallest value (`inf` when empty; NaN values are passed over).
pub fn min(xs: impl IntoIterator<Item = f64>) -> f64 {
    xs.into_iter().fold(f64::INFINITY, f64::min)
}

/// The largest value (`-inf` when empty; NaN values are passed over).
pub fn max(xs: impl IntoIterator<Item = f64>) -> f64 {
    xs.into_iter().fold(f64::NEG_INFINITY, f64::max)
}

/// `max - min`.
pub fn range(xs: impl IntoIterator<Item = f64> + Clone) -> f64 {
    max(xs.clone()) - min(xs)
}

/// The median (the mean of the two middle values for an even count).
pub fn median(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// The values of `y` whose time in `t` lies in `[lo, hi]`.
pub fn window<'a>(t: &'a [f64], y: &'a [f64], lo: f64, hi: f64) -> impl Iterator<Item = f64> + Clone + 'a {
    t.iter().zip(y).filter(move |(t, _)| **t >= lo && **t <= hi).map(|(_, y)| *y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_statistic_on_a_small_sample() {
        let xs = [3.0, 1.0, 4.0, 1.0, 5.0];
        assert_eq!(mean(xs), 2.8);
        assert_eq!(median(&xs), 3.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert_eq!((min(xs), max(xs), range(xs)), (1.0, 5.0, 4.0));
        assert!((std_about(&xs, 2.8) - 1.6).abs() < 1e-15);
        assert_eq!(rms([3.0, 4.0]), 12.5f64.sqrt());
        assert!(mean([]).is_nan() && median(&[]).is_nan());
        let t = [0.0, 1.0, 2.0, 3.0];
        assert_eq!(window(&t, &xs[..4], 1.0, 2.0).collect::<Vec<_>>(), [1.0, 4.0]);
    }
}
