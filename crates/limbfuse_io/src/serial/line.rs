//! Turning one text line from a serial IMU into an SI sample.
//!
//! Three dialects, recognised line by line:
//!
//! - **limbfuse firmware** (`assets/firmware/limbfuse_mpu6050.ino`): a header line
//!   `# limbfuse-mpu6050 v1 accel_range_g=2 gyro_range_dps=250 rate_hz=200` states the ranges, then
//!   `t_us,id,ax,ay,az,gx,gy,gz,temp` lines of raw counts: microseconds since boot, the sensor's
//!   index on the board, the six axes, and the raw temperature (`raw / 340 + 36.53` °C).
//! - **i2cdevlib** `MPU6050_raw`: `a/g:\t<ax>\t<ay>\t<az>\t<gx>\t<gy>\t<gz>` in raw counts.
//! - **plain CSV** (commas, tabs, spaces or semicolons, an optional `label:` first):
//!   `ax,ay,az,gx,gy,gz`, `…,temp`, or with a leading timestamp `t,ax,…,gz[,temp]` (see
//!   [`CsvLayout`]), in the units the stream is configured with ([`Units`]).
//!
//! Raw counts without a header are read at the MPU-6050's power-on ranges that i2cdevlib sets,
//! ±2 g and ±250 °/s. Anything else is garbage: counted by the caller and skipped.

use limbfuse::STANDARD_GRAVITY;
use limbfuse::glam::Vec3;
use serde::{Deserialize, Serialize};

/// Units of a stream's numbers (the firmware header overrides this with counts at its ranges).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Units {
    /// Raw 16-bit counts at these full-scale ranges.
    Counts {
        /// Accelerometer full scale, g (2, 4, 8 or 16).
        accel_range_g: f32,
        /// Gyroscope full scale, °/s (250, 500, 1000 or 2000).
        gyro_range_dps: f32,
    },
    /// Accelerometer in g, gyroscope in °/s (what many sketches print after scaling).
    GAndDegreesPerSecond,
    /// Accelerometer in m/s², gyroscope in rad/s.
    Si,
}

impl Default for Units {
    fn default() -> Self {
        Units::Counts {
            accel_range_g: 2.0,
            gyro_range_dps: 250.0,
        }
    }
}

impl Units {
    /// Multipliers from stream units to m/s² and rad/s.
    fn scales(self) -> (f32, f32) {
        match self {
            Units::Counts {
                accel_range_g,
                gyro_range_dps,
            } => (
                STANDARD_GRAVITY / accel_lsb_per_g(accel_range_g),
                1f32.to_radians() / gyro_lsb_per_dps(gyro_range_dps),
            ),
            Units::GAndDegreesPerSecond => (STANDARD_GRAVITY, 1f32.to_radians()),
            Units::Si => (1.0, 1.0),
        }
    }
}

/// Sensitivity at a full-scale range, LSB/g (datasheet table; other ranges by proportion).
pub fn accel_lsb_per_g(range_g: f32) -> f32 {
    match range_g as u32 {
        2 => 16384.0,
        4 => 8192.0,
        8 => 4096.0,
        16 => 2048.0,
        _ => 32768.0 / range_g,
    }
}

/// Sensitivity at a full-scale range, LSB/(°/s) (datasheet table: 131, 65.5, 32.8, 16.4).
pub fn gyro_lsb_per_dps(range_dps: f32) -> f32 {
    match range_dps as u32 {
        250 => 131.0,
        500 => 65.5,
        1000 => 32.8,
        2000 => 16.4,
        _ => 32768.0 / range_dps,
    }
}

/// What a plain CSV line with seven fields holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum CsvLayout {
    /// `ax,ay,az,gx,gy,gz,temp` (temperature in °C).
    #[default]
    SixAxesThenTemperature,
    /// `t,ax,ay,az,gx,gy,gz` (timestamp in seconds).
    TimestampThenSixAxes,
}

/// Reorders and flips axes: output axis `i` is input axis `|map[i]| − 1`, negated when `map[i] < 0`.
/// `[1, 2, 3]` is the identity; `[2, -1, 3]` turns the board 90° about z.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct AxisRemap(pub [i8; 3]);

impl Default for AxisRemap {
    fn default() -> Self {
        AxisRemap([1, 2, 3])
    }
}

impl AxisRemap {
    /// Whether the map is a signed permutation of the three axes.
    pub fn is_valid(&self) -> bool {
        let mut seen = [false; 3];
        for &m in &self.0 {
            let axis = m.unsigned_abs() as usize;
            if !(1..=3).contains(&axis) || seen[axis - 1] {
                return false;
            }
            seen[axis - 1] = true;
        }
        true
    }

