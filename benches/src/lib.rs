//! Shared support for the criterion benchmarks: fixed-seed inputs built once.
