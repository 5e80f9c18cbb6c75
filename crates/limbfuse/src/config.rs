//! Every parameter of the method in one serde struct, with the paper's defaults.
//!
//! The struct is plain data; `limbfuse_io::config` reads it from RON (`assets/limbfuse.ron`) and
//! reports a bad file by line and field. Unknown fields are errors, and a field left out takes its
//! default, so a config file need only name what it changes:
//!
//! ```ron
//! (
//!     facing: (max_angle_deg: 45.0),
//!     temperature: (beta: 0.0004),
//! )
//! ```

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::depth::DepthCorrection;
use crate::facing::FacingConfig;
use crate::fusion::FusionConfig;
use crate::gyro_bias::GyroBiasConfig;
use crate::joint_filter::JointFilterConfig;
use crate::madgwick::MadgwickConfig;
use crate::temperature::TemperatureCompensation;
use crate::vqf::VqfConfig;

/// The parameters of every stage.
///
/// ```
/// use limbfuse::LimbFuseConfig;
///
/// let config = LimbFuseConfig::default();
/// assert_eq!(config.facing.max_angle_deg, 50.0); // the paper's limit
/// assert!(config.validate().is_ok());
/// ```
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LimbFuseConfig {
    /// Kinect depth correction [eq. 3].
    pub depth: DepthCorrection,
    /// Joint position filter [§4.1].
    pub joint_filter: JointFilterConfig,
    /// Facing angle reliability gate [§4.1].
    pub facing: FacingConfig,
    /// Accelerometer temperature compensation [eq. 4].
    pub temperature: TemperatureCompensation,
    /// Gyroscope bias removal [§3].
    pub gyro_bias: GyroBiasConfig,
    /// Madgwick orientation filter [§4.2].
    pub madgwick: MadgwickConfig,
    /// VQF orientation filter (ours; the limbfuse method's).
    pub vqf: VqfConfig,
    /// Calibration and limb fusion [§4.3].
    pub fusion: FusionConfig,
}

impl LimbFuseConfig {
    /// Checks every value against its range.
    ///
    /// # Errors
    ///
    /// The first value out of range, named by its path (`"facing.max_angle_deg"`). A joint
    /// filter's parameters are named without the filter's variant: `"joint_filter.smoothing"`.
    ///
    /// ```
    /// use limbfuse::LimbFuseConfig;
    ///
    /// let mut config = LimbFuseConfig::default();
    /// config.temperature.beta = -0.001;
    /// let err = config.validate().unwrap_err();
    /// assert_eq!(err.field, "temperature.beta");
    /// ```
    pub fn validate(&self) -> Result<(), ConfigError> {
        let section = |name: &str, found: Option<(&'static str, &'static str)>| match found {
            Some((field, reason)) => Err(ConfigError {
                field: format!("{name}.{field}"),
                reason,
            }),
            None => Ok(()),
        };
        section("depth", self.depth.invalid_parameter())?;
        section("joint_filter", self.joint_filter.invalid_parameter())?;
        section("facing", self.facing.invalid_parameter())?;
        section("temperature", self.temperature.invalid_parameter())?;
        section("gyro_bias", self.gyro_bias.invalid_parameter())?;
        section("madgwick", self.madgwick.invalid_parameter())?;
        section("vqf", self.vqf.invalid_parameter())?;
        section("fusion", self.fusion.invalid_parameter())?;
        Ok(())
    }
}

/// A configuration value out of its range.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigError {
    /// Path of the field, sections joined by dots: `"facing.max_angle_deg"`.
    pub field: String,
    /// What the value must be.
    pub reason: &'static str,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "`{}` {}", self.field, self.reason)
    }
}

impl std::error::Error for ConfigError {}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::joint_filter::HoltConfig;

    #[test]
    fn defaults_are_the_papers_and_valid() {
        let c = LimbFuseConfig::default();
        assert!(c.validate().is_ok());
        assert_eq!(c.depth.correction, vec![0.25, -0.27, 0.11, -0.02]);
        assert_eq!(
            (
                c.facing.max_angle_deg,
                c.facing.max_std_dev_deg,
                c.facing.window
            ),
            (50.0, 1.5, 5)
        );
        assert_eq!((c.temperature.beta, c.temperature.t0_c), (0.0011, 25.0));
        assert_eq!(c.madgwick.gain, 0.033);
    }

    #[test]
    fn each_out_of_range_value_is_named() {
        type Change = Box<dyn Fn(&mut LimbFuseConfig)>;
        let cases: Vec<(Change, &str)> = vec![
            (Box::new(|c| c.temperature.beta = -1e-4), "temperature.beta"),
            (
                Box::new(|c| c.facing.max_angle_deg = 0.0),
                "facing.max_angle_deg",
            ),
            (
                Box::new(|c| c.facing.max_std_dev_deg = -1.0),
                "facing.max_std_dev_deg",
            ),
            (Box::new(|c| c.facing.window = 1), "facing.window"),
            (Box::new(|c| c.madgwick.gain = 0.0), "madgwick.gain"),
            (Box::new(|c| c.vqf.tau_acc_s = -1.0), "vqf.tau_acc_s"),
            (Box::new(|c| c.depth.correction.clear()), "depth.correction"),
            (
                Box::new(|c| c.gyro_bias.min_rest_s = f64::NAN),
                "gyro_bias.min_rest_s",
            ),
            (
                Box::new(|c| {
                    c.joint_filter = JointFilterConfig::Holt(HoltConfig {
                        smoothing: 1.5,
                        ..HoltConfig::sdk_default()
                    })
                }),
                "joint_filter.smoothing",
            ),
        ];
        for (change, field) in cases {
            let mut c = LimbFuseConfig::default();
            change(&mut c);
            let err = c.validate().unwrap_err();
            assert_eq!(err.field, field);
            assert!(err.to_string().contains(field));
        }
    }
}
