//! The manifold stable vector field policy of seed 002 §3.3.3 and §4.4, on candle.
//!
//! For a state x with the goal at the origin:
//!
//! 1. x̂ = LOGMAP(x) in the tangent space at the goal ([`tangent_of_observation`]);
//! 2. z = F_θ(x̂) = x̂ + ∫₀¹ H_θ(s(t), t) dt (eq. 3), a neural ODE integrated with `K` Euler
//!    steps s_{k+1} = s_k + h·H_θ(s_k, t_k), h = 1/K, H_θ an MLP of (s, t) with LeakyReLU
//!    hidden layers (§4.4.1: 2 × 256);
//! 3. ż = −s·z/‖z‖ with s = S_ψ(z) > 0 a softplus-headed MLP (eq. 4, §4.4.2);
//! 4. back through the Jacobian: ẋ̂ = J_F(x̂)⁻¹·ż, then Δx̂ = ẋ̂·Δt.
//!
//! The Jacobian is carried along the Euler steps as ordinary tensor ops, J_{k+1} =
//! (I + h·∂H/∂s(s_k, t_k))·J_k, J_0 = I, with ∂H/∂s of the MLP the product of its weights and
//! the LeakyReLU slopes (reference/msvf-in-candle.md): candle's first-order autodiff then
//! differentiates the whole map, ODE and Jacobian included. The solve J·v = ż is batched
//! Gauss–Jordan elimination on the d × d matrices (d = 3 for se(2), 6 for se(3)), also in
//! tensor ops; F is a perturbation of the identity (J_k = I + O(h)) so the pivots stay away
//! from 0 and no pivoting is done.
//!
//! Two choices where the paper leaves the details to Hellwig (2023), both documented and
//! configurable:
//! - the tangent chart is the direct product ℝⁿ × so(n): x̂ = (p, log R), the coordinates the
//!   action (Δp, Δr) is expressed in; a Δx̂ becomes the env's world-frame rotation vector
//!   through the left Jacobian of SO(3), Δr = J_l(ω)·Δω (exact to first order; in the plane
//!   Δθ itself);
//! - the networks read the chart in their own units, u = D⁻¹·x̂ with D = diag(ℓ_p, …, ℓ_r, …)
//!   (`position_scale_m`, `rotation_scale_rad`; ours, default 1: metres and radians as they
//!   are), so F = F_u(D⁻¹·x̂) with J_F = J_{F_u}·D⁻¹ and Δx̂ = D·J_{F_u}⁻¹·Δz. The reason to
//!   scale: at initialisation most LeakyReLU kinks of H_θ lie an input unit or so from the
//!   origin, which in metres is beyond the workspace, so an F_θ that reads metres starts out
//!   nearly linear over it; read in centimetres it can bend at the scale of the hole. A linear
//!   change of coordinates, it keeps every property above (the goal at u = 0, eq. 4's field
//!   in z) and is carried through the Jacobian exactly (J_0 = D⁻¹);
//! - the normalised field cannot step past the goal: in discrete time Δz = −z·min(1,
//!   s·Δt/‖z‖) (for ‖z‖ ≥ s·Δt exactly eq. 4's step, −s·Δt·z/‖z‖; inside that ball straight
//!   to z = 0), so the goal is a fixed point and ‖z‖ never grows by the policy's own step.
//!
//! - `latent_rates = "learned"` (ours; default `"unit"`, eq. 4 as it is) gives each latent
//!   dimension its own rate, ż = −s·Λ·z/‖z‖ with Λ = diag(softplus(ρ)), ρ learned and Λ = I
//!   at initialisation; in discrete time Δz_i = −z_i·min(1, λ_i·s·Δt/‖z‖). Every |z_i| still
//!   shrinks at every step (d‖z‖²/dt = −2s·zᵀΛz/‖z‖ < 0), so the goal stays the one fixed
//!   point and ‖z‖ falls along every trajectory. Why: with eq. 4's one rate a trajectory's
//!   direction in z never changes, so where F_θ is nearly linear the lateral error to a line
//!   into the goal falls only as fast as the distance to the goal. A funnel onto a shaft (the
//!   L's 1 mm clearance) needs the lateral error gone before the descent, which eq. 4 can
//!   only get from an F_θ whose Jacobian grows a hundredfold over the last centimetres; with
//!   λ_lateral > λ_vertical the latent trajectories themselves bend onto the slow axis, as
//!   z_lat ∝ z_vert^(λ_lat/λ_vert).
//!
//! The fix-center loss of §4.4.1 keeps the goal the field's centre: L_FCL = w·‖F_θ(0)‖² +
//! v·log(‖F_θ(0)‖² + α) ([`Msvf::fix_center_loss`]); it pre-trains F_θ and is added to the
//! learner's objective. Its gradient, 2F_θ(0)·(w + v/(‖F_θ(0)‖² + α)), peaks at 1/√α where
//! ‖F_θ(0)‖ = √α: with the default α = 1e-6 an F_θ(0) a millimetre off gives a gradient norm
//! near 1,000, which the global gradient-norm clip then divides out of the policy's gradient
//! too, and Adam's ε swallows what is left. `fix_center = "exact"` (ours, not the paper's)
//! removes the loss instead: the latent point is z = F_θ(x̂) − F_θ(0), the same
//! diffeomorphism moved so that the goal maps to z = 0 exactly, with the same Jacobian; no
//! pre-training and no L_FCL are needed.

