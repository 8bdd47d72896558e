"""Compatibility module: the reading helpers now live in the vesica Python package
(python/vesica, `pip install ./python`); this re-exports them for scripts written
against scripts/vesica_h5.py. New code: `import vesica; run = vesica.open(path)`."""
import _vesica_path  # noqa: F401  (puts python/ on sys.path)
from vesica._h5 import (Config, VesicaError, attr_str, dataset, n_slots, open_run,  # noqa: F401
                        read_config, run_main, samples, terms)
