//! The engine against scikit-fuzzy 0.5 on the oracle's 50 vectors (`$SIGHTLINE_DATA/oracles/
//! fuzzy_oracle.json`): every rule cut within 1e-12 and every defuzzified output within 1e-6
//! (the brief's tolerance), both of scikit-fuzzy's result (`output`) and of the exact bisector
//! of the same piecewise-linear membership (`output_exact_bisector`).

#[path = "common/oracle.rs"]
mod oracle;

use sightline_fuzzy::Engine;

#[test]
#[ignore = "needs SIGHTLINE_DATA"]
fn fifty_vectors_match_scikit_fuzzy() {
    let path = oracle::path().expect("SIGHTLINE_DATA is not set (point it at the shared data folder)");
    let data = oracle::load(&path);
    let engine = Engine::new(oracle::system(&data)).expect("the oracle's system compiles");
    let mut scratch = engine.scratch();
    let vectors = data["vectors"].as_array().expect("vectors");
    assert_eq!(vectors.len(), 50);
    let mut worst: f64 = 0.0;
    for (i, case) in vectors.iter().enumerate() {
        let mut inputs = vec![0.0; engine.inputs().count()];
        for (name, value) in case["input"].as_object().expect("input") {
            inputs[engine.input_index(name).expect("known input")] = value.as_f64().expect("number");
        }
        let scores = engine.evaluate(&inputs, &mut scratch).unwrap_or_else(|e| panic!("vector {i}: {e}")).to_vec();
        for (output, terms) in case["rule_cuts"].as_object().expect("rule_cuts") {
            for (term, expected) in terms.as_object().expect("cuts") {
                let cut = engine.cut(&scratch, output, term).expect("a cut");
                let expected = expected.as_f64().expect("number");
                assert!((cut - expected).abs() <= 1e-12, "vector {i}: cut {output}.{term} {cut} vs {expected}");
            }
        }
        for key in ["output", "output_exact_bisector"] {
            for (output, expected) in case[key].as_object().expect("outputs") {
                let score = scores[engine.output_index(output).expect("known output")];
                let error = (score - expected.as_f64().expect("number")).abs();
                worst = worst.max(error);
                assert!(error <= 1e-6, "vector {i} {key}.{output}: {score} vs {expected} (error {error:e})");
            }
        }
    }
    println!("50 vectors: largest |error| {worst:e}");
}
