# PPO hyperparameters in the RL Zoo format: one block per scenario (base name; train.py trains on
# its randomized variant) and a `default` block for the others and for `python -m rl_zoo3.train`.
# Starting point: RL Zoo's tuned Pendulum-v1 block (n_envs 4, n_steps 1024, gamma 0.9,
# gae_lambda 0.95, n_epochs 10, lr 1e-3, clip 0.2, gSDE with sde_sample_freq 4, 1e5 steps).
# Changes and why are in the comments; the measurements are in docs/training.md.

default: &default
  n_envs: 4
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  n_steps: 1024
  batch_size: 256
  gae_lambda: 0.95
  gamma: 0.99            # Pendulum's 0.9 is a 10-step horizon: too short at dt = 0.1 s
  n_epochs: 10
  ent_coef: 0.0
  learning_rate: !!float 3e-4
  clip_range: 0.2
  normalize: "{'norm_obs': False, 'norm_reward': True}"
  policy_kwargs: "dict(log_std_init=-1.0, net_arch=[64, 64])"
  env_wrapper:
    - agents.action_map.LearnerAction: {mode: angle, power: 1.0}

# Paper case: open-loop unstable (10 ms time constant) with finite-time escape at dt = 1 ms.
# The accel action map divides by obs[5] (phi0 / max phi0, an observation entry): the action is
# a yaw acceleration of up to 0.004 x max phi0 x rudder_max = 402 rad/s^2 at every phi0 (the
# drift at the reference's peak rate 0.63 rad/s is 88 rad/s^2, at 1.22 rad/s, the fastest
# held-out reference, 304). 32 native envs x 128 steps (the per-step overhead is shared by 32
# ships), gamma 0.998 / GAE 0.99 (a 0.5 s horizon and 100-step traces: an action shows in the
# heading after tens of ms, past GAE 0.95's 20-step trace at 1 ms), reward normalization, a
# small initial std (exp(-2) x 402 = 54 rad/s^2 of noise). Stage 1 (this block, 500k steps)
# starts every episode on the reference's rate (initial_yaw_rate 0.6283, reference scales 1):
# from the default start (yaw rate 0) PPO settled on holding the yaw rate at 0 (RMSE 0.5-0.7,
# "stand still", where no drift has to be cancelled). Stage 2 (to 850k, --resume) also fixes the
# nominal phi0 level and offset: obs[5] is phi0 over the episode's own max phi0, so with a random
# level/offset the same action means up to 2x different yaw accelerations and the learner cannot
# cancel the drift exactly. Stage 3 (to 1.1M) draws the reference scales and the initial state
# again (level and offset nominal): best at 971k, canonical RMSE 0.072 rad, but 2 of 10 held-out
# random seeds crash at the start (docs/training.md, "Shipped policies"). The three stages:
#   C="--algo ppo --scenario paper --vec native --eval-every 120000 --eval-episodes 2 --out runs/X"
#   python train.py $C
#   python train.py $C --resume --timesteps 850000 --hp 'env_kwargs={scenario: paper-random,
#     ref_amplitude_scale: 1.0, ref_frequency_scale: 1.0, initial_yaw_rate: 0.6283,
#     phi0_level: 1000.0, phi0_offset: 1.01}'
#   python train.py $C --resume --timesteps 1100000 --hp 'env_kwargs={scenario: paper-random,
#     phi0_level: 1000.0, phi0_offset: 1.01}'
# Those stages are pure RL. The shipped models/ppo-paper is NOT: a warm start (behaviour cloning
# of the observation-history TDC teacher with one DAgger round, shipcourse/training/warm_start.py;
# labelled `warm_start` in its metadata), then PPO fine-tuning on paper-random from t = 0 with
# this block's settings and the overrides below: the policy reads a 2-observation history, acts
# through the jerk map, observation statistics fitted to the teacher's rollouts and frozen,
# lr 3e-5, clip 0.1, log std -5, 128x128. Seeds 0-2; the selection kept the clone (step 0) in
# every seed, seed 1 shipped (docs/training.md, "Shipped policies"):
#   python train.py --algo ppo --scenario paper --vec native --seed S --timesteps 300000
#     --eval-every 100000 --eval-episodes 3
#     --hp "normalize={'norm_obs': True, 'norm_reward': False, 'clip_obs': 1000.0}"
#     --hp 'env_kwargs={scenario: paper-random}' --hp learning_rate=3e-5 --hp clip_range=0.1
#     --hp 'policy_kwargs=dict(log_std_init=-5.0, net_arch=[128, 128])'
#     --hp observation_history=2
#     --hp 'env_wrapper=[{agents.action_map.LearnerAction: {mode: jerk, scale: 0.003}}]'
#     --hp 'warm_start={tdc: 0.9, kp: 18850, kd: 150, rate_limit: 0.19, rate_cap: 1.1,
#     horizon: 7, steps: 40000, n_envs: 32, noise: 0.01, epochs: 20, singular: 0.25,
#     start_weight: 20, dagger: 1}'
# The memoryless warm start it replaced (ObservationPD, accel 0.004; seed 10008 crashed):
#   python train.py --algo ppo --scenario paper --vec native --seed S --timesteps 1000000
#     --eval-every 200000 --eval-episodes 3 --hp normalize=false
#     --hp 'env_kwargs={scenario: paper-random}' --hp learning_rate=1e-4 --hp clip_range=0.1
#     --hp 'policy_kwargs=dict(log_std_init=-3.0, net_arch=[64, 64])'
#     --hp 'warm_start={kp: 20000, kd: 450, rate_scale: 1.0, rate_limit: 0.6, steps: 40000,
#     n_envs: 32, noise: 0.05, epochs: 20}'
paper: &paper
  <<: *default
  n_envs: 32
  n_timesteps: !!float 5e5
  n_steps: 128
  gamma: 0.998
  gae_lambda: 0.99
  normalize: "{'norm_obs': False, 'norm_reward': True}"
  policy_kwargs: "dict(log_std_init=-2.0, net_arch=[64, 64])"
  env_kwargs:
    scenario: paper-random
    ref_amplitude_scale: 1.0
    ref_frequency_scale: 1.0
    initial_yaw_rate: 0.6283
  env_wrapper:
    - agents.action_map.LearnerAction: {mode: accel, scale: 0.004}

