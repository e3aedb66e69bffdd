"""The generator of random diagrams is imported by the tests and by ``make fuzz`` as ``diagrams``."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
