//! Inference backends behind one trait: pure-Rust tract (always available).

use crate::HandsError;
use tract_tflite::prelude::*;

/// A loaded model that maps one NHWC f32 input to its output tensors.
pub trait Backend: Send {
    /// The input tensor, to be filled in place (length = product of [`Backend::input_shape`]):
    /// the crops write straight into it.
    fn input_mut(&mut self) -> &mut [f32];
    /// Runs the model on the input tensor as it is and writes each output tensor, flattened, into
    /// `outputs` (resized as needed; its buffers are reused).
    fn invoke(&mut self, outputs: &mut Vec<Vec<f32>>) -> Result<(), HandsError>;
    /// Copies `input` into the input tensor and runs the model.
    fn run(&mut self, input: &[f32], outputs: &mut Vec<Vec<f32>>) -> Result<(), HandsError> {
        let dst = self.input_mut();
        if input.len() != dst.len() {
            return Err(HandsError::Inference(format!(
                "input has {} values, model wants {}",
                input.len(),
                dst.len()
            )));
        }
        dst.copy_from_slice(input);
        self.invoke(outputs)
    }
    /// The input shape (NHWC).
    fn input_shape(&self) -> &[usize];
    /// The backend's name.
    fn name(&self) -> &'static str;
}

/// tract, on the rewritten flatbuffer.
pub struct TractBackend {
    state: TypedSimpleState,
    shape: Vec<usize>,
    input: Vec<f32>,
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
        let input = vec![0.0; shape.iter().product()];
        Ok(TractBackend { state, shape, input })
    }
}

impl Backend for TractBackend {
    fn input_mut(&mut self) -> &mut [f32] {
        &mut self.input
    }

    fn invoke(&mut self, outputs: &mut Vec<Vec<f32>>) -> Result<(), HandsError> {
        // tract takes ownership of an input tensor per run, so this backend copies.
        let t = tract_ndarray::ArrayD::from_shape_vec(self.shape.clone(), self.input.clone())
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