    /// Applies the map.
    pub fn apply(&self, v: Vec3) -> Vec3 {
        let input = v.to_array();
        let pick = |m: i8| {
            let value = input[(m.unsigned_abs() as usize).clamp(1, 3) - 1];
            if m < 0 { -value } else { value }
        };
        Vec3::new(pick(self.0[0]), pick(self.0[1]), pick(self.0[2]))
    }
}

/// How to read one serial stream.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StreamConfig {
    /// Device id of the first (or only) IMU on the stream; the firmware's `id` field adds to it.
    pub device_id: u32,
    /// Units of headerless lines.
    pub units: Units,
    /// What seven-field CSV lines hold.
    pub csv_layout: CsvLayout,
    /// Axis remap from the board's axes to the sensor frame limbfuse assumes (x along the bone).
    pub remap: AxisRemap,
}

/// One sample read from a line, in SI units and the limbfuse sensor frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineSample {
    /// The device's own timestamp, seconds, where the line carries one.
    pub device_time_s: Option<f64>,
    /// The device id.
    pub device_id: u32,
    /// m/s².
    pub accel: Vec3,
    /// rad/s.
    pub gyro: Vec3,
    /// °C, where the line carries a temperature.
    pub temperature_c: Option<f32>,
}

/// What one line was.
#[derive(Debug, Clone, PartialEq)]
pub enum Line {
    /// A sample.
    Sample(LineSample),
    /// The firmware's header, now in force.
    Header,
    /// A comment or an empty line.
    Ignored,
    /// Not a line of any known dialect: why.
    Garbage(String),
}

/// Parses the lines of one stream, remembering the firmware header.
///
/// ```
/// use limbfuse_io::serial::line::{Line, LineParser, StreamConfig};
///
/// let mut parser = LineParser::new(StreamConfig::default());
/// assert_eq!(parser.parse("# limbfuse-mpu6050 v1 accel_range_g=4 gyro_range_dps=500 rate_hz=200"), Line::Header);
/// let Line::Sample(s) = parser.parse("1000000,0,0,0,8192,0,0,655,-2857") else { panic!() };
/// assert!((s.accel.z - 9.80665).abs() < 1e-4); // 8192 counts = 1 g at ±4 g
/// assert!((s.gyro.z - 10f32.to_radians()).abs() < 1e-5); // 655 counts = 10 °/s at ±500 °/s
/// assert!((s.temperature_c.unwrap() - 28.127).abs() < 1e-3); // −2857/340 + 36.53
/// assert_eq!(s.device_time_s, Some(1.0));
/// assert!(matches!(parser.parse("a/g:\t12\tgarbage"), Line::Garbage(_)));
/// ```
#[derive(Debug, Clone)]
pub struct LineParser {
    config: StreamConfig,
    firmware: Option<(f32, f32)>,
    last_micros: Option<u64>,
    wraps: u64,
}

impl LineParser {
    /// A parser for one stream.
    pub fn new(config: StreamConfig) -> LineParser {
        LineParser {
            config,
            firmware: None,
            last_micros: None,
            wraps: 0,
        }
    }

