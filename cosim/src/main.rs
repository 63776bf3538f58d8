//! `cosim run FILE.ssp --stop-time 10 --step 1e-3 --ordering gauss-seidel
//! --set controller.q1=50 -o out.csv`: run an SSP 1.0 system of FMI 2.0
//! Co-Simulation FMUs and write the recorded variables as CSV.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::{Parser, Subcommand};
use cosim::{Ordering, Parameter, RunSettings, System, Value};

#[derive(Parser)]
#[command(
    name = "cosim",
    about = "Native co-simulation master for SSP 1.0 systems of FMI 2.0 Co-Simulation FMUs"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run an SSP and write the recorded variables as CSV (time first).
    Run {
        /// The .ssp package.
        ssp: PathBuf,
        /// Start time in s (default: the SSD's DefaultExperiment, else 0).
        // (negative numbers are values, so that a bad one gets the master's own message)
        #[arg(long, allow_negative_numbers = true)]
        start_time: Option<f64>,
        /// Stop time in s (default: the SSD's DefaultExperiment).
        #[arg(long, allow_negative_numbers = true)]
        stop_time: Option<f64>,
        /// Communication step in s.
        #[arg(long, allow_negative_numbers = true)]
        step: f64,
        /// gauss-seidel, jacobi (connectors start at zero) or jacobi-ivp
        /// (Jacobi after initial value propagation).
        #[arg(long, default_value = "gauss-seidel")]
        ordering: String,
        /// component.variable=value, applied after the SSP's parameter set
        /// (repeatable); an enumeration takes an item name.
        #[arg(long = "set", value_name = "COMPONENT.VARIABLE=VALUE")]
        set: Vec<String>,
        /// component.variable to record (repeatable; default: every output).
        #[arg(long = "record", value_name = "COMPONENT.VARIABLE")]
        record: Vec<String>,
        /// CSV file to write (default: standard output).
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    let Command::Run {
        ssp,
        start_time,
        stop_time,
        step,
        ordering,
        set,
        record,
        output,
    } = Cli::parse().command;
    match run(
        ssp, start_time, stop_time, step, &ordering, &set, record, output,
    ) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("cosim: {message}");
            ExitCode::FAILURE
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn run(
    ssp: PathBuf,
    start_time: Option<f64>,
    stop_time: Option<f64>,
    step: f64,
    ordering: &str,
    set: &[String],
    record: Vec<String>,
    output: Option<PathBuf>,
) -> Result<(), String> {
    let ordering: Ordering = ordering.parse().map_err(|e: cosim::Error| e.to_string())?;
    let mut parameters = Vec::new();
    for assignment in set {
        let (name, value) = assignment
            .split_once('=')
            .ok_or_else(|| format!("--set {assignment:?}: must be component.variable=value"))?;
        let (component, variable) = name
            .split_once('.')
            .ok_or_else(|| format!("--set {assignment:?}: the name must be component.variable"))?;
        parameters.push(Parameter {
            component: component.to_owned(),
            variable: variable.to_owned(),
            value: Value::parse(value).map_err(|why| format!("--set {assignment:?}: {why}"))?,
        });
    }
    let system = System::from_ssp(&ssp).map_err(|e| e.to_string())?;
    let start_time = start_time.or(system.experiment.start_time).unwrap_or(0.0);
    let stop_time = stop_time
        .or(system.experiment.stop_time)
        .ok_or("--stop-time is needed: the SSD has no DefaultExperiment stopTime")?;
    let mut settings = RunSettings::new(start_time, stop_time, step, ordering);
    settings.parameters = parameters;
    settings.record = (!record.is_empty()).then_some(record);
    let started = Instant::now();
    let (run, error) = match system.run(&settings) {
        Ok(run) => (run, None),
        Err(failure) => match failure.partial {
            Some(run) => (*run, Some(failure.error)),
            None => return Err(failure.error.to_string()),
        },
    };
    let elapsed = started.elapsed().as_secs_f64();
    for message in &run.log {
        if message.status != "OK" {
            eprintln!("{message}");
        }
    }
    let whole = system.whole_number_columns(&run.recording.columns);
    let written = match &output {
        Some(path) => {
            let file =
                std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
            run.recording
                .write_csv_typed(std::io::BufWriter::new(file), &whole)
                .map_err(|e| format!("{}: {e}", path.display()))?;
            path.display().to_string()
        }
        None => {
            run.recording
                .write_csv_typed(std::io::stdout().lock(), &whole)
                .map_err(|e| e.to_string())?;
            "standard output".into()
        }
    };
    let simulated = run.recording.time.last().copied().unwrap_or(start_time) - start_time;
    // A run that fails in its first step has recorded one row, its start.
    let (rows, columns) = (run.recording.rows(), run.recording.columns.len());
    eprintln!(
        "cosim: {rows} {} of {columns} {} to {written}; {simulated} s simulated in {:.3} ms ({ordering})",
        if rows == 1 { "row" } else { "rows" },
        if columns == 1 {
            "variable"
        } else {
            "variables"
        },
        elapsed * 1e3
    );
    match error {
        None => Ok(()),
        Some(e) => Err(format!(
            "the run stopped at t = {simulated} s: {e} (the rows until then are written)"
        )),
    }
}
