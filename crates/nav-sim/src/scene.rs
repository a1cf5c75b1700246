//! What the loop needs from a renderer, and its implementation over
//! `nav-scene`.

use std::borrow::Cow;
use std::sync::Arc;

use entropy_image::Plane;
use nav_scene::{Appearance, Camera, Imager, Map};

use crate::{NavError, Pose};

thread_local! {
    /// Each thread's camera image of its last live render under an
    /// appearance change (read by the appearance, which makes the returned
    /// plane), reused by the next one.
    static CAMERA_IMAGE: std::cell::RefCell<Plane> = std::cell::RefCell::new(Plane::new(0, 0));
}

/// Which image of a step is asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The stored image of the planned pose.
    Reference,
    /// The carrier camera's image at the true pose.
    Live,
}

/// A renderer of nadir images.
pub trait Scene {
    /// The image at `pose` in `role`, at step `step` (so that per-step
    /// randomness such as sensor noise is reproducible).
    ///
    /// # Errors
    /// The pose is off the map or invalid.
    fn render(&self, pose: &Pose, role: Role, step: usize) -> Result<Plane, NavError>;

    /// [`Scene::render`], borrowed when the scene already holds the image
    /// (a scene that keeps pre-rendered references hands them out without a
    /// copy); the default renders it. The same image either way.
    ///
    /// # Errors
    /// As [`Scene::render`].
    fn render_shared(
        &self,
        pose: &Pose,
        role: Role,
        step: usize,
    ) -> Result<Cow<'_, Plane>, NavError> {
        self.render(pose, role, step).map(Cow::Owned)
    }

    /// [`Scene::render_shared`] without allocating an image where the scene
    /// can help it: an image the scene holds is borrowed, any other is
    /// rendered into `out` (its buffer reused when it has the image's size,
    /// as a caller keeping `out` from step to step has). The same image
    /// either way; after an error, `out` holds no meaningful image. The
    /// default moves [`Scene::render_shared`]'s owned image into `out`;
    /// [`MapScene`] renders into it.
    ///
    /// # Errors
    /// As [`Scene::render`].
    fn render_shared_into<'a>(
        &'a self,
        pose: &Pose,
        role: Role,
        step: usize,
        out: &'a mut Plane,
    ) -> Result<&'a Plane, NavError> {
        match self.render_shared(pose, role, step)? {
            Cow::Borrowed(image) => Ok(image),
            Cow::Owned(image) => {
                *out = image;
                Ok(out)
            }
        }
    }

    /// Whether [`Scene::render`] at `pose` stays on the map.
    fn contains(&self, pose: &Pose, role: Role) -> bool;
}

/// The imagery the live camera sees when it is not the map: a map on the
/// map's frame (same metres, same origin) and the nav-frame rectangle
/// `[min_x, max_x, min_y, max_y]` where it has data.
#[derive(Clone, Debug)]
pub struct World {
    /// The world's ground.
    pub ground: Arc<Map>,
    /// Where it has data, metres in the map's frame.
    pub coverage_m: [f64; 4],
}

/// A [`Scene`] over a `nav-scene` map: references from an [`Imager`] (the
/// direct camera or the paper's rig) over the map, live images from a
/// [`Camera`] over the world (the map itself when there is none) followed
/// by the [`Appearance`] change with seed `seed + step`.
#[derive(Clone, Debug)]
pub struct MapScene {
    /// The ground (shared: many runs may fly over one map).
    pub map: Arc<Map>,
    /// What the live camera sees, `None` = the map.
    pub world: Option<World>,
    /// How reference images are made.
    pub reference: Imager,
    /// The carrier's camera.
    pub live: Camera,
    /// Live-versus-reference photometric change.
    pub appearance: Appearance,
    /// Seed of the appearance noise.
    pub seed: u64,
}

impl Scene for MapScene {
    /// [`Scene::render_shared_into`] into a new plane.
    fn render(&self, pose: &Pose, role: Role, step: usize) -> Result<Plane, NavError> {
        let mut out = Plane::new(0, 0);
        self.render_shared_into(pose, role, step, &mut out)?;
        Ok(out)
    }

