//! The procedural object classes: the five training classes of the paper's
//! Fig. 3 and the novel test objects of Table 1 / Sec. 6, each a random
//! instance generator with grasp labels and resting poses.

use std::f64::consts::{FRAC_PI_2, PI, TAU};
use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use render::{Mapping, Material, Rgb, Texture, TextureImage};

use crate::meshgen::{self, MeshBuilder};
use crate::{font, GraspLabel, ModelPart, ObjectModel, RestingPose};

/// Densities, kg/m³.
mod density {
    pub const CERAMIC: f64 = 2300.0;
    pub const GLASS: f64 = 2500.0;
    pub const PLASTIC: f64 = 1100.0;
    pub const WOOD: f64 = 600.0;
    pub const PAPER: f64 = 800.0;
    pub const FELT: f64 = 350.0;
    pub const STEEL: f64 = 7800.0;
    pub const BRASS: f64 = 8500.0;
    pub const RUBBER: f64 = 1200.0;
    pub const GRAPHITE: f64 = 2200.0;
    pub const CARDBOARD: f64 = 700.0;
    pub const TAPE: f64 = 1000.0;
    pub const COPPER_WIRE: f64 = 4000.0;
    /// A powder horn's body as a solid: horn (1300) about 3 mm thick around
    /// a hollow bore, about a third of the volume.
    pub const HOLLOW_HORN: f64 = 430.0;
    /// A horn's end caps as solids: a wooden plug (600) faced with 1 mm of
    /// brass over their 8 mm.
    pub const BRASS_FACED_PLUG: f64 = 1600.0;
    /// A spoon's bowl as a solid: a 1.5 mm steel shell over its outline
    /// fills about 0.28 of the 8 mm ellipsoid that stands in for it.
    pub const SPOON_BOWL: f64 = 2200.0;
    /// A phone's average density (glass, aluminium, battery).
    pub const PHONE: f64 = 2300.0;
}

macro_rules! classes {
    ($($variant:ident => $name:literal, $train:literal;)*) => {
        /// An object class with a procedural model.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum ObjectClass {
            $($variant,)*
        }

        impl ObjectClass {
            /// Every class, training classes first.
            pub const ALL: &'static [ObjectClass] = &[$(ObjectClass::$variant,)*];

            /// The name used on the command line and in manifests.
            pub fn name(self) -> &'static str {
                match self {
                    $(ObjectClass::$variant => $name,)*
                }
            }

            /// Whether the class is one of the paper's five training classes.
            pub fn is_training(self) -> bool {
                match self {
                    $(ObjectClass::$variant => $train,)*
                }
            }
        }
    };
}

classes! {
    Mug => "mug", true;
    MartiniGlass => "martini-glass", true;
    Eraser => "eraser", true;
    Book => "book", true;
    Pencil => "pencil", true;
    Stapler => "stapler", false;
    DuctTape => "duct-tape", false;
    Keys => "keys", false;
    Marker => "marker", false;
    Screwdriver => "screwdriver", false;
    Toothbrush => "toothbrush", false;
    KnifeCutter => "knife-cutter", false;
    Jug => "jug", false;
    TranslucentBox => "translucent-box", false;
    PowerHorn => "power-horn", false;
    CoiledWire => "coiled-wire", false;
    Cellphone => "cellphone", false;
    WineGlass => "wine-glass", false;
    Bowl => "bowl", false;
    Plate => "plate", false;
    Spoon => "spoon", false;
    Fork => "fork", false;
}

/// The two halves of the paper's Table 1, with the figures the real STAIR 1
/// reached on each (Sec. 6.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Table1Half {
    /// "Objects similar to ones trained on".
    SimilarToTraining,
    /// "Novel objects".
    Novel,
}

impl Table1Half {
    pub const BOTH: [Table1Half; 2] = [Table1Half::SimilarToTraining, Table1Half::Novel];

    pub fn name(self) -> &'static str {
        match self {
            Table1Half::SimilarToTraining => "objects similar to the training classes",
            Table1Half::Novel => "novel objects",
        }
    }

    /// Table 1's overall grasp success rate of this half.
    pub fn paper_success_rate(self) -> f64 {
        match self {
            Table1Half::SimilarToTraining => 0.90,
            Table1Half::Novel => 0.878,
        }
    }

    /// Table 1's overall mean absolute error of this half, centimetres.
    pub fn paper_mean_error_cm(self) -> f64 {
        match self {
            Table1Half::SimilarToTraining => 1.80,
            Table1Half::Novel => 1.86,
        }
    }
}

/// Table 2's overall grasp success rate for unloading the rack (Sec. 6.3).
pub const TABLE2_OVERALL_SUCCESS_RATE: f64 = 0.8;

/// A class name that is not one of [`ObjectClass::ALL`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown object class {name:?}, expected one of: {}", ObjectClass::ALL.iter().map(|c| c.name()).collect::<Vec<_>>().join(", "))]
pub struct UnknownClass {
    pub name: String,
}

impl std::str::FromStr for ObjectClass {
    type Err = UnknownClass;

    /// Case-insensitive; `_` and spaces may stand for `-`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let norm = s.trim().to_ascii_lowercase().replace(['_', ' '], "-");
        ObjectClass::ALL
            .iter()
            .copied()
            .find(|c| c.name() == norm)
            .ok_or_else(|| UnknownClass { name: s.into() })
    }
}

impl std::fmt::Display for ObjectClass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl ObjectClass {
    /// The paper's five training classes (Fig. 3).
    pub const TRAINING: [ObjectClass; 5] = [
        ObjectClass::Mug,
        ObjectClass::MartiniGlass,
        ObjectClass::Eraser,
        ObjectClass::Book,
        ObjectClass::Pencil,
    ];

    /// The novel classes, never used for training.
    pub fn novel() -> impl Iterator<Item = ObjectClass> {
        Self::ALL.iter().copied().filter(|c| !c.is_training())
    }

    /// The half of the paper's Table 1 (STAIR 1 picking objects off a
    /// table, Sec. 6.2) that has a row for this class. `None` for the
    /// classes Table 1 does not test: the martini glass (a training class
    /// only) and the dishware of the dishwasher and kitchen experiments
    /// (Sec. 6.3, 6.5: bowls, plates, spoons and forks).
    pub fn table1_half(self) -> Option<Table1Half> {
        use ObjectClass::*;
        match self {
            // "Mugs, Pens, Wine glass, Books, Eraser/Cellphone".
            Mug | Pencil | WineGlass | Book | Eraser | Cellphone => {
                Some(Table1Half::SimilarToTraining)
            }
            Stapler | DuctTape | Keys | Marker | Screwdriver | Toothbrush | KnifeCutter | Jug
            | TranslucentBox | PowerHorn | CoiledWire => Some(Table1Half::Novel),
            MartiniGlass | Bowl | Plate | Spoon | Fork => None,
        }
    }

    /// The grasp success rate the paper's Table 2 gives this class when
    /// STAIR 1 unloaded it from a dishwasher rack (Sec. 6.3: plates, bowls,
    /// mugs and wine glasses, five trials each); `None` for the others.
    pub fn table2_success_rate(self) -> Option<f64> {
        use ObjectClass::*;
        match self {
            Plate => Some(1.0),
            Bowl => Some(0.8),
            Mug => Some(0.6),
            WineGlass => Some(0.8),
            _ => None,
        }
    }

    /// A random instance: dimensions, proportions, colours and textures
    /// drawn from `rng`.
    pub fn sample(self, rng: &mut impl Rng) -> ObjectModel {
        let draft = match self {
            ObjectClass::Mug => mug(rng),
            ObjectClass::MartiniGlass => martini_glass(rng),
            ObjectClass::Eraser => eraser(rng),
            ObjectClass::Book => book(rng),
            ObjectClass::Pencil => pencil(rng),
            ObjectClass::Stapler => stapler(rng),
            ObjectClass::DuctTape => duct_tape(rng),
            ObjectClass::Keys => keys(rng),
            ObjectClass::Marker => marker(rng),
            ObjectClass::Screwdriver => screwdriver(rng),
            ObjectClass::Toothbrush => toothbrush(rng),
            ObjectClass::KnifeCutter => knife_cutter(rng),
            ObjectClass::Jug => jug(rng),
            ObjectClass::TranslucentBox => translucent_box(rng),
            ObjectClass::PowerHorn => power_horn(rng),
            ObjectClass::CoiledWire => coiled_wire(rng),
            ObjectClass::Cellphone => cellphone(rng),
            ObjectClass::WineGlass => wine_glass(rng),
            ObjectClass::Bowl => bowl(rng),
            ObjectClass::Plate => plate(rng),
            ObjectClass::Spoon => cutlery(rng, false),
            ObjectClass::Fork => cutlery(rng, true),
        };
        draft.finish(self)
    }

