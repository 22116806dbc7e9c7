"""Evolutionary Policy Gradient (Cao et al. 2020): one module per operator, and the generation loop.

mutation -> rollouts -> selection -> optimal mutation (PPO) -> crossover (classifier, compound expert,
DAgger-style distillation) -> the child is the next generation's mean.
"""
