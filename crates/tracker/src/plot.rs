//! Minimal line plots as PNG (success curves, convergence curves, the soak run): axes, ticks, axis
//! titles and a legend, written with a 3×5 pixel font (digits, capitals and a little punctuation;
//! lower case is drawn as capitals), one polyline per series.

/// One polyline.
#[derive(Debug, Clone)]
pub struct Series {
    /// (x, y) points in data units.
    pub points: Vec<(f64, f64)>,
    /// RGB colour.
    pub color: [u8; 3],
    /// Its legend entry; empty for none.
    pub name: String,
}

/// A plot.
#[derive(Debug, Clone, Default)]
pub struct LinePlot {
    /// Shown x range.
    pub x_range: (f64, f64),
    /// Shown y range.
    pub y_range: (f64, f64),
    /// Labelled x ticks.
    pub x_ticks: Vec<f64>,
    /// Labelled y ticks.
    pub y_ticks: Vec<f64>,
    /// The curves.
    pub series: Vec<Series>,
    /// The x axis' title, under its ticks.
    pub x_label: String,
    /// The y axis' title, above the axis.
    pub y_label: String,
}

/// The 3×5 glyph of `ch` (rows top to bottom, bit 2 the left column); `None` for a blank.
fn glyph(ch: char) -> Option<[u8; 5]> {
    Some(match ch.to_ascii_uppercase() {
        '0' => [0b111, 0b101, 0b101, 0b101, 0b111],
        '1' => [0b010, 0b110, 0b010, 0b010, 0b111],
        '2' => [0b111, 0b001, 0b111, 0b100, 0b111],
        '3' => [0b111, 0b001, 0b111, 0b001, 0b111],
        '4' => [0b101, 0b101, 0b111, 0b001, 0b001],
        '5' => [0b111, 0b100, 0b111, 0b001, 0b111],
        '6' => [0b111, 0b100, 0b111, 0b101, 0b111],
        '7' => [0b111, 0b001, 0b010, 0b010, 0b010],
        '8' => [0b111, 0b101, 0b111, 0b101, 0b111],
        '9' => [0b111, 0b101, 0b111, 0b001, 0b111],
        'A' => [0b010, 0b101, 0b111, 0b101, 0b101],
        'B' => [0b110, 0b101, 0b110, 0b101, 0b110],
        'C' => [0b011, 0b100, 0b100, 0b100, 0b011],
        'D' => [0b110, 0b101, 0b101, 0b101, 0b110],
        'E' => [0b111, 0b100, 0b110, 0b100, 0b111],
        'F' => [0b111, 0b100, 0b110, 0b100, 0b100],
        'G' => [0b011, 0b100, 0b101, 0b101, 0b011],
        'H' => [0b101, 0b101, 0b111, 0b101, 0b101],
        'I' => [0b111, 0b010, 0b010, 0b010, 0b111],
        'J' => [0b001, 0b001, 0b001, 0b101, 0b010],
        'K' => [0b101, 0b101, 0b110, 0b101, 0b101],
        'L' => [0b100, 0b100, 0b100, 0b100, 0b111],
        'M' => [0b101, 0b111, 0b111, 0b101, 0b101],
        'N' => [0b110, 0b101, 0b101, 0b101, 0b101],
        'O' => [0b010, 0b101, 0b101, 0b101, 0b010],
        'P' => [0b110, 0b101, 0b110, 0b100, 0b100],
        'Q' => [0b010, 0b101, 0b101, 0b110, 0b011],
        'R' => [0b110, 0b101, 0b110, 0b101, 0b101],
        'S' => [0b011, 0b100, 0b010, 0b001, 0b110],
        'T' => [0b111, 0b010, 0b010, 0b010, 0b010],
        'U' => [0b101, 0b101, 0b101, 0b101, 0b111],
        'V' => [0b101, 0b101, 0b101, 0b101, 0b010],
        'W' => [0b101, 0b101, 0b111, 0b111, 0b101],
        'X' => [0b101, 0b101, 0b010, 0b101, 0b101],
        'Y' => [0b101, 0b101, 0b010, 0b010, 0b010],
        'Z' => [0b111, 0b001, 0b010, 0b100, 0b111],
        '.' => [0b000, 0b000, 0b000, 0b000, 0b010],
        ',' => [0b000, 0b000, 0b000, 0b010, 0b100],
        ':' => [0b000, 0b010, 0b000, 0b010, 0b000],
        '-' => [0b000, 0b000, 0b111, 0b000, 0b000],
        '+' => [0b000, 0b010, 0b111, 0b010, 0b000],
        '=' => [0b000, 0b111, 0b000, 0b111, 0b000],
        '/' => [0b001, 0b001, 0b010, 0b100, 0b100],
        '%' => [0b101, 0b001, 0b010, 0b100, 0b101],
        '<' => [0b001, 0b010, 0b100, 0b010, 0b001],
        '>' => [0b100, 0b010, 0b001, 0b010, 0b100],
        '(' => [0b001, 0b010, 0b010, 0b010, 0b001],
        ')' => [0b100, 0b010, 0b010, 0b010, 0b100],
        _ => return None,
    })
}

