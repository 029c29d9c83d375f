//! The masks of Sec. 3.3 / Fig. 5 (exact values: `shared/notes/filters.md`)
//! and the fast whole-plane filtering the extractor uses.
//!
//! Conventions:
//! - Filtering is correlation: `out(y, x) = sum_ij K[i][j] * I(y + i - r, x + j - r)`
//!   with `r` the mask radius (MATLAB's `filter2` / `imfilter`). All 17
//!   masks are symmetric or antisymmetric under a 180-degree rotation, so
//!   convolution would differ only in sign, which the squared energies drop.
//! - Borders: half-sample symmetric padding, `I(-1) = I(0)`, `I(-2) = I(1)`,
//!   `I(n) = I(n-1)`, ... (MATLAB's `'symmetric'`), folded again for planes
//!   narrower than the mask. Mirroring keeps the texture statistics near the
//!   border and adds no artificial step, so an edge filter reads zero on a
//!   constant image up to the border.
//! - Mask values are the integers of the notes (NB entries are +-100); the
//!   authors' code scaled them (L3 by 1/25.6, NB by 1/2000), which a
//!   standardised linear model does not see.
//! - Row-major masks, row index = image y (down), column index = image x.
//!   Laws' mask "AB" is the outer product A^T B: A runs down the rows
//!   (vertical), B along the columns (horizontal). So L3E3 differentiates
//!   along x and responds to vertical lines.

use crate::error::VisionError;

/// A 5x5 mask; 3x3 masks sit in the centre with a zero border.
pub type Mask5 = [[f32; 5]; 5];

/// The 1-D Laws' vectors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Laws {
    /// `[1 2 1]`, local average.
    L3,
    /// `[-1 0 1]`, edge.
    E3,
    /// `[-1 2 -1]`, spot.
    S3,
}

impl Laws {
    pub const ALL: [Laws; 3] = [Laws::L3, Laws::E3, Laws::S3];

    pub const fn taps(self) -> [f32; 3] {
        match self {
            Laws::L3 => [1.0, 2.0, 1.0],
            Laws::E3 => [-1.0, 0.0, 1.0],
            Laws::S3 => [-1.0, 2.0, -1.0],
        }
    }

    pub const fn name(self) -> &'static str {
        match self {
            Laws::L3 => "L3",
            Laws::E3 => "E3",
            Laws::S3 => "S3",
        }
    }

    /// Position in [`Laws::ALL`].
    pub(crate) const fn index(self) -> usize {
        match self {
            Laws::L3 => 0,
            Laws::E3 => 1,
            Laws::S3 => 2,
        }
    }
}

/// Orientation of a Nevatia-Babu edge mask. Angle convention (checked by the
/// orientation test): the mask responds most, and positively, to a step whose
/// bright side lies in the direction `theta` measured counter-clockwise from
/// the image's +x axis with y pointing *up* on screen; the edge line itself
/// runs at `theta + 90` degrees. NB0 fires on vertical lines (dark left,
/// bright right), NB90 on horizontal ones (bright above).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NbAngle {
    D0,
    D30,
    D60,
    D90,
    D120,
    D150,
}

/// NB(0 deg): every row is `[-100 -100 0 100 100]` (notes/filters.md).
pub const NB0: Mask5 = [[-100.0, -100.0, 0.0, 100.0, 100.0]; 5];

/// NB(30 deg), rows top to bottom (notes/filters.md).
pub const NB30: Mask5 = [
    [-100.0, 32.0, 100.0, 100.0, 100.0],
    [-100.0, -78.0, 92.0, 100.0, 100.0],
    [-100.0, -100.0, 0.0, 100.0, 100.0],
    [-100.0, -100.0, -92.0, 78.0, 100.0],
    [-100.0, -100.0, -100.0, -32.0, 100.0],
];

fn transpose(m: &Mask5) -> Mask5 {
    let mut t = [[0.0; 5]; 5];
    for (i, row) in m.iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            t[j][i] = v;
        }
    }
    t
}

fn negate(m: &Mask5) -> Mask5 {
    m.map(|row| row.map(|v| -v))
}

fn reverse_rows(m: &Mask5) -> Mask5 {
    let mut r = *m;
    r.reverse();
    r
}

impl NbAngle {
    pub const ALL: [NbAngle; 6] = [
        NbAngle::D0,
        NbAngle::D30,
        NbAngle::D60,
        NbAngle::D90,
        NbAngle::D120,
        NbAngle::D150,
    ];

    pub const fn degrees(self) -> u32 {
        match self {
            NbAngle::D0 => 0,
            NbAngle::D30 => 30,
            NbAngle::D60 => 60,
            NbAngle::D90 => 90,
            NbAngle::D120 => 120,
            NbAngle::D150 => 150,
        }
    }

