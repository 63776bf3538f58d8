//! `rip_cosim`: the native co-simulation master (crate `cosim`) for Python.
//!
//! ```python
//! import rip_cosim
//! system = rip_cosim.System.from_ssp("dist/RotaryInvertedPendulumLoop.ssp")  # FMUs extracted once
//! run = system.run(10.0, 1e-3, "gauss-seidel", parameters=[("controller", "q1", 50.0)])
//! runs = system.run_batch([[("plant", "m2", 0.03)], [("plant", "m2", 0.04)]], 10.0, 1e-3)
//! ```
//!
//! A run is a dict: `columns` (`component.variable`), `rows`, `time` and
//! `values` (bytes of float64, row-major, for numpy.frombuffer),
//! `after_init` [(name, value)], `at_end` [(name, value)], `log` [str] and `error` (None, or the
//! message of the FMU call that stopped the run; the data until then is kept;
//! `refused`: (component, time, step, status, messages) when it was fmi2DoStep).
//! The run wrapper used by the project is `rip.native` (scripts/rip/native.py).

use std::path::PathBuf;

mod gym;

use cosim::{Connection, Ordering, Parameter, RunSettings, StepInput, Value};
use pyo3::create_exception;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};

create_exception!(
    rip_cosim,
    CosimError,
    PyRuntimeError,
    "Loading or running a system failed; the message names the component and the variable."
);
create_exception!(
    rip_cosim,
    StepError,
    CosimError,
    "A run stopped in an FMU call; `partial` holds the run recorded until then; a refused step also has `component`, `time`, `step`, `status` and `messages`."
);

fn to_py_err(e: cosim::Error) -> PyErr {
    CosimError::new_err(e.to_string())
}

/// A value from Python: bool, int, float or str (an enumeration item).
fn value_of(v: &Bound<'_, PyAny>) -> PyResult<Value> {
    if let Ok(b) = v.extract::<bool>()
        && v.is_instance_of::<pyo3::types::PyBool>()
    {
        return Ok(Value::Boolean(b));
    }
    if v.is_instance_of::<pyo3::types::PyInt>() {
        return Ok(Value::Integer(v.extract()?));
    }
    if let Ok(x) = v.extract::<f64>() {
        return Ok(Value::Real(x));
    }
    if let Ok(s) = v.extract::<String>() {
        return Ok(Value::Text(s));
    }
    Err(pyo3::exceptions::PyTypeError::new_err(format!(
        "parameter value {v}: must be a bool, int, float or str"
    )))
}

/// [(component, variable, value)] from Python.
fn parameters_of(list: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<Parameter>> {
    let Some(list) = list else {
        return Ok(Vec::new());
    };
    let mut parameters = Vec::new();
    for item in list.try_iter()? {
        let (component, variable, value): (String, String, Bound<'_, PyAny>) = item?.extract()?;
        parameters.push(Parameter {
            component,
            variable,
            value: value_of(&value)?,
        });
    }
    Ok(parameters)
}

fn value_to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Real(x) => x.into_pyobject(py)?.into_any(),
        Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        Value::Boolean(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Text(s) => s.into_pyobject(py)?.into_any(),
    })
}

/// The values' bytes written straight into a new bytes object (no copy between).
fn f64_bytes<'py>(py: Python<'py>, values: &[f64]) -> PyResult<Bound<'py, PyBytes>> {
    PyBytes::new_with(py, std::mem::size_of_val(values), |out| {
        for (chunk, v) in out.chunks_exact_mut(8).zip(values) {
            chunk.copy_from_slice(&v.to_ne_bytes());
        }
        Ok(())
    })
}

