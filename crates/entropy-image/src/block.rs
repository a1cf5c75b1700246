//! Block geometry: size, stride, "valid" placement, output size, map-back.

use crate::{EntropyError, PixelMap};

/// A rectangular block placed "valid" (wholly inside the plane) at a stride.
///
/// `size = [columns, rows]`, `stride = [sx, sy]`; overlap along an axis is
/// `1 − stride / size` (stride 1 is dense). On a `W × H` plane the output is
/// `⌊(W − w)/sx⌋ + 1` by `⌊(H − h)/sy⌋ + 1` pixels, and output pixel `(j, i)`
/// maps back to source pixel `((w − 1)/2 + sx·j, (h − 1)/2 + sy·i)`
/// ([`Block::map`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Block {
    /// Block size `[columns, rows]`.
    pub size: [usize; 2],
    /// Step between neighbouring blocks `[x, y]`, each in `1..=size`.
    pub stride: [usize; 2],
}

impl Block {
    /// A dense (stride 1) square block of `n × n` pixels.
    #[must_use]
    pub fn square(n: usize) -> Self {
        Self {
            size: [n, n],
            stride: [1, 1],
        }
    }

    /// A square block of `n × n` pixels at stride `s` along both axes.
    #[must_use]
    pub fn square_strided(n: usize, s: usize) -> Self {
        Self {
            size: [n, n],
            stride: [s, s],
        }
    }

    /// Number of pixels in the block.
    #[must_use]
    pub fn pixels(&self) -> usize {
        self.size[0] * self.size[1]
    }

    /// Check the block on its own: no zero side, stride in `1..=size`.
    ///
    /// `what` names the block in error messages (`"entropy block"`).
    ///
    /// # Errors
    /// [`EntropyError::ZeroBlock`], [`EntropyError::InvalidStride`].
    pub fn validate(&self, what: &'static str) -> Result<(), EntropyError> {
        let [block_w, block_h] = self.size;
        let [stride_x, stride_y] = self.stride;
        if block_w == 0 || block_h == 0 {
            return Err(EntropyError::ZeroBlock {
                what,
                block_w,
                block_h,
            });
        }
        if stride_x == 0 || stride_y == 0 || stride_x > block_w || stride_y > block_h {
            return Err(EntropyError::InvalidStride {
                what,
                stride_x,
                stride_y,
                block_w,
                block_h,
            });
        }
        Ok(())
    }

    /// Output size `[columns, rows]` of this block on a `width × height`
    /// plane, after [`Block::validate`].
    ///
    /// # Errors
    /// Those of [`Block::validate`], and [`EntropyError::BlockTooLarge`].
    pub fn output_size(
        &self,
        what: &'static str,
        width: usize,
        height: usize,
    ) -> Result<[usize; 2], EntropyError> {
        self.validate(what)?;
        let [block_w, block_h] = self.size;
        if block_w > width || block_h > height {
            return Err(EntropyError::BlockTooLarge {
                what,
                block_w,
                block_h,
                width,
                height,
            });
        }
        Ok([
            (width - block_w) / self.stride[0] + 1,
            (height - block_h) / self.stride[1] + 1,
        ])
    }

    /// The map from this block operator's output pixels back to the pixels of
    /// a `width × height` source.
    #[must_use]
    pub fn map(&self, width: u32, height: u32) -> PixelMap {
        PixelMap::block(width, height, self.size, self.stride)
    }
}