    /// [`ObjectClass::sample`] with a ChaCha8 generator seeded from `seed`.
    pub fn sample_seeded(self, seed: u64) -> ObjectModel {
        use rand::SeedableRng;
        self.sample(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed))
    }
}

/// A model under construction: parts as mesh builders (so the whole can
/// still be moved), labels and resting poses in the same frame.
struct Draft {
    parts: Vec<(String, MeshBuilder, Material, f64)>,
    grasps: Vec<GraspLabel>,
    resting: Vec<RestingPose>,
}

impl Draft {
    fn new() -> Self {
        Self {
            parts: Vec::new(),
            grasps: Vec::new(),
            resting: vec![RestingPose::upright()],
        }
    }

    fn part(&mut self, name: &str, mesh: MeshBuilder, material: Material, density: f64) {
        self.parts.push((name.into(), mesh, material, density));
    }

    /// Moves geometry and labels by `iso`.
    fn moved(mut self, iso: &Isometry3<f64>) -> Self {
        self.parts = self
            .parts
            .into_iter()
            .map(|(n, m, mat, d)| (n, m.transform(|p| iso * p), mat, d))
            .collect();
        self.grasps = self.grasps.iter().map(|g| g.transformed(iso)).collect();
        self
    }

    /// A model lying along x built along z (z -> x, x -> -z).
    fn laid_along_x(self) -> Self {
        self.moved(&Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), FRAC_PI_2),
        ))
    }

    fn finish(self, class: ObjectClass) -> ObjectModel {
        ObjectModel {
            name: class.name().into(),
            class: Some(class),
            parts: self
                .parts
                .into_iter()
                .map(|(name, mesh, material, density)| ModelPart {
                    name,
                    mesh: Arc::new(mesh.build()),
                    material,
                    density,
                })
                .collect(),
            grasps: self.grasps,
            resting: self.resting,
            mass: None,
        }
    }
}

// ---------------------------------------------------------------- looks --

fn hsv(h: f64, s: f64, v: f64) -> Rgb {
    let c = font::hsv(h, s, v);
    Rgb::from_srgb8(c[0], c[1], c[2])
}

/// A saturated random colour (plastic toys and tools).
fn bright(rng: &mut impl Rng) -> Rgb {
    hsv(
        rng.gen(),
        rng.gen_range(0.5..0.95),
        rng.gen_range(0.45..0.95),
    )
}

/// Mug and bowl glazes: often white or pastel, sometimes strong.
fn glaze(rng: &mut impl Rng) -> Rgb {
    if rng.gen_bool(0.35) {
        hsv(
            rng.gen(),
            rng.gen_range(0.0..0.08),
            rng.gen_range(0.85..0.97),
        )
    } else {
        hsv(
            rng.gen(),
            rng.gen_range(0.25..0.85),
            rng.gen_range(0.35..0.9),
        )
    }
}

fn plastic(colour: Rgb, rng: &mut impl Rng) -> Material {
    Material::glossy(
        colour,
        rng.gen_range(0.2..0.5),
        rng.gen_range(20.0..60.0),
        rng.gen_range(0.0..0.05),
    )
}

fn ceramic(colour: Rgb, rng: &mut impl Rng) -> Material {
    Material::glossy(
        colour,
        rng.gen_range(0.4..0.8),
        rng.gen_range(50.0..120.0),
        rng.gen_range(0.04..0.12),
    )
}

fn steel(rng: &mut impl Rng) -> Material {
    Material::metal(
        Rgb::grey(rng.gen_range(0.55..0.8)),
        rng.gen_range(0.45..0.7),
    )
}

fn glass(rng: &mut impl Rng) -> Material {
    // Mostly clear with a faint green or blue cast, sometimes tinted.
    let absorption = if rng.gen_bool(0.2) {
        Rgb::new(
            rng.gen_range(0.0..12.0),
            rng.gen_range(0.0..12.0),
            rng.gen_range(0.0..12.0),
        )
    } else {
        Rgb::new(rng.gen_range(0.5..2.0), 0.2, rng.gen_range(0.3..1.5))
    };
    Material::glass(
        rng.gen_range(0.86..0.95),
        rng.gen_range(1.47..1.53),
        absorption,
    )
}

fn noise(a: Rgb, b: Rgb, scale: f32, rng: &mut impl Rng) -> Texture {
    Texture::Noise {
        a,
        b,
        scale,
        seed: rng.gen(),
    }
}

/// Planar mapping on the object's (x, y) plane, `k` texture units per metre.
fn planar_xy(k: f64) -> Mapping {
    Mapping::Planar {
        u_axis: Vector3::new(k, 0.0, 0.0),
        v_axis: Vector3::new(0.0, k, 0.0),
    }
}

fn tilt(axis: Vector3<f64>, angle: f64, weight: f64) -> RestingPose {
    RestingPose::about(axis, angle, weight)
}

// ------------------------------------------------------ training classes --

/// Handle as an elliptical arc in the xz plane bulging to +x from `x0`,
/// between heights z_bot and z_top.
fn handle_path(x0: f64, reach: f64, z_bot: f64, z_top: f64, n: usize) -> Vec<Point3<f64>> {
    let zc = (z_bot + z_top) / 2.0;
    let hv = (z_top - z_bot) / 2.0;
    (0..=n)
        .map(|i| {
            let th = FRAC_PI_2 - PI * i as f64 / n as f64;
            Point3::new(x0 + reach * th.cos(), 0.0, zc + hv * th.sin())
        })
        .collect()
}

/// The label on a handle from `handle_path`: the middle of its outer bar.
fn handle_label(x0: f64, reach: f64, z_bot: f64, z_top: f64, radius: f64) -> GraspLabel {
    let zc = (z_bot + z_top) / 2.0;
    let hv = (z_top - z_bot) / 2.0;
    let th = 25f64.to_radians();
    GraspLabel::round(
        Point3::new(x0 + reach * th.cos(), 0.0, zc - hv * th.sin()),
        Point3::new(x0 + reach * th.cos(), 0.0, zc + hv * th.sin()),
        radius,
        -Vector3::x(),
    )
}

fn mug(rng: &mut impl Rng) -> Draft {
    let r = rng.gen_range(0.033..0.05);
    let h = rng.gen_range(0.075..0.115);
    let t = rng.gen_range(0.003..0.005);
    let b = 0.007;
    let mut profile = vec![
        [0.0, 0.0],
        [r - 0.004, 0.0],
        [r - 0.0005, 0.002],
        [r, 0.005],
    ];
    // Rounded rim.
    for k in 0..=6 {
        let a = PI * k as f64 / 6.0;
        profile.push([
            r - t / 2.0 + t / 2.0 * a.cos(),
            h - t / 2.0 + t / 2.0 * a.sin(),
        ]);
    }
    profile.extend([[r - t, b + 0.002], [r - t - 0.002, b], [0.0, b]]);
    let colour = glaze(rng);
    let mut body_mat = ceramic(colour, rng);
    if rng.gen_bool(0.3) {
        // Horizontal bands of a second colour.
        body_mat = body_mat.with_texture(
            Texture::Stripes {
                a: colour,
                b: glaze(rng),
                scale: 1.0,
                duty: rng.gen_range(0.15..0.5),
            },
            Mapping::Planar {
                u_axis: Vector3::new(0.0, 0.0, rng.gen_range(8.0..30.0)),
                v_axis: Vector3::zeros(),
            },
        );
    }
    let mut d = Draft::new();
    d.part(
        "body",
        meshgen::lathe(&profile, 64, false),
        body_mat.clone(),
        density::CERAMIC,
    );
    let rh = rng.gen_range(0.004..0.0065);
    let reach = rng.gen_range(0.022..0.034);
    let z_bot = h * rng.gen_range(0.18..0.3);
    let z_top = h * rng.gen_range(0.72..0.86);
    // Start inside the wall so the handle is joined to the body.
    let x0 = r - t / 2.0;
    let path = handle_path(x0, reach, z_bot, z_top, 24);
    let mut handle_mat = body_mat;
    handle_mat.texture = Texture::Solid(colour);
    d.part(
        "handle",
        meshgen::tube(&path, |_| rh, 20),
        handle_mat,
        density::CERAMIC,
    );
    d.grasps.push(handle_label(x0, reach, z_bot, z_top, rh));
    d.resting = vec![RestingPose::upright(), tilt(Vector3::x(), PI, 0.15)];
    d.resting[0].weight = 0.85;
    d
}