# Real ship: a turn shows in the heading after tens of seconds (1 s servo, 5 deg/s rate limit,
# 27 s ship time constant), so a 100 s horizon. The old-reward policy: --vec native, 16 envs x
# 256 steps, gamma 0.999, GAE 0.98, lr 3e-4, best at 1.2M steps (the frigate-waves block keeps
# those settings). On the log reward: native PPO at one decision a step ran at about 450 steps/s on the loaded
# machine (80k steps in 3.5 min: too slow for 1.2M), so decisions held 5 steps (DummyVecEnv),
# gamma 0.995 per decision (the same 100 s), lr 1e-3 and log_std_init -1.5 as on the Mariner,
# training sigma x 10. Shipped models/ppo-frigate-turns: best at 164k of 166k decisions:
#   python train.py --algo ppo --scenario frigate-turns --eval-every 20480
frigate-turns: &frigate
  <<: *default
  n_envs: 16
  n_steps: 128
  n_timesteps: !!float 3e5
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: !!float 1e-3
  policy_kwargs: "dict(log_std_init=-1.5, net_arch=[64, 64])"
  env_kwargs:
    scenario: frigate-turns-random
    reward_sigma: 3.5e-4
  env_wrapper:
    - agents.action_map.LearnerAction: {mode: angle, power: 1.0, repeat: 5}

# The same ship with waves, wind and sensor noise: the old frigate-turns settings of the shipped
# models/ppo-frigate-waves (trained on the former Gaussian reward).
frigate-waves: &waves
  <<: *frigate
  n_steps: 256
  n_timesteps: !!float 1.2e6
  gamma: 0.999
  gae_lambda: 0.98
  learning_rate: !!float 3e-4
  policy_kwargs: "dict(log_std_init=-1.0, net_arch=[64, 64])"
  env_kwargs:
    scenario: frigate-waves-random
  env_wrapper:
    - agents.action_map.LearnerAction: {mode: angle, power: 1.0}

