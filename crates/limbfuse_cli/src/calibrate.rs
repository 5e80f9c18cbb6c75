//! `limbfuse calibrate`: fit the paper's sensor models from a user's measurements [eq. 2, eq. 4].

use std::path::Path;

use limbfuse::depth::DepthCorrection;
use limbfuse::polynomial::Polynomial;
use limbfuse::temperature::fit_beta;
use limbfuse_io::table::read_columns;
use serde::Serialize;

#[derive(Serialize)]
struct DepthReport {
    coefficients: Vec<f64>,
    rms_residual_m: f64,
}

/// Fits the depth error `g(reference) = measured − reference` [eq. 2] and prints it with the
/// correction `f = −g` to paste into the config [eq. 3].
pub fn depth(input: &Path, degree: usize, json: bool) -> Result<String, String> {
    let columns = read_columns(input, &["reference_m", "measured_m"]).map_err(|e| e.to_string())?;
    let [reference, measured] = [&columns.values[0], &columns.values[1]];
    let errors: Vec<f64> = measured.iter().zip(reference).map(|(m, r)| m - r).collect();
    let fit = Polynomial::fit(reference, &errors, degree)
        .map_err(|e| format!("{}: {e}", input.display()))?;
    let coefficients = fit.polynomial.coefficients().to_vec();
    if json {
        return serde_json::to_string(&DepthReport {
            coefficients,
            rms_residual_m: fit.rms_residual,
        })
        .map_err(|e| e.to_string());
    }
    let correction = DepthCorrection::from_error_model(&fit.polynomial);
    let mut out = format!(
        "depth error model g(z) = measured - reference, fitted on {} rows of {} (eq. 2):\n",
        fit.samples,
        input.display()
    );
    for (k, a) in coefficients.iter().enumerate() {
        out += &format!("  a{k} = {a:+.6}\n");
    }
    out += &format!("rms residual: {:.4} m\n\n", fit.rms_residual);
    out += "correction z' = z + f(z), f = -g (eq. 3); paste into the config:\n";
    out += &format!(
        "    depth: (enabled: true, correction: {}),",
        ron_list(&correction.correction)
    );
    Ok(out)
}

#[derive(Serialize)]
struct TemperatureReport {
    beta: f64,
    t0_c: f64,
    rms_residual_m_s2: f64,
}

/// Fits β of eq. 4 from a temperature sweep at rest and prints it as config.
pub fn temperature(input: &Path, t0: f64, json: bool) -> Result<String, String> {
    if !t0.is_finite() {
        return Err(format!("--t0 must be a temperature in °C, got {t0}"));
    }
    let columns =
        read_columns(input, &["temperature_c", "acc_norm_m_s2"]).map_err(|e| e.to_string())?;
    let fit = fit_beta(&columns.values[0], &columns.values[1], t0)
        .map_err(|e| format!("{}: {e}", input.display()))?;
    if json {
        return serde_json::to_string(&TemperatureReport {
            beta: fit.beta,
            t0_c: fit.t0_c,
            rms_residual_m_s2: fit.rms_residual,
        })
        .map_err(|e| e.to_string());
    }
    let (t_min, t_max) = columns.values[0]
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &t| {
            (lo.min(t), hi.max(t))
        });
    let mut out = format!(
        "accelerometer gain |A| = |A|(T0) (1 + beta (T - T0)), fitted on {} rows of {} \
         ({t_min:.1} to {t_max:.1} °C, eq. 4):\n",
        fit.samples,
        input.display()
    );
    out += &format!("  beta    = {:.6} per °C\n", fit.beta);
    out += &format!("  T0      = {:.2} °C\n", fit.t0_c);
    out += &format!("  |A|(T0) = {:.4} m/s²\n", fit.norm_at_t0);
    out += &format!("rms residual: {:.4} m/s²\n\n", fit.rms_residual);
    out += "paste into the config:\n";
    out += &format!(
        "    temperature: (enabled: true, beta: {:.6}, t0_c: {:.1}),",
        fit.beta, fit.t0_c
    );
    if fit.beta < 0.0 {
        out += "\nwarning: beta is negative, which the config does not accept: check the sweep";
    }
    Ok(out)
}

fn ron_list(values: &[f64]) -> String {
    let items: Vec<String> = values.iter().map(|v| format!("{v:.6}")).collect();
    format!("[{}]", items.join(", "))
}