/// A glass of revolution: foot, stem, bowl profile (outer then inner).
#[allow(clippy::too_many_arguments)]
fn stemware_profile(
    foot_r: f64,
    foot_t: f64,
    stem_r: f64,
    stem_h: f64,
    bowl: &[[f64; 2]],
    wall: f64,
) -> Vec<[f64; 2]> {
    let z_s = foot_t + stem_h;
    let mut p = vec![
        [0.0, 0.0],
        [foot_r - 0.002, 0.0],
        [foot_r, foot_t * 0.5],
        [foot_r - 0.003, foot_t],
        [stem_r * 2.5, foot_t + 0.002],
        [stem_r * 1.3, foot_t + 0.006],
        [stem_r, foot_t + 0.012],
        [stem_r, z_s - 0.006],
        [stem_r * 1.4, z_s],
    ];
    // Outer bowl (radius, height above the stem top), then the rim, then the
    // inner bowl offset inwards by the wall.
    p.extend(bowl.iter().map(|q| [q[0], z_s + q[1]]));
    let rim = bowl[bowl.len() - 1];
    p.push([rim[0] - wall * 0.5, z_s + rim[1] + wall * 0.4]);
    p.push([rim[0] - wall, z_s + rim[1]]);
    p.extend(
        bowl.iter()
            .rev()
            .skip(1)
            .filter(|q| q[0] > wall * 2.0)
            .map(|q| [q[0] - wall, z_s + q[1] + wall * 1.2]),
    );
    p.push([0.0, z_s + bowl[0][1] + wall * 2.0]);
    p
}

fn martini_glass(rng: &mut impl Rng) -> Draft {
    let foot_r = rng.gen_range(0.033..0.045);
    let foot_t = 0.004;
    let stem_r = rng.gen_range(0.0035..0.005);
    let stem_h = rng.gen_range(0.06..0.09);
    let top_r = rng.gen_range(0.05..0.066);
    let bowl_h = rng.gen_range(0.045..0.07);
    let wall = 0.002;
    let bowl: Vec<[f64; 2]> = (0..=8)
        .map(|k| {
            let s = k as f64 / 8.0;
            [
                stem_r * 1.4 + (top_r - stem_r * 1.4) * s,
                0.003 + bowl_h * s,
            ]
        })
        .collect();
    let profile = stemware_profile(foot_r, foot_t, stem_r, stem_h, &bowl, wall);
    let mut d = Draft::new();
    d.part(
        "glass",
        meshgen::lathe(&profile, 64, false),
        glass(rng),
        density::GLASS,
    );
    let z0 = foot_t + 0.012;
    let z1 = foot_t + stem_h - 0.006;
    let span = z1 - z0;
    d.grasps.push(GraspLabel::round(
        Point3::new(0.0, 0.0, z0 + 0.3 * span),
        Point3::new(0.0, 0.0, z0 + 0.7 * span),
        stem_r,
        -Vector3::x(),
    ));
    d.resting = vec![
        RestingPose {
            weight: 0.7,
            ..RestingPose::upright()
        },
        tilt(Vector3::x(), PI, 0.2),
        tilt(Vector3::x(), FRAC_PI_2, 0.1),
    ];
    d
}

fn eraser(rng: &mut impl Rng) -> Draft {
    let l = rng.gen_range(0.11..0.16);
    let w = rng.gen_range(0.045..0.062);
    let felt = rng.gen_range(0.006..0.012);
    let hb = rng.gen_range(0.015..0.03);
    let mut d = Draft::new();
    let felt_mat = Material::matte(Rgb::BLACK).with_texture(
        noise(
            Rgb::grey(rng.gen_range(0.02..0.06)),
            Rgb::grey(rng.gen_range(0.1..0.2)),
            400.0,
            rng,
        ),
        planar_xy(1.0),
    );
    d.part(
        "felt",
        meshgen::rounded_box(Vector3::new(l / 2.0, w / 2.0, felt / 2.0), 0.0015, 2)
            .transform(|p| p + Vector3::new(0.0, 0.0, felt / 2.0)),
        felt_mat,
        density::FELT,
    );
    let body = bright(rng);
    let round = rng.gen_range(0.004..(hb / 2.0f64).min(0.012));
    let mut body_mat = plastic(body, rng);
    if rng.gen_bool(0.4) {
        // A two-tone body: a light top, a coloured band (planar z stripes).
        body_mat = body_mat.with_texture(
            Texture::Stripes {
                a: body,
                b: hsv(rng.gen(), 0.05, 0.95),
                scale: 1.0,
                duty: 0.5,
            },
            Mapping::Planar {
                u_axis: Vector3::new(0.0, 0.0, 1.0 / hb),
                v_axis: Vector3::zeros(),
            },
        );
    }
    let inset = rng.gen_range(0.0..0.004);
    d.part(
        "body",
        meshgen::rounded_box(
            Vector3::new(l / 2.0 - inset, w / 2.0 - inset, hb / 2.0 + 0.001),
            round,
            4,
        )
        .transform(|p| p + Vector3::new(0.0, 0.0, felt + hb / 2.0 - 0.001)),
        body_mat,
        density::PLASTIC,
    );
    let zc = felt + hb / 2.0;
    d.grasps.push(GraspLabel::segment(
        Point3::new(-l / 6.0, 0.0, zc),
        Point3::new(l / 6.0, 0.0, zc),
        w / 2.0,
        -Vector3::z(),
        Vector3::y(),
    ));
    d.resting = vec![
        RestingPose {
            weight: 0.8,
            ..RestingPose::upright()
        },
        tilt(Vector3::x(), PI, 0.2),
    ];
    d
}

