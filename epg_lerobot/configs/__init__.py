"""The CLIs' configuration dataclasses that import no torch (the others live beside their CLI), and how a
config key is typed as a flag."""

SCENARIO_FIELD = "scenario"  # where a CLI config holds its DoorScenario; its flags stay flat on the command line


def flag_name(key: str) -> str:
    """The flag a user types for a config key: the scenario's are flat (see lift_scenario_flags)."""
    return key.removeprefix(f"{SCENARIO_FIELD}.")
