//! Inference backends behind one trait: pure-Rust tract (always available).

use crate::HandsError;
use tract_tflite::prelude::*;

/// A loaded model that maps one NHWC f32 input to its output tensors.
pub trait Backend: Send {
    /// Runs the model on `input` (length = product of [`Backend::input_shape`]) and writes each
    /// output tensor, flattened, into `outputs` (resized as needed).
    fn run(&mut self, input: &[f32], outputs: &mut Vec<Vec<f32>>) -> Result<(), HandsError>;
    /// The input shape (NHWC).
    fn input_shape(&self) -> &[usize];
    /// The backend's name.
    fn name(&self) -> &'static str;
}

/// tract, on the rewritten flatbuffer.
pub struct TractBackend {
    state: TypedSimpleState,
    shape: Vec<usize>,
}

impl TractBackend {
    /// Loads a `.tflite` model from bytes.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, HandsError> {
        let rewritten = crate::tflite::rewrite(bytes)?;
        let err = |e: TractError| HandsError::Model(format!("{e:#}"));
        let model = tract_tflite::tflite().model_for_read(&mut &rewritten[..]).map_err(err)?;
        let shape: Vec<usize> = model
            .input_fact(0)
            .map_err(err)?
            .shape
            .as_concrete()
            .ok_or_else(|| HandsError::Model("input shape is not concrete".into()))?
            .to_vec();
        let plan = model.into_optimized().map_err(err)?.into_runnable().map_err(err)?;
        let state = TypedSimpleState::new(&plan).map_err(err)?;
        Ok(TractBackend { state, shape })
    }
}

impl Backend for TractBackend {
    fn run(&mut self, input: &[f32], outputs: &mut Vec<Vec<f32>>) -> Result<(), HandsError> {
        let n: usize = self.shape.iter().product();
        if input.len() != n {
            return Err(HandsError::Inference(format!("input has {} values, model wants {n}", input.len())));
        }
        let t = tract_ndarray::ArrayD::from_shape_vec(self.shape.clone(), input.to_vec())
            .map_err(|e| HandsError::Inference(e.to_string()))?;
        let res = self
            .state
            .run(tvec!(Tensor::from(t).into()))
            .map_err(|e| HandsError::Inference(format!("{e:#}")))?;
        outputs.resize(res.len(), Vec::new());
        for (o, r) in outputs.iter_mut().zip(res.iter()) {
            let v = r.to_plain_array_view::<f32>().map_err(|e| HandsError::Inference(format!("{e:#}")))?;
            o.clear();
            o.extend(v.iter().copied());
        }
        Ok(())
    }

    fn input_shape(&self) -> &[usize] {
        &self.shape
    }

    fn name(&self) -> &'static str {
        "tract"
    }
}
