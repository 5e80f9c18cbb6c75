//! The paper's published figures, and how a simulated run ([`limbfuse_sim::eval`]) compares.

use limbfuse::fusion::FusionMethod;
use limbfuse_sim::eval::{ArmResult, JointError, MethodResult};

/// One method's row of the paper's Table 1, measured on its own hardware and subjects.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PublishedRow {
    /// The method.
    pub method: FusionMethod,
    /// Elbow error: the mean over frames and the standard deviation of the sequence means, m.
    pub elbow: JointError,
    /// Wrist error, as the elbow's.
    pub wrist: JointError,
}

/// The paper's Table 1 [§4.3]: Kalkbrenner's method (the baseline) first, then the paper's own.
pub const TABLE_1: [PublishedRow; 2] = [
    PublishedRow {
        method: FusionMethod::Kalkbrenner,
        elbow: JointError {
            mean_m: 0.029,
            std_m: 0.006,
        },
        wrist: JointError {
            mean_m: 0.036,
            std_m: 0.010,
        },
    },
    PublishedRow {
        method: FusionMethod::Compensated,
        elbow: JointError {
            mean_m: 0.026,
            std_m: 0.005,
        },
        wrist: JointError {
            mean_m: 0.032,
            std_m: 0.009,
        },
    },
];

/// Whether the limbfuse method's mean error is below both of the paper's methods', elbow and
/// wrist, in `results` (one run of every method); `false` where any of the three has no figures.
pub fn limbfuse_below_both(results: &[MethodResult]) -> bool {
    let total = |m| -> Option<ArmResult> { results.iter().find(|r| r.method == m)?.total };
    match (
        total(FusionMethod::Limbfuse),
        total(FusionMethod::Kalkbrenner),
        total(FusionMethod::Compensated),
    ) {
        (Some(l), Some(k), Some(c)) => {
            l.elbow.mean_m < k.elbow.mean_m.min(c.elbow.mean_m)
                && l.wrist.mean_m < k.wrist.mean_m.min(c.wrist.mean_m)
        }
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(method: FusionMethod, elbow: f64, wrist: f64) -> MethodResult {
        let error = |mean_m| JointError { mean_m, std_m: 0.0 };
        let arm = ArmResult {
            elbow: error(elbow),
            wrist: error(wrist),
            arm_frames: 10,
        };
        MethodResult {
            method,
            total: Some(arm),
            arms: [Some(arm), Some(arm)],
            frames: 5,
        }
    }

    #[test]
    fn limbfuse_must_be_below_both_at_both_joints() {
        let mut results = vec![
            result(FusionMethod::Kalkbrenner, 0.03, 0.04),
            result(FusionMethod::Compensated, 0.025, 0.035),
            result(FusionMethod::Limbfuse, 0.02, 0.03),
        ];
        assert!(limbfuse_below_both(&results));
        results[2] = result(FusionMethod::Limbfuse, 0.02, 0.036);
        assert!(!limbfuse_below_both(&results)); // the wrist is above compensated's
        results[2].total = None;
        assert!(!limbfuse_below_both(&results));
        assert!(!limbfuse_below_both(&results[..2]));
    }

    #[test]
    fn the_table_is_the_papers() {
        assert_eq!(TABLE_1[0].method, FusionMethod::Kalkbrenner);
        assert_eq!(TABLE_1[0].method.name(), "kalkbrenner");
        assert_eq!(TABLE_1[1].method.name(), "compensated");
        assert!(TABLE_1[1].elbow.mean_m < TABLE_1[0].elbow.mean_m);
    }
}
