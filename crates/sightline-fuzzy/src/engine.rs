//! The Mamdani engine: a [`SystemSpec`] (read from TOML) checked and compiled into an
//! [`Engine`] whose membership functions are sampled once, evaluated with a reusable
//! [`Scratch`] so that an evaluation allocates nothing once the scratch has grown to size.
//!
//! One evaluation follows the paper's Sec. III-B and scikit-fuzzy 0.5's `ControlSystem`:
//! 1. each input is clipped to its universe and fuzzified by linear interpolation of each term's
//!    samples (`interp_membership`);
//! 2. each rule's condition is evaluated (`and` = min, `or` = max, `not` = 1 - x) and cuts its
//!    consequent term (min implication); several rules on one term keep the largest cut;
//! 3. per output, the universe is upsampled at the points where each cut term crosses its cut
//!    (`_interp_universe_fast`), the clipped terms are combined by max (aggregation), and the
//!    result, joined by straight lines, is defuzzified ([`Defuzzification`]).
//!
//! Terms no rule concludes on, or cut at 0, take no part in step 3 (scikit-fuzzy includes the
//! latter, to the same effect), and step 3 works only over the samples where an active term is
//! above 0 and the cells next to them: elsewhere the membership is 0 and adds nothing to any
//! defuzzification. Cut crossings are found by binary search in each term's monotone runs.

use crate::defuzz::Defuzzification;
use crate::error::{ConfigError, EvalError, Role};
use crate::membership::{Shape, Universe};
use crate::rule::{self, Op};
use serde::Deserialize;

/// A fuzzy system as written in its TOML file (see the crate documentation for the format).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemSpec {
    /// The threshold below which an output's score is not reported as a label (`S_low`).
    pub s_low: f64,
    /// How every output is defuzzified; the paper's bisector when absent.
    #[serde(default)]
    pub defuzzification: Defuzzification,
    /// The measured variables, in the order [`Engine::evaluate`] takes them.
    #[serde(rename = "input", default)]
    pub inputs: Vec<VariableSpec>,
    /// The class scores, in the order [`Engine::evaluate`] returns them.
    #[serde(rename = "output", default)]
    pub outputs: Vec<VariableSpec>,
    /// The rules, numbered from 1 in errors.
    #[serde(rename = "rule", default)]
    pub rules: Vec<RuleSpec>,
}

/// One variable: its universe and its terms.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariableSpec {
    /// The name rules use.
    pub name: String,
    /// The smallest value of the universe.
    pub min: f64,
    /// The largest value of the universe.
    pub max: f64,
    /// The number of samples from `min` to `max` inclusive (give this or `step`).
    #[serde(default)]
    pub points: Option<usize>,
    /// The distance between samples (give this or `points`).
    #[serde(default)]
    pub step: Option<f64>,
    /// The linguistic terms.
    #[serde(rename = "term", default)]
    pub terms: Vec<TermSpec>,
}

/// One term: a name and its membership function.
#[derive(Clone, Debug, Deserialize)]
pub struct TermSpec {
    /// The name rules use.
    pub name: String,
    /// The membership function (`triangle`, `trapezoid`, `gaussian` or `union`).
    #[serde(flatten)]
    pub shape: Shape,
}

/// One rule: `if` a condition `then` an output term.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuleSpec {
    /// The condition, e.g. `position is Edge and (height is Low or height is Center)`.
    #[serde(rename = "if")]
    pub condition: String,
    /// The consequent, e.g. `lock is High`.
    pub then: String,
}

#[derive(Clone, Debug)]
struct Term {
    name: String,
    samples: Vec<f64>,
    /// The first and last sample index where the membership is above 0.
    support: (usize, usize),
    runs: Vec<MonotoneRun>,
}

#[derive(Clone, Debug)]
struct Variable {
    name: String,
    universe: Universe,
    terms: Vec<Term>,
    /// The index of this variable's first term in the flat table of its kind.
    offset: usize,
}

#[derive(Clone, Debug)]
struct Rule {
    program: Vec<Op>,
    /// The flat index of the consequent's output term.
    consequent: usize,
}

/// A compiled fuzzy system, ready to evaluate.
#[derive(Clone, Debug)]
pub struct Engine {
    inputs: Vec<Variable>,
    outputs: Vec<Variable>,
    rules: Vec<Rule>,
    defuzzification: Defuzzification,
    s_low: f64,
    /// The deepest stack a rule's condition needs.
    stack_depth: usize,
}

