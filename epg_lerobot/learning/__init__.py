"""What every adaptation algorithm shares, below EPG (`epg/`) and the baselines (`baselines/`): the run
context (policy, value net, envs, seeded generators), PPO and its minibatches, fitness shaping."""
