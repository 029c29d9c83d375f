//! A 5x7 bitmap font and the book-cover textures drawn with it (the paper
//! randomises "text (e.g., on the face of a book)", Sec. 3.2).

use image::{Rgb, RgbImage};
use rand::Rng;

/// Rows top to bottom, '#' = ink.
const GLYPHS: &[(char, &str)] = &[
    ('A', ".###./#...#/#...#/#####/#...#/#...#/#...#"),
    ('B', "####./#...#/#...#/####./#...#/#...#/####."),
    ('C', ".###./#...#/#..../#..../#..../#...#/.###."),
    ('D', "####./#...#/#...#/#...#/#...#/#...#/####."),
    ('E', "#####/#..../#..../####./#..../#..../#####"),
    ('F', "#####/#..../#..../####./#..../#..../#...."),
    ('G', ".###./#...#/#..../#.###/#...#/#...#/.####"),
    ('H', "#...#/#...#/#...#/#####/#...#/#...#/#...#"),
    ('I', ".###./..#../..#../..#../..#../..#../.###."),
    ('J', "..###/...#./...#./...#./...#./#..#./.##.."),
    ('K', "#...#/#..#./#.#../##.../#.#../#..#./#...#"),
    ('L', "#..../#..../#..../#..../#..../#..../#####"),
    ('M', "#...#/##.##/#.#.#/#.#.#/#...#/#...#/#...#"),
    ('N', "#...#/#...#/##..#/#.#.#/#..##/#...#/#...#"),
    ('O', ".###./#...#/#...#/#...#/#...#/#...#/.###."),
    ('P', "####./#...#/#...#/####./#..../#..../#...."),
    ('Q', ".###./#...#/#...#/#...#/#.#.#/#..#./.##.#"),
    ('R', "####./#...#/#...#/####./#.#../#..#./#...#"),
    ('S', ".####/#..../#..../.###./....#/....#/####."),
    ('T', "#####/..#../..#../..#../..#../..#../..#.."),
    ('U', "#...#/#...#/#...#/#...#/#...#/#...#/.###."),
    ('V', "#...#/#...#/#...#/#...#/#...#/.#.#./..#.."),
    ('W', "#...#/#...#/#...#/#.#.#/#.#.#/#.#.#/.#.#."),
    ('X', "#...#/#...#/.#.#./..#../.#.#./#...#/#...#"),
    ('Y', "#...#/#...#/.#.#./..#../..#../..#../..#.."),
    ('Z', "#####/....#/...#./..#../.#.../#..../#####"),
    ('0', ".###./#...#/#..##/#.#.#/##..#/#...#/.###."),
    ('1', "..#../.##../..#../..#../..#../..#../.###."),
    ('2', ".###./#...#/....#/...#./..#../.#.../#####"),
    ('3', "####./....#/....#/.###./....#/....#/####."),
    ('4', "...#./..##./.#.#./#..#./#####/...#./...#."),
    ('5', "#####/#..../####./....#/....#/#...#/.###."),
    ('6', ".###./#..../#..../####./#...#/#...#/.###."),
    ('7', "#####/....#/...#./..#../.#.../.#.../.#..."),
    ('8', ".###./#...#/#...#/.###./#...#/#...#/.###."),
    ('9', ".###./#...#/#...#/.####/....#/....#/.###."),
];

fn glyph(c: char) -> Option<&'static str> {
    let c = c.to_ascii_uppercase();
    GLYPHS.iter().find(|(g, _)| *g == c).map(|(_, rows)| *rows)
}

/// Draws `text` with its top-left corner at (x, y), each font pixel a
/// `scale` x `scale` block; unknown characters are spaces. Returns the width
/// drawn.
pub fn draw_text(
    img: &mut RgbImage,
    x: i64,
    y: i64,
    text: &str,
    scale: u32,
    colour: Rgb<u8>,
) -> i64 {
    let s = scale.max(1) as i64;
    let mut cx = x;
    for ch in text.chars() {
        if let Some(rows) = glyph(ch) {
            for (ry, row) in rows.split('/').enumerate() {
                for (rx, px) in row.chars().enumerate() {
                    if px != '#' {
                        continue;
                    }
                    for dy in 0..s {
                        for dx in 0..s {
                            let (px, py) = (cx + rx as i64 * s + dx, y + ry as i64 * s + dy);
                            if px >= 0
                                && py >= 0
                                && (px as u32) < img.width()
                                && (py as u32) < img.height()
                            {
                                img.put_pixel(px as u32, py as u32, colour);
                            }
                        }
                    }
                }
            }
        }
        cx += 6 * s;
    }
    cx - x
}

