//! Line charts written as SVG or PNG, with no system library: for `limbfuse eval sweep --plot`
//! and for reports a user looks at.
//!
//! A [`Figure`] is a grid of [`Chart`]s; each chart has named [`Series`] of points. The same
//! drawing code renders to SVG text or to an RGB raster (encoded as PNG, text in an 8×8 bitmap
//! font), chosen by the file's extension in [`Figure::save`].

use std::fmt::Write as _;
use std::path::Path;

/// One line of points.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend name.
    pub name: String,
    /// `(x, y)` points, drawn in order.
    pub points: Vec<(f64, f64)>,
}

/// One panel: axes, labels and series.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// Title above the panel.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
}

/// Several charts in a grid, with a title.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// Title at the top.
    pub title: String,
    /// The panels, filled row by row.
    pub charts: Vec<Chart>,
    /// Panels per row.
    pub columns: usize,
}

/// A file that could not be written (the crate's [`FileError`](crate::FileError)).
pub type PlotError = crate::FileError;

const PANEL_W: f64 = 520.0;
const PANEL_H: f64 = 340.0;
const TITLE_H: f64 = 36.0;
const PALETTE: [(u8, u8, u8); 8] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
];

/// Where text hangs from its anchor point.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Anchor {
    Start,
    Middle,
    End,
}

/// What the chart code draws on: SVG text or a raster.
trait Canvas {
    fn line(&mut self, from: (f64, f64), to: (f64, f64), color: (u8, u8, u8), width: f64);
    fn text(&mut self, at: (f64, f64), text: &str, color: (u8, u8, u8), size: f64, anchor: Anchor);
}

impl Figure {
    fn size(&self) -> (f64, f64) {
        let columns = self.columns.max(1);
        let rows = self.charts.len().div_ceil(columns).max(1);
        (PANEL_W * columns as f64, TITLE_H + PANEL_H * rows as f64)
    }

    fn draw(&self, canvas: &mut dyn Canvas) {
        let (width, _) = self.size();
        canvas.text(
            (width / 2.0, 24.0),
            &self.title,
            (0, 0, 0),
            16.0,
            Anchor::Middle,
        );
        let columns = self.columns.max(1);
        for (i, chart) in self.charts.iter().enumerate() {
            let origin = (
                PANEL_W * (i % columns) as f64,
                TITLE_H + PANEL_H * (i / columns) as f64,
            );
            chart.draw(canvas, origin);
        }
    }

    /// The figure as an SVG document.
    pub fn to_svg(&self) -> String {
        let (w, h) = self.size();
        let mut svg = SvgCanvas(String::new());
        self.draw(&mut svg);
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n{}</svg>\n",
            svg.0
        )
    }

    /// The figure as RGB pixels, row by row, and its size.
    pub fn to_rgb(&self) -> (u32, u32, Vec<u8>) {
        let (w, h) = self.size();
        let mut raster = Raster::new(w as u32, h as u32);
        self.draw(&mut raster);
        (raster.width, raster.height, raster.pixels)
    }

    /// The figure as a PNG file's bytes.
    pub fn to_png(&self) -> Vec<u8> {
        let (width, height, pixels) = self.to_rgb();
        let mut bytes = Vec::new();
        let mut encoder = png::Encoder::new(&mut bytes, width, height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        // Encoding into memory fails only for sizes png rejects, which ours never are.
        if let Ok(mut writer) = encoder.write_header() {
            let _ = writer.write_image_data(&pixels);
        }
        bytes
    }

    /// Writes the figure as SVG or PNG, by the extension of `path`.
    ///
    /// # Errors
    ///
    /// An extension other than `.svg` or `.png`, or a file that cannot be written.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), PlotError> {
        let path = path.as_ref();
        let error = |message: String| PlotError {
            file: path.display().to_string(),
            message,
        };
        let bytes = match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
        {
            Some(e) if e == "svg" => self.to_svg().into_bytes(),
            Some(e) if e == "png" => self.to_png(),
            _ => {
                return Err(error(
                    "the plot's file name must end in .svg or .png".into(),
                ));
            }
        };
        std::fs::write(path, bytes).map_err(|e| error(format!("cannot write the file: {e}")))
    }
}

