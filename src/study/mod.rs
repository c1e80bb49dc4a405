//! A study: the tolerance model, optionally coupled to the force solver, as one Monte Carlo
//! model (paper sections 4 and 5, DESIGN section 4). Every sample evaluates the measures; when
//! the mechanism is coupled, the sampled track angles, offsets, clearances and stiffness scale
//! go through the force solver along the whole stroke, and the sample's max actuator force and
//! jam verdict are outputs too.

pub mod assumptions;
pub mod contrib;
pub mod event;
pub mod plan;
pub mod rare;
pub mod result;
pub mod run;
pub mod trade;
pub mod verdict;

use crate::assembly::lanerng::LANES;
use crate::assembly::{Assembly, LaneRng, Scratch};
use crate::mechanism::{PanelSolver, PerRoller, SampleInputs};

/// Which measures feed the force solver (declared in `[mechanism.inputs]`): one entry per
/// roller, in roller order.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CouplingMap {
    /// Measure index of each track's angle (deviation from drawn is the misalignment, rad).
    pub misalign: Vec<Option<usize>>,
    /// Measure index of each roller's track offset (deviation from drawn, m).
    pub offset: Vec<Option<usize>>,
    /// Measure index of each roller's clearance (absolute, m).
    pub clearance: Vec<Option<usize>>,
    /// Per roller, the pretension (index into `Assembly::pretension`) whose fit the solver
    /// takes: its misfit is the roller's offset, taken as it is (not from drawn), and its
    /// clearance the roller's clearance, so the solver's preload is the sampled fit.
    pub fit: Vec<Option<usize>>,
    /// Measure index of the panel stiffness scale (absolute).
    pub stiffness_scale: Option<usize>,
    /// In-flight load-case misalignment (wing torsion under flight loads) added to one track's
    /// angle: (the rollers that run in it, measure index of an angle), absolute.
    pub flight: Option<(Vec<usize>, usize)>,
    /// Measure index of each actuator's rigging offset (deviation from drawn, m); empty when
    /// none is mapped.
    pub actuator_offset: Vec<Option<usize>>,
    /// Measure index of the total aerodynamic load at full deployment (absolute, N).
    pub aero_load: Option<usize>,
    /// Measure index of the rolling friction coefficient (absolute).
    pub friction: Option<usize>,
}

impl CouplingMap {
    /// A map of `rollers` rollers that feeds nothing.
    pub fn empty(rollers: usize) -> CouplingMap {
        CouplingMap {
            misalign: vec![None; rollers],
            offset: vec![None; rollers],
            clearance: vec![None; rollers],
            fit: vec![None; rollers],
            stiffness_scale: None,
            flight: None,
            actuator_offset: Vec::new(),
            aero_load: None,
            friction: None,
        }
    }
}

/// Names and units of the coupled outputs that follow the measures, for `rollers` rollers and
/// `actuators` actuators: the largest actuator force, each actuator's largest force, the
/// stroke of the peak, each roller's largest reaction, the utilisation when the actuators
/// have limits of their own (`own_limits`; the largest force-to-limit ratio, see
/// [`ActuatorLimits`](crate::mechanism::ActuatorLimits)), and the jam indicator (always last).
pub fn coupled_outputs(
    rollers: usize,
    actuators: usize,
    own_limits: bool,
) -> Vec<(String, &'static str)> {
    let mut v = vec![("max_actuator_force".to_string(), "N")];
    v.extend((1..=actuators).map(|a| (format!("actuator{a}_max_force"), "N")));
    v.push(("peak_stroke".to_string(), "m"));
    v.extend((1..=rollers).map(|r| (format!("roller{r}_max_reaction"), "N")));
    if own_limits {
        v.push((UTILISATION_OUTPUT.to_string(), "1"));
    }
    v.push(("jam".to_string(), "1"));
    v
}

pub use result::UTILISATION_OUTPUT;

/// The coupled mechanism of a study.
#[derive(Debug, Clone)]
pub struct Coupling {
    /// Measure-to-solver map.
    pub map: CouplingMap,
    /// Solver of the file's mechanism.
    pub solver: PanelSolver,
    /// Nominal solver inputs from the file (clearances etc. where not mapped).
    pub base: SampleInputs,
    /// Each actuator's force limit.
    pub limits: crate::mechanism::ActuatorLimits,
    /// Shift added to each mapped roller clearance, m: 0 from the file; a trade study sets it
    /// to move the nominal clearance (as if the slots were machined wider).
    pub clearance_shift_m: PerRoller,
    /// Factor on the mapped panel stiffness scale: 1 from the file; a trade study sets it to
    /// move the nominal stiffness (a different modulus of elasticity).
    pub stiffness_factor: f64,
    /// Each roller's normal DOF name as the file gives it, in roller order.
    pub roller_dofs: Vec<String>,
    /// Each actuator's DOF name as the file gives it.
    pub actuator_dofs: Vec<String>,
    /// The mechanism's aerodynamic load at full deployment, N (a mapped aerodynamic load
    /// measure scales the solver's load by its ratio to this).
    pub aero_load_n: f64,
}