use candle_core::{DType, Device, Result, Tensor};
use candle_nn::VarBuilder;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use actuate_tasks::insertion::Pose;
use actuate_tasks::insertion::pose::log_so3;

mod layers;

pub use layers::batched_solve;
use layers::{LeakyMlp, softplus};

use crate::init::Init;

/// MSVF hyperparameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MsvfConfig {
    /// Hidden widths of H_θ (§4.4.1: 2 × 256).
    pub ode_hidden: Vec<usize>,
    /// Hidden widths of S_ψ (§4.4.2: "an FCNN of the already mentioned structures").
    pub scale_hidden: Vec<usize>,
    /// Euler steps over t ∈ [0, 1] (ours: 10; the paper names Euler, not the count).
    pub euler_steps: usize,
    /// Slope of LeakyReLU for x < 0 (PyTorch's default, 0.01).
    pub negative_slope: f64,
    /// Δt of Δx̂ = ẋ̂·Δt, seconds (§3.3.3: "Δt can be the policy frequency": 1/20 s).
    pub dt: f64,
    /// s = S_ψ(z) at initialisation (ours: 1, i.e. 5 cm per step at Δt = 0.05 s; the output
    /// bias starts at softplus⁻¹ of it, the output weights near 0).
    pub initial_scale: f64,
    /// Fix-center loss w (§4.4.1).
    pub fcl_w: f64,
    /// Fix-center loss v.
    pub fcl_v: f64,
    /// Fix-center loss α.
    pub fcl_alpha: f64,
    /// Weight of L_FCL in the learner's loss (ours: 1).
    pub fcl_coef: f64,
    /// ℓ_p: the networks read positions in units of this many metres, u = x̂/ℓ_p (ours: 1;
    /// module docs). The latent z and the step s·Δt are then in these units too.
    pub position_scale_m: f64,
    /// ℓ_r: the networks read rotation (vector) components in units of this many radians
    /// (ours: 1).
    pub rotation_scale_rad: f64,
    /// How the goal is kept at z = 0: `loss` (§4.4.1: L_FCL, pre-training and in the
    /// objective) or `exact` (ours: z = F_θ(x̂) − F_θ(0); module docs).
    pub fix_center: FixCenter,
    /// Adam steps of fix-center pre-training before learning (ours: 200).
    pub pretrain_steps: usize,
    /// Learning rate of the pre-training (ours: 1e-3).
    pub pretrain_lr: f64,
    /// One rate for the latent field (`unit`, eq. 4) or one learned per latent dimension
    /// (`learned`, ours; module docs).
    pub latent_rates: LatentRates,
    /// With `learned` rates, Λ at initialisation, one value > 0 per tangent dimension in the
    /// chart's order ((x, y, θ) or (p, ω); ours: all 1, eq. 4's field).
    pub initial_rates: Option<Vec<f64>>,
}