impl Chart {
    fn draw(&self, canvas: &mut dyn Canvas, (ox, oy): (f64, f64)) {
        let (left, right, top, bottom) = (
            ox + 64.0,
            ox + PANEL_W - 180.0,
            oy + 40.0,
            oy + PANEL_H - 50.0,
        );
        let points = self
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| p.0.is_finite() && p.1.is_finite());
        let (mut x_min, mut x_max, mut y_max) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
        for &(x, y) in points {
            x_min = x_min.min(x);
            x_max = x_max.max(x);
            y_max = y_max.max(y);
        }
        if !x_min.is_finite() {
            (x_min, x_max) = (0.0, 1.0);
        }
        if x_max <= x_min {
            x_max = x_min + 1.0;
        }
        let (y_step, y_top) = nice_axis(y_max.max(1e-9));
        let sx = |x: f64| left + (x - x_min) / (x_max - x_min) * (right - left);
        let sy = |y: f64| bottom - y / y_top * (bottom - top);
        let ink = (40, 40, 40);
        let grid = (225, 225, 225);

        canvas.text(
            ((left + right) / 2.0, oy + 22.0),
            &self.title,
            (0, 0, 0),
            13.0,
            Anchor::Middle,
        );
        let mut y = 0.0;
        while y <= y_top + 1e-12 {
            canvas.line((left, sy(y)), (right, sy(y)), grid, 1.0);
            canvas.text(
                (left - 6.0, sy(y) + 4.0),
                &format_tick(y, y_step),
                ink,
                10.0,
                Anchor::End,
            );
            y += y_step;
        }
        let (x_step, _) = nice_axis(x_max - x_min);
        let mut x = (x_min / x_step).ceil() * x_step;
        while x <= x_max + 1e-9 {
            canvas.line((sx(x), bottom), (sx(x), bottom + 4.0), ink, 1.0);
            canvas.text(
                (sx(x), bottom + 16.0),
                &format_tick(x, x_step),
                ink,
                10.0,
                Anchor::Middle,
            );
            x += x_step;
        }
        canvas.line((left, top), (left, bottom), ink, 1.0);
        canvas.line((left, bottom), (right, bottom), ink, 1.0);
        canvas.text(
            ((left + right) / 2.0, bottom + 34.0),
            &self.x_label,
            ink,
            11.0,
            Anchor::Middle,
        );
        canvas.text((left, top - 8.0), &self.y_label, ink, 11.0, Anchor::Start);

        for (i, series) in self.series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let visible: Vec<(f64, f64)> = series
                .points
                .iter()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .map(|&(x, y)| (sx(x), sy(y.min(y_top))))
                .collect();
            for pair in visible.windows(2) {
                canvas.line(pair[0], pair[1], color, 2.0);
            }
            for &p in &visible {
                canvas.line((p.0 - 2.0, p.1), (p.0 + 2.0, p.1), color, 3.0);
            }
            let ly = top + 8.0 + 18.0 * i as f64;
            canvas.line((right + 12.0, ly), (right + 32.0, ly), color, 3.0);
            canvas.text(
                (right + 38.0, ly + 4.0),
                &series.name,
                ink,
                10.0,
                Anchor::Start,
            );
        }
    }
}

/// A tick step of 1, 2 or 5 × 10ⁿ giving about five ticks, and the axis top it implies.
fn nice_axis(span: f64) -> (f64, f64) {
    let raw = span / 5.0;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * magnitude);
    (step, (span / step).ceil().max(1.0) * step)
}

fn format_tick(value: f64, step: f64) -> String {
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    format!("{value:.decimals$}")
}

struct SvgCanvas(String);

impl Canvas for SvgCanvas {
    fn line(
        &mut self,
        (x0, y0): (f64, f64),
        (x1, y1): (f64, f64),
        (r, g, b): (u8, u8, u8),
        width: f64,
    ) {
        let _ = writeln!(
            self.0,
            "<line x1=\"{x0:.1}\" y1=\"{y0:.1}\" x2=\"{x1:.1}\" y2=\"{y1:.1}\" stroke=\"rgb({r},{g},{b})\" stroke-width=\"{width}\" stroke-linecap=\"round\"/>"
        );
    }

    fn text(
        &mut self,
        (x, y): (f64, f64),
        text: &str,
        (r, g, b): (u8, u8, u8),
        size: f64,
        anchor: Anchor,
    ) {
        let anchor = match anchor {
            Anchor::Start => "start",
            Anchor::Middle => "middle",
            Anchor::End => "end",
        };
        let escaped = text
            .replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;");
        let _ = writeln!(
            self.0,
            "<text x=\"{x:.1}\" y=\"{y:.1}\" font-size=\"{size}\" text-anchor=\"{anchor}\" fill=\"rgb({r},{g},{b})\">{escaped}</text>"
        );
    }
}

