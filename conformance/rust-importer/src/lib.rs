//! The packed FMUs of `dist/` driven by the rust-fmi importer: the tests in
//! `tests/` (FMI 2.0 and FMI 3.0), checked against the same models run in
//! process through `test_kit` and against fmpy. The crate has no library of its
//! own: its tests are the point.
