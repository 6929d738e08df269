//! Minimal line plots as PNG (success curves, convergence curves): axes, ticks labelled with a 3×5
//! pixel digit font, one polyline per series. Enough to look at; docs/ explain the axes.

/// One polyline.
#[derive(Debug, Clone)]
pub struct Series {
    /// (x, y) points in data units.
    pub points: Vec<(f64, f64)>,
    /// RGB colour.
    pub color: [u8; 3],
}

/// A plot.
#[derive(Debug, Clone)]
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
}

const DIGITS: [[u8; 5]; 12] = [
    [0b111, 0b101, 0b101, 0b101, 0b111],
    [0b010, 0b110, 0b010, 0b010, 0b111],
    [0b111, 0b001, 0b111, 0b100, 0b111],
    [0b111, 0b001, 0b111, 0b001, 0b111],
    [0b101, 0b101, 0b111, 0b001, 0b001],
    [0b111, 0b100, 0b111, 0b001, 0b111],
    [0b111, 0b100, 0b111, 0b101, 0b111],
    [0b111, 0b001, 0b010, 0b010, 0b010],
    [0b111, 0b101, 0b111, 0b101, 0b111],
    [0b111, 0b101, 0b111, 0b001, 0b111],
    [0b000, 0b000, 0b000, 0b000, 0b010],
    [0b000, 0b000, 0b111, 0b000, 0b000],
];

fn draw_text(img: &mut image::RgbImage, x: i64, y: i64, text: &str, scale: i64) {
    let mut cx = x;
    for ch in text.chars() {
        let glyph = match ch {
            '0'..='9' => DIGITS[ch as usize - '0' as usize],
            '.' => DIGITS[10],
            '-' => DIGITS[11],
            _ => {
                cx += 4 * scale;
                continue;
            }
        };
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
        cx += 4 * scale;
    }
}

fn label(v: f64) -> String {
    if (v - v.round()).abs() < 1e-9 { format!("{}", v.round() as i64) } else { format!("{v:.1}") }
}

impl LinePlot {
    /// Renders the plot into a `width`×`height` image.
    pub fn render(&self, width: u32, height: u32) -> image::RgbImage {
        let mut img = image::RgbImage::from_pixel(width, height, image::Rgb([255, 255, 255]));
        let (left, right, top, bottom) = (60i64, 20i64, 20i64, 40i64);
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
            let w = 4 * 2 * text.chars().count() as i64;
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
        img
    }
}