/// One reported class: an output whose score reached `S_low`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Label<'a> {
    /// The output's name (e.g. `lock`).
    pub class: &'a str,
    /// Its defuzzified score.
    pub membership: f64,
}

/// Buffers an evaluation works in; make one with [`Engine::scratch`] (or `default()`) and reuse
/// it. It grows to the engine's sizes on first use and never shrinks.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    memberships: Vec<f64>,
    stack: Vec<f64>,
    cuts: Vec<Option<f64>>,
    active: Vec<(f64, usize)>,
    aggregate: AggregateBuffers,
    scores: Vec<f64>,
}

impl std::str::FromStr for Engine {
    type Err = ConfigError;

    fn from_str(text: &str) -> Result<Self, ConfigError> {
        Engine::from_toml(text)
    }
}

impl Engine {
    /// Reads and compiles a system from TOML text.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        Self::new(toml::from_str(text)?)
    }

    /// Checks and compiles a system description.
    pub fn new(spec: SystemSpec) -> Result<Self, ConfigError> {
        if !spec.s_low.is_finite() {
            return Err(ConfigError::NonFinite { item: "s_low".into(), value: spec.s_low });
        }
        if !(0.0..=1.0).contains(&spec.s_low) {
            return Err(ConfigError::SLowOutOfRange { s_low: spec.s_low });
        }
        for (list, what) in [(&spec.inputs, "inputs"), (&spec.outputs, "outputs")] {
            if list.is_empty() {
                return Err(ConfigError::Missing { what });
            }
        }
        if spec.rules.is_empty() {
            return Err(ConfigError::Missing { what: "rules" });
        }
        let mut names: Vec<&str> = Vec::new();
        for variable in spec.inputs.iter().chain(&spec.outputs) {
            if names.contains(&variable.name.as_str()) {
                return Err(ConfigError::DuplicateVariable { name: variable.name.clone() });
            }
            names.push(&variable.name);
        }
        let inputs = compile_variables(&spec.inputs)?;
        let outputs = compile_variables(&spec.outputs)?;
        let rules = spec
            .rules
            .iter()
            .enumerate()
            .map(|(i, r)| compile_rule(i + 1, r, &inputs, &outputs))
            .collect::<Result<Vec<_>, _>>()?;
        for output in &outputs {
            let range = output.offset..output.offset + output.terms.len();
            if !rules.iter().any(|r| range.contains(&r.consequent)) {
                return Err(ConfigError::UnusedOutput { output: output.name.clone() });
            }
        }
        let stack_depth = rules.iter().map(|r| rule::stack_depth(&r.program)).max().unwrap_or(0);
        Ok(Self { inputs, outputs, rules, defuzzification: spec.defuzzification, s_low: spec.s_low, stack_depth })
    }

    /// A scratch sized for this engine.
    pub fn scratch(&self) -> Scratch {
        let mut scratch = Scratch::default();
        scratch.fit(self);
        scratch
    }

    /// The input names, in evaluation order.
    pub fn inputs(&self) -> impl Iterator<Item = &str> {
        self.inputs.iter().map(|v| v.name.as_str())
    }

    /// The output names, in the order of the scores.
    pub fn outputs(&self) -> impl Iterator<Item = &str> {
        self.outputs.iter().map(|v| v.name.as_str())
    }

    /// The position of input `name` in the inputs.
    pub fn input_index(&self, name: &str) -> Option<usize> {
        self.inputs.iter().position(|v| v.name == name)
    }

    /// The position of output `name` in the scores.
    pub fn output_index(&self, name: &str) -> Option<usize> {
        self.outputs.iter().position(|v| v.name == name)
    }

    /// The label threshold `S_low`.
    pub fn s_low(&self) -> f64 {
        self.s_low
    }

    /// Evaluates the system on one input vector (in [`Engine::inputs`] order) and returns one
    /// score per output (in [`Engine::outputs`] order). Inputs outside their universe are
    /// clipped to it; NaN or infinite inputs are errors.
    pub fn evaluate<'s>(&self, inputs: &[f64], scratch: &'s mut Scratch) -> Result<&'s [f64], EvalError> {
        if inputs.len() != self.inputs.len() {
            let names: Vec<&str> = self.inputs().collect();
            return Err(EvalError::InputCount {
                expected: self.inputs.len(),
                found: inputs.len(),
                names: names.join(", "),
            });
        }
        scratch.fit(self);
        for (variable, &value) in self.inputs.iter().zip(inputs) {
            if !value.is_finite() {
                return Err(EvalError::NonFiniteInput { input: variable.name.clone(), value });
            }
            let universe = &variable.universe;
            let x = value.clamp(universe.min(), universe.max());
            let j = universe.locate(x);
            for (k, term) in variable.terms.iter().enumerate() {
                scratch.memberships[variable.offset + k] = universe.interpolate(&term.samples, x, j);
            }
        }
        scratch.cuts.fill(None);
        for rule in &self.rules {
            let strength = rule::run(&rule.program, &scratch.memberships, &mut scratch.stack);
            let cut = &mut scratch.cuts[rule.consequent];
            *cut = Some(cut.map_or(strength, |c| c.max(strength)));
        }
        for (o, output) in self.outputs.iter().enumerate() {
            scratch.active.clear();
            let cuts = &scratch.cuts[output.offset..output.offset + output.terms.len()];
            // A term cut at 0 adds nothing (scikit-fuzzy includes it, to the same effect).
            scratch
                .active
                .extend(cuts.iter().enumerate().filter_map(|(t, cut)| cut.filter(|&c| c > 0.0).map(|c| (c, t))));
            output.aggregate(&scratch.active, &mut scratch.aggregate);
            scratch.scores[o] = self
                .defuzzification
                .apply_with(&scratch.aggregate.xs, &scratch.aggregate.ys, &mut scratch.aggregate.work)
                .ok_or_else(|| EvalError::NoActivation { output: output.name.clone() })?;
        }
        Ok(&scratch.scores)
    }

    /// The outputs whose score in `scores` (from [`Engine::evaluate`]) is at least `S_low`,
    /// in output order. None means the segment is `unknown` (the paper, Sec. III-B).
    pub fn labels<'a>(&'a self, scores: &'a [f64]) -> impl Iterator<Item = Label<'a>> + 'a {
        self.outputs
            .iter()
            .zip(scores)
            .filter(|&(_, &score)| score >= self.s_low)
            .map(|(v, &membership)| Label { class: &v.name, membership })
    }

    /// The cut of output term `output.term` in the last evaluation that used `scratch`:
    /// `None` if the names are unknown or no rule concludes on the term.
    pub fn cut(&self, scratch: &Scratch, output: &str, term: &str) -> Option<f64> {
        let variable = self.outputs.iter().find(|v| v.name == output)?;
        let t = variable.terms.iter().position(|t| t.name == term)?;
        scratch.cuts.get(variable.offset + t).copied().flatten()
    }
}

