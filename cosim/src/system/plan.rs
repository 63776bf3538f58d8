//! The plan of a run: which values are read and set, in which order, and where
//! they live; made once per run, so a step compares no names.

use std::collections::HashMap;
use std::ops::Range;

use crate::Error;
use crate::model_description::Causality;

use super::System;
use super::connections::{Link, coupling};
use super::settings::{Drive, Ordering, RunSettings};
use super::state::{Gather, Kind, PerKind, kind_of};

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
    /// The slots the inputs' values are taken from, in their order: their
    /// connector values', or (a Gauss-Seidel point) their sources' among the
    /// values read.
    pub(super) from: PerKind<Gather>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Action {
    Fetch(usize),
    Push(usize),
    /// The step inputs of a component (`Plan::drives`).
    Drive(usize),
}

/// A variable read once (after initialization, or after the last step),
/// resolved when the run is planned: a run compares no names.
#[derive(Debug)]
pub(super) struct Once {
    pub(super) comp: usize,
    pub(super) vr: u32,
    pub(super) kind: Kind,
    /// `component.variable`, as the run reports it.
    pub(super) name: String,
}

/// One FMI call of a Gauss-Seidel point whose every value read and set is a
/// Real in consecutive slots: a read into, or a set from, a range of the
/// values read.
#[derive(Debug)]
pub(super) enum RealCall {
    Get {
        comp: usize,
        vrs: Vec<u32>,
        into: Range<usize>,
    },
    Set {
        comp: usize,
        vrs: Vec<u32>,
        from: Range<usize>,
    },
}

/// One component's part of a Jacobi step whose sets and reads are Reals in
/// consecutive slots: its inputs set from a range of the connector values,
/// and its reads after its step into a range of the values read (None: no
/// such call).
#[derive(Debug)]
pub(super) struct RealStep {
    pub(super) set: Option<(Vec<u32>, Range<usize>)>,
    pub(super) get: Option<(Vec<u32>, Range<usize>)>,
}

/// A Jacobi step as FMI calls and copies: per component its [`RealStep`], and
/// per link (connector slot, slot of its source among the values read).
#[derive(Debug)]
pub(super) struct RealJacobi {
    pub(super) steps: Vec<RealStep>,
    pub(super) links: Vec<(usize, usize)>,
}

#[derive(Debug)]
pub(super) struct Plan {
    pub(super) fetches: Vec<Fetch>,
    /// The Gauss-Seidel actions of a communication point.
    pub(super) point: Vec<Action>,
    /// The same point as its FMI calls, where it reads and sets only Reals in
    /// consecutive slots and drives no input (the paper's loop, and most):
    /// walked without looking at kinds, gathers or drives.
    pub(super) real_point: Option<Vec<RealCall>>,
    /// A Jacobi step likewise, where every set, read and link is of Reals in
    /// consecutive slots and no input is driven.
    pub(super) real_jacobi: Option<RealJacobi>,
    /// Per component: everything it records or connects, read last.
    pub(super) final_fetch: Vec<Fetch>,
    /// Per component: its inputs from the connector values (Jacobi, and the
    /// FMUs alone replaying them).
    pub(super) pushes: Vec<Push>,
    /// Per component: its inputs straight from the values `point` read.
    pub(super) point_pushes: Vec<Push>,
    /// Per component: the links into it, each with the slot of its source
    /// value in `point` (the connector values a capturing run keeps, and
    /// Jacobi-IVP starts from).
    pub(super) point_links: Vec<Vec<(usize, usize)>>,
    /// Per link: the slot of its source value in `final_fetch`.
    pub(super) final_source: Vec<usize>,
    /// Per recorded column: (kind, slot) where the ordering reads it.
    pub(super) record: Vec<(Kind, usize)>,
    /// The slots of `record` when every column is a Real (the usual case: a
    /// row is then a slice, or a gather, of Reals).
    pub(super) record_reals: Option<Gather>,
    /// Per recorded column: (kind, slot in `final_fetch`), and its component.
    pub(super) record_final: Vec<(Kind, usize)>,
    pub(super) record_component: Vec<usize>,
    pub(super) columns: Vec<String>,
    pub(super) after_init: Vec<Once>,
    pub(super) at_end: Vec<Once>,
    pub(super) slots: PerKind<usize>,
    /// The step inputs, resolved.
    pub(super) drives: Vec<Drive>,
}

/// Where the values read from the FMUs live: slots handed out in the order of
/// the reads, per kind.
struct Layout<'a> {
    system: &'a System,
    slots: PerKind<usize>,
}

