//! The JSON schemas registered for every topic: self-contained (SPEC §11).
//!
//! Foxglove (and Lichtblick) do not resolve `$ref`, so every schema is generated with
//! schemars' `inline_subschemas`: nested types (`foxglove.Time` inside `foxglove.Log`, the
//! primitives of `foxglove.SceneUpdate`, [`EventDetail`](super::EventDetail) inside
//! `precess.Event`) are written out where they are used, and no `$defs` section remains. The
//! same bytes go into the MCAP schema record and into the live view's advertisement.

use schemars::JsonSchema;
use schemars::generate::SchemaSettings;

/// The JSON schema of `T` with every subschema inlined (no `$ref`, no `$defs`).
pub fn inline_schema_for<T: JsonSchema>() -> serde_json::Value {
    let generator = SchemaSettings::draft2020_12()
        .with(|s| s.inline_subschemas = true)
        .into_generator();
    generator.into_root_schema_for::<T>().to_value()
}

/// Where `schema` still refers elsewhere: the JSON pointer of the first `$ref`, `$defs` or
/// `definitions` key, or `None` for a self-contained schema.
pub fn first_reference(schema: &serde_json::Value) -> Option<String> {
    fn walk(v: &serde_json::Value, at: &str) -> Option<String> {
        match v {
            serde_json::Value::Object(map) => map.iter().find_map(|(k, child)| {
                let here = format!("{at}/{}", k.replace('~', "~0").replace('/', "~1"));
                if matches!(k.as_str(), "$ref" | "$defs" | "definitions") {
                    Some(here)
                } else {
                    walk(child, &here)
                }
            }),
            serde_json::Value::Array(items) => items
                .iter()
                .enumerate()
                .find_map(|(i, child)| walk(child, &format!("{at}/{i}"))),
            _ => None,
        }
    }
    walk(schema, "")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::{Event, SceneUpdate};

    #[test]
    fn nested_types_are_inlined() {
        for schema in [
            inline_schema_for::<Event>(),
            inline_schema_for::<SceneUpdate>(),
        ] {
            assert_eq!(first_reference(&schema), None, "{schema:#}");
        }
        // The default generator would have used references: the check finds them.
        let with_refs = schemars::schema_for!(SceneUpdate).to_value();
        assert!(first_reference(&with_refs).is_some());
    }
}