/// Width in pixels of `text` drawn at `scale`.
fn text_width(text: &str, scale: i64) -> i64 {
    4 * scale * text.chars().count() as i64
}

fn draw_text(img: &mut image::RgbImage, x: i64, y: i64, text: &str, scale: i64) {
    let mut cx = x;
    for ch in text.chars() {
        if let Some(glyph) = glyph(ch) {
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..3 {
                    if bits & (0b100 >> col) != 0 {
                        for dy in 0..scale {
                            for dx in 0..scale {
                                let (px, py) = (cx + col * scale + dx, y + row as i64 * scale + dy);
                                if px >= 0 && py >= 0 && (px as u32) < img.width() && (py as u32) < img.height() {
                                    img.put_pixel(px as u32, py as u32, image::Rgb([0, 0, 0]));
                                }
                            }
                        }
                    }
                }
            }
        }
        cx += 4 * scale;
    }
}

fn label(v: f64) -> String {
    if (v - v.round()).abs() < 1e-9 {
        return format!("{}", v.round() as i64);
    }
    // one decimal, or two where one would round the tick
    if (v * 10.0 - (v * 10.0).round()).abs() < 1e-9 { format!("{v:.1}") } else { format!("{v:.2}") }
}

impl LinePlot {
    /// Renders the plot into a `width`×`height` image.
    pub fn render(&self, width: u32, height: u32) -> image::RgbImage {
        let mut img = image::RgbImage::from_pixel(width, height, image::Rgb([255, 255, 255]));
        let top = if self.y_label.is_empty() { 20i64 } else { 36 };
        let bottom = if self.x_label.is_empty() { 40i64 } else { 60 };
        let (left, right) = (60i64, 20i64);
        let (pw, ph) = (width as i64 - left - right, height as i64 - top - bottom);
        let (x0, x1) = self.x_range;
        let (y0, y1) = self.y_range;
        let sx = |x: f64| left as f64 + (x - x0) / (x1 - x0).max(1e-12) * pw as f64;
        let sy = |y: f64| (top + ph) as f64 - (y - y0) / (y1 - y0).max(1e-12) * ph as f64;
        let put = |img: &mut image::RgbImage, x: f64, y: f64, c: [u8; 3]| {
            let (x, y) = (x.round() as i64, y.round() as i64);
            if x >= 0 && y >= 0 && (x as u32) < width && (y as u32) < height {
                img.put_pixel(x as u32, y as u32, image::Rgb(c));
            }
        };
        // grid and axes
        for t in &self.x_ticks {
            for y in top..=top + ph {
                put(&mut img, sx(*t), y as f64, [225, 225, 225]);
            }
            // centred on the tick, kept inside the picture
            let text = label(*t);
            let w = text_width(&text, 2);
            let x = (sx(*t) as i64 - w / 2).clamp(0, (width as i64 - w).max(0));
            draw_text(&mut img, x, top + ph + 8, &text, 2);
        }
        for t in &self.y_ticks {
            for x in left..=left + pw {
                put(&mut img, x as f64, sy(*t), [225, 225, 225]);
            }
            draw_text(&mut img, 4, sy(*t) as i64 - 5, &label(*t), 2);
        }
        for x in left..=left + pw {
            put(&mut img, x as f64, (top + ph) as f64, [0, 0, 0]);
        }
        for y in top..=top + ph {
            put(&mut img, left as f64, y as f64, [0, 0, 0]);
        }
        if !self.x_label.is_empty() {
            let w = text_width(&self.x_label, 2);
            draw_text(&mut img, (left + (pw - w) / 2).max(0), top + ph + 32, &self.x_label, 2);
        }
        if !self.y_label.is_empty() {
            draw_text(&mut img, 4, 8, &self.y_label, 2);
        }
        for s in &self.series {
            for pair in s.points.windows(2) {
                let (a, b) = ((sx(pair[0].0), sy(pair[0].1)), (sx(pair[1].0), sy(pair[1].1)));
                if !(a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite()) {
                    continue;
                }
                let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).clamp(1, 4000);
                for k in 0..=steps {
                    let t = k as f64 / steps as f64;
                    let (x, y) = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
                    for d in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)] {
                        put(&mut img, x + d.0, y + d.1, s.color);
                    }
                }
            }
        }
        // the legend, top right inside the plot: a stroke of each colour and its name
        let named: Vec<&Series> = self.series.iter().filter(|s| !s.name.is_empty()).collect();
        if !named.is_empty() {
            let widest = named.iter().map(|s| text_width(&s.name, 2)).max().unwrap_or(0);
            let (bw, bh) = (widest + 44, 16 * named.len() as i64 + 8);
            let (bx, by) = (left + pw - bw - 8, top + 8);
            for y in by..by + bh {
                for x in bx..bx + bw {
                    let edge = y == by || y == by + bh - 1 || x == bx || x == bx + bw - 1;
                    put(&mut img, x as f64, y as f64, if edge { [160, 160, 160] } else { [255, 255, 255] });
                }
            }
            for (i, s) in named.iter().enumerate() {
                let y = by + 6 + 16 * i as i64;
                for x in bx + 6..bx + 30 {
                    for d in 4..7 {
                        put(&mut img, x as f64, (y + d) as f64, s.color);
                    }
                }
                draw_text(&mut img, bx + 36, y, &s.name, 2);
            }
        }
        img
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_keep_the_decimals_they_need() {
        for (v, text) in [(1.0, "1"), (-2.0, "-2"), (0.5, "0.5"), (0.93, "0.93"), (-0.04, "-0.04"), (9.917, "9.92")] {
            assert_eq!(label(v), text);
        }
    }

    fn dark(img: &image::RgbImage, x: std::ops::Range<u32>, y: std::ops::Range<u32>) -> usize {
        y.flat_map(|y| x.clone().map(move |x| (x, y))).filter(|(x, y)| img.get_pixel(*x, *y).0 == [0, 0, 0]).count()
    }

    /// Every character the project's plots write has a glyph, and the titles and legend are drawn where
    /// they belong: the x title under the ticks, the y title above the plot, the legend's stroke in
    /// the series' colour at the top right.
    #[test]
    fn titles_and_legend_are_drawn() {
        for ch in "0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz.,:-+=/%<>()".chars() {
            assert!(glyph(ch).is_some_and(|g| g.iter().any(|r| *r != 0)), "no glyph for {ch:?}");
        }
        let plain = LinePlot {
            x_range: (0.0, 10.0),
            y_range: (0.0, 1.0),
            series: vec![Series { points: vec![(0.0, 0.0), (10.0, 0.0)], color: [200, 40, 40], name: String::new() }],
            ..LinePlot::default()
        };
        let mut titled = plain.clone();
        titled.x_label = "SCG iterations".into();
        titled.y_label = "error mm".into();
        titled.series[0].name = "MLFM".into();
        let (a, b) = (plain.render(320, 200), titled.render(320, 200));
        // the plain plot: nothing under its (absent) ticks or above the plot
        assert_eq!(dark(&a, 0..320, 0..20), 0);
        assert!(dark(&b, 60..300, 172..200) > 20, "x title");
        assert!(dark(&b, 0..100, 0..30) > 20, "y title");
        let legend_stroke =
            (200..300).flat_map(|x| (36..70).map(move |y| (x, y))).any(|(x, y)| b.get_pixel(x, y).0 == [200, 40, 40]);
        assert!(legend_stroke, "legend");
    }
}
