"""``python -m gc_env.identify``: the command line."""

import sys

from gc_env.cli import run_cli
from gc_env.identify.fit import main

sys.exit(run_cli(main))
