//! The oracle `$SIGHTLINE_DATA/oracles/fuzzy_oracle.json` (a scikit-fuzzy 0.5 system and 50
//! evaluated vectors), and its system translated into a [`SystemSpec`]: universes
//! `{range, points}`, terms `["trimf", [a, b, c]]`, `["trapmf", [a, b, c, d]]` or
//! `["union", [terms]]`, rules `{"if": ["and" | "or" | "not", ...] or [variable, term],
//! "then": [output, term]}`; every output uses the universe and terms named `out`.

use serde_json::Value;
use sightline_fuzzy::{Defuzzification, RuleSpec, Shape, SystemSpec, TermSpec, VariableSpec};
use std::path::PathBuf;

/// The oracle's path, or `None` when `SIGHTLINE_DATA` is not set.
pub fn path() -> Option<PathBuf> {
    std::env::var_os("SIGHTLINE_DATA").map(|dir| PathBuf::from(dir).join("oracles").join("fuzzy_oracle.json"))
}

/// Reads the oracle JSON.
pub fn load(path: &std::path::Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array().expect("a list of numbers").iter().map(|x| x.as_f64().expect("a number")).collect()
}

fn shape(v: &Value) -> Shape {
    let kind = v[0].as_str().expect("a membership kind");
    match kind {
        "trimf" => {
            let p = numbers(&v[1]);
            Shape::Triangle([p[0], p[1], p[2]])
        }
        "trapmf" => {
            let p = numbers(&v[1]);
            Shape::Trapezoid([p[0], p[1], p[2], p[3]])
        }
        "union" => Shape::Union(v[1].as_array().expect("union parts").iter().map(shape).collect()),
        other => panic!("unknown membership kind {other}"),
    }
}

fn variable(oracle: &Value, name: &str, universe: &str) -> VariableSpec {
    let u = &oracle["universes"][universe];
    let range = numbers(&u["range"]);
    let terms = oracle["membership_functions"][universe]
        .as_object()
        .expect("terms")
        .iter()
        .map(|(term, mf)| TermSpec { name: term.clone(), shape: shape(mf) })
        .collect();
    VariableSpec {
        name: name.to_owned(),
        min: range[0],
        max: range[1],
        points: Some(u["points"].as_u64().expect("points") as usize),
        step: None,
        terms,
    }
}

/// The condition in the crate's expression language.
fn condition(v: &Value) -> String {
    let items = v.as_array().expect("an expression");
    let op = items[0].as_str().expect("an operator or variable");
    match op {
        "and" | "or" => {
            let parts: Vec<String> = items[1..].iter().map(condition).collect();
            format!("({})", parts.join(&format!(" {op} ")))
        }
        "not" => format!("not {}", condition(&items[1])),
        variable => format!("{variable} is {}", items[1].as_str().expect("a term")),
    }
}

/// The output names, in order of first appearance in the rules.
pub fn output_names(oracle: &Value) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for rule in oracle["rules"].as_array().expect("rules") {
        let name = rule["then"][0].as_str().expect("an output").to_owned();
        if !names.contains(&name) {
            names.push(name);
        }
    }
    names
}

/// The oracle's system (bisector defuzzification, `s_low` irrelevant here).
pub fn system(oracle: &Value) -> SystemSpec {
    let inputs = oracle["universes"]
        .as_object()
        .expect("universes")
        .keys()
        .filter(|name| *name != "out")
        .map(|name| variable(oracle, name, name))
        .collect();
    let outputs = output_names(oracle).iter().map(|name| variable(oracle, name, "out")).collect();
    let rules = oracle["rules"]
        .as_array()
        .expect("rules")
        .iter()
        .map(|r| RuleSpec {
            condition: condition(&r["if"]),
            then: format!("{} is {}", r["then"][0].as_str().expect("output"), r["then"][1].as_str().expect("term")),
        })
        .collect();
    SystemSpec { s_low: 0.4, defuzzification: Defuzzification::Bisector, inputs, outputs, rules }
}