impl Layout<'_> {
    /// A read of the variables `vars` of component `c`, into the next slots.
    fn fetch(&mut self, c: usize, vars: Vec<usize>) -> Fetch {
        let md = &self.system.components[c].fmu.model_description;
        let mut f = Fetch {
            comp: c,
            at: self.slots,
            ..Fetch::default()
        };
        for &v in &vars {
            let var = &md.variables[v];
            let k = kind_of(var.var_type).expect("no String variable is read");
            f.vrs[k].push(var.value_reference);
            self.slots[k] += 1;
        }
        f.vars = vars;
        f
    }

    /// Where the read `f` puts variable `v`.
    fn slot_in(&self, f: &Fetch, v: usize) -> (Kind, usize) {
        let md = &self.system.components[f.comp].fmu.model_description;
        let kind = kind_of(md.variables[v].var_type).expect("no String variable is read");
        let before = f
            .vars
            .iter()
            .take_while(|&&w| w != v)
            .filter(|&&w| kind_of(md.variables[w].var_type) == Some(kind));
        (kind, f.at[kind] + before.count())
    }
}

/// The reads and sets of a Gauss-Seidel communication point.
struct Point {
    fetches: Vec<Fetch>,
    actions: Vec<Action>,
    /// Per link: the slot its source value is read into.
    source: Vec<usize>,
}

impl System {
    pub(super) fn plan(&self, settings: &RunSettings) -> Result<Plan, Error> {
        let n = self.components.len();
        let md = |c: usize| &self.components[c].fmu.model_description;
        let drives = self.resolve_step_inputs(&settings.step_inputs)?;
        let record_order = self.recorded(settings)?;
        // What each component records or connects, by variable.
        let mut needed: Vec<Vec<bool>> =
            (0..n).map(|c| vec![false; md(c).variables.len()]).collect();
        for &(c, v) in &record_order {
            needed[c][v] = true;
        }
        for l in &self.links {
            needed[l.src][l.src_var] = true;
        }
        let mut layout = Layout {
            system: self,
            slots: PerKind::default(),
        };
        let point = self.gauss_seidel_point(&needed, &drives, &mut layout)?;

        // Jacobi: each FMU reads everything it needs right after its step.
        let final_fetch: Vec<Fetch> = (0..n)
            .map(|c| {
                let vars = (0..md(c).variables.len())
                    .filter(|&v| needed[c][v])
                    .collect();
                layout.fetch(c, vars)
            })
            .collect();
        let final_source: Vec<usize> = self
            .links
            .iter()
            .map(|l| layout.slot_in(&final_fetch[l.src], l.src_var).1)
            .collect();
        // Recorded values: in Gauss-Seidel each from the last read of it in
        // the point.
        let mut last_read: HashMap<(usize, usize), usize> = HashMap::new();
        for action in &point.actions {
            if let Action::Fetch(f) = *action {
                for &v in &point.fetches[f].vars {
                    last_read.insert((point.fetches[f].comp, v), f);
                }
            }
        }
        let record_final: Vec<(Kind, usize)> = record_order
            .iter()
            .map(|&(c, v)| layout.slot_in(&final_fetch[c], v))
            .collect();
        let record = match settings.ordering {
            Ordering::GaussSeidel => record_order
                .iter()
                .map(|&(c, v)| layout.slot_in(&point.fetches[last_read[&(c, v)]], v))
                .collect(),
            _ => record_final.clone(),
        };
        let columns = record_order
            .iter()
            .map(|&(c, v)| format!("{}.{}", self.components[c].name, md(c).variables[v].name))
            .collect();
        let point_pushes = self.pushes(|l, _| point.source[l]);
        let pushes = self.pushes(|_, link| link.slot);
        let real_jacobi = match drives.is_empty() {
            true => real_jacobi(&pushes, &final_fetch, &self.links, &final_source),
            false => None,
        };
        Ok(Plan {
            real_point: real_calls(&point.actions, &point.fetches, &point_pushes),
            real_jacobi,
            fetches: point.fetches,
            point: point.actions,
            final_fetch,
            pushes,
            point_pushes,
            point_links: (0..n)
                .map(|c| {
                    let into_c = self.links.iter().enumerate().filter(|(_, l)| l.dst == c);
                    into_c.map(|(i, _)| (i, point.source[i])).collect()
                })
                .collect(),
            final_source,
            record_reals: record
                .iter()
                .map(|&(kind, slot)| (kind == Kind::Real).then_some(slot))
                .collect::<Option<_>>()
                .map(Gather::new),
            record,
            record_final,
            record_component: record_order.iter().map(|&(c, _)| c).collect(),
            columns,
            after_init: self.read_after_init(settings)?,
            at_end: self.once_each(&settings.at_end, "read at the end")?,
            slots: layout.slots,
            drives,
        })
    }