fn run_to_py<'py>(
    py: Python<'py>,
    run: &cosim::Run,
    error: Option<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("columns", &run.recording.columns)?;
    d.set_item("rows", run.recording.rows())?;
    d.set_item("time", f64_bytes(py, &run.recording.time)?)?;
    d.set_item("values", f64_bytes(py, &run.recording.values)?)?;
    let after_init = PyList::empty(py);
    for (name, value) in &run.after_init {
        after_init.append((name, value_to_py(py, value)?))?;
    }
    d.set_item("after_init", after_init)?;
    let at_end = PyList::empty(py);
    for (name, value) in &run.at_end {
        at_end.append((name, value_to_py(py, value)?))?;
    }
    d.set_item("at_end", at_end)?;
    let log: Vec<String> = run.log.iter().map(|m| m.to_string()).collect();
    d.set_item("log", log)?;
    d.set_item("error", error)?;
    Ok(d)
}

/// A system of FMUs loaded once: each FMU is extracted to a temporary
/// directory when the System is made and removed when it is freed, so any
/// number of runs (`run`, or `run_batch` for many parameter sets in one call,
/// without the GIL) reuse the extracted binaries; every run instantiates the
/// FMUs afresh.
#[pyclass(frozen, module = "rip_cosim")]
struct System {
    inner: cosim::System,
}

/// A run's settings from Python's arguments, before its parameters.
#[allow(clippy::too_many_arguments)]
fn run_settings(
    stop_time: f64,
    step: f64,
    ordering: &str,
    start_time: f64,
    record: Option<Vec<String>>,
    after_init: Option<Vec<String>>,
    at_end: Option<Vec<String>>,
    step_inputs: Option<Vec<(String, f64, f64, f64)>>,
) -> PyResult<RunSettings> {
    let ordering = ordering.parse().map_err(to_py_err)?;
    let mut settings = RunSettings::new(start_time, stop_time, step, ordering);
    settings.record = record;
    settings.after_init = after_init;
    settings.at_end = at_end.unwrap_or_default();
    settings.step_inputs = step_inputs
        .unwrap_or_default()
        .into_iter()
        .map(|(variable, before, after, at)| StepInput {
            variable,
            before,
            after,
            at,
        })
        .collect();
    Ok(settings)
}

#[pymethods]
impl System {
    /// Load an SSP 1.0 package (its bound parameter sets apply to every run).
    #[staticmethod]
    fn from_ssp(py: Python<'_>, path: PathBuf) -> PyResult<System> {
        let inner = py
            .detach(|| cosim::System::from_ssp(&path))
            .map_err(to_py_err)?;
        Ok(System { inner })
    }

    /// A system of FMU files: fmus [(component, path)], connections
    /// [(start component, output, end component, input)].
    #[staticmethod]
    #[pyo3(signature = (fmus, connections, name = "system"))]
    fn from_fmus(
        py: Python<'_>,
        fmus: Vec<(String, PathBuf)>,
        connections: Vec<(String, String, String, String)>,
        name: &str,
    ) -> PyResult<System> {
        let connections = connections
            .into_iter()
            .map(|(a, x, b, y)| Connection {
                start_element: a,
                start_connector: x,
                end_element: b,
                end_connector: y,
            })
            .collect();
        let inner = py
            .detach(|| cosim::System::from_fmus(name, &fmus, connections))
            .map_err(to_py_err)?;
        Ok(System { inner })
    }

    /// The component names, in the order they are initialized and stepped.
    #[getter]
    fn components(&self) -> Vec<String> {
        self.inner
            .components
            .iter()
            .map(|c| c.name.clone())
            .collect()
    }

    /// The variable names of one component with the given causality, in the
    /// order of its ModelVariables.
    fn variables(&self, component: &str, causality: &str) -> PyResult<Vec<String>> {
        let c = self
            .inner
            .component(component)
            .ok_or_else(|| CosimError::new_err(format!("there is no component {component}")))?;
        Ok(c.fmu
            .model_description
            .names(causality)
            .into_iter()
            .map(String::from)
            .collect())
    }

    /// The parameters bound by the SSP: [(component, variable, value)].
    #[getter]
    fn parameters<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<Vec<(String, String, Bound<'py, PyAny>)>> {
        self.inner
            .parameters
            .iter()
            .map(|p| {
                Ok((
                    p.component.clone(),
                    p.variable.clone(),
                    value_to_py(py, &p.value)?,
                ))
            })
            .collect()
    }

