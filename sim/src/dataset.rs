//! Labelled training images of dishwasher racks, as a robot's camera sees
//! them (Sec. 6.3: the paper's dishwasher model was trained also on
//! hand-labelled images of the rack, "including some images containing
//! occluded objects; this helps prevent the algorithm from identifying
//! grasping points on the background clutter such as dishwasher prongs").
//!
//! Each image is a rack of the simulator's dishwasher scene (its own seed,
//! settled as a trial's), with some of its items taken out as unloading
//! would, seen from the robot's camera: STAIR 1's wrist camera from one of
//! the executive's viewpoints (each joint turned a little, so the views
//! vary), STAIR 2's fixed stereo camera as it is. Every item's grasp labels
//! are projected with their visibility; the prongs, rails and floor are
//! negatives. The files are a `stair synth` dataset (`synth` crate), so
//! `stair train` reads them like the table scenes.

use std::path::{Path, PathBuf};

use kinematics::{CameraConfig, Robot};
use lcmtypes::Message;
use objects::ObjectClass;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use synth::{ImageRecord, Label, Parameters, SynthError};

use crate::{view, ObjectSpec, SceneKind, Sim, SimOptions};

/// Table 2's classes, the items of the rack images.
pub const RACK_CLASSES: [ObjectClass; 4] = [
    ObjectClass::Plate,
    ObjectClass::Bowl,
    ObjectClass::Mug,
    ObjectClass::WineGlass,
];

/// The class name the rack images' records carry (their labels are of
/// several objects of several classes).
pub const RACK_RECORD_CLASS: &str = "dishwasher";

/// How far each joint is turned from a viewpoint, radians (uniform): the
/// executive's viewpoints are fixed, but the arm reaches them only to its
/// following error and the rack's place varies by a few centimetres.
pub const VIEWPOINT_JITTER: f64 = 0.03;

/// The rack images of one robot and camera.
#[derive(Debug, Clone)]
pub struct RackImages {
    robot: Robot,
    camera: CameraConfig,
    /// Arm configurations to see the rack from (the wrist camera's
    /// viewpoints); empty for a camera fixed to the base.
    viewpoints: Vec<Vec<f64>>,
}

impl RackImages {
    /// `viewpoints` are joint configurations of `robot` (empty for a fixed
    /// camera, which sees the rack with the arm at home).
    pub fn new(
        robot: Robot,
        camera: &str,
        viewpoints: Vec<Vec<f64>>,
    ) -> Result<RackImages, SynthError> {
        let bad = |m: String| Err(SynthError::BadParameters(m));
        let Some(cam) = robot.config().cameras.iter().find(|c| c.name == camera) else {
            return bad(format!("robot {} has no camera {camera:?}", robot.name()));
        };
        let camera = cam.clone();
        for q in &viewpoints {
            if q.len() != robot.dof() || q.iter().any(|v| !v.is_finite()) {
                return bad(format!(
                    "viewpoint {q:?}, expected {} finite joint angles",
                    robot.dof()
                ));
            }
        }
        Ok(RackImages {
            robot,
            camera,
            viewpoints,
        })
    }

    /// The camera's image size: the dataset's.
    pub fn size(&self) -> (u32, u32) {
        (self.camera.width, self.camera.height)
    }

    /// Images of one rack: one per viewpoint, or one from a fixed camera.
    pub fn images_per_rack(&self) -> usize {
        self.viewpoints.len().max(1)
    }

    /// The dataset's parameters: `count` images, racks seeded from `seed`,
    /// items drawn from [`RACK_CLASSES`].
    pub fn parameters(&self, count: usize, seed: u64) -> Parameters {
        let (width, height) = self.size();
        Parameters {
            count,
            seed,
            width,
            height,
            classes: RACK_CLASSES.iter().map(|c| c.name().to_string()).collect(),
            scene: Some(SceneKind::Dishwasher.name().to_string()),
            robot: Some(self.robot.name().to_string()),
        }
    }

