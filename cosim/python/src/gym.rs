//! `rip.gym`'s per-step arithmetic ([`cosim::task`]) from Python.

use pyo3::prelude::*;
use pyo3::types::PyByteArray;

use crate::{CosimError, f64s_of};
use cosim::task::{Outcome, RAW, Task, step};

/// obs, reward, terminated, state.
type Buffers<'py> = (
    Bound<'py, PyByteArray>,
    Bound<'py, PyByteArray>,
    Bound<'py, PyByteArray>,
    Bound<'py, PyByteArray>,
);

/// `step` from Python: the raw outputs, the previous measured angles and the
/// applied actions as bytes of float64; (obs, reward, terminated, state) as
/// bytearrays (writable: numpy.frombuffer gives arrays a caller may change),
/// terminated one byte per plant.
#[pyfunction]
#[pyo3(signature = (raw, previous, u, q, r, control_period, alive_bonus, limits, true_velocities))]
#[allow(clippy::too_many_arguments)]
pub fn pendulum_step<'py>(
    py: Python<'py>,
    raw: &[u8],
    previous: &[u8],
    u: &[u8],
    q: [f64; 4],
    r: f64,
    control_period: f64,
    alive_bonus: f64,
    limits: [f64; 2],
    true_velocities: bool,
) -> PyResult<Buffers<'py>> {
    let (raw, previous, u) = (
        f64s_of(raw, "raw")?,
        f64s_of(previous, "previous")?,
        f64s_of(u, "u")?,
    );
    let n = u.len();
    if raw.len() != RAW * n || previous.len() != 2 * n {
        return Err(CosimError::new_err(format!(
            "pendulum_step: {} raw values and {} previous angles for {n} plants (expected {} and {})",
            raw.len(),
            previous.len(),
            RAW * n,
            2 * n
        )));
    }
    let task = Task {
        q,
        r,
        control_period,
        alive_bonus,
        limits,
        true_velocities,
    };
    let (mut obs, mut reward, mut ended, mut state) =
        (vec![0.0; 4 * n], vec![0.0; n], vec![0; n], vec![0.0; 4 * n]);
    step(
        &task,
        &raw,
        &previous,
        &u,
        Outcome {
            obs: &mut obs,
            reward: &mut reward,
            ended: &mut ended,
            state: &mut state,
        },
    );
    Ok((
        PyByteArray::new(py, bytes_of(&obs)),
        PyByteArray::new(py, bytes_of(&reward)),
        PyByteArray::new(py, &ended),
        PyByteArray::new(py, bytes_of(&state)),
    ))
}

/// The bytes of float64 values, in the machine's order (what numpy.frombuffer reads).
fn bytes_of(values: &[f64]) -> &[u8] {
    // SAFETY: the bytes of initialized f64 values are initialized, u8 needs no alignment,
    // and the slice covers exactly the values' memory for as long as they are borrowed.
    unsafe { std::slice::from_raw_parts(values.as_ptr().cast::<u8>(), size_of_val(values)) }
}
