//! The `pdd.toml` that `pdd pipeline init` writes, generated from the config types: every
//! value is the default ([`PipelineConfig::default`], which takes each stage's own
//! defaults), every comment is the field's documentation (its doc comment, through the
//! config's JSON Schema), enumerations list their values, and options that are unset by
//! default appear commented out with an example. A default or a description is thus
//! written once, beside its field.

use super::config::PipelineConfig;
use serde::de::{Deserialize, Deserializer, MapAccess, Visitor};
use serde_json::Value;
use std::fmt::Write as _;

const HEADER: &str = "# pdd pipeline configuration. Every value below is the default; delete what you do not change.
# Run it with: pdd pipeline run --config pdd.toml
";

/// Width of the comment lines.
const WIDTH: usize = 96;

/// The documented default configuration.
pub fn template() -> String {
    let cfg = PipelineConfig::default();
    let schema = serde_json::to_value(schemars::schema_for!(PipelineConfig)).expect("the config's schema serializes");
    // The defaults in declaration order, unset options included (JSON keeps both).
    let json = serde_json::to_string(&cfg).expect("the config serializes");
    let tree: Node = serde_json::from_str(&json).expect("the config reads back");
    let mut out = String::from(HEADER);
    if let Node::Table(entries) = &tree {
        let doc = Doc { root: &schema };
        table(&mut out, &doc, &schema, entries, &[]);
    }
    out
}

/// The JSON Schema with its definitions.
struct Doc<'a> {
    root: &'a Value,
}

