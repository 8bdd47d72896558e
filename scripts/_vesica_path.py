"""Makes the repository's own Python package (python/vesica) importable from scripts/,
ahead of any installed copy, so the scripts always match the binary built beside them."""
import os
import sys

_PKG = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir, "python")
if os.path.isdir(os.path.join(_PKG, "vesica")) and _PKG not in sys.path:
    sys.path.insert(0, os.path.normpath(_PKG))