# Mariner: a 107 s time constant and a 2.3 deg/s rudder rate, about four times slower than the
# frigate (27 s, 5 deg/s), and phi0 falls 100-fold over the slowdown. 16 native envs at one
# decision a step (gamma 0.9995) spun the ship for 218k steps. Here the SAC
# Mariner recipe of configs/sac.yml: the accel map at scale 0.3 (same yaw acceleration for the
# same action through the slowdown), decisions held 10 steps (1 s; needs DummyVecEnv, the
# default --vec), gamma 0.98 per decision (50 s), training sigma x 10; lr 1e-3 and a smaller
# initial std (lr 3e-4 moved the policy by an approximate KL of 0.002-0.006 a rollout and
# stayed at a random-seed RMSE near 0.1 rad from 100k decisions on). Shipped
# models/ppo-mariner-slowdown: best at 164k of 186k decisions:
#   python train.py --algo ppo --scenario mariner-slowdown --eval-every 20480
mariner-slowdown: &mariner
  <<: *frigate
  n_envs: 16
  n_steps: 128
  n_timesteps: !!float 3e5
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: !!float 1e-3
  policy_kwargs: "dict(log_std_init=-1.5, net_arch=[64, 64])"
  env_kwargs:
    scenario: mariner-slowdown-random
    reward_sigma: 2.6e-4
  env_wrapper:
    - agents.action_map.LearnerAction: {mode: accel, scale: 0.3, repeat: 10}

# RL Zoo looks a block up by env id (`--env ShipCourse-frigate-turns-v0`): each per-scenario id,
# and the randomized variant's, gets its scenario's block; ShipCourse-v0 is the paper case.
ShipCourse-v0: *paper
ShipCourse-paper-v0: *paper
ShipCourse-paper-random-v0: *paper
ShipCourse-frigate-turns-v0: *frigate
ShipCourse-frigate-turns-random-v0: *frigate
ShipCourse-frigate-waves-v0: *waves
ShipCourse-frigate-waves-random-v0: *waves
ShipCourse-mariner-slowdown-v0: *mariner
ShipCourse-mariner-slowdown-random-v0: *mariner

# The search space of `train.py --tune N` (Ray Tune; RL Zoo ignores this key): a key of the
# scenario's block and its distribution, {loguniform|uniform|randint: [LOW, HIGH]} or
# {choice: [...]}; see docs/scale-out.md.
search_space:
  learning_rate: {loguniform: [1.0e-4, 1.0e-3]}
  gamma: {choice: [0.99, 0.995, 0.999]}
  gae_lambda: {choice: [0.9, 0.95, 0.98]}
  n_epochs: {choice: [5, 10, 20]}
  clip_range: {choice: [0.1, 0.2, 0.3]}

# ---- residual learners (python -m shipcourse.training.residual; docs/training.md) --------------
# One step is one decision: the action is held for residual_law.hold control intervals while the
# law mu = (b(gamma) + authority * a) / phi0 is recomputed every interval. n_timesteps counts
# decisions. PPO settings of the residual design (4 envs, 512 x 4 rollouts, gamma 0.98 per
# decision = a 0.5 s horizon at 10 ms decisions, small initial std: the base law already tracks).
residual-paper: &residual
  n_envs: 4
  n_timesteps: 122880  # 3 selections (40,960 decisions each); 200k before
  policy: 'MlpPolicy'
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(log_std_init=-2.0, net_arch=[64, 64])"
  eval_every: 40960
  n_selection: 8
  # Base: ZD at gain 250 with its heading error clipped to +-4 mrad (error_limit): the gain
  # outruns the drift error up to +-50 % on the canonical episode, the clip bounds the start-up
  # yaw-rate transient of paper-random's initial errors (about 0.5 rad/s) that made unclipped ZD
  # at 50-200 escape in the first 10-30 ms; 250 is the largest gain measured that still survives
  # the map's 1 ms command delay (docs/training.md). Authority 20 rad/s^2 (50 before: canonical
  # RMSE 1.55e-5 against 1.11e-5 at 20 on seed 0). Training starts at the base (zero_action_init)
  # and pays action_cost a^2 per interval, so the nominal correction stays near 0.
  residual_law: {kind: residual, gamma: 250.0, authority: 20.0, power: 1.0, hold: 10,
                 error_scale: 1.0e-4, error_limit: 0.004}
  zero_action_init: true
  action_cost: 1.0
  randomization:
    groups: [[none, 0.0], [phi0, 0.5], [drift, 0.3], [drift_corr, 0.3], [both, 0.2],
             [both_corr, 0.3]]
  env_kwargs:
    scenario: paper-random