/// The rates of the latent field ([`MsvfConfig::latent_rates`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LatentRates {
    /// Seed 002 eq. 4: ż = −s·z/‖z‖.
    #[default]
    Unit,
    /// Ours: ż = −s·Λ·z/‖z‖, Λ = diag(softplus(ρ)), ρ learned (variable `rate`), Λ = I at
    /// first.
    Learned,
}

/// How the MSVF keeps the goal at the latent origin ([`MsvfConfig::fix_center`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FixCenter {
    /// Seed 002 §4.4.1: the fix-center loss, in pre-training and in the objective.
    Loss,
    /// Ours: z = F_θ(x̂) − F_θ(0), exact by construction.
    Exact,
}

impl Default for MsvfConfig {
    fn default() -> Self {
        Self {
            ode_hidden: vec![256, 256],
            scale_hidden: vec![256, 256],
            euler_steps: 10,
            negative_slope: 0.01,
            dt: 0.05,
            initial_scale: 1.0,
            fcl_w: 1.0,
            fcl_v: 1.0,
            fcl_alpha: 1e-6,
            fcl_coef: 1.0,
            position_scale_m: 1.0,
            rotation_scale_rad: 1.0,
            fix_center: FixCenter::Loss,
            pretrain_steps: 200,
            pretrain_lr: 1e-3,
            latent_rates: LatentRates::Unit,
            initial_rates: None,
        }
    }
}

impl MsvfConfig {
    /// Checks the values, naming the first bad key under `prefix`.
    pub fn validate(&self, prefix: &str) -> std::result::Result<(), (String, String)> {
        let bad = |k: &str, m: String| Err((format!("{prefix}.{k}"), m));
        if self.ode_hidden.is_empty() || self.ode_hidden.contains(&0) {
            return bad(
                "ode_hidden",
                "needs at least one layer, each wider than 0".into(),
            );
        }
        if self.scale_hidden.contains(&0) {
            return bad("scale_hidden", "every layer must be wider than 0".into());
        }
        if !(1..=1000).contains(&self.euler_steps) {
            return bad(
                "euler_steps",
                format!("must be in 1..=1000, got {}", self.euler_steps),
            );
        }
        for (k, v, lo, hi) in [
            ("negative_slope", self.negative_slope, 0.0, 1.0),
            ("dt", self.dt, 1e-6, 100.0),
            ("initial_scale", self.initial_scale, 1e-6, 1e3),
            ("fcl_w", self.fcl_w, 0.0, 1e6),
            ("fcl_v", self.fcl_v, 0.0, 1e6),
            ("fcl_alpha", self.fcl_alpha, 1e-12, 1e3),
            ("fcl_coef", self.fcl_coef, 0.0, 1e6),
            ("position_scale_m", self.position_scale_m, 1e-6, 1e3),
            ("rotation_scale_rad", self.rotation_scale_rad, 1e-6, 1e3),
            ("pretrain_lr", self.pretrain_lr, 0.0, 1.0),
        ] {
            if !v.is_finite() || v < lo || v > hi {
                return bad(k, format!("must be in [{lo}, {hi}], got {v}"));
            }
        }
        if let Some(r) = &self.initial_rates {
            if self.latent_rates != LatentRates::Learned {
                return bad("initial_rates", "needs latent_rates = \"learned\"".into());
            }
            if let Some(v) = r
                .iter()
                .find(|v| !(v.is_finite() && (1e-3..=1e3).contains(*v)))
            {
                return bad(
                    "initial_rates",
                    format!("every rate must be in [0.001, 1000], got {v}"),
                );
            }
        }
        Ok(())
    }

    /// Checks the settings that depend on the tangent dimension `dim` (3 or 6), naming the
    /// key under `prefix`.
    pub fn check_dim(&self, dim: usize, prefix: &str) -> crate::error::Result<()> {
        match &self.initial_rates {
            Some(r) if r.len() != dim => Err(crate::error::RlError::config(
                format!("{prefix}.initial_rates"),
                format!(
                    "has {} values, the tangent space has {dim} dimensions",
                    r.len()
                ),
            )),
            _ => Ok(()),
        }
    }
}

