//! The annotated picture (seed 000 Fig. 10 and 13): a polygon around each mark, a cross at its
//! centre, and a label with kind, id, score and position in the base frame (mm).

use crate::annotate::{self as draw, GREEN, ORANGE, WHITE};
use crate::{Frame, Report};
use image::{Rgb, RgbImage};

/// Draws every located target of `report` on a copy of `frame`'s colour image: green for a
/// target with a pose, orange for one found in 2D only (`no_depth`). Targets not found are not
/// drawn.
pub fn annotate(frame: &Frame, report: &Report) -> RgbImage {
    let mut image = frame.color.clone();
    let scale = (image.width() / 960).max(1);
    for t in &report.targets {
        if t.polygon_px.len() < 3 {
            continue;
        }
        let colour = if t.actionable { GREEN } else { ORANGE };
        draw::draw_polyline(&mut image, &t.polygon_px, true, f64::from(scale + 1), colour);
        let Some(c) = t.centre_px else { continue };
        draw::draw_cross(&mut image, c, 6.0 * f64::from(scale), f64::from(scale), colour);
        let mut text = format!("{} {} {:.2}", t.kind, t.id, t.score);
        if let Some(pose) = &t.pose {
            let p = pose.translation() * 1000.0;
            text.push_str(&format!("\n{:.0} {:.0} {:.0} mm", p.x, p.y, p.z));
        } else {
            text.push_str(&format!("\n{}", t.state));
        }
        let top = t.polygon_px.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
        let left = t.polygon_px.iter().map(|p| p[0]).fold(f64::INFINITY, f64::min);
        let (_, h) = draw::text_size(&text, scale);
        let y = (top - f64::from(h) - f64::from(3 * scale)).max(0.0);
        draw::draw_label(&mut image, left as i64, y as i64, &text, scale, WHITE, Rgb([20, 20, 20]));
    }
    image
}
