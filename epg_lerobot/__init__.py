"""epg-lerobot: Evolutionary Policy Gradient (Cao et al. 2020) for LeRobot image policies in shifted scenes."""

__version__ = "0.1.0"