    /// One run; parameters [(component, variable, value)] apply after the
    /// SSP's. record: names to record (None: every output); after_init: names
    /// read after initialization (None: every calculated parameter that is a
    /// number); at_end: names read once after the last step (the values the
    /// run ends with, in `at_end`, without a column each); a String variable
    /// in any of the three is refused; step_inputs: [(component.variable, before, after, at)], Real inputs the
    /// master sets at every point (a set-point step: `after` from the first
    /// point t >= at). Raises StepError (with .partial) when an FMU call stops
    /// the run.
    #[pyo3(signature = (stop_time, step, ordering = "gauss-seidel", start_time = 0.0, parameters = None, record = None, after_init = None, at_end = None, step_inputs = None))]
    #[allow(clippy::too_many_arguments)]
    fn run<'py>(
        &self,
        py: Python<'py>,
        stop_time: f64,
        step: f64,
        ordering: &str,
        start_time: f64,
        parameters: Option<&Bound<'py, PyAny>>,
        record: Option<Vec<String>>,
        after_init: Option<Vec<String>>,
        at_end: Option<Vec<String>>,
        step_inputs: Option<Vec<(String, f64, f64, f64)>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let mut settings = run_settings(
            stop_time,
            step,
            ordering,
            start_time,
            record,
            after_init,
            at_end,
            step_inputs,
        )?;
        settings.parameters = parameters_of(parameters)?;
        match py.detach(|| self.inner.run(&settings)) {
            Ok(run) => run_to_py(py, &run, None),
            Err(failure) => {
                let message = failure.error.to_string();
                match failure.partial {
                    None => Err(CosimError::new_err(message)),
                    Some(run) => {
                        let err = StepError::new_err(message.clone());
                        let value = err.value(py);
                        value.setattr("partial", run_to_py(py, &run, Some(message))?)?;
                        if let cosim::Error::StepRefused {
                            component,
                            time,
                            step,
                            status,
                            messages,
                        } = &failure.error
                        {
                            value.setattr("component", component)?;
                            value.setattr("time", time)?;
                            value.setattr("step", step)?;
                            value.setattr("status", status)?;
                            value.setattr("messages", messages)?;
                        }
                        Err(err)
                    }
                }
            }
        }
    }

    /// What the FMUs cost on their own (cosim's `System::fmus_alone`): the
    /// coupled run, then each FMU stepped alone through the same points with
    /// its inputs replayed (fmi2Set + fmi2DoStep; with read=True also reading
    /// what the coupled run reads of it, where it reads it, each value read
    /// checked against the coupled run's). Returns [(component, CPU seconds of
    /// that loop, CPU seconds of its instantiation and initialization)], in
    /// component order.
    #[pyo3(signature = (stop_time, step, ordering = "gauss-seidel", start_time = 0.0, parameters = None, record = None, read = false))]
    #[allow(clippy::too_many_arguments)]
    fn fmus_alone(
        &self,
        py: Python<'_>,
        stop_time: f64,
        step: f64,
        ordering: &str,
        start_time: f64,
        parameters: Option<&Bound<'_, PyAny>>,
        record: Option<Vec<String>>,
        read: bool,
    ) -> PyResult<Vec<(String, f64, f64)>> {
        let mut settings = run_settings(
            stop_time,
            step,
            ordering,
            start_time,
            record,
            Some(Vec::new()),
            None,
            None,
        )?;
        settings.parameters = parameters_of(parameters)?;
        let (_, alone) = py
            .detach(|| self.inner.fmus_alone(&settings, read))
            .map_err(|f| CosimError::new_err(f.error.to_string()))?;
        Ok(alone
            .into_iter()
            .map(|a| (a.component, a.seconds, a.init_seconds))
            .collect())
    }

    /// Many runs in one call, one per parameter set, without the GIL: a list
    /// of run dicts in the same order. A run that an FMU call stopped has its
    /// message in `error` and the data until then; a parameter set that cannot
    /// be applied raises CosimError before anything runs. step_inputs as in
    /// `run`, the same for every run.
    ///
    /// threads: runs at once, each on instances of its own (the same bits as
    /// one by one). metrics: each run's metrics (cosim's `metrics`, the
    /// definitions of rip.metrics) under `metrics`, computed here, and no
    /// trajectory (`values` empty): the record must hold the states and u, and
    /// the record or at_end the effort and cost (rip.metrics.NEEDS).
    #[pyo3(signature = (parameter_sets, stop_time, step, ordering = "gauss-seidel", start_time = 0.0, record = None, after_init = None, at_end = None, step_inputs = None, threads = 1, metrics = false))]
    #[allow(clippy::too_many_arguments)]
    fn run_batch<'py>(
        &self,
        py: Python<'py>,
        parameter_sets: &Bound<'py, PyAny>,
        stop_time: f64,
        step: f64,
        ordering: &str,
        start_time: f64,
        record: Option<Vec<String>>,
        after_init: Option<Vec<String>>,
        at_end: Option<Vec<String>>,
        step_inputs: Option<Vec<(String, f64, f64, f64)>>,
        threads: i64,
        metrics: bool,
    ) -> PyResult<Bound<'py, PyList>> {
        // Signed, so that a negative count is named here rather than by the conversion.
        let threads = match usize::try_from(threads) {
            Ok(n) if n >= 1 => n,
            _ => {
                return Err(CosimError::new_err(format!(
                    "threads {threads}: at least one is needed"
                )));
            }
        };
        let settings = run_settings(
            stop_time,
            step,
            ordering,
            start_time,
            record,
            after_init,
            at_end,
            step_inputs,
        )?;
        let mut all = Vec::new();
        for set in parameter_sets.try_iter()? {
            let mut run = settings.clone();
            run.parameters = parameters_of(Some(&set?))?;
            all.push(run);
        }
        type Measured = (
            Result<cosim::Run, cosim::Failure>,
            Option<Result<[f64; 18], String>>,
        );
        // The metrics travel, not the trajectory: each run's recording is reduced to its
        // metrics on the thread that ran it, and freed there.
        let strip = |mut run: cosim::Run| {
            if metrics {
                run.recording.values = Vec::new();
            }
            run
        };
        let outcomes: Vec<Measured> = py.detach(|| {
            cosim::batch::run_each(&self.inner, &all, threads, |outcome, s| {
                // a run that stopped has no metrics: its error is its result
                let measured = match (&outcome, metrics) {
                    (Ok(run), true) => Some(cosim::batch::metrics_of(run, s)),
                    _ => None,
                };
                let outcome = outcome.map(strip).map_err(|mut failure| {
                    failure.partial = failure.partial.map(|run| Box::new(strip(*run)));
                    failure
                });
                (outcome, measured)
            })
        });
        let list = PyList::empty(py);
        for (outcome, measured) in outcomes {
            let d = match outcome {
                Ok(run) => run_to_py(py, &run, None)?,
                Err(failure) => {
                    let message = failure.error.to_string();
                    let run = failure.partial.map(|r| *r).unwrap_or_default();
                    let d = run_to_py(py, &run, Some(message))?;
                    if let cosim::Error::StepRefused {
                        component,
                        time,
                        step,
                        status,
                        messages,
                    } = &failure.error
                    {
                        d.set_item("refused", (component, time, step, status, messages))?;
                    }
                    d
                }
            };
            match measured {
                Some(Ok(m)) => d.set_item("metrics", metrics_to_py(py, &m)?)?,
                Some(Err(why)) => d.set_item("metrics_error", why)?,
                None => {}
            }
            list.append(d)?;
        }
        Ok(list)
    }

    /// One component driven alone through sampled inputs (cosim's `System::replay`), once
    /// per parameter set, without the GIL: times (strictly increasing), inputs
    /// [(input name, [value per time])] held between the samples, record [Real variable
    /// names] read at every time. Returns one dict per parameter set: `values` (bytes of
    /// float64, row-major, one row per time), `log` [str] and `error` (None, or the message
    /// of the call that failed; `values` is then empty).
    #[pyo3(signature = (component, times, inputs, parameter_sets, record))]
    fn replay<'py>(
        &self,
        py: Python<'py>,
        component: &str,
        times: Vec<f64>,
        inputs: Vec<(String, Vec<f64>)>,
        parameter_sets: &Bound<'py, PyAny>,
        record: Vec<String>,
    ) -> PyResult<Bound<'py, PyList>> {
        let mut sets = Vec::new();
        for set in parameter_sets.try_iter()? {
            sets.push(parameters_of(Some(&set?))?);
        }
        let outcomes: Vec<Result<cosim::Replay, cosim::Error>> = py.detach(|| {
            sets.iter()
                .map(|p| self.inner.replay(component, &times, &inputs, p, &record))
                .collect()
        });
        let list = PyList::empty(py);
        for outcome in outcomes {
            let d = PyDict::new(py);
            match outcome {
                Ok(replay) => {
                    d.set_item("values", f64_bytes(py, &replay.recording.values)?)?;
                    let log: Vec<String> = replay.log.iter().map(|m| m.to_string()).collect();
                    d.set_item("log", log)?;
                    d.set_item("error", py.None())?;
                }
                Err(e) => {
                    d.set_item("values", PyBytes::new(py, &[]))?;
                    d.set_item("log", PyList::empty(py))?;
                    d.set_item("error", e.to_string())?;
                }
            }
            list.append(d)?;
        }
        Ok(list)
    }
}

