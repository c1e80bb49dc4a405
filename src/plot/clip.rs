//! Clipping of lines and polygons to the plot rectangle, in pixel coordinates.
//!
//! It exists so that data outside an explicit axis range is cut at the plot edge in the
//! geometry itself (Liang-Barsky for polylines, Sutherland-Hodgman for polygons): the SVG then
//! needs no `clipPath`, and never carries far-away coordinates.

/// A point in pixel coordinates (x right, y down).
pub(crate) type Pt = (f64, f64);

/// An axis-aligned rectangle in pixels, `left < right`, `top < bottom`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Rect {
    /// Left edge, px.
    pub(crate) left: f64,
    /// Top edge, px.
    pub(crate) top: f64,
    /// Right edge, px.
    pub(crate) right: f64,
    /// Bottom edge, px.
    pub(crate) bottom: f64,
}

impl Rect {
    /// Width, px.
    pub(crate) fn width(&self) -> f64 {
        self.right - self.left
    }

    /// Height, px.
    pub(crate) fn height(&self) -> f64 {
        self.bottom - self.top
    }

    /// Whether `p` lies inside or on the boundary (with 1e-6 px tolerance).
    pub(crate) fn contains(&self, p: Pt) -> bool {
        const EPS: f64 = 1e-6;
        p.0 >= self.left - EPS
            && p.0 <= self.right + EPS
            && p.1 >= self.top - EPS
            && p.1 <= self.bottom + EPS
    }

    /// Intersection with the rectangle spanned by two corners, None if empty.
    pub(crate) fn clip_rect(&self, a: Pt, b: Pt) -> Option<Rect> {
        let r = Rect {
            left: a.0.min(b.0).max(self.left),
            right: a.0.max(b.0).min(self.right),
            top: a.1.min(b.1).max(self.top),
            bottom: a.1.max(b.1).min(self.bottom),
        };
        (r.right - r.left > 1e-9 && r.bottom - r.top > 1e-9).then_some(r)
    }
}

/// Liang-Barsky clipping of segment `p -> q` (Liang and Barsky, "A new concept and method for
/// line clipping", ACM TOG 3(1), 1984). Returns the visible part and whether its start and end
/// were moved (i.e. the segment leaves the rectangle there).
pub(crate) fn clip_segment(p: Pt, q: Pt, r: &Rect) -> Option<(Pt, Pt, bool, bool)> {
    let dx = q.0 - p.0;
    let dy = q.1 - p.1;
    let mut t0 = 0.0f64;
    let mut t1 = 1.0f64;
    for (pk, qk) in [
        (-dx, p.0 - r.left),
        (dx, r.right - p.0),
        (-dy, p.1 - r.top),
        (dy, r.bottom - p.1),
    ] {
        if pk == 0.0 {
            if qk < 0.0 {
                return None;
            }
        } else {
            let t = qk / pk;
            if pk < 0.0 {
                if t > t1 {
                    return None;
                }
                t0 = t0.max(t);
            } else {
                if t < t0 {
                    return None;
                }
                t1 = t1.min(t);
            }
        }
    }
    let a = if t0 > 0.0 {
        (p.0 + t0 * dx, p.1 + t0 * dy)
    } else {
        p
    };
    let b = if t1 < 1.0 {
        (p.0 + t1 * dx, p.1 + t1 * dy)
    } else {
        q
    };
    Some((a, b, t0 > 0.0, t1 < 1.0))
}

/// Splits a sequence of points (None = missing value, a gap) into visible polyline runs of at
/// least two points, clipped to `r`.
pub(crate) fn polyline_runs(pts: &[Option<Pt>], r: &Rect) -> Vec<Vec<Pt>> {
    let mut runs = Vec::new();
    let mut cur: Vec<Pt> = Vec::new();
    let flush = |cur: &mut Vec<Pt>, runs: &mut Vec<Vec<Pt>>| {
        if cur.len() >= 2 {
            runs.push(std::mem::take(cur));
        } else {
            cur.clear();
        }
    };
    for w in pts.windows(2) {
        match (w[0], w[1]) {
            (Some(p), Some(q)) => match clip_segment(p, q, r) {
                Some((a, b, _, end_moved)) => {
                    if cur.is_empty() {
                        cur.push(a);
                    }
                    if cur.last() != Some(&b) {
                        cur.push(b);
                    }
                    if end_moved {
                        flush(&mut cur, &mut runs);
                    }
                }
                None => flush(&mut cur, &mut runs),
            },
            _ => flush(&mut cur, &mut runs),
        }
    }
    flush(&mut cur, &mut runs);
    runs
}

/// Sutherland-Hodgman clipping of a polygon to `r` (Sutherland and Hodgman, "Reentrant polygon
/// clipping", CACM 17(1), 1974). Concave input is fine; the result may have edges along the
/// rectangle boundary. Returns fewer than 3 points when nothing is visible.
pub(crate) fn clip_polygon(poly: &[Pt], r: &Rect) -> Vec<Pt> {
    let mut out: Vec<Pt> = poly.to_vec();
    for edge in [Edge::Left, Edge::Right, Edge::Top, Edge::Bottom] {
        if out.is_empty() {
            break;
        }
        let input = std::mem::take(&mut out);
        let mut prev = input[input.len() - 1];
        for &cur in &input {
            match (edge.inside(prev, r), edge.inside(cur, r)) {
                (true, true) => out.push(cur),
                (true, false) => out.push(edge.cut(prev, cur, r)),
                (false, true) => {
                    out.push(edge.cut(prev, cur, r));
                    out.push(cur);
                }
                (false, false) => {}
            }
            prev = cur;
        }
    }
    out
}