# The gain-scheduling variant: the action picks gamma in [125, 500] (log scale) every 10 ms on
# the clipped base of residual-paper (error_limit 4 mrad); a = 0 is gamma 250, that base, where
# zero_action_init starts it; action_cost 1.0 as there. (Before: gamma in [5, 100], no clip.)
gain-paper:
  <<: *residual
  residual_law: {kind: gain, gamma: 250.0, gamma_min: 125.0, gamma_max: 500.0, hold: 10,
                 error_scale: 1.0e-4, error_limit: 0.004}

# ppo-tuned: the gain schedule over the paper case's tuned ZD row (zd:gains=tuned, gamma 100, no
# error clip): the action picks gamma in [50, 200] (log scale; a = 0 is gamma 100, that row) every
# 10 ms, zero init, action cost 1.0. Shipped: seed 1 of 0-2 (selection), 122,880 decisions, about
# 50 s of CPU a seed:
#   python -m shipcourse.training.residual --learner ppo-tuned --scenario paper --seed 1 --ship
tuned-paper:
  <<: *residual
  residual_law: {kind: gain, gamma: 100.0, gamma_min: 50.0, gamma_max: 200.0, hold: 10,
                 error_scale: 1.0e-4}

# Ships: dt = 0.1 s, decisions every 0.5 s (hold 5, a 100 s horizon at gamma 0.995); the base is
# ZD at the ship gain 0.2 rad/s (frigate) or 0.1 rad/s (Mariner: ZD at 0.1 tracks its slowdown
# best); the authority is about a tenth of the full-rudder yaw acceleration.
residual-frigate-turns: &residual_ship
  <<: *residual
  zero_action_init: false  # the ship recipes as shipped (no action cost)
  action_cost: 0.0
  n_timesteps: !!float 1e5
  gamma: 0.995
  eval_every: 20480
  residual_law: {kind: residual, gamma: 0.2, authority: 3.0e-4, power: 1.0, hold: 5,
                 error_scale: 3.5e-5}
  randomization:
    groups: [[none, 0.0], [phi0, 0.3], [drift, 0.3], [both, 0.2]]
  env_kwargs:
    scenario: frigate-turns-random

residual-frigate-waves:
  <<: *residual_ship
  env_kwargs:
    scenario: frigate-waves-random

residual-mariner-slowdown:
  <<: *residual_ship
  residual_law: {kind: residual, gamma: 0.1, authority: 1.0e-4, power: 1.0, hold: 5,
                 error_scale: 2.6e-5}
  env_kwargs:
    scenario: mariner-slowdown-random

# Gain scheduling on the ships: the action picks ZD's gain on a log scale around the ship gain
# (a = 0 is the residual base: 0.2 rad/s frigate, 0.1 Mariner), a factor 4 either way.
gain-frigate-turns: &gain_ship
  <<: *residual_ship
  residual_law: {kind: gain, gamma: 0.2, gamma_min: 0.05, gamma_max: 0.8, hold: 5,
                 error_scale: 3.5e-5}

gain-frigate-waves:
  <<: *gain_ship
  env_kwargs:
    scenario: frigate-waves-random

gain-mariner-slowdown:
  <<: *gain_ship
  residual_law: {kind: gain, gamma: 0.1, gamma_min: 0.025, gamma_max: 0.4, hold: 5,
                 error_scale: 2.6e-5}
  env_kwargs:
    scenario: mariner-slowdown-random

# ---- robust residual learner (ppo-robust; docs/training.md, "Robust residual learner") ---------
# The residual design trained for the cells where the model-based laws crash: command delay 0-2 ms
# (drawn in whole control steps), phi0 and drift errors to +-50 %, sensor noise. Base: the paper's
# ZD (gamma 5), which survives 2 ms on 9 of 10 held-out seeds; at gain 250 the drift cancellation
# runs through the delay and diverges at 1-2 ms. Decisions every 5 ms (hold 5) with the features of
# the last 4 decisions (stack 4: 20 ms of history), authority 50 rad/s^2 (a held correction of 50
# moves ZD-5's yaw-rate loop by up to 5 rad/s), no action cost (the base is what fails here).
# Training episodes are 10 s from a random start time in [0, 40] s (4x the episodes per decision
# of 40 s ones, every phase of phi0 and of the reference). Delays to 5 ms were tried: the policy
# learns to survive them by not tracking (docs/training.md, "Robust residual learner").
#   python -m shipcourse.training.residual --learner ppo-robust --scenario paper --seed S
robust-paper:
  n_envs: 8
  n_timesteps: 245760
  policy: 'MlpPolicy'
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(log_std_init=-1.0, net_arch=[64, 64])"
  eval_every: 40960
  n_selection: 12
  residual_law: {kind: residual, gamma: 5.0, authority: 50.0, power: 1.0, hold: 5,
                 error_scale: 1.0e-4, stack: 4}
  zero_action_init: true
  action_cost: 0.0
  randomization:
    groups: [[none, 0.0], [phi0, 0.5], [drift, 0.5], [both, 0.3]]
    action_delay: 0.002
    yaw_noise_std: 0.0005
    yaw_rate_noise_std: 0.005
  env_kwargs:
    scenario: paper-random
    horizon: 10.0
    random_start_time: 40.0


