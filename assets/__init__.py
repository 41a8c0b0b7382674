"""MJCF models and meshes shipped with the package, in the MuJoCo Menagerie layout."""

from pathlib import Path

ASSETS_DIR = Path(__file__).resolve().parent


def asset_path(*parts: str) -> Path:
    """Absolute path of a file under ``assets/``, e.g. ``asset_path("cheetah2", "scene.xml")``."""
    return ASSETS_DIR.joinpath(*parts)
