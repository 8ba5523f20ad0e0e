use super::*;
use serde_json::json;

/// The leaf keys of a config document, dotted.
fn leaf_keys(v: &Value, prefix: &str, out: &mut Vec<String>) {
    for (k, x) in v.as_object().unwrap() {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        if x.is_object() {
            leaf_keys(x, &key, out);
        } else {
            out.push(key);
        }
    }
}

fn doc(key: &str) -> KeyDoc {
    key_docs().into_iter().find(|d| d.key == key).unwrap()
}

#[test]
fn every_key_has_a_unit_a_meaning_and_a_range() {
    let cfg: Value = serde_json::from_str(&SimConfig::default().to_json()).unwrap();
    let mut keys = Vec::new();
    leaf_keys(&cfg, "", &mut keys);
    let docs = key_docs();
    let leaves: Vec<&KeyDoc> = docs.iter().filter(|d| !d.table).collect();
    assert_eq!(leaves.len(), keys.len());
    for key in &keys {
        let d = leaves.iter().find(|d| &d.key == key).expect(key);
        assert!(d.meaning.len() > 5, "{key}: {d:?}");
        assert!(!d.unit.contains('{'), "{key}: {d:?}");
        let numeric = d.allowed.contains("number");
        assert_eq!(
            numeric,
            d.unit != "-",
            "{key}: a number needs a unit: {d:?}"
        );
        let ranged = d.allowed.contains(['[', '(', '>', '<'])
            || d.allowed.contains("any finite")
            || d.allowed.starts_with("one of")
            || d.allowed == "true or false";
        assert!(ranged, "{key}: {d:?}");
    }
    assert!(docs.iter().any(|d| d.table && d.key == "vehicle.thrusters"));
    assert_eq!(doc("sim.dt").unit, "s");
    assert_eq!(doc("sim.dt").allowed, "a number in [1e-4, 0.1]");
    assert_eq!(doc("imu.gyro.n").unit, "rad/s·s^0.5");
    assert_eq!(doc("imu.gyro.resolution").unit, "rad");
    assert_eq!(doc("magnetometer.error.b").unit, "T");
    assert_eq!(
        doc("current.sigma").allowed,
        "a list of 3 numbers, each >= 0"
    );
    assert_eq!(doc("sins.accel_n").allowed, "a list of 3 numbers, each > 0");
    assert_eq!(
        doc("objective.euler_metric").allowed,
        "one of 'max_angle', 'norm'"
    );
    assert_eq!(
        doc("tuner.pso.n_particles").allowed,
        "a whole number in [1, 4294967295]"
    );
    assert_eq!(
        doc("sim.max_depth").allowed,
        "a number <= 10000; at least `sim.min_depth` + 1"
    );
    assert!(doc("usbl.hydrophones")
        .allowed
        .starts_with("a list of 5 lists of 3 numbers (any finite values)"));
}

/// Set `key` (dotted) of a default document to `value` (every element of a list).
fn with(key: &str, value: f64) -> String {
    let mut cfg: Value = serde_json::from_str(&SimConfig::default().to_json()).unwrap();
    let mut node = &mut cfg;
    for part in key.split('.') {
        node = node.get_mut(part).unwrap();
    }
    fn fill(node: &mut Value, value: f64) {
        match node {
            Value::Array(items) => items.iter_mut().for_each(|x| fill(x, value)),
            Value::Number(n) if n.is_u64() => *node = json!(value as i64),
            _ => *node = json!(value),
        }
    }
    fill(node, value);
    cfg.to_string()
}

fn rejects_naming(key: &str, value: f64) -> bool {
    let text = with(key, value);
    match SimConfig::from_json(&text) {
        Ok(_) => false,
        Err(e) => {
            let s = e.to_string();
            s.contains(&format!("`{key}`")) || s.contains(&format!("`{key}["))
        }
    }
}