/// {key: value} in the order of cosim::metrics::KEYS (settled a bool).
fn metrics_to_py<'py>(py: Python<'py>, m: &[f64; 18]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (key, &value) in cosim::metrics::KEYS.iter().zip(m) {
        if *key == "settled" {
            d.set_item(key, value != 0.0)?;
        } else {
            d.set_item(key, value)?;
        }
    }
    Ok(d)
}

/// The metrics of one run's signals (cosim's `metrics`): what a sweep
/// computes beside each run, for a caller that has the signals at hand.
#[pyfunction]
#[pyo3(signature = (time, theta1, theta2, omega1, omega2, u, effort, cost, set_point = None))]
#[allow(clippy::too_many_arguments)]
fn metrics<'py>(
    py: Python<'py>,
    time: Vec<f64>,
    theta1: Vec<f64>,
    theta2: Vec<f64>,
    omega1: Vec<f64>,
    omega2: Vec<f64>,
    u: Vec<f64>,
    effort: Vec<f64>,
    cost: Vec<f64>,
    set_point: Option<Vec<f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let n = time.len();
    let lengths = [&theta1, &theta2, &omega1, &omega2, &u, &effort, &cost];
    if n == 0
        || lengths.iter().any(|v| v.len() != n)
        || set_point.as_ref().is_some_and(|s| s.len() != n)
    {
        return Err(CosimError::new_err(format!(
            "metrics: every signal needs the {n} points of time (and at least one)"
        )));
    }
    let m = cosim::metrics::compute(&cosim::metrics::Signals {
        time: &time,
        theta1: &theta1,
        theta2: &theta2,
        omega1: &omega1,
        omega2: &omega2,
        u: &u,
        effort: effort[n - 1],
        cost: cost[n - 1],
        set_point: set_point.as_deref(),
    });
    metrics_to_py(py, &m)
}

