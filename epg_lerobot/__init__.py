"""epg-lerobot: Evolutionary Policy Gradient (Cao et al. 2020) for LeRobot image policies in shifted scenes."""

import os
import platform

# oneDNN picks its convolution kernels by the CPU's widest vector unit, and AVX-512 ones round differently:
# on an AVX-512 machine the main job went 35% -> 90% (test 0.89) instead of 35% -> 95% (0.90). Capped at
# AVX2, that machine gives the golden runs' and the main job's stored rows and weights, at the same speed
# (74 s against 75 s). A value the user sets is kept.
if platform.machine() in ("x86_64", "AMD64"):
    os.environ.setdefault("ONEDNN_MAX_CPU_ISA", "AVX2")

__version__ = "0.1.0"
