"""Where the project's data lives (models/, scenarios/) for an editable or source checkout."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"
SCENARIOS = ROOT / "scenarios"
ROBOT_XML = MODELS / "robots" / "diffdrive.xml"
