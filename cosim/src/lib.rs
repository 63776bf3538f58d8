//! A native co-simulation master for FMI 2.0 Co-Simulation FMUs coupled as an
//! SSP 1.0 system.
//!
//! ```no_run
//! use cosim::{Ordering, RunSettings, System};
//! let system = System::from_ssp("dist/RotaryInvertedPendulumLoop.ssp".as_ref())?;
//! let settings = RunSettings::new(0.0, 10.0, 1e-3, Ordering::GaussSeidel);
//! let run = system.run(&settings).map_err(|f| f.error)?;
//! println!("{} rows of {:?}", run.recording.time.len(), run.recording.columns);
//! # Ok::<(), cosim::Error>(())
//! ```
//!
//! - [`ssp`] reads the package (components, connectors, connections, the
//!   bound SSV parameter sets); [`model_description`] what the master needs
//!   of each FMU's `modelDescription.xml`.
//! - [`fmu`] extracts each FMU to a temporary directory and loads its binary
//!   through rust-fmi (the `fmi` crate); the FMUs' logger calls reach
//!   [`log`] and are kept with the run.
//! - [`system`] checks the coupling against the FMUs and runs it in one of
//!   three orderings, call for call as the Python master `scripts/rip/fmpy_master.py`.
//! - [`batch`] runs many settings on every core, [`metrics`] computes a run's
//!   metrics where it ran, [`plants`] steps many instances of one FMU in
//!   lockstep (the vector environment), and [`task`] is that environment's
//!   per-step arithmetic.

pub mod batch;
pub mod fmu;
pub mod log;
pub mod metrics;
pub mod model_description;
pub mod plants;
pub mod replay;
pub mod ssp;
pub mod system;
pub mod task;

pub use fmu::Fmu;
pub use log::LogMessage;
pub use plants::{Plants, PlantsSpec};
pub use replay::Replay;
pub use ssp::{Connection, Parameter, Value};
pub use system::{Alone, Failure, Ordering, Recording, Run, RunSettings, StepInput, System};

/// A number in messages: Rust's `{}` without an exponent would print 5e-324 with 324 zeros;
/// very small and very large magnitudes get one (`5e-324`, `1e300`), the rest stay plain.
pub fn short(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-4..1e15).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// A size in messages, to two decimals: `1.25 GiB`, `64 MiB`, `300 bytes`.
pub fn format_size(bytes: u64) -> String {
    let units = [(1u64 << 30, "GiB"), (1 << 20, "MiB"), (1 << 10, "KiB")];
    match units.iter().find(|(size, _)| bytes >= *size) {
        Some(&(size, unit)) => {
            format!(
                "{} {unit}",
                (bytes as f64 / size as f64 * 100.0).round() / 100.0
            )
        }
        None => format!("{bytes} bytes"),
    }
}

/// Everything that stops a load or a run; each names the file, the
/// component and the variable concerned.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{file}: {reason}")]
    Ssp { file: String, reason: String },
    #[error("{file}: modelDescription.xml: {reason}")]
    ModelDescription { file: String, reason: String },
    #[error("component {component}: FMU {fmu} is missing")]
    MissingFmu { component: String, fmu: String },
    #[error("component {component}: cannot load {file}: {reason}")]
    Load {
        component: String,
        file: String,
        reason: String,
    },
    #[error("{context}: {reason}")]
    Coupling { context: String, reason: String },
    #[error("{component}.{variable}: {reason}")]
    Parameter {
        component: String,
        variable: String,
        reason: String,
    },
    #[error("{component}: {call} returned {status}{}", messages_suffix(.messages))]
    Fmi {
        component: String,
        call: String,
        status: String,
        /// The FMU's own log messages of this run, in order.
        messages: Vec<String>,
    },
    /// fmi2DoStep returned Discard, Error or Fatal.
    #[error("{component}: fmi2DoStep(t = {time}, h = {step}) returned {status}{}", messages_suffix(.messages))]
    StepRefused {
        component: String,
        time: f64,
        step: f64,
        status: String,
        messages: Vec<String>,
    },
    #[error("{0}")]
    Settings(String),
}

/// CPU seconds the calling thread has used (wall seconds since the first
/// call where the platform has no thread clock): what the benchmarks
/// measure, so that other jobs on a shared machine do not count.
pub fn cpu_time() -> f64 {
    #[cfg(unix)]
    {
        let mut t = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: clock_gettime writes one timespec to the pointer it is given.
        if unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) } == 0 {
            return t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9;
        }
    }
    static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    START
        .get_or_init(std::time::Instant::now)
        .elapsed()
        .as_secs_f64()
}

fn messages_suffix(messages: &[String]) -> String {
    if messages.is_empty() {
        String::new()
    } else {
        format!(": {}", messages.join("; "))
    }
}
