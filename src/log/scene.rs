//! `/shell/scene`: a `foxglove.SceneUpdate` carrying one triangle mesh of the shell.
//!
//! The JSON written matches the `foxglove.SceneUpdate` schema (the subset used here: one
//! entity with one `triangles` primitive; every other primitive list is present and empty), so
//! Foxglove's 3D panel renders it. The schema registered in the file is generated from these
//! types and named `foxglove.SceneUpdate`.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::messages::{TopicMessage, topics};

/// `foxglove.Time`: seconds and nanoseconds since an epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
pub struct FoxgloveTime {
    /// Whole seconds.
    pub sec: u32,
    /// Nanoseconds in [0, 1e9).
    pub nsec: u32,
}

impl FoxgloveTime {
    /// Splits a nanosecond count (saturating at `u32::MAX` seconds).
    pub fn from_ns(ns: u64) -> Self {
        let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
        // The remainder is below 1e9, so it fits in u32.
        let nsec = (ns % 1_000_000_000) as u32;
        Self { sec, nsec }
    }
}

/// `foxglove.Vector3` / `foxglove.Point3`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct Vector3 {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// z, metres.
    pub z: f64,
}

/// `foxglove.Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Quaternion {
    /// x component.
    pub x: f64,
    /// y component.
    pub y: f64,
    /// z component.
    pub z: f64,
    /// w component.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `foxglove.Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct Pose {
    /// Position of the origin.
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `foxglove.Color`, components in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Color {
    /// Red.
    pub r: f64,
    /// Green.
    pub g: f64,
    /// Blue.
    pub b: f64,
    /// Alpha.
    pub a: f64,
}

/// `foxglove.KeyValuePair`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct KeyValuePair {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// `foxglove.TriangleListPrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TriangleListPrimitive {
    /// Origin of the triangles relative to the entity's frame.
    pub pose: Pose,
    /// Vertices; three per triangle unless `indices` is non-empty.
    pub points: Vec<Vector3>,
    /// Solid color, used when `colors` is empty.
    pub color: Color,
    /// Per-vertex colors (empty: use `color`).
    pub colors: Vec<Color>,
    /// Indices into `points`, three per triangle (empty: `points` in order).
    pub indices: Vec<u32>,
}

/// `foxglove.SceneEntity` (only `triangles` is ever non-empty here).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SceneEntity {
    /// Timestamp of the entity.
    pub timestamp: FoxgloveTime,
    /// Frame of reference.
    pub frame_id: String,
    /// Identifier; a new entity with the same id replaces the old one.
    pub id: String,
    /// How long the entity stays visible (zero: until replaced).
    pub lifetime: FoxgloveTime,
    /// Whether the entity moves with its frame.
    pub frame_locked: bool,
    /// Free-form metadata.
    pub metadata: Vec<KeyValuePair>,
    /// Arrow primitives (unused, empty).
    pub arrows: Vec<serde_json::Value>,
    /// Cube primitives (unused, empty).
    pub cubes: Vec<serde_json::Value>,
    /// Sphere primitives (unused, empty).
    pub spheres: Vec<serde_json::Value>,
    /// Cylinder primitives (unused, empty).
    pub cylinders: Vec<serde_json::Value>,
    /// Line primitives (unused, empty).
    pub lines: Vec<serde_json::Value>,
    /// Triangle-list primitives: the shell mesh.
    pub triangles: Vec<TriangleListPrimitive>,
    /// Text primitives (unused, empty).
    pub texts: Vec<serde_json::Value>,
    /// Model primitives (unused, empty).
    pub models: Vec<serde_json::Value>,
}

/// `foxglove.SceneEntityDeletion` (never emitted here, kept for schema completeness).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SceneEntityDeletion {
    /// Timestamp of the deletion.
    pub timestamp: FoxgloveTime,
    /// 0: delete the entity `id`; 1: delete all.
    #[serde(rename = "type")]
    pub kind: u8,
    /// The entity to delete.
    pub id: String,
}

/// `foxglove.SceneUpdate`: the `/shell/scene` message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SceneUpdate {
    /// Entities to delete (always empty here).
    pub deletions: Vec<SceneEntityDeletion>,
    /// Entities to add or replace.
    pub entities: Vec<SceneEntity>,
}

/// Copper, the shell's color in the 3D panel.
const SHELL_COLOR: Color = Color {
    r: 0.72,
    g: 0.45,
    b: 0.20,
    a: 1.0,
};

impl SceneUpdate {
    /// Frame id the shell mesh is expressed in.
    pub const FRAME_ID: &'static str = "shell";
    /// Entity id of the shell mesh.
    pub const ENTITY_ID: &'static str = "shell";

    /// One entity `shell` with one triangle list: `vertices` (metres, frame `shell`) and
    /// `indices` (three per triangle). Allocates: build it off the tick path, and only when
    /// the scene channel is enabled.
    pub fn shell_mesh(timestamp_ns: u64, vertices: &[[f64; 3]], indices: &[u32]) -> Self {
        let points = vertices
            .iter()
            .map(|&[x, y, z]| Vector3 { x, y, z })
            .collect();
        let triangles = TriangleListPrimitive {
            pose: Pose::default(),
            points,
            color: SHELL_COLOR,
            colors: Vec::new(),
            indices: indices.to_vec(),
        };
        let entity = SceneEntity {
            timestamp: FoxgloveTime::from_ns(timestamp_ns),
            frame_id: Self::FRAME_ID.to_owned(),
            id: Self::ENTITY_ID.to_owned(),
            lifetime: FoxgloveTime::default(),
            frame_locked: false,
            metadata: Vec::new(),
            arrows: Vec::new(),
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: vec![triangles],
            texts: Vec::new(),
            models: Vec::new(),
        };
        Self {
            deletions: Vec::new(),
            entities: vec![entity],
        }
    }
}

impl TopicMessage for SceneUpdate {
    const TOPIC: &'static str = topics::SHELL_SCENE;
    const SCHEMA_NAME: &'static str = "foxglove.SceneUpdate";
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shell_mesh_json_has_foxglove_shape() {
        let scene = SceneUpdate::shell_mesh(
            1_500_000_001,
            &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.5]],
            &[0, 1, 2],
        );
        let v = serde_json::to_value(&scene).unwrap();
        let e = &v["entities"][0];
        assert_eq!(e["timestamp"]["sec"], 1);
        assert_eq!(e["timestamp"]["nsec"], 500_000_001);
        assert_eq!(e["id"], "shell");
        let t = &e["triangles"][0];
        assert_eq!(t["points"][2]["z"], 0.5);
        assert_eq!(t["indices"], serde_json::json!([0, 1, 2]));
        assert_eq!(t["pose"]["orientation"]["w"], 1.0);
        assert!(t["colors"].as_array().unwrap().is_empty());
        assert!(e["cubes"].as_array().unwrap().is_empty());
        assert!(v["deletions"].as_array().unwrap().is_empty());
    }
}
