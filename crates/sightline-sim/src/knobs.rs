//! `key=value` overrides onto a typed configuration: the configuration is turned into a JSON
//! object, each value is parsed after the type the field already has (number, bool, string, list
//! of numbers or strings given as `1,2,3`, `null`able options taking a number, `true`/`false` or a
//! string), and the result is deserialized back, so range checks live in one place (each config's
//! `validate`).

use crate::SimError;
use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

/// Applies overrides to `config`; unknown keys and unparsable values are errors naming them.
pub(crate) fn apply<T: Serialize + DeserializeOwned>(
    cell: &'static str,
    config: &T,
    overrides: &[(String, String)],
) -> Result<T, SimError> {
    let mut value = serde_json::to_value(config).map_err(|e| SimError::InvalidScene(e.to_string()))?;
    let Value::Object(map) = &mut value else {
        return Err(SimError::InvalidScene(format!("{cell} config is not a table")));
    };
    for (key, text) in overrides {
        let Some(slot) = map.get_mut(key.as_str()) else {
            let mut keys: Vec<&String> = map.keys().collect();
            keys.sort();
            let valid = keys.iter().map(|k| k.as_str()).collect::<Vec<_>>().join(", ");
            return Err(SimError::UnknownKey { cell, key: key.clone(), valid });
        };
        *slot = parse_like(slot, key, text)?;
    }
    serde_json::from_value(value).map_err(|e| {
        // Name the first override as the likely culprit when the whole table fails.
        let (key, val) = overrides.first().cloned().unwrap_or_default();
        SimError::BadValue { key, value: val, reason: e.to_string() }
    })
}

fn parse_like(current: &Value, key: &str, text: &str) -> Result<Value, SimError> {
    let t = text.trim();
    Ok(match current {
        Value::Bool(_) => match t {
            "true" | "1" | "yes" | "on" => Value::Bool(true),
            "false" | "0" | "no" | "off" => Value::Bool(false),
            _ => return Err(SimError::bad(key, text, "expected true or false")),
        },
        Value::Number(n) => {
            if n.is_u64() || n.is_i64() {
                if let Ok(i) = t.parse::<i64>() {
                    Value::from(i)
                } else {
                    return Err(SimError::bad(key, text, "expected an integer"));
                }
            } else {
                let f: f64 = t.parse().map_err(|_| SimError::bad(key, text, "expected a number"))?;
                if !f.is_finite() {
                    return Err(SimError::bad(key, text, "expected a finite number"));
                }
                Value::from(f)
            }
        }
        Value::String(_) => Value::String(t.to_string()),
        Value::Array(items) => {
            if t.is_empty() {
                return Ok(Value::Array(Vec::new()));
            }
            let numeric = items.first().is_none_or(|v| v.is_number());
            let parts = t.split(',').map(str::trim);
            if numeric {
                let mut out = Vec::new();
                for p in parts {
                    if let Ok(i) = p.parse::<i64>() {
                        out.push(Value::from(i));
                    } else if let Ok(f) = p.parse::<f64>() {
                        out.push(Value::from(f));
                    } else if items.is_empty() {
                        // An empty list says nothing about its type: keep strings.
                        out.push(Value::String(p.to_string()));
                    } else {
                        return Err(SimError::bad(key, text, format!("{p:?} is not a number")));
                    }
                }
                Value::Array(out)
            } else {
                Value::Array(parts.map(|p| Value::String(p.to_string())).collect())
            }
        }
        Value::Null => {
            if t.is_empty() || t == "none" {
                Value::Null
            } else if let Ok(b) = t.parse::<bool>() {
                Value::Bool(b)
            } else if let Ok(f) = t.parse::<f64>() {
                Value::from(f)
            } else {
                Value::String(t.to_string())
            }
        }
        Value::Object(_) => {
            serde_json::from_str(t).map_err(|e| SimError::bad(key, text, format!("expected a JSON table: {e}")))?
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Serialize, Deserialize, PartialEq)]
    struct Knobs {
        a: f64,
        n: u32,
        flag: bool,
        name: String,
        list: Vec<u32>,
        maybe: Option<f64>,
    }

    #[test]
    fn overrides_parse_by_type_and_name_bad_keys() {
        let k = Knobs { a: 1.0, n: 2, flag: false, name: "x".into(), list: vec![1], maybe: None };
        let o = |k: &str, v: &str| (k.to_string(), v.to_string());
        let out =
            apply("test", &k, &[o("a", "2.5"), o("n", "7"), o("flag", "true"), o("list", "3,4"), o("maybe", "0.5")])
                .unwrap();
        assert_eq!(out, Knobs { a: 2.5, n: 7, flag: true, name: "x".into(), list: vec![3, 4], maybe: Some(0.5) });
        let err = apply("test", &k, &[o("nope", "1")]).unwrap_err().to_string();
        assert!(err.contains("nope") && err.contains("valid keys"), "{err}");
        let err = apply("test", &k, &[o("n", "x")]).unwrap_err().to_string();
        assert!(err.contains("\"n\"") && err.contains("\"x\""), "{err}");
    }
}
