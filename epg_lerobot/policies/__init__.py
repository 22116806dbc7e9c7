"""LeRobot policies of epg-lerobot."""
