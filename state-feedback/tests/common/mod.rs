//! What the tests of the pendulum's designs share.

use nalgebra::DMatrix;

/// A, B of the pendulum's upright linearization (docs/model.md section 4) from the
/// Table 2 parameters, no friction.
pub fn pendulum() -> (DMatrix<f64>, DMatrix<f64>) {
    let (l1, j1, m2, c2, j2) = (0.16, 0.002_150_58, 0.022, 0.08, 0.000_187_73);
    let (rm, kb, kt, g) = (2.5604, 0.01826, 0.01826, 9.8);
    let p1 = j1 + m2 * l1 * l1;
    let p3 = m2 * l1 * c2;
    let p4 = j2 + m2 * c2 * c2;
    let p6 = m2 * g * c2;
    let p7 = kb * kt / rm;
    let p8 = kt / rm;
    let delta = p1 * p4 - p3 * p3;
    #[rustfmt::skip]
    let a = DMatrix::from_row_slice(4, 4, &[
        0.0, 0.0, 1.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
        0.0, -p3 * p6 / delta, -p4 * p7 / delta, 0.0,
        0.0, p1 * p6 / delta, p3 * p7 / delta, 0.0,
    ]);
    let b = DMatrix::from_column_slice(4, 1, &[0.0, 0.0, p4 * p8 / delta, -p3 * p8 / delta]);
    (a, b)
}
