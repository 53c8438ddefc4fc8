//! The network of [`teleop_agent::model`] as candle tensors: what training
//! differentiates, and the reference the fast sampler is checked against.
//! Only with the `train` feature (the assist process samples with
//! [`teleop_agent::FastNet`] and links no candle).

use candle_core::{DType, Device, Tensor};

use crate::TrainError;
#[cfg(test)]
use teleop_agent::FastNet;
use teleop_agent::Weights;
#[cfg(test)]
use teleop_agent::model::softplus_f32;
use teleop_agent::model::{HIDDEN_LAYERS, LAYERS};

/// Numerically stable Softplus on a candle tensor:
/// `max(x, 0) + ln(1 + exp(-|x|))` (never overflows; differentiable).
pub fn softplus(x: &Tensor) -> candle_core::Result<Tensor> {
    let tail = x.abs()?.neg()?.exp()?.affine(1.0, 1.0)?.log()?;
    x.relu()? + tail
}

/// The network as candle tensors (training and reference forward pass).
#[derive(Debug, Clone)]
pub struct CandleNet {
    /// Linear weights `(out, in)`.
    pub weights: Vec<Tensor>,
    /// Linear biases `(out)`.
    pub biases: Vec<Tensor>,
    /// Step scale tables `(K, hidden)`.
    pub step_scale: Vec<Tensor>,
    /// Step shift tables `(K, hidden)`.
    pub step_shift: Vec<Tensor>,
}

impl CandleNet {
    /// Tensors holding a copy of `w` on `device`.
    pub fn from_weights(w: &Weights, device: &Device) -> Result<Self, TrainError> {
        let mut weights = Vec::new();
        let mut biases = Vec::new();
        for l in 0..LAYERS {
            let (o, i) = w.layer_shape(l);
            weights.push(Tensor::from_slice(&w.weights[l], (o, i), device)?);
            biases.push(Tensor::from_slice(&w.biases[l], o, device)?);
        }
        let mut step_scale = Vec::new();
        let mut step_shift = Vec::new();
        for l in 0..HIDDEN_LAYERS {
            step_scale.push(Tensor::from_slice(
                &w.step_scale[l],
                (w.steps, w.hidden),
                device,
            )?);
            step_shift.push(Tensor::from_slice(
                &w.step_shift[l],
                (w.steps, w.hidden),
                device,
            )?);
        }
        Ok(Self {
            weights,
            biases,
            step_scale,
            step_shift,
        })
    }

    /// All tensors in the [`Weights::named`] order.
    pub fn tensors(&self) -> Vec<&Tensor> {
        let mut out = Vec::new();
        for l in 0..LAYERS {
            out.push(&self.weights[l]);
            out.push(&self.biases[l]);
        }
        for l in 0..HIDDEN_LAYERS {
            out.push(&self.step_scale[l]);
            out.push(&self.step_shift[l]);
        }
        out
    }

    /// Copies the tensors back out into [`Weights`].
    pub fn to_weights(
        &self,
        action_dim: usize,
        state_dim: usize,
        hidden: usize,
        steps: usize,
    ) -> Result<Weights, TrainError> {
        let flat = |t: &Tensor| -> Result<Vec<f32>, TrainError> {
            Ok(t.flatten_all()?.to_dtype(DType::F32)?.to_vec1::<f32>()?)
        };
        let mut w = Weights {
            action_dim,
            state_dim,
            hidden,
            steps,
            weights: Default::default(),
            biases: Default::default(),
            step_scale: Default::default(),
            step_shift: Default::default(),
        };
        for l in 0..LAYERS {
            w.weights[l] = flat(&self.weights[l])?;
            w.biases[l] = flat(&self.biases[l])?;
        }
        for l in 0..HIDDEN_LAYERS {
            w.step_scale[l] = flat(&self.step_scale[l])?;
            w.step_shift[l] = flat(&self.step_shift[l])?;
        }
        w.validate().map_err(TrainError::Data)?;
        Ok(w)
    }

    /// `eps_theta` for a batch: `x` is `(B, action_dim + state_dim)` f32
    /// (`[a_k, s]` per row), `k` is `(B)` u32 steps; returns `(B, action_dim)`.
    pub fn forward(&self, x: &Tensor, k: &Tensor) -> candle_core::Result<Tensor> {
        let mut h = x.clone();
        for l in 0..LAYERS {
            h = h
                .matmul(&self.weights[l].t()?)?
                .broadcast_add(&self.biases[l])?;
            if l < HIDDEN_LAYERS {
                let g = self.step_scale[l].index_select(k, 0)?;
                let c = self.step_shift[l].index_select(k, 0)?;
                h = softplus(&((h * g)? + c)?)?;
            }
        }
        Ok(h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn candle_softplus_is_stable() {
        let t = Tensor::new(&[-200.0f32, -1.0, 0.0, 1.0, 200.0], &Device::Cpu).unwrap();
        let v = softplus(&t).unwrap().to_vec1::<f32>().unwrap();
        for (got, x) in v.iter().zip([-200.0f32, -1.0, 0.0, 1.0, 200.0]) {
            assert!((got - softplus_f32(x)).abs() < 1e-6, "{x}: {got}");
        }
    }

    #[test]
    fn fast_path_matches_candle() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (a, s, h, k) = (7, 16, 128, 50);
        let mut w = Weights::init(a, s, h, k, &mut rng);
        // Non-trivial step tables.
        for l in 0..HIDDEN_LAYERS {
            for v in w.step_scale[l].iter_mut() {
                *v = rng.random_range(0.5..1.5);
            }
            for v in w.step_shift[l].iter_mut() {
                *v = rng.random_range(-0.5..0.5);
            }
        }
        let fast = FastNet::new(&w).unwrap();
        let net = CandleNet::from_weights(&w, &Device::Cpu).unwrap();
        let batch = 64;
        let mut xs = Vec::new();
        let mut ks = Vec::new();
        for i in 0..batch {
            for _ in 0..a + s {
                xs.push(rng.random_range(-1.5f32..1.5));
            }
            ks.push((i * 7 % k) as u32);
        }
        let x = Tensor::from_slice(&xs, (batch, a + s), &Device::Cpu).unwrap();
        let kt = Tensor::from_slice(&ks, batch, &Device::Cpu).unwrap();
        let reference = net.forward(&x, &kt).unwrap().to_vec2::<f32>().unwrap();
        let mut worst = 0.0f32;
        for i in 0..batch {
            let row = &xs[i * (a + s)..(i + 1) * (a + s)];
            let got = fast.eps(&row[..a], ks[i] as usize, &row[a..]).unwrap();
            let portable = fast
                .eps_portable(&row[..a], ks[i] as usize, &row[a..])
                .unwrap();
            for ((g, p), r) in got.iter().zip(&portable).zip(&reference[i]) {
                worst = worst.max((g - r).abs()).max((p - r).abs());
            }
        }
        assert!(worst < 1e-4, "fast path differs from candle by {worst}");
    }
}
