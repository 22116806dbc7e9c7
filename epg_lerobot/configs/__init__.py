"""The CLIs' configuration dataclasses that import no torch (the rest live beside their CLI)."""