    /// The recorded variables (component, variable), in the order of the
    /// columns: every output, or the settings' own list.
    fn recorded(&self, settings: &RunSettings) -> Result<Vec<(usize, usize)>, Error> {
        let md = |c: usize| &self.components[c].fmu.model_description;
        let Some(names) = &settings.record else {
            return Ok((0..self.components.len())
                .flat_map(|c| {
                    md(c)
                        .variables
                        .iter()
                        .enumerate()
                        .filter(|(_, var)| var.causality == Causality::Output)
                        .map(move |(v, _)| (c, v))
                })
                .collect());
        };
        let mut order = Vec::new();
        for name in names {
            let (c, v, _) = self.locate_number(name, "recorded")?;
            if !order.contains(&(c, v)) {
                order.push((c, v));
            }
        }
        Ok(order)
    }

    /// Gauss-Seidel: which FMU is set and read when at a communication point.
    fn gauss_seidel_point(
        &self,
        needed: &[Vec<bool>],
        drives: &[Drive],
        layout: &mut Layout,
    ) -> Result<Point, Error> {
        let n = self.components.len();
        let md = |c: usize| &self.components[c].fmu.model_description;
        let has_drive = |c: usize| drives.iter().any(|d| d.comp == c);
        let mut driven = vec![false; n];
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
                    point_source[l] = layout
                        .slot_in(&fetches[known[&(link.src, link.src_var)]], link.src_var)
                        .1;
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
                    fetches.push(layout.fetch(c, vars));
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
            fetches.push(layout.fetch(c, all));
        }

        Ok(Point {
            fetches,
            actions: point,
            source: point_source,
        })
    }

    /// Each component's connected inputs, in connection order, each gathered
    /// from the slot `from(link index, link)`.
    fn pushes(&self, from: impl Fn(usize, &Link) -> usize) -> Vec<Push> {
        (0..self.components.len())
            .map(|c| {
                let mut vrs = PerKind::<Vec<u32>>::default();
                let mut slots = PerKind::<Vec<usize>>::default();
                for (l, link) in self.links.iter().enumerate().filter(|(_, l)| l.dst == c) {
                    let k = link.kind;
                    vrs[k].push(
                        self.components[c].fmu.model_description.variables[link.dst_var]
                            .value_reference,
                    );
                    slots[k].push(from(l, link));
                }
                let PerKind { real, int, bool } = slots;
                Push {
                    vrs,
                    from: PerKind {
                        real: Gather::new(real),
                        int: Gather::new(int),
                        bool: Gather::new(bool),
                    },
                }
            })
            .collect()
    }

    /// The variable `name` and its kind, read or recorded as `what`; a String
    /// is refused: a run's values are numbers.
    fn locate_number(&self, name: &str, what: &str) -> Result<(usize, usize, Kind), Error> {
        let (c, v) = self.locate(name, &format!("variable {what}"))?;
        let var = &self.components[c].fmu.model_description.variables[v];
        match kind_of(var.var_type) {
            Some(kind) => Ok((c, v, kind)),
            None => Err(Error::Settings(format!(
                "{name}: String variables cannot be {what}"
            ))),
        }
    }

    /// The variable `v` of component `c`, of `kind`, read once.
    fn once(&self, c: usize, v: usize, kind: Kind) -> Once {
        let component = &self.components[c];
        let var = &component.fmu.model_description.variables[v];
        Once {
            comp: c,
            vr: var.value_reference,
            kind,
            name: format!("{}.{}", component.name, var.name),
        }
    }

    /// The variables named in `names`, read once as `what`.
    fn once_each(&self, names: &[String], what: &str) -> Result<Vec<Once>, Error> {
        names
            .iter()
            .map(|name| {
                let (c, v, kind) = self.locate_number(name, what)?;
                Ok(self.once(c, v, kind))
            })
            .collect()
    }

    /// The variables read once after initialization: every calculated
    /// parameter that is a number, or the settings' own list.
    fn read_after_init(&self, settings: &RunSettings) -> Result<Vec<Once>, Error> {
        let Some(names) = &settings.after_init else {
            return Ok((0..self.components.len())
                .flat_map(|c| {
                    let variables = &self.components[c].fmu.model_description.variables;
                    variables
                        .iter()
                        .enumerate()
                        .filter(|(_, var)| var.causality == Causality::CalculatedParameter)
                        .filter_map(move |(v, var)| Some((c, v, kind_of(var.var_type)?)))
                })
                .map(|(c, v, kind)| self.once(c, v, kind))
                .collect());
        };
        self.once_each(names, "read after initialization")
    }
}