/// The MSVF: H_θ (`ode.*`) and S_ψ (`scale.*`).
#[derive(Debug, Clone)]
pub struct Msvf {
    cfg: MsvfConfig,
    dim: usize,
    /// D⁻¹ of the chart scale (module docs), `[d]`.
    inv_scale: Tensor,
    ode: LeakyMlp,
    scale: LeakyMlp,
    /// ρ of Λ = diag(softplus(ρ)), `[d]`, with `latent_rates = "learned"`.
    rate: Option<Tensor>,
}

/// softplus⁻¹(1) = log(e − 1): ρ where λ = softplus(ρ) = 1, the initial rates.
pub const UNIT_RATE_BIAS: f64 = 0.541_324_854_612_918_1;

/// softplus⁻¹(y) = log(eʸ − 1) = y + log(1 − e⁻ʸ) for y > 0: the second form does not
/// overflow for y above ~709, where eʸ is infinite in f64.
fn inverse_softplus(y: f64) -> f64 {
    y + (-(-y).exp_m1()).ln()
}

/// What one forward pass produces, for the policy and for the checks.
#[derive(Debug, Clone)]
pub struct MsvfOutput {
    /// z = F_θ(x̂), `[B, d]`.
    pub z: Tensor,
    /// J_F(x̂), `[B, d, d]`.
    pub jacobian: Tensor,
    /// s = S_ψ(z), `[B, 1]`.
    pub scale: Tensor,
    /// Δx̂ = J_F⁻¹·Δz in the tangent chart, `[B, d]`.
    pub delta: Tensor,
}

