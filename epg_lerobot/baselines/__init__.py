"""The paper's baselines, behind the same `epg-adapt --algo` CLI: BC + PPO ("BC + DPPO") and ES."""
