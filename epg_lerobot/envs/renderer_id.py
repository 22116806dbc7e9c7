"""The name of the policy camera's look, apart from the renderer itself: checking a dataset's or a policy's
renderer must not import OpenGL (a Gym MLP never sees an image)."""

DETAILED_FACES = 200  # faces of a mesh before its convex hull is simplified
HULL_FACES = 60  # faces of each simplified hull
RENDERER_ID = f"epg-onedraw-v2:hull{DETAILED_FACES}to{HULL_FACES}:vertex-lit-materials:sites:upright"


class RendererMismatchError(ValueError):
    """Images rendered with another look than this renderer's."""


def check_renderer_id(found: str | None, where: str) -> None:
    """Refuse data or policies made with another renderer: mixing looks silently ruins learning."""
    if found != RENDERER_ID:
        raise RendererMismatchError(
            f"{where} was rendered with {found!r}, but this epg-lerobot renders {RENDERER_ID!r}. "
            "Re-record the dataset with epg-record (and retrain the policy) so that every image has the same look."
        )