impl Msvf {
    /// The networks under `vb` for a tangent space of dimension `dim` (3: se(2), 6: se(3)).
    pub fn new(cfg: &MsvfConfig, dim: usize, vb: VarBuilder) -> Result<Self> {
        let ode = LeakyMlp::new(
            dim + 1,
            &cfg.ode_hidden,
            dim,
            cfg.negative_slope,
            vb.pp("ode"),
        )?;
        let scale = LeakyMlp::new(
            dim,
            &cfg.scale_hidden,
            1,
            cfg.negative_slope,
            vb.pp("scale"),
        )?;
        // Positions first, then the rotation's components: (x, y, θ) or (p, ω).
        let positions = if dim == 3 { 2 } else { 3 };
        let inv: Vec<f64> = (0..dim)
            .map(|i| {
                if i < positions {
                    1.0 / cfg.position_scale_m
                } else {
                    1.0 / cfg.rotation_scale_rad
                }
            })
            .collect();
        let inv_scale = Tensor::from_vec(inv, dim, vb.device())?.to_dtype(vb.dtype())?;
        let rate = match cfg.latent_rates {
            LatentRates::Unit => None,
            LatentRates::Learned => {
                Some(vb.get_with_hints(dim, "rate", candle_nn::Init::Const(UNIT_RATE_BIAS))?)
            }
        };
        Ok(Self {
            cfg: cfg.clone(),
            dim,
            inv_scale,
            ode,
            scale,
            rate,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &MsvfConfig {
        &self.cfg
    }

    /// The tangent dimension d.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The dtype of its variables (f32 in training, f64 in the gradient checks).
    pub fn dtype(&self) -> DType {
        self.ode.out.b.dtype()
    }

    /// softplus⁻¹ of the initial rates (`initial_rates`, or 1): the values ρ (`rate`)
    /// starts at with `latent_rates = "learned"`.
    pub fn initial_rate_bias(&self) -> Vec<f32> {
        match &self.cfg.initial_rates {
            Some(r) => r.iter().map(|&y| inverse_softplus(y) as f32).collect(),
            None => vec![UNIT_RATE_BIAS as f32; self.dim],
        }
    }

    /// softplus⁻¹ of the initial scale: the bias `scale.out.bias` starts at.
    pub fn initial_scale_bias(&self) -> f64 {
        inverse_softplus(self.cfg.initial_scale)
    }

    /// The starting values the field's config fixes, for its variable `local` (its name
    /// inside the field): S_ψ's output bias (`initial_scale`) and ρ (`initial_rates`). The
    /// learners' initialisation asks this first, so PPO and SAC start the field alike.
    pub fn initial_values(&self, local: &str) -> Option<Init> {
        match local {
            "scale.out.bias" => Some(Init::Const(self.initial_scale_bias() as f32)),
            "rate" => Some(Init::Values(self.initial_rate_bias())),
            _ => None,
        }
    }

    /// H_θ(s, t) input: [s, t].
    fn ode_input(s: &Tensor, t: f64) -> Result<Tensor> {
        let tcol = Tensor::full(t, (s.dim(0)?, 1), s.device())?.to_dtype(s.dtype())?;
        Tensor::cat(&[s, &tcol], 1)
    }

    /// z = F_θ(x̂) by Euler, without the Jacobian (with `fix_center = "exact"`,
    /// F_θ(x̂) − F_θ(0)).
    pub fn flow(&self, x: &Tensor) -> Result<Tensor> {
        self.centred(self.raw_flow(x)?)
    }

    /// With `fix_center = "exact"`, z − F_θ(0); otherwise z itself.
    fn centred(&self, z: Tensor) -> Result<Tensor> {
        match self.cfg.fix_center {
            FixCenter::Loss => Ok(z),
            FixCenter::Exact => z.broadcast_sub(&self.raw_flow(&self.zero()?)?),
        }
    }

    /// The tangent origin (the goal), one row.
    fn zero(&self) -> Result<Tensor> {
        Tensor::zeros((1, self.dim), self.dtype(), self.ode.out.b.device())
    }

    /// F_θ(x̂) by Euler.
    fn raw_flow(&self, x: &Tensor) -> Result<Tensor> {
        let k = self.cfg.euler_steps;
        let h = 1.0 / k as f64;
        let mut s = x.broadcast_mul(&self.inv_scale)?;
        for step in 0..k {
            let ds = self.ode.forward(&Self::ode_input(&s, step as f64 * h)?)?;
            s = (s + (ds * h)?)?;
        }
        Ok(s)
    }

    /// (z, J_F) by Euler, the Jacobian propagated alongside.
    pub fn flow_with_jacobian(&self, x: &Tensor) -> Result<(Tensor, Tensor)> {
        let (b, d) = x.dims2()?;
        let k = self.cfg.euler_steps;
        let h = 1.0 / k as f64;
        // s₀ = D⁻¹·x̂, so J₀ = D⁻¹.
        let mut s = x.broadcast_mul(&self.inv_scale)?;
        let mut jac = Tensor::eye(d, x.dtype(), x.device())?
            .broadcast_mul(&self.inv_scale.unsqueeze(0)?)?
            .unsqueeze(0)?
            .broadcast_as((b, d, d))?
            .contiguous()?;
        for step in 0..k {
            let (ds, jh) = self
                .ode
                .forward_with_jacobian(&Self::ode_input(&s, step as f64 * h)?, d)?;
            jac = (&jac + (jh.matmul(&jac)? * h)?)?;
            s = (s + (ds * h)?)?;
        }
        Ok((self.centred(s)?, jac))
    }

    /// The full pass of §3.3.3 for tangent vectors `x` `[B, d]`.
    pub fn forward(&self, x: &Tensor) -> Result<MsvfOutput> {
        let (z, jacobian) = self.flow_with_jacobian(x)?;
        let scale = softplus(&self.scale.forward(&z)?)?;
        // Δz = −z·min(1, s·Δt/‖z‖), or per dimension Δz_i = −z_i·min(1, λ_i·s·Δt/‖z‖)
        // (module docs).
        let norm = (z.sqr()?.sum_keepdim(1)? + 1e-24)?.sqrt()?;
        let step = (&scale * self.cfg.dt)?.broadcast_div(&norm)?;
        let step = match &self.rate {
            None => step,
            Some(rho) => step.broadcast_mul(&softplus(rho)?.unsqueeze(0)?)?,
        };
        let dz = z.broadcast_mul(&step.clamp(0.0, 1.0)?)?.neg()?;
        let delta = batched_solve(&jacobian, &dz)?;
        Ok(MsvfOutput {
            z,
            jacobian,
            scale,
            delta,
        })
    }

    /// L_FCL = w·‖F_θ(0)‖² + v·log(‖F_θ(0)‖² + α) (§4.4.1), a scalar.
    pub fn fix_center_loss(&self) -> Result<Tensor> {
        let zh = self.flow(&self.zero()?)?;
        let sq = zh.sqr()?.sum_all()?;
        let c = &self.cfg;
        (&sq * c.fcl_w)? + ((&sq + c.fcl_alpha)?.log()? * c.fcl_v)?
    }
}

/// Seed 002 §4.4.1: "this loss is used to pre-train the diffeomorphism before starting to
/// learn in the environment": Adam on H_θ (the variables of `varmap` under `ode_prefix`,
/// PPO's `pi.msvf.ode.`, SAC's `actor.msvf.ode.`) alone, minimising L_FCL. Nothing to do with
/// `fix_center = "exact"`.
pub fn pretrain_fix_center(
    msvf: &Msvf,
    varmap: &candle_nn::VarMap,
    ode_prefix: &str,
) -> crate::error::Result<()> {
    let c = msvf.config();
    if c.pretrain_steps == 0 || c.fix_center == FixCenter::Exact {
        return Ok(());
    }
    let vars: Vec<_> = crate::init::named_vars(varmap)
        .into_iter()
        .filter(|(n, _)| n.starts_with(ode_prefix))
        .collect();
    let mut opt = crate::optim::Adam::new(vars, c.pretrain_lr, 1e-8)?;
    for _ in 0..c.pretrain_steps {
        let grads = msvf.fix_center_loss()?.backward()?;
        opt.step(&grads)?;
    }
    Ok(())
}

/// The tangent vector x̂ of an insertion observation (position 3 + rotation matrix 9, goal at
/// the origin) in the chart ℝⁿ × so(n): planar (x, y, θ), spatial (p, log R).
pub fn tangent_of_observation(obs: &[f32], planar: bool) -> Vec<f64> {
    let pose = Pose::from_observation(obs);
    if planar {
        vec![pose.p.x, pose.p.y, pose.theta()]
    } else {
        let w = log_so3(&pose.r);
        vec![pose.p.x, pose.p.y, pose.p.z, w.x, w.y, w.z]
    }
}

/// The left Jacobian of SO(3) at ω: J_l = I + (1 − cos θ)/θ²·[ω]× + (θ − sin θ)/θ³·[ω]×²,
/// mapping a change of the rotation vector to the world-frame rotation it causes.
pub fn so3_left_jacobian(w: &Vector3<f64>) -> Matrix3<f64> {
    let theta = w.norm();
    let k = w.cross_matrix();
    if theta < 1e-6 {
        return Matrix3::identity() + 0.5 * k;
    }
    let t2 = theta * theta;
    Matrix3::identity()
        + (1.0 - theta.cos()) / t2 * k
        + (theta - theta.sin()) / (t2 * theta) * k * k
}

/// The chart-to-action matrices `[B, d, d]` of a batch of tangent vectors (`[B, d]` rows
/// from [`tangent_of_observation`]): identity in the plane (d = 3); blockdiag(I₃, J_l(ω)) in
/// space (d = 6; module docs).
pub fn chart_to_action(tangents: &[f64], d: usize, dtype: DType) -> Result<Tensor> {
    let n = tangents.len() / d;
    let mut m = vec![0.0f64; n * d * d];
    for (i, x) in tangents.chunks_exact(d).enumerate() {
        let base = i * d * d;
        for j in 0..d {
            m[base + j * d + j] = 1.0;
        }
        if d == 6 {
            let jl = so3_left_jacobian(&Vector3::new(x[3], x[4], x[5]));
            for r in 0..3 {
                for c in 0..3 {
                    m[base + (3 + r) * d + 3 + c] = jl[(r, c)];
                }
            }
        }
    }
    Tensor::from_vec(m, (n, d, d), &Device::Cpu)?.to_dtype(dtype)
}

#[cfg(test)]
mod tests;
