"""The MJCF walker, shipped as package data so an installed copy finds it."""

from pathlib import Path

MODELS_DIR = Path(__file__).resolve().parent
WALKER_XML = MODELS_DIR / "friwalk.xml"
SCENE_XML = MODELS_DIR / "scene.xml"
