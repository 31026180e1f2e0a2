//! An order-keeping YAML value: node order decides the shutdown order and parameter order the
//! command line, and `serde_json::Map` (without "preserve_order") would sort both.

use serde::de::{self, Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};
use std::fmt;

/// One YAML value with its maps kept in written order.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Yaml {
    Null,
    Bool(bool),
    /// A number as it will appear on a command line (see [`float_text`]).
    Number(String),
    String(String),
    Sequence(Vec<Yaml>),
    Mapping(Vec<(String, Yaml)>),
}

/// Parses a launch file; the error shows the place with a snippet of the file.
/// Booleans are YAML 1.2's `true`/`false` only, so a node named `n` or `on` stays a name.
pub(crate) fn parse(text: &str) -> Result<Yaml, String> {
    let options = serde_saphyr::options! { strict_booleans: true };
    serde_saphyr::from_str_with_options(text, options).map_err(|error| error.to_string())
}

/// Parses a one-line value (an override), whose error needs no snippet of itself.
pub(crate) fn parse_inline(text: &str) -> Result<Yaml, String> {
    let options = serde_saphyr::options! { strict_booleans: true, with_snippet: false };
    serde_saphyr::from_str_with_options(text, options).map_err(|error| error.to_string())
}

/// A float in Rust's shortest round-trip form that stays a float: 20.0 → "20.0", 0.25 → "0.25".
fn float_text(value: f64) -> String {
    format!("{value:?}")
}

impl<'de> Deserialize<'de> for Yaml {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_any(YamlVisitor)
    }
}

struct YamlVisitor;

impl<'de> Visitor<'de> for YamlVisitor {
    type Value = Yaml;

    fn expecting(&self, formatter: &mut fmt::Formatter) -> fmt::Result {
        formatter.write_str("a YAML value")
    }

    fn visit_unit<E>(self) -> Result<Yaml, E> {
        Ok(Yaml::Null)
    }

    fn visit_none<E>(self) -> Result<Yaml, E> {
        Ok(Yaml::Null)
    }

    fn visit_some<D: Deserializer<'de>>(self, deserializer: D) -> Result<Yaml, D::Error> {
        Yaml::deserialize(deserializer)
    }

    fn visit_bool<E>(self, value: bool) -> Result<Yaml, E> {
        Ok(Yaml::Bool(value))
    }

    fn visit_i64<E>(self, value: i64) -> Result<Yaml, E> {
        Ok(Yaml::Number(value.to_string()))
    }

    fn visit_u64<E>(self, value: u64) -> Result<Yaml, E> {
        Ok(Yaml::Number(value.to_string()))
    }

    fn visit_i128<E>(self, value: i128) -> Result<Yaml, E> {
        Ok(Yaml::Number(value.to_string()))
    }

    fn visit_u128<E>(self, value: u128) -> Result<Yaml, E> {
        Ok(Yaml::Number(value.to_string()))
    }

    fn visit_f64<E>(self, value: f64) -> Result<Yaml, E> {
        Ok(Yaml::Number(float_text(value)))
    }

    fn visit_str<E>(self, value: &str) -> Result<Yaml, E> {
        Ok(Yaml::String(value.to_owned()))
    }

    fn visit_string<E>(self, value: String) -> Result<Yaml, E> {
        Ok(Yaml::String(value))
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Yaml, A::Error> {
        let mut items = Vec::new();
        while let Some(item) = seq.next_element()? {
            items.push(item);
        }
        Ok(Yaml::Sequence(items))
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Yaml, A::Error> {
        let mut entries = Vec::new();
        while let Some((key, value)) = map.next_entry::<Yaml, Yaml>()? {
            entries.push((key_text(key)?, value));
        }
        Ok(Yaml::Mapping(entries))
    }
}

/// Map keys name nodes and options, so only scalars make sense as keys.
fn key_text<E: de::Error>(key: Yaml) -> Result<String, E> {
    match key {
        Yaml::String(text) | Yaml::Number(text) => Ok(text),
        Yaml::Bool(value) => Ok(value.to_string()),
        Yaml::Null | Yaml::Sequence(_) | Yaml::Mapping(_) => {
            Err(E::custom("map keys must be strings, numbers or booleans"))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_map_order_and_number_forms() {
        let value = parse("z: 20.0\na: 20\nm: {b: 0.25, a: true}\nn: ~\nl: [x, 'y']\n").unwrap();
        let expected = Yaml::Mapping(vec![
            ("z".into(), Yaml::Number("20.0".into())),
            ("a".into(), Yaml::Number("20".into())),
            (
                "m".into(),
                Yaml::Mapping(vec![("b".into(), Yaml::Number("0.25".into())), ("a".into(), Yaml::Bool(true))]),
            ),
            ("n".into(), Yaml::Null),
            ("l".into(), Yaml::Sequence(vec![Yaml::String("x".into()), Yaml::String("y".into())])),
        ]);
        assert_eq!(value, expected);
    }

    #[test]
    fn yaml_1_1_booleans_stay_strings() {
        let strings = ["n", "yes", "on", "Off"].map(|text| Yaml::String(text.into()));
        assert_eq!(parse("[n, yes, on, Off]").unwrap(), Yaml::Sequence(strings.to_vec()));
        assert_eq!(parse("True").unwrap(), Yaml::Bool(true));
    }

    #[test]
    fn quoted_numbers_stay_strings() {
        assert_eq!(parse("'20.0'").unwrap(), Yaml::String("20.0".into()));
    }

    #[test]
    fn rejects_duplicate_keys() {
        let message = parse("a: 1\na: 2\n").unwrap_err();
        assert!(message.contains('a'), "{message}");
    }
}
