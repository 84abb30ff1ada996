//! SAC's replay buffer: transitions (s, a, r, s', terminated) in a ring of fixed capacity,
//! sampled uniformly (SB3's `ReplayBuffer`), with its arrays exposed for checkpoints.

use candle_core::{Device, Tensor};
use rand::Rng;

/// The replay buffer's arrays by name.
pub type ReplayArrays<'a> = [(&'static str, &'a [f32]); 5];

/// Transitions (s, a, r, s', terminated) in a ring of fixed capacity.
#[derive(Debug, Clone, Default)]
pub struct ReplayBuffer {
    obs_dim: usize,
    act_dim: usize,
    capacity: usize,
    /// Next slot to write.
    pos: usize,
    /// Slots filled.
    len: usize,
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<f32>,
}

impl ReplayBuffer {
    /// An empty buffer (memory grows with use up to `capacity`).
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> Self {
        Self {
            obs_dim,
            act_dim,
            capacity,
            ..Self::default()
        }
    }

    /// Transitions stored.
    pub fn len(&self) -> usize {
        self.len
    }

    /// No transition stored yet.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Stores one transition (overwriting the oldest when full).
    pub fn push(
        &mut self,
        obs: &[f32],
        action: &[f32],
        reward: f32,
        next_obs: &[f32],
        terminated: bool,
    ) {
        let (o, a) = (self.obs_dim, self.act_dim);
        if self.len < self.capacity {
            self.obs.extend_from_slice(obs);
            self.next_obs.extend_from_slice(next_obs);
            self.actions.extend_from_slice(action);
            self.rewards.push(reward);
            self.terminated.push(terminated as u8 as f32);
            self.len += 1;
        } else {
            let p = self.pos;
            self.obs[p * o..(p + 1) * o].copy_from_slice(obs);
            self.next_obs[p * o..(p + 1) * o].copy_from_slice(next_obs);
            self.actions[p * a..(p + 1) * a].copy_from_slice(action);
            self.rewards[p] = reward;
            self.terminated[p] = terminated as u8 as f32;
        }
        self.pos = (self.pos + 1) % self.capacity;
    }

    /// A minibatch of `n` uniformly drawn transitions as tensors
    /// (obs, actions, rewards, next_obs, terminated).
    pub fn sample(&self, n: usize, rng: &mut impl Rng) -> candle_core::Result<[Tensor; 5]> {
        let (o, a) = (self.obs_dim, self.act_dim);
        let mut b = [
            Vec::with_capacity(n * o),
            Vec::with_capacity(n * a),
            Vec::with_capacity(n),
            Vec::with_capacity(n * o),
            Vec::with_capacity(n),
        ];
        for _ in 0..n {
            let i = rng.random_range(0..self.len);
            b[0].extend_from_slice(&self.obs[i * o..(i + 1) * o]);
            b[1].extend_from_slice(&self.actions[i * a..(i + 1) * a]);
            b[2].push(self.rewards[i]);
            b[3].extend_from_slice(&self.next_obs[i * o..(i + 1) * o]);
            b[4].push(self.terminated[i]);
        }
        let dev = Device::Cpu;
        let [b0, b1, b2, b3, b4] = b;
        Ok([
            Tensor::from_vec(b0, (n, o), &dev)?,
            Tensor::from_vec(b1, (n, a), &dev)?,
            Tensor::from_vec(b2, n, &dev)?,
            Tensor::from_vec(b3, (n, o), &dev)?,
            Tensor::from_vec(b4, n, &dev)?,
        ])
    }

    /// The stored arrays by name (for checkpoints): `obs`, `next_obs`, `actions`, `rewards`,
    /// `terminated`, plus (capacity, pos, len).
    pub fn parts(&self) -> (ReplayArrays<'_>, (usize, usize, usize)) {
        (
            [
                ("obs", &self.obs),
                ("next_obs", &self.next_obs),
                ("actions", &self.actions),
                ("rewards", &self.rewards),
                ("terminated", &self.terminated),
            ],
            (self.capacity, self.pos, self.len),
        )
    }

    /// Capacity in transitions.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Restores what [`parts`](Self::parts) gave (`obs`, `next_obs`, `actions`, `rewards`,
    /// `terminated`, then the write position and the fill), refusing arrays that do not fit;
    /// the buffer is unchanged then.
    pub fn restore(
        &mut self,
        [obs, next_obs, actions, rewards, terminated]: [Vec<f32>; 5],
        pos: usize,
        len: usize,
    ) -> Result<(), String> {
        let (o, a, capacity) = (self.obs_dim, self.act_dim, self.capacity);
        let fits = obs.len() == len * o
            && next_obs.len() == len * o
            && actions.len() == len * a
            && rewards.len() == len
            && terminated.len() == len
            && len <= capacity
            && pos < capacity
            && (len == capacity || pos == len % capacity);
        if !fits {
            return Err(format!(
                "replay arrays do not fit replay.len {len}, pos {pos}, capacity {capacity}"
            ));
        }
        *self = Self {
            obs,
            next_obs,
            actions,
            rewards,
            terminated,
            pos,
            len,
            ..*self
        };
        Ok(())
    }
}
