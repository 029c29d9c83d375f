//! A contact sheet: rendered samples side by side with their grasp labels
//! drawn on, so a person can see what the training data looks like.

use image::{Rgb, RgbImage};

use crate::font;
use crate::scene::{Sample, Visibility};

const VISIBLE: Rgb<u8> = Rgb([255, 40, 40]);
const OCCLUDED: Rgb<u8> = Rgb([255, 220, 0]);
const ANGLE: Rgb<u8> = Rgb([40, 255, 80]);

/// Tiles the samples' RGB images `columns` wide (all must share one size;
/// smaller ones are padded) with labels drawn: visible labels as a red
/// segment with a green tick along the grasp angle θ, occluded ones in
/// yellow; the class name in the corner.
pub fn contact_sheet(samples: &[Sample], columns: u32) -> RgbImage {
    let columns = columns.max(1);
    let (w, h) = samples
        .iter()
        .map(|s| s.rendered.rgb.dimensions())
        .fold((1, 1), |(a, b), (c, d)| (a.max(c), b.max(d)));
    let rows = (samples.len() as u32).div_ceil(columns).max(1);
    let gap = 4;
    let mut sheet = RgbImage::from_pixel(
        columns * (w + gap) + gap,
        rows * (h + gap) + gap,
        Rgb([30, 30, 30]),
    );
    for (i, s) in samples.iter().enumerate() {
        let mut tile = s.rendered.rgb.clone();
        draw_labels(&mut tile, s);
        let name = s.scene.model.name.to_ascii_uppercase();
        for y in 0..11.min(tile.height()) {
            for x in 0..(name.len() as u32 * 6 + 3).min(tile.width()) {
                tile.put_pixel(x, y, Rgb([0, 0, 0]));
            }
        }
        font::draw_text(&mut tile, 2, 2, &name, 1, Rgb([255, 255, 255]));
        let (cx, cy) = (i as u32 % columns, i as u32 / columns);
        image::imageops::replace(
            &mut sheet,
            &tile,
            (gap + cx * (w + gap)) as i64,
            (gap + cy * (h + gap)) as i64,
        );
    }
    sheet
}

/// Draws one sample's labels onto `img`.
pub fn draw_labels(img: &mut RgbImage, s: &Sample) {
    for l in &s.labels {
        let colour = match l.visibility {
            Visibility::Visible => VISIBLE,
            Visibility::Occluded => OCCLUDED,
            Visibility::OutOfImage | Visibility::BehindCamera => continue,
        };
        line(
            img,
            l.ends[0].x,
            l.ends[0].y,
            l.ends[1].x,
            l.ends[1].y,
            colour,
            2,
        );
        let (cx, cy) = (l.centre.x, l.centre.y);
        for (dx, dy) in [(-3.0, 0.0), (3.0, 0.0), (0.0, -3.0), (0.0, 3.0)] {
            line(img, cx, cy, cx + dx, cy + dy, colour, 1);
        }
        if l.visibility == Visibility::Visible && l.angle_reliable {
            let (dx, dy) = (l.angle.cos() * 9.0, l.angle.sin() * 9.0);
            line(img, cx - dx, cy - dy, cx + dx, cy + dy, ANGLE, 1);
        }
    }
}

/// A line of `width` pixels (1 or more), clipped to the image.
fn line(img: &mut RgbImage, x0: f64, y0: f64, x1: f64, y1: f64, c: Rgb<u8>, width: u32) {
    if ![x0, y0, x1, y1]
        .iter()
        .all(|v| v.is_finite() && v.abs() < 1e6)
    {
        return;
    }
    let steps = ((x1 - x0).abs().max((y1 - y0).abs()).ceil() as usize).max(1);
    let r = (width as i64 - 1) / 2;
    for i in 0..=steps {
        let t = i as f64 / steps as f64;
        let (x, y) = (
            (x0 + (x1 - x0) * t).round() as i64,
            (y0 + (y1 - y0) * t).round() as i64,
        );
        for dy in -r..=r + (width as i64 - 1) % 2 {
            for dx in -r..=r + (width as i64 - 1) % 2 {
                let (px, py) = (x + dx, y + dy);
                if px >= 0 && py >= 0 && (px as u32) < img.width() && (py as u32) < img.height() {
                    img.put_pixel(px as u32, py as u32, c);
                }
            }
        }
    }
}
