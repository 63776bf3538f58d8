//! The plan of a run: which values are read and set, in which order, and where
//! they live; made once per run, so a step compares no names.

use std::collections::HashMap;

use crate::Error;
use crate::model_description::Causality;

use super::System;
use super::connections::coupling;
use super::settings::{Drive, Ordering, RunSettings};
use super::state::{Kind, PerKind, kind_of};

/// Values read from one FMU in one call per type, into contiguous slots.
#[derive(Debug, Default)]
pub(super) struct Fetch {
    pub(super) comp: usize,
    pub(super) vars: Vec<usize>,
    pub(super) vrs: PerKind<Vec<u32>>,
    pub(super) at: PerKind<usize>,
}

/// The connected inputs of one FMU, in connection order.
#[derive(Debug, Default)]
pub(super) struct Push {
    pub(super) vrs: PerKind<Vec<u32>>,
    /// The connector slot of each input.
    pub(super) connectors: PerKind<Vec<usize>>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Action {
    Fetch(usize),
    Push(usize),
    /// The step inputs of a component (`Plan::drives`).
    Drive(usize),
}

#[derive(Debug)]
pub(super) struct Plan {
    pub(super) fetches: Vec<Fetch>,
    /// The Gauss-Seidel actions of a communication point.
    pub(super) point: Vec<Action>,
    /// Per component: everything it records or connects, read last.
    pub(super) final_fetch: Vec<Fetch>,
    pub(super) pushes: Vec<Push>,
    /// Per link: the slot of its source value in `point`, and in `final_fetch`.
    pub(super) point_source: Vec<usize>,
    pub(super) final_source: Vec<usize>,
    /// Per recorded column: (kind, slot) where the ordering reads it.
    pub(super) record: Vec<(Kind, usize)>,
    /// Per recorded column: (kind, slot in `final_fetch`), and its component.
    pub(super) record_final: Vec<(Kind, usize)>,
    pub(super) record_component: Vec<usize>,
    pub(super) columns: Vec<String>,
    pub(super) after_init: Vec<(usize, usize)>,
    pub(super) slots: PerKind<usize>,
    /// The step inputs, resolved.
    pub(super) drives: Vec<Drive>,
}

impl System {
    pub(super) fn plan(&self, settings: &RunSettings) -> Result<Plan, Error> {
        let n = self.components.len();
        let md = |c: usize| &self.components[c].fmu.model_description;
        let drives = self.resolve_step_inputs(&settings.step_inputs)?;
        let has_drive = |c: usize| drives.iter().any(|d| d.comp == c);
        let mut driven = vec![false; n];
        // What each component records, in the order of its ModelVariables.
        let mut recorded: Vec<Vec<bool>> =
            (0..n).map(|c| vec![false; md(c).variables.len()]).collect();
        let mut record_order = Vec::new();
        match &settings.record {
            None => {
                for (c, flags) in recorded.iter_mut().enumerate() {
                    for (v, var) in md(c).variables.iter().enumerate() {
                        if var.causality == Causality::Output {
                            flags[v] = true;
                            record_order.push((c, v));
                        }
                    }
                }
            }
            Some(names) => {
                for name in names {
                    let (c, v) = self.locate(name, "recorded variable")?;
                    if kind_of(md(c).variables[v].var_type).is_none() {
                        return Err(Error::Settings(format!(
                            "{name}: String variables cannot be recorded"
                        )));
                    }
                    if !recorded[c][v] {
                        recorded[c][v] = true;
                        record_order.push((c, v));
                    }
                }
            }
        }
        let mut needed = recorded.clone();
        for l in &self.links {
            needed[l.src][l.src_var] = true;
        }
        let mut slots = PerKind::default();
        let mut new_fetch = |c: usize, vars: Vec<usize>| {
            let mut f = Fetch {
                comp: c,
                ..Fetch::default()
            };
            f.at = slots;
            for &v in &vars {
                let var = &md(c).variables[v];
                let k = kind_of(var.var_type).expect("no String variable is read");
                f.vrs[k].push(var.value_reference);
                slots[k] += 1;
            }
            f.vars = vars;
            f
        };
        let slot_in = |f: &Fetch, v: usize| -> (Kind, usize) {
            let var = &md(f.comp).variables[v];
            let kind = kind_of(var.var_type).expect("no String variable is read");
            let before = f
                .vars
                .iter()
                .take_while(|&&w| w != v)
                .filter(|&&w| kind_of(md(f.comp).variables[w].var_type) == Some(kind));
            (kind, f.at[kind] + before.count())
        };

        // Gauss-Seidel: which FMU is set and read when.
        let inputs_of = |c: usize| -> Vec<usize> {
            (0..self.links.len())
                .filter(|&l| self.links[l].dst == c)
                .collect()
        };
        let mut fetches: Vec<Fetch> = Vec::new();
        let mut point = Vec::new();
        let mut known: HashMap<(usize, usize), usize> = HashMap::new(); // (c, v) -> fetch
        let mut pushed = vec![false; n];
        let mut read_early: Vec<Vec<bool>> =
            (0..n).map(|c| vec![false; md(c).variables.len()]).collect();
        let mut point_source = vec![0; self.links.len()];
        while pushed.iter().any(|p| !p) {
            let ready = (0..n).find(|&c| {
                !pushed[c]
                    && inputs_of(c)
                        .iter()
                        .all(|&l| known.contains_key(&(self.links[l].src, self.links[l].src_var)))
            });
            if let Some(c) = ready {
                if !inputs_of(c).is_empty() {
                    point.push(Action::Push(c));
                }
                // As the Python master: its own inputs after the connected ones, before a read.
                if has_drive(c) && !driven[c] {
                    point.push(Action::Drive(c));
                    driven[c] = true;
                }
                // Each input takes the value its source had when it was read for this point.
                for l in inputs_of(c) {
                    let link = &self.links[l];
                    point_source[l] =
                        slot_in(&fetches[known[&(link.src, link.src_var)]], link.src_var).1;
                }
                pushed[c] = true;
                // A value read earlier in this point stays valid unless it
                // depends directly on an input just set: only the others are
                // read now (none for a plant whose recorded outputs are its
                // states).
                let set_now: Vec<usize> = inputs_of(c)
                    .iter()
                    .map(|&l| self.links[l].dst_var)
                    .collect();
                let vars: Vec<usize> = (0..md(c).variables.len())
                    .filter(|&v| {
                        needed[c][v]
                            && (!read_early[c][v]
                                || md(c)
                                    .direct_dependencies(v)
                                    .iter()
                                    .any(|d| set_now.contains(d)))
                    })
                    .collect();
                if !vars.is_empty() {
                    for &v in &vars {
                        known.insert((c, v), fetches.len());
                    }
                    point.push(Action::Fetch(fetches.len()));
                    fetches.push(new_fetch(c, vars));
                }
                continue;
            }
            // No FMU has all its inputs: read the first FMU whose connected
            // outputs need none of its unset inputs (all it records or
            // connects, as the fmpy master reads all outputs; the others are
            // read again once its inputs are set).
            let early = (0..n).filter(|&c| !pushed[c]).find_map(|c| {
                let connected: Vec<usize> = inputs_of(c)
                    .iter()
                    .map(|&l| self.links[l].dst_var)
                    .collect();
                let mut vars = Vec::new();
                for l in &self.links {
                    if l.src == c
                        && !known.contains_key(&(c, l.src_var))
                        && !vars.contains(&l.src_var)
                        && md(c)
                            .direct_dependencies(l.src_var)
                            .iter()
                            .all(|d| !connected.contains(d))
                    {
                        vars.push(l.src_var);
                    }
                }
                (!vars.is_empty()).then_some((c, vars))
            });
            let Some((c, vars)) = early else {
                let waiting: Vec<String> = (0..n)
                    .filter(|&c| !pushed[c])
                    .map(|c| self.components[c].name.clone())
                    .collect();
                return Err(coupling(
                    format!("system {}", self.name),
                    format!(
                        "algebraic loop: the outputs of {} all depend directly on inputs that are not yet set",
                        waiting.join(", ")
                    ),
                ));
            };
            // Only the outputs that depend on no unset input are known now;
            // everything else it needs is read too (in the same calls), for
            // the values that turn out not to depend on its inputs.
            for &v in &vars {
                known.insert((c, v), fetches.len());
            }
            let all: Vec<usize> = (0..md(c).variables.len())
                .filter(|&v| needed[c][v])
                .collect();
            for &v in &all {
                read_early[c][v] = true;
            }
            if has_drive(c) && !driven[c] {
                point.push(Action::Drive(c));
                driven[c] = true;
            }
            point.push(Action::Fetch(fetches.len()));
            fetches.push(new_fetch(c, all));
        }

        // Jacobi: each FMU reads everything it needs right after its step.
        let final_fetch: Vec<Fetch> = (0..n)
            .map(|c| {
                new_fetch(
                    c,
                    (0..md(c).variables.len())
                        .filter(|&v| needed[c][v])
                        .collect(),
                )
            })
            .collect();
        let final_source = self
            .links
            .iter()
            .map(|l| slot_in(&final_fetch[l.src], l.src_var).1)
            .collect();
        // Recorded values: in Gauss-Seidel each from the last read of it in
        // the point.
        let mut last_read: HashMap<(usize, usize), usize> = HashMap::new();
        for action in &point {
            if let Action::Fetch(f) = *action {
                for &v in &fetches[f].vars {
                    last_read.insert((fetches[f].comp, v), f);
                }
            }
        }
        let record_gs: Vec<(Kind, usize)> = record_order
            .iter()
            .map(|&(c, v)| slot_in(&fetches[last_read[&(c, v)]], v))
            .collect();
        let record_final: Vec<(Kind, usize)> = record_order
            .iter()
            .map(|&(c, v)| slot_in(&final_fetch[c], v))
            .collect();
        let record = match settings.ordering {
            Ordering::GaussSeidel => record_gs,
            _ => record_final.clone(),
        };
        let record_component = record_order.iter().map(|&(c, _)| c).collect();
        let columns = record_order
            .iter()
            .map(|&(c, v)| format!("{}.{}", self.components[c].name, md(c).variables[v].name))
            .collect();

        let pushes = (0..n)
            .map(|c| {
                let mut p = Push::default();
                for l in inputs_of(c) {
                    let link = &self.links[l];
                    let k = link.kind;
                    p.vrs[k].push(md(c).variables[link.dst_var].value_reference);
                    p.connectors[k].push(link.slot);
                }
                p
            })
            .collect();
        let after_init = match &settings.after_init {
            None => (0..n)
                .flat_map(|c| {
                    md(c)
                        .variables
                        .iter()
                        .enumerate()
                        .filter(|(_, v)| v.causality == Causality::CalculatedParameter)
                        .map(move |(v, _)| (c, v))
                })
                .collect(),
            Some(names) => names
                .iter()
                .map(|name| self.locate(name, "variable read after initialization"))
                .collect::<Result<_, _>>()?,
        };
        Ok(Plan {
            fetches,
            point,
            final_fetch,
            pushes,
            point_source,
            final_source,
            record,
            record_final,
            record_component,
            columns,
            after_init,
            slots,
            drives,
        })
    }
}
