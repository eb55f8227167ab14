//! See tests/crosscheck.rs.
