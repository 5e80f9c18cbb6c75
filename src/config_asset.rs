//! The config as a RON asset (`assets/limbfuse.ron`), reloaded when the file changes (with
//! Bevy's `file_watcher` feature), errors reported by file, line and field.
//!
//! A file that fails to parse or validate is logged as an error and recorded in
//! [`TrackingStatus::config_error`](crate::status::TrackingStatus::config_error); the last good
//! config stays in force. A good one replaces [`LimbFuseActiveConfig`],
//! which restarts tracking (and its T-pose calibration) with the new parameters.

use bevy::asset::io::Reader;
use bevy::asset::{AssetLoadFailedEvent, AssetLoader, LoadContext};
use bevy::prelude::*;
use limbfuse::LimbFuseConfig;
use limbfuse_io::config::{ConfigFileError, parse_config};

use crate::status::TrackingStatus;
use crate::tracking::LimbFuseActiveConfig;

/// A [`LimbFuseConfig`] loaded from a RON file.
#[derive(Asset, TypePath, Debug, Clone, PartialEq)]
pub struct LimbFuseConfigAsset(pub LimbFuseConfig);

/// Why a config file could not be loaded: what `limbfuse_io::config` says, or an I/O error.
#[derive(Debug)]
pub enum ConfigLoadError {
    /// The file could not be read.
    Io(String, std::io::Error),
    /// The file is not valid UTF-8.
    NotText(String),
    /// It did not parse or validate; names the file, line and field.
    Invalid(ConfigFileError),
}

impl std::fmt::Display for ConfigLoadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ConfigLoadError::Io(file, err) => write!(f, "{file}: cannot read the file: {err}"),
            ConfigLoadError::NotText(file) => write!(f, "{file}: the file is not UTF-8 text"),
            ConfigLoadError::Invalid(err) => write!(f, "{err}"),
        }
    }
}

impl std::error::Error for ConfigLoadError {}

/// The asset's path and its text: what every RON loader of ours parses, with the path the
/// errors name.
pub(crate) async fn read_text(
    reader: &mut dyn Reader,
    load_context: &LoadContext<'_>,
) -> Result<(String, String), ConfigLoadError> {
    let origin = load_context.path().to_string();
    let mut bytes = Vec::new();
    reader
        .read_to_end(&mut bytes)
        .await
        .map_err(|e| ConfigLoadError::Io(origin.clone(), e))?;
    let text = String::from_utf8(bytes).map_err(|_| ConfigLoadError::NotText(origin.clone()))?;
    Ok((origin, text))
}

/// Loads [`LimbFuseConfigAsset`]s from `.ron` files (chosen over other RON loaders by asset type).
#[derive(Default, TypePath)]
pub struct LimbFuseConfigLoader;

impl AssetLoader for LimbFuseConfigLoader {
    type Asset = LimbFuseConfigAsset;
    type Settings = ();
    type Error = ConfigLoadError;

    async fn load(
        &self,
        reader: &mut dyn Reader,
        _settings: &(),
        load_context: &mut LoadContext<'_>,
    ) -> Result<Self::Asset, Self::Error> {
        let (origin, text) = read_text(reader, load_context).await?;
        parse_config(&text, &origin)
            .map(LimbFuseConfigAsset)
            .map_err(ConfigLoadError::Invalid)
    }

    fn extensions(&self) -> &[&str] {
        &["ron"]
    }
}

/// The config file the plugin follows, and its handle.
#[derive(Resource, Debug, Clone)]
pub struct ConfigFile {
    /// Path in the asset folder, e.g. `"limbfuse.ron"`.
    pub path: String,
    /// The loaded asset.
    pub handle: Handle<LimbFuseConfigAsset>,
}

/// Registers the loader and follows one config file. Needs Bevy's `AssetPlugin` added first; without
/// it the plugin logs a warning and the config stays the one given in code.
#[derive(Debug, Clone, Default)]
pub struct LimbFuseConfigAssetPlugin {
    /// The file to follow, relative to the asset folder; `None` registers the loader only.
    pub path: Option<String>,
}

impl Plugin for LimbFuseConfigAssetPlugin {
    fn build(&self, app: &mut App) {
        if !app.world().contains_resource::<AssetServer>() {
            if self.path.is_some() {
                warn!(
                    "limbfuse: no AssetPlugin before LimbFusePlugins, so the config file {:?} is not \
                     followed; add DefaultPlugins (or AssetPlugin) first",
                    self.path
                );
            }
            return;
        }
        app.init_asset::<LimbFuseConfigAsset>()
            .init_asset_loader::<LimbFuseConfigLoader>();
        if let Some(path) = self.path.clone() {
            let handle = app.world().resource::<AssetServer>().load(path.clone());
            app.insert_resource(ConfigFile { path, handle })
                .add_systems(First, follow_config_file);
        }
    }
}

/// Applies a newly loaded config; reports one that failed, keeping the old.
fn follow_config_file(
    file: Res<ConfigFile>,
    assets: Res<Assets<LimbFuseConfigAsset>>,
    mut events: MessageReader<AssetEvent<LimbFuseConfigAsset>>,
    mut failures: MessageReader<AssetLoadFailedEvent<LimbFuseConfigAsset>>,
    mut active: ResMut<LimbFuseActiveConfig>,
    mut status: ResMut<TrackingStatus>,
) {
    for failure in failures.read() {
        if failure.id == file.handle.id() {
            let message = failure.error.to_string();
            error!("limbfuse: config not applied, keeping the previous one: {message}");
            status.config_error = Some(message);
        }
    }
    for event in events.read() {
        let loaded = matches!(event, AssetEvent::Added { id } | AssetEvent::Modified { id } if *id == file.handle.id());
        if !loaded {
            continue;
        }
        if let Some(asset) = assets.get(&file.handle) {
            if active.0 != asset.0 {
                active.0 = asset.0.clone();
            }
            status.config_error = None;
            status.configs_applied += 1;
            info!("limbfuse: config {} applied", file.path);
        }
    }
}