const SYLLABLES: &[&str] = &[
    "RO", "BO", "TIC", "GRA", "SP", "VI", "SION", "LEAR", "NING", "MA", "CHI", "NE", "DA", "TA",
    "PRO", "BA", "BIL", "ITY", "THE", "ORY", "AL", "GO", "RI", "THM", "STA", "TS", "KI", "NE",
    "MAT", "ICS", "LO", "GIC", "OF", "AND", "NO", "VEL", "OB", "JE", "CTS",
];

fn word(rng: &mut impl Rng) -> String {
    (0..rng.gen_range(1..=3))
        .map(|_| SYLLABLES[rng.gen_range(0..SYLLABLES.len())])
        .collect()
}

/// A random book cover: background colour, an optional frame and band, a
/// title in one to three lines, and an author line; `width` x `height`
/// texels. Sized so the font stays legible at cover scale.
pub fn book_cover(rng: &mut impl Rng, width: u32, height: u32) -> RgbImage {
    let hue = rng.gen_range(0.0..1.0);
    let bg = hsv(hue, rng.gen_range(0.3..0.9), rng.gen_range(0.25..0.9));
    let ink = if luma(bg) > 120.0 {
        hsv(
            rng.gen_range(0.0..1.0),
            rng.gen_range(0.0..0.6),
            rng.gen_range(0.0..0.2),
        )
    } else {
        hsv(
            rng.gen_range(0.0..1.0),
            rng.gen_range(0.0..0.3),
            rng.gen_range(0.85..1.0),
        )
    };
    let mut img = RgbImage::from_pixel(width, height, bg);
    if rng.gen_bool(0.5) {
        // A contrasting band behind the title.
        let band = hsv(
            (hue + 0.5) % 1.0,
            rng.gen_range(0.3..0.8),
            rng.gen_range(0.3..0.9),
        );
        let y0 = (height as f64 * rng.gen_range(0.15..0.35)) as u32;
        let y1 = (y0 + height / 4).min(height);
        for y in y0..y1 {
            for x in 0..width {
                img.put_pixel(x, y, band);
            }
        }
    }
    if rng.gen_bool(0.5) {
        let m = (width / 16).max(1);
        for x in m..width.saturating_sub(m) {
            for t in 0..2u32 {
                img.put_pixel(x, m + t, ink);
                img.put_pixel(x, height - 1 - m - t, ink);
            }
        }
        for y in m..height.saturating_sub(m) {
            for t in 0..2u32 {
                img.put_pixel(m + t, y, ink);
                img.put_pixel(width - 1 - m - t, y, ink);
            }
        }
    }
    let lines = rng.gen_range(1..=3);
    let scale = (width / 60).max(1) + rng.gen_range(0..=1);
    let mut y = (height as f64 * rng.gen_range(0.18..0.3)) as i64;
    for _ in 0..lines {
        let text = word(rng);
        let w = text.len() as i64 * 6 * scale as i64;
        let x = ((width as i64 - w) / 2).max(2);
        draw_text(&mut img, x, y, &text, scale, ink);
        y += 9 * scale as i64;
    }
    let author = format!("{} {}", word(rng), word(rng));
    let s = (scale / 2).max(1);
    let w = author.len() as i64 * 6 * s as i64;
    draw_text(
        &mut img,
        ((width as i64 - w) / 2).max(2),
        height as i64 * 4 / 5,
        &author,
        s,
        ink,
    );
    img
}

/// HSV (all in [0, 1]) to 8-bit RGB.
pub fn hsv(h: f64, s: f64, v: f64) -> Rgb<u8> {
    let h6 = (h.rem_euclid(1.0)) * 6.0;
    let c = v * s;
    let x = c * (1.0 - ((h6 % 2.0) - 1.0).abs());
    let (r, g, b) = match h6 as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    let to8 = |t: f64| ((t + m).clamp(0.0, 1.0) * 255.0).round() as u8;
    Rgb([to8(r), to8(g), to8(b)])
}

fn luma(c: Rgb<u8>) -> f64 {
    0.299 * c[0] as f64 + 0.587 * c[1] as f64 + 0.114 * c[2] as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn glyphs_are_5x7() {
        for (c, rows) in GLYPHS {
            let rows: Vec<&str> = rows.split('/').collect();
            assert_eq!(rows.len(), 7, "{c}");
            assert!(rows.iter().all(|r| r.len() == 5), "{c}");
        }
    }

    #[test]
    fn covers_have_ink_and_are_deterministic() {
        let a = book_cover(&mut rand_chacha::ChaCha8Rng::seed_from_u64(3), 128, 180);
        let b = book_cover(&mut rand_chacha::ChaCha8Rng::seed_from_u64(3), 128, 180);
        assert_eq!(a, b);
        let bg = *a.get_pixel(1, 1);
        assert!(a.pixels().filter(|p| **p != bg).count() > 200);
    }
}