impl Coupling {
    /// Number of rollers.
    pub fn rollers(&self) -> usize {
        self.solver.rollers()
    }

    /// Number of actuators.
    pub fn actuators(&self) -> usize {
        self.solver.actuators()
    }

    /// Number of coupled outputs (see [`coupled_outputs`]).
    pub fn output_count(&self) -> usize {
        self.rollers() + self.actuators() + 3 + usize::from(self.limits.differ())
    }

    /// Names and units of the coupled outputs.
    pub fn output_names(&self) -> Vec<(String, &'static str)> {
        coupled_outputs(self.rollers(), self.actuators(), self.limits.differ())
    }

    /// The largest actuator force limit, N (the common one when all are equal).
    pub fn limit_n(&self) -> f64 {
        self.limits.largest()
    }

    /// The specification limits of coupled output `k` (0-based among the coupled outputs):
    /// with one common limit, the largest actuator force against it; with limits of their
    /// own, each actuator's force against its limit and the utilisation against 1.
    pub fn output_usl(&self, k: usize) -> Option<f64> {
        let m = self.actuators();
        match self.limits.common() {
            Some(l) => (k == 0).then_some(l),
            None if (1..=m).contains(&k) => Some(self.limits.as_slice()[k - 1]),
            None if k == self.output_count() - 2 => Some(1.0),
            None => None,
        }
    }

    /// The jam as a rare event on the coupled output that crosses its limit where the flap
    /// jams (`measures`: the number of measures before the coupled outputs): the largest
    /// force above the common limit, or the utilisation above 1.
    pub fn jam_event(&self, measures: usize) -> result::EventSpec {
        match self.limits.common() {
            Some(l) => result::EventSpec {
                output: measures,
                lower: None,
                upper: Some(l),
            },
            None => result::EventSpec {
                output: measures + self.output_count() - 2,
                lower: None,
                upper: Some(1.0),
            },
        }
    }

    /// Solver inputs of one sample from its measure values and the measures' drawn values: a
    /// track's misalignment and a roller's offset are deviations from the drawn geometry (so a
    /// systematic assembly-state deformation and a mean shift reach the solver), a clearance
    /// and the stiffness scale are absolute.
    #[inline]
    pub fn inputs(&self, measures: &[f64], drawn: &[f64]) -> SampleInputs {
        let mut x = self.base;
        let m = &self.map;
        for i in 0..x.rollers() {
            if let Some(k) = m.misalign[i] {
                x.misalign_rad[i] = self.base.misalign_rad[i] + measures[k] - drawn[k];
            }
            if let Some(k) = m.offset[i] {
                x.offset_m[i] = if m.fit[i].is_some() {
                    measures[k]
                } else {
                    self.base.offset_m[i] + measures[k] - drawn[k]
                };
            }
            if let Some(k) = m.clearance[i] {
                x.clearance_m[i] = measures[k] + self.clearance_shift_m[i];
            }
        }
        if let Some(k) = m.stiffness_scale {
            x.stiffness_scale = measures[k] * self.stiffness_factor;
        }
        if let Some((rollers, k)) = &m.flight {
            for &r in rollers {
                x.misalign_rad[r] += measures[*k];
            }
        }
        if !m.actuator_offset.is_empty() {
            if x.actuator_offset_m.is_empty() {
                x.actuator_offset_m = crate::mechanism::PerActuator::zeros(m.actuator_offset.len());
            }
            for (a, k) in m.actuator_offset.iter().enumerate() {
                if let Some(k) = k {
                    x.actuator_offset_m[a] += measures[*k] - drawn[*k];
                }
            }
        }
        if let Some(k) = m.aero_load {
            x.aero_scale = measures[k] / self.aero_load_n;
        }
        if let Some(k) = m.friction {
            x.friction = Some(measures[k]);
        }
        x
    }

    /// Write the coupled outputs (see [`coupled_outputs`]) for solver inputs `x`.
    #[inline]
    pub fn outputs(&self, x: &SampleInputs, out: &mut [f64]) {
        if x.stiffness_scale.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
            || x.misalign_rad
                .iter()
                .chain(x.offset_m.iter())
                .chain(x.clearance_m.iter())
                .chain(x.actuator_offset_m.iter())
                .chain([x.aero_scale, x.friction.unwrap_or(0.0)].iter())
                .any(|v| !v.is_finite())
            || !(0.0..1.0).contains(&x.friction.unwrap_or(0.0))
        {
            out.iter_mut().for_each(|o| *o = f64::NAN);
            return;
        }
        let (n, m) = (self.rollers(), self.actuators());
        let s = self.solver.solve(x);
        out[0] = s.max_actuator_force_n;
        out[1..1 + m].copy_from_slice(&s.per_actuator_max_n);
        out[1 + m] = s.max_stroke_m;
        out[2 + m..2 + m + n].copy_from_slice(&s.per_roller_max_n);
        if self.limits.differ() {
            out[2 + m + n] = self.limits.utilisation(&s);
        }
        out[self.output_count() - 1] = if self.limits.jams(&s) { 1.0 } else { 0.0 };
    }
}