fn book(rng: &mut impl Rng) -> Draft {
    let l = rng.gen_range(0.15..0.28); // along y (spine length)
    let w = l * rng.gen_range(0.62..0.8); // along x
    let t = rng.gen_range(0.012..0.05); // thickness, z
    let c = 0.0025; // board thickness
    let over = 0.003; // boards overhang the pages
    let cover_colour = bright(rng);
    let texels_w = 128;
    let texels_h = ((texels_w as f64) * l / w).round() as u32;
    let cover_img = font::book_cover(rng, texels_w, texels_h);
    // TextureImage::from_rgb_image only fails on empty images; the cover
    // always has texels, but fall back to its plain colour rather than panic.
    let cover_tex = TextureImage::from_rgb_image(&cover_img)
        .map(|t| Texture::Image(Arc::new(t)))
        .unwrap_or(Texture::Solid(cover_colour));
    let avg = cover_tex.mean_colour();
    let gloss = rng.gen_range(0.15..0.35);
    let board = || Material::glossy(avg, gloss, 30.0, 0.02);
    let mut d = Draft::new();
    // Front (top) board carries the printed cover.
    d.part(
        "front cover",
        meshgen::rounded_box(Vector3::new(w / 2.0, l / 2.0, c / 2.0), 0.0006, 1)
            .transform(|p| p + Vector3::new(0.0, 0.0, t - c / 2.0)),
        board().with_texture(cover_tex, Mapping::Uv),
        density::CARDBOARD,
    );
    d.part(
        "back cover",
        meshgen::rounded_box(Vector3::new(w / 2.0, l / 2.0, c / 2.0), 0.0006, 1)
            .transform(|p| p + Vector3::new(0.0, 0.0, c / 2.0)),
        board(),
        density::CARDBOARD,
    );
    d.part(
        "spine",
        meshgen::rounded_box(Vector3::new(c / 2.0, l / 2.0, t / 2.0), 0.001, 2)
            .transform(|p| p + Vector3::new(-w / 2.0 + c / 2.0, 0.0, t / 2.0)),
        board(),
        density::CARDBOARD,
    );
    let paper = hsv(
        rng.gen_range(0.08..0.15),
        rng.gen_range(0.03..0.15),
        rng.gen_range(0.85..0.97),
    );
    let pages_mat = Material::matte(paper).with_texture(
        Texture::Noise {
            a: paper,
            b: paper * 0.8,
            scale: 1.0,
            seed: rng.gen(),
        },
        // Fine variation across z, coarse along the edges: page lines.
        Mapping::Planar {
            u_axis: Vector3::new(0.0, 0.0, 1500.0),
            v_axis: Vector3::new(20.0, 20.0, 0.0),
        },
    );
    let pw = w - c - over;
    d.part(
        "pages",
        meshgen::rounded_box(Vector3::new(pw / 2.0, l / 2.0 - over, t / 2.0 - c), 0.0, 0)
            .transform(|p| p + Vector3::new(-w / 2.0 + c + pw / 2.0, 0.0, t / 2.0)),
        pages_mat,
        density::PAPER,
    );
    // A closed book is grasped at an edge, the fingers closing across its
    // thickness (Appendix): the middle third of each edge, the fore-edge
    // (opposite the spine) first, then the head and tail, then the spine.
    // Every edge is labelled so that a 5-dof arm, which can hold its hand
    // level only pointing away from its base, has an edge facing it
    // whatever the book's yaw.
    let (x, y) = (w / 2.0 - t / 2.0, l / 2.0 - t / 2.0);
    let edges = [
        ([x, -l / 6.0], [x, l / 6.0], -Vector3::x()),
        ([-w / 6.0, y], [w / 6.0, y], -Vector3::y()),
        ([-w / 6.0, -y], [w / 6.0, -y], Vector3::y()),
        ([-x, -l / 6.0], [-x, l / 6.0], Vector3::x()),
    ];
    for ([ax, ay], [bx, by], approach) in edges {
        d.grasps.push(GraspLabel::segment(
            Point3::new(ax, ay, t / 2.0),
            Point3::new(bx, by, t / 2.0),
            t / 2.0,
            approach,
            Vector3::z(),
        ));
    }
    d.resting = vec![
        RestingPose {
            weight: 0.6,
            ..RestingPose::upright()
        },
        tilt(Vector3::x(), PI, 0.25),
        // Standing on its tail (bottom edge, -y) like on a shelf.
        tilt(Vector3::x(), FRAC_PI_2, 0.15),
    ];
    d
}

fn pencil(rng: &mut impl Rng) -> Draft {
    let len = rng.gen_range(0.1..0.19);
    let rc = 0.0040; // hexagon circumradius: 7 mm across flats
    let apothem = rc * (PI / 6.0).cos();
    let eraser_len = rng.gen_range(0.006..0.01);
    let ferrule_len = 0.008;
    let cone_len = rng.gen_range(0.015..0.022);
    let lead_len = 0.004;
    let z_body0 = eraser_len + ferrule_len;
    let z_body1 = len - cone_len;
    let mut d = Draft::new();
    let paint = if rng.gen_bool(0.5) {
        hsv(
            rng.gen_range(0.11..0.15),
            rng.gen_range(0.75..0.95),
            rng.gen_range(0.85..1.0),
        )
    } else {
        bright(rng)
    };
    // Flat faces at ±30° from the corners: a face towards +x, which points
    // down once the pencil lies along x.
    d.part(
        "body",
        meshgen::prism(&meshgen::regular_polygon(6, rc, PI / 6.0), z_body0, z_body1),
        Material::glossy(paint, rng.gen_range(0.3..0.6), 50.0, 0.03),
        density::WOOD,
    );
    let wood = Material::matte(Rgb::from_srgb8(222, 184, 135)).with_texture(
        noise(
            Rgb::from_srgb8(230, 195, 150),
            Rgb::from_srgb8(190, 150, 105),
            900.0,
            rng,
        ),
        Mapping::Uv,
    );
    d.part(
        "tip",
        meshgen::lathe(
            &[
                [0.0, z_body1],
                [apothem * 0.98, z_body1],
                [0.0011, len - lead_len],
                [0.0, len - lead_len],
            ],
            24,
            false,
        ),
        wood,
        density::WOOD,
    );
    d.part(
        "lead",
        meshgen::lathe(
            &[
                [0.0, len - lead_len],
                [0.0011, len - lead_len],
                [0.0002, len],
                [0.0, len],
            ],
            16,
            false,
        ),
        Material::glossy(Rgb::grey(0.05), 0.5, 40.0, 0.05),
        density::GRAPHITE,
    );
    let metal = if rng.gen_bool(0.5) {
        Rgb::from_srgb8(200, 170, 90)
    } else {
        Rgb::grey(0.75)
    };
    d.part(
        "ferrule",
        meshgen::cylinder(apothem * 1.02, eraser_len, z_body0, 24),
        Material::metal(metal, 0.5),
        density::BRASS,
    );
    d.part(
        "eraser",
        meshgen::lathe(
            &[
                [0.0, 0.0],
                [apothem * 0.8, 0.0],
                [apothem * 0.95, 0.0015],
                [apothem * 0.95, eraser_len],
                [0.0, eraser_len],
            ],
            24,
            false,
        ),
        Material::matte(hsv(rng.gen_range(0.95..1.0), rng.gen_range(0.3..0.5), 0.9)),
        density::RUBBER,
    );
    d.grasps.push(GraspLabel::round(
        Point3::new(0.0, 0.0, len / 2.0 - 0.1 * len),
        Point3::new(0.0, 0.0, len / 2.0 + 0.1 * len),
        apothem,
        Vector3::x(), // after laying along x this becomes -z: from above
    ));
    let d = d
        .laid_along_x()
        .moved(&Isometry3::translation(-len / 2.0, 0.0, apothem));
    Draft {
        resting: (0..6)
            .map(|k| tilt(Vector3::x(), k as f64 * PI / 3.0, 1.0))
            .collect(),
        ..d
    }
}

// --------------------------------------------------------- novel classes --

/// Longest chord [`all_round`] lays round a ring: chords of 2 cm cut
/// inside the circle by at most 1 mm for the 5 cm radius of a large roll.
const RING_CHORD_M: f64 = 0.02;

/// Fewest chords round a ring: 24 keep each chord's closing direction
/// within 7.5 degrees of the radius at its ends.
const RING_MIN_CHORDS: usize = 24;

/// A label on a part round about the object's vertical axis, then the same
/// label at every other azimuth ([`GraspLabel::around_z`]): any azimuth of
/// a tape roll's wall, a coil, a bowl's or a plate's rim is grasped alike, so the
/// whole ring is the grasp region the demo measures its error against.
/// The labelled azimuth stays first.
fn all_round(label: GraspLabel) -> Vec<GraspLabel> {
    let c = label.centre();
    let circumference = 2.0 * PI * c.x.hypot(c.y);
    let segments = ((circumference / RING_CHORD_M).ceil() as usize).max(RING_MIN_CHORDS);
    std::iter::once(label.clone())
        .chain(label.around_z(segments).into_iter().skip(1))
        .collect()
}

/// A label for grasping a flat-ish object across its width (y) from above.
fn across_width(x0: f64, x1: f64, z: f64, half_width: f64) -> GraspLabel {
    GraspLabel::segment(
        Point3::new(x0, 0.0, z),
        Point3::new(x1, 0.0, z),
        half_width,
        -Vector3::z(),
        Vector3::y(),
    )
}

