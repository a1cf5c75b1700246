//! What the loop needs from a renderer, and its implementation over
//! `nav-scene`.

use std::sync::Arc;

use entropy_image::Plane;
use nav_scene::{Appearance, Camera, Imager, Map};

use crate::{NavError, Pose};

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

    /// Whether [`Scene::render`] at `pose` stays on the map.
    fn contains(&self, pose: &Pose, role: Role) -> bool;
}

/// A [`Scene`] over a `nav-scene` map: references from an [`Imager`] (the
/// direct camera or the paper's rig), live images from a [`Camera`] followed
/// by the [`Appearance`] change with seed `seed + step`.
#[derive(Clone, Debug)]
pub struct MapScene {
    /// The ground (shared: many runs may fly over one map).
    pub map: Arc<Map>,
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
    fn render(&self, pose: &Pose, role: Role, step: usize) -> Result<Plane, NavError> {
        let pose = *pose;
        match role {
            Role::Reference => Ok(self.reference.render(&self.map, pose)?),
            Role::Live => {
                let image = self.live.render(&self.map, pose)?;
                if self.appearance == Appearance::neutral() {
                    Ok(image)
                } else {
                    Ok(self
                        .appearance
                        .apply(&image, self.seed.wrapping_add(step as u64))?)
                }
            }
        }
    }

    fn contains(&self, pose: &Pose, role: Role) -> bool {
        let pose = *pose;
        match role {
            Role::Reference => self.reference.contains(&self.map, pose),
            Role::Live => self.live.contains(&self.map, pose),
        }
    }
}
