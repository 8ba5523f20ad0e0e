//! The configuration's JSON Schema and what it says in plain words.
//!
//! The schema is derived (`schemars`) from the `*Params` structs gathered in [`SimConfig`]: each
//! field's doc comment is its `description`, `default` its default, and the field attributes
//! add the unit (`x-unit`, or `{u}` filled in from the parent's `x-units` for the shared
//! sensor error model) and the valid range as JSON Schema keywords (`minimum`, `maximum`,
//! `exclusiveMinimum`, on the items of a list) plus `x-constraint` for a rule that involves other
//! keys. The `validate` functions enforce these ranges; `every_bound_is_enforced` (tests) checks
//! that the two agree at every bound.
//!
//! From the schema come [`key_docs`] (one line per key for `nanoauv config --dump`) and the
//! plain-word messages of a config document that does not parse ([`parse_error`]): the dotted
//! key and the expected kind ("a number in [0.0001, 0.1]", "a list of 3 numbers, each >= 0",
//! "true or false", "one of 'max_angle', 'norm'") instead of Rust type names.

use std::sync::OnceLock;

use serde_json::Value;
use serde_path_to_error::{Path, Segment};

use super::config::SimConfig;
use crate::error::NanoauvError;

/// The JSON Schema (draft 2020-12) of a configuration document.
pub fn schema() -> &'static Value {
    static SCHEMA: OnceLock<Value> = OnceLock::new();
    SCHEMA.get_or_init(|| {
        serde_json::to_value(schemars::schema_for!(SimConfig)).expect("schema serialises")
    })
}

/// One documented key of the configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct KeyDoc {
    /// Dotted key, e.g. `sim.dt` (a table: `vehicle.thrusters`).
    pub key: String,
    /// Unit of the value (of each element of a list): SI, `1` = dimensionless, `-` = none
    /// (switches, names, tables).
    pub unit: String,
    /// What the key means (the field's doc comment, on one line).
    pub meaning: String,
    /// The valid values in words, e.g. `a number in [0.0001, 0.1]`.
    pub allowed: String,
    /// True for a table (a nested section), false for a value.
    pub table: bool,
}

/// Every table and key of the configuration, depth first, with unit, meaning and valid values.
pub fn key_docs() -> Vec<KeyDoc> {
    let mut out = Vec::new();
    walk(schema(), "", &Value::Null, &mut out);
    out
}

fn walk(node: &Value, prefix: &str, units: &Value, out: &mut Vec<KeyDoc>) {
    let Some(props) = resolve(node).get("properties").and_then(Value::as_object) else {
        return;
    };
    for (name, field) in props {
        let key = if prefix.is_empty() {
            name.clone()
        } else {
            format!("{prefix}.{name}")
        };
        let target = resolve(field);
        let meaning = one_line(text(field, "description").or_else(|| text(target, "description")));
        if target.get("properties").is_some() {
            out.push(KeyDoc {
                key: key.clone(),
                unit: "-".into(),
                meaning,
                allowed: "a table".into(),
                table: true,
            });
            let inner = field.get("x-units").unwrap_or(units);
            walk(target, &key, inner, out);
            continue;
        }
        let unit = match text(field, "x-unit") {
            Some(u) => fill_units(u, units),
            None => "-".into(),
        };
        out.push(KeyDoc {
            key,
            unit,
            meaning,
            allowed: allowed(field),
            table: false,
        });
    }
}

/// `{u}`, `{resolution}`, ... replaced by the parent's `x-units` entries.
fn fill_units(unit: &str, units: &Value) -> String {
    let mut out = unit.to_string();
    if let Some(map) = units.as_object() {
        for (k, v) in map {
            out = out.replace(&format!("{{{k}}}"), v.as_str().unwrap_or_default());
        }
    }
    out
}

fn text<'a>(node: &'a Value, key: &str) -> Option<&'a str> {
    node.get(key).and_then(Value::as_str)
}