impl Scratch {
    /// Sizes the buffers for `engine` (allocating only when they are too small).
    fn fit(&mut self, engine: &Engine) {
        let terms = |vars: &[Variable]| vars.iter().map(|v| v.terms.len()).sum::<usize>();
        self.memberships.resize(terms(&engine.inputs), 0.0);
        self.cuts.resize(terms(&engine.outputs), None);
        self.scores.resize(engine.outputs.len(), 0.0);
        self.stack.reserve(engine.stack_depth);
        let widest = engine.outputs.iter().map(|v| v.universe.samples().len()).max().unwrap_or(0);
        let most_runs = engine.outputs.iter().map(|v| v.terms.iter().map(|t| t.runs.len()).sum::<usize>()).max();
        let buffers = &mut self.aggregate;
        buffers.crossings.reserve(most_runs.unwrap_or(0));
        buffers.xs.reserve(widest + most_runs.unwrap_or(0));
        buffers.ys.reserve(widest + most_runs.unwrap_or(0));
        buffers.at_samples.reserve(widest);
        buffers.work.reserve(widest + most_runs.unwrap_or(0));
        self.active.reserve(engine.outputs.iter().map(|v| v.terms.len()).max().unwrap_or(0));
    }
}

/// Buffers of one output's aggregation.
#[derive(Clone, Debug, Default)]
struct AggregateBuffers {
    /// The clipped maximum at each universe sample (valid over the active range only).
    at_samples: Vec<f64>,
    crossings: Vec<f64>,
    xs: Vec<f64>,
    ys: Vec<f64>,
    /// The defuzzifier's buffer.
    work: Vec<f64>,
}

