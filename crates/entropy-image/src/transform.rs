//! The narrow interface every consumer of this crate speaks.

use std::borrow::Cow;

use crate::{EntropyError, Mapped, Par, PixelMap, Plane};

/// A transform from a source image to a plane that flow is computed on:
/// IEI, CEI, or the identity. Downstream crates know only this trait.
pub trait PlaneTransform: Send + Sync {
    /// Transform `src`, returning the plane and the map of its pixels back to
    /// `src`'s pixels.
    ///
    /// # Errors
    /// Invalid parameters for this image (a block larger than the image),
    /// non-finite or (where the transform needs it) negative input.
    fn apply(&self, src: &Plane, par: Par) -> Result<Mapped, EntropyError>;

    /// [`PlaneTransform::apply`], borrowed when the transform already holds
    /// the result (a memo of shared images serves it without a copy); the
    /// same plane and map either way. The default computes it.
    ///
    /// # Errors
    /// As [`PlaneTransform::apply`].
    fn apply_shared(&self, src: &Plane, par: Par) -> Result<Cow<'_, Mapped>, EntropyError> {
        self.apply(src, par).map(Cow::Owned)
    }

    /// A short name for reports (`"identity"`, `"iei"`, `"cei"`).
    fn name(&self) -> &'static str;
}

/// The plane itself: the raw-intensity baseline every entropy variant is
/// compared with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Identity;

impl Identity {
    /// The checks of [`Identity`]'s `apply` without its copy: for a caller
    /// that reads the source in place as its own plane (identity map).
    ///
    /// # Errors
    /// [`EntropyError::EmptyImage`], [`EntropyError::NonFinite`].
    pub fn check(src: &Plane) -> Result<(), EntropyError> {
        if src.width() == 0 || src.height() == 0 {
            return Err(EntropyError::EmptyImage {
                width: src.width(),
                height: src.height(),
            });
        }
        crate::check_finite(src)
    }
}

impl PlaneTransform for Identity {
    fn apply(&self, src: &Plane, _par: Par) -> Result<Mapped, EntropyError> {
        Identity::check(src)?;
        Ok(Mapped {
            plane: src.clone(),
            map: PixelMap::identity(src.width(), src.height()),
        })
    }

    fn name(&self) -> &'static str {
        "identity"
    }
}

impl<T: PlaneTransform + ?Sized> PlaneTransform for Box<T> {
    fn apply(&self, src: &Plane, par: Par) -> Result<Mapped, EntropyError> {
        (**self).apply(src, par)
    }
    fn apply_shared(&self, src: &Plane, par: Par) -> Result<Cow<'_, Mapped>, EntropyError> {
        (**self).apply_shared(src, par)
    }
    fn name(&self) -> &'static str {
        (**self).name()
    }
}

impl<T: PlaneTransform + ?Sized> PlaneTransform for std::sync::Arc<T> {
    fn apply(&self, src: &Plane, par: Par) -> Result<Mapped, EntropyError> {
        (**self).apply(src, par)
    }
    fn apply_shared(&self, src: &Plane, par: Par) -> Result<Cow<'_, Mapped>, EntropyError> {
        (**self).apply_shared(src, par)
    }
    fn name(&self) -> &'static str {
        (**self).name()
    }
}