fn stapler(rng: &mut impl Rng) -> Draft {
    let l = rng.gen_range(0.12..0.18);
    let w = rng.gen_range(0.032..0.045);
    let base_h = 0.012;
    let top_h = rng.gen_range(0.016..0.022);
    let colour = if rng.gen_bool(0.5) {
        Rgb::grey(0.04)
    } else {
        bright(rng)
    };
    let mut d = Draft::new();
    d.part(
        "base",
        meshgen::rounded_box(Vector3::new(l / 2.0, w / 2.0, base_h / 2.0), 0.004, 3)
            .transform(|p| p + Vector3::new(0.0, 0.0, base_h / 2.0)),
        plastic(Rgb::grey(0.08), rng),
        density::STEEL * 0.3,
    );
    let gap = 0.004;
    d.part(
        "arm",
        meshgen::rounded_box(Vector3::new(l * 0.47, w * 0.45, top_h / 2.0), 0.006, 3)
            .transform(|p| p + Vector3::new(l * 0.02, 0.0, base_h + gap + top_h / 2.0)),
        plastic(colour, rng),
        density::PLASTIC * 2.0,
    );
    d.part(
        "hinge",
        meshgen::moved(
            meshgen::cylinder(0.007, -w * 0.42, w * 0.42, 16),
            Vector3::x_axis(),
            FRAC_PI_2,
            Vector3::new(-l / 2.0 + 0.01, 0.0, base_h + 0.003),
        ),
        steel(rng),
        density::STEEL,
    );
    d.grasps.push(across_width(
        -l / 6.0,
        l / 6.0,
        (base_h + gap + top_h) / 2.0,
        w / 2.0,
    ));
    d
}

fn duct_tape(rng: &mut impl Rng) -> Draft {
    let ro = rng.gen_range(0.048..0.062);
    let ri = 0.038;
    let core = 0.004;
    let h = rng.gen_range(0.045..0.05);
    let mut d = Draft::new();
    let grey = if rng.gen_bool(0.7) {
        Rgb::grey(rng.gen_range(0.45..0.65))
    } else {
        bright(rng)
    };
    d.part(
        "tape",
        meshgen::lathe(
            &[[ri + core, 0.0], [ro, 0.0], [ro, h], [ri + core, h]],
            64,
            true,
        ),
        Material::glossy(grey, 0.4, 25.0, 0.05)
            .with_texture(noise(grey, grey * 0.8, 300.0, rng), planar_xy(1.0)),
        density::TAPE,
    );
    d.part(
        "core",
        meshgen::lathe(
            &[
                [ri, 0.0005],
                [ri + core + 0.0002, 0.0005],
                [ri + core + 0.0002, h - 0.0005],
                [ri, h - 0.0005],
            ],
            64,
            true,
        ),
        Material::matte(Rgb::from_srgb8(160, 120, 80)),
        density::CARDBOARD,
    );
    // Near the top of the wall: fingers inside and outside the roll.
    let rm = (ri + ro) / 2.0;
    let half_wall = (ro - ri) / 2.0;
    d.grasps.extend(all_round(GraspLabel::segment(
        Point3::new(rm, 0.0, h - half_wall),
        Point3::new(rm, 0.0, h - half_wall),
        half_wall,
        -Vector3::z(),
        Vector3::x(),
    )));
    d.resting = vec![
        RestingPose {
            weight: 0.8,
            ..RestingPose::upright()
        },
        tilt(Vector3::x(), FRAC_PI_2, 0.2),
    ];
    d
}

fn keys(rng: &mut impl Rng) -> Draft {
    let mut d = Draft::new();
    let ring_r = rng.gen_range(0.011..0.015);
    let wire = 0.0012;
    let ring_profile: Vec<[f64; 2]> = (0..12)
        .map(|k| {
            let a = TAU * k as f64 / 12.0;
            [ring_r + wire * a.cos(), wire + wire * a.sin()]
        })
        .collect();
    d.part(
        "ring",
        meshgen::lathe(&ring_profile, 32, true),
        steel(rng),
        density::STEEL,
    );
    let n = rng.gen_range(2..=3);
    let t = 0.002;
    let mut first_head = None;
    for k in 0..n {
        let ang = -0.6 + 1.2 * k as f64 / (n - 1).max(1) as f64 + rng.gen_range(-0.15..0.15);
        let dir = Vector3::new(ang.cos(), ang.sin(), 0.0);
        let head_r = rng.gen_range(0.01..0.013);
        let blade_l = rng.gen_range(0.03..0.045);
        let c_head = Point3::from(dir * (ring_r + head_r * 0.8));
        let brass = rng.gen_bool(0.5);
        let mat = if brass {
            Material::metal(Rgb::from_srgb8(205, 170, 95), 0.5)
        } else {
            steel(rng)
        };
        let z = wire * 2.0 + t / 2.0 + k as f64 * 0.0001;
        let rot = |p: Point3<f64>| {
            let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), ang);
            q * p
        };
        let head = meshgen::lathe(
            &[
                [0.0, -t / 2.0],
                [head_r, -t / 2.0],
                [head_r, t / 2.0],
                [0.0, t / 2.0],
            ],
            24,
            false,
        )
        .transform(|p| Point3::new(p.x, p.y * 0.85, p.z))
        .transform(rot)
        .transform(|p| p + c_head.coords + Vector3::new(0.0, 0.0, z));
        d.part(
            "key head",
            head,
            mat.clone(),
            if brass {
                density::BRASS
            } else {
                density::STEEL
            },
        );
        let bw = 0.0075;
        let blade = meshgen::rounded_box(Vector3::new(blade_l / 2.0, bw / 2.0, t * 0.4), 0.0005, 1)
            .transform(|p| p + Vector3::new(ring_r + head_r * 1.6 + blade_l / 2.0, 0.0, z))
            .transform(|p| {
                let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), ang);
                q * p
            });
        d.part(
            "key blade",
            blade,
            mat,
            if brass {
                density::BRASS
            } else {
                density::STEEL
            },
        );
        first_head.get_or_insert((c_head + Vector3::new(0.0, 0.0, z), dir, head_r));
    }
    if let Some((c, dir, r)) = first_head {
        let across = Vector3::new(-dir.y, dir.x, 0.0);
        d.grasps
            .push(GraspLabel::segment(c, c, r * 0.85, -Vector3::z(), across));
    }
    d
}

fn marker(rng: &mut impl Rng) -> Draft {
    let len = rng.gen_range(0.12..0.14);
    let r = rng.gen_range(0.0075..0.0095);
    let cap_len = rng.gen_range(0.035..0.05);
    let colour = bright(rng);
    let mut d = Draft::new();
    d.part(
        "barrel",
        meshgen::lathe(
            &[
                [0.0, 0.0],
                [r * 0.9, 0.0],
                [r, 0.002],
                [r, len - cap_len],
                [0.0, len - cap_len],
            ],
            32,
            false,
        ),
        plastic(hsv(0.0, 0.0, rng.gen_range(0.85..0.97)), rng),
        density::PLASTIC,
    );
    d.part(
        "cap",
        meshgen::lathe(
            &[
                [0.0, len - cap_len - 0.001],
                [r * 1.08, len - cap_len - 0.001],
                [r * 1.08, len - 0.004],
                [r * 0.8, len],
                [0.0, len],
            ],
            32,
            false,
        ),
        plastic(colour, rng),
        density::PLASTIC,
    );
    d.grasps.push(GraspLabel::round(
        Point3::new(0.0, 0.0, len * 0.4),
        Point3::new(0.0, 0.0, len * 0.6),
        r,
        Vector3::x(),
    ));
    let mut d = d
        .laid_along_x()
        .moved(&Isometry3::translation(-len / 2.0, 0.0, r * 1.08));
    d.resting = vec![RestingPose::upright()];
    d
}

