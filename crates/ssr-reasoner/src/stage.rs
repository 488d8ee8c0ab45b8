//! The reasoner as a cascade stage: encoders plus the model behind
//! [`ssr_core::Reasoner`].

use candle_core::{DType, Tensor};
use ssr_core::{Error, ImageEncoder, Reasoner, Relevance, Result, Role, SceneObject, TextEncoder};

use crate::model::{masked_softmax, ReasonerBatch, ReasonerModel};

/// Builds a one-example batch from encoded words and objects.
///
/// Positions are the objects' centre cells normalised by their mask's
/// size: `(row / H, col / W)`, as the authors' code encodes them.
pub fn single_batch(
    text: &ssr_core::TextFeatures,
    patches: &Tensor,
    objects: &[SceneObject],
) -> Result<ReasonerBatch> {
    let device = patches.device();
    let (b, w, _) = text.tokens.dims3()?;
    if b != 1 {
        return Err(Error::shape_mismatch("text batch", 1, b));
    }
    let m = objects.len();
    if patches.dim(0)? != m {
        return Err(Error::shape_mismatch(
            "patch features",
            format!("{m} (one per object)"),
            patches.dim(0)?,
        ));
    }
    let mut pos = Vec::with_capacity(2 * m);
    for o in objects {
        let (rows, cols) = o.mask.shape();
        pos.push(o.center.row as f32 / rows.max(1) as f32);
        pos.push(o.center.col as f32 / cols.max(1) as f32);
    }
    Ok(ReasonerBatch {
        words: text.tokens.clone(),
        word_mask: text.mask.to_dtype(DType::F32)?.reshape((1, w))?,
        objects: patches.unsqueeze(0)?,
        positions: Tensor::from_vec(pos, (1, m, 2), device)?,
        object_mask: Tensor::ones((1, m), DType::F32, device)?,
    })
}

/// Text encoder + image encoder + reasoner model.
pub struct ReasonerStage<T, I> {
    /// Encodes the instruction.
    pub text: T,
    /// Encodes the object patches.
    pub image: I,
    /// Scores the objects.
    pub model: ReasonerModel,
}

impl<T: TextEncoder, I: ImageEncoder> Reasoner for ReasonerStage<T, I> {
    fn relevance(
        &self,
        instruction: &str,
        objects: &[SceneObject],
        role: Role,
    ) -> Result<Relevance> {
        if objects.is_empty() {
            return Ok(Relevance { scores: Vec::new() });
        }
        let text = self.text.encode(&[instruction])?;
        let patches: Vec<&ssr_core::RgbImage> = objects.iter().map(|o| &o.patch).collect();
        let features = self.image.encode_patches(&patches)?;
        let batch = single_batch(&text, &features, objects)?;
        let scores = self.model.forward(&batch, false)?;
        let s = scores.get(&role).ok_or_else(|| {
            Error::invalid_argument(
                "role",
                format!(
                    "the model has no {role:?} head (heads: {:?})",
                    self.model.config().roles
                ),
            )
        })?;
        let probs = masked_softmax(s, &batch.object_mask)?
            .squeeze(0)?
            .to_vec1::<f32>()?;
        Ok(Relevance { scores: probs })
    }
}