/// The FMI calls of a Gauss-Seidel point (`actions` over `fetches` and
/// `pushes`), if each reads or sets Reals only, from consecutive slots, and
/// none drives an input; else None.
fn real_calls(actions: &[Action], fetches: &[Fetch], pushes: &[Push]) -> Option<Vec<RealCall>> {
    // An empty call has no list entry: the point then takes the general walk.
    let reals_only = |vrs: &PerKind<Vec<u32>>| vrs.reals_only() && !vrs.real.is_empty();
    actions
        .iter()
        .map(|&action| match action {
            Action::Drive(_) => None,
            Action::Fetch(f) => {
                let f = &fetches[f];
                reals_only(&f.vrs).then(|| RealCall::Get {
                    comp: f.comp,
                    vrs: f.vrs.real.clone(),
                    into: f.at.real..f.at.real + f.vrs.real.len(),
                })
            }
            Action::Push(c) => match &pushes[c].from.real {
                Gather::Run(from) if reals_only(&pushes[c].vrs) => Some(RealCall::Set {
                    comp: c,
                    vrs: pushes[c].vrs.real.clone(),
                    from: from.clone(),
                }),
                _ => None,
            },
        })
        .collect()
}

/// A Jacobi step as its FMI calls and copies (each component's `pushes` and
/// `fetches`, the `links` with their sources), if every set, read and link is
/// of Reals in consecutive slots; else None.
fn real_jacobi(
    pushes: &[Push],
    fetches: &[Fetch],
    links: &[Link],
    sources: &[usize],
) -> Option<RealJacobi> {
    if links.iter().any(|l| l.kind != Kind::Real) {
        return None;
    }
    let steps = pushes
        .iter()
        .zip(fetches)
        .map(|(p, f)| {
            // An empty set or read is left out of the component's step.
            if !(p.vrs.reals_only() && f.vrs.reals_only()) {
                return None;
            }
            let set = match &p.from.real {
                _ if p.vrs.real.is_empty() => None,
                Gather::Run(from) => Some((p.vrs.real.clone(), from.clone())),
                Gather::Each(_) => return None,
            };
            let at = f.at.real;
            let get =
                (!f.vrs.real.is_empty()).then(|| (f.vrs.real.clone(), at..at + f.vrs.real.len()));
            Some(RealStep { set, get })
        })
        .collect::<Option<_>>()?;
    let links = links
        .iter()
        .zip(sources)
        .map(|(l, &s)| (l.slot, s))
        .collect();
    Some(RealJacobi { steps, links })
}

#[cfg(test)]
mod tests {
    use super::super::{Ordering, RunSettings, StepInput, paper_loop};

    /// The paper's loop, recording what a sweep records, is planned as its
    /// lists of FMI calls: a Gauss-Seidel point and a Jacobi step (the fast
    /// paths `python -m rip.instruction_bench` counts). Recording every output
    /// (the controller's include Integers), or with a set-point step (which
    /// drives an input), it takes the general walk.
    #[test]
    fn the_paper_loop_runs_as_its_lists_of_calls() {
        let system = paper_loop();
        let mut settings = RunSettings::new(0.0, 1.0, 1e-3, Ordering::GaussSeidel);
        settings.record = Some(crate::batch::SIGNALS.map(String::from).to_vec());
        let plan = system.plan(&settings).unwrap();
        let calls = plan.real_point.as_ref().expect("a list of calls");
        // the plant read, the controller set and read, the plant set
        assert_eq!(calls.len(), 4, "{calls:?}");
        assert!(plan.real_jacobi.is_some());
        let mut every = settings.clone();
        every.record = None;
        let mut stepped = settings;
        stepped.step_inputs = vec![StepInput {
            variable: "controller.theta1_ref".into(),
            before: 0.0,
            after: 0.2,
            at: 0.5,
        }];
        for settings in [every, stepped] {
            let plan = system.plan(&settings).unwrap();
            assert!(plan.real_point.is_none() && plan.real_jacobi.is_none());
        }
    }
}