fn screwdriver(rng: &mut impl Rng) -> Draft {
    let hl = rng.gen_range(0.08..0.11);
    let hr = rng.gen_range(0.011..0.016);
    let sl = rng.gen_range(0.07..0.13);
    let sr = rng.gen_range(0.0025..0.0035);
    let mut d = Draft::new();
    let mut profile = vec![[0.0, 0.0], [hr * 0.7, 0.0], [hr * 0.95, 0.006]];
    for k in 0..=6 {
        let s = k as f64 / 6.0;
        profile.push([hr * (1.0 - 0.12 * (s * PI).sin()), 0.01 + (hl - 0.025) * s]);
    }
    profile.extend([[hr * 0.6, hl - 0.004], [sr * 1.8, hl], [0.0, hl]]);
    let colour = bright(rng);
    d.part(
        "handle",
        meshgen::lathe(&profile, 32, false),
        plastic(colour, rng),
        density::PLASTIC,
    );
    d.part(
        "shaft",
        meshgen::cylinder(sr, hl - 0.002, hl + sl, 16),
        steel(rng),
        density::STEEL,
    );
    d.part(
        "tip",
        meshgen::rounded_box(Vector3::new(sr * 1.1, sr * 0.35, 0.005), 0.0, 0)
            .transform(|p| p + Vector3::new(0.0, 0.0, hl + sl + 0.004)),
        steel(rng),
        density::STEEL,
    );
    d.grasps.push(GraspLabel::round(
        Point3::new(0.0, 0.0, hl * 0.35),
        Point3::new(0.0, 0.0, hl * 0.65),
        hr,
        Vector3::x(),
    ));
    let total = hl + sl + 0.009;
    d.laid_along_x()
        .moved(&Isometry3::translation(-total / 2.0, 0.0, hr))
}

fn toothbrush(rng: &mut impl Rng) -> Draft {
    let len = rng.gen_range(0.16..0.19);
    let mut d = Draft::new();
    let path: Vec<Point3<f64>> = (0..=24)
        .map(|k| {
            let s = k as f64 / 24.0;
            Point3::new(s * (len - 0.03), 0.0, 0.006 * (s * PI).sin())
        })
        .collect();
    let handle = meshgen::tube(&path, |s| 0.0065 - 0.003 * s.powi(2), 16)
        .transform(|p| Point3::new(p.x, p.y, p.z * 0.75 + 0.0045));
    let colour = bright(rng);
    d.part("handle", handle, plastic(colour, rng), density::PLASTIC);
    let hx = len - 0.03 + 0.012;
    d.part(
        "head",
        meshgen::rounded_box(Vector3::new(0.015, 0.0055, 0.0025), 0.002, 2)
            .transform(|p| p + Vector3::new(hx, 0.0, 0.0045)),
        plastic(colour, rng),
        density::PLASTIC,
    );
    let bristle = if rng.gen_bool(0.5) {
        Rgb::grey(0.92)
    } else {
        hsv(rng.gen(), 0.5, 0.9)
    };
    d.part(
        "bristles",
        meshgen::rounded_box(Vector3::new(0.013, 0.0048, 0.005), 0.001, 1)
            .transform(|p| p + Vector3::new(hx, 0.0, 0.0115)),
        Material::matte(bristle)
            .with_texture(noise(bristle, bristle * 0.7, 1500.0, rng), planar_xy(1.0)),
        density::PLASTIC * 0.3,
    );
    let xm = (len - 0.03) * 0.35;
    d.grasps.push(GraspLabel::round(
        Point3::new(xm - 0.015, 0.0, 0.006),
        Point3::new(xm + 0.015, 0.0, 0.006),
        0.005,
        -Vector3::z(),
    ));
    d.moved(&Isometry3::translation(-len / 2.0 + 0.015, 0.0, 0.0))
}

fn knife_cutter(rng: &mut impl Rng) -> Draft {
    let l = rng.gen_range(0.13..0.16);
    let w = rng.gen_range(0.022..0.028);
    let h = rng.gen_range(0.011..0.015);
    let colour = if rng.gen_bool(0.5) {
        hsv(rng.gen_range(0.1..0.16), 0.9, 0.95)
    } else {
        bright(rng)
    };
    let mut d = Draft::new();
    d.part(
        "body",
        meshgen::rounded_box(Vector3::new(l / 2.0, w / 2.0, h / 2.0), 0.004, 3)
            .transform(|p| p + Vector3::new(0.0, 0.0, h / 2.0)),
        plastic(colour, rng),
        density::PLASTIC,
    );
    let bl = rng.gen_range(0.012..0.022);
    d.part(
        "blade",
        meshgen::prism(
            &[
                [0.0, -0.0045],
                [bl, -0.0045],
                [bl + 0.006, 0.0045],
                [0.0, 0.0045],
            ],
            -0.0003,
            0.0003,
        )
        .transform(|p| Point3::new(p.x + l / 2.0 - 0.004, p.z, p.y + h / 2.0)),
        Material::metal(Rgb::grey(0.8), 0.7),
        density::STEEL,
    );
    d.part(
        "slider",
        meshgen::rounded_box(Vector3::new(0.008, 0.005, 0.002), 0.001, 1)
            .transform(|p| p + Vector3::new(l * 0.15, 0.0, h + 0.0015)),
        plastic(Rgb::grey(0.1), rng),
        density::PLASTIC,
    );
    d.grasps
        .push(across_width(-l / 5.0, l / 5.0, h / 2.0, w / 2.0));
    d
}

fn jug(rng: &mut impl Rng) -> Draft {
    let r = rng.gen_range(0.055..0.075);
    let h = rng.gen_range(0.15..0.22);
    let neck = r * rng.gen_range(0.55..0.75);
    let t = 0.004;
    let mut profile = vec![[0.0, 0.0], [r - 0.006, 0.0], [r, 0.008]];
    for k in 0..=8 {
        let s = k as f64 / 8.0;
        let rr = r + (neck - r) * (0.5 - 0.5 * (s * PI).cos());
        profile.push([rr, 0.015 + (h * 0.85 - 0.015) * s]);
    }
    profile.extend([
        [neck * 1.08, h * 0.95],
        [neck * 1.12, h],
        [neck * 1.12 - t, h],
        [neck * 1.08 - t, h * 0.95 - t],
        [neck - t, h * 0.85],
        [r - t, h * 0.4],
        [r - t - 0.004, t + 0.002],
        [0.0, t + 0.002],
    ]);
    let colour = if rng.gen_bool(0.5) {
        glaze(rng)
    } else {
        bright(rng)
    };
    let mat = ceramic(colour, rng);
    let mut d = Draft::new();
    d.part(
        "body",
        meshgen::lathe(&profile, 48, false),
        mat.clone(),
        density::CERAMIC,
    );
    let rh = rng.gen_range(0.006..0.009);
    let z_bot = h * 0.35;
    let z_top = h * 0.88;
    // The handle runs from the neck down to the belly; start it inside the
    // body at both ends.
    let x0 = neck * 0.95;
    let reach = r - neck + rng.gen_range(0.025..0.035);
    let path = handle_path(x0, reach, z_bot, z_top, 28);
    d.part(
        "handle",
        meshgen::tube(&path, |_| rh, 20),
        mat,
        density::CERAMIC,
    );
    d.grasps.push(handle_label(x0, reach, z_bot, z_top, rh));
    d
}

fn translucent_box(rng: &mut impl Rng) -> Draft {
    // A small storage or pencil box: narrower than the Katana's 7.5 cm
    // opening across its width, as the paper's box was (STAIR 1 picked it
    // in 3 of 4 trials, Table 1).
    let l = rng.gen_range(0.12..0.2);
    let w = rng.gen_range(0.045..0.065);
    let h = rng.gen_range(0.04..0.08);
    let wall = 0.002;
    let outer = meshgen::rounded_box(Vector3::new(l / 2.0, w / 2.0, h / 2.0), 0.006, 3);
    let mut inner = meshgen::rounded_box(
        Vector3::new(l / 2.0 - wall, w / 2.0 - wall, h / 2.0 - wall),
        0.004,
        3,
    );
    // The cavity's surface faces into the cavity: flip its winding.
    for t in &mut inner.triangles {
        t.swap(1, 2);
    }
    let mut shell = outer;
    shell.append(&inner);
    let shell = shell.transform(|p| p + Vector3::new(0.0, 0.0, h / 2.0));
    let tint = Rgb::new(
        rng.gen_range(0.0..6.0),
        rng.gen_range(0.0..6.0),
        rng.gen_range(0.0..6.0),
    );
    let mut mat = Material::glass(rng.gen_range(0.55..0.8), 1.49, tint);
    mat.texture = Texture::Solid(hsv(rng.gen(), 0.1, 0.9));
    mat.specular = 0.6;
    mat.shininess = 80.0;
    let mut d = Draft::new();
    d.part("shell", shell, mat, density::PLASTIC);
    let z = (h / 2.0).max(h - w / 2.0);
    d.grasps.push(across_width(-l / 8.0, l / 8.0, z, w / 2.0));
    d
}

