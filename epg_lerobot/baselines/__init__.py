"""The algorithms beside EPG, behind the same `epg-adapt --algo` CLI: the paper's baselines BC + PPO
("BC + DPPO") and ES, and behaviour cloning of the demo moved to each training door (moved_demo, issue #17)."""
