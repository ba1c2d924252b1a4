"""``python -m gc_env.identify plan|simulate|fit ...`` (the commands are :mod:`gc_env.identify.cli`'s)."""

import sys

from gc_env.cli import run_cli
from gc_env.identify.cli import main

if __name__ == "__main__":
    sys.exit(run_cli(main))