struct Raster {
    width: u32,
    height: u32,
    pixels: Vec<u8>,
}

impl Raster {
    fn new(width: u32, height: u32) -> Raster {
        Raster {
            width,
            height,
            pixels: vec![255; (width * height * 3) as usize],
        }
    }

    fn put(&mut self, x: i64, y: i64, (r, g, b): (u8, u8, u8)) {
        if x < 0 || y < 0 || x >= i64::from(self.width) || y >= i64::from(self.height) {
            return;
        }
        let i = ((y as u32 * self.width + x as u32) * 3) as usize;
        self.pixels[i..i + 3].copy_from_slice(&[r, g, b]);
    }
}

impl Canvas for Raster {
    fn line(
        &mut self,
        (x0, y0): (f64, f64),
        (x1, y1): (f64, f64),
        color: (u8, u8, u8),
        width: f64,
    ) {
        let steps = (x1 - x0).abs().max((y1 - y0).abs()).ceil().max(1.0) as i64;
        let half = ((width - 1.0) / 2.0).round() as i64;
        for k in 0..=steps {
            let t = k as f64 / steps as f64;
            let (x, y) = (
                (x0 + (x1 - x0) * t).round() as i64,
                (y0 + (y1 - y0) * t).round() as i64,
            );
            for dx in -half..=half {
                for dy in -half..=half {
                    self.put(x + dx, y + dy, color);
                }
            }
        }
    }

    fn text(
        &mut self,
        (x, y): (f64, f64),
        text: &str,
        color: (u8, u8, u8),
        size: f64,
        anchor: Anchor,
    ) {
        use font8x8::UnicodeFonts;
        let scale: i64 = if size >= 14.0 { 2 } else { 1 };
        let advance = 8 * scale;
        let width = advance * text.chars().count() as i64;
        let start = match anchor {
            Anchor::Start => x as i64,
            Anchor::Middle => x as i64 - width / 2,
            Anchor::End => x as i64 - width,
        };
        let top = y as i64 - 7 * scale;
        for (i, c) in text.chars().enumerate() {
            let glyph = font8x8::BASIC_FONTS
                .get(c)
                .or_else(|| font8x8::LATIN_FONTS.get(c))
                .unwrap_or([0; 8]);
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..8 {
                    if bits & (1 << col) != 0 {
                        for sy in 0..scale {
                            for sx in 0..scale {
                                self.put(
                                    start + i as i64 * advance + col * scale + sx,
                                    top + row as i64 * scale + sy,
                                    color,
                                );
                            }
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn figure() -> Figure {
        Figure {
            title: "Error against distance".into(),
            charts: vec![Chart {
                title: "wrist".into(),
                x_label: "distance (m)".into(),
                y_label: "error (m)".into(),
                series: vec![
                    Series {
                        name: "a".into(),
                        points: vec![(1.0, 0.02), (2.0, 0.03), (4.0, 0.3)],
                    },
                    Series {
                        name: "b<&>".into(),
                        points: vec![(1.0, 0.01), (2.0, f64::NAN), (4.0, 0.02)],
                    },
                ],
            }],
            columns: 2,
        }
    }

    #[test]
    fn nice_axes_have_round_steps() {
        assert_eq!(nice_axis(0.3), (0.1, 0.30000000000000004));
        assert_eq!(nice_axis(7.0).0, 2.0);
        assert_eq!(nice_axis(0.042).0, 0.01);
    }

    #[test]
    fn svg_has_every_series_and_escapes_text() {
        let svg = figure().to_svg();
        assert!(svg.starts_with("<svg"));
        assert!(svg.contains(">a</text>") && svg.contains("b&lt;&amp;&gt;"));
        assert!(!svg.contains("NaN"));
    }

    #[test]
    fn png_decodes_to_the_drawn_size_with_ink_on_it() {
        let bytes = figure().to_png();
        let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut reader = decoder.read_info().unwrap();
        let mut buffer = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buffer).unwrap();
        assert_eq!((info.width, info.height), (1040, 376));
        // The first series' colour is on the canvas.
        assert!(buffer.chunks(3).any(|p| p == [31, 119, 180]));
    }

    #[test]
    fn save_checks_the_extension_and_the_path() {
        let err = figure().save("/tmp/plot.jpg").unwrap_err();
        assert!(err.to_string().contains(".svg or .png"));
        let err = figure().save("/no/such/dir/plot.svg").unwrap_err();
        assert!(
            err.to_string()
                .starts_with("/no/such/dir/plot.svg: cannot write")
        );
    }
}
