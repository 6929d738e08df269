//! Boundary tracing: the outer contour of a binary mask as an ordered, closed, 8-connected sequence of
//! pixels (Moore-neighbour tracing with Jacob's stopping criterion). Pixels outside the image count as
//! background.

use crate::segment::NEIGHBOURS_8;

/// A contour tracer that keeps its output buffer between frames.
#[derive(Debug, Clone, Default)]
pub struct ContourTracer {
    points: Vec<(u32, u32)>,
}

impl ContourTracer {
    /// Traces the outer boundary of the component containing the first mask pixel in raster order
    /// (the largest and only component after [`crate::Segmenter`]). Returns the contour clockwise on
    /// screen (y down), starting at that pixel; empty for an empty mask.
    pub fn trace(&mut self, mask: &[u8], width: usize, height: usize) -> &[(u32, u32)] {
        self.points.clear();
        let inside = |x: i64, y: i64| {
            x >= 0 && y >= 0 && x < width as i64 && y < height as i64 && mask[y as usize * width + x as usize] != 0
        };
        let Some(first) = crate::segment::first_set(&mask[..(width * height).min(mask.len())]) else {
            return &self.points;
        };
        let start = ((first % width) as i64, (first / width) as i64);
        self.points.push((start.0 as u32, start.1 as u32));
        // the first pixel in raster order has background to its west: search clockwise from north-west
        let mut cur = start;
        let mut search_from = 5usize;
        let mut first_move: Option<usize> = None;
        // a contour visits each pixel at most 4 times (once per side)
        let limit = 4 * width * height + 8;
        for _ in 0..limit {
            let found = (0..8).map(|k| (search_from + k) % 8).find(|&d| {
                let (dx, dy) = NEIGHBOURS_8[d];
                inside(cur.0 + dx, cur.1 + dy)
            });
            let Some(d) = found else {
                break; // a single isolated pixel
            };
            if cur == start {
                match first_move {
                    None => first_move = Some(d),
                    // Jacob's criterion: back at the start, leaving the way we first left (the
                    // start, pushed again on arriving, is the first point already)
                    Some(m) if m == d => {
                        self.points.pop();
                        break;
                    }
                    Some(_) => {}
                }
            }
            let (dx, dy) = NEIGHBOURS_8[d];
            cur = (cur.0 + dx, cur.1 + dy);
            // the start too: a contour can pass through it more than once (a pixel joining two parts
            // diagonally), and the loop decides at the next step whether this is the end
            self.points.push((cur.0 as u32, cur.1 as u32));
            // next search starts just after the background pixel we came past
            search_from = if d % 2 == 0 { (d + 7) % 8 } else { (d + 6) % 8 };
        }
        &self.points
    }
}
