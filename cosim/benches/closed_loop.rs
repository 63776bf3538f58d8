//! The project's SSP (dist/RotaryInvertedPendulumLoop.ssp: the paper's
//! closed loop, discrete LQR Q3, x0 = [0, 0.1, 0, 0]) for 10 s at 1 kHz:
//! what the FMUs cost on their own (each stepped alone with its inputs
//! replayed: `System::fmus_alone`), what the master adds to that, and the
//! real-time factor, in each ordering, recording the states and u (what a
//! sweep's metrics need at every point; the effort and cost they need are read
//! at the end) and recording every output. CPU time of the
//! benchmarking thread per run (a shared machine's other jobs do not count),
//! median of repeated runs whose measurements are interleaved, FMUs
//! extracted once. `cargo bench -p cosim`
//! prints the figures; `python -m rip.bench` compares with fmpy and scipy.

use std::path::Path;

use cosim::{Ordering, RunSettings, System};

const RUNS: usize = 31;
const STOP: f64 = 10.0;
/// What a sweep's run records (the closed loop's states and input) and reads
/// at its end (the effort and cost) for its metrics.
fn for_metrics(ordering: Ordering) -> RunSettings {
    let mut settings = RunSettings::new(0.0, STOP, 1e-3, ordering);
    settings.record = Some(cosim::batch::SIGNALS.map(String::from).to_vec());
    settings.at_end = cosim::batch::AT_END.map(String::from).to_vec();
    settings
}

fn median(mut samples: Vec<f64>) -> f64 {
    samples.sort_by(f64::total_cmp);
    samples[samples.len() / 2]
}

fn cpu_seconds(f: impl FnOnce()) -> f64 {
    let started = cosim::cpu_time();
    f();
    cosim::cpu_time() - started
}

fn main() {
    let ssp = Path::new(env!("CARGO_MANIFEST_DIR")).join("../dist/RotaryInvertedPendulumLoop.ssp");
    let system =
        System::from_ssp(&ssp).unwrap_or_else(|e| panic!("{e} (run ./scripts/build first)"));
    println!(
        "10 s closed loop at 1 kHz, discrete LQR Q3 (CPU time, median of {RUNS} runs; \
         targets: <= 10 ms per run = 1000x real time, master <= 20 % over the FMUs alone)"
    );
    println!(
        "{:>12} {:>9} | {:>8} {:>8} {:>8} | {:>7} {:>7} {:>7} {:>7} | {:>8} {:>8}",
        "ordering",
        "records",
        "plant",
        "control",
        "+reads",
        "init",
        "loop",
        "run",
        "x real",
        "master+%",
        "own+%"
    );
    for ordering in Ordering::ALL {
        let settings = for_metrics(ordering);
        let mut every = settings.clone();
        every.record = None;
        every.at_end = Vec::new();
        // Instantiation and initialization (the controller designs K there):
        // a run of one step.
        let mut one_step = settings.clone();
        one_step.stop_time = 1e-3;
        // One sample of each figure per round, so that a change of the
        // machine's load falls on all of them alike.
        let mut samples: [Vec<f64>; 6] = Default::default();
        for _ in 0..RUNS {
            let (_, alone) = system
                .fmus_alone(&settings, false)
                .expect("the paper's loop runs");
            samples[0].push(alone[0].seconds);
            samples[1].push(alone[1].seconds);
            let (_, alone) = system.fmus_alone(&settings, true).unwrap();
            samples[5].push(alone.iter().map(|a| a.seconds).sum());
            samples[2].push(cpu_seconds(|| {
                std::hint::black_box(system.run(&one_step).unwrap());
            }));
            samples[3].push(cpu_seconds(|| {
                std::hint::black_box(system.run(&settings).unwrap());
            }));
            samples[4].push(cpu_seconds(|| {
                std::hint::black_box(system.run(&every).unwrap());
            }));
        }
        let [plant, controller, init, states, every, reading] = samples.map(median);
        for (records, run, reading) in [
            ("states+u", states, Some(reading)),
            ("every out", every, None),
        ] {
            let looping = run - init;
            let stepping = plant + controller;
            println!(
                "{:>12} {:>9} | {:>6.2}ms {:>6.2}ms {:>8} | {:>5.2}ms {:>5.2}ms {:>5.2}ms {:>7.0} | {:>7.1}% {:>8}",
                ordering.name(),
                records,
                plant * 1e3,
                controller * 1e3,
                reading.map_or("".into(), |r| format!("{:.2}ms", (r - stepping) * 1e3)),
                init * 1e3,
                looping * 1e3,
                run * 1e3,
                STOP / run,
                (looping / stepping - 1.0) * 100.0,
                reading.map_or("".into(), |r| format!(
                    "{:.1}%",
                    (looping / r - 1.0) * 100.0
                )),
            );
        }
    }
    // What a sweep computes beside each run instead of returning its trajectory.
    let settings = for_metrics(Ordering::GaussSeidel);
    let run = system.run(&settings).expect("the paper's loop runs");
    let metrics = median(
        (0..RUNS)
            .map(|_| {
                cpu_seconds(|| {
                    std::hint::black_box(cosim::batch::metrics_of(&run, &settings).unwrap());
                })
            })
            .collect(),
    );
    println!(
        "metrics of one run (cosim::batch::metrics_of, as a sweep computes them): {:.3} ms",
        metrics * 1e3
    );
    println!(
        "plant, control: each FMU stepped alone through the 10 000 steps, its inputs replayed \
         (fmi2Set + fmi2DoStep); +reads: what it adds to those runs alone to read what the loop \
         reads of each FMU where the loop reads it (these FMUs compute their outputs when they are \
         read: the controller its law, once per step, as in the loop); init: instantiation and \
         initialization of both; loop = run - init; master+% = loop / (plant + control) - 1; \
         own+% = loop / (plant + control + reads) - 1, the master's own work. The inputs the FMUs \
         alone replay are gathered into a row per step before the clock starts: their loop is \
         the fmi2Set and fmi2DoStep calls (through cosim's wrappers of them), and nothing of the \
         replay's own bookkeeping"
    );
}