    /// The mask, derived from NB0 and NB30 exactly as the notes say:
    /// NB60 = -NB30^T, NB90 = -NB0^T, NB120 = NB60 with rows reversed and
    /// negated, NB150 = NB120^T.
    pub fn mask(self) -> Mask5 {
        let nb60 = negate(&transpose(&NB30));
        let nb120 = negate(&reverse_rows(&nb60));
        match self {
            NbAngle::D0 => NB0,
            NbAngle::D30 => NB30,
            NbAngle::D60 => nb60,
            NbAngle::D90 => negate(&transpose(&NB0)),
            NbAngle::D120 => nb120,
            NbAngle::D150 => transpose(&nb120),
        }
    }
}

/// One 2-D mask of the bank.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kernel {
    /// The separable 3x3 Laws' mask `vertical^T * horizontal`.
    Laws { vertical: Laws, horizontal: Laws },
    /// A non-separable 5x5 Nevatia-Babu edge mask.
    Nb(NbAngle),
}

impl Kernel {
    /// Half-width of the mask's support: 1 for 3x3, 2 for 5x5.
    pub const fn radius(self) -> usize {
        match self {
            Kernel::Laws { .. } => 1,
            Kernel::Nb(_) => 2,
        }
    }

    /// The dense mask (3x3 masks centred in the 5x5 array).
    pub fn mask(self) -> Mask5 {
        match self {
            Kernel::Laws {
                vertical,
                horizontal,
            } => {
                let mut m = [[0.0; 5]; 5];
                for (i, a) in vertical.taps().into_iter().enumerate() {
                    for (j, b) in horizontal.taps().into_iter().enumerate() {
                        m[i + 1][j + 1] = a * b;
                    }
                }
                m
            }
            Kernel::Nb(angle) => angle.mask(),
        }
    }

    /// `"L3E3"`, `"NB30"`, ...
    pub fn name(self) -> String {
        match self {
            Kernel::Laws {
                vertical,
                horizontal,
            } => format!("{}{}", vertical.name(), horizontal.name()),
            Kernel::Nb(angle) => format!("NB{}", angle.degrees()),
        }
    }
}

/// Index of the half-sample symmetric extension of `0..n` at `i`, for any
/// `n >= 1` (folds repeatedly when the mask is wider than the plane).
pub fn reflect(i: isize, n: usize) -> usize {
    let period = 2 * n as isize;
    let m = i.rem_euclid(period) as usize;
    if m < n {
        m
    } else {
        2 * n - 1 - m
    }
}

/// Border added on every side of a plane; enough for the 5x5 masks.
pub(crate) const PAD: usize = 2;

/// A plane padded for filtering, plus the horizontal Laws passes shared by
/// all Laws' masks on it (the row pass of the separable filtering).
#[derive(Default)]
pub(crate) struct PreparedPlane {
    w: usize,
    h: usize,
    /// `(w + 2 PAD) x (h + 2 PAD)`, symmetric padding.
    padded: Vec<f32>,
    /// Row pass with L3, E3, S3: `(h + 2) x w`, row `k` is image row `k - 1`.
    horizontal: [Vec<f32>; 3],
    have: [bool; 3],
}

impl PreparedPlane {
    /// Pads `src` (`w x h`, row-major) and runs the row pass of the Laws
    /// vectors `horizontals` (indexed by [`Laws`]); the extractor asks only
    /// for what its masks on this plane need.
    pub(crate) fn prepare(&mut self, src: &[f32], w: usize, h: usize, horizontals: [bool; 3]) {
        debug_assert_eq!(src.len(), w * h);
        self.w = w;
        self.h = h;
        let pw = w + 2 * PAD;
        self.padded.clear();
        self.padded.reserve(pw * (h + 2 * PAD));
        let xs: Vec<usize> = (0..pw)
            .map(|x| reflect(x as isize - PAD as isize, w))
            .collect();
        for py in 0..h + 2 * PAD {
            let row = &src[reflect(py as isize - PAD as isize, h) * w..][..w];
            // Interior by copy, the two-pixel borders through the reflection.
            self.padded.extend(xs[..PAD].iter().map(|&x| row[x]));
            self.padded.extend_from_slice(row);
            self.padded.extend(xs[PAD + w..].iter().map(|&x| row[x]));
        }
        self.have = horizontals;
        for law in Laws::ALL {
            if !horizontals[law.index()] {
                continue;
            }
            let [t0, t1, t2] = law.taps();
            let dst = &mut self.horizontal[law.index()];
            dst.clear();
            dst.resize((h + 2) * w, 0.0);
            // Padded rows 1 ..= h + 2 are image rows -1 ..= h.
            for (k, out) in dst.chunks_exact_mut(w).enumerate() {
                let prow = &self.padded[(k + 1) * pw..][..pw];
                let (a, b, c) = (&prow[1..1 + w], &prow[2..2 + w], &prow[3..3 + w]);
                for (((o, &a), &b), &c) in out.iter_mut().zip(a).zip(b).zip(c) {
                    *o = t0 * a + t1 * b + t2 * c;
                }
            }
        }
    }