impl<'a> Doc<'a> {
    /// `s`, or the definition it refers to.
    fn resolve(&self, s: &'a Value) -> &'a Value {
        match s.get("$ref").and_then(Value::as_str).and_then(|r| r.strip_prefix("#/$defs/")) {
            Some(name) => &self.root["$defs"][name],
            None => s,
        }
    }

    /// The schema of property `key` of object schema `s` (flattened structs' properties
    /// appear in `allOf` parts).
    fn property(&self, s: &'a Value, key: &str) -> Option<&'a Value> {
        let s = self.resolve(s);
        if let Some(p) = s.get("properties").and_then(|p| p.get(key)) {
            return Some(p);
        }
        s.get("allOf").and_then(Value::as_array).and_then(|parts| parts.iter().find_map(|part| self.property(part, key)))
    }

    /// What the values of an enumeration mean (a line each), or None for other types.
    fn choices(&self, s: &'a Value) -> Option<Vec<String>> {
        let s = self.resolve(s);
        let s = match s.get("items") {
            Some(items) => self.resolve(items),
            None => s,
        };
        if let Some(variants) = s.get("oneOf").and_then(Value::as_array) {
            let lines: Vec<String> = variants
                .iter()
                .filter_map(|v| {
                    let name = v.get("const").or_else(|| v.get("enum").and_then(|e| e.get(0)))?;
                    Some(match v.get("description").and_then(Value::as_str) {
                        Some(d) => format!("{name}: {}", one_line(d).trim_end_matches('.')),
                        None => name.to_string(),
                    })
                })
                .collect();
            return (!lines.is_empty()).then_some(lines);
        }
        let names = s.get("enum").and_then(Value::as_array)?;
        Some(vec![format!("One of {}.", names.iter().map(Value::to_string).collect::<Vec<_>>().join(", "))])
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// `text` as comment lines of at most [`WIDTH`] columns (paragraphs kept).
fn comment(out: &mut String, text: &str) {
    for para in text.split("\n\n") {
        // A list item's continuation lines are indented under its text.
        let indent = if para.starts_with("- ") { "#  " } else { "#" };
        let mut line = String::from("#");
        for word in para.split_whitespace() {
            if line.chars().count() + 1 + word.chars().count() > WIDTH && line.len() > indent.len() {
                let _ = writeln!(out, "{line}");
                line = String::from(indent);
            }
            line.push(' ');
            line.push_str(word);
        }
        if line.len() > 1 {
            let _ = writeln!(out, "{line}");
        }
    }
}

fn toml_value(v: &Value) -> String {
    match toml::Value::try_from(v) {
        Ok(t) => t.to_string(),
        Err(_) => v.to_string(),
    }
}

/// The comment of a property: its description, then what each value of an enumeration means.
fn document(out: &mut String, doc: &Doc<'_>, prop: Option<&Value>) {
    let Some(p) = prop else { return };
    if let Some(text) = p.get("description").and_then(Value::as_str) {
        comment(out, text);
    }
    for line in doc.choices(p).unwrap_or_default() {
        let item = if line.starts_with("One of") { line } else { format!("- {line}") };
        comment(out, &item);
    }
}

fn table(out: &mut String, doc: &Doc<'_>, schema: &Value, entries: &[(String, Node)], path: &[&str]) {
    for (key, node) in entries {
        let Node::Leaf(v) = node else { continue };
        let prop = doc.property(schema, key);
        document(out, doc, prop);
        if v.is_null() {
            let example = prop.and_then(|p| p.get("examples")).and_then(|e| e.get(0));
            let _ = writeln!(out, "# {key} = {}", example.map_or_else(|| "...".to_string(), toml_value));
        } else {
            let _ = writeln!(out, "{key} = {}", toml_value(v));
        }
    }
    for (key, node) in entries {
        let Node::Table(sub) = node else { continue };
        let prop = doc.property(schema, key);
        let mut p: Vec<&str> = path.to_vec();
        p.push(key);
        let _ = writeln!(out, "\n[{}]", p.join("."));
        let text = prop.and_then(|s| s.get("description").or_else(|| doc.resolve(s).get("description"))).and_then(Value::as_str);
        if let Some(t) = text {
            comment(out, t);
        }
        if let Some(s) = prop {
            table(out, doc, s, sub, &p);
        }
    }
}

/// A JSON value with its objects' keys in document order.
enum Node {
    Leaf(Value),
    Table(Vec<(String, Node)>),
}

impl<'de> Deserialize<'de> for Node {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Node;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a JSON value")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut m: A) -> Result<Node, A::Error> {
                let mut entries = Vec::new();
                while let Some((k, v)) = m.next_entry::<String, Node>()? {
                    entries.push((k, v));
                }
                Ok(Node::Table(entries))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, seq: A) -> Result<Node, A::Error> {
                Value::deserialize(serde::de::value::SeqAccessDeserializer::new(seq)).map(Node::Leaf)
            }
            fn visit_bool<E>(self, v: bool) -> Result<Node, E> {
                Ok(Node::Leaf(Value::Bool(v)))
            }
            fn visit_i64<E>(self, v: i64) -> Result<Node, E> {
                Ok(Node::Leaf(Value::from(v)))
            }
            fn visit_u64<E>(self, v: u64) -> Result<Node, E> {
                Ok(Node::Leaf(Value::from(v)))
            }
            fn visit_f64<E>(self, v: f64) -> Result<Node, E> {
                Ok(Node::Leaf(Value::from(v)))
            }
            fn visit_str<E>(self, v: &str) -> Result<Node, E> {
                Ok(Node::Leaf(Value::from(v)))
            }
            fn visit_unit<E>(self) -> Result<Node, E> {
                Ok(Node::Leaf(Value::Null))
            }
        }
        d.deserialize_any(V)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_is_documented_and_unset_options_show_an_example() {
        let t = template();
        let lines: Vec<&str> = t.lines().collect();
        for (i, line) in lines.iter().enumerate() {
            let is_key = !line.starts_with('#') && !line.starts_with('[') && line.contains(" = ");
            let is_unset = line.starts_with("# ") && line.split_once(" = ").is_some_and(|(k, _)| !k[2..].contains(' '));
            if is_key || is_unset {
                assert!(i > 0 && lines[i - 1].starts_with('#') && lines[i - 1] != *line, "`{line}` has no documentation");
            }
            if is_unset {
                assert!(!line.ends_with("= ..."), "`{line}` has no example");
            }
            assert!(line.chars().count() <= WIDTH || !line.starts_with('#') || !line.contains(' '), "comment too wide: {line}");
        }
        // Tables come after their parent's keys, each documented.
        for section in ["[synth]", "[encoders.model.train]", "[policy.model.grpo]", "[policy_eval.sim.idm]", "[export]"] {
            let i = lines.iter().position(|l| *l == section).unwrap_or_else(|| panic!("{section} missing"));
            assert!(lines[i + 1].starts_with("# "), "{section} has no description");
        }
    }
}
