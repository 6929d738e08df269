//! Colour-stripe patterns: stripes of one colour each along the coded axis of the projector, where
//! every run of `window` consecutive stripes is unique (so a decoder that sees a few stripes knows
//! which they are) and no two neighbours are alike (so every stripe boundary is a colour edge).
//!
//! **Generator** ([`de_bruijn_stripes`]): with `k` colours, the stripe colours follow
//! `c[i+1] = (c[i] + d[i]) mod k` with the steps `d` a De Bruijn sequence of order `window − 1` over
//! the `k − 1` non-zero steps (Fredricksen–Maiorana: concatenated Lyndon words). Steps are never 0, so
//! neighbours differ; a window of `window` colours fixes its `window − 1` steps, which occur once in
//! the De Bruijn sequence, so windows are unique. Length `(k−1)^(window−1) + window − 1` stripes, e.g.
//! 7 colours, window 3: 38 stripes; window 4: 219. Colours are the binary RGB corners without black
//! (red, green, blue, cyan, magenta, yellow, white), the choice of Zhang, Curless & Seitz 2002 and
//! Forster 2005 for colour classification that survives albedo (each channel on or off).

/// Which projector axis the stripes code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Orientation {
    /// Stripes are projector columns (the code varies along x).
    Vertical,
    /// Stripes are projector rows.
    Horizontal,
}

/// A projected slide of colour stripes.
#[derive(Debug, Clone, PartialEq)]
pub struct Pattern {
    /// Coded axis.
    pub orientation: Orientation,
    /// Stripe width in projector pixels.
    pub stripe_width_px: usize,
    /// The first stripe starts at this projector pixel.
    pub offset_px: usize,
    /// The stripes' colours, in order.
    pub colors: Vec<[u8; 3]>,
}

/// The binary RGB colours without black, in the generator's order.
pub const PALETTE: [[u8; 3]; 7] =
    [[255, 0, 0], [0, 255, 0], [0, 0, 255], [0, 255, 255], [255, 0, 255], [255, 255, 0], [255, 255, 255]];

/// De Bruijn sequence B(k, n) over 0..k (Fredricksen–Maiorana), as a cyclic sequence of length k^n.
pub fn de_bruijn(k: usize, n: usize) -> Vec<usize> {
    let mut out = Vec::new();
    if k == 0 || n == 0 {
        return out;
    }
    let mut a = vec![0usize; k * n + 1];
    fn db(t: usize, p: usize, k: usize, n: usize, a: &mut Vec<usize>, out: &mut Vec<usize>) {
        if t > n {
            if n.is_multiple_of(p) {
                out.extend_from_slice(&a[1..=p]);
            }
        } else {
            a[t] = a[t - p];
            db(t + 1, p, k, n, a, out);
            for j in a[t - p] + 1..k {
                a[t] = j;
                db(t + 1, t, k, n, a, out);
            }
        }
    }
    db(1, 1, k, n, &mut a, &mut out);
    out
}

/// Colour indices (into [`PALETTE`]) of the generated stripes for `k` colours and `window` (see the
/// module documentation). `k` must be 2..=7 and `window` 2..=6.
pub fn de_bruijn_stripes(k: usize, window: usize) -> Result<Vec<usize>, String> {
    if !(2..=PALETTE.len()).contains(&k) {
        return Err(format!("a generated pattern needs 2 to {} colours, got {k}", PALETTE.len()));
    }
    if !(2..=6).contains(&window) {
        return Err(format!("the window must be 2 to 6 stripes, got {window}"));
    }
    if k == 2 && window > 2 {
        // one non-zero step only: every window is the same alternation
        return Err("2 colours code windows of 2 stripes only".into());
    }
    let steps = de_bruijn(k - 1, window - 1);
    // the cyclic sequence unrolled so every window of steps appears once linearly
    let mut unrolled = steps.clone();
    unrolled.extend_from_slice(&steps[..window - 2]);
    let mut colors = vec![0usize];
    for d in unrolled {
        let last = *colors.last().unwrap_or(&0);
        colors.push((last + d + 1) % k);
    }
    Ok(colors)
}

impl Pattern {
    /// A generated pattern.
    pub fn generated(
        orientation: Orientation,
        stripe_width_px: usize,
        offset_px: usize,
        k: usize,
        window: usize,
    ) -> Result<Pattern, String> {
        let colors = de_bruijn_stripes(k, window)?.into_iter().map(|i| PALETTE[i]).collect();
        let p = Pattern { orientation, stripe_width_px, offset_px, colors };
        p.validate(window)?;
        Ok(p)
    }

    /// Checks a pattern: a positive width, at least `window` stripes, no equal neighbours, every
    /// window of `window` stripes unique. The error names the offending stripes.
    pub fn validate(&self, window: usize) -> Result<(), String> {
        if self.stripe_width_px == 0 {
            return Err("\"stripe_width_px\" must be positive".into());
        }
        if self.colors.len() < window.max(2) {
            return Err(format!("{} stripes are fewer than the window of {window}", self.colors.len()));
        }
        if let Some(i) = (1..self.colors.len()).find(|i| self.colors[*i] == self.colors[i - 1]) {
            return Err(format!("stripes {} and {i} have the same colour (no edge between them)", i - 1));
        }
        // (the windows as borrowed slices: no copy per window; `decode` checks its window each call)
        let mut seen = std::collections::HashMap::with_capacity(self.colors.len());
        for (i, w) in self.colors.windows(window).enumerate() {
            if let Some(j) = seen.insert(w, i) {
                return Err(format!("the stripes from {j} and from {i} repeat the same {window} colours"));
            }
        }
        Ok(())
    }

    /// The stripe covering a projector coordinate along the coded axis (pixel centres at integers),
    /// `None` outside all stripes.
    pub fn stripe_at(&self, coordinate: f64) -> Option<usize> {
        let s = (coordinate + 0.5 - self.offset_px as f64) / self.stripe_width_px as f64;
        (s >= 0.0 && (s as usize) < self.colors.len()).then_some(s as usize)
    }

    /// Projector coordinate of the edge between stripes `i − 1` and `i` (`i` in 0..=len).
    pub fn edge(&self, i: usize) -> f64 {
        (self.offset_px + i * self.stripe_width_px) as f64 - 0.5
    }
}

/// Parses `#RRGGBB`.
pub fn parse_hex_color(s: &str) -> Result<[u8; 3], String> {
    let hex = s.strip_prefix('#').filter(|h| h.len() == 6 && h.bytes().all(|b| b.is_ascii_hexdigit()));
    let Some(hex) = hex else {
        return Err(format!("colour {s:?} is not #RRGGBB"));
    };
    let byte = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16).map_err(|e| e.to_string());
    Ok([byte(0)?, byte(2)?, byte(4)?])
}