    /// Parses one line (without its line ending).
    pub fn parse(&mut self, line: &str) -> Line {
        let line = line.trim_matches(|c: char| c.is_whitespace() || c == '\0');
        if line.is_empty() {
            return Line::Ignored;
        }
        if let Some(rest) = line.strip_prefix('#') {
            let rest = rest.trim();
            if let Some(fields) = rest.strip_prefix("limbfuse-mpu6050") {
                return self.header(fields);
            }
            return Line::Ignored;
        }
        if let Some(rest) = line.strip_prefix("a/g:") {
            return match numbers(rest) {
                Ok(v) if v.len() == 6 => self.sample(None, 0, &v, None, Units::default()),
                Ok(v) => Line::Garbage(format!(
                    "i2cdevlib line with {} numbers, expected 6",
                    v.len()
                )),
                Err(e) => Line::Garbage(e),
            };
        }
        // An optional `label:` before the numbers.
        let body = match line.split_once(':') {
            Some((label, rest))
                if label
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == ' ') =>
            {
                rest
            }
            _ => line,
        };
        let values = match numbers(body) {
            Ok(v) => v,
            Err(e) => return Line::Garbage(e),
        };
        if let Some((accel_range, gyro_range)) = self.firmware {
            if values.len() != 9 {
                return Line::Garbage(format!(
                    "firmware line with {} fields, expected 9",
                    values.len()
                ));
            }
            let Some(micros) = as_count(values[0]) else {
                return Line::Garbage("the timestamp is not a whole number of microseconds".into());
            };
            let Some(id) = as_count(values[1]).filter(|&id| id < 16) else {
                return Line::Garbage("the sensor id is not a small whole number".into());
            };
            let temperature = (values[8] / 340.0 + 36.53) as f32;
            let units = Units::Counts {
                accel_range_g: accel_range,
                gyro_range_dps: gyro_range,
            };
            let time = self.unwrap_micros(micros);
            return self.sample(
                Some(time),
                id as u32,
                &values[2..8],
                Some(temperature),
                units,
            );
        }
        let units = self.config.units;
        match (values.len(), self.config.csv_layout) {
            (6, _) => self.sample(None, 0, &values, None, units),
            (7, CsvLayout::SixAxesThenTemperature) => {
                self.sample(None, 0, &values[..6], Some(values[6] as f32), units)
            }
            (7, CsvLayout::TimestampThenSixAxes) => {
                self.sample(Some(values[0]), 0, &values[1..], None, units)
            }
            (8, _) => self.sample(
                Some(values[0]),
                0,
                &values[1..7],
                Some(values[7] as f32),
                units,
            ),
            (n, _) => Line::Garbage(format!("{n} numbers, expected 6, 7 or 8")),
        }
    }

    fn header(&mut self, fields: &str) -> Line {
        let (mut accel, mut gyro) = (2.0, 250.0);
        for field in fields.split_whitespace() {
            if let Some((key, value)) = field.split_once('=') {
                let parsed = value
                    .parse::<f32>()
                    .ok()
                    .filter(|v| *v > 0.0 && v.is_finite());
                match (key, parsed) {
                    ("accel_range_g", Some(v)) => accel = v,
                    ("gyro_range_dps", Some(v)) => gyro = v,
                    ("accel_range_g" | "gyro_range_dps", None) => {
                        return Line::Garbage(format!("bad header field {field:?}"));
                    }
                    _ => {}
                }
            }
        }
        self.firmware = Some((accel, gyro));
        self.last_micros = None;
        Line::Header
    }

    /// Microseconds since boot, unwrapped across the Arduino's 32-bit `micros()` overflow.
    fn unwrap_micros(&mut self, micros: u64) -> f64 {
        const WRAP: u64 = 1 << 32;
        if let Some(last) = self.last_micros
            && micros + WRAP / 2 < last
        {
            self.wraps = self.wraps.saturating_add(1);
        }
        self.last_micros = Some(micros);
        micros.saturating_add(self.wraps.saturating_mul(WRAP)) as f64 * 1e-6
    }

    fn sample(
        &self,
        time: Option<f64>,
        id: u32,
        axes: &[f64],
        temperature: Option<f32>,
        units: Units,
    ) -> Line {
        let (a_scale, g_scale) = units.scales();
        let v = |i: usize| axes[i] as f32;
        let accel = self
            .config
            .remap
            .apply(Vec3::new(v(0), v(1), v(2)) * a_scale);
        let gyro = self
            .config
            .remap
            .apply(Vec3::new(v(3), v(4), v(5)) * g_scale);
        if !accel.is_finite() || !gyro.is_finite() || time.is_some_and(|t| !t.is_finite()) {
            return Line::Garbage("a value is out of range".into());
        }
        Line::Sample(LineSample {
            device_time_s: time,
            device_id: self.config.device_id + id,
            accel,
            gyro,
            temperature_c: temperature.filter(|t| t.is_finite()),
        })
    }
}

fn as_count(v: f64) -> Option<u64> {
    (v >= 0.0 && v.fract() == 0.0 && v < 1e15).then_some(v as u64)
}

