# rl-zoo3 hyperparameters: PPO on every kinexplore id through the package's own SB3 wrappers
# (the same observation and action as `kinexplore train`; the values are the linkage_ppo recipe's on 4 envs,
# for every id alike: Linkage-v0's entry, which the others repeat as a YAML alias), and on every
# flat id (Box spaces already, the same observation and action) with the same values and no
# env_wrapper (LinkageFlat-v0's entry, which Linkage-v0's extends with the wrapper).
#
#   python -m rl_zoo3.train --algo ppo --env kinexplore/Linkage-v0 --gym-packages kinexplore \
#       -conf THIS_FILE -f logs --num-threads 1
#   kinexplore evaluate --agent logs/ppo/kinexplore-Linkage-v0_1/kinexplore-Linkage-v0.zip \
#       --env kinexplore/Linkage-v0 --episodes 100 --seed 200
#
# THIS_FILE: python -c "from kinexplore.agents.training.zoo import HYPERPARAMETERS; print(HYPERPARAMETERS)"
# `kinexplore evaluate` reads the run record rl-zoo3 saves beside the zip; it scores runs whose
# only env_wrapper is kinexplore.agents.training.zoo.training_wrappers (whose arguments are the
# RewardShaping fields: information_weight, load_penalty_weight, load_penalty_start,
# excursion_weight, shield), or runs on a flat id with no env_wrapper, without normalize or
# frame_stack.
kinexplore/LinkageFlat-v0: &flat_ppo
  policy: MlpPolicy
  n_timesteps: 300000
  n_envs: 4
  learning_rate: 0.0003
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -0.5
kinexplore/Linkage-v0: &linkage_ppo
  <<: *flat_ppo
  env_wrapper:
    - kinexplore.agents.training.zoo.training_wrappers:
        shield: false
kinexplore/Scissors-v0: *linkage_ppo
kinexplore/Glasses-v0: *linkage_ppo
kinexplore/LinkageFriction-v1: *linkage_ppo
kinexplore/LinkageFragile-v0: *linkage_ppo
kinexplore/LinkageHard-v1: *linkage_ppo
kinexplore/LinkageOOD-v0: *linkage_ppo
kinexplore/ScissorsFlat-v0: *flat_ppo
kinexplore/GlassesFlat-v0: *flat_ppo
kinexplore/LinkageFrictionFlat-v1: *flat_ppo
kinexplore/LinkageFragileFlat-v0: *flat_ppo
kinexplore/LinkageHardFlat-v1: *flat_ppo
kinexplore/LinkageOODFlat-v0: *flat_ppo
