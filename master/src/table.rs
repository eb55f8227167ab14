//! The one CSV format of every result table (`run`, `paper`, `sweep`): a header line written
//! by the csv crate, numbers in their shortest form that reads back to the same `f64` (ryu),
//! `NaN`, `inf` and `-inf` for the non-finite, and the whole file written atomically.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// The writer a table's rows go to, after the header.
pub type RowWriter<'f> = BufWriter<&'f mut File>;

/// `v` in its shortest round-trip form.
pub fn format_number(buf: &mut ryu::Buffer, v: f64) -> &str {
    if v.is_finite() {
        buf.format_finite(v)
    } else if v.is_nan() {
        "NaN"
    } else if v > 0.0 {
        "inf"
    } else {
        "-inf"
    }
}

/// Reads a number written by [`format_number`] (or any decimal or exponent form).
pub fn parse_number(s: &str) -> Result<f64, String> {
    match s {
        "NaN" => Ok(f64::NAN),
        "inf" => Ok(f64::INFINITY),
        "-inf" => Ok(f64::NEG_INFINITY),
        _ => s.parse().map_err(|_| format!("{s:?} is not a number")),
    }
}

/// Writes `path` atomically: the header line, then what `rows` writes.
pub fn write_csv<S: AsRef<[u8]>>(
    path: &Path,
    header: impl IntoIterator<Item = S>,
    rows: impl FnOnce(&mut RowWriter<'_>) -> std::io::Result<()>,
) -> std::io::Result<()> {
    crate::fsutil::write_with(path, |w| {
        {
            let mut line = csv::WriterBuilder::new().from_writer(&mut *w);
            line.write_record(header)?;
            line.flush()?;
        }
        rows(w)
    })
}

/// Appends one row of numbers, comma-separated, to `line` (numbers never need quoting).
pub fn push_numbers(line: &mut Vec<u8>, buf: &mut ryu::Buffer, row: &[f64]) {
    for (i, v) in row.iter().enumerate() {
        if i > 0 {
            line.push(b',');
        }
        line.extend_from_slice(format_number(buf, *v).as_bytes());
    }
    line.push(b'\n');
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_back_to_the_same_bits() {
        let mut buf = ryu::Buffer::new();
        for v in [0.1, -2.5e-300, 1e21, 26.0, f64::MIN_POSITIVE, f64::INFINITY, f64::NEG_INFINITY] {
            let text = format_number(&mut buf, v).to_string();
            assert_eq!(parse_number(&text).unwrap().to_bits(), v.to_bits(), "{text}");
        }
        assert!(parse_number(format_number(&mut buf, f64::NAN)).unwrap().is_nan());
        assert!(parse_number("x").is_err());
    }
}
