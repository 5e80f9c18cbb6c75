//! The two networks, as ONNX files run by tract (pure Rust, one thread, nothing fetched).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use tract_onnx::prelude::*;

use crate::PoseError;

/// Which landmark network to run: MediaPipe's "full" (model complexity 1) or the faster "lite"
/// (complexity 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum LandmarkModel {
    /// `pose_landmark_full`: the one MediaPipe's Python uses by default.
    #[default]
    Full,
    /// `pose_landmark_lite`: about a fifth faster, a little less accurate.
    Lite,
}

impl LandmarkModel {
    /// The model's file name in a model folder.
    pub fn file_name(self) -> &'static str {
        match self {
            LandmarkModel::Full => "pose_landmark_full.f16.onnx",
            LandmarkModel::Lite => "pose_landmark_lite.f16.onnx",
        }
    }

    /// `"full"` or `"lite"`.
    pub fn name(self) -> &'static str {
        match self {
            LandmarkModel::Full => "full",
            LandmarkModel::Lite => "lite",
        }
    }
}

/// The detector's file name in a model folder.
pub const DETECTOR_FILE: &str = "pose_detection.f16.onnx";

/// The folder holding the shipped models: `$LIMBFUSE_POSE_MODELS` where it is set, else the
/// repository's `assets/pose`, where this crate was built from.
pub fn default_model_dir() -> PathBuf {
    match std::env::var_os("LIMBFUSE_POSE_MODELS") {
        Some(dir) => PathBuf::from(dir),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/pose"),
    }
}

/// One network, loaded, optimised for its fixed input shape and ready to run.
#[derive(Debug, Clone)]
pub struct Network {
    name: &'static str,
    input_shape: [usize; 4],
    plan: Arc<TypedRunnableModel>,
}

impl Network {
    /// Loads an ONNX file whose single input is `input_shape` (NHWC, f32).
    pub fn load(
        path: &Path,
        name: &'static str,
        input_shape: [usize; 4],
    ) -> Result<Network, PoseError> {
        let model_error = |source: TractError| PoseError::Model {
            path: path.to_path_buf(),
            source: source.into(),
        };
        if !path.is_file() {
            return Err(PoseError::Model {
                path: path.to_path_buf(),
                source: "no such file (set LIMBFUSE_POSE_MODELS to the folder holding the models)"
                    .into(),
            });
        }
        let plan = tract_onnx::onnx()
            .model_for_path(path)
            .and_then(|model| model.with_input_fact(0, f32::fact(input_shape).into()))
            .and_then(|model| model.into_optimized())
            .and_then(|model| model.into_runnable())
            .map_err(model_error)?;
        Ok(Network {
            name,
            input_shape,
            plan,
        })
    }

    /// The input shape, `[1, height, width, 3]`.
    pub fn input_shape(&self) -> [usize; 4] {
        self.input_shape
    }

    /// Runs the network on one input tensor (NHWC, row-major).
    pub fn run(&self, input: Vec<f32>) -> Result<Outputs, PoseError> {
        let inference_error =
            |source: Box<dyn std::error::Error + Send + Sync>| PoseError::Inference {
                model: self.name,
                source,
            };
        let tensor = tract_ndarray::Array4::from_shape_vec(self.input_shape, input)
            .map_err(|e| inference_error(e.into()))?;
        let values = self
            .plan
            .run(tvec!(Tensor::from(tensor).into()))
            .map_err(|e| inference_error(e.into()))?;
        Ok(Outputs {
            model: self.name,
            values,
        })
    }
}

/// A network's outputs, read in place (no copy of the larger ones a caller does not use).
#[derive(Debug)]
pub struct Outputs {
    model: &'static str,
    values: TVec<TValue>,
}

impl Outputs {
    /// How many outputs the network gave.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// Whether it gave none.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Output `index`, flattened (row-major), where it is an `f32` tensor.
    pub fn get(&self, index: usize) -> Option<&[f32]> {
        self.values
            .get(index)?
            .to_plain_array_view::<f32>()
            .ok()?
            .to_slice()
    }

    /// The first `N` outputs, each checked to hold `lengths[i]` values; an error naming the model
    /// and what was expected otherwise.
    pub fn slices<const N: usize>(&self, lengths: [usize; N]) -> Result<[&[f32]; N], PoseError> {
        let mut slices = [&[][..]; N];
        for (index, (slice, &length)) in slices.iter_mut().zip(&lengths).enumerate() {
            *slice = self
                .get(index)
                .filter(|values| values.len() == length)
                .ok_or_else(|| PoseError::Inference {
                    model: self.model,
                    source: format!(
                        "output {index}: {length} values expected, got {:?}",
                        self.get(index).map(<[f32]>::len)
                    )
                    .into(),
                })?;
        }
        Ok(slices)
    }
}
