"""Shared setup of the end-to-end tests: where the blk binary and the fixtures are."""

import os
import pathlib

REPO = pathlib.Path(__file__).resolve().parents[2]
FIXTURES = pathlib.Path(__file__).resolve().parent / "fixtures"
BLK = os.environ.get("BLK", str(REPO / "target" / "release" / "blk"))
