//! The reasoner as a cascade stage: encoders plus the model behind
//! [`ssr_core::Reasoner`].

use std::collections::BTreeMap;

use ssr_core::{Error, ImageEncoder, Reasoner, Relevance, Result, Role, SceneObject, TextEncoder};

use crate::data::{encode_batch, ReasonerExample};
use crate::model::{masked_softmax, ReasonerModel};

/// Relevance probabilities of every example, per role: a softmax over each
/// example's own objects (padding excluded), in the objects' order.
pub fn score_examples(
    model: &ReasonerModel,
    text: &dyn TextEncoder,
    image: &dyn ImageEncoder,
    examples: &[ReasonerExample],
) -> Result<Vec<BTreeMap<Role, Vec<f32>>>> {
    if examples.is_empty() {
        return Ok(Vec::new());
    }
    let batch = encode_batch(
        text,
        image,
        examples,
        model.config().mask_color_words,
        model.feature_naming(),
    )?;
    let scores = model.forward(&batch, false)?;
    let mut out: Vec<BTreeMap<Role, Vec<f32>>> = vec![BTreeMap::new(); examples.len()];
    for (role, s) in scores {
        let probs = masked_softmax(&s, &batch.object_mask)?.to_vec2::<f32>()?;
        for ((slot, row), e) in out.iter_mut().zip(probs).zip(examples) {
            slot.insert(role, row[..e.objects.len()].to_vec());
        }
    }
    Ok(out)
}

/// Relevance of `objects` to `instruction` for `role`, as [`Reasoner`] reports it.
pub(crate) fn relevance_of(
    model: &ReasonerModel,
    text: &dyn TextEncoder,
    image: &dyn ImageEncoder,
    instruction: &str,
    objects: &[SceneObject],
    role: Role,
) -> Result<Relevance> {
    if objects.is_empty() {
        return Ok(Relevance { scores: Vec::new() });
    }
    if !model.config().roles.contains(&role) {
        return Err(Error::invalid_argument(
            "role",
            format!(
                "the model has no {role:?} head (heads: {:?})",
                model.config().roles
            ),
        ));
    }
    let example = ReasonerExample {
        instruction: instruction.to_string(),
        objects: objects.to_vec(),
    };
    let mut scores = score_examples(model, text, image, std::slice::from_ref(&example))?;
    let scores = scores
        .pop()
        .and_then(|mut s| s.remove(&role))
        .unwrap_or_default();
    Ok(Relevance { scores })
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
        relevance_of(
            &self.model,
            &self.text,
            &self.image,
            instruction,
            objects,
            role,
        )
    }
}
