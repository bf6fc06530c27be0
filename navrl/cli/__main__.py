"""``python -m navrl.cli``: the same entry point as the ``navrl`` command."""

from navrl.cli import main

main()