/// The schema's bounds are the validate functions' bounds: just outside each bound the
/// document is refused naming the key, at an inclusive bound (or just inside an exclusive one)
/// the key is not the one refused.
#[test]
fn every_bound_is_enforced() {
    let mut checked = 0;
    for d in key_docs().iter().filter(|d| !d.table) {
        let mut node = schema();
        for part in d.key.split('.') {
            node = resolve(node).get("properties").unwrap().get(part).unwrap();
        }
        let mut num = resolve(node);
        while let Some(items) = num.get("items") {
            num = resolve(items);
        }
        let step = |b: f64| if b == 0.0 { 1e-9 } else { b.abs() * 1e-6 };
        let int = text(num, "type") == Some("integer");
        let step = |b: f64| if int { 1.0 } else { step(b) };
        if let Some(lo) = num.get("minimum").and_then(Value::as_f64) {
            assert!(
                rejects_naming(&d.key, lo - step(lo)),
                "{} below {lo}",
                d.key
            );
            assert!(!rejects_naming(&d.key, lo), "{} at {lo}", d.key);
            checked += 1;
        }
        if let Some(lo) = num.get("exclusiveMinimum").and_then(Value::as_f64) {
            assert!(rejects_naming(&d.key, lo), "{} at {lo}", d.key);
            assert!(
                !rejects_naming(&d.key, lo + step(lo)),
                "{} above {lo}",
                d.key
            );
            checked += 1;
        }
        if let Some(hi) = num.get("maximum").and_then(Value::as_f64) {
            assert!(
                rejects_naming(&d.key, hi + step(hi)),
                "{} above {hi}",
                d.key
            );
            checked += 1;
        }
    }
    assert!(checked > 100, "{checked}");
}

fn message(doc: Value) -> String {
    SimConfig::from_json(&doc.to_string())
        .unwrap_err()
        .to_string()
}

#[test]
fn parse_errors_name_the_key_and_the_expected_kind_in_plain_words() {
    let cases = [
        (
            json!({"sim": {"dt": "x"}}),
            "invalid config at `sim.dt`: expected a number in [1e-4, 0.1], got the text \"x\"",
        ),
        (
            json!({"sim": {"log_every": 1.5}}),
            "invalid config at `sim.log_every`: expected a whole number in [1, 4294967295], got 1.5",
        ),
        (
            json!({"sim": {"log_every": -1}}),
            "invalid config at `sim.log_every`: expected a whole number in [1, 4294967295], got -1",
        ),
        (
            json!({"current": {"sigma": [1, 2]}}),
            "invalid config at `current.sigma`: expected a list of 3 numbers, each >= 0, got a list of 2",
        ),
        (
            json!({"current": {"sigma": 3}}),
            "invalid config at `current.sigma`: expected a list of 3 numbers, each >= 0, got 3",
        ),
        (
            json!({"current": {"sigma": [1, "a", 2]}}),
            "invalid config at `current.sigma[1]`: expected a number >= 0, got the text \"a\"",
        ),
        (
            json!({"objective": {"euler_metric": "foo"}}),
            "invalid config at `objective.euler_metric`: expected one of 'max_angle', 'norm', got 'foo'",
        ),
        (
            json!({"tuner": {"pso": {"boundary": 3}}}),
            "invalid config at `tuner.pso.boundary`: expected one of 'penalize', 'soft', 'reflect', 'absorb', 'fold', got 3",
        ),
        (
            json!({"sim": {"depth_crash": 1}}),
            "invalid config at `sim.depth_crash`: expected true or false, got 1",
        ),
        (
            json!({"usbl": {"hydrophones": [[1, 2, 3]]}}),
            "invalid config at `usbl.hydrophones`: expected a list of 5 lists of 3 numbers, got a list of 1",
        ),
        (
            json!({"sim": 3}),
            "invalid config at `sim`: expected a table, got 3",
        ),
        (
            json!({"imu": {"accel": {"n": [1, 2, null]}}}),
            "invalid config at `imu.accel.n[2]`: expected a number >= 0, got nothing (null)",
        ),
    ];
    for (doc, want) in cases {
        assert_eq!(message(doc), want);
    }
    let e = message(json!({"sim": {"bad": 1}}));
    assert!(
        e.starts_with("invalid config at `sim.bad`: unknown key 'bad'; allowed keys here: 'dt', 'initial_speed'"),
        "{e}"
    );
    // A non-finite number (Python's json writes NaN) is named as written, without a position.
    let e = SimConfig::from_json("{\"sim\": {\"dt\": NaN}}")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "invalid config at `sim.dt`: expected a number in [1e-4, 0.1], got NaN"
    );
    let e = SimConfig::from_json("{\"sim\": {\"dt\": -Infinity}}")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "invalid config at `sim.dt`: expected a number in [1e-4, 0.1], got -inf"
    );
    for e in [
        message(json!({"sim": {"dt": true}})),
        message(json!({"lqr": {"q_int": [1, 2, "x"]}})),
    ] {
        assert!(
            !e.contains("f64") && !e.contains("line 1") && !e.contains("column"),
            "{e}"
        );
    }
}