impl Variable {
    /// The aggregated membership of this output under the `active` `(cut, term)` pairs (cuts
    /// above 0), as samples `(buffers.xs, buffers.ys)`: the universe samples from just before
    /// the first active term's support to just after the last one's (outside, the membership
    /// is 0 and adds nothing to any defuzzification), plus the points where a term crosses its
    /// cut.
    fn aggregate(&self, active: &[(f64, usize)], buffers: &mut AggregateBuffers) {
        let grid = self.universe.samples();
        let AggregateBuffers { at_samples, crossings, xs, ys, .. } = buffers;
        xs.clear();
        ys.clear();
        crossings.clear();
        let Some(first) = active.iter().map(|&(_, t)| self.terms[t].support.0).min() else { return };
        let last = active.iter().map(|&(_, t)| self.terms[t].support.1).max().unwrap_or(first);
        let (from, to) = (first.saturating_sub(1), (last + 1).min(grid.len() - 1));
        at_samples.resize(grid.len(), 0.0);
        at_samples[from..=to].fill(0.0);
        for &(cut, t) in active {
            let term = &self.terms[t];
            let (lo, hi) = term.support;
            for (m, &s) in at_samples[lo..=hi].iter_mut().zip(&term.samples[lo..=hi]) {
                *m = m.max(cut.min(s));
            }
            term.crossings(grid, cut, crossings);
        }
        crossings.sort_unstable_by(f64::total_cmp);
        let clipped_at = |x: f64, j: usize| {
            active
                .iter()
                .fold(0.0, |m: f64, &(cut, t)| m.max(cut.min(self.universe.interpolate(&self.terms[t].samples, x, j))))
        };
        let mut next = from;
        for &c in crossings.iter() {
            let j = self.universe.locate(c).clamp(from, to);
            if j >= next {
                xs.extend_from_slice(&grid[next..=j]);
                ys.extend_from_slice(&at_samples[next..=j]);
                next = j + 1;
            }
            if xs.last().is_some_and(|&x| c > x) {
                xs.push(c);
                ys.push(clipped_at(c, j));
            }
        }
        if next <= to {
            xs.extend_from_slice(&grid[next..=to]);
            ys.extend_from_slice(&at_samples[next..=to]);
        }
    }
}

/// Samples `start..=end` of a term over which its membership never falls (`rising`) or never
/// rises: the cut is crossed at most once in it.
#[derive(Clone, Copy, Debug)]
struct MonotoneRun {
    start: usize,
    end: usize,
    rising: bool,
}

/// Splits `samples` into monotone runs sharing their end samples, so that every cell
/// `(i, i + 1)` lies in exactly one run.
fn monotone_runs(samples: &[f64]) -> Vec<MonotoneRun> {
    let mut runs = Vec::new();
    let mut start = 0;
    let mut direction: Option<bool> = None;
    for i in 1..samples.len() {
        let step = samples[i] - samples[i - 1];
        let rising = match step {
            d if d > 0.0 => true,
            d if d < 0.0 => false,
            _ => continue,
        };
        match direction {
            None => direction = Some(rising),
            Some(d) if d != rising => {
                runs.push(MonotoneRun { start, end: i - 1, rising: d });
                start = i - 1;
                direction = Some(rising);
            }
            Some(_) => {}
        }
    }
    runs.push(MonotoneRun { start, end: samples.len() - 1, rising: direction.unwrap_or(true) });
    runs
}

impl Term {
    /// Appends where the sampled membership crosses `cut` (> 0): in each cell where it passes
    /// from below the cut to at-or-above it or back, by linear interpolation with
    /// scikit-fuzzy's `_interp_universe_fast` arithmetic. Each monotone run is binary-searched.
    fn crossings(&self, grid: &[f64], cut: f64, out: &mut Vec<f64>) {
        for run in &self.runs {
            let values = &self.samples[run.start..=run.end];
            // The first sample of the run on the other side of the cut from the run's start.
            let k =
                if run.rising { values.partition_point(|&m| m < cut) } else { values.partition_point(|&m| m >= cut) };
            if k == 0 || k == values.len() {
                continue;
            }
            let i = run.start + k - 1;
            let (m0, m1) = (self.samples[i], self.samples[i + 1]);
            out.push(grid[i] + (cut - m0) * (grid[i + 1] - grid[i]) / (m1 - m0));
        }
    }
}