/// The Monte Carlo model of a study.
#[derive(Debug, Clone, Copy)]
pub struct StudyModel<'a> {
    /// The tolerance model.
    pub assembly: &'a Assembly,
    /// The coupled mechanism, if any.
    pub coupling: Option<&'a Coupling>,
    /// Drawn measure values (see [`Coupling::inputs`]).
    pub drawn: &'a [f64],
}

impl<'a> StudyModel<'a> {
    /// Number of outputs: the measures, then the coupled outputs.
    pub fn output_count(&self) -> usize {
        self.assembly.measures.len() + self.coupling.map_or(0, Coupling::output_count)
    }

    /// Evaluate every output for the input values in `scratch.values`; non-finite on a
    /// degenerate sample.
    pub fn evaluate(&self, scratch: &mut Scratch, out: &mut [f64]) {
        let m = self.assembly.measures.len();
        let (meas, coupled) = out.split_at_mut(m);
        if self.assembly.evaluate(scratch, meas).is_err() {
            out.iter_mut().for_each(|o| *o = f64::NAN);
            return;
        }
        if let Some(c) = self.coupling {
            let x = c.inputs(meas, self.drawn);
            c.outputs(&x, coupled);
        }
    }
}

impl StudyModel<'_> {
    /// The samples of one chunk of `rows` rows that cannot be assembled, each with its error
    /// (which step failed, and why): the chunk drawn exactly as
    /// [`SampleModel::sample_rows`](crate::montecarlo::SampleModel::sample_rows) draws it
    /// from `rng`, so these are the run's own samples. Calls `fail(row, error)` in row order.
    pub fn assembly_failures(
        &self,
        rng: &mut rand::rngs::ChaCha8Rng,
        scratch: &mut Scratch,
        rows: usize,
        fail: &mut dyn FnMut(usize, crate::assembly::EvalError),
    ) {
        let mut meas = vec![0.0; self.assembly.measures.len()];
        let mut lanes = LaneRng::from_rng(rng);
        for first in (0..rows).step_by(LANES) {
            self.assembly.draw4(&mut lanes, scratch);
            if self.assembly.evaluate4(scratch).is_ok() {
                continue;
            }
            for lane in 0..LANES.min(rows - first) {
                scratch.restore_lane(lane);
                if let Err(e) = self.assembly.evaluate(scratch, &mut meas) {
                    fail(first + lane, e);
                }
            }
        }
    }
}

impl crate::montecarlo::SampleModel for StudyModel<'_> {
    type Scratch = Scratch;

    fn outputs(&self) -> usize {
        self.output_count()
    }

    fn scratch(&self) -> Scratch {
        self.assembly.scratch()
    }

    fn sample(&self, rng: &mut rand::rngs::ChaCha8Rng, scratch: &mut Scratch, out: &mut [f64]) {
        self.assembly.draw(rng, scratch);
        self.evaluate(scratch, out);
    }

    /// Four samples per pass of the assembly kernel, drawn from four streams seeded from
    /// `rng` at the start of the chunk (so the rows are a function of `rng`'s state and the row
    /// count alone); a pass with a failed lane is redone one sample at a time with the same
    /// inputs. A dimension chain without a mechanism takes the lean pass
    /// ([`Assembly::chain_rows`]), which gives the same rows.
    fn sample_rows(
        &self,
        rng: &mut rand::rngs::ChaCha8Rng,
        scratch: &mut Scratch,
        out: &mut [f64],
    ) {
        let k = self.output_count();
        let m = self.assembly.measures.len();
        let mut lanes = LaneRng::from_rng(rng);
        if self.coupling.is_none() && self.assembly.is_chain() {
            // A dimension chain alone: the lean pass, the same rows.
            self.assembly.chain_rows(&mut lanes, scratch, out);
            return;
        }
        for group in out.chunks_mut(LANES * k) {
            self.assembly.draw4(&mut lanes, scratch);
            if self.assembly.evaluate4(scratch).is_ok() {
                for (lane, row) in group.chunks_exact_mut(k).enumerate() {
                    let (meas, coupled) = row.split_at_mut(m);
                    for (j, o) in meas.iter_mut().enumerate() {
                        *o = scratch.lane_output(j, lane);
                    }
                    if let Some(c) = self.coupling {
                        let x = c.inputs(meas, self.drawn);
                        c.outputs(&x, coupled);
                    }
                }
            } else {
                for (lane, row) in group.chunks_exact_mut(k).enumerate() {
                    scratch.restore_lane(lane);
                    self.evaluate(scratch, row);
                }
            }
        }
    }
}