/// A doc comment on one line, rustdoc links (`` [`X`] ``) as plain code (`` `X` ``).
fn one_line(s: Option<&str>) -> String {
    s.unwrap_or_default()
        .replace("[`", "`")
        .replace("`]", "`")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

/// Follow a `$ref` into `$defs`.
fn resolve(node: &Value) -> &Value {
    match text(node, "$ref").and_then(|r| r.strip_prefix("#/$defs/")) {
        Some(name) => schema()
            .get("$defs")
            .and_then(|d| d.get(name))
            .map(resolve)
            .unwrap_or(node),
        None => node,
    }
}

/// The sub-schema of a parse path (`sins.accel_n[1]`), if the path is a known key.
fn schema_at(path: &Path) -> Option<&'static Value> {
    let mut node = schema();
    for seg in path.iter() {
        node = match seg {
            Segment::Map { key } => resolve(node).get("properties")?.get(key.as_str())?,
            Segment::Seq { .. } => resolve(node).get("items")?,
            _ => return None,
        };
    }
    Some(node)
}

/// A bound for text: plain decimals where they read well, else scientific notation.
fn num(v: &Value) -> String {
    if v.is_i64() || v.is_u64() {
        return v.to_string();
    }
    let x = v.as_f64().unwrap_or(f64::NAN);
    if x == 0.0 || (1e-3..1e6).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// The range keywords of a number schema in words (empty when it has none).
fn bounds(node: &Value) -> String {
    let lo = node.get("minimum").map(|v| ('[', v));
    let lo = node.get("exclusiveMinimum").map(|v| ('(', v)).or(lo);
    let hi = node.get("maximum");
    match (lo, hi) {
        (Some((b, l)), Some(h)) => format!(" in {b}{}, {}]", num(l), num(h)),
        (Some(('[', l)), None) => format!(" >= {}", num(l)),
        (Some((_, l)), None) => format!(" > {}", num(l)),
        (None, Some(h)) => format!(" <= {}", num(h)),
        (None, None) => String::new(),
    }
}

/// The kind of value a schema accepts, in plain words, with its range.
fn kind(field: &Value) -> String {
    let node = resolve(field);
    let choices: Vec<String> = node
        .get("oneOf")
        .or_else(|| node.get("enum"))
        .and_then(Value::as_array)
        .map(|v| {
            v.iter()
                .filter_map(|c| c.get("const").unwrap_or(c).as_str())
                .map(|s| format!("'{s}'"))
                .collect()
        })
        .unwrap_or_default();
    if !choices.is_empty() {
        return format!("one of {}", choices.join(", "));
    }
    match text(node, "type") {
        Some("boolean") => "true or false".into(),
        Some("integer") => {
            let mut n = node.clone();
            if text(node, "format") == Some("uint32") {
                n["maximum"] = u32::MAX.into();
            }
            format!("a whole number{}", bounds(&n))
        }
        Some("number") => format!("a number{}", bounds(node)),
        Some("array") => {
            let items = node.get("items").unwrap_or(&Value::Null);
            let n = node.get("maxItems").and_then(Value::as_u64);
            let count = n.map(|n| format!("{n} ")).unwrap_or_default();
            match text(resolve(items), "type") {
                Some("number") => {
                    let b = bounds(resolve(items));
                    let each = if b.is_empty() {
                        b
                    } else {
                        format!(", each{b}")
                    };
                    format!("a list of {count}numbers{each}")
                }
                _ => {
                    let inner = kind(items);
                    let inner = inner.strip_prefix("a ").unwrap_or(&inner);
                    format!("a list of {count}{}", inner.replacen("list", "lists", 1))
                }
            }
        }
        Some("object") => "a table".into(),
        _ => "a value".into(),
    }
}

/// The valid values of a key: its kind and range, and any rule involving other keys.
fn allowed(field: &Value) -> String {
    let mut s = kind(field);
    let node = resolve(field);
    let plain_number = matches!(text(node, "type"), Some("number") | Some("array"))
        && !s.contains(['[', '(', '>', '<']);
    if plain_number {
        s.push_str(" (any finite values)");
    }
    if let Some(c) = text(field, "x-constraint") {
        s.push_str("; ");
        s.push_str(c);
    }
    s
}

/// A serde value description ("string \"x\"", "floating point `1.5`") in plain words.
fn plain_value(v: &str) -> String {
    let v = v.trim();
    for (prefix, out) in [
        ("floating point ", ""),
        ("integer ", ""),
        ("boolean ", ""),
        ("string ", "the text "),
    ] {
        if let Some(rest) = v.strip_prefix(prefix) {
            return format!("{out}{}", rest.trim_matches('`'));
        }
    }
    match v {
        "map" => "a table".into(),
        "sequence" => "a list".into(),
        "null" => "nothing (null)".into(),
        _ => v.into(),
    }
}

/// The JSON token at a 1-based line and column of `text` (what a parse stopped at).
fn token_at(text: &str, line: usize, column: usize) -> Option<String> {
    let l = text.lines().nth(line.checked_sub(1)?)?;
    // The parser may stop after a sign (`-Infinity`): start at the sign then.
    let chars: Vec<char> = l.chars().collect();
    let mut start = column.saturating_sub(1).min(chars.len());
    if start > 0 && chars[start - 1] == '-' {
        start -= 1;
    }
    let rest: String = chars[start..].iter().collect();
    let tok: String = rest
        .trim_start()
        .chars()
        .take_while(|c| !matches!(c, ',' | '}' | ']' | '\n'))
        .collect();
    let tok = tok.trim();
    (!tok.is_empty()).then(|| match tok {
        "Infinity" => "inf".into(),
        "-Infinity" => "-inf".into(),
        "null" => "nothing (null)".into(),
        t => t.into(),
    })
}

/// The one config error of a document that did not parse: the dotted key and, in plain words,
/// what is expected there and what was found.
pub(crate) fn parse_error(path: &Path, err: &serde_json::Error, json: &str) -> NanoauvError {
    let raw = err.to_string();
    let at = format!(" at line {} column {}", err.line(), err.column());
    let raw = raw.strip_suffix(&at).unwrap_or(&raw);
    let expected = schema_at(path).map(kind);
    let message = plain_message(raw, expected.as_deref(), || {
        token_at(json, err.line(), err.column())
    });
    NanoauvError::Config {
        path: path.to_string(),
        message,
    }
}

fn plain_message(raw: &str, expected: Option<&str>, token: impl Fn() -> Option<String>) -> String {
    let list = |s: &str| s.replace('`', "'").replace(" or ", ", ");
    if let Some(rest) = raw.strip_prefix("unknown field ") {
        let (name, allowed) = rest.split_once(", expected ").unwrap_or((rest, ""));
        let name = name.split(", there are no fields").next().unwrap_or(name);
        let allowed = allowed.strip_prefix("one of ").unwrap_or(allowed);
        return format!(
            "unknown key {}; allowed keys here: {}",
            list(name),
            list(allowed)
        );
    }
    if let Some(rest) = raw.strip_prefix("unknown variant ") {
        let (name, allowed) = rest.split_once(", expected ").unwrap_or((rest, ""));
        let allowed = allowed.strip_prefix("one of ").unwrap_or(allowed);
        return format!("expected one of {}, got {}", list(allowed), list(name));
    }
    let Some(expected) = expected else {
        return raw.to_string();
    };
    for prefix in ["invalid type: ", "invalid value: "] {
        if let Some(rest) = raw.strip_prefix(prefix) {
            let got = rest.rsplit_once(", expected ").map_or(rest, |(g, _)| g);
            return format!("expected {expected}, got {}", plain_value(got));
        }
    }
    if let Some(rest) = raw.strip_prefix("invalid length ") {
        let n = rest.split(',').next().unwrap_or(rest);
        return format!("expected {expected}, got a list of {n}");
    }
    match token() {
        Some(tok) => format!("expected {expected}, got {tok}"),
        None => format!("expected {expected}"),
    }
}

#[cfg(test)]
#[path = "schema_tests.rs"]
mod tests;