fn power_horn(rng: &mut impl Rng) -> Draft {
    let bend = rng.gen_range(0.1..0.14);
    let sweep = rng.gen_range(1.4..2.0);
    let r_tip = rng.gen_range(0.008..0.012);
    let r_mouth = rng.gen_range(0.03..0.04);
    let path = meshgen::arc(
        Point3::origin(),
        Vector3::x(),
        Vector3::y(),
        bend,
        0.0,
        sweep,
        32,
    );
    let radius = move |s: f64| r_tip + (r_mouth - r_tip) * s.powf(1.6);
    let horn = Rgb::from_srgb8(
        rng.gen_range(200..235),
        rng.gen_range(180..215),
        rng.gen_range(140..180),
    );
    let mut d = Draft::new();
    d.part(
        "horn",
        meshgen::tube(&path, radius, 28),
        Material::glossy(horn, 0.35, 30.0, 0.03)
            .with_texture(noise(horn, horn * 0.7, 60.0, rng), Mapping::Uv),
        density::HOLLOW_HORN,
    );
    // Brass caps at both ends.
    let cap = |p: Point3<f64>, dir: Vector3<f64>, r: f64| {
        let q = UnitQuaternion::rotation_between(&Vector3::z(), &dir)
            .unwrap_or_else(UnitQuaternion::identity);
        meshgen::cylinder(r, -0.004, 0.004, 24).transform(move |v| p + q * v.coords)
    };
    let end = path[path.len() - 1];
    let end_dir = Vector3::new(-sweep.sin(), sweep.cos(), 0.0);
    let brass = Material::metal(Rgb::from_srgb8(200, 165, 90), 0.45);
    d.part(
        "mouth cap",
        cap(end, end_dir, r_mouth * 1.05),
        brass.clone(),
        density::BRASS_FACED_PLUG,
    );
    d.part(
        "tip cap",
        cap(path[0], Vector3::y(), r_tip * 1.1),
        brass,
        density::BRASS_FACED_PLUG,
    );
    let mid = sweep / 2.0;
    let c = Point3::new(bend * mid.cos(), bend * mid.sin(), 0.0);
    let tangent = Vector3::new(-mid.sin(), mid.cos(), 0.0);
    let r = radius(0.5);
    d.grasps.push(GraspLabel::round(
        c - tangent * 0.012,
        c + tangent * 0.012,
        r,
        -Vector3::z(),
    ));
    // Lie on the table: lift by the mouth radius (the thickest part).
    d.moved(&Isometry3::translation(
        -bend * 0.5,
        -bend * 0.5,
        r_mouth * 1.05,
    ))
}

fn coiled_wire(rng: &mut impl Rng) -> Draft {
    let rc = rng.gen_range(0.05..0.08);
    let rw = rng.gen_range(0.0025..0.0035);
    let turns = rng.gen_range(3..=5) as f64;
    let n = (turns * 48.0) as usize;
    let phase = rng.gen_range(0.0..TAU);
    let wobble = rng.gen_range(0.002..0.006);
    // A loose helix: each turn sits on the one below (pitch just over the
    // wire's diameter) and wanders a little in radius.
    let pitch = 2.05 * rw;
    let path: Vec<Point3<f64>> = (0..=n)
        .map(|k| {
            let a = TAU * turns * k as f64 / n as f64;
            let r = rc + wobble * (3.0 * a / turns + phase).sin();
            Point3::new(r * a.cos(), r * a.sin(), rw + pitch * a / TAU)
        })
        .collect();
    let colour = bright(rng);
    let mut d = Draft::new();
    d.part(
        "wire",
        meshgen::tube(&path, |_| rw, 10),
        Material::glossy(colour, 0.4, 40.0, 0.03),
        density::COPPER_WIRE,
    );
    let zc = rw + pitch * turns / 2.0;
    d.grasps.extend(all_round(GraspLabel::round(
        Point3::new(rc, -0.01, zc),
        Point3::new(rc, 0.01, zc),
        pitch * turns / 2.0,
        -Vector3::z(),
    )));
    d
}

fn cellphone(rng: &mut impl Rng) -> Draft {
    // A phone of the paper's time (a candybar or a closed flip phone,
    // 4.5 to 6.5 cm wide), which the Katana's 7.5 cm hand spans across
    // its width as the real one did (Table 1: picked in every trial).
    let l = rng.gen_range(0.10..0.13);
    let w = l * rng.gen_range(0.45..0.5);
    let t = rng.gen_range(0.009..0.014);
    let body = if rng.gen_bool(0.6) {
        Rgb::grey(rng.gen_range(0.02..0.3))
    } else {
        bright(rng)
    };
    let mut d = Draft::new();
    d.part(
        "body",
        meshgen::rounded_box(
            Vector3::new(l / 2.0, w / 2.0, t / 2.0),
            // Flat sides between rounded edges, as on a real phone: a
            // fully rounded side meets a finger plate in a line the phone
            // pivots about and slips out of the hand.
            0.002,
            3,
        )
        .transform(|p| p + Vector3::new(0.0, 0.0, t / 2.0)),
        plastic(body, rng),
        density::PHONE,
    );
    d.part(
        "screen",
        meshgen::rounded_box(
            Vector3::new(l / 2.0 - 0.006, w / 2.0 - 0.003, 0.0004),
            0.0002,
            1,
        )
        .transform(|p| p + Vector3::new(0.0, 0.0, t - 0.0002)),
        Material::glossy(Rgb::grey(0.01), 1.0, 200.0, 0.25),
        density::GLASS,
    );
    d.grasps
        .push(across_width(-l / 6.0, l / 6.0, t / 2.0, w / 2.0));
    d.resting = vec![
        RestingPose {
            weight: 0.7,
            ..RestingPose::upright()
        },
        tilt(Vector3::x(), PI, 0.3),
    ];
    d
}

fn wine_glass(rng: &mut impl Rng) -> Draft {
    let foot_r = rng.gen_range(0.032..0.04);
    let stem_r = rng.gen_range(0.003..0.0045);
    let stem_h = rng.gen_range(0.06..0.09);
    let bowl_r = rng.gen_range(0.035..0.045);
    let bowl_h = rng.gen_range(0.08..0.11);
    let wall = 0.0018;
    // A tulip: widest at 40% of the bowl height, narrowing to the rim.
    let bowl: Vec<[f64; 2]> = (0..=12)
        .map(|k| {
            let s = k as f64 / 12.0;
            let bulge = (s * PI * 0.75).sin();
            [
                stem_r * 1.4 + (bowl_r - stem_r * 1.4) * bulge.max(0.0) + 0.004 * s,
                0.003 + bowl_h * s,
            ]
        })
        .collect();
    let profile = stemware_profile(foot_r, 0.003, stem_r, stem_h, &bowl, wall);
    let mut d = Draft::new();
    d.part(
        "glass",
        meshgen::lathe(&profile, 64, false),
        glass(rng),
        density::GLASS,
    );
    let z0 = 0.003 + 0.012;
    let z1 = 0.003 + stem_h - 0.006;
    d.grasps.push(GraspLabel::round(
        Point3::new(0.0, 0.0, z0 + 0.3 * (z1 - z0)),
        Point3::new(0.0, 0.0, z0 + 0.7 * (z1 - z0)),
        stem_r,
        -Vector3::x(),
    ));
    d.resting = vec![
        RestingPose {
            weight: 0.7,
            ..RestingPose::upright()
        },
        tilt(Vector3::x(), PI, 0.2),
        tilt(Vector3::x(), FRAC_PI_2, 0.1),
    ];
    d
}

