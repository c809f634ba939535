# SAC hyperparameters in the RL Zoo format: one block per scenario (base name; train.py trains on
# its randomized variant) and a `default` block for the others and for `python -m rl_zoo3.train`.
# Starting point: RL Zoo's tuned Pendulum-v1 block (MlpPolicy, learning_rate 1e-3, 2e4 steps,
# SB3 defaults otherwise: buffer 1e6, batch 256, tau 0.005, gamma 0.99, ent_coef auto,
# learning_starts 100, train_freq 1, gradient_steps 1).
# Changes and why are in the comments; the measurements are in docs/training.md.

default: &default
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 300000
  learning_starts: 1000
  # CPU budget: one gradient step per 4 env steps on a 64x64 network (SB3's default 256x256
  # with one step per env step ran at about 15 steps/s on the shared machine).
  train_freq: 4
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[64, 64])"
  env_wrapper:
    - agents.action_map.LearnerAction: {mode: angle, power: 1.0}

# Paper case (see configs/ppo.yml): the accel action map (402 rad/s^2 at full action), each
# decision held for 2 steps (2 ms against the 4.6 ms time constant of the drift's instability at
# the reference's peak rate, 1/(100 + 300 x2^2) at 0.63 rad/s; a hand-written PD on the
# observation tracks to 8e-4 rad with a hold of 2 or 4 ms): half the decisions, half the Q horizon.
# n-step returns (n_steps 8: a 1-step TD target at 1-2 ms barely sees an action's effect on the
# heading), gamma 0.995 per decision (0.4 s). 8 DummyVecEnv envs, one gradient step per 8
# decisions (86-91 decisions/s on the loaded machine against 57-63 with 4 envs at one per 4).
# A low entropy target (-4: a pre-tanh std near 0.004, about 2 rad/s^2 of noise per decision;
# -2 gave 13 rad/s^2 every 2 ms and its coefficient kept rising).
# Training episodes start at a random time of the phi0 schedule and the reference (0-40 s), on the
# reference's heading and rate (offsets from paper-random's initial-state draws), with the nominal
# phi0 level and offset and reference scales: a learner that crashes at the reference's first
# negative peak (5 s) otherwise never sees the states after it (the previous recipe, which started
# every episode at t = 0 on the reference's rate, crashed there at 5.0 s on every episode).
# docs/training.md "Shipped policies" (seed 1 is shipped):
#   python train.py --algo sac --scenario paper --seed 1 --eval-every 8000 --eval-episodes 2
# That is pure RL. The shipped models/sac-paper is NOT: a warm start (behaviour cloning of the
# observation-only PD teacher, shipcourse/training/warm_start.py; labelled `warm_start` in its
# metadata, the critic warmed up on the teacher's transitions), through accel 0.01, from the
# teacher with its target rate capped at 1.7 x the reference's peak rate, collected in 7-s
# episodes; then SAC on paper-random from t = 0, 16 envs, a Tanh network, lr 3e-5. Seeds 0-2
# (seed 0 to 20k steps, seeds 1-2 to 5k: every seed's selection episodes crash from 5k on); the
# selection picks the clone itself (step 0) in every seed, seed 0 shipped (selection 23,123;
# canonical 1.44e-2; paper-random seed 10008 crashes; docs/training.md):
#   python train.py --algo sac --scenario paper --vec native --seed S --n-envs 16
#     --timesteps 20000 --eval-every 5000 --eval-episodes 3 --hp learning_starts=0
#     --hp learning_rate=3e-5 --hp buffer_size=1000000
#     --hp 'policy_kwargs=dict(net_arch=[64, 64], activation_fn=Tanh)'
#     --hp 'env_kwargs={scenario: paper-random}'
#     --hp 'env_wrapper=[{agents.action_map.LearnerAction: {mode: accel, scale: 0.01}}]'
#     --hp 'warm_start={kp: 20000, kd: 450, rate_scale: 1.0, rate_limit: 0.6, rate_cap: 1.7,
#     horizon: 7.0, steps: 40000, noise: 0.05, epochs: 40, critic_steps: 5000}'
paper: &paper
  <<: *default
  n_envs: 8
  n_timesteps: !!float 4e4
  gamma: 0.995
  n_steps: 8
  train_freq: 1
  gradient_steps: 1
  learning_starts: 2000
  ent_coef: 'auto_0.1'
  target_entropy: -4.0
  env_kwargs:
    scenario: paper-random
    ref_amplitude_scale: 1.0
    ref_frequency_scale: 1.0
    phi0_level: 1000.0
    phi0_offset: 1.01
    random_start_time: 40.0
    start_on_reference: true
  env_wrapper:
    - agents.action_map.LearnerAction: {mode: accel, scale: 0.004, repeat: 2}

# Real ship: the rudder acts through a 1 s servo and a 5 deg/s rate limit on a ship with a 27 s
# time constant, so a turn shows in the heading after tens of seconds: gamma 0.99 (a 10 s horizon
# at dt = 0.1 s) left the deterministic policy spinning after 40k steps; 0.999 is 100 s (the
# old-reward policy, 140k steps). On the log reward: the frigate-waves recipe below (decisions
# held 5 steps, gamma 0.995 per decision, training sigma x 10). Shipped models/sac-frigate-turns
# (best at 28k of 40k decisions):
#   python train.py --algo sac --scenario frigate-turns --eval-every 4000
frigate-turns: &frigate
  <<: *default
  n_timesteps: !!float 4e4
  gamma: 0.995
  env_kwargs:
    scenario: frigate-turns-random
    reward_sigma: 3.5e-4
  env_wrapper:
    - agents.action_map.LearnerAction: {mode: angle, power: 1.0, repeat: 5}

