"""The golf stress world: ``python benchmarks/golf_stress.py [options]`` is
``python benchmarks/stress.py --activity golf [options]`` (see benchmarks/stress.py for the design,
the scores and the options)."""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from stress import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(["--activity", "golf", *sys.argv[1:]]))