fn f64s_of(bytes: &[u8], what: &str) -> PyResult<Vec<f64>> {
    if !bytes.len().is_multiple_of(8) {
        return Err(CosimError::new_err(format!(
            "{what}: {} bytes is not a whole number of float64 values",
            bytes.len()
        )));
    }
    Ok(bytes
        .chunks_exact(8)
        .map(|c| f64::from_ne_bytes(c.try_into().expect("8 bytes")))
        .collect())
}

/// Many instances of one FMU stepped in lockstep on worker threads (crate
/// cosim's `Plants`): the engine of `rip.gym`'s vector environment.
/// Values travel as bytes of float64 (numpy's `tobytes()` / `frombuffer`).
#[pyclass(frozen, module = "rip_cosim")]
struct Plants {
    /// One caller at a time (the workers' queues are not shared).
    inner: std::sync::Mutex<cosim::Plants>,
}

impl Plants {
    fn with<T: Send>(
        &self,
        py: Python<'_>,
        call: impl FnOnce(&cosim::Plants) -> Result<T, cosim::Error> + Send,
    ) -> PyResult<T> {
        py.detach(|| {
            let plants = self
                .inner
                .lock()
                .map_err(|_| cosim::Error::Settings("an earlier call panicked".into()))?;
            call(&plants)
        })
        .map_err(to_py_err)
    }
}