    /// Runs `kernel` over the whole plane, handing each output row
    /// (`y`, `w` values) to `sink`; `out` is the row scratch. Laws' masks
    /// finish with the column pass over the prepared row passes, NB masks
    /// are a direct 5x5 correlation (they are not separable).
    pub(crate) fn rows(
        &self,
        kernel: Kernel,
        out: &mut Vec<f32>,
        mut sink: impl FnMut(usize, &[f32]),
    ) {
        let (w, h) = (self.w, self.h);
        out.clear();
        out.resize(w, 0.0);
        match kernel {
            Kernel::Laws {
                vertical,
                horizontal,
            } => {
                assert!(
                    self.have[horizontal.index()],
                    "row pass {} not prepared",
                    horizontal.name()
                );
                let hb = &self.horizontal[horizontal.index()];
                let [t0, t1, t2] = vertical.taps();
                for y in 0..h {
                    let (r0, r1, r2) = (
                        &hb[y * w..][..w],
                        &hb[(y + 1) * w..][..w],
                        &hb[(y + 2) * w..][..w],
                    );
                    for (((o, &a), &b), &c) in out.iter_mut().zip(r0).zip(r1).zip(r2) {
                        *o = t0 * a + t1 * b + t2 * c;
                    }
                    sink(y, out);
                }
            }
            Kernel::Nb(angle) => {
                let taps: Vec<(usize, usize, f32)> = angle
                    .mask()
                    .iter()
                    .enumerate()
                    .flat_map(|(i, row)| row.iter().enumerate().map(move |(j, &k)| (i, j, k)))
                    .filter(|&(_, _, k)| k != 0.0)
                    .collect();
                let pw = w + 2 * PAD;
                for y in 0..h {
                    let rows = &self.padded[y * pw..(y + 5) * pw];
                    nb_row(rows, pw, &taps, out);
                    sink(y, out);
                }
            }
        }
    }
}

/// Output lanes kept in registers while all taps of an NB mask accumulate:
/// one pass over the output per row instead of one per tap.
const LANES: usize = 16;

/// One output row of a direct 5x5 correlation; `rows` are the five padded
/// input rows (`pw` wide each) around it. Every output sums its taps in the
/// same (row, column) order, blocked or not.
fn nb_row(rows: &[f32], pw: usize, taps: &[(usize, usize, f32)], out: &mut [f32]) {
    let w = out.len();
    let mut blocks = out.chunks_exact_mut(LANES);
    for (b, chunk) in (&mut blocks).enumerate() {
        let x = b * LANES;
        let mut acc = [0.0f32; LANES];
        for &(i, j, k) in taps {
            let src: &[f32; LANES] = rows[i * pw + x + j..][..LANES]
                .try_into()
                .expect("LANES-long slice");
            for (a, &v) in acc.iter_mut().zip(src) {
                *a += k * v;
            }
        }
        chunk.copy_from_slice(&acc);
    }
    let done = w - blocks.into_remainder().len();
    for x in done..w {
        let mut acc = 0.0f32;
        for &(i, j, k) in taps {
            acc += k * rows[i * pw + x + j];
        }
        out[x] = acc;
    }
}

/// Filters a whole `width x height` plane with `kernel` (correlation,
/// symmetric borders) through the same code paths the extractor uses, and
/// returns the row-major output.
pub fn apply_kernel(
    plane: &[f32],
    width: usize,
    height: usize,
    kernel: Kernel,
) -> Result<Vec<f32>, VisionError> {
    let (w32, h32) = (
        u32::try_from(width).unwrap_or(u32::MAX),
        u32::try_from(height).unwrap_or(u32::MAX),
    );
    if width == 0 || height == 0 {
        return Err(VisionError::ZeroSize {
            what: "plane",
            width: w32,
            height: h32,
        });
    }
    if width.checked_mul(height) != Some(plane.len()) {
        return Err(VisionError::BufferLength {
            what: "plane",
            len: plane.len(),
            expected: width.saturating_mul(height),
            width: w32,
            height: h32,
            channels: 1,
        });
    }
    let mut prepared = PreparedPlane::default();
    prepared.prepare(plane, width, height, [true; 3]);
    let mut result = vec![0.0; width * height];
    let mut row = Vec::new();
    prepared.rows(kernel, &mut row, |y, r| {
        result[y * width..][..width].copy_from_slice(r)
    });
    Ok(result)
}
