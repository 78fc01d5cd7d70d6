//! The crate's errors: [`ConfigError`] for a rule file that cannot describe a system (each names
//! the variable, term or rule at fault), [`EvalError`] for inputs the system cannot evaluate.

use thiserror::Error;

/// Whether a rule refers to an input (in its condition) or an output (in its consequent).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// A variable measured on the segment, used in a rule's `if`.
    Input,
    /// A class score, used in a rule's `then`.
    Output,
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Role::Input => "input",
            Role::Output => "output",
        })
    }
}

/// A rule file or system description that does not define a usable system.
#[derive(Debug, Error)]
pub enum ConfigError {
    /// The text is not TOML or does not have the documented structure.
    #[error("fuzzy system file: {0}")]
    Toml(#[from] toml::de::Error),
    /// A number in the description is NaN or infinite.
    #[error("{item}: {value} is not a finite number")]
    NonFinite { item: String, value: f64 },
    /// The system has no inputs, no outputs or no rules.
    #[error("the fuzzy system has no {what}")]
    Missing { what: &'static str },
    /// `s_low` is outside `[0, 1]`.
    #[error("s_low {s_low} must lie in [0, 1]")]
    SLowOutOfRange { s_low: f64 },
    /// Two variables (inputs and outputs share one name space) have the same name.
    #[error("variable `{name}` is defined twice")]
    DuplicateVariable { name: String },
    /// A universe with `min >= max` or fewer than two samples.
    #[error(
        "variable `{variable}`: empty universe [{min}, {max}] with {points} samples (needs min < max and >= 2 samples)"
    )]
    EmptyUniverse { variable: String, min: f64, max: f64, points: usize },
    /// A universe given both `points` and `step`, or neither.
    #[error("variable `{variable}`: give the universe exactly one of `points` and `step`")]
    UniverseSampling { variable: String },
    /// A `step` that does not divide the universe into whole samples.
    #[error("variable `{variable}`: step {step} does not divide [{min}, {max}] into whole samples")]
    UnevenStep { variable: String, min: f64, max: f64, step: f64 },
    /// More samples than [`crate::MAX_SAMPLES`].
    #[error("variable `{variable}`: {points} samples exceed the limit of {limit}")]
    UniverseTooLarge { variable: String, points: usize, limit: usize },
    /// A variable without terms.
    #[error("variable `{variable}` has no terms")]
    NoTerms { variable: String },
    /// Two terms of one variable have the same name.
    #[error("term `{variable}.{term}` is defined twice")]
    DuplicateTerm { variable: String, term: String },
    /// Triangle or trapezoid corners that are not in ascending order.
    #[error("term `{variable}.{term}`: points {points:?} are not in ascending order")]
    UnorderedPoints { variable: String, term: String, points: Vec<f64> },
    /// A Gaussian whose sigma is not positive.
    #[error("term `{variable}.{term}`: Gaussian sigma {sigma} must be positive")]
    BadSigma { variable: String, term: String, sigma: f64 },
    /// A union of no shapes.
    #[error("term `{variable}.{term}`: a union needs at least one shape")]
    EmptyUnion { variable: String, term: String },
    /// A term whose membership is zero at every sample of its universe (it could never fire).
    #[error("term `{variable}.{term}` is zero at every sample of [{min}, {max}]")]
    TermOutsideUniverse { variable: String, term: String, min: f64, max: f64 },
    /// A rule expression that does not parse.
    #[error("rule {rule} (`{text}`): {message} at byte {position}")]
    RuleSyntax { rule: usize, text: String, position: usize, message: String },
    /// A rule naming a variable that is not an input (in `if`) or not an output (in `then`).
    #[error("rule {rule}: no {role} variable `{variable}`")]
    UnknownVariable { rule: usize, variable: String, role: Role },
    /// A rule naming a term its variable does not have.
    #[error("rule {rule}: variable `{variable}` has no term `{term}`")]
    UnknownTerm { rule: usize, variable: String, term: String },
    /// An output that no rule concludes on: it could never be defuzzified.
    #[error("output `{output}` is the consequent of no rule")]
    UnusedOutput { output: String },
}

/// Inputs the system cannot evaluate.
#[derive(Debug, Error, PartialEq)]
pub enum EvalError {
    /// The number of inputs differs from the system's.
    #[error("expected {expected} inputs ({names}), got {found}")]
    InputCount { expected: usize, found: usize, names: String },
    /// An input that is NaN or infinite.
    #[error("input `{input}` is {value}, not a finite number")]
    NonFiniteInput { input: String, value: f64 },
    /// Every rule concluding on this output fired with strength zero: there is no area to
    /// defuzzify (scikit-fuzzy raises "Total area is zero in defuzzification!").
    #[error("output `{output}`: no rule fired, nothing to defuzzify")]
    NoActivation { output: String },
}