#[pymethods]
impl Plants {
    /// `count` instances of the FMU at `path`; each action sets the Real
    /// `inputs` and takes `steps_per_action` communication steps of `step`
    /// seconds, then reads the Real outputs `observe`; a reset sets the
    /// `parameters` (Real, Integer or Boolean) and initializes at t = 0.
    #[new]
    #[pyo3(signature = (path, count, inputs, observe, parameters, step, steps_per_action, threads))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        path: PathBuf,
        count: usize,
        inputs: Vec<String>,
        observe: Vec<String>,
        parameters: Vec<String>,
        step: f64,
        steps_per_action: usize,
        threads: usize,
    ) -> PyResult<Plants> {
        let spec = cosim::PlantsSpec {
            inputs,
            observe,
            parameters,
            step,
            steps_per_action,
            threads,
        };
        let inner = py
            .detach(|| {
                let fmu = cosim::Fmu::from_path("plant", &path)?;
                cosim::Plants::new(std::sync::Arc::new(fmu), count, spec)
            })
            .map_err(to_py_err)?;
        Ok(Plants {
            inner: std::sync::Mutex::new(inner),
        })
    }

    #[getter]
    fn count(&self, py: Python<'_>) -> PyResult<usize> {
        self.with(py, |p| Ok(p.count()))
    }

    /// Start the instances `indices` afresh with `values` (bytes of float64,
    /// one row of len(parameters) per index): (their observations as bytes,
    /// the FMUs' log messages).
    fn reset<'py>(
        &self,
        py: Python<'py>,
        indices: Vec<usize>,
        values: &[u8],
    ) -> PyResult<(Bound<'py, PyBytes>, Vec<String>)> {
        let values = f64s_of(values, "reset values")?;
        let (obs, log) = self.with(py, |p| p.reset(&indices, &values))?;
        Ok((f64_bytes(py, &obs)?, log))
    }

    /// One action of every instance (bytes of float64, len(inputs) per
    /// instance), except the instances `restarts`, which start afresh with
    /// `values` as a reset does, in the same call: (the observations as
    /// bytes, the FMUs' log messages).
    #[pyo3(signature = (inputs, restarts = Vec::new(), values = None))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        inputs: &[u8],
        restarts: Vec<usize>,
        values: Option<&[u8]>,
    ) -> PyResult<(Bound<'py, PyBytes>, Vec<String>)> {
        let inputs = f64s_of(inputs, "step inputs")?;
        let values = f64s_of(values.unwrap_or_default(), "restart values")?;
        let (obs, log) = self.with(py, |p| p.step_restarting(&inputs, &restarts, &values))?;
        Ok((f64_bytes(py, &obs)?, log))
    }
}

#[pymodule]
fn rip_cosim(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<System>()?;
    m.add_class::<Plants>()?;
    m.add_function(wrap_pyfunction!(metrics, m)?)?;
    m.add_function(wrap_pyfunction!(gym::pendulum_step, m)?)?;
    m.add("CosimError", m.py().get_type::<CosimError>())?;
    m.add("StepError", m.py().get_type::<StepError>())?;
    m.add("ORDERINGS", Ordering::ALL.map(|o| o.name()).to_vec())?;
    Ok(())
}