    /// Renders image `index` of the dataset `params` into `dir` and returns
    /// its record. Image `index` shows rack `index / images_per_rack()`.
    pub fn render(
        &self,
        dir: &Path,
        index: usize,
        params: &Parameters,
    ) -> Result<ImageRecord, SynthError> {
        let fail = |message: String| SynthError::Source { index, message };
        let classes = params.validate()?;
        if (params.width, params.height) != self.size() {
            return Err(SynthError::BadParameters(format!(
                "size {}x{}, expected camera {}'s {}x{}",
                params.width,
                params.height,
                self.camera.name,
                self.camera.width,
                self.camera.height
            )));
        }
        let rack = index / self.images_per_rack();
        let rack_seed = synth::image_seed(params.seed, rack);
        let image_seed = synth::image_seed(rack_seed, index % self.images_per_rack());
        let mut rng = ChaCha8Rng::seed_from_u64(image_seed);
        // The middle slot's item; the scene fills the outer slots itself.
        let middle = classes[ChaCha8Rng::seed_from_u64(rack_seed).gen_range(0..classes.len())];
        let mut sim = Sim::new(
            self.robot.clone(),
            SimOptions::new(SceneKind::Dishwasher, ObjectSpec::Class(middle), rack_seed),
        )
        .map_err(|e| fail(format!("building rack {rack}: {e}")))?;
        if let Some(q) = self.viewpoints.get(index % self.images_per_rack()) {
            let q: Vec<f64> = q
                .iter()
                .map(|v| v + rng.gen_range(-VIEWPOINT_JITTER..=VIEWPOINT_JITTER))
                .collect();
            sim.place_arm(&q).map_err(|e| fail(e.to_string()))?;
        }
        // As unloading leaves it: one to all of the items still in.
        let mut items: Vec<usize> = (0..sim.world.objects.len()).collect();
        items.shuffle(&mut rng);
        items.truncate(rng.gen_range(1..=items.len().max(1)));
        items.sort_unstable();
        let kept_ids: Vec<u32> = items
            .iter()
            .map(|&i| sim.world.objects[i].render_id)
            .collect();
        let out_ids: Vec<u32> = sim
            .world
            .objects
            .iter()
            .map(|o| o.render_id)
            .filter(|id| !kept_ids.contains(id))
            .collect();

        let mut scene = view::scene(&sim);
        scene.objects.retain(|o| !out_ids.contains(&o.id));
        let cam = sim
            .robot()
            .camera(&self.camera.name, &sim.joint_positions())
            .map_err(|e| fail(e.to_string()))?;
        let rendered = render::render(&scene, &cam, &view::camera_options(image_seed))
            .map_err(|e| fail(format!("rendering: {e}")))?;
        let stem = format!("{index:06}");
        rendered
            .save_pngs(dir, &stem)
            .map_err(|e| fail(format!("writing {}: {e}", dir.display())))?;
        // A stereo camera's images come with what it measures, as the
        // simulator publishes it, for the depth features (Sec. 3.3, 6.3).
        let stereo_depth = match self.camera.stereo {
            false => None,
            true => {
                let name = format!("{stem}.stereo.png");
                let baseline = self
                    .camera
                    .baseline
                    .unwrap_or(view::DEFAULT_STEREO_BASELINE);
                let fx = cam.intrinsics().fx;
                let measured = view::stereo_depth(&scene, &rendered, fx, baseline, image_seed);
                let (w, h) = self.size();
                render::DepthImage::from_metres(w, h, measured)
                    .and_then(|d| d.save_png_mm(&dir.join(&name)))
                    .map_err(|e| fail(format!("writing {name}: {e}")))?;
                Some(name)
            }
        };

        let mut grasps = Vec::new();
        for &i in &items {
            let o = &sim.world.objects[i];
            let pose = sim
                .object_pose(i)
                .ok_or_else(|| fail(format!("rack {rack}: item {i} has no body")))?;
            grasps.extend(
                o.model
                    .grasps
                    .iter()
                    .map(|g| (o.render_id, g.transformed(&pose))),
            );
        }
        let seen = objects::scene::labels_in_view(&scene, &cam, &grasps)
            .map_err(|e| fail(format!("labelling: {e}")))?;
        let labels = seen
            .iter()
            .map(|l| Label::new(l, &grasps[l.index].1))
            .collect();
        Ok(ImageRecord {
            index,
            seed: image_seed,
            class: RACK_RECORD_CLASS.to_string(),
            width: params.width,
            height: params.height,
            image: format!("{stem}.png"),
            depth: format!("{stem}.depth.png"),
            ids: format!("{stem}.ids.png"),
            stereo_depth,
            camera: cam.to_lcm().to_json(),
            labels,
        })
    }

    /// Writes (or resumes) the dataset of `count` rack images into `dir`.
    pub fn generate(
        &self,
        dir: &Path,
        count: usize,
        seed: u64,
        progress: impl FnMut(synth::Progress) + Send,
    ) -> Result<synth::Manifest, SynthError> {
        let params = self.parameters(count, seed);
        let dir: PathBuf = dir.to_path_buf();
        synth::generate_with(
            &dir,
            &params,
            |index| self.render(&dir, index, &params),
            progress,
        )
    }
}
