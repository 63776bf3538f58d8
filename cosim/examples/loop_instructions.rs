//! The paper's loop (dist/RotaryInvertedPendulumLoop.ssp, by default 10 s at
//! 1 kHz, recording what the metrics need: the states and u at every point,
//! the effort and cost read at the end) run
//! N times coupled, N times with each FMU stepped alone, or N times coupled
//! with each run's metrics computed after it (as a sweep does), for an
//! instruction counter to measure: `python -m rip.instruction_bench` runs it
//! under callgrind, which counts instructions whatever else the machine is doing.
//!
//! `loop_instructions coupled|alone|metrics N ORDERING [STOP_TIME]`

use std::path::Path;

use cosim::{Ordering, Run, RunSettings, System};

/// N coupled runs (`System::run`).
#[inline(never)]
fn coupled_runs(system: &System, settings: &RunSettings, n: usize) {
    for _ in 0..n {
        std::hint::black_box(system.run(settings).expect("the paper's loop runs"));
    }
}

/// N coupled runs, each with its metrics computed by [`metrics_of_run`].
fn metrics_runs(system: &System, settings: &RunSettings, n: usize) {
    for _ in 0..n {
        let run = system.run(settings).expect("the paper's loop runs");
        std::hint::black_box(metrics_of_run(&run, settings));
    }
}

/// The metrics of a run, as a sweep computes them (what the counter counts).
#[inline(never)]
fn metrics_of_run(run: &Run, settings: &RunSettings) -> [f64; 18] {
    cosim::batch::metrics_of(run, settings).expect("the run records what the metrics need")
}

/// N runs of the FMUs alone (`System::fmus_alone`); each makes a coupled run
/// first, to capture the inputs it replays, which the counter leaves out.
#[inline(never)]
fn alone_runs(system: &System, settings: &RunSettings, n: usize) {
    for _ in 0..n {
        std::hint::black_box(
            system
                .fmus_alone(settings, false)
                .expect("the paper's loop runs"),
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: loop_instructions coupled|alone|metrics N gauss-seidel|jacobi|jacobi-ivp [STOP_TIME]";
    let (mode, n, ordering, stop_time) = match &args[1..] {
        [mode, n, ordering] => (mode, n, ordering, "10"),
        [mode, n, ordering, stop_time] => (mode, n, ordering, stop_time.as_str()),
        _ => panic!("{usage}"),
    };
    let n: usize = n.parse().expect(usage);
    let ordering: Ordering = ordering.parse().expect(usage);
    let stop_time: f64 = stop_time.parse().expect(usage);
    let ssp = Path::new(env!("CARGO_MANIFEST_DIR")).join("../dist/RotaryInvertedPendulumLoop.ssp");
    let system =
        System::from_ssp(&ssp).unwrap_or_else(|e| panic!("{e} (run ./scripts/build first)"));
    let mut settings = RunSettings::new(0.0, stop_time, 1e-3, ordering);
    // what a sweep's runs record, and read at the end, for their metrics
    settings.record = Some(cosim::batch::SIGNALS.map(String::from).to_vec());
    settings.at_end = cosim::batch::AT_END.map(String::from).to_vec();
    match mode.as_str() {
        "coupled" => coupled_runs(&system, &settings, n),
        "alone" => alone_runs(&system, &settings, n),
        "metrics" => metrics_runs(&system, &settings, n),
        _ => panic!("{usage}"),
    }
}