    /// Rendered into `out` (the reference by [`Imager::render_into`], the
    /// live image's appearance by [`Appearance::apply_into`]).
    fn render_shared_into<'a>(
        &'a self,
        pose: &Pose,
        role: Role,
        step: usize,
        out: &'a mut Plane,
    ) -> Result<&'a Plane, NavError> {
        let pose = *pose;
        match role {
            Role::Reference => self.reference.render_into(&self.map, pose, out)?,
            Role::Live => self.live_image_into(pose, out, |appearance, image, out| {
                appearance.apply_into(image, self.noise_seed(step), out)
            })?,
        }
        Ok(out)
    }

    fn contains(&self, pose: &Pose, role: Role) -> bool {
        let pose = *pose;
        match role {
            Role::Reference => self.reference.contains(&self.map, pose),
            Role::Live => self.live.contains(self.live_ground(), pose) && self.world_covers(pose),
        }
    }
}

impl MapScene {
    /// The seed of the appearance noise of step `step`'s live image
    /// (`seed + step`).
    #[must_use]
    pub fn noise_seed(&self, step: usize) -> u64 {
        self.seed.wrapping_add(step as u64)
    }

    /// [`Scene::render`] of a live image with the appearance's sensor noise
    /// given: `noise` holds the standard normal deviates
    /// ([`Appearance::standard_noise_into`]) of seed
    /// [`MapScene::noise_seed`]`(step)` for the camera's `N²` samples, and the
    /// result is then `render(pose, Role::Live, step)` bit for bit — so the
    /// runs of several aligners over one scenario can draw each step's noise
    /// once.
    ///
    /// # Errors
    /// As [`Scene::render`]; a `noise` of the wrong length when the
    /// appearance has noise.
    pub fn render_live_with_noise(&self, pose: &Pose, noise: &[f32]) -> Result<Plane, NavError> {
        let mut out = Plane::new(0, 0);
        self.live_image_into(*pose, &mut out, |appearance, image, out| {
            *out = appearance.apply_with_noise(image, noise)?;
            Ok(())
        })?;
        Ok(out)
    }

    /// The live image at `pose` into `out`: the live camera over the live
    /// ground, then the appearance change by `apply(appearance, camera
    /// image, out)` (skipped when neutral). The camera image under an
    /// appearance change is rendered into the thread's reused buffer
    /// ([`CAMERA_IMAGE`]), not a new plane.
    fn live_image_into(
        &self,
        pose: Pose,
        out: &mut Plane,
        apply: impl FnOnce(&Appearance, &Plane, &mut Plane) -> Result<(), nav_scene::SceneError>,
    ) -> Result<(), NavError> {
        if !self.world_covers(pose)
            && let Some(world) = &self.world
        {
            return Err(NavError::FootprintOffGround {
                ground: "world",
                what: "live pose",
                at: Box::new(crate::error::Footprint {
                    pose,
                    footprint_m: self.live.footprint_m(pose)?,
                    bounds_m: world.coverage_m,
                }),
            });
        }
        if self.appearance == Appearance::neutral() {
            let n = self.live.size();
            if out.dimensions() != (n, n) {
                *out = Plane::new(n, n);
            }
            return Ok(self.live.render_into(self.live_ground(), pose, out)?);
        }
        CAMERA_IMAGE.with(|cell| match cell.try_borrow_mut() {
            Ok(mut image) => {
                let n = self.live.size();
                if image.dimensions() != (n, n) {
                    *image = Plane::new(n, n);
                }
                self.live
                    .render_into(self.live_ground(), pose, &mut image)?;
                Ok(apply(&self.appearance, &image, out)?)
            }
            // (not reentrant today; a nested render would get its own)
            Err(_) => {
                let image = self.live.render(self.live_ground(), pose)?;
                Ok(apply(&self.appearance, &image, out)?)
            }
        })
    }

    /// The ground of the live images.
    fn live_ground(&self) -> &Map {
        self.world.as_ref().map_or(&self.map, |w| &w.ground)
    }

    /// Whether the live footprint at `pose` stays where the world has data
    /// (always without a world).
    fn world_covers(&self, pose: Pose) -> bool {
        let Some(world) = &self.world else {
            return true;
        };
        let Ok(f) = self.live.footprint_m(pose) else {
            return false;
        };
        let c = world.coverage_m;
        let tolerance = 1e-9 * self.map.metres_per_px();
        f[0] >= c[0] - tolerance
            && f[1] <= c[1] + tolerance
            && f[2] >= c[2] - tolerance
            && f[3] <= c[3] + tolerance
    }
}
