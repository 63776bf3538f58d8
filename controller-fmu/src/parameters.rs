//! From the parameters to what the designs take, and the parameters to blame
//! when the exit of initialization is refused.

use super::*;

/// The design parameters as [`design::design`] takes them.
pub fn design_input(v: &Values) -> Result<DesignInput, String> {
    let method = Method::of_parameter("design", v.integer(Var::design))?;
    let pole = |re: Var, im: Var| Complex::new(v.real(re), v.real(im));
    Ok(DesignInput {
        method,
        poles: [
            pole(Var::p1_re, Var::p1_im),
            pole(Var::p2_re, Var::p2_im),
            pole(Var::p3_re, Var::p3_im),
            pole(Var::p4_re, Var::p4_im),
        ],
        q: [Var::q1, Var::q2, Var::q3, Var::q4].map(|q| v.real(q)),
        r: v.real(Var::r),
        sample_period: v.real(Var::sample_period),
        plant: PARAMS.params(v),
        manual_k: [
            Var::manual_K1,
            Var::manual_K2,
            Var::manual_K3,
            Var::manual_K4,
        ]
        .map(|k| v.real(k)),
        mpc_block: v.integer(Var::mpc_block),
    })
}

/// The swing-up parameters (with the design model of [`design_input`]).
pub fn swing_up_input(v: &Values, plant: Params) -> SwingUp {
    SwingUp {
        energy_target: v.real(Var::swing_energy_target),
        gain: v.real(Var::swing_gain),
        accel_max: v.real(Var::swing_accel_max),
        arm_stiffness: v.real(Var::swing_arm_stiffness),
        arm_damping: v.real(Var::swing_arm_damping),
        catch_angle: v.real(Var::catch_angle),
        catch_rate: v.real(Var::catch_rate),
        release_angle: v.real(Var::release_angle),
        plant,
    }
}

/// Whether the parameter strategy is swing_up (anything but 0 and 1 is refused).
pub(crate) fn swing_up_strategy(v: &Values) -> Result<bool, String> {
    let strategy = Strategy::of_parameter("strategy", v.integer(Var::strategy))?;
    Ok(strategy == Strategy::SwingUp)
}

/// The parameters whose value alone makes the exit of initialization fail, as `name = value`:
/// each numeric parameter set away from its start value for which that start value makes it
/// pass. (The enumerations and Booleans that choose the design, the estimator and the strategy
/// are not blamed: they choose what is computed.)
fn blamed_parameters(given: &Values, experiment: &Experiment) -> Vec<String> {
    let start = Values::start(VARIABLES);
    VARIABLES
        .iter()
        .enumerate()
        .filter(|(i, var)| {
            var.causality == Parameter
                && matches!(
                    var.kind,
                    model_description::Kind::Real { .. } | model_description::Kind::Integer { .. }
                )
                && given.get(*i) != start.get(*i)
        })
        .filter(|(i, _)| {
            let mut trial = given.clone();
            trial.set(*i, start.get(*i));
            let log = Logger::new(Box::new(fmu_core::NoSink), false);
            Controller::new(&trial)
                .initialize(&mut trial, experiment, &log)
                .is_ok()
        })
        .map(|(i, var)| match given.get(i) {
            fmu_core::Value::Float64(x) => format!("{} = {}", var.name, g(x)),
            fmu_core::Value::Int32(n) => format!("{} = {n}", var.name),
            other => format!("{} = {other:?}", var.name),
        })
        .collect()
}

/// A refusal of the exit of initialization, with the parameter(s) at fault named where the
/// message does not name them already.
pub(crate) fn with_the_cause(message: String, given: &Values, experiment: &Experiment) -> String {
    let blamed = blamed_parameters(given, experiment);
    let named = blamed.iter().any(|b| {
        let name = b.split(" = ").next().unwrap_or(b);
        message.contains(&format!("{name} = "))
    });
    match blamed.len() {
        0 => message,
        _ if named => message,
        1 => format!(
            "{message}; the cause is parameter {} (with its start value the initialization \
             succeeds)",
            blamed[0]
        ),
        _ => format!(
            "{message}; the cause is one of the parameters {} (with the start value of any one \
             of them the initialization succeeds)",
            blamed.join(", ")
        ),
    }
}
