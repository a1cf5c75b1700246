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

    /// [`PlaneTransform::apply_shared`] without allocating a plane where the
    /// transform can help it: a result the transform holds is borrowed, any
    /// other is made in `out` (its buffer reused when it has the result's
    /// size, as a caller keeping `out` from call to call has). The same
    /// plane and map as [`PlaneTransform::apply`] either way; after an
    /// error, `out` holds no meaningful plane. The default moves
    /// [`PlaneTransform::apply_shared`]'s owned result into `out`; the
    /// crate's IEI, CEI and identity write into `out`'s buffer.
    ///
    /// # Errors
    /// As [`PlaneTransform::apply`].
    ///
    /// # Examples
    ///
    /// ```
    /// use entropy_image::{CeiConfig, Mapped, Par, PixelMap, Plane, PlaneTransform, plane_from_vec};
    ///
    /// let n = 48u32;
    /// let image = |dx: f32| {
    ///     let data = (0..n * n)
    ///         .map(|k| 0.5 + 0.4 * (0.3 * ((k % n) as f32 - dx) + 0.2 * (k / n) as f32).sin())
    ///         .collect();
    ///     plane_from_vec(n, n, data)
    /// };
    /// let cei = CeiConfig::paper();
    /// // one buffer for every image of a sequence
    /// let mut out = Mapped { plane: Plane::new(0, 0), map: PixelMap::identity(0, 0) };
    /// for dx in [0.0, 1.5, 3.0] {
    ///     let src = image(dx)?;
    ///     let mapped = cei.apply_shared_into(&src, Par::Seq, &mut out)?;
    ///     assert_eq!(*mapped, cei.apply(&src, Par::Seq)?);
    /// }
    /// # Ok::<(), entropy_image::EntropyError>(())
    /// ```
    fn apply_shared_into<'a>(
        &'a self,
        src: &Plane,
        par: Par,
        out: &'a mut Mapped,
    ) -> Result<&'a Mapped, EntropyError> {
        match self.apply_shared(src, par)? {
            Cow::Borrowed(mapped) => Ok(mapped),
            Cow::Owned(mapped) => {
                *out = mapped;
                Ok(out)
            }
        }
    }

    /// A short name for reports (`"identity"`, `"iei"`, `"cei"`).
    fn name(&self) -> &'static str;
}

/// `out` made into the result of a transform of output size `[w, h]`
/// whose values `fill` writes (returning the map), as the transform's
/// `apply` makes it (a zeroed `Vec` filled, then [`crate::plane_from_vec`])
/// but in `out`'s buffer when it has that size.
pub(crate) fn fill_mapped(
    out: &mut Mapped,
    [w, h]: [usize; 2],
    fill: impl FnOnce(&mut [f32]) -> Result<PixelMap, EntropyError>,
) -> Result<&Mapped, EntropyError> {
    let (width, height) = (w as u32, h as u32);
    if out.plane.dimensions() == (width, height) && out.plane.len() == w * h {
        out.plane.fill(0.0);
    } else {
        out.plane = Plane::new(width, height);
    }
    let map = fill(&mut out.plane)?;
    if width == 0 || height == 0 {
        return Err(EntropyError::EmptyImage { width, height });
    }
    out.map = map;
    Ok(out)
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

    /// The copy in `out`'s buffer when it has `src`'s size.
    fn apply_shared_into<'a>(
        &'a self,
        src: &Plane,
        _par: Par,
        out: &'a mut Mapped,
    ) -> Result<&'a Mapped, EntropyError> {
        Identity::check(src)?;
        if out.plane.dimensions() == src.dimensions() && out.plane.len() == src.len() {
            out.plane.copy_from_slice(src);
        } else {
            out.plane = src.clone();
        }
        out.map = PixelMap::identity(src.width(), src.height());
        Ok(out)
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
    fn apply_shared_into<'a>(
        &'a self,
        src: &Plane,
        par: Par,
        out: &'a mut Mapped,
    ) -> Result<&'a Mapped, EntropyError> {
        (**self).apply_shared_into(src, par, out)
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
    fn apply_shared_into<'a>(
        &'a self,
        src: &Plane,
        par: Par,
        out: &'a mut Mapped,
    ) -> Result<&'a Mapped, EntropyError> {
        (**self).apply_shared_into(src, par, out)
    }
    fn name(&self) -> &'static str {
        (**self).name()
    }
}