# RL Zoo looks a block up by env id (`--env ShipCourse-frigate-turns-v0`): each per-scenario id,
# and the randomized variant's, gets its scenario's block; ShipCourse-v0 is the paper case.
# Frigate with waves, wind and sensor noise, and the Mariner: the frigate-turns settings, but one
# decision held for 5 steps (0.5 s; the residual learners' hold): at one gradient step per 4
# decisions a run sees 5 times more of the ship per gradient step (plain SAC at one decision a
# step ran at 49 steps/s on the loaded machine and spun the ship after 40k steps). gamma 0.995
# per decision is the same 100 s horizon. Training reward with sigma 10 times the scenario's
# (3.5e-4 rad): the tracking term then reaches zero at 200 deg instead of 20 deg, so a policy
# that lets the ship swing away still sees a slope back (at 20 deg it saw only the flat survival
# bonus and stayed at an RMSE of 1 rad). Selection uses the standard reward.
frigate-waves: &waves
  <<: *frigate
  n_timesteps: !!float 4e4
  gamma: 0.995
  env_kwargs:
    scenario: frigate-waves-random
    reward_sigma: 3.5e-4
  env_wrapper:
    - agents.action_map.LearnerAction: {mode: angle, power: 1.0, repeat: 5}

# Mariner: a 107 s time constant and a 2.3 deg/s rudder rate, about four times slower than the
# frigate (27 s, 5 deg/s), and phi0 falls 100-fold over the slowdown. The frigate-waves recipe
# (angle map, 0.5 s decisions, gamma 0.9975) stayed worse than zero rudder after 36k decisions.
# The recipe: the accel map at scale 0.3
# (the rudder command divided by obs[5] = phi0 / max phi0: the same action gives the same yaw
# acceleration all through the slowdown, up to the rudder limit; a hand-written PD through it
# tracks to 0.01 rad), decisions held 10 steps (1 s: 600 a 600 s episode), gamma 0.98 per
# decision (a 50 s horizon) with 4-step returns, the training sigma x 10. Shipped
# models/sac-mariner-slowdown (30k decisions):
#   python train.py --algo sac --scenario mariner-slowdown --eval-every 3000
mariner-slowdown: &mariner
  <<: *waves
  n_timesteps: !!float 3e4
  gamma: 0.98
  n_steps: 4
  env_kwargs:
    scenario: mariner-slowdown-random
    reward_sigma: 2.6e-4
  env_wrapper:
    - agents.action_map.LearnerAction: {mode: accel, scale: 0.3, repeat: 10}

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
  learning_rate: {loguniform: [1.0e-4, 3.0e-3]}
  gamma: {choice: [0.99, 0.995, 0.999]}
  tau: {loguniform: [1.0e-3, 2.0e-2]}
  train_freq: {choice: [1, 4, 8]}

# ---- residual learners (python -m shipcourse.training.residual; docs/training.md) --------------
# The residual law of configs/ppo.yml (residual-paper); SAC on 2 envs with one gradient step per
# 4 decisions (train_freq 2 x 2 envs; CPU budget), a low initial entropy coefficient and target (the base law already
# tracks: wide exploration only adds noise), gamma 0.98 per 10 ms decision.
residual-paper: &residual
  n_envs: 2
  n_timesteps: !!float 1e4  # the shipped seed's best came at 10k (10k-20k tried on 3 seeds)
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  train_freq: 2
  gradient_steps: 1
  gamma: 0.98
  ent_coef: 'auto_0.01'
  target_entropy: -3.0
  policy_kwargs: "dict(net_arch=[64, 64])"
  eval_every: 5000
  n_selection: 8
  # The clipped base of configs/ppo.yml (gain 250, error_limit 4 mrad) with authority 10 rad/s^2.
  # SAC's deterministic action swings to +-1 on the nominal episode when nothing stops it (canonical
  # RMSE 6.3e-5 with zero_action_init alone, 3.6e-5 with action_cost 0.1; ZD at 250 alone 9.1e-6):
  # the action layer starts at 0 and the cost a^2 per interval keeps it small.
  residual_law: {kind: residual, gamma: 250.0, authority: 10.0, power: 1.0, hold: 10,
                 error_scale: 1.0e-4, error_limit: 0.004}
  zero_action_init: true
  action_cost: 1.0
  randomization:
    groups: [[none, 0.0], [phi0, 0.5], [drift, 0.3], [drift_corr, 0.3], [both, 0.2],
             [both_corr, 0.3]]
  env_kwargs:
    scenario: paper-random

# Ships: the residual law of configs/ppo.yml (residual-frigate-turns: ZD at 0.2 rad/s, or 0.1 on
# the Mariner, decisions every 0.5 s), gamma 0.995 per decision (a 100 s horizon).
residual-frigate-turns: &residual_ship
  <<: *residual
  zero_action_init: false  # the ship recipes as shipped (no action cost)
  action_cost: 0.0
  n_timesteps: !!float 4e4
  gamma: 0.995
  learning_starts: 1000
  eval_every: 8000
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