/// One side of the clip rectangle.
#[derive(Clone, Copy)]
enum Edge {
    Left,
    Right,
    Top,
    Bottom,
}

impl Edge {
    /// Whether `p` is on the kept side of this edge.
    fn inside(self, p: Pt, r: &Rect) -> bool {
        match self {
            Edge::Left => p.0 >= r.left,
            Edge::Right => p.0 <= r.right,
            Edge::Top => p.1 >= r.top,
            Edge::Bottom => p.1 <= r.bottom,
        }
    }

    /// Where segment `p q` (one end on each side) crosses this edge.
    fn cut(self, p: Pt, q: Pt, r: &Rect) -> Pt {
        match self {
            Edge::Left => at_x(p, q, r.left),
            Edge::Right => at_x(p, q, r.right),
            Edge::Top => at_y(p, q, r.top),
            Edge::Bottom => at_y(p, q, r.bottom),
        }
    }
}

/// Point of segment `p q` at abscissa `x` (p and q on opposite sides, so p.0 != q.0).
fn at_x(p: Pt, q: Pt, x: f64) -> Pt {
    (x, p.1 + (x - p.0) * (q.1 - p.1) / (q.0 - p.0))
}

/// Point of segment `p q` at ordinate `y` (p and q on opposite sides, so p.1 != q.1).
fn at_y(p: Pt, q: Pt, y: f64) -> Pt {
    (p.0 + (y - p.1) * (q.0 - p.0) / (q.1 - p.1), y)
}

/// Area-weighted centroid of a simple polygon (shoelace formula); vertex mean if degenerate.
pub(crate) fn centroid(poly: &[Pt]) -> Option<Pt> {
    if poly.is_empty() {
        return None;
    }
    let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for i in 0..poly.len() {
        let (x0, y0) = poly[i];
        let (x1, y1) = poly[(i + 1) % poly.len()];
        let c = x0 * y1 - x1 * y0;
        a += c;
        cx += (x0 + x1) * c;
        cy += (y0 + y1) * c;
    }
    if a.abs() > 1e-9 {
        Some((cx / (3.0 * a), cy / (3.0 * a)))
    } else {
        let n = poly.len() as f64;
        Some((
            poly.iter().map(|p| p.0).sum::<f64>() / n,
            poly.iter().map(|p| p.1).sum::<f64>() / n,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: Rect = Rect {
        left: 0.0,
        top: 0.0,
        right: 10.0,
        bottom: 10.0,
    };

    #[test]
    fn segment_inside_outside_and_crossing() {
        assert_eq!(
            clip_segment((1.0, 1.0), (9.0, 9.0), &R),
            Some(((1.0, 1.0), (9.0, 9.0), false, false))
        );
        assert_eq!(clip_segment((-5.0, -1.0), (-1.0, 20.0), &R), None);
        // y = x from (-5,-5) to (15,15): visible part (0,0)..(10,10), both ends moved.
        assert_eq!(
            clip_segment((-5.0, -5.0), (15.0, 15.0), &R),
            Some(((0.0, 0.0), (10.0, 10.0), true, true))
        );
        // Horizontal line leaving on the right at x = 10.
        assert_eq!(
            clip_segment((5.0, 5.0), (20.0, 5.0), &R),
            Some(((5.0, 5.0), (10.0, 5.0), false, true))
        );
    }

    #[test]
    fn polyline_breaks_at_gaps_and_exits() {
        let pts = [
            Some((1.0, 1.0)),
            Some((2.0, 2.0)),
            None,
            Some((3.0, 3.0)),
            Some((4.0, 4.0)),
            Some((20.0, 4.0)),
            Some((0.0, 8.0)),
            Some((6.0, 6.0)),
        ];
        let runs = polyline_runs(&pts, &R);
        assert_eq!(
            runs,
            vec![
                vec![(1.0, 1.0), (2.0, 2.0)],
                vec![(3.0, 3.0), (4.0, 4.0), (10.0, 4.0)],
                vec![(10.0, 6.0), (0.0, 8.0), (6.0, 6.0)],
            ]
        );
    }

    #[test]
    fn polygon_clipped_to_square() {
        // Square (5,5)-(15,15) clipped to (0,0)-(10,10) leaves (5,5)-(10,10): area 25.
        let sq = [(5.0, 5.0), (15.0, 5.0), (15.0, 15.0), (5.0, 15.0)];
        let c = clip_polygon(&sq, &R);
        let area: f64 = (0..c.len())
            .map(|i| {
                let (a, b) = (c[i], c[(i + 1) % c.len()]);
                a.0 * b.1 - b.0 * a.1
            })
            .sum::<f64>()
            / 2.0;
        assert!((area.abs() - 25.0).abs() < 1e-12);
        assert!(clip_polygon(&[(20.0, 20.0), (30.0, 20.0), (30.0, 30.0)], &R).len() < 3);
        // Centroid of that square: (7.5, 7.5).
        let g = centroid(&c).unwrap();
        assert!((g.0 - 7.5).abs() < 1e-12 && (g.1 - 7.5).abs() < 1e-12);
    }
}
