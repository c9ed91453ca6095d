"""The ``airsar`` command's entry point (``python -m evaluation`` too): the commands are
imported here, so that an interrupt while they load (seconds, on a busy machine) ends the
command quietly instead of in a traceback from inside an import."""

from __future__ import annotations

import sys

from evaluation import INTERRUPTED_STATUS


def main() -> None:
    try:
        from evaluation.cli import main as airsar
    except KeyboardInterrupt:
        sys.exit(INTERRUPTED_STATUS)
    airsar()


if __name__ == "__main__":
    main()
