//! The engine on a small system computed by hand, its errors for bad rule files and bad
//! inputs, and an evaluation that does not allocate.

use proptest::prelude::*;
use sightline_fuzzy::{ConfigError, DOOR_RULES, Defuzzification, Engine, EvalError, Role};

/// One input `x` on [0, 1] (11 samples) with falling `Low` and rising `High`; one output `y` on
/// [0, 1] (11 samples) with the oracle's Low and High terms.
fn small_system(defuzzification: &str) -> String {
    format!(
        r#"
s_low = 0.5
defuzzification = "{defuzzification}"

[[input]]
name = "x"
min = 0.0
max = 1.0
step = 0.1

[[input.term]]
name = "Low"
triangle = [0.0, 0.0, 1.0]

[[input.term]]
name = "High"
triangle = [0.0, 1.0, 1.0]

[[output]]
name = "y"
min = 0.0
max = 1.0
points = 11

[[output.term]]
name = "Low"
trapezoid = [0.0, 0.0, 0.2, 0.4]

[[output.term]]
name = "High"
trapezoid = [0.6, 0.8, 1.0, 1.0]

[[rule]]
if = "x is Low"
then = "y is Low"

[[rule]]
if = "x is High"
then = "y is High"
"#
    )
}

fn score(defuzzification: &str, x: f64) -> f64 {
    let engine = Engine::from_toml(&small_system(defuzzification)).unwrap();
    let mut scratch = engine.scratch();
    engine.evaluate(&[x], &mut scratch).unwrap()[0]
}

#[test]
fn small_system_by_hand() {
    // x = 0.25: Low cuts y.Low at 0.75 (plateau to 0.25, zero at 0.4: area 0.24375), High cuts
    // y.High at 0.25 (from 0.6, plateau from 0.65: area 0.09375). The cut points 0.25 and 0.65
    // lie between the 0.1-spaced samples and must be inserted.
    let total = 0.24375 + 0.09375;
    assert!((score("bisector", 0.25) - total / 2.0 / 0.75).abs() < 1e-12);
    let moment = 0.1875 * 0.125 + 0.05625 * 0.3 + 0.00625 * (0.6 + 0.05 * 2.0 / 3.0) + 0.0875 * 0.825;
    assert!((score("centroid", 0.25) - moment / total).abs() < 1e-12);
    // The maximum 0.75 is at the samples 0, 0.1, 0.2 and the inserted cut point 0.25.
    assert!((score("mean_of_maximum", 0.25) - (0.0 + 0.1 + 0.2 + 0.25) / 4.0).abs() < 1e-12);
    // x = 1: only y.High (area 0.3, half reached 0.05 into its plateau); y.Low takes part with
    // a cut of 0.
    assert!((score("bisector", 1.0) - 0.85).abs() < 1e-12);
    // Inputs outside the universe are clipped to it.
    assert_eq!(score("bisector", 7.0), score("bisector", 1.0));
    assert_eq!(score("bisector", -3.0), score("bisector", 0.0));
}

#[test]
fn labels_keep_scores_from_s_low() {
    let engine = Engine::from_toml(&small_system("bisector")).unwrap();
    let mut scratch = engine.scratch();
    let high = engine.evaluate(&[1.0], &mut scratch).unwrap().to_vec();
    let labels: Vec<_> = engine.labels(&high).collect();
    assert_eq!(labels.len(), 1);
    assert_eq!(labels[0].class, "y");
    assert!((labels[0].membership - 0.85).abs() < 1e-12);
    let low = engine.evaluate(&[0.0], &mut scratch).unwrap().to_vec();
    assert_eq!(engine.labels(&low).count(), 0, "0.15 < s_low 0.5: unknown");
}

#[test]
fn bad_inputs_are_named() {
    let engine = Engine::from_toml(&small_system("bisector")).unwrap();
    let mut scratch = engine.scratch();
    assert!(matches!(
        engine.evaluate(&[f64::NAN], &mut scratch),
        Err(EvalError::NonFiniteInput { ref input, .. }) if input == "x"
    ));
    assert!(matches!(
        engine.evaluate(&[0.1, 0.2], &mut scratch),
        Err(EvalError::InputCount { expected: 1, found: 2, .. })
    ));
    // Only `x is High` concludes: at x = 0 nothing fires and there is nothing to defuzzify.
    let one_rule = small_system("bisector")
        .replace("if = \"x is Low\"\nthen = \"y is Low\"", "if = \"x is High\"\nthen = \"y is Low\"");
    let engine = Engine::from_toml(&one_rule).unwrap();
    let err = engine.evaluate(&[0.0], &mut engine.scratch()).unwrap_err();
    assert_eq!(err, EvalError::NoActivation { output: "y".into() });
}

/// Compiles `small_system` with `from` replaced by `to`, expecting an error whose message
/// contains `names`.
fn config_error(from: &str, to: &str, names: &str) -> ConfigError {
    let text = small_system("bisector");
    assert!(text.contains(from), "{from}");
    let err = Engine::from_toml(&text.replacen(from, to, 1)).unwrap_err();
    assert!(err.to_string().contains(names), "`{err}` should name {names}");
    err
}