/// A dish of revolution: `radius`, `depth`, wall `t`, with a foot ring.
fn dish_profile(radius: f64, depth: f64, t: f64, foot: f64, n: usize) -> Vec<[f64; 2]> {
    let mut outer = Vec::new();
    for k in 0..=n {
        let a = FRAC_PI_2 * k as f64 / n as f64;
        outer.push([
            foot + (radius - foot) * a.sin(),
            depth * (1.0 - a.cos()) + 0.004,
        ]);
    }
    let mut p = vec![
        [0.0, 0.004],
        [foot * 0.9, 0.004],
        [foot * 0.95, 0.0],
        [foot * 1.05, 0.0],
    ];
    p.extend(outer.iter().skip(1).copied());
    let rim = outer[n];
    p.push([rim[0] - t / 2.0, rim[1] + t / 2.0]);
    p.push([rim[0] - t, rim[1]]);
    p.extend(
        outer
            .iter()
            .rev()
            .skip(1)
            .map(|q| [(q[0] - t).max(0.0), q[1] + t]),
    );
    p.push([0.0, 0.004 + t]);
    p.dedup();
    p
}

fn bowl(rng: &mut impl Rng) -> Draft {
    let r = rng.gen_range(0.065..0.1);
    let depth = r * rng.gen_range(0.5..0.75);
    let t = 0.004;
    let foot = r * 0.45;
    let mut d = Draft::new();
    let colour = glaze(rng);
    d.part(
        "bowl",
        meshgen::lathe(&dish_profile(r, depth, t, foot, 16), 64, false),
        ceramic(colour, rng),
        density::CERAMIC,
    );
    // On the rim's rounded top, where a pinch grasp closes across the wall.
    let top = depth + 0.004;
    d.grasps.extend(all_round(GraspLabel::segment(
        Point3::new(r - t / 2.0, 0.0, top),
        Point3::new(r - t / 2.0, 0.0, top),
        t / 2.0,
        -Vector3::z(),
        Vector3::x(),
    )));
    d.resting = vec![
        RestingPose {
            weight: 0.8,
            ..RestingPose::upright()
        },
        tilt(Vector3::x(), PI, 0.2),
    ];
    d
}

fn plate(rng: &mut impl Rng) -> Draft {
    let r = rng.gen_range(0.09..0.13);
    let t = 0.004;
    let depth = rng.gen_range(0.012..0.02);
    let foot = r * 0.55;
    let mut profile = vec![
        [0.0, 0.003],
        [foot * 0.95, 0.003],
        [foot, 0.0],
        [foot * 1.05, 0.0],
    ];
    profile.extend([
        [foot * 1.15, 0.004],
        [r * 0.75, depth * 0.4],
        [r, depth],
        [r - t * 0.5, depth + t * 0.5],
        [r - t, depth],
        [r * 0.75 - t, depth * 0.4 + t],
        [foot, 0.003 + t],
        [0.0, 0.003 + t],
    ]);
    let colour = glaze(rng);
    let mut d = Draft::new();
    d.part(
        "plate",
        meshgen::lathe(&profile, 72, false),
        ceramic(colour, rng),
        density::CERAMIC,
    );
    // The rim pinched across its thickness, from outside; any azimuth alike
    // (at the top of a plate standing in a rack, a hand from above).
    let p = Point3::new(r - t * 1.5, 0.0, depth);
    d.grasps.extend(all_round(GraspLabel::segment(
        p,
        p,
        t / 2.0,
        -Vector3::x(),
        Vector3::z(),
    )));
    d
}

/// Exponent of a cutlery handle's superellipse section (2 = an ellipse).
const HANDLE_SQUARENESS: f64 = 5.0;

fn cutlery(rng: &mut impl Rng, fork: bool) -> Draft {
    let handle_l = rng.gen_range(0.1..0.13);
    let hw = rng.gen_range(0.009..0.013);
    let th = 0.0025;
    let mut d = Draft::new();
    let mat = steel(rng);
    // A flat handle widening towards its end, slightly raised at the end.
    let path: Vec<Point3<f64>> = (0..=16)
        .map(|k| Point3::new(-handle_l * k as f64 / 16.0, 0.0, 0.0))
        .collect();
    // Square the round tube's section off (a superellipse), flatten it to
    // the sheet thickness, then bend the end up. Stamped from sheet, a
    // handle has flat edges; an elliptical one thins to a knife edge at
    // mid-height, 1.25 mm up, and with the fingertips 1 mm above the table
    // the plates slid past it or let it turn out.
    let handle = meshgen::tube(&path, |s| hw / 2.0 * (0.55 + 0.45 * s), 16).transform(|p| {
        let lift = 0.004 * (p.x / handle_l).powi(2);
        let r = p.y.hypot(p.z);
        // Rounding's crumbs (a seam's sine of 2 pi) stay zero: the power
        // would blow them up to microns and open the seam.
        let squared = |v: f64| {
            let u = if r > 0.0 { v / r } else { 0.0 };
            if u.abs() < 1e-9 {
                v
            } else {
                r * u.signum() * u.abs().powf(2.0 / HANDLE_SQUARENESS)
            }
        };
        Point3::new(
            p.x,
            squared(p.y),
            squared(p.z) * (th / hw) + th / 2.0 + lift,
        )
    });
    d.part("handle", handle, mat.clone(), density::STEEL);
    if fork {
        let base = meshgen::rounded_box(Vector3::new(0.012, 0.011, th / 2.0), 0.003, 2)
            .transform(|p| p + Vector3::new(0.012, 0.0, th / 2.0));
        d.part("fork base", base, mat.clone(), density::STEEL);
        for k in 0..4 {
            let y = -0.0075 + 0.005 * k as f64;
            d.part(
                "tine",
                meshgen::rounded_box(Vector3::new(0.016, 0.0011, th / 2.0), 0.0008, 1)
                    .transform(|p| p + Vector3::new(0.038, y, th / 2.0)),
                mat.clone(),
                density::STEEL,
            );
        }
    } else {
        let bowl = meshgen::ellipsoid(Vector3::new(0.025, 0.017, 0.004), 24, 10)
            .transform(|p| p + Vector3::new(0.022, 0.0, 0.004));
        d.part("spoon bowl", bowl, mat, density::SPOON_BOWL);
    }
    let xm = -handle_l * 0.55;
    d.grasps
        .push(across_width(xm - 0.015, xm + 0.015, th / 2.0, hw * 0.38));
    d.moved(&Isometry3::translation(handle_l / 2.0 - 0.02, 0.0, 0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_list_the_choices() {
        for c in ObjectClass::ALL {
            assert_eq!(c.name().parse::<ObjectClass>().unwrap(), *c);
        }
        assert_eq!(
            "Martini_Glass".parse::<ObjectClass>().unwrap(),
            ObjectClass::MartiniGlass
        );
        let e = "teapot".parse::<ObjectClass>().unwrap_err();
        assert!(
            e.to_string().contains("\"teapot\"") && e.to_string().contains("martini-glass"),
            "{e}"
        );
        assert_eq!(
            ObjectClass::TRAINING
                .iter()
                .filter(|c| c.is_training())
                .count(),
            5
        );
        assert_eq!(ObjectClass::novel().count(), 17);
    }

    #[test]
    fn table2_has_rows_for_the_four_classes_unloaded_from_the_rack() {
        let rows: Vec<_> = ObjectClass::ALL
            .iter()
            .filter_map(|c| Some((c.name(), c.table2_success_rate()?)))
            .collect();
        assert_eq!(
            rows,
            [
                ("mug", 0.6),
                ("wine-glass", 0.8),
                ("bowl", 0.8),
                ("plate", 1.0)
            ]
        );
        // "an average grasping success rate of 80.0% in a total of 20 trials"
        let mean = rows.iter().map(|r| r.1).sum::<f64>() / rows.len() as f64;
        assert!((mean - TABLE2_OVERALL_SUCCESS_RATE).abs() < 1e-12);
    }

    #[test]
    fn table1_has_rows_for_the_classes_the_paper_picked_off_a_table() {
        let half = |h| {
            ObjectClass::ALL
                .iter()
                .filter(|c| c.table1_half() == h)
                .map(|c| c.name())
                .collect::<Vec<_>>()
        };
        assert_eq!(
            half(Some(Table1Half::SimilarToTraining)),
            ["mug", "eraser", "book", "pencil", "cellphone", "wine-glass"]
        );
        assert_eq!(half(Some(Table1Half::Novel)).len(), 11);
        assert!(half(Some(Table1Half::Novel)).contains(&"coiled-wire"));
        assert_eq!(
            half(None),
            ["martini-glass", "bowl", "plate", "spoon", "fork"]
        );
    }
}
