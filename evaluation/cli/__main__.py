"""``python -m evaluation.cli``: the ``airsar`` command."""

from evaluation.cli import main

main()
