"""Where the kit's packaged data lives (``actionkit/data``), named once."""

from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
DATA_DIR = PACKAGE_DIR / "data"  # the body model, MakeHuman assets, CMU clips
REPO_ROOT = PACKAGE_DIR.parent  # a checkout's root (for ../shared beside it)