/// The numbers of a line split on commas, semicolons, tabs or spaces; finite ones only.
fn numbers(text: &str) -> Result<Vec<f64>, String> {
    text.split(|c: char| c == ',' || c == ';' || c.is_whitespace())
        .filter(|f| !f.is_empty())
        .map(|f| {
            f.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("{f:?} is not a finite number"))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(line: Line) -> LineSample {
        match line {
            Line::Sample(s) => s,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn i2cdevlib_lines_use_the_power_on_ranges() {
        let mut p = LineParser::new(StreamConfig::default());
        let s = sample(p.parse("a/g:\t0\t0\t16384\t131\t0\t-262"));
        assert!((s.accel.z - STANDARD_GRAVITY).abs() < 1e-5);
        assert!((s.gyro.x - 1f32.to_radians()).abs() < 1e-6);
        assert!((s.gyro.z + 2f32.to_radians()).abs() < 1e-6);
        assert_eq!((s.device_time_s, s.temperature_c), (None, None));
    }

    #[test]
    fn csv_dialects() {
        let mut p = LineParser::new(StreamConfig {
            units: Units::GAndDegreesPerSecond,
            ..StreamConfig::default()
        });
        let s = sample(p.parse("0.0, 0.0, 1.0, 90, 0, 0"));
        assert!(
            (s.accel.z - STANDARD_GRAVITY).abs() < 1e-5
                && (s.gyro.x - std::f32::consts::FRAC_PI_2).abs() < 1e-6
        );
        let s = sample(p.parse("imu: 0;0;1;0;0;0;31.5"));
        assert_eq!(s.temperature_c, Some(31.5));
        let s = sample(p.parse("12.5\t0 0 1 0 0 0 30.0"));
        assert_eq!((s.device_time_s, s.temperature_c), (Some(12.5), Some(30.0)));
        let mut t = LineParser::new(StreamConfig {
            csv_layout: CsvLayout::TimestampThenSixAxes,
            units: Units::Si,
            ..StreamConfig::default()
        });
        let s = sample(t.parse("3.25,0,0,9.8,0.1,0,0"));
        assert_eq!(s.device_time_s, Some(3.25));
        assert!((s.gyro.x - 0.1).abs() < 1e-7);
    }

    #[test]
    fn garbage_is_garbage() {
        let mut p = LineParser::new(StreamConfig::default());
        for line in [
            "hello world",
            "1,2,3",
            "1,2,3,4,5,nan",
            "1,2,3,4,5,inf",
            "a/g:\t1\t2",
            "1,2,x,4,5,6",
            "\u{fffd}\u{fffd},1",
        ] {
            assert!(matches!(p.parse(line), Line::Garbage(_)), "{line:?}");
        }
        assert_eq!(p.parse("  "), Line::Ignored);
        assert_eq!(p.parse("# a comment"), Line::Ignored);
        // Counts past the 16-bit range still scale (a sketch printing floats); 1e40 does not fit.
        assert!(matches!(p.parse("1e40,0,0,0,0,0"), Line::Garbage(_)));
    }

    #[test]
    fn firmware_lines_carry_time_id_and_temperature() {
        let mut p = LineParser::new(StreamConfig {
            device_id: 2,
            ..StreamConfig::default()
        });
        assert_eq!(
            p.parse("# limbfuse-mpu6050 v1 accel_range_g=2 gyro_range_dps=250 rate_hz=200"),
            Line::Header
        );
        let s = sample(p.parse("4294967000,1,16384,0,0,0,0,131,0"));
        assert_eq!(s.device_id, 3);
        assert!((s.temperature_c.unwrap() - 36.53).abs() < 1e-4);
        assert!((s.gyro.z - 1f32.to_radians()).abs() < 1e-6);
        // micros() wraps after 71.6 minutes: time keeps increasing.
        let after = sample(p.parse("500,1,16384,0,0,0,0,131,0"));
        assert!(after.device_time_s.unwrap() > s.device_time_s.unwrap());
        assert!(
            matches!(p.parse("1,2,3"), Line::Garbage(_)),
            "after the header only firmware lines"
        );
        assert!(matches!(
            p.parse("# limbfuse-mpu6050 v1 accel_range_g=zero"),
            Line::Garbage(_)
        ));
    }

    #[test]
    fn remap_turns_the_board() {
        let remap = AxisRemap([2, -1, 3]);
        assert!(remap.is_valid());
        assert_eq!(
            remap.apply(Vec3::new(1.0, 2.0, 3.0)),
            Vec3::new(2.0, -1.0, 3.0)
        );
        assert!(
            !AxisRemap([1, 1, 3]).is_valid()
                && !AxisRemap([0, 2, 3]).is_valid()
                && !AxisRemap([4, 2, 3]).is_valid()
        );
        let mut p = LineParser::new(StreamConfig {
            remap,
            ..StreamConfig::default()
        });
        let s = sample(p.parse("a/g: 16384 0 0 0 0 0"));
        assert!((s.accel.y + STANDARD_GRAVITY).abs() < 1e-5);
    }

    #[test]
    fn sensitivities_are_the_datasheets() {
        assert_eq!(accel_lsb_per_g(2.0), 16384.0);
        assert_eq!(accel_lsb_per_g(16.0), 2048.0);
        assert_eq!(gyro_lsb_per_dps(250.0), 131.0);
        assert_eq!(gyro_lsb_per_dps(2000.0), 16.4);
    }
}