#[test]
fn bad_rule_files_name_the_item() {
    let e = config_error("if = \"x is Low\"", "if = \"z is Low\"", "`z`");
    assert!(matches!(e, ConfigError::UnknownVariable { rule: 1, role: Role::Input, .. }));
    let e = config_error("if = \"x is Low\"", "if = \"x is Medium\"", "`Medium`");
    assert!(matches!(e, ConfigError::UnknownTerm { rule: 1, .. }));
    let e = config_error("if = \"x is Low\"", "if = \"y is Low\"", "no input variable `y`");
    assert!(matches!(e, ConfigError::UnknownVariable { role: Role::Input, .. }));
    let e = config_error("then = \"y is High\"", "then = \"x is High\"", "no output variable `x`");
    assert!(matches!(e, ConfigError::UnknownVariable { rule: 2, role: Role::Output, .. }));
    let e = config_error("if = \"x is Low\"", "if = \"x is Low and\"", "rule 1");
    assert!(matches!(e, ConfigError::RuleSyntax { .. }));
    let e = config_error("min = 0.0\nmax = 1.0\nstep", "min = 1.0\nmax = 1.0\nstep", "`x`");
    assert!(matches!(e, ConfigError::UnevenStep { .. } | ConfigError::EmptyUniverse { .. }));
    let e = config_error("max = 1.0\npoints = 11", "max = 1.0\npoints = 1", "`y`");
    assert!(matches!(e, ConfigError::EmptyUniverse { points: 1, .. }));
    let e = config_error("step = 0.1", "step = 0.1\npoints = 11", "`x`");
    assert!(matches!(e, ConfigError::UniverseSampling { .. }));
    let e = config_error("triangle = [0.0, 1.0, 1.0]", "triangle = [0.0, nan, 1.0]", "x.High");
    assert!(matches!(e, ConfigError::NonFinite { .. }));
    let e = config_error("triangle = [0.0, 1.0, 1.0]", "triangle = [1.0, 0.5, 1.0]", "x.High");
    assert!(matches!(e, ConfigError::UnorderedPoints { .. }));
    let e = config_error("trapezoid = [0.6, 0.8, 1.0, 1.0]", "trapezoid = [2.0, 3.0, 4.0, 5.0]", "y.High");
    assert!(matches!(e, ConfigError::TermOutsideUniverse { .. }));
    let e = config_error("trapezoid = [0.6, 0.8, 1.0, 1.0]", "gaussian = { mean = 0.5, sigma = -1.0 }", "y.High");
    assert!(matches!(e, ConfigError::BadSigma { .. }));
    let e = config_error("name = \"High\"\ntriangle", "name = \"Low\"\ntriangle", "x.Low");
    assert!(matches!(e, ConfigError::DuplicateTerm { .. }));
    let e = config_error("name = \"y\"", "name = \"x\"", "`x`");
    assert!(matches!(e, ConfigError::DuplicateVariable { .. }));
    let e = config_error("s_low = 0.5", "s_low = 1.5", "1.5");
    assert!(matches!(e, ConfigError::SLowOutOfRange { .. }));
    let e = config_error("s_low = 0.5", "s_lo = 0.5", "s_low");
    assert!(matches!(e, ConfigError::Toml(_)));
    let e = config_error("then = \"y is High\"", "then = \"z is High\"", "`z`");
    assert!(matches!(e, ConfigError::UnknownVariable { role: Role::Output, .. }));
}

#[test]
fn an_output_without_rules_is_refused() {
    let text = small_system("bisector")
        + "\n[[output]]\nname = \"w\"\nmin = 0.0\nmax = 1.0\npoints = 3\n[[output.term]]\nname = \"A\"\ntriangle = [0.0, 0.5, 1.0]\n";
    assert!(matches!(Engine::from_toml(&text), Err(ConfigError::UnusedOutput { ref output }) if output == "w"));
}

#[test]
fn gaussian_and_union_terms_load() {
    let text = small_system("centroid")
        .replace("triangle = [0.0, 0.0, 1.0]", "gaussian = { mean = 0.0, sigma = 0.3 }")
        .replace(
            "triangle = [0.0, 1.0, 1.0]",
            "union = [{ triangle = [0.4, 0.6, 0.8] }, { trapezoid = [0.7, 0.9, 1.0, 1.0] }]",
        );
    let engine = Engine::from_toml(&text).unwrap();
    let mut scratch = engine.scratch();
    // x = 1: Low = exp(-1 / 0.18) (tiny), High = 1: the centroid is just below y.High's 0.8444.
    let y = engine.evaluate(&[1.0], &mut scratch).unwrap()[0];
    assert!(y > 0.8 && y < (0.1 * (0.6 + 0.2 * 2.0 / 3.0) + 0.2 * 0.9) / 0.3, "{y}");
    assert_eq!(Defuzzification::default(), Defuzzification::Bisector);
}

proptest! {
    /// Any finite input vector gives the door rules a score in the output universe [0, 1]
    /// for each output, with every defuzzifier (the `not (...) -> Low` rules always fire).
    #[test]
    fn door_scores_lie_in_the_output_universe(
        features in proptest::array::uniform4(-1.0f64..3.0),
        method in prop_oneof![Just("bisector"), Just("centroid"), Just("mean_of_maximum")],
    ) {
        let text = DOOR_RULES.replace("defuzzification = \"bisector\"", &format!("defuzzification = \"{method}\""));
        let engine = Engine::from_toml(&text).unwrap();
        let mut scratch = engine.scratch();
        let scores = engine.evaluate(&features, &mut scratch).unwrap();
        prop_assert_eq!(scores.len(), 4);
        for &score in scores {
            prop_assert!((0.0..=1.0).contains(&score), "{method} on {features:?}: {score}");
        }
    }
}