# ---- delay learner (ppo-delay; docs/training.md, "Delay learner") -----------------------------
# Gain scheduling over the predictor (agents/predictor.py): the residual learners' base law (ZD,
# heading error clipped to 4 mrad) applied to the state predicted across the command delay, which
# it identifies from the applied rudder (predict_steps 10: delays up to 10 ms); every 5 ms the
# action picks the gain in [62.5, 1000] on a log scale (250 at a = 0, where zero init starts it),
# with the features of the last 4 decisions. Training episodes draw a command delay of 0-5 ms
# (whole control steps), a phi0, drift or joint error (+-50 %, +-50 %, +-30 %) and sensor noise,
# as robust-paper; no action cost; lr 1e-4 and log std -1.5. Tried on seed 0 (245,760 decisions,
# docs/training.md): a residual of authority 50 or 500 rad/s^2 over the same predictor stayed
# at or fell below the base's selection score.
#   python -m shipcourse.training.residual --learner ppo-delay --scenario paper --seed S
delay-paper:
  n_envs: 8
  n_timesteps: 491520
  policy: 'MlpPolicy'
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  learning_rate: !!float 1e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(log_std_init=-1.5, net_arch=[64, 64])"
  eval_every: 40960
  n_selection: 12
  residual_law: {kind: gain, gamma: 250.0, gamma_min: 62.5, gamma_max: 1000.0, hold: 5,
                 error_scale: 1.0e-4, error_limit: 0.004, stack: 4, predict_steps: 10}
  zero_action_init: true
  action_cost: 0.0
  randomization:
    groups: [[none, 0.0], [phi0, 0.5], [drift, 0.5], [both, 0.3]]
    action_delay: 0.005
    yaw_noise_std: 0.0005
    yaw_rate_noise_std: 0.005
  env_kwargs:
    scenario: paper-random
    horizon: 10.0
    random_start_time: 40.0

# The robust design on the Mariner (ppo-robust, block robust-mariner-slowdown): gain scheduling
# over the Mariner's `zd` row (ZD at the ship gain 0.2 rad/s, too fast for a ship that slows to a
# tenth of its speed): the action picks gamma in [0.05, 0.8] on a log scale every 0.5 s (a = 0 is
# 0.2, where zero_action_init starts it), with the features of the last 4 decisions (2 s of
# history, longer than the largest delay), no action cost. Training episodes: a command delay
# of 0-1 s (whole control steps), a phi0, drift or joint error (+-50 %, +-50 %, +-30 %), heading
# and yaw-rate sensor noise up to frigate-waves' (0.2 deg, 0.02 deg/s). lr 1e-4 and a small
# initial std: at 3e-4 (and with the plain learners' 10x training sigma, which lets the rudder
# penalty win) the selection score fell after its first evaluations (seeds 0 and 1 still
# collapse after their best evaluation at this rate; seed 2, shipped, is best at the budget).
#   python -m shipcourse.training.residual --learner ppo-robust --scenario mariner-slowdown --seed S
robust-mariner-slowdown:
  n_envs: 8
  n_timesteps: 737280
  policy: 'MlpPolicy'
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  learning_rate: !!float 1e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(log_std_init=-1.5, net_arch=[64, 64])"
  eval_every: 20480
  n_selection: 24
  residual_law: {kind: gain, gamma: 0.2, gamma_min: 0.05, gamma_max: 0.8, hold: 5,
                 error_scale: 2.6e-5, stack: 4}
  zero_action_init: true
  action_cost: 0.0
  randomization:
    groups: [[none, 0.0], [phi0, 0.5], [drift, 0.5], [both, 0.3]]
    action_delay: 1.0
    yaw_noise_std: 0.0035
    yaw_rate_noise_std: 0.00035
  env_kwargs:
    scenario: mariner-slowdown-random