fn compile_variables(specs: &[VariableSpec]) -> Result<Vec<Variable>, ConfigError> {
    let mut offset = 0;
    let mut variables = Vec::with_capacity(specs.len());
    for spec in specs {
        let name = spec.name.as_str();
        let universe = match (spec.points, spec.step) {
            (Some(points), None) => Universe::new(name, spec.min, spec.max, points)?,
            (None, Some(step)) => Universe::with_step(name, spec.min, spec.max, step)?,
            _ => return Err(ConfigError::UniverseSampling { variable: name.to_owned() }),
        };
        if spec.terms.is_empty() {
            return Err(ConfigError::NoTerms { variable: name.to_owned() });
        }
        let mut terms: Vec<Term> = Vec::with_capacity(spec.terms.len());
        for term in &spec.terms {
            if terms.iter().any(|t| t.name == term.name) {
                return Err(ConfigError::DuplicateTerm { variable: name.to_owned(), term: term.name.clone() });
            }
            term.shape.validate(name, &term.name)?;
            let samples = universe.sample(&term.shape);
            let (Some(lo), Some(hi)) = (samples.iter().position(|&m| m > 0.0), samples.iter().rposition(|&m| m > 0.0))
            else {
                return Err(ConfigError::TermOutsideUniverse {
                    variable: name.to_owned(),
                    term: term.name.clone(),
                    min: universe.min(),
                    max: universe.max(),
                });
            };
            let runs = monotone_runs(&samples);
            terms.push(Term { name: term.name.clone(), samples, support: (lo, hi), runs });
        }
        let count = terms.len();
        variables.push(Variable { name: name.to_owned(), universe, terms, offset });
        offset += count;
    }
    Ok(variables)
}

/// The flat index of `variable.term` among `variables`' terms, or the error naming what is
/// missing (a variable of the other kind is reported as not being of this `role`).
fn resolve(rule: usize, variables: &[Variable], role: Role, variable: &str, term: &str) -> Result<usize, ConfigError> {
    let Some(v) = variables.iter().find(|v| v.name == variable) else {
        return Err(ConfigError::UnknownVariable { rule, variable: variable.to_owned(), role });
    };
    match v.terms.iter().position(|t| t.name == term) {
        Some(t) => Ok(v.offset + t),
        None => Err(ConfigError::UnknownTerm { rule, variable: variable.to_owned(), term: term.to_owned() }),
    }
}

fn compile_rule(
    number: usize,
    spec: &RuleSpec,
    inputs: &[Variable],
    outputs: &[Variable],
) -> Result<Rule, ConfigError> {
    let condition = rule::parse_condition(number, &spec.condition)?;
    let mut program = Vec::new();
    condition.compile(&mut program, &mut |v: &str, t: &str| resolve(number, inputs, Role::Input, v, t))?;
    let (output, term) = rule::parse_consequent(number, &spec.then)?;
    let consequent = resolve(number, outputs, Role::Output, &output, &term)?;
    Ok(Rule { program, consequent })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::membership::tests::any_shape;
    use proptest::prelude::*;

    proptest! {
        /// The binary search in monotone runs finds the same crossings as scanning every cell
        /// (scikit-fuzzy's `_interp_universe_fast`), and the runs cover every cell once.
        #[test]
        fn crossings_match_a_full_scan(shape in any_shape(), cut in 0.001f64..=1.0, points in 2usize..400) {
            let universe = Universe::new("x", -2.0, 3.0, points).unwrap();
            let samples = universe.sample(&shape);
            let runs = monotone_runs(&samples);
            prop_assert_eq!(runs[0].start, 0);
            prop_assert_eq!(runs[runs.len() - 1].end, points - 1);
            prop_assert!(runs.windows(2).all(|w| w[0].end == w[1].start && w[0].start < w[0].end));
            let term = Term { name: "t".into(), samples: samples.clone(), support: (0, points - 1), runs };
            let mut found = Vec::new();
            term.crossings(universe.samples(), cut, &mut found);
            found.sort_by(f64::total_cmp);
            let grid = universe.samples();
            let scanned: Vec<f64> = (0..points - 1)
                .filter(|&i| (samples[i] >= cut) != (samples[i + 1] >= cut))
                .map(|i| grid[i] + (cut - samples[i]) * (grid[i + 1] - grid[i]) / (samples[i + 1] - samples[i]))
                .collect();
            prop_assert_eq!(found, scanned);
        }
    }
}
