//! A rig's bone names written down, for rigs no naming scheme matches: a RON file, loaded as an
//! asset.
//!
//! ```ron
//! // assets/models/robot.bones.ron: our bone name (VRM's) to the rig's node name.
//! (
//!     bones: {
//!         "Hips": "Bip01_Pelvis",
//!         "LeftUpperArm": "Bip01_L_UpperArm",
//!         "LeftLowerArm": "Bip01_L_Forearm",
//!         "RightUpperArm": "Bip01_R_UpperArm",
//!         "RightLowerArm": "Bip01_R_Forearm",
//!     },
//! )
//! ```

use std::collections::BTreeMap;

use bevy::asset::io::Reader;
use bevy::asset::{AssetLoader, LoadContext};
use bevy::prelude::*;
use limbfuse::whole_body::Bone;
use serde::Deserialize;

use crate::config_asset::{ConfigLoadError, read_text};

/// Which rig node drives which bone: our bones by their VRM names ([`Bone::name`]).
#[derive(Asset, TypePath, Debug, Clone, PartialEq, Default)]
pub struct AvatarBoneMap {
    nodes: BTreeMap<Bone, String>,
}

/// Why a bone map could not be read.
#[derive(Debug, Clone, PartialEq)]
pub struct BoneMapError {
    /// The file (or the origin given for a string).
    pub file: String,
    /// What was wrong, with the line and column where the parser knows them.
    pub message: String,
}

impl std::fmt::Display for BoneMapError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.file, self.message)
    }
}

impl std::error::Error for BoneMapError {}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BoneMapFile {
    bones: BTreeMap<String, String>,
}

impl AvatarBoneMap {
    /// A map from pairs of our bone and the rig's node name.
    pub fn new(pairs: impl IntoIterator<Item = (Bone, String)>) -> AvatarBoneMap {
        AvatarBoneMap {
            nodes: pairs.into_iter().collect(),
        }
    }

    /// Reads a map from RON text; `origin` (a file name) is what errors name.
    ///
    /// ```
    /// use bevy_limbfuse::avatar::AvatarBoneMap;
    /// use limbfuse::whole_body::Bone;
    ///
    /// let map = AvatarBoneMap::from_ron(r#"(bones: { "Hips": "pelvis", "LeftUpperArm": "arm.L" })"#, "robot.bones.ron")?;
    /// assert_eq!(map.node_name(Bone::LeftUpperArm), Some("arm.L"));
    /// let typo = AvatarBoneMap::from_ron(r#"(bones: { "LeftUperArm": "arm.L" })"#, "robot.bones.ron");
    /// assert!(typo.unwrap_err().to_string().contains("LeftUperArm"));
    /// # Ok::<(), bevy_limbfuse::avatar::BoneMapError>(())
    /// ```
    ///
    /// # Errors
    ///
    /// The text is not RON of that shape (the message has the line and column), or it names a bone
    /// we do not know.
    pub fn from_ron(text: &str, origin: &str) -> Result<AvatarBoneMap, BoneMapError> {
        let error = |message: String| BoneMapError {
            file: origin.to_string(),
            message,
        };
        let file: BoneMapFile = ron::from_str(text).map_err(|e| {
            error(format!(
                "line {}, column {}: {}",
                e.span.start.line, e.span.start.col, e.code
            ))
        })?;
        let mut nodes = BTreeMap::new();
        for (name, node) in file.bones {
            let bone = Bone::ALL
                .into_iter()
                .find(|b| b.name() == name)
                .ok_or_else(|| {
                    let known: Vec<&str> = Bone::ALL.iter().map(|b| b.name()).collect();
                    error(format!(
                        "field `bones`: unknown bone {name:?}; the bones are {}",
                        known.join(", ")
                    ))
                })?;
            nodes.insert(bone, node);
        }
        Ok(AvatarBoneMap { nodes })
    }

    /// The rig's node name for `bone`.
    pub fn node_name(&self, bone: Bone) -> Option<&str> {
        self.nodes.get(&bone).map(String::as_str)
    }
}

/// Loads [`AvatarBoneMap`]s from `.bones.ron` files.
#[derive(Default, TypePath)]
pub struct AvatarBoneMapLoader;

impl AssetLoader for AvatarBoneMapLoader {
    type Asset = AvatarBoneMap;
    type Settings = ();
    type Error = BoneMapError;

    async fn load(
        &self,
        reader: &mut dyn Reader,
        _settings: &(),
        load_context: &mut LoadContext<'_>,
    ) -> Result<Self::Asset, Self::Error> {
        let (origin, text) =
            read_text(reader, load_context)
                .await
                .map_err(|e: ConfigLoadError| BoneMapError {
                    file: load_context.path().to_string(),
                    message: e.to_string(),
                })?;
        AvatarBoneMap::from_ron(&text, &origin)
    }

    fn extensions(&self) -> &[&str] {
        &["bones.ron"]
    }
}
