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

/// Rows per block that one thread formats at a time in [`write_number_rows`]: about 600 kB of
/// text for the identification run's 16 columns.
const BLOCK_ROWS: usize = 2048;

/// Writes the rows of `data` (`width` numbers each) as [`push_numbers`] lines, formatted in
/// blocks of `BLOCK_ROWS` (2 048) rows on the threads of rayon's pool and written in order, a few
/// blocks per thread at a time so the text held stays bounded. Formatting is most of writing a
/// recording (the shortest round-trip form of every number), and it parallelizes.
pub fn write_number_rows(w: &mut RowWriter<'_>, data: &[f64], width: usize) -> std::io::Result<()> {
    use rayon::prelude::*;
    use std::io::Write;
    let block = BLOCK_ROWS * width.max(1);
    let window = block * 2 * rayon::current_num_threads();
    for rows in data.chunks(window) {
        let texts: Vec<Vec<u8>> = rows.par_chunks(block).map(|rows| format_rows(rows, width)).collect();
        for text in texts {
            w.write_all(&text)?;
        }
    }
    Ok(())
}

/// The lines of `rows` (`width` numbers each), one buffer.
fn format_rows(rows: &[f64], width: usize) -> Vec<u8> {
    let mut buf = ryu::Buffer::new();
    // At most 25 bytes a number: ryu's longest form is 24 characters, and its separator (the
    // identification run's average is 19): the buffer does not grow while it is filled.
    let mut text = Vec::with_capacity(rows.len() * 25);
    for row in rows.chunks_exact(width.max(1)) {
        push_numbers(&mut text, &mut buf, row);
    }
    text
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

    /// Rows formatted in parallel blocks come out as the lines of one sequential pass, in
    /// order, for a table of many windows of blocks and a ragged last block.
    #[test]
    fn parallel_blocks_write_the_lines_in_order() {
        let width = 7;
        let rows = 5 * BLOCK_ROWS * 2 * rayon::current_num_threads() + 123;
        let data: Vec<f64> = (0..rows * width).map(|i| (i as f64).sqrt() * if i % 3 == 0 { -1.0 } else { 1e-3 }).collect();
        let mut expected = Vec::new();
        let mut buf = ryu::Buffer::new();
        for row in data.chunks_exact(width) {
            push_numbers(&mut expected, &mut buf, row);
        }
        let mut file = tempfile::tempfile().unwrap();
        {
            let mut w = RowWriter::new(&mut file);
            write_number_rows(&mut w, &data, width).unwrap();
            std::io::Write::flush(&mut w).unwrap();
        }
        use std::io::{Read, Seek};
        let mut written = Vec::new();
        file.seek(std::io::SeekFrom::Start(0)).unwrap();
        file.read_to_end(&mut written).unwrap();
        assert_eq!(written.len(), expected.len());
        assert!(written == expected, "the lines differ");
    }
}
